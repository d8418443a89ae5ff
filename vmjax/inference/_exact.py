"""`exact_replay`: a recorded run re-integrated with every event time located, for derivatives.

Each `SEGMENT` row of a `RecordedRun` is one `diffrax.diffeqsolve` from the previous event
time (a traced value) with a `diffrax.Event` on the smallest margin of the conditions that
`simulate` watches; the recorded event is the one that crosses first, so the solve ends at its
root, which diffrax locates with optimistix and differentiates implicitly. The topology changes
between rows are the same differentiable maps as in `simulate`. Composing these gives the
derivative of the run including the shift of every event time (`docs/inference.md`).
"""

from __future__ import annotations

from typing import Any, Literal, NamedTuple

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, Bool, Float, Int

from .._domains import ArgumentError
from ..dynamics import vector_field
from ..dynamics.internal import open_margin
from ..physics import AbstractTension, Params, check_per_cell, wound_measures
from ..physics.internal import edge_vectors, pair_vector, topology_change
from ..topology import Topology
from ..topology.internal import topology_fields
from ._schedule import (
    CLOSE,
    INSTANT,
    OPEN,
    SEGMENT,
    T1_OP,
    RecordedRun,
)


class INVALID:
    """Bits of `ExactReplay.reason`: why the recorded schedule no longer holds.

    - `MISSED`: a recorded event did not happen in its segment (the solve reached `t_max`).
    - `UNSCHEDULED`: another condition crossed first (an edge that is not the recorded one
      reached `l_min`, or the wound closed or opened earlier), or a segment recorded to reach
      `t_max` ended at an event.
    - `PENDING`: a condition had already crossed at the start of a segment (a T1, closure or
      opening due at once after the previous change).
    - `NOT_BELOW`: a change recorded at the same time as another no longer has its edge below
      `l_min`.
    - `NO_JUMP_CLOSURE`: the recorded closure by a T1's jump does not take the wound below the
      closure level any more.
    - `SOLVER`: a solve failed (step limit, non-finite state).
    - `GATE`: not set any more (the open stop of a tension profile is armed inside the
      event, `margins`: where it moves, `MISSED` and `UNSCHEDULED` tell); kept for its value.
    - `BEYOND`: a sample time is after the end of a run that ended at `t_max` (neither closed
      nor open): the recording says nothing of it (re-record with a later `t_max`).
    """

    MISSED = 1
    UNSCHEDULED = 2
    PENDING = 4
    NOT_BELOW = 8
    NO_JUMP_CLOSURE = 16
    SOLVER = 32
    GATE = 64
    BEYOND = 128

    @classmethod
    def describe(cls, reason: int) -> list[str]:
        """The names of the bits set in `reason` (host-side)."""
        names = ("MISSED", "UNSCHEDULED", "PENDING", "NOT_BELOW", "NO_JUMP_CLOSURE", "SOLVER",
                 "GATE", "BEYOND")  # fmt: skip
        return [n for n in names if int(reason) & getattr(cls, n)]


class ExactReplay(eqx.Module):
    """What `exact_replay` returns (JAX arrays; differentiable except the flags).

    **Fields:**

    - `t`: `(n,)` the requested times; `wound_area`, `wound_perimeter`: `(n,)` at `t` (after
      the run's end, the value at its end: a closed wound stays closed).
    - `closure_time`: the closure time (NaN if the recorded run did not close, or the
      schedule does not hold).
    - `event_times`: `(S,)` the time at which each row of the schedule ends (its event; for an
      `INSTANT` row the time of the change; NaN for padding).
    - `t_final`: the time the replay ends (closure, opening or `t_max`).
    - `vertices`: `(V, 2)` the positions at `t_final`, after the last topology change.
    - `valid`: whether the recorded schedule still holds at these parameters (if not, the
      values are not those of `simulate`: re-record); `reason`: the `INVALID` bits of why not;
      `failed_row`: the row at which the schedule broke (-1 if valid). The rows after it are
      not run: samples after its start are NaN.
    """

    t: Float[Array, " n"]
    wound_area: Float[Array, " n"]
    wound_perimeter: Float[Array, " n"]
    closure_time: Float[Array, ""]
    event_times: Float[Array, " S"]
    t_final: Float[Array, ""]
    vertices: Float[Array, "V 2"]
    valid: Bool[Array, ""]
    reason: Int[Array, ""]
    failed_row: Int[Array, ""]


def margins(
    y, topo: Topology, levels, watch, l_min, k_measure: int, use_t1: bool, t=0.0, t_open=None
):
    """The signed margins `simulate` watches at time `t`, `(2 + E,)`: closure, opening, then
    every edge.

        closure: (m - close_level) / m0      opening: max((open_level - m) / m0, t_open - t)
        edge e:  (|r_b - r_a|^2 - l_min^2) / l_min^2  (T1-eligible edges; `inf` otherwise)

    with `m` the wound measure; unwatched levels are `inf`; the opening level is armed from
    `t_open` (a tension profile's `t_settled`; `None`: from the start,
    `vmjax.dynamics.internal.open_margin`). A segment's event is the first
    zero of their minimum, as in `simulate`; at that root only the crossing margin is active,
    so its implicit derivative is that of the recorded condition alone.
    """
    close_level, open_level, m_scale = levels
    m = wound_measures(y, topo)[k_measure]
    close = jnp.where(watch[CLOSE], (m - close_level) / m_scale, jnp.inf)
    t_open = -jnp.inf if t_open is None else t_open
    opened = jnp.where(watch[OPEN], open_margin(m, open_level, m_scale, t, t_open), jnp.inf)
    d = edge_vectors(y, topo)
    l2 = d[0] * d[0] + d[1] * d[1]
    lmin2 = l_min * l_min
    ok = topo.t1_ok if use_t1 else jnp.zeros_like(topo.t1_ok)
    edge = jnp.where(ok, (l2 - lmin2) / lmin2, jnp.inf)
    return jnp.concatenate([jnp.stack([close, opened]), edge])


def _wound_obs(t, y, args):
    return jnp.stack(wound_measures(y, args[0]))


def exact_replay(
    recorded: RecordedRun,
    params: Params | None = None,
    ts=None,
    *,
    vertices=None,
    mode: Literal["forward", "reverse"] = "forward",
    checkpoints: int = 64,
) -> ExactReplay:
    r"""Replay a recorded run with every event time located; differentiable w.r.t. `params`
    and `vertices`, including the shift of each T1 and of the closure.

    Each segment of the schedule is integrated from the previous event time until the first
    zero of `min(margins)` (see `margins`): the recorded T1 edge's `|r_b - r_a|^2 - l_min^2`,
    the wound's collapse edge, or the closure level `m - closure_ratio * m(0)`. diffrax finds
    the root `tau` with optimistix and differentiates it implicitly,
    $d\tau/d\theta = -(\partial_\theta g + \nabla_y g \cdot \partial_\theta y) /
    (\nabla_y g \cdot f)$; the next segment starts at the traced `tau` from the state after the
    T1 map, which gives the jump (saltation) term of the state's derivative. `jax.jacfwd` and
    `jax.jvp` need `mode="forward"` (`diffrax.ForwardMode`), `jax.grad` and `jax.vjp`
    `mode="reverse"` (`diffrax.RecursiveCheckpointAdjoint`).

    The values equal `simulate`'s only while the recorded schedule holds: `valid` says so (a
    recorded event that no longer happens, or another one first, makes it False). At the
    recorded parameters they reproduce `simulate`'s series to the solver's tolerance.

    **Arguments:**

    - `recorded`: a `RecordedRun` (`record(result)`).
    - `params`: a `vmjax.Params` (scalars or one value per cell; may be traced; default: the
      recorded ones).
    - `ts`: non-decreasing `(n,)` times at which to sample the wound area and perimeter
      (default `[t_max]`); a new length compiles anew. After a closure (or opening) the
      samples hold the value at the end; after `t_max` of a run that ended there, the
      replay is not valid (`BEYOND`).
    - `vertices`: initial `(V, 2)` positions (default: the recorded ones; may be traced).
    - `mode`: `"forward"` or `"reverse"`, the autodiff mode the replay will be differentiated
      in (static).
    - `checkpoints`: reverse mode only, the checkpoints per segment of diffrax's
      `RecursiveCheckpointAdjoint` (static). Padding rows cost their residuals too, so fewer
      than diffrax's default (~sqrt(2 max_steps)) is faster on short runs: 64 measured 2x
      faster than the default on an 11-step run and as fast on a 1000-step one.

    **Returns:** an `ExactReplay`.

    **Raises:** `vmjax.ArgumentError` for an unknown `mode`, per-cell parameters of the wrong
    length, vertices of the wrong shape or decreasing (concrete) `ts`.
    """
    if mode == "forward":
        adjoint = diffrax.ForwardMode()
    elif mode == "reverse":
        adjoint = diffrax.RecursiveCheckpointAdjoint(checkpoints=int(checkpoints))
    else:
        raise ArgumentError("mode", mode, "must be 'forward' or 'reverse'")
    params = recorded.params if params is None else params
    if not isinstance(params, Params):
        raise ArgumentError("params", type(params).__name__, "must be a vmjax.Params")
    check_per_cell(params, recorded.n_cells)
    x0 = recorded.vertices if vertices is None else vertices
    if jnp.shape(x0) != recorded.vertices.shape:
        raise ArgumentError(
            "vertices", f"shape {jnp.shape(x0)}", f"must have shape {recorded.vertices.shape}"
        )
    ts = jnp.reshape(recorded.t_max, (1,)) if ts is None else ts
    if not isinstance(ts, jax.core.Tracer) and np.any(np.diff(np.asarray(ts).reshape(-1)) < 0):
        raise ArgumentError("ts", ArgumentError.NO_VALUE, "must be non-decreasing")
    y0 = jnp.asarray(x0, dtype=jnp.float64).T
    ts = jnp.asarray(ts, dtype=jnp.float64).reshape(-1)
    # Every leaf (a tension profile's fields among them) a float64 array: traced like gamma.
    params = jax.tree.map(lambda x: jnp.asarray(x, jnp.float64), params)
    return _exact(recorded, params, y0, ts, adjoint)


