"""Figures of `vmjax.fit` and `vmjax.sensitivity`: the fitted curve, its residuals and the
fitted tension; a profile likelihood; the comparison of tensions; and the derivatives of the
wound perimeter against time."""

from __future__ import annotations

import textwrap
from typing import TYPE_CHECKING

import numpy as np

from .._plotting import new_axes, rc

if TYPE_CHECKING:
    from matplotlib.axes import Axes

_LABEL = {"perimeter": "wound perimeter", "area": "wound area"}
_SYMBOL = {
    "gamma": r"\gamma",
    "p0": "p_0",
    "lambda_w": r"\lambda_W",
    "k": "k",
    "phi_w": r"\phi_W",
    "time_scale": "s",
    "t_offset": "t_0",
    "lambda_0": r"\lambda_0",
    "lambda_1": r"\lambda_1",
    "t_on": r"t_\mathrm{on}",
    "t_ramp": r"t_\mathrm{ramp}",
}
# Characters per line of the title and of the note, at the figure's width (7 inches).
_TITLE_WIDTH, _NOTE_WIDTH = 78, 100


_SECONDS = {"s": 1.0, "min": 60.0, "h": 3600.0}


def _fmt(x: float, se: float | None) -> str:
    return f"{x:.4g}" if se is None else f"{x:.4g} ± {se:.2g}"


def _estimates_text(result) -> str:
    """The title's estimates: `name = value +- se` (times of a ramp also in the data's unit,
    the time scale as tau_mu), and the determined combination where the data leave one
    undetermined."""
    parts, loose = [], []
    unit = result.settings.get("time_unit")
    s = result.estimates.get("time_scale", result.fixed.get("time_scale", 1.0))
    for n in result.names:
        se = result.stderr.get(n)
        base, _, label = n.partition("[")
        sym = _SYMBOL.get(base, base) + (f"[{label[:-1]}]" if label else "")
        if se is None and result.identifiability.undetermined:
            loose.append(f"${sym}$")  # a point of the undetermined line: not an estimate
        elif n == "time_scale" and unit:
            parts.append(rf"$\tau_\mu$ = {_fmt(result.estimates[n], se)} {unit}")
        elif n in ("t_on", "t_ramp") and unit:
            v = result.estimates[n]
            extra = f" ({v * s:.3g} {unit})"
            parts.append(rf"${sym}$ = {_fmt(v, se)} $\tau_\mu${extra}")
        else:
            parts.append(f"${sym}$ = {_fmt(result.estimates[n], se)}")
    if loose and result.identifiability.undetermined:
        for d in result.identifiability.determined[:1]:
            parts.insert(0, f"{d['text']}".replace("+-", "±"))
        parts.append(", ".join(loose) + " undetermined")
    return "; ".join(parts)


def _note(result) -> str | None:
    """What the figure must say besides the curves: why the fit failed, what the data leave
    undetermined, or a strong correlation."""
    notes = []
    if not result.converged:
        notes.append(f"The fit failed: {result.status}")
    elif result.identifiability.undetermined:
        notes.append(result.identifiability.undetermined[0]["text"])
    else:  # strongly correlated estimates: say what that means
        corr = np.asarray(result.correlation, dtype=float)
        n = len(result.names)
        pairs = [(abs(corr[i, j]), i, j) for i in range(n) for j in range(i + 1, n)
                 if np.isfinite(corr[i, j])]  # fmt: skip
        if pairs and max(pairs)[0] > 0.9:
            _, i, j = max(pairs)
            a, b = result.names[i], result.names[j]
            notes.append(f"{a} and {b} are strongly correlated (r = {corr[i, j]:+.3f}): the data "
                         "fix a combination of them much better than either one")  # fmt: skip
    failed_at = result.curve.get("failed_at")
    if failed_at is not None:
        notes.append(f"The model has no values after t = {failed_at:.4g} (it failed there): "
                     "the curve and the residuals stop there.")  # fmt: skip
    return "\n".join(notes) or None


def _ylabel(result, measures) -> str:
    if result.settings.get("normalise"):
        return "wound size / first value"
    length = result.settings.get("length_unit")
    if result.settings.get("cell_area") is not None or length:
        u = length or "data units"
        if measures == ["perimeter"]:
            return f"wound perimeter / {u}"
        if measures == ["area"]:
            return f"wound area / {u}$^2$" if length else "wound area / data units"
        return f"wound size ({u}, {u}$^2$)" if length else "wound size (data units)"
    if measures == ["perimeter"]:
        return r"wound perimeter / $\sqrt{A_0}$"
    if measures == ["area"]:
        return r"wound area / $A_0$"
    return r"wound size ($\sqrt{A_0}$, $A_0$)"


