"""The two readers, `from_label_image` and `from_skeleton`, and the stages they share.

Regions (`_regions`), territories (`_territories`), junctions and boundaries (`_trace`), cell
polygons (`_polygons`), areas (`_areas`), then units, fixed vertices, preferred areas,
metadata and the wound (`_wound`), here.
"""

from __future__ import annotations

import math
import os
from typing import Any, Literal

import numpy as np

from ..._domains import ArgumentError
from .._image_io import (
    IMPORT_BYTES_PER_PIXEL,
    ImageError,
    boundary_mask,
    label_array,
    load_image,
    require_image_memory,
    require_images,
)
from .._tissue import MalformedNetworkError, Tissue, boundary_vertices, polygon_area
from ._areas import AREA_TOL, MAX_SHIFT, match_areas
from ._polygons import build_cells, number_vertices, row_order
from ._regions import Regions, regions_from_labels, regions_from_skeleton
from ._territories import territories
from ._trace import Chain, trace
from ._wound import apply_wound, check_wound

#: The T1 threshold of `simulate` (0.05 / sqrt(pi)); a four-way junction is split into two
#: three-way ones this far apart times `_SPLIT`, so that the first T1 check resolves it.
_L_MIN = 0.05 / math.sqrt(math.pi)
_SPLIT = 0.5