# `simulate` recognises the condition that stopped a segment to 1e-6 (relative); a change due at
# the same time is one whose edge is below l_min to the same 1e-6.
_HIT_TOL = 1e-6
# The condition decreases through zero (hence `flip=True`). Bisection, as in `simulate`: the
# minimum of the margins is only piecewise smooth, and within one step it may have a kink
# (another margin also crossing later in the step) on which Newton cycles; bisection on the
# step's bracket finds the first crossing. Its root is differentiated implicitly all the same
# (optimistix's `ImplicitAdjoint` does not depend on the root finder).
_ROOT_FINDER = optx.Bisection(rtol=1e-10, atol=1e-10, flip=True)


class _Context(NamedTuple):
    """What every row of one replay shares (traced arrays and static settings)."""

    rec: RecordedRun
    params: Params
    ts: Array  # (n,) the sample times
    adjoint: Any
    levels: tuple  # closure level, opening level, initial measure
    dt0: Array | None
    t_gate: Array  # when the tension profile settles, the open stop armed (-inf: constant)


class _Carry(NamedTuple):
    """The scan's state between rows."""

    y: Array  # (2, V) positions
    t: Array  # the current time (the previous row's end)
    out: Array  # (n, 2) the samples so far (area, perimeter)
    started: Array  # whether a segment has run (the first takes a sample at t itself)
    t_close: Array  # the closure time (NaN until the wound closes)
    reason: Array  # the INVALID bits so far


def _margins(ctx: _Context, t, y, topo, watch):
    rec = ctx.rec
    return margins(y, topo, ctx.levels, watch, rec.l_min, rec.k_measure, rec.use_t1, t, ctx.t_gate)


def _solve_segment(ctx: _Context, topo, watch, y, t, t_stop):
    """One `SEGMENT` row's solve from `(t, y)` to its first event (or `t_stop`, `t_max`).

    **Returns:** `(obs, y_end, t_end, fired, ok)`: the wound measures at the sample times
    (clipped to the segment), the state and time at its end, whether the event fired, and
    whether the solve succeeded."""
    rec = ctx.rec

    def cond_fn(t, y, args, **kwargs):
        return jnp.min(_margins(ctx, t, y, args[0], watch))

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        rec.solver,
        t,
        t_stop,
        ctx.dt0,
        y,
        args=(topo, ctx.params),
        saveat=diffrax.SaveAt(
            subs=[
                diffrax.SubSaveAt(ts=jnp.clip(ctx.ts, t, t_stop), fn=_wound_obs),
                diffrax.SubSaveAt(t1=True),
            ]
        ),
        stepsize_controller=rec.controller,
        event=diffrax.Event(cond_fn, root_finder=_ROOT_FINDER, direction=False),
        max_steps=rec.max_steps,
        adjoint=ctx.adjoint,
        throw=False,
    )
    fired = sol.result == diffrax.RESULTS.event_occurred
    ok = fired | (sol.result == diffrax.RESULTS.successful)
    return sol.ys[0], sol.ys[1][-1], sol.ts[1][-1], fired, ok


def _skip_segment(ctx: _Context, y, t):
    """What a row that does not integrate leaves: no samples, the same state and time."""
    obs = jnp.zeros((ctx.ts.shape[0], 2), y.dtype)
    return obs, y, t, jnp.array(False), jnp.array(True)


def _edge_l2(y, a, b, topo):
    d = pair_vector(y, a, b, topo)
    return d[0] * d[0] + d[1] * d[1]


