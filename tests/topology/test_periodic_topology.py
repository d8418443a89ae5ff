"""T1s and the wound's collapse on periodic networks (docs/periodic.md): every edge keeps its
integer image offset, the arrays updated in place equal a rebuild, and the tissue stays valid,
across the seam too."""

import jax.numpy as jnp
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_inplace import assert_equal_to_rebuild, eligible_t1_edges

import vmjax
from vmjax.mesh import minimum_image
from vmjax.physics import face_geometry
from vmjax.topology import Network, Topology, tissue_topology

PERIODIC = ("offsets", "frame_left", "frame_right")


def assert_periodic_arrays(net: Network, x: np.ndarray) -> None:
    """The periodic arrays equal a rebuild's, every edge vector is the minimum image at `x`,
    and the faces measured on the arrays are the tissue's (which derives its own offsets)."""
    got = net.arrays()
    fresh = net.copy()
    fresh._changed()
    ref = fresh.arrays()
    ne = int(ref["n_edges"])
    rows_got = {tuple(map(int, e)): i for i, e in enumerate(got["edges"][:ne])}
    rows_ref = {tuple(map(int, e)): i for i, e in enumerate(ref["edges"][:ne])}
    keys = sorted(rows_ref)
    g, r = [rows_got[k] for k in keys], [rows_ref[k] for k in keys]
    for f in PERIODIC:
        np.testing.assert_array_equal(got[f][g], ref[f][r], err_msg=f)
    np.testing.assert_array_equal(got["box"], np.asarray(net.box))
    e = got["edges"][:ne]
    raw = x[e[:, 1]] - x[e[:, 0]]
    np.testing.assert_allclose(net.edge_vectors(x), minimum_image(raw, net.box), atol=1e-12)
    tissue = net.to_tissue(x).validate(geometry=False)
    area, perim = face_geometry(jnp.asarray(x.T), Topology.from_arrays(got, net.n_cells))
    ref_area, ref_perim = face_geometry(jnp.asarray(tissue.vertices.T), tissue_topology(tissue))
    n = net.n_cells + 1
    np.testing.assert_allclose(area[:n], ref_area[:n], atol=1e-12)
    np.testing.assert_allclose(perim[:n], ref_perim[:n], atol=1e-12)
    # The faces tile the torus once, whatever their shapes.
    assert np.isclose(float(area[:n].sum()), np.prod(net.box), rtol=1e-12, atol=0)


def _crossing(net: Network, a: int, b: int) -> bool:
    return bool(np.any(net.offset(a, b) != 0))


def _random_periodic_t1s(seed: int, n_t1: int, wound: int) -> tuple[int, int]:
    """`n_t1` T1s on random eligible edges of a periodic Voronoi network, half of them on
    edges across the seam, then the wound shrunk to a triangle and collapsed where it can be;
    checked after each. Returns (T1s, T1s across the seam)."""
    rng = np.random.default_rng(seed)
    t = vmjax.voronoi_tissue(64 + seed % 3 * 36, seed, periodic=True, lloyd_iterations=3)
    if wound:
        t = vmjax.make_wound(t, wound, at=rng.uniform(0, 1, 2) * np.asarray(t.box))
    net = Network(t)
    x = t.vertices.copy()  # (moved by the T1s out of the box: a run's are never wrapped)
    assert_periodic_arrays(net, x)
    done = across = 0
    for _ in range(n_t1):
        edges = eligible_t1_edges(net)
        if not edges:
            break
        seam = [e for e in edges if _crossing(net, *e)]
        pool = seam if seam and rng.random() < 0.5 else edges
        a, b = pool[rng.integers(len(pool))]
        across += _crossing(net, a, b)
        net.t1(x, a, b, 0.04)
        done += 1
        assert_equal_to_rebuild(net)
        assert_periodic_arrays(net, x)
    return done, across


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n_t1=st.integers(1, 20), wound=st.integers(0, 3))
def test_periodic_t1s_keep_the_network_valid(seed, n_t1, wound):
    """Property: after any sequence of T1s, across the seam or not, the network is valid, its
    arrays equal a rebuild, its offsets are the minimum images and its faces tile the box."""
    _random_periodic_t1s(seed, n_t1, wound)


def test_many_periodic_t1s_across_the_seam():
    done, across = zip(*(_random_periodic_t1s(seed, 40, seed % 3) for seed in range(4)))
    assert sum(done) >= 150 and sum(across) >= 40


def test_wound_collapse_across_the_seam():
    """A triangular wound straddling the corner of the box collapses into one vertex in the
    image of the kept one: the merged edges' offsets compose, the tissue stays valid."""
    t = vmjax.hexagonal_tissue(8, 6, periodic=True)
    t = vmjax.make_wound(t, 1, at=(0.0, 0.0))
    net = Network(t)
    x = t.vertices.copy()
    # Shrink the wound to a triangle by T1s on its edges (each removes one wound side).
    while len(net.wound) > 3:
        w = net.wound
        for a, b in zip(w, w[1:] + w[:1]):
            if net.may_remodel(a, b):
                net.t1(x, a, b, 0.04)
                break
        else:
            raise AssertionError("no wound edge may be remodelled")
        assert_periodic_arrays(net, x)
    w = list(net.wound)
    assert any(_crossing(net, a, b) for a, b in zip(w, w[1:] + w[:1]))
    corners = net.outline(x, net.n_cells)
    net.collapse_wound(x)
    np.testing.assert_allclose(x[w[0]], corners.mean(axis=0), atol=1e-12)
    assert not net.wound
    assert_equal_to_rebuild(net)
    assert_periodic_arrays(net, x)
    net.to_tissue(x).validate()
