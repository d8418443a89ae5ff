"""Inverse fitting (`vmjax.fit`, vertex model) against the route a user would take instead:
`scipy.optimize.least_squares` with 2-point finite-difference Jacobians over the numba
reference simulator (`_numba_reference.euler_curve`), same data, start and tolerance.

    python benchmarks/bench_fit.py [--repeat 3] [--out benchmarks/results/fit.json]
    python benchmarks/bench_fit.py --only ramp [--repeat 1]   # the ramp case of issue 18

Case (issue 9): gamma, p0 and lambda_W fitted to a 40-point wound perimeter curve of the
225-cell hexagonal wound (N_W = 1), made by `simulate` at (1, 3.55, 0.7) (rtol 1e-10) on
t in [0, 0.95 tau] (tau = 1.38, no T1s before closure) with 1% Gaussian noise (seed 0), from
the start (1.15, 3.2, 0.8) (10-15% off), unit weights. Both sides fit the logarithms of the
parameters (positivity), stop at 1e-6 relative change of the parameters and the cost
(optimistix LM rtol = atol = 1e-6; scipy `method="lm"`, xtol = ftol = 1e-6).

"Same tolerance" is the forward model's accuracy: the largest relative error of the 40
perimeter samples against the rtol-1e-10 run. Each side is timed at two settings: numba's
Euler at its default dt = 0.01 (error 2.8e-3) and at dt = 3e-4 (8.5e-5), vmjax at the fit's
default rtol 1e-8 (9e-7) and at rtol 1e-6 (5e-5). The like-for-like pair is the one with
errors below 1e-4 (numba dt 3e-4, vmjax rtol 1e-6); all four are in the JSON.

- cold: each fit in a fresh process, imports and compilation included (numba's JIT on one
  side; JAX's tracing and XLA compilation, no persistent cache, on the other);
- warm: a second fit in the same process, from the same start;
- first compilation: vmjax's first fit less its warm fit;
- Jacobian: one warm `jax.jacfwd` of the 40 perimeter samples w.r.t. the 3 parameters through
  `exact_replay` against one warm `simulate` at the same tolerance;
- vmjax alone on the 200-cell Voronoi wound (seed 3, T1s on the way), same protocol.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
TRUTH = (1.0, 3.55, 0.7)
START = (1.15, 3.2, 0.8)
NAMES = ("gamma", "p0", "lambda_w")
N_POINTS = 40
NOISE = 0.01
NUMBA_DT = {"default": 1e-2, "matched": 3e-4}
VMJAX_RTOL = {"default": 1e-8, "matched": 1e-6}


def _timing_fields(t_import, first, warm) -> dict:
    """The first and warm fits' times (the first compilation: the first less the fastest warm)."""
    return {
        "import_s": t_import,
        "first_fit_s": first,
        "warm_fit_s": warm,
        "first_compilation_s": first - min(warm) if warm else None,
    }


def _fit_fields(res) -> dict:
    """What a benchmark row keeps of a `FitResult`."""
    return {
        "estimates": res.estimates,
        "stderr": res.stderr,
        "cost": res.cost,
        "status": res.status,
        "converged": res.converged,
        "n_iterations": res.n_iterations,
        "n_rerecords": res.n_rerecords,
    }


def _first_and_warm(vmjax, data, tissue, kw, repeat_warm):
    """One fit from a cold start and `repeat_warm` more: `(first result, last result, the first
    one's seconds, the warm ones' seconds)`."""
    t0 = time.perf_counter()
    res = vmjax.fit(data, tissue, **kw)
    first = time.perf_counter() - t0
    again, warm = res, []
    for _ in range(repeat_warm):
        t0 = time.perf_counter()
        again = vmjax.fit(data, tissue, **kw)
        warm.append(time.perf_counter() - t0)
    return res, again, first, warm


