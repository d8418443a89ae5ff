# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # A wound in a tissue imported from a segmented image
#
# A real epithelium is not a honeycomb: its cells have many sizes and shapes. vmjax can build
# the vertex model's network from a segmented microscopy image (`docs/images.md`):
#
# - `vmjax.from_label_image(labels)`: a label image, one integer id per cell (0 = background),
#   as written by Cellpose, StarDist, a watershed, Tissue Analyzer or MorphoLibJ;
# - `vmjax.from_skeleton(outlines)`: a boundary skeleton, bright cell outlines on a dark
#   background (EpiTools, Tissue Analyzer's handCorrection.tif).
#
# Vertices go where three cells meet, every shared boundary becomes one straight edge, cells
# cut by the image border are dropped, and the outer ring of vertices is fixed. Lengths come
# out in units of sqrt(mean cell area): the pixel size (if given) converts them back to
# micrometres. Both need the optional `images` extra (`pip install "vmjax[images]"`:
# scikit-image, tifffile).
#
# To stay self-contained, this notebook makes its own "segmented image": a Voronoi label image
# computed with numpy (each pixel labelled by its nearest seed, the seeds spread by a few Lloyd
# iterations), written to a TIFF file and read back as you would read your own. With a real
# image, only the file name changes:
#
#     tissue = vmjax.from_label_image("my_labels.tif", pixel_size=0.25, wound=3)
#     image = vmjax.read_image("my_membrane_channel.tif")   # for the pictures
#
# We then remove the three cells nearest the image centre, simulate, and draw the network over
# the image. Set `VMJAX_SMALL=1` to run a reduced version (a smaller image, ~60 cells), as CI
# does.

# %%
import os
import tempfile

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import tifffile
from scipy.ndimage import gaussian_filter
from scipy.spatial import cKDTree

import vmjax
import vmjax.analysis as va

small = os.environ.get("VMJAX_SMALL") == "1"
size, n_seeds = (300, 100) if small else (600, 400)  # image side in pixels, number of cells
pixel_size = 0.25  # micrometres per pixel (a 40x objective, say)
n_wound = 3

# %% [markdown]
# ## A synthetic segmented image
#
# The label image, and for the pictures a fake membrane channel: bright lines where labels
# change, blurred by the optics and with camera noise.


