"""`fit`: gamma, p0, lambda_W (and time and length scales) from observed wound curves.

Least squares by optimistix's Levenberg-Marquardt on residuals `(y - m(t; theta)) / sigma`,
with `m` the vertex model (the exact replay of a recorded `simulate`, `exact_replay`) or the
mean field (`vmjax.theory.wound_perimeter_curve`). Parameters are fitted through positive or
bounded transforms; standard errors and correlations come from the Jacobian at the optimum, and
an identifiability report from the eigen-decomposition of `J^T J` in scaled parameters
(`docs/inference.md`, "Fitting").
"""

from __future__ import annotations

import contextlib
import math
import os
from typing import Any, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from .. import theory
from .._domains import ArgumentError, check, check_params
from ..dynamics import simulate
from ..mesh import Tissue
from ..physics import Params
from ._data import FitData, load_data
from ._exact import exact_replay
from ._identify import Identifiability, identifiability
from ._schedule import record

__all__ = ["fit", "FitResult", "FIT_PARAMETERS"]

#: Every parameter a fit may free, in the order of the parameter vector.
FIT_PARAMETERS = ("gamma", "p0", "lambda_w", "k", "phi_w", "time_scale", "t_offset")
_DEFAULTS = dict(gamma=1.429, p0=3.6, lambda_w=0.5, k=1.0, phi_w=1.0, time_scale=1.0, t_offset=0)
_POSITIVE = {"gamma", "p0", "lambda_w", "k", "phi_w", "time_scale"}
# A trial point where the recorded schedule does not hold gets this residual: Levenberg-
# Marquardt rejects the step and shrinks its trust region, so that it stays where the replay
# is the derivative of `simulate`.
_OUTSIDE = 1e3
# A solve stops when _STALL accepted steps together lowered its cost by less than _FTOL times
# the residuals' variance: the estimates are then within ~1% of a standard error of where
# more steps would take them.
_FTOL = 1e-4
_STALL = 5


class _Problem(eqx.Module):
    """The data and the fixed settings of one fit, as arrays (optimistix `args`)."""

    t: jax.Array  # (n,) data times, sorted
    y: jax.Array  # (n, k) observations (normalised if asked)
    w: jax.Array  # (n, k) 1 / sigma
    first: jax.Array  # (n,) the row of each curve's first observation
    values: jax.Array  # (P,) natural values of every parameter (the fixed ones are used)
    lo: jax.Array  # (P,) bounds (NaN: none)
    hi: jax.Array
    length: jax.Array  # the data's length unit per sqrt(A0) (1: model units)
    mf: jax.Array  # mean field: n_cells, n_wound, rho, rho_w
    names: tuple = eqx.field(static=True)  # the fitted parameters
    measures: tuple = eqx.field(static=True)
    normalise: bool = eqx.field(static=True)
    model: str = eqx.field(static=True)


@eqx.filter_jit
def _natural(u, prob: _Problem):
    """The full natural parameter vector from the fitted (transformed) coordinates `u`."""
    theta = prob.values
    for j, name in enumerate(prob.names):
        i = FIT_PARAMETERS.index(name)
        lo, hi = prob.lo[i], prob.hi[i]
        bounded = jnp.isfinite(lo) & jnp.isfinite(hi)
        if name in _POSITIVE:
            free = jnp.exp(u[j])
        else:
            free = u[j]
        box = jnp.where(bounded, lo + (hi - lo) * jax.nn.sigmoid(u[j]), free)
        theta = theta.at[i].set(box)
    return theta


def _free(theta: np.ndarray, names, lo, hi) -> np.ndarray:
    """The transformed coordinates of natural values (host)."""
    u = []
    for name in names:
        i = FIT_PARAMETERS.index(name)
        v = float(theta[i])
        if np.isfinite(lo[i]) and np.isfinite(hi[i]):
            x = np.clip((v - lo[i]) / (hi[i] - lo[i]), 1e-9, 1 - 1e-9)
            u.append(math.log(x / (1 - x)))
        elif name in _POSITIVE:
            u.append(math.log(max(v, 1e-12)))
        else:
            u.append(v)
    return np.array(u)


def _params(theta) -> Params:
    g, p0, lam, k = (theta[FIT_PARAMETERS.index(n)] for n in ("gamma", "p0", "lambda_w", "k"))
    return Params(gamma=g, p0=p0, lambda_w=lam, k=k)


