"""Closure times and the wound perimeter of the mean field: the integrated ODE (Eq. 7/8) and
Eq. 12/13, with a constant wound tension or a profile lambda_W(t) (see `_flow.py`)."""

import functools
from typing import Any

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx
from jaxtyping import Array, ArrayLike, Float

from .._domains import ArgumentError
from . import _validate as v
from ._flow import (
    Flow,
    check_tension,
    dot,
    initial_sensitivities,
    p_of,
    settle,
    settled_time,
    solve,
    tissue_gone_perimeter,
    to_closure,
)
from ._meanfield import free_energy_derivative_core
from ._model import Model, takes_model
from ._thresholds import lambda_bif_and_inflection_core, lambda_clo_core


def _inflection_perimeter(flow: Flow):
    """p_m, the inflection of F (0 where there is none, p0 >= p0_bif).

    dF/dp_W - lambda_W decreases up to p_m and increases after it, so on [0, p] its minimum is
    at min(p_m, p): the wound started at p closes under a constant tension iff dF/dp_W is
    positive there.
    """
    model = flow.model
    _, u_m = lambda_bif_and_inflection_core(flow.p0, *model.astuple())
    return jnp.where(
        jnp.isnan(u_m), 0.0, jnp.sqrt(jnp.where(jnp.isnan(u_m), 1.0, u_m) / model.rho_w)
    )


def _margin(flow: Flow, p_m, p_start, lam):
    p_min = jnp.minimum(p_m, p_start)
    return free_energy_derivative_core(p_min, flow.p0, lam, *flow.model.astuple())


def _where(cond, a, b):
    return jax.tree_util.tree_map(lambda x, y: jnp.where(cond, x, y), a, b)


def _closure(flow: Flow, tau_s, y0, rtol, atol, max_steps):
    """The closure time (units of tau_p) from the state y0 = p_W(0) or (p_W(0), s(0)).

    A profile is integrated to its settled time tau_s first (closing, or tearing the tissue,
    on the way); from there, as from the start under a constant tension, the wound closes iff
    dF/dp_W > 0 on [0, p_W] at the settled tension, and is then integrated to p_W = 0.

    **Returns:** `(tau, y at closure, closes)`; `tau` is inf where it never closes and NaN
    where a solve did not finish.
    """
    if callable(flow.tension):
        tau1, y1, closed1, gone1, ok1 = settle(flow, tau_s, y0, rtol, atol, max_steps)
        lam_s, factor = flow.lam(tau_s), 4.0
    else:
        no, yes = jnp.asarray(False), jnp.asarray(True)
        tau1, y1, closed1, gone1, ok1 = 0.0, y0, no, no, yes
        lam_s, factor = flow.tension, 2.0
    p_m = _inflection_perimeter(flow)
    closes = ~closed1 & ~gone1 & (_margin(flow, p_m, p_of(y1), lam_s) > 0)
    # Integrate a closing stand-in where the wound never closes (from the start, with a
    # raised tension), so that neither the solve nor its derivative sees an unbounded
    # interval; the result there is replaced by inf.
    y_start = _where(closes, y1, y0)
    p_start = p_of(y_start)
    margin = _margin(flow, p_m, p_start, lam_s)
    margin_safe = jnp.where(closes, margin, 1.0)
    # dp_W/dtau <= -margin on [0, p_W], so the wound closes before p_W / margin; a profile's
    # residual drift after tau_s gets twice that time again.
    t1 = tau1 + factor * p_start / margin_safe
    shift = jnp.where(closes, 0.0, 1.0 - margin)
    tau2, y2, ok2 = to_closure(flow, shift, tau1, y_start, t1, rtol, atol, max_steps)
    tau = jnp.where(closed1, tau1, jnp.where(closes, tau2, jnp.inf))
    ok = ok1 & (closed1 | ~closes | ok2)
    return jnp.where(ok, tau, jnp.nan), _where(closed1, y1, y2), closed1 | closes


# The derivative comes from forward sensitivities integrated alongside p_W (one solve of
# 1 + len(theta) equations), not from reverse-mode differentiation through the solver: cheaper
# to compile and to run, and exact to the solver tolerance. At the event p_W(tau*) = 0, so
# dtau*/dtheta = s(tau*) / F'(0, tau*) = s(tau*) / lambda_W(phi_W tau*).
@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2, 3))
def _closure_time(rtol, atol, max_steps, static, dyn, tau_s):
    flow = eqx.combine(dyn, static)
    return _closure(flow, tau_s, flow.p_init(), rtol, atol, max_steps)[0]


