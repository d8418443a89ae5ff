"""`RecordedRun`: a run's schedule of segments and topology changes as padded arrays.

`simulate` decides on the host when T1s happen and keeps what it did in `SimResult.schedule`
(segments, topologies, ops). `record` turns that into a PyTree of arrays of fixed shapes, one row
per integration segment or topology change, padded to a capacity bucket, so that

- the event-located replay (`exact_replay`) is one `lax.scan` over rows that compiles once for
  every run of the same network, options and bucket, whatever its number of T1s;
- the schedule can be passed as `args` of optimistix (its static fields are hashable options
  shared by runs, its per-run data are array leaves).
"""

from __future__ import annotations

import math
from typing import Any

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from .._domains import ArgumentError
from ..dynamics import SimResult, default_tolerances
from ..dynamics.internal import make_solver
from ..topology import Topology
from ..topology.internal import topology_fields, wound_cycle

# Row kinds: padding (nothing happens), an integration segment that ends at its event (or at
# t_max), a topology change at the time the previous row ended (no integration).
PAD, SEGMENT, INSTANT = 0, 1, 2
# The topology change at the end of a row.
NO_OP, T1_OP, COLLAPSE_OP = 0, 1, 2
# Index of the closure and opening margins before the edge margins (see `_exact.margins`).
CLOSE, OPEN, N_LEVELS = 0, 1, 2


class RecordedRun(eqx.Module):
    """A recorded run: what `simulate` did, as padded arrays (build it with `record`).

    Rows `0 .. n_rows - 1` replay the run in order; the rest (up to the capacity `S`) are
    padding. A `SEGMENT` row integrates from the current time until its event: the first zero
    of the smallest margin of the conditions `simulate` watches (closure and opening levels of
    the wound measure, squared length of every T1-eligible edge against `l_min^2`), or `t_max`.
    An `INSTANT` row changes the topology at the current time (the second and later of several
    changes due at once, and those due at t = 0). Each row then applies its op.

    **Fields** (leading axis `S` for per-row arrays; `E`, `W`, `V` the edge, wound and vertex
    capacities):

    - `kind`: `(S,)` `PAD`, `SEGMENT` or `INSTANT`.
    - `topology`: a `Topology` whose leaves are stacked over rows: the network during the row.
    - `target`: `(S, 2 + E)` which margins the recorded event is (closure, opening, edges): the
      condition that must be the first to cross in a `SEGMENT` row, or that must already have
      crossed in an `INSTANT` row.
    - `expect_event`: `(S,)` whether the recorded segment ended at an event (else at `t_max`).
    - `watch`: `(S, 2)` whether the closure and opening levels are watched in the row (a level
      crossed earlier in a run with `stop_on_outcome=False` is not; with a tension profile the
      opening level's margin is armed from its `t_settled`, that of the replay's parameters,
      inside the event: `vmjax.inference.internal.margins`).
    - `op`, `verts`, `l_new`: `(S,)`, `(S, 3)`, `(S,)` the change at the end of the row
      (`NO_OP`, `T1_OP` on edge `verts[0] - verts[1]`, `COLLAPSE_OP` of the triangle `verts`).
    - `closes`: `(S,)` whether the wound closes at the end of the row (closure event, collapse,
      or a T1 whose jump takes the measure below the closure level).
    - `t_end`: `(S,)` the recorded end time of each row (NaN for padding): for reference only,
      the replay locates its own.
    - `n_rows`: the number of real rows; `final_wound`: `(W,)` the wound cycle after the last
      change; `vertices`: `(V, 2)` the initial positions; `params`: the recorded parameters
      (a tension profile's fields among its leaves).
    - `t_max`, `l_min`, `closure_ratio`, `open_ratio`: the run's options (scalars).
    - static: `n_cells`, `k_measure` (0 area, 1 perimeter), `use_t1`, `watch_wound`, the
      replay's `solver` and `controller`, `dt0` (fixed-step solvers), `max_steps`.
    """

    kind: Int[Array, " S"]
    topology: Topology
    target: Bool[Array, "S L"]
    expect_event: Bool[Array, " S"]
    watch: Bool[Array, "S 2"]
    op: Int[Array, " S"]
    verts: Int[Array, "S 3"]
    l_new: Float[Array, " S"]
    closes: Bool[Array, " S"]
    t_end: Float[Array, " S"]
    n_rows: Int[Array, ""]
    final_wound: Int[Array, " W"]
    vertices: Float[Array, "V 2"]
    params: Any
    t_max: Float[Array, ""]
    l_min: Float[Array, ""]
    closure_ratio: Float[Array, ""]
    open_ratio: Float[Array, ""]
    n_cells: int = eqx.field(static=True)
    k_measure: int = eqx.field(static=True)
    use_t1: bool = eqx.field(static=True)
    watch_wound: bool = eqx.field(static=True)
    solver: diffrax.AbstractSolver = eqx.field(static=True)
    controller: diffrax.AbstractStepSizeController = eqx.field(static=True)
    dt0: float | None = eqx.field(static=True)
    max_steps: int = eqx.field(static=True)

    @property
    def capacity(self) -> int:
        """The number of rows `S` (the capacity bucket)."""
        return int(self.kind.shape[0])

    @property
    def n_t1(self) -> int:
        """The number of T1s in the recorded schedule (host-side; concrete arrays only)."""
        real = np.arange(self.capacity) < int(self.n_rows)
        return int(np.sum((np.asarray(self.op) == T1_OP) & real))