def _validity_bits(ctx: _Context, row, topo, t_end, y_end, flags):
    """The `INVALID` bits of one row: whether its recorded event still ends it.

    `flags = (holds, pending, run, fired, ok)`: the schedule held before this row, a condition
    was already crossed at its start, its segment was integrated, its event fired, its solve
    succeeded."""
    holds, pending, run, fired, ok = flags
    # Which condition ended the segment: the recorded one must be the smallest margin there
    # (another one that crossed first would have ended it earlier).
    m_end = _margins(ctx, t_end, y_end, topo, row["watch"])
    target = row["target"]
    hit = jnp.min(jnp.where(target, m_end, jnp.inf))
    other = jnp.min(jnp.where(target, jnp.inf, m_end))
    expect = row["expect_event"]
    solved = ok & jnp.all(jnp.isfinite(y_end))
    bits = jnp.where(pending, INVALID.PENDING, 0)
    bits |= jnp.where(run & ~solved, INVALID.SOLVER, 0)
    bits |= jnp.where(run & solved & expect & ~fired, INVALID.MISSED, 0)
    bits |= jnp.where(run & solved & fired & (~expect | (hit > other)), INVALID.UNSCHEDULED, 0)
    # A change due at once: its edge (or the collapsing triangle's shortest) below l_min,
    # measured on the positions (the edge may be one that the previous change created).
    u, v, w = row["verts"][0], row["verts"][1], row["verts"][2]
    l2_op = jnp.where(
        row["op"] == T1_OP,
        _edge_l2(y_end, u, v, topo),
        jnp.minimum(jnp.minimum(_edge_l2(y_end, u, v, topo), _edge_l2(y_end, v, w, topo)),
                    _edge_l2(y_end, w, u, topo)),
    )  # fmt: skip
    l_min2 = ctx.rec.l_min * ctx.rec.l_min
    below = (l2_op - l_min2) / l_min2 <= 2 * _HIT_TOL
    is_instant = row["kind"] == INSTANT
    bits |= jnp.where(is_instant & holds & ~below, INVALID.NOT_BELOW, 0)
    return bits, solved


def _apply_op(row, y_end, topo):
    """The topology change at the end of a row, on the positions (the maps of `simulate`: a
    T1's new edge of length `l_new` about the old one's midpoint, a collapse to the centroid;
    `vmjax.physics.topology_change`).
    """
    return topology_change(y_end, row["op"], row["verts"], row["l_new"], topo)


def _row(ctx: _Context, carry: _Carry, row):
    """One row of the schedule: its solve (a `SEGMENT`), its samples, its validity and its
    topology change. **Returns:** `(carry, (event_time, bits))`."""
    topo = Topology.from_arrays(row["topology"], ctx.rec.n_cells, device=True)
    is_seg = row["kind"] == SEGMENT
    is_instant = row["kind"] == INSTANT
    holds = carry.reason == 0  # the schedule held so far: rows after a failure are not run
    # A condition already crossed at the start: the event could never fire (a crossing is a
    # sign change), so the segment is not run (it would integrate to t_max for nothing).
    at_start = _margins(ctx, carry.t, carry.y, topo, row["watch"])
    pending = is_seg & holds & ~(jnp.min(at_start) > 0)
    run = is_seg & holds & ~pending
    t_stop = jnp.maximum(ctx.rec.t_max, carry.t)
    obs, y_end, t_end, fired, ok = jax.lax.cond(
        run,
        lambda y, t: _solve_segment(ctx, topo, row["watch"], y, t, t_stop),
        lambda y, t: _skip_segment(ctx, y, t),
        carry.y,
        carry.t,
    )
    ts = ctx.ts
    inside = jnp.where(carry.started, ts > carry.t, ts >= carry.t) & (ts <= t_end) & run
    out = jnp.where(inside[:, None], obs, carry.out)
    flags = (holds, pending, run, fired, ok)
    bits, solved = _validity_bits(ctx, row, topo, t_end, y_end, flags)
    done = (run & fired) | (is_instant & holds)
    t_close = jnp.where(row["closes"] & done & (bits == 0), t_end, carry.t_close)
    event_time = jnp.where(done | (run & solved & ~row["expect_event"]), t_end, jnp.nan)
    new = _Carry(
        _apply_op(row, y_end, topo), t_end, out, carry.started | run, t_close, carry.reason | bits
    )
    return new, (event_time, bits)


