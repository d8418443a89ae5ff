"""Tests of vmjax.theory: the mean-field theory of `docs/model.md` sections 5 and 6."""

import inspect
import math
import subprocess
import sys

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import vmjax.theory as T
from vmjax._domains import ArgumentError
from vmjax.theory._thresholds import inflection_area_v, lambda_bif_printed_eq11_v

RHO6 = T.RHO_HEXAGON
HEX = dict(gamma=1.429, n_cells=225, rho=RHO6)


def _regular_polygon(n, area=1.0, centre=(0.0, 0.0), phase=0.0):
    k = np.arange(n)
    radius = np.sqrt(2 * area / (n * np.sin(2 * np.pi / n)))
    angle = phase + 2 * np.pi * k / n
    return np.stack([centre[0] + radius * np.cos(angle), centre[1] + radius * np.sin(angle)], -1)


def _fd(f, x, h=1e-6):
    return (f(x + h) - f(x - h)) / (2 * h)


# ----------------------------------------------------------------------------------------------
# Isoperimetric ratios.
# ----------------------------------------------------------------------------------------------


def test_regular_polygons():
    assert round(float(T.p0_crit(T.regular_polygon_rho(6))), 4) == 3.7224
    assert round(float(T.p0_crit(T.regular_polygon_rho(5))), 4) == 3.8119
    assert round(float(T.p0_crit()), 4) == 3.7224
    assert np.isclose(T.regular_polygon_rho(6), RHO6, rtol=1e-14)
    # The square and the circle limit.
    assert np.isclose(T.regular_polygon_rho(4), 1 / 16)
    assert np.isclose(T.regular_polygon_rho(1e6), 1 / (4 * np.pi))


def test_polygon_and_tissue_rho():
    hexagon = _regular_polygon(6, area=2.3, phase=0.3)
    assert np.isclose(T.polygon_rho(hexagon), RHO6, rtol=1e-12)
    square = _regular_polygon(4, centre=(5.0, 0.0))
    vertices = np.concatenate([hexagon, square, _regular_polygon(6, centre=(0.0, 5.0))])
    cells = [list(range(6)), list(range(6, 10)), list(range(10, 16))]
    expected = (2 * RHO6 + 1 / 16) / 3
    assert np.isclose(T.tissue_rho(vertices, cells), expected, rtol=1e-12)

    class Tissue:  # duck-typed: anything with .vertices and .cells
        pass

    tissue = Tissue()
    tissue.vertices, tissue.cells = vertices, cells
    assert np.isclose(T.tissue_rho(tissue), expected, rtol=1e-12)
    # jit (cells closed over), and a finite gradient that vanishes at a regular polygon.
    jitted = jax.jit(lambda x: T.tissue_rho(x, cells))
    assert np.isclose(jitted(vertices), expected, rtol=1e-12)
    grad = jax.grad(lambda x: T.polygon_rho(x))(jnp.asarray(hexagon))
    assert np.all(np.isfinite(grad)) and np.max(np.abs(grad)) < 1e-12


def test_tissue_rho_errors():
    square = _regular_polygon(4)
    with pytest.raises(ValueError, match="counter-clockwise"):
        T.polygon_rho(square[::-1])
    with pytest.raises(ValueError, match="shape"):
        T.tissue_rho(np.zeros((4, 3)), [[0, 1, 2]])
    with pytest.raises(ValueError, match="vertex 7"):
        T.tissue_rho(square, [[0, 1, 7]])
    with pytest.raises(ValueError, match="at least 3"):
        T.tissue_rho(square, [[0, 1]])
    with pytest.raises(ValueError, match="cells"):
        T.tissue_rho(square)
    with pytest.raises(ValueError, match="finite"):
        T.polygon_rho(np.full((4, 2), np.nan))
    with pytest.raises(Exception, match="counter-clockwise"):
        jax.jit(T.polygon_rho)(square[::-1])


# ----------------------------------------------------------------------------------------------
# The free energy, Eq. 6 and Eq. 8.
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "params",
    [
        dict(p0=3.6, lambda_w=0.0, n_wound=1, rho_w=None),
        dict(p0=3.8, lambda_w=0.7, n_wound=10, rho_w=0.06),
        dict(p0=3.2, lambda_w=-0.3, n_wound=3, rho_w=0.075),
    ],
)
def test_eq8_is_the_derivative_of_eq6(params):
    p0, lam = params.pop("p0"), params.pop("lambda_w")
    kw = dict(HEX, **params)
    p_w = jnp.linspace(-12.0, 12.0, 49)
    grad = jax.vmap(jax.grad(lambda p: T.free_energy(p, p0, lam, **kw)))(p_w)
    np.testing.assert_allclose(T.free_energy_derivative(p_w, p0, lam, **kw), grad, atol=1e-10)
    grad2 = jax.vmap(jax.grad(lambda p: T.free_energy_derivative(p, p0, lam, **kw)))(p_w)
    np.testing.assert_allclose(
        T.free_energy_second_derivative(p_w, p0, lam, **kw), grad2, atol=1e-10
    )


