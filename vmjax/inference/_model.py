"""The model a fit compares with the data: residuals over recordings, as optimistix sees them.

`Problem` holds the data and the fixed settings of one fit as arrays; `residuals_and_jacobian`
is the one compiled program of the model (the weighted residuals `(y - m(t; theta)) / sigma` and
their forward-mode Jacobian in the fitted coordinates), with `m` the exact replay of a recorded
`simulate` (`exact_replay`) or the mean field (`vmjax.theory.wound_perimeter_curve`). `Model` is
its host side: it evaluates that program on the current recording, records the run again with
`simulate` where the recorded schedule of events no longer holds, and hands the result to the
solver through `jax.pure_callback` behind a `jax.custom_jvp` (`residual_fn`), so that the solver
sees one function, the residuals of `simulate`, whichever recording computed them
(`docs/inference.md`, "Fitting").
"""

from __future__ import annotations

import contextlib
import math

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .. import theory
from .._domains import InputError
from ..dynamics import simulate
from ..physics import Params, Ramp
from ._exact import INVALID, exact_replay
from ._schedule import record

#: Every parameter a fit may free, in the order of the parameter vector: the model's, the mean
#: field's friction, the data's time scale and offset, and a ramped wound tension's four
#: (`vmjax.Ramp`; `lambda_w` is the constant tension).
FIT_PARAMETERS = ("gamma", "p0", "lambda_w", "k", "phi_w", "time_scale", "t_offset",
                  "lambda_0", "lambda_1", "t_on", "t_ramp")  # fmt: skip
#: The parameters a ramped tension adds (`vmjax.Ramp`'s fields).
RAMP_PARAMETERS = Ramp.parameters()
#: The nuisance parameters that may be freed per curve (`per_curve`): the curve's own time of
#: ablation, and its own length scale (its initial size: perimeter x scale, area x scale^2).
PER_CURVE = ("t_offset", "scale")
#: The wound tensions a fit knows: a constant lambda_W, or a ramp.
TENSIONS = ("constant", "ramp")
#: The parameters each tension fits by default (with the model's p0).
DEFAULT_FIT = {"constant": ("p0", "lambda_w"), "ramp": ("p0", "lambda_1", "t_on", "t_ramp")}
_PARAMS_FIELDS = Params.__dataclass_fields__
#: The values of the parameters that are neither fitted nor given (`fixed`), and the starts of
#: p0 and lambda_W when no start is given.
PARAMETER_DEFAULTS = dict(
    gamma=float(_PARAMS_FIELDS["gamma"].default),
    p0=3.6,
    lambda_w=0.5,
    k=float(_PARAMS_FIELDS["k"].default),
    phi_w=1.0,
    time_scale=1.0,
    t_offset=0.0,
    lambda_0=0.0,
    lambda_1=1.0,
    t_on=1.0,
    t_ramp=0.3,
)
#: The parameters fitted through a logarithm (unless bounded: then a logistic map).
POSITIVE = frozenset({"gamma", "p0", "lambda_w", "k", "phi_w", "time_scale", "lambda_0",
                      "lambda_1", "t_ramp", "scale"})  # fmt: skip
#: The residual of a trial point where the model cannot be evaluated (the recorded schedule does
#: not hold, the model fails or gives non-finite values): Levenberg-Marquardt rejects the step and
#: shrinks its trust region, so that it stays where the replay is the derivative of `simulate`.
OUTSIDE = 1e3
_P = len(FIT_PARAMETERS)
_I = {n: i for i, n in enumerate(FIT_PARAMETERS)}


class WHY:
    """Bits of why the model could not be evaluated at a point (`why_text` reads them)."""

    REPLAY = 1  # the recorded schedule does not hold there (the `INVALID` bits say how)
    NONFINITE = 2  # the model's values are not finite numbers
    ZERO_FIRST = 4  # normalised: the model is zero at a curve's first sample (closed before it)


