"""Jitted pieces of the dynamics: the vector field, wound observables and one diffrax segment.

Everything here is pure JAX and runs under `jit`; the host loop that strings segments together
and performs topology changes lives in `_simulate.py`.
"""

from __future__ import annotations

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from ._batch import batched_forces, min_edge_length2
from ._energy import energy_xy
from ._params import Params
from ._topology import Topology

# Incremented each time `_segment` is traced: the tests use it to check that T1s (which change
# topology values, not shapes) never recompile.
TRACE_COUNT = 0


def vector_field(t, y, args):
    """Overdamped dynamics (Eq. 4): dr/dt = -dF/dr on mobile vertices, `y` of shape (2, V)."""
    topo, params = args[0], args[1]
    return -jax.grad(energy_xy)(y, topo, params) * topo.mobile[None, :]


def wound_polygon_measures(y, wound_idx, wound_scale):
    """Area and perimeter (units of sqrt(mean A0)) of the wound from its padded vertex list.

    `wound_idx` lists the wound's vertices in order, padded by repeating its first vertex, so the
    padding adds zero-length edges and zero shoelace terms. This is much cheaper per step than the
    full face sums, which is why the events use it.
    """
    a = y[:, wound_idx]
    b = jnp.roll(a, -1, axis=1)
    area = 0.5 * jnp.sum(a[0] * b[1] - a[1] * b[0])
    d = b - a
    d2 = d[0] ** 2 + d[1] ** 2
    ok = d2 > 0
    perim = jnp.sum(jnp.where(ok, jnp.sqrt(jnp.where(ok, d2, 1.0)), 0.0))
    return area, perim * wound_scale


def batched_vector_field(t, y, args):
    """`vector_field` whose `vmap` evaluates the batch as one disjoint network (`_batch`)."""
    return batched_forces(y, args[0], args[1])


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
    # Forces through `vmjax._batch.batched_forces` (fast under `vmap`; used by `sweep`), and
    # whether to save the energy (a full energy evaluation per saved point).
    batched: bool = False
    save_energy: bool = True


def _observables(t, y, args):
    topo, params, wound_idx = args
    area, perim = wound_polygon_measures(y, wound_idx, topo.wound_scale)
    return jnp.stack([area, perim, energy_xy(y, topo, params)])


def _wound_observables(t, y, args):
    topo, _, wound_idx = args
    return jnp.stack(wound_polygon_measures(y, wound_idx, topo.wound_scale))


def segment_impl(
    cfg: SegmentConfig,
    y0,
    t0,
    t1,
    topo: Topology,
    params: Params,
    wound_idx,
    close_level,
    open_level,
    m_scale,
    l_min,
    ts_save,
    ts_snap,
):
    """Integrate from `t0` towards `t1`, stopping early on a T1 candidate, closure or opening.

    **Returns:** a dict with the final time and state, the saved observables at
    `clip(ts_save, t0, t1)` (wound area, perimeter, energy; `inf` after an early stop), the
    snapshots, the event mask `(t1, closed, opened)`, the diffrax result and the step count.
    """
    global TRACE_COUNT
    TRACE_COUNT += 1
    args = (topo, params, wound_idx)
    k = 0 if cfg.measure == "area" else 1
    ftype = jnp.result_type(float)
    # Relative tolerance with which the condition that stopped a segment is recognised (the
    # bisection leaves a margin of ~1e-10 in float64, ~1e-5 in float32).
    hit_tol = 1e-6 if y0.dtype == jnp.float64 else 1e-3

    def margins(y, args):
        """Signed margins of the stop conditions (relative units); the event is their min."""
        out = []
        if cfg.watch_wound:
            m = wound_polygon_measures(y, args[2], args[0].wound_scale)[k]
            out += [(m - close_level) / m_scale, (open_level - m) / m_scale]
        if cfg.use_t1:
            if cfg.batched:
                l2min = min_edge_length2(y, args[0].edges, args[0].t1_ok)
            else:
                e = args[0].edges
                d = y[:, e[:, 1]] - y[:, e[:, 0]]
                l2min = jnp.min(jnp.where(args[0].t1_ok, d[0] * d[0] + d[1] * d[1], jnp.inf))
            out.append((l2min - l_min * l_min) / (l_min * l_min))
        return out

    event = None
    if cfg.watch_wound or cfg.use_t1:
        # One real-valued condition, the smallest margin: closure, opening and the shortest
        # eligible edge reaching l_min all become one zero crossing, located by bisection on
        # the step's bracket (Newton could leave the bracket where the measure is not monotone
        # within a step). Event times to ~1e-10 (float64) or 1e-5 (float32).
        def cond(t, y, args, **kwargs):
            return jnp.min(jnp.stack(margins(y, args))).astype(ftype)

        # The condition decreases through zero (`direction=False`), hence `flip=True`; a fixed
        # flip also skips the bracket check, which under `vmap` would fail on the members whose
        # event did not fire (diffrax root-finds them too, on `t_next - t`, with a root at the
        # bracket's end).
        root_tol = 1e-10 if y0.dtype == jnp.float64 else 1e-5
        event = diffrax.Event(
            cond,
            root_finder=optx.Bisection(rtol=root_tol, atol=root_tol, flip=True),
            direction=False,
        )
    obs_fn = _observables if cfg.save_energy else _wound_observables
    field = batched_vector_field if cfg.batched else vector_field
    subs = [
        diffrax.SubSaveAt(ts=jnp.clip(ts_save, t0, t1), fn=obs_fn),
        diffrax.SubSaveAt(t1=True),
    ]
    if cfg.n_snapshots:
        subs.append(diffrax.SubSaveAt(ts=jnp.clip(ts_snap, t0, t1)))
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, a: field(t, y, a)),
        cfg.solver,
        t0,
        t1,
        cfg.dt0,
        y0,
        args=args,
        saveat=diffrax.SaveAt(subs=subs),
        stepsize_controller=cfg.controller,
        event=event,
        max_steps=cfg.max_steps,
        throw=False,
    )
    y_end = sol.ys[1][-1]
    stopped = sol.result == diffrax.RESULTS.event_occurred
    mg = margins(y_end, args)
    full_mask = [jnp.array(False)] * 3  # (t1, closed, opened)
    j = 0
    if cfg.watch_wound:
        full_mask[1] = stopped & (mg[0] <= hit_tol)
        full_mask[2] = stopped & (mg[1] <= hit_tol) & ~full_mask[1]
        j = 2
    if cfg.use_t1:
        full_mask[0] = stopped & (mg[j] <= hit_tol) & ~full_mask[1] & ~full_mask[2]
    return dict(
        t_end=sol.ts[1][-1],
        y=y_end,
        obs_end=obs_fn(None, y_end, args),
        obs=sol.ys[0],
        snaps=sol.ys[2] if cfg.n_snapshots else jnp.zeros((0,)),
        mask=jnp.stack(full_mask),
        result=sol.result._value,
        n_steps=sol.stats["num_steps"],
    )


segment = eqx.filter_jit(segment_impl)
