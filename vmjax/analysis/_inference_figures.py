"""Figures of `vmjax.fit` and `vmjax.sensitivity`: the fitted curve, its residuals, and the
derivatives of the wound perimeter against time."""

from __future__ import annotations

import textwrap

import numpy as np

from .._plotting import rc

__all__ = ["plot_fit", "plot_sensitivity"]

_LABEL = {"perimeter": "wound perimeter", "area": "wound area"}
_SYMBOL = {
    "gamma": r"\gamma",
    "p0": "p_0",
    "lambda_w": r"\lambda_W",
    "k": "k",
    "phi_w": r"\phi_W",
    "time_scale": "s",
    "t_offset": "t_0",
}


def plot_fit(result, title: str | None = None):
    """Data, fitted model and residuals of a `FitResult`, with the estimates and, when the data
    leave a combination of the parameters undetermined, that finding written on the figure.

    **Returns:** the matplotlib `Figure`.
    """
    from matplotlib.figure import Figure

    data = result.data
    measures = [m for m in ("perimeter", "area") if m in data.values]
    with rc():
        fig = Figure(figsize=(7.0, 6.2), layout="constrained")
        top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1.3))
        r = result.residuals
        for j, m in enumerate(measures):
            y = data.values[m]
            if result.settings.get("normalise"):
                first = np.array([y[data.curve == c][np.argmin(data.t[data.curve == c])]
                                  for c in data.curve])  # fmt: skip
                y = y / first
            colour = f"C{j}"
            for c, name in enumerate(data.curve_names):
                sel = data.curve == c
                label = f"data: {_LABEL[m]}" + (f" ({name})" if len(data.curve_names) > 1 else "")
                top.plot(data.t[sel], y[sel], "o", ms=3.5, color=colour, alpha=0.8,
                         label=label if c == 0 or len(data.curve_names) > 1 else None)  # fmt: skip
            top.plot(result.curve["t"], result.curve[m], "-", color="k" if j == 0 else "0.35",
                     lw=1.6, label=f"fitted {result.model} model")  # fmt: skip
            bottom.plot(np.sort(data.t), r[:, j], "o", ms=3, color=colour)
        bottom.axhline(0, color="0.5", lw=0.8)
        unit = (
            "" if result.settings.get("time_unit") is None else f" / {result.settings['time_unit']}"
        )
        bottom.set_xlabel(("time" + unit) if unit else r"time $t\ /\ \tau_\mu$")
        if result.settings.get("normalise"):
            ylabel = "size / first value"
        elif result.settings.get("cell_area") is not None:
            ylabel = "wound size (data units)"
        elif measures == ["perimeter"]:
            ylabel = r"wound perimeter / $\sqrt{A_0}$"
        elif measures == ["area"]:
            ylabel = r"wound area / $A_0$"
        else:
            ylabel = r"wound size ($\sqrt{A_0}$, $A_0$)"
        top.set_ylabel(ylabel)
        bottom.set_ylabel("residual\n" + ("(y - m) / sigma" if data.sigma is not None else "y - m"))
        top.legend(loc="best")
        parts, loose = [], []
        for n in result.names:
            se = result.stderr.get(n)
            if se is None:  # a point of the undetermined line is not an estimate: not shown
                loose.append(f"${_SYMBOL.get(n, n)}$")
            else:
                parts.append(f"${_SYMBOL.get(n, n)}$ = {result.estimates[n]:.4g} ± {se:.2g}")
        if loose and result.identifiability.undetermined:
            for d in result.identifiability.determined[:1]:
                parts.insert(0, f"{d['text']}".replace("+-", "±"))
            parts.append(", ".join(loose) + " undetermined")
        top.set_title(title or f"{result.model} fit: " + "; ".join(parts))
        note = None
        if result.identifiability.undetermined:
            note = result.identifiability.undetermined[0]["text"]
        elif not result.converged:
            note = result.status
        else:  # strongly correlated estimates: say what that means
            corr = np.asarray(result.correlation, dtype=float)
            n = len(result.names)
            pairs = [(abs(corr[i, j]), i, j) for i in range(n) for j in range(i + 1, n)
                     if np.isfinite(corr[i, j])]  # fmt: skip
            if pairs and max(pairs)[0] > 0.9:
                _, i, j = max(pairs)
                a, b = result.names[i], result.names[j]
                note = (f"{a} and {b} are strongly correlated (r = {corr[i, j]:+.3f}): the data "
                        f"fix a combination of them much better than either one")  # fmt: skip
        if note:
            top.text(
                0.02,
                0.03,
                "\n".join(textwrap.wrap(note, 70)),
                transform=top.transAxes,
                fontsize=7.5,
                va="bottom",
                bbox=dict(boxstyle="round", facecolor="#fff3cd", edgecolor="#d39e00"),
            )
    return fig


def plot_sensitivity(sens):
    """The derivatives of the wound perimeter against time, one line per parameter, with the
    closure time's gradient in the legend. **Returns:** the matplotlib `Figure`."""
    from matplotlib.figure import Figure

    with rc():
        fig = Figure(figsize=(6.4, 4.2), layout="constrained")
        ax = fig.add_subplot()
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
            rf"$\gamma$ = {p['gamma']:.4g}, $p_0$ = {p['p0']:.4g}, $\lambda_W$ = "
            f"{p['lambda_w']:.4g}: {sens.outcome}" + ("" if sens.valid else " (replay invalid)")
        )
        ax.legend(fontsize=7.5, loc="best")
    return fig
