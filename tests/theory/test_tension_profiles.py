"""The mean field with a time-dependent wound tension lambda_W(t) (vmjax/theory/_flow.py):
the curve, the closure time and the outcome, against a direct integration of the same ODE."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import vmjax.theory as T
from vmjax._domains import ArgumentError

RHO6 = T.RHO_HEXAGON
KW = dict(gamma=1.429, n_cells=225, n_wound=10)
P0 = 3.3  # lambda_clo = 1.79 for N_W = 10: a ramp from 0.1 to 3 recoils, then closes


class Ramp(eqx.Module):
    """The ramp of `vmjax.Ramp`, defined here so that the theory is tested on its own."""

    lambda_0: jax.Array
    lambda_1: jax.Array
    t_on: jax.Array
    t_ramp: jax.Array

    def __call__(self, t):
        x = (t - self.t_on) / self.t_ramp
        return self.lambda_0 + (self.lambda_1 - self.lambda_0) * 0.5 * (1.0 + jnp.tanh(x))

    @property
    def t_settled(self):
        return self.t_on + 3.0 * self.t_ramp


class Knots(eqx.Module):
    """A piecewise-linear profile, settled at its last knot (given as a method)."""

    times: jax.Array
    values: jax.Array

    def __call__(self, t):
        return jnp.interp(t, self.times, self.values)

    def t_settled(self):
        return self.times[-1]


def ramp(l0, l1, t_on, t_ramp):
    return Ramp(*(jnp.asarray(x, dtype=float) for x in (l0, l1, t_on, t_ramp)))


RAMP = ramp(0.1, 3.0, 2.0, 0.5)
NAMES = ("lambda_0", "lambda_1", "t_on", "t_ramp")


def central_difference(f, profile, name, h=1e-5):
    """(f(profile with name + h) - f(profile with name - h)) / 2h."""
    x = getattr(profile, name)
    plus, minus = (eqx.tree_at(lambda r: getattr(r, name), profile, x + d) for d in (h, -h))
    return (f(plus) - f(minus)) / (2 * h)


def _fprime(p, lam, p0=P0, gamma=1.429, n_cells=225.0, n_wound=10.0, rho=RHO6, rho_w=RHO6):
    """Eq. 8 in numpy, written out again (independent of the package)."""
    d = n_cells - n_wound
    u = rho_w * p * p
    g = -2.0 * (n_wound - u) / d - gamma / rho * (
        1.0 - p0 * np.sqrt(rho * d) / np.sqrt(n_cells - u)
    )
    return rho_w * p * g + lam


def _scipy(profile, t_end, phi_w=1.0, t_eval=None):
    """phi_W dp_W/dt = -F'(p_W, lambda_W(t)) by DOP853, stopped at p_W = 0."""

    def rhs(t, y):
        return [-_fprime(y[0], float(profile(t))) / phi_w]

    def closed(t, y):
        return y[0]

    closed.terminal = True
    p_init = np.sqrt(10 / RHO6)
    return solve_ivp(
        rhs, (0.0, t_end), [p_init], "DOP853", t_eval, rtol=1e-11, atol=1e-12, events=closed
    )


def test_curve_matches_a_direct_integration():
    t = np.linspace(0.0, 12.0, 49)
    curve = np.asarray(
        T.wound_perimeter_curve(t, P0, RAMP, phi_w=1.5, rtol=1e-12, atol=1e-12, **KW)
    )
    ref = _scipy(RAMP, 12.0, phi_w=1.5, t_eval=t)
    np.testing.assert_allclose(curve, ref.y[0], rtol=0, atol=1e-8)
    # The shape the issue asks for: a recoil while the cable assembles, then closure.
    assert curve.max() > 1.15 * curve[0] and curve[-1] < 0.8 * curve[0]


@pytest.mark.slow  # compiles the constant and the profile solves of the curve and closure
def test_equal_ends_are_the_constant_tension():
    t = np.linspace(0.0, 8.0, 33)
    flat = ramp(2.5, 2.5, 2.0, 0.5)
    np.testing.assert_allclose(
        T.wound_perimeter_curve(t, P0, flat, **KW),
        T.wound_perimeter_curve(t, P0, 2.5, **KW),
        rtol=1e-12,
        atol=1e-12,
    )
    # The closure time goes through the settled time, the same flow: equal to the tolerance.
    assert np.isclose(T.closure_time(P0, flat, **KW), T.closure_time(P0, 2.5, **KW), rtol=1e-8)
    assert T.regime(P0, flat, **KW) == T.regime(P0, 2.5, **KW)


def test_closure_time_matches_the_event_of_a_direct_integration():
    ref = _scipy(RAMP, 60.0, phi_w=1.5)
    (t_event,) = ref.t_events[0]
    tau = T.closure_time(P0, RAMP, phi_w=1.5, **KW)
    assert np.isclose(T.dimensional_time(tau, phi_w=1.5), t_event, rtol=1e-8)


@pytest.mark.slow  # the sensitivities compile: ~20 s on 2 busy cores
def test_gradient_of_the_curve_with_respect_to_the_ramp():
    t = jnp.linspace(0.0, 6.0, 25)

    def sample(r):
        return T.wound_perimeter_curve(t, P0, r, rtol=1e-12, atol=1e-12, **KW)[12]

    grad = jax.grad(sample)(RAMP)
    # Forward mode gives the same, as the fits use it.
    _, tangent = jax.jvp(sample, (RAMP,), (jax.tree_util.tree_map(jnp.ones_like, RAMP),))
    assert np.isclose(tangent, sum(getattr(grad, n) for n in NAMES), rtol=1e-12)
    for name in NAMES:
        fd = central_difference(sample, RAMP, name)
        assert np.isclose(getattr(grad, name), fd, rtol=1e-6, atol=1e-9), name