def _numba_module():
    spec = importlib.util.spec_from_file_location("_numba_reference", HERE / "_numba_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _tissue(case):
    import vmjax

    if case == "hex225":
        return vmjax.make_wound(vmjax.hexagonal_tissue(15, 15), 1)
    if case == "voronoi200":
        return vmjax.make_wound(vmjax.voronoi_tissue(200, 3), 1)
    raise ValueError(case)


def make_data(case, folder) -> Path:
    """The synthetic curve, written once for both sides: `folder/case.json` (the tissue) and
    `folder/case.npz` (`t`, `y`, the exact curve `clean`, `n_t1` before the last sample)."""
    import vmjax

    tissue = _tissue(case)
    truth = vmjax.Params(*TRUTH)
    run = vmjax.simulate(tissue, truth, 5.0, rtol=1e-10, atol=1e-12)
    t = np.linspace(0.0, 0.95 * run.closure_time, N_POINTS)
    exact = vmjax.simulate(tissue, truth, 5.0, rtol=1e-10, atol=1e-12, save_ts=t)
    clean = np.asarray(exact.wound_perimeter[:N_POINTS])
    y = clean * (1 + NOISE * np.random.default_rng(0).standard_normal(N_POINTS))
    n_t1 = sum(1 for tt, kind, _ in run.t1_events if kind == "t1" and 0 < tt <= t[-1])
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tissue.save(folder / f"{case}.json")
    np.savez(folder / f"{case}.npz", t=t, y=y, clean=clean, n_t1=n_t1)
    return folder


def _load(case, folder):
    d = np.load(Path(folder) / f"{case}.npz")
    return Path(folder) / f"{case}.json", d["t"], d["y"], d["clean"], int(d["n_t1"])


# ------------------------------------------------------------------------------ one fit
def _fit_vmjax(case, folder, rtol, repeat_warm, cache=None):
    t_import = time.perf_counter()
    if cache:  # as `vmjax fit` does: a persistent XLA cache (filled by an earlier run)
        os.environ.setdefault("EQX_ON_ERROR", "nan")
    import jax

    if cache:
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    import jax.numpy as jnp

    import vmjax
    from vmjax.inference import FitData, exact_replay, record

    t_import = time.perf_counter() - t_import
    path, t, y, clean, n_t1 = _load(case, folder)
    tissue = vmjax.load_tissue(path)
    data = FitData.from_arrays(t, perimeter=y)
    kw = dict(fit=NAMES, start=dict(zip(NAMES, START)), rtol=rtol)
    res, again, first, warm = _first_and_warm(vmjax, data, tissue, kw, repeat_warm)
    # Forward-model accuracy at this tolerance, and one Jacobian against one simulate.
    opts = dict(rtol=rtol, atol=rtol * 1e-2)
    truth = vmjax.Params(*TRUTH)
    at = vmjax.simulate(tissue, truth, 5.0, save_ts=t, **opts)
    model_error = float(np.max(np.abs(at.wound_perimeter[:N_POINTS] - clean) / clean))
    run = vmjax.simulate(tissue, truth, float(1.5 * t[-1]), **opts)
    rec = record(run)
    ts = jnp.asarray(t)

    @jax.jit
    def jac(th):
        return jax.jacfwd(
            lambda q: exact_replay(rec, vmjax.Params(q[0], q[1], q[2]), ts).wound_perimeter
        )(th)

    th = jnp.asarray(TRUTH)
    jac(th).block_until_ready()
    t_jac, t_sim = [], []
    for _ in range(5):
        t0 = time.perf_counter()
        jac(th).block_until_ready()
        t_jac.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        vmjax.simulate(tissue, truth, float(1.5 * t[-1]), **opts)
        t_sim.append(time.perf_counter() - t0)
    return {
        **_timing_fields(t_import, first, warm),
        **_fit_fields(res),
        "warm_same_estimates": bool(
            all(
                (a is None and b is None) or abs(a - b) <= 1e-8 * max(1.0, abs(a))
                for a, b in ((res.estimates[n], again.estimates[n]) for n in NAMES)
            )
        )
        if repeat_warm
        else None,
        "identifiability": res.identifiability.summary(),
        "model_error": model_error,
        "n_t1_in_window": n_t1,
        "jacobian_s": statistics.median(t_jac),
        "simulate_s": statistics.median(t_sim),
        "jacobian_over_simulate": statistics.median(t_jac) / statistics.median(t_sim),
        "estimates_error": {
            n: None if res.estimates[n] is None else res.estimates[n] - tr
            for n, tr in zip(NAMES, TRUTH)
        },
    }


def _fit_scipy(case, folder, dt, repeat_warm):
    t_import = time.perf_counter()
    from scipy.optimize import least_squares

    nr = _numba_module()
    t_import = time.perf_counter() - t_import
    path, t, y, clean, _ = _load(case, folder)
    network = json.loads(path.read_text())
    packed = nr.pack(network)
    x0 = np.ascontiguousarray(network["vertices"], dtype=np.float64)
    n_runs = [0]

    def residuals(u):
        g, p, lw = np.exp(u)
        n_runs[0] += 1
        perim, _ = nr.euler_curve(x0, *packed, g, p, lw, dt, t)
        return perim - y

    def one_fit():
        n_runs[0] = 0
        return least_squares(
            residuals, np.log(START), jac="2-point", method="lm", xtol=1e-6, ftol=1e-6
        )

    t0 = time.perf_counter()
    sol = one_fit()  # numba's compilation happens in the first residual
    first = time.perf_counter() - t0
    runs = n_runs[0]
    warm = []
    for _ in range(repeat_warm):
        t0 = time.perf_counter()
        one_fit()
        warm.append(time.perf_counter() - t0)
    theta = np.exp(sol.x)
    jac = sol.jac / theta  # d r / d theta
    cost = 0.5 * float(np.sum(sol.fun**2))
    dof = max(N_POINTS - 3, 1)
    cov = np.linalg.pinv(jac.T @ jac) * (2 * cost / dof)
    perim, _ = nr.euler_curve(x0, *packed, *TRUTH, dt, t)
    return {
        "import_s": t_import,
        "first_fit_s": first,
        "warm_fit_s": warm,
        "estimates": dict(zip(NAMES, theta.tolist())),
        "stderr_pinv": dict(zip(NAMES, np.sqrt(np.abs(np.diag(cov))).tolist())),
        "singular_values": np.linalg.svd(jac, compute_uv=False).tolist(),
        "cost": cost,
        "status": sol.message,
        "converged": bool(sol.success),
        "n_simulations": runs,
        "nfev": int(sol.nfev),
        "model_error": float(np.max(np.abs(perim - clean) / clean)),
    }


# ------------------------------------------------------------------------------ the ramp case
# Issue 18: a 20-point recoil-then-closure area curve of the 225-cell hexagonal tissue (relaxed
# intact for 2.5 tau_mu, then a 10-cell wound) under Ramp(0, 2, 2, 0.5) at p0 = 3.55
# (docs/model.md section 9: a recoil of 22% at t = 1.7), in seconds (108 s per tau_mu, the
# wing disc's scale), up to t = 15 tau_mu (the area at 20% of the first; the first T1 comes at
# 16.7, so both models, vmjax with T1s and the numba reference without, are the same on the
# data's window), 1% noise (of the first value); free p0, lambda_1, t_on, t_ramp and the
# time scale (lambda_0 = 0, gamma = 1.429 fixed) from a start 10-15% off, unit weights.
RAMP_TRUTH = dict(p0=3.55, lambda_1=2.0, t_on=2.0, t_ramp=0.5, time_scale=108.0)
RAMP_START = dict(p0=3.25, lambda_1=2.3, t_on=2.3, t_ramp=0.57, time_scale=95.0)
RAMP_NAMES = tuple(RAMP_TRUTH)
RAMP_POINTS, RAMP_T_END, RAMP_GAMMA = 20, 15.0, 1.429
NUMBA_RAMP_DT = {"default": 1e-2, "matched": 5e-4}


def _ramp_tissue():
    import vmjax

    hexa = vmjax.hexagonal_tissue(15, 15)
    relaxed = vmjax.relax(hexa, vmjax.Params(RAMP_GAMMA, RAMP_TRUTH["p0"], 0.0), 2.5)
    return vmjax.make_wound(relaxed, 10)


def make_ramp_data(folder) -> Path:
    """The ramp case's curve (`folder/ramp.npz`: `t` in seconds, `y`, the exact `clean`) and
    its tissue (`folder/ramp.json`)."""
    import vmjax

    tissue = _ramp_tissue()
    tr = RAMP_TRUTH
    params = vmjax.Params(RAMP_GAMMA, tr["p0"], vmjax.Ramp(0.0, tr["lambda_1"], tr["t_on"],
                                                          tr["t_ramp"]))  # fmt: skip
    ts = np.linspace(0.0, RAMP_T_END, RAMP_POINTS)
    run = vmjax.simulate(tissue, params, RAMP_T_END, save_ts=ts, rtol=1e-10, atol=1e-12)
    clean = np.asarray(run.wound_area[:RAMP_POINTS])
    y = clean + NOISE * clean[0] * np.random.default_rng(0).standard_normal(RAMP_POINTS)
    n_t1 = sum(1 for t, kind, _ in run.t1_events if kind == "t1" and t <= RAMP_T_END)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tissue.save(folder / "ramp.json")
    np.savez(folder / "ramp.npz", t=ts * tr["time_scale"], y=y, clean=clean, n_t1=n_t1)
    return folder


def _fit_vmjax_ramp(folder, rtol, repeat_warm, profile_points=15):
    t_import = time.perf_counter()
    import vmjax
    from vmjax.inference import FitData

    t_import = time.perf_counter() - t_import
    d = np.load(Path(folder) / "ramp.npz")
    tissue = vmjax.load_tissue(Path(folder) / "ramp.json")
    data = FitData.from_arrays(d["t"], area=d["y"])
    kw = dict(tension="ramp", fit=RAMP_NAMES[:4], time_unit="s", start=RAMP_START, rtol=rtol,
              fixed=dict(gamma=RAMP_GAMMA, lambda_0=0.0), n_starts=1)  # fmt: skip
    res, again, first, warm = _first_and_warm(vmjax, data, tissue, kw, repeat_warm)
    t0 = time.perf_counter()
    prof = again.profile("t_on", n=profile_points)
    t_profile = time.perf_counter() - t0
    return {
        **_timing_fields(t_import, first, warm),
        "profile_s": t_profile,
        "profile_points": len(prof["grid"]),
        "profile": prof,
        **_fit_fields(res),
    }


def _fit_scipy_ramp(folder, dt, repeat_warm):
    t_import = time.perf_counter()
    from scipy.optimize import least_squares

    nr = _numba_module()
    t_import = time.perf_counter() - t_import
    d = np.load(Path(folder) / "ramp.npz")
    network = json.loads((Path(folder) / "ramp.json").read_text())
    packed = nr.pack(network)
    x0 = np.ascontiguousarray(network["vertices"], dtype=np.float64)
    t, y = d["t"], d["y"]
    n_runs = [0]

    def natural(u):
        return np.exp(u[0]), np.exp(u[1]), u[2], np.exp(u[3]), np.exp(u[4])

    def residuals(u):
        p0, l1, on, width, s = natural(u)
        n_runs[0] += 1
        _, area = nr.euler_curve_ramp(x0, *packed, RAMP_GAMMA, p0, 0.0, l1, on, width, dt, t / s)
        return area - y

    st = RAMP_START
    u0 = np.array([np.log(st["p0"]), np.log(st["lambda_1"]), st["t_on"], np.log(st["t_ramp"]),
                   np.log(st["time_scale"])])  # fmt: skip

    def one_fit():
        n_runs[0] = 0
        return least_squares(residuals, u0, jac="2-point", method="lm", xtol=1e-6, ftol=1e-6)

    t0 = time.perf_counter()
    sol = one_fit()
    first = time.perf_counter() - t0
    runs = n_runs[0]
    warm = []
    for _ in range(repeat_warm):
        t0 = time.perf_counter()
        one_fit()
        warm.append(time.perf_counter() - t0)
    tr = RAMP_TRUTH
    _, area = nr.euler_curve_ramp(x0, *packed, RAMP_GAMMA, tr["p0"], 0.0, tr["lambda_1"],
                                  tr["t_on"], tr["t_ramp"], dt, t / tr["time_scale"])  # fmt: skip
    return {
        "import_s": t_import,
        "first_fit_s": first,
        "warm_fit_s": warm,
        "estimates": dict(zip(RAMP_NAMES, map(float, natural(sol.x)))),
        "cost": 0.5 * float(np.sum(sol.fun**2)),
        "status": sol.message,
        "converged": bool(sol.success),
        "n_simulations": runs,
        "model_error": float(np.max(np.abs(area - d["clean"]) / d["clean"][0])),
    }


def _spawn_ramp(side, folder, setting, warm) -> dict:
    cmd = [sys.executable, __file__, "--child", side, "--case", "ramp", "--data", str(folder),
           "--setting", repr(setting), "--warm", str(warm)]  # fmt: skip
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ))
    if proc.returncode != 0:
        raise RuntimeError(f"{side} ramp failed:\n{proc.stderr[-4000:]}")
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")][-1]
    out = json.loads(line[len("RESULT ") :])
    out["process_s"] = time.perf_counter() - t0
    return out


