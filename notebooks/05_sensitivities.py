# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # How does the closure time respond to each parameter?
#
# A wound closes at some time t_c. If the cells were a little stiffer in their perimeter
# (gamma), or preferred a slightly more elongated shape (p0), or the purse string pulled a
# little harder (lambda_W), how much sooner or later would it close? And how would the whole
# perimeter curve p_W(t) move? These are the derivatives d t_c / d theta and d p_W(t) / d theta.
#
# `vmjax.sensitivity(tissue, params, t_max)` computes them exactly: it simulates the run,
# records its schedule (every T1 transition and the closure), and differentiates a replay of it
# with `jax.jacfwd`, so that the derivative includes how each T1 and the closure itself move in
# time when the parameters move (`docs/inference.md`). We check it here against the plainest
# possible reference: re-run `vmjax.simulate` at theta +- h and take the central difference
# quotient of the closure times. And we compare with the mean-field theory's d tau / d theta
# (`jax.grad` of `vmjax.theory.closure_time`).
#
# The tissue is an irregular (Voronoi) network with a one-cell wound, so that cells next to the
# wound exchange neighbours (T1s) as it closes. Times are in tau_mu, lengths in sqrt(A0).
#
# Set `VMJAX_SMALL=1` to run a reduced version (a 64-cell tissue, fewer step sizes), as CI does.

# %%
import os

import matplotlib

matplotlib.use("Agg")
import jax
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

import vmjax
import vmjax.analysis as va
import vmjax.theory as T

small = os.environ.get("VMJAX_SMALL") == "1"
n_cells, seed = (64, 1) if small else (200, 3)
params = vmjax.Params(gamma=1.0, p0=3.55, lambda_w=0.7)
t_max = 5.0
tissue = vmjax.make_wound(vmjax.voronoi_tissue(n_cells, seed), 1)
names = ("gamma", "p0", "lambda_w")
base = {n: float(getattr(params, n)) for n in names}
out = os.environ.get("VMJAX_NOTEBOOK_OUT", "sensitivities.png")

# %% [markdown]
# ## The exact sensitivities
#
# Derivatives need tighter tolerances than values: `sensitivity` simulates at rtol = 1e-8
# (atol 1e-10) by default, and so do the finite differences below.

# %%
sens = vmjax.sensitivity(tissue, params, t_max, wrt=names)
print(f"{sens.outcome} at t_c = {sens.closure_time:.4f} tau_mu; replay valid: {sens.valid}")
print("d t_c / d theta:     ", {k: round(v, 4) for k, v in sens.closure_gradient.items()})
# The relative sensitivity (elasticity) theta / t_c * d t_c / d theta: the % change of the
# closure time per % change of the parameter, free of units.
elasticity = {n: base[n] / sens.closure_time * sens.closure_gradient[n] for n in names}
print("elasticity (% / %): ", {k: round(v, 3) for k, v in elasticity.items()})

# %% [markdown]
# ## Check: central differences of `simulate` itself
#
# For each parameter and each step h (relative to the parameter's value), re-run the forward
# simulation at theta + h and theta - h and take (t_c(+) - t_c(-)) / (2 h). The difference
# quotient converges to the derivative like h^2, down to the accuracy of the solves themselves
# (rtol 1e-8: relative differences near 1e-6). A large step can also move the run to another
# *schedule*, where a T1 appears or disappears: there the closure time has a kink and the
# quotient is meaningless; we flag those steps.

# %%
sim_kw = dict(rtol=1e-8, atol=1e-10)
reference = vmjax.simulate(tissue, params, t_max, **sim_kw)
n_t1 = int(reference.n_t1[-1])
print(f"reference run: {n_t1} T1s, t_c = {reference.closure_time:.6f}")
steps = (3e-2, 1e-2, 1e-3, 1e-4) if small else (3e-2, 1e-2, 3e-3, 1e-3, 1e-4, 1e-5)


def shifted(name, delta, **kwargs):
    p = vmjax.Params(**{**base, name: base[name] + delta})
    return vmjax.simulate(tissue, p, t_max, **sim_kw, **kwargs)


fd = {n: [] for n in names}
for name in names:
    for h_rel in steps:
        h = h_rel * abs(base[name])
        plus, minus = shifted(name, h), shifted(name, -h)
        closed = plus.closure_time is not None and minus.closure_time is not None
        same = closed and int(plus.n_t1[-1]) == n_t1 == int(minus.n_t1[-1])
        quotient = (plus.closure_time - minus.closure_time) / (2 * h) if closed else np.nan
        fd[name].append((h_rel, quotient, same))
    print(f"{name:9s} exact {sens.closure_gradient[name]:+.6f};  differences: "
          + ", ".join(f"h={h:g}: {q:+.6f}{'' if ok else ' (T1s changed)'}"
                      for h, q, ok in fd[name]))  # fmt: skip
h_best = 1e-4
for name in names:
    q = dict((h, q) for h, q, _ in fd[name])[h_best]
    err = abs(q / sens.closure_gradient[name] - 1)
    print(f"{name:9s}: relative difference at h = {h_best:g}: {err:.1e}")
    assert err < 1e-3, "the exact derivative disagrees with the differences of simulate"

