"""`FitResult`: what a fit found, from one evaluation of the model at the estimates.

The residuals, the predicted values, the likelihood and the curve drawn over the data come
from one evaluation of the model at the estimates (one `simulate` of the vertex model saved at
the data's times and a fine grid, or one mean-field solve); the standard errors from the
solver's Jacobian there; the profiles re-optimise the fit's own model (`_profile`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._domains import InputError
from ._data import FitData
from ._identify import Identifiability, identifiability
from ._likelihood import criteria, log_likelihood, n_estimated
from ._model import (
    FIT_PARAMETERS,
    RAMP_PARAMETERS,
    Model,
    meanfield_perimeter,
    model_times,
    natural,
    on_host,
    row_offsets,
)
from ._profile import default_se, profile_likelihood
from ._quality import bound_problems, data_noise, misfit
from ._solver import Solve

#: Points of the fitted curve drawn over the data (`FitResult.curve`), per curve.
CURVE_POINTS = 200
_N = len(FIT_PARAMETERS)
_SECONDS = {"s": 1.0, "min": 60.0, "h": 3600.0}


@dataclass
class FitContext:
    """What a profile likelihood needs of its fit: the model, the best solve, the noise model,
    the number of observations, the standard errors and the solver's limits."""

    model: Model
    best: Solve
    noise: str
    n: int
    stderr: dict
    max_iterations: int
    allow_unphysical: bool
    n_points: int

    def se(self, name: str, x_hat: float) -> float:
        return default_se(self.stderr, name, x_hat)


