"""Exact derivatives of a run (`vmjax.inference.exact_replay`) against central differences of
the whole forward model, `vmjax.simulate`, event-time shifts included."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import perturbed

import vmjax
from vmjax.inference import INVALID, exact_replay, record
from vmjax.inference._exact import counted_exact  # the trace counter, as tests/dynamics does

# Derivatives need tight tolerances (docs/inference.md). The differences of `simulate` carry
# the noise of its event times (located to ~1e-10) over the step: ~1e-10 / H (measured: 1e-5
# at H = 1e-6, 1e-6 at 1e-5, 2e-7 at 1e-4), hence H = 1e-4 and an absolute floor of 1e-6 for
# the small entries (derivatives w.r.t. a fixed vertex are ~1e-3).
TIGHT = dict(rtol=1e-10, atol=1e-12)
H = 1e-4
ATOL = 1e-6
T_MAX = 3.0


def _ops(result):
    return [op for seg in result.schedule for op in seg.ops]


@pytest.fixture(scope="module")
def voronoi():
    """A 64-cell Voronoi wound with three T1s (two on the wound) before a closure event."""
    tissue = vmjax.make_wound(vmjax.voronoi_tissue(64, 1), 1)
    theta = np.array([1.0, 3.6, 0.6])
    result = vmjax.simulate(tissue, vmjax.Params(*theta), T_MAX, **TIGHT)
    assert result.outcome == "closed" and result.n_t1[-1] == 3, "the case needs T1s and closure"
    assert all(t > 0 for t, *_ in result.t1_events)
    return tissue, theta, result, record(result)


def _sampled(tissue, theta, ts, result0, final_idx, **options):
    """What the derivatives are checked on, from a fresh `simulate`: the perimeter at `ts`, the
    closure time, the T1 times and some final vertex coordinates; the schedule must be the
    recorded one (the differences are of one smooth branch of the forward model)."""
    save = dict(save_ts=np.asarray(ts)) if len(ts) else {}
    r = vmjax.simulate(tissue, vmjax.Params(*theta), T_MAX, **save, **options, **TIGHT)
    assert r.outcome == result0.outcome and _ops(r) == _ops(result0), "schedule changed"
    assert np.array_equal(r.t[: len(ts)], np.asarray(ts))
    t1_times = [t for t, kind, _ in r.t1_events if kind == "t1" and t > 0]
    closure = np.nan if r.closure_time is None else r.closure_time
    parts = [r.wound_perimeter[: len(ts)], [closure], t1_times, r.final.vertices.ravel()[final_idx]]
    return np.concatenate([np.asarray(p, dtype=np.float64) for p in parts])


def _differences(tissue, theta, ts, result0, final_idx, vertex_dirs, **options):
    """Central differences of `_sampled` in theta, then along each vertex direction."""
    cols = []
    for i in range(len(theta)):
        e = np.zeros_like(theta)
        e[i] = H
        up = _sampled(tissue, theta + e, ts, result0, final_idx, **options)
        down = _sampled(tissue, theta - e, ts, result0, final_idx, **options)
        cols.append((up - down) / (2 * H))
    x0 = tissue.vertices
    for d in vertex_dirs:
        up = _sampled(tissue.with_vertices(x0 + H * d), theta, ts, result0, final_idx, **options)
        down = _sampled(tissue.with_vertices(x0 - H * d), theta, ts, result0, final_idx, **options)
        cols.append((up - down) / (2 * H))
    return np.stack(cols, axis=1)


def _replayed(rec, ts, x0, vertex_dirs, final_idx, t1_rows, mode):
    """`_sampled` from the exact replay, as a function of (theta, vertex coefficients)."""
    dirs = jnp.asarray(np.stack(vertex_dirs)) if len(vertex_dirs) else None

    def f(z):
        theta, c = z[:3], z[3:]
        verts = jnp.asarray(x0) if dirs is None else x0 + jnp.tensordot(c, dirs, axes=1)
        o = exact_replay(
            rec, vmjax.Params(theta[0], theta[1], theta[2]), ts, vertices=verts, mode=mode
        )
        parts = [
            o.wound_perimeter,
            o.closure_time[None],
            o.event_times[t1_rows],
            o.vertices.ravel()[final_idx],
        ]
        return jnp.concatenate(parts), o.valid

    return f


def _vertex_dirs(tissue, picks):
    dirs = []
    for v, k in picks:
        d = np.zeros_like(tissue.vertices)
        d[v, k] = 1.0
        dirs.append(d)
    return dirs


def _t1_rows(rec):
    """The rows that end with a T1 after t = 0 (in the order of `simulate`'s events)."""
    real = np.arange(rec.capacity) < int(rec.n_rows)
    return np.flatnonzero(real & (np.asarray(rec.op) == 1) & (np.asarray(rec.t_end) > 0))


@pytest.fixture(scope="module")
def voronoi_differences(voronoi):
    """The checked outputs and their central differences (shared by both modes)."""
    tissue, theta, result, rec = voronoi
    ts = jnp.array([0.3, 0.9, 1.5, 2.0, 2.3])  # closure at 2.40, T1s at 0.11, 1.38, 2.36
    w = list(tissue.wound)
    # Two wound vertices (they also move the closure level, a fraction of the initial area)
    # and a fixed vertex (it does not move but shapes its cells).
    picks = [(w[0], 0), (w[2], 1), (int(np.flatnonzero(tissue.fixed)[3]), 0)]
    dirs = _vertex_dirs(tissue, picks)
    # Final coordinates of two wound vertices at the closure time.
    final_idx = np.array([2 * w[1], 2 * w[4] + 1])
    fd = _differences(tissue, theta, ts, result, final_idx, dirs)
    return ts, dirs, final_idx, fd


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["forward", "reverse"])
def test_derivatives_match_differences_of_simulate(voronoi, voronoi_differences, mode):
    """Perimeter samples, closure time, T1 times and final vertices w.r.t. (gamma, p0,
    lambda_W) and three initial vertex coordinates."""
    tissue, theta, result, rec = voronoi
    ts, dirs, final_idx, fd = voronoi_differences
    t1_rows = _t1_rows(rec)
    assert len(t1_rows) == 3
    f = _replayed(rec, ts, tissue.vertices, dirs, final_idx, t1_rows, mode)
    z0 = jnp.concatenate([jnp.asarray(theta), jnp.zeros(len(dirs))])
    jac = jax.jacfwd if mode == "forward" else jax.jacrev
    J, valid = jac(f, has_aux=True)(z0)
    assert bool(valid)
    np.testing.assert_allclose(np.asarray(J), fd, rtol=1e-4, atol=ATOL)


