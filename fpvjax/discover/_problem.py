r"""A discovery problem: training and held-out runs, the base parameters, the candidate effects.

The fit vector is ``x = [u_1 .. u_P, tau_1 .. tau_R / 10 ms]``: the base parameters
(calibration's transforms, :mod:`fpvjax.fit._transforms`, log for positive
leaves), then every candidate's parameters (linear, :math:`p = s\,u` with the
library's typical size :math:`s`, starting at the neutral 0; a fitted value is free to
come out negative, so that "indistinguishable from 0" shows as such), then one time
offset per run.  A fit frees a subset of ``x``; the rest stays where it is.

Channels (default): every channel of the run the model produces whose spread in the
window is at least ``min_relative_spread`` (5 %) of the largest spread of its family
(translations, rotations, tensions); in head seas that drops sway, yaw and the middle
floats' roll, whose records are numerical noise, and constant channels (a rope slack
throughout).  Runs are prepared as calibration prepares them
(:func:`fpvjax.calibrate._data.prepare_run`).
"""

from __future__ import annotations

import logging

import jax
import jax.numpy as jnp
import numpy as np

from ..calibrate._data import as_runs, prepare_run
from ..fit import DEFAULT_GRID_RATE, TIME_OFFSET_SCALE, CalibrationError, FitParameter, make_fit_parameters
from ..sim import SolverSettings, check_result
from ..sim import SimulationError
from ._drive import case_drive
from ._forward import build_kernel, kernel_sensitivity, residual_jacobian
from ._library import candidate_elements

LOG = logging.getLogger("fpvjax.discover")
FAMILIES = (("surge", "sway", "heave"), ("roll", "pitch", "yaw"), ("tension",))


def informative_channels(run, produced, t_start: float, min_relative_spread: float = 0.05) -> list[str]:
    """Channels worth fitting (module doc): produced by the model, not constant, not negligible in their family."""
    spread = {}
    for name in run.names:
        if name not in produced:
            continue
        t, x = run.channel(name)
        x = x[(t >= t_start) & np.isfinite(x)]
        if x.size >= 4:
            spread[name] = float(np.std(x))
    out = []
    for family in FAMILIES:
        members = {n: s for n, s in spread.items() if n.rsplit("_", 1)[-1] in family}
        if not members:
            continue
        top = max(members.values())
        out += [n for n, s in members.items() if s > 0 and s >= min_relative_spread * top]
    return [n for n in run.names if n in out]


#: Width of the sensitivity basis of a fit (:meth:`DiscoveryProblem._basis`): its freed model entries, padded.
FIT_WIDTH = 4

