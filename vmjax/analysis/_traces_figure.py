"""Fig. 5: normalised wound perimeter traces against time."""

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .._domains import ArgumentError, DataError
from .._plotting import colormap, new_axes, rc
from .._plotting import norm as value_norm
from ._common import OUTCOME_STYLES, SYMBOL, describe, panel
from ._thresholds import (
    DECIMALS,
    GROUP_BY,
    as_table,
    failed_mask,
    float_column,
    n_rows,
    outcome_column,
)

if TYPE_CHECKING:
    from matplotlib.axes import Axes


def _match(values: np.ndarray, wanted: Any, name: str) -> np.ndarray:
    """Rows whose value is one of `wanted` (tolerant to grid round-off); raise if one is absent."""
    wanted = np.atleast_1d(np.asarray(wanted, dtype=np.float64))
    present = np.unique(values)
    keep = np.zeros(values.shape, dtype=bool)
    for w in wanted:
        hit = np.isclose(values, w, rtol=1e-9, atol=1e-9)
        if not np.any(hit):
            raise ArgumentError(name, float(w), f"not in the table; it holds {present.tolist()}")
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
    network: str | None = None,
) -> "Axes":
    r"""Draw wound perimeter traces $p_W(t)/p_W(0)$ against $t$ (the paper's Fig. 5).

    One colour per value of `by` ($p_0$ by default; a colour bar gives the scale). With
    several networks at a value, each network is a thin line and their mean a thick one;
    with one (the hexagonal tissue), one line of medium width.

    **Selection.** The other coordinate must be a single value: with `by="p0"`, `lambda_w`
    picks the $\lambda_W$ (by default the table's only one; if it holds several, a
    `vmjax.ArgumentError` lists them, since traces at different tensions in one panel would be
    misread as a $p_0$ effect). `p0` then optionally picks a subset of the $p_0$ to show (a
    number or a list; default all). With `by="lambda_w"` the roles swap. Values match to
    $10^{-9}$.

    **Ends of runs.** A run stops when it closes or opens, and its trace is NaN after that.
    Each line ends where the run stopped, with the outcome's marker of Fig. 4 there: a filled
    circle where the run closed (the area fell below its closure ratio, 1/64 of the initial
    area by default, so the perimeter ends near 1/8 of its initial value, not at 0) and a
    hollow square where it opened. The stop falls between two samples of the trace's grid: with
    the table's `t_final` and `perimeter_final` (a sweep's), the line is drawn on from its last
    sample to the run's stop, so that a run closing before the first sample after 0 still shows
    its line and its marker; without them, the line and its marker end at the last sample.
    Nothing is drawn past the run. The legend is below the axes, where it hides no marker.
    With several networks, the mean is drawn only while every network at that value has data:
    a mean over the networks still running would be biased towards the slow ones. Failed runs
    are left out.

    **What is shown.** When `p0` (or, with `by="lambda_w"`, `lambda_w`) picks only some of
    the values the table holds at the fixed coordinate, the title says so ("8 of 31 $p_0$
    values shown").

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
    - `network`: how the title names the network (e.g. "hexagonal, 225 cells"); by default
        from the table's tissue names ("hex" reads "hexagonal"; the placeholder names
        `tissue-0, ...` of unnamed networks are left out).

    **Returns:**

    The `Axes`.

    **Raises:**

    - `vmjax.ArgumentError`: for shapes that do not match, a bad `by`, a selector value absent
        from the table, an ambiguous fixed coordinate, or several groups.
    - `vmjax.DataError`: for a malformed table, no run left to draw, or a run without a finite,
        positive initial perimeter.
    """
    if perimeter is None and table is None:
        result = t
        try:
            t, perimeter, table = result.t, result.perimeter, result.table
        except AttributeError:
            raise ArgumentError(
                "t",
                ArgumentError.NO_VALUE,
                "pass `t, perimeter, table`, or one object with `.t`, `.perimeter`, `.table`",
            ) from None
    if perimeter is None or table is None:
        raise ArgumentError(
            "perimeter",
            ArgumentError.NO_VALUE,
            "pass both `perimeter` and `table` (or one SweepResult-like object)",
        )
    tab = as_table(table, required=("p0", "lambda_w", "outcome"))
    t = np.asarray(t, dtype=np.float64)
    perim = np.asarray(perimeter, dtype=np.float64)
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise ArgumentError(
            "t", ArgumentError.NO_VALUE, f"must be a finite 1-D time grid, got shape {t.shape}"
        )
    if perim.shape != (n_rows(tab), t.size):
        raise ArgumentError(
            "perimeter",
            ArgumentError.NO_VALUE,
            f"must have shape (runs, times) = ({n_rows(tab)}, {t.size}), got {perim.shape}",
        )
    if by not in ("p0", "lambda_w"):
        raise ArgumentError("by", by, 'must be "p0" or "lambda_w"')
    rows, other, fixed, colour_col, n_present = _select_rows(tab, by, p0, lambda_w)
    info = panel({k: v[rows] for k, v in tab.items()}, group_by)

    lines, scale = _trace_lines(perim, tab, rows, normalise)
    outcome = outcome_column(tab)[rows]
    stops = _stops(tab, rows, scale, t, lines, outcome)

    with rc():
        ax = new_axes(ax)
        cmap = colormap()
        values = np.unique(np.round(colour_col[rows], DECIMALS))
        norm = value_norm(values)
        several = False
        ends: dict[str, tuple[list, list, list]] = {"closed": ([], [], []), "open": ([], [], [])}
        for v in values:
            at = np.isclose(colour_col[rows], v, rtol=0, atol=10.0**-DECIMALS)
            colour = cmap(norm(v))
            several |= bool(np.sum(at) > 1)
            for j in np.flatnonzero(at):
                x, y, stop = _to_stop(t, lines[j], stops[j])
                if np.sum(at) == 1:
                    ax.plot(x, y, color=colour, lw=1.6)
                else:
                    ax.plot(x, y, color=colour, lw=0.6, alpha=0.45)
                if stop is not None:
                    xs, ys, cs = ends[outcome[j]]
                    xs.append(stop[0])
                    ys.append(stop[1])
                    cs.append(colour)
            if np.sum(at) > 1:
                # NaN from the first time a network's run has stopped: a mean over the
                # survivors would be biased towards the networks that are still running.
                ax.plot(t, np.mean(lines[at], axis=0), color=colour, lw=2.4)
        handles = _draw_ends(ax, ends, small=several)
        from matplotlib.cm import ScalarMappable

        bar = ax.figure.colorbar(ScalarMappable(norm, cmap), ax=ax, pad=0.02, aspect=30)
        bar.set_label(SYMBOL.get(by, by))
        if values.size <= 12:
            bar.set_ticks(values)
            bar.set_ticklabels([f"{v:g}" for v in values])
        if normalise:
            ax.axhline(1.0, color="0.5", lw=0.8, ls=":")
        if several:
            from matplotlib.lines import Line2D

            handles = [
                Line2D([], [], color="0.3", lw=0.6, alpha=0.6, label="single network"),
                Line2D([], [], color="0.3", lw=2.4, label="mean over networks"),
                *handles,
            ]
        if handles:
            # Below the axes: inside, where "best" puts it, it hid the markers of the fastest
            # runs (they end low and early, where the legend fits between the lines).
            ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.17),
                      ncols=2, frameon=False, fontsize="small")  # fmt: skip
        t_end = max([float(t[-1])] + [s[0] for s in stops if s is not None])
        ax.set_xlim(t[0], t_end)
        ax.set_ylim(bottom=-0.02 * ax.get_ylim()[1])
        ax.set_xlabel(r"time $t\ /\ \tau_\mu$")
        ax.set_ylabel(
            r"wound perimeter $p_W(t)\,/\,p_W(0)$" if normalise else r"$p_W(t)\ /\ \sqrt{A_0}$"
        )
        title = f"{describe(info, network)}, {SYMBOL[other]} = {fixed:g}"
        if values.size < n_present:
            title += f"\n({values.size} of {n_present} {SYMBOL.get(by, by)} values shown)"
        ax.set_title(title)
    return ax


