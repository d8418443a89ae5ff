"""Stage 4, areas: the vertices moved a little so that each polygon has its cell's area.

Straight edges over boundaries that wiggle at the pixel scale miss the cells' areas by ~5-10%;
the vertices are moved (at most `MAX_SHIFT` px, minimum-norm) so that each polygon has its
cell's area in the image.
"""

from __future__ import annotations

import numpy as np

from .._tissue import polygon_area, polygon_is_simple

#: How far (pixels) `match_areas` may move a vertex from its junction.
MAX_SHIFT = 2.0
#: A cell whose polygon misses its territory's area by more than this after `match_areas`
#: has its most bent edge bent, and the fit is made again (the issue's accuracy target).
AREA_TOL = 0.05


def match_areas(x, cells, target, groups, frozen, max_shift):
    """Move the vertices a little so that each polygon has its target area.

    Gauss-Newton on the relative cell-area errors with weighted minimum-norm steps,
    `d = -D J^T (J D J^T)^-1 r` (about twice as many vertices as cells: under-determined).
    Each vertex may move at most `max_shift` and 0.3 times its shortest edge in all, and its
    weight in `D` is that cap squared, so that short edges do not flip. Vertices of one `groups`
    id move together (the halves of a split four-way junction keep their short edge);
    `frozen` ones (on the image edge) do not move.

    **Returns:** the new positions, or `x` itself if no fit keeps every polygon valid.
    """
    from scipy import sparse
    from scipy.sparse.linalg import spsolve

    nvar = int(groups.max()) + 1
    cap = np.full(nvar, float(max_shift))
    for c in cells:
        for a, b in zip(c, np.roll(c, -1)):
            if groups[a] != groups[b]:
                ell = 0.3 * float(np.linalg.norm(x[a] - x[b]))
                cap[groups[a]] = min(cap[groups[a]], ell)
                cap[groups[b]] = min(cap[groups[b]], ell)
    cap[np.unique(groups[frozen])] = 0.0
    weight = sparse.diags(np.repeat(cap**2, 2))
    d = np.zeros((nvar, 2))
    # Each group's position is the mean of its members' (the split halves keep their offsets).
    for _ in range(30):
        y = x + d[groups]
        rows, cols, vals = [], [], []
        r = np.empty(len(cells))
        for i, c in enumerate(cells):
            xy = y[c]
            nxt, prv = np.roll(xy, -1, axis=0), np.roll(xy, 1, axis=0)
            r[i] = (polygon_area(xy) - target[i]) / target[i]
            g = groups[c]
            rows.append(np.full(2 * len(c), i))
            cols.append(np.concatenate([2 * g, 2 * g + 1]))
            vals.append(
                np.concatenate([nxt[:, 1] - prv[:, 1], prv[:, 0] - nxt[:, 0]]) / (2 * target[i])
            )
        if np.abs(r).max() < 1e-6:
            break
        J = sparse.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(len(cells), 2 * nvar),
        )
        JD = J @ weight
        M = (JD @ J.T).tocsc()
        M = M + sparse.identity(len(cells), format="csc") * (1e-9 * M.diagonal().mean())
        d = d - (JD.T @ spsolve(M, r)).reshape(-1, 2)
        norm = np.linalg.norm(d, axis=1)
        over = norm > cap
        d[over] *= (cap[over] / norm[over])[:, None]
    for _ in range(6):
        y = x + d[groups]
        if _valid_layout(y, cells):
            return y
        d = 0.5 * d  # step back towards the traced positions
    return x


def _valid_layout(y, cells) -> bool:
    for c in cells:
        xy = y[c]
        if not polygon_area(xy) > 0 or not polygon_is_simple(xy):
            return False
    return True
