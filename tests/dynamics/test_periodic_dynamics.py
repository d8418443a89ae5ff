"""Runs on periodic tissues (docs/periodic.md): the same tissue seen through other periodic
images (the seam elsewhere) gives the same run, T1s and the wound's collapse across the seam
included; the centre of mass does not drift; `relax` keeps the box."""

import numpy as np
import pytest

import vmjax
from vmjax.mesh import minimum_image, shift_origin

#: A closing run with T1s (some across the seam) and the wound's collapse: the 1-cell wound at
#: the corner of the box of a periodic Voronoi tissue (225 cells, seed 4), explicit Euler (whose
#: steps do not depend on where the origin lies, unlike an adaptive controller's, whose error
#: norm uses rtol |y|).
PARAMS = vmjax.Params(1.0, 3.85, 3.0)
RUN = dict(solver="euler", dt=0.002, stop_on_outcome=False)


@pytest.fixture(scope="module")
def wounded():
    base = vmjax.voronoi_tissue(225, 4, periodic=True, lloyd_iterations=20)
    t = vmjax.make_wound(base, 1, at=(0.0, 0.0))
    assert np.all(np.any(t.offsets(t.wound) != 0, axis=0))  # across both seams
    return t


@pytest.fixture(scope="module")
def run(wounded):
    return vmjax.simulate(wounded, PARAMS, 0.5, **RUN)


def _crosses(tissue: vmjax.Tissue, a: int, b: int) -> bool:
    d = tissue.vertices[b] - tissue.vertices[a]
    return bool(np.any(np.abs(d) > 0.5 * np.asarray(tissue.box)))


def test_periodic_run_closes_with_t1s_and_collapse_across_the_seam(wounded, run):
    assert run.status == "ok" and run.outcome == vmjax.Outcome.closed
    kinds = [k for _, k, _ in run.t1_events]
    assert kinds.count("collapse") == 1 and kinds.count("t1") >= 5
    # T1s during the run (not only the initial remodelling), some of them on edges that cross
    # the seam (the new edges, still there at the end).
    t1s = [(tm, v) for tm, k, v in run.t1_events if k == "t1"]
    assert any(tm > 0 for tm, _ in t1s)
    assert any(_crosses(run.final, *v) for _, v in t1s)
    final = run.final.validate()
    assert final.box == wounded.box and not final.has_wound
    assert np.all((final.vertices >= 0) & (final.vertices < np.asarray(final.box)))
    assert final.cell_areas().sum() == pytest.approx(np.prod(final.box), rel=1e-12)


def test_centre_of_mass_does_not_drift(wounded, run):
    """Nothing is fixed and the forces sum to zero, T1s keep their edge's midpoint: the mean
    vertex position is conserved (to round-off), through the wound's collapse too."""
    disp = minimum_image(run.final.vertices - wounded.vertices, wounded.box)
    assert np.abs(disp).max() > 0.1  # the vertices did move
    np.testing.assert_allclose(disp.mean(axis=0), 0.0, atol=1e-12)


def _same_run(a, b, v, box):
    assert a.status == b.status == "ok" and a.outcome == b.outcome
    assert a.closure_time == pytest.approx(b.closure_time, rel=0, abs=1e-9)
    assert [(k, v_) for _, k, v_ in a.t1_events] == [(k, v_) for _, k, v_ in b.t1_events]
    np.testing.assert_allclose([t for t, _, _ in a.t1_events], [t for t, _, _ in b.t1_events])
    np.testing.assert_array_equal(a.n_t1, b.n_t1)
    np.testing.assert_array_equal(a.wound_sides, b.wound_sides)
    np.testing.assert_allclose(a.t, b.t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.wound_area, b.wound_area, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.wound_perimeter, b.wound_perimeter, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.energy, b.energy, rtol=1e-10)
    moved = shift_origin(a.final, v)
    assert moved.cells == b.final.cells
    np.testing.assert_allclose(minimum_image(moved.vertices - b.final.vertices, box), 0, atol=1e-9)


def test_shifted_origin_gives_the_same_run(wounded, run):
    """The tissue seen with its origin at the wound's collapse point (the collapsing triangle
    then straddles both seams) and with the collapse at the centre of the box (nothing near
    the seam): the same run, event for event."""
    keep = next(v[0] for _, k, v in run.t1_events if k == "collapse")
    c = run.final.vertices[keep]
    box = np.asarray(wounded.box)
    for v in (c, c - 0.5 * box):
        b = vmjax.simulate(shift_origin(wounded, v), PARAMS, 0.5, **RUN)
        _same_run(run, b, v, box)
    # With the origin at the collapse point, the collapsed wound sits at the corner.
    b_final = shift_origin(run.final, c)
    assert np.min(np.linalg.norm(minimum_image(b_final.vertices[[keep]], box), axis=1)) < 1e-9


def test_periodic_run_with_the_default_solver(wounded):
    """The adaptive default runs too; through another image it agrees to its tolerance (its
    error norm, rtol |y|, depends on where the origin lies)."""
    box = np.asarray(wounded.box)
    a = vmjax.simulate(wounded, PARAMS, 0.5)
    b = vmjax.simulate(shift_origin(wounded, 0.5 * box), PARAMS, 0.5)
    assert a.outcome == b.outcome == vmjax.Outcome.closed
    assert a.closure_time == pytest.approx(b.closure_time, abs=1e-4)
    assert a.n_t1[-1] == b.n_t1[-1]


@pytest.mark.slow
def test_relax_a_periodic_tissue():
    """`relax` of a perturbed periodic lattice: back to the lattice's energy (force-free at
    any p0, `docs/periodic.md`), with the same box, still valid."""
    rng = np.random.default_rng(0)
    t = vmjax.hexagonal_tissue(8, 6, periodic=True)
    t = t.with_vertices(t.vertices + 0.05 * rng.uniform(-1, 1, t.vertices.shape))
    params = vmjax.Params(1.0, 3.6, 0.0)
    out = vmjax.relax(t, params, 2.5).validate()
    assert out.box == t.box and out.cells == t.cells
    e0, e1 = (float(vmjax.energy(x.vertices, x, params)) for x in (t, out))
    lattice = t.n_cells * 0.5 * (np.sqrt(8 * np.sqrt(3)) - 3.6) ** 2
    assert e1 - lattice < 0.01 * (e0 - lattice)
    f = np.asarray(vmjax.forces(out.vertices, out, params))
    assert np.abs(f).max() < 1e-2


@pytest.mark.slow
def test_replay_of_a_periodic_run(wounded):
    """`vmjax.replay` of a periodic run with T1s and the collapse across the seam reproduces
    it (to the solver's tolerance); its vertices are the run's, unwrapped."""
    r = vmjax.simulate(wounded, PARAMS, 0.5, stop_on_outcome=False, rtol=1e-9, atol=1e-11)
    assert [k for _, k, _ in r.t1_events].count("collapse") == 1
    rr = vmjax.replay(r, PARAMS)
    np.testing.assert_allclose(rr.wound_area, r.wound_area, rtol=1e-7, atol=1e-9)
    d = minimum_image(np.asarray(rr.vertices) - r.final.vertices, wounded.box)
    np.testing.assert_allclose(d, 0.0, atol=1e-6)
