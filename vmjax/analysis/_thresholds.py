"""Closure thresholds from a sweep table, and the mean-field threshold to compare them with.

Host code, numpy only: a sweep table is a `dict[str, numpy.ndarray]` of equal-length columns,
one row per run (the contract of `vmjax.sweep`), and everything here is bookkeeping over its
rows. The mean-field comparison calls the jitted `vmjax.theory.lambda_clo`.
"""

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .._domains import DOMAINS, ArgumentError, DataError
from .._results import Outcome

#: The outcomes a sweep table may hold (`vmjax.Outcome`, `docs/model.md` section 4; a sweep's
#: tissues always have a wound, so never `none`).
OUTCOMES: tuple[str, ...] = tuple(o.value for o in Outcome if o is not Outcome.none)

#: The default grouping of runs: one threshold curve per (gamma, N_W, T1 on/off).
GROUP_BY: tuple[str, ...] = ("gamma", "wound_cells", "t1")

# p0 and lambda_W grids come from arange/linspace arithmetic; values that agree to 10 decimals
# are the same grid point (a sweep never resolves p0 or lambda_W finer than that).
DECIMALS = 10


# ----------------------------------------------------------------------------------------------
# Table handling, shared with _fits.py and _figures.py.
# ----------------------------------------------------------------------------------------------


def as_table(table: Any, required: Sequence[str] = ()) -> dict[str, np.ndarray]:
    """Validate a sweep table (or an object with a `.table` attribute) and return numpy columns.

    **Raises:**

    - `vmjax.ArgumentError`: if it is not a mapping of columns.
    - `vmjax.DataError`: if columns differ in length or are not 1-D, if the table has no rows,
        or if a `required` column is missing.
    """
    table = getattr(table, "table", table)
    if not isinstance(table, Mapping):
        raise ArgumentError(
            "table",
            ArgumentError.NO_VALUE,
            "must be a dict of equal-length column arrays (or an object with a `.table` "
            f"attribute holding one), got {type(table).__name__}",
        )
    cols = {str(k): np.asarray(v) for k, v in table.items()}
    for name, col in cols.items():
        if col.ndim != 1:
            raise DataError(f"column `{name}` of the table must be 1-D, got shape {col.shape}")
    lengths = {name: len(col) for name, col in cols.items()}
    if len(set(lengths.values())) > 1:
        raise DataError(f"the table's columns must have equal lengths, got {lengths}")
    if not cols or not next(iter(lengths.values())):
        raise DataError("the table is empty (no runs)")
    missing = [name for name in required if name not in cols]
    if missing:
        raise DataError(f"the table lacks the column(s) {missing}; it has {sorted(cols)}")
    return cols


def n_rows(tab: Mapping[str, np.ndarray]) -> int:
    return len(next(iter(tab.values())))


