"""The accuracy watch in a sweep: a member whose Euler step is too coarse is run again with half
the step (recorded in its row) or flagged, as `simulate` does; quiet where the step suffices."""

import numpy as np
import pytest

import vmjax
from vmjax.cli._sweep import parse_values


def _same_rows(res, tissue, t_max):
    for row in res.rows():
        p = vmjax.Params(row["gamma"], row["p0"], row["lambda_w"])
        ref = vmjax.simulate(tissue, p, t_max, solver="euler", dt=0.01)
        assert row["dt"] == ref.config["dt"]
        assert row["outcome"] == ref.outcome and row["status"] == ref.status
        assert row["n_t1"] == int(ref.n_t1[-1])
        if ref.closure_time is not None:
            assert row["closure_time"] == pytest.approx(ref.closure_time, rel=1e-6)


@pytest.mark.slow
def test_a_coarse_member_is_run_again_with_half_the_step():
    """A 4-cell wound under lambda_W = 5.5 needs dt = 0.0025 (the watch halves dt = 0.01
    twice); its batch-mate at lambda_W = 0.5 keeps dt = 0.01; both equal `simulate`."""
    tissue = vmjax.make_wound(vmjax.hexagonal_tissue(9, 9), 4)
    res = vmjax.sweep(tissue, dict(p0=[3.4], lambda_w=[0.5, 5.5]), 1.0)
    assert list(res.table["dt"]) == [0.01, 0.0025]
    assert list(res.table["status"]) == ["ok", "ok"]
    _same_rows(res, tissue, 1.0)


def test_a_member_still_too_coarse_is_flagged(monkeypatch):
    from vmjax.sweeps import _slots

    monkeypatch.setattr(_slots, "MAX_REFINEMENTS", 0)
    tissue = vmjax.make_wound(vmjax.hexagonal_tissue(9, 9), 4)
    res = vmjax.sweep(tissue, dict(p0=[3.4], lambda_w=[5.5]), 1.0)
    assert res.table["dt"][0] == 0.01 and "too coarse" in res.table["status"][0]


@pytest.mark.slow
def test_ten_cell_wound_comes_out_right():
    """The issue's case: hexagonal 15 x 15, N_W = 10, p0 = 3.4, lambda_W = 5.5 at the default
    dt = 0.01 closes at 2.775 +- 0.02 with 8 T1s (an adaptive solve, rtol 1e-7: 2.7746, 8),
    with dt refined to 0.0025, in the sweep as in `simulate`."""
    tissue = vmjax.make_wound(vmjax.hexagonal_tissue(15, 15), 10)
    res = vmjax.sweep(tissue, dict(p0=[3.4], lambda_w=[5.5]), 10.0)
    row = res.rows()[0]
    assert row["outcome"] == "closed" and row["status"] == "ok"
    assert row["closure_time"] == pytest.approx(2.775, abs=0.02)
    assert row["n_t1"] == 8 and row["dt"] == 0.0025
    _same_rows(res, tissue, 10.0)


def _fig4a(**kw):
    tissue = vmjax.make_wound(vmjax.hexagonal_tissue(15, 15), 1)
    grid = dict(
        gamma=[1.429],
        p0=parse_values("p0", "2.90:3.80:0.03"),
        lambda_w=parse_values("lambda_w", "0:1.5:0.1"),
    )
    return vmjax.sweep(tissue, grid, 10.0, **kw)


@pytest.mark.slow
def test_quiet_on_the_fig4a_grid():
    """On the paper's Fig. 4a grid (496 runs) at most 2% of the rows are re-stepped or
    flagged (measured: none; the largest estimate is 0.005 l_min)."""
    res = _fig4a()
    moved = (res.table["dt"] != 0.01) | (res.table["status"] != "ok")
    assert moved.mean() <= 0.02


def test_quiet_on_the_fig4a_corners():
    """The Fig. 4a grid's fastest and slowest corners keep dt = 0.01 (quick version)."""
    tissue = vmjax.make_wound(vmjax.hexagonal_tissue(15, 15), 1)
    res = vmjax.sweep(tissue, dict(p0=[2.9, 3.8], lambda_w=[0.0, 1.5]), 2.0)
    assert np.all(res.table["dt"] == 0.01) and list(res.table["status"]) == ["ok"] * 4