# %% [markdown]
# The same for the whole perimeter curve: the runs at theta +- h save the perimeter at the
# sensitivity's sample times. (A T1 on the wound's edge makes the perimeter jump; the
# derivative jumps with it, since the time of the jump moves with the parameters.)

# %%
fd_perimeter = {}
for name in names:
    h = 1e-4 * abs(base[name])
    plus, minus = (shifted(name, s * h, save_ts=sens.t) for s in (1, -1))
    p_plus, p_minus = (np.interp(sens.t, r.t, r.wound_perimeter) for r in (plus, minus))
    fd_perimeter[name] = (p_plus - p_minus) / (2 * h)
    inside = sens.t < 0.99 * sens.closure_time
    scale = np.max(np.abs(sens.perimeter_gradient[name]))
    err = np.max(np.abs(fd_perimeter[name] - sens.perimeter_gradient[name])[inside]) / scale
    print(f"d p_W(t) / d {name:9s}: largest difference {err:.1e} of the largest derivative")

# %% [markdown]
# ## What the derivative predicts
#
# To first order, p_W(t; p0 + dp0) = p_W(t; p0) + dp0 d p_W / d p0. We compare with runs at
# p0 +- 0.05: the first-order curves follow the simulated ones, except near the T1 on the
# wound's edge. There the perimeter jumps, and the jump happens earlier or later when p0
# moves: the derivative says how fast the jump moves (it is in the closure-time derivative),
# but a straight-line extrapolation over a finite step puts the jump at the old time. And a
# step of 0.05 may already add or remove a T1 (the T1 counts are printed): the derivative
# describes the run only as long as its sequence of T1s stays the same.

# %%
dp0 = 0.05
moved = {s: shifted("p0", s * dp0, save_ts=sens.t) for s in (1, -1)}
for s, r in moved.items():
    predicted = reference.closure_time + s * dp0 * sens.closure_gradient["p0"]
    print(f"p0 = {base['p0'] + s * dp0:.2f}: t_c = {r.closure_time:.4f} simulated, "
          f"{predicted:.4f} to first order ({int(r.n_t1[-1])} T1s)")  # fmt: skip

# %% [markdown]
# ## The mean field's answer
#
# The mean-field theory (`notebooks/04_mean_field_regimes.py`) has its own closure time
# tau(p0, lambda_W, gamma), in units of tau_p = phi_W tau_mu with an unknown shape factor
# phi_W, so its absolute derivatives cannot be compared with the vertex model's. Its
# elasticities can: phi_W cancels from theta / tau * d tau / d theta. We use this tissue's own
# isoperimetric ratios, rho (the mean a / p^2 of its cells) and rho_W (the wound's), and its
# cell count.

# %%
rho = float(T.tissue_rho(tissue))
rho_w = float(T.polygon_rho(tissue.vertices[list(tissue.wound)]))
mf_kw = dict(n_cells=tissue.n_cells + tissue.n_wound_cells, n_wound=1, rho=rho, rho_w=rho_w)


def mean_field_tau(theta):
    gamma, p0, lambda_w = theta
    return T.closure_time(p0, lambda_w, gamma=gamma, **mf_kw)


theta0 = jnp.asarray([base[n] for n in names])
tau_mf = float(mean_field_tau(theta0))
grad_mf = np.asarray(jax.grad(mean_field_tau)(theta0))
elasticity_mf = {n: base[n] / tau_mf * g for n, g in zip(names, grad_mf)}
print(f"rho = {rho:.4f} (p0_crit = {rho**-0.5:.3f}), rho_W = {rho_w:.4f}")
print(f"mean-field tau = {tau_mf:.3f} tau_p, so phi_W = t_c / tau = "
      f"{sens.closure_time / tau_mf:.3f} would match the closure time")  # fmt: skip
print("mean-field d tau / d theta:", {n: round(float(g), 4) for n, g in zip(names, grad_mf)})
print("mean-field elasticity:     ", {k: round(float(v), 3) for k, v in elasticity_mf.items()})

# %% [markdown]
# ## The figures
#
# `vmjax.analysis.plot_sensitivity` draws the derivatives of the perimeter curve with the
# closure-time gradient in the legend, into the axes it is given (here one of its own, written
# beside the main figure).

# %%
sens_fig, sens_ax = plt.subplots(figsize=(6.4, 4.2), layout="constrained")
va.plot_sensitivity(sens, ax=sens_ax)
sens_fig.savefig(os.path.splitext(out)[0] + "_plot_sensitivity.png", dpi=100)

symbol = {"gamma": r"\gamma", "p0": r"p_0", "lambda_w": r"\lambda_W"}
fig, axes = plt.subplots(2, 2, figsize=(13, 9.5))

ax = axes[0, 0]
ax.plot(reference.t, reference.wound_perimeter, "k-", lw=2,
        label=rf"$p_0$ = {base['p0']} (simulated)")  # fmt: skip
for k, (s, r) in enumerate(moved.items()):
    lab = rf"$p_0$ = {base['p0'] + s * dp0:.2f}"
    ax.plot(r.t, r.wound_perimeter, "-", color=f"C{k}", label=f"{lab} (simulated)")
    ax.plot(sens.t, sens.perimeter + s * dp0 * sens.perimeter_gradient["p0"], "--",
            color=f"C{k}", label=f"{lab} (first order from the derivative)")  # fmt: skip
for t, _kind, _ in reference.t1_events:
    ax.axvline(t, color="0.6", lw=0.7, ls=":")
ax.set_xlim(0, 1.1 * max(r.t_final for r in moved.values()))
ax.set_ylim(bottom=0)
ax.set_xlabel(r"time $t$ / $\tau_\mu$")
ax.set_ylabel(r"wound perimeter $p_W$ / $\sqrt{A_0}$")
ax.set_title(f"Voronoi {n_cells} cells: the perimeter curve moved by "
             rf"$\Delta p_0 = \pm${dp0} (dotted: T1s)")  # fmt: skip
ax.legend(fontsize=8)

ax = axes[0, 1]
for k, name in enumerate(names):
    ax.plot(sens.t, sens.perimeter_gradient[name], "-", color=f"C{k}",
            label=rf"$\partial p_W / \partial {symbol[name]}$ exact")  # fmt: skip
    ax.plot(sens.t[::2], fd_perimeter[name][::2], "o", ms=4, mfc="none", color=f"C{k}")
ax.plot([], [], "o", ms=4, mfc="none", color="0.3", label="central differences of simulate")
ax.axhline(0, color="0.6", lw=0.7)
ax.axvline(sens.closure_time, color="0.4", ls="--", lw=0.9, label="closure")
ax.set_xlabel(r"time $t$ / $\tau_\mu$")
ax.set_ylabel(r"$\partial p_W(t) / \partial\theta$  ($\sqrt{A_0}$ per unit of $\theta$)")
ax.set_title("sensitivity of the perimeter curve: exact (lines) and differences (circles)")
ax.legend(fontsize=8)

ax = axes[1, 0]
for k, name in enumerate(names):
    exact = sens.closure_gradient[name]
    hs = np.array([h for h, _, _ in fd[name]])
    err = np.array([abs(q / exact - 1) for _, q, _ in fd[name]])
    ok = np.array([same for _, _, same in fd[name]])
    ax.loglog(hs, err, "o-", color=f"C{k}",
              label=rf"$\partial t_c/\partial {symbol[name]}$ = {exact:.4g}")  # fmt: skip
    if (~ok).any():
        ax.loglog(hs[~ok], err[~ok], "x", color="k", ms=10, mew=2)
ax.loglog([], [], "x", color="k", ms=10, mew=2, label="T1 count changed at this step")
h_line = np.array([1e-3, 1e-1])
ax.loglog(h_line, 0.5 * h_line**2, "k:", lw=1, label=r"$\propto h^2$")
ax.set_xlabel(r"relative step $h$ of the central difference")
ax.set_ylabel("|difference quotient / exact derivative - 1|")
ax.set_title(rf"closure time $t_c$ = {sens.closure_time:.3f} $\tau_\mu$: differences converge "
             "to the exact derivative")  # fmt: skip
ax.legend(fontsize=8)

ax = axes[1, 1]
x = np.arange(len(names))
ax.bar(x - 0.2, [elasticity[n] for n in names], 0.4, label="vertex model (exact derivative)")
ax.bar(x + 0.2, [elasticity_mf[n] for n in names], 0.4, label="mean-field theory (jax.grad)")
ax.axhline(0, color="k", lw=0.8)
ax.set_xticks(x, [rf"${symbol[n]}$ = {base[n]:g}" for n in names])
ax.set_ylabel(r"elasticity $(\theta / t_c)\ \partial t_c / \partial\theta$  (% per %)")
ax.set_title("relative sensitivity of the closure time")
ax.legend(fontsize=8)

title = (rf"How the closure time responds to each parameter ($\gamma$ = {base['gamma']:g}, "
         rf"$p_0$ = {base['p0']:g}, $\lambda_W$ = {base['lambda_w']:g})")  # fmt: skip
fig.suptitle(title, fontsize=13)
fig.tight_layout(rect=(0, 0, 1, 0.97))
fig.savefig(out, dpi=100)

# %% [markdown]
# Reading: the closure time is most sensitive to p0: a 1% larger target shape index (a more
# fluid-like tissue, whose cells pull less on the wound) closes the wound several % sooner,
# more than 1% more purse-string tension does; stiffer perimeters (gamma) slow closure here.
# The exact derivatives agree with central differences of the forward simulation to ~1e-6,
# the differences' own error, and the first-order prediction follows runs 0.05 away in p0. The
# mean-field theory gets the signs and the ranking of p0 over lambda_W right but not the
# magnitudes: it ignores the irregular cells and the T1s that speed closure. `vmjax.sensitivity(
# ..., fd_check=True)` runs such a difference check by itself; `vmjax sensitivity` is the
# command-line version.
