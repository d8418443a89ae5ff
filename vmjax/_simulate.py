"""`simulate`: the host loop of jitted diffrax segments with T1s and wound collapse between them."""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from typing import Any, Literal

import diffrax
import equinox as eqx
import jax
import numpy as np

from . import _dynamics
from ._dynamics import SegmentConfig
from ._params import Params, check_per_cell
from ._topology import make_topology
from .mesh._tissue import Tissue
from .remodel._network import Network, TopologyError

__all__ = ["simulate", "SimResult", "ScheduleEntry", "relax", "default_solver", "REFERENCE"]

#: Reference-protocol T1 threshold: 0.05 r0 with r0 = sqrt(A0 / pi) (MODEL.md section 7).
L_MIN_REFERENCE = 0.05 / math.sqrt(math.pi)
#: Reference-protocol new-edge length: sqrt(3) times the threshold.
L_NEW_REFERENCE = math.sqrt(3.0) * L_MIN_REFERENCE

_RESULT_OK = (int(diffrax.RESULTS.successful._value), int(diffrax.RESULTS.event_occurred._value))


def default_solver(rtol: float = 1e-5, atol: float = 1e-7):
    """vmjax's default integrator: Bogacki-Shampine 3(2) with a PI step-size controller.

    The dynamics are mildly stiff only where an edge is short (the perimeter term's curvature
    grows like 1/l), and smooth elsewhere; an adaptive third-order method takes large steps in the
    smooth phases and shrinks them to the stability limit near T1s. See `benchmarks/README.md`
    for the measurements behind this choice (accuracy of the closure time and cost against a
    fixed-step Euler).
    """
    # PI coefficients (0.3, 0.4) halve the rejected steps against the plain I controller here.
    return diffrax.Bosh3(), diffrax.PIDController(rtol=rtol, atol=atol, pcoeff=0.3, icoeff=0.4)


@dataclass(frozen=True)
class ScheduleEntry:
    """One segment of a run: integrate `[t0, t1]` on `topology`, then apply `ops` in order.

    Each op is `("t1", u, v, l_new)` (vertex `u` goes to the side of the face that traversed
    `u -> v`) or `("collapse", keep, r1, r2)`. `wound` is the wound polygon during the segment.
    """

    t0: float
    t1: float
    topology: dict
    wound: tuple
    ops: tuple


class SimResult(eqx.Module):
    """Outcome and time series of one simulation (returned by `simulate`).

    **Fields:**

    - `t`: `(n,)` times of the records, in units of tau_mu (the save grid, then the final time).
    - `wound_area`, `wound_perimeter`: wound area (units of mean A0) and perimeter (units of
      sqrt(mean A0)) at `t`.
    - `wound_sides`: number of sides of the wound at `t` (0 once collapsed).
    - `energy`: total free energy at `t`.
    - `n_t1`: cumulative number of T1s at `t`.
    - `outcome`: `"closed"`, `"partial"`, `"open"` or `"failed"`.
    - `closure_time`: the interpolated closure time (tau_mu), or `None` if the wound never closed.
    - `t_final`: the time the run stopped (closure, opening, t_max or failure).
    - `status`: `"ok"` or a message saying what failed (NaN, step limit, topology).
    - `initial`, `final`: the `Tissue` at the start and at `t_final`.
    - `snapshots`: tuple of `(time, Tissue)` at the requested snapshot times.
    - `t1_events`: tuple of `(time, kind, vertices)`, kind `"t1"` or `"collapse"`.
    - `schedule`: tuple of `ScheduleEntry`, the segments and topology changes of the run, used by
      `vmjax.replay` to differentiate the run.
    - `params`, `config`: what was simulated (config: a JSON-able dict of the options).
    - `solver`: the `(solver, step-size controller)` pair used (`replay` uses the same).
    - `n_steps`: total number of accepted solver steps.
    """

    t: np.ndarray
    wound_area: np.ndarray
    wound_perimeter: np.ndarray
    wound_sides: np.ndarray
    energy: np.ndarray
    n_t1: np.ndarray
    outcome: str
    closure_time: float | None
    t_final: float
    status: str
    initial: Tissue
    final: Tissue
    snapshots: tuple
    t1_events: tuple
    schedule: tuple
    params: Params
    config: dict
    solver: tuple
    n_steps: int

    def summary(self) -> dict[str, Any]:
        """JSON-able summary: parameters, outcome, closure_time, series, n_t1 and options."""

        def clean(a):
            return [None if not np.isfinite(v) else float(v) for v in np.asarray(a, float)]

        return {
            "parameters": self.params.as_dict(),
            "outcome": self.outcome,
            "closure_time": self.closure_time,
            "t_final": self.t_final,
            "status": self.status,
            "n_t1": int(self.n_t1[-1]) if len(self.n_t1) else 0,
            "n_steps": self.n_steps,
            "t": clean(self.t),
            "wound_perimeter": clean(self.wound_perimeter),
            "wound_area": clean(self.wound_area),
            "wound_sides": [int(v) for v in self.wound_sides],
            "energy": clean(self.energy),
            "config": self.config,
        }