def _model_times(theta, prob: _Problem):
    s = theta[FIT_PARAMETERS.index("time_scale")]
    t0 = theta[FIT_PARAMETERS.index("t_offset")]
    return jnp.maximum((prob.t - t0) / s, 0.0)


def _meanfield_perimeter(ts, theta, mf):
    """The mean-field wound perimeter at times `ts` (model units) at parameters `theta`, with
    the sizes `mf = (n_cells, n_wound, rho, rho_w)`."""
    n_cells, n_wound, rho, rho_w = mf
    return theory.wound_perimeter_curve(
        ts,
        theta[FIT_PARAMETERS.index("p0")],
        theta[FIT_PARAMETERS.index("lambda_w")],
        gamma=theta[FIT_PARAMETERS.index("gamma")],
        n_cells=n_cells,
        n_wound=n_wound,
        rho=rho,
        rho_w=rho_w,
        phi_w=theta[FIT_PARAMETERS.index("phi_w")],
    )


def _predict(theta, prob: _Problem, rec):
    """Model values `(n, k)` at the data times (data units), and whether they are valid."""
    ts = _model_times(theta, prob)
    if prob.model == "vertex":
        out = exact_replay(rec, _params(theta), ts)
        series = {"perimeter": out.wound_perimeter, "area": out.wound_area}
        valid = out.valid
    else:
        p = _meanfield_perimeter(ts, theta, prob.mf)
        series = {"perimeter": p, "area": prob.mf[3] * p**2}
        valid = jnp.array(True)
    cols = []
    for m in prob.measures:
        v = series[m]
        if prob.normalise:
            v = v / v[prob.first]
        else:
            v = v * (prob.length if m == "perimeter" else prob.length**2)
        cols.append(v)
    return jnp.stack(cols, axis=-1), valid


def _residuals_impl(u, args):
    """`(r, ok)`: the weighted residuals at `u` and whether the replay was valid there (where
    it is not, `r` is `_OUTSIDE` everywhere)."""
    prob, rec = args
    theta = _natural(u, prob)
    m, valid = _predict(theta, prob, rec)
    r = ((prob.y - m) * prob.w).reshape(-1)
    ok = valid & jnp.all(jnp.isfinite(r))
    return jnp.where(ok, r, _OUTSIDE), ok


# Counted (public equinox API), so that the tests can check that a fit whose T1 count changes
# between recordings does not retrace.
_residuals = eqx.debug.assert_max_traces(_residuals_impl, max_traces=None)


@eqx.filter_jit
def _residuals_and_jacobian(u, args):
    """`(r, dr/du)` in one forward-mode pass (one compilation serves the solver, the costs of
    the re-recorded points and the Jacobian of the errors)."""

    def f(v):
        r, ok = _residuals(v, args)
        return r, (r, ok)

    jac, (r, ok) = jax.jacfwd(f, has_aux=True)(u)
    return r, jac, ok


def _evaluate(u, prob: _Problem, rec) -> tuple[np.ndarray, np.ndarray, bool]:
    """`_residuals_and_jacobian` at `u` on the host CPU: numpy `(r, dr/du)` and the validity.

    The fit's model always runs there: Levenberg-Marquardt reaches it through
    `jax.pure_callback`, which runs on the host CPU, and every other evaluation (costs of
    re-recorded points, the errors at the optimum) uses the same device so that one
    compilation serves them all. One replay is a sequential, latency-bound computation; an
    accelerator pays off for batches (`vmjax.sweep`)."""
    with _on_host() as cpu:
        r, jac, ok = _residuals_and_jacobian(jax.device_put(np.asarray(u), cpu), (prob, rec))
        return np.asarray(r), np.asarray(jac), bool(ok)


@contextlib.contextmanager
def _on_host():
    """JAX's default device set to the host CPU, as inside `jax.pure_callback`: the fit's
    simulations and replays all run under it, so that each is compiled once (the default
    device is part of JAX's compilation cache key)."""
    cpu = jax.local_devices(backend="cpu")[0]
    with jax.default_device(cpu):
        yield cpu