def test_collapse_matches_differences_of_simulate(voronoi, voronoi_differences):
    """With closure_ratio = 0 the wound closes by its collapse: four T1s make it a triangle,
    whose edge reaching l_min is the last event; the three vertices go to the centroid."""
    tissue, theta, _, _ = voronoi
    ts, dirs, _, _ = voronoi_differences  # the same shapes: the compilation is shared
    options = dict(closure_ratio=0.0)
    result = vmjax.simulate(tissue, vmjax.Params(*theta), T_MAX, **options, **TIGHT)
    assert result.outcome == "closed" and result.t1_events[-1][1] == "collapse"
    rec = record(result)
    keep, r1, _ = result.t1_events[-1][2]
    final_idx = np.array([2 * keep, 2 * r1 + 1])
    t1_rows = _t1_rows(rec)
    assert len(t1_rows) == 4
    f = _replayed(rec, ts, tissue.vertices, dirs, final_idx, t1_rows, "forward")
    J, valid = jax.jacfwd(f, has_aux=True)(jnp.concatenate([jnp.asarray(theta), jnp.zeros(3)]))
    assert bool(valid)
    fd = _differences(tissue, theta, ts, result, final_idx, dirs, **options)
    np.testing.assert_allclose(np.asarray(J), fd, rtol=1e-4, atol=ATOL)