def test_free_energy_parts():
    # At p_W(0) every remaining cell has unit area, so only the perimeter term is left.
    kw = dict(HEX, n_wound=10)
    p_init = T.initial_wound_perimeter(**kw)
    assert np.isclose(p_init, np.sqrt(10 / RHO6))
    f = T.free_energy(p_init, 3.5, 0.0, **kw)
    expected = (225 - 10) * 1.429 / 2 * (np.sqrt(1 / RHO6) - 3.5) ** 2
    assert np.isclose(f, expected, rtol=1e-12)
    assert np.isclose(T.free_energy(p_init, 3.5, 0.4, **kw) - f, 0.4 * p_init)


def test_purse_string_parametrisation():
    lam = T.lambda_w_from_purse_string(0.25, 3.6, gamma=1.5)
    assert np.isclose(lam, 0.25 + 1.5 * 3.6)
    assert np.isclose(T.purse_string_from_lambda_w(lam, 3.6, gamma=1.5), 0.25)


# ----------------------------------------------------------------------------------------------
# Thresholds.
# ----------------------------------------------------------------------------------------------


@pytest.mark.parametrize("n_wound", [1, 10])
def test_p0_bif_exact_is_the_curvature_zero(n_wound):
    kw = dict(HEX, n_wound=n_wound)
    p0 = T.p0_bif(**kw)
    assert abs(float(T.free_energy_second_derivative(0.0, p0, **kw))) < 1e-12
    assert T.free_energy_second_derivative(0.0, p0 - 1e-3, **kw) < 0
    assert T.free_energy_second_derivative(0.0, p0 + 1e-3, **kw) > 0


@pytest.mark.parametrize("n_wound", [1, 10])
def test_p0_bif_converges_to_eq9(n_wound):
    n_cells = np.array([225.0, 900.0, 3600.0, 14400.0])
    kw = dict(gamma=1.429, n_wound=n_wound, rho=RHO6)
    exact = T.p0_bif(n_cells=n_cells, **kw)
    first = T.p0_bif_first_order(n_cells=n_cells, **kw)
    shift = exact - T.p0_crit()
    error = np.abs(np.asarray(exact - first))
    # The shift is first order in 1/N_C and the error second order.
    assert np.all(np.diff(np.asarray(shift * n_cells)) < 0.05 * shift[0] * 225)
    np.testing.assert_allclose(error[1:] / error[:-1], 1 / 16, rtol=0.05)


@pytest.mark.parametrize("n_wound", [1, 10])
def test_lambda_bif_is_the_saddle_node(n_wound):
    # Brute force, independent of the root find: lambda_bif = -min_{p>0} (dF/dp_W at lambda=0),
    # and F' = F'' = 0 there.
    kw = dict(HEX, n_wound=n_wound)
    p_w = jnp.linspace(1e-3, 0.999 * np.sqrt(225 / RHO6), 400001)
    for p0 in [3.0, 3.5, 3.7, 3.72]:
        lam = float(T.lambda_bif(p0, **kw))
        brute = -float(jnp.min(T.free_energy_derivative(p_w, p0, 0.0, **kw)))
        assert np.isclose(lam, brute, rtol=1e-7)
        u_m = float(inflection_area_v(p0, 1.429, 225.0, float(n_wound), RHO6))
        p_m = np.sqrt(u_m / RHO6)
        assert abs(float(T.free_energy_second_derivative(p_m, p0, lam, **kw))) < 1e-9
        assert abs(float(T.free_energy_derivative(p_m, p0, lam, **kw))) < 1e-9
    assert np.isnan(T.lambda_bif(T.p0_bif(**kw) + 1e-9, **kw))
    assert np.isnan(T.lambda_bif_leading_order(T.p0_bif_first_order(**kw) + 1e-9, **kw))


