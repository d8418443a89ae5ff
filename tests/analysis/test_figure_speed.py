"""What makes the sweep figures quick: the mean-field closure time by quadrature (not an ODE
solve) and the one-time set-up done ahead."""

import time

import numpy as np
import pytest

import vmjax.analysis as va
from vmjax import theory
from vmjax.analysis._fit_figures import mean_field_closure_time


@pytest.mark.parametrize("kw", [dict(gamma=1.429, n_wound=1.0), dict(gamma=1.84, n_wound=10.0)])
def test_mean_field_closure_time_by_quadrature(kw):
    """The figures' mean-field curve (an integral of 1 / F') is `theory.closure_time` (an ODE
    solved with diffrax) to 1e-6, down to 1e-3 above the threshold, and `inf` where the
    wound does not close."""
    p0 = np.array([3.0, 3.5, 3.8])[:, None]
    lam = np.maximum(np.asarray(theory.lambda_clo(p0, **kw)), 0.0) + np.geomspace(1e-3, 2, 30)
    got = mean_field_closure_time(p0, lam, **kw)
    ref = np.asarray(theory.closure_time(np.broadcast_to(p0, lam.shape), lam, **kw))
    np.testing.assert_allclose(got, ref, rtol=1e-6)
    below = np.asarray(theory.lambda_clo(np.array([3.0]), **kw)) - 0.1
    assert np.isinf(mean_field_closure_time(np.array([3.0]), below, **kw)).all()


def test_prepare_sweep_figures_never_raises_and_warms(tmp_path):
    """The set-up runs (it draws into a temporary folder, leaving nothing), and the figures
    after it are the same files."""
    from test_analysis import NAMES, _check_pngs, synthetic_sweep

    t = time.perf_counter()
    va.prepare_sweep_figures()
    assert time.perf_counter() - t < 60
    table, times, perim = synthetic_sweep(fail_fraction=0.02, seed=7)
    report = va.sweep_figures(table, times, perim, tmp_path / "after", dpi=72)
    _check_pngs(report, NAMES)
