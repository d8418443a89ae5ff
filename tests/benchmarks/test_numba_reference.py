"""The numba explicit-Euler reference (benchmarks/_numba_reference.py): forces, Euler, outcomes.

It is the benchmarks' speed baseline and an independent physics cross-check of vmjax, so it is
tested against its own finite differences and against a plain-numpy energy written here.
"""

import importlib.util
import math
import pathlib

import numpy as np
import pytest

pytest.importorskip("numba")

_PATH = pathlib.Path(__file__).resolve().parents[2] / "benchmarks" / "_numba_reference.py"
_spec = importlib.util.spec_from_file_location("_numba_reference", _PATH)
nr = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(nr)

GAMMA = 1.429
HEX_SIDE = math.sqrt(2.0 / (3.0 * math.sqrt(3.0)))  # side of a unit-area regular hexagon
HEX_PERIMETER = 2.0 * math.sqrt(2.0 * math.sqrt(3.0))  # 6 * HEX_SIDE = 3.7224...


def hex_patch(radius=2, wound=True):
    """Unit-area pointy-top hexagons within hex distance `radius` of the origin (19 for radius 2),
    outer boundary fixed, the centre cell removed as the wound if `wound`."""
    w = math.sqrt(3.0) * HEX_SIDE
    verts, key2id, polys = [], {}, []
    for r in range(-radius, radius + 1):
        for q in range(-radius, radius + 1):
            if abs(q + r) > radius:
                continue
            cx, cy = w * (q + 0.5 * r), 1.5 * HEX_SIDE * r
            poly = []
            for k in range(6):
                ang = math.radians(60 * k - 30)
                x, y = cx + HEX_SIDE * math.cos(ang), cy + HEX_SIDE * math.sin(ang)
                key = (round(x * 1e6), round(y * 1e6))
                if key not in key2id:
                    key2id[key] = len(verts)
                    verts.append((x, y))
                poly.append(key2id[key])
            polys.append(((q, r), poly))
    counts = np.zeros(len(verts), dtype=int)
    for _, poly in polys:
        counts[poly] += 1
    cells = [p for qr, p in polys if not (wound and qr == (0, 0))]
    centre = [p for qr, p in polys if qr == (0, 0)][0]
    return {
        "vertices": np.array(verts),
        "cells": cells,
        "wound": centre if wound else None,
        "fixed": counts < 3,
        "A0": np.ones(len(cells)),
    }


def perturbed(net, scale=0.05, seed=0):
    rng = np.random.default_rng(seed)
    out = dict(net)
    kick = scale * rng.uniform(-1.0, 1.0, net["vertices"].shape)
    out["vertices"] = net["vertices"] + kick * (~net["fixed"])[:, None]
    return out


def numpy_energy(x, net, gamma, p0, lambda_w):
    """Eq. 3 with per-cell A0, written independently of the numba code."""

    def area_perimeter(idx):
        p = x[np.asarray(idx)]
        q = np.roll(p, -1, axis=0)
        area = 0.5 * np.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1])
        return area, np.sum(np.linalg.norm(q - p, axis=1))

    A0 = np.asarray(net["A0"], dtype=float)
    total = 0.0
    for idx, a0 in zip(net["cells"], A0, strict=True):
        area, perim = area_perimeter(idx)
        total += 0.5 * (area / a0 - 1.0) ** 2 + 0.5 * gamma * (perim / np.sqrt(a0) - p0) ** 2
    if net["wound"] is not None and len(net["wound"]):
        total += lambda_w * area_perimeter(net["wound"])[1] / np.sqrt(A0.mean())
    return total


def central_differences(fun, x, h=1e-6):
    g = np.zeros_like(x)
    for v in range(x.shape[0]):
        for d in range(2):
            xp, xm = x.copy(), x.copy()
            xp[v, d] += h
            xm[v, d] -= h
            g[v, d] = (fun(xp) - fun(xm)) / (2.0 * h)
    return g


@pytest.fixture(scope="module")
def patch():
    return hex_patch()


@pytest.fixture(scope="module")
def rough(patch):
    net = perturbed(patch)
    # Heterogeneous A0 so the per-cell scalings (a = A / A0_c, p = P / sqrt(A0_c)) are exercised.
    net["A0"] = np.random.default_rng(1).uniform(0.8, 1.2, len(net["cells"]))
    return net


