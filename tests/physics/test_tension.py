"""Wound tensions that build up in time (`vmjax.Ramp`, `vmjax.PiecewiseLinear`): the profiles,
the energy at time t, runs with a profile (the constant case exactly, recoil then closure, the
open stop armed once the tension has settled) and sweeps of ramp parameters."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import vmjax
from vmjax import ArgumentError, PiecewiseLinear, Ramp
from vmjax.physics import tension_from_dict


def test_ramp_formula_and_limits():
    r = Ramp(0.2, 1.4, 2.0, 0.5)
    t = np.array([-10.0, 1.5, 2.0, 2.5, 10.0])
    expect = 0.2 + 1.2 * 0.5 * (1 + np.tanh((t - 2.0) / 0.5))
    np.testing.assert_allclose(np.asarray(jax.vmap(r)(jnp.asarray(t))), expect, rtol=1e-14)
    assert float(r(2.0)) == pytest.approx(0.8)
    assert float(r.t_settled) == pytest.approx(3.5) and float(r.final) == 1.4
    # A ramp from a value to itself is that constant exactly, settled from the start.
    c = Ramp(0.7, 0.7, 2.0, 0.5)
    assert all(float(c(s)) == 0.7 for s in (-5.0, 1.99, 2.0, 7.0))
    assert float(c.t_settled) == -np.inf


def test_ramp_is_smooth_in_all_four_parameters():
    def f(theta, t):
        return Ramp(*theta)(t)

    theta = jnp.array([0.2, 1.4, 2.0, 0.5])
    for t in (1.0, 2.0, 2.7):
        g = jax.grad(f)(theta, t)
        h = 1e-6
        fd = [(f(theta.at[i].add(h), t) - f(theta.at[i].add(-h), t)) / (2 * h) for i in range(4)]
        np.testing.assert_allclose(np.asarray(g), np.asarray(fd), rtol=1e-6, atol=1e-10)
        assert np.all(np.isfinite(np.asarray(jax.grad(f, argnums=1)(theta, t))))


def test_piecewise_linear():
    p = PiecewiseLinear([0.0, 2.0, 4.0], [0.1, 0.1, 3.0])
    assert float(p(-1.0)) == pytest.approx(0.1) and float(p(3.0)) == pytest.approx(1.55)
    assert float(p(9.0)) == pytest.approx(3.0) and float(p.t_settled) == 4.0
    assert tension_from_dict(json.loads(json.dumps(p.as_dict()))).as_dict() == p.as_dict()


@pytest.mark.parametrize(
    "make, name",
    [
        (lambda: Ramp(0.0, 1.0, 1.0, 0.0), "t_ramp"),
        (lambda: Ramp(0.0, 1.0, np.nan, 0.5), "t_on"),
        (lambda: Ramp(0.0, [1.0, 2.0], 1.0, 0.5), "lambda_1"),
        (lambda: PiecewiseLinear([0.0], [1.0]), "times"),
        (lambda: PiecewiseLinear([0.0, 0.0], [1.0, 2.0]), "times"),
        (lambda: PiecewiseLinear([0.0, 1.0], [1.0]), "values"),
        (lambda: PiecewiseLinear([0.0, 1.0], [1.0, np.inf]), "lambda_w"),
        (lambda: tension_from_dict({"kind": "spline"}), "lambda_w"),
    ],
)
def test_bad_profiles_raise_argument_errors(make, name):
    with pytest.raises(ArgumentError) as e:
        make()
    assert e.value.argument == name


def test_profile_records_and_physical_range():
    params = vmjax.Params(1.429, 3.5, Ramp(0.0, 2.0, 1.0, 0.25))
    assert params.as_dict()["lambda_w"] == {
        "kind": "ramp",
        "lambda_0": 0.0,
        "lambda_1": 2.0,
        "t_on": 1.0,
        "t_ramp": 0.25,
    }
    t = vmjax.make_wound(vmjax.hexagonal_tissue(5, 5), 1)
    with pytest.raises(ArgumentError, match="lambda_1"):
        vmjax.simulate(t, vmjax.Params(1.429, 3.5, Ramp(0.0, 200.0, 1.0, 0.25)), 0.2)


def test_energy_and_forces_at_time_t():
    t = vmjax.make_wound(vmjax.hexagonal_tissue(5, 5), 1)
    x = np.asarray(t.vertices) * 1.01
    ramp = Ramp(0.2, 1.4, 2.0, 0.5)
    for s in (0.0, 2.1, 5.0):
        lam = float(ramp(s))
        e_ramp = vmjax.energy(x, t, vmjax.Params(1.429, 3.5, ramp), s)
        e_const = vmjax.energy(x, t, vmjax.Params(1.429, 3.5, lam))
        assert float(e_ramp) == pytest.approx(float(e_const), rel=1e-13)
        np.testing.assert_allclose(
            vmjax.forces(x, t, vmjax.Params(1.429, 3.5, ramp), s),
            vmjax.forces(x, t, vmjax.Params(1.429, 3.5, lam)),
            rtol=1e-12,
            atol=1e-14,
        )


@pytest.fixture(scope="module")
def wound10():
    return vmjax.make_wound(vmjax.hexagonal_tissue(9, 9), 4)


@pytest.mark.slow
@pytest.mark.parametrize("solver, n_w, lam", [("bosh3", 4, 2.0), ("euler", 1, 0.6)])
def test_ramp_to_itself_is_the_constant_run(solver, n_w, lam):
    t = vmjax.make_wound(vmjax.hexagonal_tissue(9, 9), n_w)
    a = vmjax.simulate(t, vmjax.Params(1.429, 3.5, lam), 6.0, solver=solver)
    b = vmjax.simulate(t, vmjax.Params(1.429, 3.5, Ramp(lam, lam, 2.0, 0.5)), 6.0, solver=solver)
    assert a.outcome == b.outcome == "closed" and len(a.schedule) == len(b.schedule)
    np.testing.assert_allclose(b.wound_area, a.wound_area, rtol=1e-12, atol=1e-12)
    assert abs(a.closure_time - b.closure_time) < 1e-12


@pytest.mark.slow
def test_recoil_then_closure_is_closed(wound10):
    """From a tissue under tension, a wound whose tension ramps up recoils (grows) first and then
    closes; the outcome is closed."""
    r = vmjax.simulate(wound10, vmjax.Params(1.429, 3.55, Ramp(0.0, 2.0, 2.0, 0.5)), 15.0)
    a = r.wound_area / r.wound_area[0]
    assert r.outcome == "closed" and r.status == "ok"
    assert a.max() > 1.1 and r.t[np.argmax(a)] > 0.5
    const = vmjax.simulate(wound10, vmjax.Params(1.429, 3.55, 2.0), 15.0)
    assert np.argmax(const.wound_area) == 0  # the constant tension never lets it grow


def test_open_stop_is_armed_once_the_tension_has_settled(wound10):
    """A recoil past twice the area while the cable assembles is not "open": the run goes on
    and closes; a wound still above the open level when the tension has settled opened then."""
    late = Ramp(0.0, 6.0, 2.5, 0.8)  # settled at 4.9: the wound grows to 3x, then closes
    r = vmjax.simulate(wound10, vmjax.Params(1.429, 3.0, late), 15.0)
    a = r.wound_area / r.wound_area[0]
    early = a[r.t < float(late.t_settled)]
    assert early.max() > 2.0, "the recoil must pass the open level before the tension settles"
    assert r.outcome == "closed", (r.outcome, r.status)
    weak = Ramp(0.0, 0.2, 4.0, 0.3)  # too weak to close it: open once settled
    r2 = vmjax.simulate(wound10, vmjax.Params(1.429, 3.0, weak), 15.0)
    assert r2.outcome == "open"
    assert r2.t_final == pytest.approx(float(weak.t_settled), abs=1e-9)
    # With a constant tension the same wound stops as open as soon as it passes the level.
    r3 = vmjax.simulate(wound10, vmjax.Params(1.429, 3.0, 0.0), 15.0)
    assert r3.outcome == "open" and r3.t_final < float(weak.t_settled)


@pytest.mark.parametrize("solver", ["euler", pytest.param("bosh3", marks=pytest.mark.slow)])
def test_sweep_arms_the_open_stop_once_the_tension_has_settled(wound10, solver):
    """Both sweep rounds (fixed-step and adaptive) follow the rule: the recoil past the open
    level does not stop the run; a wound above it when the tension settles opens then, as in
    `simulate` (and no segment of `simulate` ends at t_settled)."""
    late, weak = Ramp(0.0, 6.0, 2.5, 0.8), Ramp(0.0, 0.2, 4.0, 0.3)
    # Tight tolerances: at the default rtol the batched forces' round-off can pick another
    # adaptive step and move this 4-T1 closure by ~1e-4 (within the solver's tolerance).
    opts = dict(solver=solver) if solver == "euler" else dict(solver=solver, rtol=1e-9, atol=1e-11)
    res = vmjax.sweep(wound10, dict(p0=[3.0], lambda_w=[late, weak]), 15.0, **opts)
    tab = res.table
    for i, prof in enumerate((late, weak)):
        r = vmjax.simulate(wound10, vmjax.Params(1.429, 3.0, prof), 15.0, **opts)
        assert tab["outcome"][i] == r.outcome and tab["n_t1"][i] == int(r.n_t1[-1])
        assert abs(tab["t_final"][i] - r.t_final) < 1e-6
        assert not any(abs(s.t1 - float(prof.t_settled)) < 1e-9 for s in r.schedule[:-1])
    assert list(tab["outcome"]) == ["closed", "open"]
    assert tab["t_final"][1] == pytest.approx(float(weak.t_settled), abs=1e-6)


@pytest.mark.slow
@pytest.mark.parametrize("solver", ["euler", "bosh3"])
def test_ramp_sweep_rows_equal_simulate(solver):
    t = vmjax.make_wound(vmjax.hexagonal_tissue(7, 7), 1)
    grid = dict(p0=[3.3, 3.6], lambda_0=[0.0], lambda_1=[0.4, 1.2], t_on=[0.5], t_ramp=[0.2])
    res = vmjax.sweep(t, grid, 5.0, solver=solver, steps_per_round=10_000)
    tab = res.table
    assert {"lambda_0", "lambda_1", "t_on", "t_ramp", "tension"} <= set(tab)
    for i in range(len(res)):
        ramp = Ramp(0.0, float(tab["lambda_1"][i]), 0.5, 0.2)
        assert json.loads(tab["tension"][i]) == ramp.as_dict()
        assert tab["lambda_w"][i] == tab["lambda_1"][i]  # the final tension
        r = vmjax.simulate(t, vmjax.Params(1.429, float(tab["p0"][i]), ramp), 5.0, solver=solver)
        assert tab["outcome"][i] == r.outcome
        assert tab["n_t1"][i] == int(r.n_t1[-1])
        if r.closure_time is None:
            assert np.isnan(tab["closure_time"][i])
        else:
            assert abs(tab["closure_time"][i] - r.closure_time) < 1e-6


@pytest.mark.slow
def test_sweep_of_piecewise_profiles_and_mixed_kinds():
    t = vmjax.make_wound(vmjax.hexagonal_tissue(7, 7), 1)
    prof = PiecewiseLinear([0.0, 0.5, 1.0], [0.0, 0.0, 1.2])
    res = vmjax.sweep(t, dict(p0=[3.5], lambda_w=[prof, 0.8]), 4.0)
    r = vmjax.simulate(t, vmjax.Params(1.429, 3.5, prof), 4.0, solver="euler")
    assert res.table["outcome"][0] == r.outcome
    assert abs(res.table["closure_time"][0] - r.closure_time) < 1e-6
    c = vmjax.simulate(t, vmjax.Params(1.429, 3.5, 0.8), 4.0, solver="euler")
    assert abs(res.table["closure_time"][1] - c.closure_time) < 1e-6
    with pytest.raises(ArgumentError, match="mixes"):
        vmjax.sweep(t, dict(lambda_w=[prof, Ramp(0.0, 1.0, 0.5, 0.2)]), 1.0)
    with pytest.raises(ArgumentError, match="needs all of"):
        vmjax.sweep(t, dict(lambda_1=[1.0], t_on=[0.5]), 1.0)
