"""`exact_replay`: a recorded run re-integrated with every event time located, for derivatives.

Each `SEGMENT` row of a `RecordedRun` is one `diffrax.diffeqsolve` from the previous event
time (a traced value) with a `diffrax.Event` on the smallest margin of the conditions that
`simulate` watches; the recorded event is the one that crosses first, so the solve ends at its
root, which diffrax locates with optimistix and differentiates implicitly. The topology changes
between rows are the same differentiable maps as in `simulate`. Composing these gives the
derivative of the run including the shift of every event time (`docs/inference.md`).
"""

from __future__ import annotations

from typing import Literal

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, Bool, Float, Int

from ..dynamics import vector_field
from ..physics import Params, check_per_cell, wound_measures
from ..topology import TOPOLOGY_FIELDS, Topology, t1_positions
from ._schedule import (
    CLOSE,
    COLLAPSE_OP,
    INSTANT,
    OPEN,
    SEGMENT,
    T1_OP,
    RecordedRun,
)

__all__ = ["exact_replay", "ExactReplay", "INVALID", "margins"]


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
    """

    MISSED = 1
    UNSCHEDULED = 2
    PENDING = 4
    NOT_BELOW = 8
    NO_JUMP_CLOSURE = 16
    SOLVER = 32

    @classmethod
    def describe(cls, reason: int) -> list[str]:
        """The names of the bits set in `reason` (host-side)."""
        names = ("MISSED", "UNSCHEDULED", "PENDING", "NOT_BELOW", "NO_JUMP_CLOSURE", "SOLVER")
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


def margins(y, topo: Topology, levels, watch, l_min, k_measure: int, use_t1: bool):
    """The signed margins `simulate` watches, `(2 + E,)`: closure, opening, then every edge.

        closure: (m - close_level) / m0      opening: (open_level - m) / m0
        edge e:  (|r_b - r_a|^2 - l_min^2) / l_min^2  (T1-eligible edges; `inf` otherwise)

    with `m` the wound measure; unwatched levels are `inf`. A segment's event is the first
    zero of their minimum, as in `simulate`; at that root only the crossing margin is active,
    so its implicit derivative is that of the recorded condition alone.
    """
    close_level, open_level, m_scale = levels
    m = wound_measures(y, topo)[k_measure]
    close = jnp.where(watch[CLOSE], (m - close_level) / m_scale, jnp.inf)
    opened = jnp.where(watch[OPEN], (open_level - m) / m_scale, jnp.inf)
    e = topo.edges
    d = y[:, e[:, 1]] - y[:, e[:, 0]]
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
      (default `[t_max]`); a new length compiles anew.
    - `vertices`: initial `(V, 2)` positions (default: the recorded ones; may be traced).
    - `mode`: `"forward"` or `"reverse"`, the autodiff mode the replay will be differentiated
      in (static).
    - `checkpoints`: reverse mode only, the checkpoints per segment of diffrax's
      `RecursiveCheckpointAdjoint` (static). Padding rows cost their residuals too, so fewer
      than diffrax's default (~sqrt(2 max_steps)) is faster on short runs: 64 measured 2x
      faster than the default on an 11-step run and as fast on a 1000-step one.

    **Returns:** an `ExactReplay`.

    **Raises:** `ValueError` for an unknown `mode`, per-cell parameters of the wrong length,
    vertices of the wrong shape or decreasing (concrete) `ts`.
    """
    if mode == "forward":
        adjoint = diffrax.ForwardMode()
    elif mode == "reverse":
        adjoint = diffrax.RecursiveCheckpointAdjoint(checkpoints=int(checkpoints))
    else:
        raise ValueError(f"mode must be 'forward' or 'reverse', got {mode!r}")
    params = recorded.params if params is None else params
    check_per_cell(params, recorded.n_cells)
    x0 = recorded.vertices if vertices is None else vertices
    if jnp.shape(x0) != recorded.vertices.shape:
        raise ValueError(f"vertices must have shape {recorded.vertices.shape}, got {jnp.shape(x0)}")
    ts = jnp.reshape(recorded.t_max, (1,)) if ts is None else ts
    if not isinstance(ts, jax.core.Tracer) and np.any(np.diff(np.asarray(ts).reshape(-1)) < 0):
        raise ValueError("ts must be non-decreasing")
    y0 = jnp.asarray(x0, dtype=jnp.float64).T
    ts = jnp.asarray(ts, dtype=jnp.float64).reshape(-1)
    params = Params(
        gamma=jnp.asarray(params.gamma, jnp.float64),
        p0=jnp.asarray(params.p0, jnp.float64),
        lambda_w=jnp.asarray(params.lambda_w, jnp.float64),
        k=jnp.asarray(params.k, jnp.float64),
    )
    return _exact(recorded, params, y0, ts, adjoint)


