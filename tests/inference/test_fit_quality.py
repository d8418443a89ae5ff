"""A fit's end point against the data: the noise the data show, fits that are clearly not good,
estimates pinned at a bound or outside the physical range, reasons never empty, and residuals
and curve from one evaluation of the model (the mean field, which is cheap; one vertex case)."""

import equinox as eqx
import numpy as np
import pytest

import vmjax
from vmjax import theory
from vmjax.analysis import plot_fit
from vmjax.inference import FitData, FitOptions
from vmjax.inference import _fit as fit_module
from vmjax.inference import _result as result_module
from vmjax.inference._quality import bound_problems, data_noise


def _data(seed=0, noise=0.01, n=30, p0=3.55, lambda_w=0.7):
    t = np.linspace(0, 8, n)
    p = np.asarray(theory.wound_perimeter_curve(t, p0, lambda_w, gamma=1.0))
    rng = np.random.default_rng(seed)
    return FitData.from_arrays(t, perimeter=p * (1 + noise * rng.standard_normal(t.size)))


def test_data_noise_is_that_of_the_data():
    """From neighbouring samples alone: sigma of white noise on a smooth curve to ~15%, with
    given sigmas in units of them (~1), and the floor for noise-free data."""
    t = np.linspace(0, 8, 400)
    y = 3.0 * np.exp(-t / 3)
    rng = np.random.default_rng(1)
    noisy = y + 0.02 * rng.standard_normal(t.size)
    first = np.zeros(t.size, dtype=int)
    ones = np.ones((t.size, 1))
    est = data_noise(t, noisy[:, None], ones, first)[0]
    assert est == pytest.approx(0.02, rel=0.15)
    assert data_noise(t, noisy[:, None], ones / 0.02, first)[0] == pytest.approx(1.0, rel=0.15)
    clean = data_noise(t, y[:, None], ones, first)[0]
    assert clean < 1e-3  # curvature only (and the floor)
    assert np.isnan(data_noise(t[:5], y[:5, None], ones[:5], first[:5])[0])  # too few


def test_a_good_fit_is_ok():
    res = vmjax.fit(_data(), model="meanfield", fit=("p0", "lambda_w"), fixed=dict(gamma=1.0),
                    start=dict(p0=3.2, lambda_w=0.8))  # fmt: skip
    assert res.converged and res.status == "ok"
    assert 0.5 < res.quality["noise_ratio"]["perimeter"] < 2.0
    assert res.quality["problems"] == ()
    assert res.summary()["quality"]["noise"]["perimeter"] > 0


@pytest.mark.slow
def test_a_fit_far_above_the_noise_is_not_ok():
    """A model that cannot describe the curve (p0 held far from the truth): the solver
    converges, but the residuals are ~9 times the noise the data show: not "ok"."""
    res = vmjax.fit(_data(), model="meanfield", fit=("lambda_w",), fixed=dict(gamma=1.0, p0=3.0))
    assert not res.converged
    assert res.status.startswith("not a good fit: the perimeter residuals' RMS")
    assert res.quality["noise_ratio"]["perimeter"] > 5
    # The limit is an option; without the check the same fit is "ok".
    off = vmjax.fit(_data(), model="meanfield", fit=("lambda_w",), fixed=dict(gamma=1.0, p0=3.0),
                    max_noise_ratio=None)  # fmt: skip
    assert off.converged and off.status == "ok"


def test_an_estimate_pinned_at_a_given_bound_is_not_ok():
    res = vmjax.fit(_data(), model="meanfield", fit=("p0", "lambda_w"), fixed=dict(gamma=1.0),
                    bounds=dict(p0=(3.0, 3.3)), start=dict(p0=3.2, lambda_w=0.8))  # fmt: skip
    assert not res.converged
    assert "p0 = 3.3 is pinned at its upper given bound 3.3" in res.status


def test_bound_problems():
    """Outside the physical range (`vmjax._domains.DOMAINS`), or pinned: the Gauss-Newton step
    from the estimate crosses the bound. An interior minimum (no step) is fine."""
    (text,) = bound_problems(("p0",), [21.9], [0.0], {}, False)
    assert "p0 = 21.9 is outside the model's physical range" in text
    assert bound_problems(("p0",), [21.9], [0.0], {}, True) == []  # allow_unphysical
    (text,) = bound_problems(("lambda_w",), [0.01], [-0.5], {}, False)
    assert "pinned at its lower physical bound 0" in text
    assert bound_problems(("lambda_w",), [0.01], [1e-4], {}, False) == []
    (text,) = bound_problems(("time_scale",), [1e-3], [-1.0], {}, False)
    assert "time_scale" in text and "lower physical bound 0" in text
    assert bound_problems(("p0",), [3.5], [0.1], {"p0": (3.0, 3.55)}, False)


