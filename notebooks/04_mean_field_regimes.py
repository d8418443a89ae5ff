# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # The mean-field regimes: when does a wound close?
#
# Before simulating anything, the paper's mean-field theory (its Sec. 2B, `vmjax.theory`,
# `docs/theory.md`) predicts from a handful of numbers whether a wound opens, stops part-way or
# closes, where the thresholds between these outcomes lie, and how long closure takes.
#
# **The assumption.** The N_C - N_W cells left around a wound of N_W removed cells are all
# alike: of isoperimetric ratio rho = a / p^2 (a regular hexagon: rho = 1 / (8 sqrt 3)), sharing
# the area the wound leaves, (N_C - N_W) a + rho_W p_W^2 = N_C. The tissue's energy is then a
# function of the wound perimeter p_W alone (Eq. 6):
#
#     F(p_W) = (N_W - rho_W p_W^2)^2 / (2 (N_C - N_W))
#              + gamma / (2 rho) (sqrt(N_C - rho_W p_W^2) - p0 sqrt(rho (N_C - N_W)))^2
#              + lambda_W p_W,
#
# and the wound follows the gradient flow dp_W/dtau = -dF/dp_W from p_W(0) = sqrt(N_W / rho_W),
# with tau = t / tau_p, tau_p = phi_W tau_mu (phi_W, a shape factor of order one, is not given
# by the theory). The wound has closed when p_W reaches 0. Negative p_W has no geometric
# meaning but F is defined there: a minimum of F at p_W < 0 is what drives a closure.
#
# **The regimes** in the (p0, lambda_W) plane (the paper's Fig. 3):
#
# - **I, opening**: lambda_W < lambda_clo(p0) (Eq. 10). At the start dF/dp_W < 0: the cells
#   around the hole pull harder than the purse string, and the wound grows, to a minimum of F
#   beyond p_W(0) (or until the tissue tears).
# - **II, partial closure**: F has a second, positive minimum below p_W(0), and the wound
#   shrinks to it and stays open. This happens for lambda_clo < lambda_W < lambda_bif(p0) and
#   p0* < p0 < p0_bif: a thin sliver for N_W = 1, a wide band for N_W = 10.
# - **IIIa, closure**: F has a single minimum, at p_W < 0 (above lambda_bif, or for p0 above
#   the bifurcation p0_bif): the wound closes.
# - **IIIb, closure past a barrier**: F still has a positive minimum, but beyond p_W(0) (for
#   p0 < p0*): the wound starts on the near side of the energy barrier and closes anyway.
#
# Lines: lambda_clo(p0) = gamma sqrt(N_W) (rho_W / rho)^(1/2) (p0_crit - p0), with p0_crit =
# rho^(-1/2) = 3.722 for hexagons (a straight line, growing like sqrt(N_W)); lambda_bif, where
# the positive minimum of F disappears (dF/dp_W = d^2F/dp_W^2 = 0); p0_bif (Eq. 9), where the
# double well of F at lambda_W = 0 becomes a single well; and p0*, where lambda_bif touches
# lambda_clo.
#
# Everything here is a pure JAX function: no simulation, a few seconds in all. Set
# `VMJAX_SMALL=1` to run a reduced version (coarser grids), as CI does.

# %%
import os

import matplotlib

matplotlib.use("Agg")
import jax
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

import vmjax.analysis as va
import vmjax.theory as T

small = os.environ.get("VMJAX_SMALL") == "1"
resolution = 81 if small else 301
n_lambda = 60 if small else 240
gamma, n_cells = 1.429, 225  # the paper's hexagonal tissue: 15 x 15 cells

# %% [markdown]
# ## The thresholds
#
# For the paper's tissue (N_C = 225 regular hexagons, gamma = 1.429), with a one-cell and a
# ten-cell wound. `lambda_bif` is NaN where F has no second minimum (p0 >= p0_bif).

# %%
for n_w in (1, 10):
    kw = dict(gamma=gamma, n_cells=n_cells, n_wound=n_w)
    print(f"N_W = {n_w}: p0_crit = {float(T.p0_crit()):.4f}, p0_bif = {float(T.p0_bif(**kw)):.4f}"
          f" (Eq. 9 to first order: {float(T.p0_bif_first_order(**kw)):.4f}), "
          f"p0* = {float(T.p0_star(**kw)):.4f}")  # fmt: skip
    print("    p0   lambda_clo  lambda_bif")
    for p0 in (3.0, 3.3, 3.5, 3.6, 3.7, 3.75):
        print(f"  {p0:.2f}  {float(T.lambda_clo(p0, **kw)):10.4f}  "
              f"{float(T.lambda_bif(p0, **kw)):10.4f}")  # fmt: skip