def run(net, gamma, p0, lambda_w, dt, n_steps, closure_ratio=1.0 / 64.0, open_ratio=2.0):
    # Always pass every argument, so each jitted function compiles once for the whole module.
    x0 = np.ascontiguousarray(net["vertices"], dtype=np.float64)
    return nr.euler_run(
        x0, *nr.pack(net), gamma, p0, lambda_w, dt, n_steps, closure_ratio, open_ratio, True
    )


def test_pack_layout(patch):
    cell_ptr, cell_idx, wound_idx, fixed, A0 = nr.pack(patch)
    assert cell_ptr.dtype == cell_idx.dtype == wound_idx.dtype == np.int64
    assert fixed.dtype == np.bool_ and A0.dtype == np.float64
    assert cell_ptr.shape == (19,) and cell_ptr[-1] == cell_idx.size == 18 * 6
    assert wound_idx.size == 6
    assert not fixed[wound_idx].any()
    # 24 vertices are shared by three faces (the 6 around the wound among them), 30 are outer.
    assert (~fixed).sum() == 24 and fixed.sum() == 30


def test_pack_rejects_clockwise(patch):
    bad = dict(patch)
    bad["cells"] = [list(reversed(patch["cells"][0]))] + patch["cells"][1:]
    with pytest.raises(ValueError, match="cell 0 is not counter-clockwise"):
        nr.pack(bad)
    bad = dict(patch)
    bad["wound"] = list(reversed(patch["wound"]))
    with pytest.raises(ValueError, match="wound"):
        nr.pack(bad)


def test_unit_hexagon():
    net = hex_patch(radius=0, wound=False)
    x = net["vertices"]
    packed = nr.pack(net)
    assert nr.polygon_area(x, packed[1]) == pytest.approx(1.0, rel=1e-14)
    # With gamma = 2, p0 = 0 and a = 1, F = P^2.
    assert math.sqrt(nr.energy(x, *packed, 2.0, 0.0, 0.0)) == pytest.approx(HEX_PERIMETER, 1e-14)
    assert HEX_PERIMETER == pytest.approx(3.7224, abs=5e-5)


def test_regular_tissue_is_stationary():
    net = hex_patch(wound=False)
    x = net["vertices"]
    f = np.empty_like(x)
    nr.forces(x, *nr.pack(net), GAMMA, 3.5, 0.0, f)
    assert np.abs(f[~net["fixed"]]).max() < 1e-13
    assert np.abs(f[net["fixed"]]).max() > 1e-2  # the boundary holds the tension


@pytest.mark.parametrize("p0, lambda_w", [(3.0, 0.0), (3.7, 0.3), (3.9, 1.2)])
def test_forces_match_finite_differences(rough, p0, lambda_w):
    x = rough["vertices"]
    packed = nr.pack(rough)
    f = np.full_like(x, np.nan)
    e = nr.forces(x, *packed, GAMMA, p0, lambda_w, f)
    e_ref = numpy_energy(x, rough, GAMMA, p0, lambda_w)
    assert e == pytest.approx(e_ref, rel=1e-13)
    assert nr.energy(x, *packed, GAMMA, p0, lambda_w) == pytest.approx(e_ref, rel=1e-13)
    scale = np.abs(f).max()
    fd_numba = -central_differences(lambda y: nr.energy(y, *packed, GAMMA, p0, lambda_w), x)
    fd_numpy = -central_differences(lambda y: numpy_energy(y, rough, GAMMA, p0, lambda_w), x)
    assert np.abs(f - fd_numba).max() < 1e-7 * scale
    assert np.abs(f - fd_numpy).max() < 1e-7 * scale


def test_euler_is_explicit_euler_and_energy_decreases(rough):
    p0, lambda_w, dt, n = 3.6, 0.4, 1e-3, 400
    packed = nr.pack(rough)
    fixed = packed[3]
    x = rough["vertices"].copy()
    f = np.empty_like(x)
    energies = []
    for _ in range(n):
        energies.append(nr.forces(x, *packed, GAMMA, p0, lambda_w, f))
        x[~fixed] += dt * f[~fixed]
    energies.append(nr.energy(x, *packed, GAMMA, p0, lambda_w))
    energies = np.array(energies)
    assert np.all(np.diff(energies) <= 1e-14 * energies[0])
    assert energies[-1] < energies[0] - 1e-3  # it did relax, not sit still

    x_run, steps, code, t_c, trace = run(rough, GAMMA, p0, lambda_w, dt, n, 0.0, np.inf)
    assert steps == n and code in (nr.OUTCOME_PARTIAL, nr.OUTCOME_OPEN) and math.isnan(t_c)
    np.testing.assert_allclose(x_run, x, rtol=0, atol=1e-14)
    assert trace.shape == (n + 1,)
    assert trace[0] == pytest.approx(nr.polygon_area(rough["vertices"], packed[2]), rel=1e-15)
    assert trace[-1] == pytest.approx(nr.polygon_area(x, packed[2]), rel=1e-13)


