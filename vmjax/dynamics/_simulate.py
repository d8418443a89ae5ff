"""`simulate`: the host loop of jitted diffrax segments with T1s and wound collapse between them."""

from __future__ import annotations

import contextlib

import diffrax
import jax
import numpy as np

from .._domains import DOMAINS, ArgumentError, check, check_params, warn_if_long
from .._results import RESULTS, Outcome, SimulationError
from .._util import progress_bar
from ..mesh import MalformedNetworkError, Tissue
from ..physics import Params, check_per_cell, energy
from ..physics.internal import tension_settled
from ..topology import Network, Topology, TopologyError
from ..topology.internal import polygon_problem, remodel
from ._options import RunOptions, with_run_options
from ._outcome import OutcomeState, after_segment, check_folds, final_outcome
from ._result import ScheduleEntry, SimResult
from ._segment import SegmentConfig, segment
from ._stiffness import stiffness_bounds, stiffness_check
from ._watch import MAX_REFINEMENTS, WatchedEuler, refined, watch_exceeded


@with_run_options("simulate")
def simulate(
    tissue: Tissue,
    params: Params,
    t_max: float = DOMAINS["t_max"].default,
    *,
    save_ts=None,
    snapshot_times=(),
    stop_on_outcome: bool = True,
    max_segments: int = 10_000,
    progress: bool = False,
    **options,
) -> SimResult:
    """Simulate the overdamped vertex model `dr/dt = -dF/dr` (Eq. 4) from `tissue` to `t_max`.

    The vertex positions are integrated by diffrax in jitted segments on fixed-capacity padded
    arrays. A segment stops when an edge that may undergo a T1 becomes shorter than `l_min`, when
    the wound closes or opens, or at `t_max`; the host then performs the T1 (the edge is replaced
    by a perpendicular one of length `l_new` centred at its midpoint) or, when the wound is a
    triangle with an edge below `l_min`, collapses it into one vertex (T2-like), and integration
    resumes with a fresh solver state (the vector field is discontinuous across a T1). Topology
    changes alter values in arrays of fixed shape and never recompile.

    Outcome (`docs/model.md` sections 3-4): *closed* when the wound measure (area by default)
    falls below `closure_ratio` times its initial value or the wound collapses; *open* when it
    rises above `open_ratio` times its initial value, or ends above its initial value at
    `t_max`; *partial* otherwise; *none* for a tissue without a wound. The closure time is the
    root of `measure(t) - closure_ratio * measure(0)` located by bisection (optimistix) on the
    solver's dense interpolant, not a segment or save-grid time.

    **Arguments:**

    - `tissue`: the network (`vmjax.make_wound(...)` for a wounded one).
    - `params`: `vmjax.Params(gamma, p0, lambda_w)`; per-cell arrays allowed.
    - `t_max`: final time, in units of tau_mu (> 0).
    - `save_ts`: times at which to record the series (an increasing array in [0, t_max]);
      default the grid `0, save_every, ...`. Its length is padded to a power of two, so runs
      with different numbers of records share one compilation.
    - `snapshot_times`: times at which to keep a full `Tissue` snapshot (positions and topology).
    - `stop_on_outcome`: stop the run once closed or opened (default True, as in the paper).
    - `max_segments`: limit on the number of segments (topology changes) in one run.
    - `progress`: show a progress bar over simulated time (when stderr is a terminal).

    The run's options (`vmjax._domains.DOMAINS`, `docs/simulate.md`, shared with `vmjax.sweep`):

    {run_options}

    `solver` also takes a diffrax solver or a `(solver, stepsize_controller)` pair; `rtol` and
    `atol` apply to adaptive solvers (looser ones miss closures, see `docs/simulate.md`), `dt`
    to `"euler"`; `max_steps` counts every solver step of the run.

    **Returns:** a `SimResult`.

    **Raises:** `vmjax.ArgumentError` (a `ValueError`) for invalid arguments (non-positive
    t_max, bad ratios, per-cell arrays of the wrong length, ...). Solver failures do not raise:
    they give `outcome == Outcome.failed` with a `status` saying what happened.
    """
    if not isinstance(tissue, Tissue):
        raise ArgumentError("tissue", type(tissue).__name__, "must be a vmjax.Tissue")
    if not isinstance(params, Params):
        raise ArgumentError("params", type(params).__name__, "must be a vmjax.Params")
    opts = RunOptions.create("simulate", t_max=t_max, **options)
    check_per_cell(params, tissue.n_cells)
    grid = opts.save_grid(10_000_000) if save_ts is None else _check_save_ts(save_ts, opts.t_max)
    snap = np.asarray(sorted(snapshot_times), dtype=np.float64).reshape(-1)
    if snap.size and (snap[0] < 0 or snap[-1] > opts.t_max):
        raise ArgumentError("snapshot_times", ArgumentError.NO_VALUE, "must lie in [0, t_max]")
    check_params(params, opts.allow_unphysical)
    max_segments = check("max_segments", max_segments)
    warn_if_long(opts.expected_steps() * opts.step_cost(tissue.n_vertices), "this run")
    # Euler's accuracy watch (`vmjax.dynamics._watch`): a run whose step was too coarse starts
    # again with half the step.
    for refinement in range(MAX_REFINEMENTS + 1):
        run = _Run(tissue, params, opts, grid, snap, bool(stop_on_outcome), max_segments)
        run.may_refine = refinement < MAX_REFINEMENTS
        run.initial_remodel()
        run.precheck()
        bar = progress_bar(progress, total=opts.t_max, unit="tau", desc="simulate", leave=False)
        try:
            while not run.done:
                t_start = run.t
                out = run.integrate()
                run.record(out)
                run.act(out)
                bar.update(max(0.0, run.t - t_start))
        finally:
            bar.close()
        if not run.refine:
            break
        opts = refined(opts)
    return run.finish()


