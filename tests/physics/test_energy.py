import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference, numpy_energy, perturbed

import vmjax
from vmjax._util import safe_norm
from vmjax.physics import energy_xy


@pytest.fixture(scope="module")
def wounded():
    return perturbed(vmjax.make_wound(vmjax.hexagonal_tissue(6, 6), 1), 0.05, seed=1)


def test_energy_matches_numpy(wounded):
    rng = np.random.default_rng(0)
    A0 = rng.uniform(0.8, 1.2, wounded.n_cells)
    t = vmjax.Tissue.create(wounded.vertices, wounded.cells, wounded.wound, wounded.fixed, A0)
    for g, p0, lw in [(1.429, 3.3, 0.0), (1.0, 3.8, 0.7), (0.2, 2.9, 3.0)]:
        e = float(vmjax.energy(t.vertices, t, vmjax.Params(g, p0, lw)))
        assert e == pytest.approx(numpy_energy(t.vertices, t, g, p0, lw), rel=1e-12)


def test_per_cell_parameters(wounded):
    rng = np.random.default_rng(1)
    n = wounded.n_cells
    g, p0, k = rng.uniform(0.5, 2, n), rng.uniform(3, 4, n), rng.uniform(0.5, 2, n)
    e = float(vmjax.energy(wounded.vertices, wounded, vmjax.Params(g, p0, 0.3, k)))
    assert e == pytest.approx(numpy_energy(wounded.vertices, wounded, g, p0, 0.3, k), rel=1e-12)


def test_grad_matches_finite_differences(wounded):
    params = vmjax.Params(1.429, 3.5, 0.4)
    topo = vmjax.tissue_topology(wounded)
    f = jax.jit(lambda x: vmjax.energy(x, topo, params))
    g = np.asarray(jax.grad(f)(jnp.asarray(wounded.vertices)))
    fd = central_difference(lambda x: f(jnp.asarray(x)), wounded.vertices, eps=1e-6)
    assert np.allclose(g, fd, rtol=1e-6, atol=1e-8)
    forces = np.asarray(vmjax.forces(wounded.vertices, wounded, params))
    assert np.allclose(forces, -g * (~wounded.fixed)[:, None], atol=1e-14)
    assert np.all(forces[wounded.fixed] == 0)


def test_grad_wrt_parameters(wounded):
    topo = vmjax.tissue_topology(wounded)
    x = jnp.asarray(wounded.vertices)

    def f(theta):
        return vmjax.energy(x, topo, vmjax.Params(theta[0], theta[1], theta[2]))

    theta = np.array([1.3, 3.4, 0.6])
    assert np.allclose(jax.grad(f)(jnp.asarray(theta)), central_difference(f, theta), rtol=1e-7)


def test_eager_equals_jit(wounded):
    params = vmjax.Params(1.429, 3.6, 0.2)
    topo = vmjax.tissue_topology(wounded)
    eager = vmjax.energy(wounded.vertices, topo, params)
    jitted = jax.jit(vmjax.energy)(wounded.vertices, topo, params)
    assert float(eager) == pytest.approx(float(jitted), rel=1e-14)  # XLA fusion reorders sums


def test_translation_rotation_invariance():
    t = perturbed(vmjax.make_wound(vmjax.hexagonal_tissue(5, 5), 1), 0.05, seed=3)
    params = vmjax.Params(1.429, 3.5, 0.5)
    e0 = float(vmjax.energy(t.vertices, t, params))
    th = 0.7
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    for x in (t.vertices + np.array([3.2, -1.7]), t.vertices @ R.T, (t.vertices @ R.T) + 10.0):
        assert float(vmjax.energy(x, t, params)) == pytest.approx(e0, rel=1e-12)
    # And the net force and torque on a network without fixed vertices vanish.
    free = vmjax.Tissue.create(t.vertices, t.cells, t.wound, np.zeros(t.n_vertices, bool), t.A0)
    f = np.asarray(vmjax.forces(free.vertices, free, params))
    assert np.allclose(f.sum(axis=0), 0, atol=1e-10)
    c = free.vertices - free.vertices.mean(axis=0)
    assert abs(np.sum(c[:, 0] * f[:, 1] - c[:, 1] * f[:, 0])) < 1e-10


@pytest.mark.parametrize("p0", [2.5, 3.3, 3.7224, 4.2])
def test_regular_hexagonal_tissue_is_stationary(p0):
    t = vmjax.hexagonal_tissue()
    f = np.asarray(vmjax.forces(t.vertices, t, vmjax.Params(1.429, p0, 0.0)))
    assert np.abs(f).max() < 1e-12


def test_finite_gradient_at_zero_length_edge():
    t = vmjax.make_wound(vmjax.hexagonal_tissue(4, 4), 1)
    x = t.vertices.copy()
    # Collapse one interior edge to zero length.
    topo = vmjax.tissue_topology(t)
    e = np.asarray(topo.edges)
    i = next(i for i, (a, b) in enumerate(e) if not t.fixed[a] and not t.fixed[b])
    x[e[i, 1]] = x[e[i, 0]]
    g = jax.grad(vmjax.energy)(jnp.asarray(x), topo, vmjax.Params(1.429, 3.5, 1.0))
    assert np.all(np.isfinite(np.asarray(g)))
    assert np.all(np.isfinite(np.asarray(jax.grad(lambda d: safe_norm(d))(jnp.zeros(2)))))


def test_energy_vmaps_over_parameters(wounded):
    topo = vmjax.tissue_topology(wounded)
    xy = jnp.asarray(wounded.vertices.T)
    p0s = jnp.linspace(3.0, 4.0, 5)
    batched = jax.vmap(lambda p: energy_xy(xy, topo, vmjax.Params(1.429, p, 0.1)))(p0s)
    loop = [float(energy_xy(xy, topo, vmjax.Params(1.429, p, 0.1))) for p in p0s]
    assert np.allclose(batched, loop, rtol=1e-13)


def test_bad_params():
    with pytest.raises(ValueError, match="gamma"):
        vmjax.Params(gamma=-1.0)
    with pytest.raises(ValueError, match="finite"):
        vmjax.Params(p0=float("nan"))
    with pytest.raises(ValueError, match="k"):
        vmjax.Params(k=0.0)
    p = vmjax.Params.from_purse_string(1.429, 3.5, 0.1)
    assert float(p.lambda_w) == pytest.approx(0.1 + 1.429 * 3.5)