def float_column(tab: Mapping[str, np.ndarray], name: str) -> np.ndarray:
    try:
        col = np.asarray(tab[name], dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(f"column `{name}` must be numeric") from None
    if not np.all(np.isfinite(col)):
        bad = np.flatnonzero(~np.isfinite(col))[:10].tolist()
        raise DataError(f"column `{name}` holds NaN or inf (at rows {bad})")
    return col


def outcome_column(tab: Mapping[str, np.ndarray]) -> np.ndarray:
    out = np.asarray(tab["outcome"]).astype(str)
    bad = sorted(set(np.unique(out)) - set(OUTCOMES))
    if bad:
        raise DataError(f"column `outcome` holds unknown values {bad}; expected one of {OUTCOMES}")
    return out


def failed_mask(tab: Mapping[str, np.ndarray]) -> np.ndarray:
    """Rows that did not give a result: outcome "failed" or a status other than "ok"."""
    failed = outcome_column(tab) == "failed"
    if "status" in tab:
        failed |= np.asarray(tab["status"]).astype(str) != "ok"
    return failed


def family(tissue: str) -> str:
    """The network family of a tissue name: "voronoi-3" -> "voronoi"; "hex" -> "hex"."""
    head, sep, tail = tissue.rpartition("-")
    return head if sep and tail.isdigit() else tissue


def key_value(x: Any) -> Any:
    """A hashable, rounding-tolerant key for a column value (floats rounded, numpy unboxed)."""
    x = x.item() if isinstance(x, np.generic) else x
    if isinstance(x, float):
        return round(x, DECIMALS) + 0.0  # + 0.0 folds -0.0 into 0.0
    return x


def group_keys(tab: Mapping[str, np.ndarray], group_by: Sequence[str]) -> list[tuple]:
    for name in group_by:
        if name not in tab:
            raise ArgumentError(
                "group_by",
                ArgumentError.NO_VALUE,
                f"names the column `{name}`, which the table lacks; it has {sorted(tab)}",
            )
    cols = [tab[name] for name in group_by]
    return [tuple(key_value(c[i]) for c in cols) for i in range(n_rows(tab))]


def select(table: Any, **equals: Any) -> dict[str, np.ndarray]:
    """The rows of a sweep table whose columns equal the given values.

    `select(table, wound_cells=10, t1=True)` keeps the runs with $N_W = 10$ and T1s on. Floats
    compare to 10 decimals, so grid values such as `p0=3.53` match.

    **Arguments:**

    - `table`: a sweep table (dict of columns) or an object with a `.table` attribute.
    - `**equals`: column name = value; a list or tuple value keeps rows equal to any of them.

    **Returns:**

    A new table (dict of numpy columns) with the matching rows, possibly empty.

    **Raises:**

    - `vmjax.InputError` (a `ValueError`): for a bad table or a column the table lacks.
    """
    tab = as_table(table, required=tuple(equals))
    keep = np.ones(n_rows(tab), dtype=bool)
    for name, value in equals.items():
        wanted = value if isinstance(value, (list, tuple)) else [value]
        wanted = {key_value(w) for w in wanted}
        keep &= np.array([key_value(x) in wanted for x in tab[name]], dtype=bool)
    return {name: col[keep] for name, col in tab.items()}


# ----------------------------------------------------------------------------------------------
# Thresholds.
# ----------------------------------------------------------------------------------------------


def _bracket(lam: np.ndarray, closed: np.ndarray) -> tuple[float, float, str, int]:
    """(lambda_lo, lambda_hi, kind, n_nonmonotone) for the valid runs of one curve.

    A lambda_W value closes when every run at it closes. lambda_hi is the smallest value above
    which (inclusive) every value closes; lambda_lo the largest value below it.
    """
    if lam.size == 0:
        return np.nan, np.nan, "none", 0
    values, inverse = np.unique(np.round(lam, DECIMALS), return_inverse=True)
    closes = np.ones(values.size, dtype=bool)
    np.logical_and.at(closes, inverse, closed)
    # Representative (unrounded) lambda_W of each grid value.
    rep = np.zeros(values.size)
    rep[inverse] = lam
    if not closes[-1]:
        lo, hi, kind = rep[-1], np.nan, "above"
    else:
        fails = np.flatnonzero(~closes)
        if fails.size == 0:
            lo, hi, kind = np.nan, rep[0], "below"
        else:
            k = fails[-1]
            lo, hi, kind = rep[k], rep[k + 1], "bracketed"
    if kind == "below":
        n_nonmono = 0
    else:
        n_nonmono = int(np.sum(closed & (np.round(lam, DECIMALS) <= np.round(lo, DECIMALS))))
    return float(lo), float(hi), kind, n_nonmono


def closure_thresholds(
    table: Any,
    *,
    group_by: Sequence[str] = GROUP_BY,
    per_tissue: bool = True,
) -> dict[str, np.ndarray]:
    r"""The closure threshold $\lambda_\mathrm{clo}(p_0)$ bracketed from a sweep's outcomes.

    For one curve (a $p_0$, a group, a tissue) let $\lambda_\mathrm{hi}$ be the smallest
    $\lambda_W$ tested such that every run at $\lambda_W \geq \lambda_\mathrm{hi}$ closes, and
    $\lambda_\mathrm{lo}$ the largest $\lambda_W$ tested below it (which does not close). Then

    $$\lambda_\mathrm{clo} = \tfrac12(\lambda_\mathrm{lo} + \lambda_\mathrm{hi}),\qquad
      \sigma = \tfrac12(\lambda_\mathrm{hi} - \lambda_\mathrm{lo}),$$

    the threshold line of the paper's Fig. 4 (fitted in Fig. 6a by
    [`vmjax.analysis.fit_threshold_line`][]). "Does not close" means outcome "partial" or
    "open": a partial closure is a run not closed by $t_\mathrm{max}$, so the threshold depends
    on $t_\mathrm{max}$ as the paper's does. A closure *below* $\lambda_\mathrm{lo}$ (a
    non-monotone curve, e.g. an irregular network that closes at one $\lambda_W$ and not at a
    larger one) does not move the bracket, which is set by the largest failure to close; such
    runs are counted in `n_nonmonotone`. Where several runs share a $\lambda_W$ (pooled tissues),
    that value closes only if all of them do.

    Degenerate curves are flagged, not dropped: if the largest $\lambda_W$ tested does not close,
    the threshold lies *above* the range (`kind = "above"`, `lambda_lo` is the bound,
    `lambda_clo = NaN`); if every $\lambda_W$ closes, it lies *below* (`kind = "below"`,
    `lambda_hi` is the bound, typically $p_0 > p_{0,\mathrm{crit}}$ where the threshold is
    negative). Failed runs (outcome "failed" or `status != "ok"`) are excluded and counted in
    `n_failed`; a curve with no valid run has `kind = "none"`.

    **Several networks.** Tissues named `<family>-<k>` (e.g. "voronoi-3") form a family. With
    `per_tissue=True` each tissue gets its own rows, and wherever two or more tissues of a
    family share a $(p_0, \text{group})$ a mean row is added (`tissue = "<family>-mean"`,
    `is_mean = True`): `lambda_clo` is the mean of the bracketed tissues' estimates, `sem` its
    standard error across tissues (`std(ddof=1)/sqrt(n)`), and `sigma` that standard error
    combined in quadrature with the mean bracket half-width, since the $\lambda_W$ grid is common
    to all networks and its resolution does not average out (this also keeps `sigma > 0` when
    all networks share one bracket). `lambda_lo`/`lambda_hi` are then the means of the tissues'
    bounds. If some tissues are bracketed and others are not, the mean is over the bracketed
    ones and `kind = "mixed"` (biased: excluded from fits); if none is bracketed, `kind` is
    "above" or "below" when all agree (the bound is the mean of the bounds) and "mixed"
    otherwise. With `per_tissue=False` the runs of all tissues are pooled into one curve
    (`tissue = "all"`).

    **Arguments:**

    - `table`: a sweep table, `dict[str, numpy.ndarray]` with at least the columns `p0`,
        `lambda_w`, `outcome` and `tissue` (and `status`, if present, is honoured); or an object
        with a `.table` attribute holding one (a `SweepResult`).
    - `group_by`: the columns that, with $p_0$ and the tissue, define one curve (default
        `("gamma", "wound_cells", "t1")`). Columns the table lacks raise.
    - `per_tissue`: a curve per tissue plus family means (default), or one pooled curve.

    **Returns:**

    A dict of equal-length numpy columns, one row per curve, sorted by group, family, $p_0$ and
    tissue (mean rows after their tissues): the `group_by` columns, `p0`, `tissue`, `family`,
    `is_mean` (bool), `lambda_lo`, `lambda_hi`, `lambda_clo`, `sigma`, `sem` (NaN except on
    mean rows), `kind` ("bracketed", "above", "below", "mixed", "none"), `n_runs` (valid runs),
    `n_failed`, `n_nonmonotone` and `n_tissues`.

    **Raises:**

    - `vmjax.InputError` (a `ValueError`): for an empty or malformed table, a missing column,
        NaN in `p0` or `lambda_w`, or an unknown outcome.
    """
    group_by = tuple(group_by)
    tab = as_table(table, required=("p0", "lambda_w", "outcome", "tissue"))
    groups = group_keys(tab, group_by)
    p0 = float_column(tab, "p0")
    lam = float_column(tab, "lambda_w")
    closed = outcome_column(tab) == "closed"
    failed = failed_mask(tab)
    tissue = np.asarray(tab["tissue"]).astype(str)
    fam = np.array([family(t) for t in tissue])
    p0_key = np.round(p0, DECIMALS)

    curves: dict[tuple, list[int]] = {}
    for i in range(n_rows(tab)):
        name = tissue[i] if per_tissue else "all"
        curves.setdefault((groups[i], fam[i] if per_tissue else "", p0_key[i], name), []).append(i)

    rows: list[dict[str, Any]] = []
    for (group, fam_key, _, name), idx in sorted(curves.items(), key=lambda kv: _sort_key(kv[0])):
        idx = np.asarray(idx)
        ok = idx[~failed[idx]]
        lo, hi, kind, n_nonmono = _bracket(lam[ok], closed[ok])
        fam_name = fam_key if per_tissue else _pooled_family(fam[idx])
        rows.append(
            dict(
                group=group,
                p0=float(p0[idx[0]]),
                tissue=name,
                family=fam_name,
                is_mean=False,
                lambda_lo=lo,
                lambda_hi=hi,
                lambda_clo=0.5 * (lo + hi) if kind == "bracketed" else np.nan,
                sigma=0.5 * (hi - lo) if kind == "bracketed" else np.nan,
                sem=np.nan,
                kind=kind,
                n_runs=int(ok.size),
                n_failed=int(idx.size - ok.size),
                n_nonmonotone=n_nonmono,
                n_tissues=1,
            )
        )
    if per_tissue:
        rows = _with_family_means(rows)

    out: dict[str, np.ndarray] = {}
    for k, name in enumerate(group_by):
        values = [r["group"][k] for r in rows]
        out[name] = np.asarray(values, dtype=np.asarray(tab[name]).dtype)
    for name in ("p0", "lambda_lo", "lambda_hi", "lambda_clo", "sigma", "sem"):
        out[name] = np.array([r[name] for r in rows], dtype=np.float64)
    for name in ("tissue", "family", "kind"):
        out[name] = np.array([r[name] for r in rows], dtype=str)
    out["is_mean"] = np.array([r["is_mean"] for r in rows], dtype=bool)
    for name in ("n_runs", "n_failed", "n_nonmonotone", "n_tissues"):
        out[name] = np.array([r[name] for r in rows], dtype=np.int64)
    # Put p0 right after the group columns, as documented.
    order = [*group_by, "p0", "tissue", "family", "is_mean"]
    return {name: out[name] for name in order} | {k: v for k, v in out.items() if k not in order}


def _sort_key(key: tuple) -> tuple:
    group, fam_key, p0, name = key
    # Tissues of a family in numeric order (voronoi-2 before voronoi-10).
    head, _, tail = name.rpartition("-")
    num = int(tail) if tail.isdigit() else -1
    return (tuple(_orderable(g) for g in group), fam_key, p0, head or name, num)


def _orderable(x: Any) -> tuple:
    # Numbers sort numerically, anything else by its text; the two never compare.
    return (0, x, "") if isinstance(x, (bool, int, float)) else (1, 0, str(x))


def _pooled_family(fams: np.ndarray) -> str:
    unique = np.unique(fams)
    return str(unique[0]) if unique.size == 1 else "all"


def _with_family_means(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = []
    k = 0
    while k < len(rows):
        # Rows are sorted so that one (group, family, p0) is contiguous.
        j = k
        key = (rows[k]["group"], rows[k]["family"], round(rows[k]["p0"], DECIMALS))
        while (
            j < len(rows)
            and (
                rows[j]["group"],
                rows[j]["family"],
                round(rows[j]["p0"], DECIMALS),
            )
            == key
        ):
            j += 1
        block = rows[k:j]
        out.extend(block)
        if len(block) >= 2:
            out.append(_mean_row(block))
        k = j
    return out


def _mean_row(block: list[dict[str, Any]]) -> dict[str, Any]:
    with_data = [r for r in block if r["kind"] != "none"]
    bracketed = [r for r in with_data if r["kind"] == "bracketed"]
    kinds = {r["kind"] for r in with_data}
    lo = hi = est = sigma = sem = np.nan
    if bracketed:
        est_i = np.array([r["lambda_clo"] for r in bracketed])
        half = np.array([r["sigma"] for r in bracketed])
        est = float(est_i.mean())
        if est_i.size >= 2:
            sem = float(est_i.std(ddof=1) / np.sqrt(est_i.size))
            sigma = float(np.hypot(sem, half.mean()))
        else:
            sigma = float(half[0])
        lo = float(np.mean([r["lambda_lo"] for r in bracketed]))
        hi = float(np.mean([r["lambda_hi"] for r in bracketed]))
        kind = "bracketed" if len(bracketed) == len(with_data) else "mixed"
    elif not with_data:
        kind = "none"
    elif kinds == {"above"}:
        kind = "above"
        lo = float(np.mean([r["lambda_lo"] for r in with_data]))
    elif kinds == {"below"}:
        kind = "below"
        hi = float(np.mean([r["lambda_hi"] for r in with_data]))
    else:
        kind = "mixed"
    first = block[0]
    return dict(
        group=first["group"],
        p0=first["p0"],
        tissue=f"{first['family']}-mean",
        family=first["family"],
        is_mean=True,
        lambda_lo=lo,
        lambda_hi=hi,
        lambda_clo=est,
        sigma=sigma,
        sem=sem,
        kind=kind,
        n_runs=sum(r["n_runs"] for r in block),
        n_failed=sum(r["n_failed"] for r in block),
        n_nonmonotone=sum(r["n_nonmonotone"] for r in block),
        n_tissues=len(with_data),
    )


def threshold_points(
    thresholds: Mapping[str, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The points of a thresholds table to fit the threshold line to: `(p0, lambda_clo, sigma)`.

    The bracketed rows with a positive, finite `sigma`: the family means where the table has
    them (several networks), the per-tissue rows otherwise (e.g. the one hexagonal network).
    Rows that are only bounds ("above", "below") or "mixed" are left out. For one group and
    family: pass `fit_threshold_line(*threshold_points(th))`.

    **Arguments:**

    - `thresholds`: the output of [`vmjax.analysis.closure_thresholds`][].

    **Returns:**

    Three float64 arrays of equal length (possibly empty).
    """
    th = {k: np.asarray(v) for k, v in thresholds.items()}
    if "is_mean" in th:
        has_mean = bool(np.any(th["is_mean"]))
        use = th["is_mean"].astype(bool) if has_mean else ~th["is_mean"]
    else:
        use = np.ones(len(th["p0"]), dtype=bool)
    # `use` is a fresh array, so these in-place updates never touch the caller's table.
    use &= th["kind"].astype(str) == "bracketed"
    use &= np.isfinite(th["sigma"]) & (th["sigma"] > 0)
    return (
        th["p0"][use].astype(np.float64),
        th["lambda_clo"][use].astype(np.float64),
        th["sigma"][use].astype(np.float64),
    )


# ----------------------------------------------------------------------------------------------
# Mean field.
# ----------------------------------------------------------------------------------------------


def theory_threshold(
    p0: Any,
    gamma: float = DOMAINS["gamma"].default,
    n_wound: float = 1,
    *,
    n_cells: float = 225,
    rho: float | None = None,
    rho_w: float | None = None,
) -> np.ndarray:
    r"""The mean-field closure threshold, Eq. 10, as a numpy array.

    $$\lambda_\mathrm{clo} = \gamma \sqrt{N_W} \left(\frac{\rho_W}{\rho}\right)^{1/2}
      (\rho^{-1/2} - p_0),$$

    a thin wrapper over [`vmjax.theory.lambda_clo`][] for comparison with a sweep's thresholds.
    The defaults are those of the hexagonal network ($\gamma = 1.429$, regular-hexagon $\rho$,
    $\rho_W = \rho$). For irregular networks pass their mean cell ratio
    ([`vmjax.theory.tissue_rho`][]) and the wound's own ratio: with the hexagonal default the
    line sits at $p_{0,\mathrm{crit}} = 3.722$ rather than the networks' value.

    **Arguments:**

    - `p0`: target shape indices, any shape, $> 0$.
    - `gamma`: $\gamma$ (default 1.429).
    - `n_wound`: $N_W$ (default 1).
    - `n_cells`: $N_C$ (default 225; Eq. 10 does not depend on it, but it is validated).
    - `rho`, `rho_w`: the cell and wound ratios $a/p^2$ (default the regular hexagon; `rho_w`
        defaults to `rho`).

    **Returns:**

    $\lambda_\mathrm{clo}(p_0)$, a float64 numpy array of the shape of `p0`.

    **Raises:**

    - `ValueError`: as [`vmjax.theory.lambda_clo`][] (NaN, non-positive $p_0$ or $\gamma$,
        $N_W \geq N_C$, a ratio outside $(0, 1/(4\pi)]$).
    """
    from .. import theory

    p0 = np.asarray(p0, dtype=np.float64)
    value = theory.lambda_clo(
        p0,
        gamma=float(gamma),
        n_cells=float(n_cells),
        n_wound=float(n_wound),
        rho=None if rho is None else float(rho),
        rho_w=None if rho_w is None else float(rho_w),
    )
    return np.asarray(value, dtype=np.float64)
