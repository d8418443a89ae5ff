"""The fits of a study's sweep: threshold lines (T1s on and off, and under other definitions of
"closed"), the closure-time law by the paper's method, and the mean-field friction phi_W fitted
to the simulated curves."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..analysis import (
    closure_thresholds,
    fit_closure_times,
    fit_threshold_line,
    theory_threshold,
    threshold_points,
)

GROUP_BY = ("gamma", "wound_cells", "t1")


def _num(x: Any) -> float | None:
    """A JSON-able float (None for NaN or inf)."""
    x = float(x)
    return x if math.isfinite(x) else None


def reclassify(
    table: dict, t: np.ndarray, area: np.ndarray, *, t_max: float | None = None, ratio=None
) -> dict:
    """The table as if "closed" meant closing by `t_max` (no later than the sweep's own), or
    the wound's area falling below `ratio` times its initial area (the sweep's is 1/64; a
    larger ratio is read from the area traces). Closure times move accordingly; a run that no
    longer closes becomes "partial"."""
    tab = {k: np.array(v, copy=True) for k, v in table.items()}
    outcome = tab["outcome"].astype(object)
    t_close = np.asarray(tab["closure_time"], dtype=float).copy()
    if ratio is not None:
        # On the traces' save grid; a run closed at the sweep's ratio crossed the larger one
        # too, if not at a saved time (the wound's last moments are fast): then by its closure.
        a = np.asarray(area, dtype=float)
        below = a <= ratio * a[:, :1]
        seen = np.any(below, axis=1) & (outcome != "failed")
        first = np.where(seen, np.argmax(below, axis=1), 0)
        t_seen = np.where(seen, np.asarray(t)[first], np.inf)
        was = outcome == "closed"
        hit = seen | was
        t_close = np.where(hit, np.minimum(t_seen, np.where(was, t_close, np.inf)), np.nan)
        outcome = np.where(hit, "closed", outcome)
    if t_max is not None:
        late = (outcome == "closed") & ~(t_close <= t_max)
        outcome = np.where(late, "partial", outcome)
        t_close = np.where(late, np.nan, t_close)
    tab["outcome"] = outcome.astype(str)
    tab["closure_time"] = t_close
    return tab


def n_invalid(table: dict) -> int:
    """Runs that passed through an invalid tissue (a folded cell) and went on: their status
    says so, their outcome is computed as usual."""
    status = np.asarray(table.get("status", [])).astype(str)
    outcome = np.asarray(table["outcome"]).astype(str)
    return int(np.sum((status != "ok") & (outcome != "failed")))


def as_paper(table: dict) -> dict:
    """The table as a simulation without vmjax's fold watch would record it: the runs that
    passed through an invalid tissue count by their outcome (the paper reports no such check)."""
    tab = dict(table)
    outcome = np.asarray(table["outcome"]).astype(str)
    status = np.asarray(table.get("status", np.full(outcome.size, "ok"))).astype(str)
    tab["status"] = np.where(outcome != "failed", "ok", status)
    return tab


def threshold_line(table: dict):
    """`(thresholds, fit)` of one group: the bracketed thresholds and the line through them
    (`None` when fewer than two p0 are bracketed, or when the threshold is the same at every
    p0, so that the line's B is undefined)."""
    th = closure_thresholds(table, group_by=GROUP_BY)
    p, lam, sig = threshold_points(th)
    if np.unique(np.round(p, 9)).size < 2:
        return th, None
    fit = fit_threshold_line(p, lam, sig, allow_flat=True)
    return th, fit if np.isfinite(fit.B) else None


def line_summary(fit) -> dict:
    """The JSON form of a `ThresholdFit` (or of its absence)."""
    if fit is None:
        return dict(A=None, A_stderr=None, B=None, B_stderr=None, n_points=0, chi2_dof=None)
    chi2_dof = fit.chi2_per_dof
    return dict(
        A=_num(fit.A),
        A_stderr=_num(fit.A_stderr),
        B=_num(fit.B),
        B_stderr=_num(fit.B_stderr),
        n_points=int(fit.n_points),
        chi2_dof=_num(chi2_dof),
    )


def mean_field_line(gamma: float, mean_field: dict) -> dict:
    """Eq. 10 as `A (B - p0)`: it is exactly linear in p0."""
    f = lambda p: float(theory_threshold(p, gamma, **mean_field))  # noqa: E731
    a = (f(3.0) - f(3.5)) / 0.5
    return dict(A=a, B=3.0 + f(3.0) / a)


def closure_law(table: dict, line, t_max: float) -> dict:
    """The closure-time law `t = C delta^-D` by the paper's method: each closed run at
    `delta = lambda_W - lambda_clo(p0)` on the *simulated* threshold line, the runs above the
    line whose closure is cut off by `t_max` (outcome partial) left out and counted, and the
    closed runs at or below the line counted; also the fit with a common shift of the line
    freed (a diagnostic of the censoring at `t_max`)."""
    lam = np.asarray(table["lambda_w"], dtype=float)
    p0 = np.asarray(table["p0"], dtype=float)
    t_close = np.asarray(table["closure_time"], dtype=float)
    outcome = np.asarray(table["outcome"]).astype(str)
    status_ok = np.asarray(table.get("status", np.full(lam.size, "ok"))).astype(str) == "ok"
    delta = lam - line(p0)
    closed = (outcome == "closed") & status_ok & np.isfinite(t_close) & (t_close > 0)
    use = closed & (delta > 0)
    out = dict(
        n_points=int(np.sum(use)),
        n_cut_off=int(np.sum((outcome == "partial") & status_ok & (delta > 0))),
        n_at_or_below_line=int(np.sum(closed & (delta <= 0))),
        t_max=t_max,
        delta_range=[_num(np.min(delta[use])), _num(np.max(delta[use]))] if use.any() else None,
    )
    if out["n_points"] < 3:
        return dict(out, C=None, C_stderr=None, D=None, D_stderr=None, fit=None)
    fit = fit_closure_times(delta[use], t_close[use], lambda_clo=0.0)
    out.update(
        C=_num(fit.C), C_stderr=_num(fit.C_stderr), D=_num(fit.D), D_stderr=_num(fit.D_stderr)
    )
    try:
        free = fit_closure_times(delta[use], t_close[use], lambda_clo=None, throw=False)
        out["free_shift"] = dict(
            shift=_num(free.lambda_clo),
            shift_stderr=_num(free.lambda_clo_stderr),
            C=_num(free.C),
            D=_num(free.D),
            D_stderr=_num(free.D_stderr),
            converged=bool(free.converged),
        )
    except ValueError as e:
        out["free_shift"] = dict(error=str(e))
    return dict(out, fit=fit, delta=delta, use=use)


def fit_phi_w(
    table: dict, t: np.ndarray, perimeter: np.ndarray, tissue, mean_field: dict, n_runs: int = 5
):
    """phi_W of the mean field (its time unit, Eq. 13) fitted to the simulated perimeter curves
    of up to `n_runs` closed runs spread over lambda_W at the median p0, each curve up to its
    closure (before the wound collapses). Returns `(values, summary)`."""
    from ..inference import FitData, fit

    rows = np.flatnonzero(np.asarray(table["outcome"]).astype(str) == "closed")
    if rows.size == 0:
        return [], dict(phi_w=None, n_curves=0)
    p0 = np.asarray(table["p0"], dtype=float)
    mid = np.unique(p0[rows])[len(np.unique(p0[rows])) // 2]
    rows = rows[np.isclose(p0[rows], mid)]
    rows = rows[np.argsort(np.asarray(table["lambda_w"], dtype=float)[rows])]
    rows = rows[
        np.unique(np.linspace(0, rows.size - 1, min(n_runs, rows.size)).round().astype(int))
    ]
    values = []
    for r in rows:
        t_close = float(table["closure_time"][r])
        keep = np.isfinite(perimeter[r]) & (t < 0.95 * t_close)
        if np.sum(keep) < 5:
            continue
        data = FitData.from_arrays(t[keep], perimeter=perimeter[r][keep])
        res = fit(
            data,
            tissue,
            model="meanfield",
            fit=("phi_w",),
            fixed=dict(
                gamma=float(table["gamma"][r]),
                p0=float(table["p0"][r]),
                lambda_w=float(table["lambda_w"][r]),
            ),
            start=dict(phi_w=1.0),
            **{k: v for k, v in mean_field.items() if k in ("rho", "rho_w")},
        )
        values.append(
            dict(
                run=int(table["run"][r]) if "run" in table else int(r),
                p0=float(table["p0"][r]),
                lambda_w=float(table["lambda_w"][r]),
                phi_w=_num(res.estimates["phi_w"]),
                phi_w_stderr=_num(res.stderr.get("phi_w", float("nan"))),
            )
        )
    got = [v["phi_w"] for v in values if v["phi_w"] is not None]
    summary = dict(
        phi_w=_num(np.median(got)) if got else None,
        phi_w_range=[_num(min(got)), _num(max(got))] if got else None,
        n_curves=len(got),
        p0=float(mid),
        curves=values,
    )
    return got, summary


def t1_gap(on: dict, off: dict) -> dict:
    """Thresholds with T1s off minus on, at the p0 both bracket (the family means where there
    are several networks)."""
    pa, la, _ = threshold_points(on)
    pb, lb, _ = threshold_points(off)
    a = dict(zip(np.round(pa, 6), la))
    d = [lb[i] - a[p] for i, p in enumerate(np.round(pb, 6)) if p in a]
    if not d:
        return dict(mean=None, min=None, max=None, n_p0=0)
    return dict(mean=_num(np.mean(d)), min=_num(np.min(d)), max=_num(np.max(d)), n_p0=len(d))


def t1_mask(table: dict, t1: bool) -> np.ndarray:
    """The rows of one T1 setting."""
    on = np.array([str(v).strip().lower() in ("true", "1") for v in table["t1"]])
    return on if t1 else ~on


def rows(table: dict, mask: np.ndarray) -> dict:
    """The table's rows where `mask`."""
    return {k: np.asarray(v)[mask] for k, v in table.items()}
