"""The curves of one run: wound perimeter and area against time (a `SimResult`)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from .._plotting import new_axes

_T1_COLOUR = "0.45"
_COLLAPSE_COLOUR = "C4"


def _events(result) -> tuple[np.ndarray, np.ndarray]:
    """The times of the run's T1s and of its wound collapses (`t1_events`: `(time, kind, ...)`;
    or a `t1_times` list, as `load_run` records it)."""
    events = getattr(result, "t1_events", None)
    if events is None:
        return np.asarray(getattr(result, "t1_times", ()), dtype=float), np.zeros(0)
    t1 = [float(e[0]) for e in events if e[1] == "t1"]
    collapse = [float(e[0]) for e in events if e[1] == "collapse"]
    return np.asarray(t1, dtype=float), np.asarray(collapse, dtype=float)


def _ratio_text(ratio: float) -> str:
    """1/64 as "1/64", 0.02 as "0.02": the closure ratio as the user set it."""
    frac = Fraction(ratio).limit_denominator(1000)
    if frac.numerator == 1 and abs(float(frac) - ratio) < 1e-12 * ratio:
        return f"1/{frac.denominator}"
    return f"{ratio:.3g}"


def plot_perimeter(result, ax=None, normalise: bool = True, *, t1: bool = True):
    r"""Wound perimeter and area against time for a `SimResult`, closure and T1s marked.

    The perimeter is the solid blue line, the area the dashed orange one: normalised by their
    initial values on one axis (`normalise`), or in units of $\sqrt{A_0}$ and $A_0$ on two
    (area on the right). The closure rule is drawn where it applies: with the default
    `measure="area"` a dash-dotted orange line at the closure area, labelled
    "closure: area < 1/64 of initial" (the run's `closure_ratio`), on the area's axis; with
    `measure="perimeter"` a blue one on the perimeter's. The closure time is the dashed red
    vertical line. Each T1 of the run (anywhere in the tissue; `result.t1_events`) is a thin
    grey vertical line, labelled once in the legend with their number; a collapse of the wound
    (its last edges removed) is a purple dotted one.

    **Arguments:** the `result` of `vmjax.simulate`; `ax`, the matplotlib `Axes` to draw on (a
    new figure's if `None`); `normalise` divides each curve by its initial value; `t1` marks
    the T1s.

    **Returns:** the matplotlib `Axes` of the perimeter (with `normalise=False` the area's is
    its twin, `ax.figure.axes`).
    """
    ax = new_axes(ax, figsize=(6, 4), layout=None)
    t = np.asarray(result.t, dtype=float)
    p = np.asarray(result.wound_perimeter, dtype=float)
    a = np.asarray(result.wound_area, dtype=float)
    config = getattr(result, "config", None) or {}
    ratio, measure = config.get("closure_ratio"), config.get("measure", "area")
    handles = []
    normalise = bool(normalise and p.size and p[0] > 0 and a[0] > 0)
    if normalise:
        handles += ax.plot(t, p / p[0], "-", color="C0", lw=2, label=r"perimeter $p_W/p_W(0)$")
        handles += ax.plot(t, a / a[0], "--", color="C1", lw=1.5, label=r"area $a_W/a_W(0)$")
        ax.set_ylabel("wound size / initial size")
        area_ax, area_scale, perim_scale = ax, 1.0, 1.0
    else:
        handles += ax.plot(t, p, "-", color="C0", lw=2, label=r"perimeter $p_W$")
        ax.set_ylabel(r"wound perimeter $p_W\ /\ \sqrt{A_0}$", color="C0")
        area_ax = ax.twinx()
        handles += area_ax.plot(t, a, "--", color="C1", lw=1.5, label=r"area $a_W$")
        area_ax.set_ylabel(r"wound area $a_W\ /\ A_0$", color="C1")
        area_ax.set_ylim(bottom=0)
        area_scale = float(a[0]) if a.size else 1.0
        perim_scale = float(p[0]) if p.size else 1.0
    if ratio is not None and np.isfinite(ratio) and ratio > 0:
        which, on, colour, scale = (
            ("area", area_ax, "C1", area_scale)
            if measure == "area"
            else ("perimeter", ax, "C0", perim_scale)
        )
        level = float(ratio) * scale
        label = f"closure: {which} < {_ratio_text(float(ratio))} of initial"
        if not normalise:
            label += f" ({level:.3g})"
        handles.append(on.axhline(level, color=colour, lw=1.4, ls="-.", label=label, zorder=1))
    if result.closure_time is not None:
        handles.append(
            ax.axvline(
                result.closure_time,
                color="C3",
                lw=1,
                ls="--",
                label=f"closure t = {result.closure_time:.3f}",
            )
        )
    t1_times, collapses = _events(result)
    if t1 and t1_times.size:
        handles.append(
            ax.vlines(
                t1_times,
                0,
                1,
                transform=ax.get_xaxis_transform(),
                colors=_T1_COLOUR,
                lw=0.7,
                alpha=0.8,
                zorder=0,
                label=f"T1 events ({t1_times.size}, whole tissue)",
            )
        )
    if t1 and collapses.size:
        handles.append(
            ax.vlines(
                collapses,
                0,
                1,
                transform=ax.get_xaxis_transform(),
                colors=_COLLAPSE_COLOUR,
                lw=1.0,
                ls=":",
                zorder=0,
                label="wound collapse",
            )
        )
    pr = result.params.as_dict()

    def fmt(v):
        return f"{v:.4g}" if isinstance(v, float) else "per cell"

    ax.set_title(
        rf"$\gamma$={fmt(pr['gamma'])}, $p_0$={fmt(pr['p0'])}, $\lambda_W$={fmt(pr['lambda_w'])}:"
        f" {result.outcome}"
    )
    ax.set_xlabel(r"time $t\ /\ \tau_\mu$")
    # A little room below 0, so that a closure line near 0 stands clear of the axis.
    top = ax.get_ylim()[1]
    ax.set_ylim(bottom=-0.03 * top, top=top)
    if not normalise:
        area_top = area_ax.get_ylim()[1]
        area_ax.set_ylim(bottom=-0.03 * area_top, top=area_top)
    ax.grid(alpha=0.3)
    # On the top-most axes (the area's twin, if any), so that no curve is drawn over it.
    area_ax.legend(handles=handles, fontsize=8)
    return ax