class FitResult(eqx.Module):
    """What `fit` returns.

    **Fields:**

    - `model`: `"vertex"` or `"meanfield"`; `names`: the fitted parameters.
    - `estimates`: `{name: value}` of the fitted parameters; `fixed`: the others used.
    - `stderr`: `{name: standard error}` (`None` where the data do not determine it:
      see `identifiability`); `correlation`: `(p, p)` correlations (NaN there);
      `covariance`: `(p, p)` (pseudo-inverse on the determined directions).
    - `residuals`: `(n, k)` `(y - m) / sigma` at the optimum; `cost`: half their sum of
      squares; `sigma_scale`: the common residual scale used for the errors (1 when the
      data give `sigma`; else `sqrt(RSS / (n - p))`).
    - `status`: `"ok"` or why not; `converged`: whether Levenberg-Marquardt converged.
    - `n_iterations`: solver steps over all restarts; `n_rerecords`: how often the vertex
      model's schedule was recorded again with `simulate`; `n_starts`.
    - `identifiability`: an `Identifiability` (eigenvalues of `J^T J` in scaled parameters,
      the undetermined and the determined combinations).
    - `data`: the `FitData` fitted (the window); `settings`: the units and options (JSON-able).
    - `curve`: `{"t": ..., measure: ...}` the fitted model on a fine grid, in data units.
    """

    model: str
    names: tuple
    estimates: dict
    fixed: dict
    stderr: dict
    correlation: np.ndarray
    covariance: np.ndarray
    residuals: np.ndarray
    cost: float
    sigma_scale: float
    status: str
    converged: bool
    n_iterations: int
    n_rerecords: int
    n_starts: int
    identifiability: Identifiability
    data: FitData
    settings: dict
    curve: dict

    def summary(self) -> dict[str, Any]:
        """JSON-able: estimates, stderr, correlation, status, identifiability and the rest."""

        def num(x):
            return None if x is None or not np.isfinite(x) else float(x)

        return {
            "model": self.model,
            "estimates": {k: float(v) for k, v in self.estimates.items()},
            "stderr": {k: num(v) for k, v in self.stderr.items()},
            "correlation": [[num(x) for x in row] for row in np.asarray(self.correlation)],
            "parameters": list(self.names),
            "fixed": {k: float(v) for k, v in self.fixed.items()},
            "status": self.status,
            "converged": self.converged,
            "cost": float(self.cost),
            "sigma_scale": float(self.sigma_scale),
            "n_observations": int(self.residuals.size),
            "n_iterations": self.n_iterations,
            "n_rerecords": self.n_rerecords,
            "n_starts": self.n_starts,
            "identifiability": self.identifiability.summary(),
            "settings": self.settings,
        }


