"""Figures: tissues coloured by number of sides (the paper's Fig. 1) and wound perimeter curves."""

from __future__ import annotations

import numpy as np

__all__ = ["SIDE_COLOURS", "plot_tissue", "plot_perimeter"]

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

    **Returns:** the matplotlib `Axes`.
    """
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Patch

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 6))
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


def plot_perimeter(result, ax=None, normalise: bool = True):
    """Wound perimeter (and area) against time for a `SimResult`, closure time marked.

    **Returns:** the matplotlib `Axes`.
    """
    import matplotlib.pyplot as plt

    if ax is None:
        _, ax = plt.subplots(figsize=(6, 4))
    p = np.asarray(result.wound_perimeter)
    a = np.asarray(result.wound_area)
    if normalise and p.size and p[0] > 0:
        ax.plot(result.t, p / p[0], "-", color="C0", lw=2, label=r"perimeter $p_W/p_W(0)$")
        ax.plot(result.t, a / a[0], "--", color="C1", lw=1.5, label=r"area $a_W/a_W(0)$")
        ax.set_ylabel("wound size / initial")
        ratio = result.config.get("closure_ratio")
        if ratio is not None and result.config.get("measure") == "area":
            ax.axhline(ratio, color="0.6", lw=0.8, ls=":", label=f"closure threshold ({ratio:.3g})")
    else:
        ax.plot(result.t, p, "-", color="C0", lw=2, label=r"perimeter $p_W$")
        ax.set_ylabel(r"wound perimeter $p_W\ /\ \sqrt{A_0}$")
    if result.closure_time is not None:
        ax.axvline(
            result.closure_time,
            color="C3",
            lw=1,
            ls="--",
            label=f"closure t = {result.closure_time:.3f}",
        )
    pr = result.params.as_dict()

    def fmt(v):
        return f"{v:.4g}" if isinstance(v, float) else "per cell"

    ax.set_title(
        rf"$\gamma$={fmt(pr['gamma'])}, $p_0$={fmt(pr['p0'])}, $\lambda_W$={fmt(pr['lambda_w'])}:"
        f" {result.outcome}"
    )
    ax.set_xlabel(r"time $t\ /\ \tau_\mu$")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax
