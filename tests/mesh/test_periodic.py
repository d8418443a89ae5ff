"""Periodic tissues at the mesh level (docs/periodic.md): the box geometry, the generators,
validation, files, wounding, drawing, and the invariance under a moved origin."""

import json
import math

import jax
import numpy as np
import pytest

import vmjax
from vmjax import MalformedNetworkError, Tissue
from vmjax import theory as T
from vmjax.mesh import image_offsets, minimum_image, shift_origin, unwrap, wrap
from vmjax.mesh._generators import voronoi_from_seeds

HEX_PERIMETER = math.sqrt(8 * math.sqrt(3))


def _valence(t: Tissue) -> np.ndarray:
    count = np.zeros(t.n_vertices, int)
    for c in t.cells:
        count[list(c)] += 1
    return count


def _seam_edges(t: Tissue) -> int:
    faces = list(t.cells) + ([t.wound] if t.has_wound else [])
    return sum(int(np.any(t.offsets(f) != 0, axis=1).sum()) for f in faces)


def _all_offsets(t: Tissue) -> np.ndarray:
    return np.concatenate([t.offsets(c) for c in t.cells])


# ---------------------------------------------------------------- the box geometry
def test_minimum_image_wrap_unwrap_offsets():
    box = (3.0, 2.0)
    d = np.array([[1.4, -0.9], [2.9, 1.2], [-1.6, -1.1], [0.0, 0.0]])
    mi = minimum_image(d, box)
    np.testing.assert_allclose(mi, [[1.4, -0.9], [-0.1, -0.8], [1.4, 0.9], [0.0, 0.0]])
    assert np.all(np.abs(mi) <= 0.5 * np.array(box))
    # Wrapping: into the half-open box, round-off below 0 goes to 0, and twice is once.
    p = np.array([[-1e-17, 2.0], [3.0, -0.5], [7.25, 4.5], [1.0, 1.0]])
    w = wrap(p, box)
    np.testing.assert_allclose(w, [[0.0, 0.0], [0.0, 1.5], [1.25, 0.5], [1.0, 1.0]])
    assert np.all((w >= 0) & (w < np.array(box)))
    np.testing.assert_array_equal(wrap(w, box), w)
    # Unwrapping a square that crosses the corner of the box; its offsets sum to zero.
    sq = wrap(np.array([[2.8, 1.8], [3.3, 1.8], [3.3, 2.3], [2.8, 2.3]]), box)
    u = unwrap(sq, box)
    np.testing.assert_allclose(u, [[2.8, 1.8], [3.3, 1.8], [3.3, 2.3], [2.8, 2.3]])
    n = image_offsets(sq, box)
    np.testing.assert_array_equal(n, [[1, 0], [0, 1], [-1, 0], [0, -1]])
    edges = np.roll(sq, -1, axis=0) - sq
    np.testing.assert_allclose(edges + n * np.array(box), minimum_image(edges, box))
    # No box: everything passes through.
    np.testing.assert_array_equal(minimum_image(d, None), d)
    np.testing.assert_array_equal(wrap(p, None), p)
    np.testing.assert_array_equal(unwrap(sq, None), sq)
    np.testing.assert_array_equal(image_offsets(sq, None), 0)
    for bad in [(1.0,), (1.0, -1.0), (1.0, float("inf")), "ab"]:
        with pytest.raises(vmjax.ArgumentError, match="box"):
            wrap(p, bad)


