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

from ..mesh import polygon_area, polygon_is_simple

__all__ = [
    "face_star_margins",
    "face_margins",
    "kernel_weights",
    "polygon_problem",
    "STAR_TOL",
]

#: A margin at or below this (relative) is treated as zero: the event stopped there.
STAR_TOL = 1e-6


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
    return float(np.min(tri[ok] / (length[ok] * np.sqrt(total))))


def face_margins(x: np.ndarray, arrays: dict, n_faces: int) -> np.ndarray:
    """Every face's star margin at positions `x` `(V, 2)`, from its padded arrays (`+inf` for
    a face with no watched edge): the host twin of `vmjax.physics.star_margins`."""
    ne = int(arrays["n_edges"])
    e = arrays["edges"][:ne]
    left, right = arrays["left"][:ne], arrays["right"][:ne]
    a, b = x[e[:, 0]], x[e[:, 1]]
    s = np.zeros((n_faces, 2))
    np.add.at(s, left, arrays["star_left"][:ne, None] * a)
    np.add.at(s, right, arrays["star_right"][:ne, None] * b)
    sl, sr = s[left], s[right]
    tri_l = (a[:, 0] - sl[:, 0]) * (b[:, 1] - sl[:, 1]) - (a[:, 1] - sl[:, 1]) * (
        b[:, 0] - sl[:, 0]
    )
    tri_r = (b[:, 0] - sr[:, 0]) * (a[:, 1] - sr[:, 1]) - (b[:, 1] - sr[:, 1]) * (
        a[:, 0] - sr[:, 0]
    )
    total = np.zeros(n_faces)
    np.add.at(total, left, np.abs(tri_l))
    np.add.at(total, right, np.abs(tri_r))
    length = np.linalg.norm(b - a, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        m_l = np.where(
            arrays["watch_left"][:ne] & (length > 0),
            tri_l / (length * np.sqrt(total[left])),
            np.inf,
        )
        m_r = np.where(
            arrays["watch_right"][:ne] & (length > 0),
            tri_r / (length * np.sqrt(total[right])),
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


def kernel_weights(xy: np.ndarray) -> np.ndarray | None:
    """Weights `w` (summing to 1) with `w @ xy` deep inside the polygon's kernel, or `None`
    when the polygon is not star-shaped about any point (its kernel is empty)."""
    from scipy.optimize import linprog

    d = np.roll(xy, -1, axis=0) - xy
    length = np.linalg.norm(d, axis=1)
    ok = length > 0
    d, length, v = d[ok], length[ok], xy[ok]
    # p strictly left of every edge by at least t (the Chebyshev centre of the kernel):
    # cross(d, p - v) >= t |d|   <=>   d_y p_x - d_x p_y + t |d| <= d_y v_x - d_x v_y.
    scale = float(np.sqrt(max(abs(polygon_area(xy)), 1e-300)))
    a_ub = np.column_stack([d[:, 1], -d[:, 0], length])
    b_ub = d[:, 1] * v[:, 0] - d[:, 0] * v[:, 1]
    res = linprog(
        c=[0.0, 0.0, -1.0],
        A_ub=a_ub,
        b_ub=b_ub,
        bounds=[(None, None), (None, None), (None, scale)],
        method="highs",
    )
    if res.status != 0 or res.x[2] <= 1e-3 * scale:
        return None
    p = res.x[:2]
    # The least-norm weights of p: rows x, y and sum to one.
    m = np.vstack([xy.T, np.ones(len(xy))])
    w, *_ = np.linalg.lstsq(m, np.array([p[0], p[1], 1.0]), rcond=None)
    return w
