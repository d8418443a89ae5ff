"""Stage 1, regions: the candidate cells of a label image or a skeleton, and the exterior.

A label image gives its cells directly; a skeleton (bright boundary lines) is labelled first,
its dark 4-connected regions being the cells (`skimage.measure.label`). The region outside the
tissue (touching the image edge, or inside a frame drawn round the image) is the exterior,
never a cell. Cells cut by the image border and regions below `min_area` are dropped, or the
cut cells kept (`border="fix"`).
"""

from __future__ import annotations

import numpy as np

from .._image_io import ImageError


class Regions:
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


def keep_largest_pieces(skimage, lab: np.ndarray) -> np.ndarray:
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


def regions_from_labels(skimage, lab, background, border, min_area, name) -> Regions:
    """The regions of a label image: each label's largest 4-connected piece; the exterior is
    the background wider than a thin line that reaches the image edge.

    **Arguments:** the `skimage` module; `lab`, the `(H, W)` non-negative int64 labels; the
    `background` id; `border` and `min_area` as in `from_label_image`; `name` in messages.

    **Returns:** the `Regions`.

    **Raises:** `vmjax.ImageError` naming the image if it has no cells, one label, a label 0
    that is not the background, or wide background enclosed by cells (a hole).
    """
    from scipy import ndimage as ndi

    if background != 0 and np.any(lab == 0):
        raise ImageError(
            f"{name}: with background={background}, label 0 cannot also be a cell; "
            "relabel the image"
        )
    none = lab == background
    cells = np.where(none, 0, lab)
    if not cells.any():
        raise ImageError(f"{name}: the image has no cells (every pixel is background)")
    distinct = np.unique(cells[cells > 0])
    if distinct.size == 1:
        raise ImageError(
            f"{name}: the image has one label ({distinct[0]}) besides the background, but a "
            "label image has one id per cell (a boundary skeleton? use from_skeleton, "
            "--kind skeleton)"
        )
    cells = keep_largest_pieces(skimage, cells)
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
        raise ImageError(
            f"{name}: {holes[k]} background pixels around (X, Y) = ({cc.mean():.0f}, "
            f"{rr.mean():.0f}) are enclosed by cells; a network cannot have holes "
            "(label that region as a cell)"
        )
    return _sort_regions(cells, outside, ids, areas, cut_ids, border, min_area, median, name)


def _sort_regions(cells, outside, ids, areas, cut_ids, border, min_area, median, name):
    """Drop the fragments below `min_area` of the median and, with `border="drop"`, the cells
    cut by the border (kept as dropped exterior); count what was dropped."""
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
        raise ImageError(f"{name}: no closed cells: {why}")
    return Regions(cells, outside, dropped, cut_kept, counts)


def regions_from_skeleton(skimage, mask, border, min_area, name) -> Regions:
    """The regions of a skeleton: the dark 4-connected regions between the boundary pixels
    `mask`; a region at the image edge (or a frame line) is the exterior if it is more than
    twice as large as every closed region, and a cut cell otherwise.

    **Returns:** the `Regions` (`border`, `min_area` as in `from_skeleton`).

    **Raises:** `vmjax.ImageError` naming the image if it is all boundary or has no closed
    region.
    """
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
        raise ImageError(f"{name}: the image is all boundary")
    lab = skimage.measure.label(~mask, connectivity=1, background=0)
    if lab.max() == 0:
        raise ImageError(f"{name}: the image has no dark regions between boundaries")
    ids, areas = np.unique(lab[lab > 0], return_counts=True)
    at_edge = _touching_border(lab, (t, b, left, r))
    closed = ~np.isin(ids, list(at_edge))
    if not closed.any():
        raise ImageError(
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