class Problem(eqx.Module):
    """The data and the fixed settings of one fit, as arrays (optimistix `args`).

    The natural parameter vector `theta` has `len(FIT_PARAMETERS) + 2 C` entries: the shared
    parameters, then each curve's offset and each curve's scale (`PER_CURVE`; used where they
    are freed per curve). The fitted coordinates are the entries `index` of it, through a
    logarithm (`positive`), a logistic map (finite `lo`, `hi`) or as they are."""

    t: jax.Array  # (n,) data times, sorted
    y: jax.Array  # (n, k) observations (normalised if asked)
    w: jax.Array  # (n, k) 1 / sigma (the given sigmas; ones otherwise)
    first: jax.Array  # (n,) the row of each curve's first observation
    curve: jax.Array  # (n,) each row's curve
    values: jax.Array  # (Q,) natural values of every parameter (the fixed ones are used)
    lo: jax.Array  # (Q,) bounds (NaN: none)
    hi: jax.Array
    length: jax.Array  # the data's length unit per sqrt(A0) (1: model units)
    mf: jax.Array  # mean field: n_cells, n_wound, rho, rho_w
    floor: jax.Array  # (k,) relative noise: the smallest |m| a sigma is proportional to
    index: tuple = eqx.field(static=True)  # the fitted entries of theta
    positive: tuple = eqx.field(static=True)  # whether each is fitted through a logarithm
    names: tuple = eqx.field(static=True)  # their labels (`p0`, `t_offset[a]`, ...)
    n_curves: int = eqx.field(static=True)
    per_curve: tuple = eqx.field(static=True)  # the nuisance parameters freed per curve
    measures: tuple = eqx.field(static=True)
    normalise: bool = eqx.field(static=True)
    model: str = eqx.field(static=True)
    tension: str = eqx.field(static=True)  # "constant" or "ramp"
    noise: str = eqx.field(static=True)  # "abs", "rel" or "given"


def offset_index(c: int) -> int:
    """The entry of curve `c`'s own offset in the natural parameter vector."""
    return _P + 2 * c


def scale_index(c: int) -> int:
    """The entry of curve `c`'s own scale in the natural parameter vector."""
    return _P + 2 * c + 1


@eqx.filter_jit
def natural(u, prob: Problem):
    """The full natural parameter vector from the fitted (transformed) coordinates `u`."""
    theta = prob.values
    for j, i in enumerate(prob.index):
        lo, hi = prob.lo[i], prob.hi[i]
        bounded = jnp.isfinite(lo) & jnp.isfinite(hi)
        unbounded = jnp.exp(u[j]) if prob.positive[j] else u[j]
        box = jnp.where(bounded, lo + (hi - lo) * jax.nn.sigmoid(u[j]), unbounded)
        theta = theta.at[i].set(box)
    return theta


def free(theta: np.ndarray, prob: Problem) -> np.ndarray:
    """The transformed coordinates of natural values (host)."""
    lo, hi = np.asarray(prob.lo), np.asarray(prob.hi)
    u = []
    for i, positive in zip(prob.index, prob.positive):
        v = float(theta[i])
        if np.isfinite(lo[i]) and np.isfinite(hi[i]):
            x = np.clip((v - lo[i]) / (hi[i] - lo[i]), 1e-9, 1 - 1e-9)
            u.append(math.log(x / (1 - x)))
        elif positive:
            u.append(math.log(max(v, 1e-12)))
        else:
            u.append(v)
    return np.array(u)


def tension_of(theta, tension: str = "constant"):
    """The wound tension of a natural parameter vector: `lambda_w`, or a `vmjax.Ramp`."""
    if tension == "ramp":
        return Ramp(*(theta[_I[n]] for n in RAMP_PARAMETERS))
    return theta[_I["lambda_w"]]


