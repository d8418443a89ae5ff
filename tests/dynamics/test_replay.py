"""Differentiability: jax.grad through `vmjax.replay` of a run's recorded T1 schedule."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import perturbed

import vmjax

TIGHT = dict(rtol=1e-8, atol=1e-10)


def _loss_fn(result, ts):
    def loss(theta, vertices=None):
        p = vmjax.Params(theta[0], theta[1], theta[2])
        out = vmjax.replay(result, p, vertices=vertices, ts=ts)
        return jnp.sum(out.wound_area) + 0.3 * jnp.sum(out.wound_perimeter)

    return loss


def _fd(f, x, eps):
    x = np.asarray(x, dtype=np.float64)
    g = np.zeros_like(x)
    for i in range(x.size):
        e = np.zeros_like(x)
        e.flat[i] = eps
        g.flat[i] = (float(f(jnp.asarray(x + e))) - float(f(jnp.asarray(x - e)))) / (2 * eps)
    return g


@pytest.mark.slow
def test_replay_reproduces_simulate():
    t = vmjax.make_wound(vmjax.voronoi_tissue(64, 2), 1)
    p = vmjax.Params(1.429, 3.7, 0.5)
    r = vmjax.simulate(t, p, 3.0, save_every=0.25)
    assert r.n_t1[-1] >= 1
    rr = vmjax.replay(r, p)
    # simulate's segments end at interpolated event times, replay steps straight to them: the
    # two agree to the solver's tolerance (rtol 1e-4 here), and much better with a tight one.
    assert np.allclose(rr.wound_area, r.wound_area, rtol=1e-4, atol=1e-6)
    assert np.allclose(rr.wound_perimeter, r.wound_perimeter, rtol=1e-4)
    assert np.allclose(rr.vertices, r.final.vertices, atol=1e-3)
    r = vmjax.simulate(t, p, 3.0, save_every=0.25, rtol=1e-9, atol=1e-11)
    rr = vmjax.replay(r, p)
    assert np.allclose(rr.wound_area, r.wound_area, rtol=1e-7, atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["no_t1", "with_t1"])
def test_grad_matches_finite_differences(case):
    if case == "no_t1":
        t = perturbed(vmjax.make_wound(vmjax.hexagonal_tissue(6, 6), 1), 0.02)
        theta = np.array([1.429, 3.5, 0.5])
        r = vmjax.simulate(t, vmjax.Params(*theta), 2.0, t1=False, **TIGHT)
    else:
        t = vmjax.make_wound(vmjax.voronoi_tissue(64, 2), 1)
        theta = np.array([1.429, 3.7, 0.5])
        r = vmjax.simulate(t, vmjax.Params(*theta), 2.5, **TIGHT)
        assert r.n_t1[-1] >= 1, "this case is meant to contain T1s"
    ts = jnp.array([0.5, 1.0, 2.0])
    loss = _loss_fn(r, ts)
    g = np.asarray(jax.grad(loss)(jnp.asarray(theta)))
    fd = _fd(loss, theta, 1e-5)
    assert np.allclose(g, fd, rtol=1e-5, atol=1e-7), (g, fd)


@pytest.mark.slow
def test_grad_wrt_initial_vertices():
    t = perturbed(vmjax.make_wound(vmjax.hexagonal_tissue(5, 5), 1), 0.02)
    theta = jnp.array([1.429, 3.5, 0.8])
    r = vmjax.simulate(t, vmjax.Params(*theta), 1.0, t1=False, **TIGHT)
    loss = _loss_fn(r, jnp.array([1.0]))
    x0 = jnp.asarray(t.vertices)
    g = np.asarray(jax.grad(lambda x: loss(theta, x))(x0))
    mobile = np.flatnonzero(~t.fixed)
    rng = np.random.default_rng(0)
    # Fixed vertices do not move but shape their cells, so they have gradients too.
    picks = list(rng.choice(mobile, 3, replace=False)) + [int(np.flatnonzero(t.fixed)[5])]
    for i in picks:
        for k in range(2):
            e = np.zeros_like(t.vertices)
            e[i, k] = 1e-5
            fd = (float(loss(theta, x0 + e)) - float(loss(theta, x0 - e))) / 2e-5
            # FD noise floor: solver error (~rtol) over the step (1e-5) gives ~1e-4 relative.
            assert g[i, k] == pytest.approx(fd, rel=1e-4, abs=1e-7)