def fit(
    data: FitData | str | os.PathLike,
    tissue: Tissue | None = None,
    *,
    model: Literal["vertex", "meanfield"] = "vertex",
    fit: tuple = ("p0", "lambda_w"),
    fixed: dict | None = None,
    start: dict | None = None,
    n_starts: int = 1,
    bounds: dict | None = None,
    time_unit: str | None = None,
    t_offset: float | Literal["fit"] | None = None,
    cell_area: float | None = None,
    normalise: bool = False,
    t_start: float | None = None,
    t_end: float | None = None,
    n_cells: int | None = None,
    n_wound: int | None = None,
    rho: float | None = None,
    rho_w: float | None = None,
    rtol: float = 1e-8,
    max_iterations: int = 200,
    max_rerecords: int = 200,
    seed: int = 0,
    allow_unphysical: bool = False,
    **simulate_kwargs,
) -> FitResult:
    r"""Fit the model's parameters to observed wound perimeter and/or area curves.

    Minimises $\sum_i ((y_i - m(t_i; \theta)) / \sigma_i)^2$ over the parameters in `fit` with
    optimistix's Levenberg-Marquardt. `model="vertex"` simulates `tissue` and replays the
    recorded run with every event located (`exact_replay`), so that the Jacobian is that of
    `simulate`; wherever the solver evaluates the model at parameters where the recorded
    schedule of T1s no longer holds, the run is recorded again there (`n_rerecords`), so that
    the solver always sees the residuals of `simulate` itself.
    `model="meanfield"` uses the mean-field ODE (`vmjax.theory.wound_perimeter_curve`), whose
    friction `phi_w` only multiplies time: fix it (default 1) or fit it, never together with a
    free time scale. The vertex fit starts from the mean-field fit unless `start` is given.

    Units: model times are in tau_mu and lengths in sqrt(A0). `time_unit` (e.g. `"s"`) says
    the data's times are in another unit and frees `time_scale` (data time units per tau_mu);
    `t_offset` shifts the model's t = 0 (the ablation) to that data time (`"fit"` frees it);
    `cell_area` (the mean cell area in the data's length unit squared) converts lengths;
    `normalise=True` divides each curve, and the model, by its first value in the window.
    Samples after the model's wound has closed compare with its closed value: the measure at
    closure (1/64 of the initial area by default, its perimeter then), or 0 after a collapse.

    **Arguments:**

    - `data`: a `FitData` or the path of a CSV file (`load_data`).
    - `tissue`: the wounded `Tissue` of the vertex model (for the mean field, its sizes and
      isoperimetric ratios are read from it when given).
    - `model`: `"vertex"` (default) or `"meanfield"`.
    - `fit`: the parameters to fit, among `FIT_PARAMETERS` (`time_scale` and `t_offset` are
      added by `time_unit` and `t_offset="fit"`).
    - `fixed`: values of the parameters not fitted (defaults: gamma 1.429, k 1, phi_w 1).
    - `start`: starting values (default: the mean-field fit for the vertex model, else
      p0 = 3.6, lambda_W = 0.5); `n_starts`: restarts from perturbed starts (the best kept).
    - `bounds`: `{name: (lo, hi)}` box constraints (through a sigmoid); parameters without
      bounds that must be positive go through a logarithm.
    - `time_unit`, `t_offset`, `cell_area`, `normalise`, `t_start`, `t_end`: as above.
    - `n_cells`, `n_wound`, `rho`, `rho_w`: the mean field's sizes (default: from `tissue`,
      else 225, 1 and the regular hexagon's ratio).
    - `rtol`: the tolerance of the simulations and replays (derivatives need tighter ones than
      values; `docs/inference.md`).
    - `max_iterations`, `max_rerecords`: limits of each solve's steps and of the fit's
      re-recordings (each costs one `simulate`).
    - `allow_unphysical`: as for `simulate` (the starting point and the estimates).
    - `**simulate_kwargs`: passed to `simulate` (e.g. `t1`, `l_min`).

    **Returns:** a `FitResult`.

    **Raises:** `ValueError` (an `ArgumentError` where it names an argument) for malformed
    data, unknown parameters, fewer observations than parameters, a vertex fit without a
    tissue, or bad options.
    """
    data = load_data(data) if not isinstance(data, FitData) else data
    data = data.window(t_start, t_end)
    names = _fitted_names(fit, time_unit, t_offset, model)
    if data.n_residuals <= len(names):
        raise ValueError(
            f"{data.source}: {data.n_residuals} observations for {len(names)} parameters "
            f"({', '.join(names)}): a fit needs more observations than parameters"
        )
    if model == "vertex" and not isinstance(tissue, Tissue):
        raise ArgumentError("tissue", tissue, "a vertex-model fit needs the wounded tissue")
    if tissue is not None and not tissue.has_wound:
        raise ArgumentError("tissue", "a tissue without a wound", "must have a wound")
    values = dict(_DEFAULTS)
    values.update(fixed or {})
    if t_offset is not None and t_offset != "fit":
        values["t_offset"] = float(t_offset)
    lo, hi = _bounds(bounds)
    mf = _meanfield_sizes(tissue, n_cells, n_wound, rho, rho_w)
    prob = _problem(data, names, values, lo, hi, cell_area, normalise, model, mf)
    opts = dict(rtol=float(rtol), atol=float(rtol) * 1e-2, **simulate_kwargs)
    if start is None and model == "vertex" and {"p0", "lambda_w"} & set(names):
        start = _meanfield_start(data, tissue, names, values, bounds, mf, time_unit, t_offset,
                                 cell_area, normalise)  # fmt: skip
    theta0 = np.array([values[n] if start is None or n not in start else start[n]
                       for n in FIT_PARAMETERS], dtype=np.float64)  # fmt: skip
    for n in names:
        if start is None or n not in start:
            theta0[FIT_PARAMETERS.index(n)] = values[n]
    check_params(_params(theta0), allow_unphysical)
    runner = _Runner(prob, tissue, opts, max_iterations, max_rerecords)
    rng = np.random.default_rng(seed)
    best = None
    for k in range(max(1, int(n_starts))):
        th = theta0.copy()
        if k:
            for n in names:
                i = FIT_PARAMETERS.index(n)
                th[i] = th[i] * (1 + 0.15 * rng.standard_normal()) if n in _POSITIVE else th[i]
        outcome = runner.solve(th)
        if best is None or outcome["cost"] < best["cost"]:
            best = outcome
    return _result(runner, best, data, names, values, model, n_starts,
                   dict(time_unit=time_unit, cell_area=cell_area, normalise=normalise,
                        t_offset=t_offset, t_start=t_start, t_end=t_end, rtol=rtol,
                        meanfield=dict(zip(("n_cells", "n_wound", "rho", "rho_w"),
                                           map(float, mf)))))  # fmt: skip