@_closure_time.defjvp
def _closure_time_jvp(rtol, atol, max_steps, static, primals, tangents):
    dyn, tau_s = primals
    flow = eqx.combine(dyn, static)
    tau, (_, s), closes = _closure(flow, tau_s, initial_sensitivities(flow), rtol, atol, max_steps)
    finite = closes & jnp.isfinite(tau)
    lam = flow.lam(jnp.where(finite, tau, 0.0))
    return tau, jnp.where(finite, dot(s, tangents[0]) / jnp.where(finite, lam, 1.0), 0.0)


@functools.cache
def _closure_time_v(rtol: float, atol: float, max_steps: int, profile: bool):
    def one(p0, lambda_w, phi_w, tau_s, *model):
        flow = Flow(p0, lambda_w, phi_w, Model(*model))
        dyn, static = eqx.partition(flow, eqx.is_inexact_array)
        return _closure_time(rtol, atol, max_steps, static, dyn, tau_s)

    return eqx.filter_jit(jnp.vectorize(one, excluded={1} if profile else set()))


def check_solver(rtol: float, atol: float, max_steps: int) -> tuple[float, float, int]:
    """The solver options, checked. **Raises:** `vmjax.ArgumentError` naming the option."""
    for name, value in (("rtol", rtol), ("atol", atol)):
        if isinstance(value, bool) or not (isinstance(value, (int, float)) and value > 0):
            raise ArgumentError(name, value, "must be a positive number")
    if isinstance(max_steps, bool) or not (isinstance(max_steps, int) and max_steps > 0):
        raise ArgumentError("max_steps", max_steps, "must be a positive int")
    return float(rtol), float(atol), max_steps


def check_phi_w(phi_w: Any) -> jax.Array:
    return v.check_positive("phi_w", phi_w, "(the wound's shape factor)")


def profile_settled(lambda_w: Any, phi_w: Any, t_settled: Any) -> tuple[Any, jax.Array, Any]:
    """`(lambda_w, phi_w, tau_s)` checked: the tension, the shape factor and the settled time
    in units of tau_p (0 for a constant tension)."""
    lambda_w = check_tension(lambda_w)
    phi_w = check_phi_w(phi_w)
    tau_s = settled_time(lambda_w, t_settled) / phi_w if callable(lambda_w) else jnp.zeros(())
    return lambda_w, phi_w, tau_s