@pytest.mark.slow
def test_the_reason_is_never_empty():
    """A model whose wound has closed before the window's first sample: normalising it is 0/0,
    and the status says so (it used to read "cannot be evaluated at the optimum: ;")."""
    kw = dict(model="meanfield", fit=("lambda_w",), normalise=True, t_start=0.5,
              fixed=dict(gamma=1.0, p0=3.55, time_scale=0.01))  # fmt: skip
    res = vmjax.fit(_data(), max_starts=1, **kw)
    assert not res.converged
    assert "every start failed (1 tried)" in res.status
    assert "cannot be evaluated at the start: the model's wound has closed before" in res.status
    assert not res.status.rstrip().endswith((":", ";"))
    assert "do not determine" not in res.status  # a zero Jacobian is no finding
    # With the other starts: every one says why it failed or what it gave.
    res = vmjax.fit(_data(), **kw)
    assert not res.converged and len(res.starts) > 1
    assert "the model's wound has closed before" in res.starts[0]["status"]
    assert all(s["status"] and not s["status"].endswith((":", ";")) for s in res.starts)
    assert sum(s["won"] for s in res.starts) == 1


@pytest.mark.slow
def test_residuals_and_curve_are_one_evaluation_in_row_order():
    """Two interleaved curves: each row's residual is its own data minus the model at its
    time, and the curve is the same model on the grid."""
    a, b = _data(0), _data(1)
    # Curve b's rows first, then a's: not the order of the times.
    t = np.r_[b.t + 0.01, a.t]
    y = np.r_[b.values["perimeter"], a.values["perimeter"]]
    data = FitData.from_arrays(t, perimeter=y, curve=["b"] * b.n + ["a"] * a.n)
    res = vmjax.fit(data, model="meanfield", fit=("p0", "lambda_w"), fixed=dict(gamma=1.0),
                    start=dict(p0=3.2, lambda_w=0.8))  # fmt: skip
    est = res.estimates
    model_at = np.asarray(theory.wound_perimeter_curve(np.sort(t), est["p0"], est["lambda_w"],
                                                       gamma=1.0))  # fmt: skip
    expected = y - model_at[np.argsort(np.argsort(t, kind="stable"), kind="stable")]
    np.testing.assert_allclose(res.residuals[:, 0], expected, atol=1e-7)
    grid = np.asarray(theory.wound_perimeter_curve(res.curve["t"], est["p0"], est["lambda_w"],
                                                   gamma=1.0))  # fmt: skip
    np.testing.assert_allclose(res.curve["perimeter"], grid, atol=1e-7)
    assert res.curve["failed_at"] is None
    assert res.cost == pytest.approx(0.5 * np.sum(res.residuals**2))


def test_a_model_that_fails_at_the_estimates():
    """The vertex model's final evaluation is one `simulate`: where it fails (here its step
    limit), the residuals and the curve stop at the failure, and the status says so."""
    tissue = vmjax.make_wound(vmjax.hexagonal_tissue(5, 5), 1)
    run = vmjax.simulate(tissue, vmjax.Params(1.0, 3.6, 0.6), 3.0)
    t = np.linspace(0.0, 0.9 * run.t_final, 12)
    data = FitData.from_arrays(t, perimeter=np.interp(t, run.t, run.wound_perimeter))
    opts = FitOptions.create(fit=("p0", "lambda_w"), fixed=dict(gamma=1.0), max_steps=4)
    setup = fit_module._setup(data, tissue, opts)
    theta = setup.values.copy()
    theta[[1, 2]] = (3.6, 0.6)
    final = result_module._final_evaluation(setup, theta)
    assert final["failure"].startswith("the model fails at the estimates: ")
    t_fail = final["curve"]["failed_at"]
    assert 0 <= t_fail < t[-1]
    r = final["residuals"][:, 0]
    assert np.all(np.isnan(r[t > t_fail])) and np.all(np.isfinite(r[t <= t_fail]))
    curve = final["curve"]
    assert np.all(np.isnan(curve["perimeter"][curve["t"] > t_fail + 1e-9]))


@pytest.mark.slow
def test_fit_figure_after_a_failure(tmp_path):
    """The figure of a failed fit: the title fits, the note sits below the panels, the curve
    and the residuals stop where the model failed."""
    res = vmjax.fit(_data(), model="meanfield", fit=("lambda_w",), fixed=dict(gamma=1.0, p0=3.0))
    curve = dict(res.curve)
    curve["failed_at"] = 5.0
    curve["perimeter"] = np.where(curve["t"] > 5.0, np.nan, curve["perimeter"])
    residuals = np.where(res.data.t[:, None] > 5.0, np.nan, res.residuals)
    failed = eqx.tree_at(lambda r: (r.curve, r.residuals), res, (curve, residuals))
    fig = plot_fit(failed)
    fig.savefig(tmp_path / "fit.png", dpi=100)
    top = fig.axes[0]
    assert all(len(line) <= 80 for line in top.get_title().split("\n"))
    texts = [t.get_text() for ax in fig.axes[2:] for t in ax.texts]
    assert any("The fit failed: not a good fit" in t for t in texts) and any(
        "no values after" in t for t in texts
    )
    assert not top.texts  # nothing written over the data
    fig.canvas.draw()
    title = top.title.get_window_extent()
    assert title.x0 >= 0 and title.x1 <= fig.bbox.width  # the title stays on the figure