def _fitted_names(fit, time_unit, t_offset, model) -> tuple:
    names = list(fit)
    for n in names:
        if n not in FIT_PARAMETERS:
            raise ArgumentError("fit", n, f"must name parameters among {list(FIT_PARAMETERS)}")
    if len(set(names)) != len(names):
        raise ArgumentError("fit", names, "names a parameter twice")
    if time_unit is not None and "time_scale" not in names:
        names.append("time_scale")
    if t_offset == "fit" and "t_offset" not in names:
        names.append("t_offset")
    if model not in ("vertex", "meanfield"):
        raise ArgumentError("model", model, "must be 'vertex' or 'meanfield'")
    if model == "vertex" and "phi_w" in names:
        raise ArgumentError("fit", "phi_w", "is a parameter of the mean field only")
    if model == "meanfield" and "k" in names:
        raise ArgumentError("fit", "k", "is not a parameter of the mean field")
    if "phi_w" in names and "time_scale" in names:
        raise ArgumentError(
            "fit",
            "phi_w and time_scale",
            "only their ratio is determined (phi_w multiplies time): fix one",
        )
    if not names:
        raise ArgumentError("fit", names, "names no parameter")
    return tuple(names)


def _bounds(bounds):
    lo = np.full(len(FIT_PARAMETERS), np.nan)
    hi = np.full(len(FIT_PARAMETERS), np.nan)
    for name, (a, b) in (bounds or {}).items():
        if name not in FIT_PARAMETERS:
            raise ArgumentError("bounds", name, f"must name parameters among {FIT_PARAMETERS}")
        if not (np.isfinite(a) and np.isfinite(b) and a < b):
            raise ArgumentError("bounds", (a, b), f"for {name} must be two increasing numbers")
        lo[FIT_PARAMETERS.index(name)], hi[FIT_PARAMETERS.index(name)] = a, b
    return lo, hi


def _meanfield_sizes(tissue, n_cells, n_wound, rho, rho_w) -> np.ndarray:
    if tissue is not None:
        n_c = tissue.n_cells + tissue.n_wound_cells
        n_w = max(tissue.n_wound_cells, 1)
        r = float(theory.tissue_rho(tissue.vertices, tissue.cells))
        r_w = float(theory.polygon_rho(tissue.vertices[list(tissue.wound)]))
    else:
        n_c, n_w, r, r_w = 225, 1, float(theory.regular_polygon_rho(6)), None
    n_c = n_c if n_cells is None else check("n_cells", n_cells)
    n_w = n_w if n_wound is None else check("n_wound", n_wound)
    r = r if rho is None else float(rho)
    r_w = (r if r_w is None else r_w) if rho_w is None else float(rho_w)
    return np.array([n_c, n_w, r, r_w], dtype=np.float64)


def _problem(data, names, values, lo, hi, cell_area, normalise, model, mf) -> _Problem:
    order = np.lexsort((data.curve, data.t))  # sorted times (exact_replay samples in order)
    t = data.t[order]
    measures = tuple(m for m in ("perimeter", "area") if m in data.values)
    y = np.stack([data.values[m][order] for m in measures], axis=-1)
    sig = (
        np.ones_like(y) if data.sigma is None else np.repeat(data.sigma[order, None], y.shape[1], 1)
    )
    curve = data.curve[order]
    first = np.array([np.flatnonzero(curve == c)[np.argmin(t[curve == c])] for c in curve])
    if normalise:
        if np.any(y[first] <= 0):
            raise ValueError(f"{data.source}: cannot normalise a curve whose first value is 0")
        # Given sigmas scale with their curve; without them the residuals are unit-weighted.
        y0 = y[first]
        y = y / y0
        sig = sig / y0 if data.sigma is not None else np.ones_like(y)
    length = 1.0
    if cell_area is not None:
        length = math.sqrt(check("cell_area", cell_area))
    return _Problem(
        t=jnp.asarray(t),
        y=jnp.asarray(y),
        w=jnp.asarray(1.0 / sig),
        first=jnp.asarray(first),
        values=jnp.asarray([float(values[n]) for n in FIT_PARAMETERS]),
        lo=jnp.asarray(lo),
        hi=jnp.asarray(hi),
        length=jnp.asarray(length),
        mf=jnp.asarray(mf),
        names=tuple(names),
        measures=measures,
        normalise=bool(normalise),
        model=model,
    )


