"""`fit`: the model's parameters (and time and length scales) from observed wound curves.

Least squares by optimistix's Levenberg-Marquardt on residuals `(y - m(t; theta)) / sigma` (or
relative ones), with `m` the vertex model (the exact replay of a recorded `simulate`,
`exact_replay`) or the mean field (`vmjax.theory.wound_perimeter_curve`), a constant or ramped
wound tension. Parameters are fitted through positive or bounded transforms; standard errors
and correlations come from the Jacobian at the optimum, an identifiability report from the
eigen-decomposition of `J^T J` in scaled parameters, profile likelihoods and a comparison of
tensions on request (`docs/inference.md`, "Fitting"). The pieces: `_options` (the options, by
concern), `_model` (the residuals over recordings), `_solver` (the stepped Levenberg-Marquardt
loop), `_starts` (where the solves start), `_quality` (whether the end point describes the
data), `_likelihood` (the noise model's likelihood, the criteria, the comparison), `_profile`
(profile likelihoods), `_result` (the `FitResult`); here, the front that puts them together:
the checks of the data against the options, the problem, the starts and the solves.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import os
from dataclasses import dataclass, field

import numpy as np

from .. import theory
from .._domains import ArgumentError, DataError, InputError, check_params
from ..mesh import Tissue
from ._data import FitData, curve_starts, load_data, row_location
from ._likelihood import comparison
from ._model import (
    FIT_PARAMETERS,
    PARAMETER_DEFAULTS,
    PER_CURVE,
    POSITIVE,
    RAMP_PARAMETERS,
    Model,
    Problem,
    model_params,
    offset_index,
    scale_index,
)
from ._options import FitOptions, option_table, options_doc
from ._quality import data_noise, misfit
from ._result import FitResult, model_series, noise_weights, result
from ._solver import SteppedLM
from ._starts import (
    START_BOX,
    box,
    curve_scales,
    curve_shape,
    design,
    match_time,
    pulled,
    with_offsets,
)

# The data's largest value may be this many times the model's initial wound perimeter (its
# square for areas) at most, or its inverse at least: beyond, the data are in another unit.
_SCALE_RATIO = 100.0
# A relative noise's sigma is proportional to max(|m|, floor): floor = this times the largest
# value of the measure (a closed wound's zeros would otherwise weigh infinitely).
_REL_FLOOR = 0.01
_N = len(FIT_PARAMETERS)


@dataclass
class Setup:
    """What one fit works with (host): the options, the data (its window), the tissue, the
    mean field's sizes, the `Problem` and its row order, the `Model`, the labels of the fitted
    coordinates and the natural parameter vector of the fixed values."""

    opts: FitOptions
    data: FitData
    tissue: Tissue | None
    mf: np.ndarray
    prob: Problem
    order: np.ndarray
    model: Model
    values: np.ndarray
    noise: str
    mean_field: dict = field(default_factory=dict)  # the vertex start's mean-field estimates

    @property
    def labels(self) -> tuple:
        return self.prob.names


def fit(
    data: FitData | str | os.PathLike,
    tissue: Tissue | None = None,
    *,
    options: FitOptions | None = None,
    **keywords,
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
    free time scale. The wound tension is constant (`lambda_w`) or a ramp (`vmjax.Ramp`:
    `lambda_0`, `lambda_1`, `t_on`, `t_ramp`, each fitted or fixed; `tension="ramp"`).

    Starts: every fitted parameter not in `start` starts from the data (the time scale from
    the curve's half-time, a ramp's rise from its recoil peak, the vertex model's p0 and
    tensions from a mean-field fit); a start where the model fails is replaced by the next
    (the mean field's estimates, a point pulled inwards, a space-filling design), and
    `n_starts` solves are kept, the best winning (`FitResult.starts` lists them all).

    Units: model times are in tau_mu and lengths in sqrt(A0). `time_unit` (`"s"`, `"min"` or
    `"h"`) says the data's times are in another unit and frees `time_scale` (data time units
    per tau_mu); `t_offset` puts the model's t = 0 (the ablation) at that data time (`"fit"`
    frees it; `per_curve=("t_offset",)` frees one per curve, `("scale",)` a length scale per
    curve); `cell_area` (the mean cell area in the data's length unit squared) converts
    lengths; `normalise=True` divides each curve, and the model, by its first value in the
    window. Samples after the model's wound has closed compare with its closed value: the
    measure at closure (1/64 of the initial area by default, its perimeter then), or 0 after a
    collapse. The noise is `noise="abs"` (a common sigma), `"rel"` (proportional to the
    value) or the data's `sigma` column; its likelihood gives `log_likelihood`, AIC, AICc, BIC,
    the profiles (`profile=(...)`, `FitResult.profile`) and the comparison of tensions
    (`compare=("constant", "ramp")`).

    The end point is checked: the residuals against the noise the data show (estimated from
    neighbouring samples) and each estimate against its physical range and the bounds; a fit
    that fails either says so in `status`, with `converged=False`.

    **Arguments:**

    - `data`: a `FitData` or the path of a CSV file (`load_data`).
    - `tissue`: the wounded `Tissue` of the vertex model (for the mean field, its sizes and
      isoperimetric ratios are read from it when given).
    - `options`: a `FitOptions` (every option below, grouped by concern); the keywords given
      besides it override its values.
    - `**keywords`: the options, flat, and the keyword arguments of `simulate` (e.g. `t1`,
      `l_min`, `atol`) for every run of the vertex model:

    {options}

    **Returns:** a `FitResult` (with `compare`, the preferred tension's, whose `comparison`
    holds every one's criteria and fit).

    **Raises:** `vmjax.DataError` for malformed data, data that cannot be fitted (fewer
    observations than parameters, more than `max_observations`, sizes that are all zero or in
    another unit than the model's, observations before the ablation); `vmjax.ArgumentError`
    for an option outside its domain, unknown parameters, a vertex fit without a tissue.
    """
    opts = FitOptions.create(options, **keywords)
    data = load_data(data) if not isinstance(data, FitData) else data
    if opts.model.compare:
        return _compare(data, tissue, opts)
    setup = _setup(data, tissue, opts)
    best, starts, n_iterations = _solve_starts(setup)
    return result(setup, best, starts, n_iterations, all_failed=not _usable(best))


