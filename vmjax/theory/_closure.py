"""Closure times of the mean-field theory: the integrated ODE (Eq. 7/8) and Eq. 12/13."""

import functools

import diffrax
import jax
import jax.numpy as jnp
import optimistix as optx
from jaxtyping import Array, ArrayLike, Float

from . import _validate as v
from ._meanfield import free_energy_derivative_core
from ._thresholds import lambda_bif_and_inflection_core, lambda_clo_core
from ._validate import GAMMA_DEFAULT, N_CELLS_DEFAULT, N_WOUND_DEFAULT


def _closure_margin(p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w):
    """min of dF/dp_W over [0, p_W(0)]: the wound closes iff it is positive.

    dF/dp_W - lambda_W decreases up to the inflection p_m (when p0 < p0_bif) and increases after
    it, so on [0, p_W(0)] its minimum is at min(p_m, p_W(0)), or at 0 when there is no p_m.
    """
    p_init = jnp.sqrt(n_wound / rho_w)
    _, u_m = lambda_bif_and_inflection_core(p0, gamma, n_cells, n_wound, rho, rho_w)
    p_low = jnp.where(jnp.isnan(u_m), 0.0, jnp.sqrt(jnp.where(jnp.isnan(u_m), 1.0, u_m) / rho_w))
    p_min = jnp.minimum(p_low, p_init)
    return free_energy_derivative_core(p_min, p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w)


def _fprime(p_w, theta):
    return free_energy_derivative_core(p_w, *theta)


def _vector_field(t, p_w, theta):
    del t
    return -_fprime(p_w, theta)


def _sensitivity_field(t, y, theta):
    # Forward sensitivities s = dp_W/dtheta along the flow: ds/dtau = -(F'' s + d(F')/dtheta).
    del t
    p_w, s = y
    d_p, d_theta = jax.grad(_fprime, argnums=(0, 1))(p_w, theta)
    return -_fprime(p_w, theta), -(d_p * s + d_theta)


def _closed(t, y, args, **kwargs):
    del t, args, kwargs
    return jax.tree_util.tree_leaves(y)[0]


def _setup(theta):
    """(closes, theta_safe, p_init, t1) for theta = (p0, lambda_W, gamma, N_C, N_W, rho, rho_W)."""
    margin = _closure_margin(*theta)
    closes = margin > 0
    # Integrate a closing stand-in where the wound never closes, so that neither the solve nor
    # its gradient sees an unbounded interval; the result there is replaced by inf.
    theta_safe = theta.at[1].set(jnp.where(closes, theta[1], theta[1] - margin + 1.0))
    margin_safe = jnp.where(closes, margin, 1.0)
    p_init = jnp.sqrt(theta[4] / theta[6])
    # dp_W/dtau <= -margin on [0, p_W(0)], so the wound closes before p_W(0) / margin.
    return closes, theta_safe, p_init, 2.0 * p_init / margin_safe


def _solve_to_closure(field, y0, theta, t1, rtol, atol, max_steps):
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(field),
        diffrax.Tsit5(),
        t0=0.0,
        t1=t1,
        dt0=None,
        y0=y0,
        args=theta,
        saveat=diffrax.SaveAt(t1=True),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        event=diffrax.Event(_closed, root_finder=optx.Newton(rtol=rtol, atol=atol)),
        max_steps=max_steps,
        throw=False,
    )
    ok = sol.result == diffrax.RESULTS.event_occurred
    ys = jax.tree_util.tree_map(lambda y: y[-1], sol.ys)
    return sol.ts[-1], ys, ok


# The derivative comes from forward sensitivities integrated alongside p_W (one solve of 1 + 7
# equations), not from reverse-mode differentiation through the solver: cheaper to compile
# and to run, and exact to the solver tolerance. At the event p_W(tau*) = 0, so
# dtau*/dtheta = s(tau*) / F'(0) = s(tau*) / lambda_W.
@functools.partial(jax.custom_jvp, nondiff_argnums=(0, 1, 2))
def _closure_time(rtol, atol, max_steps, p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w):
    theta = jnp.stack([p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w])
    closes, theta_safe, p_init, t1 = _setup(theta)
    tau, _, ok = _solve_to_closure(_vector_field, p_init, theta_safe, t1, rtol, atol, max_steps)
    return jnp.where(closes, jnp.where(ok, tau, jnp.nan), jnp.inf)


