"""The jitted round of a sweep: every slot's integration at once, sharded over the devices.

Two kinds: the fixed-step round (`fixed_round_fn`, explicit Euler: `vmjax.sweeps._kernel`),
and, for adaptive solvers, a `vmap` of `simulate`'s own diffrax segment (`round_fn`). Both are
split over the local devices by `jax.shard_map` (each device runs its share of the slots, with
its own loop trip count and no communication) and cached per configuration.
"""

from __future__ import annotations

import functools

import jax
import numpy as np

from ..dynamics import SegmentConfig, segment_impl
from ..physics import Params
from ..topology import TOPOLOGY_FIELDS, Topology
from ._kernel import FixedStepConfig, fixed_step_round

__all__ = ["round_fn", "fixed_round_fn", "replicated", "ROUND_OUTPUTS"]

#: The outputs of a (`vmap`) round that the host reads, per member.
ROUND_OUTPUTS = ("t_end", "y", "obs", "obs_end", "mask", "result", "ok", "budget", "n_steps")


def _member_segment(cfg, t_max, l_min, ts, y0, t0, topo, par, close, opn, m0):
    params = Params(gamma=par[0], p0=par[1], lambda_w=par[2], k=par[3])
    out = segment_impl(cfg, y0, t0, t_max, topo, params, close, opn, m0, l_min, ts, ts[:1])
    return {k: out[k] for k in ROUND_OUTPUTS}


def _sharded(fn, devices, in_specs):
    """`fn` split over `devices` along the slot axis (`shard_map`; no communication)."""
    if len(devices) == 1:
        return fn
    from jax.sharding import Mesh

    return jax.shard_map(
        fn,
        mesh=Mesh(np.array(devices), ("batch",)),
        in_specs=in_specs,
        out_specs=jax.P("batch"),
        check_vma=False,
    )


# A handful of configurations per process at most (one per solver, capacity and layout); the
# bound keeps a long-lived process that sweeps many setups from holding every compilation.
@functools.lru_cache(maxsize=16)
def round_fn(cfg: SegmentConfig, n_cells: int, devices: tuple, shared: bool):
    """The jitted round of an adaptive solver: vmap of one member's segment.

    With `shared`, one topology (unbatched) serves every member, and the forces take the
    faster batch-last layout (`vmjax.physics.shared_forces`).

    The returned function takes `(t_max, l_min, ts, topology_leaves, y0, t0, params, close,
    open, m0)`, the last six batched over the slots (`params` as `(gamma, p0, lambda_w, k)`
    rows), and returns the `ROUND_OUTPUTS`.
    """

    def batch(t_max, l_min, ts, topo_leaves, y0, t0, par, close, opn, m0):
        topo = Topology(**dict(zip(TOPOLOGY_FIELDS, topo_leaves)), n_cells=n_cells)
        f = jax.vmap(
            lambda tp, *a: _member_segment(cfg, t_max, l_min, ts, a[0], a[1], tp, *a[2:]),
            in_axes=(None if shared else 0, 0, 0, 0, 0, 0, 0),
        )
        return f(topo, y0, t0, par, close, opn, m0)

    rep, bat = jax.P(), jax.P("batch")
    specs = (rep, rep, rep, rep if shared else bat) + (bat,) * 6
    return jax.jit(_sharded(batch, devices, specs))


@functools.lru_cache(maxsize=16)
def fixed_round_fn(cfg: FixedStepConfig, solver, controller, devices: tuple):
    """The jitted fixed-step round over every slot (`vmjax.sweeps._kernel.fixed_step_round`):
    a function of `(scalars, topology, y, state, ctrl, fresh)`, slots first (the topology's
    leaves too unless `cfg.shared`), returning the kernel's outputs, slots first."""
    kernel = fixed_step_round(cfg, solver, controller)
    rep, bat = jax.P(), jax.P("batch")
    specs = (rep, rep if cfg.shared else bat, bat, bat, bat, bat)
    return jax.jit(_sharded(kernel, devices, specs))


def replicated(devices: tuple):
    """The sharding of an input every device reads whole (a shared topology)."""
    from jax.sharding import Mesh, NamedSharding

    return NamedSharding(Mesh(np.array(devices), ("batch",)), jax.P())
