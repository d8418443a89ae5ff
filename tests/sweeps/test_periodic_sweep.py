"""`vmjax.sweep` on periodic networks (docs/periodic.md): the rows equal single `simulate`
runs, in fixed-step rounds and with an adaptive solver, and periodic networks batch with a
fixed ring."""

import numpy as np
import pytest
from helpers import perturbed
from test_sweep import T_MAX, _check_against_simulate

import vmjax


@pytest.fixture(scope="module")
def periodic_tissues():
    """Wounds across the seam (at the corner of the box) of periodic networks, with T1s."""
    return [
        vmjax.NamedTissue(
            f"periodic-{s}",
            vmjax.make_wound(vmjax.voronoi_tissue(64, s, periodic=True), 1, at=(0.0, 0.0)),
            s,
        )
        for s in (1, 6)
    ]


@pytest.mark.slow
def test_periodic_sweep_equals_simulate(periodic_tissues):
    """Fixed-step rounds (fewer slots than runs, members refilled) give `simulate`'s rows."""
    for n in periodic_tissues:
        assert n.tissue.is_periodic and np.any(n.tissue.offsets(n.tissue.wound) != 0)
    grid = dict(p0=[3.6, 3.8], lambda_w=[0.3, 0.6])
    kw = dict(invalid_tissue="continue")
    res = vmjax.sweep(periodic_tissues, grid, T_MAX, slots=3, steps_per_round=16, **kw)
    assert len(res) == 8 and res.table["n_t1"].sum() > 0
    assert "closed" in set(res.table["outcome"])
    _check_against_simulate(res, {n.name: n.tissue for n in periodic_tissues}, **kw)


def test_periodic_and_fixed_ring_in_one_sweep(periodic_tissues):
    """A fixed ring batched with periodic networks (its image arrays zeros): each member's own
    run."""
    ring = vmjax.make_wound(perturbed(vmjax.hexagonal_tissue(7, 7), 0.01, seed=3), 1)
    nets = {"ring": ring, "periodic": periodic_tissues[0].tissue}
    res = vmjax.sweep(nets, dict(p0=[3.7], lambda_w=[0.3, 0.6]), T_MAX, slots=4)
    assert list(res.table["tissue"]) == ["ring", "ring", "periodic", "periodic"]
    _check_against_simulate(res, nets)


@pytest.mark.slow
def test_periodic_adaptive_sweep_equals_simulate(periodic_tissues):
    """An adaptive solver: each member keeps its own step; the rows equal `simulate`'s."""
    tissue = periodic_tissues[0].tissue
    grid = dict(p0=[3.6, 3.8], lambda_w=[0.6])
    kw = dict(solver="bosh3", invalid_tissue="continue")  # p0 = 3.8 folds a cell
    res = vmjax.sweep(tissue, grid, T_MAX, steps_per_round=4096, slots=2, **kw)
    assert set(res.table["outcome"]) == {"closed"} and res.table["n_t1"].min() > 0
    for row in res.rows():
        params = vmjax.Params(row["gamma"], row["p0"], row["lambda_w"])
        ref = vmjax.simulate(tissue, params, T_MAX, **kw)
        assert row["outcome"] == ref.outcome and row["status"] == ref.status
        assert row["n_t1"] == int(ref.n_t1[-1])
        if ref.closure_time is not None:
            assert row["closure_time"] == pytest.approx(ref.closure_time, rel=1e-6)
        assert row["n_steps"] == ref.n_steps
        assert row["area_final"] == pytest.approx(ref.final.wound_area(), rel=1e-6, abs=1e-9)
