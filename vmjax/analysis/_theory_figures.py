"""Figures of the mean-field theory: the energy landscape (Fig. 2) and the regime diagram
(Fig. 3) of `vmjax.theory`, whose numbers they draw (`regime_diagram_data`).

Host code: it calls the jitted theory functions on grids and draws with matplotlib's
object-oriented API (no pyplot, so no global state and no display backend needed).
matplotlib is imported lazily. The simulated diagram of a sweep (Fig. 4) is
`plot_sweep_diagram` (`_regime_figure.py`).
"""

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import jax.numpy as jnp
import numpy as np

from .._domains import ArgumentError
from .._plotting import new_axes
from ..theory import (
    REGIME_NAMES,
    free_energy,
    initial_wound_perimeter,
    lambda_clo,
    regime,
    regime_diagram_data,
)
from ..theory.internal import Model, check_range, check_resolution, takes_model

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

#: Shading of the regimes I, II, IIIa, IIIb: warm where the wound stays open, cool where it closes.
REGIME_COLORS: tuple[str, ...] = ("#f4a582", "#fee08b", "#92c5de", "#d9eef7")

#: What each regime means, in a few words, for the legend (`vmjax.theory.regime` has the
#: conditions): the fate of a wound started at $p_W(0)$ under $dp_W/d\tau = -dF/dp_W$.
REGIME_CAPTIONS: tuple[str, ...] = (
    r"I: the wound opens ($\lambda_W \leq \lambda_\mathrm{clo}$)",
    "II: partial closure (stops at a smaller size)",
    r"IIIa: closes (a single minimum of F, at $p_W \leq 0$)",
    "IIIb: closes (starts below the energy barrier)",
)


def _title(model: Model) -> str:
    return (
        rf"$N_W = {float(model.n_wound):g}$, $N_C = {float(model.n_cells):g}$, "
        rf"$\gamma = {float(model.gamma):g}$"
    )


#: The curves of the regime diagram: (key of `regime_diagram_data`, line style, legend label);
#: the printed Eq. 11 last (it is optional).
_CURVES = (
    ("lambda_clo", dict(color="k", lw=1.5), r"$\lambda_\mathrm{clo}$ (Eq. 10): closure threshold"),
    (
        "lambda_bif",
        dict(color="C0", lw=1.5),
        r"$\lambda_\mathrm{bif}$ (exact): one minimum of F above it",
    ),
    (
        "lambda_bif_leading_order",
        dict(color="C3", lw=1.2, ls="--"),
        r"$\lambda_\mathrm{bif}$ leading order",
    ),
    ("lambda_bif_printed_eq11", dict(color="0.4", lw=1.0, ls=":"), "Eq. 11 as printed (wrong)"),
)

#: The thresholds marked on the p0 axis: (key, marker style, legend label).
_AXIS_MARKERS = (
    (
        "p0_bif",
        dict(marker="o", color="C0", ms=5),
        r"$p_{0,\mathrm{bif}}$: the double well ends at $\lambda_W = 0$",
    ),
    (
        "p0_bif_first_order",
        dict(marker="x", color="C3", ms=6),
        r"$p_{0,\mathrm{bif}}$ to first order (Eq. 9)",
    ),
)


