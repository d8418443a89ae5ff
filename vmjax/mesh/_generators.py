"""Network generators (host side): regular hexagonal and Voronoi tissues, and wounding."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from .._domains import ArgumentError, check, require_memory, warn_if_long
from ._periodic import minimum_image, unwrap, wrap
from ._tissue import MalformedNetworkError, Tissue, boundary_vertices, polygon_area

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


def _dedupe_periodic(
    polys_xy: list[np.ndarray], box: tuple[float, float], tol: float
) -> tuple[np.ndarray, list[list[int]]]:
    """Merge corners of polygons that are one point of the periodic box (closer than `tol`
    by the minimum image) into shared vertices, wrapped into the box; vertices are numbered by
    first appearance."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pts = wrap(np.concatenate(polys_xy), box)
    pairs = cKDTree(pts, boxsize=box).query_pairs(tol, output_type="ndarray")
    n = len(pts)
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    _, first, inverse = np.unique(label, return_index=True, return_inverse=True)
    rank = np.empty(len(first), dtype=np.int64)
    rank[np.argsort(first)] = np.arange(len(first))
    ids = rank[inverse.reshape(-1)]
    vertices = pts[np.sort(first)]
    cells: list[list[int]] = []
    start = 0
    for xy in polys_xy:
        cell: list[int] = []
        for k in ids[start : start + len(xy)]:
            if not cell or cell[-1] != k:
                cell.append(int(k))
        start += len(xy)
        if len(cell) > 1 and cell[0] == cell[-1]:
            cell.pop()
        cells.append(cell)
    return vertices, cells


def _check_periodic(periodic) -> bool:
    if not isinstance(periodic, bool | np.bool_):
        raise ArgumentError("periodic", periodic, "must be True or False")
    return bool(periodic)


def _spatial_order(vertices: np.ndarray, cells: list[list[int]]):
    """Renumber vertices row by row, so that gathers in the energy touch nearby memory."""
    order = np.lexsort((vertices[:, 0], np.round(vertices[:, 1], 6)))
    new = np.empty(len(order), dtype=np.int64)
    new[order] = np.arange(len(order))
    return vertices[order], [[int(new[i]) for i in c] for c in cells]


def hexagonal_tissue(rows: int = 15, cols: int = 15, *, periodic: bool = False) -> Tissue:
    """Regular network of `rows x cols` unit-area hexagons (pointy-top, offset rows).

    Cells are counter-clockwise, the vertices of the outer boundary are fixed and every preferred
    area is 1, so the regular network is a stationary state of the free energy for any p0.
    The default 15 x 15 = 225 cells is the paper's network.

    With `periodic=True` the lattice fills a periodic box (`docs/periodic.md`) of sides
    Lx = cols sqrt(3) s and Ly = rows 3 s / 2 (s the side of the unit hexagon), so
    Lx Ly = rows cols = N A0: every cell is the same unit regular hexagon (perimeter
    sqrt(8 sqrt(3)) = 3.7224), there is no boundary and nothing is fixed. Offset rows repeat in
    pairs, so `rows` must be even (a rectangular box holds no regular hexagonal lattice of an
    odd number of cells: 225 is not possible, 14 x 16 = 224 and 16 x 14 are the nearest
    squarish ones); and a cell must span less than half the box, so rows >= 4 and cols >= 3.

    **Arguments:**

    - `rows`, `cols`: number of hexagon rows and columns (each >= 1; periodic: `rows` even and
      >= 4, `cols` >= 3).
    - `periodic`: False (default) for the fixed outer ring, True for a periodic box.

    **Returns:** a validated `Tissue` without a wound (use `make_wound`).

    **Raises:** `vmjax.ArgumentError` naming `rows`, `cols` or `periodic` outside its domain.
    """
    rows, cols = check("rows", rows), check("cols", cols)
    periodic = _check_periodic(periodic)
    if periodic and (rows % 2 or rows < 4):
        raise ArgumentError(
            "rows",
            rows,
            "must be an even integer >= 4 for a periodic hexagonal tissue",
            "offset rows of hexagons repeat in pairs (e.g. 16 rows x 14 columns = 224 cells)",
        )
    if periodic and cols < 3:
        raise ArgumentError(
            "cols",
            cols,
            "must be >= 3 for a periodic hexagonal tissue (a cell must span less than half "
            "the box)",
        )
    n = rows * cols
    # Measured: about 3 KiB and 0.1 ms per cell (Python faces, validation).
    require_memory(4096 * n, f"a {rows} x {cols} network ({n} cells)", "rows", rows)
    warn_if_long(1e-4 * n, f"building a {rows} x {cols} network")
    s = HEX_SIDE
    w = math.sqrt(3.0) * s
    angles = np.deg2rad(30.0 + 60.0 * np.arange(6))
    corner = s * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    # In a box, the lattice is placed with no vertex on the seam (which is only tidier).
    shift = np.array([0.25 * w, 0.75 * s]) if periodic else np.zeros(2)
    polys = []
    for r in range(int(rows)):
        for c in range(int(cols)):
            centre = np.array([w * (c + 0.5 * (r % 2)), 1.5 * s * r]) + shift
            polys.append(centre + corner)
    if periodic:
        box = (cols * w, rows * 1.5 * s)
        vertices, cells = _dedupe_periodic(polys, box, tol=1e-6 * s)
        vertices, cells = _spatial_order(vertices, cells)
        return Tissue.create(vertices, cells, A0=np.ones(len(cells)), box=box).validate()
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


