# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Fitting p0 and lambda_W to a wound's perimeter curve
#
# An experiment gives a wound's perimeter over time; the vertex model has a line tension
# lambda_W on the wound's edge and a target shape index p0 in every cell. Which values made the
# curve, and how well do the data pin them down?
#
# Here the "experiment" is synthetic, so that we know the answer: a Voronoi tissue with a
# one-cell wound simulated at known parameters, sampled at 30 times before closure, with 1%
# noise. We then
#
# 1. fit the mean-field model of `vmjax.theory` (seconds: a first estimate),
# 2. fit the full vertex model from a start 10-15% off (`vmjax.fit`, exact derivatives through
#    every T1 and the closure, `docs/inference.md`),
# 3. check that the truth lies within two reported standard errors,
# 4. look at the same fit on the regular hexagonal tissue, where the curve depends on p0 and
#    lambda_W only through lambda_W + gamma p0, and see the fit say so,
# 5. plot how the curve responds to each parameter (`vmjax.sensitivity`).
#
# Set `VMJAX_SMALL=1` to run a reduced version (a 64-cell tissue), as CI does.

# %%
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import vmjax
from vmjax.inference import FitData

small = os.environ.get("VMJAX_SMALL") == "1"
n_cells, seed = (64, 1) if small else (200, 3)
truth = vmjax.Params(gamma=1.0, p0=3.55, lambda_w=0.7)
tissue = vmjax.make_wound(vmjax.voronoi_tissue(n_cells, seed), 1)

# %% [markdown]
# ## The synthetic experiment

# %%
run = vmjax.simulate(tissue, truth, 5.0, rtol=1e-8, atol=1e-10)
print(f"{run.outcome} at t = {run.closure_time:.3f} tau_mu with {int(run.n_t1[-1])} T1s")
t = np.linspace(0.0, 0.95 * run.closure_time, 30)
rng = np.random.default_rng(0)
perimeter = np.interp(t, run.t, run.wound_perimeter) * (1 + 0.01 * rng.standard_normal(t.size))
data = FitData.from_arrays(t, perimeter=perimeter)

# %% [markdown]
# ## 1. Mean field: a first estimate
#
# The mean-field ODE of `vmjax.theory` is a much cruder model (one wound, every cell the same),
# with its own friction phi_W. Fitted for lambda_W and phi_W at a typical p0 it gives the
# closure's time scale in a fraction of a second; its residuals show what it misses (on this
# curve it cannot separate p0 from lambda_W at all: try `fit=("p0", "lambda_w", "phi_w")`). Its
# status compares the residuals with the noise the data show (estimated from neighbouring
# samples): where they are far above it, it says "not a good fit" and `converged` is False.

# %%
mf = vmjax.fit(data, tissue, model="meanfield", fit=("lambda_w", "phi_w"),
               fixed=dict(gamma=1.0, p0=3.6))  # fmt: skip
print({k: round(v, 3) for k, v in mf.estimates.items()}, mf.status)
print(
    "residuals / noise of the data:", {k: round(v, 2) for k, v in mf.quality["noise_ratio"].items()}
)

# %% [markdown]
# ## 2. The vertex model, from a start 10-15% off

# %%
start = dict(p0=3.2, lambda_w=0.8)
fit = vmjax.fit(data, tissue, fit=("p0", "lambda_w"), fixed=dict(gamma=1.0), start=start)
print(fit.status)
assert fit.converged, fit.status
for name in fit.names:
    print(f"{name:9s} = {fit.estimates[name]:.4f} +- {fit.stderr[name]:.4f}")
print(f"correlation {fit.correlation[0, 1]:+.3f}, {fit.n_iterations} steps, "
      f"{fit.n_rerecords} re-recordings as the T1 schedule moved")  # fmt: skip

# %% [markdown]
# ## 3. Is the truth within the error bars?

# %%
for name in fit.names:
    z = (fit.estimates[name] - getattr(truth, name)) / fit.stderr[name]
    print(f"{name:9s}: estimate - truth = {z:+.2f} standard errors")
    assert abs(z) < 2.5, "the truth lies outside the error bars"

# %% [markdown]
# ## 4. The regular hexagonal tissue: a degeneracy the fit finds by itself
#
# On the regular network a closing wound's curve depends on p0 and lambda_W only through
# lambda_W + gamma p0 (the 120-degree junctions of the hole stay balanced under a uniform line
# tension). The fit reports the undetermined direction and what the data do determine, instead
# of a point on the degenerate line.

