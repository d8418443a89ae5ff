"""The free energy (Eq. 3) as a pure function of vertex positions; forces by `jax.grad`."""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

from .._util import safe_sqrt
from ..topology import Topology, tissue_topology
from ._params import Params

__all__ = [
    "energy",
    "energy_xy",
    "energy_from_faces",
    "forces",
    "face_geometry",
    "face_sums",
    "wound_measures",
]


def face_sums(xy: Float[Array, "2 V"], edges, left, right, n_faces: int):
    """Signed areas and perimeters of `n_faces` faces from unique edges and their two faces.

    Each unique edge `(a, b)` contributes its shoelace term `x_a y_b - x_b y_a` to the face on
    its left and minus that to the face on its right, and its length to both. Used for one
    network (`face_geometry`) and for a batch of networks laid out as one disjoint network
    (`vmjax.physics.flat_forces`).
    """
    a = xy[:, edges[:, 0]]
    b = xy[:, edges[:, 1]]
    cross = a[0] * b[1] - a[1] * b[0]
    d = b - a
    # Safe norm: a finite gradient at a zero-length edge, which occurs right at a T1.
    length = safe_sqrt(d[0] * d[0] + d[1] * d[1])
    seg = jax.ops.segment_sum
    area = 0.5 * (seg(cross, left, num_segments=n_faces) - seg(cross, right, num_segments=n_faces))
    perim = seg(length, left, num_segments=n_faces) + seg(length, right, num_segments=n_faces)
    return area, perim


def face_geometry(xy: Float[Array, "2 V"], topo: Topology):
    """Signed areas and perimeters of all faces (cells, wound, dummy), in the units of `xy`.

    Positions are coordinate-major, `(2, V)`: the gathers then produce contiguous rows of x and
    of y, which measured about 10% faster than `(V, 2)` on a CPU (`benchmarks/README.md`).

    **Returns:** `(areas, perimeters)`, each of shape `(C + 2,)`.
    """
    return face_sums(xy, topo.edges, topo.left, topo.right, topo.n_faces)


def energy_from_faces(area, perim, inv_A0, inv_sqrt_A0, wound_scale, params: Params):
    """Eq. 3 from face areas and perimeters `(..., C + 2)` (a leading batch axis allowed).

    With a batch axis, `params` fields have shape `(B,)` (or `(B, C)` per cell) and the result
    is the sum over the batch.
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
    return jnp.sum(cells) + jnp.sum(params.lambda_w * perim[..., c] * wound_scale)


def energy_xy(xy, topo: Topology, params: Params):
    """`energy` on coordinate-major positions `(2, V)` and a `Topology` (the jitted kernel)."""
    area, perim = face_geometry(xy, topo)
    return energy_from_faces(area, perim, topo.inv_A0, topo.inv_sqrt_A0, topo.wound_scale, params)


def energy(vertices, tissue, params: Params) -> Float[Array, ""]:
    """Dimensionless free energy of the vertex model (Eq. 3; per-cell moduli as in Eq. 1).

        F = sum_c [ k_c/2 (A_c/A0_c - 1)^2 + gamma_c/2 (P_c/sqrt(A0_c) - p0_c)^2 ]
            + lambda_W P_W / sqrt(mean A0)

    The wound is a face with no elasticity, only the line tension lambda_W on its perimeter.

    **Arguments:**

    - `vertices`: `(V, 2)` vertex positions.
    - `tissue`: a `Tissue` (host network; converted on each call, so outside `jit`) or a
      `Topology` (padded device arrays; use this inside `jit`, `grad` and `vmap`).
    - `params`: a `Params`.

    **Returns:** the scalar free energy, in units of K A0^2.
    """
    topo = tissue if isinstance(tissue, Topology) else tissue_topology(tissue)
    x = jnp.asarray(vertices, dtype=topo.inv_A0.dtype)
    return energy_xy(x.T, topo, params)


def forces(vertices, tissue, params: Params) -> Float[Array, "V 2"]:
    """Forces `-dF/dr` on every vertex, from `jax.grad` of `energy` (fixed vertices get 0)."""
    topo = tissue if isinstance(tissue, Topology) else tissue_topology(tissue)
    x = jnp.asarray(vertices, dtype=topo.inv_A0.dtype)
    return -jax.grad(energy_xy)(x.T, topo, params).T * topo.mobile[:, None]


def wound_measures(xy: Float[Array, "2 V"], topo: Topology):
    """Area and perimeter (units of sqrt(mean A0)) of the wound, from its padded cycle.

    `topo.wound` lists the wound's vertices in order, padded by repeating its first vertex, so
    the padding adds zero-length edges and zero shoelace terms. This is much cheaper per step
    than the full face sums, which is why the events watch it.
    """
    a = xy[:, topo.wound]
    b = jnp.roll(a, -1, axis=1)
    area = 0.5 * jnp.sum(a[0] * b[1] - a[1] * b[0])
    d = b - a
    perim = jnp.sum(safe_sqrt(d[0] ** 2 + d[1] ** 2))
    return area, perim * topo.wound_scale