def _usable(outcome) -> bool:
    return bool(outcome.evaluated and not outcome.start_failed)


def _describes(setup: Setup, outcome) -> bool:
    """Whether a solve ended where its residuals are within `max_noise_ratio` of the noise the
    data show (the quality check of the result, on the solver's own residuals)."""
    limit = setup.opts.noise.max_noise_ratio
    if not _usable(outcome) or limit is None:
        return _usable(outcome)
    prob = setup.prob
    r = np.asarray(outcome.r).reshape(prob.y.shape)
    if prob.noise == "rel":  # back to fractions of the value (the data's geometric mean)
        big = np.maximum(np.abs(np.asarray(prob.y)), np.asarray(prob.floor))
        r = r / float(np.exp(np.mean(np.log(big))))
    noise = data_noise(prob.t, prob.y, noise_weights(prob), prob.first)
    _, bad = misfit(r, noise, prob.measures, limit)
    return bad is None and bool(outcome.converged)


def _solve_starts(setup: Setup):
    """Solves from the starts in turn (`docs/inference.md`, "Starts"): the data-driven (or
    given) one first; unless it ends at a good fit (`n_starts` of them), the others (the mean
    field's, one pulled inwards, a space-filling design) are screened by their cost, those
    where the model fails are set aside, and the rest solved from the cheapest, until
    `n_starts` good fits or `max_starts` solves. **Returns:** `(best, starts, n_iterations)`."""
    opts = setup.opts
    wanted = opts.starts.n_starts or (3 if setup.prob.model == "meanfield" else 1)
    solver = SteppedLM(setup.model, opts.solver.max_iterations)
    starts, best, n_iterations, n_good, n_solved = [], None, 0, 0, 0
    candidates = _candidates(setup)

    def solve(source, theta):
        nonlocal best, n_iterations, n_good, n_solved
        outcome = solver.solve(theta)
        n_solved += 1
        n_iterations += outcome.n_iterations
        n_good += _describes(setup, outcome)
        starts.append(_start_record(setup, source, theta, outcome))
        key = (_usable(outcome), -outcome.cost)
        if best is None or key > (_usable(best[0]), -best[0].cost):
            best = (outcome, len(starts) - 1)

    solve(*next(candidates))
    if n_good < wanted and n_solved < opts.starts.max_starts:
        screened = []
        for source, theta in candidates:
            cost, why = _screen(setup, theta)
            if why is None:
                screened.append((cost, len(screened), source, theta))
            else:
                starts.append(_failed_record(setup, source, theta, why))
        for _, _, source, theta in sorted(screened):
            if n_good >= wanted or n_solved >= opts.starts.max_starts:
                break
            solve(source, theta)
    outcome, won = best
    starts[won]["won"] = True
    return outcome, starts, n_iterations