@pytest.mark.slow
def test_fixed_schedule_misses_the_event_shift(voronoi):
    """The derivative of the closure time w.r.t. lambda_W with and without the event shifts:
    `vmjax.replay`'s fixed schedule (T1 times held) is far off; the exact one is not."""
    tissue, theta, result, rec = voronoi

    def closure(lam):
        o = exact_replay(rec, vmjax.Params(theta[0], theta[1], lam), mode="forward")
        return o.closure_time

    exact = float(jax.jacfwd(closure)(jnp.asarray(theta[2])))
    up = vmjax.simulate(tissue, vmjax.Params(theta[0], theta[1], theta[2] + H), T_MAX, **TIGHT)
    down = vmjax.simulate(tissue, vmjax.Params(theta[0], theta[1], theta[2] - H), T_MAX, **TIGHT)
    fd = (up.closure_time - down.closure_time) / (2 * H)
    assert exact == pytest.approx(fd, rel=1e-4)

    # Fixed schedule: the closure condition m(tau) = level with the T1 times held, so
    # dtau/dlambda = -(dm/dlambda)/(dm/dt) at tau, dm/dlambda from `vmjax.replay`.
    tau = result.closure_time

    def area(lam, t):
        out = vmjax.replay(result, vmjax.Params(theta[0], theta[1], lam), ts=jnp.array([t]))
        return out.wound_area[0]

    dm_dlam = float(jax.grad(area)(jnp.asarray(theta[2]), tau))
    dm_dt = (float(area(theta[2], tau - 1e-6)) - float(area(theta[2], tau - 3e-6))) / 2e-6
    fixed = -dm_dlam / dm_dt
    assert abs(fixed - fd) > 0.2 * abs(fd), (fixed, fd)


@pytest.mark.slow
def test_without_t1s_matches_differences_of_simulate():
    """A hexagonal wound that closes without T1s: one segment, ended by the closure event."""
    tissue = perturbed(vmjax.make_wound(vmjax.hexagonal_tissue(6, 6), 1), 0.02)
    theta = np.array([1.429, 3.5, 0.8])
    result = vmjax.simulate(tissue, vmjax.Params(*theta), T_MAX, **TIGHT)
    assert result.outcome == "closed" and result.n_t1[-1] == 0
    rec = record(result)
    ts = jnp.array([0.2, 0.8, 1.4])  # closure at 1.73
    none = np.zeros(0, dtype=int)
    f = _replayed(rec, ts, tissue.vertices, [], none, none, "forward")
    J, valid = jax.jacfwd(f, has_aux=True)(jnp.asarray(theta))
    assert bool(valid)
    fd = _differences(tissue, theta, ts, result, none, [])
    np.testing.assert_allclose(np.asarray(J), fd, rtol=1e-4, atol=ATOL)


