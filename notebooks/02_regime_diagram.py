# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Where does the closure threshold of a one-cell wound lie, against the mean field?
#
# A sweep of the paper's hexagonal tissue (225 cells, N_W = 1, gamma = 1.429) over p0 and
# lambda_W maps the healing regimes (the paper's Fig. 4a). For each p0 the closure threshold
# lambda_clo lies between the largest lambda_W that does not close by t = 10 and the smallest
# that does; a line `lambda_clo = A (B - p0)` is fitted and compared with the mean-field Eq. 10,
# `A = gamma sqrt(N_W) (rho_W / rho)^(1/2)`, `B = p0_crit = rho^(-1/2) = 3.722`.
#
# Set `VMJAX_SMALL=1` to run a reduced version (a 9 x 9 tissue, a coarse grid), as CI does.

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
p0s = np.round(np.arange(3.2, 3.81, 0.2 if small else 0.03), 2)
lambdas = np.round(np.arange(0.0, 1.01, 0.25 if small else 0.1), 2)
tissue = vmjax.make_wound(vmjax.hexagonal_tissue(rows, rows), 1)

# %%
res = vmjax.sweep({"hex": tissue}, dict(gamma=1.429, p0=p0s, lambda_w=lambdas), t_max=10.0)
print(len(res), "runs:", res.counts())

# %% [markdown]
# The thresholds and the line fit, with the mean-field line for comparison. Runs that have not
# closed by t = 10 count as not closed, which biases the simulated threshold upwards.

# %%
th = va.closure_thresholds(res)
p0_fit, lam_fit, sigma = va.threshold_points(th)
fit = va.fit_threshold_line(p0_fit, lam_fit, sigma) if len(p0_fit) >= 2 else None
if fit is not None:
    print(
        f"simulated: A = {fit.A:.3f} +- {fit.A_stderr:.3f}, B = {fit.B:.3f} +- {fit.B_stderr:.3f}"
    )
mf = va.theory_threshold(p0s, gamma=1.429, n_wound=1)
print("mean field at these p0:", np.round(mf, 3))

# %%
fig, axes = plt.subplots(1, 2, figsize=(10, 4))
va.plot_sweep_diagram(res, ax=axes[0])
va.plot_threshold_fit(th, fit, ax=axes[1])
fig.tight_layout()
fig.savefig(os.environ.get("VMJAX_NOTEBOOK_OUT", "regime_diagram.png"), dpi=120)
