"""The fixed-step round of a sweep: its hand-written batched forces, its stops, its rounds."""

import jax.numpy as jnp
import numpy as np
import pytest
from helpers import perturbed

import vmjax
from vmjax.sweeps._events import locate_stop
from vmjax.sweeps._kernel import FixedStepConfig, _Batch, _step
from vmjax.sweeps._slots import batch_capacity
from vmjax.topology import TOPOLOGY_FIELDS, Network
from vmjax.topology.internal import pad_to

T_MAX = 4.0


@pytest.fixture(scope="module")
def hex_tissue():
    return vmjax.make_wound(perturbed(vmjax.hexagonal_tissue(9, 9), 0.01, seed=3), 1)


def _members(tissues, caps):
    """Padded topology arrays and positions `(V, 2)` of each tissue at the batch's capacity."""
    out = []
    for t in tissues:
        net = Network(t, capacity=caps)
        arrays = pad_to(net.arrays(), net.n_cells, caps)
        x = np.zeros((caps.vertices, 2))
        x[: t.n_vertices] = np.asarray(t.vertices)
        out.append((arrays, x))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("shared", [True, False])
def test_batched_forces_equal_physics_forces(hex_tissue, shared):
    """The round's forces (`jax.grad` of its batch-last energy; both layouts, padded to a
    batch's capacity) equal `vmjax.forces` (the single-system energy's gradient), member by
    member, with per-member parameters."""
    voronoi = vmjax.make_wound(vmjax.voronoi_tissue(64, 1), 1)
    tissues = [hex_tissue] * 3 if shared else [hex_tissue, voronoi, hex_tissue]
    named = [vmjax.NamedTissue(f"t{i}", t) for i, t in enumerate(tissues)]
    caps = batch_capacity(named)
    members = _members(tissues, caps)
    par = [(1.429, 3.5, 0.2, 1.0), (1.0, 3.8, 0.6, 0.7), (2.0, 3.2, 0.0, 1.3)]
    n_b = len(tissues)
    if shared:
        topo = {k: jnp.asarray(members[0][0][k]) for k in TOPOLOGY_FIELDS}
    else:
        topo = {k: jnp.asarray(np.stack([m[0][k] for m in members])) for k in TOPOLOGY_FIELDS}
    cfg = FixedStepConfig(
        steps=1,
        measure="area",
        use_t1=True,
        watch_folds=True,
        n_cells=caps.cells,
        n_vertices=caps.vertices,
        shared=shared,
    )
    y = jnp.asarray(np.stack([m[1] for m in members], axis=2))  # (V, 2, B)
    bt = _Batch(cfg, topo, n_b)
    p = jnp.asarray(np.array(par).T)
    levels = (jnp.full(n_b, -jnp.inf), jnp.full(n_b, jnp.inf), jnp.ones(n_b), -jnp.inf)
    forces, signs, _ = _step(bt, y, jnp.zeros(n_b), tuple(p), levels, 0.03)
    for b, (t, (g, p0, lam, k)) in enumerate(zip(tissues, par)):
        ref = vmjax.forces(t.vertices, t, vmjax.Params(g, p0, lam, k))
        got = np.asarray(forces[: t.n_vertices, :, b])
        np.testing.assert_allclose(got, np.asarray(ref), rtol=1e-10, atol=1e-12)
        assert np.all(np.asarray(forces[t.n_vertices :, :, b]) == 0)  # padding does not move
    assert np.all(np.isfinite(np.asarray(signs[2])))  # the fold watch sees every member


@pytest.mark.slow
def test_round_boundaries_are_invisible(hex_tissue):
    """The step controller's state is carried from round to round: whatever the rounds'
    length and the batch, every member takes the same steps (the same step counts; values
    equal to round-off, since the layout of a round's batch orders its sums)."""
    grid = dict(p0=[3.5, 3.7], lambda_w=[0.05, 0.3, 0.6], t1=[True, False])
    a = vmjax.sweep(hex_tissue, grid, T_MAX, steps_per_round=7, slots=3)
    b = vmjax.sweep(hex_tissue, grid, T_MAX, steps_per_round=200, slots=8)
    for c in ("outcome", "n_steps", "n_t1", "status"):
        assert list(a.table[c]) == list(b.table[c]), c
    for c in ("closure_time", "t_final", "area_final", "perimeter_final"):
        np.testing.assert_allclose(a.table[c], b.table[c], rtol=1e-12, err_msg=c)
    np.testing.assert_allclose(a.area, b.area, rtol=1e-12)
    assert a.timing["rounds"] > b.timing["rounds"] > 0


@pytest.mark.slow
def test_perimeter_measure_equals_simulate(hex_tissue):
    """With `measure="perimeter"` (the stop located by bisection, not a quadratic root) the
    rows still equal `simulate`'s."""
    grid = dict(p0=[3.5, 3.7], lambda_w=[0.05, 0.6])
    res = vmjax.sweep(hex_tissue, grid, T_MAX, measure="perimeter")
    for row in res.rows():
        ref = vmjax.simulate(
            hex_tissue,
            vmjax.Params(row["gamma"], row["p0"], row["lambda_w"]),
            T_MAX,
            solver="euler",
            measure="perimeter",
        )
        assert row["outcome"] == ref.outcome
        assert row["t_final"] == pytest.approx(ref.t_final, rel=1e-6)
        if ref.closure_time is not None:
            assert row["closure_time"] == pytest.approx(ref.closure_time, rel=1e-6)


def test_stop_is_the_exact_crossing(hex_tissue):
    """`locate_stop` puts a member on its condition's zero: an edge shrinking through
    `l_min` along a step stops at `l_min` (to round-off), recognised as a T1."""
    net = Network(hex_tissue)
    arrays = net.arrays()
    ne = int(arrays["n_edges"])
    e = arrays["edges"][:ne]
    k = int(np.flatnonzero(arrays["t1_ok"][:ne])[0])
    x_a = np.array(hex_tissue.vertices, dtype=np.float64)
    a, b = e[k]
    length = np.linalg.norm(x_a[b] - x_a[a])
    x_b = x_a.copy()
    # Move the edge's end towards its start: the length crosses l_min = length / 2 at s = 0.6.
    l_min = 0.5 * length
    x_b[b] = x_a[a] + (x_a[b] - x_a[a]) * (1.0 - 0.5 / 0.6)
    m0 = hex_tissue.wound_area()
    levels = (m0 / 64, 2 * m0, m0, -np.inf)
    stop = locate_stop(net, x_a, x_b, 1.0, 1.01, levels, l_min, "area", True, True, np.float64)
    assert stop.t == pytest.approx(1.006, rel=1e-12)
    assert np.linalg.norm(stop.x[b] - stop.x[a]) == pytest.approx(l_min, rel=1e-12)
    assert list(stop.mask) == [True, False, False, False]
