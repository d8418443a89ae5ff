"""The mean-field ODE, Eq. 7/8, with a constant wound tension or a profile lambda_W(t).

    dp_W/dtau = -dF/dp_W(p_W, lambda_W(phi_W tau)),   tau = t / tau_p,  tau_p = phi_W tau_mu,

from p_W(0) = sqrt(N_W / rho_W). Only the line-tension term of dF/dp_W depends on time
(`docs/theory.md`, "A tension that builds up"). A profile is any callable `lambda_w(t)` of a
time in units of tau_mu that returns a float scalar; where it is a PyTree with float array leaves
(an equinox Module) those leaves are parameters like the others: traced, vmapped and
differentiated. The theory recognises a profile by `callable(lambda_w)` and knows nothing else of
it except, optionally, its settled time (`settled_time`).

Derivatives come from forward sensitivities s = dp_W/dtheta integrated alongside p_W for every
float leaf theta of the `Flow` (`with_sensitivities`), with the step size controlled on p_W
alone: p_W then takes the same steps with or without its sensitivities, so that a
derivative's primal is the plain solve's value to the last bit.
"""

from typing import Any

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from .._domains import ArgumentError
from . import _validate as v
from ._meanfield import free_energy_derivative_core
from ._model import Model


def check_tension(lambda_w: Any, name: str = "lambda_w") -> Any:
    """A number: checked finite, as a float array. A profile: checked that it returns a float
    scalar (by `jax.eval_shape`, so nothing is computed), its Python float leaves made arrays.

    **Raises:** `vmjax.ArgumentError` naming `name`.
    """
    if not callable(lambda_w):
        return v.check_finite(name, lambda_w)
    # Python floats become array leaves, which the derivatives treat as parameters.
    profile = jax.tree_util.tree_map(
        lambda x: jnp.asarray(x, v.float_dtype()) if isinstance(x, float) else x, lambda_w
    )
    out = jax.eval_shape(profile, jnp.zeros((), v.float_dtype()))
    if getattr(out, "shape", None) != () or not jnp.issubdtype(out.dtype, jnp.floating):
        raise ArgumentError(
            name,
            type(lambda_w).__name__,
            "a profile must return a float scalar lambda_W(t) for a scalar time t, got "
            f"{getattr(out, 'shape', out)} of {getattr(out, 'dtype', type(out).__name__)}",
        )
    return profile


def settled_time(lambda_w: Any, t_settled: Any = None) -> jax.Array:
    """The time (units of tau_mu) from which a profile counts as settled.

    The protocol: `t_settled` if given, else the profile's attribute `lambda_w.t_settled`
    (a number, an array scalar, or a method taking no argument). A `vmjax.Ramp` has settled at
    `t_on + 3 t_ramp`, a `vmjax.PiecewiseLinear` at its last knot.

    **Raises:** `vmjax.ArgumentError` naming `t_settled` if there is none, or it is negative.
    """
    if t_settled is None:
        t_settled = getattr(lambda_w, "t_settled", None)
        if callable(t_settled):
            t_settled = t_settled()
    if t_settled is None:
        raise ArgumentError(
            "t_settled",
            ArgumentError.NO_VALUE,
            f"the profile {type(lambda_w).__name__} has no `t_settled`, the time from which "
            "its tension counts as final (the outcome is decided from then on)",
            "give the profile a `t_settled` attribute, or pass `t_settled=`",
        )
    (t_s,) = v.require(
        (v.check_finite("t_settled", t_settled),), ("t_settled",), lambda t: t >= 0, "must be >= 0"
    )
    return t_s


class Flow(eqx.Module):
    """The parameters of the ODE: `p0`, the `tension` (a float array or a profile), the shape
    factor `phi_w` of tau_p = phi_W tau_mu, and the tissue `model`."""

    p0: jax.Array
    tension: Any
    phi_w: jax.Array
    model: Model

    def lam(self, tau):
        """lambda_W at tau (units of tau_p), i.e. at t = phi_W tau."""
        return self.tension(self.phi_w * tau) if callable(self.tension) else self.tension

    def fprime(self, tau, p_w, shift=0.0):
        """dF/dp_W at (tau, p_W), with `shift` added to the tension."""
        lam = self.lam(tau) + shift
        return free_energy_derivative_core(p_w, self.p0, lam, *self.model.astuple())

    def p_init(self):
        """p_W(0) = sqrt(N_W / rho_W)."""
        return jnp.sqrt(self.model.n_wound / self.model.rho_w)


def vector_field(tau, p_w, args):
    """dp_W/dtau; `args = (flow, shift)`."""
    flow, shift = args
    return -flow.fprime(tau, p_w, shift)


