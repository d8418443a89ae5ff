"""Fits of laboratory curves (issues 17 and 18): ramped tensions fitted or fixed, data-driven and
multiple starts with failure recovery, profile likelihoods, model comparison, noise models,
replicates with per-curve nuisance parameters, units, and the `fit.json` contract. The mean
field (cheap) here; the vertex model's recovery checks are `@pytest.mark.slow`."""

import json

import numpy as np
import pytest

import vmjax
from vmjax import theory
from vmjax.analysis import plot_comparison, plot_fit, plot_profile
from vmjax.cli import main
from vmjax.inference import FitData

RAMP = dict(lambda_0=0.0, lambda_1=1.6, t_on=1.5, t_ramp=0.4)
T = np.linspace(0.0, 5.2, 25)  # the mean-field ramp wound recoils, then closes at 5.4


def _ramp_curve(p0=3.45, **ramp):
    return np.asarray(theory.wound_perimeter_curve(T, p0, vmjax.Ramp(**{**RAMP, **ramp}),
                                                   gamma=1.0))  # fmt: skip


def _noisy(p, seed=0, noise=0.01, relative=False):
    """Gaussian noise of `noise` times the curve's first value (the default noise model,
    "abs"), or of `noise` times each value (`relative`: the "rel" model's)."""
    e = noise * np.random.default_rng(seed).standard_normal(p.size)
    return p * (1 + e) if relative else np.maximum(p + p[0] * e, 0.0)


def _within(res, truth, k=2.0):
    for name, v in truth.items():
        se = res.stderr[name]
        assert se is not None and abs(res.estimates[name] - v) < k * se, (name, res.estimates)


@pytest.mark.slow
def test_meanfield_ramp_from_the_default_start():
    """Every ramp parameter fitted from the data-driven start (the rise at the recoil peak),
    or held: the held one is in `fixed`, the others recovered."""
    p = _ramp_curve()
    assert p.max() > 1.05 * p[0]  # a recoil
    data = FitData.from_arrays(T, perimeter=_noisy(p))
    res = vmjax.fit(data, model="meanfield", tension="ramp", fixed=dict(gamma=1.0))
    assert res.converged and res.tension == "ramp" and res.starts[0]["source"] == "data"
    _within(res, dict(p0=3.45, lambda_1=1.6, t_on=1.5, t_ramp=0.4), k=3.0)
    held = vmjax.fit(data, model="meanfield", fit=("p0", "lambda_1", "t_on"),
                     fixed=dict(gamma=1.0, t_ramp=0.4))  # fmt: skip
    assert held.converged and held.fixed["t_ramp"] == 0.4 and held.fixed["lambda_0"] == 0.0
    _within(held, dict(p0=3.45, lambda_1=1.6, t_on=1.5), k=3.0)
    tense = FitData.from_arrays(T, perimeter=_noisy(_ramp_curve(lambda_0=0.4), 1))
    free0 = vmjax.fit(tense, model="meanfield", fit=("p0", "lambda_0", "lambda_1", "t_on"),
                      fixed=dict(gamma=1.0, t_ramp=0.4))  # fmt: skip
    assert free0.converged, free0.status
    _within(free0, dict(p0=3.45, lambda_0=0.4, lambda_1=1.6, t_on=1.5), k=3.0)


@pytest.mark.slow
def test_time_scale_and_offset_from_the_data():
    """Data in seconds, the first frame after the ablation: the time scale and the offset
    start from the data (the curve's half-time against the model's) and are recovered."""
    s, t0 = 45.0, 30.0
    p = np.asarray(theory.wound_perimeter_curve(T, 3.55, 0.7, gamma=1.0))
    data = FitData.from_arrays(t0 + s * T[1:], perimeter=_noisy(p[1:], 2))
    res = vmjax.fit(data, model="meanfield", fit=("lambda_w",), time_unit="s", t_offset="fit",
                    fixed=dict(gamma=1.0, p0=3.55))  # fmt: skip
    assert res.converged, res.status
    start = res.starts[0]["start"]
    assert 0.25 * s < start["time_scale"] < 4 * s  # lambda_W and s trade off along a valley
    _within(res, dict(lambda_w=0.7, time_scale=s, t_offset=t0))
    assert res.tau_mu["unit"] == "s" and res.tau_mu["value"] == res.estimates["time_scale"]