def _periodic_voronoi_cells(seeds: np.ndarray, box: tuple[float, float]) -> list[np.ndarray]:
    """The cells of `seeds` in the periodic box: the Voronoi polygons (counter-clockwise, not
    wrapped) of the central copies in the tessellation of the seeds' 3 x 3 images."""
    from scipy.spatial import Voronoi

    Lx, Ly = box
    # The central copy first, so that seed i is point i of the diagram.
    shifts = [(i * Lx, j * Ly) for i in (0, -1, 1) for j in (0, -1, 1)]
    vor = Voronoi(np.concatenate([seeds + np.array(sh) for sh in shifts]))
    polys = []
    for i in range(len(seeds)):
        region = vor.regions[vor.point_region[i]]
        if -1 in region or len(region) < 3:
            raise RuntimeError("unbounded Voronoi region for a central seed")
        xy = vor.vertices[region]
        if polygon_area(xy) < 0:
            xy = xy[::-1]
        polys.append(xy)
    return polys


def voronoi_from_seeds(
    seeds: np.ndarray,
    box: tuple[float, float],
    lloyd_iterations: int = 0,
    preferred_area: str = "mean",
    min_edge: float = 0.0,
) -> tuple[Tissue | None, str]:
    """The periodic Voronoi tissue of `seeds` (in the box) after `lloyd_iterations` periodic
    Lloyd steps (each seed to its unwrapped cell's centroid, wrapped), and `""`; or `None` and
    why the draw is rejected (`"short"`: an edge under `min_edge`; `"valence"`: a vertex not in
    three cells; `"small"`: a cell spans half the box or the tiling is otherwise invalid)."""
    seeds = wrap(seeds, box)
    for _ in range(int(lloyd_iterations)):
        polys = _periodic_voronoi_cells(seeds, box)
        seeds = wrap(np.array([_centroid(p) for p in polys]), box)
    polys = _periodic_voronoi_cells(seeds, box)
    vertices, cells = _dedupe_periodic(polys, box, tol=1e-9 * math.sqrt(box[0] * box[1]))
    if not _three_valent(cells, exactly=True):
        return None, "valence"
    if _shortest_edge(vertices, cells, box) < min_edge:
        return None, "short"
    vertices, cells = _spatial_order(vertices, cells)
    try:
        tissue = Tissue.create(vertices, cells, box=box).validate()
    except MalformedNetworkError:
        return None, "small"
    areas = tissue.cell_areas()
    A0 = areas.copy() if preferred_area == "own" else np.full(len(cells), float(areas.mean()))
    return Tissue.create(vertices, cells, A0=A0, box=box), ""


