import equinox as eqx
import numpy as np
import pytest
from helpers import perturbed

import vmjax
from vmjax.dynamics import _segment


@pytest.fixture(scope="module")
def hex1():
    return vmjax.make_wound(vmjax.hexagonal_tissue(), 1)


@pytest.fixture(scope="module")
def voronoi_wound():
    return vmjax.make_wound(vmjax.voronoi_tissue(100, 4), 1)


def test_quickstart_api(hex1):
    params = vmjax.Params(gamma=1.429, p0=3.3, lambda_w=1.0)
    r = vmjax.simulate(hex1, params, t_max=10.0)
    assert r.outcome in ("closed", "partial", "open")
    assert r.t[0] == 0.0 and r.t.shape == r.wound_perimeter.shape == r.wound_area.shape
    assert r.wound_area[0] == pytest.approx(1.0)
    assert r.wound_perimeter[0] == pytest.approx(3.7224, abs=1e-4)
    assert r.status == "ok"


@pytest.mark.parametrize("lambda_w, outcome", [(0.0, "open"), (3.0, "closed")])
def test_paper_opens_and_closes(hex1, lambda_w, outcome):
    """Hex 225 cells, N_W = 1, gamma = 1.429, p0 = 3.0: lambda_W = 0 opens, 3 closes."""
    r = vmjax.simulate(hex1, vmjax.Params(1.429, 3.0, lambda_w), t_max=10.0)
    assert r.outcome == outcome
    if outcome == "closed":
        assert r.closure_time is not None and 0 < r.closure_time < 10
    else:
        assert r.closure_time is None


# Wound area / initial at t = 1, 2, 5 from an independent prototype and from our numba
# reference (explicit Euler, dt = 0.01, no T1s; `benchmarks/_numba_reference.py`).
SANITY = {
    # Past t ~ 3 the opening wound without T1s squeezes edges to zero length and the value
    # there is not converged in any integrator (Euler dt = 0.01 vs 0.001 differ by 2%).
    (3.3, 0.0): [2.81, 4.53, np.nan],
    (3.5, 0.3): [1.04, 1.08, 1.17],
    (3.5, 0.5): [0.62, 0.37, 0.03],
    (3.7, 0.05): [0.96, 0.93, 0.84],
    (3.7, 0.2): [0.64, 0.41, 0.05],
}


@pytest.mark.parametrize("key", sorted(SANITY))
def test_sanity_values(hex1, key):
    p0, lw = key
    r = vmjax.simulate(
        hex1, vmjax.Params(1.429, p0, lw), 5.0, t1=False, open_ratio=100.0, save_ts=[0, 1, 2, 5]
    )
    got = np.interp([1, 2, 5], r.t, r.wound_area) / r.wound_area[0]
    want = np.array(SANITY[key])
    ok = np.isfinite(want)
    assert np.allclose(got[ok], want[ok], atol=0.011), got


def test_closure_time_is_interpolated(hex1):
    r = vmjax.simulate(hex1, vmjax.Params(1.429, 3.5, 0.5), 10.0, save_every=0.5)
    assert r.outcome == "closed"
    assert r.t_final == pytest.approx(r.closure_time)
    # Not on the save grid, and the wound area there is exactly the closure threshold.
    assert abs(r.closure_time / 0.5 - round(r.closure_time / 0.5)) > 1e-3
    assert r.wound_area[-1] == pytest.approx(1.0 / 64.0, rel=1e-6)
    assert r.t[-1] == pytest.approx(r.closure_time)


@pytest.mark.slow
def test_closure_time_converges_with_tolerance(hex1):
    """MODEL/issue: at p0 = 3.5, lambda_W = 0.5 the closure time changes by < 1% when the
    tolerance (or the Euler step) is refined tenfold."""
    p = vmjax.Params(1.429, 3.5, 0.5)
    t_default = vmjax.simulate(hex1, p, 10.0).closure_time
    t_fine = vmjax.simulate(hex1, p, 10.0, rtol=1e-6, atol=1e-8).closure_time
    assert abs(t_default - t_fine) / t_fine < 0.01
    assert 4.5 < t_default < 6.0
    e1 = vmjax.simulate(hex1, p, 10.0, solver="euler", dt=0.01).closure_time
    assert abs(e1 - t_fine) / t_fine < 0.01