class FitResult(eqx.Module):
    """What `fit` returns.

    **Fields:**

    - `model`: `"vertex"` or `"meanfield"`; `tension`: `"constant"` or `"ramp"`; `names`: the
      fitted parameters (a per-curve one as `t_offset[curve]`).
    - `estimates`: `{name: value}` of the fitted parameters; `fixed`: the others used.
    - `stderr`: `{name: standard error}` (`None` where the data do not determine it:
      see `identifiability`); `correlation`: `(p, p)` correlations (NaN there);
      `covariance`: `(p, p)` (pseudo-inverse on the determined directions).
    - `predicted`: `(n, k)` the model at every observation (data units, normalised if asked),
      in the data's row order; `residuals`: `(n, k)` the weighted residuals `(y - m) / sigma`
      (`noise="rel"`: `(y - m) / max(|m|, floor)`) there (NaN where the model has no value:
      after it failed); `cost`: half their sum of squares; `sigma_scale`: the common residual
      scale used for the errors (1 when the data give `sigma`; else `sqrt(RSS / (n - p))`).
    - `noise`: `{"model": "abs" | "rel" | "given", "sigma": ..}` (the maximum-likelihood
      scale: in data units for "abs", a fraction of the value for "rel", None for "given");
      `log_likelihood` (maximised, the noise scale estimated), `aic`, `aicc`, `bic`,
      `n_estimated` (their k: the fitted parameters and the noise scale).
    - `status`: `"ok"` (or `"ok: "` and what the data leave undetermined) or why not, never
      an empty reason. `converged`: whether the fit ended at a minimum that describes the
      data (False in every case of "why not"; `vmjax fit` exits with 1).
    - `n_iterations`: solver steps over all starts; `n_rerecords`: how often the vertex
      model's schedule was recorded again with `simulate`; `n_starts`: the starts tried;
      `starts`: each one's `source` ("data", "given", "mean field", "pulled", "design k"),
      `start`, `estimates`, `cost`, `status`, `converged`, `failed`, `won`.
    - `identifiability`: an `Identifiability` (eigenvalues of `J^T J` in scaled parameters,
      the undetermined and the determined combinations).
    - `profiles`: `{name: profile}` of the profile likelihoods asked for (`profile`;
      `FitResult.profile(name)` computes others); `comparison`: with `compare`, every compared
      tension's criteria, the preferred one, the likelihood-ratio test and their `fits`.
    - `quality`: `{"noise": {measure: the data's noise}, "noise_ratio": {measure: residual RMS
      / noise}, "max_noise_ratio", "problems": [texts], "model_failure": text or None}`.
    - `data`: the `FitData` fitted (the window); `settings`: the units and options (JSON-able).
    - `curve`: `{"t": ..., measure: ...}` the fitted model on a fine grid of data times, in
      data units (NaN after a failure of the model; `"failed_at"`: the data time of the
      failure, or `None`), the first curve's, and `"curves": {label: {"t", measure}}` every
      curve's; from the same evaluation of the model as `residuals`.
    """

    model: str
    tension: str
    names: tuple
    estimates: dict
    fixed: dict
    stderr: dict
    correlation: np.ndarray
    covariance: np.ndarray
    predicted: np.ndarray
    residuals: np.ndarray
    cost: float
    sigma_scale: float
    noise: dict
    log_likelihood: float
    aic: float
    aicc: float | None
    bic: float
    n_estimated: int
    status: str
    converged: bool
    n_iterations: int
    n_rerecords: int
    n_starts: int
    starts: tuple
    identifiability: Identifiability
    data: FitData
    settings: dict
    curve: dict
    quality: dict
    profiles: dict
    comparison: dict | None = None
    context: Any = eqx.field(default=None, repr=False)

    def profile(self, name: str, n: int | None = None) -> dict:
        """The profile likelihood of the fitted parameter `name` (`n` points at most, the
        optimum included; default the fit's `profile_points`): its grid, `2 (log L_max -
        PL)`, the 95% interval (`None` on a side where it never passes 3.84: not identifiable
        there), how each side ended, and the J^T J interval beside it
        (`docs/inference.md`, "Profiles").

        **Raises:** `vmjax.ArgumentError` if `name` is not fitted or the fit holds no model
        (a result read back from a file)."""
        from .._domains import ArgumentError

        if name in self.profiles and n is None:
            return self.profiles[name]
        if self.context is None:
            raise ArgumentError("profile", name, "needs the fit's model (a result of vmjax.fit)")
        return profile_likelihood(self.context, name, n or self.context.n_points)

    @property
    def tau_mu(self) -> dict | None:
        """The fitted time scale as the data's time per tau_mu (`{"value", "stderr", "unit",
        "seconds"}`), where the data have a time unit."""
        unit = self.settings.get("time_unit")
        if unit is None:
            return None
        s = self.estimates.get("time_scale", self.fixed.get("time_scale"))
        se = self.stderr.get("time_scale")
        return dict(value=float(s), stderr=se, unit=unit, seconds=float(s) * _SECONDS[unit])

    def summary(self) -> dict[str, Any]:
        """JSON-able: estimates, stderr, correlation, status, identifiability, the predicted
        values and residuals (data units, aligned with the data's rows), the noise, the
        likelihood and criteria, the starts, the profiles and the comparison."""
        q = self.quality
        measures = [m for m in ("perimeter", "area") if m in self.data.values]
        observed = _observed(self)
        out = {
            "model": self.model,
            "tension": self.tension,
            "estimates": {k: float(v) for k, v in self.estimates.items()},
            "stderr": {k: _num(v) for k, v in self.stderr.items()},
            "correlation": [[_num(x) for x in row] for row in np.asarray(self.correlation)],
            "parameters": list(self.names),
            "fixed": {k: float(v) for k, v in self.fixed.items()},
            "status": self.status,
            "converged": self.converged,
            "cost": _num(self.cost),
            "sigma_scale": _num(self.sigma_scale),
            "n_observations": int(self.residuals.size),
            "n_iterations": self.n_iterations,
            "n_rerecords": self.n_rerecords,
            "n_starts": self.n_starts,
            "identifiability": self.identifiability.summary(),
            "quality": {
                "noise": {k: _num(v) for k, v in q["noise"].items()},
                "noise_ratio": {k: _num(v) for k, v in q["noise_ratio"].items()},
                "max_noise_ratio": q["max_noise_ratio"],
                "problems": list(q["problems"]),
                "model_failure": q["model_failure"],
            },
            "settings": self.settings,
            "predicted": {m: [_num(x) for x in self.predicted[:, j]] for j, m in
                          enumerate(measures)},
            "residuals": {m: [_num(x) for x in observed[:, j] - self.predicted[:, j]]
                          for j, m in enumerate(measures)},
            "noise": {k: (_num(v) if not isinstance(v, str) else v)
                      for k, v in self.noise.items()},
            "log_likelihood": _num(self.log_likelihood),
            "aic": _num(self.aic),
            "aicc": _num(self.aicc),
            "bic": _num(self.bic),
            "n_estimated": self.n_estimated,
            "tau_mu": self.tau_mu,
            "starts": [dict(s) for s in self.starts],
            "profiles": {k: _profile_json(v) for k, v in self.profiles.items()},
            "comparison": _comparison_json(self.comparison),
        }  # fmt: skip
        return out


