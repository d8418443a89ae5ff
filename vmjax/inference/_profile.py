"""Profile likelihoods: one parameter stepped on both sides of the optimum, the others
re-optimised at each point.

PL(x) = max over the other parameters of log L with the profiled one held at x; the 95%
interval is {x : 2 (log L_max - PL(x)) <= 3.84} (chi^2 with one degree of freedom). Each point
is a Levenberg-Marquardt solve of the other coordinates (`FixedCoordinate`: the fit's model
with one coordinate held, so that its compiled program serves), warm-started from its
neighbour; a side stops once the ratio passes 3.84, at a bound or where the model fails; a side
that stays below is *not identifiable* there (no bound is invented). Where the model is nearly
linear the interval is +- 1.96 standard errors; near a kink (a T1 appearing) or along a
near-degenerate direction it is not, which is why profiles are reported (`docs/inference.md`,
"Likelihood, profiles, comparison").
"""

from __future__ import annotations

import math

import numpy as np

from .._domains import DOMAINS, ArgumentError
from ._likelihood import CHI2_95, delta_chi2
from ._model import FixedCoordinate
from ._solver import SteppedLM

#: A side that ends below this (of `CHI2_95`'s 3.84) after all its points is flat there.
FLAT = 1.0


def _inside(name: str, x: float, prob, i: int, positive: bool, allow_unphysical: bool) -> bool:
    """Whether `x` is a value the fit may take: within the given bounds, positive where
    fitted through a logarithm, within the physical range (unless `allow_unphysical`)."""
    lo, hi = float(prob.lo[i]), float(prob.hi[i])
    if np.isfinite(lo) and np.isfinite(hi) and not lo < x < hi:
        return False
    if positive and not x > 0:
        return False
    dom = DOMAINS.get(name.split("[")[0])
    if dom is not None:
        try:
            dom.check(name, x, unphysical=allow_unphysical)
        except ArgumentError:
            return False
    return True


def _crossing(x0, d0, x1, d1) -> float:
    """Where the line through (x0, d0), (x1, d1) reaches `CHI2_95`."""
    return float(x0 + (x1 - x0) * (CHI2_95 - d0) / (d1 - d0)) if d1 != d0 else float(x1)


def _point(ctx, fc, solver, j, x, u_warm, rec):
    """One point of a profile: the others re-optimised with the profiled one at `x`, from
    `u_warm` and the recording `rec`. **Returns:** the `Solve` and its `2 (log L_max - PL)`."""
    model, best = ctx.model, ctx.best
    theta = np.array(best.theta, dtype=np.float64)
    theta[model.prob.index[j]] = x
    fc.u_j = float(model.to_u(theta)[j])
    model.rec = rec  # the neighbour's recording: most points keep its schedule
    sol = solver.solve(fc.to_theta(u_warm), keep_recording=True)
    return sol, delta_chi2(2 * sol.cost, 2 * best.cost, ctx.noise, ctx.n)


def _side(ctx, fc, solver, j, sign, h, per_side) -> tuple[list, list, str]:
    """One side of the profile: `(xs, deltas, how it ended)` ("crossed", "bound", "model
    fails", "flat": never above `FLAT`, or "points used up": below the 95% level when the
    points ran out, more points may reach it). Steps grow where the profile is flatter
    than the standard error predicts; a crossing far above the level is refined by
    bisection (within the points left)."""
    model, best = ctx.model, ctx.best
    i, positive = model.prob.index[j], model.prob.positive[j]
    name = model.labels[j]
    x_hat = float(best.theta[i])
    xs, ds = [], []
    u_warm = np.delete(np.asarray(best.u), j)
    rec = best.rec
    x = x_hat
    k = 0
    while k < per_side:
        x_new = x + sign * h
        if not _inside(name, x_new, model.prob, i, positive, ctx.allow_unphysical):
            return xs, ds, "bound"
        sol, d = _point(ctx, fc, solver, j, x_new, u_warm, rec)
        k += 1
        if not sol.evaluated:
            return xs, ds, "model fails"
        xs.append(x_new)
        ds.append(d)
        if d > CHI2_95:
            # Far above the level: bisect the last step while points are left.
            lo_x, lo_u, lo_rec = x, u_warm, rec
            hi_x, hi_d = x_new, d
            while k < per_side and hi_d > 2 * CHI2_95:
                mid = 0.5 * (lo_x + hi_x)
                sol_m, d_m = _point(ctx, fc, solver, j, mid, lo_u, lo_rec)
                k += 1
                if not sol_m.evaluated:
                    break
                xs.append(mid)
                ds.append(d_m)
                if d_m > CHI2_95:
                    hi_x, hi_d = mid, d_m
                else:
                    lo_x, lo_u, lo_rec = mid, np.asarray(sol_m.u), sol_m.rec
            order = np.argsort(np.abs(np.asarray(xs) - x_hat))
            return [xs[q] for q in order], [ds[q] for q in order], "crossed"
        u_warm, rec, x = np.asarray(sol.u), sol.rec, x_new
        # Flatter than the quadratic prediction: longer steps, so the points reach the level.
        if k >= 2 and d < 0.25 * ((x - x_hat) / ctx.se(name, x_hat)) ** 2:
            h *= 2.0
    # Below the level after every point: flat (it hardly rose), or the points ran out first.
    return xs, ds, "flat" if max(ds, default=0.0) < FLAT else "points used up"


