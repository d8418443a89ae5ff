"""The fit's solver loop: optimistix's Levenberg-Marquardt stepped from Python over a `Model`.

optimistix's `init` / `step` / `terminate` are run from Python rather than inside one
`optx.least_squares` program, which adds two stopping rules optimistix lacks: a *stall* (along a
combination the data do not determine the cost is flat to rounding while the steps are not
small, and optimistix's test would let the solver crawl along it for hundreds of steps) and an
*edge* (every recent step cut short by points where the model cannot be evaluated, while a
Gauss-Newton step would still lower the cost: stuck against, say, folding cells, not at a
minimum). `docs/inference.md`, "The solver".
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ._model import OUTSIDE, Model, residual_fn

# A solve stops when STALL accepted steps together lowered its cost by less than FTOL times the
# residuals' variance, or 3 STALL steps (accepted or rejected) did not lower it by more than
# that: the estimates are then within ~1% of a standard error of where more steps would take
# them.
FTOL = 1e-4
STALL = 5


@dataclass(frozen=True)
class Solve:
    """The outcome of one Levenberg-Marquardt solve (host numpy).

    **Fields:** `u` (the fitted coordinates), `theta` (the full natural parameter vector), `rec`
    (the recording the last evaluation used; `None` for the mean field), `r` and `jac` (the
    residuals and their Jacobian in `u` there), `cost` (half the sum of squares), `status`
    (`"ok"` or why not: never an empty reason), `converged`, `evaluated` (whether the model
    could be evaluated at `u`: else `r` is `OUTSIDE` and `jac` zero), `n_iterations` (solver
    steps), `n_accepted` (the steps that moved), `start_failed` (the start was unusable: the
    model cannot be evaluated there, or does not respond to a parameter; no steps were taken).
    """

    u: np.ndarray
    theta: np.ndarray
    rec: object
    r: np.ndarray
    jac: np.ndarray
    cost: float
    status: str
    converged: bool
    evaluated: bool
    n_iterations: int
    n_accepted: int = 0
    start_failed: bool = False


def _could_fall(r, jac) -> bool:
    """Whether a Gauss-Newton step would lower the cost by more than 1e-6 of it."""
    g = jac.T @ r
    predicted = 0.5 * float(g @ (np.linalg.pinv(jac.T @ jac) @ g))
    return predicted > 1e-6 * 0.5 * float(np.sum(r**2))


class _Slot:
    """The model the compiled loop of an `_Engine` calls back into (set before each solve)."""

    model = None

    def __getattr__(self, name):
        return getattr(self.model, name)


@dataclass
class _Engine:
    """optimistix's Levenberg-Marquardt compiled once for a problem size: its `step` and
    `terminate` bound to residuals that call back into `slot.model`. Fits (and profiles) of
    the same size share it, so that the solver's loop compiles once per process, not per fit.
    """

    slot: _Slot
    solver: optx.LevenbergMarquardt
    fn: object
    step: object
    terminate: object


@functools.lru_cache(maxsize=32)  # bounded: one entry per problem size met in a process
def _engine(n_residuals: int, n_params: int) -> _Engine:
    slot = _Slot()
    slot.n_residuals, slot.n_params = n_residuals, n_params
    # Tolerances on the (log) parameters: 1e-6 relative is far below any standard error.
    solver = optx.LevenbergMarquardt(rtol=1e-6, atol=1e-6)
    fn = residual_fn(slot)
    bound = dict(fn=fn, args=None, options={}, tags=frozenset())
    step = eqx.filter_jit(eqx.Partial(solver.step, **bound))
    terminate = eqx.filter_jit(eqx.Partial(solver.terminate, **bound))
    return _Engine(slot, solver, fn, step, terminate)


#: The largest step of a trial point from the last accepted one, in the fitted coordinates
#: (logarithms for the positive parameters: a factor e; tau_mu for t_on).
MAX_STEP = 1.0


class _Capped:
    """The model as the solver's loop sees it: a trial point more than `MAX_STEP` from the last
    accepted point is rejected without evaluating the model (its residuals `OUTSIDE`), so that
    Levenberg-Marquardt shrinks its step instead of simulating far along a shallow valley, where
    the model is costly or fails (a trust region on the step). Not a failure of the model."""

    def __init__(self, model):
        self.model, self.anchor = model, None

    def __getattr__(self, name):
        return getattr(self.model, name)

    def evaluate(self, u):
        u = np.asarray(u, dtype=np.float64)
        if self.anchor is not None and np.max(np.abs(u - self.anchor)) > MAX_STEP:
            n, p = self.model.n_residuals, self.model.n_params
            return np.full(n, OUTSIDE), np.zeros((n, p)), False
        return self.model.evaluate(u)


class SteppedLM:
    """Levenberg-Marquardt solves over a `Model`'s residuals (which for the vertex model are
    those of `simulate` itself, evaluated through the exact replay of a recording).

    **Arguments:** the `Model`; `max_iterations`, the step limit of each solve.
    """

    def __init__(self, model: Model, max_iterations: int):  # or a `FixedCoordinate`
        self.model = model
        self.max_iterations = int(max_iterations)
        engine = _engine(model.n_residuals, model.n_params)
        self.solver, self.fn = engine.solver, engine.fn
        self._step, self._terminate = engine.step, engine.terminate
        self._engine = engine

    def _loop(self, u, state, done, result, costs, failed, capped) -> tuple:
        """Steps until optimistix's test, a stall or `max_iterations`; `costs` and `failed`
        (the cost at each accepted point, the failed evaluations up to it) grow in place."""
        model = self.model
        # cost * 2 / (n - p) is the residuals' variance s^2: a decrease below FTOL s^2 moves
        # the estimates by ~sqrt(FTOL) of a standard error.
        stall = FTOL * 2 / max(model.n_residuals - model.n_params, 1)
        n, stalled, since, best = 0, False, 0, costs[-1]
        while not bool(done) and n < self.max_iterations:
            u_prev = np.asarray(u)
            u, state, _ = self._step(y=u, state=state)
            done, result = self._terminate(y=u, state=state)
            n += 1
            since += 1
            if np.array_equal(np.asarray(u), u_prev):  # rejected: the damping grows
                if since >= 3 * STALL:  # a valley: steps alternately rejected and tiny
                    stalled = True
                    break
                continue
            capped.anchor = np.asarray(u)
            costs.append(model.costs.get(np.asarray(u).tobytes(), costs[-1]))
            failed.append(len(model.failures_seen))
            if best - costs[-1] > stall * costs[-1]:
                since, best = 0, costs[-1]
            if len(costs) > STALL and costs[-1 - STALL] - costs[-1] <= stall * costs[-1]:
                stalled = True
                break
            if since >= 3 * STALL:
                stalled = True
                break
        return u, done, result, stalled, n, len(costs) - 1

    def _blocked(self, failed, r, jac) -> bool:
        """Stuck against parameters where the model fails rather than at a minimum: the recent
        steps were cut short by such points, and a Gauss-Newton step would still lower the
        cost by more than 1e-6 of it."""
        k = min(STALL, len(failed) - 1)
        if k > 0 and failed[-1] - failed[-1 - k] >= k:
            return _could_fall(r, jac)
        return False

    def _start_problem(self, r, jac, ok) -> str | None:
        """Why a start is unusable (`None`: it is not): the model cannot be evaluated there,
        or does not respond to a fitted parameter at all (a zero column of the Jacobian: a
        failed start, not an undetermined parameter)."""
        if not ok:
            return f"the model cannot be evaluated at the start: {self.model.failures_seen[-1]}"
        norms = np.linalg.norm(jac, axis=0)
        tiny = 1e-12 * max(float(norms.max()), 1e-300)
        dead = [n for n, c in zip(self.model.labels, norms) if not c > tiny]
        if dead:
            return (f"the model does not respond to {', '.join(dead)} at the start (a zero "
                    "column of the Jacobian): a failed start")  # fmt: skip
        return None

    def solve(self, theta0, keep_recording: bool = False) -> Solve:
        """One solve from the natural parameters `theta0`. It stops at the first of:
        optimistix's test; the last `STALL` accepted steps together lowering the cost by less
        than `FTOL` of the residuals' variance; `max_iterations` steps. A start where the model
        cannot be evaluated, or that it does not respond to, ends at once (`start_failed`)."""
        model = self.model
        capped = _Capped(model)
        self._engine.slot.model = capped  # the compiled loop calls back into this model
        theta = np.asarray(theta0, dtype=np.float64)
        u = jnp.asarray(model.to_u(theta))
        model.start(keep_recording)
        r0, jac0, ok0 = model.evaluate(u)
        problem = self._start_problem(r0, jac0, ok0)
        if problem is not None:
            return Solve(u=np.asarray(u), theta=theta, rec=model.rec, r=r0, jac=jac0,
                         cost=0.5 * float(np.sum(r0**2)), status=problem, converged=False,
                         evaluated=ok0, n_iterations=0, start_failed=True)  # fmt: skip
        f_struct = jax.ShapeDtypeStruct((model.n_residuals,), jnp.float64)
        state = self.solver.init(self.fn, u, None, {}, f_struct, None, frozenset())
        done, result = self._terminate(y=u, state=state)
        costs = [0.5 * float(np.sum(r0**2))]  # of the accepted points
        failed = [len(model.failures_seen)]  # failed evaluations up to each accepted point
        capped.anchor = np.asarray(u)
        u, done, result, stalled, n, moved = self._loop(u, state, done, result, costs, failed,
                                                        capped)  # fmt: skip
        u = np.asarray(u)
        r, jac, ok = model.evaluate(u)
        blocked = self._blocked(failed, r, jac)
        converged = not blocked and (stalled or (bool(done) and result == optx.RESULTS.successful))
        status = "ok"
        if blocked:
            status = ("stopped at the edge of the parameters where the model can be evaluated, "
                      f"not at a minimum: {model.failures_seen[-1]}")  # fmt: skip
        elif not converged:
            why = optx.RESULTS[result] if bool(done) else f"{self.max_iterations} steps reached"
            status = f"Levenberg-Marquardt did not converge: {why or 'no reason given'}"
        elif moved == 0 and _could_fall(r, jac):
            converged = False
            status = ("the fit never left its start: every step was rejected (the start may sit "
                      "where the model cannot be evaluated nearby); try other starts")  # fmt: skip
        if not ok:
            status = f"the model cannot be evaluated at the optimum: {model.failures_seen[-1]}"
        return Solve(
            u=u,
            theta=model.to_theta(u),
            rec=model.rec,
            r=r,
            jac=jac,
            cost=0.5 * float(np.sum(r**2)),
            status=status,
            converged=converged and ok,
            evaluated=ok,
            n_iterations=n,
            n_accepted=moved,
        )
