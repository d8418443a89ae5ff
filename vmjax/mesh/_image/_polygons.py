"""Stage 3, cells: the polygons of the cells from the kept points of the boundary chains.

Each shared boundary is one straight edge, bent (a two-sided vertex at its farthest pixel
corner) where a straight edge would make a polygon invalid or cross another edge.
"""

from __future__ import annotations

import numpy as np

from .._image_io import ImageError
from .._tissue import polygon_area, polygon_is_simple
from ._trace import Chain


def _polygons(chains, ncell):
    """Cell polygons as lists of `(vertex key, position)`, from the kept points of the chains.

    **Returns:** `(polys, owner)`: per cell (1..K) its polygon, `None` where its chains do not
    close into one loop, and the `(chain index, +1 | -1)` pairs that bound it.
    """
    owner: list[list[tuple[int, int]]] = [[] for _ in range(ncell + 1)]
    for idx, ch in enumerate(chains):
        if ch.left:
            owner[ch.left].append((idx, +1))
        if ch.right:
            owner[ch.right].append((idx, -1))
    polys: list = [None] * (ncell + 1)
    for c in range(1, ncell + 1):
        nxt: dict | None = {}
        for idx, sgn in owner[c]:
            ch = chains[idx]
            a = ch.start if sgn > 0 else ch.end
            if a in nxt:
                nxt = None
                break
            nxt[a] = (idx, sgn)
        if not nxt:
            continue
        start = a = next(iter(nxt))
        loop, n = [], 0
        while True:
            idx, sgn = nxt[a]
            ch = chains[idx]
            n += 1
            keep = ch.keep if sgn > 0 else ch.keep[::-1]
            loop.extend((_point_key(ch, idx, q), ch.pts[q]) for q in keep[:-1])
            a = ch.end if sgn > 0 else ch.start
            if a == start or a not in nxt or n > len(nxt):
                break
        if a == start and n == len(nxt):
            polys[c] = loop
    return polys, owner


def _group(key) -> tuple:
    # The two halves (i, j, 1) and (i, j, 2) of a split corner are one group.
    return key if key[0] == "p" else (key[0], key[1])


def _point_key(ch: Chain, idx: int, q: int):
    if q == 0:
        return ch.start
    if q == len(ch.pts) - 1:
        return ch.end
    return ("p", idx, q)


def _crossing_chains(chains) -> set[int]:
    """Chains with a segment that crosses a segment of another chain (proper crossings)."""
    seg_p, seg_q, seg_c, ka, kb = [], [], [], [], []
    number: dict = {}
    for idx, ch in enumerate(chains):
        for a, b in zip(ch.keep, ch.keep[1:]):
            seg_p.append(ch.pts[a])
            seg_q.append(ch.pts[b])
            seg_c.append(idx)
            ka.append(number.setdefault(_point_key(ch, idx, a), len(number)))
            kb.append(number.setdefault(_point_key(ch, idx, b), len(number)))
    p, q = np.array(seg_p), np.array(seg_q)
    c, ka, kb = np.array(seg_c), np.array(ka), np.array(kb)
    n = len(p)
    lo, hi = np.minimum(p, q), np.maximum(p, q)
    bad: set[int] = set()

    def orient(a, b, x):
        return (b[..., 0] - a[..., 0]) * (x[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (
            x[..., 0] - a[..., 0]
        )

    for s in range(0, n, 512):
        e = min(n, s + 512)
        P, Q = p[s:e, None], q[s:e, None]
        near = (
            (lo[s:e, None, 0] <= hi[None, :, 0])
            & (lo[None, :, 0] <= hi[s:e, None, 0])
            & (lo[s:e, None, 1] <= hi[None, :, 1])
            & (lo[None, :, 1] <= hi[s:e, None, 1])
        )
        share = (
            (ka[s:e, None] == ka[None])
            | (ka[s:e, None] == kb[None])
            | (kb[s:e, None] == ka[None])
            | (kb[s:e, None] == kb[None])
        )
        near &= ~share
        near &= np.arange(s, e)[:, None] < np.arange(n)[None]
        ii, jj = np.nonzero(near)
        if ii.size == 0:
            continue
        a1, a2 = P[ii, 0], Q[ii, 0]
        b1, b2 = p[jj], q[jj]
        d1, d2 = orient(b1, b2, a1), orient(b1, b2, a2)
        d3, d4 = orient(a1, a2, b1), orient(a1, a2, b2)
        cross = (d1 * d2 < 0) & (d3 * d4 < 0)
        for x, y in zip(ii[cross] + s, jj[cross]):
            bad.add(int(c[x]))
            bad.add(int(c[y]))
    return bad


def _yup(pts: np.ndarray) -> np.ndarray:
    # (row, col) -> (x, y) up to the scale: x = col, y = -row.
    return np.stack([pts[:, 1], -pts[:, 0]], axis=1)


def build_cells(chains, ncell, name):
    """Refine chains until every cell is a valid polygon (see `Chain.refine`).

    **Returns:** the cell polygons and their chains, as `_polygons`.
    """
    for _ in range(200):
        polys, owner = _polygons(chains, ncell)
        todo: set[int] = set()
        for c in range(1, ncell + 1):
            poly = polys[c]
            if poly is None:
                raise ImageError(
                    f"{name}: the boundary of a cell does not close into one loop; "
                    "the segmentation may have a cell inside another"
                )
            keys = [k for k, _ in poly]
            xy = _yup(np.array([p for _, p in poly]))
            if len(set(keys)) < 3 or len(set(keys)) != len(keys):
                todo.update(i for i, _ in owner[c])
            elif not polygon_area(xy) > 0 or not polygon_is_simple(xy):
                todo.update(i for i, _ in owner[c])
        # Two chains between the same two vertices would be one edge twice.
        seen: dict[frozenset, int] = {}
        for idx, ch in enumerate(chains):
            for a, b in zip(ch.keep, ch.keep[1:]):
                e = frozenset((_point_key(ch, idx, a), _point_key(ch, idx, b)))
                if e in seen and seen[e] != idx:
                    todo.update((idx, seen[e]))
                seen[e] = idx
        if not todo:
            todo = _crossing_chains(chains)
        if not todo:
            return polys, owner
        progress = False
        for idx in todo:
            progress |= chains[idx].refine()
        if not progress:
            break
    raise ImageError(
        f"{name}: could not make every cell a simple polygon at this resolution; "
        "try a larger min_area or an image of higher resolution"
    )


def number_vertices(polys, ncell, h):
    """Vertex ids in order of first appearance; positions in y-up pixels of the image."""
    vid: dict = {}
    verts: list[np.ndarray] = []
    cells = []
    for c in range(1, ncell + 1):
        cell = []
        for k, p in polys[c]:
            if k not in vid:
                vid[k] = len(verts)
                # (row, col) in the padded image -> (x, y) = (col, H - row) in the image.
                verts.append(np.array([p[1] - 1.0, h - (p[0] - 1.0)]))
            cell.append(vid[k])
        cells.append(np.array(cell))
    number: dict = {}
    groups = np.array([number.setdefault(_group(k), len(number)) for k in vid])
    return np.array(verts), cells, groups


def row_order(vertices: np.ndarray, cells) -> tuple[np.ndarray, list[list[int]]]:
    """Renumber the vertices row by row (top to bottom), so that the energy's gathers touch
    nearby memory."""
    order = np.lexsort((vertices[:, 0], -np.round(vertices[:, 1], 6)))
    new = np.empty(len(order), dtype=np.int64)
    new[order] = np.arange(len(order))
    return vertices[order], [[int(new[i]) for i in c] for c in cells]