@pytest.mark.parametrize("n_wound", [1, 10])
def test_lambda_bif_converges_to_leading_order(n_wound):
    # At a fixed distance below p0_crit in units of N_W / N_C the relative error is O(1/N_C).
    scaled = jnp.array([0.25, 1.0, 4.0])
    errors = []
    for n_cells in [225.0, 900.0, 3600.0, 14400.0]:
        kw = dict(gamma=1.429, n_cells=n_cells, n_wound=n_wound, rho=RHO6)
        p0 = T.p0_crit() * (1 - scaled * n_wound / n_cells)
        exact = T.lambda_bif(p0, **kw)
        errors.append(np.max(np.abs(np.asarray(T.lambda_bif_leading_order(p0, **kw) / exact - 1))))
    errors = np.asarray(errors)
    assert errors[-1] < 5e-4
    np.testing.assert_allclose(errors[1:] / errors[:-1], 1 / 4, rtol=0.1)


@settings(max_examples=60, deadline=None)
@given(
    p0=st.floats(2.0, 4.2),
    gamma=st.floats(0.1, 5.0),
    n_wound=st.integers(1, 30),
    n_cells=st.sampled_from([100.0, 225.0, 1000.0]),
    rho=st.floats(0.04, 0.079),
    rho_w=st.floats(0.04, 0.079),
)
def test_lambda_bif_at_least_lambda_clo(p0, gamma, n_wound, n_cells, rho, rho_w):
    kw = dict(gamma=gamma, n_cells=n_cells, n_wound=n_wound, rho=rho, rho_w=rho_w)
    bif, clo = float(T.lambda_bif(p0, **kw)), float(T.lambda_clo(p0, **kw))
    if not math.isnan(bif):
        assert bif >= clo - 1e-9 * max(1.0, abs(clo))
    else:
        assert p0 >= float(T.p0_bif(**kw))


@pytest.mark.parametrize("n_wound, rho_w", [(1, None), (10, None), (10, 0.06)])
def test_p0_star_is_where_the_curves_touch(n_wound, rho_w):
    kw = dict(HEX, n_wound=n_wound, rho_w=rho_w)
    p0s = float(T.p0_star(**kw))
    assert np.isclose(T.lambda_bif(p0s, **kw), T.lambda_clo(p0s, **kw), rtol=1e-8)
    slope_bif = jax.grad(lambda p: T.lambda_bif(p, **kw))(p0s)
    slope_clo = jax.grad(lambda p: T.lambda_clo(p, **kw))(p0s)
    assert np.isclose(slope_bif, slope_clo, rtol=1e-6)
    # The leading-order curve touches lambda_clo too, to leading order.
    assert np.isclose(T.lambda_bif_leading_order(p0s, **kw), T.lambda_clo(p0s, **kw), rtol=0.02)


def test_printed_eq11_is_wrong():
    # `docs/model.md` section 6: the printed Eq. 11 lies below lambda_clo (impossible, since
    # lambda_bif >= lambda_clo) over most of the range for N_W = 10, and it is about half the
    # exact lambda_bif everywhere.
    p0 = jnp.linspace(3.0, 3.65, 24)
    for n_wound in [1.0, 10.0]:
        kw = dict(HEX, n_wound=n_wound)
        printed = lambda_bif_printed_eq11_v(p0, 1.429, 225.0, n_wound, RHO6, RHO6)
        assert np.all(np.asarray(printed < 0.7 * T.lambda_bif(p0, **kw)))
        if n_wound == 10.0:
            assert np.all(np.asarray(printed < T.lambda_clo(p0, **kw)))


# ----------------------------------------------------------------------------------------------
# Regimes.
# ----------------------------------------------------------------------------------------------


def _brute_force_regimes(p0, lam, kw):
    """Classify from F' on a fine grid and the flow from p_W(0): independent of _regimes.py."""
    p_init = float(T.initial_wound_perimeter(**kw))
    p_max = 0.999 * np.sqrt(kw["n_cells"] / (kw["rho_w"] or kw["rho"]))
    # Fine where the stationary points that decide the regime lie, coarse beyond.
    p = np.concatenate(
        [
            np.linspace(-p_max, -4 * p_init, 2000, endpoint=False),
            np.linspace(-4 * p_init, 4 * p_init, 40001, endpoint=False),
            np.linspace(4 * p_init, p_max, 2000),
        ]
    )
    fp = np.asarray(
        T.free_energy_derivative(jnp.asarray(p)[None, :], p0[:, None], lam[:, None], **kw)
    )
    slope = np.asarray(T.free_energy_derivative(p_init, p0, lam, **kw))
    names = []
    for k in range(len(p0)):
        minima = p[1:][(fp[k, :-1] < 0) & (fp[k, 1:] >= 0)]
        if slope[k] <= 0:
            names.append("I")
        elif np.any((minima > 0) & (minima < p_init)):
            names.append("II")
        else:
            names.append("IIIb" if np.any(minima > p_init) else "IIIa")
    return np.asarray(names)