@pytest.mark.slow  # the sensitivities of both closure solves compile once more
def test_gradient_of_the_closure_time_with_respect_to_the_ramp():
    def tau(r):
        return T.closure_time(P0, r, phi_w=1.5, **KW)

    grad = jax.grad(tau)(RAMP)
    for name in NAMES:
        fd = central_difference(tau, RAMP, name)
        assert np.isclose(getattr(grad, name), fd, rtol=1e-4, atol=1e-4), name
    grad_p0 = jax.grad(lambda p: T.closure_time(p, RAMP, phi_w=1.5, **KW))(P0)
    plus, minus = (T.closure_time(P0 + h, RAMP, phi_w=1.5, **KW) for h in (1e-5, -1e-5))
    assert np.isclose(grad_p0, (plus - minus) / 2e-5, rtol=1e-5)


def test_a_wound_is_not_called_open_while_its_tension_rises():
    # At the start the tension is below lambda_clo: a constant lambda_0 opens the wound (I),
    # the ramp opens it first and then closes it; the outcome is decided once it has settled.
    assert T.regime_name(int(T.regime(P0, 0.1, **KW))) == "I"
    assert np.isinf(T.closure_time(P0, 0.1, **KW))
    code = T.regime_name(int(T.regime(P0, RAMP, **KW)))
    assert code in ("IIIa", "IIIb")
    tau = float(T.closure_time(P0, RAMP, **KW))
    assert tau > float(RAMP.t_settled)
    # A ramp that ends below the threshold opens, once settled; one that closes the wound
    # while still rising closes then, before its settled time.
    down = ramp(0.1, 1.0, 2.0, 0.5)
    assert T.regime_name(int(T.regime(P0, down, **KW))) == "I"
    assert np.isinf(T.closure_time(P0, down, **KW))
    fast = ramp(8.0, 8.0 + 1e-3, 50.0, 1.0)  # closes at t ~ 2, settles at t = 53
    assert float(T.closure_time(P0, fast, **KW)) < 5.0
    assert T.regime_name(int(T.regime(P0, fast, **KW))) in ("IIIa", "IIIb")


@pytest.mark.slow  # another profile type: its solves compile anew
def test_the_settled_time_protocol():
    knots = Knots(jnp.array([0.0, 3.0, 5.0]), jnp.array([0.1, 0.1, 3.0]))  # a method
    tau = T.closure_time(P0, knots, **KW)
    assert np.isfinite(tau) and tau > 5.0
    ref = _scipy(knots, 60.0)
    assert np.isclose(tau, ref.t_events[0][0], rtol=1e-7)
    # An explicit t_settled wins (a later one: the same closure, split elsewhere, through the
    # kinks of the profile); one earlier than the rise judges the wound too early.
    assert np.isclose(T.closure_time(P0, knots, t_settled=6.0, **KW), tau, rtol=1e-6)
    assert np.isinf(T.closure_time(P0, knots, t_settled=1.0, **KW))


def test_bad_profiles():
    with pytest.raises(ArgumentError, match="t_settled"):
        T.closure_time(P0, lambda t: 3.0 + 0.0 * t, **KW)
    with pytest.raises(ArgumentError, match="t_settled"):
        T.regime(P0, RAMP, t_settled=-1.0, **KW)
    with pytest.raises(ArgumentError, match="float scalar"):
        T.wound_perimeter_curve([0.0, 1.0], P0, lambda t: jnp.stack([t, t]), **KW)
    with pytest.raises(ArgumentError, match="profile"):
        T.closure_time_closed_form(P0, RAMP, **KW)
    with pytest.raises(ArgumentError, match="phi_w"):
        T.closure_time(P0, RAMP, phi_w=0.0, **KW)


def test_closure_time_is_finite_where_the_regime_closes():
    ramps = [ramp(0.1, l1, t_on, 0.5) for l1 in (1.0, 2.0, 3.0) for t_on in (0.5, 3.0)]
    for r in ramps:
        name = T.regime_name(int(T.regime(P0, r, **KW)))
        assert np.isfinite(T.closure_time(P0, r, **KW)) == (name in ("IIIa", "IIIb")), r


@pytest.mark.slow  # compiles the batched solves
def test_profiles_vmap_and_jit():
    lam_1 = jnp.array([2.5, 3.0, 4.0])
    ramps = jax.vmap(lambda x: eqx.tree_at(lambda r: r.lambda_1, RAMP, x))(lam_1)
    t = jnp.linspace(0.0, 6.0, 13)

    def curve(r):
        return T.wound_perimeter_curve(t, P0, r, **KW)

    batched = jax.vmap(curve)(ramps)
    one = [curve(eqx.tree_at(lambda r: r.lambda_1, RAMP, x)) for x in lam_1]
    np.testing.assert_allclose(batched, jnp.stack(one), rtol=1e-12)
    np.testing.assert_allclose(jax.jit(curve)(RAMP), curve(RAMP), rtol=1e-12)
    taus = jax.vmap(lambda r: T.closure_time(P0, r, **KW))(ramps)
    assert np.all(np.diff(np.asarray(taus)) < 0)  # a stronger cable closes sooner
