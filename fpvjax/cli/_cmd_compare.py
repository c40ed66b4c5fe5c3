"""``fpvjax compare``: a simulated run against a measured one, channel by channel."""

from __future__ import annotations

import math
from pathlib import Path

from ._common import CliError, emit


def register(sub):
    p = sub.add_parser("compare", help="compare two runs (simulated vs measured): errors, lag, overlays")
    p.add_argument("simulated", help="run file (.nc or .csv)")
    p.add_argument("measured", help="run file (.nc or .csv)")
    p.add_argument("--channel", action="append", default=None, help="channel to compare (repeatable; default all shared)")
    p.add_argument("--window", help="T0:T1 time window [s] (default: the common window)")
    p.add_argument("--plot", metavar="PNG", help="overlay plot of the compared channels")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def _window(text: str) -> tuple[float, float]:
    """``T0:T1`` [s] -> (T0, T1), checked with ``if`` (an ``assert`` would vanish under ``python -O``)."""
    parts = text.split(":")
    try:
        window = tuple(float(x) for x in parts)
    except ValueError:
        window = ()
    if len(window) != 2 or not all(math.isfinite(t) for t in window) or not window[1] > window[0]:
        raise CliError(f"--window {text!r}: write T0:T1 in seconds with finite T0 < T1, e.g. --window 5:25.")
    return window


def run(args):
    from ..analysis import compare_runs
    from ..io import read_run

    window = _window(args.window) if args.window else None
    if args.plot and Path(args.plot).suffix.lower() != ".png":
        raise CliError(f"--plot {args.plot!r}: give a file name ending in .png.")
    sim, meas = read_run(args.simulated), read_run(args.measured)
    result = compare_runs(sim, meas, channels=args.channel, window=window)
    out = {"simulated": args.simulated, "measured": args.measured, "channels": result}
    if args.plot:
        from ..plots import plot_time_series

        names = list(result)[:8]
        plot_time_series([sim, meas], names, labels=["simulated", "measured"], window=window, path=args.plot)
        out["plot"] = args.plot
    lines = [f"{'channel':18s} {'nRMSE':>8s} {'bias':>10s} {'corr':>6s} {'lag [s]':>8s}"]
    for name, c in result.items():
        f = lambda v, fmt: format(v, fmt) if v is not None else "-"  # noqa: E731
        lines.append(f"{name:18s} {f(c['normalised_rms_error'], '8.3f')} {f(c['bias'], '10.3g')} "
                     f"{f(c['correlation'], '6.3f')} {f(c['time_lag_s'], '8.4f')}")
    emit(out, args.json, "\n".join(lines))