@pytest.mark.parametrize("n_wound", [1, 10])
def test_regime_against_brute_force(n_wound):
    kw = dict(HEX, n_wound=n_wound, rho_w=None)
    rng = np.random.default_rng(n_wound)
    p0 = rng.uniform(3.0, 4.0, 120)
    lam = rng.uniform(0.0, 1.5 * float(T.lambda_clo(3.0, **kw)), 120)
    # Add points in the thin regime II sliver and just off every boundary.
    p0s, p0b = float(T.p0_star(**kw)), float(T.p0_bif(**kw))
    sliver = np.linspace(p0s, p0b, 8)[1:-1]
    clo = np.asarray(T.lambda_clo(sliver, **kw))
    bif = np.asarray(T.lambda_bif(sliver, **kw))
    p0 = np.concatenate([p0, sliver, sliver, sliver])
    lam = np.concatenate([lam, 0.5 * (np.maximum(clo, 0) + bif), bif * 1.001, clo - 1e-3])
    names = T.regime_name(np.asarray(T.regime(jnp.asarray(p0), jnp.asarray(lam), **kw)))
    assert set(names) == {"I", "II", "IIIa", "IIIb"}
    bif_all = np.asarray(T.lambda_bif(jnp.asarray(p0), **kw))
    clo_all = np.asarray(T.lambda_clo(jnp.asarray(p0), **kw))
    near = (np.abs(lam - clo_all) < 1e-6) | (
        np.abs(lam - np.nan_to_num(bif_all, nan=-1.0)) < 1e-6 * np.maximum(bif_all, 1e-3)
    )
    brute = _brute_force_regimes(jnp.asarray(p0), jnp.asarray(lam), kw)
    mismatch = (names != brute) & ~near
    assert not np.any(mismatch), (p0[mismatch], lam[mismatch], names[mismatch])


def test_regime_negative_tension_and_boundaries():
    kw = dict(HEX, n_wound=10)
    # lambda_clo < lambda_W < 0 (p0 > p0_crit): p_W = 0 repels, so partial closure.
    assert T.regime_name(int(T.regime(3.9, -0.1, **kw))) == "II"
    assert T.regime_name(int(T.regime(3.9, -1.0, **kw))) == "I"
    # lambda_W = 0 above p0_bif: the single minimum is p_W = 0.
    assert T.regime_name(int(T.regime(3.9, 0.0, **kw))) == "IIIa"
    assert T.regime_name(int(T.regime(3.75, 0.0, **kw))) == "II"  # p0_crit < p0 < p0_bif
    assert T.regime_name(int(T.regime(3.7, 0.0, **kw))) == "I"
    with pytest.raises(ValueError, match="regime code"):
        T.regime_name(7)
    assert list(T.regime_name(np.arange(4))) == list(T.REGIME_NAMES)


@pytest.mark.parametrize("n_wound", [1, 10])
def test_diagram_boundaries_agree_with_classifier(n_wound):
    data = T.regime_diagram_data(
        (3.0, 4.0), (0.0, 2.0 * n_wound**0.5), resolution=121, n_wound=n_wound, **HEX
    )
    lam = data["lambda_w"][:, None]
    clo, bif = data["lambda_clo"][None, :], data["lambda_bif"][None, :]
    between = np.where(data["p0"][None, :] < data["p0_star"], 3, 1)
    above_bif = np.isnan(bif) | (lam > np.nan_to_num(bif, nan=-np.inf))
    expected = np.where(lam <= clo, 0, np.where(above_bif, 2, between))
    # Only points on a drawn curve may disagree (the classifier decides them exactly).
    step = data["lambda_w"][1] - data["lambda_w"][0]
    on_curve = (np.abs(lam - clo) < 1e-9) | (np.abs(lam - np.nan_to_num(bif, nan=1e9)) < 1e-9)
    assert np.all((data["regime"] == expected) | on_curve)
    assert step > 0 and np.sum(data["regime"] == 1) > 0
    # The sliver of regime II: thin for N_W = 1, ten times wider for N_W = 10.
    width = data["p0_bif"] - data["p0_star"]
    assert np.isclose(width, T.p0_crit() * (1.5 + 6 * RHO6 / 1.429) * n_wound / 225, rtol=0.05)


# ----------------------------------------------------------------------------------------------
# Closure times.
# ----------------------------------------------------------------------------------------------