def _screen(setup: Setup, theta) -> tuple[float, str | None]:
    """The cost of the model at a start, or why the start fails there (one evaluation)."""
    model = setup.model
    model.start()
    r, jac, ok = model.evaluate(model.to_u(theta))
    if not ok:
        return math.inf, f"the model cannot be evaluated at the start: {model.failures_seen[-1]}"
    norms = np.linalg.norm(jac, axis=0)
    dead = [n for n, c in zip(setup.labels, norms) if not c > 1e-12 * max(norms.max(), 1e-300)]
    if dead:
        return math.inf, f"the model does not respond to {', '.join(dead)} at the start"
    return 0.5 * float(np.sum(r**2)), None


def _signature():
    """`fit`'s signature with every option a keyword of its own (for `help` and editors)."""
    sig = inspect.signature(fit)
    own = [p for p in sig.parameters.values() if p.kind != inspect.Parameter.VAR_KEYWORD]
    options = [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=f.default)
               for name, (_, f) in option_table().items()]  # fmt: skip
    rest = inspect.Parameter("simulate_kwargs", inspect.Parameter.VAR_KEYWORD)
    return sig.replace(parameters=[*own, *options, rest])


fit.__doc__ = fit.__doc__.replace("{options}", options_doc())
fit.__signature__ = _signature()


def _compare(data, tissue, opts: FitOptions) -> FitResult:
    """Every tension of `compare` fitted to the same data (each with its own data-driven
    start), and the preferred one's result with the comparison."""
    fits = {}
    for tension in opts.model.compare:
        fits[tension] = fit(data, tissue, options=opts.for_tension(tension))
    nested = ("constant", "ramp") if {"constant", "ramp"} <= set(fits) else None
    table = comparison(fits, nested)
    table["fits"] = fits
    return dataclasses.replace(fits[table["preferred"]], comparison=table)


# ------------------------------------------------------------------------------ the problem
def _setup(data: FitData, tissue, opts: FitOptions) -> Setup:
    """The checks of the data against the options, the problem, and the model."""
    data = data.window(opts.data.t_start, opts.data.t_end)
    names = opts.fitted_names()
    if tissue is not None and not isinstance(tissue, Tissue):
        raise ArgumentError("tissue", type(tissue).__name__, "must be a vmjax.Tissue")
    if opts.model.model == "vertex" and tissue is None:
        raise ArgumentError("tissue", None, "a vertex-model fit needs the wounded tissue")
    if tissue is not None and not tissue.has_wound:
        raise ArgumentError("tissue", "a tissue without a wound", "must have a wound")
    noise = opts.noise.noise
    if data.sigma is not None and noise is not None:
        raise ArgumentError(
            "noise", noise, "the data give a sigma column: their sigmas are the noise (drop one)"
        )
    noise = noise or ("given" if data.sigma is not None else "abs")
    n_curves = len(data.curve_names)
    values = dict(PARAMETER_DEFAULTS)
    values.update(opts.model.fixed or {})
    if opts.data.t_offset not in (None, "fit"):
        values["t_offset"] = float(opts.data.t_offset)
    theta = np.array([values[n] for n in FIT_PARAMETERS] + [values["t_offset"], 1.0] * n_curves)
    labels, index = list(names), [FIT_PARAMETERS.index(n) for n in names]
    for base in PER_CURVE:
        if base in opts.data.per_curve:
            for c, label in enumerate(data.curve_names):
                labels.append(f"{base}[{label or c}]")
                index.append(offset_index(c) if base == "t_offset" else scale_index(c))
    mf = _meanfield_sizes(tissue, opts.model)
    _check_data(data, labels, values, opts, mf)
    prob, order = _problem(data, tuple(labels), tuple(index), theta, opts, mf, noise)
    rtol = opts.model.rtol
    simulate_options = {"atol": rtol * 1e-2, **opts.simulate, "rtol": rtol}
    model = Model(prob, tissue, simulate_options, opts.solver.max_rerecords)
    return Setup(opts, data, tissue, mf, prob, order, model, theta, noise)