# %% [markdown]
# lambda_clo is a straight line in p0: its slope is -gamma sqrt(N_W), which `jax.grad` gives
# too (every function of `vmjax.theory` is differentiable).

# %%
for n_w in (1, 4, 10):
    slope = jax.grad(lambda p0, n_w=n_w: T.lambda_clo(p0, gamma=gamma, n_wound=n_w))(3.5)
    print(f"N_W = {n_w:2d}: d lambda_clo / d p0 = {float(slope):+.4f}, "
          f"-gamma sqrt(N_W) = {-gamma * np.sqrt(n_w):+.4f}")  # fmt: skip

# %% [markdown]
# ## One example of each regime
#
# For a ten-cell wound, where all four regimes are wide enough to pick a point in each. The
# regime is what `T.regime` says; `T.closure_time` integrates the gradient flow (`inf` where
# the wound never closes) and `T.wound_perimeter_curve` gives p_W(t).

# %%
n_w = 10
kw10 = dict(gamma=gamma, n_cells=n_cells, n_wound=n_w)
examples = [(3.5, 0.5), (3.7, 0.17), (3.3, 2.0), (3.6, 1.0)]  # I, II, IIIb, IIIa
for p0, lam in examples:
    name = T.regime_name(int(T.regime(p0, lam, **kw10)))
    tau = float(T.closure_time(p0, lam, **kw10))
    print(f"p0 = {p0}, lambda_W = {lam}: regime {name:4s}, lambda_clo = "
          f"{float(T.lambda_clo(p0, **kw10)):.3f}, lambda_bif = "
          f"{float(T.lambda_bif(p0, **kw10)):.3f}, closure time tau = {tau:.2f} tau_p")  # fmt: skip

# %% [markdown]
# ## Closure times
#
# Integrated (Eqs. 7-8, `closure_time`) and the closed form of Eq. 12
# (`closure_time_closed_form`, the linearised flow, exact as N_C -> infinity), for a one-cell
# wound. The time diverges at the threshold; far above it both tend to p_W(0) / lambda_W.
# `dimensional_time(tau, phi_w=...)` converts to tau_mu once phi_W is known (for example from a
# fit, `notebooks/03_fit_a_curve.py`).

# %%
p0_values = (3.0, 3.3, 3.5, 3.6, 3.7)
lam_grid = np.linspace(0.005, 2.0, n_lambda)
tau_int = {p0: np.asarray(T.closure_time(p0, lam_grid, gamma=gamma)) for p0 in p0_values}
tau_eq12 = {p0: np.asarray(T.closure_time_closed_form(p0, lam_grid, gamma=gamma))
            for p0 in p0_values}  # fmt: skip
lam = 1.0
print(f"lambda_W = {lam}, N_W = 1: tau = "
      + ", ".join(f"{float(T.closure_time(p0, lam, gamma=gamma)):.3f} (p0 = {p0})"
                  for p0 in p0_values))  # fmt: skip
dtau = jax.grad(lambda lw: T.closure_time(3.5, lw, gamma=gamma))(1.0)
print(f"d tau / d lambda_W at p0 = 3.5, lambda_W = 1: {float(dtau):.4f} tau_p "
      f"(so 10% more tension closes {abs(0.1 * float(dtau)):.2f} tau_p sooner)")  # fmt: skip

# %% [markdown]
# **How the time diverges.** Where p0 < p0* the threshold is lambda_clo: as lambda_W comes down
# to it the initial push dF/dp_W(p_W(0)) vanishes and the time grows like
# -log(lambda_W - lambda_clo). Where p0* < p0 < p0_bif the threshold is lambda_bif: the flow has
# to pass a nearly flat inflection of F, and the time grows like
# (lambda_W - lambda_bif)^(-1/2), much faster.

# %%
deltas = np.logspace(-6, 0, 25 if small else 60)
p0_log, p0_pow = 3.3, 3.7  # below and above p0* = 3.524 (N_W = 10)
lam_c = float(T.lambda_clo(p0_log, **kw10))
lam_b = float(T.lambda_bif(p0_pow, **kw10))
tau_log = np.asarray(T.closure_time(p0_log, lam_c + deltas, **kw10))
tau_pow = np.asarray(T.closure_time(p0_pow, lam_b + deltas, **kw10))
print(f"tau at delta = 1e-6: {tau_log[0]:.1f} (p0 {p0_log}, above lambda_clo), "
      f"{tau_pow[0]:.1f} (p0 {p0_pow}, above lambda_bif)")  # fmt: skip

# %% [markdown]
# ## The figure

# %%
fig, axes = plt.subplots(3, 3, figsize=(16, 14.5))