def test_replay_reproduces_simulate(voronoi):
    tissue, theta, result, rec = voronoi
    # The recorded times, then t_max: after the end, the value at the end.
    ts = jnp.append(jnp.asarray(result.t), T_MAX)
    o = exact_replay(rec, vmjax.Params(*theta), ts)
    assert bool(o.valid) and int(o.reason) == 0 and int(o.failed_row) == -1
    area = np.append(result.wound_area, result.wound_area[-1])
    perimeter = np.append(result.wound_perimeter, result.wound_perimeter[-1])
    np.testing.assert_allclose(o.wound_area, area, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(o.wound_perimeter, perimeter, rtol=1e-8)
    assert float(o.closure_time) == pytest.approx(result.closure_time, abs=1e-9)
    assert float(o.t_final) == pytest.approx(result.t_final, abs=1e-9)
    t1_times = [t for t, kind, _ in result.t1_events if kind == "t1"]
    np.testing.assert_allclose(np.asarray(o.event_times)[_t1_rows(rec)], t1_times, atol=1e-9)
    np.testing.assert_allclose(o.vertices, result.final.vertices, atol=1e-8)
    # The recorded parameters are the default ones.
    same = exact_replay(rec, ts=ts)
    np.testing.assert_array_equal(same.wound_area, o.wound_area)


@pytest.mark.slow
def test_replay_reproduces_simulate_at_default_tolerance(voronoi):
    """To that tolerance: `simulate`'s fold watch restarts the solver where the replay
    integrates through, so their steps differ."""
    tissue, theta, _, _ = voronoi
    loose = vmjax.simulate(tissue, vmjax.Params(*theta), T_MAX)
    o = exact_replay(record(loose), ts=jnp.asarray(loose.t))
    assert bool(o.valid)
    np.testing.assert_allclose(o.wound_area, loose.wound_area, rtol=1e-3, atol=1e-5)
    assert float(o.closure_time) == pytest.approx(loose.closure_time, rel=1e-3)


def test_validity_flag_follows_the_schedule(voronoi):
    """`valid` is up for small moves and drops for moves that change the schedule, exactly
    when a fresh `simulate` has another one."""
    tissue, theta, result, rec = voronoi
    ts = jnp.append(jnp.asarray(result.t), T_MAX)  # as above: one compilation
    cases = {
        "small": (theta + 1e-3, 0),
        # Lower tension: the third T1 does not happen before t_max (the run stays partial).
        "lambda_w 0.5": (np.array([1.0, 3.6, 0.5]), INVALID.MISSED),
        # Higher tension: another edge reaches l_min first.
        "lambda_w 1.0": (np.array([1.0, 3.6, 1.0]), INVALID.UNSCHEDULED),
        "gamma 0.5": (np.array([0.5, 3.6, 0.6]), INVALID.UNSCHEDULED),
    }
    for name, (th, bit) in cases.items():
        o = exact_replay(rec, vmjax.Params(*th), ts)
        r = vmjax.simulate(tissue, vmjax.Params(*th), T_MAX, **TIGHT)
        same = _ops(r) == _ops(result) and r.outcome == result.outcome
        assert bool(o.valid) == same, (name, INVALID.describe(o.reason))
        assert int(o.reason) == bit, (name, INVALID.describe(o.reason))
        if same:
            assert float(o.closure_time) == pytest.approx(r.closure_time, abs=1e-9)
        else:
            assert int(o.failed_row) >= 0


def test_changing_t1_count_does_not_recompile(voronoi):
    tissue, theta, result, rec = voronoi
    other = vmjax.simulate(tissue, vmjax.Params(1.0, 3.6, 0.5), T_MAX, **TIGHT)
    assert other.n_t1[-1] != result.n_t1[-1], "the two runs must differ in their T1 count"
    rec2 = record(other)
    assert rec2.capacity == rec.capacity and rec2.n_t1 != rec.n_t1
    ts = jnp.linspace(0.1, 2.9, len(result.t) + 1)

    def traces():
        return eqx.debug.get_num_traces(counted_exact)

    exact_replay(rec, vmjax.Params(1.1, 3.6, 0.6), ts)
    before = traces()
    o2 = exact_replay(rec2, vmjax.Params(1.0, 3.6, 0.5), ts)
    o1 = exact_replay(rec, vmjax.Params(1.0, 3.6, 0.62), ts)
    assert traces() == before, "a different T1 count recompiled the replay"
    assert bool(o1.valid) and bool(o2.valid)
    assert np.isnan(float(o2.closure_time)) and other.closure_time is None


def test_recorded_run_is_a_pytree_of_arrays(voronoi):
    """Usable as optimistix `args` (and `jit` arguments): arrays as leaves, hashable static
    fields equal between runs of one network and options."""
    tissue, _, result, rec = voronoi
    leaves, treedef = jax.tree_util.tree_flatten(rec)
    assert all(isinstance(x, jax.Array) for x in leaves)
    other = record(vmjax.simulate(tissue, vmjax.Params(1.0, 3.6, 0.5), T_MAX, **TIGHT))
    assert hash(treedef) == hash(jax.tree_util.tree_structure(other))
    assert treedef == jax.tree_util.tree_structure(other)
    out = jax.eval_shape(lambda r, lam: exact_replay(r, vmjax.Params(1.0, 3.6, lam)), rec, 0.6)
    assert out.closure_time.shape == ()


def test_record_refuses_what_it_cannot_replay(voronoi):
    _, _, result, rec = voronoi
    as_float32 = eqx.tree_at(lambda r: r.config, result, dict(result.config, dtype="float32"))
    with pytest.raises(ValueError, match="float64"):
        record(as_float32)
    with pytest.raises(ValueError, match="capacity"):
        record(result, capacity=2)
    with pytest.raises(ValueError, match="mode"):
        exact_replay(rec, mode="sideways")


# ---------------------------------------------------------------- slow: more schedules
@pytest.mark.slow
@pytest.mark.parametrize("seed", [2, 3])
def test_instant_changes_and_jump_closure(seed):
    """Seed 2 closes by a T1's jump (the closure time is that T1's); seed 3 has two T1s due at
    t = 0 and a flip-flop (an edge that flips back)."""
    tissue = vmjax.make_wound(vmjax.voronoi_tissue(64, seed), 1)
    theta = np.array([1.0, 3.6, 0.6])
    result = vmjax.simulate(tissue, vmjax.Params(*theta), T_MAX, **TIGHT)
    assert result.outcome == "closed"
    rec = record(result)
    assert (np.asarray(rec.kind) == 2).any() or seed == 2
    ts = jnp.array([0.5, 1.0, 1.5])
    t1_rows = _t1_rows(rec)
    f = _replayed(rec, ts, tissue.vertices, [], np.zeros(0, dtype=int), t1_rows, "forward")
    J, valid = jax.jacfwd(f, has_aux=True)(jnp.asarray(theta))
    assert bool(valid)
    fd = _differences(tissue, theta, ts, result, np.zeros(0, dtype=int), [])
    np.testing.assert_allclose(np.asarray(J), fd, rtol=1e-4, atol=ATOL)


@pytest.mark.slow
def test_per_cell_parameters_reverse_mode(voronoi):
    tissue, theta, result, rec = voronoi
    n = tissue.n_cells
    cells = [c for c, cell in enumerate(tissue.cells) if set(cell) & set(tissue.wound)][:3]

    def closure(gamma, p0, k):
        p = vmjax.Params(gamma, p0, theta[2], k)
        return exact_replay(rec, p, mode="reverse").closure_time

    g0, p00, k0 = jnp.full(n, theta[0]), jnp.full(n, theta[1]), jnp.ones(n)
    dg, dp, dk = jax.grad(closure, argnums=(0, 1, 2))(g0, p00, k0)
    for c in cells:
        for arr, grad in (("gamma", dg), ("p0", dp), ("k", dk)):
            e = np.zeros(n)
            e[c] = H
            kw = dict(gamma=np.asarray(g0), p0=np.asarray(p00), lambda_w=theta[2], k=np.ones(n))
            up = vmjax.simulate(tissue, vmjax.Params(**{**kw, arr: kw[arr] + e}), T_MAX, **TIGHT)
            dn = vmjax.simulate(tissue, vmjax.Params(**{**kw, arr: kw[arr] - e}), T_MAX, **TIGHT)
            assert _ops(up) == _ops(dn) == _ops(result)
            fd = (up.closure_time - dn.closure_time) / (2 * H)
            assert float(grad[c]) == pytest.approx(fd, rel=1e-4, abs=ATOL), (arr, c)


@pytest.mark.slow
def test_voronoi_200_closure_time():
    """The issue's case: 200 cells, 8 T1s, the last two just before closure at t = 1.952."""
    tissue = vmjax.make_wound(vmjax.voronoi_tissue(200, 3), 1)
    theta = np.array([1.0, 3.6, 0.6])
    result = vmjax.simulate(tissue, vmjax.Params(*theta), T_MAX, **TIGHT)
    assert result.outcome == "closed" and result.n_t1[-1] == 8
    rec = record(result)

    def closure(th):
        return exact_replay(rec, vmjax.Params(th[0], th[1], th[2])).closure_time

    J = np.asarray(jax.jacfwd(closure)(jnp.asarray(theta)))
    fd = _differences(tissue, theta, jnp.zeros(0), result, np.zeros(0, dtype=int), [])[0]
    np.testing.assert_allclose(J, fd, rtol=1e-4)
    np.testing.assert_allclose(J, [1.190, -4.783, -5.169], atol=2e-3)


# ------------------------------------------------------------------------ a ramped tension
RAMP = np.array([0.1, 1.0, 0.5, 0.2])  # lambda_0, lambda_1, t_on, t_ramp: settled at t = 1.1
RAMP_TS = np.array([0.3, 0.9, 1.3, 1.7])  # closure at 1.83 (two T1s before the gate, three after)
RAMP_T_MAX = 4.0


def _ramp_params(x):
    return vmjax.Params(1.0, 3.6, vmjax.Ramp(x[0], x[1], x[2], x[3]))


@pytest.fixture(scope="module")
def ramp_run():
    """The 64-cell Voronoi wound under `Ramp(0.1, 1, 0.5, 0.2)`: it recoils (by 32%), then
    closes at 1.83 with T1s before and after the tension settles (t_on + 3 t_ramp = 1.1)."""
    tissue = vmjax.make_wound(vmjax.voronoi_tissue(64, 1), 1)
    result = vmjax.simulate(tissue, _ramp_params(RAMP), RAMP_T_MAX, **TIGHT)
    assert result.outcome == "closed" and result.n_t1[-1] == 5
    t1 = [t for t, kind, _ in result.t1_events if kind == "t1"]
    assert min(t1) < 1.1 < max(t1) < result.closure_time
    assert result.wound_area.max() > 1.2 * result.wound_area[0]  # a recoil
    return tissue, result, record(result)


def _ramp_outputs(rec, mode):
    def f(x):
        o = exact_replay(rec, _ramp_params(x), jnp.asarray(RAMP_TS), mode=mode)
        return jnp.concatenate([o.wound_area, o.closure_time[None]]), (o.valid, o.reason)

    return f


@pytest.fixture(scope="module")
def ramp_differences(ramp_run):
    """Central differences of `simulate` re-run (the same schedule of T1s at every point) of
    the area samples and the closure time w.r.t. the four ramp parameters."""
    tissue, result, _ = ramp_run
    cols = []
    for i in range(4):
        e = np.zeros(4)
        e[i] = H
        out = []
        for x in (RAMP + e, RAMP - e):
            r = vmjax.simulate(tissue, _ramp_params(x), RAMP_T_MAX, save_ts=RAMP_TS, **TIGHT)
            assert _ops(r) == _ops(result) and r.outcome == "closed", "schedule changed"
            out.append(np.append(r.wound_area[: RAMP_TS.size], r.closure_time))
        cols.append((out[0] - out[1]) / (2 * H))
    return np.stack(cols, axis=1)


@pytest.mark.slow
def test_ramp_record_arms_the_open_stop_inside_the_event(ramp_run):
    """No segment ends at t_settled (the open stop is armed inside the event): every row
    watches the opening level, and the replay at the recorded parameters is `simulate`'s."""
    _, result, rec = ramp_run
    n = int(rec.n_rows)
    assert not np.any(np.isclose(np.asarray(rec.t_end)[:n], 1.1, atol=1e-9))
    assert not any(np.isclose(s.t1, 1.1, atol=1e-9) for s in result.schedule)
    assert np.asarray(rec.watch)[:n, 1].all()
    # Its leaves are the ramp's fields, so the replay is a function of them.
    assert isinstance(rec.params.lambda_w, vmjax.Ramp)
    o = exact_replay(rec, ts=jnp.asarray(result.t))
    assert bool(o.valid)
    np.testing.assert_allclose(o.wound_area, result.wound_area, rtol=1e-8, atol=1e-10)
    assert float(o.closure_time) == pytest.approx(result.closure_time, abs=1e-9)


@pytest.mark.parametrize("mode", ["forward", pytest.param("reverse", marks=pytest.mark.slow)])
def test_ramp_derivatives_match_differences_of_simulate(ramp_run, ramp_differences, mode):
    """d(area samples, closure time) / d(lambda_0, lambda_1, t_on, t_ramp): the T1 times, the
    closure and the end of the gated segment move with t_on and t_ramp (issue 17)."""
    _, _, rec = ramp_run
    f = _ramp_outputs(rec, mode)
    jac = jax.jacfwd if mode == "forward" else jax.jacrev
    J, (valid, reason) = jac(f, has_aux=True)(jnp.asarray(RAMP))
    assert bool(valid), INVALID.describe(reason)
    np.testing.assert_allclose(np.asarray(J), ramp_differences, rtol=1e-4, atol=ATOL)
    assert np.all(np.abs(ramp_differences[-1, 1:]) > 1e-2)  # the closure moves with each


@pytest.mark.slow
def test_opening_when_the_tension_settles_moves_with_it():
    """A wound above the open level when its tension settles opens at t_settled itself (the
    event's root): d t_final / d(t_on, t_ramp) = (1, 3) and the area there moves as central
    differences of `simulate` re-run say."""
    tissue = vmjax.make_wound(vmjax.voronoi_tissue(64, 1), 1)  # it opens with 15 T1s
    x0 = np.array([0.0, 0.2, 4.0, 0.3])

    def params(x):
        return vmjax.Params(1.429, 3.0, vmjax.Ramp(x[0], x[1], x[2], x[3]))

    # (A symmetric hexagonal tissue's T1s come in pairs at one time, whose order the
    # replay's validity check cannot tell apart: an irregular one.)
    opts = TIGHT
    result = vmjax.simulate(tissue, params(x0), 15.0, **opts)
    assert result.outcome == "open" and result.t_final == pytest.approx(4.9, abs=1e-9)
    rec = record(result)

    def f(x):
        o = exact_replay(rec, params(x), jnp.asarray([14.0]))
        return jnp.stack([o.t_final, o.wound_area[0]]), o.valid

    J, valid = jax.jacfwd(f, has_aux=True)(jnp.asarray(x0))
    assert bool(valid)
    np.testing.assert_allclose(np.asarray(J)[0, 2:], [1.0, 3.0], rtol=1e-9)
    for i in (1, 2, 3):
        e = np.zeros(4)
        e[i] = 1e-4
        runs = [vmjax.simulate(tissue, params(x0 + d), 15.0, **opts) for d in (e, -e)]
        assert [_ops(r) for r in runs] == [_ops(result)] * 2, "schedule changed"
        fd = (runs[0].wound_area[-1] - runs[1].wound_area[-1]) / 2e-4
        np.testing.assert_allclose(float(J[1, i]), fd, rtol=1e-4)


@pytest.mark.slow
def test_ramp_validity_follows_the_schedule(ramp_run):
    """A move of t_on or t_ramp that changes the T1s of `simulate` is reported by the replay
    (and one that does not is not); `Ramp(l, l)` replays a constant tension's recording."""
    tissue, result, rec = ramp_run
    ts = jnp.asarray(RAMP_TS)
    moves = {
        "t_on + 0.1": [0, 0, 0.1, 0],
        "t_ramp + 0.05": [0, 0, 0, 0.05],
        "t_on - 0.1": [0, 0, -0.1, 0],
        "t_on - 0.3": [0, 0, -0.3, 0],
    }
    seen = set()
    for name, dx in moves.items():
        x = RAMP + np.asarray(dx, dtype=float)
        o = exact_replay(rec, _ramp_params(x), ts)
        r = vmjax.simulate(tissue, _ramp_params(x), RAMP_T_MAX, **TIGHT)
        same = [(s.t1 > s.t0, s.ops) for s in r.schedule] == [
            (s.t1 > s.t0, s.ops) for s in result.schedule
        ]
        assert bool(o.valid) == same, (name, INVALID.describe(o.reason))
        seen.add(same)
        if same:
            assert float(o.closure_time) == pytest.approx(r.closure_time, abs=1e-8)
    assert seen == {True, False}  # both kinds of move among them
    constant = vmjax.simulate(tissue, vmjax.Params(1.0, 3.6, 0.6), T_MAX, **TIGHT)
    rec_c = record(constant)
    same = exact_replay(rec_c, vmjax.Params(1.0, 3.6, vmjax.Ramp(0.6, 0.6, 0.5, 0.2)), ts)
    plain = exact_replay(rec_c, vmjax.Params(1.0, 3.6, 0.6), ts)
    assert bool(same.valid)
    np.testing.assert_allclose(same.wound_area, plain.wound_area, rtol=1e-12)