def _wound_index(wound, w_cap):
    w = list(wound)
    if not w:
        return np.zeros(w_cap, dtype=np.int32)
    if len(w) > w_cap:
        raise ValueError("wound capacity exceeded")
    return np.array(w + [w[0]] * (w_cap - len(w)), dtype=np.int32)


def default_tolerances(dtype: str, rtol=None, atol=None) -> tuple[float, float]:
    """`(rtol, atol)`: the given ones, else 1e-5, 1e-7 in float64 and 1e-4, 1e-6 in float32
    (whose resolution, 1.2e-7, the float64 defaults would be below)."""
    f32 = dtype == "float32"
    return (
        (1e-4 if f32 else 1e-5) if rtol is None else float(rtol),
        (1e-6 if f32 else 1e-7) if atol is None else float(atol),
    )


def _make_solver(solver, rtol, atol, dt):
    if solver is None or solver == "bosh3":
        return default_solver(rtol, atol)
    if solver == "tsit5":
        return diffrax.Tsit5(), diffrax.PIDController(rtol=rtol, atol=atol, pcoeff=0.3, icoeff=0.4)
    if solver == "euler":
        return diffrax.Euler(), diffrax.ConstantStepSize()
    if isinstance(solver, tuple) and len(solver) == 2:
        return solver
    if isinstance(solver, diffrax.AbstractSolver):
        if isinstance(solver, diffrax.Euler):
            return solver, diffrax.ConstantStepSize()
        return solver, diffrax.PIDController(rtol=rtol, atol=atol)
    raise ValueError(
        f"unknown solver {solver!r}: use 'bosh3' (default), 'tsit5', 'euler', a diffrax solver "
        "or a (solver, step-size controller) pair"
    )


def _check_positive(name, v, allow_zero=False):
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {v!r}") from None
    if not math.isfinite(f) or f < 0 or (f == 0 and not allow_zero):
        raise ValueError(f"{name} must be a finite number {'>=' if allow_zero else '>'} 0, got {v}")
    return f


