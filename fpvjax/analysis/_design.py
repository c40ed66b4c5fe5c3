"""Design statistics of every connector load of a run: fatigue (rainflow DEL) and the most probable maximum.

Load channels are the rope and line tensions (``*_tension``), the hinge and link reactions
(``*_force_x|y|z``, ``*_moment_x|y|z``) and the fender forces (``<fender>_force``, with a
``<fender>_gap`` channel beside it, which also get a contact-event count).
"""

from __future__ import annotations

from ._extremes import most_probable_maximum
from ._fatigue import contact_events, damage_equivalent_load

#: channel name endings that are connector loads (joint components, fender force, tensions)
LOAD_SUFFIXES = ("_tension", "_force", "_force_x", "_force_y", "_force_z", "_moment_x", "_moment_y", "_moment_z")
#: other connector channels a run keeps (fender gaps)
CONNECTOR_SUFFIXES = LOAD_SUFFIXES + ("_gap",)


def design_statistics(t, x, *, slope: float = 3.0, reference_frequency: float = 1.0, duration: float | None = None) -> dict:
    """``{"del", "slope", "reference_cycles", "mpm", "mpm_method", "mpm_duration_s"}`` of one load record.

    The DEL is over ``reference_frequency`` x record length reference cycles (a "1 Hz DEL"); the MPM over
    ``duration`` [s] (default the record's length), by :func:`~fpvjax.analysis.most_probable_maximum`.
    """
    record = float(t[-1] - t[0])
    n_eq = reference_frequency * record
    try:
        mpm = most_probable_maximum(t, x, duration=duration)
    except ValueError:  # too few cycles for a tail fit: no MPM rather than a guess
        mpm = {"value": None, "method": "insufficient-cycles", "duration_s": record if duration is None else duration}
    return {"del": damage_equivalent_load(x, slope=slope, reference_cycles=n_eq), "slope": float(slope),
            "reference_cycles": n_eq, "mpm": mpm["value"], "mpm_method": mpm["method"], "mpm_duration_s": mpm["duration_s"]}


def run_design_statistics(run, *, window=None, slope: float = 3.0, duration: float | None = None) -> dict:
    """:func:`design_statistics` of every load channel of ``run`` in ``window`` (t0, t1) [s];
    fender force channels also get ``contact_events``."""
    import numpy as np

    out = {}
    names = set(run.names)
    for name in run.names:
        if not name.endswith(LOAD_SUFFIXES):
            continue
        t, x = run.channel(name)
        t, x = np.asarray(t, float), np.asarray(x, float)
        keep = np.isfinite(x) if window is None else np.isfinite(x) & (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)
        if np.count_nonzero(keep) < 16:
            continue
        out[name] = design_statistics(t[keep], x[keep], slope=slope, duration=duration)
        if name.endswith("_force") and name[: -len("_force")] + "_gap" in names:
            out[name]["contact_events"] = contact_events(x[keep])
    return out