def _meanfield_sizes(tissue, opts) -> np.ndarray:
    """The mean field's `(n_cells, n_wound, rho, rho_w)`: the options', else the tissue's, else
    225 cells, a one-cell wound and the regular hexagon's ratio."""
    if tissue is not None:
        n_c = tissue.n_cells + tissue.n_wound_cells
        n_w = max(tissue.n_wound_cells, 1)
        # A periodic tissue's cells and wound are measured on their unwrapped outlines.
        r = float(theory.tissue_rho(tissue.vertices, tissue.cells, box=tissue.box))
        r_w = float(theory.polygon_rho(tissue.outline(tissue.wound)))
    else:
        n_c, n_w, r, r_w = 225, 1, float(theory.regular_polygon_rho(6)), None
    n_c = n_c if opts.n_cells is None else opts.n_cells
    n_w = n_w if opts.n_wound is None else opts.n_wound
    r = r if opts.rho is None else opts.rho
    r_w = (r if r_w is None else r_w) if opts.rho_w is None else opts.rho_w
    return np.array([n_c, n_w, r, r_w], dtype=np.float64)


def _check_data(data: FitData, names, values, opts: FitOptions, mf) -> None:
    """What a fit needs of its data beyond a well-formed file: enough observations and not too
    many, sizes that are not all zero and in the model's units, no observation before the
    ablation (`docs/inference.md`, "Data")."""
    src = data.source
    if data.n_residuals <= len(names):
        raise DataError(
            f"{src}: {data.n_residuals} observations for {len(names)} parameters "
            f"({', '.join(names)}): a fit needs more observations than parameters"
        )
    limit = opts.data.max_observations
    if data.n > limit:
        k = math.ceil(data.n / limit)
        raise DataError(
            f"{src}: {data.n} observations in the fit window, more than the {limit} a fit takes "
            f"(max_observations): subsample the curve (every {k}th row keeps "
            f"{math.ceil(data.n / k)}) or fit a shorter window (t_start, t_end)"
        )
    for m, v in data.values.items():
        if not np.any(v > 0):
            raise DataError(
                f"{src}: every {m} value in the fit window is 0: a wound closed throughout "
                "leaves nothing to fit"
            )
    if opts.data.t_offset != "fit" and "t_offset" not in opts.data.per_curve:
        t0 = values["t_offset"]
        if np.all(data.t < t0):
            raise ArgumentError(
                "t_offset",
                t0,
                f"is after every observation (the last at t = {data.t.max():g} in {src}): the "
                "ablation, the model's t = 0, must come before the data",
            )
        before = np.flatnonzero(data.t < t0)
        if before.size:
            i = int(before[0])
            raise DataError(
                f"{row_location(data, i, 't')}: t = {data.t[i]:g} is before the ablation (the "
                f"model's t = 0, at data time {t0:g}), where the model has no wound: fit a window "
                "that starts after it (t_start), or place the ablation (t_offset)"
            )
    if not opts.data.normalise and "scale" not in opts.data.per_curve:
        _check_scale(data, opts, mf)


def _check_scale(data: FitData, opts: FitOptions, mf) -> None:
    """The data's sizes against the model's initial wound, in the data's units: a ratio beyond
    `_SCALE_RATIO` means the data are in another unit than the model's."""
    length = 1.0 if opts.data.cell_area is None else math.sqrt(opts.data.cell_area)
    p_init = math.sqrt(mf[1] / mf[3])
    unit = "sqrt(A0)" if opts.data.cell_area is None else "data units"
    for m, v in data.values.items():
        power = 1 if m == "perimeter" else 2
        init = (p_init * length) ** power if m == "perimeter" else mf[1] * length**2
        ratio = float(np.max(v)) / init
        if ratio > _SCALE_RATIO**power or ratio < _SCALE_RATIO**-power:
            raise DataError(
                f"{data.source}: the largest {m} ({np.max(v):g}) is {ratio:.3g} times the "
                f"model's initial wound {m} ({init:.3g} {unit}{'^2' * (power - 1)}): the data "
                "are in another unit; give the mean cell area in the data's units (cell_area) "
                "or normalise the curves (normalise)"
            )


