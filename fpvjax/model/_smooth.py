"""Smooth, gradient-safe switches shared by the rope and mooring-line kernels."""

from __future__ import annotations

import jax.numpy as jnp


def smooth_positive(x, eps):
    """C1 ramp that is exact away from the switch: 0 for x <= 0, x for x >= eps,
    2x^2/eps - x^3/eps^2 between (monotone, below x)."""
    xc = jnp.clip(x, 0.0, eps)
    return jnp.where(x >= eps, x, xc * xc * (2.0 - xc / eps) / eps)


def smooth_ramp(x, eps):
    """The rope law's C1 switch :math:`s_\\epsilon(x)`: exactly 0 for x <= 0, :math:`x^2/(2\\epsilon)`
    up to eps, :math:`x - \\epsilon/2` beyond (:mod:`fpvjax.model._ropes`)."""
    xc = jnp.clip(x, 0.0, eps)
    return jnp.where(x >= eps, x - 0.5 * eps, 0.5 * xc * xc / eps)


def smooth_step(x, eps):
    """:math:`s'_\\epsilon(x)`, the derivative of :func:`smooth_ramp`: 0 for x <= 0, 1 for x >= eps,
    linear between (gates damping to taut ropes and segments)."""
    return jnp.clip(x / eps, 0.0, 1.0)


def submerged_fraction(z, diameter):
    """Submerged fraction of a line of ``diameter`` [m] centred at height z [m]: a C1 smoothstep
    from 0 (z >= d/2, in air) to 1 (z <= -d/2, under water)."""
    t = jnp.clip((0.5 * diameter - z) / diameter, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def spring_tension(length, stiffness, preload, rest_length, offset):
    """Tension [N] of the mooring spring when the line's unstretched length between fairlead and
    pulley is ``length`` [m]: ``preload`` at ``rest_length`` with the wire ``offset`` [m] longer than
    at rest (a longer wire leaves the spring less stretched); a spring cannot push (smoothed over 1 um)."""
    extension = preload / stiffness + length - rest_length - offset
    return stiffness * smooth_positive(extension, 1e-6)