def test_closure_time_matches_quadrature_and_regimes():
    kw = dict(HEX, n_wound=1)
    p_init = float(T.initial_wound_perimeter(**kw))
    p0 = jnp.array([3.0, 3.5, 3.5, 3.6, 3.75, 3.9, 3.6, 3.72])
    lam = jnp.array([5.0, 1.0, 0.5, 0.2, 0.05, 0.3, 0.1, 0.01])
    # Scalar calls share one compilation of the solve (each new array shape compiles anew).
    tau = np.array([float(T.closure_time(a, b, **kw)) for a, b in zip(p0, lam, strict=True)])
    names = [T.regime_name(int(T.regime(a, b, **kw))) for a, b in zip(p0, lam, strict=True)]
    p = np.linspace(0.0, p_init, 100001)
    for k in range(len(p0)):
        closes = names[k] in ("IIIa", "IIIb")
        assert np.isfinite(tau[k]) == closes, (k, names[k])
        if closes:  # tau = int_0^p(0) dp / F'(p)
            fp = np.asarray(T.free_energy_derivative(jnp.asarray(p), p0[k], lam[k], **kw))
            assert np.isclose(tau[k], np.trapezoid(1 / fp, p), rtol=1e-6)


def test_closed_form_far_above_threshold():
    kw = dict(HEX, n_wound=1)
    lams = [1.0, 10.0, 100.0]
    closed = np.array([float(T.closure_time_closed_form(3.5, lam, **kw)) for lam in lams])
    exact = np.array([float(T.closure_time(3.5, lam, **kw)) for lam in lams])
    error = np.abs(closed / exact - 1)
    assert np.all(np.diff(error) < 0) and error[-1] < 1e-4
    assert np.isinf(T.closure_time_closed_form(3.5, 0.2, **kw))  # below lambda_clo
    # At p0 = p0_crit, the limit p_W(0) / lambda_W.
    pc = float(T.p0_crit())
    assert np.isclose(T.closure_time_closed_form(pc, 2.0, **kw), np.sqrt(1 / RHO6) / 2.0)


@pytest.mark.parametrize("rho_w", [0.05, 0.078])
def test_generalised_eq12_is_exact_as_n_cells_grows(rho_w):
    # As 1/N_C -> 0 the generalised Eq. 12 is exact for any rho_W; the paper's form (the
    # rho_W = rho case) is off by the factor rho / rho_W.
    p0, lam = jnp.array([3.5, 3.9]), jnp.array([1.0, 0.5])
    kw = dict(gamma=1.429, n_wound=1, rho=RHO6, rho_w=rho_w)
    errors = []
    for n_cells in [1e3, 1e4, 1e5]:
        exact = jnp.stack(
            [T.closure_time(a, b, n_cells=n_cells, **kw) for a, b in zip(p0, lam, strict=True)]
        )
        closed = T.closure_time_closed_form(p0, lam, n_cells=n_cells, **kw)
        errors.append(np.max(np.abs(np.asarray(closed / exact - 1))))
    assert errors[-1] < 1e-3 and errors[2] < errors[1] < errors[0]
    clo = T.lambda_clo(p0, **kw)
    paper = -T.p0_crit() * jnp.log(lam / (lam - clo)) / (1.429 * (p0 - T.p0_crit()))
    closed = T.closure_time_closed_form(p0, lam, **kw)
    np.testing.assert_allclose(paper / closed, rho_w / RHO6, rtol=1e-12)


def test_dimensional_time():
    assert np.isclose(T.dimensional_time(2.5, phi_w=3.0), 7.5)
    assert np.isinf(T.dimensional_time(np.inf))
    with pytest.raises(ValueError, match="phi_w"):
        T.dimensional_time(1.0, phi_w=0.0)
    with pytest.raises(ValueError, match="tau"):
        T.dimensional_time(-1.0)


@pytest.mark.slow  # compiles the solve once more, for max_steps=2
def test_closure_time_solver_failure():
    kw = dict(HEX, n_wound=1)
    assert np.isnan(T.closure_time(3.5, 1.0, max_steps=2, throw=False, **kw))
    with pytest.raises(RuntimeError, match="max_steps"):
        T.closure_time(3.5, 1.0, max_steps=2, **kw)


@pytest.mark.slow  # one more compilation of the sensitivity solve
def test_closure_time_gradient_all_parameters():
    names = ("gamma", "n_cells", "n_wound", "rho", "rho_w")

    def tau(p):
        return T.closure_time(p[0], p[1], **dict(zip(names, p[2:], strict=True)))

    point = jnp.array([3.6, 1.0, 1.429, 225.0, 3.0, 0.0721, 0.07])
    grad = jax.grad(tau)(point)
    for k in range(7):
        step = jnp.zeros(7).at[k].set(1e-6 * point[k])
        fd = (tau(point + step) - tau(point - step)) / (2e-6 * point[k])
        assert np.isclose(grad[k], fd, rtol=1e-5), (k, grad[k], fd)


