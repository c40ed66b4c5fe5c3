"""``fpvjax effects``: the discrepancy workflow's library of candidate effects, with parameters and units."""

from __future__ import annotations

from ._common import array_from, emit


def register(sub):
    p = sub.add_parser("effects", help="list the library of candidate effects (parameters, units, physics)")
    p.add_argument("--array", help="array definition TOML (default: the reference 3x2)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def run(args):
    from ..discover import effect_table

    table = effect_table(array_from(args.array))
    lines = []
    for name, e in table.items():
        lines.append(f"{name:16s} {e['description']}")
        for p in e["parameters"].values():
            lo, hi = p["range"]
            lines.append(f"  {p['name']:46s} [{p['unit']}] typical {p['typical']:g}, neutral 0, physical range "
                         f"[{lo:g}, {hi:g}]: {p['description']}")
    lines.append("sensor.<channel>.gain|offset|lag  measurement artifacts of one channel (e.g. sensor.line1_tension.gain: "
                 "the load cell's relative gain error, range +-0.5; lag in s, range +-0.1)")
    emit(table, args.json, "\n".join(lines))
