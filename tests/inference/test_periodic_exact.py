"""Exact derivatives of a periodic run (`vmjax.inference.exact_replay`, docs/periodic.md)
against central differences of `vmjax.simulate` re-run: a wound across the seam of the box
with T1s (some across it) before its closure; `sensitivity` and `fit` built on them."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import vmjax
from vmjax.inference import FitData, exact_replay, record

# As in tests/inference/test_exact.py: tight tolerances, a step of 1e-4 (the differences carry
# the event times' ~1e-10 over the step) and an absolute floor of 1e-6.
TIGHT = dict(rtol=1e-10, atol=1e-12)
H = 1e-4
ATOL = 1e-6
T_MAX = 3.0
TS = np.array([0.3, 0.9, 1.5, 2.0, 2.3])  # closure at 2.46, T1s at 0.017, 0.53, 1.96, 2.31, 2.33


def _wound():
    return vmjax.make_wound(vmjax.voronoi_tissue(64, 1, periodic=True), 1, at=(0.0, 0.0))


def _ops(result):
    return [op for seg in result.schedule for op in seg.ops]


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["forward", "reverse"])
def test_periodic_derivatives_match_differences_of_simulate(mode):
    """Area samples, closure time and T1 times w.r.t. (gamma, p0, lambda_W) and one initial
    coordinate of a wound vertex on the seam (about 20 s each: the compilation of the exact
    replay)."""
    tissue = _wound()
    assert np.all(np.any(tissue.offsets(tissue.wound) != 0, axis=0))
    theta = np.array([1.0, 3.6, 0.6])
    result = vmjax.simulate(tissue, vmjax.Params(*theta), T_MAX, **TIGHT)
    assert result.outcome == "closed" and result.status == "ok"
    t1s = [v for t, kind, v in result.t1_events if kind == "t1" and t > 0]
    assert len(t1s) == 5
    box = np.asarray(tissue.box)
    ends = [result.final.vertices[b] - result.final.vertices[a] for a, b in t1s]
    assert any(np.any(np.abs(d) > 0.5 * box) for d in ends)  # T1 edges across the seam
    rec = record(result)
    real = np.arange(rec.capacity) < int(rec.n_rows)
    rows = np.flatnonzero(real & (np.asarray(rec.op) == 1) & (np.asarray(rec.t_end) > 0))
    w = tissue.wound
    direction = np.zeros_like(tissue.vertices)
    direction[w[0], 0] = 1.0

    def replayed(z):
        verts = jnp.asarray(tissue.vertices) + z[3] * jnp.asarray(direction)
        o = exact_replay(
            rec, vmjax.Params(z[0], z[1], z[2]), jnp.asarray(TS), vertices=verts, mode=mode
        )
        out = jnp.concatenate([o.wound_area, o.closure_time[None], o.event_times[rows]])
        return out, o.valid

    def sampled(th, x):
        r = vmjax.simulate(tissue.with_vertices(x), vmjax.Params(*th), T_MAX, save_ts=TS, **TIGHT)
        assert r.outcome == result.outcome and _ops(r) == _ops(result), "schedule changed"
        times = [t for t, kind, _ in r.t1_events if kind == "t1" and t > 0]
        return np.concatenate([r.wound_area[: len(TS)], [r.closure_time], times])

    z0 = jnp.concatenate([jnp.asarray(theta), jnp.zeros(1)])
    values, valid = replayed(z0)
    assert bool(valid)
    np.testing.assert_allclose(values, sampled(theta, tissue.vertices), rtol=0, atol=1e-9)
    jac = jax.jacfwd if mode == "forward" else jax.jacrev
    J, valid = jac(replayed, has_aux=True)(z0)
    assert bool(valid)
    cols = []
    for i in range(3):
        e = np.zeros(3)
        e[i] = H
        up, down = sampled(theta + e, tissue.vertices), sampled(theta - e, tissue.vertices)
        cols.append((up - down) / (2 * H))
    x0 = tissue.vertices
    up, down = sampled(theta, x0 + H * direction), sampled(theta, x0 - H * direction)
    cols.append((up - down) / (2 * H))
    np.testing.assert_allclose(np.asarray(J), np.stack(cols, axis=1), rtol=1e-4, atol=ATOL)


@pytest.mark.slow
def test_periodic_sensitivity_matches_differences_of_simulate():
    """`vmjax.sensitivity` of the periodic run, with its own check against `simulate`."""
    s = vmjax.sensitivity(
        _wound(), vmjax.Params(1.0, 3.6, 0.6), T_MAX, ts=np.linspace(0, 2.2, 12), fd_check=True
    )
    assert s.outcome == "closed" and s.valid
    assert s.fd["max_relative_error"] < 1e-4
    assert s.closure_gradient["lambda_w"] < 0 < s.closure_gradient["gamma"]


@pytest.mark.slow
def test_periodic_fit_recovers_known_parameters():
    """`vmjax.fit` of a periodic run's perimeter (0.1% noise, sampled exactly: no interpolation
    of the save grid) recovers p0 and lambda_W within two standard errors from a start 10-15%
    off (measured: 0.1 of a standard error), re-recording as the schedule moves."""
    tissue, truth = _wound(), dict(p0=3.6, lambda_w=0.6)
    params = vmjax.Params(1.0, truth["p0"], truth["lambda_w"])
    tight = dict(rtol=1e-8, atol=1e-10)
    closure = vmjax.simulate(tissue, params, T_MAX, **tight).closure_time
    t = np.linspace(0, 0.95 * closure, 30)
    run = vmjax.simulate(tissue, params, T_MAX, save_ts=t, **tight)
    rng = np.random.default_rng(0)
    y = run.wound_perimeter[: t.size] * (1 + 0.001 * rng.standard_normal(t.size))
    res = vmjax.fit(FitData.from_arrays(t, perimeter=y), tissue, fit=("p0", "lambda_w"),
                    fixed=dict(gamma=1.0), start=dict(p0=3.3, lambda_w=0.7))  # fmt: skip
    assert res.status == "ok" and not res.identifiability.degenerate
    for name, value in truth.items():
        assert abs(res.estimates[name] - value) < 2 * res.stderr[name], (name, res.summary())
    assert res.n_rerecords >= 1


@pytest.mark.slow
def test_meanfield_fit_reads_a_periodic_tissue():
    """The mean-field fit takes its sizes and ratios from a periodic tissue measured on its
    unwrapped cells: the regular hexagon's rho = 1 / (8 sqrt 3), for the wound across the
    corner of the box too."""
    from vmjax import theory

    t = np.linspace(0, 8, 30)
    p = np.asarray(theory.wound_perimeter_curve(t, 3.55, 0.7, gamma=1.0))
    tissue = vmjax.make_wound(vmjax.hexagonal_tissue(8, 6, periodic=True), 1, at=(0.0, 0.0))
    assert np.all(np.any(tissue.offsets(tissue.wound) != 0, axis=0))
    res = vmjax.fit(FitData.from_arrays(t, perimeter=p), tissue, model="meanfield",
                    fit=("p0", "lambda_w"), fixed=dict(gamma=1.0))  # fmt: skip
    mf = res.settings["meanfield"]
    assert mf["n_cells"] == 48 and mf["n_wound"] == 1
    assert mf["rho"] == pytest.approx(1 / (8 * np.sqrt(3)), rel=1e-12)
    assert mf["rho_w"] == pytest.approx(1 / (8 * np.sqrt(3)), rel=1e-12)
