"""Exact run derivatives (`vmjax.inference.exact_replay`): accuracy against central differences
of `vmjax.simulate`, diffrax's event derivatives against the hand-written saltation formulas,
and the cost of a Jacobian against one warm `simulate`.

    python benchmarks/bench_exact.py [--repeat 10] [--out benchmarks/results/exact.json]

Sections (each also alone with `--only accuracy|diffrax|costs|tolerance`):

- accuracy: the 200-cell Voronoi wound of issue 9 (seed 3; gamma 1, p0 3.6, lambda_W 0.6; 8
  T1s, closure at 1.952) and a 64-cell one (seed 1; 3 T1s): d(closure time), d(perimeter
  samples), d(T1 times), d(final vertices) w.r.t. (gamma, p0, lambda_W), per-cell gamma and p0,
  and initial vertex coordinates, forward (`jax.jacfwd`) and reverse (`jax.jacrev` /
  `jax.grad`) mode, against central differences of `simulate` (rtol 1e-10, h = 1e-4, every
  perturbed run checked to keep the schedule); and the fixed-schedule estimate (`vmjax.replay`).
- diffrax: on the 64-cell wound's first two segments, diffrax's event-time and post-event state
  derivatives (forward mode, root found by optimistix) against the formulas
  d tau = -(grad g . dy)/(grad g . f) and dr+ = DJ (dr- + f(r-) d tau) - f(r+) d tau
  evaluated from fixed-time solves.
- costs: for hex 225 and Voronoi 200, each in a fresh process: first call (trace + compile)
  and warm time of `jit(jacfwd)` of a 40-point perimeter curve plus the closure time w.r.t. 3
  parameters, of `jit(grad)` of a scalar loss, of the primal replay, against one warm
  `simulate` (default tolerance and the replay's).
- tolerance: the error of d(closure time) (Voronoi 200) and its warm cost against the replay's
  rtol (the schedule recorded at 1e-10; `record(result, rtol=...)`).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
TIGHT = dict(rtol=1e-10, atol=1e-12)
H = 1e-4
THETA = (1.0, 3.6, 0.6)
T_MAX = 3.0


def _tissue(name):
    import vmjax

    if name == "hex225":
        return vmjax.make_wound(vmjax.hexagonal_tissue(15, 15), 1)
    if name == "voronoi200":
        return vmjax.make_wound(vmjax.voronoi_tissue(200, 3), 1)
    if name == "voronoi64":
        return vmjax.make_wound(vmjax.voronoi_tissue(64, 1), 1)
    raise ValueError(name)


def _ops(r):
    return [op for s in r.schedule for op in s.ops]


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-12)))


def _scaled(a, b):
    """max |a - b| relative to the largest |b| of each column (small entries do not dominate)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = np.maximum(np.max(np.abs(b), axis=0, keepdims=True), 1e-300)
    return float(np.max(np.abs(a - b) / scale))


# ---------------------------------------------------------------------------- accuracy
def _fd_outputs(tissue, params, ts, ref):
    import vmjax

    save = dict(save_ts=np.asarray(ts)) if len(ts) else {}
    r = vmjax.simulate(tissue, params, T_MAX, **save, **TIGHT)
    if _ops(r) != _ops(ref) or r.outcome != ref.outcome:
        raise RuntimeError("a perturbed run changed its schedule: the differences are invalid")
    t1 = [t for t, k, _ in r.t1_events if k == "t1" and t > 0]
    return np.concatenate([r.wound_perimeter[: len(ts)], [r.closure_time], t1])


