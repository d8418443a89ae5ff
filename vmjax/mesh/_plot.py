"""Drawing a tissue: cells coloured by number of sides, as in the paper's Fig. 1."""

from __future__ import annotations

import numpy as np

__all__ = ["SIDE_COLOURS", "plot_tissue"]

#: Fill colours by number of sides, as in the paper's Fig. 1; the wound is red.
SIDE_COLOURS = {
    "small": "#b39ddb",  # 3 or 4 sides (rare; after T1s)
    5: "#8ecae6",  # pentagons: light blue
    6: "#8fd694",  # hexagons: green
    "large": "#f4a259",  # 7 or more: orange
    "wound": "#d62828",
}


def _colour(n: int) -> str:
    if n <= 4:
        return SIDE_COLOURS["small"]
    if n in (5, 6):
        return SIDE_COLOURS[n]
    return SIDE_COLOURS["large"]


def plot_tissue(tissue, ax=None, title: str | None = None, show_fixed: bool = True):
    """Draw a `Tissue`: cells filled by number of sides, the wound red, fixed vertices marked.

    **Arguments:** the `tissue`; `ax`, the matplotlib `Axes` to draw on (a new figure's if
    `None`); a `title`; `show_fixed` marks the fixed vertices.

    **Returns:** the matplotlib `Axes`.
    """
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Patch

    from .._plotting import new_axes

    ax = new_axes(ax, figsize=(6, 6), layout=None)
    x = tissue.vertices
    polys = [x[list(c)] for c in tissue.cells]
    colours = [_colour(len(c)) for c in tissue.cells]
    ax.add_collection(PolyCollection(polys, facecolors=colours, edgecolors="k", linewidths=0.5))
    if tissue.has_wound:
        ax.add_collection(
            PolyCollection(
                [x[list(tissue.wound)]],
                facecolors=SIDE_COLOURS["wound"],
                edgecolors="k",
                linewidths=0.8,
            )
        )
    if show_fixed:
        f = tissue.fixed & _used(tissue)
        ax.plot(x[f, 0], x[f, 1], ".", color="0.3", ms=2)
    lo, hi = x[_used(tissue)].min(axis=0), x[_used(tissue)].max(axis=0)
    pad = 0.03 * (hi - lo).max()
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel(r"$x\ /\ \sqrt{A_0}$")
    ax.set_ylabel(r"$y\ /\ \sqrt{A_0}$")
    handles = [
        Patch(facecolor=SIDE_COLOURS[5], edgecolor="k", label="pentagon"),
        Patch(facecolor=SIDE_COLOURS[6], edgecolor="k", label="hexagon"),
        Patch(facecolor=SIDE_COLOURS["large"], edgecolor="k", label="7+ sides"),
        Patch(facecolor=SIDE_COLOURS["small"], edgecolor="k", label="3-4 sides"),
        Patch(facecolor=SIDE_COLOURS["wound"], edgecolor="k", label="wound"),
    ]
    ax.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, -0.1),
        ncol=5,
        fontsize=7,
        frameon=False,
    )
    if title:
        ax.set_title(title)
    return ax


def _used(tissue) -> np.ndarray:
    used = np.zeros(tissue.n_vertices, dtype=bool)
    for c in tissue.cells:
        used[list(c)] = True
    if tissue.has_wound:
        used[list(tissue.wound)] = True
    return used