def _draw_ends(ax, ends, *, small: bool) -> list:
    """One marker per run at its last sample (filled circle: closed; hollow square: opened),
    as one artist per outcome; the legend handles of those drawn."""
    from matplotlib.lines import Line2D

    handles = []
    labels = {"closed": "wound closed (run ends)", "open": "wound opened (run ends)"}
    for fate, (xs, ys, cs) in ends.items():
        if not xs:
            continue
        style = OUTCOME_STYLES[fate]
        size = 18 if small else 30
        face = cs if style["filled"] else "none"
        ax.scatter(xs, ys, s=size, marker=style["marker"], c=face, edgecolors=cs, lw=1.0, zorder=4)
        handles.append(
            Line2D(
                [],
                [],
                ls="none",
                marker=style["marker"],
                ms=5,
                mfc="0.3" if style["filled"] else "none",
                mec="0.3",
                label=labels[fate],
            )
        )
    return handles


def _select_rows(tab, by: str, p0, lambda_w):
    """The rows to draw: one value of the coordinate that is not `by`, a subset of `by`'s."""
    other = "lambda_w" if by == "p0" else "p0"
    chosen = {"p0": p0, "lambda_w": lambda_w}
    colour_col, other_col = float_column(tab, by), float_column(tab, other)
    valid = ~failed_mask(tab)
    fixed = chosen[other]
    if fixed is None:
        present = np.unique(np.round(other_col[valid], DECIMALS))
        if present.size != 1:
            raise ArgumentError(
                other,
                ArgumentError.NO_VALUE,
                f"the table holds several {other} values {present.tolist()}: choose one with "
                f"`{other}=` (traces are drawn at one {other}, coloured by {by})",
            )
        fixed = float(present[0])
    elif np.ndim(fixed) != 0:
        raise ArgumentError(other, fixed, f"must be one number when colouring by {by!r}")
    keep = valid & _match(other_col, fixed, other)
    if chosen[by] is not None:
        keep &= _match(colour_col, chosen[by], by)
    at_fixed = valid & _match(other_col, fixed, other)
    n_present = np.unique(np.round(colour_col[at_fixed], DECIMALS)).size
    rows = np.flatnonzero(keep)
    if rows.size == 0:
        raise DataError(f"no valid run at {other} = {fixed:g} to draw")
    return rows, other, fixed, colour_col, n_present