@takes_model()
def closure_time(
    p0: ArrayLike,
    lambda_w: Any,
    *,
    model: Model,
    phi_w: ArrayLike = 1.0,
    t_settled: ArrayLike | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    max_steps: int = 4096,
    throw: bool = True,
) -> Float[Array, "..."]:
    r"""The mean-field closure time $\tau_\mathrm{closure}$, by integrating Eq. 7/8.

    Solves $dp_W/d\tau = -dF/dp_W(p_W, \lambda_W(\phi_W\tau))$ (Eq. 8) from
    $p_W(0) = \sqrt{N_W/\rho_W}$ with diffrax (Tsit5, adaptive steps) until the event $p_W = 0$,
    located by a Newton root find on the dense output. $\tau = t/\tau_p$; see
    [`vmjax.theory.dimensional_time`][] for Eq. 13.

    With a constant $\lambda_W$ the wound closes iff $dF/dp_W > 0$ on all of $[0, p_W(0)]$:
    regimes IIIa and IIIb with $\lambda_W > 0$. Elsewhere (I, II, and $\lambda_W \leq 0$) the
    result is `inf`, decided from the stationary points, not by integrating forever. Near the
    thresholds the time diverges, logarithmically at $\lambda_\mathrm{clo}$ and as
    $(\lambda_W - \lambda_\mathrm{bif})^{-1/2}$ at $\lambda_\mathrm{bif}$.

    With a profile $\lambda_W(t)$ the ODE is integrated to the profile's settled time
    $t_s$ (`docs/theory.md`, "A tension that builds up"): a wound that closes before $t_s$
    closes then, whatever it did on the way (a recoil included); from $t_s$ on the rule of
    the constant tension decides, at $\lambda_W(t_s)$ and from $p_W(t_s)$, and a closing wound
    is integrated on (under the profile itself) to $p_W = 0$. A tissue torn before $t_s$
    (the wound grown to 95% of it) never closes.

    **Arguments:**

    - `p0`: the target shape index $p_0 > 0$.
    - `lambda_w`: the wound tension $\lambda_W$: a number (or an array), or a profile, a
        callable `lambda_w(t)` of the time in units of $\tau_\mu$ returning a float scalar (an
        equinox Module such as `vmjax.Ramp`, whose float leaves are then differentiable).
    MODEL_ARGS
    - `phi_w`: the shape factor $\phi_W > 0$ of $\tau_p = \phi_W\tau_\mu$ (default 1). It
        enters only with a profile, whose time is $t = \phi_W\tau$.
    - `t_settled`: with a profile, the time ($\tau_\mu$) from which its tension counts as
        final; default the profile's `t_settled` attribute.
    - `rtol`, `atol`: tolerances of the step-size controller and of the event's root find.
    - `max_steps`: the most solver steps per solve.
    - `throw`: if `True`, raise when a solve fails (too many steps); if `False`, return NaN
        for that member only, so one bad point does not spoil a sweep.

    **Returns:**

    $\tau_\mathrm{closure}$ in units of $\tau_p$, broadcast over the arguments (a profile is
    not broadcast: `jax.vmap` over its leaves); `inf` where the wound never closes.
    Differentiable (first derivatives, forward or reverse mode) in the float arguments and
    the profile's float leaves where finite: the derivative integrates the forward
    sensitivities $\partial p_W/\partial\theta$ alongside $p_W$, and
    $\partial\tau/\partial\theta = (\partial p_W/\partial\theta)(\tau)/\lambda_W(\phi_W\tau)$
    at the event; it is 0 where the result is `inf`.

    **Raises:**

    MODEL_RAISES
    - `vmjax.ArgumentError` also for a non-finite `lambda_w` or `phi_w <= 0`, a profile that does
        not return a float scalar or has no settled time, and non-positive `rtol`, `atol` or
        `max_steps`.
    - `RuntimeError` (an `equinox` runtime error): with `throw=True`, if a solve failed.
    """
    rtol, atol, max_steps = check_solver(rtol, atol, max_steps)
    p0 = v.check_p0(p0)
    lambda_w, phi_w, tau_s = profile_settled(lambda_w, phi_w, t_settled)
    run = _closure_time_v(rtol, atol, max_steps, callable(lambda_w))
    tau = run(p0, lambda_w, phi_w, tau_s, *model.astuple())
    if throw:
        tau = v.raise_if(
            tau,
            jnp.isnan(tau),
            "the closure-time ODE solve did not finish: raise `max_steps`, or pass "
            "`throw=False` to get NaN for the failed points",
        )
    return tau


def _closure_time_closed_form(p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w):
    del n_cells
    p_init = jnp.sqrt(n_wound / rho_w)
    lam_clo = lambda_clo_core(p0, gamma, n_wound, rho, rho_w)
    closes = (lambda_w > 0) & (lambda_w > lam_clo)
    lam = jnp.where(closes, lambda_w, jnp.abs(lam_clo) + 1.0)
    # tau = (p_W(0)/lambda_W) log1p(x)/x with x = -lambda_clo/lambda_W > -1; the ratio is
    # written so that p0 = p0_crit (x = 0) is the smooth limit rather than 0/0.
    x = -lam_clo / lam
    small = jnp.abs(x) < 1e-6
    x_safe = jnp.where(small, 0.5, x)
    ratio = jnp.where(small, 1.0 - x / 2.0 + x**2 / 3.0, jnp.log1p(x_safe) / x_safe)
    return jnp.where(closes, p_init / lam * ratio, jnp.inf)


_closure_time_closed_form_v = jax.jit(jnp.vectorize(_closure_time_closed_form))


