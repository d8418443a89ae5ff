# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Simulate one wound
#
# The first thing to do with vmjax: take the paper's tissue, remove one cell, and watch the hole
# close (or open). The model is the 2D vertex model
#
#     F = sum_cells [ 1/2 (a - 1)^2 + gamma/2 (p - p0)^2 ] + lambda_W p_W,      dr/dt = -dF/dr
#
# with a the area and p the perimeter of each cell, p0 the target shape index, gamma the
# perimeter stiffness, and lambda_W a line tension on the wound's edge (the actomyosin purse
# string) acting on the wound perimeter p_W. Times are in units of tau_mu (the friction time),
# lengths in units of sqrt(A0) (A0 the preferred cell area), so a cell has area ~1.
#
# We run
#
# 1. the paper's network, 15 x 15 regular hexagons with one cell removed at the centre
#    (gamma = 1.429, p0 = 3.5, lambda_W = 0.5), with the authors' protocol (`vmjax.REFERENCE`:
#    relax the intact tissue for 2.5 tau_mu, explicit Euler with dt = 0.05), and once more with
#    vmjax's default adaptive solver to see that they agree;
# 2. an opening wound: a stiffer, solid-like tissue (low p0 = 3.2) with a weak purse string
#    (lambda_W = 0.1), below the closure threshold, followed past the opening criterion;
# 3. the same one-cell wound in an irregular (Voronoi) tissue, where cells exchange neighbours
#    (T1 transitions) as the wound closes.
#
# Set `VMJAX_SMALL=1` to run a reduced version (a 9 x 9 tissue, a 64-cell Voronoi tissue, a
# shorter animation), as CI does.

# %%
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import vmjax
import vmjax.analysis as va

small = os.environ.get("VMJAX_SMALL") == "1"
rows = 9 if small else 15
n_voronoi = 64 if small else 225
out = os.environ.get("VMJAX_NOTEBOOK_OUT", "one_wound.png")

# %% [markdown]
# ## 1. The paper's wound, with the reference protocol
#
# `vmjax.REFERENCE` holds the reference protocol's `simulate` options (Euler, dt = 0.05, the
# T1 lengths, the closure and opening rules). The protocol also relaxes the *intact* tissue for
# 2.5 tau_mu before the cell is removed; `vmjax.relax` does that (the same options apply; the
# wound tension plays no role in a tissue without a wound).

# %%
params = vmjax.Params(gamma=1.429, p0=3.5, lambda_w=0.5)
intact = vmjax.hexagonal_tissue(rows, rows)
relaxed = vmjax.relax(intact, params, 2.5, **vmjax.REFERENCE)
tissue = vmjax.make_wound(relaxed, 1)
print(f"{tissue.n_cells} cells around a wound of {tissue.n_wound_cells} cell")

snapshots = (1.0, 2.0, 3.0, 4.0, 5.0)  # keep the whole tissue at these times, for the pictures
run = vmjax.simulate(tissue, params, 10.0, snapshot_times=snapshots, **vmjax.REFERENCE)


def report(name, r):
    closure = "never" if r.closure_time is None else f"{r.closure_time:.3f} tau_mu"
    print(f"{name:28s} {r.outcome:7s} closure time {closure:15s} T1s {int(r.n_t1[-1]):3d}  "
          f"stopped at t = {r.t_final:.2f} ({r.status})")  # fmt: skip


report("hexagonal, reference", run)

# %% [markdown]
# The same run with vmjax's default integrator (adaptive Bogacki-Shampine, rtol 1e-5) on the
# unrelaxed network (a regular hexagonal network is already at rest: the relaxation does not
# move it). The closure time agrees with the reference protocol's to a fraction of a percent.

# %%
default = vmjax.simulate(vmjax.make_wound(intact, 1), params, 10.0)
report("hexagonal, default solver", default)
print(f"relative difference of the closure times: "
      f"{abs(default.closure_time / run.closure_time - 1):.2%}")  # fmt: skip

# %% [markdown]
# ## 2. An opening wound
#
# Below the closure threshold lambda_clo(p0) (Eq. 10 of the paper; `vmjax.theory.lambda_clo`,
# 0.75 at p0 = 3.2) the purse string is too weak to overcome the pull of the surrounding cells,
# which are stretched beyond their preferred shape: the hole grows. A run normally stops once
# the wound's area has doubled (outcome "open"); `stop_on_outcome=False` follows it on, and the
# cells around it stretch and exchange neighbours as it widens.

# %%
opening_params = vmjax.Params(gamma=1.429, p0=3.2, lambda_w=0.1)
print(f"mean-field threshold lambda_clo(3.2) = "
      f"{float(vmjax.theory.lambda_clo(3.2, n_cells=rows * rows)):.3f}")  # fmt: skip
opening = vmjax.simulate(vmjax.make_wound(intact, 1), opening_params, 5.0, stop_on_outcome=False,
                         snapshot_times=(0.5, 1.0, 2.0, 3.0, 4.0))  # fmt: skip
report("hexagonal, opening", opening)
print(f"wound area at t = 5: {opening.wound_area[-1] / opening.wound_area[0]:.1f} x initial")

# %% [markdown]
# ## 3. An irregular tissue
#
# `vmjax.voronoi_tissue` builds a Voronoi network (Lloyd-relaxed seeds). As in the reference
# protocol, each cell gets its own initial area as preferred area and the intact network is
# relaxed before wounding (an unrelaxed Voronoi network is far from equilibrium). The
# irregular cells around the wound exchange neighbours as it closes: each T1 transition is
# counted.