def _trace_lines(perim, tab, rows, normalise: bool) -> tuple[np.ndarray, np.ndarray]:
    """The traces of `rows` as drawn, normalised: the data, NaN after a run has stopped; and
    what each was divided by (ones when not normalised)."""
    lines = perim[rows].copy()
    if not normalise:
        return lines, np.ones(rows.size)
    first = lines[:, 0].copy()
    if "perimeter_0" in tab:
        p_init = np.asarray(tab["perimeter_0"], dtype=np.float64)[rows]
        first = np.where(np.isfinite(first) & (first > 0), first, p_init)
    if not np.all(np.isfinite(first) & (first > 0)):
        raise DataError("cannot normalise: a run has no finite, positive initial perimeter")
    return lines / first[:, None], first


def _stops(tab, rows, scale, t, lines, outcome) -> list:
    """Where each run of `rows` stopped, `(t, perimeter)` as drawn, or `None` for a run that
    did not stop (partial, or open at the grid's end: reaching t_max is not a stop) or has
    no data. From the table's `t_final` and `perimeter_final` where it has them (the stop lies
    between two samples of the grid), else the last sample."""
    missing = np.full(n_rows(tab), np.nan)
    t_final = np.asarray(tab.get("t_final", missing), dtype=np.float64)
    p_final = np.asarray(tab.get("perimeter_final", missing), dtype=np.float64)
    out = []
    for j, r in enumerate(rows):
        finite = np.flatnonzero(np.isfinite(lines[j]))
        # A closed run is marked even at the grid's end; an open one only if it stopped before.
        if not finite.size or not (
            outcome[j] == "closed" or (outcome[j] == "open" and finite[-1] + 1 < t.size)
        ):
            out.append(None)
            continue
        k = finite[-1]
        end = (float(t[k]), float(lines[j, k]))
        tf, pf = t_final[r], p_final[r] / scale[j]
        if np.isfinite(tf) and np.isfinite(pf) and tf > t[k] + 1e-9:
            end = (float(tf), float(pf))
        out.append(end)
    return out


def _to_stop(t, y, stop) -> tuple[np.ndarray, np.ndarray, tuple | None]:
    """One run's line as drawn: its samples up to the last finite one, then its stop, which
    lies before the next sample (it takes that sample's place; past the grid's end, it is
    appended)."""
    finite = np.flatnonzero(np.isfinite(y))
    if stop is None or not finite.size or stop[0] <= t[finite[-1]]:
        return t, y, stop
    k = finite[-1] + 1
    if k == t.size:
        return np.append(t, stop[0]), np.append(y, stop[1]), stop
    x, y = t.copy(), y.copy()
    x[k], y[k] = stop
    return x, y, stop