def test_default_tolerance_does_not_miss_a_closure(hex1):
    """Regression: at the old default (rtol 1e-4, atol 1e-6) Bosh3 stalled just above the
    closure level at p0 = 2.9, lambda_W = 1.4 ("partial"), where Euler at dt = 0.01 and tight
    tolerances close at t = 4.07; on the Fig. 4a grid 3% of outcomes were wrong (docs/simulate.md).
    """
    p = vmjax.Params(1.429, 2.9, 1.4)
    r = vmjax.simulate(hex1, p, 10.0)
    e = vmjax.simulate(hex1, p, 10.0, solver="euler", dt=0.01)
    assert r.outcome == e.outcome == "closed"
    assert r.closure_time == pytest.approx(e.closure_time, rel=0.005)


def test_fixed_vertices_do_not_move_and_area_is_conserved(voronoi_wound):
    t = voronoi_wound
    # A cell of this network folds for a while (the fold watch would stop the run): go on.
    r = vmjax.simulate(
        t, vmjax.Params(1.429, 3.8, 0.3), 3.0, snapshot_times=[1.0, 2.0], invalid_tissue="continue"
    )
    assert np.array_equal(r.final.vertices[t.fixed], t.vertices[t.fixed])
    total0 = t.cell_areas().sum() + t.wound_area()
    for _, snap in r.snapshots + ((r.t_final, r.final),):
        total = snap.cell_areas().sum() + snap.wound_area()
        assert total == pytest.approx(total0, rel=1e-10)
    assert [s[0] for s in r.snapshots] == [1.0, 2.0]


def test_energy_does_not_increase_between_topology_changes(voronoi_wound):
    r = vmjax.simulate(voronoi_wound, vmjax.Params(1.429, 3.9, 0.2), 5.0, save_every=0.02)
    assert r.n_t1[-1] > 0, "this case is meant to have T1s"
    e, n = r.energy, r.n_t1
    ok = np.isfinite(e[1:]) & np.isfinite(e[:-1]) & (n[1:] == n[:-1])
    de = np.diff(e)[ok]
    assert np.all(de <= 1e-9 * np.abs(e[1:][ok])), de.max()


@pytest.mark.slow
def test_t1s_keep_network_valid_and_do_not_recompile(voronoi_wound):
    p = vmjax.Params(1.429, 3.9, 0.2)

    def traces():
        return eqx.debug.get_num_traces(_segment.counted_segment)

    before = traces()
    r = vmjax.simulate(voronoi_wound, p, 5.0)
    assert r.n_t1[-1] >= 3 and len(r.schedule) >= 3
    # At most the first segment traces (if this capacity was not compiled before); none after.
    assert traces() - before <= 1, "a T1 triggered a recompilation"
    before = traces()
    # Different parameters and another run with T1s: still no new trace.
    r2 = vmjax.simulate(perturbed(voronoi_wound, 0.01), vmjax.Params(1.2, 3.85, 0.25), 5.0)
    assert r2.n_t1[-1] >= 1
    assert traces() == before
    for res in (r, r2):
        # At p0 = 3.9 a cell can fold over in the dynamics itself; T1s keep the topology valid
        # (the geometric checks after each T1 are in test_remodel.py).
        res.final.validate(geometry=False)
        for _, kind, _verts in res.t1_events:
            assert kind in ("t1", "collapse")


@pytest.mark.slow
def test_wound_closes_by_t1s_and_collapse():
    """With closure only by collapse (closure_ratio = 0) the wound loses sides by T1s until its
    last triangle collapses into a vertex (T2-like)."""
    t = vmjax.make_wound(vmjax.voronoi_tissue(100, 4), 1)
    # Cell 0 of this network folds transiently near t = 0.2 (and unfolds): go on through it.
    p = vmjax.Params(1.429, 3.5, 1.0)
    r = vmjax.simulate(t, p, 10.0, closure_ratio=0.0, invalid_tissue="continue")
    assert r.outcome == "closed" and "cell 0" in r.status
    kinds = [e[1] for e in r.t1_events]
    assert kinds[-1] == "collapse" and "t1" in kinds
    assert not r.final.has_wound
    assert r.closure_time == pytest.approx(r.t1_events[-1][0])
    assert r.wound_sides[-1] == 0
    # The wound's number of sides only decreases by T1s on its edges before the collapse.
    assert r.wound_sides[0] >= 3
    r.final.validate()


