# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # A real wound: recoil, then closure
#
# A wound made by laser ablation in an epithelium first *recoils*: the tissue was under tension,
# and nothing holds the new edge yet, so the hole grows. Then an actomyosin cable assembles at
# the edge over minutes and pulls it shut. Published wing-disc measurements show the area
# growing by about 28% within 3 minutes, then closing slowly, nearly linearly.
#
# With the paper's constant wound tension lambda_W the vertex model cannot make that curve: a
# closing wound is always largest at the start. Here we let the tension build up in time,
#
#     lambda_W(t) = lambda_0 + (lambda_1 - lambda_0) (1 + tanh((t - t_on) / t_ramp)) / 2,
#
# a `vmjax.Ramp` (`docs/model.md`, section 9), and compare it with the same parameters under a
# constant tension. The tissue is the paper's 15 x 15 hexagonal network, relaxed intact for
# 2.5 tau_mu before wounding (the reference protocol), with a 10-cell wound; p0 = 3.55 is below
# p0_crit = 3.72, so the tissue is under tension and the wound recoils when nothing holds it.
#
# Set `VMJAX_SMALL=1` for a shorter run (as CI does).

# %%
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import vmjax

small = os.environ.get("VMJAX_SMALL") == "1"
out = os.environ.get("VMJAX_NOTEBOOK_OUT", "real_wound.png")
rows = 9 if small else 15
n_w = 4 if small else 10
t_max = 12.0 if small else 22.0
gamma, p0 = 1.429, 3.55
ramp = vmjax.Ramp(lambda_0=0.0, lambda_1=2.0, t_on=2.0, t_ramp=0.5)

intact = vmjax.relax(
    vmjax.hexagonal_tissue(rows, rows), vmjax.Params(gamma, p0, 0.0), 2.5, solver="euler", dt=0.05
)
tissue = vmjax.make_wound(intact, n_w)
runs = {
    "ramp 0 -> 2": (ramp, vmjax.simulate(tissue, vmjax.Params(gamma, p0, ramp), t_max)),
    "constant 2": (2.0, vmjax.simulate(tissue, vmjax.Params(gamma, p0, 2.0), t_max)),
}
for label, (_, r) in runs.items():
    a = r.wound_area / r.wound_area[0]
    ct = "-" if r.closure_time is None else f"{r.closure_time:.2f}"
    print(f"{label}: {r.outcome} at {ct}, largest area {a.max():.3f} x the first at "
          f"t = {r.t[np.argmax(a)]:.2f}, {int(r.n_t1[-1])} T1s")  # fmt: skip

# %% [markdown]
# The curves, with the tension drawn under them.

# %%
fig, (top, bottom) = plt.subplots(
    2, 1, figsize=(6.2, 5.0), sharex=True, height_ratios=(3, 1.2), layout="constrained"
)
t_fine = np.linspace(0.0, t_max, 300)
for (label, (lam, r)), colour in zip(runs.items(), ("C3", "C0")):
    top.plot(r.t, r.wound_area / r.wound_area[0], color=colour, lw=1.8, label=label)
    if r.closure_time is not None:
        top.plot([r.closure_time], [1 / 64], "o", color=colour)
    params = vmjax.Params(gamma, p0, lam)
    bottom.plot(t_fine, [float(params.lambda_at(t)) for t in t_fine], color=colour)
top.axhline(1.0, color="k", lw=0.6, ls=":")
top.set_ylabel("wound area / area at wounding")
top.legend()
bottom.set_xlabel("t (tau_mu)")
bottom.set_ylabel("lambda_W(t)")
fig.savefig(out, dpi=110)
print("wrote", out)

# %% [markdown]
# Reading: under the ramp the wound grows by about a fifth while its cable is missing (the
# recoil), peaks as the tension rises through t_on, and then closes, later than under the
# constant tension, which never lets it grow. The outcome rules know about the profile: the
# *open* stop is armed only once the tension has settled (t_on + 3 t_ramp), so a recoil is never
# mistaken for an opening wound. `notebooks/03_fit_a_curve.py` fits such a curve, and
# `vmjax sweep --tension ramp --lambda-1 ... --t-on ...` maps where ramps close.