# ---------------------------------------------------------------- generators
@pytest.mark.parametrize("rows, cols", [(4, 3), (8, 7), (16, 14)])
def test_periodic_hexagonal_lattice(rows, cols):
    t = vmjax.hexagonal_tissue(rows, cols, periodic=True)
    n = rows * cols
    assert t.is_periodic and t.n_cells == n and t.n_vertices == 2 * n
    assert math.prod(t.box) == pytest.approx(n, rel=1e-14)  # Lx Ly = N A0
    assert not np.any(t.fixed)
    assert all(len(c) == 6 for c in t.cells)
    # Every cell the unit regular hexagon, no boundary layer.
    np.testing.assert_allclose(t.cell_areas(), 1.0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(t.cell_perimeters(), HEX_PERIMETER, rtol=0, atol=1e-12)
    assert t.cell_perimeters()[0] == pytest.approx(3.7224, abs=5e-5)
    np.testing.assert_array_equal(_valence(t), 3)
    assert np.all((t.vertices >= 0) & (t.vertices < np.array(t.box)))
    assert _seam_edges(t) > 0
    np.testing.assert_array_equal(t.A0, 1.0)
    t.validate()


def test_periodic_hexagonal_arguments():
    with pytest.raises(vmjax.ArgumentError, match="rows = 15: must be an even"):
        vmjax.hexagonal_tissue(15, 15, periodic=True)
    with pytest.raises(vmjax.ArgumentError, match="rows = 2"):
        vmjax.hexagonal_tissue(2, 6, periodic=True)
    with pytest.raises(vmjax.ArgumentError, match="cols = 2"):
        vmjax.hexagonal_tissue(4, 2, periodic=True)
    with pytest.raises(vmjax.ArgumentError, match="periodic"):
        vmjax.hexagonal_tissue(4, 4, periodic="yes")
    # The fixed ring is unchanged, odd rows included.
    t = vmjax.hexagonal_tissue(15, 15)
    assert t.box is None and not t.is_periodic and np.any(t.fixed)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_periodic_voronoi(seed):
    t = vmjax.voronoi_tissue(100, seed, periodic=True)
    assert t.box == (10.0, 10.0) and t.n_cells == 100
    assert t.cell_areas().sum() == pytest.approx(100.0, rel=1e-12)
    assert t.cell_areas().mean() == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(t.A0, 1.0, rtol=1e-12)
    assert not np.any(t.fixed)
    np.testing.assert_array_equal(_valence(t), 3)  # three-valent, no boundary
    # Euler on the torus: V - E + F = 0 with E = 3 V / 2.
    assert t.n_vertices == 2 * t.n_cells
    assert _seam_edges(t) > 0
    t.validate()
    again = vmjax.voronoi_tissue(100, seed, periodic=True)
    np.testing.assert_array_equal(again.vertices, t.vertices)
    assert again.cells == t.cells
    own = vmjax.voronoi_tissue(100, seed, periodic=True, preferred_area="own")
    np.testing.assert_allclose(own.A0, own.cell_areas(), rtol=1e-12)
    assert own.A0.mean() == pytest.approx(1.0, rel=1e-12)


def test_periodic_voronoi_lloyd_and_small_boxes():
    raw = vmjax.voronoi_tissue(100, 3, periodic=True, lloyd_iterations=0)
    relaxed = vmjax.voronoi_tissue(100, 3, periodic=True, lloyd_iterations=10)
    assert relaxed.cell_areas().std() < 0.5 * raw.cell_areas().std()
    raw.validate()
    long = vmjax.voronoi_tissue(64, 3, periodic=True, min_edge=0.02)
    edges = [(c[i], c[(i + 1) % len(c)]) for c in long.cells for i in range(len(c))]
    d = minimum_image(np.array([long.vertices[b] - long.vertices[a] for a, b in edges]), long.box)
    assert np.linalg.norm(d, axis=1).min() >= 0.02
    with pytest.raises(vmjax.ArgumentError, match="n_cells = 4: is too few for a periodic"):
        vmjax.voronoi_tissue(4, 0, periodic=True, lloyd_iterations=0)
    with pytest.raises(vmjax.ArgumentError, match="periodic"):
        vmjax.voronoi_tissue(16, 0, periodic=1)


# ---------------------------------------------------------------- validation and files
def _hex_dict():
    return vmjax.hexagonal_tissue(4, 3, periodic=True).to_dict()


def _outside(d):
    d["vertices"][0] = [-0.1, 0.5]


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d["fixed"].__setitem__(0, True), "no fixed vertices"),
        (lambda d: (d["cells"].pop(), d.update(A0=d["A0"][:-1])), "belongs to .* only"),
        (lambda d: d["cells"].__setitem__(0, d["cells"][0][::-1]), "same direction|clockwise"),
        (lambda d: d.update(box=[1.0]), "box must be"),
        (lambda d: d.update(box=[1.0, -2.0]), "box must be"),
        (lambda d: d.update(box="wide"), "box must be"),
        (lambda d: d.update(box=[d["box"][0], 2.0]), "half the box"),
    ],
)
def test_periodic_invariants(mutate, message):
    d = _hex_dict()
    Tissue.from_dict(d)  # the unmodified network is fine
    mutate(d)
    with pytest.raises(MalformedNetworkError, match=message):
        Tissue.from_dict(d)