@takes_model()
def closure_time_closed_form(
    p0: ArrayLike, lambda_w: ArrayLike, *, model: Model
) -> Float[Array, "..."]:
    r"""The closed-form closure time, Eq. 12 generalised to $\rho_W \neq \rho$.

    As $\epsilon = 1/N_C \to 0$ at fixed $p_W$, Eq. 8 becomes linear,
    $dF/dp_W \approx k p_W + \lambda_W$ with
    $k = \gamma \rho_W \rho^{-1/2} (p_0 - p_{0,\mathrm{crit}})$ and $k\,p_W(0) =
    -\lambda_\mathrm{clo}$, so $dp_W/d\tau = -(k p_W + \lambda_W)$ reaches $p_W = 0$ at

    $$\tau_\mathrm{closure} = -\frac{p_{0,\mathrm{crit}}\,\rho}{\rho_W}\,
      \frac{\log\left(\lambda_W / (\lambda_W - \lambda_\mathrm{clo})\right)}
      {\gamma (p_0 - p_{0,\mathrm{crit}})}
      = \frac{p_W(0)}{\lambda_W}\,\frac{\log(1 + x)}{x},\quad
      x = -\frac{\lambda_\mathrm{clo}}{\lambda_W}.$$

    For $\rho_W = \rho$ this is the paper's Eq. 12; its limit at $p_0 = p_{0,\mathrm{crit}}$ is
    $p_W(0)/\lambda_W = \sqrt{N_W/\rho_W}/\lambda_W$ (the paper's
    $(p_{0,\mathrm{crit}}/\lambda_W)\sqrt{N_W\rho_W/\rho}$ holds only for $\rho_W = \rho$).

    The linearisation ignores the bifurcation: it says the wound closes whenever
    $\lambda_W > \max(\lambda_\mathrm{clo}, 0)$, including regime II, and is poor near
    $\lambda_\mathrm{clo}$ and $p_{0,\mathrm{crit}}$, where the $O(\epsilon)$ terms matter. Far
    above the threshold it approaches [`vmjax.theory.closure_time`][].

    **Arguments:**

    - `p0`: the target shape index $p_0 > 0$.
    - `lambda_w`: a constant wound tension $\lambda_W$ (a profile takes
        [`vmjax.theory.closure_time`][]).
    MODEL_ARGS

    $N_C$ does not enter.

    **Returns:**

    $\tau_\mathrm{closure}$ in units of $\tau_p$; `inf` where
    $\lambda_W \leq \max(\lambda_\mathrm{clo}, 0)$.

    **Raises:**

    MODEL_RAISES
    """
    p0 = v.check_p0(p0)
    lambda_w = v.check_finite("lambda_w", lambda_w)
    return _closure_time_closed_form_v(p0, lambda_w, *model.astuple())


def dimensional_time(tau: ArrayLike, *, phi_w: ArrayLike = 1.0) -> Float[Array, "..."]:
    r"""A mean-field time in units of $\tau_\mu$: $t = \tau\,\tau_p = \tau\,\phi_W$, Eq. 13.

    The wound's friction time $\tau_p = \phi_W \tau_\mu$ carries a shape factor $\phi_W$ that
    the paper does not give (`docs/model.md` section 5); it is a parameter, 1 by default. All vmjax
    times are in units of $\tau_\mu$.

    **Arguments:**

    - `tau`: a time in units of $\tau_p$ (e.g. a closure time), $\geq 0$, `inf` allowed.
    - `phi_w`: the shape factor $\phi_W > 0$ (default 1).

    **Returns:**

    $t = \tau \phi_W$, in units of $\tau_\mu$.

    **Raises:**

    - `vmjax.ArgumentError`: if `tau` is negative or NaN, or `phi_w` is not finite and positive.
    """
    tau = v.as_float("tau", tau)
    (tau,) = v.require((tau,), ("tau",), lambda t: t >= 0, "must be >= 0 (inf allowed)")
    return tau * check_phi_w(phi_w)


def _stop(t, y, args, **kwargs):
    """Closed (p_W = 0), or opened so far that the tissue around it is nearly gone."""
    del t, kwargs
    p_w, model = p_of(y), args[0].model
    return jnp.minimum(p_w, 0.95 * model.n_cells / model.rho_w - p_w * p_w)


def _curve_solve(flow: Flow, t, y0, rtol, atol, max_steps):
    """The saves at t (tau_mu) and the state where the solve stopped."""
    tau = t / flow.phi_w
    sol = solve(
        y0,
        (flow, 0.0),
        0.0,
        jnp.max(tau),
        diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=tau), diffrax.SubSaveAt(t1=True)]),
        diffrax.Event(_stop, root_finder=optx.Bisection(rtol=rtol, atol=atol, flip=True)),
        rtol,
        atol,
        max_steps,
    )
    return sol.ys[0], jax.tree_util.tree_map(lambda y: y[-1], sol.ys[1])


def _held(ys, end):
    # After the event diffrax fills the saves with inf: the state at the stop holds.
    held = jnp.where(jnp.isfinite(ys), ys, jnp.where(end <= 1e-9, 0.0, end))
    return jnp.maximum(held, 0.0)