def model_params(theta, tension: str = "constant") -> Params:
    """The vertex model's `Params` of a natural parameter vector."""
    g, p0, k = (theta[_I[n]] for n in ("gamma", "p0", "k"))
    return Params(gamma=g, p0=p0, lambda_w=tension_of(theta, tension), k=k)


def row_offsets(theta, prob: Problem):
    """Each row's data time of the ablation: the curve's own offset where it is freed per
    curve, else the common `t_offset`."""
    if "t_offset" in prob.per_curve:
        return theta[_P + 2 * prob.curve]
    return theta[_I["t_offset"]]


def model_times(theta, t, offsets=None):
    """Data times `t` in the model's time (tau_mu from the ablation; 0 before it), with the
    ablation at `offsets` (per row) or at the common `t_offset`."""
    s = theta[_I["time_scale"]]
    t0 = theta[_I["t_offset"]] if offsets is None else offsets
    return jnp.maximum((t - t0) / s, 0.0)


def meanfield_perimeter(ts, theta, mf, tension: str = "constant"):
    """The mean-field wound perimeter at times `ts` (model units) at parameters `theta`, with
    the sizes `mf = (n_cells, n_wound, rho, rho_w)`."""
    n_cells, n_wound, rho, rho_w = mf
    return theory.wound_perimeter_curve(
        ts,
        theta[_I["p0"]],
        tension_of(theta, tension),
        gamma=theta[_I["gamma"]],
        n_cells=n_cells,
        n_wound=n_wound,
        rho=rho,
        rho_w=rho_w,
        phi_w=theta[_I["phi_w"]],
    )


def _series(theta, prob: Problem, rec, ts):
    """The model's `{"perimeter", "area"}` at model times `ts` (sorted), and the validity."""
    if prob.model == "vertex":
        out = exact_replay(rec, model_params(theta, prob.tension), ts)
        return {"perimeter": out.wound_perimeter, "area": out.wound_area}, out.valid, out.reason
    p = meanfield_perimeter(ts, theta, prob.mf, prob.tension)
    valid, bits = jnp.array(True), jnp.zeros((), jnp.int32)
    return {"perimeter": p, "area": prob.mf[3] * p**2}, valid, bits


def predict(theta, prob: Problem, rec):
    """Model values `(n, k)` at the data rows (data units), `valid`, the replay's bits, and
    whether a normalised model is zero at a curve's first sample."""
    ts = model_times(theta, prob.t, row_offsets(theta, prob))
    if "t_offset" in prob.per_curve:  # the rows of the curves interleave in model time
        order = jnp.argsort(ts)
        series, valid, bits = _series(theta, prob, rec, ts[order])
        back = jnp.argsort(order)
        series = {k: v[back] for k, v in series.items()}
    else:
        series, valid, bits = _series(theta, prob, rec, ts)
    scale = theta[_P + 2 * prob.curve + 1] if "scale" in prob.per_curve else 1.0
    cols, zero_first = [], jnp.array(False)
    for m in prob.measures:
        v = series[m]
        if prob.normalise:
            zero_first = zero_first | jnp.any(v[prob.first] == 0)
            v = v / v[prob.first]
        else:
            unit = prob.length * scale
            v = v * (unit if m == "perimeter" else unit**2)
        cols.append(v)
    return jnp.stack(cols, axis=-1), valid, bits, zero_first


def weighted(y, m, prob: Problem):
    """The residuals the fit minimises: `(y - m) / sigma` (given or common sigma), or with
    relative noise (`sigma_i = c max(|m_i|, floor)`) `(y - m) / M * G`, with `M` the floored
    model and `G` its geometric mean over the rows, so that their sum of squares is the
    relative noise's likelihood with `c` profiled out (`docs/inference.md`, "Noise")."""
    if prob.noise != "rel":
        return (y - m) * prob.w
    big = jnp.maximum(jnp.abs(m), prob.floor[None, :])
    g = jnp.exp(jnp.mean(jnp.log(big)))
    return (y - m) / big * g


