"""The in-place updates of a network's padded arrays (T1s, new star points) equal a rebuild."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import vmjax
from vmjax.topology import Network
from vmjax.topology.internal import kernel_weights

#: The per-edge fields of the padded arrays (compared edge by edge: a rebuild orders the edges
#: by their ends, the in-place update keeps each edge's row).
EDGE_FIELDS = ("left", "right", "t1_ok", "star_left", "star_right", "watch_left", "watch_right")


def eligible_t1_edges(net) -> list[tuple[int, int]]:
    """The edges `(a, b)` of `net` that may undergo a T1 now (the wound's collapse left out)."""
    arr = net.arrays()
    ok = np.flatnonzero(arr["t1_ok"][: int(arr["n_edges"])])
    edges = [tuple(map(int, arr["edges"][i])) for i in ok]
    return [e for e in edges if not net.is_wound_collapse(*e)]


def assert_equal_to_rebuild(net: Network) -> None:
    """`net`'s arrays equal those `allocate` builds from its face lists and star points."""
    got = net.arrays()
    fresh = net.copy()
    fresh._changed()  # a rebuild from the face lists
    ref = fresh.arrays()
    ne = int(ref["n_edges"])
    assert int(got["n_edges"]) == ne
    rows_got = {tuple(map(int, e)): i for i, e in enumerate(got["edges"][:ne])}
    rows_ref = {tuple(map(int, e)): i for i, e in enumerate(ref["edges"][:ne])}
    assert rows_got.keys() == rows_ref.keys()
    keys = sorted(rows_ref)
    g, r = [rows_got[k] for k in keys], [rows_ref[k] for k in keys]
    for f in EDGE_FIELDS:
        np.testing.assert_array_equal(got[f][g], ref[f][r], err_msg=f)
        np.testing.assert_array_equal(got[f][ne:], ref[f][ne:], err_msg=f)  # padding
    np.testing.assert_array_equal(got["edges"][ne:], ref["edges"][ne:])
    for f in ("inv_A0", "inv_sqrt_A0", "wound_scale", "mobile", "wound"):
        np.testing.assert_array_equal(got[f], ref[f], err_msg=f)


def _random_t1s(seed: int, n_t1: int, wound: int, with_stars: bool) -> int:
    """`n_t1` T1s on random eligible edges of a Voronoi network (and, with `with_stars`, new
    star points on random faces between them), each checked against a rebuild and
    `Tissue.validate`'s combinatorial invariants. Returns the number of T1s performed."""
    rng = np.random.default_rng(seed)
    t = vmjax.voronoi_tissue(49 + seed % 3 * 40, seed, lloyd_iterations=3)
    if wound:
        t = vmjax.make_wound(t, wound)
    net = Network(t)
    x = np.array(t.vertices, dtype=np.float64)
    before = net.arrays()
    kept = {k: v.copy() for k, v in before.items()}
    done = 0
    for _ in range(n_t1):
        edges = eligible_t1_edges(net)
        if not edges:
            break
        a, b = edges[rng.integers(len(edges))]
        net.t1(x, a, b, 0.04)
        done += 1
        net.to_tissue(x).validate(geometry=False)
        assert_equal_to_rebuild(net)
        if with_stars and rng.random() < 0.3:  # a star point of its own for a random face
            f = int(rng.integers(net.n_cells + 1))
            face = net.faces[f]
            if len(face) >= 3:
                w = rng.dirichlet(np.ones(len(face)))
                net.star[f] = (tuple(face), w)
                net._refresh_faces([f])
                assert_equal_to_rebuild(net)
    # Arrays handed out before the updates are left as they were.
    for k, v in kept.items():
        np.testing.assert_array_equal(before[k], v, err_msg=k)
    return done


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n_t1=st.integers(1, 25), wound=st.integers(0, 3))
def test_t1_updates_equal_a_rebuild(seed, n_t1, wound):
    """Property: after any sequence of T1s (and new star points) the arrays updated in place
    equal a rebuild from the face lists, and the network stays valid."""
    _random_t1s(seed, n_t1, wound, with_stars=True)


@pytest.mark.slow
def test_ten_thousand_t1s_equal_a_rebuild():
    """The same, for more than 10^4 T1s in all."""
    total = sum(_random_t1s(seed, 300, seed % 4, with_stars=seed % 2 == 0) for seed in range(40))
    assert total >= 10_000


def test_fold_check_updates_star_points_in_place():
    """A face given a star point by the fold watch has it in the arrays, as a rebuild would."""
    t = vmjax.make_wound(vmjax.voronoi_tissue(64, 1), 1)
    net = Network(t)
    x = np.array(t.vertices, dtype=np.float64)
    # Move one vertex of a cell past the middle of its face: a reflex corner, with the vertex
    # average outside the face's kernel (its star margin negative) but a kernel all the same.
    f = 0
    face = net.faces[f]
    xy = x[face]
    x[face[0]] = xy[0] + 1.25 * (xy.mean(axis=0) - xy[0])
    problems, changed = net.fold_check(x)
    assert changed and not problems and f in net.star
    assert_equal_to_rebuild(net)
    w = kernel_weights(x[net.faces[f]])
    np.testing.assert_allclose(net.star[f][1], w)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(3, 12))
def test_kernel_centre_solves_the_linear_programme(seed, n):
    """`kernel_centre` (every vertex of the programme solved exactly) finds the optimum that
    an LP solver (HiGHS) finds: the Chebyshev centre of a star-shaped polygon's kernel."""
    from scipy.optimize import linprog

    from vmjax.mesh.internal import polygon_area
    from vmjax.topology.internal import kernel_centre

    rng = np.random.default_rng(seed)
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    xy = np.stack([np.cos(ang), np.sin(ang)], 1) * rng.uniform(0.3, 1.0, (n, 1))
    xy += rng.normal(size=2) * 5
    d = np.roll(xy, -1, axis=0) - xy
    length = np.linalg.norm(d, axis=1)
    scale = np.sqrt(abs(polygon_area(xy)))
    res = linprog(
        [0, 0, -1],
        A_ub=np.column_stack([d[:, 1], -d[:, 0], length]),
        b_ub=d[:, 1] * xy[:, 0] - d[:, 0] * xy[:, 1],
        bounds=[(None, None), (None, None), (None, scale)],
        method="highs",
    )
    p, t, found = kernel_centre(xy, np.roll(xy, -1, axis=0), np.ones(n, dtype=bool))
    assert res.status == 0 and found
    assert t == pytest.approx(res.x[2], abs=1e-9 * scale)
    w = kernel_weights(xy)
    if w is not None:  # the centre as the least-norm weights of the vertices
        assert w.sum() == pytest.approx(1.0, abs=1e-12)
        np.testing.assert_allclose(w @ xy, p, atol=1e-10)
