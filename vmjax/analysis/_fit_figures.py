"""Fig. 6: the closure-threshold fit (6a) and the closure times against the excess tension (6b)."""

from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .._domains import DOMAINS
from .._plotting import colormap, new_axes, rc
from .._plotting import norm as value_norm
from ._common import (
    FIT_COLOUR,
    SYMBOL,
    THEORY_COLOUR,
    describe,
    draw_band,
    panel,
    theory_params,
)
from ._fits import ClosureTimeFit, ThresholdFit, fit_closure_times, fit_threshold_line
from ._thresholds import (
    DECIMALS,
    GROUP_BY,
    as_table,
    failed_mask,
    float_column,
    n_rows,
    outcome_column,
    theory_threshold,
    threshold_points,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes


_THRESHOLD_COLUMNS = {
    "p0",
    "tissue",
    "family",
    "is_mean",
    "lambda_lo",
    "lambda_hi",
    "lambda_clo",
    "sigma",
    "sem",
    "kind",
    "n_runs",
    "n_failed",
    "n_nonmonotone",
    "n_tissues",
}


def plot_threshold_fit(
    thresholds: Mapping[str, Any],
    fit: ThresholdFit | None = None,
    ax: "Axes | None" = None,
    theory: bool = True,
    *,
    n_sigma: float = 2.0,
    theory_kwargs: Mapping[str, Any] | None = None,
    network: str | None = None,
) -> "Axes":
    r"""Draw $\lambda_\mathrm{clo}$ against $p_0$ with the fitted line (the paper's Fig. 6a).

    The points fitted (the family means with several networks, else the per-tissue
    thresholds; see [`vmjax.analysis.closure_thresholds`][]) are black circles with
    $\pm\sigma$ error bars; with several networks the single networks' estimates are small
    grey dots, and a $p_0$ where only some networks are bracketed (`kind = "mixed"`) shows the
    mean of those as a hollow circle, not fitted. Thresholds known only as a bound are carets
    at the bound: "^" where no tested $\lambda_W$ closes (the threshold is above), "v" where
    all close (below). Then the line
    $A(B - p_0)$ with its $\pm$`n_sigma` band (grey) and the mean-field Eq. 10 (dashed green).

    **Arguments:**

    - `thresholds`: the output of `closure_thresholds` for one group and network family.
    - `fit`: the [`vmjax.analysis.ThresholdFit`][] to draw; `None` fits the points here (no
        line if fewer than two $p_0$ are bracketed).
    - `ax`: the matplotlib `Axes`; a new figure's if `None`.
    - `theory`: draw the mean-field threshold, with the group's $\gamma$ and $N_W$.
    - `n_sigma`: the band's half-width in standard errors (0 for none).
    - `theory_kwargs`: extra arguments of [`vmjax.analysis.theory_threshold`][].
    - `network`: how the title names the network (e.g. "hexagonal, 225 cells"); by default
        the family of the table's tissue names ("hex" reads "hexagonal"; the placeholder names
        `tissue-0, ...` of unnamed networks are left out).

    **Returns:**

    The `Axes`.

    **Raises:**

    - `ValueError`: for a malformed thresholds table or one with several groups.
    """
    th = as_table(thresholds, required=("p0", "lambda_clo", "sigma", "kind", "family"))
    group_cols = [k for k in th if k not in _THRESHOLD_COLUMNS]
    info = panel({**th, "tissue": th["family"]}, group_cols)
    is_mean = np.asarray(th.get("is_mean", np.zeros(n_rows(th), dtype=bool)), dtype=bool)
    main = is_mean if np.any(is_mean) else ~is_mean
    kind = th["kind"].astype(str)
    p0 = th["p0"].astype(np.float64)
    tp, tl, ts = threshold_points(th)
    if fit is None and np.unique(np.round(tp, DECIMALS)).size >= 2:
        fit = fit_threshold_line(tp, tl, ts)

    with rc():
        ax = new_axes(ax)
        _draw_threshold_points(ax, th, is_mean, main, kind, p0, (tp, tl, ts))
        span = np.ptp(p0) if p0.size > 1 else 0.1
        grid = np.linspace(p0.min() - 0.03 * span, p0.max() + 0.03 * span, 200)
        if fit is not None:
            if n_sigma > 0:
                lo, hi = fit.band(grid, n_sigma)
                draw_band(ax, grid, lo, hi, n_sigma)
            ax.plot(
                grid,
                fit(grid),
                color=FIT_COLOUR,
                lw=1.5,
                zorder=3,
                label=(
                    rf"fit $A(B - p_0)$: $A = {fit.A:.3f} \pm {fit.A_stderr:.3f}$,"
                    "\n"
                    rf"$B = {fit.B:.3f} \pm {fit.B_stderr:.3f}$,"
                    + (" " if fit.dof > 0 else "\n")
                    + _chi2_text(fit)
                ),
            )
        if theory:
            ax.plot(
                grid,
                theory_threshold(grid, **theory_params(info, theory_kwargs)),
                color=THEORY_COLOUR,
                lw=1.5,
                ls="--",
                zorder=3,
                label=r"mean field (Eq. 10)",
            )
        ax.set_xlim(grid[0], grid[-1])
        ax.set_xlabel(r"target shape index $p_0$")
        ax.set_ylabel(r"closure threshold $\lambda_\mathrm{clo}$")
        ax.set_title(describe(info, network))
        ax.legend(loc="upper right")
    return ax


def _chi2_text(fit: ThresholdFit) -> str:
    """The legend's goodness of fit: chi^2/dof, or why there is none (no degree of freedom)."""
    if fit.dof > 0:
        return rf"$\chi^2/\mathrm{{dof}} = {fit.chi2_per_dof:.2f}$"
    return rf"$\chi^2/\mathrm{{dof}}$ n/a ({fit.n_points} points, no degree of freedom)"


def _draw_threshold_points(ax, th, is_mean, main, kind, p0, points) -> None:
    """Fig. 6a's points: the fitted ones with error bars, single networks, mixed, bounds."""
    tp, tl, ts = points
    if np.any(is_mean):
        single = ~is_mean & (kind == "bracketed")
        ax.plot(
            p0[single],
            th["lambda_clo"][single],
            ".",
            color="0.6",
            ms=3,
            zorder=2,
            label="single networks",
        )
    ax.errorbar(
        tp,
        tl,
        yerr=ts,
        fmt="o",
        color="k",
        ms=4,
        capsize=2,
        elinewidth=0.9,
        zorder=4,
        label=("mean over networks" if np.any(is_mean) else "bracket midpoint") + r" $\pm\sigma$",
    )
    mixed = main & (kind == "mixed") & np.isfinite(th["lambda_clo"])
    if np.any(mixed):
        ax.plot(
            p0[mixed],
            th["lambda_clo"][mixed],
            "o",
            mfc="none",
            mec="k",
            ms=4,
            zorder=4,
            label="mean of the bracketed networks\nonly (others bounds; not fitted)",
        )
    bounds = (
        ("above", "lambda_lo", "^", "#b2182b", "bound: above (none closes)"),
        ("below", "lambda_hi", "v", "#2166ac", "bound: below (all close)"),
    )
    for which, column, marker, color, label in bounds:
        sel = main & (kind == which)
        if np.any(sel):
            ax.plot(p0[sel], th[column][sel], marker, color=color, ms=5, zorder=4, label=label)


def _row_thresholds(lambda_clo: Any, p0: np.ndarray, rows: np.ndarray, n: int) -> np.ndarray:
    """Each selected row's threshold from a ThresholdFit, a function of p0, a number or an
    array aligned with all `n` rows of the table."""
    if isinstance(lambda_clo, ThresholdFit):
        return lambda_clo(p0)
    if callable(lambda_clo):
        return np.broadcast_to(np.asarray(lambda_clo(p0), dtype=np.float64), p0.shape)
    lc = np.asarray(lambda_clo, dtype=np.float64)
    if lc.ndim == 0:
        return np.full(p0.shape, float(lc))
    if lc.shape != (n,):
        raise ValueError(
            f"an array `lambda_clo` must hold one threshold per table row ({n}), got {lc.shape}"
        )
    return lc[rows]


def plot_closure_times(
    table: Any,
    fit: ClosureTimeFit | None = None,
    ax: "Axes | None" = None,
    by: str = "p0",
    *,
    lambda_clo: ThresholdFit | Callable | float | np.ndarray | None = None,
    n_sigma: float = 2.0,
    theory: bool = True,
    theory_kwargs: Mapping[str, Any] | None = None,
    phi_w: float = 1.0,
    group_by: Sequence[str] = GROUP_BY,
    network: str | None = None,
) -> "Axes":
    r"""Draw closure times against $\lambda_W - \lambda_\mathrm{clo}$ on log axes (Fig. 6b).

    Each closed run is a point at $(\lambda_W - \lambda_\mathrm{clo}(p_0), t_\mathrm{closure})$
    coloured by `by`; the law $C\delta^{-D}$ of `fit` is the black line with its
    $\pm$`n_sigma` band. Runs that closed at or below their threshold
    ($\delta \leq 0$, possible near a fitted line) cannot be placed and are counted in a note.

    **Thresholds.** `lambda_clo` places the runs: a [`vmjax.analysis.ThresholdFit`][]
    (each run at its own $p_0$ on the line, the usual choice when several $p_0$ are pooled), a
    function of $p_0$, a number, or an array with one threshold per table row (e.g. each
    network's own line). `None` takes the fit's own `lambda_clo` (a fit of one $p_0$). The
    band is then `fit.band` (including the threshold's uncertainty) for the fit's own
    threshold, and `fit.band_excess` (conditional on the thresholds) otherwise.

    **Mean field.** With `theory`, dashed lines give the mean-field closure time
    (Eq. 7/8 integrated, `mean_field_closure_time`) at the smallest, middle and largest
    $p_0$ shown, with the group's $\gamma$, $N_W$, against $\lambda_W$ minus *its own*
    threshold $\max(\lambda_\mathrm{clo}, 0)$ (Eq. 10; above $p_{0,\mathrm{crit}}$ the mean-field
    wound closes for any $\lambda_W > 0$), so that both diverge at $\delta = 0$. The mean field
    diverges only logarithmically at its threshold (Eq. 12), not as a power. It is in units of
    $\tau_p = \phi_W \tau_\mu$ and converted with [`vmjax.theory.dimensional_time`][]; the shape
    factor $\phi_W$ is not known (`docs/model.md` section 5) and defaults to 1, so compare the
    shape, not the prefactor. It measures the time for $p_W$ to reach 0, the simulation the time for
    the area to fall below 1/64 of its start: the mean field is the later by a little.

    **Arguments:**

    - `table`: a sweep table (or an object with `.table`) holding one group; the closed,
        non-failed runs with a finite closure time are used.
    - `fit`: the [`vmjax.analysis.ClosureTimeFit`][]; `None` fits here (pooled, with the
        thresholds of `lambda_clo`, which must then be given).
    - `ax`: the matplotlib `Axes`; a new figure's if `None`.
    - `by`: the numeric column that colours the points (default "p0").
    - `lambda_clo`: the thresholds, as above.
    - `n_sigma`: the band's half-width in standard errors (0 for none).
    - `theory`: draw the mean-field curves.
    - `theory_kwargs`: extra arguments of the mean field (`n_cells`, `rho`, `rho_w`).
    - `phi_w`: the mean field's $\phi_W$, for $t = \tau \phi_W$ (Eq. 13).
    - `group_by`: the grouping columns.
    - `network`: how the title names the network (e.g. "hexagonal, 225 cells"); by default
        the family of the table's tissue names ("hex" reads "hexagonal"; the placeholder names
        `tissue-0, ...` of unnamed networks are left out).

    **Returns:**

    The `Axes`.

    **Raises:**

    - `ValueError`: for a bad table, several groups, no closed run, no threshold to use, or no
        run above its threshold.
    """
    tab = as_table(table, required=("p0", "lambda_w", "outcome", "closure_time"))
    t_close = np.asarray(tab["closure_time"], dtype=np.float64)
    closed = (outcome_column(tab) == "closed") & ~failed_mask(tab)
    closed &= np.isfinite(t_close) & (t_close > 0)
    rows = np.flatnonzero(closed)
    if rows.size == 0:
        raise ValueError("the table has no closed run with a finite closure time")
    info = panel({k: v[rows] for k, v in tab.items()}, group_by)
    p0 = float_column(tab, "p0")[rows]
    lam = float_column(tab, "lambda_w")[rows]
    t_close = t_close[rows]
    colour_col = float_column(tab, by)[rows]

    own = lambda_clo is None
    lc, delta, above, n_below = _excess(fit, lambda_clo, p0, lam, rows, n_rows(tab))
    if fit is None:
        fit = fit_closure_times(lam[above], t_close[above], lambda_clo=lc[above])

    with rc():
        ax = new_axes(ax)
        cmap = colormap()
        norm = value_norm(colour_col[above])
        scat = ax.scatter(
            delta[above],
            t_close[above],
            c=colour_col[above],
            cmap=cmap,
            norm=norm,
            s=16,
            edgecolors="0.2",
            linewidths=0.3,
            zorder=3,
            label="closed runs",
        )
        bar = ax.figure.colorbar(scat, ax=ax, pad=0.02, aspect=30)
        bar.set_label(SYMBOL.get(by, by))
        d_lo, d_hi = float(delta[above].min()), float(delta[above].max())
        grid = np.geomspace(d_lo / 1.5, d_hi * 1.5, 200)
        if own:
            line = fit(grid + fit.lambda_clo)
            band = fit.band(grid + fit.lambda_clo, n_sigma)
        else:
            line = fit.at_excess(grid)
            band = fit.band_excess(grid, n_sigma)
        if n_sigma > 0:
            draw_band(ax, grid, *band, n_sigma)
        ax.plot(
            grid,
            line,
            color=FIT_COLOUR,
            lw=1.5,
            zorder=4,
            label=(
                rf"fit $C\,\delta^{{-D}}$: $C = {fit.C:.3g} \pm {fit.C_stderr:.2g}$, "
                rf"$D = {fit.D:.3f} \pm {fit.D_stderr:.3f}$"
            ),
        )
        if theory:
            _draw_mean_field_times(ax, info, p0[above], grid, cmap, norm, by, theory_kwargs, phi_w)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlim(grid[0], grid[-1])
        # The scale is the data's: mean-field curves that diverge leave through the top.
        t_lo, t_hi = float(t_close[above].min()), float(t_close[above].max())
        ax.set_ylim(t_lo / 2.0, t_hi * 4.0)
        ax.set_xlabel(r"$\delta = \lambda_W - \lambda_\mathrm{clo}(p_0)$")
        ax.set_ylabel(r"closure time $t_\mathrm{closure}\ /\ \tau_\mu$")
        title = describe(info, network)
        if n_below:
            title += f"\n({n_below} closed run{'s' * (n_below > 1)} at $\\delta \\leq 0$ not shown)"
        ax.set_title(title)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncols=2, frameon=False)
    return ax


