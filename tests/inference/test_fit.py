"""`vmjax.fit` and `vmjax.sensitivity`: data checks, recovery of known parameters, the
identifiability report, the Jacobian of the residuals against differences of `simulate`, and
no retracing when the schedule changes."""

import json

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import vmjax
from vmjax import theory
from vmjax.cli import main
from vmjax.inference import FitData, FitOptions, load_data
from vmjax.inference import _fit as fit_module
from vmjax.inference import _model as model_module

# ------------------------------------------------------------------------------ data files
BAD_FILES = [
    ("t,x\n0,1\n", "needs a 'perimeter' or an 'area'"),
    ("time,perimeter\n0,1\n", "no column 't'"),
    ("t,perimeter\n0,1\n1,nan\n", "line 3, column 'perimeter'"),
    ("t,perimeter\n0,1\n1,abc\n", "line 3, column 'perimeter': 'abc' is not a number"),
    ("t,perimeter\n0,1\n1,-2\n", "line 3, column 'perimeter': -2 is negative"),
    ("t,perimeter\n0,1\n2,1\n1,1\n", "line 4, column 't': the time goes back"),
    ("t,perimeter\n0,1\n1,1\n1,0.9\n", "line 4, column 't': the time repeats"),
    ("t,perimeter,sigma\n0,1,0.1\n1,1,0\n", "column 'sigma': must be > 0"),
    ("t,perimeter\n0,1\n1\n", "line 3: 1 fields, the header has 2"),
    ("", "empty file"),
    ("t,perimeter\n", "no observations"),
]


