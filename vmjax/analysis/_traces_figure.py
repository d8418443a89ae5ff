"""Fig. 5: normalised wound perimeter traces against time."""

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .._plotting import colormap, new_axes, rc
from .._plotting import norm as value_norm
from ._common import SYMBOL, describe, panel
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

__all__ = ["plot_perimeter_traces"]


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
    rows, other, fixed, colour_col = _select_rows(tab, by, p0, lambda_w)
    info = panel({k: v[rows] for k, v in tab.items()}, group_by)

    lines, zeroed = _trace_lines(t, perim, tab, rows, normalise)

    with rc():
        ax = new_axes(ax)
        cmap = colormap()
        values = np.unique(np.round(colour_col[rows], DECIMALS))
        norm = value_norm(values)
        several = False
        for v in values:
            at = np.isclose(colour_col[rows], v, rtol=0, atol=10.0**-DECIMALS)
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
        bar.set_label(SYMBOL.get(by, by))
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
        ax.set_title(f"{describe(info)}, {SYMBOL[other]} = {fixed:g}")
    return ax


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
    return rows, other, fixed, colour_col


def _trace_lines(t, perim, tab, rows, normalise: bool):
    """The traces of `rows` as drawn (`lines`) and as averaged (`zeroed`), normalised."""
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
    return lines, zeroed