def test_periodic_validate_geometry():
    t = vmjax.hexagonal_tissue(4, 3, periodic=True)
    # The constructor stores what it is given: a vertex outside the box is refused.
    x = t.vertices.copy()
    x[0] = [-0.1, 0.5]
    bad = Tissue(x, t.cells, t.wound, t.fixed, t.A0, box=t.box)
    with pytest.raises(MalformedNetworkError, match="outside the periodic box"):
        bad.validate()
    # `create` and `with_vertices` wrap instead, which changes nothing.
    moved = t.with_vertices(t.vertices + np.array(t.box) * [2, -1])
    np.testing.assert_allclose(moved.vertices, t.vertices, atol=1e-12)
    # A face that winds round the box.
    ring = Tissue.create([[0.5, 0.5], [1.5, 0.6], [2.5, 0.4]], [[0, 1, 2]], box=(3.0, 3.0))
    with pytest.raises(MalformedNetworkError, match="winds round"):
        ring.validate()
    # A double cover of the box: every local check passes, the total area does not.
    double = vmjax.hexagonal_tissue(4, 6, periodic=True)
    half = Tissue.create(double.vertices, double.cells, box=(double.box[0] / 2, double.box[1]))
    with pytest.raises(MalformedNetworkError, match="overlap or leave gaps"):
        half.validate()
    half.validate(geometry=False)  # combinatorially a torus
    # A self-intersecting (folded) cell across the seam.
    w = wrap(t.vertices, t.box)
    c = t.cells[0]
    x = w.copy()
    x[[c[1], c[2]]] = x[[c[2], c[1]]]
    with pytest.raises(MalformedNetworkError):
        t.with_vertices(x).validate()
    t.with_vertices(x).validate(geometry=False)


def test_periodic_dict_and_file_round_trip(tmp_path):
    t = vmjax.make_wound(vmjax.voronoi_tissue(64, 5, periodic=True), 3, at=(0.1, 0.1))
    d = t.to_dict()
    assert d["box"] == [8.0, 8.0]
    t2 = Tissue.from_dict(d)
    assert t2.box == t.box and t2.cells == t.cells and t2.wound == t.wound
    np.testing.assert_array_equal(t2.vertices, t.vertices)
    p = tmp_path / "periodic.json"
    t.save(p)
    assert json.loads(p.read_text())["box"] == [8.0, 8.0]
    t3 = vmjax.load_tissue(p)
    assert t3.box == t.box and t3.n_wound_cells == 3
    np.testing.assert_array_equal(t3.vertices, t.vertices)
    assert t3.wound_area() == pytest.approx(t.wound_area(), abs=1e-14)


