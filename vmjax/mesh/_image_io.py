"""Reading segmented images: TIFF, PNG (and other formats imageio reads) and `.npy` arrays.

Every reader looks at the file's header first (its size, type and number of planes, without
decoding a pixel) and refuses an image that this machine's memory cannot hold, before
decoding it. scikit-image and tifffile are an optional extra (`pip install 'vmjax[images]'`);
they are imported here, lazily, so that `import vmjax` does not need them.
"""

from __future__ import annotations

import contextlib
import logging
import math
import os
import warnings
from typing import Any

import numpy as np

from .._domains import InputError, format_bytes, memory_available, warn_if_long

_MISSING = (
    "reading and importing images needs scikit-image and tifffile; "
    "install them with `pip install 'vmjax[images]'`"
)

#: Peak memory of an import (`from_label_image`, `from_skeleton`) per pixel, beyond the image
#: itself. Measured: 120-170 bytes on label images and skeletons of 1000^2 and 2000^2 px with
#: 400-1800 cells (int64 label images, the territory cleaning's copies, distance transforms).
IMPORT_BYTES_PER_PIXEL = 200
#: Time of an import per pixel (measured: 2.2-3.1 us on the same images, one core).
_IMPORT_SECONDS_PER_PIXEL = 3e-6
#: Extensions read by numpy and tifffile; any other goes to imageio's pillow plugin.
_TIFF = (".tif", ".tiff")


class ImageError(InputError):
    """An image (or label array) that cannot be imported: missing, undecodable, of the wrong
    shape or kind, or too large for this machine's memory; the message names the file."""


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
    axes are removed, so a one-page stack reads as its page. The header is read first: an
    image whose pixels would not fit in the memory available is refused before decoding.

    **Arguments:** the `path` of the file.

    **Returns:** the pixel array: `(H, W)`, or `(H, W, 3 | 4)` for a colour image.

    **Raises:** `vmjax.ImageError` naming the file if it is missing, a folder, empty, cannot be
    decoded, is not one 2-D (possibly colour) image of at least 3 x 3 px, or too large for the
    memory available; `ImportError` if the `images` extra is not installed.
    """
    return load_image(path, 0)


def load_image(path: str | os.PathLike, bytes_per_pixel: float) -> np.ndarray:
    """`read_image`, refusing an image whose decoding plus `bytes_per_pixel` per pixel (the
    work that follows: `IMPORT_BYTES_PER_PIXEL` for an import) exceeds the memory available.

    **Raises:** as `read_image`.
    """
    p = os.fspath(path)
    ext = os.path.splitext(p)[1].lower()
    (h, w), decode = _size(p, ext)
    doing = "import" if bytes_per_pixel else "read"
    require_image_memory(p, (h, w), decode + bytes_per_pixel * h * w, doing)
    if ext == ".npy":
        try:
            arr = np.load(p, allow_pickle=False)
        except (OSError, ValueError, EOFError) as e:
            raise ImageError(f"{p}: not a readable .npy array ({e})") from None
    else:
        try:
            if ext in _TIFF:
                arr = _read_tiff(p)
            else:
                arr = _read_pillow(p)
        except Exception as e:  # noqa: BLE001  (decoders raise anything on a corrupt file)
            raise ImageError(f"{p}: cannot read it as an image ({type(e).__name__}: {e})") from None
    return _as_plane(np.asarray(arr), p)


def image_size(path: str | os.PathLike) -> tuple[int, int]:
    """The size `(H, W)` in pixels of the image in a file, from its header alone.

    **Raises:** as `read_image`, but for the memory.
    """
    p = os.fspath(path)
    return _size(p, os.path.splitext(p)[1].lower())[0]


def _size(p: str, ext: str) -> tuple[tuple[int, int], float]:
    """`((H, W), bytes to decode)` of the image in file `p`, from its header."""
    if os.path.isdir(p):
        raise ImageError(f"{p}: is a folder, not an image file; give the image file's path")
    if not os.path.isfile(p):
        raise ImageError(f"{p}: no such image file")
    if os.path.getsize(p) == 0:
        raise ImageError(f"{p}: the file is empty (0 bytes)")
    if ext != ".npy":
        require_images()
    shape, decode = _header(p, ext)
    h, w = _plane_shape(shape, p)[:2]
    return (h, w), decode


def require_image_memory(name: str, hw: tuple[int, int], nbytes: float, doing: str) -> None:
    """Refuse an image of `hw = (H, W)` px whose processing needs `nbytes` of memory when this
    machine has less available (80% of it, as `vmjax._domains.require_memory`); warn
    (`vmjax.LongRunWarning`) if an import is expected to take more than ten minutes.

    **Raises:** `vmjax.ImageError` naming the image, its size, the memory it would need, the
    memory available and a size that would fit.
    """
    h, w = int(hw[0]), int(hw[1])
    have = memory_available()
    if nbytes > 0.8 * have:
        f = math.sqrt(0.8 * have / nbytes)
        raise ImageError(
            f"{name}: a {w} x {h} px image would need about {format_bytes(nbytes)} of memory to "
            f"{doing}, and this machine has {format_bytes(have)} available; crop or downsample "
            f"it (to about {max(1, int(w * f))} x {max(1, int(h * f))} px or less)"
        )
    if doing == "import":
        warn_if_long(_IMPORT_SECONDS_PER_PIXEL * h * w, f"importing a {w} x {h} px image")


def _header(p: str, ext: str) -> tuple[tuple[int, ...], float]:
    """The shape of the pixels in file `p` and the bytes that decoding them needs, from the
    file's header alone."""
    if ext == ".npy":
        shape, dtype = _npy_header(p)
        return shape, float(np.prod(shape, dtype=np.float64)) * dtype.itemsize
    if ext in _TIFF:
        try:
            with _quiet_tifffile():
                import tifffile

                with tifffile.TiffFile(p) as tif:
                    series = tif.series[0]
                    shape, dtype = tuple(series.shape), np.dtype(series.dtype)
                    if series.axes.startswith("S"):  # colour in separate planes
                        shape = shape[1:] + shape[:1]
        except Exception as e:  # noqa: BLE001  (a corrupt header raises anything)
            raise ImageError(f"{p}: cannot read it as an image ({type(e).__name__}: {e})") from None
        _check_dtype(dtype, p)
        return shape, float(np.prod(shape, dtype=np.float64)) * dtype.itemsize
    from PIL import Image

    try:
        with _no_pillow_limit(), Image.open(p) as im:
            (w, h), mode, bands = im.size, im.mode, len(im.getbands())
    except Exception as e:  # noqa: BLE001
        raise ImageError(
            f"{p}: cannot read it as an image ({type(e).__name__}: {e}){_named_as(p)}"
        ) from None
    itemsize = 2 if mode.startswith("I;16") else 4 if mode in ("I", "F", "I;32") else 1
    channels = 4 if mode in ("P", "PA") else bands  # a palette is expanded to its colours
    # pillow's copy of the pixels and numpy's, and the file's bytes read into memory.
    return (h, w), 2.0 * h * w * channels * itemsize + os.path.getsize(p)


