"""Reading segmented images: TIFF, PNG (and other formats imageio reads) and `.npy` arrays.

scikit-image and tifffile are an optional extra (`pip install 'vmjax[images]'`); they are
imported here, lazily, so that `import vmjax` does not need them.
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

__all__ = ["read_image", "require_images", "label_array", "boundary_mask"]

_MISSING = (
    "reading and importing images needs scikit-image and tifffile; "
    "install them with `pip install 'vmjax[images]'`"
)


def require_images():
    """Import scikit-image (and check for tifffile), or raise an `ImportError` saying how to
    install them.

    **Returns:** the `skimage` module, with its `measure` and `segmentation` submodules loaded.
    """
    try:
        import imageio.v3  # noqa: F401  (scikit-image's image reader)
        import skimage
        import skimage.measure
        import skimage.segmentation
        import tifffile  # noqa: F401  (skimage reads TIFF through it; we call it directly)
    except ImportError as e:
        raise ImportError(f"{_MISSING} ({e})") from e
    return skimage


def read_image(path: str | os.PathLike) -> np.ndarray:
    """Read an image or a label array from a file.

    `.tif` / `.tiff` through tifffile, `.npy` through numpy (no pickles), anything else
    (PNG, JPEG, BMP...) through imageio's pillow plugin, scikit-image's own reader. Singleton
    axes are removed, so a one-page stack reads as its page.

    **Arguments:** the `path` of the file.

    **Returns:** the pixel array: `(H, W)`, or `(H, W, 3 | 4)` for a colour image.

    **Raises:** `ValueError` naming the file if it is missing, cannot be decoded, or is not one
    2-D (possibly colour) image; `ImportError` if the `images` extra is not installed.
    """
    p = os.fspath(path)
    if not os.path.isfile(p):
        raise ValueError(f"{p}: no such image file")
    ext = os.path.splitext(p)[1].lower()
    if ext == ".npy":
        try:
            arr = np.load(p, allow_pickle=False)
        except (OSError, ValueError, EOFError) as e:
            raise ValueError(f"{p}: not a readable .npy array ({e})") from None
    else:
        require_images()
        try:
            if ext in (".tif", ".tiff"):
                arr = _read_tiff(p)
            else:
                # imageio is scikit-image's reader; decoding from memory with pillow named
                # avoids probing every plugin (which leaves the file open when all fail).
                import imageio.v3 as iio

                with open(p, "rb") as f:
                    data = f.read()
                arr = iio.imread(data, plugin="pillow")
        except Exception as e:  # noqa: BLE001  (decoders raise anything on a corrupt file)
            raise ValueError(f"{p}: cannot read it as an image ({type(e).__name__}: {e})") from None
    return _as_plane(np.asarray(arr), p)


def _read_tiff(path: str) -> np.ndarray:
    import logging

    import tifffile

    # tifffile logs what it cannot parse (a corrupt file reads as no pages) on its logger;
    # the error raised below says it once, so keep that logger quiet while reading.
    log = logging.getLogger("tifffile")
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        return tifffile.imread(path)
    finally:
        log.setLevel(level)


def _as_plane(arr: np.ndarray, name: str) -> np.ndarray:
    if arr.dtype == object or arr.dtype.kind not in "biuf":
        raise ValueError(f"{name}: pixels of type {arr.dtype} are not an image")
    if arr.size == 0:
        raise ValueError(f"{name}: the file holds no image data (corrupt or empty?)")
    arr = np.squeeze(arr)
    colour = arr.ndim == 3 and arr.shape[-1] in (3, 4)
    if arr.ndim != 2 and not colour:
        raise ValueError(
            f"{name}: an array of shape {arr.shape} is not one 2-D image; "
            "give a single plane (e.g. the apical slice of a stack)"
        )
    if min(arr.shape[:2]) < 3:
        raise ValueError(f"{name}: an image of {arr.shape[0]} x {arr.shape[1]} px is too small")
    return arr


def label_array(image: Any, name: str) -> np.ndarray:
    """A label image as non-negative int64 ids.

    Integer arrays are used as they are; float arrays must hold whole numbers; a colour image
    is read as colour-coded labels (every distinct colour one id, black 0).

    **Raises:** `ValueError` naming `name` for a binary, fractional or negative array.
    """
    arr = _as_plane(np.asarray(image), name)
    if arr.ndim == 3:
        rgb = arr[..., :3].reshape(-1, 3)
        colours, inverse = np.unique(rgb, axis=0, return_inverse=True)
        ids = inverse.reshape(arr.shape[:2]).astype(np.int64)
        black = np.flatnonzero((colours == 0).all(axis=1))
        # Colour ids start at 1; black (if present) becomes 0, the background.
        ids = ids + 1
        if black.size:
            ids[ids == black[0] + 1] = 0
        return ids
    if arr.dtype == bool:
        raise ValueError(
            f"{name}: a binary (boolean) image is not a label image; import cell boundaries "
            "with from_skeleton (--kind skeleton), or label the cells first"
        )
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            raise ValueError(
                f"{name}: labels must be whole numbers, but this {arr.dtype} image has "
                "fractional or non-finite values (an intensity image? use from_skeleton / "
                "--kind skeleton for boundary images)"
            )
    if np.any(arr < 0):
        raise ValueError(f"{name}: labels must be >= 0, found {int(arr.min())}")
    return arr.astype(np.int64)


def boundary_mask(image: Any, name: str, invert: bool = False) -> np.ndarray:
    """The boundary pixels of a skeleton image: bright lines on a dark background.

    Booleans are used as they are; an image of two values (0/1, 0/255, 16-bit...) has its
    brighter value as boundary; other grey levels are split by Otsu's threshold; a colour
    image is first reduced to its brightest channel. `invert=True` takes dark lines on a bright
    background instead.

    **Raises:** `ValueError` naming `name` for an image of one value, or one that is mostly
    boundary (probably inverted).
    """
    arr = _as_plane(np.asarray(image), name)
    if arr.ndim == 3:
        arr = arr[..., :3].max(axis=-1)
    if arr.dtype == bool:
        mask = arr.copy()
    else:
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: the image has NaN or infinite pixels")
        values = np.unique(arr)
        if values.size == 1:
            raise ValueError(f"{name}: the image is empty (every pixel is {values[0]})")
        if values.size == 2:
            mask = arr == values[1]
        else:
            from skimage.filters import threshold_otsu

            mask = arr > threshold_otsu(arr)
    if invert:
        mask = ~mask
    if not mask.any() or mask.all():
        raise ValueError(f"{name}: the image is empty (no boundary pixels)")
    if mask.mean() > 0.5:
        raise ValueError(
            f"{name}: {100 * mask.mean():.0f}% of the pixels are boundary; a skeleton is bright "
            "lines on a dark background (pass invert=True for dark lines on a bright one)"
        )
    return mask
