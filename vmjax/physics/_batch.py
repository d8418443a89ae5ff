"""Forces for a batch of networks, computed as the forces of one disjoint network.

`jax.vmap` of the single-network force is slow on a CPU: the topology's gather indices come out
index-major and XLA transposes back before each block of arithmetic, with strided scatter-adds
(about 2.3x slower per system than a loop; `docs/sweep.md`). A batch of `B` independent
networks is, however, itself one network with `B` components. `batched_forces` is the
single-network force with a `jax.custom_batching.custom_vmap` rule: under `vmap` (as in a
vmapped `diffrax.diffeqsolve`) it offsets each member's vertex and face indices into one flat
disjoint network, takes `jax.grad` of the summed energy once (exact: the members do not
interact) and reshapes back. Each member keeps its own topology values, parameters, time,
step size and events; only the force evaluation is fused.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax.custom_batching import custom_vmap

from ..topology import Topology
from ..topology.internal import image_shifts
from ._energy import energy_from_faces, energy_xy, face_sums, star_margin, star_margins
from ._geometry import edge_images
from ._params import Params


def _disjoint(y, edges):
    """Positions `(B, 2, V)` and edges `(B, E, 2)` of a batch as one disjoint network:
    `(2, B V)` and `(B E, 2)`, vertex `v` of member `b` becoming `b V + v`."""
    n_b, _, n_v = y.shape
    xy = jnp.moveaxis(y, 1, 0).reshape(2, n_b * n_v)
    offset = (jnp.arange(n_b, dtype=edges.dtype) * n_v)[:, None, None]
    return xy, (edges + offset).reshape(-1, 2)


def _flat_images(topo: Topology):
    """The image shifts of a batch of topologies (leaves batched on the first axis) as those
    of its disjoint network, `(2, B E)` each; `None` for fixed rings."""
    if topo.box is None:
        return None
    shifts = image_shifts(topo.offsets, topo.frame_left, topo.frame_right, topo.box)
    return tuple(jnp.moveaxis(s.reshape(-1, 2), -1, 0) for s in shifts)


def flat_forces(t, y, topo: Topology, params: Params):
    """Forces `-dF/dr` of a batch at times `t` `(B,)`: `y` `(B, 2, V)`, every leaf of `topo`
    and `params` batched.

    The members are laid out as one network: vertex `v` of member `b` is `b V + v` and face `f`
    is `b (C + 2) + f`, so the face sums are single `segment_sum`s over all `B E` edges.
    """
    n_b, _, n_v = y.shape
    n_f = topo.n_faces
    xy, edges = _disjoint(y, topo.edges)
    off_f = (jnp.arange(n_b, dtype=topo.left.dtype) * n_f)[:, None]
    left = (topo.left + off_f).reshape(-1)
    right = (topo.right + off_f).reshape(-1)
    images = _flat_images(topo)

    def total(xy):
        area, perim = face_sums(xy, edges, left, right, n_b * n_f, images)
        return energy_from_faces(
            area.reshape(n_b, n_f),
            perim.reshape(n_b, n_f),
            topo.inv_A0,
            topo.inv_sqrt_A0,
            topo.wound_scale,
            params,
            t,
        )

    g = jax.grad(total)(xy)
    return -jnp.moveaxis(g.reshape(2, n_b, n_v), 1, 0) * topo.mobile[:, None, :]


def _single_forces(t, y, topo: Topology, params: Params):
    return -jax.grad(energy_xy)(y, topo, params, t) * topo.mobile[None, :]


@custom_vmap
def _forces(t, y, topo, params):
    return _single_forces(t, y, topo, params)


def shared_forces(t, y, topo: Topology, params: Params):
    """Forces of a batch `y` `(B, 2, V)` (times `t` `(B,)`) of networks that share one
    (unbatched) topology.

    The batch goes on the last axis, `(2, V, B)`: each gather then fetches `B` contiguous
    values per index and each `segment_sum` adds rows of `B`, which vectorises; measured about
    twice as fast per system as the disjoint layout of `flat_forces` (benchmarks/README.md).
    Only `params` (and the positions) are batched.
    """
    xyb = jnp.transpose(y, (1, 2, 0))
    images = edge_images(topo, batch_last=True)

    def total(xyb):
        area, perim = face_sums(xyb, topo.edges, topo.left, topo.right, topo.n_faces, images)
        return energy_from_faces(
            area.T, perim.T, topo.inv_A0, topo.inv_sqrt_A0, topo.wound_scale, params, t
        )

    g = jax.grad(total)(xyb)
    return -jnp.transpose(g, (2, 0, 1)) * topo.mobile[None, None, :]


def _any_batched(tree) -> bool:
    return any(jax.tree.leaves(tree))


def _bcast(axis_size, tree, batched):
    def f(x, b):
        return x if b else jnp.broadcast_to(x, (axis_size,) + jnp.shape(x))

    return jax.tree.map(f, tree, batched)


@_forces.def_vmap
def _forces_vmap(axis_size, in_batched, t, y, topo, params):
    t_b, y_b, topo_b, params_b = in_batched
    t = _bcast(axis_size, t, t_b)
    y = _bcast(axis_size, y, y_b)
    params = _bcast(axis_size, params, params_b)
    if not _any_batched(topo_b):
        return shared_forces(t, y, topo, params), True
    return flat_forces(t, y, _bcast(axis_size, topo, topo_b), params), True


def batched_forces(t, y, topo: Topology, params: Params):
    """Forces `-dF/dr` on `y` `(2, V)` at time `t`; under `vmap`, evaluated as one disjoint
    network.

    Forward only (the sweep does not differentiate through its solves: `vmjax.replay` does).
    """
    return _forces(t, y, topo, params)


def _min_edge2(y, edges, ok, shift=None):
    d = y[:, edges[:, 1]] - y[:, edges[:, 0]]
    if shift is not None:
        d = d + shift
    return jnp.min(jnp.where(ok, d[0] * d[0] + d[1] * d[1], jnp.inf), axis=-1)


@custom_vmap
def _min_edge2_cv(y, edges, ok):
    return _min_edge2(y, edges, ok)


@custom_vmap
def _min_edge2_shift_cv(y, edges, ok, shift):
    return _min_edge2(y, edges, ok, shift)


def _min_edge2_batch(axis_size, in_batched, y, edges, ok, shift=None):
    y = _bcast(axis_size, y, in_batched[0])
    n_b = y.shape[0]
    if not any(in_batched[1:]):  # shared topology: batch on the last axis
        xyb = jnp.transpose(y, (1, 2, 0))
        d = xyb[:, edges[:, 1]] - xyb[:, edges[:, 0]]
        if shift is not None:
            d = d + shift[:, :, None]
        l2 = jnp.where(ok[:, None], d[0] * d[0] + d[1] * d[1], jnp.inf)
        return jnp.min(l2, axis=0), True
    rest = (edges, ok) if shift is None else (edges, ok, shift)
    rest = _bcast(axis_size, rest, tuple(in_batched[1:]))
    edges, ok = rest[0], rest[1]
    xy, flat = _disjoint(y, edges)
    d = xy[:, flat[:, 1]] - xy[:, flat[:, 0]]
    if shift is not None:  # (B, 2, E) -> (2, B E)
        d = d + jnp.moveaxis(rest[2], 1, 0).reshape(2, -1)
    l2 = jnp.where(ok.reshape(-1), d[0] * d[0] + d[1] * d[1], jnp.inf)
    return jnp.min(l2.reshape(n_b, -1), axis=-1), True


@_min_edge2_cv.def_vmap
def _min_edge2_vmap(axis_size, in_batched, y, edges, ok):
    return _min_edge2_batch(axis_size, in_batched, y, edges, ok)


@_min_edge2_shift_cv.def_vmap
def _min_edge2_shift_vmap(axis_size, in_batched, y, edges, ok, shift):
    return _min_edge2_batch(axis_size, in_batched, y, edges, ok, shift)


def min_edge_length2(y, edges, ok, shift=None):
    """Smallest squared length of the edges where `ok`; under `vmap`, as one disjoint network.
    `shift` `(2, E)`: the edges' image shifts in a periodic network (`n L`, the end's image
    less the start's, `edge_images`)."""
    if shift is None:
        return _min_edge2_cv(y, edges, ok)
    return _min_edge2_shift_cv(y, edges, ok, shift)