def bucket(n: int, minimum: int = 8) -> int:
    """The capacity bucket of `n` rows: the next power of two, at least `minimum`."""
    return max(minimum, 1 << max(0, math.ceil(math.log2(max(n, 1)))))


def record(
    result: SimResult,
    *,
    solver=None,
    rtol: float | None = None,
    atol: float | None = None,
    max_steps: int = 16_384,
    capacity: int | None = None,
) -> RecordedRun:
    """The recorded schedule of a run, for `exact_replay` (its derivatives).

    **Arguments:**

    - `result`: a `SimResult` of `vmjax.simulate` (float64, not failed).
    - `solver`, `rtol`, `atol`: the replay's integrator, as for `simulate` (default: the run's
      own solver and controller; with only `rtol` or `atol`, the run's controller at those
      tolerances). Derivatives need tighter tolerances than values: see `docs/inference.md`
      (rtol 1e-8 gives derivatives to ~1e-5 on the wounds measured there).
    - `max_steps`: step limit per segment of the replay (a segment that reaches it makes the
      replay invalid); reverse mode checkpoints within it.
    - `capacity`: the number of rows to pad to (default: the next power of two of the rows
      needed, at least 8). Runs with the same network, options and capacity share one
      compilation of the replay.

    **Returns:** a `RecordedRun`.

    **Raises:** `vmjax.ArgumentError` for a failed or float32 run, a capacity smaller than the
    schedule, tolerances for a fixed-step run without a solver; `ValueError` for an empty
    schedule (a defect: every run has a segment).
    """
    if not isinstance(result, SimResult):
        raise ArgumentError("result", type(result).__name__, "must be a vmjax.SimResult")
    cfg = result.config
    if result.outcome == "failed":
        raise ArgumentError("result", "a failed run", f"cannot be recorded ({result.status})")
    if cfg["dtype"] != "float64":
        raise ArgumentError(
            "dtype", cfg["dtype"], "must be 'float64': exact derivatives need a float64 run"
        )
    if int(max_steps) != max_steps or max_steps < 1:
        raise ArgumentError("max_steps", max_steps, "must be an integer >= 1")
    solver_obj, controller = _integrator(result, solver, rtol, atol)
    fixed_step = isinstance(controller, diffrax.ConstantStepSize)
    dt0 = (float(cfg["dt"]) if cfg.get("dt") else 0.01) if fixed_step else None
    rows = _rows(result)
    n_rows = len(rows)
    cap = bucket(n_rows) if capacity is None else int(capacity)
    if cap < n_rows:
        raise ArgumentError("capacity", cap, f"is below the schedule's {n_rows} rows")
    n_cells = result.initial.n_cells
    w_cap = int(cfg.get("wound_capacity", max(32, 2 * len(result.initial.wound))))
    e_cap = rows[0]["topology"]["edges"].shape[0]
    pad = dict(rows[-1], kind=PAD, op=NO_OP, closes=False, expect_event=False, t_end=np.nan)
    pad["target"] = np.zeros(N_LEVELS + e_cap, dtype=bool)
    rows = rows + [pad] * (cap - n_rows)
    topo = {
        k: np.stack([np.asarray(r["topology"][k]) for r in rows])
        for k in topology_fields(rows[0]["topology"])
        if k != "wound"
    }
    # The wound's capacity may have grown during the run: every row at the final one.
    topo["wound"] = np.stack([wound_cycle(r["wound"], w_cap) for r in rows])
    f64 = jnp.float64

    def col(key, dtype):
        return jnp.asarray(np.array([r[key] for r in rows]), dtype=dtype)

    p = result.params
    return RecordedRun(
        kind=col("kind", jnp.int32),
        topology=Topology.from_arrays(topo, n_cells, device=True),
        target=col("target", bool),
        expect_event=col("expect_event", bool),
        watch=col("watch", bool),
        op=col("op", jnp.int32),
        verts=col("verts", jnp.int32),
        l_new=col("l_new", f64),
        closes=col("closes", bool),
        t_end=col("t_end", f64),
        n_rows=jnp.asarray(n_rows, dtype=jnp.int32),
        final_wound=jnp.asarray(wound_cycle(result.final.wound, w_cap)),
        vertices=jnp.asarray(result.initial.vertices, dtype=f64),
        params=jax.tree.map(lambda x: jnp.asarray(x, f64), p),
        t_max=jnp.asarray(cfg["t_max"], f64),
        l_min=jnp.asarray(cfg["l_min"], f64),
        closure_ratio=jnp.asarray(cfg["closure_ratio"], f64),
        open_ratio=jnp.asarray(cfg["open_ratio"], f64),
        n_cells=n_cells,
        k_measure=0 if cfg["measure"] == "area" else 1,
        use_t1=bool(cfg["t1"]),
        watch_wound=bool(result.initial.has_wound),
        solver=solver_obj,
        controller=controller,
        dt0=dt0,
        max_steps=int(max_steps),
    )