def _draw_data(top, bottom, result, measures) -> None:
    """The data, the fitted curve(s) and the residuals, one colour per curve and measure (the
    curves and the residuals come from the same evaluation of the model: `FitResult.curve`)."""
    data = result.data
    r = np.asarray(result.residuals, dtype=float)
    curves = result.curve.get("curves") or {data.curve_names[0]: result.curve}
    several = len(data.curve_names) > 1
    from ..inference.internal import observed

    for j, m in enumerate(measures):
        y = observed(result, m)
        for c, name in enumerate(data.curve_names):
            colour = f"C{(j * len(data.curve_names) + c) % 10}"
            sel = data.curve == c
            label = f"data: {_LABEL[m]}" + (f" ({name})" if several else "")
            top.plot(data.t[sel], y[sel], "o", ms=3.5, color=colour, alpha=0.8, label=label)
            drawn = curves.get(name)
            if drawn is not None and (several or c == 0):
                line = "k" if not several else colour
                top.plot(drawn["t"], drawn[m], "-", color=line if j == 0 else "0.35", lw=1.6,
                         label=f"fitted {result.model} model" if c == 0 else None)  # fmt: skip
            bottom.plot(data.t[sel], r[sel, j], "o", ms=3, color=colour)
    failed_at = result.curve.get("failed_at")
    if failed_at is not None:
        for ax in (top, bottom):
            ax.axvline(failed_at, color="#b2182b", ls="--", lw=1.0)
        top.plot([], [], ls="--", color="#b2182b", label="the model fails here")
    bottom.axhline(0, color="0.5", lw=0.8)


def _tension_curve(result, t_lab):
    """The fitted wound tension at the data times `t_lab` (a ramp), or `None` (constant)."""
    if result.tension != "ramp":
        return None
    v = {**result.fixed, **result.estimates}
    s, t0 = v.get("time_scale", 1.0), v.get("t_offset", 0.0)
    tau = np.maximum((np.asarray(t_lab) - t0) / s, 0.0)
    return v["lambda_0"] + (v["lambda_1"] - v["lambda_0"]) * 0.5 * (
        1 + np.tanh((tau - v["t_on"]) / v["t_ramp"])
    )


def _time_label(result) -> str:
    unit = result.settings.get("time_unit")
    return f"time / {unit}" if unit else r"time $t\ /\ \tau_\mu$"


def plot_fit(result, title: str | None = None):
    """Data, fitted model and residuals of a `FitResult` (axes in the data's units), the
    fitted wound tension under them for a ramp, the estimates in the title (the time scale as
    tau_mu) and, below the panels, why the fit failed or what the data leave undetermined.

    **Arguments:** `result`, a `FitResult`; `title`, a title instead of the estimates.

    **Returns:** the matplotlib `Figure`.
    """
    from matplotlib.figure import Figure

    data = result.data
    measures = [m for m in ("perimeter", "area") if m in data.values]
    note = _note(result)
    note_lines = [] if not note else [
        w for para in note.split("\n") for w in textwrap.wrap(para, _NOTE_WIDTH)
    ]  # fmt: skip
    head = title or f"{result.model} fit ({result.tension} tension): " + _estimates_text(result)
    head = "\n".join(textwrap.wrap(head, _TITLE_WIDTH))
    t_lab = np.asarray(result.curve["t"])
    lam = _tension_curve(result, t_lab)
    with rc():
        # The note's height in inches (7.5 pt lines) and its share of the panels' 5.3 inches.
        note_h = 0.13 * len(note_lines) + 0.1 if note_lines else 0.0
        extra = 1.1 if lam is not None else 0.0
        fig = Figure(figsize=(7.0, 6.2 + note_h + extra), layout="constrained")
        ratios = [3, 1.3] + ([1.1] if lam is not None else [])
        ratios += [4.3 * note_h / 5.3] if note_lines else []
        grid = fig.add_gridspec(len(ratios), 1, height_ratios=ratios)
        top = fig.add_subplot(grid[0])
        bottom = fig.add_subplot(grid[1], sharex=top)
        _draw_data(top, bottom, result, measures)
        last = bottom
        if lam is not None:
            ax = fig.add_subplot(grid[2], sharex=top)
            ax.plot(t_lab, lam, color="#b2182b", lw=1.6)
            ax.set_ylabel(r"$\lambda_W(t)$")
            ax.set_ylim(bottom=0)
            bottom.tick_params(labelbottom=False)
            last = ax
        last.set_xlabel(_time_label(result))
        top.set_ylabel(_ylabel(result, measures))
        top.tick_params(labelbottom=False)
        bottom.set_ylabel("residual\n" + _residual_label(result))
        top.legend(loc="best", fontsize=7.5)
        top.set_title(head, fontsize=9)
        if note_lines:
            box = fig.add_subplot(grid[len(ratios) - 1])
            box.axis("off")
            colour = "#f8d7da" if not result.converged else "#fff3cd"
            frame = dict(boxstyle="round", facecolor=colour, edgecolor="#d39e00")
            box.text(0.0, 1.0, "\n".join(note_lines), transform=box.transAxes, fontsize=7.5,
                     va="top", ha="left", bbox=frame)  # fmt: skip
    return fig


