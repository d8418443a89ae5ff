"""The jitted round of a sweep: every slot's segment at once, vmapped and sharded over devices."""

from __future__ import annotations

import functools

import jax
import numpy as np

from ..dynamics import SegmentConfig, segment_impl
from ..physics import Params
from ..topology import TOPOLOGY_FIELDS, Topology

__all__ = ["round_fn", "ROUND_OUTPUTS"]

#: The outputs of a round that the host reads, per member.
ROUND_OUTPUTS = ("t_end", "y", "obs", "obs_end", "mask", "result", "ok", "budget", "n_steps")


def _member_segment(cfg, t_max, l_min, ts, y0, t0, topo, par, close, opn, m0):
    params = Params(gamma=par[0], p0=par[1], lambda_w=par[2], k=par[3])
    out = segment_impl(cfg, y0, t0, t_max, topo, params, close, opn, m0, l_min, ts, ts[:1])
    return {k: out[k] for k in ROUND_OUTPUTS}


# A handful of configurations per process at most (one per solver, capacity and layout); the
# bound keeps a long-lived process that sweeps many setups from holding every compilation.
@functools.lru_cache(maxsize=16)
def round_fn(cfg: SegmentConfig, n_cells: int, devices: tuple, shared: bool):
    """The jitted round: vmap of one member's segment, sharded over `devices` by `shard_map`.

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

    if len(devices) > 1:
        from jax.sharding import Mesh
        from jax.sharding import PartitionSpec as P

        mesh = Mesh(np.array(devices), ("batch",))
        rep, bat = P(), P("batch")
        batch = jax.shard_map(
            batch,
            mesh=mesh,
            in_specs=(rep, rep, rep, rep if shared else bat) + (bat,) * 6,
            out_specs=bat,
            check_vma=False,
        )
    return jax.jit(batch)