# %%
vparams = vmjax.Params(gamma=1.84, p0=3.5, lambda_w=1.0)
voronoi = vmjax.voronoi_tissue(n_voronoi, seed=1, preferred_area="own")
voronoi = vmjax.make_wound(vmjax.relax(voronoi, vparams, 2.5), 1)
vsnapshots = (0.15, 0.3, 0.45, 0.6, 0.75) if small else (0.4, 0.8, 1.2, 1.6, 2.0)
vrun = vmjax.simulate(voronoi, vparams, 10.0, snapshot_times=vsnapshots)
report(f"Voronoi {n_voronoi} cells", vrun)
for t, kind, _ in vrun.t1_events:
    print(f"  {kind} at t = {t:.3f}")

# %% [markdown]
# ## Pictures
#
# Cells are coloured by their number of sides, as in the paper's Fig. 1. The middle column
# zooms on the wound and draws its outline at several times over the last state; the right
# column gives the wound's perimeter and area, each divided by its initial value.


# %%
def move_side_legend(ax):
    """Move `plot_tissue`'s legend of cell colours clear of the x label."""
    ax.get_legend().set_bbox_to_anchor((0.5, -0.13))


def zoom_on_wound(ax, r):
    """The last state, zoomed on the wound, with the wound's outline at the snapshot times."""
    vmjax.plot_tissue(r.final, ax=ax, show_fixed=False)
    states = [(0.0, r.initial), *r.snapshots, (r.t_final, r.final)]
    for k, (t, state) in enumerate(states):
        if state.has_wound:
            w = state.vertices[list(state.wound) + [state.wound[0]]]
            ax.plot(w[:, 0], w[:, 1], "-", color=plt.cm.viridis(k / (len(states) - 1)), lw=1.5,
                    label=rf"wound at t = {t:.2f} $\tau_\mu$")  # fmt: skip
    pts = np.concatenate([s.vertices[list(s.wound)] for _, s in states if s.has_wound])
    centre = 0.5 * (pts.min(axis=0) + pts.max(axis=0))
    half_width = max(2.6, 0.75 * float(np.max(pts.max(axis=0) - pts.min(axis=0))))
    ax.set_xlim(centre[0] - half_width, centre[0] + half_width)
    ax.set_ylim(centre[1] - half_width, centre[1] + half_width)
    ax.legend(fontsize=7, loc="upper right", framealpha=0.9)


def outcome_text(r):
    if r.closure_time is not None:
        return rf"closed at t = {r.closure_time:.2f} $\tau_\mu$, {int(r.n_t1[-1])} T1s"
    return rf"{r.outcome} at t = {r.t_final:.1f} $\tau_\mu$, {int(r.n_t1[-1])} T1s"


cases = [
    (run, f"hexagonal {rows} x {rows}, reference protocol"),
    (opening, "hexagonal, opening (p0 = 3.2, lambda_W = 0.1)"),
    (vrun, f"Voronoi, {n_voronoi} cells (gamma = 1.84)"),
]
fig, axes = plt.subplots(3, 3, figsize=(15, 15.5))
for row, (r, name) in zip(axes, cases):
    vmjax.plot_tissue(r.initial, ax=row[0], title=f"{name}: t = 0")
    move_side_legend(row[0])
    zoom_on_wound(row[1], r)
    row[1].set_title(f"zoom on the wound: {outcome_text(r)}")
    va.plot_perimeter(r, ax=row[2])
axes[0, 2].plot(default.t, default.wound_area / default.wound_area[0], ":", color="k", lw=1.5,
                label="area, default adaptive solver")  # fmt: skip
axes[0, 2].legend(fontsize=8)
fig.suptitle("One wound in the vertex model: closing (top), opening (middle), irregular tissue "
             "(bottom)", fontsize=14)  # fmt: skip
fig.tight_layout(h_pad=2.5, rect=(0, 0, 1, 0.98))
fig.savefig(out, dpi=90)

# %% [markdown]
# ## An animation
#
# `vmjax.analysis.animate` re-runs a simulation keeping the tissue at each frame and writes a GIF
# (or an MP4 where ffmpeg is installed). It takes a wounded `Tissue` with its parameters, or the
# folder written by `vmjax simulate --out DIR` on the command line. It is written beside the
# figure.

# %%
gif = os.path.splitext(out)[0] + ".gif"
va.animate(voronoi, gif, frames=len(vsnapshots) if small else 40, fps=8, dpi=60 if small else 80,
           params=vparams, t_max=10.0)  # fmt: skip
print("wrote", gif)

# %% [markdown]
# Reading: at p0 = 3.5 and lambda_W = 0.5 the one-cell hole in the regular tissue shrinks
# smoothly and closes near t = 5.3 tau_mu (the paper's protocol and vmjax's adaptive solver
# agree), without any neighbour exchange. In the solid-like tissue (p0 = 3.2) a weak purse
# string loses: the wound opens, and the stretched cells around it rearrange by T1s as it
# widens. In the irregular tissue the wound closes faster at a stronger purse string, with T1s
# at its edge: the cells bordering it change neighbours as it shrinks. `notebooks/
# 04_mean_field_regimes.py` explains where the line between opening and closing lies.
