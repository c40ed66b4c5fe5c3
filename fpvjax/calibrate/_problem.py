"""A calibration problem: runs, fitted parameters and loss, as residuals, Jacobians and gradients of one vector.

The vector ``x`` the optimisers move is ``[u_1 .. u_p, tau_1 .. tau_R / 10 ms]``: the
fitted parameters in their unconstrained form (:mod:`fpvjax.fit._transforms`), then one time
offset per run when offsets are fitted.  Runs whose shapes agree (same simulated time,
channels and samples) form one :class:`~._residuals.Group`, simulated together with
``vmap`` in one compiled solve; groups are summed.  Every evaluation is counted and
timed, so results can say how many simulations a fit took, with a Jacobian or a
gradient counted at its measured cost in forward simulations.
"""

from __future__ import annotations

import dataclasses
import math
import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..model import DEFAULT_MOORING, HarmonicLoad, ParameterError
from ..sim import SolverSettings
from ._data import LOG, LOSSES as LOSSES, _loss_weights, _per_run, _signature, as_runs, prepare_run, streams_of
from ._evaluations import AheadOfTime, Counters
from ._residuals import Group, group_forward, group_jacobian, group_value_and_grad, welch_amplitude
from ..fit import DEFAULT_GRID_RATE, TIME_OFFSET_SCALE, CalibrationError, ParameterMap, RunKernel, make_fit_parameters, stack_runs

#: The calibration's solver settings when none are given.  The simulation's numerical error must sit
#: well below what the record resolves, or it roughens the loss into local minima a few standard
#: errors apart that trap the fit (the simulator's default rtol 1e-6 does that on 30 s records;
#: docs/calibration-uncertainty.md, "Solver precision").
CALIBRATION_SETTINGS = SolverSettings(rtol=1e-9, atol=1e-12)
#: The same tolerances with Dopri8, for runs whose every wave load is analytic in time (regular waves, decays): an
#: eighth-order method pays where the vector field is smooth.  On the 30 s WR3 run its error is a sixth of
#: Tsit5's at these tolerances and a forward costs 0.6-0.7x (WR10 with snatching ropes: 0.5x); a sampled wave load
#: (irregular or measured) is only twice differentiable between its samples, which caps the order, and there
#: Tsit5 costs about half (WIRR2; ``benchmarks/calibration.py --solvers``, docs/calibration-uncertainty.md).
SMOOTH_LOAD_SETTINGS = SolverSettings(solver="dopri8", rtol=1e-9, atol=1e-12)


def calibration_settings(loads, max_steps: int | None = None) -> SolverSettings:
    """The calibration's default solver settings for runs with these wave loads (None: no wave):
    :data:`SMOOTH_LOAD_SETTINGS` when every one is harmonic, else :data:`CALIBRATION_SETTINGS`."""
    smooth = all(load is None or isinstance(load, HarmonicLoad) for load in loads)
    base = SMOOTH_LOAD_SETTINGS if smooth else CALIBRATION_SETTINGS
    return base if max_steps is None else dataclasses.replace(base, max_steps=int(max_steps))


@eqx.filter_jit
def _batched_group_jacobian(us, taus, group):
    return jax.vmap(lambda u, t: group_jacobian(u, t, group))(us, taus)


