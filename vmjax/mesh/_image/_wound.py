"""The wound of an imported tissue: `wound=` of `from_label_image` and `from_skeleton`."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from ..._domains import ArgumentError
from .._generators import cell_at, make_wound
from .._tissue import Tissue
from ._frame import pixels_to_tissue

_KINDS = "a number of cells, a list of label ids or {'at': (X, Y), 'n_cells': n}"


def check_wound(wound) -> None:
    """Refuse a `wound=` of the wrong kind before any work (its cells are checked later, on
    the imported tissue).

    **Raises:** `vmjax.ArgumentError` naming `wound`.
    """
    if wound is None or isinstance(wound, Mapping):
        return
    if isinstance(wound, bool):
        raise ArgumentError("wound", wound, f"must be {_KINDS}")
    if isinstance(wound, int | np.integer):
        if wound < 1:
            raise ArgumentError("wound", wound, "must be >= 1 cells (None for no wound)")
        return
    if isinstance(wound, Sequence | np.ndarray) and not isinstance(wound, str | bytes):
        return
    raise ArgumentError("wound", wound, f"must be {_KINDS}")


def apply_wound(tissue: Tissue, wound, name: str) -> Tissue:
    """The tissue with the wound asked for by `wound` (see `from_label_image`), through
    `make_wound`.

    **Arguments:** the imported `tissue`; `wound`, `None` (no wound), an `int` n (the n cells
    nearest the image centre), a sequence of label ids, or a mapping `{"at": (X, Y),
    "n_cells": n}` in pixels; `name`, the image in messages.

    **Returns:** the wounded tissue (the tissue itself for `None`).

    **Raises:** `vmjax.ArgumentError` naming `wound` (too many cells, an unknown label), or
    `wound['at']` / `wound['n_cells']` of a mapping (a point off the image or in no cell);
    `vmjax.MalformedNetworkError` if the wound would reach the outer boundary or enclose cells.
    """
    check_wound(wound)
    if wound is None:
        return tissue
    if isinstance(wound, Mapping):
        return _wound_at(tissue, wound, name)
    try:
        if isinstance(wound, int | np.integer):
            return make_wound(tissue, int(wound), at=_centre(tissue))
        return make_wound(tissue, labels=list(wound))
    except ArgumentError as e:
        # make_wound's own argument (n_cells, labels): the caller gave `wound`.
        raise ArgumentError("wound", wound, e.allowed, e.hint) from None


def _centre(tissue: Tissue) -> np.ndarray:
    """The image centre in the tissue's coordinates, or the centroid nearest it if it is off
    the tissue."""
    h, w = tissue.metadata["image_shape"]
    centre = pixels_to_tissue(tissue, (w / 2.0, h / 2.0))
    try:
        cell_at(tissue, centre)
    except ArgumentError:
        d = np.linalg.norm(tissue.centroids() - centre, axis=1)
        centre = tissue.centroids()[int(np.argmin(d))]
    return centre


def _wound_at(tissue: Tissue, wound: Mapping, name: str) -> Tissue:
    unknown = set(wound) - {"at", "n_cells"}
    if unknown or "at" not in wound:
        raise ArgumentError("wound", wound, "a mapping takes 'at' (X, Y in pixels) and 'n_cells'")
    where = "wound['at']"
    try:
        at = np.asarray(wound["at"], dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        at = np.zeros(0)
    if at.shape != (2,) or not np.all(np.isfinite(at)):
        raise ArgumentError(where, wound["at"], "must be a finite point (X, Y) in pixels")
    h, w = tissue.metadata["image_shape"]
    point = (float(at[0]), float(at[1]))
    if not (0 <= at[0] <= w and 0 <= at[1] <= h):
        raise ArgumentError(where, point, f"is outside the image {name} ({w} x {h} px)")
    xy = pixels_to_tissue(tissue, at)
    try:
        cell_at(tissue, xy)
    except ArgumentError:
        raise ArgumentError(
            where,
            point,
            f"no cell of the tissue imported from {name} is under this pixel (it may have been "
            "dropped at the border or as too small)",
        ) from None
    try:
        return make_wound(tissue, wound.get("n_cells", 1), at=xy)
    except ArgumentError as e:
        raise ArgumentError(f"wound['{e.argument}']", e.value, e.allowed, e.hint) from None
