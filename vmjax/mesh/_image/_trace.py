"""Stage 3, junctions and boundaries: the vertices and boundary chains of a territory image.

On the lattice of pixel corners, a corner where three territories meet (counting the exterior)
is a vertex; each shared boundary between two junctions is a chain of lattice edges (later one
straight edge). A corner where four meet is split into two three-way vertices joined by an edge
shorter than the T1 length.
"""

from __future__ import annotations

import math

import numpy as np

from .._image_io import ImageError

# Lattice directions from a pixel corner (row, col): right, down, left, up.
_STEP = ((0, 1), (1, 0), (0, -1), (-1, 0))
# Unit vectors (row, col) from a corner towards the sectors (pixels) around it, in the order
# top-right, bottom-right, bottom-left, top-left: direction d separates sector d (on its left,
# in the y-up frame) from sector d + 1 (on its right).
_SECTOR_DIR = np.array([(-1.0, 1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)]) / math.sqrt(2.0)


class Chain:
    """A boundary between two territories from one vertex to the next, on pixel corners."""

    __slots__ = ("pts", "left", "right", "start", "end", "keep", "free")

    def __init__(self, pts, left, right, start, end, free):
        self.pts = np.asarray(pts, dtype=np.float64)  # (n, 2) corners (row, col), padded
        self.left, self.right = left, right  # territory on the left / right (y-up frame)
        self.start, self.end = start, end  # vertex keys
        self.free = free  # against the exterior proper: followed to a tolerance
        self.keep = [0, len(pts) - 1]

    def deviation(self) -> float:
        """The largest distance of a lattice point of the chain from its current polyline."""
        return self._farthest()[0]

    def refine(self) -> bool:
        """Keep one more point, the farthest from the current polyline; False if none is left."""
        where = self._farthest()[1]
        if where is None:
            return False
        self.keep = sorted(set(self.keep) | {where})
        return True

    def _farthest(self) -> tuple[float, int | None]:
        best, where = 0.0, None
        for a, b in zip(self.keep, self.keep[1:]):
            if b - a < 2:
                continue
            p, q = self.pts[a], self.pts[b]
            mid = self.pts[a + 1 : b]
            d = q - p
            n = math.hypot(d[0], d[1])
            if n == 0:
                dist = np.hypot(mid[:, 0] - p[0], mid[:, 1] - p[1])
            else:
                dist = np.abs(d[0] * (mid[:, 1] - p[1]) - d[1] * (mid[:, 0] - p[0])) / n
            i = int(np.argmax(dist))
            if dist[i] > best or where is None:
                best, where = float(dist[i]), a + 1 + i
        return best, where


def trace(terr: np.ndarray, ext_sub: np.ndarray, split_px: float, name: str):
    """Junction vertices and boundary chains of a padded territory image.

    The steps: the lattice edges between territories (`_Lattice`); the corners that are
    vertices (`_vertex_corners`); the walk along the edges from vertex to vertex
    (`_walk_boundaries`); the split of four-way corners into two three-way vertices
    `split_px` apart (`_place_vertices`); the chains (`_make_chains`).

    **Arguments:** `terr`, the padded territory image (1..K cells, 0 exterior); `ext_sub`, the
    exterior's parts (1 the exterior proper, 2.. dropped cells); `split_px`, the length in
    pixels of the edge that splits a four-way junction; `name`, the image in messages.

    **Returns:** `(positions, chains)`: a dict vertex key -> (row, col) and the list of
    `Chain`s, each cell (1..K) on the left of the chains that bound it counter-clockwise.

    **Raises:** `vmjax.ImageError` naming the image if a boundary has no junction (a cell
    inside another) or two territories cross at a corner.
    """
    lattice = _Lattice(terr, ext_sub)
    is_vertex = _vertex_corners(lattice)
    raw = _walk_boundaries(lattice, is_vertex, name)
    key, positions, extra = _place_vertices(lattice, is_vertex, raw, split_px, name)
    return positions, _make_chains(raw, extra, key, positions, lattice.ncell)


