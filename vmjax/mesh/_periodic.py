"""Geometry of a rectangular periodic box (host, numpy): minimum images, wrapping, unwrapping.

A periodic tissue lives in the box [0, Lx) x [0, Ly) with opposite sides identified (a torus).
Its vertices are stored wrapped into the box; an edge from vertex a to vertex b is the
*minimum-image* vector of r_b - r_a, and a face is measured on its *unwrapped* outline (its first
vertex, then the minimum-image edge vectors added one by one). See `docs/periodic.md`.
"""

from __future__ import annotations

import math

import numpy as np

from .._domains import ArgumentError


def as_box(box) -> tuple[float, float] | None:
    """`None`, or the box as a tuple `(Lx, Ly)` of two positive finite floats.

    **Raises:** `vmjax.ArgumentError` (argument `box`) for anything else.
    """
    if box is None:
        return None
    try:
        vals = [float(v) for v in np.asarray(box, dtype=np.float64).reshape(-1)]
    except (TypeError, ValueError):
        vals = []
    if len(vals) != 2 or not all(math.isfinite(v) and v > 0 for v in vals):
        raise ArgumentError(
            "box", box, "must be None (a fixed outer ring) or (Lx, Ly), two positive numbers"
        )
    return (vals[0], vals[1])


def _lengths(box) -> np.ndarray:
    box = as_box(box)
    if box is None:
        raise ArgumentError("box", None, "must be (Lx, Ly) here, not None")
    return np.asarray(box, dtype=np.float64)


def minimum_image(d, box) -> np.ndarray:
    r"""The minimum image of displacement vectors in a periodic box.

    $$d \mapsto d - L \,\mathrm{round}(d / L)$$

    per axis (L = Lx for x, Ly for y), the shortest of the vectors $d + (i L_x, j L_y)$ over
    integers $i, j$: each component ends in $[-L/2, L/2]$. This is the edge vector of a
    periodic tissue (`docs/periodic.md`); the physics of later stages uses the same formula.

    **Arguments:**

    - `d`: displacements, an array of shape `(..., 2)`.
    - `box`: `(Lx, Ly)`, or `None` (no box: `d` is returned unchanged, as a float array).

    **Returns:** a float64 array of the shape of `d`.

    **Raises:** `vmjax.ArgumentError` if `box` is not `None` or two positive numbers.
    """
    d = np.asarray(d, dtype=np.float64)
    if box is None:
        return d.copy()
    L = _lengths(box)
    return d - L * np.round(d / L)


def wrap(points, box) -> np.ndarray:
    r"""Points moved into the box $[0, L_x) \times [0, L_y)$ by whole box lengths.

    $x \mapsto x - L_x \lfloor x / L_x \rfloor$ (and the same for y), with the round-off case
    that would give exactly $L$ (a tiny negative coordinate) mapped to 0, so every result lies
    in the half-open box. Wrapping twice changes nothing.

    **Arguments:**

    - `points`: an array of shape `(..., 2)`.
    - `box`: `(Lx, Ly)`, or `None` (the points are returned unchanged, as a float array).

    **Returns:** a float64 array of the shape of `points`.

    **Raises:** `vmjax.ArgumentError` if `box` is not `None` or two positive numbers.
    """
    p = np.asarray(points, dtype=np.float64)
    if box is None:
        return p.copy()
    L = _lengths(box)
    r = np.mod(p, L)
    return np.where(r >= L, r - L, r)


def unwrap(xy, box) -> np.ndarray:
    r"""A closed outline made continuous: its first point, then minimum-image steps.

    $$u_0 = r_0, \qquad u_{k+1} = u_k + \mathrm{mi}(r_{k+1} - r_k)$$

    with mi the `minimum_image`. For a face of a periodic tissue (whose vertices are wrapped
    into the box) this is its outline in the plane, with which its area, perimeter and centroid
    are measured; it starts in the box and may reach outside it. The outline closes
    ($u_{n-1} + \mathrm{mi}(r_0 - r_{n-1}) = u_0$) exactly when the `image_offsets` of the face
    sum to zero, which `Tissue.validate` checks.

    **Arguments:**

    - `xy`: the points of the outline in order, an array of shape `(n, 2)`.
    - `box`: `(Lx, Ly)`, or `None` (the outline is returned unchanged).

    **Returns:** a float64 array of shape `(n, 2)`.

    **Raises:** `vmjax.ArgumentError` if `box` is not `None` or two positive numbers.
    """
    xy = np.asarray(xy, dtype=np.float64)
    if box is None or len(xy) == 0:
        return xy.copy()
    out = np.empty_like(xy)
    out[0] = xy[0]
    out[1:] = xy[0] + np.cumsum(minimum_image(np.diff(xy, axis=0), box), axis=0)
    return out


def image_offsets(xy, box) -> np.ndarray:
    r"""The integer image offset of every edge of a closed outline, in units of the box.

    For the edge $k$ from point $r_k$ to point $r_{k+1}$ (the last edge back to $r_0$), the
    integers $n_k = (n_x, n_y)$ with

    $$\mathrm{mi}(r_{k+1} - r_k) = r_{k+1} + n_k \circ L - r_k,$$

    i.e. the edge goes from $r_k$ to the image of $r_{k+1}$ shifted by $n_k$ boxes. Edges inside
    the box have $n_k = 0$, an edge that crosses the seam has a component $\pm 1$. The offsets of
    a face that does not wind round the box sum to zero.

    **Arguments:**

    - `xy`: the points of the outline in order, an array of shape `(n, 2)` (vertices wrapped
      into the box).
    - `box`: `(Lx, Ly)`, or `None` (all offsets are 0).

    **Returns:** an int64 array of shape `(n, 2)`.

    **Raises:** `vmjax.ArgumentError` if `box` is not `None` or two positive numbers.
    """
    xy = np.asarray(xy, dtype=np.float64)
    if box is None or len(xy) == 0:
        return np.zeros(xy.shape, dtype=np.int64)
    d = np.roll(xy, -1, axis=0) - xy
    return (-np.round(d / _lengths(box))).astype(np.int64)
