# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Does a one-cell wound close where the mean-field theory says it should?
#
# We simulate the paper's hexagonal tissue (225 cells, N_W = 1, gamma = 1.429) over a range of
# wound tensions lambda_W at fixed p0, and compare the simulated closure threshold and closure
# times with the mean-field predictions of `vmjax.theory` (Eq. 10 and the integrated Eq. 7).
#
# Set `VMJAX_SMALL=1` to run a reduced version (a 9 x 9 tissue, fewer points), as CI does.

# %%
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import vmjax
import vmjax.theory as T

small = os.environ.get("VMJAX_SMALL") == "1"
rows = 9 if small else 15
p0 = 3.5
lambdas = np.linspace(0.1, 1.0, 4 if small else 10)
tissue = vmjax.make_wound(vmjax.hexagonal_tissue(rows, rows), 1)

# %%
results = [vmjax.simulate(tissue, vmjax.Params(1.429, p0, lw), 10.0) for lw in lambdas]
for lw, r in zip(lambdas, results):
    print(f"lambda_W = {lw:.2f}: {r.outcome:8s} closure_time = {r.closure_time}")

# %% [markdown]
# The mean-field closure threshold for this tissue (rho of the regular hexagon, N_C = number
# of cells of the intact tissue) and the closure times in units of tau_p (phi_W = 1):

# %%
n_c = rows * rows
lam_clo = float(T.lambda_clo(p0, n_cells=n_c, n_wound=1))
print(f"mean-field lambda_clo = {lam_clo:.4f}")
tau = [float(T.closure_time(p0, lw, n_cells=n_c, n_wound=1)) for lw in lambdas]

# %%
fig, ax = plt.subplots(figsize=(6, 4))
sim = [r.closure_time if r.closure_time is not None else np.nan for r in results]
ax.plot(lambdas, sim, "o-", label="simulation (area < 1/64)")
ax.plot(lambdas, tau, "s--", label=r"mean field, $\tau$ ($\phi_W = 1$)")
ax.axvline(lam_clo, color="0.5", ls=":", label=r"$\lambda_{clo}$ (Eq. 10)")
ax.set_xlabel(r"$\lambda_W$")
ax.set_ylabel(r"closure time / $\tau_\mu$")
ax.set_yscale("log")
ax.legend()
fig.tight_layout()
fig.savefig(os.environ.get("VMJAX_NOTEBOOK_OUT", "closure_vs_theory.png"), dpi=110)

# %% [markdown]
# Reading: the simulation's closure threshold lies near the mean-field lambda_clo, and the
# closure times follow the mean-field trend with a shape factor phi_W of order one (the theory
# leaves phi_W free). Runs just above the threshold are "long-time closures" that do not close
# by t = 10 and show up as partial.
