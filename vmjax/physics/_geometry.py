"""The edge vectors and face corners of a network, periodic or not: the one place that knows.

Every measure of the model (a face's area and perimeter, the wound's, an edge's length, a star
point's triangles) is taken on the corners of a face. With a fixed outer ring these are the
vertex positions. In a periodic network (`docs/periodic.md`) an edge `a -> b` is
`r_b + n L - r_a` (its integer image offset `n`, the box `L`), and a face's corners are its
vertices unwrapped from its first one: `r_a + m L` with the frame `m` of the vertex in that
face's outline (`vmjax.topology.image_shifts`). The functions here give the unique edges' ends
in the outline of their left face and the shift to their right face's (`edge_geometry`), the
edge vectors (`edge_vectors`), the wound's unwrapped cycle (`wound_corners`) and the minimum
image (`minimum_image`); the energy, the star margins, the events, the sweeps' rounds and the
replays all take their geometry from them. A fixed ring costs nothing extra: its `Topology` has
no offsets (`None`), and these functions return the positions themselves.

Positions are coordinate-major, `(2, V)`, or with the batch last, `(2, V, B)`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..topology import Topology, t1_positions
from ..topology.internal import image_shifts


class EdgeGeometry(NamedTuple):
    """The unique edges `a -> b` of a network at some positions.

    **Fields:** `a`, `b`: `(2, E, ...)` the edge's start and end as corners of its left face;
    `right`: `(2, E, ...)` what to add to them to have the right face's corners, or `None` (a
    fixed ring: they are the same). `d = b - a` is the edge vector in both faces.
    """

    a: jax.Array
    b: jax.Array
    right: jax.Array | None


def edge_images(topo: Topology, batch_last: bool = False):
    """The image shifts `(start, end, right)` of the edges' ends, coordinate-major `(2, E)`
    (with a trailing axis of 1 with `batch_last`), or `None` for a fixed ring
    (`vmjax.topology.image_shifts`)."""
    if topo.box is None:
        return None
    shifts = image_shifts(topo.offsets, topo.frame_left, topo.frame_right, topo.box)
    out = tuple(jnp.moveaxis(s, -1, 0) for s in shifts)
    return tuple(s[..., None] for s in out) if batch_last else out


def edge_shift(topo: Topology):
    """The image shift `n L` of every edge's end relative to its start, `(2, E)`, or `None`
    for a fixed ring: the edge `a -> b` is `r_b - r_a` plus this."""
    if topo.box is None:
        return None
    return jnp.moveaxis(topo.offsets.astype(topo.box.dtype) * topo.box[..., None, :], -1, -2)


def edge_geometry(xy, topo: Topology, images=None) -> EdgeGeometry:
    """The edges' ends at positions `xy` `(2, V)` or `(2, V, B)` (`EdgeGeometry`).

    `images` are the edges' image shifts if already made (`edge_images`, or a flat batch's);
    by default those of `topo` (with a batch axis in `xy`, for a topology shared by the batch).
    """
    edges = topo.edges
    if images is None:
        images = edge_images(topo, batch_last=xy.ndim > 2)
    return edge_ends(xy, edges, images)


def edge_ends(xy, edges, images) -> EdgeGeometry:
    """`edge_geometry` from the edges `(E, 2)` and their `images` (`None` for a fixed ring)."""
    a = xy[:, edges[:, 0]]
    b = xy[:, edges[:, 1]]
    if images is None:
        return EdgeGeometry(a, b, None)
    start, end, right = images
    return EdgeGeometry(a + start, b + end, right)


def edge_vectors(xy, topo: Topology):
    """The edge vectors `r_b - r_a` (`+ n L` across the seam) `(2, E, ...)`."""
    g = edge_geometry(xy, topo)
    return g.b - g.a


def minimum_image(d, box):
    r"""The minimum image $d - L\,\mathrm{round}(d / L)$ of displacements `d` `(2, ...)` in the
    box `(2,)` (`vmjax.mesh.minimum_image`, coordinate-major and in JAX); a zero side (a fixed
    ring batched with periodic networks) leaves its axis unchanged. `round` has zero
    derivative, so the result's derivative is that of `d`."""
    L = box.reshape((2,) + (1,) * (d.ndim - 1))
    safe = jnp.where(L > 0, L, 1.0)
    return d - L * jnp.round(d / safe)


def unwrap_cycle(p, box):
    """A closed cycle of points `p` `(2, W, ...)` unwrapped from its first by minimum-image
    steps, relative to that first point, and the steps: `(corners - p_0, steps)`. A repeated
    point (the wound's padding) is a zero step."""
    steps = minimum_image(jnp.roll(p, -1, axis=1) - p, box)
    rel = jnp.cumsum(steps, axis=1) - steps
    return rel, steps


def wound_corners(xy, topo: Topology):
    """The wound's padded cycle `(2, W, ...)` and the next corner of each, `(p, q)`: its
    vertices, or in a periodic network its corners relative to the first one, unwrapped by
    minimum-image steps (every wound edge is shorter than half the box)."""
    p = xy[:, topo.wound]
    if topo.box is None:
        return p, jnp.roll(p, -1, axis=1)
    rel, steps = unwrap_cycle(p, topo.box)
    return rel, rel + steps


def pair_vector(xy, a, b, topo: Topology):
    """The vector from vertex `a` to vertex `b` `(2,)` (or `(2, B)`): `r_b - r_a`, its minimum
    image in a periodic network (for vertices of one short edge or one small face)."""
    d = xy[:, b] - xy[:, a]
    return d if topo.box is None else minimum_image(d, topo.box)


def topology_change(xy, kind, verts, l_new, topo: Topology):
    """A topology change on the positions `xy` `(2, V)`, as `simulate` makes it (the
    differentiable maps that `replay` and `exact_replay` apply between segments).

    `kind` 1 is a T1 on the edge `verts[0] - verts[1]` (`vmjax.topology.t1_positions`: a
    perpendicular edge of length `l_new` about the midpoint), 2 the wound's collapse of the
    triangle `verts` to its centroid, anything else no change (`kind` and `verts` may be
    traced). In a periodic network the edge and the triangle are taken across the seam by
    minimum images, and every vertex stays in its own image.
    """
    u, v, w = verts[0], verts[1], verts[2]
    xu, xv = xy[:, u], xy[:, v]
    shift = None
    if topo.box is not None:
        shift = pair_vector(xy, u, v, topo) - (xv - xu)
    pu, pv = t1_positions(xu, xv, l_new, shift)
    is_t1 = kind == 1
    y = xy.at[:, u].set(jnp.where(is_t1, pu, xu))
    y = y.at[:, v].set(jnp.where(is_t1, pv, y[:, v]))
    c = y[:, u] + (pair_vector(y, u, v, topo) + pair_vector(y, u, w, topo)) / 3.0
    if topo.box is None:  # the arithmetic of `Network.collapse_wound`
        c = (y[:, u] + y[:, v] + y[:, w]) / 3.0
    is_c = kind == 2
    for i in (u, v, w):
        y = y.at[:, i].set(jnp.where(is_c, c, y[:, i]))
    return y