class DiscoveryProblem:
    """Runs, candidate model, fit vector and compiled evaluations of a discovery.

    Args:
        train, holdout: runs (``Run`` objects or files) to fit and to judge on.
        candidates: library effect names (default: every effect the array supports).
        fit: base parameter names fitted in every step (e.g. ``damping.quadratic.surge``).
        array, db: the array and its database (default: the reference 3x2).
        channels: channel names per run (default: :func:`informative_channels`).
        t_start: fitted window start [s] (default: one wave period; 0 for a decay).
        grid_rate: simulation output rate [Hz] (default :data:`fpvjax.fit.DEFAULT_GRID_RATE`, 400, as calibration).
        settings: solver settings.
    """

    def __init__(self, train, holdout=(), *, candidates=None, fit=("damping.quadratic.surge",), array=None, db=None,
                 channels=None, t_start=None, grid_rate: float = DEFAULT_GRID_RATE, settings: SolverSettings | None = None,
                 min_relative_spread: float = 0.05, extra_effects=()):
        from ..array import default_array
        from ..calibrate._data import model_channel_names
        from ..hydro import load_database
        from ..model import model_parameters
        from ..sim import case_model
        from ..waves import wave_load
        from ._library import EFFECTS

        array = array or default_array()
        db = db if db is not None else load_database(array)
        self.array, self.db = array, db
        train, holdout = as_runs(train), (as_runs(holdout) if holdout else [])
        if candidates is None:
            candidates = list(EFFECTS)
        self.candidates, elements, owned = candidate_elements(candidates, array)
        elements += list(extra_effects)
        base, _ = case_model(array, None, db=db, mooring="quasi-static", extra_forces=tuple(elements))
        self.base_model = base
        produced = [c for c in model_channel_names(base) if c != "wave_elevation"]
        self.produced = produced
        fit = [fit] if isinstance(fit, str) else list(fit)
        self.base_fit = fit
        names = list(fit)
        self.candidate_index = {}
        effect_params = []
        units = {n: p.unit for n, p in model_parameters(base).items()}
        for name in self.candidates:
            idx = []
            for full, scale in owned[name]:
                idx.append(len(names) + len(effect_params))
                effect_params.append(FitParameter(full, units[full], 0.0, "linear", scale=scale))
            self.candidate_index[name] = tuple(idx)
        self.preps, self.is_train = [], []
        for (label, run), is_train in [(r, True) for r in train] + [(r, False) for r in holdout]:
            period = run.attrs.get("wave_period")
            t0 = t_start if t_start is not None else (float(period) if isinstance(period, (int, float)) else 0.0)
            chans = channels if channels is not None else informative_channels(run, produced, t0, min_relative_spread)
            self.preps.append(prepare_run(label, run, base, channels=chans, t_start=t0, margin=0.12))
            self.is_train.append(is_train)
        if not any(self.is_train):
            raise CalibrationError("no training runs given. Suggested solution: pass at least one measured run to fit.")
        base_params = make_fit_parameters(self.preps[0].model, fit) if fit else []
        self.params = base_params + effect_params
        self.names = [p.name for p in self.params]
        self.n_params = len(self.params)
        settings = settings or SolverSettings()
        self.kernels, self.drives = [], []
        for k, prep in enumerate(self.preps):
            group = [p for p, tr in zip(self.preps, self.is_train) if tr == self.is_train[k]]
            total = sum(len(p.channels) for p in group)
            load = wave_load(prep.wave, db, duration=prep.duration + 1.0) if prep.wave is not None else None
            drive = case_drive(prep.case, db, array, prep.duration + 2.0)
            self.drives.append(drive)
            self.kernels.append(build_kernel(prep, prep.model, load, drive, self.params, total, produced,
                                             grid_rate=grid_rate, settings=settings))
        self.block_id = [self._blocks(k) for k in range(len(self.preps))]
        self.basis = jnp.eye(self.n_params)
        self.n_jacobian = 0
        self.n_tangents = 0
        # A fit's sensitivities along its freed entries only (FIT_WIDTH columns): off (None) until
        # benchmarks/discovery_speed.py has measured it against every evaluation along every entry.
        self.fit_width = None
        self._cache: dict = {}
        LOG.info("discovery problem: %d training and %d held-out runs; base fit %s; candidates %s", sum(self.is_train),
                 len(self.preps) - sum(self.is_train), fit, self.candidates)

    # ------------------------------------------------------------------ layout
    @property
    def labels(self) -> list[str]:
        return [p.label for p in self.preps]

    @property
    def train_runs(self) -> list[int]:
        return [k for k, tr in enumerate(self.is_train) if tr]

    @property
    def holdout_runs(self) -> list[int]:
        return [k for k, tr in enumerate(self.is_train) if not tr]

    def x0(self) -> np.ndarray:
        return np.array([p.start() for p in self.params] + [0.0] * len(self.preps))

    def offset_index(self, k: int) -> int:
        return self.n_params + k

    def values(self, x, names=None) -> dict:
        names = self.names if names is None else names
        return {p.name: float(p.to_physical(x[i])) for i, p in enumerate(self.params) if p.name in names}

    def derivative(self, x, i: int) -> float:
        return self.params[i].derivative(float(x[i])) if i < self.n_params else TIME_OFFSET_SCALE

    def _blocks(self, k: int) -> np.ndarray:
        """Residual block per row of run k: one block per channel (for variances and BIC)."""
        kern = self.kernels[k]
        out = []
        for s, idx in enumerate(kern.streams):
            a = np.asarray(kern.a[s])
            ids = np.array([self.channel_id(k, kern.channels[c]) for c in idx])
            out.append(np.where(a > 0, ids[:, None], -1).ravel())
        return np.concatenate(out)

    def channel_id(self, k: int, channel: str) -> int:
        return k * 1000 + self.kernels[k].channels.index(channel)

    # ------------------------------------------------------------------ evaluations
    def _ok(self, result, *arrays) -> bool:
        try:
            check_result(result)
        except SimulationError:
            return False
        return all(bool(np.all(np.isfinite(np.asarray(a)))) for a in arrays)

    def _basis(self, columns):
        """(basis (P, m), the model entries its columns carry) for the entries ``columns`` (None: every entry).

        A fit needs the columns of its freed entries only; they go into a basis of the fixed width
        :data:`FIT_WIDTH` (``fit_width``; unused columns zero), so every fit shares one compiled kernel besides the
        full one.
        """
        width = self.fit_width
        if columns is None or width is None or len(columns) > width or self.n_params <= width:
            return self.basis, tuple(range(self.n_params))
        cols = tuple(sorted(int(c) for c in columns))
        b = np.zeros((self.n_params, width))
        for j, c in enumerate(cols):
            b[c, j] = 1.0
        return jnp.asarray(b), cols

    def sensitivity(self, x, k: int, columns=None):
        """(grid simulation, its sensitivity (C, G, m), the model entries of its m columns, ok) of run k at the model
        part of x, along the entries ``columns`` (None: all; see :meth:`_basis`).

        Cached per run and model vector: the time offset does not change the simulation, and an
        optimiser's trial point is simulated once whether it asks for residuals or a Jacobian.
        There is no cheaper forward-only path on purpose: every evaluation of a discovery is
        followed by a Jacobian at the same point (screening, the next iteration), and one
        compiled solve instead of two saves a compilation that costs more than the tangents.
        A cached evaluation along every entry serves any request at the same point.
        """
        u = np.asarray(x[: self.n_params], dtype=float)
        basis, cols = self._basis(columns)
        full = len(cols) == self.n_params
        for key in ((k, u.tobytes(), None),) + (() if full else ((k, u.tobytes(), cols),)):
            if key in self._cache:
                return self._cache[key]
        key = (k, u.tobytes(), None if full else cols)
        if len(self._cache) >= 4 * len(self.preps):
            self._cache.pop(next(iter(self._cache)))
        sim, dsim, result = jax.block_until_ready(kernel_sensitivity(jnp.asarray(u), basis, self.kernels[k]))
        self.n_jacobian += 1
        self.n_tangents += basis.shape[1]
        self._cache[key] = (sim, dsim, cols, self._ok(result, sim, dsim))
        return self._cache[key]

    def tau(self, x, k: int):
        return jnp.asarray(x[self.offset_index(k)] * TIME_OFFSET_SCALE)

    def forward(self, x, k: int, columns=None):
        """(residuals, grid simulation, ok) of run k at x."""
        r, _, sim, ok = self.jacobian(x, k, columns)
        return r, sim, ok

    def jacobian(self, x, k: int, columns=None):
        """(residuals, Jacobian (n, P + 1) over [u, own offset], grid simulation, ok) of run k at x; with ``columns``,
        only those model entries' columns are computed and the others are zero."""
        sim, dsim, cols, ok = self.sensitivity(x, k, columns)
        r, ju, jt = residual_jacobian(sim, dsim, self.tau(x, k), self.kernels[k])
        ju = np.asarray(ju)
        if len(cols) < self.n_params:
            full = np.zeros((ju.shape[0], self.n_params))
            full[:, list(cols)] = ju[:, : len(cols)]
            ju = full
        jac = np.concatenate([ju, np.asarray(jt)[:, None] * TIME_OFFSET_SCALE], axis=1)
        r = np.asarray(r)
        return r, jac, sim, ok and bool(np.all(np.isfinite(r)))

    def predictions(self, sim, x, k: int) -> dict:
        """{channel: (t, model value)} of run k from a grid simulation."""
        from ._forward import predict

        kern = self.kernels[k]
        pred = predict(sim, jnp.asarray(x[self.offset_index(k)] * TIME_OFFSET_SCALE), kern)
        out = {}
        for s, idx in enumerate(kern.streams):
            for row, c in enumerate(idx):
                name = kern.channels[c]
                out[name] = (np.asarray(kern.t[s]), np.asarray(pred[s][row]))
        return out