def _excess(fit, lambda_clo, p0, lam, rows, n: int):
    """Each closed run's threshold `lc`, excess `delta = lambda_W - lc`, which lie above."""
    if lambda_clo is None:
        if fit is None or not np.isfinite(fit.lambda_clo):
            raise ValueError(
                "pass `lambda_clo=` (e.g. the ThresholdFit) to place the runs: the closure-time "
                "fit has no single threshold of its own"
            )
        lc = np.full(p0.shape, fit.lambda_clo)
    else:
        lc = _row_thresholds(lambda_clo, p0, rows, n)
    delta = lam - lc
    if not np.all(np.isfinite(lc)):
        raise ValueError("`lambda_clo` gives NaN or inf for some closed runs")
    above = delta > 0
    n_below = int(np.sum(~above))
    if not np.any(above):
        raise ValueError("no closed run lies above its threshold lambda_clo")
    return lc, delta, above, n_below


# Composite Gauss-Legendre rule on [0, 1]: 1024 panels of 8 nodes (1e-8 of the ODE solve down to
# 1e-3 above the threshold, where 1 / F' peaks; 40 ms for a (3, 200) curve).
_PANELS, _NODES = 1024, 8


def mean_field_closure_time(p0, lambda_w, **kw) -> np.ndarray:
    r"""The mean-field closure time of Eq. 7/8 as the integral
    $\tau = \int_0^{p_W(0)} dp_W / F'(p_W)$ (the time for $dp_W/d\tau = -F'$ to bring $p_W$
    from $p_W(0)$ to 0), by composite Gauss-Legendre quadrature; `inf` where $F' \le 0$
    somewhere on $[0, p_W(0)]$ (the wound does not close).

    The same quantity as [`vmjax.theory.closure_time`][] (which integrates the ODE with
    diffrax; agreement to 1e-6 and better away from the threshold, where the integrand is
    smooth), at a fraction of the cost of tracing and compiling a solver: what a figure needs.
    `kw` are the mean field's `gamma`, `n_wound`, `n_cells`, `rho`, `rho_w`.
    """
    from .. import theory as mf

    p0, lam = np.broadcast_arrays(np.asarray(p0, dtype=float), np.asarray(lambda_w, dtype=float))
    x, w = np.polynomial.legendre.leggauss(_NODES)
    edges = np.linspace(0.0, 1.0, _PANELS + 1)
    half = 0.5 * np.diff(edges)
    nodes = ((edges[:-1] + half)[:, None] + half[:, None] * x[None]).ravel()
    weights = (half[:, None] * w[None]).ravel()
    p_init = float(mf.initial_wound_perimeter(**kw))
    nodes = nodes.reshape((1,) * p0.ndim + nodes.shape)  # explicit ranks
    fp = np.asarray(
        mf.free_energy_derivative(p_init * nodes, p0[..., None], lam[..., None], **kw),
        dtype=np.float64,
    )
    closes = np.all(fp > 0, axis=-1) & (lam > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = p_init * np.sum(weights / np.where(fp > 0, fp, 1.0), axis=-1)
    return np.where(closes, tau, np.inf)


def _draw_mean_field_times(ax, info, p0, grid, cmap, norm, by, theory_kwargs, phi_w):
    from .. import theory as mf

    params = theory_params(info, theory_kwargs)
    kw = {
        "gamma": params.get("gamma", DOMAINS["gamma"].default),
        "n_wound": params.get("n_wound", 1.0),
        **{k: params[k] for k in ("n_cells", "rho", "rho_w") if k in params},
    }
    values = np.unique(np.round(p0, DECIMALS))
    picks = values[np.unique([0, values.size // 2, values.size - 1])]
    # One (3, n) evaluation whatever the number of picks, so that it compiles once.
    rows = np.resize(picks, 3)
    lam = np.maximum(theory_threshold(rows, **kw), 0.0)[:, None] + grid[None, :]
    tau = mean_field_closure_time(rows[:, None], lam, **kw)
    label = rf"mean field, $\phi_W = {phi_w:g}$ ($p_0$ = {', '.join(f'{q:g}' for q in picks)})"
    for k, p in enumerate(picks):
        finite = np.isfinite(tau[k])
        if not np.any(finite):
            continue
        t = np.asarray(mf.dimensional_time(tau[k][finite], phi_w=phi_w), dtype=np.float64)
        ax.plot(
            grid[finite],
            t,
            color=cmap(norm(p)) if by == "p0" else "0.3",
            lw=1.3,
            ls="--",
            zorder=2,
            label=label,
        )
        label = None