def _meanfield_start(data, tissue, names, values, bounds, mf, time_unit, t_offset, cell_area,
                     normalise) -> dict:  # fmt: skip
    """The vertex fit's start: a quick mean-field fit of the same parameters (phi_w fixed to 1
    unless time is free, then fitted in its place)."""
    mf_names = tuple(n for n in names if n in ("gamma", "p0", "lambda_w"))
    if time_unit is None and "time_scale" not in names:
        mf_names = (*mf_names, "phi_w")
    try:
        res = fit(
            data,
            tissue,
            model="meanfield",
            fit=mf_names,
            fixed={k: v for k, v in values.items() if k not in mf_names},
            bounds=bounds,
            time_unit=time_unit,
            t_offset=t_offset,
            cell_area=cell_area,
            normalise=normalise,
            n_cells=int(mf[0]),
            n_wound=int(mf[1]),
            rho=float(mf[2]),
            rho_w=float(mf[3]),
            allow_unphysical=True,
        )
    except (ValueError, RuntimeError):
        return {}
    est = dict(res.estimates)
    est.pop("phi_w", None)
    # Keep a start inside the physical range and the vertex model's reach.
    est = {k: v for k, v in est.items() if np.isfinite(v)}
    if "p0" in est:
        est["p0"] = float(np.clip(est["p0"], 2.5, 4.5))
    if "lambda_w" in est:
        est["lambda_w"] = float(np.clip(est["lambda_w"], 1e-3, 10.0))
    return est