def _num(x):
    return None if x is None or not np.isfinite(x) else float(x)


def _profile_json(p: dict) -> dict:
    out = dict(p)
    out["interval"] = None if p["interval"] is None else [_num(x) for x in p["interval"]]
    return out


def _comparison_json(c: dict | None):
    if c is None:
        return None
    return {k: v for k, v in c.items() if k != "fits"}


def observed(res: FitResult, measure: str) -> np.ndarray:
    """The observations of `measure` in the data's row order, normalised by each curve's first
    value if the fit normalised them."""
    data = res.data
    y = np.asarray(data.values[measure], dtype=np.float64)
    if res.settings.get("normalise"):
        first = np.empty(data.n)
        for c in range(len(data.curve_names)):
            sel = data.curve == c
            first[sel] = y[sel][np.argmin(data.t[sel])]
        y = y / first
    return y


def _observed(res: FitResult) -> np.ndarray:
    """The observations `(n, k)` in the data's row order, normalised as the fit did."""
    measures = [m for m in ("perimeter", "area") if m in res.data.values]
    return np.stack([observed(res, m) for m in measures], axis=-1)


def _bucket(n: int) -> int:
    return max(256, 1 << math.ceil(math.log2(max(n, 1))))


_MF_CURVE = eqx.filter_jit(meanfield_perimeter)


def model_series(model: Model, theta, ts, t_max: float | None = None):
    """The model's wound perimeter and area at the model times `ts` (sorted, unique) from one
    evaluation at `theta` (a `simulate` of the vertex model to `t_max`, the mean-field ODE),
    the reason it failed (or `None`) and the model time of the failure."""
    prob = model.prob
    ts = np.asarray(ts, dtype=np.float64)
    if prob.model == "meanfield":
        padded = np.concatenate([ts, np.full(_bucket(ts.size) - ts.size, ts[-1])])
        with on_host():
            p = _MF_CURVE(jnp.asarray(padded), jnp.asarray(theta), prob.mf, prob.tension)
            p = np.asarray(p)[: ts.size]
        failure = None if np.all(np.isfinite(p)) else "the mean field gives non-finite values"
        return {"perimeter": p, "area": float(prob.mf[3]) * p**2}, failure, None
    try:
        t_max = max(model.t_max(theta), float(ts[-1])) if t_max is None else t_max
        res = model.simulate(theta, t_max=t_max, save_ts=ts)
    except InputError as e:  # parameters the runs cannot take (e.g. a time far too long)
        nan = np.full(ts.size, np.nan)
        return {"perimeter": nan, "area": nan}, f"the model cannot run at the estimates: {e}", 0.0
    failed = res.outcome == "failed"
    series = {}
    for m, s in (("perimeter", res.wound_perimeter), ("area", res.wound_area)):
        v = np.interp(ts, res.t, s)  # exact: the run saved at `ts`
        v[ts > res.t_final] = np.nan if failed else s[-1]  # closed: the value at its end
        series[m] = v
    if not failed:
        return series, None, None
    return series, f"the model fails at the estimates: {res.status}", float(res.t_final)


