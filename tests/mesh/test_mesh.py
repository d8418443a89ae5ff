import json
import math

import numpy as np
import pytest

import vmjax
from vmjax import MalformedNetworkError, Tissue


def test_unit_hexagon_perimeter():
    t = vmjax.hexagonal_tissue(1, 1)
    assert t.n_cells == 1
    assert t.cell_areas()[0] == pytest.approx(1.0, rel=1e-12)
    assert t.cell_perimeters()[0] == pytest.approx(3.7224, abs=5e-5)
    assert t.cell_perimeters()[0] == pytest.approx(math.sqrt(8 * math.sqrt(3)), rel=1e-12)


def test_hexagonal_default_is_paper_network():
    t = vmjax.hexagonal_tissue()
    assert t.n_cells == 225
    assert np.allclose(t.cell_areas(), 1.0)
    assert np.allclose(t.A0, 1.0)
    assert all(len(c) == 6 for c in t.cells)
    # Fixed vertices are exactly those on the outer boundary.
    from vmjax.mesh import boundary_vertices

    assert np.array_equal(t.fixed, boundary_vertices(t.cells, (), t.n_vertices))
    t.validate()


@pytest.mark.parametrize("nw, sides", [(1, 6), (10, 24)])
def test_make_wound(nw, sides):
    t = vmjax.make_wound(vmjax.hexagonal_tissue(), nw)
    assert t.n_cells == 225 - nw
    assert t.n_wound_cells == nw
    assert len(t.wound) == sides
    assert t.wound_area() == pytest.approx(nw)
    assert not np.any(t.fixed[list(t.wound)])
    # The wound sits at the centre of the tissue.
    c = t.vertices[list(t.wound)].mean(axis=0)
    lo, hi = t.vertices.min(axis=0), t.vertices.max(axis=0)
    assert np.linalg.norm(c - (lo + hi) / 2) < 1.5
    t.validate()


def test_make_wound_errors():
    t = vmjax.hexagonal_tissue(5, 5)
    with pytest.raises(ValueError, match="n_cells"):
        vmjax.make_wound(t, 0)
    with pytest.raises(ValueError, match="already has a wound"):
        vmjax.make_wound(vmjax.make_wound(t, 1), 1)
    with pytest.raises(ValueError, match="boundary"):
        vmjax.make_wound(vmjax.hexagonal_tissue(3, 3), 5)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_voronoi_tissue(seed):
    t = vmjax.voronoi_tissue(100, seed)
    assert t.n_cells == 100
    assert t.cell_areas().mean() == pytest.approx(1.0, rel=1e-9)
    assert np.allclose(t.A0, 1.0)
    # 3-valent interior vertices.
    count = np.zeros(t.n_vertices, int)
    for c in t.cells:
        count[list(c)] += 1
    assert np.all(count[~t.fixed] == 3)
    t.validate()
    own = vmjax.voronoi_tissue(100, seed, preferred_area="own")
    assert np.allclose(own.A0, own.cell_areas())
    # Same seed, same network.
    again = vmjax.voronoi_tissue(100, seed)
    assert np.array_equal(again.vertices, t.vertices)


def test_voronoi_lloyd_makes_cells_rounder():
    raw = vmjax.voronoi_tissue(100, 3, lloyd_iterations=0)
    relaxed = vmjax.voronoi_tissue(100, 3, lloyd_iterations=10)
    assert relaxed.cell_areas().std() < raw.cell_areas().std()


def test_dict_and_file_round_trip(tmp_path):
    t = vmjax.make_wound(vmjax.voronoi_tissue(64, 5), 2)
    d = t.to_dict()
    assert set(d) >= {"vertices", "cells", "wound", "fixed", "A0"}
    t2 = Tissue.from_dict(d)
    assert np.array_equal(t2.vertices, t.vertices) and t2.cells == t.cells
    assert t2.wound == t.wound and np.array_equal(t2.fixed, t.fixed)
    p = tmp_path / "net.json"
    t.save(p)
    t3 = vmjax.load_tissue(p)
    assert t3.cells == t.cells and np.allclose(t3.vertices, t.vertices)
    assert t3.n_wound_cells == 2


def _tri_square():
    # Two CCW triangles sharing an edge.
    return {"vertices": [[0, 0], [1, 0], [1, 1], [0, 1]], "cells": [[0, 1, 2], [0, 2, 3]]}