# ---------------------------------------------------------------- wounds
def test_periodic_wound_at_centre_and_across_the_seam():
    h = vmjax.hexagonal_tissue(16, 14, periodic=True)
    w = vmjax.make_wound(h, 1)
    assert len(w.wound) == 6 and w.wound_area() == pytest.approx(1.0, abs=1e-12)
    c = w.outline(w.wound).mean(axis=0)
    assert np.linalg.norm(minimum_image(c - 0.5 * np.array(h.box), h.box)) < 1.0
    # Anywhere: at the corner of the box, the wound across both seams.
    for at in [(0.0, 0.0), (h.box[0], -h.box[1])]:
        s = vmjax.make_wound(h, 7, at=at)
        assert s.n_cells == h.n_cells - 7 and s.n_wound_cells == 7
        assert s.wound_area() == pytest.approx(7.0, abs=1e-12)
        assert np.any(s.offsets(s.wound) != 0)  # it crosses the seam
        assert s.cell_areas().sum() + s.wound_area() == pytest.approx(math.prod(h.box))
        s.validate()
    v = vmjax.voronoi_tissue(225, 4, periodic=True)
    k = vmjax.make_wound(v, 10, at=(15.0 - 1e-3, 7.0))
    removed = v.cell_areas().sum() - k.cell_areas().sum()
    assert k.wound_area() == pytest.approx(removed, abs=1e-12)
    assert np.any(k.offsets(k.wound) != 0)
    assert k.wound_perimeter() > 0 and not np.any(k.fixed)
    with pytest.raises(MalformedNetworkError):  # wider than half the box
        vmjax.make_wound(vmjax.hexagonal_tissue(4, 4, periodic=True), 8)


# ---------------------------------------------------------------- invariance
@pytest.mark.parametrize("v", [(0.3, -0.7), (7.77, 3.1), (-12.5, 40.25)])
def test_translation_leaves_the_tissue_unchanged(v):
    t = vmjax.make_wound(vmjax.voronoi_tissue(225, 7, periodic=True), 10, at=(0.2, 14.9))
    assert np.any(t.offsets(t.wound) != 0)
    moved = shift_origin(t, v).validate()
    assert moved.cells == t.cells and moved.wound == t.wound and moved.box == t.box
    assert np.all((moved.vertices >= 0) & (moved.vertices < np.array(t.box)))
    # The seam moved (other edges cross it) but the tissue did not change.
    assert not np.array_equal(_all_offsets(moved), _all_offsets(t))
    np.testing.assert_allclose(moved.cell_areas(), t.cell_areas(), rtol=0, atol=1e-12)
    np.testing.assert_allclose(moved.cell_perimeters(), t.cell_perimeters(), rtol=0, atol=1e-12)
    assert moved.wound_area() == pytest.approx(t.wound_area(), abs=1e-12)
    assert moved.wound_perimeter() == pytest.approx(t.wound_perimeter(), abs=1e-12)
    d = minimum_image(moved.centroids() - t.centroids() + np.asarray(v), t.box)
    np.testing.assert_allclose(d, 0.0, atol=1e-12)
    back = shift_origin(moved, -np.asarray(v))
    np.testing.assert_allclose(minimum_image(back.vertices - t.vertices, t.box), 0.0, atol=1e-12)
    with pytest.raises(vmjax.ArgumentError, match="fixed outer ring"):
        shift_origin(vmjax.hexagonal_tissue(3, 3), v)
    with pytest.raises(vmjax.ArgumentError, match="v = "):
        shift_origin(t, (1.0, float("nan")))