def test_without_t1_wound_shrinks_towards_a_point():
    t = vmjax.make_wound(vmjax.hexagonal_tissue(9, 9), 1)
    r = vmjax.simulate(t, vmjax.Params(1.429, 3.5, 1.0), 10.0, t1=False, closure_ratio=1e-4)
    assert r.outcome == "closed" and r.n_t1[-1] == 0
    assert r.wound_sides[-1] == 6
    assert r.wound_perimeter[-1] < 0.02 * r.wound_perimeter[0]


def test_perimeter_measure_and_stop_rules(hex1):
    p = vmjax.Params(1.429, 3.5, 0.5)
    r = vmjax.simulate(hex1, p, 10.0, measure="perimeter", closure_ratio=0.25)
    assert r.outcome == "closed"
    assert r.wound_perimeter[-1] == pytest.approx(0.25 * r.wound_perimeter[0], rel=1e-6)
    r = vmjax.simulate(hex1, vmjax.Params(1.429, 3.3, 0.0), 10.0, open_ratio=1.5)
    assert r.outcome == "open" and r.t_final < 10
    assert r.wound_area[-1] == pytest.approx(1.5, rel=1e-6)


@pytest.mark.slow
def test_euler_solver_and_float32(hex1):
    p = vmjax.Params(1.429, 3.7, 0.2)
    r64 = vmjax.simulate(hex1, p, 10.0)
    r32 = vmjax.simulate(hex1, p, 10.0, dtype="float32")
    re = vmjax.simulate(hex1, p, 10.0, solver="euler", dt=0.01)
    assert r64.outcome == r32.outcome == re.outcome == "closed"
    assert r32.closure_time == pytest.approx(r64.closure_time, rel=1e-3)
    assert re.closure_time == pytest.approx(r64.closure_time, rel=5e-3)


@pytest.mark.parametrize("p0, tol", [(3.0, 1e-7), (3.5, 1e-7), (3.9, 1e-6)])
def test_unwounded_regular_tissue_stays_put(p0, tol):
    # Forces vanish to round-off (test_energy); the adaptive solver then takes steps beyond its
    # stability limit, which is fine as long as round-off stays below atol = 1e-6. Above
    # p0 = 3.722 the regular state is also physically unstable.
    t = vmjax.hexagonal_tissue(7, 7)
    r = vmjax.simulate(t, vmjax.Params(1.429, p0, 0.0), 5.0)
    assert r.outcome == "none"
    assert np.abs(r.final.vertices - t.vertices).max() < tol


@pytest.mark.slow
def test_relax_before_wounding():
    t = vmjax.voronoi_tissue(64, 1)
    relaxed = vmjax.relax(t, vmjax.Params(1.429, 3.6, 0.0), 2.5)
    e0 = float(vmjax.energy(t.vertices, t, vmjax.Params(1.429, 3.6, 0.0)))
    e1 = float(vmjax.energy(relaxed.vertices, relaxed, vmjax.Params(1.429, 3.6, 0.0)))
    assert e1 < e0
    vmjax.make_wound(relaxed, 1).validate()


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(t_max=0.0), "t_max"),
        (dict(t_max=float("nan")), "t_max"),
        (dict(t_max=1.0, l_min=-1.0), "l_min"),
        (dict(t_max=1.0, l_new=0.01), "l_new"),
        (dict(t_max=1.0, closure_ratio=2.0), "closure_ratio"),
        (dict(t_max=1.0, measure="volume"), "measure"),
        (dict(t_max=1.0, solver="rk99"), "solver"),
        (dict(t_max=1.0, save_ts=[0.5, 0.2]), "save_ts"),
    ],
)
def test_bad_arguments(hex1, kwargs, message):
    with pytest.raises(ValueError, match=message):
        vmjax.simulate(hex1, vmjax.Params(), **kwargs)


def test_per_cell_parameter_shape_checked(hex1):
    with pytest.raises(ValueError, match="one value per cell"):
        vmjax.simulate(hex1, vmjax.Params(gamma=np.ones(3)), 1.0)