def simulate(
    tissue: Tissue,
    params: Params,
    t_max: float = 10.0,
    *,
    t1: bool = True,
    l_min: float = L_MIN_REFERENCE,
    l_new: float = L_NEW_REFERENCE,
    solver: Any = None,
    rtol: float | None = None,
    atol: float | None = None,
    dt: float = 0.01,
    save_every: float = 0.1,
    save_ts=None,
    snapshot_times=(),
    closure_ratio: float = 1.0 / 64.0,
    open_ratio: float = 2.0,
    measure: Literal["area", "perimeter"] = "area",
    stop_on_outcome: bool = True,
    max_steps: int = 200_000,
    max_segments: int = 10_000,
    dtype: Literal["float64", "float32"] = "float64",
    progress: bool = False,
) -> SimResult:
    """Simulate the overdamped vertex model `dr/dt = -dF/dr` (Eq. 4) from `tissue` to `t_max`.

    The vertex positions are integrated by diffrax in jitted segments on fixed-capacity padded
    arrays. A segment stops when an edge that may undergo a T1 becomes shorter than `l_min`, when
    the wound closes or opens, or at `t_max`; the host then performs the T1 (the edge is replaced
    by a perpendicular one of length `l_new` centred at its midpoint) or, when the wound is a
    triangle with an edge below `l_min`, collapses it into one vertex (T2-like), and integration
    resumes with a fresh solver state (the vector field is discontinuous across a T1). Topology
    changes alter values in arrays of fixed shape and never recompile.

    Outcome (MODEL.md sections 3-4): *closed* when the wound measure (area by default) falls below
    `closure_ratio` times its initial value or the wound collapses; *open* when it rises above
    `open_ratio` times its initial value, or ends above its initial value at `t_max`; *partial*
    otherwise. The closure time is the root of `measure(t) - closure_ratio * measure(0)` found on
    the solver's dense interpolant (optimistix Newton), not a segment or save-grid time.

    **Arguments:**

    - `tissue`: the network (`vmjax.make_wound(...)` for a wounded one).
    - `params`: `vmjax.Params(gamma, p0, lambda_w)`; per-cell arrays allowed.
    - `t_max`: final time, in units of tau_mu (> 0).
    - `t1`: perform T1 transitions (and the final collapse of the wound); default True.
    - `l_min`: T1 threshold length (units of sqrt(A0)); default 0.05 / sqrt(pi) = 0.0282, the
      reference protocol's 0.05 r0 with r0 = sqrt(A0 / pi).
    - `l_new`: length of the new edge after a T1; default sqrt(3) l_min = 0.0489.
    - `solver`: `None`/`"bosh3"` (default, adaptive Bogacki-Shampine 3(2) with PI control),
      `"tsit5"`, `"euler"` (explicit Euler with the fixed step `dt`), a diffrax solver, or a
      `(solver, stepsize_controller)` pair.
    - `rtol`, `atol`: tolerances of the adaptive step-size control (default 1e-5, 1e-7 in
      float64, 1e-4, 1e-6 in float32; looser ones miss closures, see `docs/simulate.md`).
    - `dt`: fixed step of `"euler"` (and the first step of adaptive solvers is chosen by diffrax).
    - `save_every`: spacing of the recorded time series (default 0.1 tau_mu); ignored if
      `save_ts` (an increasing array of times in [0, t_max]) is given.
    - `snapshot_times`: times at which to keep a full `Tissue` snapshot (positions and topology).
    - `closure_ratio`, `open_ratio`: outcome thresholds relative to the initial measure (1/64, 2).
    - `measure`: `"area"` (default) or `"perimeter"` of the wound for the outcome rules.
    - `stop_on_outcome`: stop the run once closed or opened (default True, as in the paper).
    - `max_steps`: step limit per segment; a run that hits it is recorded as failed.
    - `max_segments`: limit on the number of segments (topology changes) in one run.
    - `dtype`: `"float64"` (default) or `"float32"` (faster on GPUs, less accurate).
    - `progress`: show a progress bar over simulated time.

    **Returns:** a `SimResult`.

    **Raises:** `ValueError` for invalid arguments (non-positive t_max, bad ratios, per-cell
    arrays of the wrong length, ...). Solver failures do not raise: they give
    `outcome == "failed"` with a `status` saying what happened.
    """
    if not isinstance(tissue, Tissue):
        raise ValueError(f"tissue must be a vmjax.Tissue, got {type(tissue).__name__}")
    if not isinstance(params, Params):
        raise ValueError(f"params must be a vmjax.Params, got {type(params).__name__}")
    t_max = _check_positive("t_max", t_max)
    l_min = _check_positive("l_min", l_min)
    l_new = _check_positive("l_new", l_new)
    if t1 and l_new <= l_min:
        raise ValueError(f"l_new ({l_new}) must exceed l_min ({l_min}), or T1s would repeat")
    closure_ratio = _check_positive("closure_ratio", closure_ratio, allow_zero=True)
    open_ratio = _check_positive("open_ratio", open_ratio)
    if not closure_ratio < 1.0 < open_ratio:
        raise ValueError(
            f"need closure_ratio < 1 < open_ratio, got {closure_ratio} and {open_ratio}"
        )
    if measure not in ("area", "perimeter"):
        raise ValueError(f"measure must be 'area' or 'perimeter', got {measure!r}")
    if dtype not in ("float64", "float32"):
        raise ValueError(f"dtype must be 'float64' or 'float32', got {dtype!r}")
    check_per_cell(params, tissue.n_cells)
    np_dtype = np.float64 if dtype == "float64" else np.float32
    # float32 runs trace and run with x64 off, so that diffrax's internals (times, event root
    # finding) are float32 too rather than silently promoting the state back to float64.
    precision = jax.enable_x64(False) if dtype == "float32" else contextlib.nullcontext()
    rtol, atol = default_tolerances(dtype, rtol, atol)
    solver_obj, controller = _make_solver(solver, rtol, atol, dt)
    fixed_step = isinstance(controller, diffrax.ConstantStepSize)
    if fixed_step:
        dt = _check_positive("dt", dt)
    if save_ts is None:
        save_every = _check_positive("save_every", save_every)
        n = int(math.floor(t_max / save_every + 1e-9))
        if n > 10_000_000:
            raise ValueError(f"save_every = {save_every} gives {n} records; use a coarser grid")
        grid = np.arange(n + 1) * save_every
    else:
        grid = np.asarray(save_ts, dtype=np.float64).reshape(-1)
        if grid.size == 0 or np.any(np.diff(grid) <= 0) or grid[0] < 0 or grid[-1] > t_max:
            raise ValueError("save_ts must be a non-empty increasing array of times in [0, t_max]")
    snap = np.asarray(sorted(snapshot_times), dtype=np.float64).reshape(-1)
    if snap.size and (snap[0] < 0 or snap[-1] > t_max):
        raise ValueError("snapshot_times must lie in [0, t_max]")

    net = Network(tissue)
    x = np.array(tissue.vertices, dtype=np.float64)
    pinned = np.array(tissue.fixed, dtype=bool)
    x_fixed = x[pinned].copy()
    watch = tissue.has_wound
    k_measure = 0 if measure == "area" else 1
    w_cap = max(32, 2 * len(tissue.wound))
    m0 = (tissue.wound_area(), tissue.wound_perimeter())[k_measure] if watch else 1.0
    cfg = SegmentConfig(
        solver=solver_obj,
        controller=controller,
        dt0=float(dt) if fixed_step else None,
        max_steps=int(max_steps),
        measure=measure,
        use_t1=bool(t1),
        watch_wound=bool(watch),
        n_snapshots=int(snap.size),
    )
    jparams = params.astype(np_dtype)
    # numpy inputs: the jitted call transfers them itself (fewer host dispatches per segment).
    # The save grid is padded to a power of two (with t_max) so that runs of different lengths
    # share one compilation; the padding is dropped on the host.
    n_pad = max(16, 1 << int(np.ceil(np.log2(len(grid)))))
    j_ts = np.full(n_pad, t_max, dtype=np_dtype)
    j_ts[: len(grid)] = grid
    j_snap = np.asarray(snap if snap.size else np.zeros(1), dtype=np_dtype)
    # Event levels; once crossed (with stop_on_outcome=False) a level is moved to +-inf.
    st = OutcomeState(close_level=closure_ratio * m0, open_level=open_ratio * m0, watch=watch)
    j_lmin = np.asarray(l_min, dtype=np_dtype)

    rec_t, rec_obs, rec_sides, rec_nt1 = [], [], [], []
    snapshots: list[tuple[float, Tissue]] = []
    events: list[tuple[float, str, tuple]] = []
    schedule: list[ScheduleEntry] = []
    outcome, closure_time, status = None, None, "ok"
    t, n_t1, n_steps = 0.0, 0, 0
    bar = _progress(t_max) if progress else None
    first = True
    if t1:
        # Edges already below l_min at t = 0 (common in raw Voronoi networks) would never
        # cross the threshold: exchange them first, as a zero-length segment of the schedule.
        arrays0, pre_ops = net.arrays(np_dtype), []
        try:
            _remodel(net, x, l_min, l_new, 0.0, events, pre_ops)
        except TopologyError as e:
            raise ValueError(f"the initial network cannot be remodelled: {e}") from None
        if pre_ops:
            schedule.append(
                ScheduleEntry(0.0, 0.0, dict(arrays0), tuple(tissue.wound), tuple(pre_ops))
            )
            n_t1 = sum(1 for e in events if e[1] == "t1")
            if pre_ops[-1][0] == "collapse":
                raise ValueError("the wound is a triangle shorter than l_min at t = 0")
    while True:
        arrays = net.arrays(np_dtype)
        topo = make_topology(arrays, net.n_cells)
        wound_sides = len(net.wound)
        seg_wound = tuple(net.wound)
        if len(net.wound) > w_cap:  # the wound gained sides by T1s: grow (one recompile)
            w_cap = 2 * len(net.wound)
        wound_idx = _wound_index(net.wound, w_cap)
        with precision:
            out = _dynamics.segment(
                cfg,
                np.ascontiguousarray(x.T, dtype=np_dtype),
                np.asarray(t, dtype=np_dtype),
                np.asarray(t_max, dtype=np_dtype),
                topo,
                jparams,
                wound_idx,
                np.asarray(st.close_level, dtype=np_dtype),
                np.asarray(st.open_level, dtype=np_dtype),
                np.asarray(m0, dtype=np_dtype),
                j_lmin,
                j_ts,
                j_snap,
            )
            out = jax.device_get(out)
        t_end = float(out["t_end"])
        obs_end = np.asarray(out["obs_end"], dtype=np.float64)
        y = np.array(out["y"], dtype=np.float64).T.copy()
        # Dense interpolation at an event time rounds fixed positions by an ulp: pin them.
        y[pinned] = x_fixed
        obs = np.asarray(out["obs"], dtype=np.float64)[: len(grid)]
        result = int(out["result"])
        n_steps += int(out["n_steps"])
        mask = np.asarray(out["mask"])
        keep = (grid >= t) if first else (grid > t)
        keep &= grid <= t_end + 1e-12 * max(1.0, t_end)
        keep &= np.all(np.isfinite(obs), axis=1)
        rec_t.extend(grid[keep])
        rec_obs.extend(obs[keep])
        rec_sides.extend([wound_sides] * int(keep.sum()))
        rec_nt1.extend([n_t1] * int(keep.sum()))
        if snap.size:
            sn = np.asarray(out["snaps"], dtype=np.float64)
            sel = ((snap >= t) if first else (snap > t)) & (snap <= t_end)
            for ts_, xs in zip(snap[sel], sn[sel]):
                snapshots.append((float(ts_), net.to_tissue(xs.T)))
        # A zero-length first segment (a T1 due at t = 0) saves nothing: keep t = 0 for the next.
        first = first and not t_end > t
        entry_topology = dict(arrays)
        ops: list[tuple] = []
        t_seg0, t = t, t_end
        if bar is not None:
            bar.update(t)
        if result not in _RESULT_OK or not np.all(np.isfinite(y[net_used(net, len(y))])):
            status = _failure_message(result, y)
            outcome = "failed"
            x = y
            schedule.append(ScheduleEntry(t_seg0, t_end, entry_topology, seg_wound, ()))
            break
        x = y
        st.outcome = outcome
        after_segment(
            st, net, x, mask, t_end, l_min, l_new, events, ops, k_measure, stop_on_outcome
        )
        outcome, status, closure_time = st.outcome, st.status, st.closure_time
        n_t1 = sum(1 for e in events if e[1] == "t1")
        schedule.append(ScheduleEntry(t_seg0, t_end, entry_topology, seg_wound, tuple(ops)))
        if outcome is not None and (stop_on_outcome or outcome == "failed"):
            break
        if t_end >= t_max * (1 - 1e-12):
            break
        if len(schedule) >= max_segments:
            status = f"more than max_segments = {max_segments} topology changes"
            outcome = "failed"
            break
    if bar is not None:
        bar.close()
    # The final state, recorded at the exact stopping time; after a topology change at that
    # time it replaces a save point that holds the state before the change.
    final = net.to_tissue(x)
    if ops and rec_t and rec_t[-1] >= t - 1e-12:
        for rec in (rec_t, rec_obs, rec_sides, rec_nt1):
            rec.pop()
    if not rec_t or rec_t[-1] < t - 1e-12:
        if ops:  # the topology changed after the segment's last observation
            from ._energy import energy as _energy_of

            e_end = float(_energy_of(x, final, params)) if outcome != "failed" else np.nan
            obs_end = np.array([final.wound_area(), final.wound_perimeter(), e_end])
        rec_t.append(t)
        rec_obs.append(obs_end)
        rec_sides.append(len(net.wound))
        rec_nt1.append(n_t1)
    obs = np.array(rec_obs).reshape(-1, 3)
    st.outcome = outcome
    outcome, closure_time = final_outcome(st, obs[-1, k_measure] / m0, t, closure_ratio)
    config = dict(
        t_max=t_max,
        t1=bool(t1),
        l_min=l_min,
        l_new=l_new,
        solver=type(solver_obj).__name__,
        controller=type(controller).__name__,
        rtol=rtol if not fixed_step else None,
        atol=atol if not fixed_step else None,
        dt=dt if fixed_step else None,
        closure_ratio=closure_ratio,
        open_ratio=open_ratio,
        measure=measure,
        dtype=dtype,
        n_cells=tissue.n_cells,
        n_wound_cells=tissue.n_wound_cells,
        wound_capacity=w_cap,
    )
    return SimResult(
        t=np.array(rec_t, dtype=np.float64),
        wound_area=obs[:, 0].copy(),
        wound_perimeter=obs[:, 1].copy(),
        wound_sides=np.array(rec_sides, dtype=np.int64),
        energy=obs[:, 2].copy(),
        n_t1=np.array(rec_nt1, dtype=np.int64),
        outcome=outcome,
        closure_time=None if closure_time is None else float(closure_time),
        t_final=float(t),
        status=status,
        initial=tissue,
        final=final,
        snapshots=tuple(snapshots),
        t1_events=tuple(events),
        schedule=tuple(schedule),
        params=params,
        config=config,
        solver=(solver_obj, controller),
        n_steps=int(n_steps),
    )