# Row 1: the energy landscape, and what it does to the wound.
va.plot_meanfield_energy(axes[0, 0], p0_values=(3.5, 3.6, 3.7, 3.75, 3.85), lambda_w=0.0,
                         n_wound=n_w, x_range=(-2.0, 2.0), negative=True, gamma=gamma,
                         n_cells=n_cells)  # fmt: skip
axes[0, 0].set_title(r"$F$ at $\lambda_W = 0$ ($N_W = 10$): double well below $p_{0,bif}$"
                     "\n" r"($p_W < 0$ shaded: the even continuation, not physical)")  # fmt: skip
axes[0, 0].set_xlabel(r"$p_W / p_W(0)$ (wound perimeter / initial)")
axes[0, 0].set_ylabel(r"$F(p_W) - F(0)$  /  $K A_0^2$")

ax = axes[0, 1]
p_init = float(T.initial_wound_perimeter(**kw10))
x = np.linspace(-1.0, 2.5, 351)
t = np.linspace(0.0, 40.0, 161 if small else 401)
for k, (p0, lam) in enumerate(examples):
    name = T.regime_name(int(T.regime(p0, lam, **kw10)))
    label = rf"{name}: $p_0$ = {p0}, $\lambda_W$ = {lam}"
    f = np.asarray(T.free_energy(x * p_init, p0, lam, **kw10))
    f0 = float(T.free_energy(p_init, p0, lam, **kw10))
    ax.plot(x, f - f0, color=f"C{k}", label=label)
    ax.plot([1.0], [0.0], "o", color=f"C{k}", ms=5)
    curve = np.asarray(T.wound_perimeter_curve(t, p0, lam, **kw10))
    axes[0, 2].plot(t, curve / p_init, color=f"C{k}", label=label)
ax.axvline(0.0, color="0.7", lw=0.8)
ax.axvline(1.0, color="0.5", lw=0.8, ls="--")
ax.set_ylim(-30, 30)
ax.set_xlabel(r"$p_W / p_W(0)$ (wound perimeter / initial)")
ax.set_ylabel(r"$F(p_W) - F(p_W(0))$  /  $K A_0^2$")
ax.set_title(r"one point per regime ($N_W = 10$); dot: the start $p_W(0)$")
ax.legend(fontsize=8)
ax = axes[0, 2]
ax.axhline(0.0, color="0.7", lw=0.8)
ax.set_xlabel(r"time $t$ / $\tau_\mu$ (with $\phi_W = 1$)")
ax.set_ylabel(r"$p_W(t) / p_W(0)$")
ax.set_title(r"mean-field wound perimeter $p_W(t)$ ($N_W = 10$)")
ax.legend(fontsize=8)

# Row 2: the regime diagrams and the threshold lines.
va.plot_meanfield_regimes(axes[1, 0], n_wound=1, resolution=resolution, gamma=gamma,
                          n_cells=n_cells, p0_range=(3.0, 3.9), legend=False)  # fmt: skip
va.plot_meanfield_regimes(axes[1, 1], n_wound=10, resolution=resolution, gamma=gamma,
                          n_cells=n_cells, p0_range=(3.0, 3.9), legend=False)  # fmt: skip
handles = [Patch(color=c, label=f"regime {name}")
           for c, name in zip(va.REGIME_COLORS, T.REGIME_NAMES)]  # fmt: skip
handles += [
    Line2D([], [], color="k", label=r"$\lambda_{clo}$ (Eq. 10)"),
    Line2D([], [], color="C0", label=r"$\lambda_{bif}$ (exact)"),
    Line2D([], [], color="C3", ls="--", label=r"$\lambda_{bif}$ (leading order)"),
    Line2D([], [], color="0.4", ls=":", label="Eq. 11 as printed"),
    Line2D([], [], color="k", marker="*", ls="", label=r"$p_0^*$"),
    Line2D([], [], color="C0", marker="o", ls="", label=r"$p_{0,bif}$ (exact)"),
]
axes[1, 1].legend(handles=handles, fontsize=7.5, loc="upper right", ncols=2, framealpha=0.9)
for ax in axes[1, :2]:
    ax.set_xlabel(r"target shape index $p_0$")
    ax.set_ylabel(r"wound tension $\lambda_W$  /  $K A_0^{3/2}$")
ax = axes[1, 2]
p0_line = np.linspace(3.0, 3.9, 181)
for k, n in enumerate((1, 4, 10)):
    kw = dict(gamma=gamma, n_cells=n_cells, n_wound=n)
    ax.plot(p0_line, np.asarray(T.lambda_clo(p0_line, **kw)), color=f"C{k}",
            label=rf"$\lambda_{{clo}}$, $N_W$ = {n}")  # fmt: skip
    ax.plot(p0_line, np.asarray(T.lambda_bif(p0_line, **kw)), "--", color=f"C{k}",
            label=rf"$\lambda_{{bif}}$, $N_W$ = {n}")  # fmt: skip
