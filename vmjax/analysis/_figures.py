"""Figures of a parameter sweep: the paper's Figs. 4 (regimes), 5 (perimeter traces) and 6 (fits).

Host code drawing with matplotlib's object-oriented API (no pyplot: no global state, no display
backend, safe under Agg and in threads). matplotlib is imported lazily, so importing
`vmjax.analysis` does not pay for it. Each `plot_*` draws on a given `Axes` or on a new figure's
and returns the `Axes`; `sweep_figures` writes all four to PNG files.
"""

import re
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import equinox as eqx
import numpy as np

from ._fits import ClosureTimeFit, ThresholdFit, fit_closure_times, fit_threshold_line
from ._thresholds import (
    _DECIMALS,
    GROUP_BY,
    as_table,
    closure_thresholds,
    failed_mask,
    family,
    float_column,
    group_keys,
    key_value,
    n_rows,
    outcome_column,
    theory_threshold,
    threshold_points,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes

#: Marker and colour of each outcome: distinct in shape as well as colour, so that they survive
#: greyscale printing (open is hollow, closed filled).
OUTCOME_STYLES: dict[str, dict[str, Any]] = {
    "closed": dict(marker="o", color="#2166ac", filled=True),
    "partial": dict(marker="^", color="#e08214", filled=True),
    "open": dict(marker="s", color="#b2182b", filled=False),
    "failed": dict(marker="x", color="0.55", filled=True),
}

# Sizes for a figure printed about 8-9 cm wide.
_RC = {
    "font.size": 10,
    "axes.labelsize": 11,
    "axes.titlesize": 10,
    "legend.fontsize": 8,
    "legend.framealpha": 0.9,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
}
_FIGSIZE = (5.4, 4.0)
_FIT_COLOUR = "k"
_THEORY_COLOUR = "#1b7837"
_BAND_COLOUR = "0.6"


def _rc():
    import matplotlib as mpl

    return mpl.rc_context(_RC)


def _new_axes(ax: "Axes | None", figsize=_FIGSIZE) -> "Axes":
    if ax is not None:
        return ax
    from matplotlib.figure import Figure

    return Figure(figsize=figsize, layout="constrained").add_subplot()


def _colormap():
    # viridis without its lightest end, which vanishes on white paper.
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap

    return ListedColormap(colormaps["viridis"](np.linspace(0.0, 0.85, 256)))


def _norm(values: np.ndarray):
    from matplotlib.colors import Normalize

    lo, hi = float(np.min(values)), float(np.max(values))
    if lo == hi:
        lo, hi = lo - 0.5, hi + 0.5
    return Normalize(lo, hi)


_SYMBOL = {
    "p0": r"$p_0$",
    "lambda_w": r"$\lambda_W$",
    "gamma": r"$\gamma$",
    "wound_cells": r"$N_W$",
}


def _panel(tab: Mapping[str, np.ndarray], group_by: Sequence[str]) -> dict[str, Any]:
    """The single group (and network family) of a table's rows, or a ValueError naming them."""
    present = [g for g in group_by if g in tab]
    keys = group_keys(tab, present)
    fams = [family(str(t)) for t in tab["tissue"]] if "tissue" in tab else ["" for _ in keys]
    panels = sorted({(*k, f) for k, f in zip(keys, fams, strict=True)}, key=str)
    if len(panels) > 1:
        names = [*present, "family"]
        shown = [dict(zip(names, p, strict=True)) for p in panels[:6]]
        hint = ", ".join(f"{n}=..." for n in present[:2]) or "tissue=..."
        raise ValueError(
            f"the table holds {len(panels)} groups ({shown}{' ...' if len(panels) > 6 else ''}); "
            f"one figure shows one: select it with `vmjax.analysis.select(table, {hint})`"
        )
    info = dict(zip(present, panels[0][:-1], strict=True))
    info["family"] = panels[0][-1]
    return info


def _describe(info: Mapping[str, Any]) -> str:
    parts = []
    if info.get("family"):
        parts.append(str(info["family"]))
    if "wound_cells" in info:
        parts.append(rf"$N_W = {info['wound_cells']:g}$")
    if "gamma" in info:
        parts.append(rf"$\gamma = {info['gamma']:g}$")
    if "t1" in info:
        parts.append("T1 on" if bool(info["t1"]) else "T1 off")
    for k, v in info.items():
        if k not in ("family", "wound_cells", "gamma", "t1"):
            parts.append(f"{k} = {v}")
    return ", ".join(parts)


def _theory_params(info: Mapping[str, Any], theory_kwargs: Mapping[str, Any] | None) -> dict:
    params: dict[str, Any] = {}
    if "gamma" in info:
        params["gamma"] = float(info["gamma"])
    if "wound_cells" in info:
        params["n_wound"] = float(info["wound_cells"])
    params.update(theory_kwargs or {})
    return params


def _outcome_handle(name: str, *, size: float = 6.0, colour: str | None = None):
    from matplotlib.lines import Line2D

    style = OUTCOME_STYLES[name]
    c = colour or style["color"]
    return Line2D(
        [],
        [],
        ls="none",
        marker=style["marker"],
        ms=size,
        mec="0.15" if colour else c,
        mfc=(c if style["filled"] else "none") if name != "failed" else c,
        mew=1.0,
        color=c,
        label=name,
    )


# ----------------------------------------------------------------------------------------------
# Fig. 4: the regime diagram.
# ----------------------------------------------------------------------------------------------


def plot_regime_diagram(
    table: Any,
    ax: "Axes | None" = None,
    fit: bool | ThresholdFit = True,
    theory: bool = True,
    *,
    group_by: Sequence[str] = GROUP_BY,
    n_sigma: float = 2.0,
    theory_kwargs: Mapping[str, Any] | None = None,
    legend: bool = True,
) -> "Axes":
    r"""Draw the simulated regime diagram in the $(p_0, \lambda_W)$ plane (the paper's Fig. 4).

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

    **Returns:**

    The `Axes` (its figure is `ax.figure`).

    **Raises:**

    - `ValueError`: for a bad table or one that holds several groups.
    """
    tab = as_table(table, required=("p0", "lambda_w", "outcome", "tissue"))
    info = _panel(tab, group_by)
    p0, lam = float_column(tab, "p0"), float_column(tab, "lambda_w")
    outcome = outcome_column(tab)
    failed = failed_mask(tab)
    points: dict[tuple, list[int]] = {}
    for i in range(n_rows(tab)):
        points.setdefault((key_value(p0[i]), key_value(lam[i])), []).append(i)
    multi = max(len(v) for v in points.values()) > 1

    with _rc():
        ax = _new_axes(ax)
        handles = []
        if not multi:
            for name, style in OUTCOME_STYLES.items():
                sel = (outcome == name) & ~failed if name != "failed" else failed
                if not np.any(sel):
                    continue
                kw = dict(marker=style["marker"], s=26, zorder=3, linewidths=1.0)
                if name == "failed":
                    kw.update(c=style["color"])
                elif style["filled"]:
                    kw.update(c=style["color"], edgecolors="0.15", linewidths=0.4)
                else:
                    kw.update(facecolors="none", edgecolors=style["color"])
                ax.scatter(p0[sel], lam[sel], **kw)
                handles.append(_outcome_handle(name))
        else:
            xs, ys, frac, major, all_failed = [], [], [], [], []
            for (x, y), idx in points.items():
                idx = np.asarray(idx)
                ok = idx[~failed[idx]]
                xs.append(x)
                ys.append(y)
                if ok.size == 0:
                    all_failed.append(True)
                    frac.append(np.nan)
                    major.append("failed")
                    continue
                counts = {n: int(np.sum(outcome[ok] == n)) for n in ("closed", "partial", "open")}
                top = max(counts.values())
                winners = [n for n, c in counts.items() if c == top]
                all_failed.append(False)
                frac.append(counts["closed"] / ok.size)
                major.append(winners[0] if len(winners) == 1 else "partial")
            xs, ys, frac = np.array(xs), np.array(ys), np.array(frac)
            major = np.array(major)
            from matplotlib import colormaps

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
                    handles.append(_outcome_handle(name, colour="0.85"))
                    handles[-1].set_label(f"majority {name}")
            sel = major == "failed"
            if np.any(sel):
                ax.scatter(xs[sel], ys[sel], c="0.55", marker="x", s=26, zorder=3)
                handles.append(_outcome_handle("failed"))
                handles[-1].set_label("all failed")
            if scat is None:  # every point failed: still show the scale
                from matplotlib.cm import ScalarMappable
                from matplotlib.colors import Normalize

                scat = ScalarMappable(Normalize(0.0, 1.0), cmap)
            bar = ax.figure.colorbar(scat, ax=ax, pad=0.02, aspect=30)
            bar.set_label("fraction of networks closed")

        p_vals, l_vals = np.unique(p0), np.unique(lam)
        dp = float(np.min(np.diff(p_vals))) if p_vals.size > 1 else 0.05
        dl = float(np.min(np.diff(l_vals))) if l_vals.size > 1 else 0.05
        xlim = (p_vals[0] - 0.7 * dp, p_vals[-1] + 0.7 * dp)
        ylim = (l_vals[0] - 0.7 * dl, l_vals[-1] + 0.7 * dl)
        grid = np.linspace(*xlim, 200)

        line = fit if isinstance(fit, ThresholdFit) else None
        if fit is True:
            tp, tl, ts = threshold_points(closure_thresholds(tab, group_by=group_by))
            if np.unique(np.round(tp, _DECIMALS)).size >= 2:
                line = fit_threshold_line(tp, tl, ts)
        if line is not None:
            if n_sigma > 0:
                lo, hi = line.band(grid, n_sigma)
                ax.fill_between(grid, lo, hi, color=_BAND_COLOUR, alpha=0.35, lw=0, zorder=1)
            (h,) = ax.plot(
                grid,
                line(grid),
                color=_FIT_COLOUR,
                lw=1.6,
                zorder=4,
                label=rf"fit $A(B - p_0)$: $A = {line.A:.2f}$, $B = {line.B:.3f}$",
            )
            handles.append(h)
        if theory:
            (h,) = ax.plot(
                grid,
                theory_threshold(grid, **_theory_params(info, theory_kwargs)),
                color=_THEORY_COLOUR,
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
        ax.set_title(_describe(info))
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


# ----------------------------------------------------------------------------------------------
# Fig. 5: perimeter traces.
# ----------------------------------------------------------------------------------------------


def _match(values: np.ndarray, wanted: Any, name: str) -> np.ndarray:
    """Rows whose value is one of `wanted` (tolerant to grid round-off); raise if one is absent."""
    wanted = np.atleast_1d(np.asarray(wanted, dtype=np.float64))
    present = np.unique(values)
    keep = np.zeros(values.shape, dtype=bool)
    for w in wanted:
        hit = np.isclose(values, w, rtol=1e-9, atol=1e-9)
        if not np.any(hit):
            raise ValueError(f"`{name}={w:g}` is not in the table; it holds {present.tolist()}")
        keep |= hit
    return keep


def plot_perimeter_traces(
    t: Any,
    perimeter: Any = None,
    table: Any = None,
    ax: "Axes | None" = None,
    normalise: bool = True,
    by: str = "p0",
    *,
    lambda_w: float | Sequence[float] | None = None,
    p0: float | Sequence[float] | None = None,
    group_by: Sequence[str] = GROUP_BY,
) -> "Axes":
    r"""Draw wound perimeter traces $p_W(t)/p_W(0)$ against $t$ (the paper's Fig. 5).

    One colour per value of `by` ($p_0$ by default; a colour bar gives the scale). With
    several networks at a value, each network is a thin line and their mean a thick one;
    with one (the hexagonal tissue), one line of medium width.

    **Selection.** The other coordinate must be a single value: with `by="p0"`, `lambda_w`
    picks the $\lambda_W$ (by default the table's only one; if it holds several, a
    `ValueError` lists them, since traces at different tensions in one panel would be
    misread as a $p_0$ effect). `p0` then optionally picks a subset of the $p_0$ to show (a
    number or a list; default all). With `by="lambda_w"` the roles swap. Values match to
    $10^{-9}$.

    **Ends of runs.** A run stops when it closes or opens, and its trace is NaN after that. A
    closed run's line drops to 0 at the next sample (the wound is gone) and ends; in the mean
    it counts as 0 from then on. An opened run's line simply ends, and the mean stops there
    too (it is drawn only while every network at that value has data or has closed), since a
    mean over the networks still running would be biased towards those that have not opened.
    Failed runs are left out.

    **Arguments:**

    - `t`: the common time grid, shape `(T,)`, in units of $\tau_\mu$; or a `SweepResult`-like
        object with `.t`, `.perimeter` and `.table` (then leave `perimeter` and `table` out).
    - `perimeter`: the wound perimeters, shape `(N, T)`, rows aligned with the table.
    - `table`: the sweep table (or an object with `.table`), `N` rows, one group.
    - `ax`: the matplotlib `Axes`; a new figure's if `None`.
    - `normalise`: divide each trace by its first value $p_W(0)$ (default; if that is not
        finite and positive, by the table's `perimeter_0`).
    - `by`: the coordinate that sets the colour, "p0" or "lambda_w".
    - `lambda_w`, `p0`: the selectors described above.
    - `group_by`: the grouping columns (the rows shown must share one group).

    **Returns:**

    The `Axes`.

    **Raises:**

    - `ValueError`: for shapes that do not match, a bad `by`, a selector value absent from the
        table, an ambiguous fixed coordinate, several groups, or no run left to draw.
    """
    if perimeter is None and table is None:
        result = t
        try:
            t, perimeter, table = result.t, result.perimeter, result.table
        except AttributeError as e:
            raise ValueError(
                "pass `t, perimeter, table`, or one object with `.t`, `.perimeter`, `.table`"
            ) from e
    if perimeter is None or table is None:
        raise ValueError("pass both `perimeter` and `table` (or one SweepResult-like object)")
    tab = as_table(table, required=("p0", "lambda_w", "outcome"))
    t = np.asarray(t, dtype=np.float64)
    perim = np.asarray(perimeter, dtype=np.float64)
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise ValueError(f"`t` must be a finite 1-D time grid, got shape {t.shape}")
    if perim.shape != (n_rows(tab), t.size):
        raise ValueError(
            f"`perimeter` must have shape (runs, times) = ({n_rows(tab)}, {t.size}), "
            f"got {perim.shape}"
        )
    if by not in ("p0", "lambda_w"):
        raise ValueError(f'`by` must be "p0" or "lambda_w", got {by!r}')
    other = "lambda_w" if by == "p0" else "p0"
    chosen = {"p0": p0, "lambda_w": lambda_w}
    colour_col, other_col = float_column(tab, by), float_column(tab, other)
    valid = ~failed_mask(tab)
    fixed = chosen[other]
    if fixed is None:
        present = np.unique(np.round(other_col[valid], _DECIMALS))
        if present.size != 1:
            raise ValueError(
                f"the table holds several {other} values {present.tolist()}: choose one with "
                f"`{other}=` (traces are drawn at one {other}, coloured by {by})"
            )
        fixed = float(present[0])
    elif np.ndim(fixed) != 0:
        raise ValueError(f"`{other}` must be one number when colouring by {by!r}, got {fixed!r}")
    keep = valid & _match(other_col, fixed, other)
    if chosen[by] is not None:
        keep &= _match(colour_col, chosen[by], by)
    rows = np.flatnonzero(keep)
    if rows.size == 0:
        raise ValueError(f"no valid run at {other} = {fixed:g} to draw")
    info = _panel({k: v[rows] for k, v in tab.items()}, group_by)

    traces = perim[rows].copy()
    outcome = outcome_column(tab)[rows]
    # Closed runs: the wound is gone after the last sample. `lines` drop to 0 at the next sample
    # and end; `zeroed` stays at 0, for the mean.
    lines, zeroed = traces.copy(), traces.copy()
    for k in np.flatnonzero(outcome == "closed"):
        finite = np.flatnonzero(np.isfinite(traces[k]))
        if finite.size and finite[-1] + 1 < t.size:
            lines[k, finite[-1] + 1] = 0.0
            zeroed[k, finite[-1] + 1 :] = 0.0
    if normalise:
        first = traces[:, 0].copy()
        if "perimeter_0" in tab:
            p_init = np.asarray(tab["perimeter_0"], dtype=np.float64)[rows]
            first = np.where(np.isfinite(first) & (first > 0), first, p_init)
        if not np.all(np.isfinite(first) & (first > 0)):
            raise ValueError("cannot normalise: a run has no finite, positive initial perimeter")
        lines, zeroed = lines / first[:, None], zeroed / first[:, None]

    with _rc():
        ax = _new_axes(ax)
        cmap = _colormap()
        values = np.unique(np.round(colour_col[rows], _DECIMALS))
        norm = _norm(values)
        several = False
        for v in values:
            at = np.isclose(colour_col[rows], v, rtol=0, atol=10.0**-_DECIMALS)
            colour = cmap(norm(v))
            if np.sum(at) == 1:
                ax.plot(t, lines[at][0], color=colour, lw=1.6)
                continue
            several = True
            for y in lines[at]:
                ax.plot(t, y, color=colour, lw=0.6, alpha=0.45)
            # NaN from the first time a network's run has stopped open: a mean over the
            # survivors would be biased towards the networks that have not opened yet.
            ax.plot(t, np.mean(zeroed[at], axis=0), color=colour, lw=2.4)
        from matplotlib.cm import ScalarMappable

        bar = ax.figure.colorbar(ScalarMappable(norm, cmap), ax=ax, pad=0.02, aspect=30)
        bar.set_label(_SYMBOL.get(by, by))
        if values.size <= 12:
            bar.set_ticks(values)
            bar.set_ticklabels([f"{v:g}" for v in values])
        if normalise:
            ax.axhline(1.0, color="0.5", lw=0.8, ls=":")
        if several:
            from matplotlib.lines import Line2D

            ax.legend(
                handles=[
                    Line2D([], [], color="0.3", lw=0.6, alpha=0.6, label="single network"),
                    Line2D([], [], color="0.3", lw=2.4, label="mean over networks"),
                ],
                loc="best",
            )
        ax.set_xlim(t[0], t[-1])
        ax.set_ylim(bottom=-0.02 * ax.get_ylim()[1])
        ax.set_xlabel(r"time $t\ /\ \tau_\mu$")
        ax.set_ylabel(
            r"wound perimeter $p_W(t)\,/\,p_W(0)$" if normalise else r"$p_W(t)\ /\ \sqrt{A_0}$"
        )
        ax.set_title(f"{_describe(info)}, {_SYMBOL[other]} = {fixed:g}")
    return ax


# ----------------------------------------------------------------------------------------------
# Fig. 6: the fits.
# ----------------------------------------------------------------------------------------------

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

    **Returns:**

    The `Axes`.

    **Raises:**

    - `ValueError`: for a malformed thresholds table or one with several groups.
    """
    th = as_table(thresholds, required=("p0", "lambda_clo", "sigma", "kind", "family"))
    group_cols = [k for k in th if k not in _THRESHOLD_COLUMNS]
    info = _panel({**th, "tissue": th["family"]}, group_cols)
    is_mean = np.asarray(th.get("is_mean", np.zeros(n_rows(th), dtype=bool)), dtype=bool)
    main = is_mean if np.any(is_mean) else ~is_mean
    kind = th["kind"].astype(str)
    p0 = th["p0"].astype(np.float64)
    tp, tl, ts = threshold_points(th)
    if fit is None and np.unique(np.round(tp, _DECIMALS)).size >= 2:
        fit = fit_threshold_line(tp, tl, ts)

    with _rc():
        ax = _new_axes(ax)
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
            label=("mean over networks" if np.any(is_mean) else "bracket midpoint")
            + r" $\pm\sigma$",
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
        span = np.ptp(p0) if p0.size > 1 else 0.1
        grid = np.linspace(p0.min() - 0.03 * span, p0.max() + 0.03 * span, 200)
        if fit is not None:
            if n_sigma > 0:
                lo, hi = fit.band(grid, n_sigma)
                ax.fill_between(
                    grid,
                    lo,
                    hi,
                    color=_BAND_COLOUR,
                    alpha=0.35,
                    lw=0,
                    zorder=1,
                    label=rf"$\pm{n_sigma:g}\sigma$ band",
                )
            ax.plot(
                grid,
                fit(grid),
                color=_FIT_COLOUR,
                lw=1.5,
                zorder=3,
                label=(
                    rf"fit $A(B - p_0)$: $A = {fit.A:.3f} \pm {fit.A_stderr:.3f}$,"
                    "\n"
                    rf"$B = {fit.B:.3f} \pm {fit.B_stderr:.3f}$, "
                    rf"$\chi^2/\mathrm{{dof}} = {fit.chi2 / max(fit.dof, 1):.2f}$"
                ),
            )
        if theory:
            ax.plot(
                grid,
                theory_threshold(grid, **_theory_params(info, theory_kwargs)),
                color=_THEORY_COLOUR,
                lw=1.5,
                ls="--",
                zorder=3,
                label=r"mean field (Eq. 10)",
            )
        ax.set_xlim(grid[0], grid[-1])
        ax.set_xlabel(r"target shape index $p_0$")
        ax.set_ylabel(r"closure threshold $\lambda_\mathrm{clo}$")
        ax.set_title(_describe(info))
        ax.legend(loc="upper right")
    return ax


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
    ([`vmjax.theory.closure_time`][], integrated Eq. 7/8) at the smallest, middle and largest
    $p_0$ shown, with the group's $\gamma$, $N_W$, against $\lambda_W$ minus *its own*
    threshold $\max(\lambda_\mathrm{clo}, 0)$ (Eq. 10; above $p_{0,\mathrm{crit}}$ the mean-field
    wound closes for any $\lambda_W > 0$), so that both diverge at $\delta = 0$. The mean field
    diverges only logarithmically at its threshold (Eq. 12), not as a power. It is in units of
    $\tau_p = \phi_W \tau_\mu$ and converted with [`vmjax.theory.dimensional_time`][]; the shape
    factor $\phi_W$ is not known (MODEL.md section 5) and defaults to 1, so compare the shape,
    not the prefactor. It measures the time for $p_W$ to reach 0, the simulation the time for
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
    info = _panel({k: v[rows] for k, v in tab.items()}, group_by)
    p0 = float_column(tab, "p0")[rows]
    lam = float_column(tab, "lambda_w")[rows]
    t_close = t_close[rows]
    colour_col = float_column(tab, by)[rows]

    own = lambda_clo is None
    if own:
        if fit is None or not np.isfinite(fit.lambda_clo):
            raise ValueError(
                "pass `lambda_clo=` (e.g. the ThresholdFit) to place the runs: the closure-time "
                "fit has no single threshold of its own"
            )
        lc = np.full(p0.shape, fit.lambda_clo)
    else:
        lc = _row_thresholds(lambda_clo, p0, rows, n_rows(tab))
    delta = lam - lc
    if not np.all(np.isfinite(lc)):
        raise ValueError("`lambda_clo` gives NaN or inf for some closed runs")
    above = delta > 0
    n_below = int(np.sum(~above))
    if not np.any(above):
        raise ValueError("no closed run lies above its threshold lambda_clo")
    if fit is None:
        fit = fit_closure_times(lam[above], t_close[above], lambda_clo=lc[above])

    with _rc():
        ax = _new_axes(ax)
        cmap = _colormap()
        norm = _norm(colour_col[above])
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
        bar.set_label(_SYMBOL.get(by, by))
        d_lo, d_hi = float(delta[above].min()), float(delta[above].max())
        grid = np.geomspace(d_lo / 1.5, d_hi * 1.5, 200)
        if own:
            line = fit(grid + fit.lambda_clo)
            band = fit.band(grid + fit.lambda_clo, n_sigma)
        else:
            line = fit.at_excess(grid)
            band = fit.band_excess(grid, n_sigma)
        if n_sigma > 0:
            ax.fill_between(
                grid,
                *band,
                color=_BAND_COLOUR,
                alpha=0.35,
                lw=0,
                zorder=1,
                label=rf"$\pm{n_sigma:g}\sigma$ band",
            )
        ax.plot(
            grid,
            line,
            color=_FIT_COLOUR,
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
        title = _describe(info)
        if n_below:
            title += f"\n({n_below} closed run{'s' * (n_below > 1)} at $\\delta \\leq 0$ not shown)"
        ax.set_title(title)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncols=2, frameon=False)
    return ax


def _draw_mean_field_times(ax, info, p0, grid, cmap, norm, by, theory_kwargs, phi_w):
    from .. import theory as mf

    params = _theory_params(info, theory_kwargs)
    kw = {
        "gamma": params.get("gamma", 1.429),
        "n_wound": params.get("n_wound", 1.0),
        **{k: params[k] for k in ("n_cells", "rho", "rho_w") if k in params},
    }
    values = np.unique(np.round(p0, _DECIMALS))
    picks = values[np.unique([0, values.size // 2, values.size - 1])]
    # One (3, n) solve whatever the number of picks, so that the jitted solver compiles once.
    rows = np.resize(picks, 3)
    lam = np.maximum(theory_threshold(rows, **kw), 0.0)[:, None] + grid[None, :]
    p0_grid = np.broadcast_to(rows[:, None], lam.shape)
    tau = np.asarray(mf.closure_time(p0_grid, lam, throw=False, **kw), dtype=np.float64)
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


# ----------------------------------------------------------------------------------------------
# All four.
# ----------------------------------------------------------------------------------------------


class SweepFigures(eqx.Module):
    """What [`vmjax.analysis.sweep_figures`][] wrote and what it skipped.

    **Fields:**

    - `paths`: figure name (e.g. "regime_diagram", with a group suffix when the table holds
        several groups) to the PNG written.
    - `skipped`: figure name to a one-line reason it was not drawn.
    """

    paths: dict[str, Path]
    skipped: dict[str, str]


def _suffix(info: Mapping[str, Any]) -> str:
    parts = [f"{k}{v}" for k, v in info.items() if k != "family"] + [str(info["family"])]
    return "_" + re.sub(r"[^A-Za-z0-9._+-]+", "-", "_".join(parts))


def _run_thresholds(
    sub: Mapping[str, np.ndarray], th: Mapping[str, np.ndarray], line: ThresholdFit
) -> np.ndarray:
    """Each run's threshold: its own network's fitted line where there are several networks
    and that network has two bracketed p0; otherwise the line fitted to all."""
    p0 = float_column(sub, "p0")
    out = line(p0)
    tissues = np.unique(th["tissue"][~th["is_mean"]])
    if not np.any(th["is_mean"]) or tissues.size < 2:
        return out
    tissue = np.asarray(sub["tissue"]).astype(str)
    for name in tissues:
        rows = (th["tissue"] == name) & (th["kind"] == "bracketed")
        if np.unique(np.round(th["p0"][rows], _DECIMALS)).size < 2:
            continue
        own = fit_threshold_line(th["p0"][rows], th["lambda_clo"][rows], th["sigma"][rows])
        at = tissue == name
        out[at] = own(p0[at])
    return out


def _pick_lambda(lam: np.ndarray, closed: np.ndarray) -> float:
    """The lambda_W whose runs are most evenly split between closing and not (ties: smallest)."""
    values = np.unique(np.round(lam, _DECIMALS))
    balance = [
        min(np.mean(closed[at]), 1.0 - np.mean(closed[at]))
        for at in (np.isclose(lam, v, rtol=0, atol=1e-9) for v in values)
    ]
    return float(values[int(np.argmax(balance))])


def sweep_figures(
    table: Any,
    t: Any = None,
    perimeter: Any = None,
    out_dir: str | Path = "figures",
    *,
    dpi: int = 150,
    group_by: Sequence[str] = GROUP_BY,
    theory: bool = True,
    theory_kwargs: Mapping[str, Any] | None = None,
    max_traces: int = 8,
    threshold_offset: bool = False,
) -> SweepFigures:
    r"""Write the four sweep figures of the paper (Figs. 4, 5, 6a, 6b) as PNG files.

    `regime_diagram.png` ([`vmjax.analysis.plot_regime_diagram`][]), `perimeter_traces.png`
    (`plot_perimeter_traces`), `threshold_fit.png` (`plot_threshold_fit`) and
    `closure_times.png` (`plot_closure_times`). The closure times are pooled over $p_0$, each
    run at $\delta = \lambda_W - \lambda_\mathrm{clo}(p_0)$ on the fitted threshold line (with
    several networks, on its own network's line, since networks differ in threshold more than
    the grid resolves), and fitted by `fit_closure_times` with those fixed thresholds. The
    outcome thresholds are censored by $t_\mathrm{max}$: a run just above the true threshold
    closes too slowly and counts as partial, so the bracket lies where
    $t_\mathrm{closure} \approx t_\mathrm{max}$, above where $t$ diverges, and the runs closest
    to it flatten the power law. `threshold_offset=True` fits a common shift $c$ of the lines
    along with $C, D$ ($\lambda_\mathrm{clo} = $ line $+ c$, by the free-threshold fit in
    $\lambda_W - $ line) to undo that. The perimeter traces are drawn at
    the $\lambda_W$ whose runs are most evenly split between closing and not (so that both
    fates show), for at most `max_traces` $p_0$ spread evenly over the sweep.

    When the table holds several groups (e.g. $N_W = 1$ and 10, or T1 on and off) or network
    families, each gets its own four files, named with a suffix such as
    `_gamma1.429_wound_cells10_t1True_hex`. A figure the data cannot support (no traces, fewer
    than two $p_0$ with a bracketed threshold, fewer than three closed runs above the threshold,
    or any error while drawing it) is skipped, with a one-line reason in the result: this
    function does not raise for the data's sake.

    **Arguments:**

    - `table`: a sweep table, or a `SweepResult`-like object with `.table` (and `.t`,
        `.perimeter`, used when `t`, `perimeter` are not given).
    - `t`, `perimeter`: the traces' time grid `(T,)` and perimeters `(N, T)`.
    - `out_dir`: the folder to write to (created if needed).
    - `dpi`: resolution of the PNGs (default 150).
    - `group_by`: the grouping columns.
    - `theory`: draw the mean-field curves.
    - `theory_kwargs`: extra arguments of the mean field (e.g. `rho=` of irregular networks).
    - `max_traces`: the most $p_0$ values in the traces figure.
    - `threshold_offset`: fit a shift of the threshold lines in the closure-time fit.

    **Returns:**

    A [`vmjax.analysis.SweepFigures`][] with the `paths` written and the `skipped` reasons.

    **Raises:**

    - `ValueError`: only for a table that is not a table at all (empty, malformed, lacking
        `p0`, `lambda_w`, `outcome` or `tissue`).
    """
    tab = as_table(table, required=("p0", "lambda_w", "outcome", "tissue"))
    if t is None:
        t = getattr(table, "t", None)
    if perimeter is None:
        perimeter = getattr(table, "perimeter", None)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    present = [g for g in group_by if g in tab]
    keys = group_keys(tab, present)
    fams = [family(str(x)) for x in tab["tissue"]]
    panels: dict[tuple, list[int]] = {}
    for i, (k, f) in enumerate(zip(keys, fams, strict=True)):
        panels.setdefault((*k, f), []).append(i)

    paths: dict[str, Path] = {}
    skipped: dict[str, str] = {}

    def attempt(name: str, draw: Callable[[], "Axes"]) -> None:
        try:
            ax = draw()
            path = out_dir / f"{name}.png"
            ax.figure.savefig(path, dpi=dpi)
            paths[name] = path
        except Exception as e:  # noqa: BLE001  (a figure is skipped, never the whole set)
            skipped[name] = f"{type(e).__name__}: {e}".replace("\n", " ")

    for key, idx in sorted(panels.items(), key=lambda kv: str(kv[0])):
        idx = np.asarray(idx)
        sub = {k: v[idx] for k, v in tab.items()}
        info = dict(zip([*present, "family"], key, strict=True))
        sfx = _suffix(info) if len(panels) > 1 else ""
        attempt(
            f"regime_diagram{sfx}",
            lambda sub=sub: plot_regime_diagram(
                sub, group_by=present, theory=theory, theory_kwargs=theory_kwargs
            ),
        )

        name = f"perimeter_traces{sfx}"
        if t is None or perimeter is None:
            skipped[name] = "no perimeter traces given (`t` and `perimeter`)"
        else:

            def traces(sub=sub, idx=idx):
                perim = np.asarray(perimeter, dtype=np.float64)
                if perim.ndim != 2 or perim.shape[0] != n_rows(tab):
                    raise ValueError(
                        f"`perimeter` must have shape ({n_rows(tab)}, T), got {perim.shape}"
                    )
                ok = ~failed_mask(sub)
                lam = float_column(sub, "lambda_w")[ok]
                closed = outcome_column(sub)[ok] == "closed"
                values = np.unique(np.round(float_column(sub, "p0")[ok], _DECIMALS))
                if values.size > max_traces:
                    values = values[
                        np.unique(np.linspace(0, values.size - 1, max_traces).round()).astype(int)
                    ]
                return plot_perimeter_traces(
                    t,
                    perim[idx],
                    sub,
                    lambda_w=_pick_lambda(lam, closed),
                    p0=values,
                    group_by=present,
                )

            attempt(name, traces)

        th = closure_thresholds(sub, group_by=present)
        tp, tl, ts = threshold_points(th)
        line = None
        if np.unique(np.round(tp, _DECIMALS)).size < 2:
            reason = (
                f"fewer than 2 p0 values with a bracketed threshold ({np.unique(tp).size}): "
                "no threshold line to fit"
            )
            skipped[f"threshold_fit{sfx}"] = reason
            skipped[f"closure_times{sfx}"] = reason
            continue
        try:
            line = fit_threshold_line(tp, tl, ts)
        except ValueError as e:
            skipped[f"threshold_fit{sfx}"] = skipped[f"closure_times{sfx}"] = f"ValueError: {e}"
            continue
        attempt(
            f"threshold_fit{sfx}",
            lambda th=th, line=line: plot_threshold_fit(
                th, line, theory=theory, theory_kwargs=theory_kwargs
            ),
        )

        name = f"closure_times{sfx}"
        t_close = np.asarray(sub.get("closure_time", np.full(idx.size, np.nan)), dtype=float)
        use = (outcome_column(sub) == "closed") & ~failed_mask(sub) & np.isfinite(t_close)
        use &= t_close > 0
        base = _run_thresholds(sub, th, line)
        if not threshold_offset:
            use &= float_column(sub, "lambda_w") > base
        if np.sum(use) < (4 if threshold_offset else 3):
            skipped[name] = f"too few closed runs above the threshold line ({np.sum(use)})"
            continue

        def times(sub=sub, use=use, base=base, t_close=t_close):
            excess = float_column(sub, "lambda_w") - base
            if threshold_offset:
                fit = fit_closure_times(excess[use], t_close[use], lambda_clo=None)
                lc = base + fit.lambda_clo
            else:
                fit = fit_closure_times(excess[use], t_close[use], lambda_clo=0.0)
                lc = base
            return plot_closure_times(
                sub,
                fit,
                lambda_clo=lc,
                theory=theory,
                theory_kwargs=theory_kwargs,
                group_by=present,
            )

        attempt(name, times)
    return SweepFigures(paths=paths, skipped=skipped)