def _problem(data: FitData, labels, index, theta, opts: FitOptions, mf, noise):
    """The `Problem` (rows sorted by time: `exact_replay` samples in order) and that order."""
    import jax.numpy as jnp

    order = np.lexsort((data.curve, data.t))
    t = data.t[order]
    measures = tuple(m for m in ("perimeter", "area") if m in data.values)
    y = np.stack([data.values[m][order] for m in measures], axis=-1)
    sig = (
        np.ones_like(y) if data.sigma is None else np.repeat(data.sigma[order, None], y.shape[1], 1)
    )
    first = curve_starts(data.curve[order], t)
    if opts.data.normalise:
        zero = np.flatnonzero(np.any(y[first] <= 0, axis=1))
        if zero.size:
            i = int(order[first[zero[0]]])
            raise DataError(
                f"{row_location(data, i)}: cannot normalise a curve whose first value is 0"
            )
        # Given sigmas scale with their curve; without them the residuals are unit-weighted.
        y0 = y[first]
        y = y / y0
        sig = sig / y0 if data.sigma is not None else np.ones_like(y)
    length = 1.0 if opts.data.cell_area is None else math.sqrt(opts.data.cell_area)
    lo = np.full(theta.size, np.nan)
    hi = np.full(theta.size, np.nan)
    for name, (a, b) in (opts.model.bounds or {}).items():
        lo[FIT_PARAMETERS.index(name)], hi[FIT_PARAMETERS.index(name)] = a, b
        if name == "t_offset":  # bounds every curve's own offset too
            lo[_N::2], hi[_N::2] = a, b
    positive = tuple(label.split("[")[0] in POSITIVE for label in labels)
    prob = Problem(
        t=jnp.asarray(t),
        y=jnp.asarray(y),
        w=jnp.asarray(1.0 / sig),
        first=jnp.asarray(first),
        curve=jnp.asarray(data.curve[order]),
        values=jnp.asarray(theta),
        lo=jnp.asarray(lo),
        hi=jnp.asarray(hi),
        length=jnp.asarray(length),
        mf=jnp.asarray(mf),
        floor=jnp.asarray(_REL_FLOOR * np.max(np.abs(y), axis=0)),
        index=tuple(int(i) for i in index),
        positive=positive,
        names=tuple(labels),
        n_curves=len(data.curve_names),
        per_curve=tuple(opts.data.per_curve),
        measures=measures,
        normalise=bool(opts.data.normalise),
        model=opts.model.model,
        tension=opts.tension(),
        noise=noise,
    )
    return prob, order


# ------------------------------------------------------------------------------ the starts
def _start_record(setup: Setup, source: str, theta, outcome) -> dict:
    """One tried start, for `FitResult.starts`: where it came from, its values, and what its
    solve gave."""
    labels, index = setup.labels, setup.prob.index
    return dict(
        source=source,
        start={n: float(theta[i]) for n, i in zip(labels, index)},
        estimates={n: float(outcome.theta[i]) for n, i in zip(labels, index)},
        cost=float(outcome.cost) if outcome.evaluated else None,
        status=outcome.status,
        converged=bool(outcome.converged),
        failed=bool(outcome.start_failed or not outcome.evaluated),
        n_iterations=int(outcome.n_iterations),
        won=False,
    )


def _failed_record(setup: Setup, source: str, theta, why: str) -> dict:
    """A start set aside at the screening (the model fails there): not solved."""
    labels, index = setup.labels, setup.prob.index
    return dict(source=source, start={n: float(theta[i]) for n, i in zip(labels, index)},
                estimates=None, cost=None, status=why, converged=False, failed=True,
                n_iterations=0, won=False)  # fmt: skip