def _accuracy_case(name, ts, cells, vertex_picks):
    import jax
    import jax.numpy as jnp

    import vmjax
    from vmjax.inference import exact_replay, record

    tissue = _tissue(name)
    theta = np.array(THETA)
    ref = vmjax.simulate(tissue, vmjax.Params(*theta), T_MAX, **TIGHT)
    rec = record(ref)
    real = np.arange(rec.capacity) < int(rec.n_rows)
    t1_rows = np.flatnonzero(real & (np.asarray(rec.op) == 1) & (np.asarray(rec.t_end) > 0))
    ts = jnp.asarray(ts)

    def outputs(o):
        return jnp.concatenate([o.wound_perimeter, o.closure_time[None], o.event_times[t1_rows]])

    def f_theta(th, mode):
        return outputs(exact_replay(rec, vmjax.Params(th[0], th[1], th[2]), ts, mode=mode))

    out = {"n_t1": int(ref.n_t1[-1]), "closure_time": ref.closure_time, "n_ts": int(ts.shape[0])}
    # Central differences of the whole forward model, one column per parameter.
    fd = []
    for i in range(3):
        e = np.zeros(3)
        e[i] = H
        up = _fd_outputs(tissue, vmjax.Params(*(theta + e)), ts, ref)
        dn = _fd_outputs(tissue, vmjax.Params(*(theta - e)), ts, ref)
        fd.append((up - dn) / (2 * H))
    fd = np.stack(fd, axis=1)
    jf = np.asarray(jax.jacfwd(lambda th: f_theta(th, "forward"))(jnp.asarray(theta)))
    jr = np.asarray(jax.jacrev(lambda th: f_theta(th, "reverse"))(jnp.asarray(theta)))
    n = int(ts.shape[0])
    groups = {
        "perimeter": slice(0, n),
        "closure_time": slice(n, n + 1),
        "t1_times": slice(n + 1, None),
    }
    out["theta"] = {
        g: {
            "forward_rel": _rel(jf[s], fd[s]),
            "reverse_rel": _rel(jr[s], fd[s]),
            "forward_scaled": _scaled(jf[s], fd[s]),
            "reverse_scaled": _scaled(jr[s], fd[s]),
        }
        for g, s in groups.items()
        if jf[s].size
    }
    out["dtau_dtheta"] = {
        "differences": fd[n].tolist(),
        "forward": jf[n].tolist(),
        "reverse": jr[n].tolist(),
    }
    out["forward_vs_reverse_rel"] = _rel(jf, jr)

    # Fixed schedule (vmjax.replay, T1 times held): dtau = -(dm/dtheta) / (dm/dt) at tau.
    tau = ref.closure_time

    def area(th, t):
        o = vmjax.replay(ref, vmjax.Params(th[0], th[1], th[2]), ts=jnp.array([t]))
        return o.wound_area[0]

    dm = np.asarray(jax.grad(area)(jnp.asarray(theta), tau))
    dmdt = (float(area(theta, tau - 1e-6)) - float(area(theta, tau - 3e-6))) / 2e-6
    out["dtau_dtheta"]["fixed_schedule"] = (-dm / dmdt).tolist()

    # Per-cell gamma and p0 (reverse mode, the closure time), a few cells next to the wound.
    nc = tissue.n_cells
    g0, p00 = jnp.full(nc, theta[0]), jnp.full(nc, theta[1])

    def closure_cells(g, p):
        return exact_replay(rec, vmjax.Params(g, p, theta[2]), mode="reverse").closure_time

    dg, dp = jax.grad(closure_cells, argnums=(0, 1))(g0, p00)
    per_cell = []
    for c in cells:
        for which, grad in (("gamma", dg), ("p0", dp)):
            e = np.zeros(nc)
            e[c] = H
            kw = dict(gamma=np.asarray(g0), p0=np.asarray(p00), lambda_w=theta[2])
            up = _fd_outputs(tissue, vmjax.Params(**{**kw, which: kw[which] + e}), [], ref)[0]
            dn = _fd_outputs(tissue, vmjax.Params(**{**kw, which: kw[which] - e}), [], ref)[0]
            d = (up - dn) / (2 * H)
            per_cell.append(
                {"cell": int(c), "param": which, "reverse": float(grad[c]), "differences": d}
            )
    out["per_cell_closure_time"] = per_cell
    out["per_cell_max_rel"] = max(
        abs(p["reverse"] - p["differences"]) / abs(p["differences"]) for p in per_cell
    )

    # Initial vertex coordinates: forward (jvp along each) and reverse (one gradient).
    x0 = jnp.asarray(tissue.vertices)

    def closure_x(x, mode):
        return exact_replay(rec, vmjax.Params(*theta), vertices=x, mode=mode).closure_time

    gx = np.asarray(jax.grad(lambda x: closure_x(x, "reverse"))(x0))
    verts = []
    for v, k in vertex_picks:
        d = np.zeros_like(tissue.vertices)
        d[v, k] = 1.0
        fwd = float(jax.jvp(lambda x: closure_x(x, "forward"), (x0,), (jnp.asarray(d),))[1])
        up = _fd_outputs(
            tissue.with_vertices(tissue.vertices + H * d), vmjax.Params(*theta), [], ref
        )[0]
        dn = _fd_outputs(
            tissue.with_vertices(tissue.vertices - H * d), vmjax.Params(*theta), [], ref
        )[0]
        verts.append(
            {
                "vertex": int(v),
                "coord": int(k),
                "forward": fwd,
                "reverse": float(gx[v, k]),
                "differences": (up - dn) / (2 * H),
            }
        )
    out["vertex_closure_time"] = verts
    return out


