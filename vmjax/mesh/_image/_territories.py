"""Stage 2, territories: every pixel shared out among the cells and the exterior.

Every pixel that belongs to no region (a boundary line, a dropped fragment) goes to the nearest
region (`skimage.segmentation.expand_labels`), so that the cells tile the tissue with no gaps;
pieces cut off, holes and pinches are then cleaned until each cell is one simply connected
patch and the tissue one patch without holes.
"""

from __future__ import annotations

import numpy as np

from .._image_io import ImageError
from ._regions import Regions, keep_largest_pieces


def territories(skimage, regions: Regions, name: str):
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
        raise ImageError(f"{name}: the image has only one cell; a network needs at least two")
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
        work = keep_largest_pieces(skimage, work)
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
        raise ImageError(f"{name}: could not clean the segmentation into a simple tissue")
    present = np.unique(work[(work > 0) & (work != ext)])
    if len(present) == 0:
        raise ImageError(f"{name}: the image has no cells")
    if len(present) == 1:
        raise ImageError(f"{name}: the image has only one cell; a network needs at least two")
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