@pytest.mark.slow
def test_a_failed_start_is_replaced():
    """A start where the model's wound has closed before the second sample does not respond
    to its parameters (a zero column of the Jacobian): a failed start, not an undetermined
    parameter; the normalised model is 0/0 there. The fit goes on from other starts, and says
    what each gave."""
    p = np.asarray(theory.wound_perimeter_curve(T, 3.55, 0.7, gamma=1.0))
    data = FitData.from_arrays(60 * T, perimeter=_noisy(p))
    res = vmjax.fit(data, model="meanfield", fit=("lambda_w",), time_unit="s",
                    fixed=dict(gamma=1.0, p0=3.55), start=dict(time_scale=0.01))  # fmt: skip
    first = res.starts[0]
    assert first["source"] == "given + data" and first["failed"]
    assert "does not respond to lambda_w, time_scale" in first["status"]
    assert res.converged, res.status
    won = [s for s in res.starts if s["won"]]
    assert len(won) == 1 and not won[0]["failed"] and won[0] is not first
    _within(res, dict(lambda_w=0.7, time_scale=60.0), k=3.0)
    normalised = vmjax.fit(data, model="meanfield", fit=("lambda_w",), time_unit="s",
                           normalise=True, t_start=60 * T[2], fixed=dict(gamma=1.0, p0=3.55),
                           start=dict(time_scale=0.01), max_starts=1)  # fmt: skip
    assert "closed before a curve's first sample" in normalised.starts[0]["status"]


@pytest.mark.slow
def test_profile_likelihood_and_comparison():
    """The profile's 95% interval is close to +- 1.96 standard errors where the model is
    nearly linear; the comparison prefers the ramp on ramp data by more than 10 in AICc and
    tests the constant against it (nested at a boundary)."""
    data = FitData.from_arrays(T, perimeter=_noisy(_ramp_curve(), 1))
    res = vmjax.fit(data, model="meanfield", compare=("constant", "ramp"), fixed=dict(gamma=1.0),
                    profile=("t_on",))  # fmt: skip
    comp = res.comparison
    assert comp["preferred"] == "ramp" and res.tension == "ramp"
    assert comp["models"]["constant"]["delta_aicc"] > 10
    lr = comp["lr_test"]
    assert lr["dof"] == 2 and lr["p_value"] < 1e-3 and "approximate" in lr["note"]
    prof = res.profiles["t_on"]
    assert prof["identifiable"] and prof["ends"] == dict(lower="crossed", upper="crossed")
    lo, hi = prof["interval"]
    w_lo, w_hi = prof["wald_interval"]
    assert lo < res.estimates["t_on"] < hi
    assert abs((hi - lo) / (w_hi - w_lo) - 1) < 0.25
    # Another parameter's profile on demand, its figure; the comparison's figure.
    p0 = res.profile("p0", n=9)
    assert len(p0["grid"]) <= 9 and p0["delta_chi2"][p0["grid"].index(p0["estimate"])] == 0
    for fig in (plot_profile(res, "t_on"), plot_comparison(res), plot_fit(res)):
        fig.canvas.draw()
        for ax in fig.axes:
            title = ax.title.get_window_extent()
            assert title.x0 >= 0 and title.x1 <= fig.bbox.width


def test_a_profile_stops_where_the_parameter_is_not_identified():
    """A ramp whose rise is before the first sample: the data do not see t_ramp below some
    value, and the profile says "not identifiable" on a side instead of inventing a bound."""
    p = _ramp_curve(t_on=-0.5, t_ramp=0.1)
    data = FitData.from_arrays(T, perimeter=_noisy(p, 3))
    res = vmjax.fit(data, model="meanfield", fit=("p0", "lambda_1", "t_ramp"), max_starts=2,
                    fixed=dict(gamma=1.0, t_on=-0.5), profile=("t_ramp",),
                    profile_points=9)  # fmt: skip
    prof = res.profiles["t_ramp"]
    assert not prof["identifiable"]
    assert None in (prof["interval"] or [None])


@pytest.mark.slow
def test_noise_models():
    """Relative noise: its scale is the fraction of the value (recovered); a sigma column is
    the noise ("given", no scale estimated: k one less)."""
    p = np.asarray(theory.wound_perimeter_curve(T[:20], 3.55, 0.7, gamma=1.0))
    rel = FitData.from_arrays(T[:20], perimeter=_noisy(p, 4, 0.03, relative=True))
    res = vmjax.fit(rel, model="meanfield", fixed=dict(gamma=1.0), noise="rel")
    assert res.noise["model"] == "rel" and 0.015 < res.noise["sigma"] < 0.045
    assert res.n_estimated == 3
    given = FitData.from_arrays(T[:20], perimeter=_noisy(p, 4, 0.01), sigma=np.full(20, 0.02))
    g = vmjax.fit(given, model="meanfield", fixed=dict(gamma=1.0))
    assert g.noise == {"model": "given", "sigma": None} and g.n_estimated == 2
    with pytest.raises(vmjax.ArgumentError, match="sigma column"):
        vmjax.fit(given, model="meanfield", noise="abs")