# %%
rows = 9 if small else 15
hexagonal = vmjax.make_wound(vmjax.hexagonal_tissue(rows, rows), 1)
hex_run = vmjax.simulate(hexagonal, truth, 5.0, rtol=1e-8, atol=1e-10)
t_hex = np.linspace(0.0, 0.95 * hex_run.closure_time, 30)
noise = 1 + 0.01 * rng.standard_normal(t_hex.size)
hex_data = FitData.from_arrays(
    t_hex, perimeter=np.interp(t_hex, hex_run.t, hex_run.wound_perimeter) * noise
)
hex_fit = vmjax.fit(hex_data, hexagonal, fit=("p0", "lambda_w"), fixed=dict(gamma=1.0),
                    start=start)  # fmt: skip
print(hex_fit.status)
(seen,) = hex_fit.identifiability.determined
print("determined:", seen["text"], f"(truth: lambda_W + gamma p0 = {0.7 + 1.0 * 3.55:.3f})")

# %% [markdown]
# ## 5. How the curve responds to each parameter
#
# `vmjax.sensitivity` differentiates the run exactly (T1 and closure times move with the
# parameters); `fd_check=True` compares with central differences of `simulate`.

# %%
sens = vmjax.sensitivity(tissue, truth, 5.0, wrt=("gamma", "p0", "lambda_w"),
                         ts=np.linspace(0.0, 0.95 * run.closure_time, 40))  # fmt: skip
print("d closure time / d theta:", {k: round(v, 4) for k, v in sens.closure_gradient.items()})

# %%
fig = plt.figure(figsize=(13, 8))
ax = fig.add_subplot(2, 2, 1)
ax.plot(data.t, data.values["perimeter"], "o", ms=4, label="data (1% noise)")
ax.plot(fit.curve["t"], fit.curve["perimeter"], "-", label="vertex fit")
ax.plot(mf.curve["t"], mf.curve["perimeter"], "--", label="mean-field fit")
ax.set_xlabel(r"t / $\tau_\mu$")
ax.set_ylabel(r"wound perimeter / $\sqrt{A_0}$")
ax.set_title(f"Voronoi {n_cells} cells: truth p0 3.55, lambda_W 0.7")
ax.legend()
ax = fig.add_subplot(2, 2, 2)
ax.axhline(0, color="0.6", lw=0.8)
ax.plot(data.t, fit.residuals[:, 0], "o-", ms=3, label="vertex")
ax.plot(data.t, mf.residuals[:, 0], "s-", ms=3, label="mean field")
ax.set_xlabel(r"t / $\tau_\mu$")
ax.set_ylabel("residual")
ax.legend()
ax = fig.add_subplot(2, 2, 3)
ax.plot(hex_data.t, hex_data.values["perimeter"], "o", ms=4, label="data")
ax.plot(hex_fit.curve["t"], hex_fit.curve["perimeter"], "-", label="vertex fit")
ax.set_title("hexagonal: only lambda_W + gamma p0 is determined")
ax.text(0.02, 0.05, seen["text"], transform=ax.transAxes, fontsize=8)
ax.set_xlabel(r"t / $\tau_\mu$")
ax.set_ylabel(r"wound perimeter / $\sqrt{A_0}$")
ax.legend()
ax = fig.add_subplot(2, 2, 4)
for name in ("gamma", "p0", "lambda_w"):
    ax.plot(sens.t, sens.perimeter_gradient[name], label=rf"$\partial P_W / \partial$ {name}")
ax.axhline(0, color="0.6", lw=0.8)
ax.set_xlabel(r"t / $\tau_\mu$")
ax.set_ylabel("sensitivity of the perimeter")
ax.legend()
fig.tight_layout()
fig.savefig(os.environ.get("VMJAX_NOTEBOOK_OUT", "fit_a_curve.png"), dpi=110)

# %% [markdown]
# Reading: on the irregular tissue both parameters are determined (strongly correlated: a
# larger line tension and a larger p0 both speed the closure), and the truth lies within the
# error bars. On the regular tissue the same data determine only lambda_W + gamma p0, and the
# fit says so. The sensitivities show why: d P_W / d p0 and d P_W / d lambda_W have nearly the
# same shape, so only curves with T1s (or opening wounds) separate them.