def _residual_label(result) -> str:
    noise = result.noise.get("model")
    if noise == "given":
        return "(y - m) / sigma"
    if noise == "rel":
        return "(y - m) / m"
    return "y - m"


def plot_profile(result, name: str, ax: Axes | None = None):
    """The profile likelihood of a fitted parameter: 2 (log L_max - PL) against its value, the
    95% level (3.84) and interval, and the quadratic of the J^T J standard error beside it.

    **Arguments:** `result`, a `FitResult` (the profile computed if it is not in
    `result.profiles`); `name`, the parameter; `ax`, the axes to draw in.

    **Returns:** the matplotlib `Figure`.
    """
    prof = result.profile(name)
    with rc():
        ax = new_axes(ax, figsize=(5.6, 4.0))
        x = np.asarray(prof["grid"])
        d = np.asarray(prof["delta_chi2"])
        x_hat, se = prof["estimate"], prof["stderr"]
        if se:
            xs = np.linspace(min(x.min(), x_hat - 2.2 * se), max(x.max(), x_hat + 2.2 * se), 200)
            ax.plot(xs, ((xs - x_hat) / se) ** 2, "--", color="0.55", lw=1.1,
                    label=f"J$^T$J: ± {1.96 * se:.3g} (95%)")  # fmt: skip
        ax.plot(x, d, "o-", color="C0", ms=4, lw=1.6, label="profile likelihood")
        ax.axhline(prof["level"], color="#b2182b", lw=0.9, ls=":", label="95% level (3.84)")
        lo, hi = prof["interval"] or (None, None)
        left = lo if lo is not None else x.min()
        right = hi if hi is not None else x.max()
        ax.axvspan(left, right, color="C0", alpha=0.08)
        ax.axvline(x_hat, color="k", lw=0.8)
        texts = []
        for side, v in (("below", lo), ("above", hi)):
            if v is None:
                end = prof["ends"]["lower" if side == "below" else "upper"]
                texts.append(f"not identified {side} ({end})")
        show = [("-" if v is None else f"{v:.4g}") for v in (lo, hi)]
        sym = _SYMBOL.get(name.split("[")[0], name)
        title = f"${sym}$ = {x_hat:.4g}: 95% profile interval [{show[0]}, {show[1]}]"
        ax.set_title(title, fontsize=9)
        if prof.get("lower_cost_found"):
            texts.append("points below 0: the re-optimised profile fits better than the "
                         "fit's optimum (a kink or a flat valley there)")  # fmt: skip
        xlabel = f"${sym}$" + (r" / $\tau_\mu$" if name in ("t_on", "t_ramp") else "")
        # The notes below the axes (under the label), wrapped, never over the data.
        notes = [textwrap.fill(t, 80) for t in texts]
        ax.set_xlabel("\n".join([xlabel, *notes]), fontsize=8.5 if notes else None)
        ax.set_ylabel(r"$2\,(\log L_\max - \log PL)$")
        top = max(float(np.nanmax(d)) if d.size else 0.0, prof["level"]) * 1.15
        bottom = min(float(np.nanmin(d)) * 1.2 if d.size else 0.0, -0.05 * top)
        ax.set_ylim(bottom, top)
        ax.legend(fontsize=7.5, loc="upper right")
    return ax.figure