def weighted_np(y, m, prob):
    """`(plain, fitted)` residuals (host): `(y - m) w`, or relative ones `(y - m) / M`; and
    those the fit minimises (the relative ones times the geometric mean of `M`)."""
    y, m = np.asarray(y), np.asarray(m)
    if prob.noise != "rel":
        r = (y - m) * np.asarray(prob.w)
        return r, r
    big = np.maximum(np.abs(m), np.asarray(prob.floor))
    r = (y - m) / big
    with np.errstate(invalid="ignore"):
        g = float(np.exp(np.mean(np.log(big))))
    return r, r * g


def _final_evaluation(setup, theta) -> dict:
    """The model at the estimates, once, at the data's rows and on a fine grid of each curve:
    the predicted values, the residuals (both in the data's row order) and the curves drawn
    over the data come from this one evaluation."""
    prob, data = setup.prob, setup.data
    curve = np.asarray(prob.curve)
    t = np.asarray(prob.t)
    offsets = np.broadcast_to(np.asarray(row_offsets(theta, prob)), t.shape)
    t_rows = np.asarray(model_times(theta, t, offsets), dtype=np.float64)
    grids = []
    for c in range(prob.n_curves):
        sel = curve == c
        t_lab = np.linspace(float(t[sel].min()), float(t[sel].max()), CURVE_POINTS)
        grids.append((t_lab, np.asarray(model_times(theta, t_lab, offsets[sel][0]))))
    ts = np.unique(np.concatenate([t_rows, *(g for _, g in grids)]))
    series, failure, t_fail = model_series(setup.model, theta, ts)
    first = np.asarray(prob.first)
    length = float(prob.length)
    scales = theta[_N + 1 :: 2][curve] if "scale" in prob.per_curve else np.ones(t.size)
    rows = []
    for m in prob.measures:
        v = series[m][np.searchsorted(ts, t_rows)]
        power = 1 if m == "perimeter" else 2
        with np.errstate(invalid="ignore", divide="ignore"):
            rows.append(v / v[first] if prob.normalise else v * (length * scales) ** power)
    predicted_sorted = np.stack(rows, axis=-1)
    drawn = {}
    for c, (t_lab, t_grid) in enumerate(grids):
        label = data.curve_names[c]
        entry = {"t": t_lab}
        row0 = int(first[np.flatnonzero(curve == c)[0]])
        sc = theta[_N + 2 * c + 1] if "scale" in prob.per_curve else 1.0
        for m in prob.measures:
            v = series[m][np.searchsorted(ts, t_grid)]
            power = 1 if m == "perimeter" else 2
            m0 = series[m][np.searchsorted(ts, t_rows[row0])]
            with np.errstate(invalid="ignore", divide="ignore"):
                entry[m] = v / m0 if prob.normalise else v * (length * sc) ** power
        drawn[label] = entry
    plain, fitted = weighted_np(prob.y, predicted_sorted, prob)
    back = np.empty_like(plain)
    back[setup.order] = plain
    predicted = np.empty_like(predicted_sorted)
    predicted[setup.order] = predicted_sorted
    s = float(theta[FIT_PARAMETERS.index("time_scale")])
    first_curve = drawn[data.curve_names[0]]
    curve_out = {k: v for k, v in first_curve.items()}
    t0 = float(offsets[curve == 0][0]) if np.any(curve == 0) else 0.0
    curve_out["failed_at"] = None if t_fail is None else t0 + s * t_fail
    curve_out["curves"] = drawn
    return dict(residuals=back, r_sorted=plain, r_fitted=fitted, predicted=predicted,
                curve=curve_out, failure=failure)  # fmt: skip