def with_sensitivities(tau, y, args):
    """d(p_W, s)/dtau with s = dp_W/dtheta: ds/dtau = -(F'' s + d(F')/dtheta)."""
    flow, shift = args
    p_w, s = y
    diff, rest = eqx.partition(flow, eqx.is_inexact_array)

    def fprime(p, d):
        return eqx.combine(d, rest).fprime(tau, p, shift)

    f, (d_p, d_theta) = jax.value_and_grad(fprime, argnums=(0, 1))(p_w, diff)
    return -f, jax.tree_util.tree_map(lambda si, gi: -(d_p * si + gi), s, d_theta)


def initial_sensitivities(flow: Flow):
    """(p_W(0), dp_W(0)/dtheta) for the float leaves theta of `flow`."""
    diff, rest = eqx.partition(flow, eqx.is_inexact_array)
    return jax.value_and_grad(lambda d: eqx.combine(d, rest).p_init())(diff)


def dot(s, tangent) -> jax.Array:
    """sum over the float leaves of `s * tangent` (a tangent of the Flow's float leaves)."""
    leaves = jax.tree_util.tree_leaves(eqx.filter(tangent, eqx.is_inexact_array))
    return sum(
        (jnp.sum(a * b) for a, b in zip(jax.tree_util.tree_leaves(s), leaves, strict=True)),
        start=jnp.zeros(()),
    )


def _p_norm(y):
    # The error of p_W alone sets the steps (see the module docstring).
    return optx.rms_norm(jax.tree_util.tree_leaves(y)[0])


def solve(y0, args, t0, t1, saveat, event, rtol, atol, max_steps):
    """Tsit5 with adaptive steps from `t0` to `t1` (tau), y0 = p_W or (p_W, s)."""
    term = diffrax.ODETerm(with_sensitivities if isinstance(y0, tuple) else vector_field)
    controller = diffrax.PIDController(rtol=rtol, atol=atol, norm=_p_norm)
    options = dict(saveat=saveat, stepsize_controller=controller, event=event, throw=False)
    # dt0=None: the controller picks the first step.
    return diffrax.diffeqsolve(
        term, diffrax.Tsit5(), t0, t1, None, y0, args, max_steps=max_steps, **options
    )


def p_of(y):
    """p_W of a state p_W or (p_W, s)."""
    return jax.tree_util.tree_leaves(y)[0]


def _closed(t, y, args, **kwargs):
    del t, args, kwargs
    return p_of(y)


def _gone(t, y, args, **kwargs):
    """Opened so far that the tissue around it is nearly gone: rho_W p_W^2 = 0.95 N_C."""
    del t, kwargs
    model = args[0].model
    return 0.95 * model.n_cells / model.rho_w - p_of(y) ** 2


def tissue_gone_perimeter(flow: Flow):
    """The perimeter at which `_gone` stops a solve."""
    return jnp.sqrt(0.95 * flow.model.n_cells / flow.model.rho_w)


def settle(flow: Flow, tau_s, y0, rtol, atol, max_steps):
    """Integrate from 0 to the settled time tau_s, stopping at closure or a torn tissue.

    **Returns:** `(tau_end, y_end, closed, gone, ok)`: where it stopped, the state there, whether
    the wound closed (p_W = 0) or the tissue nearly vanished before tau_s, and whether the solve
    finished.
    """
    sol = solve(
        y0,
        (flow, 0.0),
        0.0,
        tau_s,
        diffrax.SaveAt(t1=True),
        diffrax.Event((_closed, _gone), root_finder=optx.Newton(rtol=rtol, atol=atol)),
        rtol,
        atol,
        max_steps,
    )
    closed, gone = sol.event_mask
    ok = (sol.result == diffrax.RESULTS.successful) | (sol.result == diffrax.RESULTS.event_occurred)
    y_end = jax.tree_util.tree_map(lambda y: y[-1], sol.ys)
    return sol.ts[-1], y_end, closed, gone, ok


def to_closure(flow: Flow, shift, tau0, y0, t1, rtol, atol, max_steps):
    """Integrate from (tau0, y0) to the event p_W = 0, within t1. **Returns:** `(tau, y, ok)`."""
    sol = solve(
        y0,
        (flow, shift),
        tau0,
        t1,
        diffrax.SaveAt(t1=True),
        diffrax.Event(_closed, root_finder=optx.Newton(rtol=rtol, atol=atol)),
        rtol,
        atol,
        max_steps,
    )
    ok = sol.result == diffrax.RESULTS.event_occurred
    return sol.ts[-1], jax.tree_util.tree_map(lambda y: y[-1], sol.ys), ok