def _integrator(result: SimResult, solver, rtol, atol):
    """The replay's `(solver, controller)`: the run's own, with other tolerances if given, or
    another solver (as `simulate`'s `solver` argument)."""
    run_solver, run_ctrl = result.solver
    if solver is None:
        if rtol is None and atol is None:
            return run_solver, run_ctrl
        if not isinstance(run_ctrl, diffrax.PIDController):
            raise ArgumentError(
                "rtol",
                rtol if rtol is not None else atol,
                "the run used a fixed step: give a solver (e.g. 'bosh3') with the tolerances",
            )
        # The run's controller (its PI coefficients) at the new tolerances.
        new_rtol = run_ctrl.rtol if rtol is None else float(rtol)
        new_atol = run_ctrl.atol if atol is None else float(atol)
        ctrl = eqx.tree_at(lambda c: (c.rtol, c.atol), run_ctrl, (new_rtol, new_atol))
        return run_solver, ctrl
    rtol, atol = default_tolerances("float64", rtol, atol)
    return make_solver(solver, rtol, atol)


def _edge_index(edges: np.ndarray, a: int, b: int) -> int:
    lo, hi = min(a, b), max(a, b)
    hit = np.flatnonzero((edges[:, 0] == lo) & (edges[:, 1] == hi))
    if hit.size == 0:
        raise ValueError(f"({a}, {b}) is not an edge of the recorded topology")
    return int(hit[0])


