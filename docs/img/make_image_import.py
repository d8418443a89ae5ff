"""Draw `docs/img/image_import.png`: a one-cell wound closing in the apical plane of
pyVertexModel's wing-disc geometry (MIT), imported through a label image.

    VMJAX_TEST_DATA=../shared/data python docs/img/make_image_import.py
"""

import os
from pathlib import Path

from matplotlib.figure import Figure

import vmjax
from vmjax._plotting import save

data = Path(
    os.environ.get("VMJAX_TEST_DATA", Path(__file__).resolve().parents[3] / "shared" / "data")
)
# Each cell's own area is its preferred area (the importers' default, docs/images.md).
tissue = vmjax.mesh.from_pyvertexmodel(data / "pyvertexmodel-wingdisc150" / "wing_disc_150.mat")
wounded = vmjax.make_wound(tissue, 1)
r = vmjax.simulate(
    wounded, vmjax.Params(gamma=1.0, p0=3.6, lambda_w=0.6), 6.0, snapshot_times=[1.0]
)
fig = Figure(figsize=(13.2, 5.4), layout="constrained")
axs = fig.subplots(1, 3)
for ax, (t, tis) in zip(axs, [(0.0, wounded), r.snapshots[0], (r.t_final, r.final)]):
    vmjax.plot_tissue(tis, ax=ax, title=f"t = {t:.2f} $\\tau_\\mu$")
handles = axs[-1].get_legend().legend_handles
for ax in axs:
    ax.get_legend().remove()
fig.legend(handles=handles, loc="outside lower center", ncols=5, frameon=False)
fig.suptitle(
    f"Wing-disc apical plane ({wounded.n_cells} cells, from a label image): a one-cell wound "
    f"closes at t = {r.closure_time:.2f} with {int(r.n_t1[-1])} T1s "
    r"($\gamma$ = 1, $p_0$ = 3.6, $\lambda_W$ = 0.6)"
)
save(fig, Path(__file__).parent / "image_import.png", dpi=100)
