"""T1 transitions and the wound's collapse on the host network."""

import numpy as np
import pytest
from helpers import perturbed
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import vmjax
from vmjax.topology import Network, TopologyError
from vmjax.topology.internal import edge_table


def _eligible_edges(net):
    arr = net.arrays()
    ne = int(arr["n_edges"])
    return [tuple(map(int, e)) for e, ok in zip(arr["edges"][:ne], arr["t1_ok"][:ne]) if ok]


def test_t1_on_hexagons():
    t = vmjax.hexagonal_tissue(5, 5)
    net = Network(t)
    x = t.vertices.copy()
    a, b = _eligible_edges(net)[0]
    table = edge_table(net.faces)
    f1, f2 = table[(a, b)]
    sides_before = [len(f) for f in net.faces]
    u, v = net.t1(x, a, b, 0.1)
    # The new edge is perpendicular to the old, centred at its midpoint, of length l_new.
    old = t.vertices[b] - t.vertices[a]
    new = x[v] - x[u]
    assert np.linalg.norm(new) == pytest.approx(0.1)
    assert abs(np.dot(old, new)) < 1e-12
    assert np.allclose((x[u] + x[v]) / 2, (t.vertices[a] + t.vertices[b]) / 2)
    sides_after = [len(f) for f in net.faces]
    assert sides_after[f1] == sides_before[f1] - 1 and sides_after[f2] == sides_before[f2] - 1
    assert sum(sides_after) == sum(sides_before)
    gained = [k for k in range(len(sides_after)) if sides_after[k] == sides_before[k] + 1]
    assert len(gained) == 2
    net.to_tissue(x).validate()
    # The two cells that shared the old edge no longer do; the two at its ends now do.
    table = edge_table(net.faces)
    assert sorted(table[(min(u, v), max(u, v))]) == sorted(gained)


def test_t1_refuses_boundary_and_triangles():
    t = vmjax.hexagonal_tissue(3, 3)
    net = Network(t)
    e = next((a, b) for a, b in edge_table(net.faces) if t.fixed[a] and t.fixed[b])
    with pytest.raises(TopologyError):
        net.t1(t.vertices.copy(), *e, 0.05)


def _shrink(x, a, b, length):
    m = 0.5 * (x[a] + x[b])
    d = (x[b] - x[a]) / np.linalg.norm(x[b] - x[a])
    x[a], x[b] = m - 0.5 * length * d, m + 0.5 * length * d


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10_000),
    n_t1=st.integers(1, 12),
    wound=st.integers(0, 3),
    noise=st.floats(0.0, 0.05),
)
def test_every_t1_keeps_network_valid(seed, n_t1, wound, noise):
    """Property: on random Voronoi networks, any sequence of T1s on short eligible edges (as
    the simulator performs them) keeps every invariant of `validate()`."""
    rng = np.random.default_rng(seed)
    t = vmjax.voronoi_tissue(49, seed, lloyd_iterations=3)
    if wound:
        t = vmjax.make_wound(t, wound)
    t = perturbed(t, noise, seed)
    assume(_is_valid(t))  # large noise can fold a small cell before any T1
    net = Network(t)
    x = t.vertices.copy()
    n_sides0 = sum(len(f) for f in net.faces)
    for _ in range(n_t1):
        edges = _eligible_edges(net)
        if not edges:
            break
        a, b = edges[rng.integers(len(edges))]
        if net.is_wound_collapse(a, b):
            break
        saved = x.copy()
        _shrink(x, a, b, 0.02)
        if not _is_valid(net.to_tissue(x)):  # shrinking a long edge folded a neighbour
            x[:] = saved
            continue
        net.t1(x, a, b, 0.04)
        tis = net.to_tissue(x)
        tis.validate()
        # Total number of half-edges (sum of sides) is invariant under T1.
        assert sum(len(f) for f in net.faces) == n_sides0
        assert tis.cell_areas().sum() + tis.wound_area() == pytest.approx(
            t.cell_areas().sum() + t.wound_area(), rel=1e-12
        )


def _is_valid(tissue):
    try:
        tissue.validate()
    except vmjax.MalformedNetworkError:
        return False
    return True


def test_t1_follows_the_one_eligibility_rule():
    """`Network.t1` does exactly what the mask the events watch allows: it refuses every edge
    that `t1_eligible` rules out and performs every other (on a fresh copy each time)."""
    for seed in range(3):
        t = vmjax.make_wound(vmjax.voronoi_tissue(64, seed), 1 + seed % 3)
        net = Network(t)
        arr = net.arrays()
        ne = int(arr["n_edges"])
        n_ok = 0
        for (a, b), ok in zip(arr["edges"][:ne], arr["t1_ok"][:ne]):
            a, b = int(a), int(b)
            trial = net.copy()
            if ok and not trial.is_wound_collapse(a, b):
                trial.t1(t.vertices.copy(), a, b, 0.05)
                trial.to_tissue(t.vertices).validate(geometry=False)
                n_ok += 1
            elif not ok:
                with pytest.raises(TopologyError):
                    trial.t1(t.vertices.copy(), a, b, 0.05)
        assert n_ok > 0


def test_wound_collapse():
    t = vmjax.make_wound(vmjax.hexagonal_tissue(7, 7), 1)
    net = Network(t)
    x = t.vertices.copy()
    w = list(net.wound)
    # Three T1s on alternate wound edges turn the hexagonal wound into a triangle.
    for i in (0, 2, 4):
        a, b = w[i], w[(i + 1) % 6]
        _shrink(x, a, b, 0.02)
        net.t1(x, a, b, 0.04)
        net.to_tissue(x).validate()
    assert len(net.wound) == 3
    total = net.to_tissue(x).cell_areas().sum() + net.to_tissue(x).wound_area()
    tri = list(net.wound)
    assert net.is_wound_collapse(tri[0], tri[1])
    keep, r1, r2 = net.collapse_wound(x)
    tis = net.to_tissue(x)
    assert not tis.has_wound
    tis.validate()
    assert np.allclose(x[keep], x[r1]) and np.allclose(x[keep], x[r2])
    assert tis.cell_areas().sum() == pytest.approx(total, abs=0.05)