ax.axhline(0.0, color="0.6", lw=0.8)
ax.axvline(float(T.p0_crit()), color="0.4", ls=":", lw=1, label=r"$p_{0,crit}$ = 3.722")
ax.set_ylim(-0.3, 4.5)
ax.set_xlabel(r"target shape index $p_0$")
ax.set_ylabel(r"threshold $\lambda_W$  /  $K A_0^{3/2}$")
ax.set_title(r"thresholds: $\lambda_{clo}$ (Eq. 10) grows like $\sqrt{N_W}$")
ax.legend(fontsize=8, ncols=2)

# Row 3: closure times.
ax = axes[2, 0]
for k, p0 in enumerate(p0_values):
    ax.plot(lam_grid, tau_int[p0], color=f"C{k}", label=rf"$p_0$ = {p0}")
    ax.plot(lam_grid, tau_eq12[p0], ":", color=f"C{k}")
    ax.axvline(float(T.lambda_clo(p0, gamma=gamma)), color=f"C{k}", lw=0.7, ls="--")
ax.plot([], [], ":", color="k", label="Eq. 12 (closed form)")
ax.plot([], [], "--", color="k", lw=0.7, label=r"$\lambda_{clo}(p_0)$")
ax.set_yscale("log")
ax.set_ylim(0.5, 200)
ax.set_xlabel(r"wound tension $\lambda_W$  /  $K A_0^{3/2}$")
ax.set_ylabel(r"closure time $\tau$  /  $\tau_p$")
ax.set_title(r"closure time, $N_W = 1$: integrated (solid) and Eq. 12 (dotted)")
ax.legend(fontsize=8)

ax = axes[2, 1]
p0_scan = np.linspace(3.0, 3.8, n_lambda)
for k, lam in enumerate((0.3, 0.5, 1.0)):
    ax.plot(p0_scan, np.asarray(T.closure_time(p0_scan, lam, gamma=gamma)), color=f"C{k}",
            label=rf"$\lambda_W$ = {lam}")  # fmt: skip
ax.set_yscale("log")
ax.set_xlabel(r"target shape index $p_0$")
ax.set_ylabel(r"closure time $\tau$  /  $\tau_p$")
ax.set_title(r"closure time against $p_0$ ($N_W = 1$): faster in fluid-like tissues")
ax.legend(fontsize=8)

ax = axes[2, 2]
ax.loglog(deltas, tau_log, "o-", ms=3,
          label=rf"$p_0$ = {p0_log} < $p_0^*$: above $\lambda_{{clo}}$")  # fmt: skip
ax.loglog(deltas, tau_pow, "s-", ms=3,
          label=rf"$p_0$ = {p0_pow} > $p_0^*$: above $\lambda_{{bif}}$")  # fmt: skip
ref = tau_pow[0] * np.sqrt(deltas[0] / deltas)
ax.loglog(deltas, ref, "k:", lw=1, label=r"slope $-1/2$")
ax.set_ylim(5, 2 * max(tau_pow.max(), tau_log.max()))
ax.set_xlabel(r"distance to the threshold $\lambda_W - \lambda_{threshold}$")
ax.set_ylabel(r"closure time $\tau$  /  $\tau_p$")
ax.set_title(r"divergence at the threshold ($N_W = 10$)")
ax.legend(fontsize=8)

fig.suptitle(f"Mean-field theory of wound healing (gamma = {gamma}, N_C = {n_cells} hexagons)",
             fontsize=14)  # fmt: skip
fig.tight_layout(rect=(0, 0, 1, 0.98))
fig.savefig(os.environ.get("VMJAX_NOTEBOOK_OUT", "mean_field_regimes.png"), dpi=90)

# %% [markdown]
# Reading: the closure threshold lambda_clo falls linearly with p0 and vanishes at p0_crit =
# 3.722, the shape index of a regular hexagon: above it the cells' own perimeter tension
# already pulls the wound shut, and any lambda_W >= 0 closes it. Below it, a purse string
# stronger than lambda_clo is needed, and the stronger the more cells were removed (like
# sqrt(N_W)). The partial-closure regime II is a sliver for one-cell wounds (visible only in
# the zoom) but a wide band for ten-cell ones. Closure times diverge at the threshold (gently,
# like a logarithm, where it is lambda_clo; as an inverse square root where it is lambda_bif)
# and fall off like p_W(0) / lambda_W far above it; the closed form Eq. 12 is accurate except
# near the threshold. Compare with the simulations of `notebooks/01_closure_vs_theory.py` and
# `02_regime_diagram.py`, where runs slower than t = 10 count as not closed.