class _Runner:
    """Levenberg-Marquardt solves over the model's residuals, which for the vertex model are
    those of `simulate` itself, evaluated through the exact replay of a recording."""

    def __init__(self, prob: _Problem, tissue, opts, max_iterations, max_rerecords):
        self.prob, self.tissue, self.opts = prob, tissue, opts
        self.max_iterations, self.max_rerecords = int(max_iterations), int(max_rerecords)
        self.n_rerecords = 0
        self.n_iterations = 0
        self.failures: list[str] = []  # why the model could not be evaluated (distinct)
        self.failures_seen: list[str] = []  # every such evaluation
        # Tolerances on the (log) parameters: 1e-6 relative is far below any standard error.
        self.solver = optx.LevenbergMarquardt(rtol=1e-6, atol=1e-6)
        self.rec = None
        self.costs: dict[bytes, float] = {}  # the cost at each point the solver evaluated
        self._fn = self._residual_fn()
        bound = dict(fn=self._fn, args=None, options={}, tags=frozenset())
        self._step = eqx.filter_jit(eqx.Partial(self.solver.step, **bound))
        self._terminate = eqx.filter_jit(eqx.Partial(self.solver.terminate, **bound))

    def t_max(self, theta) -> float:
        """The simulations' end: past the last observation (in model time), by half."""
        s = float(theta[FIT_PARAMETERS.index("time_scale")])
        t0 = float(theta[FIT_PARAMETERS.index("t_offset")])
        t_model = (float(np.max(np.asarray(self.prob.t))) - t0) / s
        return float(f"{max(1.5 * t_model, 0.5):.3g}")

    def record(self, theta):
        if self.prob.model != "vertex":
            return None
        with _on_host():
            result = simulate(
                self.tissue, _params(theta), self.t_max(theta), allow_unphysical=True, **self.opts
            )
        if result.outcome == "failed":
            raise RuntimeError(f"the vertex model failed at the fit's parameters: {result.status}")
        return record(result, capacity=None)

    def evaluate(self, u) -> tuple[np.ndarray, np.ndarray, bool]:
        """`(r, dr/du, ok)` of `simulate` at `u`: the replay of the current recording where its
        schedule of events holds there, else of a new recording made at `u` (at most
        `max_rerecords` of them in a fit; past that, or where the model fails, `ok` is False
        and the residuals are `_OUTSIDE`, which the solver rejects)."""
        u = np.asarray(u, dtype=np.float64)
        if self.rec is not None or self.prob.model != "vertex":
            r, jac, ok = _evaluate(u, self.prob, self.rec)
            if ok or self.prob.model != "vertex":
                return r, jac, ok
        if self.n_rerecords >= self.max_rerecords:
            note = f"the schedule kept changing: no new recording after {self.max_rerecords}"
            self.failures_seen.append(note)
            if note not in self.failures:
                self.failures.append(note)
            return np.full(self.prob.y.size, _OUTSIDE), np.zeros((self.prob.y.size, u.size)), False
        try:
            rec = self.record(np.asarray(_natural(jnp.asarray(u), self.prob)))
        except (RuntimeError, ValueError) as e:  # the model fails or leaves its domain there
            self.failures_seen.append(str(e))
            if str(e) not in self.failures:
                self.failures.append(str(e))
            return np.full(self.prob.y.size, _OUTSIDE), np.zeros((self.prob.y.size, u.size)), False
        self.n_rerecords += self.rec is not None  # a start's first recording is not counted
        self.rec = rec
        return _evaluate(u, self.prob, rec)

    def _residual_fn(self):
        """The residuals as Levenberg-Marquardt sees them: each evaluation runs `evaluate`
        (values and forward-mode Jacobian in one compiled program, about 1.2 replays, and a
        new recording where the schedule moved) through `jax.pure_callback`, behind a
        `jax.custom_jvp` whose tangent is that Jacobian. optimistix then compiles only its own
        loop around the model, which is compiled once; and the solver sees one function, the
        residuals of `simulate`, whichever recording computed them (`docs/inference.md`,
        "Fitting")."""
        n_res, n_par = int(self.prob.y.size), len(self.prob.names)
        shapes = (
            jax.ShapeDtypeStruct((n_res,), jnp.float64),
            jax.ShapeDtypeStruct((n_res, n_par), jnp.float64),
        )

        def host(u):
            r, jac, _ = self.evaluate(u)
            self.costs[np.asarray(u, dtype=np.float64).tobytes()] = 0.5 * float(np.sum(r**2))
            return r, jac

        @jax.custom_jvp
        def model(u):
            return jax.pure_callback(host, shapes, u)[0]

        @model.defjvp
        def model_jvp(primals, tangents):
            (u,), (du,) = primals, tangents
            r, jac = jax.pure_callback(host, shapes, u)
            return r, jac @ du

        return lambda u, args: (model(u), None)  # (residuals, aux) as the solvers take them

    def solve(self, theta0) -> dict:
        """One Levenberg-Marquardt solve from `theta0`, stepped from Python (optimistix's
        `init` / `step` / `terminate`) so that it also stops once the cost no longer falls:
        along a combination the data do not determine the cost is flat to rounding, and
        optimistix's own test (both the step and the change of the residuals below 1e-6)
        would let the solver crawl along it for hundreds of steps. The solve stops at the
        first of: optimistix's test; the last `_STALL` accepted steps together lowering the
        cost by less than `_FTOL` of the residuals' variance; `max_iterations` steps."""
        prob = self.prob
        theta = np.asarray(theta0, dtype=np.float64)
        u = jnp.asarray(_free(theta, prob.names, np.asarray(prob.lo), np.asarray(prob.hi)))
        self.rec = None
        self.failures, self.failures_seen = [], []
        solver, fn, options, tags = self.solver, self._fn, {}, frozenset()
        f_struct = jax.ShapeDtypeStruct((int(prob.y.size),), jnp.float64)
        state = solver.init(fn, u, None, options, f_struct, None, tags)
        done, result = self._terminate(y=u, state=state)
        self.costs = {}
        costs = [0.5 * float(np.sum(self.evaluate(u)[0] ** 2))]  # of the accepted points
        failed = [len(self.failures_seen)]  # failed evaluations up to each accepted point
        stalled = blocked = False
        # cost * 2 / (n - p) is the residuals' variance s^2: a decrease below _FTOL s^2
        # moves the estimates by ~sqrt(_FTOL) of a standard error.
        stall = _FTOL * 2 / max(int(prob.y.size) - len(prob.names), 1)
        n = 0
        while not bool(done) and n < self.max_iterations:
            u_prev = np.asarray(u)
            u, state, _ = self._step(y=u, state=state)
            done, result = self._terminate(y=u, state=state)
            n += 1
            if np.array_equal(np.asarray(u), u_prev):  # rejected: the damping grows
                continue
            costs.append(self.costs.get(np.asarray(u).tobytes(), costs[-1]))
            failed.append(len(self.failures_seen))
            if len(costs) > _STALL and costs[-1 - _STALL] - costs[-1] <= stall * costs[-1]:
                stalled = True
                break
        self.n_iterations += n
        u = np.asarray(u)
        r, jac, ok = self.evaluate(u)
        # Stuck against parameters where the model fails (cells fold, say) rather than at a
        # minimum: the recent steps were cut short by such points, and a Gauss-Newton step
        # would still lower the cost by more than 1e-6 of it.
        k = min(_STALL, len(failed) - 1)
        if k > 0 and failed[-1] - failed[-1 - k] >= k:
            g = jac.T @ r
            predicted = 0.5 * float(g @ (np.linalg.pinv(jac.T @ jac) @ g))
            blocked = predicted > 1e-6 * 0.5 * float(np.sum(r**2))
        converged = not blocked and (stalled or (bool(done) and result == optx.RESULTS.successful))
        status = "ok"
        if blocked:
            status = ("stopped at the edge of the parameters where the model can be evaluated, "
                      f"not at a minimum: {self.failures_seen[-1]}")  # fmt: skip
        elif not converged:
            why = optx.RESULTS[result] if bool(done) else f"{self.max_iterations} steps reached"
            status = f"Levenberg-Marquardt did not converge: {why}"
        if not ok:
            status = "the model cannot be evaluated at the optimum: " + "; ".join(self.failures)
        theta = np.asarray(_natural(jnp.asarray(u), prob))
        cost = 0.5 * float(np.sum(r**2))
        return dict(u=u, theta=theta, rec=self.rec, r=r, jac=jac, cost=cost, status=status,
                    converged=converged and ok)  # fmt: skip