class _Lattice:
    """The lattice edges between territories, at the pixel corners of a padded image.

    - `mask`: {corner (i, j): bit mask of its edges}, bit d for direction `_STEP[d]`, in the
      order of `np.nonzero` (the walk's order, hence the vertex numbering);
    - `n_edges`: the number of lattice edges;
    - `ncell`: the number of cells; the exterior's parts are labelled above it, so that a
      junction of a kept cell with two dropped ones stays a vertex.
    """

    def __init__(self, terr: np.ndarray, ext_sub: np.ndarray):
        h, w = terr.shape
        self.ncell = int(terr.max())
        lab = np.where(terr > 0, terr, self.ncell + ext_sub)
        cellish = terr > 0
        hd = np.zeros((h + 1, w), dtype=bool)
        hd[1:h] = (lab[:-1] != lab[1:]) & (cellish[:-1] | cellish[1:])
        vd = np.zeros((h, w + 1), dtype=bool)
        vd[:, 1:w] = (lab[:, :-1] != lab[:, 1:]) & (cellish[:, :-1] | cellish[:, 1:])
        e4 = np.zeros((4, h + 1, w + 1), dtype=bool)
        e4[0, :, :w] = hd
        e4[1, :h, :] = vd
        e4[2, :, 1:] = hd
        e4[3, 1:, :] = vd
        self.n_edges = int(hd.sum() + vd.sum())
        rows, cols = np.nonzero(e4.sum(axis=0))
        bits = (e4[:, rows, cols] * np.array([1, 2, 4, 8])[:, None]).sum(axis=0)
        self.mask = dict(zip(zip(rows.tolist(), cols.tolist()), bits.tolist()))
        self._lp = np.pad(lab, 1, constant_values=-1)  # _lp[i, j] = lab[i - 1, j - 1]

    def sectors(self, i: int, j: int) -> tuple[int, int, int, int]:
        """The territories top-right, bottom-right, bottom-left, top-left of corner (i, j)."""
        lp = self._lp
        return (int(lp[i, j + 1]), int(lp[i + 1, j + 1]), int(lp[i + 1, j]), int(lp[i, j]))

    def sides(self, i: int, j: int, d: int) -> tuple[int, int]:
        """The territories left and right of the edge leaving corner (i, j) in direction d."""
        s = self.sectors(i, j)
        return s[d], s[(d + 1) % 4]


def _vertex_corners(lattice: _Lattice) -> dict[tuple[int, int], bool]:
    """Which corners of the lattice are vertices: those of degree 3 or 4, and those of degree
    2 where the pair of territories changes (a kept cell between two different dropped ones)."""
    is_vertex = {}
    for (i, j), m in lattice.mask.items():
        if m in (5, 10):  # a straight pass: right+left or down+up
            is_vertex[(i, j)] = False
            continue
        ds = [d for d in range(4) if m >> d & 1]
        if len(ds) == 2:
            a = set(lattice.sides(i, j, ds[0]))
            b = set(lattice.sides(i, j, ds[1]))
            is_vertex[(i, j)] = a != b
        else:
            is_vertex[(i, j)] = True
    return is_vertex


def _walk_boundaries(lattice: _Lattice, is_vertex, name: str) -> list:
    """Walk the lattice edges from each vertex, in each of its directions, to the next vertex.

    **Returns:** one `(corners, left, right, (start, d_out), (end, d_back))` per boundary.

    **Raises:** `vmjax.ImageError` if some edge is on no walk (a boundary without junctions).
    """
    mask = lattice.mask
    raw = []
    used = set()
    steps = 0
    for (i, j), m in mask.items():
        if not is_vertex[(i, j)]:
            continue
        for d in range(4):
            if not (m >> d & 1) or ((i, j), d) in used:
                continue
            pts = [(i, j)]
            ci, cj, dd = i, j, d
            while True:
                ci, cj = ci + _STEP[dd][0], cj + _STEP[dd][1]
                pts.append((ci, cj))
                steps += 1
                back = (dd + 2) % 4
                if is_vertex[(ci, cj)]:
                    break
                mm = mask[(ci, cj)]
                dd = next(e for e in range(4) if e != back and mm >> e & 1)
            used.add(((i, j), d))
            used.add(((ci, cj), back))
            left, right = lattice.sides(i, j, d)
            raw.append((pts, left, right, ((i, j), d), ((ci, cj), back)))
    if steps != lattice.n_edges:
        raise ImageError(
            f"{name}: a cell boundary without junctions remains (a cell inside another one?); "
            "try a larger min_area"
        )
    return raw


