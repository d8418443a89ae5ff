"""Euler's accuracy watch in `simulate`: `WatchedEuler` steps as Euler and keeps the estimate."""

import diffrax
import jax.numpy as jnp
import numpy as np
import pytest

import vmjax
from vmjax.dynamics import WatchedEuler, vector_field
from vmjax.dynamics._watch import refined, step_error
from vmjax.topology import tissue_topology


@pytest.mark.slow
def test_watched_euler_takes_euler_steps():
    """The same steps as `diffrax.Euler` (to round-off), and the largest local error estimate
    `max_v |h f(y1) - (y1 - y0)| / 2` over them in its state."""
    t = vmjax.make_wound(vmjax.hexagonal_tissue(5, 5), 1)
    topo = tissue_topology(t)
    args = (topo, vmjax.Params(1.429, 3.6, 0.8))
    term = diffrax.ODETerm(vector_field)
    y0 = jnp.asarray(np.asarray(t.vertices).T)
    dt, n = 0.02, 15
    kw = dict(t0=0.0, t1=n * dt, dt0=dt, y0=y0, args=args, saveat=diffrax.SaveAt(steps=True))
    ref = diffrax.diffeqsolve(term, diffrax.Euler(), **kw)
    got = diffrax.diffeqsolve(
        term, WatchedEuler(), **dict(kw, saveat=diffrax.SaveAt(steps=True, solver_state=True))
    )
    np.testing.assert_allclose(got.ys[:n], ref.ys[:n], rtol=1e-13, atol=1e-13)
    ys = np.concatenate([np.asarray(y0)[None], np.asarray(ref.ys[:n])])
    errs = [
        float(step_error(vector_field(0.0, jnp.asarray(ys[k + 1]), args), ys[k + 1], ys[k], dt))
        for k in range(n)
    ]
    assert float(got.solver_state[1]) == pytest.approx(max(errs), rel=1e-10)


def test_refined_options_halve_the_step():
    opts = vmjax.dynamics.RunOptions.create("sweep", dt=0.01)
    half = refined(opts)
    assert half.dt == 0.005 and half.solver is opts.solver and half.l_min == opts.l_min


@pytest.fixture(scope="module")
def fast_wound():
    """A 4-cell hexagonal wound under a large tension: dt = 0.01 is too coarse for it."""
    return vmjax.make_wound(vmjax.hexagonal_tissue(9, 9), 4)


@pytest.mark.slow
def test_simulate_refines_a_coarse_step(fast_wound):
    """`simulate` with Euler at dt = 0.01 starts again with half the step until the watch is
    quiet (dt = 0.0025 here), and gives the run of that step."""
    p = vmjax.Params(1.429, 3.4, 5.5)
    res = vmjax.simulate(fast_wound, p, 1.0, solver="euler", dt=0.01)
    assert res.config["dt"] == 0.0025 and res.status == "ok" and res.outcome == "closed"
    direct = vmjax.simulate(fast_wound, p, 1.0, solver="euler", dt=0.0025)
    assert res.closure_time == pytest.approx(direct.closure_time, rel=1e-12)
    assert int(res.n_t1[-1]) == int(direct.n_t1[-1])


def test_simulate_flags_a_step_it_may_not_refine(fast_wound, monkeypatch):
    """With no refinement left the run keeps its result, and its status says so."""
    from vmjax.dynamics import _simulate

    monkeypatch.setattr(_simulate, "MAX_REFINEMENTS", 0)
    res = vmjax.simulate(fast_wound, vmjax.Params(1.429, 3.4, 5.5), 1.0, solver="euler")
    assert res.config["dt"] == 0.01
    assert res.status != "ok" and "too coarse" in res.status