@dataclass
class OutcomeState:
    """Mutable outcome bookkeeping of one run, shared by `simulate` and `sweep`.

    Event levels are latched to +-inf once crossed, so that with `stop_on_outcome=False` the
    run goes on and the closure time stays the first crossing.
    """

    close_level: float
    open_level: float
    watch: bool = True
    closure_time: float | None = None
    opened: bool = False
    outcome: str | None = None
    status: str = "ok"


def after_segment(
    st: OutcomeState, net, x, mask, t_end, l_min, l_new, events, ops, k_measure, stop_on_outcome
) -> None:
    """Act on the condition that stopped a segment: closure, opening, or T1s / collapse.

    Topology changes are applied to `net` and `x` in place and appended to `ops` and `events`.
    """
    if mask[1]:
        st.closure_time = t_end if st.closure_time is None else st.closure_time
        st.close_level = -np.inf
        if stop_on_outcome:
            st.outcome = "closed"
    elif mask[2]:
        st.opened, st.open_level = True, np.inf
        if stop_on_outcome:
            st.outcome = "open"
    elif mask[0]:
        try:
            _remodel(net, x, l_min, l_new, t_end, events, ops)
        except TopologyError as e:
            st.status = f"topology error at t = {t_end:.6g}: {e}"
            st.outcome = "failed"
        if ops and ops[-1][0] == "collapse":
            st.closure_time = t_end if st.closure_time is None else st.closure_time
            st.outcome = "closed"
        elif st.watch and st.outcome is None and st.closure_time is None:
            # A T1's jump can carry the wound across the closure threshold by itself.
            if net.wound_measures(x)[k_measure] < st.close_level:
                st.closure_time, st.close_level = t_end, -np.inf
                if stop_on_outcome:
                    st.outcome = "closed"