def _given(setup: Setup) -> tuple[np.ndarray, set]:
    """The fixed values with the given start put in, and the labels it gives (a per-curve
    parameter by its base name gives every curve's)."""
    theta = setup.values.copy()
    given = setup.opts.starts.start or {}
    labels, index = setup.labels, setup.prob.index
    fitted = set(labels) | {n.split("[")[0] for n in labels}
    named = set()
    for key, v in given.items():
        if key not in fitted:
            raise ArgumentError(
                "start", key, f"is not fitted (the fitted are {', '.join(labels)}): fix it instead"
            )
        bounds = (setup.opts.model.bounds or {}).get(key)
        if bounds and not bounds[0] < v < bounds[1]:
            raise ArgumentError("start", v, f"for {key} must lie inside its bounds {bounds}")
        for label, i in zip(labels, index):
            if label == key or label.split("[")[0] == key and "[" in label:
                theta[i] = v
                named.add(label)
    check_params(model_params(theta, setup.prob.tension), setup.opts.model.allow_unphysical)
    return theta, named


def _first_curve(setup: Setup):
    """The rows of the first curve with three samples or more (sorted), for the shape."""
    prob = setup.prob
    curve = np.asarray(prob.curve)
    for c in range(prob.n_curves):
        rows = np.flatnonzero(curve == c)
        if rows.size >= 3:
            return rows
    return np.flatnonzero(curve == curve[0])


def _series_fn(setup: Setup):
    """The model's first measure at model times, as `match_time` takes it (`None` where the
    model fails)."""
    measure = setup.prob.measures[0]

    def series(theta, tau):
        values, failure, _ = model_series(setup.model, theta, tau, t_max=float(tau[-1]))
        return None if failure else values[measure]

    return series


def _time_start(setup: Setup, theta, named: set, ramp_times=None) -> tuple[np.ndarray, bool]:
    """The data-driven time scale, offset and ramp times (those not given), and each curve's
    scale (`per_curve`); and whether the time scale was matched (True if it is not fitted)."""
    prob = setup.prob
    labels = set(setup.labels)
    rows = _first_curve(setup)
    t = np.asarray(prob.t)[rows]
    y = np.asarray(prob.y)[rows, 0]
    shape = curve_shape(t, y)
    i0 = FIT_PARAMETERS.index("t_offset")
    offset_free = ("t_offset" in labels and "t_offset" not in named) or any(
        n.startswith("t_offset[") and n not in named for n in labels
    )
    if offset_free:  # one frame before the first sample
        theta[i0] = t[0] - (t[1] - t[0] if t.size > 1 else 0.0)
        theta = with_offsets(theta, theta[i0], prob.n_curves)
    fit_scale = "time_scale" in labels and "time_scale" not in named
    ramp = tuple(n for n in ("t_on", "t_ramp") if n in labels and n not in named)
    matched = True
    if fit_scale or ramp:
        theta, matched = match_time(
            theta,
            shape,
            _series_fn(setup),
            fit_scale=fit_scale,
            ramp=ramp,
            t0=float(theta[i0]),
            ramp_times=ramp_times,
        )
    if any(n.startswith("scale[") and n not in named for n in labels):
        theta = _scale_start(setup, theta)
    return theta, matched or not fit_scale


def _scale_start(setup: Setup, theta) -> np.ndarray:
    """Each curve's scale from the ratio of its first value to the model's there."""
    prob = setup.prob
    first = np.asarray(prob.first)
    curve = np.asarray(prob.curve)
    t = np.asarray(prob.t)
    rows = [int(np.flatnonzero(curve == c)[0]) for c in range(prob.n_curves)]
    s = theta[FIT_PARAMETERS.index("time_scale")]
    t0 = [theta[offset_index(c)] if "t_offset" in prob.per_curve else
          theta[FIT_PARAMETERS.index("t_offset")] for c in range(prob.n_curves)]  # fmt: skip
    tau = np.array([max((t[first[r]] - t0[c]) / s, 0.0) for c, r in enumerate(rows)])
    ts = np.unique(tau)
    values, failure, _ = model_series(setup.model, theta, ts, t_max=max(float(ts[-1]), 0.5))
    if failure:
        return theta
    m = values[prob.measures[0]][np.searchsorted(ts, tau)]
    unit = float(prob.length) ** (2 if prob.measures[0] == "area" else 1)
    y_first = np.asarray(prob.y)[[first[r] for r in rows], 0]
    return curve_scales(theta, prob, m * unit, y_first, prob.n_curves)