def _result(runner, best, data, names, values, model, n_starts, settings) -> FitResult:
    prob, u = runner.prob, jnp.asarray(best["u"])
    r, j_u = best["r"], best["jac"]
    theta = np.asarray(best["theta"])
    # d theta / d u of each fitted coordinate, to put the Jacobian in natural units.
    dtheta = np.asarray(jax.jacfwd(lambda v: _natural(v, prob))(u))
    idx = [FIT_PARAMETERS.index(n) for n in names]
    j = j_u @ np.linalg.pinv(dtheta[idx, :])
    n_obs, p = r.size, len(names)
    given_sigma = data.sigma is not None
    s2 = 1.0 if given_sigma else float(np.sum(r**2) / max(n_obs - p, 1))
    est = theta[idx]
    report = identifiability(j, est, names, s2)
    cov = report.covariance
    se = {n: (None if report.undetermined_parameter[i] else float(np.sqrt(cov[i, i])))
          for i, n in enumerate(names)}  # fmt: skip
    d = np.sqrt(np.clip(np.diag(cov), 0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(d, d)
    corr[np.asarray(report.undetermined_parameter), :] = np.nan
    corr[:, np.asarray(report.undetermined_parameter)] = np.nan
    status = best["status"]
    if report.undetermined:
        status = (status + "; " if status != "ok" else "") + report.undetermined[0]["text"]
        status = status if best["status"] != "ok" else "ok: " + report.undetermined[0]["text"]
    return FitResult(
        model=model,
        names=tuple(names),
        estimates={n: float(v) for n, v in zip(names, est)},
        fixed={n: float(theta[FIT_PARAMETERS.index(n)]) for n in FIT_PARAMETERS if n not in names},
        stderr=se,
        correlation=corr,
        covariance=cov,
        residuals=r.reshape(-1, len(prob.measures)),
        cost=0.5 * float(np.sum(r**2)),
        sigma_scale=float(np.sqrt(s2)),
        status=status,
        converged=best["converged"],
        n_iterations=runner.n_iterations,
        n_rerecords=runner.n_rerecords,
        n_starts=int(n_starts),
        identifiability=report,
        data=data,
        settings=settings,
        curve=_curve(runner, theta, data),
    )


def _curve(runner, theta, data) -> dict:
    """The fitted model on a fine grid of data times (data units), for figures."""
    prob = runner.prob
    t_lab = np.linspace(float(data.t.min()), float(data.t.max()), 200)
    s = theta[FIT_PARAMETERS.index("time_scale")]
    t0 = theta[FIT_PARAMETERS.index("t_offset")]
    t_model = np.maximum((t_lab - t0) / s, 0.0)
    if prob.model == "vertex":
        # The recording's own settings (its t_max and save grid): no new compilation.
        with _on_host():
            res = simulate(runner.tissue, _params(theta), runner.t_max(theta),
                           allow_unphysical=True, **runner.opts)  # fmt: skip
        series = {
            "perimeter": np.interp(t_model, res.t, res.wound_perimeter),
            "area": np.interp(t_model, res.t, res.wound_area),
        }
    else:
        mf = tuple(float(x) for x in prob.mf)
        p = np.asarray(_meanfield_perimeter(np.sort(t_model), theta, mf))
        series = {"perimeter": p, "area": mf[3] * p**2}
    out = {"t": t_lab}
    for m in prob.measures:
        v = series[m]
        if prob.normalise:
            v = v / v[0]
        else:
            v = v * (float(prob.length) if m == "perimeter" else float(prob.length) ** 2)
        out[m] = v
    return out