def final_outcome(st: OutcomeState, ratio: float, t: float, closure_ratio: float):
    """The outcome and closure time at the end of a run, from the last measure / initial."""
    outcome, closure_time = st.outcome, st.closure_time
    if outcome is None:
        if not st.watch:
            outcome = "none"
        elif closure_time is not None:
            outcome = "closed"
        elif st.opened:
            outcome = "open"
        elif ratio < closure_ratio:
            outcome, closure_time = "closed", closure_time or t
        elif ratio > 1.0:
            outcome = "open"
        else:
            outcome = "partial"
    return outcome, closure_time


def net_used(net: Network, n: int) -> np.ndarray:
    used = np.zeros(n, dtype=bool)
    for f in net.faces:
        used[f] = True
    return used


def _failure_message(result: int, y: np.ndarray) -> str:
    if not np.all(np.isfinite(y)):
        return "NaN or infinite vertex positions: the integration diverged"
    try:
        message = diffrax.RESULTS._index_to_message[result]
    except (AttributeError, IndexError):
        message = f"diffrax result code {result}"
    return f"solver failed: {message}"


def _remodel(net: Network, x: np.ndarray, l_min, l_new, t, events, ops) -> None:
    """Apply every pending T1 (shortest edge first) and the wound's collapse, in place.

    Appends the operations performed to `ops` (a collapse ends the sequence).
    """
    for _ in range(10_000):
        arrays = net.arrays()
        ne = int(arrays["n_edges"])
        e = arrays["edges"][:ne]
        ok = arrays["t1_ok"][:ne]
        lengths = np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)
        # The event stops with the shortest edge at l_min to ~1e-10: include it.
        cand = np.flatnonzero(ok & (lengths < l_min * (1 + 1e-6)))
        if cand.size == 0:
            return
        i = cand[np.argmin(lengths[cand])]
        a, b = int(e[i, 0]), int(e[i, 1])
        if net.is_wound_collapse(a, b):
            verts = net.collapse_wound(x)
            events.append((t, "collapse", tuple(verts)))
            ops.append(("collapse", *verts))
            return
        u, v = net.t1(x, a, b, l_new)
        events.append((t, "t1", (u, v)))
        ops.append(("t1", u, v, l_new))
    raise TopologyError("T1s did not settle (more than 10000 at one time)")