def _named_as(p: str) -> str:
    """A hint for a file whose content is of another format than its extension says."""
    with open(p, "rb") as f:
        start = f.read(8)
    if start.startswith(b"\x93NUMPY"):
        return "; it is a NumPy .npy array: name it .npy"
    if start[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"):
        return "; it is a TIFF file: name it .tif"
    return ""


def _npy_header(p: str) -> tuple[tuple[int, ...], np.dtype]:
    fmt = np.lib.format
    with open(p, "rb") as f:
        try:
            version = fmt.read_magic(f)
        except ValueError:
            raise ImageError(
                f"{p}: not a NumPy .npy file (it does not start with the .npy signature; "
                "write label arrays with numpy.save)"
            ) from None
        try:
            if version == (1, 0):
                shape, _fortran, dtype = fmt.read_array_header_1_0(f)
            elif version == (2, 0):
                shape, _fortran, dtype = fmt.read_array_header_2_0(f)
            else:
                raise ValueError(f"format version {version[0]}.{version[1]}, not 1.0 or 2.0")
        except ValueError as e:
            raise ImageError(f"{p}: not a readable .npy array ({e})") from None
    _check_dtype(dtype, p)
    return tuple(int(d) for d in shape), dtype


def _check_dtype(dtype: np.dtype, name: str) -> None:
    if dtype.hasobject:
        raise ImageError(f"{name}: the array holds Python objects (pickled data), not pixels")
    if dtype.kind not in "biuf":
        raise ImageError(f"{name}: pixels of type {dtype} are not an image")


def _plane_shape(shape: tuple[int, ...], name: str) -> tuple[int, ...]:
    """The shape of the one image plane in an array of `shape` (singleton axes removed).

    **Raises:** `vmjax.ImageError` naming `name` unless it is one 2-D (possibly colour) image
    of at least 3 x 3 px.
    """
    if 0 in shape:
        raise ImageError(f"{name}: the file holds no image data (an array of shape {shape})")
    plane = tuple(d for d in shape if d != 1)
    colour = len(plane) == 3 and plane[-1] in (3, 4)
    if len(plane) < 2 and len(shape) >= 2:
        plane = tuple(shape[-2:]) if len(plane) == 0 else _keep_two(shape)
    elif len(plane) != 2 and not colour:
        if len(shape) == 0:
            raise ImageError(f"{name}: the array holds a single number, not an image")
        if len(shape) == 1:
            raise ImageError(f"{name}: a 1-D array of {shape[0]} values is not an image")
        raise ImageError(
            f"{name}: an array of shape {shape} is not one 2-D image; "
            "give a single plane (e.g. the apical slice of a stack)"
        )
    if min(plane[:2]) < 3:
        raise ImageError(
            f"{name}: a {plane[1]} x {plane[0]} px image is too small (a network needs cells "
            "of several pixels)"
        )
    return plane


def _keep_two(shape: tuple[int, ...]) -> tuple[int, ...]:
    # One axis longer than 1 among singletons: a 1 x N (or N x 1) image.
    rows = [d for d in shape if d != 1]
    return (1, rows[0]) if shape[-1] != 1 else (rows[0], 1)


def _as_plane(arr: np.ndarray, name: str) -> np.ndarray:
    _check_dtype(arr.dtype, name)
    _plane_shape(arr.shape, name)
    return np.squeeze(arr)


def _read_tiff(p: str) -> np.ndarray:
    """The first series of a TIFF file, its colour samples last (as `imread` of a PNG)."""
    import tifffile

    with _quiet_tifffile(), tifffile.TiffFile(p) as tif:
        series = tif.series[0]
        arr = series.asarray()
        return np.moveaxis(arr, 0, -1) if series.axes.startswith("S") else arr


def _read_pillow(p: str) -> np.ndarray:
    # imageio is scikit-image's reader; decoding from memory with pillow named avoids probing
    # every plugin (which leaves the file open when all fail).
    import imageio.v3 as iio

    with open(p, "rb") as f:
        data = f.read()
    with _no_pillow_limit():
        return iio.imread(data, plugin="pillow")


@contextlib.contextmanager
def _no_pillow_limit():
    """Lift pillow's decompression-bomb limit (`PIL.Image.MAX_IMAGE_PIXELS`, ~89 Mpx) while
    reading: its refusal says nothing of the image's size, and imageio reports it as "an
    unknown error"; `require_image_memory` guards the memory instead, from the header."""
    from PIL import Image

    limit = Image.MAX_IMAGE_PIXELS
    Image.MAX_IMAGE_PIXELS = None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            yield
    finally:
        Image.MAX_IMAGE_PIXELS = limit


@contextlib.contextmanager
def _quiet_tifffile():
    # tifffile logs what it cannot parse (a corrupt file reads as no pages) on its logger; the
    # error raised says it once, so keep that logger quiet while reading.
    log = logging.getLogger("tifffile")
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        log.setLevel(level)


def label_array(image: Any, name: str) -> np.ndarray:
    """A label image as non-negative int64 ids.

    Integer arrays are used as they are; float arrays must hold whole numbers; a colour image
    is read as colour-coded labels (every distinct colour one id, black 0).

    **Raises:** `vmjax.ImageError` naming `name` for a binary, fractional or negative array, or
    one that is not a 2-D image.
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
        raise ImageError(
            f"{name}: a binary (boolean) image is not a label image; import cell boundaries "
            "with from_skeleton (--kind skeleton), or label the cells first"
        )
    if arr.dtype.kind == "f":
        if not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr)):
            raise ImageError(
                f"{name}: labels must be whole numbers, but this {arr.dtype} image has "
                "fractional or non-finite values (an intensity image? use from_skeleton / "
                "--kind skeleton for boundary images)"
            )
        if np.abs(arr).max() >= 2.0**62:
            raise ImageError(f"{name}: labels must be below 2^62, found {arr.max():g}")
    if np.any(arr < 0):
        raise ImageError(f"{name}: labels must be >= 0, found {int(arr.min())}")
    if arr.dtype == np.uint64 and arr.max() >= 2**63:
        raise ImageError(f"{name}: labels must be below 2^63, found {int(arr.max())}")
    return arr.astype(np.int64)


def boundary_mask(image: Any, name: str, invert: bool = False) -> np.ndarray:
    """The boundary pixels of a skeleton image: bright lines on a dark background.

    Booleans are used as they are; an image of two values (0/1, 0/255, 16-bit...) has its
    brighter value as boundary; other grey levels are split by Otsu's threshold; a colour
    image is first reduced to its brightest channel. `invert=True` takes dark lines on a bright
    background instead.

    **Raises:** `vmjax.ImageError` naming `name` for an image of one value, or one that is
    mostly boundary (probably inverted).
    """
    arr = _as_plane(np.asarray(image), name)
    if arr.ndim == 3:
        arr = arr[..., :3].max(axis=-1)
    if arr.dtype == bool:
        mask = arr.copy()
    else:
        if arr.dtype.kind == "f" and not np.all(np.isfinite(arr)):
            raise ImageError(f"{name}: the image has NaN or infinite pixels")
        values = np.unique(arr)
        if values.size == 1:
            raise ImageError(f"{name}: the image is empty (every pixel is {values[0]})")
        if values.size == 2:
            mask = arr == values[1]
        else:
            from skimage.filters import threshold_otsu

            mask = arr > threshold_otsu(arr)
    if invert:
        mask = ~mask
    if not mask.any() or mask.all():
        raise ImageError(f"{name}: the image is empty (no boundary pixels)")
    if mask.mean() > 0.5:
        raise ImageError(
            f"{name}: {100 * mask.mean():.0f}% of the pixels are boundary; a skeleton is bright "
            "lines on a dark background (pass invert=True for dark lines on a bright one)"
        )
    return mask