def _place_vertices(lattice: _Lattice, is_vertex, raw, split_px: float, name: str):
    """One vertex per junction corner; a four-way corner split into two three-way vertices.

    **Returns:** `(key, positions, extra)`: the vertex key of each (corner, direction), the
    position (row, col) of each vertex key, and the short edges of the split corners as
    `(points, left, right, start key, end key)`.
    """
    # The direction in which each boundary leaves its corner (over up to five lattice steps).
    first_dir = {}
    for pts, *_rest, s, e in raw:
        first_dir[s] = np.subtract(pts[min(len(pts) - 1, 5)], pts[0])
        first_dir[e] = np.subtract(pts[max(0, len(pts) - 6)], pts[-1])
    key: dict[tuple, tuple] = {}
    positions: dict[tuple, np.ndarray] = {}
    extra = []
    for (i, j), m in lattice.mask.items():
        if not is_vertex[(i, j)]:
            continue
        c = np.array([i, j], dtype=np.float64)
        if m != 15:
            positions[(i, j, 0)] = c
            for d in range(4):
                key[((i, j), d)] = (i, j, 0)
            continue
        s = lattice.sectors(i, j)
        k = _split_direction(s, [first_dir[((i, j), d)] for d in range(4)], i, j, name)
        v1, v2 = (i, j, 1), (i, j, 2)
        positions[v1] = c + 0.5 * split_px * _SECTOR_DIR[k]
        positions[v2] = c + 0.5 * split_px * _SECTOR_DIR[(k + 2) % 4]
        for d in range(4):
            key[((i, j), d)] = v1 if d in ((k - 1) % 4, k) else v2
        # The new short edge: v1 -> v2 has sector k + 1 on its left.
        extra.append(([positions[v1], positions[v2]], s[(k + 1) % 4], s[(k + 3) % 4], v1, v2))
    return key, positions, extra


def _split_direction(s, out_dirs, i: int, j: int, name: str) -> int:
    """The sector k towards which the first half of a four-way corner moves (the second moving
    towards k + 2): of the two splits that keep the territories planar, the one whose pairs of
    chains leave the corner in the most similar directions share a vertex."""
    options = [k for k in (0, 1) if s[(k + 1) % 4] != s[(k + 3) % 4]]
    if not options:
        raise ImageError(
            f"{name}: two territories cross at pixel corner (X, Y) = ({j - 1}, {i - 1}); "
            "the segmentation is not planar there"
        )
    u = [x / max(float(np.linalg.norm(x)), 1e-12) for x in out_dirs]
    score = {
        q: np.linalg.norm(u[(q - 1) % 4] + u[q]) + np.linalg.norm(u[(q + 1) % 4] + u[(q + 2) % 4])
        for q in options
    }
    return max(options, key=lambda q: (score[q], -q))


def _make_chains(raw, extra, key, positions, ncell: int) -> list[Chain]:
    """The `Chain`s of the walked boundaries and of the split corners' short edges, their ends
    moved onto their vertices; the exterior's parts become 0 on either side."""
    chains = []
    for pts, left, right, s, e in raw:
        pts = np.array(pts, dtype=np.float64)
        a, b = key[s], key[e]
        pts[0], pts[-1] = positions[a], positions[b]
        chains.append(Chain(pts, left, right, a, b, False))
    for pts, left, right, a, b in extra:
        chains.append(Chain(np.array(pts), left, right, a, b, False))
    for ch in chains:
        # Against the exterior proper (label ncell + 1), not a dropped cell: a free edge.
        ch.free = ncell + 1 in (ch.left, ch.right)
        ch.left = ch.left if ch.left <= ncell else 0
        ch.right = ch.right if ch.right <= ncell else 0
    return chains