def _residuals_impl(u, args):
    """`(r, why, replay_bits)`: the weighted residuals at `u`, the `WHY` bits of why the model
    could not be evaluated there (0: it could; then `r` is `OUTSIDE` everywhere) and the
    replay's `INVALID` bits."""
    prob, rec = args
    theta = natural(u, prob)
    m, valid, bits, zero_first = predict(theta, prob, rec)
    r = weighted(prob.y, m, prob).reshape(-1)
    why = jnp.where(valid, 0, WHY.REPLAY)
    why |= jnp.where(valid & zero_first, WHY.ZERO_FIRST, 0)
    why |= jnp.where(valid & ~zero_first & ~jnp.all(jnp.isfinite(r)), WHY.NONFINITE, 0)
    return jnp.where(why == 0, r, OUTSIDE), why, bits


# Counted (public equinox API), so that the tests can check that a fit whose T1 count changes
# between recordings does not retrace.
residuals = eqx.debug.assert_max_traces(_residuals_impl, max_traces=None)


@eqx.filter_jit
def residuals_and_jacobian(u, args):
    """`(r, dr/du, why, replay_bits)` in one forward-mode pass (one compilation serves the
    solver, the costs of the re-recorded points and the Jacobian of the errors)."""

    def f(v):
        r, why, bits = residuals(v, args)
        return r, (r, why, bits)

    jac, (r, why, bits) = jax.jacfwd(f, has_aux=True)(u)
    return r, jac, why, bits


def why_text(why: int, bits: int) -> str:
    """Why the model could not be evaluated, in words, from the `WHY` and `INVALID` bits."""
    parts = []
    if why & WHY.REPLAY:
        names = ", ".join(INVALID.describe(bits)) or "unknown"
        parts.append(f"the recorded schedule of T1s and closure does not hold there ({names})")
    if why & WHY.ZERO_FIRST:
        parts.append(
            "the model's wound has closed before a curve's first sample, so the normalised "
            "model is 0/0 (a time scale or offset far from the data's?)"
        )
    if why & WHY.NONFINITE:
        parts.append("the model's values are not finite numbers there")
    return "; ".join(parts) or "no reason recorded"


@contextlib.contextmanager
def on_host():
    """JAX's default device set to the host CPU, as inside `jax.pure_callback`: the fit's
    simulations and replays all run under it, so that each is compiled once (the default
    device is part of JAX's compilation cache key)."""
    cpu = jax.local_devices(backend="cpu")[0]
    with jax.default_device(cpu):
        yield cpu