@_closure_time.defjvp
def _closure_time_jvp(rtol, atol, max_steps, primals, tangents):
    theta = jnp.stack(primals)
    closes, theta_safe, p_init, t1 = _setup(theta)
    s0 = jax.grad(lambda th: jnp.sqrt(th[4] / th[6]))(theta_safe)
    tau, (_, s), ok = _solve_to_closure(
        _sensitivity_field, (p_init, s0), theta_safe, t1, rtol, atol, max_steps
    )
    grad = jnp.where(closes & ok, s / theta_safe[1], 0.0)
    tau = jnp.where(closes, jnp.where(ok, tau, jnp.nan), jnp.inf)
    return tau, jnp.dot(grad, jnp.stack(tangents))


@functools.cache
def _closure_time_v(rtol: float, atol: float, max_steps: int):
    return jax.jit(jnp.vectorize(functools.partial(_closure_time, rtol, atol, max_steps)))


def closure_time(
    p0: ArrayLike,
    lambda_w: ArrayLike,
    *,
    gamma: ArrayLike = GAMMA_DEFAULT,
    n_cells: ArrayLike = N_CELLS_DEFAULT,
    n_wound: ArrayLike = N_WOUND_DEFAULT,
    rho: ArrayLike | None = None,
    rho_w: ArrayLike | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    max_steps: int = 4096,
    throw: bool = True,
) -> Float[Array, "..."]:
    r"""The mean-field closure time $\tau_\mathrm{closure}$, by integrating Eq. 7/8.

    Solves $dp_W/d\tau = -dF/dp_W$ (Eq. 8) from $p_W(0) = \sqrt{N_W/\rho_W}$ with diffrax
    (Tsit5, adaptive steps) until the event $p_W = 0$, located by a Newton root find on the
    dense output. $\tau = t/\tau_p$; see [`vmjax.theory.dimensional_time`][] for Eq. 13.

    The wound closes iff $dF/dp_W > 0$ on all of $[0, p_W(0)]$: regimes IIIa and IIIb with
    $\lambda_W > 0$. Elsewhere (I, II, and $\lambda_W \leq 0$) the result is `inf`, decided
    from the stationary points, not by integrating forever. Near the thresholds the time
    diverges, logarithmically at $\lambda_\mathrm{clo}$ and as
    $(\lambda_W - \lambda_\mathrm{bif})^{-1/2}$ at $\lambda_\mathrm{bif}$.

    **Arguments:**

    - `p0`: the target shape index $p_0 > 0$.
    - `lambda_w`: the wound tension $\lambda_W$.
    - `gamma`, `n_cells`, `n_wound`, `rho`, `rho_w`: as for [`vmjax.theory.free_energy`][].
    - `rtol`, `atol`: tolerances of the step-size controller and of the event's root find.
    - `max_steps`: the most solver steps per solve.
    - `throw`: if `True`, raise when a solve fails (too many steps); if `False`, return NaN
        for that member only, so one bad point does not spoil a sweep.

    **Returns:**

    $\tau_\mathrm{closure}$ in units of $\tau_p$, broadcast over the arguments; `inf` where the
    wound never closes. Differentiable (first derivatives, forward or reverse mode) in the
    float arguments where finite: the derivative integrates the forward sensitivities
    $\partial p_W/\partial\theta$ alongside $p_W$, and
    $\partial\tau/\partial\theta = (\partial p_W/\partial\theta)(\tau)/\lambda_W$ at the
    event; it is 0 where the result is `inf`.

    **Raises:**

    - `ValueError`: as for [`vmjax.theory.free_energy`][], and for non-positive `rtol`, `atol`
        or `max_steps`.
    - `RuntimeError` (an `equinox` runtime error): with `throw=True`, if a solve failed.
    """
    if not (rtol > 0 and atol > 0):
        raise ValueError(f"`rtol` and `atol` must be positive, got {rtol!r} and {atol!r}")
    if not (isinstance(max_steps, int) and max_steps > 0):
        raise ValueError(f"`max_steps` must be a positive int, got {max_steps!r}")
    gamma, n_cells, n_wound, rho, rho_w = v.model_params(gamma, n_cells, n_wound, rho, rho_w)
    p0 = v.check_p0(p0)
    lambda_w = v.check_lambda_w(lambda_w)
    tau = _closure_time_v(float(rtol), float(atol), max_steps)(
        p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w
    )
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