def _exact_impl(recorded: RecordedRun, params: Params, y0, ts, adjoint) -> ExactReplay:
    rec = recorded
    solver, controller, n_cells = rec.solver, rec.controller, rec.n_cells
    dtype = y0.dtype
    dt0 = None if rec.dt0 is None else jnp.asarray(rec.dt0, dtype)
    t_max, l_min = rec.t_max, rec.l_min
    topo0 = jax.tree_util.tree_map(lambda a: a[0], rec.topology)
    # The outcome levels are relative to the initial measure: they move with the vertices.
    m0 = wound_measures(y0, topo0)[rec.k_measure] if rec.watch_wound else jnp.ones((), dtype)
    levels = (rec.closure_ratio * m0, rec.open_ratio * m0, m0)
    # `simulate` recognises the condition that stopped a segment to 1e-6 (relative); a change
    # due at the same time is one whose edge is below l_min to the same 1e-6.
    hit_tol = 1e-6

    # The condition decreases through zero (hence `flip=True`). Bisection, as in `simulate`:
    # the minimum of the margins is only piecewise smooth, and within one step it may have a
    # kink (another margin also crossing later in the step) on which Newton cycles; bisection
    # on the step's bracket finds the first crossing. Its root is differentiated implicitly
    # all the same (optimistix's `ImplicitAdjoint` does not depend on the root finder).
    root_finder = optx.Bisection(rtol=1e-10, atol=1e-10, flip=True)

    def mg(y, topo, watch):
        return margins(y, topo, levels, watch, l_min, rec.k_measure, rec.use_t1)

    def body(carry, row):
        y, t, out, started, t_close, reason = carry
        topo = Topology.from_arrays(row["topology"], n_cells, device=True)
        watch, target = row["watch"], row["target"]
        args = (topo, params)

        def cond_fn(t, y, args, **kwargs):
            return jnp.min(mg(y, args[0], watch))

        def integrate(y, t):
            sol = diffrax.diffeqsolve(
                diffrax.ODETerm(vector_field),
                solver,
                t,
                t_max,
                dt0,
                y,
                args=args,
                saveat=diffrax.SaveAt(
                    subs=[
                        diffrax.SubSaveAt(ts=jnp.clip(ts, t, t_max), fn=_wound_obs),
                        diffrax.SubSaveAt(t1=True),
                    ]
                ),
                stepsize_controller=controller,
                event=diffrax.Event(cond_fn, root_finder=root_finder, direction=False),
                max_steps=rec.max_steps,
                adjoint=adjoint,
                throw=False,
            )
            fired = sol.result == diffrax.RESULTS.event_occurred
            ok = fired | (sol.result == diffrax.RESULTS.successful)
            return sol.ys[0], sol.ys[1][-1], sol.ts[1][-1], fired, ok

        def skip(y, t):
            obs = jnp.zeros((ts.shape[0], 2), dtype)
            return obs, y, t, jnp.array(False), jnp.array(True)

        is_seg = row["kind"] == SEGMENT
        is_instant = row["kind"] == INSTANT
        holds = reason == 0  # the schedule held so far: rows after a failure are not run
        m_start = mg(y, topo, watch)
        # A condition already crossed at the start: the event could never fire (a crossing is
        # a sign change), so the segment is not run (it would integrate to t_max for nothing).
        pending = is_seg & holds & ~(jnp.min(m_start) > 0)
        run = is_seg & holds & ~pending
        obs, y_end, t_end, fired, ok = jax.lax.cond(run, integrate, skip, y, t)
        inside = jnp.where(started, ts > t, ts >= t) & (ts <= t_end) & run
        out = jnp.where(inside[:, None], obs, out)
        # Which condition ended the segment: the recorded one must be the smallest margin
        # there (another one that crossed first would have ended it earlier).
        m_end = mg(y_end, topo, watch)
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
        op = row["op"]

        def l2(a, b):
            d = y_end[:, b] - y_end[:, a]
            return d[0] * d[0] + d[1] * d[1]

        l2_op = jnp.where(
            op == T1_OP, l2(u, v), jnp.minimum(jnp.minimum(l2(u, v), l2(v, w)), l2(w, u))
        )
        below = (l2_op - l_min * l_min) / (l_min * l_min) <= 2 * hit_tol
        bits |= jnp.where(is_instant & holds & ~below, INVALID.NOT_BELOW, 0)
        # The topology change at the end of the row (the maps of `simulate`).
        pu, pv = t1_positions(y_end[:, u], y_end[:, v], row["l_new"])
        is_t1 = op == T1_OP
        y_new = y_end.at[:, u].set(jnp.where(is_t1, pu, y_end[:, u]))
        y_new = y_new.at[:, v].set(jnp.where(is_t1, pv, y_new[:, v]))
        c = (y_new[:, u] + y_new[:, v] + y_new[:, w]) / 3.0
        is_c = op == COLLAPSE_OP
        for i in (u, v, w):
            y_new = y_new.at[:, i].set(jnp.where(is_c, c, y_new[:, i]))
        done = (run & fired) | (is_instant & holds)
        t_close = jnp.where(row["closes"] & done & (bits == 0), t_end, t_close)
        started = started | run
        event_time = jnp.where(done | (run & solved & ~expect), t_end, jnp.nan)
        return (y_new, t_end, out, started, t_close, reason | bits), (event_time, bits)

    nan = jnp.full((), jnp.nan, dtype)
    out0 = jnp.full((ts.shape[0], 2), jnp.nan, dtype)
    xs = dict(
        topology={k: getattr(rec.topology, k) for k in TOPOLOGY_FIELDS},
        kind=rec.kind,
        target=rec.target,
        expect_event=rec.expect_event,
        watch=rec.watch,
        op=rec.op,
        verts=rec.verts,
        l_new=rec.l_new,
        closes=rec.closes,
    )
    carry0 = (y0, jnp.zeros((), dtype), out0, jnp.array(False), nan, jnp.zeros((), jnp.int32))
    (y, t_final, out, _, t_close, reason), (event_times, row_bits) = jax.lax.scan(body, carry0, xs)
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
    bad_jump = jump_close & (reason == 0) & ~(final_obs[rec.k_measure] < levels[0])
    row_bits = row_bits.at[last].set(
        row_bits[last] | jnp.where(bad_jump, INVALID.NO_JUMP_CLOSURE, 0)
    )
    reason = reason | jnp.where(bad_jump, INVALID.NO_JUMP_CLOSURE, 0)
    failed = jnp.argmax(row_bits != 0)
    failed_row = jnp.where(reason == 0, -1, failed).astype(jnp.int32)
    return ExactReplay(
        t=ts,
        wound_area=out[:, 0],
        wound_perimeter=out[:, 1],
        closure_time=jnp.where(reason == 0, t_close, jnp.nan),
        event_times=event_times,
        t_final=t_final,
        vertices=y.T,
        valid=reason == 0,
        reason=reason,
        failed_row=failed_row,
    )


# The trace counter (public equinox API) lets the tests check that runs with different numbers
# of T1s in one capacity bucket share a compilation.
counted_exact = eqx.debug.assert_max_traces(_exact_impl, max_traces=None)
_exact = eqx.filter_jit(counted_exact)