def _draw_diagram(ax: "Axes", data: dict[str, Any], *, legend: bool, printed_eq11: bool) -> None:
    from matplotlib.colors import BoundaryNorm, ListedColormap

    cmap = ListedColormap(REGIME_COLORS)
    norm = BoundaryNorm([-0.5, 0.5, 1.5, 2.5, 3.5], cmap.N)
    p0, lam = data["p0"], data["lambda_w"]
    ax.pcolormesh(p0, lam, data["regime"], cmap=cmap, norm=norm, shading="nearest")
    for key, style, label in _CURVES[: None if printed_eq11 else -1]:
        ax.plot(p0, data[key], label=label, **style)
    for key, style, label in _AXIS_MARKERS:
        ax.plot([data[key]], [lam[0]], ls="none", clip_on=False, zorder=5, label=label, **style)
    star_lambda = np.interp(data["p0_star"], p0, data["lambda_clo"])
    ax.plot(
        [data["p0_star"]],
        [star_lambda],
        "*",
        color="k",
        ms=8,
        zorder=5,
        label=r"$p_0^*$: $\lambda_\mathrm{bif}$ touches $\lambda_\mathrm{clo}$ (II begins)",
    )
    ax.set_xlim(p0[0], p0[-1])
    ax.set_ylim(lam[0], lam[-1])
    ax.set_xlabel(r"target shape index $p_0$")
    ax.set_ylabel(r"wound tension $\lambda_W$")
    if legend:
        ax.legend(
            handles=_legend_handles(ax, 2),
            fontsize="x-small",
            loc="upper center",
            bbox_to_anchor=(0.5, -0.14),
            ncols=2,
            frameon=False,
        )