@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2, 3))
def _curve(rtol, atol, max_steps, static, t, dyn):
    flow = eqx.combine(dyn, static)
    return _held(*_curve_solve(flow, t, flow.p_init(), rtol, atol, max_steps))


@_curve.defjvp
def _curve_jvp(rtol, atol, max_steps, static, primals, tangents):
    # p_W(t_k) moves with the parameters (s . dtheta) and with its own time tau_k = t_k/phi_W
    # (dp_W/dtau . dtau_k); after closure it is held at 0, at a torn tissue at the perimeter
    # where the stop fired, sqrt(0.95 N_C / rho_W).
    t, dyn = primals
    t_dot, dyn_dot = tangents
    flow = eqx.combine(dyn, static)
    (p_k, s_k), (p_end, _) = _curve_solve(
        flow, t, initial_sensitivities(flow), rtol, atol, max_steps
    )
    held = _held(p_k, p_end)
    before = jnp.isfinite(p_k)
    tau = t / flow.phi_w
    tau_dot = t_dot / flow.phi_w - t * dyn_dot.phi_w / flow.phi_w**2
    slope = -jax.vmap(flow.fprime)(tau, jnp.where(before, p_k, flow.p_init()))
    moving = jax.vmap(lambda s: dot(s, dyn_dot))(s_k) + slope * tau_dot
    gone = jax.jvp(lambda d: tissue_gone_perimeter(eqx.combine(d, static)), (dyn,), (dyn_dot,))[1]
    after = jnp.where(p_end <= 1e-9, 0.0, gone)
    return held, jnp.where(held > 0, jnp.where(before, moving, after), 0.0)


@takes_model()
def wound_perimeter_curve(
    t: ArrayLike,
    p0: ArrayLike,
    lambda_w: Any,
    *,
    model: Model,
    phi_w: ArrayLike = 1.0,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 4096,
) -> Float[Array, " n"]:
    r"""The mean-field wound perimeter $p_W(t)$: Eq. 7/8 integrated from $p_W(0)$.

    $\phi_W \, dp_W/dt = -dF/dp_W(p_W, \lambda_W(t))$ (Eq. 6-8) from
    $p_W(0) = \sqrt{N_W/\rho_W}$, with $t$ in units of $\tau_\mu$ ($\tau = t/\phi_W$, Eq. 13);
    only the line-tension term $\lambda_W(t)$ of $dF/dp_W$ depends on time. After closure
    $p_W = 0$; a wound that opens is followed until $\rho_W p_W^2$ reaches 95% of $N_C$ (the
    tissue around it nearly gone) and held there. Differentiable in every float argument and
    in the float leaves of a profile, forward and reverse mode (`jax.jvp`, `jax.jacfwd`,
    `jax.grad`; first derivatives) through forward sensitivities integrated alongside
    $p_W$ on the same steps, so a derivative's value is the plain call's to the last bit; this
    is what the mean-field fits of `vmjax.fit(model="meanfield")` use.

    **Arguments:**

    - `t`: `(n,)` non-decreasing times >= 0 (tau_mu).
    - `p0`: the target shape index $p_0 > 0$, a scalar.
    - `lambda_w`: the wound tension: a scalar, or a profile, a callable `lambda_w(t)` of the
        time in units of $\tau_\mu$ returning a float scalar (an equinox Module such as
        `vmjax.Ramp`; see [`vmjax.theory.closure_time`][]).
    MODEL_ARGS
    - `phi_w`: the wound's shape factor $\phi_W$ of $\tau_p = \phi_W \tau_\mu$ (> 0).
    - `rtol`, `atol`, `max_steps`: of the Tsit5 solve.

    All but `t` are scalars.

    **Returns:** $p_W$ at `t`, in units of $\sqrt{A_0}$ (the wound area is $\rho_W p_W^2$).

    **Raises:**

    MODEL_RAISES
    - `vmjax.ArgumentError` also for a non-finite `lambda_w`, a profile that does not return a
        float scalar, `phi_w <= 0` or bad solver options.
    """
    rtol, atol, max_steps = check_solver(rtol, atol, max_steps)
    flow = Flow(v.check_p0(p0), check_tension(lambda_w), check_phi_w(phi_w), model)
    dyn, static = eqx.partition(flow, eqx.is_inexact_array)
    return _curve(rtol, atol, max_steps, static, v.as_float("t", t).reshape(-1), dyn)
