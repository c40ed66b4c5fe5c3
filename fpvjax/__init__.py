"""fpvjax: a differentiable simulator for moored, soft-connected floating-PV arrays."""

import jax as _jax

# Simulation and calibration are float64 by default (house rule); set
# JAX_ENABLE_X64=0 in the environment before import to opt out.
import os as _os

if _os.environ.get("JAX_ENABLE_X64", "1").lower() not in ("0", "false"):
    _jax.config.update("jax_enable_x64", True)

__version__ = "0.1.0"

from .array import ArrayDefinition as ArrayDefinition, default_array as default_array, lattice_array as lattice_array, load_array as load_array
