"""An importer of another program's format: the apical plane of a pyVertexModel 3D geometry."""

from __future__ import annotations

import os

import numpy as np

from ..._domains import ArgumentError
from .._image_io import IMPORT_BYTES_PER_PIXEL, require_image_memory, require_images
from .._tissue import MalformedNetworkError, Tissue
from ._pipeline import from_label_image

#: Background pixels round the rendered cells, on each side.
_MARGIN = 20


def from_pyvertexmodel(path: str | os.PathLike, *, pixels: int = 800, **kwargs) -> Tissue:
    """The apical plane of a pyVertexModel 3D geometry (`.mat`, its `Geo` struct) as a 2D tissue.

    Each cell's top surface is made of several faces (`InterfaceType` 1); its outline is the
    top-face edges that belong to one top face only. The outlines are rendered into a label
    image of `pixels` x `pixels` and imported by `from_label_image` (keyword arguments go to
    it), so that junctions, units and validation are those of any image.

    **Arguments:** the `path` of the `.mat` file; `pixels`, the side of the label image
    (50 to 20000); keyword arguments of `from_label_image`.

    **Returns:** a validated `Tissue`, as `from_label_image`.

    **Raises:** `vmjax.MalformedNetworkError` naming the file if it is missing or not such a
    geometry; `vmjax.ArgumentError` for `pixels` out of range; those of `from_label_image`.
    """
    from scipy.io import loadmat
    from scipy.io.matlab import MatReadError

    require_images()
    if isinstance(pixels, bool) or not isinstance(pixels, int | np.integer):
        raise ArgumentError("pixels", pixels, "must be an integer in [50, 20000]")
    if not 50 <= pixels <= 20000:
        raise ArgumentError("pixels", pixels, "must be an integer in [50, 20000]")
    p = os.fspath(path)
    # The label image (int32) and its import, before it is drawn.
    need = (4 + IMPORT_BYTES_PER_PIXEL) * float(pixels) ** 2
    require_image_memory(f"{p} at pixels={pixels}", (pixels, pixels), need, "import")
    if not os.path.isfile(p):
        what = "a folder" if os.path.isdir(p) else "no such file"
        raise MalformedNetworkError(f"{p}: {what}, not a pyVertexModel geometry (.mat)")
    try:
        geo = loadmat(p, squeeze_me=True, struct_as_record=False)["Geo"]
        n = int(geo.nCells)
        cells = np.atleast_1d(geo.Cells)[:n]
    except (KeyError, AttributeError, TypeError, ValueError, OSError, MatReadError) as e:
        raise MalformedNetworkError(
            f"{p}: not a pyVertexModel geometry (.mat with Geo): {e}"
        ) from None
    if n < 2:
        raise MalformedNetworkError(f"{p}: the geometry has {n} cells; a network needs two")
    polys = [_apical_outline(cell, p) for cell in cells]
    return from_label_image(_render(polys, int(pixels)), **kwargs)


def _apical_outline(cell, path: str) -> np.ndarray:
    """The `(n, 2)` outline (x, y) of a cell's top surface: the edges of its top-face
    triangles that belong to one triangle only, chained into a loop."""
    try:
        y = np.asarray(cell.Y)
        count: dict[tuple[int, int], int] = {}
        for face in np.atleast_1d(cell.Faces):
            if face.InterfaceType != 1:
                continue
            for tri in np.atleast_1d(face.Tris):
                a, b = sorted(int(v) - 1 for v in np.asarray(tri.Edge))
                count[(a, b)] = count.get((a, b), 0) + 1
    except (AttributeError, TypeError, ValueError) as e:
        raise MalformedNetworkError(f"{path}: a cell is not a pyVertexModel cell: {e}") from None
    nxt: dict[int, list[int]] = {}
    for a, b in (e for e, k in count.items() if k == 1):
        nxt.setdefault(a, []).append(b)
        nxt.setdefault(b, []).append(a)
    if not nxt:
        raise MalformedNetworkError(f"{path}: a cell has no apical (top) faces")
    loop = [next(iter(nxt))]
    try:
        while len(loop) < len(nxt):
            loop.append(next(v for v in nxt[loop[-1]] if len(loop) < 2 or v != loop[-2]))
        return y[loop, :2]
    except (StopIteration, IndexError):
        raise MalformedNetworkError(
            f"{path}: the apical outline of a cell is not one closed loop"
        ) from None


def _render(polys: list[np.ndarray], pixels: int) -> np.ndarray:
    """A `pixels` x `pixels` label image of the polygons (label k + 1 for polygon k), y up,
    scaled to fill it but for a background margin."""
    from skimage.draw import polygon as draw_polygon

    lo = np.min([p.min(0) for p in polys], 0)
    hi = np.max([p.max(0) for p in polys], 0)
    scale = (pixels - 2 * _MARGIN) / (hi - lo).max()
    lab = np.zeros((pixels, pixels), np.int32)
    for k, p in enumerate(polys):
        rows = _MARGIN + (hi[1] - p[:, 1]) * scale - 0.5
        cols = _MARGIN + (p[:, 0] - lo[0]) * scale - 0.5
        rr, cc = draw_polygon(rows, cols, lab.shape)
        lab[rr, cc] = k + 1
    return lab
