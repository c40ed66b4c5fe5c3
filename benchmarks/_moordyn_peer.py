"""MoorDyn (the ``moordyn`` package, MoorDyn-C v2) as the peer of one lumped-mass line.

Writes a MoorDyn v2 input file for one line between a fixed point (``Fixed``) and a
prescribed fairlead (``Coupled``), with the same line properties, segments and time
step as an fpvjax :class:`~fpvjax.model.LumpedLine`, steps it through a fairlead
history and returns the fairlead tension (the magnitude of the force MoorDyn returns
for the coupled point: the end node's tension, weight and drag, as fpvjax's).

MoorDyn has no pulley-and-spring end, so the far end is a fixed anchor here; the
comparison is of the line itself.  MoorDyn's buoyancy is rho g pi d^2/4 of the
submerged part and its line weight is the mass per length times g, so the fpvjax
line must use those (``make_line(weight_per_length=mu g, buoyancy_per_length=None)``).
Shared by ``tests/test_mooring_lm.py`` and ``benchmarks/mooring_line.py``.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import numpy as np


def write_input(path: Path, line, anchor, fairlead, *, dt: float, g: float = 9.81, scheme: str = "RK4",
                depth: float = 50.0) -> Path:
    """Write ``path`` (a MoorDyn v2 input file) for one fpvjax ``LumpedLine`` (anchored far end)."""
    f = lambda x: float(np.asarray(x))  # noqa: E731
    text = f"""--------------------- MoorDyn Input File ------------------------------------
fpvjax peer: one line, fixed anchor (point 1) to a coupled fairlead (point 2)
---------------------- LINE TYPES ----------------------------------------------
TypeName   Diam    Mass/m     EA     BA/-zeta    EI    Cd     Ca     CdAx    CaAx
(name)     (m)     (kg/m)     (N)    (N-s/-)     (N-m^2) (-)  (-)    (-)     (-)
line  {f(line.diameter):.12g}  {f(line.mass_per_length):.12g}  {f(line.ea):.12g}  {f(line.internal_damping):.12g}  0.0  {f(line.cd_normal):.12g}  {f(line.ca_normal):.12g}  {f(line.cd_axial):.12g}  {f(line.ca_axial):.12g}
---------------------- POINTS ---------------------------------------------------
ID  Attachment  X     Y     Z     Mass  Volume  CdA  Ca
(#) (-)         (m)   (m)   (m)   (kg)  (m^3)   (m^2) (-)
1   Fixed   {anchor[0]:.12g}  {anchor[1]:.12g}  {anchor[2]:.12g}  0  0  0  0
2   Coupled {fairlead[0]:.12g}  {fairlead[1]:.12g}  {fairlead[2]:.12g}  0  0  0  0
---------------------- LINES -----------------------------------------------------
ID  LineType  AttachA  AttachB  UnstrLen  NumSegs  Outputs
(#) (name)    (#)      (#)      (m)       (-)      (-)
1   line      1        2        {f(line.unstretched_length):.15g}  {line.segments}  -
---------------------- OPTIONS ---------------------------------------------------
0          writeLog
{dt:.12g}  dtM
{scheme}   tScheme
{g:.12g}   g
{f(line.rho):.12g}  rho
{depth:.12g}  WtrDpth
1e-7       threshIC
200.0      TmaxIC
0.5        dtIC
1          disableOutput
1          disableOutTime
------------------------- need this line -------------------------------------
"""
    path.write_text(text)
    return path


@contextlib.contextmanager
def _quiet():
    """Silence MoorDyn's console output (C stdout), restoring it afterwards."""
    import sys

    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    try:
        yield
    finally:
        os.dup2(saved, 1)
        os.close(devnull)
        os.close(saved)


def run_moordyn(workdir: Path, line, anchor, positions, velocities, dt: float, *, timing: bool = False, **kw):
    """Run MoorDyn through a fairlead history.

    Args:
        workdir: a directory for the input and output files.
        line: the fpvjax ``LumpedLine`` (anchored far end); anchor: (3,) [m].
        positions, velocities: (nt, 3) fairlead history at t = k dt [m, m/s] (k = 0..nt-1).
        dt: the time step, also MoorDyn's ``dtM`` [s].
        timing: also return {"init_s": create + initial-condition solve, "steps_s": the time steps} [s].
    Returns:
        (nt,) fairlead tension [N] at each t_k (index 0: the initial equilibrium) (and the timing).
    """
    import time

    import moordyn

    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    path = write_input(workdir / "line.txt", line, np.asarray(anchor, dtype=float),
                       np.asarray(positions[0], dtype=float), dt=dt, **kw)
    cwd = os.getcwd()
    os.chdir(workdir)  # MoorDyn writes its outputs beside the input
    try:
        t0 = time.perf_counter()
        with _quiet():
            system = moordyn.Create(str(path))
            moordyn.Init(system, list(positions[0]), list(velocities[0]))
        t1 = time.perf_counter()
        out = np.empty(len(positions))
        out[0] = np.linalg.norm(moordyn.Step(system, list(positions[0]), list(velocities[0]), 0.0, 0.0))
        t = 0.0
        for k in range(1, len(positions)):
            # MoorDyn moves the coupled point from x(t) with velocity v(t) over the step
            force = moordyn.Step(system, list(positions[k - 1]), list(velocities[k - 1]), t, dt)
            t += dt
            out[k] = np.linalg.norm(force)
        t2 = time.perf_counter()
        with _quiet():
            moordyn.Close(system)
    finally:
        os.chdir(cwd)
    return (out, {"init_s": t1 - t0, "steps_s": t2 - t1}) if timing else out
