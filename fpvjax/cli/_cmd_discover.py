"""``fpvjax discover``: find what the model is missing in measured runs, name it, add it, show the gap shrink."""

from __future__ import annotations

from pathlib import Path

from ._common import (CliError, add_solver_arguments, add_wave_loads_argument, array_from, emit, solver_settings,
                      wave_load_elements_from)


def register(sub):
    p = sub.add_parser("discover", help="discrepancy workflow: fit, locate the residual, name and add missing effects")
    p.add_argument("--measured", nargs="+", required=True, metavar="RUN", help="training runs (.nc or .csv)")
    p.add_argument("--holdout", nargs="+", default=[], metavar="RUN", help="held-out runs the effects are judged on")
    p.add_argument("--candidates", help="comma-separated library effects, sensor.<channel>.gain|offset|lag included "
                                        "(default: all physics effects; `fpvjax effects` lists them)")
    p.add_argument("--fit", action="append", metavar="NAME",
                   help="base parameter fitted at every step (repeatable; default damping.quadratic.surge; 'none': only "
                        "the time offsets)")
    p.add_argument("--array", help="array definition TOML the runs were measured on (default: the reference 3x2)")
    p.add_argument("--min-gain", type=float, default=0.0, help="relative held-out error reduction an effect must also "
                                                               "bring (default 0: the gap rule decides)")
    p.add_argument("--min-gap-closed", type=float, default=0.25, help="fraction of the gap between the held-out error "
                                                                      "and the noise floor an effect must close (default 0.25)")
    p.add_argument("--min-delta-bic", type=float, default=10.0, help="the training BIC must fall by at least this "
                                                                     "(default 10)")
    p.add_argument("--max-steps", type=int, default=3, help="most effects to add (default 3)")
    p.add_argument("--refine", type=int, default=2, help="leading candidates fitted fully at each step (default 2)")
    p.add_argument("--no-backward", action="store_true", help="keep the base fudge parameters (damping.*) in after "
                                                              "an effect is added (default: drop those no longer needed)")
    p.add_argument("--t-start", type=float, help="start of the fitted window [s] (default: one wave period)")
    p.add_argument("--learned", action="store_true", help="if no library effect fits a non-white residual, train the "
                                                          "learned correction and regress it onto the library")
    p.add_argument("--report", metavar="DIR", help="write summary.md, result.json and plots into DIR")
    add_solver_arguments(p, max_steps_flag="--solver-max-steps")
    p.add_argument("--json", action="store_true")
    add_wave_loads_argument(p, phase=False)
    p.set_defaults(func=run)


def _is_sensor(name: str) -> bool:
    from ..discover._effects_sensor import _PATTERN

    return bool(_PATTERN.fullmatch(name))


def run(args):
    from ..discover import EFFECTS, discover, write_report

    for path in list(args.measured) + list(args.holdout):
        if not Path(path).exists():
            raise CliError(f"run file {path!r} does not exist.")
    candidates = None
    if args.candidates:
        candidates = [c.strip() for c in args.candidates.split(",") if c.strip()]
        unknown = [c for c in candidates if c not in EFFECTS and not _is_sensor(c)]
        if unknown:
            raise CliError(f"--candidates: unknown effect(s) {unknown}; known: {', '.join(EFFECTS)}.")
    fit = ["damping.quadratic.surge"] if not args.fit else ([] if args.fit == ["none"] else list(args.fit))
    if not 0 <= args.min_gain < 1:
        raise CliError(f"--min-gain must be a fraction in [0, 1), got {args.min_gain}.")
    if not 0 <= args.min_gap_closed <= 1:
        raise CliError(f"--min-gap-closed must be a fraction in [0, 1], got {args.min_gap_closed}.")
    if args.min_delta_bic < 0:
        raise CliError(f"--min-delta-bic must be >= 0, got {args.min_delta_bic}.")
    if args.max_steps < 1:
        raise CliError(f"--max-steps must be at least 1, got {args.max_steps}.")
    if args.refine < 1:
        raise CliError(f"--refine must be at least 1, got {args.refine}.")
    if args.report and not args.holdout:
        raise CliError("--report needs held-out runs to show the gap on: add --holdout RUN.nc.")
    result = discover(list(args.measured), list(args.holdout), candidates=candidates, fit_parameters=fit,
                      min_gain=args.min_gain, min_gap_closed=args.min_gap_closed, min_delta_bic=args.min_delta_bic,
                      max_steps=args.max_steps, n_refine=args.refine, learned=args.learned,
                      backward=not args.no_backward, extra_effects=wave_load_elements_from(args, array_from(args.array)),
                      array=array_from(args.array),
                      t_start=args.t_start, progress=not args.json, settings=solver_settings(args))
    out = result.to_dict()
    if args.report:
        out["report"] = [str(p) for p in write_report(result, args.report)]
    text = [f"base: held-out error {out['base']['heldout_error']:.4g} (noise floor {out['base'].get('noise_floor', float('nan')):.3g}); "
            f"{out['base']['signature']}"]
    for s in out["steps"]:
        params = ", ".join(f"{n} = {v['value']:.4g} ± {v['std_error']:.2g} {v['unit']}" for n, v in s["parameters"].items())
        text.append(f"+ {s['effect']}: {params}; held-out {s['heldout_error_before']:.4g} -> {s['heldout_error_after']:.4g}"
                    + (f" ({100 * s['gap_closed']:.0f} % of the gap to the noise floor)" if "gap_closed" in s else ""))
        text += [f"  - {e['parameter']} dropped (held-out {e['heldout_error_before']:.4g} -> {e['heldout_error_after']:.4g})"
                 for e in out["eliminations"] if e["dropped"] and e["after_effect"] == s["effect"]]
    if out.get("rejected"):
        text.append(f"not added: {out['rejected']['effect']}: {out['rejected']['explained']}")
    f = out["final"]
    text.append(f"final: {', '.join(f['effects']) or 'no effect earned its parameters'}; held-out error "
                f"{f['heldout_error']:.4g}; residuals {'white' if f['residual_white'] else 'not white'}")
    emit(out, args.json, "\n".join(text))
