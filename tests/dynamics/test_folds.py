"""The fold watch: a run whose tissue becomes invalid says so (which cell, when) and fails,
unless told to continue; `status == "ok"` implies that every recorded state validates."""

import numpy as np
import pytest
from helpers import perturbed

import vmjax
from vmjax.physics import star_margin
from vmjax.topology import Network, tissue_topology
from vmjax.topology.internal import face_margins


@pytest.fixture(scope="module")
def folding():
    """A 100-cell Voronoi wound whose cell 36 folds over itself before t = 0.1 at p0 = 3.86."""
    return vmjax.make_wound(vmjax.voronoi_tissue(100, 0), 1)


def test_device_and_host_star_margins_agree(folding):
    net = Network(folding)
    host = face_margins(folding.vertices, net.arrays(), folding.n_cells + 2)
    dev = float(star_margin(np.asarray(folding.vertices.T), tissue_topology(folding)))
    assert dev == pytest.approx(np.min(host), rel=1e-12)


@pytest.mark.slow
def test_a_folding_cell_fails_the_run(folding):
    p = vmjax.Params(1.0, 3.86, 0.0)
    snaps = np.arange(0.05, 1.0, 0.05).round(2)
    r = vmjax.simulate(folding, p, 2.0, stop_on_outcome=False, snapshot_times=snaps)
    assert r.outcome == "failed"
    assert "cell 36" in r.status and "at t = " in r.status
    assert r.status.startswith(vmjax.RESULTS[vmjax.RESULTS.invalid_tissue])
    t_fail = float(r.status.split("at t = ")[1].rstrip(")"))
    assert t_fail < 0.1 and r.t_final == pytest.approx(t_fail)
    # Unwatched, the same run goes on through invalid states: the snapshots show the fold.
    r2 = vmjax.simulate(
        folding, p, 1.0, stop_on_outcome=False, snapshot_times=snaps, invalid_tissue="ignore"
    )
    assert r2.status == "ok"
    bad = []
    for t, tissue in r2.snapshots:
        try:
            tissue.validate()
        except vmjax.MalformedNetworkError as e:
            bad.append((t, str(e)))
    assert bad and bad[0][0] <= 0.1 and "cell 36" in bad[0][1]
    # Told to continue, it runs to the end and its status says what happened.
    r3 = vmjax.simulate(folding, p, 1.0, stop_on_outcome=False, invalid_tissue="continue")
    assert r3.outcome != "failed" and r3.t_final == pytest.approx(1.0)
    assert r3.status.startswith(vmjax.RESULTS[vmjax.RESULTS.invalid_tissue])


def test_sweeps_record_the_fold_in_the_row(folding):
    res = vmjax.sweep(folding, dict(gamma=1.0, p0=[3.6, 3.86], lambda_w=0.0), 1.0)
    fold = res.table["p0"] == 3.86
    assert res.table["outcome"][fold][0] == "failed"
    assert "cell 36" in res.table["status"][fold][0]


@pytest.mark.parametrize("seed", range(4))
def test_status_ok_means_every_recorded_state_validates(seed):
    """Random networks, perturbed, at shape indices around the folding range: every run whose
    status is ok has valid snapshots and a valid final tissue."""
    rng = np.random.default_rng(seed)
    tissue = vmjax.make_wound(perturbed(vmjax.voronoi_tissue(64, seed), 0.02, seed), 1)
    n_ok = 0
    for p0, lam in zip(rng.uniform(3.5, 4.0, 4), rng.uniform(0.0, 0.6, 4)):
        snaps = np.arange(0.1, 1.5, 0.1).round(2)
        r = vmjax.simulate(
            tissue,
            vmjax.Params(1.0, p0, lam),
            1.5,
            snapshot_times=snaps,
            stop_on_outcome=False,
            invalid_tissue="continue",
        )
        if r.status != "ok":
            continue
        n_ok += 1
        for _, snap in r.snapshots:
            snap.validate()
        r.final.validate()
    assert n_ok >= 1