@pytest.mark.parametrize(
    "mutate, message",
    [
        (lambda d: d.update(cells=[[0, 1, 7], [0, 2, 3]]), "refers to vertex 7"),
        (lambda d: d.update(cells=[[0, 2, 1], [0, 2, 3]]), "clockwise"),
        (lambda d: d.update(cells=[[0, 1], [0, 2, 3]]), ">= 3"),
        (lambda d: d.update(cells=[[0, 1, 2], [0, 1, 2]]), "same direction"),
        (lambda d: d.update(vertices=[[0, 0], [1, 0], [1, float("nan")], [0, 1]]), "NaN"),
        (lambda d: d.update(cells="abc"), "cells"),
        (lambda d: d.pop("vertices"), "vertices"),
        (lambda d: d.update(fixed=[True]), "fixed"),
        (lambda d: d.update(A0=[1.0, -1.0]), "A0"),
        (lambda d: d.update(cells=[[0, 1.5, 2], [0, 2, 3]]), "integer"),
        (lambda d: d.update(n_wound_cells=float("inf")), "n_wound_cells"),
        (lambda d: d.update(n_wound_cells=True), "n_wound_cells"),
        (lambda d: d.update(n_wound_cells=10**40), "n_wound_cells"),
    ],
)
def test_malformed_networks_rejected(mutate, message):
    d = _tri_square()
    Tissue.from_dict(d)  # the unmodified network is fine
    mutate(d)
    with pytest.raises(MalformedNetworkError, match=message):
        Tissue.from_dict(d)


def test_self_intersecting_rejected():
    d = {
        "vertices": [[0, 0], [2, 0], [2, 2], [1, -1], [0, 2]],
        "cells": [[0, 1, 2, 3, 4]],
    }
    with pytest.raises(MalformedNetworkError, match="self-intersecting|clockwise"):
        Tissue.from_dict(d)


def test_non_manifold_edge_rejected():
    # Three triangles on one edge (0, 1).
    d = {
        "vertices": [[0, 0], [1, 0], [0.5, 1], [0.5, -1], [0.5, 2]],
        "cells": [[0, 1, 2], [1, 0, 3], [0, 1, 4]],
    }
    with pytest.raises(MalformedNetworkError):
        Tissue.from_dict(d)


def test_load_tissue_errors(tmp_path):
    with pytest.raises(OSError):
        vmjax.load_tissue(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(MalformedNetworkError, match="not a JSON"):
        vmjax.load_tissue(bad)
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(MalformedNetworkError, match="unknown format"):
        vmjax.load_tissue(other)
    newer = tmp_path / "newer.json"
    newer.write_text(json.dumps({"format": "vmjax-tissue", "version": 2, **_tri_square()}))
    with pytest.raises(MalformedNetworkError, match="format version 2, but this vmjax reads"):
        vmjax.load_tissue(newer)
    # Errors that the tissue, not the file, is the caller's to fix: arguments.
    with pytest.raises(vmjax.ArgumentError, match="min_edge"):
        vmjax.voronoi_tissue(16, min_edge=-1.0)
    with pytest.raises(vmjax.ArgumentError, match="min_edge"):
        vmjax.voronoi_tissue(16, min_edge=0.9)


def test_fixed_ring_has_no_box(tmp_path):
    """Tissues with a fixed outer ring are unchanged by periodic boxes: `box` is None, their
    files carry no box, and files without one load as fixed-ring tissues."""
    t = vmjax.make_wound(vmjax.hexagonal_tissue(5, 5), 1)
    assert t.box is None and not t.is_periodic
    assert t.to_dict()["box"] is None
    p = tmp_path / "ring.json"
    t.save(p)
    raw = json.loads(p.read_text())
    assert "box" not in raw
    assert vmjax.load_tissue(p).box is None
    raw["box"] = None  # an explicit null is the fixed ring too
    p.write_text(json.dumps(raw))
    assert vmjax.load_tissue(p).box is None
    # Outlines are the vertices themselves, offsets zero.
    np.testing.assert_array_equal(t.outline(t.cells[0]), t.vertices[list(t.cells[0])])
    np.testing.assert_array_equal(t.offsets(t.wound), 0)
    with pytest.raises(MalformedNetworkError, match="box must be"):
        Tissue.from_dict({**_tri_square(), "box": [0.0, 1.0]})