def closure_time_closed_form(
    p0: ArrayLike,
    lambda_w: ArrayLike,
    *,
    gamma: ArrayLike = GAMMA_DEFAULT,
    n_cells: ArrayLike = N_CELLS_DEFAULT,
    n_wound: ArrayLike = N_WOUND_DEFAULT,
    rho: ArrayLike | None = None,
    rho_w: ArrayLike | None = None,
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

    As for [`vmjax.theory.closure_time`][] without the solver options ($N_C$ does not enter).

    **Returns:**

    $\tau_\mathrm{closure}$ in units of $\tau_p$; `inf` where
    $\lambda_W \leq \max(\lambda_\mathrm{clo}, 0)$.

    **Raises:**

    - `ValueError`: as for [`vmjax.theory.free_energy`][].
    """
    gamma, n_cells, n_wound, rho, rho_w = v.model_params(gamma, n_cells, n_wound, rho, rho_w)
    p0 = v.check_p0(p0)
    lambda_w = v.check_lambda_w(lambda_w)
    return _closure_time_closed_form_v(p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w)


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

    - `ValueError`: if `tau` is negative or NaN, or `phi_w` is not finite and positive.
    """
    tau = v.as_float("tau", tau)
    (tau,) = v.require((tau,), ("tau",), lambda t: t >= 0, "`tau` must be >= 0 (inf allowed)")
    phi_w = v.check_finite("phi_w", v.as_float("phi_w", phi_w))
    (phi_w,) = v.require((phi_w,), ("phi_w",), lambda f: f > 0, "`phi_w` must be positive")
    return tau * phi_w


def _stop(t, y, args, **kwargs):
    """Closed (p_W = 0), or opened so far that the tissue around it is nearly gone."""
    del t, kwargs
    theta = args
    return jnp.minimum(y, 0.95 * theta[3] / theta[6] - y * y)


def wound_perimeter_curve(
    t: ArrayLike,
    p0: ArrayLike,
    lambda_w: ArrayLike,
    *,
    gamma: ArrayLike = GAMMA_DEFAULT,
    n_cells: ArrayLike = N_CELLS_DEFAULT,
    n_wound: ArrayLike = N_WOUND_DEFAULT,
    rho: ArrayLike | None = None,
    rho_w: ArrayLike | None = None,
    phi_w: ArrayLike = 1.0,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    max_steps: int = 4096,
) -> Float[Array, " n"]:
    r"""The mean-field wound perimeter $p_W(t)$: Eq. 7/8 integrated from $p_W(0)$.

    $\phi_W \, dp_W/dt = -dF/dp_W$ (Eq. 6-8) from $p_W(0) = \sqrt{N_W/\rho_W}$, with $t$ in
    units of $\tau_\mu$ ($\tau = t/\phi_W$, Eq. 13). After closure $p_W = 0$; a wound that
    opens is followed until $\rho_W p_W^2$ reaches 95% of $N_C$ (the tissue around it nearly
    gone) and held there. Differentiable in every float argument (forward mode through
    diffrax's `ForwardMode`, so `jax.jacfwd` and optimistix's Levenberg-Marquardt work), which
    is what the mean-field fits of `vmjax.fit(model="meanfield")` use.

    **Arguments:**

    - `t`: `(n,)` non-decreasing times >= 0 (tau_mu).
    - `p0`, `lambda_w`, `gamma`, `n_cells`, `n_wound`, `rho`, `rho_w`: scalars, as for
        [`vmjax.theory.free_energy`][].
    - `phi_w`: the wound's shape factor $\phi_W$ of $\tau_p = \phi_W \tau_\mu$ (> 0).
    - `rtol`, `atol`, `max_steps`: of the Tsit5 solve.

    **Returns:** $p_W$ at `t`, in units of $\sqrt{A_0}$ (the wound area is $\rho_W p_W^2$).
    """
    gamma, n_cells, n_wound, rho, rho_w = v.model_params(gamma, n_cells, n_wound, rho, rho_w)
    p0 = v.check_p0(p0)
    lambda_w = v.check_lambda_w(lambda_w)
    (phi_w,) = v.require(
        (v.as_float("phi_w", phi_w),), ("phi_w",), lambda f: f > 0, "`phi_w` must be positive"
    )
    t = v.as_float("t", t).reshape(-1)
    theta = jnp.stack([p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w])
    tau = t / phi_w
    p_init = jnp.sqrt(n_wound / rho_w)
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(_vector_field),
        diffrax.Tsit5(),
        t0=0.0,
        t1=jnp.max(tau),
        dt0=None,
        y0=p_init,
        args=theta,
        saveat=diffrax.SaveAt(subs=[diffrax.SubSaveAt(ts=tau), diffrax.SubSaveAt(t1=True)]),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        event=diffrax.Event(_stop, root_finder=optx.Bisection(rtol=rtol, atol=atol, flip=True)),
        max_steps=max_steps,
        adjoint=diffrax.ForwardMode(),
        throw=False,
    )
    # After the event diffrax fills the saves with inf: the state at the stop holds.
    ys, end = sol.ys[0], sol.ys[1][-1]
    held = jnp.where(jnp.isfinite(ys), ys, jnp.where(end <= 1e-9, 0.0, end))
    return jnp.maximum(held, 0.0)
