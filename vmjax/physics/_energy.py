"""The free energy (Eq. 3) as a pure function of vertex positions; forces by `jax.grad`."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._util import safe_sqrt
from ..topology import Topology, tissue_topology
from ..topology.internal import STAR_LENGTH_FLOOR
from ._geometry import edge_ends, edge_images, wound_corners
from ._params import Params


def face_sums(xy: Float[Array, "2 V"], edges, left, right, n_faces: int, images=None):
    """Signed areas and perimeters of `n_faces` faces from unique edges and their two faces.

    Each unique edge `(a, b)` contributes its shoelace term `x_a y_b - x_b y_a` to the face on
    its left and minus that to the face on its right, and its length to both. Used for one
    network (`face_geometry`) and for a batch of networks laid out as one disjoint network
    (`vmjax.physics.internal.flat_forces`).

    In a periodic network (`images`: the edges' image shifts, `edge_images`) the terms are
    those of the faces' unwrapped corners: `a x b` of the left face's, and for the right face's
    (the same corners shifted by `s`) `(b + s) x (a + s) = -(a x b) + (b - a) x s`.
    """
    g = edge_ends(xy, edges, images)
    a, b = g.a, g.b
    cross = a[0] * b[1] - a[1] * b[0]
    d = b - a
    # Safe norm: a finite gradient at a zero-length edge, which occurs right at a T1.
    length = safe_sqrt(d[0] * d[0] + d[1] * d[1])
    seg = jax.ops.segment_sum
    cross_r = cross if g.right is None else cross - (d[0] * g.right[1] - d[1] * g.right[0])
    area = 0.5 * (
        seg(cross, left, num_segments=n_faces) - seg(cross_r, right, num_segments=n_faces)
    )
    perim = seg(length, left, num_segments=n_faces) + seg(length, right, num_segments=n_faces)
    return area, perim


def face_geometry(xy: Float[Array, "2 V"], topo: Topology):
    """Signed areas and perimeters of all faces (cells, wound, dummy), in the units of `xy`.

    Positions are coordinate-major, `(2, V)`: the gathers then produce contiguous rows of x and
    of y, which measured about 10% faster than `(V, 2)` on a CPU (`benchmarks/README.md`).

    A periodic network's faces are measured on their unwrapped corners (`edge_geometry`).

    **Returns:** `(areas, perimeters)`, each of shape `(C + 2,)`.
    """
    images = edge_images(topo, batch_last=xy.ndim > 2)
    return face_sums(xy, topo.edges, topo.left, topo.right, topo.n_faces, images)


def energy_from_faces(area, perim, inv_A0, inv_sqrt_A0, wound_scale, params: Params, t=0.0):
    """Eq. 3 from face areas and perimeters `(..., C + 2)` (a leading batch axis allowed), at
    time `t` (which only a tension profile lambda_W(t) depends on).

    With a batch axis, `params` fields have shape `(B,)` (or `(B, C)` per cell), `t` is a
    scalar or `(B,)`, and the result is the sum over the batch.
    """
    c = inv_A0.shape[-1]
    lead = area.shape[:-1]

    def per(v):  # (B,) -> (B, 1) so that it broadcasts over cells; per-cell arrays unchanged
        v = jnp.asarray(v)
        return v.reshape(lead + (-1,)) if lead and v.ndim <= len(lead) else v

    def lift(v):  # per-cell arrays to the rank of the face arrays (explicit broadcasting)
        v = jnp.asarray(v)
        return v.reshape((1,) * (area.ndim - v.ndim) + v.shape)

    a = area[..., :c] * lift(inv_A0)
    p = perim[..., :c] * lift(inv_sqrt_A0)
    cells = (
        0.5 * per(params.k) * (a - 1.0) ** 2 + 0.5 * per(params.gamma) * (p - per(params.p0)) ** 2
    )
    lam = params.lambda_at(t)
    return jnp.sum(cells) + jnp.sum(lam * perim[..., c] * wound_scale)


def energy_xy(xy, topo: Topology, params: Params, t=0.0):
    """`energy` on coordinate-major positions `(2, V)` and a `Topology` (the jitted kernel)."""
    area, perim = face_geometry(xy, topo)
    return energy_from_faces(
        area, perim, topo.inv_A0, topo.inv_sqrt_A0, topo.wound_scale, params, t
    )


def energy(vertices, tissue, params: Params, t=0.0) -> Float[Array, ""]:
    """Dimensionless free energy of the vertex model (Eq. 3; per-cell moduli as in Eq. 1).

        F(r, t) = sum_c [ k_c/2 (A_c/A0_c - 1)^2 + gamma_c/2 (P_c/sqrt(A0_c) - p0_c)^2 ]
                  + lambda_W(t) P_W / sqrt(mean A0)

    The wound is a face with no elasticity, only the line tension lambda_W on its perimeter;
    only a tension profile (`vmjax.Ramp`, ...) makes the energy depend on time.

    **Arguments:**

    - `vertices`: `(V, 2)` vertex positions.
    - `tissue`: a `Tissue` (host network; converted on each call, so outside `jit`) or a
      `Topology` (padded device arrays; use this inside `jit`, `grad` and `vmap`).
    - `params`: a `Params`.
    - `t`: the time (tau_mu; default 0), for a tension profile.

    **Returns:** the scalar free energy, in units of K A0^2.
    """
    topo = tissue if isinstance(tissue, Topology) else tissue_topology(tissue)
    x = jnp.asarray(vertices, dtype=topo.inv_A0.dtype)
    return energy_xy(x.T, topo, params, t)


def forces(vertices, tissue, params: Params, t=0.0) -> Float[Array, "V 2"]:
    """Forces `-dF/dr` on every vertex at time `t`, from `jax.grad` of `energy` (fixed vertices
    get 0)."""
    topo = tissue if isinstance(tissue, Topology) else tissue_topology(tissue)
    x = jnp.asarray(vertices, dtype=topo.inv_A0.dtype)
    return -jax.grad(energy_xy)(x.T, topo, params, t).T * topo.mobile[:, None]


def wound_measures(xy: Float[Array, "2 V"], topo: Topology):
    """Area and perimeter (units of sqrt(mean A0)) of the wound, from its padded cycle.

    `topo.wound` lists the wound's vertices in order, padded by repeating its first vertex, so
    the padding adds zero-length edges and zero shoelace terms. This is much cheaper per step
    than the full face sums, which is why the events watch it. In a periodic network the cycle
    is unwrapped (`wound_corners`).
    """
    a, b = wound_corners(xy, topo)
    area = 0.5 * jnp.sum(a[0] * b[1] - a[1] * b[0])
    d = b - a
    perim = jnp.sum(safe_sqrt(d[0] ** 2 + d[1] ** 2))
    return area, perim * topo.wound_scale


def star_margins(
    xy, edges, left, right, star_left, star_right, watch_left, watch_right, n_faces, images=None
):
    """Per-edge star margins: for each unique edge, the smaller over its two faces of the
    signed distance from the face's star point `s_f` to the edge's line, relative to the face's
    size (`tri / (max(l, 1e-3 sqrt(sum |tri|)) sqrt(sum |tri|))` with `tri` the triangle
    `(s_f, start, end)`: continuous as an edge shrinks through zero length; `+inf` where
    neither side is watched or the edge has no length).

    `xy` is `(2, V)` or batch-last `(2, V, B)`; the result `(E,)` or `(E, B)`. A face that is
    star-shaped about `s_f` (every margin positive) is simple and counter-clockwise, so a fold
    can only follow the smallest margin's crossing zero (`vmjax.topology`'s fold watch).
    In a periodic network (`images`, `edge_images`) each face's corners are unwrapped.
    """
    seg = jax.ops.segment_sum
    g = edge_ends(xy, edges, images)
    a, b = g.a, g.b
    ar, br = (a, b) if g.right is None else (a + g.right, b + g.right)  # the right face's
    lift = (slice(None),) + (None,) * (xy.ndim - 2)  # per-edge values against a batch axis
    coord = (None,) + lift  # ... and against the coordinate axis in front
    s = seg(jnp.moveaxis(star_left[coord] * a, 0, 1), left, num_segments=n_faces) + seg(
        jnp.moveaxis(star_right[coord] * br, 0, 1), right, num_segments=n_faces
    )
    s = jnp.moveaxis(s, 1, 0)  # (2, F, ...)
    sl, sr = s[:, left], s[:, right]
    tri_l = (a[0] - sl[0]) * (b[1] - sl[1]) - (a[1] - sl[1]) * (b[0] - sl[0])
    tri_r = (br[0] - sr[0]) * (ar[1] - sr[1]) - (br[1] - sr[1]) * (ar[0] - sr[0])
    total = seg(jnp.abs(tri_l), left, num_segments=n_faces) + seg(
        jnp.abs(tri_r), right, num_segments=n_faces
    )
    # The distance of the star point to each edge's line, relative to the face's size: it does
    # not vanish when an edge shrinks (only when the point reaches the line). Below
    # `STAR_LENGTH_FLOOR` of the face's size the edge's length is floored, so that the margin of
    # an edge shrinking through zero length (which only edges that may not T1 do) goes through
    # zero continuously instead of jumping from +d to -d: an event's root find needs that.
    d = b - a
    length = safe_sqrt(d[0] * d[0] + d[1] * d[1])
    tiny = jnp.finfo(xy.dtype).tiny
    ok = length > 0
    size_l, size_r = safe_sqrt(total[left]), safe_sqrt(total[right])
    den_l = jnp.maximum(jnp.maximum(length, STAR_LENGTH_FLOOR * size_l) * size_l, tiny)
    den_r = jnp.maximum(jnp.maximum(length, STAR_LENGTH_FLOOR * size_r) * size_r, tiny)
    m_l = jnp.where(watch_left[lift] & ok, tri_l / den_l, jnp.inf)
    m_r = jnp.where(watch_right[lift] & ok, tri_r / den_r, jnp.inf)
    return jnp.minimum(m_l, m_r)


def star_margin(xy: Float[Array, "2 V"], topo: Topology):
    """The smallest relative star margin over every watched face (`star_margins`)."""
    m = star_margins(
        xy,
        topo.edges,
        topo.left,
        topo.right,
        topo.star_left,
        topo.star_right,
        topo.watch_left,
        topo.watch_right,
        topo.n_faces,
        edge_images(topo, batch_last=xy.ndim > 2),
    )
    return jnp.min(m, axis=0)