def _progress(t_max):
    from tqdm.auto import tqdm

    class _Bar:
        def __init__(self):
            self.bar = tqdm(total=t_max, unit="tau", desc="simulate", leave=False)
            self.last = 0.0

        def update(self, t):
            self.bar.update(max(0.0, t - self.last))
            self.last = t

        def close(self):
            self.bar.close()

    return _Bar()


def relax(tissue: Tissue, params: Params, t_relax: float, **kwargs) -> Tissue:
    """Relax a network (usually before wounding) by integrating it for `t_relax` tau_mu.

    The reference protocol relaxes the intact tissue for 50 Euler steps of 0.05 tau_mu
    (t_relax = 2.5) before removing the wound cells. Keyword arguments go to `simulate`.

    **Returns:** the relaxed `Tissue` (same topology unless T1s occurred).
    """
    res = simulate(tissue, params, t_relax, stop_on_outcome=False, **kwargs)
    if res.outcome == "failed":
        raise RuntimeError(f"relaxation failed: {res.status}")
    return res.final


#: The reference implementation's protocol (MODEL.md section 7) as `simulate` keyword
#: arguments; the 2.5 tau_mu relaxation before wounding is applied by `vmjax.relax` / the CLI.
REFERENCE = dict(
    l_min=L_MIN_REFERENCE,
    l_new=L_NEW_REFERENCE,
    solver="euler",
    dt=0.05,
    closure_ratio=1.0 / 64.0,
    open_ratio=2.0,
    measure="area",
)