def test_voronoi_seen_through_a_shifted_origin_is_the_same_network():
    """The periodic Voronoi tessellation (with Lloyd steps) of the seeds seen from another
    origin is the tissue seen from that origin: the seam leaves no trace."""
    n, box = 225, (15.0, 15.0)
    seeds = np.random.default_rng(11).uniform(0.0, 15.0, size=(n, 2))
    v = np.array([6.4, -2.3])
    a, why = voronoi_from_seeds(seeds, box, lloyd_iterations=3)
    b, why_b = voronoi_from_seeds(wrap(seeds - v, box), box, lloyd_iterations=3)
    assert why == why_b == ""
    a_seen = shift_origin(a, v).validate()
    assert a_seen.n_vertices == b.n_vertices and a_seen.n_cells == b.n_cells
    # The same vertices (as points of the torus) ...
    d = minimum_image(a_seen.vertices[:, None, :] - b.vertices[None, :, :], box)
    dist = np.linalg.norm(d, axis=2)
    match = dist.argmin(axis=1)
    assert dist.min(axis=1).max() < 1e-9
    assert len(set(match.tolist())) == b.n_vertices
    # ... bounding the same cells, with the same areas and perimeters.
    cells_b = {frozenset(c): k for k, c in enumerate(b.cells)}
    j = [cells_b[frozenset(int(match[i]) for i in c)] for c in a_seen.cells]
    np.testing.assert_allclose(a_seen.cell_areas(), b.cell_areas()[j], rtol=0, atol=1e-9)
    np.testing.assert_allclose(a_seen.cell_perimeters(), b.cell_perimeters()[j], rtol=0, atol=1e-9)


# ---------------------------------------------------------------- drawing
def test_plot_periodic_tissue(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = vmjax.make_wound(vmjax.voronoi_tissue(64, 2, periodic=True), 4, at=(0.0, 4.0))
    ax = vmjax.plot_tissue(t, title="periodic")
    cells, wound = ax.collections[:2]
    # Cells across the seam are drawn whole, with their images, clipped to the box.
    assert len(cells.get_paths()) > t.n_cells
    assert len(wound.get_paths()) >= 2
    for drawn in (cells, wound):  # matplotlib keeps a rectangular clip path as a clip box
        corners = ax.transData.inverted().transform(drawn.get_clip_box().get_points())
        np.testing.assert_allclose(corners, [[0.0, 0.0], list(t.box)], atol=1e-9)
    assert ax.get_xlim()[0] < 0 < t.box[0] < ax.get_xlim()[1]
    assert any(type(p).__name__ == "Rectangle" for p in ax.patches)  # the box outline
    ax.figure.savefig(tmp_path / "periodic.png", dpi=60)
    plt.close(ax.figure)
    # The fixed ring is drawn as before: one polygon per cell, unclipped.
    ax = vmjax.plot_tissue(vmjax.hexagonal_tissue(4, 4))
    assert len(ax.collections[0].get_paths()) == 16
    plt.close(ax.figure)


# ---------------------------------------------------------------- the theory's rho
def test_tissue_rho_of_periodic_tissues():
    h = vmjax.hexagonal_tissue(16, 14, periodic=True)
    assert float(T.tissue_rho(h)) == pytest.approx(float(T.RHO_HEXAGON), rel=1e-12)
    assert float(T.p0_crit(T.tissue_rho(h))) == pytest.approx(3.7224, abs=5e-5)
    v = vmjax.voronoi_tissue(100, 0, periodic=True)
    expected = float(np.mean(v.cell_areas() / v.cell_perimeters() ** 2))
    assert float(T.tissue_rho(v)) == pytest.approx(expected, rel=1e-12)
    # Vertices anywhere (used modulo the box), under jit, with a finite gradient.
    shifted = v.vertices + np.array([3.3, -21.7])
    assert float(T.tissue_rho(shifted, v.cells, box=v.box)) == pytest.approx(expected, rel=1e-12)
    small = vmjax.hexagonal_tissue(4, 3, periodic=True)
    x = small.vertices + np.array([-5.0, 0.4])
    f = jax.jit(lambda x: T.tissue_rho(x, small.cells, box=small.box))
    assert float(f(x)) == pytest.approx(float(T.RHO_HEXAGON), rel=1e-12)
    g = jax.grad(lambda x: T.tissue_rho(x, small.cells, box=small.box))(x)
    np.testing.assert_allclose(np.asarray(g), 0.0, atol=1e-12)  # regular: rho is stationary
    with pytest.raises(vmjax.ArgumentError, match="box"):
        T.tissue_rho(v.vertices, v.cells, box=(1.0, 0.0))
