"""Time to simulate one 225-cell hexagonal wound to t = 10 with vmjax's defaults, against a
hand-written numba explicit Euler (dt = 0.01, 1000 steps) of the same energy, in the same run.

    python benchmarks/bench_simulate.py [--repeat 30] [--out benchmarks/results/simulate.json]

Case (issue 2): gamma = 1.429, p0 = 3.7, lambda_W = 0.05, N_W = 1, where the wound shrinks slowly
and neither closes nor opens by t = 10. Both are timed after compilation (second call onwards),
interleaved A/B so that machine noise hits both alike; the ratio of medians is the figure of
merit. Compile times are reported separately.

`tension` (issue 17): the same wound under a wound tension that builds up in time,
`Ramp(0, 2 lambda_W, t_on=4, t_ramp=1)` (settled at t = 7, so the run has the open stop's gate
segment), against the constant `lambda_W`, interleaved in the same run, per accepted step, with
the default adaptive solver and with Euler at dt = 0.01 (the sweeps' fixed step). Target: at
most 1.1x the constant tension's cost per step.

`periodic` (issue 20): the same wound in the periodic hexagonal tissue of 224 cells (16 x 14,
even rows) against the fixed ring's 225, interleaved in the same run, per accepted step.
Target: at most 1.2x.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def _load_reference():
    spec = importlib.util.spec_from_file_location("_numba_reference", HERE / "_numba_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=30)
    ap.add_argument("--out", default=str(HERE / "results" / "simulate.json"))
    ap.add_argument("--p0", type=float, default=3.7)
    ap.add_argument("--lambda-w", type=float, default=0.05)
    ap.add_argument("--gamma", type=float, default=1.429)
    args = ap.parse_args(argv)

    import jax

    import vmjax

    ref = _load_reference()
    tissue = vmjax.make_wound(vmjax.hexagonal_tissue(15, 15), 1)
    params = vmjax.Params(args.gamma, args.p0, args.lambda_w)
    net = tissue.to_dict()
    packed = ref.pack(net)
    x0 = np.asarray(net["vertices"], dtype=np.float64)

    def run_numba():
        return ref.euler_run(
            x0.copy(), *packed, args.gamma, args.p0, args.lambda_w, 0.01, 1000, 1 / 64, 2.0, False
        )

    def run_vmjax():
        return vmjax.simulate(tissue, params, 10.0)

    t0 = time.perf_counter()
    run_numba()
    compile_numba = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = run_vmjax()
    compile_vmjax = time.perf_counter() - t0
    run_vmjax()

    tn, tv = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        out = run_numba()
        tn.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        res = run_vmjax()
        tv.append(time.perf_counter() - t0)
    steps_numba = int(out[1])
    med_n, med_v = statistics.median(tn), statistics.median(tv)
    result = {
        "benchmark": "simulate one 225-cell hexagonal wound to t=10",
        "case": {"gamma": args.gamma, "p0": args.p0, "lambda_w": args.lambda_w, "wound_cells": 1},
        "numba_euler": {
            "dt": 0.01,
            "steps": steps_numba,
            "median_s": med_n,
            "min_s": min(tn),
            "us_per_step": 1e6 * min(tn) / steps_numba,
            "compile_s": compile_numba,
        },
        "vmjax_default": {
            "solver": res.config["solver"],
            "rtol": res.config["rtol"],
            "steps": res.n_steps,
            "segments": len(res.schedule),
            "n_t1": int(res.n_t1[-1]),
            "outcome": res.outcome,
            "median_s": med_v,
            "min_s": min(tv),
            "us_per_step": 1e6 * min(tv) / max(res.n_steps, 1),
            "first_call_s": compile_vmjax,
        },
        "ratio_median": med_v / med_n,
        "ratio_min": min(tv) / min(tn),
        "target_ratio": 1.2,
        "repeat": args.repeat,
        "machine": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "python": sys.version.split()[0],
            "jax": jax.__version__,
            "backend": jax.default_backend(),
        },
    }
    result["tension"] = _tension_case(vmjax, tissue, args)
    result["periodic"] = _periodic_case(vmjax, tissue, params, args)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(result, f, indent=2)
    print(json.dumps({k: result[k] for k in ("numba_euler", "vmjax_default")}, indent=1))
    print(f"ratio vmjax/numba: median {result['ratio_median']:.3f}, min {result['ratio_min']:.3f}")
    for name, row in result["tension"]["solvers"].items():
        print(f"ramp / constant per step ({name}): median {row['ratio_per_step_median']:.3f}")
    for name, row in result["periodic"]["solvers"].items():
        print(f"periodic / fixed ring per step ({name}): median {row['ratio_per_step_median']:.3f}")
    return result


def _tension_case(vmjax, tissue, args):
    """Per-step cost of a ramped wound tension against the constant one (same run)."""
    ramp = vmjax.Ramp(0.0, 2.0 * args.lambda_w, 4.0, 1.0)
    cases = {
        "constant": (tissue, vmjax.Params(args.gamma, args.p0, args.lambda_w)),
        "ramp": (tissue, vmjax.Params(args.gamma, args.p0, ramp)),
    }
    solvers = {"default": {}, "euler_dt0.01": {"solver": "euler", "dt": 0.01}}
    return {
        "ramp": {"lambda_0": 0.0, "lambda_1": 2.0 * args.lambda_w, "t_on": 4.0, "t_ramp": 1.0},
        "solvers": _per_step_ab(vmjax, cases, args.repeat, solvers),
        "target_ratio_per_step": 1.1,
    }


def _per_step_ab(vmjax, cases, repeat, solvers):
    """Interleaved timings of `cases` `{name: (tissue, params)}`, per accepted step."""
    out = {}
    for sname, opts in solvers.items():
        for tissue, params in cases.values():  # compile every case first
            vmjax.simulate(tissue, params, 10.0, **opts)
        times = {k: [] for k in cases}
        res = {}
        for _ in range(repeat):
            for k, (tissue, params) in cases.items():
                t0 = time.perf_counter()
                res[k] = vmjax.simulate(tissue, params, 10.0, **opts)
                times[k].append(time.perf_counter() - t0)
        row = {}
        for k in cases:
            n = max(res[k].n_steps, 1)
            row[k] = {
                "steps": res[k].n_steps,
                "segments": len(res[k].schedule),
                "outcome": str(res[k].outcome),
                "median_s": statistics.median(times[k]),
                "us_per_step_median": 1e6 * statistics.median(times[k]) / n,
                "us_per_step_min": 1e6 * min(times[k]) / n,
            }
        a, b = list(cases)
        row["ratio_per_step_median"] = row[b]["us_per_step_median"] / row[a]["us_per_step_median"]
        row["ratio_per_step_min"] = row[b]["us_per_step_min"] / row[a]["us_per_step_min"]
        out[sname] = row
    return out


def _periodic_case(vmjax, tissue, params, args):
    """Per-step cost of the periodic 224-cell hexagonal wound against the fixed ring's."""
    periodic = vmjax.make_wound(vmjax.hexagonal_tissue(16, 14, periodic=True), 1)
    cases = {"fixed_ring": (tissue, params), "periodic": (periodic, params)}
    solvers = {"default": {}, "euler_dt0.01": {"solver": "euler", "dt": 0.01}}
    return {
        "tissues": {"fixed_ring": "15 x 15 = 225 cells", "periodic": "16 x 14 = 224 cells"},
        "solvers": _per_step_ab(vmjax, cases, args.repeat, solvers),
        "target_ratio_per_step": 1.2,
    }


if __name__ == "__main__":
    main()
