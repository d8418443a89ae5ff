"""Watching for folded cells: star points, their margins, and the exact check behind them.

A polygon that lies on the left of every edge seen from some point `s` (every triangle
`(s, v_i, v_(i+1))` positive) is star-shaped about `s`, hence simple and counter-clockwise. The
jitted events watch, for every face, the smallest such triangle relative to the face's total
(`vmjax.physics.star_margin`), with `s` a fixed combination of the face's vertices (their
average, unless the host chose better). A fold can only happen after that margin has crossed
zero, and the event stops the run right there; the host then decides exactly
(`polygon_problem`): a face that is still simple gets a star point in its kernel (the
Chebyshev centre of the half-planes of its edges, by linear programming), a face that is simple
but not star-shaped about any point is checked exactly at every segment end instead, and a face
that has folded makes the tissue invalid.
"""

from __future__ import annotations

import numpy as np

from ..mesh.internal import polygon_area, polygon_is_simple
from ._arrays import edge_corners

#: A margin at or below this (relative) is treated as zero: the event stopped there.
STAR_TOL = 1e-6
#: An edge shorter than this fraction of its face's size enters the face's star margin with that
#: length, so that the margin of an edge shrinking through zero length (which only an edge that
#: may not T1 does: at a 2-valent vertex, a triangle's side) passes zero continuously instead of
#: jumping from +d to -d (the events' root find needs a continuous condition).
STAR_LENGTH_FLOOR = 1e-3


def face_star_margins(x: np.ndarray, face: list[int], weights: np.ndarray) -> float:
    """The star margin of one face about `sum_i weights_i x_(face_i)` (numpy; the same
    quantity as `vmjax.physics.star_margins`)."""
    xy = x[face]
    s = weights @ xy
    a, b = xy - s, np.roll(xy, -1, axis=0) - s
    tri = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    length = np.linalg.norm(b - a, axis=1)
    total = np.sum(np.abs(tri))
    ok = length > 0
    if total <= 0 or not ok.any():
        return 0.0
    size = np.sqrt(total)
    return float(np.min(tri[ok] / (np.maximum(length[ok], STAR_LENGTH_FLOOR * size) * size)))


def face_margins(x: np.ndarray, arrays: dict, n_faces: int) -> np.ndarray:
    """Every face's star margin at positions `x` `(V, 2)`, from its padded arrays (`+inf` for
    a face with no watched edge): the host twin of `vmjax.physics.star_margins` (on the faces'
    unwrapped corners in a periodic network, `image_shifts`)."""
    ne = int(arrays["n_edges"])
    left, right = arrays["left"][:ne], arrays["right"][:ne]
    a, b, ar, br = edge_corners(x, arrays, ne)  # (ar, br: in the right face's outline)
    wl, wr = arrays["star_left"][:ne], arrays["star_right"][:ne]
    s = np.stack(
        [
            np.bincount(left, wl * a[:, i], n_faces) + np.bincount(right, wr * br[:, i], n_faces)
            for i in range(2)
        ],
        axis=1,
    )
    sl, sr = s[left], s[right]
    tri_l = (a[:, 0] - sl[:, 0]) * (b[:, 1] - sl[:, 1]) - (a[:, 1] - sl[:, 1]) * (
        b[:, 0] - sl[:, 0]
    )
    tri_r = (br[:, 0] - sr[:, 0]) * (ar[:, 1] - sr[:, 1]) - (br[:, 1] - sr[:, 1]) * (
        ar[:, 0] - sr[:, 0]
    )
    total = np.bincount(left, np.abs(tri_l), n_faces) + np.bincount(right, np.abs(tri_r), n_faces)
    length = np.linalg.norm(b - a, axis=1)
    size_l, size_r = np.sqrt(total[left]), np.sqrt(total[right])
    with np.errstate(divide="ignore", invalid="ignore"):
        m_l = np.where(
            arrays["watch_left"][:ne] & (length > 0),
            tri_l / (np.maximum(length, STAR_LENGTH_FLOOR * size_l) * size_l),
            np.inf,
        )
        m_r = np.where(
            arrays["watch_right"][:ne] & (length > 0),
            tri_r / (np.maximum(length, STAR_LENGTH_FLOOR * size_r) * size_r),
            np.inf,
        )
    out = np.full(n_faces, np.inf)
    np.minimum.at(out, left, m_l)
    np.minimum.at(out, right, m_r)
    return out


def polygon_problem(xy: np.ndarray) -> str | None:
    """What makes a face invalid (`"self-intersecting"`, `"clockwise or degenerate"`), or
    `None` for a simple counter-clockwise polygon."""
    if not polygon_area(xy) > 0:
        return "clockwise or degenerate"
    if not polygon_is_simple(xy):
        return "self-intersecting"
    return None


