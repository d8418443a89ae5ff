"""The physics of periodic tissues (docs/periodic.md): the energy, forces, star margins and fold
watch on minimum-image edges, invariant under a moved origin (which moves the seam)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference, perturbed

import vmjax
from vmjax.mesh import minimum_image, shift_origin, wrap
from vmjax.physics import face_geometry, star_margins, wound_measures
from vmjax.physics.internal import edge_images, edge_vectors
from vmjax.topology import Network, tissue_topology
from vmjax.topology.internal import face_margins

HEX_PERIMETER = math.sqrt(8 * math.sqrt(3))
SHIFTS = [(0.3, -0.7), (7.77, 3.1), (-12.5, 40.25)]


@pytest.fixture(scope="module")
def voronoi():
    """A periodic Voronoi tissue with a wound across the seam, perturbed."""
    t = vmjax.make_wound(vmjax.voronoi_tissue(100, 3, periodic=True), 4, at=(0.1, 0.2))
    assert np.any(t.offsets(t.wound) != 0)
    return perturbed(t, 0.05, seed=2)


def _reference_energy(t, gamma, p0, lambda_w, k=1.0):
    """Eq. 3 from the mesh's own (unwrapped-outline) measures of the periodic tissue."""
    a = t.cell_areas() / t.A0
    p = t.cell_perimeters() / np.sqrt(t.A0)
    cells = 0.5 * k * (a - 1) ** 2 + 0.5 * gamma * (p - p0) ** 2
    return float(np.sum(cells) + lambda_w * t.wound_perimeter() / np.sqrt(np.mean(t.A0)))


def test_periodic_energy_matches_the_mesh_measures(voronoi):
    for g, p0, lw in [(1.429, 3.3, 0.0), (1.0, 3.8, 0.7), (0.2, 2.9, 3.0)]:
        e = float(vmjax.energy(voronoi.vertices, voronoi, vmjax.Params(g, p0, lw)))
        assert e == pytest.approx(_reference_energy(voronoi, g, p0, lw), rel=1e-12)
    topo = tissue_topology(voronoi)
    area, perim = face_geometry(jnp.asarray(voronoi.vertices.T), topo)
    np.testing.assert_allclose(area[: voronoi.n_cells], voronoi.cell_areas(), atol=1e-12)
    np.testing.assert_allclose(perim[: voronoi.n_cells], voronoi.cell_perimeters(), atol=1e-12)
    assert float(area[voronoi.n_cells]) == pytest.approx(voronoi.wound_area(), abs=1e-12)
    assert float(area[: voronoi.n_cells + 1].sum()) == pytest.approx(np.prod(voronoi.box))
    # The wound's cheap measures (its padded, unwrapped cycle) agree.
    wa, wp = wound_measures(jnp.asarray(voronoi.vertices.T), topo)
    assert float(wa) == pytest.approx(voronoi.wound_area(), abs=1e-12)
    assert float(wp) == pytest.approx(voronoi.wound_perimeter() * float(topo.wound_scale))
    # Every edge vector is its minimum image.
    d = np.asarray(edge_vectors(jnp.asarray(voronoi.vertices.T), topo)).T
    e = np.asarray(topo.edges)
    raw = voronoi.vertices[e[:, 1]] - voronoi.vertices[e[:, 0]]
    np.testing.assert_allclose(d, minimum_image(raw, voronoi.box), atol=1e-12)
    assert np.any(np.abs(raw - d) > 1)  # edges do cross the seam


def test_periodic_forces_are_the_gradient(voronoi):
    params = vmjax.Params(1.429, 3.5, 0.4)
    topo = tissue_topology(voronoi)
    f = jax.jit(lambda x: vmjax.energy(x, topo, params))
    g = np.asarray(jax.grad(f)(jnp.asarray(voronoi.vertices)))
    fd = central_difference(lambda x: f(jnp.asarray(x)), voronoi.vertices, eps=1e-6)
    np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-8)
    forces = np.asarray(vmjax.forces(voronoi.vertices, voronoi, params))
    np.testing.assert_allclose(forces, -g, atol=1e-14)
    # No fixed vertex: the forces sum to zero (a free centre of mass).
    assert not np.any(voronoi.fixed)
    np.testing.assert_allclose(forces.sum(axis=0), 0.0, atol=1e-10)


