"""Draw `docs/img/periodic_tissues.png`: periodic tissues with wounds across the seam, each
cell drawn whole (its images shifted by the box, clipped to the box).

    python docs/img/make_periodic.py
"""

from pathlib import Path

from matplotlib.figure import Figure

import vmjax
from vmjax._plotting import save

hexagons = vmjax.make_wound(vmjax.hexagonal_tissue(16, 14, periodic=True), 7, at=(0.0, 0.0))
voronoi = vmjax.make_wound(vmjax.voronoi_tissue(225, 0, periodic=True), 10, at=(15.0, 7.5))
fig = Figure(figsize=(11.0, 6.6), layout="constrained")
axs = fig.subplots(1, 2)
for ax, t, name in [(axs[0], hexagons, "hexagonal"), (axs[1], voronoi, "Voronoi")]:
    Lx, Ly = t.box
    vmjax.plot_tissue(
        t,
        ax=ax,
        title=f"periodic {name}, {t.n_cells + t.n_wound_cells} cells, box {Lx:.2f} x {Ly:.2f}\n"
        f"$N_W$ = {t.n_wound_cells} across the seam: area {t.wound_area():.3f}, "
        f"perimeter {t.wound_perimeter():.3f}",
    )
handles = axs[-1].get_legend().legend_handles
for ax in axs:
    ax.get_legend().remove()
fig.legend(handles=handles, loc="outside lower center", ncols=5, frameon=False)
save(fig, Path(__file__).parent / "periodic_tissues.png", dpi=100)

# A wound across the seam closing: the 7-cell hexagonal one at p0 = 3.6, lambda_W = 2 (closes
# at t = 4.76 with 7 T1s), drawn at four times (`docs/img/periodic_closing.png`).
run = vmjax.simulate(hexagons, vmjax.Params(1.0, 3.6, 2.0), 10.0, snapshot_times=[0.0, 2.0, 4.0])
frames = [*run.snapshots, (run.t_final, run.final)]
fig = Figure(figsize=(14.0, 4.4), layout="constrained")
axs = fig.subplots(1, len(frames))
for ax, (t, tissue) in zip(axs, frames):
    n_t1 = int(sum(1 for e in run.t1_events if e[0] <= t + 1e-9 and e[1] == "t1"))
    label = "closed" if t >= run.t_final else f"area {tissue.wound_area():.2f}"
    vmjax.plot_tissue(tissue, ax=ax, title=f"t = {t:.2f}: {label}, {n_t1} T1s")
for ax in axs:
    if ax.get_legend() is not None:
        ax.get_legend().remove()
fig.suptitle(
    f"periodic hexagonal tissue (box {hexagons.box[0]:.2f} x {hexagons.box[1]:.2f}), "
    f"7-cell wound across the seam, p0 = 3.6, lambda_W = 2: {run.outcome} at "
    f"{run.closure_time:.2f}"
)
save(fig, Path(__file__).parent / "periodic_closing.png", dpi=90)