def _errors(setup, best: Solve, r_flat, s2_given: bool):
    """The Jacobian in natural units, the residual scale and the identifiability report."""
    prob, names = setup.prob, setup.prob.names
    # d theta / d u of each fitted coordinate, to put the Jacobian in natural units.
    with on_host():
        dtheta = np.asarray(jax.jacfwd(lambda v: natural(v, prob))(jnp.asarray(best.u)))
    idx = list(prob.index)
    j = best.jac @ np.linalg.pinv(dtheta[idx, :])
    n_obs, p = r_flat.size, len(names)
    s2 = 1.0 if s2_given else float(np.sum(r_flat**2) / max(n_obs - p, 1))
    return j, s2, identifiability(j, best.theta[idx], names, s2, scales=_scales(setup, best))


def _scales(setup, best) -> np.ndarray:
    """The magnitude of each fitted parameter for the identifiability report: its value, and
    for the location parameters at least a tenth of the data's span (in their units)."""
    prob = setup.prob
    t = np.asarray(prob.t)
    span = float(t.max() - t.min()) or 1.0
    s = float(best.theta[FIT_PARAMETERS.index("time_scale")])
    out = []
    for name, i in zip(prob.names, prob.index):
        v = abs(float(best.theta[i]))
        base = name.split("[")[0]
        if base == "t_offset":
            v = max(v, 0.1 * span)
        elif base == "t_on":
            v = max(v, 0.1 * span / s)
        out.append(v if v > 0 else 1.0)
    return np.asarray(out)


def _fixed(setup, theta) -> dict:
    """The parameters not fitted that the model used."""
    prob = setup.prob
    skip = set(RAMP_PARAMETERS) if prob.tension == "constant" else {"lambda_w"}
    skip |= {"phi_w"} if prob.model == "vertex" else {"k"}
    if "t_offset" in prob.per_curve:
        skip.add("t_offset")
    names = set(prob.names)
    return {n: float(theta[i]) for i, n in enumerate(FIT_PARAMETERS)
            if n not in names and n not in skip}  # fmt: skip


