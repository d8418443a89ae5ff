"""The curves of one run: wound perimeter and area against time (a `SimResult`)."""

from __future__ import annotations

import numpy as np

from .._plotting import new_axes

__all__ = ["plot_perimeter"]


def plot_perimeter(result, ax=None, normalise: bool = True):
    """Wound perimeter (and area) against time for a `SimResult`, closure time marked.

    **Arguments:** the `result` of `vmjax.simulate`; `ax`, the matplotlib `Axes` to draw on (a
    new figure's if `None`); `normalise` divides each curve by its initial value.

    **Returns:** the matplotlib `Axes`.
    """
    ax = new_axes(ax, figsize=(6, 4), layout=None)
    p = np.asarray(result.wound_perimeter)
    a = np.asarray(result.wound_area)
    if normalise and p.size and p[0] > 0:
        ax.plot(result.t, p / p[0], "-", color="C0", lw=2, label=r"perimeter $p_W/p_W(0)$")
        ax.plot(result.t, a / a[0], "--", color="C1", lw=1.5, label=r"area $a_W/a_W(0)$")
        ax.set_ylabel("wound size / initial")
        ratio = result.config.get("closure_ratio")
        if ratio is not None and result.config.get("measure") == "area":
            ax.axhline(ratio, color="0.6", lw=0.8, ls=":", label=f"closure threshold ({ratio:.3g})")
    else:
        ax.plot(result.t, p, "-", color="C0", lw=2, label=r"perimeter $p_W$")
        ax.set_ylabel(r"wound perimeter $p_W\ /\ \sqrt{A_0}$")
    if result.closure_time is not None:
        ax.axvline(
            result.closure_time,
            color="C3",
            lw=1,
            ls="--",
            label=f"closure t = {result.closure_time:.3f}",
        )
    pr = result.params.as_dict()

    def fmt(v):
        return f"{v:.4g}" if isinstance(v, float) else "per cell"

    ax.set_title(
        rf"$\gamma$={fmt(pr['gamma'])}, $p_0$={fmt(pr['p0'])}, $\lambda_W$={fmt(pr['lambda_w'])}:"
        f" {result.outcome}"
    )
    ax.set_xlabel(r"time $t\ /\ \tau_\mu$")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax
