"""Network generators (host side): regular hexagonal and Voronoi tissues, and wounding."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from ._tissue import MalformedNetworkError, Tissue, polygon_area

__all__ = ["hexagonal_tissue", "voronoi_tissue", "make_wound"]

#: Side of a regular hexagon of unit area.
HEX_SIDE = math.sqrt(2.0 / (3.0 * math.sqrt(3.0)))


def _dedupe(polys_xy: list[np.ndarray], tol: float) -> tuple[np.ndarray, list[list[int]]]:
    """Merge coincident corners of polygons into shared vertices (by rounding to `tol`)."""
    index: dict[tuple[int, int], int] = {}
    verts: list[np.ndarray] = []
    cells: list[list[int]] = []
    for xy in polys_xy:
        cell: list[int] = []
        for p in xy:
            key = (int(round(p[0] / tol)), int(round(p[1] / tol)))
            k = index.get(key)
            if k is None:
                k = len(verts)
                index[key] = k
                verts.append(np.asarray(p, dtype=np.float64))
            if not cell or (cell[-1] != k):
                cell.append(k)
        if len(cell) > 1 and cell[0] == cell[-1]:
            cell.pop()
        cells.append(cell)
    return np.array(verts), cells


def _spatial_order(vertices: np.ndarray, cells: list[list[int]]):
    """Renumber vertices row by row, so that gathers in the energy touch nearby memory."""
    order = np.lexsort((vertices[:, 0], np.round(vertices[:, 1], 6)))
    new = np.empty(len(order), dtype=np.int64)
    new[order] = np.arange(len(order))
    return vertices[order], [[int(new[i]) for i in c] for c in cells]


def hexagonal_tissue(rows: int = 15, cols: int = 15) -> Tissue:
    """Regular network of `rows x cols` unit-area hexagons (pointy-top, offset rows).

    Cells are counter-clockwise, the vertices of the outer boundary are fixed and every preferred
    area is 1, so the regular network is a stationary state of the free energy for any p0.
    The default 15 x 15 = 225 cells is the paper's network.

    **Arguments:**

    - `rows`, `cols`: number of hexagon rows and columns (each >= 1).

    **Returns:** a `Tissue` without a wound (use `make_wound`).
    """
    if int(rows) != rows or int(cols) != cols or rows < 1 or cols < 1:
        raise ValueError(f"rows and cols must be positive integers, got rows={rows}, cols={cols}")
    s = HEX_SIDE
    w = math.sqrt(3.0) * s
    angles = np.deg2rad(30.0 + 60.0 * np.arange(6))
    corner = s * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    polys = []
    for r in range(int(rows)):
        for c in range(int(cols)):
            centre = np.array([w * (c + 0.5 * (r % 2)), 1.5 * s * r])
            polys.append(centre + corner)
    vertices, cells = _dedupe(polys, tol=1e-6 * s)
    vertices, cells = _spatial_order(vertices, cells)
    return Tissue.create(vertices, cells, A0=np.ones(len(cells))).validate()


def _voronoi_cells(seeds: np.ndarray, L: float) -> list[np.ndarray]:
    """Voronoi polygons of `seeds` clipped to the box [0, L]^2 (by mirroring the seeds)."""
    from scipy.spatial import Voronoi

    pts = [seeds]
    for sx in (-1, 0, 1):
        for sy in (-1, 0, 1):
            if sx == 0 and sy == 0:
                continue
            m = seeds.copy()
            # Reflect across the box edge(s): x -> -x (left) or 2L - x (right).
            if sx:
                m[:, 0] = -m[:, 0] if sx < 0 else 2 * L - m[:, 0]
            if sy:
                m[:, 1] = -m[:, 1] if sy < 0 else 2 * L - m[:, 1]
            pts.append(m)
    vor = Voronoi(np.concatenate(pts))
    polys = []
    for i in range(len(seeds)):
        region = vor.regions[vor.point_region[i]]
        if -1 in region or len(region) < 3:
            raise RuntimeError("unbounded Voronoi region for an interior seed")
        xy = np.clip(vor.vertices[region], 0.0, L)
        if polygon_area(xy) < 0:
            xy = xy[::-1]
        polys.append(xy)
    return polys


def voronoi_tissue(
    n_cells: int = 225,
    seed: int = 0,
    *,
    lloyd_iterations: int = 5,
    preferred_area: Literal["mean", "own"] = "mean",
    min_edge: float = 0.0,
) -> Tissue:
    """Irregular network: the Voronoi tessellation of random seeds in a square.

    Seeds are uniform in a square of side sqrt(n_cells) (so the mean cell area is exactly 1),
    then `lloyd_iterations` Lloyd steps move each seed to its cell's centroid, which makes the
    cells rounder and their sizes more even (0 keeps the raw Poisson-Voronoi network). Edges
    shorter than `min_edge` make the draw be rejected and redrawn from the same random stream.
    The square's border is the fixed outer boundary.

    **Arguments:**

    - `n_cells`: number of cells (>= 4).
    - `seed`: integer seed of the random number generator; the same seed gives the same network.
    - `lloyd_iterations`: number of Lloyd relaxation steps (>= 0).
    - `preferred_area`: `"mean"` (every A0 = the mean cell area, 1: the paper's text) or `"own"`
      (each cell's own initial area: the reference code's protocol).
    - `min_edge`: reject draws with an interior edge shorter than this (in units of
      sqrt(mean area)); 0 (default) accepts every draw, short edges then undergo T1s early.

    **Returns:** a validated `Tissue` with 3-valent interior vertices and no wound.
    """
    if int(n_cells) != n_cells or n_cells < 4:
        raise ValueError(f"n_cells must be an integer >= 4, got {n_cells}")
    if int(lloyd_iterations) != lloyd_iterations or lloyd_iterations < 0:
        raise ValueError(f"lloyd_iterations must be an integer >= 0, got {lloyd_iterations}")
    if preferred_area not in ("mean", "own"):
        raise ValueError(f"preferred_area must be 'mean' or 'own', got {preferred_area!r}")
    n = int(n_cells)
    L = math.sqrt(n)
    rng = np.random.default_rng(seed)
    for _attempt in range(50):
        seeds = rng.uniform(0.0, L, size=(n, 2))
        for _ in range(int(lloyd_iterations)):
            polys = _voronoi_cells(seeds, L)
            seeds = np.array([_centroid(p) for p in polys])
        polys = _voronoi_cells(seeds, L)
        vertices, cells = _dedupe(polys, tol=1e-9 * L)
        if _shortest_interior_edge(vertices, cells) < min_edge or not _three_valent(cells):
            continue
        vertices, cells = _spatial_order(vertices, cells)
        on_box = (
            (np.abs(vertices[:, 0]) < 1e-9 * L)
            | (np.abs(vertices[:, 0] - L) < 1e-9 * L)
            | (np.abs(vertices[:, 1]) < 1e-9 * L)
            | (np.abs(vertices[:, 1] - L) < 1e-9 * L)
        )
        tissue = Tissue.create(vertices, cells, fixed=on_box)
        areas = tissue.cell_areas()
        A0 = areas.copy() if preferred_area == "own" else np.full(n, float(areas.mean()))
        return Tissue.create(vertices, cells, fixed=on_box, A0=A0).validate()
    raise MalformedNetworkError(
        f"could not draw a Voronoi network of {n} cells without edges shorter than {min_edge}; "
        "lower min_edge or raise lloyd_iterations"
    )


def _centroid(xy: np.ndarray) -> np.ndarray:
    x, y = xy[:, 0], xy[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    cr = x * yn - xn * y
    a = cr.sum() / 2
    return np.array([((x + xn) * cr).sum(), ((y + yn) * cr).sum()]) / (6 * a)


def _interior_edges(cells):
    directed = set()
    for c in cells:
        for a, b in zip(c, c[1:] + c[:1]):
            directed.add((a, b))
    return [(a, b) for (a, b) in directed if (b, a) in directed and a < b]


def _shortest_interior_edge(vertices, cells) -> float:
    edges = _interior_edges(cells)
    if not edges:
        return math.inf
    e = np.array(edges)
    return float(np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1).min())


def _three_valent(cells) -> bool:
    """Every vertex belongs to at most three cells (interior ones to exactly three)."""
    count: dict[int, int] = {}
    for c in cells:
        for v in c:
            count[v] = count.get(v, 0) + 1
    return max(count.values()) <= 3


def make_wound(tissue: Tissue, n_cells: int = 1) -> Tissue:
    """Remove the compact cluster of `n_cells` cells nearest the tissue's centre.

    The cluster grows from the cell whose centroid is nearest the centre of the network's
    bounding box, adding at each step the neighbouring cell (sharing an edge with the cluster)
    nearest that centre. The removed cells become one face, the wound, bounded by a
    counter-clockwise polygon; vertices interior to the cluster are deleted and the rest renumbered.

    **Arguments:**

    - `tissue`: a network without a wound.
    - `n_cells`: N_W, the number of cells to remove (1 <= N_W < number of cells).

    **Returns:** the wounded `Tissue` (`n_wound_cells = N_W`).

    **Raises:** `ValueError` if the tissue already has a wound, if `n_cells` is out of range or if
    the cluster would reach the outer boundary or enclose a cell.
    """
    if tissue.has_wound:
        raise ValueError("the tissue already has a wound")
    if int(n_cells) != n_cells or not 1 <= n_cells < tissue.n_cells:
        raise ValueError(
            f"n_cells (wound cells) must be an integer in [1, {tissue.n_cells - 1}], got {n_cells}"
        )
    n_cells = int(n_cells)
    cent = tissue.centroids()
    lo, hi = tissue.vertices.min(axis=0), tissue.vertices.max(axis=0)
    centre = 0.5 * (lo + hi)
    dist = np.linalg.norm(cent - centre, axis=1)
    # Cell adjacency through shared edges.
    owner: dict[tuple[int, int], int] = {}
    for k, c in enumerate(tissue.cells):
        for a, b in zip(c, c[1:] + c[:1]):
            owner[(a, b)] = k
    nbrs: list[set[int]] = [set() for _ in tissue.cells]
    for (a, b), k in owner.items():
        j = owner.get((b, a))
        if j is not None:
            nbrs[k].add(j)
    cluster = [int(np.argmin(dist))]
    members = set(cluster)
    while len(cluster) < n_cells:
        frontier = set().union(*(nbrs[k] for k in cluster)) - members
        if not frontier:
            raise ValueError("the tissue is too small for a wound of this size")
        # Ties are broken by index so that the wound is deterministic.
        k = min(frontier, key=lambda j: (round(float(dist[j]), 9), j))
        cluster.append(k)
        members.add(k)
    removed_edges = set()
    for k in cluster:
        c = tissue.cells[k]
        removed_edges.update(zip(c, c[1:] + c[:1]))
    rim = [(a, b) for (a, b) in removed_edges if (b, a) not in removed_edges]
    nxt = {}
    for a, b in rim:
        if a in nxt:
            raise ValueError("the wound cluster is pinched at a vertex; choose another size")
        nxt[a] = b
    start = min(nxt)
    loop = [start]
    while True:
        v = nxt[loop[-1]]
        if v == start:
            break
        loop.append(v)
    if len(loop) != len(rim):
        raise ValueError("the wound cluster encloses cells or has holes; choose another size")
    if np.any(tissue.fixed[loop]):
        raise ValueError("the wound would reach the fixed outer boundary; use a larger tissue")
    kept = [c for k, c in enumerate(tissue.cells) if k not in members]
    A0 = np.array([a for k, a in enumerate(tissue.A0) if k not in members])
    used = sorted({v for c in kept for v in c})
    remap = -np.ones(tissue.n_vertices, dtype=np.int64)
    remap[used] = np.arange(len(used))
    new_cells = [[int(remap[v]) for v in c] for c in kept]
    wound = [int(remap[v]) for v in loop]
    return Tissue.create(
        tissue.vertices[used],
        new_cells,
        wound,
        tissue.fixed[used],
        A0,
        n_wound_cells=n_cells,
    ).validate()
