# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Fitting a recoil-then-closure curve: a ramped tension, profiles, and the comparison
#
# A laser-ablated wound first recoils (the tissue was under tension and nothing holds the edge),
# then closes as an actomyosin cable assembles at its edge. A constant wound tension cannot make
# that curve; a ramp `lambda_W(t) = lambda_0 + (lambda_1 - lambda_0)(1 + tanh((t - t_on) /
# t_ramp)) / 2` can (`docs/model.md` section 9). Given a curve as a laboratory has it (area in
# um^2, time in seconds, 20 frames), which tension made it, and how well do the data pin it
# down?
#
# The "experiment" is synthetic, so that we know the answer: a Voronoi tissue whose one-cell
# wound is simulated under a ramp, sampled in seconds (30 s per tau_mu) and um^2 (25 um^2 per
# cell) with 2% noise. Then, with no start given (`docs/inference.md`, "Starts"):
#
# 1. fit the constant and the ramped tension and compare them (AICc, likelihood ratio),
# 2. check the ramp's estimates against the truth,
# 3. profile the likelihood of p0 and t_on and set the profile intervals beside J^T J's.
#
# Set `VMJAX_SMALL=1` to run a reduced version (profiles of fewer points), as CI does.

# %%
import os

import matplotlib

matplotlib.use("Agg")
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import vmjax
from vmjax.analysis import plot_comparison, plot_fit, plot_profile
from vmjax.inference import FitData

small = os.environ.get("VMJAX_SMALL") == "1"
seconds, cell_area = 30.0, 25.0  # per tau_mu, per cell (um^2)
truth = dict(p0=3.5, lambda_0=0.0, lambda_1=1.5, t_on=0.5, t_ramp=0.2)
tissue = vmjax.make_wound(vmjax.voronoi_tissue(64, 1), 1)
params = vmjax.Params(1.0, truth["p0"], vmjax.Ramp(*(truth[k] for k in vmjax.Ramp.parameters())))

# %% [markdown]
# ## The synthetic experiment

# %%
run = vmjax.simulate(tissue, params, 4.0, rtol=1e-10, atol=1e-12)
t_model = np.linspace(0.0, 0.95 * run.closure_time, 20)
exact = vmjax.simulate(tissue, params, 4.0, rtol=1e-10, atol=1e-12, save_ts=t_model)
area = np.interp(t_model, exact.t, exact.wound_area) * cell_area
area = area * (1 + 0.02 * np.random.default_rng(1).standard_normal(area.size))
data = FitData.from_arrays(t_model * seconds, area=area)
peak = run.wound_area.max() / run.wound_area[0]
print(f"recoils by {100 * (peak - 1):.0f}%, closes at {run.closure_time * seconds:.0f} s "
      f"with {int(run.n_t1[-1])} T1s")  # fmt: skip

# %% [markdown]
# ## 1. Constant or ramped tension?
#
# Each tension is fitted from its own data-driven start: the time scale from the curve's
# half-time, the ramp's rise at the recoil peak, p0 and the tension from a mean-field fit.
# Relative noise (`noise="rel"`): the areas span a decade.

# %%
profile = ("p0", "t_on")
fit = vmjax.fit(data, tissue, compare=("constant", "ramp"), fixed=dict(gamma=1.0),
                time_unit="s", cell_area=cell_area, length_unit="um", noise="rel",
                profile=profile, profile_points=9 if small else 15)  # fmt: skip
comp = fit.comparison
for name, row in comp["models"].items():
    print(f"{name:8s}: AICc {row['aicc']:8.2f} (delta {row['delta_aicc']:6.1f}), "
          f"log L {row['log_likelihood']:8.2f}, k = {row['n_params']}")  # fmt: skip
lr = comp["lr_test"]
print(f"preferred: {comp['preferred']}; likelihood ratio {lr['statistic']:.1f} on {lr['dof']} "
      f"dof, p = {lr['p_value']:.1g} ({lr['note']})")  # fmt: skip
assert comp["preferred"] == "ramp" and comp["models"]["constant"]["delta_aicc"] > 10

# %% [markdown]
# ## 2. The ramp's estimates against the truth

# %%
print(fit.status)
assert fit.converged, fit.status
for name in fit.names:
    want = seconds if name == "time_scale" else truth[name]
    z = (fit.estimates[name] - want) / fit.stderr[name]
    print(f"{name:10s} = {fit.estimates[name]:8.4g} +- {fit.stderr[name]:.2g}   (truth {want:g}: "
          f"{z:+.1f} standard errors)")  # fmt: skip
    assert abs(z) < 2.5, "the truth lies outside the error bars"
print(f"tau_mu = {fit.tau_mu['value']:.3g} +- {fit.tau_mu['stderr']:.2g} s; "
      f"the starts: {[(s['source'], s['status'][:20]) for s in fit.starts]}")  # fmt: skip

# %% [markdown]
# ## 3. Profile likelihoods
#
# J^T J's standard errors assume the model is linear near the optimum. Here it is not: the fit
# ends where the wound's last T1 is about to vanish (a kink of the curve as a function of the
# parameters) and p0, lambda_1, t_on and the time scale trade along a shallow valley. The
# profiles re-optimise every other parameter at each point and show it.

# %%
for name in profile:
    prof = fit.profiles[name]
    lo, hi = prof["interval"] or (None, None)
    wald = prof["wald_interval"]
    show = ["not identified" if x is None else f"{x:.4g}" for x in (lo, hi)]
    print(f"{name:5s}: profile [{show[0]}, {show[1]}] ({prof['ends']}), "
          f"J^T J [{wald[0]:.4g}, {wald[1]:.4g}]")  # fmt: skip

# %%
figures = [plot_fit(fit), plot_comparison(fit), *(plot_profile(fit, n) for n in profile)]
out = os.environ.get("VMJAX_NOTEBOOK_OUT", "fit_a_recoil.png")
board = Figure(figsize=(14, 11), layout="constrained")
for k, f in enumerate(figures):
    FigureCanvasAgg(f).draw()  # a figure made without pyplot has no pixel buffer until then
    ax = board.add_subplot(2, 2, k + 1)
    ax.imshow(np.asarray(f.canvas.buffer_rgba()))
    ax.axis("off")
board.savefig(out, dpi=110)
for k, f in enumerate(figures):  # each one too, at full size
    f.savefig(out.replace(".png", f"_{k}.png"), dpi=120)

# %% [markdown]
# Reading: the constant tension cannot recoil and misses the curve (delta AICc above 100); the
# ramp describes it to the noise, and its rise `t_on` is where the recoil stops. p0's J^T J
# error is far too small: its profile is shallow on one side, and p0 is not identified above
# the estimate (the model fails there, a cell folds) on this small wound with few T1s. `t_on`
# is better determined, but its interval is not symmetric either. Report the profiles.