def result(setup, best: Solve, starts: list, n_iterations: int, all_failed: bool) -> FitResult:
    """The `FitResult` of the best solve (`all_failed`: every start failed)."""
    opts, prob, names = setup.opts, setup.prob, setup.prob.names
    theta = np.asarray(best.theta)
    final = _final_evaluation(setup, theta)
    r_sorted = final["r_sorted"]
    ok_final = bool(np.all(np.isfinite(r_sorted)))
    # The errors from the final evaluation's residuals where it has them all (they equal the
    # replay's to the solver's tolerance), else from the solver's.
    r_flat = final["r_fitted"].reshape(-1) if ok_final else best.r
    j, s2, report = _errors(setup, best, r_flat, setup.noise == "given")
    idx = list(prob.index)
    est = theta[idx]
    cov = report.covariance
    undetermined = np.asarray(report.undetermined_parameter, dtype=bool)
    se = {n: (None if undetermined[i] else float(np.sqrt(cov[i, i])))
          for i, n in enumerate(names)}  # fmt: skip
    d = np.sqrt(np.clip(np.diag(cov), 0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(d, d)
    corr[undetermined, :] = np.nan
    corr[:, undetermined] = np.nan
    # Does the end point describe the data? (Where the model could not be evaluated, the
    # residuals and the Jacobian say nothing: the status says why already.)
    w_noise = noise_weights(prob)
    noise = data_noise(prob.t, prob.y, w_noise, prob.first)
    ratio, bad_fit = misfit(r_sorted, noise, prob.measures, opts.noise.max_noise_ratio)
    problems = [final["failure"]] if final["failure"] else []
    if best.evaluated and not best.start_failed:
        # The Gauss-Newton step in natural units, on the determined directions only.
        step = -(report.covariance / s2) @ (j.T @ r_flat)
        problems += [bad_fit] if bad_fit else []
        bounds = {n: b for n, b in (opts.model.bounds or {}).items() if n in names}
        problems += bound_problems(names, est, step, bounds, opts.model.allow_unphysical)
    status = best.status
    if all_failed:
        status = f"every start failed ({len(starts)} tried); the best: {status}"
    if problems:
        status = "; ".join(problems) if status == "ok" else f"{status}; {'; '.join(problems)}"
    if report.undetermined and best.evaluated and status == "ok":
        status = f"ok: {report.undetermined[0]['text']}"
    elif report.undetermined and best.evaluated:
        status = f"{status}; {report.undetermined[0]['text']}"
    lik = _criteria(setup, r_flat, r_sorted if ok_final else None)
    settings = dict(opts.settings(), noise=setup.noise,
                    meanfield=dict(zip(("n_cells", "n_wound", "rho", "rho_w"),
                                       map(float, setup.mf))))  # fmt: skip
    residuals = final["residuals"]
    converged = bool(best.converged and not problems and not all_failed)
    ctx = FitContext(setup.model, best, setup.noise, int(r_flat.size), se,
                     opts.solver.max_iterations, opts.model.allow_unphysical,
                     opts.profiles.profile_points)  # fmt: skip
    res = FitResult(
        model=prob.model,
        tension=prob.tension,
        names=tuple(names),
        estimates={n: float(v) for n, v in zip(names, est)},
        fixed=_fixed(setup, theta),
        stderr=se,
        correlation=corr,
        covariance=cov,
        predicted=final["predicted"],
        residuals=residuals,
        cost=0.5 * float(np.sum(np.where(np.isfinite(residuals), residuals, 0.0) ** 2)),
        sigma_scale=float(np.sqrt(s2)),
        noise=dict(model=setup.noise, sigma=lik["sigma"]),
        log_likelihood=lik["ll"],
        aic=lik["aic"],
        aicc=lik["aicc"],
        bic=lik["bic"],
        n_estimated=lik["k"],
        status=status,
        converged=converged,
        n_iterations=int(n_iterations),
        n_rerecords=setup.model.n_rerecords,
        n_starts=len(starts),
        starts=tuple(starts),
        identifiability=report,
        data=setup.data,
        settings=settings,
        curve=final["curve"],
        quality=dict(
            noise=dict(zip(prob.measures, map(float, noise))),
            noise_ratio=dict(zip(prob.measures, map(float, ratio))),
            max_noise_ratio=opts.noise.max_noise_ratio,
            problems=tuple(problems),
            model_failure=final["failure"],
        ),
        profiles={},
        context=ctx,
    )
    if opts.profiles.profile and best.evaluated:
        profiles = {n: profile_likelihood(ctx, n, opts.profiles.profile_points)
                    for n in opts.profiles.profile}  # fmt: skip
        res = dataclasses.replace(res, profiles=profiles)
    return res


def noise_weights(prob):
    """The weights under which the data's own noise is estimated: the fit's, or for relative
    noise 1 / max(|y|, floor) (the noise as a fraction of the value)."""
    if prob.noise != "rel":
        return prob.w
    return 1.0 / np.maximum(np.abs(np.asarray(prob.y)), np.asarray(prob.floor))


def _criteria(setup, r_fitted, r_plain) -> dict:
    """The noise model's maximised log-likelihood, its scale (the relative noise's as a
    fraction of the value) and the criteria."""
    prob = setup.prob
    r = np.asarray(r_fitted).reshape(-1)
    n, p = r.size, len(prob.names)
    ll = log_likelihood(r, setup.noise, np.asarray(prob.w))
    k = n_estimated(p, setup.noise)
    sigma = None
    if setup.noise == "abs":
        sigma = math.sqrt(float(np.sum(r**2)) / n)
    elif setup.noise == "rel" and r_plain is not None:
        sigma = math.sqrt(float(np.sum(np.asarray(r_plain) ** 2)) / n)
    return dict(ll=ll, k=k, sigma=sigma, **criteria(ll, k, n))
