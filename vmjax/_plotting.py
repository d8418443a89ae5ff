"""Plotting helpers shared by every stage that draws: style, colours, new axes, saving.

matplotlib's object-oriented API only (no pyplot: no global state, no display backend, safe
under any backend and in threads); matplotlib is imported lazily, so importing vmjax does not
pay for it.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["RC", "FIGSIZE", "rc", "new_axes", "colormap", "norm", "save"]

# Sizes for a figure printed about 8-9 cm wide.
RC = {
    "font.size": 10,
    "axes.labelsize": 11,
    "axes.titlesize": 10,
    "legend.fontsize": 8,
    "legend.framealpha": 0.9,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
}
FIGSIZE = (5.4, 4.0)


def rc():
    """A matplotlib `rc_context` with vmjax's figure style."""
    import matplotlib as mpl

    return mpl.rc_context(RC)


def new_axes(ax: Axes | None = None, figsize=FIGSIZE, layout: str | None = "constrained") -> Axes:
    """`ax` if given, else the axes of a new (pyplot-free) figure of `figsize` inches."""
    if ax is not None:
        return ax
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout=layout).add_subplot()


def colormap():
    """viridis without its lightest end, which vanishes on white paper."""
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap

    return ListedColormap(colormaps["viridis"](np.linspace(0.0, 0.85, 256)))


def norm(values: np.ndarray):
    """A `Normalize` spanning `values` (widened by 0.5 each way when they are all equal)."""
    from matplotlib.colors import Normalize

    lo, hi = float(np.min(values)), float(np.max(values))
    if lo == hi:
        lo, hi = lo - 0.5, hi + 0.5
    return Normalize(lo, hi)


def save(fig, path: str | os.PathLike, dpi: float = 120) -> str:
    """Write `fig` to `path` through a temporary name renamed into place; returns the path."""
    path = os.fspath(path)
    root, ext = os.path.splitext(path)
    tmp = f"{root}.tmp{ext}"
    fig.savefig(tmp, dpi=dpi)
    os.replace(tmp, path)
    return path
