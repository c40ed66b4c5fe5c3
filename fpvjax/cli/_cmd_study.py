"""``fpvjax reference-study``: the reference study's programme, one folder of plots and one JSON of figures."""

from __future__ import annotations

from ._common import add_wave_loads_argument, array_from, emit


def register(sub):
    p = sub.add_parser("reference-study", help="run the reference study's programme (decays, WR1-WR10, WIRR1-3, "
                                                "RAOs, modes, rope stiffness) into a folder of plots + figures.json")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--array", help="array definition TOML (default: the reference 3x2)")
    p.add_argument("--quick", action="store_true", help="short runs: a smoke test of the programme")
    p.add_argument("--json", action="store_true")
    add_wave_loads_argument(p)
    p.set_defaults(func=run)


def run(args):
    from ..study import reference_study

    figures = reference_study(args.out, quick=args.quick, array=array_from(args.array) if args.array else None,
                              wave_loads=args.wave_loads)
    lines = [f"reference study on {figures['array']} in {figures['wall_s']:.0f} s -> {args.out}/figures.json"]
    for k, d in figures["decay"].items():
        lines.append(f"  decay {k:14s} T = {d['natural_period_s']:.4f} s, zeta = {d['damping_ratio']:.4f}")
    for k, d in figures["regular"].items():
        r = d["rao_body1"]
        lines.append(f"  {k:5s} T {d['wave_period_s']:.2f} s: surge RAO {r['surge']['amplitude']:.3f}, heave RAO "
                     f"{r['heave']['amplitude']:.3f}, diagonal snatch "
                     f"{sum(v['events'] for n, v in d['snatch'].items() if n in ('rope15', 'rope16', 'rope17', 'rope18'))}")
    for row in figures["rope_stiffness_WR10"]:
        lines.append(f"  WR10 diagonal k = {row['diagonal_stiffness_N_per_m']:.1f} N/m: {row['diagonal_snatch_events']} "
                     f"diagonal snatch events, max {row['diagonal_max_tension_N']:.3f} N")
    emit({k: v for k, v in figures.items()}, args.json, "\n".join(lines))