def kernel_centre(a, b, ok, xp=np):
    """The Chebyshev centre of the kernel of a polygon with directed edges `a -> b` (`(n, 2)`;
    the edges where `ok`): the point `p` farthest inside every edge's line, and that distance
    `t` (negative when the kernel is empty).

        maximise t  subject to  n_i . p + t <= n_i . a_i  for every edge i,

    with `n_i` the unit outward normal of edge `i` (a linear programme in `(p, t)`). Its optimum
    is a vertex where three constraints are active: every triple is solved (Cramer's rule) and
    the best feasible one kept, the first in the order of `itertools.combinations` among
    equals. Exact and the same in numpy and JAX (`xp`), so that the host's fold watch and the
    device's (`vmjax.sweeps`) choose the same point; for a polygon of `n` edges it solves
    `n (n-1) (n-2) / 6` systems of size 3.

    **Returns:** `(p, t, found)` (`found`: some triple was feasible).
    """
    import itertools

    n = a.shape[0]
    tri = np.array(list(itertools.combinations(range(n), 3)), dtype=np.int32).reshape(-1, 3)
    d = b - a
    length = xp.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])
    ok = ok & (length > 0)
    inv = xp.where(ok, 1.0 / xp.where(ok, length, 1.0), 0.0)
    nx, ny = d[:, 1] * inv, -d[:, 0] * inv  # unit outward normals (left of each edge inside)
    c = nx * a[:, 0] + ny * a[:, 1]
    # The 3 x 3 systems [n_i 1] (p, t) = c_i of every triple, by Cramer's rule.
    x0, x1, x2 = nx[tri[:, 0]], nx[tri[:, 1]], nx[tri[:, 2]]
    y0, y1, y2 = ny[tri[:, 0]], ny[tri[:, 1]], ny[tri[:, 2]]
    c0, c1, c2 = c[tri[:, 0]], c[tri[:, 1]], c[tri[:, 2]]
    det = x0 * (y1 - y2) - y0 * (x1 - x2) + (x1 * y2 - x2 * y1)
    good = ok[tri[:, 0]] & ok[tri[:, 1]] & ok[tri[:, 2]] & (xp.abs(det) > 1e-12)
    det = xp.where(good, det, 1.0)
    px = (c0 * (y1 - y2) - y0 * (c1 - c2) + (c1 * y2 - c2 * y1)) / det
    py = (x0 * (c1 - c2) - c0 * (x1 - x2) + (x1 * c2 - x2 * c1)) / det
    t = (x0 * (y1 * c2 - y2 * c1) - y0 * (x1 * c2 - x2 * c1) + c0 * (x1 * y2 - x2 * y1)) / det
    size = xp.max(xp.where(ok, xp.abs(c), 0.0)) + 1.0
    slack = c[None] - nx[None] * px[:, None] - ny[None] * py[:, None] - t[:, None]
    feasible = good & xp.all((slack >= -1e-10 * size) | ~ok[None], axis=1)
    score = xp.where(feasible, t, -xp.inf)
    k = xp.argmax(score)
    return xp.stack([px[k], py[k]]), t[k], feasible[k]


def least_norm_weights(xy, p, ok=None, xp=np):
    """The least-norm weights `w` of the points `xy` `(n, 2)` (those where `ok`) with
    `sum w = 1` and `w @ xy = p`: `w = M^T (M M^T)^-1 (p - m, 1)` with `M` the centred
    coordinates and a row of ones (the same in numpy and JAX, `xp`)."""
    ok = xp.ones(xy.shape[0], dtype=bool) if ok is None else ok
    k = xp.sum(ok).astype(xy.dtype)
    m = xp.sum(xp.where(ok[:, None], xy, 0.0), axis=0) / k
    u = xp.where(ok, xy[:, 0] - m[0], 0.0)
    v = xp.where(ok, xy[:, 1] - m[1], 0.0)
    one = ok.astype(xy.dtype)
    # G = M M^T (the centred rows sum to zero, so the ones row is orthogonal to them).
    g00, g01, g11 = xp.sum(u * u), xp.sum(u * v), xp.sum(v * v)
    det = g00 * g11 - g01 * g01
    rx, ry = p[0] - m[0], p[1] - m[1]
    lx = (g11 * rx - g01 * ry) / det
    ly = (g00 * ry - g01 * rx) / det
    return lx * u + ly * v + one / k


def kernel_weights(xy: np.ndarray) -> np.ndarray | None:
    """Weights `w` (summing to 1) with `w @ xy` deep inside the polygon's kernel (its
    Chebyshev centre, `kernel_centre`), or `None` when the polygon is not star-shaped about
    any point deep enough (the centre within `1e-3 sqrt(area)` of an edge's line: its kernel is
    empty or nearly so)."""
    scale = float(np.sqrt(max(abs(polygon_area(xy)), 1e-300)))
    p, t, found = kernel_centre(xy, np.roll(xy, -1, axis=0), np.ones(len(xy), dtype=bool))
    if not (found and t > 1e-3 * scale):
        return None
    return least_norm_weights(xy, p)