# ----------------------------------------------------------------------------------------------
# Transformations: jit, vmap, grad on every function.
# ----------------------------------------------------------------------------------------------

KW = dict(gamma=1.429, n_cells=225.0, n_wound=3.0, rho=RHO6, rho_w=0.07)


def _closure(lam):
    return T.closure_time(3.6, lam, **KW)


# (name, function of one float, a point where it is smooth)
SCALAR_FUNCTIONS = [
    ("free_energy", lambda x: T.free_energy(4.0, x, 0.3, **KW), 3.6),
    ("free_energy_p_w", lambda x: T.free_energy(x, 3.6, 0.3, **KW), 4.0),
    ("free_energy_derivative", lambda x: T.free_energy_derivative(4.0, x, 0.3, **KW), 3.6),
    ("free_energy_second_derivative", lambda x: T.free_energy_second_derivative(4.0, x, **KW), 3.6),
    ("lambda_clo", lambda x: T.lambda_clo(x, **KW), 3.6),
    ("lambda_bif", lambda x: T.lambda_bif(x, **KW), 3.6),
    ("lambda_bif_leading_order", lambda x: T.lambda_bif_leading_order(x, **KW), 3.6),
    ("lambda_bif_gamma", lambda x: T.lambda_bif(3.6, **dict(KW, gamma=x)), 1.4),
    ("p0_bif", lambda x: T.p0_bif(**dict(KW, gamma=x)), 1.4),
    ("p0_bif_first_order", lambda x: T.p0_bif_first_order(**dict(KW, gamma=x)), 1.4),
    ("p0_star", lambda x: T.p0_star(**dict(KW, rho=x)), 0.07),
    ("p0_crit", lambda x: T.p0_crit(x), 0.07),
    ("regular_polygon_rho", lambda x: T.regular_polygon_rho(x), 6.0),
    ("initial_wound_perimeter", lambda x: T.initial_wound_perimeter(**dict(KW, rho_w=x)), 0.07),
    ("lambda_w_from_purse_string", lambda x: T.lambda_w_from_purse_string(0.1, x), 3.6),
    ("purse_string_from_lambda_w", lambda x: T.purse_string_from_lambda_w(5.0, x), 3.6),
    ("closure_time_closed_form", lambda x: T.closure_time_closed_form(3.6, x, **KW), 1.0),
    ("dimensional_time", lambda x: T.dimensional_time(x, phi_w=2.0), 1.0),
    ("polygon_rho", lambda x: T.polygon_rho(_regular_polygon(5) * jnp.stack([x, 1.0])[None]), 1.3),
]


# Each is one more compilation of a bisection; the p0 derivative is tested already.
_SLOW = {"lambda_bif_gamma"}


@pytest.mark.parametrize(
    "name, fn, x",
    [
        pytest.param(*f, id=f[0], marks=[pytest.mark.slow] if f[0] in _SLOW else [])
        for f in SCALAR_FUNCTIONS
    ],
)
def test_jit_vmap_grad(name, fn, x):
    x = jnp.asarray(x)
    eager = fn(x)
    assert np.isfinite(eager)
    np.testing.assert_allclose(jax.jit(fn)(x), eager, rtol=1e-12)
    xs = x * jnp.array([0.99, 1.0, 1.01])
    np.testing.assert_allclose(
        jax.vmap(fn)(xs), jnp.stack([fn(xi) for xi in xs]), rtol=1e-10, atol=1e-14
    )
    grad = jax.grad(fn)(x)
    np.testing.assert_allclose(grad, _fd(fn, x, h=1e-6 * float(x)), rtol=1e-5, atol=1e-9)


def test_closure_time_jit_grad():
    eager = _closure(1.0)
    assert np.isfinite(eager)
    np.testing.assert_allclose(jax.jit(_closure)(1.0), eager, rtol=1e-12)
    np.testing.assert_allclose(jax.grad(_closure)(1.0), _fd(_closure, 1.0), rtol=1e-5)
    assert jax.grad(lambda lam: T.closure_time(3.0, lam))(0.1) == 0.0  # never closes: inf


@pytest.mark.slow  # two more compilations of the solve
def test_closure_time_vmap():
    lam = jnp.array([0.5, 1.0, 2.0])
    np.testing.assert_allclose(
        jax.vmap(_closure)(lam), jnp.stack([_closure(x) for x in lam]), rtol=1e-12
    )
    grads = jax.vmap(jax.grad(_closure))(lam)
    np.testing.assert_allclose(grads, [_fd(_closure, float(x)) for x in lam], rtol=1e-5)
    grad_p0 = jax.grad(lambda p: T.closure_time(p, 1.0, **KW))(3.6)
    assert np.isclose(grad_p0, _fd(lambda p: T.closure_time(p, 1.0, **KW), 3.6), rtol=1e-5)