def from_label_image(
    labels,
    *,
    pixel_size: float | None = None,
    wound=None,
    fixed: Literal["boundary", "rim", "none"] = "boundary",
    border: Literal["drop", "fix"] = "drop",
    min_area: float = 0.15,
    preferred_area: Literal["own", "mean"] = "own",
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
    - `preferred_area`: `"own"` (default: each cell's A0 is its own area in the image, so that
      the imported tissue starts near the mechanical balance it was imaged in) or `"mean"`
      (A0 = 1, the mean cell area, for every cell: cells of other sizes start under large
      pressures, and a real tissue's small cells fold within ~0.05 tau_mu; `docs/images.md`).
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

    **Raises:** `vmjax.ImageError` naming the image and the problem (a missing, unreadable or
    too large file, a wrong dtype, no cells, one cell, an enclosed background hole, a network
    that cannot be made valid); `vmjax.ArgumentError` for an option outside its domain (the
    wound included); `ImportError` if scikit-image is not installed
    (`pip install 'vmjax[images]'`).
    """
    opt = _options(locals())
    if isinstance(background, bool) or not isinstance(background, int | np.integer):
        raise ArgumentError("background", background, "must be an integer label id")
    skimage = require_images()
    name, source, image = _load(labels, "label image")
    lab = label_array(image, name)
    regions = regions_from_labels(skimage, lab, int(background), border, min_area, name)
    return _finish(skimage, regions, name, source, "labels", opt)


def from_skeleton(
    image,
    *,
    pixel_size: float | None = None,
    wound=None,
    fixed: Literal["boundary", "rim", "none"] = "boundary",
    border: Literal["drop", "fix"] = "drop",
    min_area: float = 0.15,
    preferred_area: Literal["own", "mean"] = "own",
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
    for dark lines on a bright background; the others as for `from_label_image` (each cell's
    own area its preferred area by default).

    **Returns:** a validated `Tissue` (metadata as for `from_label_image`).

    **Raises:** `vmjax.ImageError` naming the image and the problem (unreadable, too large,
    empty, no closed cells, one cell...); `vmjax.ArgumentError` for an option outside its
    domain; `ImportError` if scikit-image is not installed.
    """
    opt = _options(locals())
    if not isinstance(invert, bool | np.bool_):
        raise ArgumentError("invert", invert, "must be True or False")
    skimage = require_images()
    name, source, img = _load(image, "skeleton image")
    mask = boundary_mask(img, name, invert=bool(invert))
    regions = regions_from_skeleton(skimage, mask, border, min_area, name)
    return _finish(skimage, regions, name, source, "skeleton", opt)


# --------------------------------------------------------------------------- inputs
def _load(x, what: str) -> tuple[str, str | None, np.ndarray]:
    """`(name for messages, source path or None, pixels)`, the memory of the import checked
    (from the file's header, or the array's shape) before any work."""
    if isinstance(x, str | os.PathLike):
        return os.fspath(x), os.fspath(x), load_image(x, IMPORT_BYTES_PER_PIXEL)
    name = f"the {what}"
    arr = np.asarray(x)
    if arr.ndim >= 2:
        h, w = arr.shape[:2] if arr.ndim == 2 or arr.shape[-1] in (3, 4) else arr.shape[-2:]
        require_image_memory(name, (h, w), IMPORT_BYTES_PER_PIXEL * h * w, "import")
    return name, None, arr


_CHOICES = {
    "fixed": ("boundary", "rim", "none"),
    "border": ("drop", "fix"),
    "preferred_area": ("own", "mean"),
}


def _options(args: dict) -> dict:
    """Check the keyword options shared by both readers; return them as a dict.

    **Raises:** `vmjax.ArgumentError` naming the first option outside its domain.
    """
    opt = {k: args[k] for k in _OPTIONS}
    for k, choices in _CHOICES.items():
        if opt[k] not in choices:
            raise ArgumentError(k, opt[k], "must be " + ", ".join(repr(c) for c in choices))
    m = opt["min_area"]
    if not (_is_number(m) and 0 <= m < 1):
        raise ArgumentError("min_area", m, "must be a fraction of the median area in [0, 1)")
    for k in ("outer_tolerance", "bend_tolerance"):
        if not (_is_number(opt[k]) and 0 <= opt[k] <= 1e6):
            raise ArgumentError(k, opt[k], "must be a number in [0, 1e6] (sqrt(mean area))")
    ps = opt["pixel_size"]
    # Beyond 1e+-100 the physical areas (pixel_size^2 times the pixels) overflow or vanish.
    if ps is not None and not (_is_number(ps) and 1e-100 <= ps <= 1e100):
        raise ArgumentError("pixel_size", ps, "must be a positive number in [1e-100, 1e100]")
    check_wound(opt["wound"])
    if not isinstance(opt["match_areas"], bool | np.bool_):
        raise ArgumentError("match_areas", opt["match_areas"], "must be True or False")
    return opt


def _is_number(x) -> bool:
    return (
        isinstance(x, int | float | np.integer | np.floating)
        and not isinstance(x, bool)
        and math.isfinite(x)
    )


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


# --------------------------------------------------------------------------- the stages
def _finish(skimage, regions: Regions, name, source, kind, opt) -> Tissue:
    """Territories, junctions, polygons and areas of the regions; the tissue, its metadata and
    its wound."""
    terr, ext_sub, ids = territories(skimage, regions, name)
    ncell = int(terr.max())
    px_area = np.bincount(terr.ravel(), minlength=ncell + 1)[1:].astype(np.float64)
    cut = np.isin(ids, list(regions.cut))
    whole = px_area[~cut] if (~cut).any() else px_area
    s_est = math.sqrt(float(np.mean(whole)))
    _positions, chains = trace(terr, ext_sub, _SPLIT * _L_MIN * s_est, name)
    _simplify(skimage, chains, opt["outer_tolerance"] * s_est, opt["bend_tolerance"] * s_est)
    h, w = regions.cells.shape
    vpx, traced, cells = _fit_polygons(chains, ncell, px_area, (h, w), opt["match_areas"], name)
    shift = np.linalg.norm(vpx - traced, axis=1)
    areas_px = np.array([polygon_area(vpx[c]) for c in cells])
    s = math.sqrt(float(np.mean(areas_px[~cut] if (~cut).any() else areas_px)))
    vertices, cells = row_order(vpx / s, cells)
    fix = _fixed_vertices(cells, cut, opt["fixed"], len(vertices))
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
        raise ImageError(f"{name}: the traced network is not valid ({e})") from None
    return apply_wound(tissue, opt["wound"], name)


def _simplify(skimage, chains: list[Chain], outer_tol: float, bend_tol: float) -> None:
    """Keep the points of each chain that its straight edges need: the free outer edge
    followed to `outer_tol` (Douglas-Peucker), a shared boundary bent where it strays beyond
    `bend_tol` (pixels) from its straight edge."""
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


def _fit_polygons(chains, ncell, px_area, hw, match: bool, name):
    """The cell polygons, their vertices moved to match the cells' areas (`match_areas`); a
    cell still more than `AREA_TOL` off has its most bent edge bent, and the fit is repeated.

    **Returns:** `(vertices, traced, cells)`: the vertex positions (y-up pixels), the traced
    positions before the fit, and each cell's vertex ids.
    """
    h, w = hw
    for _ in range(10):
        polys, owner = build_cells(chains, ncell, name)
        vpx, cells, groups = number_vertices(polys, ncell, h)
        traced = vpx
        if not match:
            break
        on_edge = (vpx[:, 0] <= 0) | (vpx[:, 0] >= w) | (vpx[:, 1] <= 0) | (vpx[:, 1] >= h)
        vpx = match_areas(traced, cells, px_area, groups, on_edge, MAX_SHIFT)
        err = np.array([polygon_area(vpx[c]) for c in cells]) / px_area - 1
        # The cells still off: bend the edge of each that strays furthest from its chain
        # (by more than a pixel), and fit again.
        todo = set()
        for c in np.flatnonzero(np.abs(err) > AREA_TOL) + 1:
            d, i = max((chains[i].deviation(), i) for i, _ in owner[c])
            if d > 1.0:
                todo.add(i)
        if not todo:
            break
        for i in todo:
            chains[i].refine()
    return vpx, traced, cells


def _fixed_vertices(cells, cut, fixed: str, n_vertices: int) -> np.ndarray:
    """The fixed vertices: the outer boundary (`"boundary"`), the outer ring of cells
    (`"rim"`) or none, and every vertex of a kept cut cell."""
    fix = np.zeros(n_vertices, dtype=bool)
    outer = boundary_vertices(cells, (), n_vertices)
    if fixed == "boundary":
        fix = outer.copy()
    elif fixed == "rim":
        for c in cells:
            if outer[c].any():
                fix[c] = True
    for c, is_cut in zip(cells, cut):
        if is_cut:
            fix[c] = True
    return fix