class CalibrationProblem:
    """The fit of ``fit`` (parameter names) to ``runs``; see :func:`fpvjax.calibrate.calibrate` for the arguments."""

    logger = LOG

    def __init__(self, runs, fit, *, array=None, model=None, db=None, params=None, initial=None, bounds=None, transforms=None,
                 scales=None, channels=None, weights=None, loss="time", t_start=None, t_end=None, fit_time_offset=True,
                 waves=None, cases_file=None, mooring=DEFAULT_MOORING, grid_rate=DEFAULT_GRID_RATE, max_time_offset=0.1,
                 max_frequency=5.0, settings: SolverSettings | None = None, max_steps: int | None = None,
                 wave_loads: str = "linear"):
        from ..array import default_array
        from ..hydro import load_database
        from ..sim import case_model
        from ..waves import wave_load

        labelled = as_runs(runs)
        if not (isinstance(grid_rate, (int, float)) and grid_rate >= 20):
            raise CalibrationError(f"grid_rate must be >= 20 Hz, got {grid_rate!r}.")
        if not (isinstance(max_time_offset, (int, float)) and 0 <= max_time_offset < 5):
            raise CalibrationError(f"max_time_offset must be a number of seconds in [0, 5), got {max_time_offset!r}.")
        self.losses = _loss_weights(loss)
        array = array or default_array()
        if model is None:
            db = db if db is not None else load_database(array)
            try:
                model, db = case_model(array, None, db=db, mooring=mooring, wave_loads=wave_loads)
            except ValueError as err:
                raise CalibrationError(str(err)) from None
        elif wave_loads != "linear":
            raise CalibrationError(f"wave_loads={wave_loads!r} together with model=: a given model's own force elements "
                                   "decide its wave loads. Suggested solution: add fpvjax.model.wave_load_elements(array, "
                                   f"{wave_loads!r}) to the model's forces, or leave model= out.")
        self.array = array
        params = dict(params or {})
        both = sorted(set(params) & set([fit] if isinstance(fit, str) else fit))
        if both:
            raise CalibrationError(f"{both} are both fitted and fixed (params=). Suggested solution: give a start value "
                                   "with initial= instead.")
        make_fit_parameters(model, fit, initial=initial, bounds=bounds, transforms=transforms, scales=scales)  # names first
        self.preps = []
        for i, (label, run) in enumerate(labelled):
            try:
                self.preps.append(prepare_run(label, run, model, params=params, channels=channels, weights=weights,
                                              t_start=_per_run(t_start, label, i, "t_start"), t_end=_per_run(t_end, label, i, "t_end"),
                                              wave=_per_run(waves, label, i, "waves"), cases_file=cases_file,
                                              margin=float(max_time_offset) + 2.0 / grid_rate))
            except ParameterError as err:
                raise CalibrationError(str(err)) from None
        self.parameters = make_fit_parameters(self.preps[0].model, fit, initial=initial, bounds=bounds, transforms=transforms,
                                              scales=scales)
        self.names = [p.name for p in self.parameters]
        self.fit_time_offset = bool(fit_time_offset) and max_time_offset > 0
        self.max_time_offset = float(max_time_offset)
        self.labels = [p.label for p in self.preps]
        self.grid_rate = float(grid_rate)
        self.max_frequency = float(max_frequency)
        if db is None and any(p.wave is not None for p in self.preps):
            db = load_database(array)
        self._db = db
        self._total_weight = sum(p.weight[c] for p in self.preps for c in p.channels)
        self._all_channels = sorted({c for p in self.preps for c in p.channels})
        loads = [wave_load(p.wave, db, duration=p.duration + 1.0) if p.wave is not None else None for p in self.preps]
        if settings is not None and max_steps is not None:
            settings = dataclasses.replace(settings, max_steps=int(max_steps))
        self.settings = settings or calibration_settings(loads, max_steps)
        buckets: dict = {}
        for k, (prep, load) in enumerate(zip(self.preps, loads)):
            buckets.setdefault(_signature(prep, load), []).append((k, prep, load))
        self.groups, self.group_runs, self.blocks = [], [], []
        for members in buckets.values():
            group, blocks = self._build_group(members)
            self.groups.append(group)
            self.group_runs.append(tuple(k for k, _, _ in members))
            self.blocks.append(blocks)
        self.block_id = np.concatenate([b for b, _ in self.blocks])
        self.block_lagged = np.concatenate([lag for _, lag in self.blocks])
        self.counters = Counters()
        self._forward_program = AheadOfTime("forward")
        self.rounding: list[dict] = []  # the rounded channels _rounding.model_rounding() found (none until then)
        self.x0 = np.array([p.start() for p in self.parameters] + ([0.0] * len(self.preps) if self.fit_time_offset else []))
        LOG.info("calibration problem: %d runs in %d group(s), %d residuals, fitting %s%s", len(self.preps), len(self.groups),
                 self.block_id.size, self.names, " and a time offset per run" if self.fit_time_offset else "")

    # ------------------------------------------------------------------ assembly
    def _build_group(self, members):
        preps = [p for _, p, _ in members]
        first = preps[0]
        names = first.channels
        streams = streams_of(first)
        for p in preps[1:]:
            if streams_of(p) != streams:
                raise CalibrationError(f"runs {first.label!r} and {p.label!r} share their shapes but not their channels' "
                                       "sampling; fit them in separate calls or resample one.")
        loads = [ld for _, _, ld in members]
        W = self._total_weight
        kinds = [k for k, _ in self.losses]
        R = len(preps)
        grid_n = int(math.floor(first.duration * self.grid_rate + 1e-9)) + 1
        index = {c: i for i, c in enumerate(names)}
        pmap = ParameterMap.of(self.parameters)
        kernels = []
        for p, load in zip(preps, loads):
            kernels.append(RunKernel(
                model=self._with_wave_field(p), load=load, q0=jnp.asarray(p.q0), t=tuple(jnp.asarray(p.t[chans[0]]) for chans in streams),
                y=tuple(jnp.asarray(np.stack([p.y[c] for c in chans])) for chans in streams),
                a=tuple(jnp.asarray(np.stack([p.mask[c] * math.sqrt(p.weight[c] / (p.mask[c].sum() * W)) / p.scale[c]
                                              for c in chans])) for chans in streams),
                params=pmap, channels=tuple(names), streams=tuple(tuple(index[c] for c in chans) for chans in streams),
                duration=float((grid_n - 1) / self.grid_rate), grid_n=grid_n, grid_dt=1.0 / self.grid_rate,
                settings=self.settings,
                # no rounding modelled until _rounding.model_rounding() has seen a fit (zeros keep the shapes)
                round_step=tuple(jnp.zeros((len(chans), 1)) for chans in streams),
                round_noise=tuple(jnp.zeros((len(chans), 1)) for chans in streams)))
        spec_end, spec_ref, spec_a, spec_cfg, stat_ref, stat_a = ([] for _ in range(6))
        for chans in streams:
            stat_ref.append(jnp.asarray([[(p.y[c][p.mask[c]].mean(), p.y[c][p.mask[c]].std()) for c in chans] for p in preps]))
            stat_a.append(jnp.asarray([[math.sqrt(p.weight[c] / (2 * W)) / p.scale[c] for c in chans] for p in preps]))
            cfg, ends, ref, sa = self._spectral(preps, chans, W) if "spectral" in kinds else ((4, 4, 1, 1.0), np.zeros((R, len(chans)), int),
                                                                                              np.zeros((R, len(chans), 1)), np.zeros((R, len(chans))))
            spec_cfg.append(cfg)
            spec_end.append(jnp.asarray(ends, dtype=jnp.int32))
            spec_ref.append(jnp.asarray(ref))
            spec_a.append(jnp.asarray(sa))
        group = Group(runs=stack_runs(kernels), spec_end=tuple(spec_end), spec_ref=tuple(spec_ref), spec_a=tuple(spec_a),
                      stat_ref=tuple(stat_ref), stat_a=tuple(stat_a), losses=self.losses, spec_cfg=tuple(spec_cfg))
        # Residual blocks (for the uncertainty): one per (loss, channel, run); -1 marks masked rows;
        # time-loss rows are time series (their errors may be correlated), the others are not.
        blocks, lagged = [], []
        run_ids = [k for k, _, _ in members]
        for li, (kind, _) in enumerate(self.losses):
            for s, chans in enumerate(streams):
                ids = np.array([[(li * len(self._all_channels) + self._all_channels.index(c)) * self.n_runs + run_ids[j]
                                 for c in chans] for j in range(R)])
                if kind == "time":
                    mask = np.stack([[p.mask[c] for c in chans] for p in preps])
                    blocks.append(np.where(mask, ids[..., None], -1).ravel())
                elif kind == "spectral":
                    blocks.append(np.repeat(ids[..., None], spec_cfg[s][2], axis=-1).ravel())
                else:
                    blocks.append(np.repeat(ids[..., None], 2, axis=-1).ravel())
                lagged.append(np.full(blocks[-1].size, kind == "time"))
        return group, (np.concatenate(blocks).astype(int), np.concatenate(lagged))

    def _with_wave_field(self, prep):
        """The run's model with its wave's incident field bound into the nonlinear wave-load elements (unchanged for
        the linear model and in calm water; :func:`fpvjax.model.bind_wave_field`)."""
        from ..model import bind_wave_field

        if prep.wave is None:
            return prep.model
        try:
            return bind_wave_field(prep.model, prep.wave, self._db, self.array, prep.duration + 1.0)
        except ValueError as err:
            raise CalibrationError(f"run {prep.label!r}: {err}") from None

    def _spectral(self, preps, chans, W):
        """Spectral-loss configuration of one stream: (n_window, nperseg, n_bins, rate), ends, measured spectra, weights."""
        ends, n_win, rate = [], None, None
        for p in preps:
            row = []
            for c in chans:
                idx = np.flatnonzero(p.mask[c])
                dt = np.diff(p.t[c][idx[0]: idx[-1] + 1])
                if idx.size != idx[-1] - idx[0] + 1 or np.ptp(dt) > 1e-6 * dt.mean():
                    raise CalibrationError(f"run {p.label!r}: the spectral loss needs channel {c!r} uniformly sampled without "
                                           "gaps in the window. Suggested solution: use loss='time', or narrow the window.")
                row.append(int(idx[-1] + 1))
                n_win = idx.size if n_win is None else min(n_win, idx.size)
                rate = 1.0 / float(dt.mean())
            ends.append(row)
        nperseg = max(16, n_win // 4)
        n_bins = max(1, min(nperseg // 2, int(self.max_frequency * nperseg / rate)))
        ref = [[np.asarray(welch_amplitude(jnp.asarray(p.y[c][e - n_win: e]), nperseg, n_bins, rate)) for c, e in zip(chans, row)]
               for p, row in zip(preps, ends)]
        sa = [[math.sqrt(p.weight[c] / (n_bins * W)) / p.scale[c] for c in chans] for p in preps]
        return (int(n_win), int(nperseg), int(n_bins), float(rate)), np.asarray(ends), np.asarray(ref), np.asarray(sa)

    # ------------------------------------------------------------------ vector <-> values
    @property
    def n_runs(self) -> int:
        return len(self.preps)

    def split(self, x):
        x = np.asarray(x, dtype=float)
        p = len(self.parameters)
        taus = x[p:] * TIME_OFFSET_SCALE if self.fit_time_offset else np.zeros(self.n_runs)
        return x[:p], taus

    def values(self, x) -> dict:
        """{name: physical value [SI]} at ``x``."""
        u, _ = self.split(x)
        return {p.name: float(p.to_physical(u[k])) for k, p in enumerate(self.parameters)}

    def time_offsets(self, x) -> dict:
        """{run label: fitted time offset [s]} at ``x``."""
        return dict(zip(self.labels, (float(v) for v in self.split(x)[1])))

    def derivatives(self, x) -> np.ndarray:
        """d(physical)/dx per entry of ``x`` (delta method for standard errors)."""
        u, _ = self.split(x)
        d = [p.derivative(float(u[k])) for k, p in enumerate(self.parameters)]
        return np.array(d + ([TIME_OFFSET_SCALE] * self.n_runs if self.fit_time_offset else []))

    # ------------------------------------------------------------------ evaluations
    def _each(self, fn, x, *args):
        u, taus = self.split(x)
        u = jnp.asarray(u)
        outs = []
        for group, runs in zip(self.groups, self.group_runs):
            outs.append(jax.block_until_ready(fn(u, jnp.asarray(taus[list(runs)]), group, *args)))
        return outs

    @staticmethod
    def _ok(result, *arrays) -> bool:
        from ..sim import check_result, SimulationError

        try:
            check_result(result)
        except SimulationError:
            return False
        return all(bool(np.all(np.isfinite(np.asarray(a)))) for a in arrays)

    def _predictions(self, outs, index: int) -> dict:
        pred = {}
        for out, runs, group in zip(outs, self.group_runs, self.groups):
            for j, k in enumerate(runs):
                entry = pred.setdefault(self.labels[k], {})
                for s, idx in enumerate(group.streams):
                    values = np.asarray(out[index][s][j])
                    for ci, c in enumerate(idx):
                        name = group.channels[c]
                        entry[name] = (self.preps[k].t[name], values[ci])
        return pred

    def forward(self, x, *, count: bool = True):
        """(residual vector, predictions {run: {channel: (t, x)}}, ok) at ``x`` (ok False: a failed or non-finite solve)."""
        return self._forward(x, count, self._profile(False))[1:]

    def jacobian(self, x, *, count: bool = True):
        """(residuals, Jacobian (n, len(x)), predictions, ok) at ``x``."""
        return self._jacobian(x, count, self._profile(False))[1:]

    @property
    def can_profile(self) -> bool:
        """Whether the time offsets can be profiled out (fitted, and a time loss uses them)."""
        return self.fit_time_offset and any(kind == "time" for kind, _ in self.losses)

    def _profile(self, on: bool = True):
        # One compiled program for both kinds of evaluation: whether the offsets are profiled is a traced flag.
        return (self.max_time_offset, int(min(401, math.ceil(2.0 * self.max_time_offset / 1e-3) + 1)), jnp.asarray(on))

    def profiled_forward(self, x, *, count: bool = True):
        """(x with each run's best offset, residuals, predictions, ok) at the parameters of ``x``.

        Variable projection: the offsets in ``x`` are ignored; each run's offset is the one
        that minimises its time misfit for this simulation (a grid over
        +-``max_time_offset`` in 1 ms steps (at most 401 points), then Gauss-Newton on the
        interpolation; no extra solve).
        """
        return self._forward(x, count, self._profile())

    def profiled_jacobian(self, x, *, count: bool = True):
        """(x with the best offsets, residuals, full Jacobian (n, len(x)) there, predictions, ok)."""
        return self._jacobian(x, count, self._profile())

    def _with_offsets(self, x, outs, index):
        x = np.array(x, dtype=float)
        if self.fit_time_offset:
            p = len(self.parameters)
            for o, runs in zip(outs, self.group_runs):
                x[p + np.asarray(runs)] = np.asarray(o[index]) / TIME_OFFSET_SCALE
        return x

    def compile_forward_in_background(self, x) -> bool:
        """Compile the forward program (both kinds, :meth:`forward` and :meth:`profiled_forward`) on another core, beside
        the fit's first Jacobian (:class:`~._evaluations.AheadOfTime`); whether a compilation was started."""
        def calls():
            u, taus = self.split(x)
            u = jnp.asarray(u)
            return [(group_forward, (u, jnp.asarray(taus[list(runs)]), group, self._profile()))
                    for group, runs in zip(self.groups, self.group_runs)]

        return self._forward_program.start(calls)

    def _forward(self, x, count, profile):
        self._forward_program.ready()
        t0 = time.perf_counter()
        outs = self._each(group_forward, x, profile)
        if count:
            self.counters.forward.append(time.perf_counter() - t0)
        r = np.concatenate([np.asarray(o[0]) for o in outs])
        ok = all(self._ok(o[2], o[0]) for o in outs)
        return self._with_offsets(x, outs, 3), r, self._predictions(outs, 1), ok

    def _jacobian(self, x, count, profile):
        t0 = time.perf_counter()
        outs = self._each(group_jacobian, x, profile)
        if count:
            self.counters.jacobian.append(time.perf_counter() - t0)
        r = np.concatenate([np.asarray(o[0]) for o in outs])
        ju = np.concatenate([np.asarray(o[1]) for o in outs])
        ok = all(self._ok(o[4], o[0], o[1], o[2]) for o in outs)
        if self.fit_time_offset:
            jt = np.zeros((r.size, self.n_runs))
            row = 0
            for o, runs in zip(outs, self.group_runs):
                n = np.asarray(o[0]).size
                jt[row: row + n, list(runs)] = np.asarray(o[2]) * TIME_OFFSET_SCALE
                row += n
            ju = np.concatenate([ju, jt], axis=1)
        return self._with_offsets(x, outs, 5), r, ju, self._predictions(outs, 3), ok

    def batched_jacobian(self, xs):
        """(residuals (B, n), Jacobians (B, n, len(x)), ok (B,)) at the B vectors ``xs``, each group in one ``vmap`` solve.

        The offsets are those of each vector (no profiling); the batch compiles once per batch size.
        """
        xs = np.asarray(xs, dtype=float)
        us, taus = zip(*(self.split(x) for x in xs))
        us, taus = jnp.asarray(np.stack(us)), np.stack(taus)
        rs, jus, jts, oks = [], [], [], np.ones(len(xs), bool)
        for group, runs in zip(self.groups, self.group_runs):
            t = jnp.asarray(taus[:, list(runs)])
            out = jax.block_until_ready(_batched_group_jacobian(us, t, group))
            rs.append(np.asarray(out[0]))
            jus.append(np.asarray(out[1]))
            jt = np.zeros(out[0].shape + (self.n_runs,))
            jt[..., list(runs)] = np.asarray(out[2]) * TIME_OFFSET_SCALE
            jts.append(jt)
            for b in range(len(xs)):
                oks[b] &= self._ok(jax.tree.map(lambda v, b=b: v[b], out[4]), out[0][b], out[1][b])
        r, ju = np.concatenate(rs, axis=1), np.concatenate(jus, axis=1)
        jac = np.concatenate([ju, np.concatenate(jts, axis=1)], axis=2) if self.fit_time_offset else ju
        return r, jac, oks

    def value_and_gradient(self, x, *, count: bool = True):
        """(loss = sum of squared residuals, gradient d loss/dx, ok) by reverse mode."""
        t0 = time.perf_counter()
        outs = self._each(group_value_and_grad, x)
        if count:
            self.counters.gradient.append(time.perf_counter() - t0)
        value = float(sum(float(o[0]) for o in outs))
        gu = sum(np.asarray(o[1]) for o in outs)
        grad = [gu]
        if self.fit_time_offset:
            gt = np.zeros(self.n_runs)
            for o, runs in zip(outs, self.group_runs):
                gt[list(runs)] = np.asarray(o[2]) * TIME_OFFSET_SCALE
            grad.append(gt)
        ok = all(self._ok(o[3], o[0], o[1]) for o in outs)
        return value, np.concatenate(grad), ok

    def loss(self, x, *, count: bool = True) -> float:
        """Sum of squared residuals at ``x`` (inf where the simulation fails)."""
        r, _, ok = self.forward(x, count=count)
        return float(r @ r) if ok else math.inf

    def measure_costs(self, x) -> None:
        """Make sure each kind of evaluation used has a timing after its first (compiling) call."""
        kinds = [k for k in ("jacobian", "gradient") if getattr(self.counters, k)]
        need = ["forward"] * max(0, 2 - len(self.counters.forward)) + [k for k in kinds if len(getattr(self.counters, k)) < 2]
        for kind in need:
            t0 = time.perf_counter()
            {"forward": self.forward, "jacobian": self.jacobian, "gradient": self.value_and_gradient}[kind](x, count=False)
            getattr(self.counters, kind).append(time.perf_counter() - t0)
            self.counters.measurement += 1

    def simulations(self, n_forward: int, n_jacobian: int, n_gradient: int) -> float:
        """Forward-simulation equivalents (per run) of problem-level evaluations, at the measured costs."""
        cj, cg = self.counters.cost("jacobian"), self.counters.cost("gradient")
        if (n_jacobian and cj is None) or (n_gradient and cg is None):
            return math.nan  # not measured (measure_cost=False)
        return self.n_runs * (n_forward + (cj or 0.0) * n_jacobian + (cg or 0.0) * n_gradient)