def _meanfield_prefit(setup: Setup, theta, named: set) -> dict:
    """The vertex start's mean-field fit of the same parameters (phi_w fitted in place of the
    time scale when time is not free), its estimates kept inside the vertex model's reach; the
    ramp's times as durations in data units."""
    opts = setup.opts
    names = opts.fitted_names()
    mf_names = tuple(n for n in names if n != "k")
    if "time_scale" not in names:
        mf_names = (*mf_names, "phi_w")
    other = {"ramp": ("lambda_w",), "constant": RAMP_PARAMETERS}[setup.prob.tension]
    fixed = {n: float(theta[i]) for i, n in enumerate(FIT_PARAMETERS)
             if n not in mf_names and n not in other and n != "k"}  # fmt: skip
    start = {k: v for k, v in (opts.starts.start or {}).items() if k in mf_names or "[" in k}
    mf = setup.mf
    try:
        res = fit(setup.data, setup.tissue, options=opts, model="meanfield", fit=mf_names,
                  tension=setup.prob.tension, fixed=fixed, start=start or None, n_starts=2,
                  max_starts=3, profile=(), compare=(), n_cells=int(mf[0]),
                  n_wound=int(mf[1]), rho=float(mf[2]), rho_w=float(mf[3]),
                  allow_unphysical=True)  # fmt: skip
    except (InputError, RuntimeError):
        return {}
    est = {k: v for k, v in res.estimates.items() if np.isfinite(v) and k != "phi_w"}
    # Inside the ranges where the vertex model is started (`_starts.START_BOX`).
    for k in ("p0", "lambda_w", "lambda_1", "lambda_0", "gamma"):
        if k in est:
            est[k] = float(np.clip(est[k], *START_BOX[k]))
    s = est.get("time_scale", res.fixed.get("time_scale", 1.0))
    ramp = {k: est.pop(k) * s for k in ("t_on", "t_ramp") if k in est}
    return dict(estimates=est, ramp_times=ramp or None, status=res.status)


def _data_start(setup: Setup, use_given: bool = True) -> tuple[str, np.ndarray]:
    """The data-driven start (`docs/inference.md`, "Starts"), with the given values (unless
    `use_given` is False)."""
    theta, named = _given(setup)
    if not use_given:
        theta, named = setup.values.copy(), set()
    prob, labels = setup.prob, setup.labels
    index = dict(zip(labels, prob.index))
    if "lambda_0" in labels and "lambda_0" not in named:  # positive: not at 0
        theta[index["lambda_0"]] = 0.05 * theta[FIT_PARAMETERS.index("lambda_1")]
    model_names = {"gamma", "p0", "lambda_w", "lambda_0", "lambda_1"} & set(labels)
    source = ("given" if not named < set(labels) else "given + data") if named else "data"
    if prob.model == "vertex" and model_names - named:
        # p0 and the tensions from the mean field; the time scale and a ramp's times from
        # the curve's shape against the vertex model (the mean field's times are its own).
        pre = _meanfield_prefit(setup, theta, named)
        setup.mean_field = pre
        mf_theta = theta.copy()
        for k, v in pre.get("estimates", {}).items():
            if k in index and k not in named and k not in ("time_scale", "t_offset"):
                mf_theta[index[k]] = v
        out, matched = _time_start(setup, mf_theta, named)
        if matched:
            return source, out
        # The vertex model fails (or never closes) at the mean field's values: the defaults.
        out, matched = _time_start(setup, theta, named)
        if matched:
            return source + " (the defaults: the model fails at the mean field's values)", out
        return source + " (time scale from the mean field)", _fallback_scale(setup, mf_theta)
    if prob.model == "meanfield" and model_names - named:
        return source, _best_of_grid(setup, theta, named)
    out, matched = _time_start(setup, theta, named)
    return source, out if matched else _fallback_scale(setup, out)


def _fallback_scale(setup: Setup, theta) -> np.ndarray:
    """Where no time scale could be matched: the mean field's estimate, else the data's time
    to their level as one tau_mu."""
    theta = np.array(theta, dtype=np.float64)
    if "time_scale" not in setup.labels:
        return theta
    i_s = FIT_PARAMETERS.index("time_scale")
    est = setup.mean_field.get("estimates", {})
    if "time_scale" in est:
        theta[i_s] = est["time_scale"]
        return theta
    rows = _first_curve(setup)
    t = np.asarray(setup.prob.t)[rows]
    shape = curve_shape(t, np.asarray(setup.prob.y)[rows, 0])
    t0 = theta[FIT_PARAMETERS.index("t_offset")]
    theta[i_s] = max((shape.t_level or t[-1]) - t0, 1e-12)
    return theta