def test_regime_jit_vmap_over_a_grid():
    p0, lam = jnp.meshgrid(jnp.linspace(3.0, 4.0, 5), jnp.linspace(0.0, 1.0, 4))
    grid = jax.vmap(jax.vmap(lambda a, b: T.regime(a, b, **KW)))(p0, lam)
    assert grid.dtype == jnp.int32 and grid.shape == (4, 5)
    assert len(set(T.regime_name(np.asarray(grid)).ravel())) >= 3
    np.testing.assert_array_equal(jax.jit(lambda a, b: T.regime(a, b, **KW))(p0, lam), grid)
    for i, j in [(0, 0), (1, 2), (3, 4), (2, 3)]:
        assert T.regime(p0[i, j], lam[i, j], **KW) == grid[i, j]


# ----------------------------------------------------------------------------------------------
# Bad arguments: clear errors, eagerly and under jit / vmap.
# ----------------------------------------------------------------------------------------------

BAD = [
    ("n_wound must be smaller", dict(n_wound=225)),
    ("n_wound must be smaller", dict(n_wound=300)),
    ("gamma.*must be positive", dict(gamma=-1.0)),
    ("gamma.*finite", dict(gamma=float("nan"))),
    ("n_wound.*positive", dict(n_wound=0)),
    ("rho.*1/\\(4 pi\\)", dict(rho=0.1)),
    ("rho_w.*1/\\(4 pi\\)", dict(rho_w=-0.01)),
    ("n_cells.*finite", dict(n_cells=float("inf"))),
]


def _pattern(message):
    return message.replace(
        "n_wound must be smaller", "n_wound = .*: must be smaller than `n_cells`"
    )


@pytest.mark.parametrize("message, bad", BAD)
def test_bad_model_parameters(message, bad):
    kw = dict(HEX, n_wound=1)
    kw.update(bad)
    for fn in (
        lambda: T.lambda_clo(3.6, **kw),
        lambda: T.lambda_bif(3.6, **kw),
        lambda: T.regime(3.6, 0.1, **kw),
        lambda: T.free_energy(1.0, 3.6, **kw),
        lambda: T.closure_time_closed_form(3.6, 1.0, **kw),
        lambda: T.p0_bif(**kw),
    ):
        with pytest.raises(ArgumentError, match=_pattern(message)):
            fn()


@pytest.mark.parametrize(
    "message, fn",
    [
        ("p0.*finite", lambda: T.lambda_clo(float("nan"))),
        ("p0.*positive", lambda: T.lambda_bif(-3.0)),
        ("lambda_w.*finite", lambda: T.regime(3.6, float("nan"))),
        ("lambda_w.*finite", lambda: T.closure_time(3.6, float("inf"))),
        ("p_w.*whole tissue", lambda: T.free_energy(100.0, 3.6)),
        ("p0", lambda: T.free_energy(1.0, "3.6")),
        ("n.*>= 3", lambda: T.regular_polygon_rho(2)),
        ("max_steps", lambda: T.closure_time(3.6, 1.0, max_steps=0)),
    ],
)
def test_bad_values_eagerly(message, fn):
    with pytest.raises(ArgumentError, match=message):
        fn()


def test_bad_values_under_jit_and_vmap():
    def run(fn, *args):
        return jax.block_until_ready(fn(*args))

    bad_nw = jax.jit(lambda nw: T.lambda_bif(3.6, n_wound=nw))
    assert np.isfinite(run(bad_nw, 1.0))
    with pytest.raises(Exception, match="must be smaller than `n_cells`"):
        run(bad_nw, 300.0)
    bad_gamma = eqx.filter_jit(lambda g: T.regime(3.6, 0.2, gamma=g))
    with pytest.raises(Exception, match="gamma.*must be positive"):
        run(bad_gamma, -1.0)
    bad_p0 = jax.vmap(lambda p: T.closure_time_closed_form(p, 1.0))
    with pytest.raises(Exception, match="p0.*finite"):
        run(bad_p0, jnp.array([3.6, jnp.nan]))
    bad_lam = jax.jit(_closure)
    with pytest.raises(Exception, match="lambda_w.*finite"):
        run(bad_lam, jnp.nan)
    with pytest.raises(Exception, match="gamma.*must be positive"):
        run(jax.grad(lambda g: T.lambda_bif(3.6, gamma=g)), -1.0)