def ramp_benchmark(folder, repeat: int, warm: int) -> dict:
    """The ramp case, side by side: vmjax (rtol 1e-6 and 1e-8) and scipy + numba (dt 1e-2 and
    5e-4), `repeat` fresh processes each, interleaved; ratios of medians."""
    if not (Path(folder) / "ramp.npz").exists():
        subprocess.run([sys.executable, "-c", "import sys; sys.path.insert(0, sys.argv[1]); "
                        "import bench_fit; bench_fit.make_ramp_data(sys.argv[2])", str(HERE),
                        str(folder)], check=True)  # fmt: skip
    plan = [("scipy", f"scipy_{k}", dt) for k, dt in NUMBA_RAMP_DT.items()]
    plan += [("vmjax", f"vmjax_{k}", r) for k, r in VMJAX_RTOL.items()]
    runs: dict = {}
    load = [os.getloadavg()[0]]
    for r in range(repeat):
        for side, key, setting in plan:
            print(f"ramp round {r + 1}/{repeat}: {key} ({setting:g})", flush=True)
            runs.setdefault(key, []).append(_spawn_ramp(side, folder, setting, warm))
            load.append(os.getloadavg()[0])
    table = {}
    for key, items in runs.items():
        table[key] = {
            "cold_fit_s": statistics.median(x["import_s"] + x["first_fit_s"] for x in items),
            "warm_fit_s": statistics.median(min(x["warm_fit_s"]) for x in items),
            "estimates": items[0]["estimates"],
            "cost": items[0]["cost"],
            "converged": items[0]["converged"],
        }
        if key.startswith("vmjax"):
            table[key]["first_compilation_s"] = statistics.median(
                x["first_compilation_s"] for x in items
            )
            table[key]["profile_s"] = statistics.median(x["profile_s"] for x in items)
            table[key]["profile_over_warm_fit"] = table[key]["profile_s"] / table[key]["warm_fit_s"]
            table[key]["n_rerecords"] = items[0]["n_rerecords"]
        else:
            table[key]["model_error"] = items[0]["model_error"]
            table[key]["n_simulations"] = items[0]["n_simulations"]
    ratios = {}
    for v, s in (("matched", "matched"), ("default", "default"), ("default", "matched")):
        a, b = table[f"vmjax_{v}"], table[f"scipy_{s}"]
        ratios[f"vmjax_{v}/scipy_{s}"] = {
            "warm": a["warm_fit_s"] / b["warm_fit_s"],
            "cold": a["cold_fit_s"] / b["cold_fit_s"],
        }
    return {
        "case": dict(truth=RAMP_TRUTH, start=RAMP_START, n_points=RAMP_POINTS, t_end=RAMP_T_END,
                     noise=NOISE, numba_dt=NUMBA_RAMP_DT, vmjax_rtol=VMJAX_RTOL),
        "summary": table,
        "ratios": ratios,
        "targets": {"warm": 0.5, "cold": 2.0, "first_compilation_s": 6.0,
                    "profile_over_warm_fit": 15.0},
        "load_average": {"min": min(load), "max": max(load)},
        "runs": runs,
    }  # fmt: skip