class Model:
    """The host side of a fit's model: evaluations at the solver's points, each the replay of
    the current recording where its schedule of events holds there, else of a new recording
    made there with `simulate`.

    **Arguments:** the `Problem`; the wounded `tissue` (vertex model); `simulate_options`, the
    keyword arguments of every `simulate` (tolerances, T1 settings); `max_rerecords`, the
    limit of new recordings in a fit (each costs one `simulate`).
    """

    def __init__(self, prob: Problem, tissue, simulate_options: dict, max_rerecords: int):
        self.prob, self.tissue, self.opts = prob, tissue, dict(simulate_options)
        self.max_rerecords = int(max_rerecords)
        self.n_rerecords = 0
        self.rec = None
        self.failures: list[str] = []  # why the model could not be evaluated (distinct)
        self.failures_seen: list[str] = []  # every such evaluation
        self.costs: dict[bytes, float] = {}  # the cost at each point the solver evaluated
        self._last: dict[bytes, tuple] = {}  # the last evaluations (the solver repeats some)

    @property
    def n_residuals(self) -> int:
        return int(self.prob.y.size)

    @property
    def n_params(self) -> int:
        return len(self.prob.index)

    @property
    def labels(self) -> tuple:
        """The names of the fitted coordinates."""
        return self.prob.names

    def to_u(self, theta) -> np.ndarray:
        """The fitted coordinates of a natural parameter vector."""
        return free(np.asarray(theta, dtype=np.float64), self.prob)

    def to_theta(self, u) -> np.ndarray:
        """The natural parameter vector of fitted coordinates `u`."""
        with on_host():
            return np.asarray(natural(jnp.asarray(np.asarray(u, dtype=np.float64)), self.prob))

    def start(self, keep_recording: bool = False) -> None:
        """Forget the failures (and unless `keep_recording`, the recording) of the previous
        start."""
        if not keep_recording:
            self.rec = None
        self.failures, self.failures_seen = [], []
        self.costs = {}

    def t_max(self, theta) -> float:
        """The simulations' end: just past the last observation (in model time, by 5%). What
        comes after the data does not enter the residuals, and simulating it costs (T1s, a
        fold past the data would fail the evaluation); where the solver moves the data's
        model times past it, the replay says so (`INVALID.BEYOND`) and the run is recorded
        again."""
        theta = np.asarray(theta, dtype=np.float64)
        t = np.asarray(self.prob.t)
        offsets = np.asarray(row_offsets(theta, self.prob))
        t_model = float(np.max(np.asarray(model_times(theta, t, offsets))))
        return float(f"{max(1.05 * t_model, 0.05):.4g}")

    def simulate(self, theta, t_max=None, **extra):
        """`simulate` of the fit's tissue at natural parameters `theta` (on the host CPU), to
        `t_max` (default `Model.t_max(theta)`)."""
        params = model_params(np.asarray(theta, dtype=np.float64), self.prob.tension)
        t_max = self.t_max(theta) if t_max is None else float(t_max)
        with on_host():
            return simulate(self.tissue, params, t_max,
                            allow_unphysical=True, **self.opts, **extra)  # fmt: skip

    def record(self, theta):
        if self.prob.model != "vertex":
            return None
        result = self.simulate(theta)
        if result.outcome == "failed":
            raise RuntimeError(f"the vertex model failed at the fit's parameters: {result.status}")
        return record(result, capacity=None)

    def _fail(self, note: str):
        self.failures_seen.append(note)
        if note not in self.failures:
            self.failures.append(note)
        n, p = self.n_residuals, self.n_params
        return np.full(n, OUTSIDE), np.zeros((n, p)), False

    def _program(self, u, rec):
        """`residuals_and_jacobian` at `u` on the host CPU: numpy `(r, dr/du, why, bits)`.

        The fit's model always runs there: Levenberg-Marquardt reaches it through
        `jax.pure_callback`, which runs on the host CPU, and every other evaluation (costs of
        re-recorded points, the errors at the optimum) uses the same device so that one
        compilation serves them all. One replay is a sequential, latency-bound computation; an
        accelerator pays off for batches (`vmjax.sweep`)."""
        with on_host() as cpu:
            out = residuals_and_jacobian(jax.device_put(np.asarray(u), cpu), (self.prob, rec))
            r, jac, why, bits = out
            return np.asarray(r), np.asarray(jac), int(why), int(bits)

    def evaluate(self, u) -> tuple[np.ndarray, np.ndarray, bool]:
        """`(r, dr/du, ok)` of `simulate` at `u`: the replay of the current recording where its
        schedule of events holds there, else of a new recording made at `u` (at most
        `max_rerecords` of them in a fit; past that, or where the model fails, `ok` is False
        and the residuals are `OUTSIDE`, which the solver rejects; `failures` says why)."""
        u = np.asarray(u, dtype=np.float64)
        key = u.tobytes()
        if key in self._last and self._last[key][3] is self.rec:
            r, jac, ok, _, note = self._last[key]
            if not ok:
                self.failures_seen.append(note)
            return r, jac, ok
        n_seen = len(self.failures_seen)
        r, jac, ok = self._evaluate(u)
        note = self.failures_seen[-1] if len(self.failures_seen) > n_seen else None
        if len(self._last) >= 4:
            self._last.pop(next(iter(self._last)))
        self._last[key] = (r, jac, ok, self.rec, note)
        return r, jac, ok

    def _evaluate(self, u) -> tuple[np.ndarray, np.ndarray, bool]:
        vertex = self.prob.model == "vertex"
        if self.rec is not None or not vertex:
            r, jac, why, bits = self._program(u, self.rec)
            if why == 0:
                return r, jac, True
            if not vertex or why != WHY.REPLAY:
                return self._fail(why_text(why, bits))
        if self.n_rerecords >= self.max_rerecords:
            return self._fail(
                f"the schedule kept changing: no new recording after {self.max_rerecords}"
            )
        try:
            rec = self.record(self.to_theta(u))
        except (RuntimeError, InputError) as e:  # the model fails or leaves its domain there
            return self._fail(str(e) or type(e).__name__)
        self.n_rerecords += self.rec is not None  # a start's first recording is not counted
        self.rec = rec
        r, jac, why, bits = self._program(u, rec)
        if why:
            return self._fail("at a new recording: " + why_text(why, bits))
        return r, jac, True

    def residual_fn(self):
        """The residuals as Levenberg-Marquardt sees them (`residual_fn` of this model)."""
        return residual_fn(self)