def _fixed_voronoi(seeds, L, lloyd_iterations, preferred_area, min_edge) -> Tissue | None:
    """The Voronoi tissue of `seeds` clipped to the square [0, L]^2 with its border fixed, or
    `None` if the draw is rejected (a short interior edge, a vertex in four cells)."""
    n = len(seeds)
    for _ in range(int(lloyd_iterations)):
        polys = _voronoi_cells(seeds, L)
        seeds = np.array([_centroid(p) for p in polys])
    polys = _voronoi_cells(seeds, L)
    vertices, cells = _dedupe(polys, tol=1e-9 * L)
    if _shortest_interior_edge(vertices, cells) < min_edge or not _three_valent(cells):
        return None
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


def voronoi_tissue(
    n_cells: int = 225,
    seed: int = 0,
    *,
    periodic: bool = False,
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

    With `periodic=True` the square is a periodic box (`docs/periodic.md`): the cells are those
    of the central copies of the seeds in the Voronoi tessellation of their 3 x 3 periodic
    images, with the vertices on either side of the seam identified, so there is no border,
    nothing is fixed and every vertex is in exactly three cells. The Lloyd steps are periodic
    too (each seed moves to the centroid of its unwrapped cell, wrapped into the box). Draws in
    which a cell spans half the box (only for very few cells) are rejected and redrawn.

    **Arguments:**

    - `n_cells`: number of cells (>= 4).
    - `seed`: integer seed of the random number generator; the same seed gives the same network.
    - `periodic`: False (default) for the fixed outer ring, True for a periodic box.
    - `lloyd_iterations`: number of Lloyd relaxation steps (>= 0).
    - `preferred_area`: `"mean"` (every A0 = the mean cell area, 1: the paper's text) or `"own"`
      (each cell's own initial area: the reference code's protocol).
    - `min_edge`: reject draws with an interior edge shorter than this (in units of
      sqrt(mean area)); 0 (default) accepts every draw, short edges then undergo T1s early.

    **Returns:** a validated `Tissue` with 3-valent interior vertices and no wound.

    **Raises:** `vmjax.ArgumentError` naming an argument outside its domain, `min_edge` if 50
    draws all had a shorter edge, `n_cells` if they were all too small for a periodic box.
    """
    n_cells = check("n_cells", n_cells)
    periodic = _check_periodic(periodic)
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
    reasons = set()
    for _attempt in range(50):
        seeds = rng.uniform(0.0, L, size=(n, 2))
        if not periodic:
            tissue = _fixed_voronoi(seeds, L, lloyd_iterations, preferred_area, min_edge)
            if tissue is not None:
                return tissue
            continue
        tissue, why = voronoi_from_seeds(seeds, (L, L), lloyd_iterations, preferred_area, min_edge)
        if tissue is not None:
            return tissue
        reasons.add(why)
    if reasons == {"small"}:
        raise ArgumentError(
            "n_cells",
            n_cells,
            "is too few for a periodic Voronoi tissue: in 50 draws a cell spanned half the box",
            "use more cells",
        )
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


def _shortest_edge(vertices, cells, box) -> float:
    """The shortest edge of a periodic network (minimum-image lengths)."""
    e = np.array(_interior_edges(cells))
    if len(e) == 0:
        return math.inf
    d = minimum_image(vertices[e[:, 1]] - vertices[e[:, 0]], box)
    return float(np.linalg.norm(d, axis=1).min())


def _shortest_interior_edge(vertices, cells) -> float:
    edges = _interior_edges(cells)
    if not edges:
        return math.inf
    e = np.array(edges)
    return float(np.linalg.norm(vertices[e[:, 0]] - vertices[e[:, 1]], axis=1).min())


def _three_valent(cells, exactly: bool = False) -> bool:
    """Every vertex belongs to at most three cells (interior ones to exactly three); with
    `exactly` (a periodic network, all interior), to exactly three."""
    count: dict[int, int] = {}
    for c in cells:
        for v in c:
            count[v] = count.get(v, 0) + 1
    if exactly:
        return min(count.values()) == max(count.values()) == 3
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

    In a periodic tissue (`docs/periodic.md`) the centre is the centre of the box, distances
    are minimum-image distances and `at` may be any point (taken modulo the box), so a wound
    can sit across the seam; it is a face like any other, measured on its unwrapped outline,
    and must span less than half the box.

    **Arguments:**

    - `tissue`: a network without a wound.
    - `n_cells`: N_W, the number of cells to remove (1 <= N_W < number of cells; default 1).
      With `at`: the cell under the point and its N_W - 1 nearest neighbours.
    - `cells`: the indices of the cells to remove (`tissue.cells[k]`), instead of a cluster.
    - `labels`: the image label ids of the cells to remove, for a tissue imported from an image
      (`from_label_image`, which keeps each cell's label in `tissue.metadata["labels"]`).
    - `at`: an `(x, y)` point in the tissue's coordinates (units of sqrt(A0)); the cluster
      starts at the cell that contains it (in a periodic tissue, its image in the box).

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
        box=tissue.box,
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
        if tissue.box is None:
            lo, hi = tissue.vertices.min(axis=0), tissue.vertices.max(axis=0)
            centre = 0.5 * (lo + hi)
        else:
            centre = 0.5 * np.asarray(tissue.box)
        dist = np.linalg.norm(minimum_image(cent - centre, tissue.box), axis=1)
        first = int(np.argmin(dist))
    else:
        try:
            centre = np.asarray(at, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            centre = np.zeros(0)
        if centre.shape != (2,) or not np.all(np.isfinite(centre)):
            raise ArgumentError("at", at, "must be a finite point (x, y)")
        # In a periodic box every point is in some cell, and distances are minimum images.
        dist = np.linalg.norm(minimum_image(cent - centre, tissue.box), axis=1)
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
    """Index of the cell containing `point` (even-odd ray casting); in a periodic tissue the
    point is taken modulo the box and tested against each cell's unwrapped outline.

    **Raises:** `vmjax.ArgumentError` (argument `at`) if the point is in no cell.
    """
    point = np.asarray(point, dtype=np.float64)
    x, box = tissue.vertices, tissue.box
    for k, c in enumerate(tissue.cells):
        xy = unwrap(x[list(c)], box)
        p = point if box is None else xy[0] + minimum_image(point - xy[0], box)
        if _inside(xy, float(p[0]), float(p[1])):
            return k
    if tissue.box is not None:
        # Every point of the box is in a cell: a miss is a point on an edge, to round-off.
        d = minimum_image(tissue.centroids() - point, tissue.box)
        return int(np.argmin(np.linalg.norm(d, axis=1)))
    lo, hi = tissue.vertices.min(axis=0), tissue.vertices.max(axis=0)
    raise ArgumentError(
        "at",
        (float(point[0]), float(point[1])),
        f"is in no cell of the tissue, which spans x in [{lo[0]:.4g}, {hi[0]:.4g}], "
        f"y in [{lo[1]:.4g}, {hi[1]:.4g}]",
    )


def _inside(xy: np.ndarray, px: float, py: float) -> bool:
    x0, y0 = xy[:, 0], xy[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = (y0 > py) != (y1 > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = x0 + (py - y0) * (x1 - x0) / (y1 - y0)
    return np.count_nonzero(crosses & (px < xc)) % 2 == 1
