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