def _op_fields(op) -> dict:
    if op is None:
        return dict(op=NO_OP, verts=(0, 0, 0), l_new=1.0)
    if op[0] == "t1":
        return dict(op=T1_OP, verts=(op[1], op[2], op[2]), l_new=float(op[3]))
    return dict(op=COLLAPSE_OP, verts=(op[1], op[2], op[3]), l_new=1.0)


def _op_target(topology: dict, op, n_margins: int) -> np.ndarray:
    """The margins whose crossing triggers `op`: its edge, or the collapsing triangle's edges."""
    target = np.zeros(n_margins, dtype=bool)
    edges = np.asarray(topology["edges"])
    ok = np.asarray(topology["t1_ok"])
    if op[0] == "t1":
        pairs = [(op[1], op[2])]
    else:
        keep, r1, r2 = op[1:4]
        pairs = [(keep, r1), (r1, r2), (r2, keep)]
    for a, b in pairs:
        i = _edge_index(edges, a, b)
        target[N_LEVELS + i] = bool(ok[i]) or op[0] == "t1"
    return target


def _same_time(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-12 * max(1.0, abs(b))


def _rows(result: SimResult) -> list[dict]:
    """One row per segment with its first change, one `INSTANT` row per further change."""
    cfg = result.config
    t_max = float(cfg["t_max"])
    watch_close = watch_open = bool(result.initial.has_wound)
    closed_at = result.closure_time
    rows: list[dict] = []
    n_seg = len(result.schedule)
    for s, seg in enumerate(result.schedule):
        topo = seg.topology
        n_margins = N_LEVELS + np.asarray(topo["edges"]).shape[0]
        ops = list(seg.ops)
        base = dict(topology=topo, wound=seg.wound)
        last = s == n_seg - 1
        if seg.t1 > seg.t0:
            target = np.zeros(n_margins, dtype=bool)
            closes = False
            if ops:
                target = _op_target(topo, ops[0], n_margins)
                expect = True
            elif seg.t1 >= t_max * (1 - 1e-12):
                expect = False
            elif closed_at is not None and watch_close and _same_time(seg.t1, closed_at):
                target[CLOSE], expect, closes = True, True, True
            elif watch_open and last and result.outcome == "open":
                target[OPEN], expect = True, True
            else:
                # A stop that changed nothing (the fold watch's check, a level crossed in a run
                # that goes on): the vector field is the same on both sides, so the replay
                # integrates through it, as part of the next segment's row.
                continue
            row = dict(
                base,
                kind=SEGMENT,
                target=target,
                expect_event=expect,
                watch=(watch_close, watch_open),
                t_end=float(seg.t1),
                closes=closes,
                **_op_fields(ops[0] if ops else None),
            )
            rows.append(row)
            if target[CLOSE]:
                watch_close = False
            if target[OPEN]:
                watch_open = False
            rest = ops[1:]
        else:
            rest = ops
        for op in rest:
            rows.append(
                dict(
                    base,
                    kind=INSTANT,
                    target=np.zeros(n_margins, dtype=bool),
                    expect_event=False,
                    watch=(watch_close, watch_open),
                    t_end=float(seg.t1),
                    closes=False,
                    **_op_fields(op),
                )
            )
        if ops:
            # The wound closes at this change: by its collapse, or by a T1's jump (the run's
            # closure time is this segment's end and nothing of the run comes after it).
            if ops[-1][0] == "collapse" or (
                closed_at is not None and watch_close and _same_time(seg.t1, closed_at)
            ):
                rows[-1]["closes"] = True
                watch_close = False
    if not rows:
        raise ValueError("the run has an empty schedule")
    return rows
