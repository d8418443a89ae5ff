"""Drawing a tissue: cells coloured by number of sides, as in the paper's Fig. 1."""

from __future__ import annotations

import numpy as np

from .._domains import ArgumentError
from ._image_io import ImageError
from ._periodic import unwrap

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


def plot_tissue(
    tissue,
    ax=None,
    title: str | None = None,
    show_fixed: bool = True,
    *,
    image=None,
    alpha: float | None = None,
    show_labels: bool = False,
):
    """Draw a `Tissue`: cells filled by number of sides, the wound red, fixed vertices marked.

    A periodic tissue (`docs/periodic.md`) is drawn in its box, outlined: every face whole at
    its unwrapped position and in its images shifted by the box, clipped to the box, so a cell
    or a wound across the seam shows as its pieces on the opposite sides.

    **Arguments:** the `tissue`; `ax`, the matplotlib `Axes` to draw on (a new figure's if
    `None`); a `title`; `show_fixed` marks the fixed vertices. For a tissue imported from an
    image (`from_label_image`, `from_skeleton`): `image`, that image (an array) to draw the
    network over, in the frame of the tissue's metadata; `show_labels` writes each cell's image
    label at its centre. `alpha` is the opacity of the cells (default 1, or 0.45 over an image).

    **Returns:** the matplotlib `Axes`.

    **Raises:** `vmjax.ArgumentError` if `image` or `show_labels` is given for a tissue not
    imported from an image; `vmjax.ImageError` if `image` does not have the shape the tissue
    was imported from.
    """
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Patch

    from .._plotting import new_axes

    ax = new_axes(ax, figsize=(6, 6), layout=None)
    x = tissue.vertices
    if image is not None:
        extent = _image_extent(tissue, image)
        img = np.asarray(image)
        ax.imshow(
            img,
            cmap="gray" if img.ndim == 2 else None,
            extent=extent,
            origin="upper",
            interpolation="nearest",
            zorder=0,
        )
    alpha = (0.45 if image is not None else 1.0) if alpha is None else float(alpha)
    polys, colours = _images(tissue, [unwrap(x[list(c)], tissue.box) for c in tissue.cells])
    edge = "k" if image is None else "#ffd60a"
    cells = PolyCollection(polys, facecolors=colours, edgecolors=edge, linewidths=0.5, alpha=alpha)
    ax.add_collection(cells)
    drawn = [cells]
    if tissue.has_wound:
        wound, _ = _images(tissue, [tissue.outline(tissue.wound)])
        drawn.append(
            PolyCollection(
                wound,
                facecolors=SIDE_COLOURS["wound"],
                edgecolors=edge,
                linewidths=0.8,
                alpha=max(alpha, 0.7),
            )
        )
        ax.add_collection(drawn[-1])
    if tissue.box is not None:
        _clip_to_box(ax, tissue.box, drawn)
    if show_fixed:
        f = tissue.fixed & _used(tissue)
        ax.plot(x[f, 0], x[f, 1], ".", color="0.3" if image is None else "w", ms=2)
    if show_labels:
        labels = tissue.metadata.get("labels")
        if labels is None or len(labels) != tissue.n_cells:
            raise ArgumentError(
                "show_labels",
                show_labels,
                "needs a tissue imported from an image (this one has no image labels)",
            )
        for lab, (cx, cy) in zip(labels, tissue.centroids()):
            ax.text(cx, cy, str(lab), fontsize=4, ha="center", va="center", color="k")
    if image is not None:
        ax.set_xlim(extent[0], extent[1])
        ax.set_ylim(extent[2], extent[3])
    elif tissue.box is not None:
        pad = 0.03 * max(tissue.box)
        ax.set_xlim(-pad, tissue.box[0] + pad)
        ax.set_ylim(-pad, tissue.box[1] + pad)
    else:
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
        bbox_to_anchor=(0.5, -0.13),
        ncol=5,
        fontsize=7,
        frameon=False,
    )
    if title:
        ax.set_title(title)
    return ax


def _images(tissue, outlines):
    """The polygons to draw (each outline, and in a periodic box its images shifted by the box
    that reach into it) and their fill colours (by number of sides)."""
    polys, colours = [], []
    for xy in outlines:
        colour = _colour(len(xy))
        if tissue.box is None:
            polys.append(xy)
            colours.append(colour)
            continue
        L = np.asarray(tissue.box)
        for i in (-1, 0, 1):
            for j in (-1, 0, 1):
                moved = xy + np.array([i, j]) * L
                lo, hi = moved.min(axis=0), moved.max(axis=0)
                if np.all(hi > 0) and np.all(lo < L):
                    polys.append(moved)
                    colours.append(colour)
    return polys, colours


def _clip_to_box(ax, box, collections) -> None:
    """Clip the drawn faces to the periodic box and outline it."""
    from matplotlib.patches import Rectangle

    clip = Rectangle((0.0, 0.0), box[0], box[1], transform=ax.transData)
    for c in collections:
        c.set_clip_path(clip)
    ax.add_patch(Rectangle((0.0, 0.0), box[0], box[1], fill=False, edgecolor="k", lw=1.2))


def _image_extent(tissue, image) -> tuple[float, float, float, float]:
    """Where the image lies in the tissue's coordinates: (left, right, bottom, top)."""
    meta = tissue.metadata
    if "pixels_per_unit" not in meta or "image_shape" not in meta:
        raise ArgumentError(
            "image",
            ArgumentError.NO_VALUE,
            "this tissue was not imported from an image (no 'pixels_per_unit' and "
            "'image_shape' in its metadata), so it cannot be drawn over one",
        )
    h, w = meta["image_shape"]
    shape = np.shape(image)
    if tuple(shape[:2]) != (h, w):
        raise ImageError(
            f"the image is {_size(shape)} but the tissue was imported from one of {w} x {h} px"
        )
    s = float(meta["pixels_per_unit"])
    return (0.0, w / s, 0.0, h / s)


def _size(shape) -> str:
    if len(shape) < 2:
        return f"an array of shape {tuple(shape)}, not an image,"
    return f"{shape[1]} x {shape[0]} px"


def _used(tissue) -> np.ndarray:
    used = np.zeros(tissue.n_vertices, dtype=bool)
    for c in tissue.cells:
        used[list(c)] = True
    if tissue.has_wound:
        used[list(tissue.wound)] = True
    return used
