"""Model set-up shared by the CLI subcommands (host side)."""

from __future__ import annotations

import time

import numpy as np

from ..analysis import first_harmonic, statistics
from ..array import ArrayDefinition

#: The reference regular wave WR3 (model scale): H = 45 mm, T = 1.20 s, heading 0, with the
#: reference study's calibrated quadratic surge damping 4.5e-6 N/(mm/s)^2 = 4.5 N/(m/s)^2 per float.
WR3 = {"case": "WR3", "height": 0.045, "period": 1.20, "heading_deg": 0.0, "damping.quadratic.surge": 4.5}


def demo_model(array: ArrayDefinition):
    """The assembled model of ``array`` with its ropes and quasi-static mooring lines, and its database."""
    from ..hydro import load_database
    from ..model import assemble, quasi_static_mooring, ropes_from_array

    db = load_database(array)
    forces = ((ropes_from_array(array),) if array.ropes else ()) + ((quasi_static_mooring(array),) if array.mooring_lines else ())
    return assemble(array, db, forces=forces), db


def run_demo(array: ArrayDefinition, *, duration: float = 30.0, progress: bool = False) -> dict:
    """Simulate WR3 on ``array`` from its static equilibrium (ropes and quasi-static lines) and summarise.

    The wall time includes JIT compilation (see ``benchmarks/time_domain.py`` for run time alone).
    """
    from ..sim import simulate, static_equilibrium
    from ..waves import RegularWave, wave_load

    from ..model import set_parameters

    model, db = demo_model(array)
    model = set_parameters(model, {"damping.quadratic.surge": WR3["damping.quadratic.surge"]})
    wave = RegularWave(WR3["height"], WR3["period"], WR3["heading_deg"])
    load = wave_load(wave, db)
    t0 = time.perf_counter()
    q_static = static_equilibrium(model) if model.forces else None
    sim = simulate(model, load, duration=duration, q0=q_static)
    wall = time.perf_counter() - t0
    window = (max(duration - 10 * wave.period, 0.5 * duration), duration)
    channels = {}
    for dof, j in (("surge", 0), ("heave", 2), ("pitch", 4)):
        x = sim.q[:, 0, j] - (0.0 if q_static is None else float(q_static[0, j]))
        amp, _ = first_harmonic(sim.t, x, wave.period, window=window)
        st = statistics(x[sim.t >= window[0]])
        channels[f"body1_{dof}"] = {"amplitude": float(amp), "max": float(st["max"]), "min": float(st["min"])}
    for name in ("rope1", "rope15", "line1", "line3"):
        key = f"{name}_tension"
        if key in sim.outputs:
            x = np.asarray(sim.outputs[key])
            st = statistics(x[sim.t_tension >= window[0]])
            amp, _ = first_harmonic(sim.t_tension, x, wave.period, window=window)
            channels[key] = {"amplitude": float(amp), "max": float(st["max"]), "min": float(st["min"])}
    return {
        "case": WR3["case"],
        "array": array.name,
        "duration_s": duration,
        "wall_s_including_compile": wall,
        "speed_vs_real_time_including_compile": duration / wall,
        "num_steps": sim.num_steps,
        "radiation_order": int(model.radiation.order),
        "force_elements": [e.name for e in model.forces],
        "channels": channels,
    }
