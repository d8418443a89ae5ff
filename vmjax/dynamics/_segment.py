"""Jitted pieces of the dynamics: the vector field, the saved observables and one diffrax segment.

Everything here is pure JAX and runs under `jit`; the host loop that strings segments together
and performs topology changes is `simulate` (and, for many runs at once, `vmjax.sweep`).
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from .._results import RESULTS
from ..physics import Params, energy_xy, star_margin, wound_measures
from ..physics.internal import (
    batched_forces,
    batched_star_margin,
    edge_shift,
    edge_vectors,
    min_edge_length2,
)
from ..topology import Topology
from ._watch import WatchedEuler


def vector_field(t, y, args):
    """Overdamped dynamics (Eq. 4): dr/dt = -dF(r, t)/dr on mobile vertices, `y` of shape
    (2, V) (the energy depends on t only through a tension profile lambda_W(t))."""
    topo, params = args[0], args[1]
    return -jax.grad(energy_xy)(y, topo, params, t) * topo.mobile[None, :]


def batched_vector_field(t, y, args):
    """`vector_field` whose `vmap` evaluates the batch as one disjoint network."""
    return batched_forces(t, y, args[0], args[1])


def observables(t, y, args):
    """Wound area, wound perimeter and total energy (the saved series of a run)."""
    topo, params = args[0], args[1]
    area, perim = wound_measures(y, topo)
    return jnp.stack([area, perim, energy_xy(y, topo, params, t)])


def _wound_observables(t, y, args):
    return jnp.stack(wound_measures(y, args[0]))


class SegmentConfig(eqx.Module):
    """Static configuration of one integration segment (hashable; part of the jit cache key)."""

    solver: diffrax.AbstractSolver
    controller: diffrax.AbstractStepSizeController
    dt0: float | None
    max_steps: int
    measure: str  # "area" or "perimeter"
    use_t1: bool
    watch_wound: bool
    n_snapshots: int
    # Stop when a face's star margin reaches zero (the host then checks it for a fold).
    watch_folds: bool = True
    # Forces through `vmjax.physics.internal.batched_forces` (fast under `vmap`; used by
    # `sweep`), and whether to save the energy (a full energy evaluation per saved point).
    batched: bool = False
    save_energy: bool = True


def segment_impl(
    cfg: SegmentConfig,
    y0,
    t0,
    t1,
    topo: Topology,
    params: Params,
    close_level,
    open_level,
    m_scale,
    l_min,
    ts_save,
    ts_snap,
    t_open=None,
):
    """Integrate from `t0` towards `t1`, stopping early on a T1 candidate, closure or opening.

    `t_open` is when the open stop is armed (a tension profile's `t_settled`; `-inf` for a
    constant tension, also when `None`): the opening margin is
    `max((open_level - m) / m_scale, t_open - t)` (`open_margin`: positive before `t_open`,
    the level's after, continuous), so a wound above the level when the tension settles stops
    the segment at `t_open` itself.

    **Returns:** a dict with the final time and state, the saved observables at
    `clip(ts_save, t0, t1)` (wound area, perimeter, energy; `inf` after an early stop), the
    snapshots, the event mask `(t1, closed, opened, fold)`, the result (a `vmjax.RESULTS` item) with
    `ok` (finished or stopped by an event) and `budget` (stopped by the step limit), the
    number of steps, and `watch`: with `WatchedEuler`, its accuracy watch (0 otherwise).
    """
    args = (topo, params)
    t_open = jnp.asarray(-jnp.inf if t_open is None else t_open, y0.dtype)
    margins, event = _stop_conditions(
        cfg, close_level, open_level, m_scale, l_min, t_open, y0.dtype
    )
    obs_fn = observables if cfg.save_energy else _wound_observables
    field = batched_vector_field if cfg.batched else vector_field
    subs = [
        diffrax.SubSaveAt(ts=jnp.clip(ts_save, t0, t1), fn=obs_fn),
        diffrax.SubSaveAt(t1=True),
    ]
    if cfg.n_snapshots:
        subs.append(diffrax.SubSaveAt(ts=jnp.clip(ts_snap, t0, t1)))
    watched = isinstance(cfg.solver, WatchedEuler)  # its state holds the accuracy watch
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, a: field(t, y, a)),
        cfg.solver,
        t0,
        t1,
        cfg.dt0,
        y0,
        args=args,
        saveat=diffrax.SaveAt(subs=subs, solver_state=watched),
        stepsize_controller=cfg.controller,
        event=event,
        max_steps=cfg.max_steps,
        throw=False,
    )
    y_end = sol.ys[1][-1]
    mask = _stop_mask(cfg, sol.result, margins(sol.ts[1][-1], y_end, args), y0.dtype)
    result = RESULTS.promote(sol.result)
    return dict(
        t_end=sol.ts[1][-1],
        y=y_end,
        obs_end=obs_fn(sol.ts[1][-1], y_end, args),
        obs=sol.ys[0],
        snaps=sol.ys[2] if cfg.n_snapshots else jnp.zeros((0,)),
        mask=mask,
        result=result,
        ok=(result == RESULTS.successful) | (result == RESULTS.event_occurred),
        budget=result == RESULTS.max_steps_reached,
        n_steps=sol.stats["num_steps"],
        watch=sol.solver_state[1] if watched else jnp.zeros((), y0.dtype),
    )


def open_margin(m, open_level, m_scale, t, t_open):
    """The opening stop's margin at time `t`: `max((open_level - m) / m_scale, t_open - t)`.

    Positive before `t_open` (the open stop is not armed while a tension profile builds up),
    the level's margin after it; continuous, so the event's root is `t_open` itself when the
    wound is above the level then, and its implicit derivative is `d t / d t_open = 1`."""
    return jnp.maximum((open_level - m) / m_scale, t_open - t)


def _stop_conditions(cfg: SegmentConfig, close_level, open_level, m_scale, l_min, t_open, dtype):
    """`(margins, event)`: the signed margins of the stop conditions at `(t, y)`, and the
    diffrax `Event` that fires when the smallest of them reaches zero (`None` if nothing is
    watched)."""
    k = 0 if cfg.measure == "area" else 1
    ftype = jnp.result_type(float)

    def margins(t, y, args):
        """Signed margins of the stop conditions (relative units); the event is their min."""
        out = []
        if cfg.watch_wound:
            m = wound_measures(y, args[0])[k]
            opening = open_margin(m, open_level, m_scale, t, t_open)
            out += [(m - close_level) / m_scale, opening]
        if cfg.use_t1:
            if cfg.batched:
                topo = args[0]
                l2min = min_edge_length2(y, topo.edges, topo.t1_ok, edge_shift(topo))
            else:
                d = edge_vectors(y, args[0])
                l2min = jnp.min(jnp.where(args[0].t1_ok, d[0] * d[0] + d[1] * d[1], jnp.inf))
            out.append((l2min - l_min * l_min) / (l_min * l_min))
        if cfg.watch_folds:
            out.append((batched_star_margin if cfg.batched else star_margin)(y, args[0]))
        return out

    if not (cfg.watch_wound or cfg.use_t1 or cfg.watch_folds):
        return margins, None

    # One real-valued condition, the smallest margin: closure, opening and the shortest
    # eligible edge reaching l_min all become one zero crossing, located by bisection on the
    # step's bracket (Newton could leave the bracket where the measure is not monotone within a
    # step). Event times to ~1e-10 (float64) or 1e-5 (float32).
    def cond(t, y, args, **kwargs):
        return jnp.min(jnp.stack(margins(t, y, args))).astype(ftype)

    # The condition decreases through zero (`direction=False`), hence `flip=True`; a fixed flip
    # also skips the bracket check, which under `vmap` would fail on the members whose event did
    # not fire (diffrax root-finds them too, on `t_next - t`, with a root at the bracket's end).
    root_tol = 1e-10 if dtype == jnp.float64 else 1e-5
    event = diffrax.Event(
        cond,
        root_finder=optx.Bisection(rtol=root_tol, atol=root_tol, flip=True),
        direction=False,
    )
    return margins, event


def _stop_mask(cfg: SegmentConfig, result, mg, dtype):
    """Which condition stopped the segment, `(t1, closed, opened, fold)`, from the final
    margins."""
    # Relative tolerance with which the condition that stopped a segment is recognised (the
    # bisection leaves a margin of ~1e-10 in float64, ~1e-5 in float32).
    hit_tol = 1e-6 if dtype == jnp.float64 else 1e-3
    stopped = result == diffrax.RESULTS.event_occurred
    full_mask = [jnp.array(False)] * 4
    j = 0
    if cfg.watch_wound:
        full_mask[1] = stopped & (mg[0] <= hit_tol)
        full_mask[2] = stopped & (mg[1] <= hit_tol) & ~full_mask[1]
        j = 2
    if cfg.use_t1:
        full_mask[0] = stopped & (mg[j] <= hit_tol) & ~full_mask[1] & ~full_mask[2]
        j += 1
    if cfg.watch_folds:
        earlier = full_mask[0] | full_mask[1] | full_mask[2]
        full_mask[3] = stopped & (mg[j] <= hit_tol) & ~earlier
    return jnp.stack(full_mask)


# `simulate`'s jitted segment. The trace counter (public equinox API) lets the tests check that
# T1s, which change topology values but not shapes, never retrace.
counted_segment = eqx.debug.assert_max_traces(segment_impl, max_traces=None)
segment = eqx.filter_jit(counted_segment)
