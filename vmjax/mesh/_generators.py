"""Network generators (host side): regular hexagonal and Voronoi tissues, and wounding."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from .._domains import ArgumentError, check, require_memory, warn_if_long
from ._tissue import MalformedNetworkError, Tissue, boundary_vertices, polygon_area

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
    rows, cols = check("rows", rows), check("cols", cols)
    n = rows * cols
    # Measured: about 3 KiB and 0.1 ms per cell (Python faces, validation).
    require_memory(4096 * n, f"a {rows} x {cols} network ({n} cells)", "rows", rows)
    warn_if_long(1e-4 * n, f"building a {rows} x {cols} network")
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
    n_cells = check("n_cells", n_cells)
    if not (
        isinstance(min_edge, int | float | np.integer | np.floating)
        and not isinstance(min_edge, bool)
        and 0 <= min_edge < 1
    ):
        raise ArgumentError("min_edge", min_edge, "must be a number in [0, 1) (sqrt(mean area))")
    lloyd_iterations = check("lloyd_iterations", lloyd_iterations)
    preferred_area = check("preferred_area", preferred_area)
    seed = check("seed", seed)
    # Measured: about 13 KiB per cell (scipy's Voronoi of the mirrored seeds) and 0.2 ms per
    # cell and Voronoi diagram (one per Lloyd step).
    require_memory(16384 * n_cells, f"a Voronoi network of {n_cells} cells", "n_cells", n_cells)
    warn_if_long(2e-4 * n_cells * (lloyd_iterations + 2), f"drawing {n_cells} Voronoi cells")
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
    raise ArgumentError(
        "min_edge",
        min_edge,
        f"no Voronoi network of {n} cells without shorter edges was found in 50 draws",
        "lower min_edge or raise lloyd_iterations",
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


def make_wound(
    tissue: Tissue,
    n_cells: int | None = None,
    *,
    cells=None,
    labels=None,
    at=None,
) -> Tissue:
    """Remove a compact cluster of cells: the wound.

    By default the cluster of `n_cells` cells nearest the tissue's centre: it grows from the
    cell whose centroid is nearest the centre of the network's bounding box, adding at each step
    the neighbouring cell (sharing an edge with the cluster) nearest that centre. With `at` it
    grows the same way from the cell under the point `at`; with `cells` or `labels` the cluster
    is given. The removed cells become one face, the wound, bounded by a counter-clockwise
    polygon; vertices interior to the cluster are deleted and the rest renumbered.

    **Arguments:**

    - `tissue`: a network without a wound.
    - `n_cells`: N_W, the number of cells to remove (1 <= N_W < number of cells; default 1).
      With `at`: the cell under the point and its N_W - 1 nearest neighbours.
    - `cells`: the indices of the cells to remove (`tissue.cells[k]`), instead of a cluster.
    - `labels`: the image label ids of the cells to remove, for a tissue imported from an image
      (`from_label_image`, which keeps each cell's label in `tissue.metadata["labels"]`).
    - `at`: an `(x, y)` point in the tissue's coordinates (units of sqrt(A0)); the cluster
      starts at the cell that contains it.

    **Returns:** the wounded `Tissue` (`n_wound_cells = N_W`). Its metadata is kept; the image
    labels of the removed cells move from `"labels"` to `"wound_labels"`.

    **Raises:** `vmjax.ArgumentError` naming the argument if the tissue already has a wound,
    if `n_cells` is out of range, if the cells or labels are unknown, not one cluster or
    disagree with `n_cells`, or if `at` is in no cell; `vmjax.MalformedNetworkError` if the
    cluster would reach the outer boundary, enclose a cell or be pinched at a vertex (the
    wounded network would break an invariant of `Tissue.validate`).
    """
    if tissue.has_wound:
        raise ArgumentError("tissue", ArgumentError.NO_VALUE, "already has a wound")
    given = [k for k, x in (("cells", cells), ("labels", labels), ("at", at)) if x is not None]
    if len(given) > 1:
        raise ArgumentError(given[-1], ArgumentError.NO_VALUE, f"give only one of {given}")
    meta_labels = tissue.metadata.get("labels")
    cluster, n_cells = _given_cluster(tissue, n_cells, cells, labels)
    n_cells = _wound_size(1 if n_cells is None else n_cells, tissue.n_cells)
    nbrs = _cell_neighbours(tissue)
    if cluster is None:
        cluster = _grow_cluster(tissue, n_cells, at, nbrs)
    else:
        _check_connected(cluster, nbrs)
    members = set(cluster)
    loop = _wound_loop(tissue, cluster)
    kept = [c for k, c in enumerate(tissue.cells) if k not in members]
    A0 = np.array([a for k, a in enumerate(tissue.A0) if k not in members])
    used = sorted({v for c in kept for v in c})
    remap = -np.ones(tissue.n_vertices, dtype=np.int64)
    remap[used] = np.arange(len(used))
    new_cells = [[int(remap[v]) for v in c] for c in kept]
    wound = [int(remap[v]) for v in loop]
    meta = tissue.metadata
    if meta_labels is not None and len(meta_labels) == tissue.n_cells:
        meta = meta.updated(
            labels=[lab for k, lab in enumerate(meta_labels) if k not in members],
            wound_labels=[meta_labels[k] for k in cluster],
        )
    return Tissue.create(
        tissue.vertices[used],
        new_cells,
        wound,
        tissue.fixed[used],
        A0,
        n_wound_cells=n_cells,
        metadata=meta,
    ).validate()


def _given_cluster(tissue: Tissue, n_cells, cells, labels):
    """The cells given by index (`cells`) or image label (`labels`), checked, and N_W; `None`
    and `n_cells` when neither is given."""
    meta_labels = tissue.metadata.get("labels")
    if labels is not None:
        if meta_labels is None or len(meta_labels) != tissue.n_cells:
            raise ArgumentError(
                "labels",
                labels,
                "needs a tissue imported from an image (metadata 'labels')",
                "use cells= for cell indices",
            )
        index = {int(lab): k for k, lab in enumerate(meta_labels)}
        wanted = _int_list(labels, "labels")
        unknown = [lab for lab in wanted if lab not in index]
        if unknown:
            raise ArgumentError(
                "labels",
                labels,
                f"no cell has image label {unknown[0]} (it may have been dropped at the border "
                "or as too small); the tissue's labels are in tissue.metadata['labels']",
            )
        cells = [index[lab] for lab in wanted]
    if cells is None:
        return None, n_cells
    cluster = _int_list(cells, "cells")
    if len(set(cluster)) != len(cluster):
        raise ArgumentError("cells", cluster, "lists a cell twice")
    bad = [k for k in cluster if not 0 <= k < tissue.n_cells]
    if bad:
        raise ArgumentError(
            "cells", cluster, f"cell {bad[0]} does not exist (the tissue has {tissue.n_cells})"
        )
    if n_cells is not None and n_cells != len(cluster):
        raise ArgumentError("n_cells", n_cells, f"but {len(cluster)} cells were given")
    return cluster, len(cluster)


def _grow_cluster(tissue: Tissue, n_cells: int, at, nbrs) -> list[int]:
    """N_W cells grown from the cell nearest the centre (or under `at`), adding at each step
    the neighbour nearest that point."""
    cent = tissue.centroids()
    if at is None:
        lo, hi = tissue.vertices.min(axis=0), tissue.vertices.max(axis=0)
        centre = 0.5 * (lo + hi)
        dist = np.linalg.norm(cent - centre, axis=1)
        first = int(np.argmin(dist))
    else:
        try:
            centre = np.asarray(at, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            centre = np.zeros(0)
        if centre.shape != (2,) or not np.all(np.isfinite(centre)):
            raise ArgumentError("at", at, "must be a finite point (x, y)")
        dist = np.linalg.norm(cent - centre, axis=1)
        first = cell_at(tissue, centre)
    cluster = [first]
    members = set(cluster)
    while len(cluster) < n_cells:
        frontier = set().union(*(nbrs[k] for k in cluster)) - members
        if not frontier:
            raise MalformedNetworkError(
                f"the tissue is too small for a wound of {n_cells} cells (its cells are not "
                "all connected)"
            )
        # Ties are broken by index so that the wound is deterministic.
        k = min(frontier, key=lambda j: (round(float(dist[j]), 9), j))
        cluster.append(k)
        members.add(k)
    return cluster


def _check_connected(cluster: list[int], nbrs) -> None:
    """The given cells must be one edge-connected cluster."""
    members = set(cluster)
    seen, todo = {cluster[0]}, [cluster[0]]
    while todo:
        for j in nbrs[todo.pop()] & members - seen:
            seen.add(j)
            todo.append(j)
    if seen != members:
        raise ArgumentError("cells", cluster, "are not one connected cluster")


def _wound_loop(tissue: Tissue, cluster: list[int]) -> list[int]:
    """The counter-clockwise vertex loop round the cluster, which must be one simple loop off
    the outer boundary.

    **Raises:** `vmjax.MalformedNetworkError` otherwise (pinched, holes, at the boundary).
    """
    removed_edges = set()
    for k in cluster:
        c = tissue.cells[k]
        removed_edges.update(zip(c, c[1:] + c[:1]))
    rim = [(a, b) for (a, b) in removed_edges if (b, a) not in removed_edges]
    nxt = {}
    for a, b in rim:
        if a in nxt:
            raise MalformedNetworkError(
                "the wound cluster is pinched at a vertex; choose another size"
            )
        nxt[a] = b
    start = min(nxt)
    loop = [start]
    while True:
        v = nxt[loop[-1]]
        if v == start:
            break
        loop.append(v)
    if len(loop) != len(rim):
        raise MalformedNetworkError(
            "the wound cluster encloses cells or has holes; choose another size"
        )
    if np.any(tissue.fixed[loop]):
        raise MalformedNetworkError(
            "the wound would reach the fixed outer boundary; use a larger tissue"
        )
    outer = boundary_vertices(tissue.cells, (), tissue.n_vertices)
    if np.any(outer[loop]):
        raise MalformedNetworkError(
            "the wound would reach the outer boundary; choose cells further inside"
        )
    return loop


def _wound_size(n_cells, n_total: int) -> int:
    """N_W checked: an integer in [1, n_total - 1]."""
    allowed = f"must be an integer in [1, {n_total - 1}] (cells to remove)"
    if isinstance(n_cells, bool) or not isinstance(n_cells, int | float | np.integer | np.floating):
        raise ArgumentError("n_cells", n_cells, allowed)
    if not (math.isfinite(n_cells) and int(n_cells) == n_cells and 1 <= n_cells < n_total):
        raise ArgumentError("n_cells", n_cells, allowed)
    return int(n_cells)


def _int_list(x, what: str) -> list[int]:
    try:
        vals = [x] if np.ndim(x) == 0 else list(np.asarray(x).reshape(-1))
        out = [int(v) for v in vals]
        if any(float(v) != o for v, o in zip(vals, out)):
            raise ValueError
    except (TypeError, ValueError, OverflowError):
        raise ArgumentError(what, x, "must be integers") from None
    if not out:
        raise ArgumentError(what, x, "is empty")
    return out


def _cell_neighbours(tissue: Tissue) -> list[set[int]]:
    """Cell adjacency through shared edges."""
    owner: dict[tuple[int, int], int] = {}
    for k, c in enumerate(tissue.cells):
        for a, b in zip(c, c[1:] + c[:1]):
            owner[(a, b)] = k
    nbrs: list[set[int]] = [set() for _ in tissue.cells]
    for (a, b), k in owner.items():
        j = owner.get((b, a))
        if j is not None:
            nbrs[k].add(j)
    return nbrs


def cell_at(tissue: Tissue, point: np.ndarray) -> int:
    """Index of the cell containing `point` (even-odd ray casting).

    **Raises:** `vmjax.ArgumentError` (argument `at`) if the point is in no cell.
    """
    px, py = float(point[0]), float(point[1])
    for k, c in enumerate(tissue.cells):
        xy = tissue.vertices[list(c)]
        x0, y0 = xy[:, 0], xy[:, 1]
        x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
        crosses = (y0 > py) != (y1 > py)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
        if np.count_nonzero(crosses & (px < xc)) % 2 == 1:
            return k
    lo, hi = tissue.vertices.min(axis=0), tissue.vertices.max(axis=0)
    raise ArgumentError(
        "at",
        (px, py),
        f"is in no cell of the tissue, which spans x in [{lo[0]:.4g}, {hi[0]:.4g}], "
        f"y in [{lo[1]:.4g}, {hi[1]:.4g}]",
    )