def _legend_handles(ax: "Axes", ncols: int) -> list:
    """The diagram's legend, column by column (as a legend fills them): the curves, the markers
    and one captioned patch per regime, each group padded with blanks so that the regimes
    make a column of their own (with 3 columns the curves and markers each make one too)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles, _ = ax.get_legend_handles_labels()
    markers = [h for h in handles if isinstance(h, Line2D) and h.get_linestyle() == "None"]
    curves = [h for h in handles if h not in markers]
    patches = [
        Patch(facecolor=c, edgecolor="0.6", lw=0.5, label=caption)
        for c, caption in zip(REGIME_COLORS, REGIME_CAPTIONS, strict=True)
    ]
    groups = [curves, markers, patches] if ncols >= 3 else [curves + markers, patches]
    rows = max(len(g) for g in groups)
    out: list = []
    for g in groups:
        out += g + [Line2D([], [], ls="none", label="") for _ in range(rows - len(g))]
    return out


@takes_model()
def plot_meanfield_regimes(
    ax: "Axes | None" = None,
    *,
    p0_range: tuple[float, float] = (3.0, 4.0),
    lambda_range: tuple[float, float] | None = None,
    resolution: int = 201,
    inset: bool | None = None,
    printed_eq11: bool = True,
    legend: bool = True,
    model: Model,
) -> "Axes":
    r"""Draw the mean-field regime diagram in the $(p_0, \lambda_W)$ plane (the paper's Fig. 3).

    The plane is shaded by [`vmjax.theory.regime`][]; drawn over it are the exact boundaries
    $\lambda_\mathrm{clo}$ (Eq. 10, solid black) and $\lambda_\mathrm{bif}$ (solid blue), the
    leading-order $\lambda_\mathrm{bif}$ (dashed red) and optionally Eq. 11 as printed (dotted
    grey), with $p_{0,\mathrm{bif}}$ marked on the axis (exact: dot; Eq. 9: cross) and $p_0^*$
    by a star. The regime II region lies between the curves for $p_0^* < p_0 <
    p_{0,\mathrm{bif}}$: of width $\approx p_{0,\mathrm{crit}} (3/2 + 6\rho/\gamma) N_W \epsilon$,
    a thin sliver for $N_W = 1$. The numbers are [`vmjax.theory.regime_diagram_data`][]'s. (A
    sweep's simulated diagram, Fig. 4, is [`vmjax.analysis.plot_sweep_diagram`][].)

    The legend (below the axes) says what each regime is (`REGIME_CAPTIONS`): I, the wound
    opens ($\lambda_W \leq \lambda_\mathrm{clo}$); II, it closes partially, to the positive
    minimum of $F$ below $p_W(0)$; IIIa, it closes, $F$ having a single minimum (at
    $p_W \leq 0$, beyond the bifurcation); IIIb, it closes although $F$ has a second minimum,
    since it starts below the energy barrier. And what the markers are: the dot, the exact
    $p_{0,\mathrm{bif}}$, where the double well of $F$ at $\lambda_W = 0$ becomes a single
    well; the cross, its first-order form (Eq. 9); the star, $p_0^*$, where
    $\lambda_\mathrm{bif}$ touches $\lambda_\mathrm{clo}$ and regime II begins.

    **Arguments:**

    - `ax`: the matplotlib `Axes` to draw on; a new figure's if `None`.
    - `p0_range`: `(min, max)` of $p_0$ (default `(3.0, 4.0)`).
    - `lambda_range`: `(min, max)` of $\lambda_W$; default from 0 to
        $1.5 \lambda_\mathrm{clo}(p_{0,\min})$.
    - `resolution`: grid points along each axis.
    - `inset`: add a zoom on the regime II sliver; default when $N_W < 5$.
    - `printed_eq11`: also draw Eq. 11 as printed.
    - `legend`: draw the legend, below the axes.
    MODEL_ARGS

    **Returns:**

    The `Axes`.

    **Raises:**

    - `vmjax.ArgumentError`: for a bad range or resolution.
    MODEL_RAISES
    """
    params = model.kwargs()
    p0_range = check_range("p0_range", *p0_range)
    if lambda_range is None:
        top = float(lambda_clo(p0_range[0], **params))
        lambda_range = (0.0, 1.5 * top if top > 0 else 1.0)
    data = regime_diagram_data(p0_range, lambda_range, resolution=resolution, **params)
    ax = new_axes(ax, figsize=(6.0, 6.0) if legend else (5.0, 4.0))
    _draw_diagram(ax, data, legend=legend, printed_eq11=printed_eq11)
    ax.set_title(_title(model))
    if inset is None:
        inset = bool(model.n_wound < 5)
    if inset:
        # Zoom on the sliver between p0* and p0_bif, where the curves are tangent.
        width = data["p0_bif"] - data["p0_star"]
        zoom_p0 = (data["p0_star"] - 0.3 * width, data["p0_bif"] + 0.2 * width)
        star_lambda = float(lambda_clo(data["p0_star"], **params))
        zoom_lam = (0.0, 1.4 * star_lambda)
        zoom = regime_diagram_data(zoom_p0, zoom_lam, resolution=resolution, **params)
        sub = ax.inset_axes((0.55, 0.5, 0.42, 0.42))
        _draw_diagram(sub, zoom, legend=False, printed_eq11=printed_eq11)
        sub.set_xlabel("")
        sub.set_ylabel("")
        sub.tick_params(labelsize="x-small")
        sub.set_title("zoom on regime II", fontsize="x-small")
        ax.indicate_inset_zoom(sub, edgecolor="0.3")
    return ax


def meanfield_regimes_figure(n_wound: Sequence[float] = (1, 10), **kwargs: Any) -> "Figure":
    r"""A figure of mean-field regime diagrams side by side, one per $N_W$ (default 1 and 10,
    as Fig. 3).

    One legend below the panels explains the curves, the markers and the regimes (see
    [`vmjax.analysis.plot_meanfield_regimes`][]).

    **Arguments:**

    - `n_wound`: the $N_W$ of each panel.
    - `**kwargs`: the keywords of [`vmjax.analysis.plot_meanfield_regimes`][] but `ax`,
        `n_wound` and `legend` (`p0_range`, `lambda_range`, `resolution`, `inset`,
        `printed_eq11`, `gamma`, `n_cells`, `rho`, `rho_w`), for every panel.

    **Returns:**

    The matplotlib `Figure`; save it with `fig.savefig(path)`.

    **Raises:**

    - `vmjax.ArgumentError`: for an empty `n_wound` or a bad argument of a panel.
    """
    from matplotlib.figure import Figure

    n_wound = list(n_wound)
    if not n_wound:
        raise ArgumentError("n_wound", n_wound, "must list at least one wound size")
    fig = Figure(figsize=(5.2 * len(n_wound), 5.6), layout="constrained")
    axes = fig.subplots(1, len(n_wound), squeeze=False)[0]
    for ax, nw in zip(axes, n_wound, strict=True):
        plot_meanfield_regimes(ax, n_wound=nw, legend=False, **kwargs)
    ncols = 3 if len(n_wound) > 1 else 2
    fig.legend(
        handles=_legend_handles(axes[0], ncols),
        loc="outside lower center",
        ncols=ncols,
        fontsize="small" if ncols == 3 else "x-small",
        frameon=False,
    )
    return fig


@takes_model(n_wound=10)
def plot_meanfield_energy(
    ax: "Axes | None" = None,
    *,
    p0_values: Sequence[float] = (3.5, 3.6, 3.7, 3.75, 3.85),
    lambda_w: float | int = 0.0,
    x_range: tuple[float, float] = (0.0, 2.0),
    resolution: int = 401,
    negative: bool = False,
    model: Model,
) -> "Axes":
    r"""Draw $F(p_W) - F(0)$ against $p_W/p_W(0)$ for several $p_0$ (the paper's Fig. 2).

    The axis is the wound perimeter $p_W$ over its initial value $p_W(0) = \sqrt{N_W/\rho_W}$
    (bottom; in units of $\sqrt{A_0}$ on the top axis), from $p_W = 0$, where the wound has
    closed; the energy ([`vmjax.theory.free_energy`][], Eq. 6) is in units of $K A_0^2$. At
    $\lambda_W = 0$, $F$ is a double well for $p_0 < p_{0,\mathrm{bif}}$ (a maximum at
    $p_W = 0$), whose minimum lies beyond $p_W(0)$ for $p_0 < p_{0,\mathrm{crit}}$ (the wound
    opens) and inside it above (partial closure), and a single well at 0 above
    $p_{0,\mathrm{bif}}$. A positive $\lambda_W$ adds the slope $\lambda_W$ (closure). Each
    curve's label gives its regime; local minima are dots and $p_W = p_W(0)$ is the dashed
    vertical line at 1.

    **Arguments:**

    - `ax`: the matplotlib `Axes`; a new figure's if `None`.
    - `p0_values`: the $p_0$ of the curves.
    - `lambda_w`: $\lambda_W$ (default 0).
    - `x_range`: `(min, max)` of $p_W/p_W(0)$ (default `(0, 2)`); clipped at 0 unless
        `negative`.
    - `resolution`: points per curve.
    - `negative`: also draw $p_W < 0$ (shaded), the formal continuation of Eq. 6 that is
        not a wound (a perimeter is not negative) but shows where the minimum that drives a
        closure lies; at $\lambda_W = 0$ it mirrors $p_W > 0$.
    MODEL_ARGS

    **Returns:**

    The `Axes`.

    **Raises:**

    - `vmjax.ArgumentError`: for a bad range, resolution or $p_0$, an `x_range` that reaches
        past the whole tissue ($\rho_W p_W^2 \geq N_C$), or one below 0 only (without
        `negative`).
    MODEL_RAISES
    """
    params = model.kwargs()
    n_wound, n_cells = float(model.n_wound), float(model.n_cells)
    x_range = check_range("x_range", *x_range)
    if not negative:
        if x_range[1] <= 0.0:
            raise ArgumentError(
                "x_range",
                x_range,
                "lies below p_W = 0",
                "pass `negative=True` to draw the formal continuation of F to negative perimeters",
            )
        x_range = (max(x_range[0], 0.0), x_range[1])
    resolution = check_resolution(resolution)
    p0_values = [float(p) for p in p0_values]
    if not p0_values:
        raise ArgumentError("p0_values", p0_values, "must list at least one p0")
    ax = new_axes(ax, figsize=(5.0, 4.0))
    p_init = float(initial_wound_perimeter(**params))
    x = np.linspace(*x_range, resolution)
    p0 = jnp.asarray(p0_values)[:, None]
    lam = jnp.full_like(p0, lambda_w)
    energy = free_energy(jnp.asarray(x * p_init)[None, :], p0, lam, **params)
    energy = np.asarray(energy - free_energy(jnp.zeros_like(p0), p0, lam, **params))
    codes = np.asarray(regime(p0[:, 0], lam[:, 0], **params))
    from matplotlib.lines import Line2D

    handles = []
    for k, (p, e) in enumerate(zip(p0_values, energy, strict=True)):
        color = f"C{k}"
        handles += ax.plot(x, e, color=color, label=rf"$p_0 = {p:g}$ ({REGIME_NAMES[codes[k]]})")
        interior = (e[1:-1] < e[:-2]) & (e[1:-1] < e[2:])
        ax.plot(x[1:-1][interior], e[1:-1][interior], "o", color=color, ms=4)
    handles.append(Line2D([], [], ls="none", marker="o", ms=4, color="0.3", label="minimum"))
    handles.append(
        ax.axvline(
            1.0,
            color="0.5",
            lw=0.8,
            ls="--",
            label=rf"initial wound, $p_W(0) = {p_init:.3g}\,\sqrt{{A_0}}$",
        )
    )
    if x[0] < 0.0:
        handles.append(
            ax.axvspan(
                x[0],
                0.0,
                color="0.9",
                lw=0,
                zorder=0,
                label=r"$p_W < 0$: formal continuation of Eq. 6",
            )
        )
        ax.axvline(0.0, color="0.6", lw=0.8)
    ax.set_xlim(x[0], x[-1])
    ax.set_xlabel(r"wound perimeter $p_W\ /\ p_W(0)$")
    top = ax.secondary_xaxis("top", functions=(lambda r: r * p_init, lambda q: q / p_init))
    top.set_xlabel(r"$p_W\ /\ \sqrt{A_0}$", fontsize="small")
    top.tick_params(labelsize="small")
    ax.set_ylabel(r"$F(p_W) - F(0)$  (units of $K A_0^2$)")
    ax.set_title(rf"$\lambda_W = {lambda_w:g}$, $N_W = {n_wound:g}$, $N_C = {n_cells:g}$")
    ax.legend(handles=handles, fontsize="x-small")
    return ax


def meanfield_energy_figure(
    *, lambda_w_values: Sequence[float] = (0.0, 0.2), **kwargs: Any
) -> "Figure":
    r"""A figure of mean-field energy landscapes side by side, one per $\lambda_W$ (as Fig. 2).

    **Arguments:**

    - `lambda_w_values`: the $\lambda_W$ of each panel (default 0 and 0.2).
    - `**kwargs`: the keywords of [`vmjax.analysis.plot_meanfield_energy`][] but `ax` and
        `lambda_w` (`p0_values`, `x_range`, `resolution`, `negative`, `gamma`, `n_cells`,
        `n_wound`, `rho`, `rho_w`), for every panel.

    **Returns:**

    The matplotlib `Figure`.

    **Raises:**

    - `vmjax.ArgumentError`: for an empty `lambda_w_values` or a bad argument of a panel.
    """
    from matplotlib.figure import Figure

    lambda_w_values = [float(lam) for lam in lambda_w_values]
    if not lambda_w_values:
        raise ArgumentError("lambda_w_values", lambda_w_values, "must list at least one lambda_W")
    fig = Figure(figsize=(5.0 * len(lambda_w_values), 4.0), layout="constrained")
    axes = fig.subplots(1, len(lambda_w_values), squeeze=False)[0]
    for ax, lam in zip(axes, lambda_w_values, strict=True):
        plot_meanfield_energy(ax, lambda_w=lam, **kwargs)
    return fig
