"""Fig. 4: the simulated regime diagram in the (p0, lambda_W) plane."""

import warnings
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .._plotting import new_axes, rc
from ._common import (
    FIT_COLOUR,
    OUTCOME_STYLES,
    THEORY_COLOUR,
    describe,
    draw_band,
    outcome_handle,
    panel,
    theory_params,
)
from ._fits import ThresholdFit, fit_threshold_line
from ._thresholds import (
    DECIMALS,
    GROUP_BY,
    as_table,
    closure_thresholds,
    failed_mask,
    float_column,
    key_value,
    n_rows,
    outcome_column,
    theory_threshold,
    threshold_points,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes


def plot_sweep_diagram(
    table: Any,
    ax: "Axes | None" = None,
    fit: bool | ThresholdFit = True,
    theory: bool = True,
    *,
    group_by: Sequence[str] = GROUP_BY,
    n_sigma: float = 2.0,
    theory_kwargs: Mapping[str, Any] | None = None,
    legend: bool = True,
    network: str | None = None,
) -> "Axes":
    r"""Draw the simulated regime diagram in the $(p_0, \lambda_W)$ plane (the paper's Fig. 4).

    (The mean field's diagram, Fig. 3, is [`vmjax.analysis.plot_meanfield_regimes`][].)

    One marker per grid point. With one network per point (the hexagonal tissue) it shows the
    run's outcome: closed (filled blue circle), partial (orange triangle), open (hollow red
    square), failed (grey x). With several networks per point (irregular tissues) the marker's
    **fill colour is the fraction of networks that closed** (the failed ones left out; a
    colour bar, red = none to blue = all) and its **shape is the majority outcome** (a tie
    counts as partial); a point where every run failed is a grey x. Over the markers:
    the threshold line fitted to [`vmjax.analysis.closure_thresholds`][] with its
    $\pm$`n_sigma` band (solid black, grey band), and the mean-field $\lambda_\mathrm{clo}$ of
    Eq. 10 (dashed green, [`vmjax.analysis.theory_threshold`][] with the table's $\gamma$ and
    $N_W$).

    **Arguments:**

    - `table`: a sweep table (or an object with `.table`) holding one group: one
        (gamma, wound_cells, t1) and one network family; see [`vmjax.analysis.select`][].
    - `ax`: the matplotlib `Axes`; a new figure's if `None`.
    - `fit`: draw the fitted threshold line (`True`: fit it here, skipped silently when fewer
        than two $p_0$ have a bracketed threshold), or a [`vmjax.analysis.ThresholdFit`][] to
        draw, or `False`.
    - `theory`: draw the mean-field threshold.
    - `group_by`: the grouping columns (as for `closure_thresholds`).
    - `n_sigma`: the width of the fit's band, in standard errors (0 for none).
    - `theory_kwargs`: extra arguments of `theory_threshold` (e.g. `rho=` of irregular
        networks, whose $p_{0,\mathrm{crit}}$ is not the hexagon's).
    - `legend`: draw the legend (below the axes).
    - `network`: how the title names the network (e.g. "hexagonal, 225 cells"); by default
        the family of the table's tissue names ("hex" reads "hexagonal"; the placeholder names
        `tissue-0, ...` of unnamed networks are left out).

    **Returns:**

    The `Axes` (its figure is `ax.figure`).

    **Raises:**

    - `ValueError`: for a bad table or one that holds several groups.
    """
    tab = as_table(table, required=("p0", "lambda_w", "outcome", "tissue"))
    info = panel(tab, group_by)
    p0, lam = float_column(tab, "p0"), float_column(tab, "lambda_w")
    pts = regime_points(tab)
    multi = int(pts["n_runs"].max()) > 1

    with rc():
        ax = new_axes(ax)
        handles = []
        if not multi:
            for name, style in OUTCOME_STYLES.items():
                sel = pts["majority"] == name
                if not np.any(sel):
                    continue
                kw = dict(marker=style["marker"], s=26, zorder=3, linewidths=1.0)
                if name == "failed":
                    kw.update(c=style["color"])
                elif style["filled"]:
                    kw.update(c=style["color"], edgecolors="0.15", linewidths=0.4)
                else:
                    kw.update(facecolors="none", edgecolors=style["color"])
                ax.scatter(pts["p0"][sel], pts["lambda_w"][sel], **kw)
                handles.append(outcome_handle(name))
        else:
            _draw_fractions(ax, pts, handles)

        p_vals, l_vals = np.unique(p0), np.unique(lam)
        dp = float(np.min(np.diff(p_vals))) if p_vals.size > 1 else 0.05
        dl = float(np.min(np.diff(l_vals))) if l_vals.size > 1 else 0.05
        xlim = (p_vals[0] - 0.7 * dp, p_vals[-1] + 0.7 * dp)
        ylim = (l_vals[0] - 0.7 * dl, l_vals[-1] + 0.7 * dl)
        grid = np.linspace(*xlim, 200)

        line = fit if isinstance(fit, ThresholdFit) else None
        if fit is True:
            tp, tl, ts = threshold_points(closure_thresholds(tab, group_by=group_by))
            if np.unique(np.round(tp, DECIMALS)).size >= 2:
                line = fit_threshold_line(tp, tl, ts)
        if line is not None:
            if n_sigma > 0:
                lo, hi = line.band(grid, n_sigma)
                draw_band(ax, grid, lo, hi, None)
            (h,) = ax.plot(
                grid,
                line(grid),
                color=FIT_COLOUR,
                lw=1.6,
                zorder=4,
                label=rf"fit $A(B - p_0)$: $A = {line.A:.2f}$, $B = {line.B:.3f}$",
            )
            handles.append(h)
        if theory:
            (h,) = ax.plot(
                grid,
                theory_threshold(grid, **theory_params(info, theory_kwargs)),
                color=THEORY_COLOUR,
                lw=1.6,
                ls="--",
                zorder=4,
                label="mean field (Eq. 10)",
            )
            handles.append(h)
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_xlabel(r"target shape index $p_0$")
        ax.set_ylabel(r"wound tension $\lambda_W$")
        ax.set_title(describe(info, network))
        if legend and handles:
            ax.legend(
                handles=handles,
                loc="upper center",
                bbox_to_anchor=(0.5, -0.16),
                ncols=3 if len(handles) > 4 and not multi else 2,
                frameon=False,
                handletextpad=0.4,
                columnspacing=1.2,
            )
    return ax


def plot_regime_diagram(*args: Any, **kwargs: Any) -> "Axes":
    """Deprecated: the old name of [`vmjax.analysis.plot_sweep_diagram`][] (it took the name of
    the mean field's diagram, now `plot_meanfield_regimes`)."""
    warnings.warn(
        "vmjax.analysis.plot_regime_diagram is deprecated: use vmjax.analysis.plot_sweep_diagram",
        DeprecationWarning,
        stacklevel=2,
    )
    return plot_sweep_diagram(*args, **kwargs)


def regime_points(table: Any) -> dict[str, np.ndarray]:
    r"""The outcomes of a table aggregated per grid point $(p_0, \lambda_W)$ (for Fig. 4).

    **Returns:** a dict of arrays, one entry per grid point in order of first appearance:
    `p0`, `lambda_w`, `n_runs`, `n_failed`, `fraction_closed` (of the runs that did not fail;
    NaN where all failed) and `majority`, the most frequent of closed, partial and open among
    the runs that did not fail (a tie counts as partial; "failed" where all failed).
    """
    tab = as_table(table, required=("p0", "lambda_w", "outcome"))
    p0, lam = float_column(tab, "p0"), float_column(tab, "lambda_w")
    outcome = outcome_column(tab)
    failed = failed_mask(tab)
    points: dict[tuple, list[int]] = {}
    for i in range(n_rows(tab)):
        points.setdefault((key_value(p0[i]), key_value(lam[i])), []).append(i)
    xs, ys, n_runs, n_failed, frac, major = [], [], [], [], [], []
    for (x, y), idx in points.items():
        idx = np.asarray(idx)
        ok = idx[~failed[idx]]
        xs.append(x)
        ys.append(y)
        n_runs.append(idx.size)
        n_failed.append(idx.size - ok.size)
        if ok.size == 0:
            frac.append(np.nan)
            major.append("failed")
            continue
        counts = {n: int(np.sum(outcome[ok] == n)) for n in ("closed", "partial", "open")}
        top = max(counts.values())
        winners = [n for n, c in counts.items() if c == top]
        frac.append(counts["closed"] / ok.size)
        major.append(winners[0] if len(winners) == 1 else "partial")
    return dict(
        p0=np.array(xs, dtype=np.float64),
        lambda_w=np.array(ys, dtype=np.float64),
        n_runs=np.array(n_runs, dtype=np.int64),
        n_failed=np.array(n_failed, dtype=np.int64),
        fraction_closed=np.array(frac, dtype=np.float64),
        majority=np.array(major),
    )


def _draw_fractions(ax, pts: dict, handles: list) -> None:
    """Several networks per point: fill colour the fraction closed, shape the majority."""
    from matplotlib import colormaps

    xs, ys, frac, major = pts["p0"], pts["lambda_w"], pts["fraction_closed"], pts["majority"]
    cmap, scat = colormaps["RdYlBu"], None
    for name in ("closed", "partial", "open"):
        sel = major == name
        if np.any(sel):
            scat = ax.scatter(
                xs[sel],
                ys[sel],
                c=frac[sel],
                cmap=cmap,
                vmin=0.0,
                vmax=1.0,
                marker=OUTCOME_STYLES[name]["marker"],
                s=30,
                edgecolors="0.15",
                linewidths=0.5,
                zorder=3,
            )
            handles.append(outcome_handle(name, colour="0.85"))
            handles[-1].set_label(f"majority {name}")
    sel = major == "failed"
    if np.any(sel):
        ax.scatter(xs[sel], ys[sel], c="0.55", marker="x", s=26, zorder=3)
        handles.append(outcome_handle("failed"))
        handles[-1].set_label("all failed")
    if scat is None:  # every point failed: still show the scale
        from matplotlib.cm import ScalarMappable
        from matplotlib.colors import Normalize

        scat = ScalarMappable(Normalize(0.0, 1.0), cmap)
    bar = ax.figure.colorbar(scat, ax=ax, pad=0.02, aspect=30)
    bar.set_label("fraction of networks closed")