def _best_of_grid(setup: Setup, theta, named: set) -> np.ndarray:
    """The mean field's data-driven start: the best, after matching the time scale, of a few
    points of p0 and the tension's range."""
    labels = setup.labels
    lam = "lambda_1" if setup.prob.tension == "ramp" else "lambda_w"
    grid_p0 = (3.3, 3.55, 3.75) if "p0" in labels and "p0" not in named else (None,)
    grid_l = (0.3, 1.0, 3.0) if lam in labels and lam not in named else (None,)
    best, best_cost = theta, math.inf
    for p0 in grid_p0:
        for lw in grid_l:
            th = theta.copy()
            if p0 is not None:
                th[FIT_PARAMETERS.index("p0")] = p0
            if lw is not None:
                th[FIT_PARAMETERS.index(lam)] = lw
                if "lambda_0" in labels and "lambda_0" not in named:
                    th[FIT_PARAMETERS.index("lambda_0")] = 0.05 * lw
            th, _ = _time_start(setup, th, named)
            r, _, ok = setup.model.evaluate(setup.model.to_u(th))
            cost = 0.5 * float(np.sum(r**2)) if ok else math.inf
            if cost < best_cost:
                best, best_cost = th, cost
    return best


def _ranges(setup: Setup, theta) -> dict:
    """`{label: (lo, hi)}` the design draws from (`_starts.box`)."""
    prob = setup.prob
    rows = _first_curve(setup)
    t = np.asarray(prob.t)[rows]
    s = theta[FIT_PARAMETERS.index("time_scale")]
    shape = curve_shape(t, np.asarray(prob.y)[rows, 0])
    t0 = theta[FIT_PARAMETERS.index("t_offset")]
    tau_level = ((shape.t_level or t[-1]) - t0) / s
    reference = dict(time_scale=s, t_on=tau_level, t_ramp=tau_level, t_ref=float(t[0]),
                     t_span=float(t[-1] - t[0]))  # fmt: skip
    bounds = setup.opts.model.bounds or {}
    return {n: box(n, theta[i], bounds, reference) for n, i in zip(setup.labels, prob.index)}


def _inside_domain(setup: Setup, theta) -> np.ndarray:
    """A generated start clipped into the physical ranges (unless `allow_unphysical`)."""
    from .._domains import DOMAINS

    theta = np.array(theta, dtype=np.float64)
    if setup.opts.model.allow_unphysical:
        return theta
    for n, i in zip(setup.labels, setup.prob.index):
        dom = DOMAINS.get(n)
        if dom is not None and dom.physical and dom.lo is not None and dom.hi is not None:
            theta[i] = float(np.clip(theta[i], dom.lo + 1e-9, dom.hi))
    return theta


def _candidates(setup: Setup):
    """The starts, in the order they are tried: the data-driven one (or the given one), the
    mean field's estimates (vertex model), that start pulled inwards, then a space-filling
    design. Made lazily: a fit whose first start serves computes only that one."""
    source, first = _data_start(setup)
    yield source, first
    labels, index = setup.labels, setup.prob.index
    if setup.opts.starts.start:  # the data's own start, without the given values
        source, first = _data_start(setup, use_given=False)
        yield source, first
    pre = setup.mean_field.get("estimates")
    if pre:
        th = setup.values.copy()
        for k, v in pre.items():
            if k in labels:
                th[index[labels.index(k)]] = v
        th, matched = _time_start(setup, th, set(), setup.mean_field.get("ramp_times"))
        yield "mean field", _inside_domain(setup, th if matched else _fallback_scale(setup, th))
    ranges = _ranges(setup, first)
    yield "pulled", _inside_domain(setup, pulled(first, labels, index, ranges))
    n = 2 * setup.opts.starts.max_starts
    for k, th in enumerate(design(labels, index, first, ranges, n, setup.opts.starts.seed)):
        yield f"design {k + 1}", _inside_domain(setup, th)
