"""Recovery of known parameters from laboratory-like curves (issue 18), slow: the vertex model on
a Voronoi network with T1s, from the default (data-driven) start, in seconds and um^2, with the
comparison of a constant and a ramped tension; coverage of the profile intervals on the mean
field; a start that folds a cell recovered from. Each is `@pytest.mark.slow` (minutes)."""

import json

import numpy as np
import pytest

import vmjax
from vmjax import theory
from vmjax.cli import main
from vmjax.inference import FitData

pytestmark = pytest.mark.slow

S, CELL_AREA = 30.0, 25.0  # seconds per tau_mu, um^2 per cell
TIGHT = dict(rtol=1e-10, atol=1e-12)


def _within(res, truth, k=2.0):
    for name, v in truth.items():
        se = res.stderr[name]
        assert se is not None and abs(res.estimates[name] - v) < k * se, (name, res.summary())


def _area_curve(tissue, params, n=20, noise=0.02, seed=1):
    """`n` wound areas in um^2 at times in seconds up to 95% of the closure, with relative
    Gaussian noise."""
    run = vmjax.simulate(tissue, params, 4.0, **TIGHT)
    assert run.outcome == "closed" and run.n_t1[-1] >= 2, "the case needs T1s and closure"
    ts = np.linspace(0.0, 0.95 * run.closure_time, n)
    exact = vmjax.simulate(tissue, params, 4.0, save_ts=ts, **TIGHT)
    a = np.interp(ts, exact.t, exact.wound_area) * CELL_AREA
    y = a * (1 + noise * np.random.default_rng(seed).standard_normal(n))
    return FitData.from_arrays(ts * S, area=y), run


@pytest.fixture(scope="module")
def voronoi():
    return vmjax.make_wound(vmjax.voronoi_tissue(64, 1), 1)


_OPTIONS = dict(fixed=dict(gamma=1.0), time_unit="s", cell_area=CELL_AREA, length_unit="um",
                noise="rel", compare=("constant", "ramp"))  # fmt: skip


def test_recoil_then_closure_is_recovered_and_the_ramp_preferred(voronoi):
    """A recoil-then-closure curve (ramp truth), from the default start: p0, lambda_1, t_on,
    t_ramp and the time scale within two reported standard errors; the ramp preferred by more
    than 10 in AICc."""
    truth = vmjax.Params(1.0, 3.5, vmjax.Ramp(0.0, 1.5, 0.5, 0.2))
    data, run = _area_curve(voronoi, truth)
    assert run.wound_area.max() > 1.3 * run.wound_area[0]  # the recoil
    res = vmjax.fit(data, voronoi, **_OPTIONS)
    comp = res.comparison
    assert comp["preferred"] == "ramp" and res.converged, res.status
    assert comp["models"]["constant"]["delta_aicc"] > 10
    _within(res, dict(p0=3.5, lambda_1=1.5, t_on=0.5, t_ramp=0.2, time_scale=S))
    assert res.n_rerecords >= 1  # the schedule of T1s moved during the fit


def test_constant_tension_is_recovered_and_not_the_ramp_preferred(voronoi):
    """A constant-tension curve: p0, lambda_W and the time scale recovered, and the comparison
    does not prefer the ramp."""
    truth = vmjax.Params(1.0, 3.5, 1.2)
    data, _ = _area_curve(voronoi, truth, seed=2)
    res = vmjax.fit(data, voronoi, **_OPTIONS)
    comp = res.comparison
    assert comp["preferred"] == "constant", comp["models"]
    assert res.converged, res.status
    _within(res, dict(p0=3.5, lambda_w=1.2, time_scale=S))


def test_a_start_that_folds_a_cell_is_recovered_from(tmp_path, capsys):
    """The 200-cell Voronoi wound with 12 T1s (seed 5): the old fixed start (3.6, 0.5) folds a
    cell; the command line's default start is the data's, and a fold at a given start is
    replaced by other starts. Both recover p0 and lambda_W within two standard errors."""
    tissue = vmjax.make_wound(vmjax.voronoi_tissue(200, 5), 1)
    truth = vmjax.Params(1.0, 3.45, 0.7)
    run = vmjax.simulate(tissue, truth, 4.0, rtol=1e-8, atol=1e-10)
    assert run.outcome == "closed" and run.n_t1[-1] >= 10
    t = np.linspace(0.0, 0.95 * run.closure_time, 30)
    p = np.interp(t, run.t, run.wound_perimeter)
    p = p * (1 + 0.01 * np.random.default_rng(0).standard_normal(t.size))
    path = tmp_path / "curve.csv"
    np.savetxt(path, np.column_stack([t, p]), delimiter=",", header="t,perimeter", comments="")
    network = tmp_path / "tissue.json"
    tissue.save(network)
    base = ["fit", str(path), "--model", "vertex", "--network", str(network), "--wound-cells",
            "0", "--params", "p0,lambda_w", "--gamma", "1", "--json"]  # fmt: skip
    for extra in ([], ["--start", "p0=3.6,lambda_w=0.5"]):
        rc = main(base + extra)
        j = json.loads(capsys.readouterr().out)
        assert rc == 0, j["status"]
        for name, v in (("p0", 3.45), ("lambda_w", 0.7)):
            assert abs(j["estimates"][name] - v) < 2 * j["stderr"][name], (name, j["estimates"])
        if extra:
            first = j["starts"][0]
            assert first["failed"] and "folded" in first["status"], first
            assert any(s["won"] and not s["failed"] for s in j["starts"][1:])


def test_profile_intervals_cover_the_truth():
    """40 noisy replicates of one mean-field curve: the 95% profile interval of p0 contains
    the truth in 34-40 of them (the J^T J interval, +- 1.96 standard errors, beside it)."""
    t = np.linspace(0, 8, 30)
    p = np.asarray(theory.wound_perimeter_curve(t, 3.55, 0.7, gamma=1.0))
    inside, inside_jtj = 0, 0
    for seed in range(40):
        y = p + 0.01 * p[0] * np.random.default_rng(100 + seed).standard_normal(t.size)
        data = FitData.from_arrays(t, perimeter=np.maximum(y, 0.0))
        res = vmjax.fit(data, model="meanfield", fixed=dict(gamma=1.0), n_starts=1,
                        profile=("p0",), profile_points=11)  # fmt: skip
        prof = res.profiles["p0"]
        lo, hi = prof["interval"] or (None, None)
        inside += lo is not None and hi is not None and lo <= 3.55 <= hi
        w_lo, w_hi = prof["wald_interval"]
        inside_jtj += w_lo <= 3.55 <= w_hi
    print(f"profile coverage {inside}/40, J^T J coverage {inside_jtj}/40")
    assert 34 <= inside <= 40, (inside, inside_jtj)
    assert 30 <= inside_jtj <= 40