class FixedCoordinate:
    """A `Model` with one fitted coordinate held at a value: the model of a profile likelihood
    (the others re-optimised with the one fixed), which reuses the model's compiled program.

    **Arguments:** the `Model`, the index `j` of the coordinate and its value `u_j`.
    """

    def __init__(self, model: Model, j: int, u_j: float):
        self.model, self.j, self.u_j = model, int(j), float(u_j)

    def __getattr__(self, name):  # the recording, the failures, the costs: the model's
        return getattr(self.model, name)

    @property
    def n_params(self) -> int:
        return self.model.n_params - 1

    @property
    def labels(self) -> tuple:
        return tuple(n for i, n in enumerate(self.model.labels) if i != self.j)

    def full(self, u) -> np.ndarray:
        return np.insert(np.asarray(u, dtype=np.float64), self.j, self.u_j)

    def to_u(self, theta) -> np.ndarray:
        return np.delete(self.model.to_u(theta), self.j)

    def to_theta(self, u) -> np.ndarray:
        return self.model.to_theta(self.full(u))

    def start(self, keep_recording: bool = False) -> None:
        self.model.start(keep_recording)

    def evaluate(self, u):
        r, jac, ok = self.model.evaluate(self.full(u))
        return r, np.delete(jac, self.j, axis=1), ok

    def residual_fn(self):
        return residual_fn(self)


def residual_fn(model):
    """The residuals as Levenberg-Marquardt sees them: each evaluation runs `model.evaluate`
    (values and forward-mode Jacobian in one compiled program, about 1.2 replays, and a new
    recording where the schedule moved) through `jax.pure_callback`, behind a
    `jax.custom_jvp` whose tangent is that Jacobian. optimistix then compiles only its own loop
    around the model, which is compiled once; and the solver sees one function, the residuals
    of `simulate`, whichever recording computed them (`docs/inference.md`, "Fitting")."""
    shapes = (
        jax.ShapeDtypeStruct((model.n_residuals,), jnp.float64),
        jax.ShapeDtypeStruct((model.n_residuals, model.n_params), jnp.float64),
    )

    def host(u):
        r, jac, _ = model.evaluate(u)
        model.costs[np.asarray(u, dtype=np.float64).tobytes()] = 0.5 * float(np.sum(r**2))
        return r, jac

    @jax.custom_jvp
    def fn(u):
        return jax.pure_callback(host, shapes, u)[0]

    @fn.defjvp
    def fn_jvp(primals, tangents):
        (u,), (du,) = primals, tangents
        r, jac = jax.pure_callback(host, shapes, u)
        return r, jac @ du

    return lambda u, args: (fn(u), None)  # (residuals, aux) as the solvers take them