def plot_comparison(result):
    """Each compared model's curve over the data, with its AICc, and the residuals of each: a
    `FitResult` of `fit(..., compare=...)`.

    **Returns:** the matplotlib `Figure`.
    """
    from matplotlib.figure import Figure

    comp = result.comparison
    fits = comp["fits"]
    data = result.data
    from ..inference.internal import observed

    measures = [m for m in ("perimeter", "area") if m in data.values]
    m = measures[0]
    with rc():
        fig = Figure(figsize=(7.0, 5.6), layout="constrained")
        grid = fig.add_gridspec(2, 1, height_ratios=(3, 1.5))
        top = fig.add_subplot(grid[0])
        bottom = fig.add_subplot(grid[1], sharex=top)
        y = observed(result, m)
        top.plot(data.t, y, "o", ms=3.5, color="0.35", label=f"data: {_LABEL[m]}")
        styles = {"constant": ("C0", "--"), "ramp": ("#b2182b", "-")}
        for k, (name, f) in enumerate(fits.items()):
            colour, ls = styles.get(name, (f"C{k + 2}", "-"))
            row = comp["models"][name]
            aicc = row["aicc"] if row["aicc"] is not None else row["aic"]
            mark = " (preferred)" if name == comp["preferred"] else ""
            label = f"{name}: AICc {aicc:.1f}, Δ {row['delta_aicc']:.1f}{mark}"
            top.plot(f.curve["t"], f.curve[m], ls, color=colour, lw=1.8, label=label)
            r = np.asarray(f.predicted)[:, 0]
            bottom.plot(data.t, y - r, "o-", ms=3, lw=0.8, color=colour, label=name)
        bottom.axhline(0, color="0.5", lw=0.8)
        lr = comp.get("lr_test")
        head = f"{result.model} model: the data prefer the {comp['preferred']} tension"
        if lr and lr.get("p_value") is not None:
            head += (f"; likelihood ratio {lr['statistic']:.3g} on {lr['dof']} dof, "
                     f"p = {lr['p_value']:.2g}")  # fmt: skip
        top.set_title("\n".join(textwrap.wrap(head, _TITLE_WIDTH)), fontsize=9)
        top.set_ylabel(_ylabel(result, [m]))
        top.tick_params(labelbottom=False)
        top.legend(fontsize=7.5, loc="best")
        bottom.set_ylabel("data - model")
        bottom.set_xlabel(_time_label(result))
    return fig


def _tension_text(lam) -> str:
    """The wound tension of a `Params.as_dict()` in a title: a number or a profile's fields."""
    if not isinstance(lam, dict):
        return rf"$\lambda_W$ = {lam:.4g}"
    if lam.get("kind") == "ramp":
        names = ("lambda_0", "lambda_1", "t_on", "t_ramp")
        return r"$\lambda_W$ ramp: " + ", ".join(f"${_SYMBOL[n]}$ = {lam[n]:.3g}" for n in names)
    return r"$\lambda_W$ " + str(lam.get("kind", "profile"))


def plot_sensitivity(sens, ax: Axes | None = None):
    """The derivatives of the wound perimeter against time, one line per parameter, with the
    closure time's gradient in the legend.

    **Arguments:** `sens`, a `Sensitivity`; `ax`, the matplotlib `Axes` to draw in (a new
    figure's if `None`).

    **Returns:** the matplotlib `Figure` (that of `ax` when given).
    """
    with rc():
        ax = new_axes(ax, figsize=(6.4, 4.2))
        for i, n in enumerate(sens.wrt):
            g = sens.closure_gradient.get(n)
            extra = (
                ""
                if g is None or not np.isfinite(g)
                else rf", $\partial t_c/\partial {_SYMBOL[n]}$ = {g:.3g}"
            )
            ax.plot(sens.t, sens.perimeter_gradient[n], color=f"C{i}", lw=1.6,
                    label=rf"$\partial p_W / \partial {_SYMBOL[n]}${extra}")  # fmt: skip
        if sens.closure_time is not None:
            ax.axvline(sens.closure_time, color="0.4", ls="--", lw=0.9, label="closure")
        ax.axhline(0, color="0.6", lw=0.7)
        ax.set_xlabel(r"time $t\ /\ \tau_\mu$")
        ax.set_ylabel("derivative of the wound perimeter")
        p = sens.params.as_dict()
        ax.set_title(
            rf"$\gamma$ = {p['gamma']:.4g}, $p_0$ = {p['p0']:.4g}, "
            f"{_tension_text(p['lambda_w'])}: {sens.outcome}"
            + ("" if sens.valid else " (replay invalid)")
        )
        ax.legend(fontsize=7.5, loc="best")
    return ax.figure
