"""The recoil-then-closure figure of `docs/model.md` ("A wound tension that builds up"):
`python docs/img/make_recoil.py` writes `docs/img/recoil_ramp.png` and prints the numbers.

The paper's hexagonal tissue (15 x 15), relaxed intact for 2.5 tau_mu as the reference protocol
does (Euler, dt = 0.05), then wounded (N_W = 10) and simulated with a wound tension that ramps
from lambda_0 = 0 to lambda_1 = 2 around t_on = 2 (t_ramp = 0.5), against the same parameters
with the constant tensions lambda_1 (the cable there from the start) and lambda_0 (never).
`VMJAX_SMALL=1` draws a shorter, coarser version (for the tests).
"""

from __future__ import annotations

import os
import pathlib

import numpy as np

import vmjax
from vmjax._plotting import rc, save

HERE = pathlib.Path(__file__).resolve().parent
SMALL = os.environ.get("VMJAX_SMALL") == "1"
GAMMA, P0, N_W = 1.429, 3.55, 10
RAMP = vmjax.Ramp(lambda_0=0.0, lambda_1=2.0, t_on=2.0, t_ramp=0.5)
T_MAX = 8.0 if SMALL else 22.0


def runs(t_max: float = T_MAX):
    """The three runs: `{label: (SimResult, tension)}`."""
    intact = vmjax.relax(
        vmjax.hexagonal_tissue(15, 15), vmjax.Params(GAMMA, P0, 0.0), 2.5, solver="euler", dt=0.05
    )
    tissue = vmjax.make_wound(intact, N_W)
    out = {}
    for label, lam in (
        ("ramp 0 -> 2 (t_on 2, t_ramp 0.5)", RAMP),
        ("constant 2 (cable from the start)", 2.0),
        ("constant 0 (no cable)", 0.0),
    ):
        out[label] = (vmjax.simulate(tissue, vmjax.Params(GAMMA, P0, lam), t_max), lam)
    return out


def figure(results, path):
    from matplotlib.figure import Figure

    with rc():
        fig = Figure(figsize=(6.2, 5.0), layout="constrained")
        top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1.2))
        colours = ("C3", "C0", "0.5")
        t_fine = np.linspace(0.0, T_MAX, 400)
        for (label, (res, lam)), c in zip(results.items(), colours):
            a = res.wound_area / res.wound_area[0]
            top.plot(res.t, a, color=c, lw=1.8, label=label)
            if res.closure_time is not None:
                top.plot([res.closure_time], [1 / 64], "o", color=c, ms=5)
            lam_t = np.asarray([float(vmjax.Params(GAMMA, P0, lam).lambda_at(t)) for t in t_fine])
            bottom.plot(t_fine, lam_t, color=c, lw=1.5)
        top.axhline(1.0, color="k", lw=0.6, ls=":")
        top.set_ylabel("wound area / area at wounding")
        top.set_ylim(0, 2.1)
        top.legend(loc="upper right")
        top.set_title(f"hexagonal, N_W = {N_W}, p0 = {P0}, gamma = {GAMMA}: recoil, then closure")
        bottom.set_xlabel("t (tau_mu)")
        bottom.set_ylabel("lambda_W(t)")
        bottom.set_xlim(0, T_MAX)
        save(fig, path, dpi=130)
    return path


def main():
    results = runs()
    for label, (res, _) in results.items():
        a = res.wound_area / res.wound_area[0]
        i = int(np.argmax(a))
        ct = "-" if res.closure_time is None else f"{res.closure_time:.2f}"
        print(
            f"{label}: {res.outcome}, closure {ct}, peak area {a[i]:.3f} at t = {res.t[i]:.2f}, "
            f"T1s {int(res.n_t1[-1])}, status {res.status}"
        )
    path = HERE / ("recoil_ramp_small.png" if SMALL else "recoil_ramp.png")
    print("wrote", figure(results, path))


if __name__ == "__main__":
    main()