@pytest.mark.slow
def test_replicates_with_their_own_offset_and_scale():
    """Two recoiling wounds in one file share the tension lambda_1; each has its own time of
    ablation and length scale (`per_curve`), recovered."""
    p = _ramp_curve()
    rows = []
    for label, t0, scale, seed in (("a", 0.0, 1.0, 5), ("b", 0.6, 1.3, 6)):
        rows.append((t0 + T, _noisy(p * scale, seed), [label] * T.size))
    t, y, c = (np.concatenate(x) for x in zip(*rows))
    data = FitData.from_arrays(t, perimeter=y, curve=c)
    res = vmjax.fit(data, model="meanfield", fit=("lambda_1",), per_curve=("t_offset", "scale"),
                    fixed=dict(gamma=1.0, p0=3.45, t_on=1.5, t_ramp=0.4))  # fmt: skip
    assert res.names == ("lambda_1", "t_offset[a]", "t_offset[b]", "scale[a]", "scale[b]")
    assert res.converged, res.status
    _within(res, {"lambda_1": 1.6, "t_offset[a]": 0.0, "t_offset[b]": 0.6, "scale[a]": 1.0,
                  "scale[b]": 1.3}, k=3.0)  # fmt: skip
    assert set(res.curve["curves"]) == {"a", "b"}
    fig = plot_fit(res)
    assert len([ln for ln in fig.axes[0].lines if ln.get_linestyle() == "-"]) == 2


@pytest.mark.slow
def test_fit_json_contract(tmp_path, capsys):
    """`vmjax fit --json` / fit.json: the fields of issue 18, aligned with the data's rows, in
    the data's units; "tau_mu = .. s" printed."""
    p = np.asarray(theory.wound_perimeter_curve(T[:20], 3.55, 0.7, gamma=1.0))
    y = _noisy(p * p * theory.RHO_HEXAGON, 7, 0.02, relative=True)  # an area (regular hexagons)
    path = tmp_path / "curve.csv"
    np.savetxt(path, np.column_stack([60.0 * T[:20], 25.0 * y]), delimiter=",",
               header="t,area", comments="")  # fmt: skip
    out = tmp_path / "f"
    argv = ["fit", str(path), "--model", "meanfield", "--params", "lambda_w", "--gamma", "1",
            "--p0", "3.55", "--time-unit", "s", "--cell-area", "25", "--length-unit", "um",
            "--noise", "rel", "--profile", "lambda_w", "--profile-points", "9",
            "--out", str(out)]  # fmt: skip
    rc = main(argv)
    printed = capsys.readouterr().out
    assert rc == 0, printed
    assert "tau_mu = " in printed and " s\n" in printed
    j = json.loads((out / "fit.json").read_text())
    for key in (
        "predicted",
        "residuals",
        "noise",
        "log_likelihood",
        "aic",
        "aicc",
        "bic",
        "starts",
        "profiles",
        "comparison",
        "tension",
        "tau_mu",
    ):
        assert key in j, key
    assert j["tau_mu"]["unit"] == "s" and 40 < j["tau_mu"]["value"] < 80
    assert len(j["predicted"]["area"]) == len(j["residuals"]["area"]) == 20
    np.testing.assert_allclose(np.array(j["predicted"]["area"]) + j["residuals"]["area"],
                               25.0 * y, rtol=1e-9)  # fmt: skip
    assert j["noise"]["model"] == "rel" and j["comparison"] is None
    prof = j["profiles"]["lambda_w"]
    assert set(prof) >= {"grid", "delta_chi2", "interval", "identifiable"}
    assert (out / "profile_lambda_w.png").stat().st_size > 10_000
    assert all(s["status"] for s in j["starts"]) and sum(s["won"] for s in j["starts"]) == 1


def test_cli_fits_a_ramp(tmp_path, capsys):
    """`vmjax fit --params lambda_0,lambda_1,t_on,t_ramp`: the ramp's parameters by their
    names, the others fixed by their flags."""
    path = tmp_path / "curve.csv"
    np.savetxt(path, np.column_stack([T, _noisy(_ramp_curve(lambda_0=0.4), 1)]), delimiter=",",
               header="t,perimeter", comments="")  # fmt: skip
    argv = ["fit", str(path), "--model", "meanfield", "--params", "lambda_0,lambda_1,t_on,t_ramp",
            "--gamma", "1", "--p0", "3.45", "--json"]  # fmt: skip
    rc = main(argv)
    j = json.loads(capsys.readouterr().out)
    assert rc == 0, j["status"]
    assert j["tension"] == "ramp" and j["parameters"] == ["lambda_0", "lambda_1", "t_on", "t_ramp"]
    assert j["fixed"]["p0"] == 3.45 and "lambda_w" not in j["fixed"]
    assert abs(j["estimates"]["t_on"] - 1.5) < 3 * j["stderr"]["t_on"]