def accuracy():
    v64 = _tissue("voronoi64")
    w = list(v64.wound)
    wound_cells = [c for c, cell in enumerate(v64.cells) if set(cell) & set(w)][:3]
    v200 = _tissue("voronoi200")
    w2 = list(v200.wound)
    wound_cells2 = [c for c, cell in enumerate(v200.cells) if set(cell) & set(w2)][:2]
    fixed = int(np.flatnonzero(v64.fixed)[3])
    return {
        "voronoi64": _accuracy_case(
            "voronoi64", np.linspace(0.1, 2.3, 12), wound_cells, [(w[0], 0), (w[2], 1), (fixed, 0)]
        ),
        "voronoi200": _accuracy_case(
            "voronoi200", np.linspace(0.1, 1.9, 12), wound_cells2, [(w2[0], 0), (w2[3], 1)]
        ),
    }


# ---------------------------------------------------------------------------- diffrax
def diffrax_check():
    """Two segments of the 64-cell wound by hand: diffrax's derivatives of the event-ended solve
    against the implicit-function and saltation formulas from fixed-time solves."""
    import diffrax
    import jax
    import jax.numpy as jnp
    import optimistix as optx

    import vmjax
    from vmjax.dynamics import vector_field
    from vmjax.inference import record
    from vmjax.topology import Topology, t1_positions

    tissue = _tissue("voronoi64")
    ref = vmjax.simulate(tissue, vmjax.Params(*THETA), T_MAX, **TIGHT)
    rec = record(ref)
    solver, ctrl = rec.solver, rec.controller
    l_min = float(rec.l_min)
    topos = [
        Topology.from_arrays(
            {k: np.asarray(getattr(rec.topology, k))[i] for k in _fields()},
            rec.n_cells,
            device=True,
        )
        for i in (0, 1)
    ]
    edges = [(int(rec.verts[i, 0]), int(rec.verts[i, 1])) for i in (0, 1)]
    l_new = float(rec.l_new[0])
    y0 = jnp.asarray(tissue.vertices).T

    def g(y, e):
        d = y[:, e[1]] - y[:, e[0]]
        return d[0] ** 2 + d[1] ** 2 - l_min**2

    def solve(topo, y, t0, t1, params, e=None):
        event = None
        if e is not None:
            event = diffrax.Event(
                lambda t, y, args, **kw: g(y, e),
                root_finder=optx.Bisection(rtol=1e-10, atol=1e-10, flip=True),
                direction=False,
            )
        sol = diffrax.diffeqsolve(
            diffrax.ODETerm(vector_field),
            solver,
            t0,
            t1,
            None,
            y,
            args=(topo, params),
            stepsize_controller=ctrl,
            event=event,
            max_steps=100_000,
            adjoint=diffrax.ForwardMode(),
            saveat=diffrax.SaveAt(t1=True),
        )
        return sol.ts[-1], sol.ys[-1]

    def params_of(th):
        return vmjax.Params(th[0], th[1], th[2])

    def t1_map(y, e):
        pu, pv = t1_positions(y[:, e[0]], y[:, e[1]], l_new)
        return y.at[:, e[0]].set(pu).at[:, e[1]].set(pv)

    # diffrax: both segments chained, the second starting at the traced first event time.
    def chained(th):
        p = params_of(th)
        tau1, y1 = solve(topos[0], y0, 0.0, T_MAX, p, edges[0])
        tau2, y2 = solve(topos[1], t1_map(y1, edges[0]), tau1, T_MAX, p, edges[1])
        return tau1, y1, tau2, y2

    th = jnp.asarray(THETA)
    tau1, y1, tau2, y2 = chained(th)
    (dtau1, dy1, dtau2, dy2) = jax.jacfwd(chained)(th)
    f = lambda topo, y: vector_field(None, y, (topo, params_of(th)))  # noqa: E731

    # By hand. Segment 1: dy/dtheta at the fixed time tau1, then the implicit function theorem.
    tau1c, tau2c = float(tau1), float(tau2)
    dy_fixed = jax.jacfwd(lambda t: solve(topos[0], y0, 0.0, tau1c, params_of(t))[1])(th)
    grad_g1 = jax.grad(g)(y1, edges[0])
    f1 = f(topos[0], y1)
    dtau1_hand = -jnp.tensordot(grad_g1, dy_fixed, axes=2) / jnp.sum(grad_g1 * f1)
    dy1_hand = dy_fixed + f1[..., None] * dtau1_hand
    # Across the T1 map, then segment 2 from the fixed time tau1 with that tangent.
    y_plus = t1_map(y1, edges[0])
    jmap = jax.jacfwd(lambda y: t1_map(y, edges[0]))(y1)  # (2, V, 2, V)
    f_plus = f(topos[1], y_plus)
    dyp = jnp.tensordot(jmap, dy1_hand, axes=2) - f_plus[..., None] * dtau1_hand

    def seg2_fixed(t, yp):
        return solve(topos[1], yp, tau1c, tau2c, params_of(t))[1]

    # d y(tau2; tau1 fixed)/dtheta along the total tangent: one jvp per parameter.
    cols = []
    for i in range(3):
        e = jnp.zeros(3).at[i].set(1.0)
        cols.append(jax.jvp(seg2_fixed, (th, y_plus), (e, dyp[..., i]))[1])
    dy2_fixed = jnp.stack(cols, axis=-1)
    grad_g2 = jax.grad(g)(y2, edges[1])
    f2 = f(topos[1], y2)
    dtau2_hand = -jnp.tensordot(grad_g2, dy2_fixed, axes=2) / jnp.sum(grad_g2 * f2)
    dy2_hand = dy2_fixed + f2[..., None] * dtau2_hand
    mobile = np.asarray(topos[0].mobile) > 0

    def state_rel(a, b):
        a, b = np.asarray(a)[:, mobile], np.asarray(b)[:, mobile]
        return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))

    return {
        "tau1": tau1c,
        "tau2": tau2c,
        "dtau1": {
            "diffrax": np.asarray(dtau1).tolist(),
            "formula": np.asarray(dtau1_hand).tolist(),
            "rel": _rel(dtau1, dtau1_hand),
        },
        "dy_at_event1_rel": state_rel(dy1, dy1_hand),
        "dtau2": {
            "diffrax": np.asarray(dtau2).tolist(),
            "formula": np.asarray(dtau2_hand).tolist(),
            "rel": _rel(dtau2, dtau2_hand),
        },
        "dy_at_event2_rel": state_rel(dy2, dy2_hand),
        "note": "diffrax: chained event-ended solves, second t0 = traced tau1 (ForwardMode); "
        "formula: fixed-time solves + implicit function theorem + saltation across the T1 map",
    }


