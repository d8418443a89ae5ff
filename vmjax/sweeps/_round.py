"""The jitted round of a sweep: every slot's integration at once, sharded over the devices.

Two kinds: the fixed-step round (`fixed_round_fn`, explicit Euler: `vmjax.sweeps._kernel`),
and, for adaptive solvers, a `vmap` of `simulate`'s own diffrax segment (`round_fn`). Both are
split over the local devices by `jax.shard_map` (each device runs its share of the slots, with
its own loop trip count and no communication) and cached per configuration. The fixed-step
round's inputs and outputs travel packed (`Packing`: one array per dtype).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..dynamics.internal import SegmentConfig, segment_impl
from ..physics import Params
from ..topology import TOPOLOGY_FIELDS, Topology
from ._kernel import FixedStepConfig, RoundState, fixed_step_round

#: The outputs of a (`vmap`) round that the host reads, per member.
ROUND_OUTPUTS = ("t_end", "y", "obs", "obs_end", "mask", "result", "ok", "budget", "n_steps")


def _member_segment(cfg, l_min, ts, y0, topo, st: RoundState):
    params = Params(gamma=st.gamma, p0=st.p0, lambda_w=st.tension, k=st.k)
    out = segment_impl(
        cfg, y0, st.t, st.t_end, topo, params, st.close, st.open, st.m0, l_min, ts, ts[:1],
        st.t_open,
    )  # fmt: skip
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
def round_fn(
    cfg: SegmentConfig, n_cells: int, devices: tuple, shared: bool, fields=TOPOLOGY_FIELDS
):
    """The jitted round of an adaptive solver: vmap of one member's segment.

    With `shared`, one topology (unbatched) serves every member, and the forces take the
    faster batch-last layout (`vmjax.physics.internal.shared_forces`).

    The returned function takes `(l_min, ts, topology_leaves, y0, state)`, the last two (and
    the topology unless `shared`) batched over the slots (`state` a `RoundState`; the leaves
    those of `fields`, with the image offsets of a periodic batch), and returns the
    `ROUND_OUTPUTS`.
    """

    def batch(l_min, ts, topo_leaves, y0, state):
        topo = Topology(**dict(zip(fields, topo_leaves)), n_cells=n_cells)
        f = jax.vmap(
            lambda tp, y, st: _member_segment(cfg, l_min, ts, y, tp, st),
            in_axes=(None if shared else 0, 0, 0),
        )
        return f(topo, y0, state)

    rep, bat = jax.P(), jax.P("batch")
    specs = (rep, rep, rep if shared else bat, bat, bat)
    return jax.jit(_sharded(batch, devices, specs))


class Packing(NamedTuple):
    """How a pytree of arrays with the slots on their first axis travels as a few arrays, one
    per dtype, `(slots, n)` (hashable: part of a compiled round's identity).

    A round's inputs are some 40 arrays; sent to 2 devices one by one they cost ~6 ms a round,
    packed ~1 ms (`docs/sweep.md`). `pack` on the host (numpy), `unpack` in the round (JAX) or
    on the host, with the same slices.
    """

    treedef: object
    leaves: tuple  # per leaf: (dtype, trailing shape, group, start, stop)
    groups: tuple  # the dtypes, one packed array each

    @classmethod
    def of(cls, tree) -> Packing:
        """The packing of `tree` (arrays or `jax.ShapeDtypeStruct`s, slots first)."""
        leaves, treedef = jax.tree.flatten(tree)
        groups: list = []
        sizes: dict = {}
        spec = []
        for a in leaves:
            dt = np.dtype(a.dtype).str
            if dt not in sizes:
                groups.append(dt)
                sizes[dt] = 0
            n = int(np.prod(a.shape[1:], dtype=np.int64))
            spec.append((dt, tuple(a.shape[1:]), groups.index(dt), sizes[dt], sizes[dt] + n))
            sizes[dt] += n
        return cls(treedef, tuple(spec), tuple(groups))

    def pack(self, tree, xp=np) -> tuple:
        leaves = jax.tree.leaves(tree)
        n_b = leaves[0].shape[0]
        parts: list[list] = [[] for _ in self.groups]
        for a, (_, _, g, _, _) in zip(leaves, self.leaves):
            parts[g].append(xp.reshape(a, (n_b, -1)))
        return tuple(xp.concatenate(p, axis=1) for p in parts)

    def unpack(self, arrays):
        n_b = arrays[0].shape[0]
        leaves = [
            arrays[g][:, start:stop].reshape((n_b,) + shape)
            for _, shape, g, start, stop in self.leaves
        ]
        return jax.tree.unflatten(self.treedef, leaves)


@functools.lru_cache(maxsize=16)
def fixed_round_fn(cfg: FixedStepConfig, solver, controller, devices: tuple, packing: Packing):
    """The jitted fixed-step round over every slot (`vmjax.sweeps._kernel.fixed_step_round`):
    a function of `(scalars, shared_topology, packed)`, with `packed` the `packing` of
    `(topology, y, state, ctrl, fresh)` (slots first; `topology` is `None` there when
    `cfg.shared`, and the one topology of every slot is `shared_topology`), returning the
    kernel's outputs packed, with `out_packing(...)` their packing."""
    kernel = fixed_step_round(cfg, solver, controller)

    def packed_round(scalars, shared_topo, arrays):
        topo, y, state, ctrl, fresh = packing.unpack(arrays)
        out = kernel(scalars, shared_topo if cfg.shared else topo, y, state, ctrl, fresh)
        return Packing.of(out).pack(out, jnp)

    rep, bat = jax.P(), jax.P("batch")
    fn = jax.jit(_sharded(packed_round, devices, (rep, rep, bat)))
    return fn, functools.partial(_out_packing, kernel, packing, cfg.shared)


def _out_packing(kernel, packing: Packing, shared: bool, scalars, shared_topo, arrays):
    """The packing of the round's outputs (by its shapes: nothing runs)."""

    def unpacked(scalars, shared_topo, arrays):
        topo, y, state, ctrl, fresh = packing.unpack(arrays)
        return kernel(scalars, shared_topo if shared else topo, y, state, ctrl, fresh)

    return Packing.of(jax.eval_shape(unpacked, scalars, shared_topo, arrays))


def batch_sharding(devices: tuple):
    """The sharding of an input split over the devices along its first (slot) axis."""
    from jax.sharding import Mesh, NamedSharding

    return NamedSharding(Mesh(np.array(devices), ("batch",)), jax.P("batch"))


def replicated(devices: tuple):
    """The sharding of an input every device reads whole (a shared topology)."""
    from jax.sharding import Mesh, NamedSharding

    return NamedSharding(Mesh(np.array(devices), ("batch",)), jax.P())
