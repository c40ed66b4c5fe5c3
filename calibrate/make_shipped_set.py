"""Make the synthetic measurement set shipped with fpvjax (``fpvjax/data/synthetic_*.nc``) for ``fpvjax demo``.

Usage::

    python calibrate/make_shipped_set.py            # writes fpvjax/data/synthetic_WR{2,3,5}.nc + synthetic_set.json
    python calibrate/make_shipped_set.py --out DIR  # somewhere else (for a look before replacing the shipped files)

The truth: the reference 3x2 array with quasi-static lines whose floats have the
surge damping 3.2 N/(m/s)^2 (3.2e-6 N/(mm/s)^2; the reference study used 4.5-5e-6 for
these cases) and straight ropes softer than nominal, 0.160 N/mm (0.183 nominal);
everything else as the array file says.  Each run is 10 s of a regular wave (WR2, WR3,
WR5) sampled at 120 Hz (motions, wave) and 50 Hz (tensions), with 5 % sensor noise,
0.1 mN load-cell steps and a response lag drawn within +-20 ms (seeds 2, 3, 5).  The
demo fits ``damping.quadratic.surge`` and ``ropes.straight.stiffness`` from the model's
defaults (the case's reference damping, the nominal rope).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import fpvjax  # noqa: E402,F401  (float64)
from fpvjax.calibrate import DEFAULT_TENSION_RESOLUTION, synthesize  # noqa: E402
from fpvjax.calibrate._shipped import MANIFEST  # noqa: E402
from fpvjax.io import write_run  # noqa: E402

CASES = (("WR2", 2), ("WR3", 3), ("WR5", 5))
DURATION = 10.0
NOISE = 0.05
TRUTH = {"damping.quadratic.surge": 3.2, "ropes.straight.stiffness": 160.0}
FIT = ["damping.quadratic.surge", "ropes.straight.stiffness"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "fpvjax" / "data", help="output folder (default fpvjax/data)")
    args = parser.parse_args(argv)
    if not args.out.is_dir():
        parser.error(f"--out {args.out} is not a folder")
    names = []
    for case, seed in CASES:
        run = synthesize(case, params=TRUTH, duration=DURATION, noise_frac=NOISE, seed=seed,
                         tension_resolution=DEFAULT_TENSION_RESOLUTION)
        name = f"synthetic_{case}.nc"
        write_run(run, args.out / name)
        names.append(name)
        print(f"wrote {args.out / name}: {run.attrs['source']}")
    manifest = {
        "description": (f"{len(CASES)} regular-wave runs of {DURATION:g} s, truth damping.quadratic.surge = "
                        f"{TRUTH['damping.quadratic.surge']} N/(m/s)^2 and ropes.straight.stiffness = "
                        f"{TRUTH['ropes.straight.stiffness']} N/m, {100 * NOISE:g} % noise, "
                        f"{1e3 * DEFAULT_TENSION_RESOLUTION:g} mN load-cell steps, response lags within 20 ms"),
        "runs": names,
        "fit": FIT,
        "truth": TRUTH,
        "generated_by": "calibrate/make_shipped_set.py",
    }
    (args.out / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
    print(f"wrote {args.out / MANIFEST}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