@pytest.mark.parametrize("text, message", BAD_FILES, ids=[m for _, m in BAD_FILES])
def test_malformed_data_files(text, message, tmp_path, capsys):
    path = tmp_path / "data.csv"
    path.write_text(text)
    with pytest.raises(vmjax.DataError, match=message.replace("(", r"\(").replace(")", r"\)")):
        load_data(path)
    # The command line: one line naming the file, exit 2, nothing written.
    out = tmp_path / "out"
    rc = main(["fit", str(path), "--model", "meanfield", "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and str(path) in err
    assert not (out / "fit.json").exists()


def test_fewer_observations_than_parameters(tmp_path):
    path = tmp_path / "two.csv"
    path.write_text("t,perimeter\n0,3.7\n1,3.1\n")
    with pytest.raises(vmjax.DataError, match="2 observations for 3 parameters"):
        vmjax.fit(path, model="meanfield", fit=("gamma", "p0", "lambda_w"))


def test_curves_and_window():
    d = FitData.from_arrays(
        [0, 1, 2, 0, 1, 2], perimeter=[3, 2, 1, 3, 2.1, 1], curve=["a", "a", "a", "b", "b", "b"]
    )
    assert d.curve_names == ("a", "b") and d.n == 6
    w = d.window(0.5, 2)
    assert w.n == 4 and np.all(w.t >= 0.5)
    with pytest.raises(vmjax.ArgumentError, match="t_start = 5: is after every observation"):
        d.window(5, 6)
    with pytest.raises(vmjax.ArgumentError, match="t_end = -1: is before every observation"):
        d.window(None, -1)
    with pytest.raises(vmjax.ArgumentError, match="no observation in the window"):
        d.window(1.2, 1.8)


# ------------------------------------------------------------------------------ mean field
def _meanfield_data(seed, noise=0.01, p0=3.55, lambda_w=0.7):
    t = np.linspace(0, 8, 30)
    p = np.asarray(theory.wound_perimeter_curve(t, p0, lambda_w, gamma=1.0))
    rng = np.random.default_rng(seed)
    return FitData.from_arrays(t, perimeter=p * (1 + noise * rng.standard_normal(t.size)))


@pytest.mark.slow
def test_meanfield_recovers_known_parameters():
    """From a start 10-15% off, the estimates lie within two standard errors of the truth."""
    res = vmjax.fit(
        _meanfield_data(0),
        model="meanfield",
        fit=("p0", "lambda_w"),
        fixed=dict(gamma=1.0),
        start=dict(p0=3.2, lambda_w=0.8),
    )
    assert res.converged and not res.identifiability.degenerate
    for name, truth in (("p0", 3.55), ("lambda_w", 0.7)):
        assert abs(res.estimates[name] - truth) < 2 * res.stderr[name], (name, res.estimates)
    assert -1 < res.correlation[0, 1] < 1
    s = res.summary()
    assert set(s) >= {"estimates", "stderr", "correlation", "status", "identifiability"}


@pytest.mark.slow
def test_meanfield_errors_match_the_spread_over_noise():
    """The reported standard errors match the spread of the estimates over noise seeds (a fit
    whose errors were 10x too small would fail this)."""
    est, se = [], []
    for seed in range(12):
        res = vmjax.fit(
            _meanfield_data(seed),
            model="meanfield",
            fit=("p0", "lambda_w"),
            fixed=dict(gamma=1.0),
            start=dict(p0=3.3, lambda_w=0.8),
        )
        est.append([res.estimates["p0"], res.estimates["lambda_w"]])
        se.append([res.stderr["p0"], res.stderr["lambda_w"]])
    spread = np.std(est, axis=0, ddof=1)
    reported = np.mean(se, axis=0)
    assert np.all((spread > 0.4 * reported) & (spread < 2.5 * reported)), (spread, reported)


# ------------------------------------------------------------------------------ vertex model
@pytest.fixture(scope="module")
def hex_data():
    tissue = vmjax.make_wound(vmjax.hexagonal_tissue(15, 15), 1)
    run = vmjax.simulate(tissue, vmjax.Params(1.0, 3.55, 0.7), 5.0, rtol=1e-8, atol=1e-10)
    t = np.linspace(0, 0.95 * run.closure_time, 30)
    rng = np.random.default_rng(1)
    y = np.interp(t, run.t, run.wound_perimeter) * (1 + 0.01 * rng.standard_normal(t.size))
    return tissue, FitData.from_arrays(t, perimeter=y)


@pytest.mark.slow
def test_hexagonal_degeneracy_is_found(hex_data):
    """On the regular network a closing wound's curve depends on p0 and lambda_W only through
    lambda_W + gamma p0: the fit says so, and reports that combination with its error."""
    tissue, data = hex_data
    res = vmjax.fit(data, tissue, fit=("p0", "lambda_w"), fixed=dict(gamma=1.0),
                    start=dict(p0=3.3, lambda_w=0.8))  # fmt: skip
    rep = res.identifiability
    assert rep.degenerate and res.stderr["p0"] is None and res.stderr["lambda_w"] is None
    d = rep.undetermined[0]["direction"]
    assert d["p0"] / d["lambda_w"] == pytest.approx(-1.0, abs=0.05)  # (1, -gamma), gamma = 1
    (seen,) = rep.determined
    c = seen["combination"]
    assert c["p0"] / c["lambda_w"] == pytest.approx(1.0, abs=0.05)
    value = seen["value"] / c["lambda_w"]
    assert abs(value - (0.7 + 1.0 * 3.55)) < 3 * seen["stderr"] + 1e-3
    assert "lambda_w" in res.status and "separately" in res.status


@pytest.mark.slow
def test_voronoi_recovers_known_parameters():
    """On an irregular network with T1s the degeneracy is broken: p0 and lambda_W are recovered
    within two standard errors from a start 10-15% off, re-recording as the schedule moves."""
    tissue = vmjax.make_wound(vmjax.voronoi_tissue(200, 3), 1)
    run = vmjax.simulate(tissue, vmjax.Params(1.0, 3.55, 0.7), 5.0, rtol=1e-8, atol=1e-10)
    assert run.n_t1[-1] >= 3
    t = np.linspace(0, 0.95 * run.closure_time, 30)
    rng = np.random.default_rng(0)
    y = np.interp(t, run.t, run.wound_perimeter) * (1 + 0.01 * rng.standard_normal(t.size))
    res = vmjax.fit(FitData.from_arrays(t, perimeter=y), tissue, fit=("p0", "lambda_w"),
                    fixed=dict(gamma=1.0), start=dict(p0=3.2, lambda_w=0.8))  # fmt: skip
    assert not res.identifiability.degenerate
    for name, truth in (("p0", 3.55), ("lambda_w", 0.7)):
        assert abs(res.estimates[name] - truth) < 2 * res.stderr[name], (name, res.summary())
    assert res.n_rerecords >= 1


@pytest.mark.slow
def test_residual_jacobian_matches_differences_of_simulate():
    """The fit's Jacobian (exact replay) equals central differences of residuals computed from
    `simulate` itself re-run at perturbed parameters, on a Voronoi wound with T1s, with the
    time scale free (data in seconds) and a per-curve normalisation."""
    tissue = vmjax.make_wound(vmjax.voronoi_tissue(64, 1), 1)
    truth = vmjax.Params(1.0, 3.6, 0.6)
    run = vmjax.simulate(tissue, truth, 3.0, rtol=1e-10, atol=1e-12)
    n_t1 = int(run.n_t1[-1])
    assert n_t1 >= 2
    t_lab = np.linspace(0.2, 0.9 * run.closure_time, 12) * 30.0  # 30 s per tau_mu
    exact = vmjax.simulate(tissue, truth, 3.0, rtol=1e-10, atol=1e-12, save_ts=t_lab / 30)
    data = FitData.from_arrays(
        t_lab, perimeter=np.interp(t_lab / 30, exact.t, exact.wound_perimeter)
    )
    opts = FitOptions.create(fit=("p0", "lambda_w"), time_unit="s", fixed=dict(gamma=1.0),
                             normalise=True)  # fmt: skip
    setup = fit_module._setup(data, tissue, opts)
    prob = setup.prob
    assert prob.names == ("p0", "lambda_w", "time_scale")
    theta = setup.values.copy()
    theta[[1, 2, 5]] = (3.6, 0.6, 30.0)
    u = setup.model.to_u(theta)
    rec = vmjax.inference.record(run)
    r, jac, why, _ = model_module.residuals_and_jacobian(jnp.asarray(u), (prob, rec))
    assert int(why) == 0

    def residuals_by_simulate(u_vec):
        th = np.asarray(model_module.natural(jnp.asarray(u_vec), prob))
        p = vmjax.Params(th[0], th[1], th[2])
        ts = np.sort(t_lab) / th[5]
        sim = vmjax.simulate(tissue, p, 3.0, rtol=1e-10, atol=1e-12, save_ts=ts)
        assert int(sim.n_t1[-1]) == n_t1
        m = np.interp(ts, sim.t, sim.wound_perimeter)
        y = np.asarray(prob.y)[:, 0]
        return y - m / m[0]

    h = 1e-5
    fd = np.stack(
        [(residuals_by_simulate(u + h * e) - residuals_by_simulate(u - h * e)) / (2 * h)
         for e in np.eye(len(u))], axis=1,
    )  # fmt: skip
    np.testing.assert_allclose(np.asarray(jac), fd, rtol=1e-4, atol=1e-6)
    assert np.max(np.abs(np.asarray(r))) < 1e-6  # the data are this run's own curve


@pytest.mark.slow
def test_no_retrace_when_the_t1_count_changes():
    """A fit that starts where the run has another T1 count than at the optimum records again
    (other schedules, same capacity bucket) without tracing its residuals again; a second fit
    of the same shapes traces nothing."""
    tissue = vmjax.make_wound(vmjax.voronoi_tissue(200, 3), 1)
    run = vmjax.simulate(tissue, vmjax.Params(1.0, 3.5, 0.8), 5.0, rtol=1e-8, atol=1e-10)
    t = np.linspace(0, 0.9 * run.closure_time, 20)
    data = FitData.from_arrays(t, perimeter=np.interp(t, run.t, run.wound_perimeter))
    start = vmjax.Params(1.0, 3.65, 0.5)
    n_start = int(vmjax.simulate(tissue, start, 5.0, rtol=1e-8, atol=1e-10).n_t1[-1])
    assert n_start != int(run.n_t1[-1])
    before = eqx.debug.get_num_traces(model_module.residuals)
    # One start (no other is tried: a mean-field start's program would be another trace).
    res = vmjax.fit(data, tissue, fit=("p0", "lambda_w"), fixed=dict(gamma=1.0),
                    start=dict(p0=3.65, lambda_w=0.5), max_starts=1)  # fmt: skip
    assert res.n_rerecords >= 1
    traced = eqx.debug.get_num_traces(model_module.residuals) - before
    assert traced == 1  # the model is compiled once; the solver calls it back
    vmjax.fit(data, tissue, fit=("p0", "lambda_w"), fixed=dict(gamma=1.0),
              start=dict(p0=3.45, lambda_w=0.85), max_starts=1)  # fmt: skip
    assert eqx.debug.get_num_traces(model_module.residuals) - before == traced


# ------------------------------------------------------------------------------ sensitivity
@pytest.mark.slow
def test_sensitivity_matches_differences_of_simulate():
    tissue = vmjax.make_wound(vmjax.voronoi_tissue(64, 1), 1)
    s = vmjax.sensitivity(
        tissue, vmjax.Params(1.0, 3.6, 0.6), 3.0, ts=np.linspace(0, 2.2, 12), fd_check=True
    )
    assert s.outcome == "closed" and s.valid
    assert s.fd["max_relative_error"] < 1e-4
    assert s.closure_gradient["lambda_w"] < 0 < s.closure_gradient["gamma"]
    j = s.summary()
    assert set(j["quantities"]) == {"closure_time", "final_area"}
    assert set(j["perimeter"]) == {"t", "value", "gradient"}
    # The figure draws into the axes it is given (one per parameter, the closure, zero).
    from matplotlib.figure import Figure

    from vmjax.analysis import plot_sensitivity

    fig = Figure()
    ax = fig.add_subplot(1, 2, 2)
    assert plot_sensitivity(s, ax=ax) is fig and len(fig.axes) == 1
    assert len(ax.lines) == 3 + 2 and ax.get_xlabel().startswith("time")


@pytest.mark.slow
def test_sensitivity_to_a_ramps_parameters_matches_differences_of_simulate():
    """d closure time / d (lambda_0, lambda_1, t_on, t_ramp) of a ramped tension against
    central differences of `simulate` re-run (issue 17): a later or slower cable closes later."""
    tissue = vmjax.make_wound(vmjax.voronoi_tissue(64, 1), 1)
    params = vmjax.Params(1.0, 3.6, vmjax.Ramp(0.1, 1.0, 0.5, 0.2))
    s = vmjax.sensitivity(tissue, params, 4.0, ts=np.linspace(0, 2.0, 9), fd_check=True)
    assert s.outcome == "closed" and s.valid
    assert {"lambda_0", "lambda_1", "t_on", "t_ramp"} <= set(s.closure_gradient)
    assert s.fd["max_relative_error"] < 1e-4
    g = s.closure_gradient
    assert g["t_on"] > 0 and g["lambda_1"] < 0 and g["lambda_0"] < 0


@pytest.mark.slow
def test_sensitivity_samples_after_the_end():
    """Sample times after the run's end (its closure) hold the closed wound; times after t_max
    and float32 runs are refused before anything runs."""
    tissue = vmjax.make_wound(vmjax.hexagonal_tissue(5, 5), 1)
    params = vmjax.Params(1.0, 3.6, 0.6)
    s = vmjax.sensitivity(tissue, params, 4.0, wrt=("p0",), ts=[0.5, 3.5, 4.0])
    assert s.closure_time is not None and s.closure_time < 3.5
    assert s.perimeter[1] == pytest.approx(s.perimeter[2]) and s.area[2] == pytest.approx(
        s.final_area
    )
    with pytest.raises(vmjax.ArgumentError, match="after the run's end t_max = 4"):
        vmjax.sensitivity(tissue, params, 4.0, ts=[1.0, 50.0])
    with pytest.raises(vmjax.ArgumentError, match="dtype"):
        vmjax.sensitivity(tissue, params, 4.0, dtype="float32")


@pytest.mark.slow
def test_sensitivity_cli_json(capsys, tmp_path):
    argv = ["sensitivity", "--rows", "7", "--cols", "7", "--p0", "3.5", "--lambda-w", "0.6",
            "--t-max", "4", "--json", "--out", str(tmp_path / "s")]  # fmt: skip
    assert main(argv) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["quantities"]["closure_time"]["value"] is not None
    assert set(j["quantities"]["closure_time"]["gradient"]) == {"gamma", "p0", "lambda_w"}
    assert (tmp_path / "s" / "sensitivity.json").exists()
    assert (tmp_path / "s" / "sensitivity.png").stat().st_size > 10_000


def test_fit_cli_meanfield(capsys, tmp_path):
    d = _meanfield_data(3)
    path = tmp_path / "curve.csv"
    np.savetxt(path, np.column_stack([d.t, d.values["perimeter"]]), delimiter=",",
               header="t,perimeter", comments="")  # fmt: skip
    argv = ["fit", str(path), "--model", "meanfield", "--params", "p0,lambda_w",
            "--gamma", "1.0", "--p0", "3.3", "--lambda-w", "0.8",
            "--json", "--out", str(tmp_path / "f")]  # fmt: skip
    assert main(argv) == 0, capsys.readouterr().err
    j = json.loads(capsys.readouterr().out)
    assert set(j) >= {"estimates", "stderr", "correlation", "status", "identifiability"}
    assert j["estimates"]["p0"] == pytest.approx(3.55, abs=0.05)
    assert (tmp_path / "f" / "fit.json").exists()
    assert (tmp_path / "f" / "fit.png").stat().st_size > 10_000