def _finish(ctx: _Context, topo0, carry: _Carry, event_times, row_bits) -> ExactReplay:
    """The replay's values after the last row: the samples after the run's end, the check of a
    closure by a T1's jump, the row where the schedule broke."""
    rec, ts = ctx.rec, ctx.ts
    y, t_final, out, reason = carry.y, carry.t, carry.out, carry.reason
    # After the end of the run, the value at its end with the final topology (after the last
    # change: a collapsed wound measures zero).
    final_topo = eqx.tree_at(lambda tp: tp.wound, topo0, rec.final_wound)
    final_obs = jnp.stack(wound_measures(y, final_topo))
    last = jnp.maximum(rec.n_rows - 1, 0)
    end_op = rec.op[last] != 0
    # A sample at the end time itself holds the state after the change, as in `simulate`
    # (whose final record replaces the one before it); the event time is known to ~1e-10.
    after = jnp.where(end_op, ts >= t_final - 1e-9 * (1.0 + t_final), ts > t_final)
    out = jnp.where((after & (reason == 0))[:, None], final_obs[None, :], out)
    # A closure by a T1's jump: the measure after it must be below the closure level.
    jump_close = rec.closes[last] & (rec.op[last] == T1_OP)
    bad_jump = jump_close & (reason == 0) & ~(final_obs[rec.k_measure] < ctx.levels[0])
    row_bits = row_bits.at[last].set(
        row_bits[last] | jnp.where(bad_jump, INVALID.NO_JUMP_CLOSURE, 0)
    )
    reason = reason | jnp.where(bad_jump, INVALID.NO_JUMP_CLOSURE, 0)
    # A run that ended at t_max (not closed, not open) says nothing of later times.
    ended = rec.closes[last] | (rec.target[last, OPEN] & rec.expect_event[last])
    beyond = ~ended & jnp.any(ts > t_final + 1e-9 * (1.0 + jnp.abs(t_final)))
    beyond = beyond & (reason == 0)
    row_bits = row_bits.at[last].set(row_bits[last] | jnp.where(beyond, INVALID.BEYOND, 0))
    reason = reason | jnp.where(beyond, INVALID.BEYOND, 0)
    failed = jnp.argmax(row_bits != 0)
    failed_row = jnp.where(reason == 0, -1, failed).astype(jnp.int32)
    return ExactReplay(
        t=ts,
        wound_area=out[:, 0],
        wound_perimeter=out[:, 1],
        closure_time=jnp.where(reason == 0, carry.t_close, jnp.nan),
        event_times=event_times,
        t_final=t_final,
        vertices=y.T,
        valid=reason == 0,
        reason=reason,
        failed_row=failed_row,
    )


def _settled(lambda_w, dtype):
    """When the tension settles (the open stop is armed), traced: `-inf` for a constant."""
    if isinstance(lambda_w, AbstractTension):
        return jnp.asarray(lambda_w.t_settled, dtype)
    return jnp.full((), -jnp.inf, dtype)


def _exact_impl(recorded: RecordedRun, params: Params, y0, ts, adjoint) -> ExactReplay:
    """The replay: one `lax.scan` of `_row` over the schedule's rows, then `_finish`."""
    rec = recorded
    dtype = y0.dtype
    topo0 = jax.tree_util.tree_map(lambda a: a[0], rec.topology)
    # The outcome levels are relative to the initial measure: they move with the vertices.
    m0 = wound_measures(y0, topo0)[rec.k_measure] if rec.watch_wound else jnp.ones((), dtype)
    ctx = _Context(
        rec=rec,
        params=params,
        ts=ts,
        adjoint=adjoint,
        levels=(rec.closure_ratio * m0, rec.open_ratio * m0, m0),
        dt0=None if rec.dt0 is None else jnp.asarray(rec.dt0, dtype),
        t_gate=_settled(params.lambda_w, dtype),
    )
    xs = dict(
        topology={k: getattr(rec.topology, k) for k in topology_fields(rec.topology)},
        kind=rec.kind,
        target=rec.target,
        expect_event=rec.expect_event,
        watch=rec.watch,
        op=rec.op,
        verts=rec.verts,
        l_new=rec.l_new,
        closes=rec.closes,
    )
    nan = jnp.full((), jnp.nan, dtype)
    out0 = jnp.full((ts.shape[0], 2), jnp.nan, dtype)
    carry0 = _Carry(y0, jnp.zeros((), dtype), out0, jnp.array(False), nan,
                    jnp.zeros((), jnp.int32))  # fmt: skip
    carry, (event_times, row_bits) = jax.lax.scan(lambda c, row: _row(ctx, c, row), carry0, xs)
    return _finish(ctx, topo0, carry, event_times, row_bits)


# The trace counter (public equinox API) lets the tests check that runs with different numbers
# of T1s in one capacity bucket share a compilation.
counted_exact = eqx.debug.assert_max_traces(_exact_impl, max_traces=None)
_exact = eqx.filter_jit(counted_exact)
