"""The image frame of an imported tissue: image pixels to tissue coordinates and back.

The pixel in row r, column c covers x in [c, c + 1] / s, y in [H - r - 1, H - r] / s, with H
the image height and s the metadata's `pixels_per_unit`: the image's bottom-left corner is the
origin, y up. Points in pixels are image coordinates as ImageJ/Fiji report them: X to the right
and Y down from the top-left corner.
"""

from __future__ import annotations

import numpy as np

from ..._domains import ArgumentError
from .._tissue import Tissue


def pixels_to_tissue(tissue: Tissue, points) -> np.ndarray:
    """Image points `(X, Y)` in pixels (X right, Y down from the top-left corner) to the
    tissue's coordinates, for a tissue imported from an image.

    **Arguments:** the `tissue` (from `from_label_image`, `from_skeleton`); `points`, an array
    `(..., 2)` of pixel points.

    **Returns:** the points in the tissue's coordinates, `(..., 2)` float64.

    **Raises:** `vmjax.ArgumentError` if the tissue has no image frame in its metadata.
    """
    s, h = _frame(tissue)
    p = np.asarray(points, dtype=np.float64)
    return np.stack([p[..., 0] / s, (h - p[..., 1]) / s], axis=-1)


def tissue_to_pixels(tissue: Tissue, xy) -> np.ndarray:
    """The inverse of `pixels_to_tissue`: tissue coordinates to image pixels `(X, Y)`.

    **Raises:** `vmjax.ArgumentError` if the tissue has no image frame in its metadata.
    """
    s, h = _frame(tissue)
    p = np.asarray(xy, dtype=np.float64)
    return np.stack([p[..., 0] * s, h - p[..., 1] * s], axis=-1)


def _frame(tissue: Tissue) -> tuple[float, float]:
    meta = tissue.metadata
    if "pixels_per_unit" not in meta or "image_shape" not in meta:
        raise ArgumentError(
            "tissue",
            ArgumentError.NO_VALUE,
            "has no image frame (metadata 'pixels_per_unit', 'image_shape'): it was not "
            "imported from an image",
        )
    return float(meta["pixels_per_unit"]), float(meta["image_shape"][0])