# %%
def voronoi_labels(shape, n, seed, lloyd=5):
    """A label image 1..n: each pixel belongs to its nearest seed (Lloyd-relaxed seeds)."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]]
    pixels = np.stack([rows.ravel(), cols.ravel()], axis=1) + 0.5
    seeds = rng.uniform((0, 0), shape, size=(n, 2))
    for _ in range(lloyd):  # move every seed to the centre of its cell
        owner = cKDTree(seeds).query(pixels)[1]
        count = np.bincount(owner, minlength=n)[:, None]
        seeds = np.stack([np.bincount(owner, pixels[:, k], n) for k in (0, 1)], axis=1) / count
    return (cKDTree(seeds).query(pixels)[1] + 1).reshape(shape).astype(np.uint16)


labels = voronoi_labels((size, size), n_seeds, seed=0)
outlines = np.zeros(labels.shape, bool)  # one-pixel boundaries: a skeleton image
outlines[:, 1:] |= labels[:, 1:] != labels[:, :-1]
outlines[1:, :] |= labels[1:, :] != labels[:-1, :]
rng = np.random.default_rng(1)
membrane = gaussian_filter(outlines.astype(float), 1.2) + 0.04 * rng.standard_normal(labels.shape)
print(f"label image {labels.shape[1]} x {labels.shape[0]} px with {labels.max()} labels")

# %% [markdown]
# ## Import
#
# Written to a TIFF and read back, as a real segmentation would be. Each cell's preferred area
# A0 is its own measured area (the default, `preferred_area="own"`): the image is a snapshot of
# a tissue balanced with its own cell sizes, and with one A0 for all, cells of very different
# sizes would start far from equilibrium (`docs/images.md`). `wound=3` removes the three cells
# nearest the image centre (a list of label ids, or `{"at": (X, Y), "n_cells": n}` for a pixel
# position, pick other cells).

# %%
with tempfile.TemporaryDirectory() as folder:
    path = os.path.join(folder, "labels.tif")
    tifffile.imwrite(path, labels)
    tissue = vmjax.from_label_image(path, pixel_size=pixel_size, wound=n_wound)
meta = tissue.metadata
print(f"{tissue.n_cells} cells kept, dropped: {dict(meta['dropped'])}")
print(f"unit of length sqrt(mean cell area) = {meta['pixels_per_unit']:.1f} px = "
      f"{meta['unit_length']:.2f} um; mean cell area {meta['mean_cell_area']:.1f} um^2"
      )  # fmt: skip
print("wound: the cells of image labels", list(meta["wound_labels"]))

# %% [markdown]
# The same cells from the outline image instead (`from_skeleton`): the dark regions between the
# bright lines are the cells.

# %%
from_outlines = vmjax.from_skeleton(outlines.astype(np.uint8) * 255, pixel_size=pixel_size)
print(f"from the outlines: {from_outlines.n_cells} cells "
      f"(from the labels, before wounding: {tissue.n_cells + tissue.n_wound_cells})")  # fmt: skip

# %% [markdown]
# ## The wound heals
#
# A fluid-like tissue (p0 = 3.6, gamma = 1) with a purse string lambda_W = 1. Times are in
# tau_mu; to compare with a time-lapse, fit the time scale (`notebooks/03_fit_a_curve.py`,
# `vmjax.fit(..., time_unit="s")`).

# %%
params = vmjax.Params(gamma=1.0, p0=3.6, lambda_w=1.0)
first = vmjax.simulate(tissue, params, 10.0)
halfway = round(0.5 * first.t_final, 2)
result = vmjax.simulate(tissue, params, 10.0, snapshot_times=(halfway,))
closure = "never" if result.closure_time is None else f"t = {result.closure_time:.3f} tau_mu"
print(f"{result.outcome}: closure at {closure}, {int(result.n_t1[-1])} T1s, {result.status}")

# %% [markdown]
# ## Pictures
#
# The network drawn over the membrane image (`plot_tissue(..., image=...)` places the image in
# the tissue's coordinates, from its metadata). Cells are coloured by their number of sides,
# the wound red.

# %%
unit = meta["unit_length"]  # micrometres per unit of length
fig, axes = plt.subplots(2, 3, figsize=(16, 11))

ax = axes[0, 0]
shuffled = np.random.default_rng(2).permutation(labels.max() + 1)
ax.imshow(shuffled[labels], cmap="tab20", interpolation="nearest")
ax.set_title(f"synthetic label image ({labels.max()} labels)")
ax.set_xlabel("X / px")
ax.set_ylabel("Y / px")

vmjax.plot_tissue(tissue, ax=axes[0, 1], image=membrane,
                  title=f"imported network over the image: {tissue.n_cells} cells")  # fmt: skip
axes[0, 1].get_legend().set_bbox_to_anchor((0.5, -0.12))  # clear of the x label

centre = tissue.vertices[list(tissue.wound)].mean(axis=0)
for ax, (t, state) in zip(
    axes[0, 2:].tolist() + axes[1, :1].tolist(),
    [(halfway, result.snapshots[0][1]), (result.t_final, result.final)],
):
    vmjax.plot_tissue(state, ax=ax, image=membrane, show_fixed=False,
                      title=rf"t = {t:.2f} $\tau_\mu$, zoom (over the image at t = 0)")  # fmt: skip
    w0 = tissue.vertices[list(tissue.wound) + [tissue.wound[0]]]
    ax.plot(w0[:, 0], w0[:, 1], "--", color="w", lw=1.2, label="wound at t = 0")
    ax.set_xlim(centre[0] - 3, centre[0] + 3)
    ax.set_ylim(centre[1] - 3, centre[1] + 3)
    ax.legend(handles=ax.get_legend_handles_labels()[0], loc="upper right", fontsize=8)

va.plot_perimeter(result, ax=axes[1, 1])

ax = axes[1, 2]
ax.plot(result.t, result.wound_perimeter * unit, color="C0", lw=2)
ax.set_xlabel(r"time $t$ / $\tau_\mu$")
ax.set_ylabel(r"wound perimeter / $\mu$m", color="C0")
twin = ax.twinx()
twin.plot(result.t, result.wound_area * unit**2, "--", color="C1", lw=1.5)
twin.set_ylabel(r"wound area / $\mu$m$^2$", color="C1")
ax.set_ylim(bottom=0)
twin.set_ylim(bottom=0)
ax.set_title(rf"in physical units (pixel {pixel_size} $\mu$m, unit of length {unit:.2f} $\mu$m)")
ax.grid(alpha=0.3)

fig.suptitle(f"A {n_wound}-cell wound in a tissue imported from a segmented image "
             rf"($\gamma$ = 1, $p_0$ = 3.6, $\lambda_W$ = 1)", fontsize=14)  # fmt: skip
fig.tight_layout(rect=(0, 0, 1, 0.97), h_pad=3.0)
fig.savefig(os.environ.get("VMJAX_NOTEBOOK_OUT", "image_wound.png"), dpi=90)

# %% [markdown]
# Reading: the import keeps every cell that the image border does not cut, with its measured
# area; the outline image gives the same cells. The three-cell wound at the centre closes by a
# purse string with neighbour exchanges (T1s) among the irregular cells at its edge, which a
# regular honeycomb would not show. With a real segmentation, check the imported network over
# the image first (`vmjax network show tissue.json --image ... --labels` on the command line
# writes each cell's label, to pick the wound by label id).