@custom_vmap
def _star_cv(y, topo):
    return star_margin(y, topo)


@_star_cv.def_vmap
def _star_vmap(axis_size, in_batched, y, topo):
    y = _bcast(axis_size, y, in_batched[0])
    if not _any_batched(in_batched[1]):  # shared topology: batch on the last axis
        return star_margin(jnp.transpose(y, (1, 2, 0)), topo), True
    topo = _bcast(axis_size, topo, in_batched[1])
    n_b, n_f = y.shape[0], topo.n_faces
    xy, edges = _disjoint(y, topo.edges)
    off_f = (jnp.arange(n_b, dtype=topo.left.dtype) * n_f)[:, None]
    m = star_margins(
        xy,
        edges,
        (topo.left + off_f).reshape(-1),
        (topo.right + off_f).reshape(-1),
        topo.star_left.reshape(-1),
        topo.star_right.reshape(-1),
        topo.watch_left.reshape(-1),
        topo.watch_right.reshape(-1),
        n_b * n_f,
        _flat_images(topo),
    )
    return jnp.min(m.reshape(n_b, -1), axis=-1), True


def batched_star_margin(y, topo: Topology):
    """`star_margin` of `y` `(2, V)`; under `vmap`, one disjoint network or the batch last."""
    return _star_cv(y, topo)
