"""Host side of a sweep: each member's statistics as ``fpvjax simulate`` reports them, and the xarray Dataset.

A member's channels are turned into a measured-run-format :class:`~fpvjax.io.Run` by
the same function ``simulate`` uses (:func:`fpvjax.sim.simulation_to_run`) and
summarised by the same :func:`fpvjax.analysis.run_summary` with the same arguments
(the case's steady window, the wave period of a regular case, the tensions at t = 0
as the static tensions), so a sweep member reports exactly the keys and numbers of
``fpvjax simulate`` for the same parameters.  Rope lengths (an option of the sweep,
not a measured-run channel) get :func:`fpvjax.analysis.channel_summary` with the same
window.
"""

from __future__ import annotations

import json
import math

import numpy as np
import xarray as xr

from ..analysis import channel_summary, run_summary
from ..array import DOF_NAMES
from ..sim import simulation_to_run
from ..sim._simulate import Simulation

STATISTICS = ("max", "min", "mean", "std", "rms", "mean_peak", "significant")
HARMONIC = ("amplitude", "phase_deg")
SNATCH = (("events", "snatch_events", "-"), ("max_peak_N", "snatch_max_peak", "N"),
          ("max_rise_N_per_s", "snatch_max_rise", "N/s"))


def member_summary(out: dict, t_motion, t_tension, case, body_names) -> dict:
    """``{"channels": {...}, "snatch": {...}}`` of one member's channels (NumPy arrays)."""
    t_motion, t_tension = np.asarray(t_motion), np.asarray(t_tension)
    nb = len(body_names)
    q = np.stack([np.stack([out[f"body{i + 1}_{d}"] for d in DOF_NAMES], axis=-1) for i in range(nb)], axis=1)
    tensions = {k: np.asarray(v) for k, v in out.items() if k.endswith("_tension")}
    elevation = np.asarray(out["wave_elevation"]) if "wave_elevation" in out else np.zeros_like(t_motion)
    sim = Simulation(t=t_motion, q=q, v=None, t_tension=t_tension, outputs=tensions, elevation=elevation,
                     num_steps=0, body_names=tuple(body_names))
    run = simulation_to_run(sim, None, case=case)
    duration = float(t_motion[-1])
    window = case.steady_window(duration) if case is not None else None
    period = case.wave_period if (case is not None and case.kind == "regular") else None
    static = {name[: -len("_tension")]: float(x[0]) for name, x in tensions.items()}
    summary = run_summary(run, window=window, period=period, static_tensions=static)
    for name in sorted((k for k in out if k.endswith("_length")), key=lambda k: int("".join(c for c in k if c.isdigit()) or 0)):
        summary["channels"][name] = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                                     for k, v in channel_summary(t_motion, np.asarray(out[name]), window=window,
                                                                 period=period).items()}
    return summary


def _num(v) -> float:
    return float("nan") if v is None else float(v)


def build_dataset(plan, summaries: list, *, series: list | None, t_motion, t_tension, attrs: dict) -> xr.Dataset:
    """The Dataset of a sweep (see :func:`fpvjax.sweep.sweep` for its layout)."""
    first = summaries[0]
    channel_names = list(first["channels"])
    stats = list(STATISTICS) + [k for k in HARMONIC if k in first["channels"][channel_names[0]]]
    elements = list(first["snatch"])
    dims, shape = plan.dims, plan.shape
    n = plan.n_members
    table = np.array([[[_num(s["channels"][c].get(k)) for k in stats] for c in channel_names] for s in summaries])
    data = {"statistics": ((*dims, "channel", "statistic"), table.reshape(*shape, len(channel_names), len(stats)),
                           {"description": "statistic of each channel over the steady window (fpvjax simulate's)",
                            "units": "SI unit of the channel (m, rad, N); phase_deg in degrees"})}
    for key, var, unit in SNATCH:
        vals = np.array([[_num(s["snatch"][e][key]) for e in elements] for s in summaries]).reshape(*shape, len(elements))
        if key == "events":
            vals = vals.astype(np.int64)
        data[var] = ((*dims, "element"), vals, {"units": unit})
    coords = {"channel": channel_names, "statistic": stats, "element": elements}
    if plan.mode == "grid":
        for name in plan.names:
            coords[name] = (name, plan.values[name], {"units": plan.units[name]})
    else:
        coords["run"] = np.arange(n)
        for j, name in enumerate(plan.names):
            coords[name] = ("run", plan.table[:, j], {"units": plan.units[name]})
    if series is not None:
        motion_names = [k for k in series[0] if not k.endswith("_tension")]
        tension_names = [k for k in series[0] if k.endswith("_tension")]
        for var, names, tdim, t in (("motion_series", motion_names, "t_motion", t_motion),
                                    ("tension_series", tension_names, "t_tension", t_tension)):
            if names:
                arr = np.stack([np.stack([np.asarray(s[k]) for k in names]) for s in series])
                data[var] = ((*dims, f"{var.split('_')[0]}_channel", tdim), arr.reshape(*shape, len(names), len(t)))
                coords[f"{var.split('_')[0]}_channel"] = names
                coords[tdim] = (tdim, np.asarray(t), {"units": "s"})
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update({k: (json.dumps(v) if isinstance(v, (dict, list, tuple)) else v) for k, v in attrs.items() if v is not None})
    ds.attrs["swept"] = json.dumps(list(plan.names))
    ds.attrs["mode"] = plan.mode
    return ds


def _clean(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def dataset_runs(ds: xr.Dataset) -> dict:
    """``{"parameters": {name: [values]}, "runs": [{name: value, "channels": {...}, "snatch": {...}}, ...]}``.

    The runs in flat order (grid: the first swept name varies slowest); channel and snatch
    dicts with the keys of ``fpvjax simulate --json``.
    """
    names = json.loads(ds.attrs["swept"])
    mode = ds.attrs["mode"]
    sweep_dims = tuple(names) if mode == "grid" else ("run",)
    stats = [str(s) for s in ds["statistic"].values]
    chans = [str(c) for c in ds["channel"].values]
    elements = [str(e) for e in ds["element"].values]
    st = ds["statistics"].transpose(*sweep_dims, "channel", "statistic").values.reshape(-1, len(chans), len(stats))
    sn = {key: ds[var].transpose(*sweep_dims, "element").values.reshape(-1, len(elements)) for key, var, _ in SNATCH}
    if mode == "grid":
        grids = np.meshgrid(*[ds[n].values for n in names], indexing="ij")
        member_values = np.stack([g.reshape(-1) for g in grids], axis=1)
    else:
        member_values = np.stack([ds[n].values for n in names], axis=1)
    runs = []
    for i in range(st.shape[0]):
        run = {n: (int(member_values[i, j]) if n == "case.seed" else float(member_values[i, j])) for j, n in enumerate(names)}
        run["channels"] = {c: {s: _clean(float(st[i, k, m])) for m, s in enumerate(stats)} for k, c in enumerate(chans)}
        run["snatch"] = {e: {"events": int(sn["events"][i, k]), "max_peak_N": _clean(float(sn["max_peak_N"][i, k])),
                             "max_rise_N_per_s": _clean(float(sn["max_rise_N_per_s"][i, k]))} for k, e in enumerate(elements)}
        runs.append(run)
    parameters = {n: [int(v) if n == "case.seed" else float(v) for v in ds[n].values] for n in names}
    return {"parameters": parameters, "runs": runs}