@pytest.mark.parametrize("v", SHIFTS)
def test_periodic_translation_invariance(voronoi, v):
    """Every vertex moved by `v` and wrapped into the box (other edges then cross the seam):
    the same energy, the same forces on every vertex."""
    params = vmjax.Params(1.2, 3.6, 0.8)
    moved = vmjax.Tissue.create(
        voronoi.vertices + np.asarray(v), voronoi.cells, voronoi.wound, voronoi.fixed,
        voronoi.A0, box=voronoi.box,
    )  # fmt: skip
    np.testing.assert_array_equal(moved.vertices, wrap(voronoi.vertices + np.asarray(v), moved.box))
    assert not np.array_equal(
        np.asarray(tissue_topology(moved).offsets), np.asarray(tissue_topology(voronoi).offsets)
    )
    e0 = float(vmjax.energy(voronoi.vertices, voronoi, params))
    f0 = np.asarray(vmjax.forces(voronoi.vertices, voronoi, params))
    for t in (moved, shift_origin(voronoi, -np.asarray(v))):
        assert float(vmjax.energy(t.vertices, t, params)) == pytest.approx(e0, rel=0, abs=1e-12)
        f = np.asarray(vmjax.forces(t.vertices, t, params))
        np.testing.assert_allclose(f, f0, rtol=0, atol=1e-12)
    # With the topology kept (its offsets fixed), an unwrapped translation changes nothing.
    topo = tissue_topology(voronoi)
    x = voronoi.vertices + np.asarray(v)
    assert float(vmjax.energy(x, topo, params)) == pytest.approx(e0, rel=0, abs=1e-12)
    np.testing.assert_allclose(vmjax.forces(x, topo, params), f0, rtol=0, atol=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("p0", [3.0, HEX_PERIMETER, 4.1])
def test_periodic_hexagonal_tissue_is_force_free(p0):
    """The periodic lattice of unit regular hexagons (perimeter 3.7224) is stationary at any p0
    (docs/periodic.md), in particular at p0 = 3.7224 where its energy is zero too."""
    t = vmjax.hexagonal_tissue(8, 6, periodic=True)
    params = vmjax.Params(1.429, p0, 0.0)
    f = np.asarray(vmjax.forces(t.vertices, t, params))
    np.testing.assert_allclose(f, 0.0, atol=1e-12)
    e = float(vmjax.energy(t.vertices, t, params))
    expect = t.n_cells * 0.5 * 1.429 * (HEX_PERIMETER - p0) ** 2
    assert e == pytest.approx(expect, abs=1e-12)
    big = vmjax.hexagonal_tissue(16, 14, periodic=True)
    f = np.asarray(vmjax.forces(big.vertices, big, vmjax.Params(1.0, HEX_PERIMETER, 0.0)))
    np.testing.assert_allclose(f, 0.0, atol=1e-12)


def _face_edges(topo, f):
    e = np.flatnonzero((np.asarray(topo.left) == f) | (np.asarray(topo.right) == f))
    return e


@pytest.mark.parametrize("v", SHIFTS)
def test_star_margins_across_the_seam(voronoi, v):
    """The star margins (JAX and the host twin) of faces across the seam equal those of the
    same faces seen with the origin moved, where other faces cross it."""
    moved = shift_origin(voronoi, v)
    topo, topo_m = tissue_topology(voronoi), tissue_topology(moved)
    np.testing.assert_array_equal(np.asarray(topo.edges), np.asarray(topo_m.edges))

    def margins(t, tp):
        return np.asarray(
            star_margins(
                jnp.asarray(t.vertices.T), tp.edges, tp.left, tp.right, tp.star_left,
                tp.star_right, tp.watch_left, tp.watch_right, tp.n_faces, edge_images(tp),
            )
        )  # fmt: skip

    m, m_moved = margins(voronoi, topo), margins(moved, topo_m)
    assert np.all(np.isfinite(m)) and np.all(m > 0)
    np.testing.assert_allclose(m_moved, m, rtol=0, atol=1e-12)
    # A face that crosses the seam in one view and not in the other, and the wound.
    seam = [c for c, cell in enumerate(voronoi.cells) if np.any(voronoi.offsets(cell) != 0)]
    off = [c for c in seam if not np.any(moved.offsets(moved.cells[c]) != 0)]
    assert off and np.any(voronoi.offsets(voronoi.wound) != 0)
    for c in off[:3] + [voronoi.n_cells]:
        e = _face_edges(topo, c)
        np.testing.assert_allclose(m_moved[e], m[e], rtol=0, atol=1e-12)
    # The host twin, per face.
    nets = Network(voronoi), Network(moved)
    fm = [
        face_margins(t.vertices, n.arrays(), t.n_cells + 2) for t, n in zip((voronoi, moved), nets)
    ]
    np.testing.assert_allclose(fm[1], fm[0], rtol=0, atol=1e-12)
    # An edge's margin is the smaller of its two faces' (at that edge).
    assert fm[0][: voronoi.n_cells + 1].min() == pytest.approx(m.min(), abs=1e-12)
    left, right = np.asarray(topo.left), np.asarray(topo.right)
    assert np.all(m >= np.minimum(fm[0][left], fm[0][right]) - 1e-12)


@pytest.mark.parametrize("v", SHIFTS[:2])
def test_fold_watch_across_the_seam(v):
    """The fold watch of a strongly deformed periodic tissue (some faces out of star shape,
    some given new star points) is the same seen from a moved origin: the same problems, the
    same star points, then the same margins."""
    base = vmjax.make_wound(vmjax.voronoi_tissue(100, 5, periodic=True), 3, at=(0.0, 0.0))
    t = perturbed(base, 0.3, seed=4)
    moved = shift_origin(t, v)
    nets = Network(t), Network(moved)
    out = [n.fold_check(tt.vertices) for n, tt in zip(nets, (t, moved))]
    assert out[0][1] and out[1][1]  # star points changed
    assert [f for f, _ in out[0][0]] == [f for f, _ in out[1][0]]
    assert [p for _, p in out[0][0]] == [p for _, p in out[1][0]]
    assert nets[0].star.keys() == nets[1].star.keys() and nets[0].star
    seam = {f for f in nets[0].star if np.any(t.offsets(list(nets[0].faces[f])) != 0)} ^ {
        f for f in nets[0].star if np.any(moved.offsets(list(nets[1].faces[f])) != 0)
    }
    assert seam  # a re-centred face crosses the seam in one view only
    for f in nets[0].star:
        assert nets[0].star[f][0] == nets[1].star[f][0]
        np.testing.assert_allclose(nets[1].star[f][1], nets[0].star[f][1], atol=1e-9)
    fm = [face_margins(tt.vertices, n.arrays(), t.n_cells + 2) for n, tt in zip(nets, (t, moved))]
    np.testing.assert_allclose(fm[1], fm[0], rtol=0, atol=1e-9)
    bad = {f for f, _ in out[0][0]}
    good = np.array([f not in bad and f not in nets[0].unwatched for f in range(t.n_cells + 1)])
    assert np.all(fm[0][: t.n_cells + 1][good] > 0)