# ------------------------------------------------------------------------------ driver
def _child(args) -> None:
    if args.case == "ramp":
        if args.side == "vmjax":
            out = _fit_vmjax_ramp(args.data, args.setting, args.warm)
        else:
            out = _fit_scipy_ramp(args.data, args.setting, args.warm)
    elif args.side == "vmjax":
        out = _fit_vmjax(args.case, args.data, args.setting, args.warm, args.cache)
    else:
        out = _fit_scipy(args.case, args.data, args.setting, args.warm)
    print("RESULT " + json.dumps(out, default=float))


def _spawn(side, case, folder, setting, warm, cache=None) -> dict:
    cmd = [sys.executable, __file__, "--child", side, "--case", case, "--data", str(folder),
           "--setting", repr(setting), "--warm", str(warm)]  # fmt: skip
    if cache:
        cmd += ["--cache", str(cache)]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ))
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{side} {case} failed:\n{proc.stderr[-4000:]}")
    line = [x for x in proc.stdout.splitlines() if x.startswith("RESULT ")][-1]
    out = json.loads(line[len("RESULT ") :])
    out["process_s"] = wall
    return out


def _versions() -> dict:
    import importlib.metadata as md

    names = ("jax", "jaxlib", "diffrax", "optimistix", "equinox", "numba", "scipy", "numpy")
    return {n: md.version(n) for n in names}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="fresh processes per side and setting")
    ap.add_argument("--warm", type=int, default=2, help="warm fits after the first, per process")
    ap.add_argument("--out", default=str(HERE / "results" / "fit.json"))
    ap.add_argument("--child", choices=("vmjax", "scipy"))
    ap.add_argument("--case", default="hex225")
    ap.add_argument("--setting", type=float)
    ap.add_argument("--cache", help="persistent XLA cache folder (vmjax side)")
    ap.add_argument("--data", help="folder of the synthetic curves (made once, then shared)")
    ap.add_argument("--only", choices=("ramp",), help="only the ramp case (issue 18), into the "
                    "'ramp' entry of --out (the rest of the file kept)")  # fmt: skip
    args = ap.parse_args(argv)
    if args.child:
        args.side = args.child
        return _child(args)
    folder = Path(args.data or tempfile.mkdtemp(prefix="vmjax-bench-fit-"))
    if args.only == "ramp":
        out = Path(args.out)
        result = json.loads(out.read_text()) if out.exists() else {}
        result["ramp"] = ramp_benchmark(folder, args.repeat, args.warm)
        result["ramp"]["machine"] = dict(platform=platform.platform(), cpus=os.cpu_count(),
                                         versions=_versions())  # fmt: skip
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(result, indent=1, default=float) + "\n")
        r = result["ramp"]
        print(json.dumps({k: r[k] for k in ("summary", "ratios", "load_average")}, indent=1,
                         default=float))  # fmt: skip
        return None
    for case in ("hex225", "voronoi200"):
        if not (folder / f"{case}.npz").exists():
            print(f"making the data of {case} in {folder}", flush=True)
            subprocess.run([sys.executable, "-c", "import sys; sys.path.insert(0, sys.argv[1]); "
                            "import bench_fit; bench_fit.make_data(sys.argv[2], sys.argv[3])",
                            str(HERE), case, str(folder)], check=True)  # fmt: skip

    runs = {}
    # Interleaved: one process of each side and setting in turn, `repeat` rounds.
    plan = [("scipy", s, dt) for s, dt in NUMBA_DT.items()]
    plan += [("vmjax", s, rtol) for s, rtol in VMJAX_RTOL.items()]
    plan += [("vmjax", "cached", VMJAX_RTOL["matched"])]
    cache = folder / "jax-cache"
    for r in range(args.repeat + 1):
        for side, name, setting in plan:
            key = f"{side}_{name}"
            if r == args.repeat and name != "cached":
                continue
            if r == 0 and name == "cached":  # fills the cache; not counted
                _spawn(side, "hex225", folder, setting, 0, cache)
                continue
            print(f"round {r + 1}/{args.repeat}: {key} ({setting:g})", flush=True)
            use = cache if name == "cached" else None
            runs.setdefault(key, []).append(_spawn(side, "hex225", folder, setting, args.warm, use))
    print("vmjax alone: voronoi200", flush=True)
    voronoi = [_spawn("vmjax", "voronoi200", folder, VMJAX_RTOL["default"], args.warm)]

    def summary(items):
        first = [x["import_s"] + x["first_fit_s"] for x in items]
        warm = [min(x["warm_fit_s"]) for x in items if x["warm_fit_s"]]
        proc = [x["process_s"] for x in items]
        out = {
            "cold_process_s": statistics.median(proc),
            "cold_fit_s": statistics.median(first),
            "warm_fit_s": statistics.median(warm) if warm else None,
            "model_error": items[0]["model_error"],
            "estimates": items[0]["estimates"],
            "cost": items[0]["cost"],
            "converged": items[0]["converged"],
        }
        if "first_compilation_s" in items[0]:
            out["first_compilation_s"] = statistics.median(x["first_compilation_s"] for x in items)
            out["jacobian_over_simulate"] = statistics.median(
                x["jacobian_over_simulate"] for x in items
            )
        return out

    table = {k: summary(v) for k, v in runs.items()}
    ratios = {}
    pairs = (("matched", "matched"), ("default", "default"), ("default", "matched"),
             ("cached", "matched"))  # fmt: skip
    for v_name, s_name in pairs:
        v, s = table[f"vmjax_{v_name}"], table[f"scipy_{s_name}"]
        ratios[f"vmjax_{v_name}/scipy_{s_name}"] = {
            "warm": v["warm_fit_s"] / s["warm_fit_s"],
            "cold": v["cold_fit_s"] / s["cold_fit_s"],
        }
    result = {
        "case": dict(
            truth=dict(zip(NAMES, TRUTH)),
            start=dict(zip(NAMES, START)),
            n_points=N_POINTS,
            noise=NOISE,
            numba_dt=NUMBA_DT,
            vmjax_rtol=VMJAX_RTOL,
        ),  # fmt: skip
        "summary": table,
        "ratios": ratios,
        "targets": {
            "warm": 0.5,
            "cold": 2.0,
            "jacobian_over_simulate": 2.0,
            "first_compilation_s": 6.0,
        },  # fmt: skip
        "voronoi200": {"summary": summary(voronoi), "runs": voronoi},
        "runs": runs,
        "machine": dict(
            platform=platform.platform(),
            cpus=os.cpu_count(),
            python=platform.python_version(),
            versions=_versions(),
        ),  # fmt: skip
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=1, default=float) + "\n")
    print(json.dumps({"summary": table, "ratios": ratios}, indent=1, default=float))


if __name__ == "__main__":
    main()