def _fields():
    from vmjax.topology import TOPOLOGY_FIELDS

    return TOPOLOGY_FIELDS


# ---------------------------------------------------------------------------- costs
def _timed(fn, repeat):
    import jax

    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - t0
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        ts.append(time.perf_counter() - t0)
    return first, statistics.median(ts), min(ts)


def costs_case(name, repeat, rtol):
    """One case in this (fresh) process: compile and warm times."""
    import jax
    import jax.numpy as jnp

    import vmjax
    from vmjax.inference import exact_replay, record

    tissue = _tissue(name)
    p = vmjax.Params(*THETA)
    atol = rtol * 1e-2
    out = {"case": name, "replay_rtol": rtol}
    first, med, mn = _timed(lambda: vmjax.simulate(tissue, p, T_MAX).t, repeat)
    default = vmjax.simulate(tissue, p, T_MAX)
    out["simulate_default"] = {
        "first_s": first,
        "median_s": med,
        "min_s": mn,
        "steps": default.n_steps,
    }
    _, med, mn = _timed(lambda: vmjax.simulate(tissue, p, T_MAX, rtol=rtol, atol=atol).t, repeat)
    res = vmjax.simulate(tissue, p, T_MAX, rtol=rtol, atol=atol)
    out["simulate_same_tol"] = {"median_s": med, "min_s": mn, "steps": res.n_steps}
    out["n_t1"], out["closure_time"] = int(res.n_t1[-1]), res.closure_time
    rec = record(res)
    ts = jnp.linspace(0.05, 0.95 * res.closure_time, 40)

    def curve(th):
        o = exact_replay(rec, vmjax.Params(th[0], th[1], th[2]), ts)
        return jnp.concatenate([o.wound_perimeter, o.closure_time[None]])

    def loss(th):
        o = exact_replay(rec, vmjax.Params(th[0], th[1], th[2]), ts, mode="reverse")
        return jnp.sum(o.wound_perimeter**2) + o.closure_time

    th = jnp.asarray(THETA)
    jac = jax.jit(jax.jacfwd(curve))
    first, med, mn = _timed(lambda: jac(th), repeat)
    out["jacfwd_curve"] = {"first_s": first, "median_s": med, "min_s": mn}
    prim = jax.jit(curve)
    first, med, mn = _timed(lambda: prim(th), repeat)
    out["primal_replay"] = {"first_s": first, "median_s": med, "min_s": mn}
    grad = jax.jit(jax.grad(loss))
    first, med, mn = _timed(lambda: grad(th), max(3, repeat // 3))
    out["grad_loss"] = {"first_s": first, "median_s": med, "min_s": mn}
    out["ratio_jacfwd_to_simulate_same_tol"] = (
        out["jacfwd_curve"]["median_s"] / out["simulate_same_tol"]["median_s"]
    )
    out["ratio_jacfwd_to_simulate_default"] = (
        out["jacfwd_curve"]["median_s"] / out["simulate_default"]["median_s"]
    )
    return out


def costs(repeat):
    rows = []
    for name in ("hex225", "voronoi200"):
        for rtol in (1e-5, 1e-8):
            cmd = [
                sys.executable,
                __file__,
                "--costs-case",
                name,
                "--rtol",
                str(rtol),
                "--repeat",
                str(repeat),
            ]
            r = subprocess.run(cmd, capture_output=True, text=True, check=True)
            rows.append(json.loads(r.stdout.strip().splitlines()[-1]))
            print(json.dumps(rows[-1]), flush=True)
    return rows


# ---------------------------------------------------------------------------- tolerance
def tolerance(repeat):
    out = {}
    for name in ("voronoi64", "voronoi200"):
        out[name] = _tolerance_case(name, repeat)
    return out


def _tolerance_case(name, repeat):
    import jax
    import jax.numpy as jnp

    import vmjax
    from vmjax.inference import INVALID, exact_replay, record

    tissue = _tissue(name)
    theta = np.array(THETA)
    ref = vmjax.simulate(tissue, vmjax.Params(*theta), T_MAX, **TIGHT)
    fd = []
    for i in range(3):
        e = np.zeros(3)
        e[i] = H
        up = _fd_outputs(tissue, vmjax.Params(*(theta + e)), [], ref)[0]
        dn = _fd_outputs(tissue, vmjax.Params(*(theta - e)), [], ref)[0]
        fd.append((up - dn) / (2 * H))
    rows = []
    for rtol in (1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10):
        rec = record(ref, rtol=rtol, atol=rtol * 1e-2)

        def closure(th, rec=rec):
            return exact_replay(rec, vmjax.Params(th[0], th[1], th[2])).closure_time

        jac = jax.jit(jax.jacfwd(closure))
        th = jnp.asarray(theta)
        _, med, _ = _timed(lambda jac=jac, th=th: jac(th), repeat)
        J = np.asarray(jac(th))
        o = exact_replay(rec)
        # Does simulate itself keep the schedule at this tolerance?
        own = vmjax.simulate(tissue, vmjax.Params(*theta), T_MAX, rtol=rtol, atol=rtol * 1e-2)
        rows.append(
            {
                "rtol": rtol,
                "atol": rtol * 1e-2,
                "dtau": J.tolist(),
                "rel_err": (np.abs(J - fd) / np.abs(fd)).tolist(),
                "valid": bool(o.valid),
                "reason": INVALID.describe(o.reason),
                "simulate_same_schedule": _ops(own) == _ops(ref),
                "jacfwd_median_s": med,
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    return {"differences": fd, "rows": rows}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=10)
    ap.add_argument("--out", default=str(HERE / "results" / "exact.json"))
    ap.add_argument("--only", choices=["accuracy", "diffrax", "costs", "tolerance"], default=None)
    ap.add_argument("--costs-case", default=None)
    ap.add_argument("--rtol", type=float, default=1e-8)
    args = ap.parse_args(argv)
    if args.costs_case:
        print(json.dumps(costs_case(args.costs_case, args.repeat, args.rtol)))
        return None

    import jax

    from vmjax._util import versions

    out = {}
    if Path(args.out).exists() and args.only:
        out = json.loads(Path(args.out).read_text())
    sections = [args.only] if args.only else ["accuracy", "diffrax", "tolerance", "costs"]
    for s in sections:
        t0 = time.perf_counter()
        if s == "accuracy":
            out[s] = accuracy()
        elif s == "diffrax":
            out[s] = diffrax_check()
        elif s == "tolerance":
            out[s] = tolerance(args.repeat)
        else:
            out[s] = costs(args.repeat)
        print(f"{s}: {time.perf_counter() - t0:.1f} s", flush=True)
        print(json.dumps(out[s], indent=1, default=float)[:4000], flush=True)
    out["benchmark"] = "exact derivatives of simulate (vmjax.inference.exact_replay)"
    out["machine"] = {
        "platform": platform.platform(),
        "cpus": os.cpu_count(),
        "python": sys.version.split()[0],
        "backend": jax.default_backend(),
        "load_average": os.getloadavg(),
        **versions(),
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2, default=float) + "\n")
    return out


if __name__ == "__main__":
    main()
