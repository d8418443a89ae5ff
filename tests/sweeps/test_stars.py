"""Star points answered on the device (`vmjax.sweeps._stars`) equal the host's answers, and the
rows of a sweep do not depend on how its slots are grouped."""

import jax.numpy as jnp
import numpy as np
import pytest

import vmjax
from vmjax.sweeps._events import locate_stop
from vmjax.sweeps._slots import batch_capacity
from vmjax.sweeps._stars import answer_star
from vmjax.topology import Network
from vmjax.topology.internal import pad_to


@pytest.fixture(scope="module")
def voronoi_tissues():
    return [
        vmjax.NamedTissue(f"voronoi-{s}", vmjax.make_wound(vmjax.voronoi_tissue(64, s), 1), s)
        for s in (1, 2)
    ]


@pytest.mark.slow
def test_device_answer_equals_the_host_answer():
    """A step over which a cell's star margin crosses zero (a vertex pushed past its face's
    middle: a reflex corner, the face still star-shaped): the device finds the same crossing,
    the same point there and the same new star point as the host's `locate_stop` and
    `Network.fold_check`."""
    t = vmjax.make_wound(vmjax.voronoi_tissue(64, 1), 1)
    net = Network(t)
    x_a = np.array(t.vertices, dtype=np.float64)
    face = net.faces[0]
    x_b = x_a.copy()
    x_b[face[0]] = x_a[face[0]] + 1.25 * (x_a[face].mean(axis=0) - x_a[face[0]])
    m0 = t.wound_area()
    levels = (m0 / 64, 2 * m0, m0, -np.inf)
    stop = locate_stop(net, x_a, x_b, 1.0, 1.01, levels, 0.01, "area", False, True, np.float64)
    assert list(stop.mask) == [False, False, False, True]
    problems, changed = net.fold_check(stop.x)
    assert changed and not problems and 0 in net.star

    caps = batch_capacity([vmjax.NamedTissue("t", t)])
    fresh = Network(t, capacity=caps)
    arr = pad_to(fresh.arrays(), fresh.n_cells, caps)
    topo = {k: jnp.asarray(arr[k]) for k in arr} | {"n_cells": caps.cells}
    ok, t_e, x_e, sl, sr = answer_star(
        jnp.asarray(x_a),
        jnp.asarray(x_b),
        1.0,
        1.01,
        10.0,
        topo,
        jnp.asarray(arr["star_left"]),
        jnp.asarray(arr["star_right"]),
        levels,
        0.01,
        "area",
        1e-6,
    )
    assert bool(ok)
    assert float(t_e) == pytest.approx(stop.t, rel=1e-13)
    np.testing.assert_allclose(np.asarray(x_e)[: t.n_vertices], stop.x, rtol=0, atol=1e-13)
    host = pad_to(net.arrays(), net.n_cells, caps)
    np.testing.assert_allclose(np.asarray(sl), host["star_left"], atol=1e-10)
    np.testing.assert_allclose(np.asarray(sr), host["star_right"], atol=1e-10)


@pytest.mark.slow
def test_device_answers_keep_the_rows(voronoi_tissues, monkeypatch):
    """Voronoi members with folds and T1s: the same rows with the device's answers as with the
    host answering every crossing, and fewer stops."""
    from vmjax.sweeps import _sweep

    grid = dict(p0=[3.7, 3.8], lambda_w=[0.1, 0.3])
    kw = dict(slots=3, steps_per_round=16, invalid_tissue="continue")
    dev = vmjax.sweep(voronoi_tissues, grid, 4.0, **kw)
    monkeypatch.setattr(_sweep, "DEVICE_STARS", 0)
    host = vmjax.sweep(voronoi_tissues, grid, 4.0, **kw)
    assert dev.timing["stops"] < host.timing["stops"]
    for c in ("outcome", "n_t1", "status", "n_steps"):
        assert list(dev.table[c]) == list(host.table[c]), c
    for c in ("closure_time", "t_final", "area_final"):
        np.testing.assert_allclose(dev.table[c], host.table[c], rtol=1e-9, equal_nan=True)


@pytest.mark.slow
def test_rows_do_not_depend_on_the_grouping(voronoi_tissues, monkeypatch):
    """Two groups of slots taking turns (the overlap of the host's work) or one: the same
    rows (other slot counts and round lengths: `test_round_boundaries_are_invisible`)."""
    from vmjax.sweeps import _sweep

    grid = dict(p0=[3.6, 3.8], lambda_w=[0.1, 0.4])
    kw = dict(invalid_tissue="continue")
    monkeypatch.setattr(_sweep, "GROUPS", 1)
    one = vmjax.sweep(voronoi_tissues, grid, 3.0, slots=2, **kw)
    monkeypatch.setattr(_sweep, "GROUPS", 2)
    two = vmjax.sweep(voronoi_tissues, grid, 3.0, slots=2, **kw)
    assert one.timing["groups"] == 1 and two.timing["groups"] == 2
    for c in ("outcome", "n_t1", "status", "n_steps", "dt"):
        assert list(one.table[c]) == list(two.table[c]), c
    for c in ("closure_time", "t_final", "area_final", "perimeter_final"):
        np.testing.assert_allclose(one.table[c], two.table[c], rtol=1e-9, equal_nan=True)
    np.testing.assert_allclose(one.area, two.area, rtol=1e-9, equal_nan=True)