# ----------------------------------------------------------------------------------------------
# The model keywords: defined once (vmjax/theory/_model.py), the same in every signature.
# ----------------------------------------------------------------------------------------------

MODEL_FUNCTIONS = [
    T.free_energy,
    T.free_energy_derivative,
    T.free_energy_second_derivative,
    T.initial_wound_perimeter,
    T.p0_bif,
    T.p0_bif_first_order,
    T.p0_star,
    T.lambda_clo,
    T.lambda_bif,
    T.lambda_bif_leading_order,
    T.regime,
    T.closure_time,
    T.closure_time_closed_form,
    T.wound_perimeter_curve,
    T.regime_diagram_data,
]


@pytest.mark.parametrize("fn", MODEL_FUNCTIONS, ids=lambda f: f.__name__)
def test_model_keywords_in_every_signature(fn):
    params = inspect.signature(fn).parameters
    for name, default in [("gamma", 1.429), ("n_cells", 225), ("n_wound", 1)]:
        assert params[name].kind is inspect.Parameter.KEYWORD_ONLY
        assert params[name].default == default
    assert params["rho"].default is None and params["rho_w"].default is None
    assert "model" not in params
    doc = fn.__doc__
    assert "MODEL_ARGS" not in doc and "MODEL_RAISES" not in doc
    as_for = "As for [`vmjax.theory.free_energy`][]" in doc  # the energy's derivatives
    assert as_for or ("- `n_wound`: $N_W$" in doc and "`vmjax.ArgumentError`" in doc)


def test_model_keywords_behave_as_keywords():
    # Defaults, keywords and unknown keywords as before; rho_w defaults to rho.
    assert T.lambda_clo(3.6) == T.lambda_clo(3.6, gamma=1.429, n_cells=225, n_wound=1)
    assert np.isclose(T.lambda_clo(3.6, rho=0.07), T.lambda_clo(3.6, rho=0.07, rho_w=0.07))
    assert not np.isclose(T.lambda_clo(3.6, rho=0.07), T.lambda_clo(3.6, rho=0.07, rho_w=0.06))
    with pytest.raises(TypeError, match="unexpected keyword"):
        T.lambda_clo(3.6, n_wounds=2)
    with pytest.raises(TypeError):
        T.p0_bif(1.429)  # keyword-only, as before


def test_errors_are_argument_errors_naming_the_argument():
    with pytest.raises(ArgumentError) as info:
        T.lambda_clo(3.6, n_wound=300)
    assert info.value.argument == "n_wound" and info.value.value == 300
    with pytest.raises(ArgumentError) as info:
        T.regime(3.6, lambda t: t)  # a profile without a settled time
    assert info.value.argument == "t_settled"
    with pytest.raises(ArgumentError, match="profile") as info:
        T.free_energy(1.0, 3.6, lambda t: t)  # the energy takes a number
    assert info.value.argument == "lambda_w"
    with pytest.raises(ArgumentError) as info:
        T.tissue_rho(np.zeros((3, 2)), [[0, 1]])
    assert info.value.argument == "cells"


def test_import_theory_is_free_of_matplotlib():
    code = "import sys, vmjax.theory; assert 'matplotlib' not in sys.modules"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]


@pytest.mark.parametrize(
    "old, new",
    [
        ("plot_energy", "plot_meanfield_energy"),
        ("energy_figure", "meanfield_energy_figure"),
        ("plot_regime_diagram", "plot_meanfield_regimes"),
        ("regime_diagram_figure", "meanfield_regimes_figure"),
        ("REGIME_COLORS", "REGIME_COLORS"),
    ],
)
def test_moved_figures_keep_their_old_names(old, new):
    import vmjax.analysis as va

    with pytest.warns(DeprecationWarning, match=f"vmjax.analysis.{new}"):
        assert getattr(T, old) is getattr(va, new)
    with pytest.raises(AttributeError):
        T.no_such_name  # noqa: B018


def test_energy_double_well_at_zero_tension():
    kw = dict(HEX, n_wound=10)
    p = jnp.linspace(-2.0, 2.0, 401) * T.initial_wound_perimeter(**kw)
    f = np.asarray(T.free_energy(p, 3.6, 0.0, **kw))
    interior = (f[1:-1] < f[:-2]) & (f[1:-1] < f[2:])
    assert np.sum(interior) == 2 and np.allclose(f, f[::-1])
    f = np.asarray(T.free_energy(p, 3.9, 0.0, **kw))
    assert np.argmin(f) == 200  # a single well at p_W = 0 above p0_bif