def _profile_solver(ctx):
    """The fit's `FixedCoordinate` model and its solver, made once per fit: every profile of
    it shares one compilation of the solver's loop (the held coordinate is set per profile)."""
    cached = getattr(ctx, "_profile_solver", None)
    if cached is None:
        fc = FixedCoordinate(ctx.model, 0, 0.0)
        cached = (fc, SteppedLM(fc, ctx.max_iterations))
        ctx._profile_solver = cached
    return cached


def profile_likelihood(ctx, name: str, n_points: int = 15) -> dict:
    """The profile likelihood of the fitted parameter `name` (a label of the fit).

    **Arguments:** `ctx`, the fit's context (its model, its best solve, the noise model, the
    standard errors); `name`; `n_points`, the points at most, the optimum included.

    **Returns:** `{"grid": [..], "delta_chi2": [..], "interval": [lo, hi] (None on a side
    not identified) or None (neither), "identifiable": bool, "ends": {"lower", "upper"}: how
    each side ended ("crossed", "bound", "model fails", "flat", "points used up"), "estimate",
    "stderr",
    "wald_interval": +- 1.96 standard errors, "lower_cost_found": whether a point fitted
    better than the optimum}`.

    **Raises:** `vmjax.ArgumentError` if `name` is not fitted.
    """
    model = ctx.model
    labels = tuple(model.labels)
    if name not in labels:
        raise ArgumentError("profile", name, f"is not fitted (the fitted are {', '.join(labels)})")
    j = labels.index(name)
    x_hat = float(ctx.best.theta[model.prob.index[j]])
    se_known = ctx.stderr.get(name)
    per_side = max((int(n_points) - 1) // 2, 1)
    h = 2.6 * ctx.se(name, x_hat) / per_side
    fc, solver = _profile_solver(ctx)
    fc.j = j
    sides = {}
    for sign, key in ((-1, "lower"), (1, "upper")):
        sides[key] = _side(ctx, fc, solver, j, sign, h, per_side)
    model.rec = ctx.best.rec
    lo_x, lo_d, lo_end = sides["lower"]
    hi_x, hi_d, hi_end = sides["upper"]
    grid = [*reversed(lo_x), x_hat, *hi_x]
    delta = [*reversed(lo_d), 0.0, *hi_d]
    ends = {}
    for key, xs, ds, end in (("lower", lo_x, lo_d, lo_end), ("upper", hi_x, hi_d, hi_end)):
        px, pd = [x_hat, *xs], [0.0, *ds]
        ends[key] = None
        if end == "crossed":  # the first point above the level and its inner neighbour
            q = next(q for q in range(1, len(pd)) if pd[q] > CHI2_95)
            ends[key] = _crossing(px[q - 1], pd[q - 1], px[q], pd[q])
    interval = None if ends["lower"] is None and ends["upper"] is None else [
        ends["lower"], ends["upper"]
    ]  # fmt: skip
    wald = None if se_known is None else [x_hat - 1.96 * se_known, x_hat + 1.96 * se_known]
    return dict(
        grid=[float(x) for x in grid],
        delta_chi2=[float(d) for d in delta],
        interval=interval,
        identifiable=ends["lower"] is not None and ends["upper"] is not None,
        ends=dict(lower=lo_end, upper=hi_end),
        estimate=x_hat,
        stderr=se_known,
        wald_interval=wald,
        lower_cost_found=bool(min(delta) < -1e-6),
        level=CHI2_95,
    )


def default_se(stderr, name: str, x_hat: float) -> float:
    """The step scale of a profile: the standard error, else 10% of the value (or 0.1)."""
    se = stderr.get(name)
    if se is not None and math.isfinite(se) and se > 0:
        return float(se)
    return 0.1 * abs(x_hat) if x_hat else 0.1