def test_fixed_vertices_never_move(rough):
    x0 = rough["vertices"]
    fixed = rough["fixed"]
    x, steps, *_ = run(rough, GAMMA, 3.0, 1.5, 0.01, 200, 0.0, np.inf)
    assert steps == 200
    assert np.array_equal(x[fixed], x0[fixed])
    assert np.abs(x[~fixed] - x0[~fixed]).max() > 1e-2


def test_tension_decides_opening_vs_shrinking(rough):
    net = dict(rough, A0=np.ones(len(rough["cells"])))
    # p0 = 3 < 3.72: stretched cells pull the wound open unless its line tension wins.
    _, _, code_open, _, trace_open = run(net, GAMMA, 3.0, 0.0, 0.01, 100, 0.0, np.inf)
    _, _, code_shut, _, trace_shut = run(net, GAMMA, 3.0, 1.5, 0.01, 100, 0.0, np.inf)
    assert trace_open[-1] > 1.5 * trace_open[0] and code_open == nr.OUTCOME_OPEN
    assert trace_shut[-1] < 0.5 * trace_shut[0] and code_shut == nr.OUTCOME_PARTIAL


def test_outcomes_and_closure_time(rough):
    net = dict(rough, A0=np.ones(len(rough["cells"])))
    dt = 0.01
    _, steps, code, t_c, trace = run(net, GAMMA, 3.7, 3.0, dt, 2000)
    t_closed = t_c
    assert code == nr.OUTCOME_CLOSED and steps < 2000 and trace.shape == (steps + 1,)
    threshold = trace[0] / 64.0
    assert trace[-2] >= threshold > trace[-1]
    assert (steps - 1) * dt <= t_c <= steps * dt
    # Linear interpolation between the two bracketing steps.
    frac = (t_c - (steps - 1) * dt) / dt
    assert trace[-2] + frac * (trace[-1] - trace[-2]) == pytest.approx(threshold, rel=1e-9)

    _, steps, code, t_c, trace = run(net, GAMMA, 3.0, 0.0, dt, 2000)
    assert code == nr.OUTCOME_OPEN and steps < 2000 and math.isnan(t_c)
    assert trace[-1] > 2.0 * trace[0] >= trace[-2]

    res = nr.run_reference(net, GAMMA, 3.7, 3.0, dt=dt, t_max=20.0)
    assert res["outcome"] == "closed" and res["closure_time"] == t_closed
    assert res["times"].shape == res["wound_area"].shape == (res["steps"] + 1,)


def test_no_wound():
    net = perturbed(hex_patch(wound=False))
    x, steps, code, t_c, _ = run(net, GAMMA, 3.5, 0.0, 0.01, 50)
    assert steps == 50 and code == nr.OUTCOME_NO_WOUND and math.isnan(t_c)
    assert np.all(np.isfinite(x))


def test_sweep_matches_single_runs(rough):
    packed = nr.pack(rough)
    x0 = rough["vertices"]
    gammas = np.array([GAMMA, 1.0, 2.0, GAMMA])
    p0s = np.array([3.7, 3.0, 3.5, 3.9])
    lambdas = np.array([3.0, 0.0, 0.5, 0.1])
    outcomes, t_close, steps, ratio = nr.euler_sweep(
        x0, *packed, gammas, p0s, lambdas, 0.01, 500, 1.0 / 64.0, 2.0
    )
    for k in range(len(gammas)):
        x, s, code, t_c, trace = run(rough, gammas[k], p0s[k], lambdas[k], 0.01, 500)
        assert (outcomes[k], steps[k]) == (code, s)
        np.testing.assert_equal(t_close[k], t_c)
        assert ratio[k] == pytest.approx(trace[-1] / trace[0], rel=1e-14)
    assert set(outcomes) == {nr.OUTCOME_CLOSED, nr.OUTCOME_OPEN, nr.OUTCOME_PARTIAL}
