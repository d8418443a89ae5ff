"""Networks from segmented microscopy images: label images and boundary skeletons.

How it works (`docs/images.md`):

1. *Regions.* A label image gives its cells directly; a skeleton (bright boundary lines) is
   labelled first, its dark 4-connected regions being the cells (`skimage.measure.label`).
   The region outside the tissue (touching the image edge, or inside a frame drawn round the
   image) is the exterior, never a cell. Cells cut by the image border and regions below
   `min_area` are dropped, or the cut cells kept and fixed.
2. *Territories.* Every pixel that belongs to no region (a boundary line, a dropped fragment)
   goes to the nearest region (`skimage.segmentation.expand_labels`), so that the cells tile
   the tissue with no gaps; pieces cut off, holes and pinches are then cleaned until each cell
   is one simply connected patch and the tissue one patch without holes.
3. *Junctions and edges.* On the lattice of pixel corners, a corner where three territories
   meet (counting the exterior) is a vertex; each shared boundary between two junctions is a
   chain of lattice edges, replaced by one straight edge. A corner where four meet is split
   into two three-way vertices joined by an edge shorter than the T1 length. The free outer
   edge is followed to `outer_tolerance`; a shared boundary is bent (a two-sided vertex at its
   farthest pixel corner) only where it strays beyond `bend_tolerance` from its straight edge
   or a straight edge would make a polygon invalid.
4. *Areas.* Straight edges over boundaries that wiggle at the pixel scale miss the cells'
   areas by ~5-10%; the vertices are moved (at most 2 px, minimum-norm) so that each polygon
   has its cell's area in the image (`match_areas`).
5. *Units.* Lengths are in units of sqrt(mean cell area); the scale in pixels, the pixel size
   and each cell's image label are kept in the tissue's metadata.

Positions: x to the right, y up (images are y-down). The pixel in row r, column c covers
x in [c, c + 1] / s, y in [H - r - 1, H - r] / s, with H the image height and s the metadata's
`pixels_per_unit`: the image's bottom-left corner is the origin. Points given in pixels (the
`at` of a wound) are image coordinates as ImageJ/Fiji report them: X to the right and Y down
from the top-left corner.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any, Literal

import numpy as np

from ._generators import cell_at, make_wound
from ._image_io import boundary_mask, label_array, read_image, require_images
from ._tissue import (
    MalformedNetworkError,
    Tissue,
    boundary_vertices,
    polygon_area,
    polygon_is_simple,
)

__all__ = ["from_label_image", "from_skeleton", "pixels_to_tissue", "tissue_to_pixels"]

#: The T1 threshold of `simulate` (0.05 / sqrt(pi)); a four-way junction is split into two
#: three-way ones this far apart times `_SPLIT`, so that the first T1 check resolves it.
_L_MIN = 0.05 / math.sqrt(math.pi)
_SPLIT = 0.5
#: How far (pixels) `match_areas` may move a vertex from its junction.
_MAX_SHIFT = 2.0

# Lattice directions from a pixel corner (row, col): right, down, left, up.
_STEP = ((0, 1), (1, 0), (0, -1), (-1, 0))
# Unit vectors (row, col) from a corner towards the sectors (pixels) around it, in the order
# top-right, bottom-right, bottom-left, top-left: direction d separates sector d (on its left,
# in the y-up frame) from sector d + 1 (on its right).
_SECTOR_DIR = np.array([(-1.0, 1.0), (1.0, 1.0), (1.0, -1.0), (-1.0, -1.0)]) / math.sqrt(2.0)


# --------------------------------------------------------------------------- public API
def from_label_image(
    labels,
    *,
    pixel_size: float | None = None,
    wound=None,
    fixed: Literal["boundary", "rim", "none"] = "boundary",
    border: Literal["drop", "fix"] = "drop",
    min_area: float = 0.15,
    preferred_area: Literal["mean", "own"] = "mean",
    background: int = 0,
    match_areas: bool = True,
    outer_tolerance: float = 0.2,
    bend_tolerance: float = 0.3,
) -> Tissue:
    """A network from a label image: one integer id per cell, `background` (0) elsewhere.

    The tissue may fill the image or float in it: background that is wider than a few pixels
    and reaches the image edge is the exterior. Background in thin lines between cells
    (watershed lines) is shared out among the cells next to it. See `docs/images.md` for the
    method and its accuracy.

    **Arguments:**

    - `labels`: a `(H, W)` integer array, or the path of a TIFF / PNG / `.npy` file holding one
      (a colour image is read as colour-coded labels, black the background).
    - `pixel_size`: the physical size of a pixel (e.g. in micrometres), kept in the metadata
      with the physical unit of length and mean cell area; `None` if unknown.
    - `wound`: `None` (no wound); an `int` n, the n cells nearest the image centre; a sequence
      of label ids; or a mapping `{"at": (X, Y), "n_cells": n}`, the cell under the pixel point
      (X, Y) (X right, Y down from the image's top-left corner) and its n - 1 nearest
      neighbours. All go through `make_wound`.
    - `fixed`: which vertices are fixed: `"boundary"` (the outer boundary, as in the paper),
      `"rim"` (every vertex of the outermost ring of cells) or `"none"` (a free edge).
    - `border`: cells cut by the image border are dropped (`"drop"`) or kept with all their
      vertices fixed (`"fix"`), the image edge bounding them.
    - `min_area`: regions smaller than this fraction of the median region area are dropped,
      their pixels shared out among their neighbours (segmentation fragments).
    - `preferred_area`: `"mean"` (A0 = 1, the mean cell area, for every cell) or `"own"` (each
      cell's own area).
    - `background`: the id of the pixels that are no cell.
    - `match_areas`: move each vertex (by at most 2 px) so that every polygon has the area of
      its cell in the image, which straight edges over wiggly pixel boundaries otherwise miss
      by ~5-10%; `False` keeps the vertices on their pixel corners.
    - `outer_tolerance`: how closely the free outer edge (against the exterior) is followed,
      in units of sqrt(mean cell area); a shared boundary is one straight edge.
    - `bend_tolerance`: a shared boundary that strays further than this from its straight
      edge (units of sqrt(mean cell area)) is bent at its farthest point, by a two-sided vertex.

    **Returns:** a validated `Tissue`, lengths in units of sqrt(mean cell area). Its metadata
    holds the image frame (`image_shape`, `pixels_per_unit`: see `pixels_to_tissue`),
    `pixel_size`, `unit_length`, `mean_cell_area_px`, `mean_cell_area` (physical), each
    cell's image label (`labels`) and area in pixels (`pixel_areas`), the labels of kept cut
    cells (`cut_labels`), what was dropped, and how far `match_areas` moved the vertices.

    **Raises:** `ValueError` naming the image and the problem (unreadable file, wrong dtype, no
    cells, one cell, an enclosed background hole, a network that cannot be made valid);
    `ImportError` if scikit-image is not installed (`pip install 'vmjax[images]'`).
    """
    skimage = require_images()
    name, source, image = _load(labels, "label image")
    opt = _options(locals())
    lab = label_array(image, name)
    regions = _regions_from_labels(skimage, lab, int(background), border, min_area, name)
    return _finish(skimage, regions, name, source, "labels", opt)


def from_skeleton(
    image,
    *,
    pixel_size: float | None = None,
    wound=None,
    fixed: Literal["boundary", "rim", "none"] = "boundary",
    border: Literal["drop", "fix"] = "drop",
    min_area: float = 0.15,
    preferred_area: Literal["mean", "own"] = "mean",
    invert: bool = False,
    match_areas: bool = True,
    outer_tolerance: float = 0.2,
    bend_tolerance: float = 0.3,
) -> Tissue:
    """A network from a boundary skeleton: bright cell outlines on a dark background.

    The image may be boolean, 0/1, 0/255, 16-bit or colour (its brightest channel); a
    two-valued image takes the brighter value as boundary, others Otsu's threshold. The dark
    regions between the lines (4-connected, `skimage.measure.label`, whose ids are the cells'
    `labels` in the metadata) are the cells. A region that touches the image edge (or a frame
    line drawn round the image) is the exterior if it is more than twice as large as every
    closed cell, and a cell cut by the border otherwise. The labelled image then goes the way of
    `from_label_image`, the boundary pixels shared out among the regions next to them.

    **Arguments:** `image`, a 2-D array or the path of a TIFF / PNG / `.npy` file; `invert`
    for dark lines on a bright background; the others as for `from_label_image`.

    **Returns:** a validated `Tissue` (metadata as for `from_label_image`).

    **Raises:** `ValueError` naming the image and the problem (unreadable, empty, no closed
    cells, one cell...); `ImportError` if scikit-image is not installed.
    """
    skimage = require_images()
    name, source, img = _load(image, "skeleton image")
    opt = _options(locals())
    mask = boundary_mask(img, name, invert=bool(invert))
    regions = _regions_from_skeleton(skimage, mask, border, min_area, name)
    return _finish(skimage, regions, name, source, "skeleton", opt)


def from_pyvertexmodel(path: str | os.PathLike, *, pixels: int = 800, **kwargs) -> Tissue:
    """The apical plane of a pyVertexModel 3D geometry (`.mat`, its `Geo` struct) as a 2D tissue.

    Each cell's top surface is made of several faces (`InterfaceType` 1); its outline is the
    top-face edges that belong to one top face only. The outlines are rendered into a label
    image of `pixels` x `pixels` and imported by `from_label_image` (keyword arguments go to
    it), so that junctions, units and validation are those of any image.

    **Raises:** `ValueError` naming the file if it is not such a geometry.
    """
    from scipy.io import loadmat

    require_images()
    from skimage.draw import polygon as draw_polygon

    try:
        geo = loadmat(os.fspath(path), squeeze_me=True, struct_as_record=False)["Geo"]
        n = int(geo.nCells)
        cells = geo.Cells[:n]
    except (KeyError, AttributeError, ValueError, OSError) as e:
        raise ValueError(f"{path}: not a pyVertexModel geometry (.mat with Geo): {e}") from None
    polys = []
    for cell in cells:
        y = np.asarray(cell.Y)
        count: dict[tuple[int, int], int] = {}
        for face in np.atleast_1d(cell.Faces):
            if face.InterfaceType != 1:
                continue
            for tri in np.atleast_1d(face.Tris):
                a, b = sorted(int(v) - 1 for v in np.asarray(tri.Edge))
                count[(a, b)] = count.get((a, b), 0) + 1
        nxt: dict[int, list[int]] = {}
        for a, b in (e for e, k in count.items() if k == 1):
            nxt.setdefault(a, []).append(b)
            nxt.setdefault(b, []).append(a)
        if not nxt:
            raise ValueError(f"{path}: a cell has no apical (top) faces")
        loop = [next(iter(nxt))]
        while len(loop) < len(nxt):
            loop.append(next(v for v in nxt[loop[-1]] if len(loop) < 2 or v != loop[-2]))
        polys.append(y[loop, :2])
    lo = np.min([p.min(0) for p in polys], 0)
    hi = np.max([p.max(0) for p in polys], 0)
    scale = (pixels - 40) / (hi - lo).max()
    lab = np.zeros((pixels, pixels), np.int32)
    for k, p in enumerate(polys):
        rows = 20 + (hi[1] - p[:, 1]) * scale - 0.5
        cols = 20 + (p[:, 0] - lo[0]) * scale - 0.5
        rr, cc = draw_polygon(rows, cols, lab.shape)
        lab[rr, cc] = k + 1
    return from_label_image(lab, **kwargs)


def pixels_to_tissue(tissue: Tissue, points) -> np.ndarray:
    """Image points `(X, Y)` in pixels (X right, Y down from the top-left corner) to the
    tissue's coordinates, for a tissue imported from an image.

    **Raises:** `ValueError` if the tissue has no image frame in its metadata.
    """
    s, h = _frame(tissue)
    p = np.asarray(points, dtype=np.float64)
    return np.stack([p[..., 0] / s, (h - p[..., 1]) / s], axis=-1)


def tissue_to_pixels(tissue: Tissue, xy) -> np.ndarray:
    """The inverse of `pixels_to_tissue`: tissue coordinates to image pixels `(X, Y)`."""
    s, h = _frame(tissue)
    p = np.asarray(xy, dtype=np.float64)
    return np.stack([p[..., 0] * s, h - p[..., 1] * s], axis=-1)


def _frame(tissue: Tissue) -> tuple[float, float]:
    meta = tissue.metadata
    if "pixels_per_unit" not in meta or "image_shape" not in meta:
        raise ValueError(
            "the tissue has no image frame (metadata 'pixels_per_unit', 'image_shape'): "
            "it was not imported from an image"
        )
    return float(meta["pixels_per_unit"]), float(meta["image_shape"][0])


# --------------------------------------------------------------------------- inputs
def _load(x, what: str) -> tuple[str, str | None, np.ndarray]:
    """`(name for messages, source path or None, pixels)`."""
    if isinstance(x, str | os.PathLike):
        return os.fspath(x), os.fspath(x), read_image(x)
    return f"the {what}", None, np.asarray(x)


def _options(args: dict) -> dict:
    """Check the keyword options shared by both readers; return them as a dict."""
    opt = {k: args[k] for k in _OPTIONS}
    if opt["fixed"] not in ("boundary", "rim", "none"):
        raise ValueError(f"fixed must be 'boundary', 'rim' or 'none', got {opt['fixed']!r}")
    if opt["border"] not in ("drop", "fix"):
        raise ValueError(f"border must be 'drop' or 'fix', got {opt['border']!r}")
    if opt["preferred_area"] not in ("mean", "own"):
        raise ValueError(f"preferred_area must be 'mean' or 'own', got {opt['preferred_area']!r}")
    m = opt["min_area"]
    if not (isinstance(m, int | float) and math.isfinite(m) and 0 <= m < 1):
        raise ValueError(f"min_area must be a fraction of the median area in [0, 1), got {m}")
    for k in ("outer_tolerance", "bend_tolerance"):
        v = opt[k]
        if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
            raise ValueError(f"{k} must be a number >= 0, got {v}")
    ps = opt["pixel_size"]
    if ps is not None and not (isinstance(ps, int | float) and math.isfinite(ps) and ps > 0):
        raise ValueError(f"pixel_size must be a positive number, got {ps}")
    return opt


_OPTIONS = (
    "pixel_size",
    "wound",
    "fixed",
    "border",
    "min_area",
    "preferred_area",
    "match_areas",
    "outer_tolerance",
    "bend_tolerance",
)


class _Regions:
    """What the two kinds of image share: candidate cells and the exterior, in pixels.

    - `cells`: `(H, W)` int64, the image label of each cell pixel, 0 elsewhere;
    - `outside`: `(H, W)` bool, the exterior proper (the free edge is traced against it);
    - `dropped`: `(H, W)` int64, the label of dropped cut cells (exterior, but their boundary
      with a kept cell is a shared boundary), 0 elsewhere;
    - `cut`: the labels of the kept cells cut by the border (`border="fix"`);
    - `counts`: how many regions were dropped, by reason.
    """

    def __init__(self, cells, outside, dropped, cut, counts):
        self.cells, self.outside, self.dropped = cells, outside, dropped
        self.cut, self.counts = set(cut), counts


def _touching_border(lab: np.ndarray, window=None) -> set[int]:
    t, b, left, r = window or (0, lab.shape[0], 0, lab.shape[1])
    edge = np.concatenate([lab[t, left:r], lab[b - 1, left:r], lab[t:b, left], lab[t:b, r - 1]])
    return set(np.unique(edge[edge > 0]).tolist())


def _keep_largest_pieces(skimage, lab: np.ndarray) -> np.ndarray:
    """Each label's largest 4-connected piece; other pieces become 0."""
    comp = skimage.measure.label(lab, connectivity=1, background=0)
    if comp.max() == 0:
        return lab
    value = np.zeros(comp.max() + 1, dtype=np.int64)
    value[comp.ravel()] = lab.ravel()
    size = np.bincount(comp.ravel())
    size[0] = 0
    order = np.lexsort((-size[1:], value[1:])) + 1  # by value, largest piece first
    best = np.zeros(comp.max() + 1, dtype=bool)
    vals = value[order]
    first = np.ones(len(order), dtype=bool)
    first[1:] = vals[1:] != vals[:-1]
    best[order[first]] = True
    out = lab.copy()
    out[(comp > 0) & ~best[comp]] = 0
    return out


def _regions_from_labels(skimage, lab, background, border, min_area, name) -> _Regions:
    from scipy import ndimage as ndi

    if background != 0 and np.any(lab == 0):
        raise ValueError(
            f"{name}: with background={background}, label 0 cannot also be a cell; "
            "relabel the image"
        )
    none = lab == background
    cells = np.where(none, 0, lab)
    if not cells.any():
        raise ValueError(f"{name}: the image has no cells (every pixel is background)")
    distinct = np.unique(cells[cells > 0])
    if distinct.size == 1:
        raise ValueError(
            f"{name}: the image has one label ({distinct[0]}) besides the background, but a "
            "label image has one id per cell (a boundary skeleton? use from_skeleton, "
            "--kind skeleton)"
        )
    cells = _keep_largest_pieces(skimage, cells)
    # The exterior: background wider than a thin line (a diamond of radius 2 fits in it) that
    # reaches the image edge. Thinner background is a gap between cells.
    diamond = ndi.iterate_structure(ndi.generate_binary_structure(2, 1), 2)
    thick = ndi.binary_opening(none, structure=diamond)
    blobs = skimage.measure.label(thick, connectivity=1)
    outer_ids = _touching_border(blobs)
    outside = np.isin(blobs, list(outer_ids))
    ids, areas = np.unique(cells[cells > 0], return_counts=True)
    cut_ids = _touching_border(cells)
    whole = areas[~np.isin(ids, list(cut_ids))]
    median = float(np.median(whole if whole.size else areas))
    # Wide background enclosed by cells is a hole, which a network cannot have (a narrow one
    # is a gap, shared out among the cells round it).
    holes = np.bincount(blobs[thick & ~outside], minlength=blobs.max() + 1)
    for k in np.flatnonzero(holes >= max(min_area * median, 1)):
        rr, cc = np.nonzero(blobs == k)
        raise ValueError(
            f"{name}: {holes[k]} background pixels around (X, Y) = ({cc.mean():.0f}, "
            f"{rr.mean():.0f}) are enclosed by cells; a network cannot have holes "
            "(label that region as a cell)"
        )
    return _sort_regions(cells, outside, ids, areas, cut_ids, border, min_area, median, name)


def _sort_regions(cells, outside, ids, areas, cut_ids, border, min_area, median, name):
    small = set(ids[areas < min_area * median].tolist())
    dropped = np.zeros_like(cells)
    counts = {"border": 0, "small": 0}
    cut_kept = set()
    drop_cut = [i for i in cut_ids if i not in small] if border == "drop" else []
    if drop_cut:
        m = np.isin(cells, drop_cut)
        dropped[m] = cells[m]
        cells = np.where(m, 0, cells)
        counts["border"] = len(drop_cut)
    elif border == "fix":
        cut_kept = {i for i in cut_ids if i not in small}
    if small:
        cells = np.where(np.isin(cells, list(small)), 0, cells)
        counts["small"] = len(small)
    if not cells.any():
        why = (
            "every region is cut by the image border (pass border='fix' to keep them)"
            if cut_ids and border == "drop"
            else "every region is smaller than min_area"
        )
        raise ValueError(f"{name}: no closed cells: {why}")
    return _Regions(cells, outside, dropped, cut_kept, counts)


def _regions_from_skeleton(skimage, mask, border, min_area, name) -> _Regions:
    h, w = mask.shape
    # A frame line drawn round the image: the rows and columns at its edge that are all
    # boundary. What touches the frame touches the image edge.
    t, b, left, r = 0, h, 0, w
    while t < b and mask[t, left:r].all():
        t += 1
    while b > t and mask[b - 1, left:r].all():
        b -= 1
    while left < r and mask[t:b, left].all():
        left += 1
    while r > left and mask[t:b, r - 1].all():
        r -= 1
    if b - t < 3 or r - left < 3:
        raise ValueError(f"{name}: the image is all boundary")
    lab = skimage.measure.label(~mask, connectivity=1, background=0)
    if lab.max() == 0:
        raise ValueError(f"{name}: the image has no dark regions between boundaries")
    ids, areas = np.unique(lab[lab > 0], return_counts=True)
    at_edge = _touching_border(lab, (t, b, left, r))
    closed = ~np.isin(ids, list(at_edge))
    if not closed.any():
        raise ValueError(
            f"{name}: no closed cells: every dark region reaches the image edge "
            "(is this a boundary skeleton, bright lines on a dark background?)"
        )
    median = float(np.median(areas[closed]))
    largest = float(areas[closed].max())
    # A region at the edge more than twice as large as any closed cell is the exterior (the
    # tissue floats in the image); a smaller one is a cell cut by the border.
    outside_ids = [int(i) for i, a in zip(ids, areas) if i in at_edge and a > 2 * largest]
    outside = np.isin(lab, outside_ids)
    cells = np.where(outside, 0, lab)
    cut_ids = at_edge - set(outside_ids)
    keep = ~np.isin(ids, outside_ids)
    return _sort_regions(
        cells, outside, ids[keep], areas[keep], cut_ids, border, min_area, median, name
    )


# --------------------------------------------------------------------------- territories
def _territories(skimage, regions: _Regions, name: str):
    """Share every pixel out among the cells and the exterior, and clean the result.

    **Returns:** `(terr, ext_sub, ids)`: the padded territory image (1..K cells, 0 exterior),
    the padded exterior sub-labels (1 the exterior proper, 2.. the dropped cells, 0 on cells)
    and the image label of territory k at `ids[k - 1]`.
    """
    from scipy import ndimage as ndi

    expand = skimage.segmentation.expand_labels
    ids = np.unique(regions.cells[regions.cells > 0])
    k = len(ids)
    if k == 1:
        raise ValueError(f"{name}: the image has only one cell; a network needs at least two")
    work = np.zeros(regions.cells.shape, dtype=np.int64)
    work[regions.cells > 0] = np.searchsorted(ids, regions.cells[regions.cells > 0]) + 1
    ext = k + 1
    work[regions.outside | (regions.dropped > 0)] = ext
    work = np.pad(work, 1, constant_values=ext)
    big = sum(work.shape)
    full8 = np.ones((3, 3), dtype=bool)
    for _ in range(50):
        before = work.copy()
        if (work == 0).any():
            work = expand(work, distance=big)
        work = _keep_largest_pieces(skimage, work)
        # Exterior not connected to the pad is a hole in the tissue: fill it from the cells.
        extc = skimage.measure.label(work == ext, connectivity=1)
        hole = (work == ext) & (extc != extc[0, 0])
        # The tissue is one patch: the largest 4-connected one.
        tissue = skimage.measure.label((work != ext) & (work > 0), connectivity=1)
        if tissue.max() > 1:
            sizes = np.bincount(tissue.ravel())
            sizes[0] = 0
            work[(tissue > 0) & (tissue != np.argmax(sizes))] = ext
        if hole.any():
            fill = np.where(hole | (work == ext), 0, work)
            fill = expand(fill, distance=big)
            work[hole] = fill[hole]
        # A cell with a hole (ring round other cells) gets the hole; a cell enclosed by a
        # single other cell joins it; one enclosed by the exterior alone (an island) goes.
        for lab, sl in enumerate(ndi.find_objects(work), start=1):
            if sl is None or lab == ext:
                continue
            m = work[sl] == lab
            filled = ndi.binary_fill_holes(m, structure=full8)
            if (filled & ~m).any():
                work[sl][filled & ~m] = lab
        pairs = _neighbour_pairs(work)
        nb: dict[int, set[int]] = {}
        for a, b in pairs:
            nb.setdefault(a, set()).add(b)
            nb.setdefault(b, set()).add(a)
        for lab, others in nb.items():
            if lab != ext and len(others) == 1:
                (into,) = others
                work[work == lab] = into
        if np.array_equal(work, before) and not (work == 0).any():
            break
    else:  # pragma: no cover  (the cleaning converges in a few rounds on real images)
        raise ValueError(f"{name}: could not clean the segmentation into a simple tissue")
    present = np.unique(work[(work > 0) & (work != ext)])
    if len(present) == 0:
        raise ValueError(f"{name}: the image has no cells")
    if len(present) == 1:
        raise ValueError(f"{name}: the image has only one cell; a network needs at least two")
    # Renumber 1..K' (cells may have merged) and record the exterior's parts.
    terr = np.zeros_like(work)
    inside = (work > 0) & (work != ext)
    terr[inside] = np.searchsorted(present, work[inside]) + 1
    seeds = np.zeros(regions.cells.shape, dtype=np.int64)
    seeds[regions.outside] = 1
    d_ids = np.unique(regions.dropped[regions.dropped > 0])
    if d_ids.size:
        m = regions.dropped > 0
        seeds[m] = np.searchsorted(d_ids, regions.dropped[m]) + 2
    seeds = np.pad(seeds, 1, constant_values=1)
    ext_sub = expand(seeds, distance=big)
    ext_sub[terr > 0] = 0
    ext_sub[(terr == 0) & (ext_sub == 0)] = 1
    return terr, ext_sub, ids[present - 1]


def _neighbour_pairs(img: np.ndarray) -> set[tuple[int, int]]:
    pairs = set()
    for a, b in ((img[:, :-1], img[:, 1:]), (img[:-1, :], img[1:, :])):
        d = a != b
        if d.any():
            pairs.update(map(tuple, np.unique(np.stack([a[d], b[d]], axis=1), axis=0).tolist()))
    return pairs


# --------------------------------------------------------------------------- lattice
class _Chain:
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


def _trace(terr: np.ndarray, ext_sub: np.ndarray, split_px: float, name: str):
    """Junction vertices and boundary chains of a padded territory image.

    **Returns:** `(positions, chains)`: a dict vertex key -> (row, col) and the list of
    `_Chain`s, each cell (1..K) on the left of the chains that bound it counter-clockwise.
    """
    h, w = terr.shape
    ncell = int(terr.max())
    # One label per territory, the exterior split into its parts (above the cell ids), so
    # that a junction of a kept cell with two dropped ones stays a vertex.
    lab = np.where(terr > 0, terr, ncell + ext_sub)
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
    deg = e4.sum(axis=0)
    total_edges = int(hd.sum() + vd.sum())
    rows, cols = np.nonzero(deg)
    bits = (e4[:, rows, cols] * np.array([1, 2, 4, 8])[:, None]).sum(axis=0)
    mask = dict(zip(zip(rows.tolist(), cols.tolist()), bits.tolist()))
    lp = np.pad(lab, 1, constant_values=-1)  # lp[i, j] = lab[i - 1, j - 1]

    def sectors(i, j):
        # top-right, bottom-right, bottom-left, top-left of corner (i, j)
        return (
            int(lp[i, j + 1]),
            int(lp[i + 1, j + 1]),
            int(lp[i + 1, j]),
            int(lp[i, j]),
        )

    def sides(i, j, d):
        s = sectors(i, j)
        return s[d], s[(d + 1) % 4]

    # Vertices: corners of degree 3 or 4, and corners of degree 2 where the pair of
    # territories changes (a kept cell between two different dropped ones).
    is_vertex = {}
    for (i, j), m in mask.items():
        if m in (5, 10):  # a straight pass: right+left or down+up
            is_vertex[(i, j)] = False
            continue
        ds = [d for d in range(4) if m >> d & 1]
        if len(ds) == 2:
            a = set(sides(i, j, ds[0]))
            b = set(sides(i, j, ds[1]))
            is_vertex[(i, j)] = a != b
        else:
            is_vertex[(i, j)] = True
    raw = []  # (pts, left, right, (corner, d_out), (corner, d_in_reversed))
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
            left, right = sides(i, j, d)
            raw.append((pts, left, right, ((i, j), d), ((ci, cj), back)))
    if steps != total_edges:
        raise ValueError(
            f"{name}: a cell boundary without junctions remains (a cell inside another one?); "
            "try a larger min_area"
        )
    # Split four-way corners into two three-way vertices; the others are one vertex each.
    first_dir = {}
    for pts, *_rest, s, e in raw:
        first_dir[s] = np.subtract(pts[min(len(pts) - 1, 5)], pts[0])
        first_dir[e] = np.subtract(pts[max(0, len(pts) - 6)], pts[-1])
    key: dict[tuple, tuple] = {}
    positions: dict[tuple, np.ndarray] = {}
    extra = []
    for (i, j), m in mask.items():
        if not is_vertex[(i, j)]:
            continue
        c = np.array([i, j], dtype=np.float64)
        if m != 15:
            positions[(i, j, 0)] = c
            for d in range(4):
                key[((i, j), d)] = (i, j, 0)
            continue
        s = sectors(i, j)
        options = [k for k in (0, 1) if s[(k + 1) % 4] != s[(k + 3) % 4]]
        if not options:
            raise ValueError(
                f"{name}: two territories cross at pixel corner (X, Y) = ({j - 1}, {i - 1}); "
                "the segmentation is not planar there"
            )

        # Two chains that leave the corner in similar directions share a vertex.
        u = [first_dir[((i, j), d)] for d in range(4)]
        u = [x / max(float(np.linalg.norm(x)), 1e-12) for x in u]
        score = {
            q: np.linalg.norm(u[(q - 1) % 4] + u[q])
            + np.linalg.norm(u[(q + 1) % 4] + u[(q + 2) % 4])
            for q in options
        }
        k = max(options, key=lambda q: (score[q], -q))
        v1, v2 = (i, j, 1), (i, j, 2)
        positions[v1] = c + 0.5 * split_px * _SECTOR_DIR[k]
        positions[v2] = c + 0.5 * split_px * _SECTOR_DIR[(k + 2) % 4]
        for d in range(4):
            key[((i, j), d)] = v1 if d in ((k - 1) % 4, k) else v2
        # The new short edge: v1 -> v2 has sector k + 1 on its left.
        extra.append(([positions[v1], positions[v2]], s[(k + 1) % 4], s[(k + 3) % 4], v1, v2))
    chains = []
    for pts, left, right, s, e in raw:
        pts = np.array(pts, dtype=np.float64)
        a, b = key[s], key[e]
        pts[0], pts[-1] = positions[a], positions[b]
        chains.append(_Chain(pts, left, right, a, b, False))
    for pts, left, right, a, b in extra:
        chains.append(_Chain(np.array(pts), left, right, a, b, False))
    for ch in chains:
        # Against the exterior proper (label ncell + 1), not a dropped cell: a free edge.
        ch.free = ncell + 1 in (ch.left, ch.right)
        ch.left = ch.left if ch.left <= ncell else 0
        ch.right = ch.right if ch.right <= ncell else 0
    return positions, chains


# --------------------------------------------------------------------------- network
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


def _point_key(ch: _Chain, idx: int, q: int):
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


def _build_cells(chains, ncell, name):
    """Refine chains until every cell is a valid polygon (see `_Chain.refine`).

    **Returns:** the cell polygons and their chains, as `_polygons`.
    """
    for _ in range(200):
        polys, owner = _polygons(chains, ncell)
        todo: set[int] = set()
        for c in range(1, ncell + 1):
            poly = polys[c]
            if poly is None:
                raise ValueError(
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
    raise ValueError(
        f"{name}: could not make every cell a simple polygon at this resolution; "
        "try a larger min_area or an image of higher resolution"
    )


def _match_areas(x, cells, target, groups, frozen, max_shift):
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


#: A cell whose polygon misses its territory's area by more than this after `match_areas`
#: has its most bent edge bent, and the fit is made again (the issue's accuracy target).
_AREA_TOL = 0.05


def _number(polys, ncell, h):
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


def _row_order(vertices: np.ndarray, cells) -> tuple[np.ndarray, list[list[int]]]:
    """Renumber the vertices row by row (top to bottom), so that the energy's gathers touch
    nearby memory."""
    order = np.lexsort((vertices[:, 0], -np.round(vertices[:, 1], 6)))
    new = np.empty(len(order), dtype=np.int64)
    new[order] = np.arange(len(order))
    return vertices[order], [[int(new[i]) for i in c] for c in cells]


def _finish(skimage, regions, name, source, kind, opt) -> Tissue:
    terr, ext_sub, ids = _territories(skimage, regions, name)
    ncell = int(terr.max())
    px_area = np.bincount(terr.ravel(), minlength=ncell + 1)[1:].astype(np.float64)
    cut = np.isin(ids, list(regions.cut))
    whole = px_area[~cut] if (~cut).any() else px_area
    s_est = math.sqrt(float(np.mean(whole)))
    positions, chains = _trace(terr, ext_sub, _SPLIT * _L_MIN * s_est, name)
    outer_tol, bend_tol = opt["outer_tolerance"] * s_est, opt["bend_tolerance"] * s_est
    for ch in chains:
        if ch.free and len(ch.pts) > 2 and outer_tol > 0:
            simplified = skimage.measure.approximate_polygon(ch.pts, outer_tol)
            idx = {tuple(p): k for k, p in enumerate(ch.pts.tolist())}
            keep = {idx.get(tuple(p)) for p in simplified.tolist()}
            ch.keep = sorted(({0, len(ch.pts) - 1} | keep) - {None})
        elif not ch.free and bend_tol > 0:
            # A shared boundary that bends (often where a junction was lost to a dropped
            # fragment): one straight edge would cut deep into a cell.
            while ch.deviation() > bend_tol and ch.refine():
                pass
    h, w = regions.cells.shape
    bent = 0
    for _ in range(10):
        polys, owner = _build_cells(chains, ncell, name)
        vpx, cells, groups = _number(polys, ncell, h)
        traced = vpx
        if not opt["match_areas"]:
            break
        on_edge = (vpx[:, 0] <= 0) | (vpx[:, 0] >= w) | (vpx[:, 1] <= 0) | (vpx[:, 1] >= h)
        vpx = _match_areas(traced, cells, px_area, groups, on_edge, _MAX_SHIFT)
        err = np.array([polygon_area(vpx[c]) for c in cells]) / px_area - 1
        # The cells still off: bend the edge of each that strays furthest from its chain
        # (by more than a pixel), and fit again.
        todo = set()
        for c in np.flatnonzero(np.abs(err) > _AREA_TOL) + 1:
            dev = [(chains[i].deviation(), i) for i, _ in owner[c]]
            d, i = max(dev)
            if d > 1.0:
                todo.add(i)
        if not todo:
            break
        bent += sum(chains[i].refine() for i in todo)
    shift = np.linalg.norm(vpx - traced, axis=1)
    areas_px = np.array([polygon_area(vpx[c]) for c in cells])
    s = math.sqrt(float(np.mean(areas_px[~cut] if (~cut).any() else areas_px)))
    vertices, cells = _row_order(vpx / s, cells)
    fixed = opt["fixed"]
    fix = np.zeros(len(vertices), dtype=bool)
    outer = boundary_vertices(cells, (), len(vertices))
    if fixed == "boundary":
        fix = outer.copy()
    elif fixed == "rim":
        for c in cells:
            if outer[c].any():
                fix[c] = True
    for c, is_cut in zip(cells, cut):
        if is_cut:
            fix[c] = True
    A0 = areas_px / s**2 if opt["preferred_area"] == "own" else np.ones(ncell)
    ps = opt["pixel_size"]
    meta: dict[str, Any] = {
        "source": source,
        "kind": kind,
        "image_shape": [int(h), int(w)],
        "pixels_per_unit": s,
        "pixel_size": None if ps is None else float(ps),
        "unit_length": None if ps is None else s * float(ps),
        "mean_cell_area_px": s * s,
        "mean_cell_area": None if ps is None else s * s * float(ps) ** 2,
        "labels": [int(i) for i in ids],
        "pixel_areas": [int(a) for a in px_area],
        "cut_labels": [int(i) for i in ids[cut]],
        "dropped": dict(regions.counts),
        "area_match_shift_px": {"mean": float(shift.mean()), "max": float(shift.max())},
    }
    try:
        tissue = Tissue.create(vertices, cells, fixed=fix, A0=A0, metadata=meta).validate()
    except MalformedNetworkError as e:
        raise ValueError(f"{name}: the traced network is not valid ({e})") from None
    return _apply_wound(tissue, opt["wound"], name)


def _apply_wound(tissue: Tissue, wound, name: str) -> Tissue:
    if wound is None:
        return tissue
    if isinstance(wound, bool):
        raise ValueError(f"wound must be a number of cells, label ids or a point, got {wound!r}")
    if isinstance(wound, int | np.integer):
        h, w = tissue.metadata["image_shape"]
        centre = pixels_to_tissue(tissue, (w / 2.0, h / 2.0))
        try:
            cell_at(tissue, centre)
        except ValueError:
            # The image centre is off the tissue: start from the cell nearest it.
            d = np.linalg.norm(tissue.centroids() - centre, axis=1)
            centre = tissue.centroids()[int(np.argmin(d))]
        return make_wound(tissue, int(wound), at=centre)
    if isinstance(wound, Mapping):
        unknown = set(wound) - {"at", "n_cells"}
        if unknown or "at" not in wound:
            raise ValueError(
                f"a wound mapping takes 'at' (X, Y in pixels) and 'n_cells', got {wound}"
            )
        at = np.asarray(wound["at"], dtype=np.float64).reshape(-1)
        if at.shape != (2,):
            raise ValueError(f"wound 'at' must be a point (X, Y) in pixels, got {wound['at']!r}")
        h, w = tissue.metadata["image_shape"]
        if not (0 <= at[0] <= w and 0 <= at[1] <= h):
            raise ValueError(
                f"{name}: the wound point (X, Y) = ({at[0]:g}, {at[1]:g}) is outside the image "
                f"({w} x {h} px)"
            )
        point = pixels_to_tissue(tissue, at)
        try:
            cell_at(tissue, point)
        except ValueError:
            raise ValueError(
                f"{name}: no cell under the wound point (X, Y) = ({at[0]:g}, {at[1]:g}) px"
            ) from None
        return make_wound(tissue, int(wound.get("n_cells", 1)), at=point)
    if isinstance(wound, Sequence | np.ndarray) and not isinstance(wound, str):
        return make_wound(tissue, labels=list(wound))
    raise ValueError(f"wound must be a number of cells, label ids or a point, got {wound!r}")