def _bucket(n: int) -> int:
    """The padded length of `n` saved times: a power of two, at least 16 (runs whose numbers
    of records fall in one bucket share a compilation)."""
    return max(16, 1 << int(np.ceil(np.log2(max(n, 1)))))


def _check_save_ts(save_ts, t_max) -> np.ndarray:
    grid = np.asarray(save_ts, dtype=np.float64).reshape(-1)
    bad = grid.size == 0 or not np.all(np.isfinite(grid))
    if bad or np.any(np.diff(grid) <= 0) or grid[0] < 0 or grid[-1] > t_max:
        raise ArgumentError(
            "save_ts",
            ArgumentError.NO_VALUE,
            f"must be a non-empty increasing array of finite times in [0, t_max = {t_max:g}]",
        )
    return grid


class _Run:
    """The host state of one `simulate` run, advanced segment by segment."""

    def __init__(self, tissue, params, opts: RunOptions, grid, snap, stop_on_outcome, max_seg):
        self.tissue, self.params, self.opts = tissue, params, opts
        self.grid, self.snap = grid, snap
        self.stop_on_outcome, self.max_segments = stop_on_outcome, max_seg
        np_dtype = opts.np_dtype
        # float32 runs trace and run with x64 off, so that diffrax's internals (times, event
        # root finding) are float32 too rather than silently promoting the state back to
        # float64.
        self.precision = (
            jax.enable_x64(False) if opts.dtype == "float32" else contextlib.nullcontext()
        )
        self.net = Network(tissue)
        self.x = np.array(tissue.vertices, dtype=np.float64)
        self.pinned = np.array(tissue.fixed, dtype=bool)
        self.x_fixed = self.x[self.pinned].copy()
        watch = tissue.has_wound
        self.m0 = (tissue.wound_area(), tissue.wound_perimeter())[opts.k_measure] if watch else 1.0
        euler = opts.fixed_step and isinstance(opts.solver, diffrax.Euler)
        self.cfg = SegmentConfig(
            solver=WatchedEuler() if euler else opts.solver,  # Euler with its accuracy watch
            controller=opts.controller,
            dt0=opts.dt,
            max_steps=opts.max_steps,
            measure=opts.measure,
            use_t1=opts.t1,
            watch_wound=bool(watch),
            n_snapshots=_bucket(snap.size) if snap.size else 0,
            watch_folds=opts.watch_folds,
        )
        self.jparams = params.astype(np_dtype)
        # numpy inputs: the jitted call transfers them itself (fewer host dispatches per
        # segment). The save grid is padded to a power of two (with t_max) so that runs of
        # different lengths share one compilation; the padding is dropped on the host.
        n_pad = _bucket(len(grid))
        self.j_ts = np.full(n_pad, opts.t_max, dtype=np_dtype)
        self.j_ts[: len(grid)] = grid
        # Snapshot times padded to a bucket too (with t_max; the padding is never kept).
        self.j_snap = np.full(max(1, self.cfg.n_snapshots), opts.t_max, dtype=np_dtype)
        self.j_snap[: snap.size] = snap
        self.j_lmin = np.asarray(opts.l_min, dtype=np_dtype)
        self.j_tmax = np.asarray(opts.t_max, dtype=np_dtype)
        # Event levels; once crossed (with stop_on_outcome=False) a level is moved to +-inf.
        self.st = OutcomeState(
            close_level=opts.closure_ratio * self.m0,
            open_level=opts.open_ratio * self.m0,
            watch=watch,
            open_from=tension_settled(params.lambda_w),
        )
        self.j_open_from = np.asarray(self.st.open_from, dtype=np_dtype)
        self.rec_t: list = []
        self.rec_obs: list = []
        self.rec_sides: list = []
        self.rec_nt1: list = []
        self.snapshots: list[tuple[float, Tissue]] = []
        self.events: list[tuple[float, str, tuple]] = []
        self.schedule: list[ScheduleEntry] = []
        self.t, self.n_steps = 0.0, 0
        self.first = True  # no record kept yet (t = 0 still to be recorded)
        self.ops: list[tuple] = []  # the topology changes after the last segment
        self.obs_end = None
        self.done = False
        # The accuracy watch: the largest local error estimate of a step so far; whether this
        # run may start again with half the step (`refine`) when it exceeds the tolerance.
        self.watch, self.may_refine, self.refine = 0.0, False, False

    @property
    def n_t1(self) -> int:
        return sum(1 for e in self.events if e[1] == "t1")

    def initial_remodel(self) -> None:
        """Exchange the edges already below l_min at t = 0 (common in raw Voronoi networks),
        which would never cross the threshold, as a zero-length segment of the schedule; then
        start the fold watch (every face's star margin positive)."""
        self._remodel_at_start()
        if self.opts.watch_folds:
            problems, _ = self.net.fold_check(self.x)
            if problems:
                f, problem = problems[0]
                if self.opts.invalid_tissue == "continue":  # go on; the status says so
                    detail = f"(initial network: {self.net.face_name(f)} {problem})"
                    self.st.note(RESULTS.invalid_tissue, detail)
                    return
                raise MalformedNetworkError(
                    f"the initial network is invalid: {self.net.face_name(f)} is {problem} "
                    "(invalid_tissue='continue' runs it all the same)"
                )

    def precheck(self) -> None:
        """Fail fast where the stiffness at t = 0 says the run cannot succeed
        (`vmjax.dynamics._stiffness`): an unstable fixed step is an argument error, a step
        budget too small for an adaptive solver a failed run."""
        if not (self.opts.fixed_step or self.opts.allow_unphysical):
            return  # adaptive steps within the physical ranges: bounded, nothing to tell
        found = stiffness_check(
            stiffness_bounds(self.net.to_tissue(self.x)), self.params, self.opts
        )
        if found is None:
            return
        kind, text = found
        if kind == "dt":
            raise ArgumentError("dt", self.opts.dt, text, "use a smaller dt or an adaptive solver")
        self.st.fail(RESULTS.stiff, text)
        self.done = True

    def _remodel_at_start(self) -> None:
        if not self.opts.t1:
            return
        arrays0, pre_ops = self.net.arrays(self.opts.np_dtype), []
        try:
            remodel(self.net, self.x, self.opts.l_min, self.opts.l_new, 0.0, self.events, pre_ops)
        except TopologyError as e:
            raise MalformedNetworkError(f"the initial network cannot be remodelled: {e}") from None
        if pre_ops:
            entry = ScheduleEntry(0.0, 0.0, dict(arrays0), tuple(self.tissue.wound), tuple(pre_ops))
            self.schedule.append(entry)
            if pre_ops[-1][0] == "collapse":
                raise MalformedNetworkError("the wound is a triangle shorter than l_min at t = 0")

    def integrate(self) -> dict:
        """Run one jitted segment from the current state; returns its outputs on the host."""
        np_dtype = self.opts.np_dtype
        arrays = self.net.arrays(np_dtype)
        with self.precision:
            out = segment(
                self.cfg,
                np.ascontiguousarray(self.x.T, dtype=np_dtype),
                np.asarray(self.t, dtype=np_dtype),
                self.j_tmax,
                Topology.from_arrays(arrays, self.net.n_cells),
                self.jparams,
                np.asarray(self.st.close_level, dtype=np_dtype),
                np.asarray(self.st.open_level, dtype=np_dtype),
                np.asarray(self.m0, dtype=np_dtype),
                self.j_lmin,
                self.j_ts,
                self.j_snap,
                # when a tension profile settles: the open stop is armed then (-inf: constant)
                self.j_open_from,
            )
            out = jax.device_get(out)
        out["t_end"] = float(out["t_end"])
        y = np.array(out["y"], dtype=np.float64).T.copy()
        # Dense interpolation at an event time rounds fixed positions by an ulp: pin them.
        y[self.pinned] = self.x_fixed
        out["y"] = y
        out["arrays"] = arrays
        out["wound"] = tuple(self.net.wound)
        return out

    def record(self, out: dict) -> None:
        """Keep the segment's saved observables and snapshots that lie in `[t, t_end]`."""
        grid, t, t_end = self.grid, self.t, out["t_end"]
        obs = np.asarray(out["obs"], dtype=np.float64)[: len(grid)]
        keep = (grid >= t) if self.first else (grid > t)
        keep &= grid <= t_end + 1e-12 * max(1.0, t_end)
        keep &= np.all(np.isfinite(obs), axis=1)
        n = int(keep.sum())
        self.rec_t.extend(grid[keep])
        self.rec_obs.extend(obs[keep])
        self.rec_sides.extend([len(out["wound"])] * n)
        self.rec_nt1.extend([self.n_t1] * n)
        if self.snap.size:
            sn = np.asarray(out["snaps"], dtype=np.float64)
            sel = ((self.snap >= t) if self.first else (self.snap > t)) & (self.snap <= t_end)
            for ts_, xs in zip(self.snap[sel], sn[: self.snap.size][sel]):
                self.snapshots.append((float(ts_), self.net.to_tissue(xs.T)))
                self._check_unwatched(xs.T, float(ts_))
        # A zero-length first segment (a T1 due at t = 0) saves nothing: keep t = 0 for the next.
        self.first = self.first and not t_end > t
        self.obs_end = np.asarray(out["obs_end"], dtype=np.float64)
        self.n_steps += int(out["n_steps"])

    def _check_unwatched(self, x, t: float) -> None:
        """A snapshot between checks: the watched faces are valid there (their margins stayed
        positive); the few unwatched ones are checked exactly."""
        if not self.opts.watch_folds or not self.net.unwatched:
            return
        for f in sorted(self.net.unwatched):
            problem = polygon_problem(self.net.outline(x, f, local=True))
            if problem is not None and self.st.ok:
                detail = f"({self.net.face_name(f)} {problem} at t = {t:.6g})"
                if self.opts.invalid_tissue == "fail":
                    self.st.fail(RESULTS.invalid_tissue, detail)
                else:
                    self.st.note(RESULTS.invalid_tissue, detail)

    def act(self, out: dict) -> None:
        """Act on what stopped the segment (failure, outcome, T1s) and decide whether to go on."""
        st, opts = self.st, self.opts
        self.watch = max(self.watch, float(out["watch"]))
        if watch_exceeded(self.watch, opts.l_min):
            if self.may_refine:  # this run is dropped: `simulate` starts again, dt halved
                self.refine = self.done = True
                return
            st.note(RESULTS.coarse_step, f"(dt = {opts.dt:g})")
        t_seg0, t_end, y = self.t, out["t_end"], out["y"]
        self.t, self.x, self.ops = t_end, y, []
        entry = (t_seg0, t_end, dict(out["arrays"]), out["wound"])
        if not np.all(np.isfinite(y[self.net.used_vertices(len(y))])):
            st.fail(RESULTS.diverged)
        elif not bool(out["ok"]):
            st.fail(out["result"])
        if st.outcome == Outcome.failed:
            self.schedule.append(ScheduleEntry(*entry, ()))
            self.done = True
            return
        mask = np.asarray(out["mask"])
        after_segment(
            st,
            self.net,
            self.x,
            mask,
            t_end,
            opts.l_min,
            opts.l_new,
            self.events,
            self.ops,
            opts.k_measure,
            self.stop_on_outcome,
        )
        self.schedule.append(ScheduleEntry(*entry, tuple(self.ops)))
        if opts.watch_folds and st.outcome != Outcome.failed:
            check_folds(st, self.net, self.x, t_end, opts.invalid_tissue)
        if st.outcome is not None and (self.stop_on_outcome or st.outcome == Outcome.failed):
            self.done = True
        elif t_end >= opts.t_max * (1 - 1e-12):
            self.done = True
        elif self.n_steps > opts.max_steps:  # the run's budget (a segment's is the same)
            st.fail(RESULTS.step_limit, f"(more than max_steps = {opts.max_steps} solver steps)")
            self.done = True
        elif len(self.schedule) >= self.max_segments:
            st.fail(RESULTS.segment_limit, f"(more than max_segments = {self.max_segments})")
            self.done = True

    def _final_record(self, final: Tissue) -> None:
        """Record the final state at the exact stopping time; after a topology change at that
        time it replaces a save point that holds the state before the change."""
        t = self.t
        recs = (self.rec_t, self.rec_obs, self.rec_sides, self.rec_nt1)
        if self.ops and self.rec_t and self.rec_t[-1] >= t - 1e-12:
            for rec in recs:
                rec.pop()
        if not self.rec_t or self.rec_t[-1] < t - 1e-12:
            obs_end = self.obs_end
            if self.ops or obs_end is None:  # a topology change after the last observation
                e_end = (
                    float(energy(self.x, final, self.params))
                    if self.st.outcome != Outcome.failed
                    else np.nan
                )
                obs_end = np.array([final.wound_area(), final.wound_perimeter(), e_end])
            self.rec_t.append(t)
            self.rec_obs.append(obs_end)
            self.rec_sides.append(len(self.net.wound))
            self.rec_nt1.append(self.n_t1)

    def finish(self) -> SimResult:
        opts, tissue = self.opts, self.tissue
        final = self.net.to_tissue(self.x)
        self._final_record(final)
        obs = np.array(self.rec_obs).reshape(-1, 3)
        outcome, closure_time = final_outcome(
            self.st, obs[-1, opts.k_measure] / self.m0, self.t, opts.closure_ratio
        )
        config = dict(
            opts.config(),
            n_cells=tissue.n_cells,
            n_wound_cells=tissue.n_wound_cells,
            wound_capacity=int(self.net.capacity.wound),
        )
        return SimResult(
            t=np.array(self.rec_t, dtype=np.float64),
            wound_area=obs[:, 0].copy(),
            wound_perimeter=obs[:, 1].copy(),
            wound_sides=np.array(self.rec_sides, dtype=np.int64),
            energy=obs[:, 2].copy(),
            n_t1=np.array(self.rec_nt1, dtype=np.int64),
            outcome=outcome,
            closure_time=None if closure_time is None else float(closure_time),
            t_final=float(self.t),
            status=self.st.status,
            result=self.st.result,
            initial=tissue,
            final=final,
            snapshots=tuple(self.snapshots),
            t1_events=tuple(self.events),
            schedule=tuple(self.schedule),
            params=self.params,
            config=config,
            solver=(opts.solver, opts.controller),
            n_steps=int(self.n_steps),
        )


def relax(tissue: Tissue, params: Params, t_relax: float, **kwargs) -> Tissue:
    """Relax a network (usually before wounding) by integrating it for `t_relax` tau_mu.

    The reference protocol relaxes the intact tissue for 50 Euler steps of 0.05 tau_mu
    (t_relax = 2.5) before removing the wound cells. Keyword arguments go to `simulate`.

    **Returns:** the relaxed `Tissue` (same topology unless T1s occurred).

    **Raises:** `ValueError` for invalid arguments; `vmjax.SimulationError` (a `RuntimeError`)
    if the relaxation fails.
    """
    res = simulate(tissue, params, t_relax, stop_on_outcome=False, **kwargs)
    if res.outcome == Outcome.failed:
        raise SimulationError(
            f"relaxation failed: {res.status}; an irregular network whose cells fold while it "
            "relaxes may do better with more Lloyd iterations, another seed or no relaxation"
        )
    return res.final
