"""Time of the paper's Fig. 4a sweep (496 runs) with `vmjax.sweep`, compilation included, against
a hand-written single-core numba explicit-Euler sweep of the same grid, in the same run.

    python benchmarks/bench_sweep.py [--repeat 2] [--devices 2]
        [--out benchmarks/results/sweep.json]

Case (issue 4): 225-cell hexagonal tissue, N_W = 1, gamma = 1.429, p0 = 2.90..3.80 step 0.03,
lambda_W = 0..1.5 step 0.1 (31 x 16 = 496 runs), t_max = 10; vmjax with T1s on, explicit Euler
dt = 0.01 (its default for sweeps); numba with the same step and stopping rules (closed below
1/64 of the initial area, open above 2x, else t_max) and no T1s.

Each vmjax repetition is a fresh Python process, so its time includes tracing and compilation:
`cold` with an empty persistent compilation cache, `warm` with the cache the cold run filled
(what a user's second sweep costs; the child sets `EQX_ON_ERROR=nan` as `vmjax sweep` does, so
that the compiled round has no host callback and can be cached). The process's `import vmjax`
is timed apart. The numba sweep
is timed after its JIT compilation (also reported), interleaved with the vmjax runs. Ratios are
vmjax sweep time / numba sweep time of the same repetition.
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

P0 = "2.90:3.80:0.03"
LAMBDA = "0:1.5:0.1"

_CHILD = r"""
import json, os, sys, time
t0 = time.perf_counter()
import jax
jax.config.update("jax_num_cpu_devices", int(sys.argv[1]))
jax.config.update("jax_compilation_cache_dir", sys.argv[2])
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
import numpy as np
import vmjax
from vmjax.cli._sweep import parse_values
t_import = time.perf_counter() - t0
tissue = vmjax.make_wound(vmjax.hexagonal_tissue(15, 15), 1)
grid = dict(gamma=[1.429], p0=parse_values("p0", sys.argv[3]),
            lambda_w=parse_values("lambda_w", sys.argv[4]))
t1 = time.perf_counter()
res = vmjax.sweep(tissue, grid, 10.0, t1=True)
t_sweep = time.perf_counter() - t1
print(json.dumps(dict(
    t_import=t_import, t_sweep=t_sweep, devices=len(jax.local_devices()),
    outcome=[str(o) for o in res.table["outcome"]],
    closure_time=[None if not np.isfinite(c) else float(c) for c in res.table["closure_time"]],
    n_t1=int(res.table["n_t1"].sum()), n_steps=int(res.table["n_steps"].sum()),
    p0=res.table["p0"].tolist(), lambda_w=res.table["lambda_w"].tolist())))
"""


def _load_reference():
    spec = importlib.util.spec_from_file_location("_numba_reference", HERE / "_numba_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _vmjax_run(devices, cache_dir):
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    env["EQX_ON_ERROR"] = "nan"  # as `vmjax sweep` sets it: the compiled round is cacheable
    t = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(devices), cache_dir, P0, LAMBDA],
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    wall = time.perf_counter() - t
    if out.returncode != 0:
        raise RuntimeError(out.stderr[-3000:])
    d = json.loads(out.stdout.strip().splitlines()[-1])
    d["t_process"] = wall
    return d


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--devices", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", default=str(HERE / "results" / "sweep.json"))
    args = ap.parse_args(argv)

    import vmjax
    from vmjax.cli._sweep import parse_values

    ref = _load_reference()
    tissue = vmjax.make_wound(vmjax.hexagonal_tissue(15, 15), 1)
    p0s, lams = parse_values("p0", P0), parse_values("lambda_w", LAMBDA)
    P, L = np.meshgrid(p0s, lams, indexing="ij")
    gammas = np.full(P.size, 1.429)
    net = tissue.to_dict()
    packed = ref.pack(net)
    x0 = np.asarray(net["vertices"], dtype=np.float64)

    def numba_sweep():
        return ref.euler_sweep(x0, *packed, gammas, P.ravel(), L.ravel(), 0.01, 1000, 1 / 64, 2.0)

    t = time.perf_counter()
    numba_sweep()
    numba_compile = time.perf_counter() - t

    reps = []
    for r in range(args.repeat):
        with tempfile.TemporaryDirectory() as cache:
            t = time.perf_counter()
            nb = numba_sweep()
            t_numba = time.perf_counter() - t
            cold = _vmjax_run(args.devices, cache)
            warm = _vmjax_run(args.devices, cache)
            t = time.perf_counter()
            numba_sweep()
            t_numba2 = time.perf_counter() - t
        t_nb = 0.5 * (t_numba + t_numba2)
        reps.append(dict(numba_s=[t_numba, t_numba2], cold=cold, warm=warm, t_numba_mean=t_nb))
        print(
            f"rep {r}: numba {t_numba:.2f}/{t_numba2:.2f} s | vmjax cold {cold['t_sweep']:.2f} s "
            f"(x{cold['t_sweep'] / t_nb:.2f}), warm {warm['t_sweep']:.2f} s "
            f"(x{warm['t_sweep'] / t_nb:.2f}); import {cold['t_import']:.2f} s",
            flush=True,
        )

    # Agreement of outcomes and closure times with the numba reference (no T1s there).
    codes = {0: "partial", 1: "closed", 2: "open", 3: "failed"}
    nb_out = [codes[int(c)] for c in nb[0]]
    vm = reps[-1]["warm"]
    order = np.lexsort((np.asarray(vm["lambda_w"]), np.asarray(vm["p0"])))
    vm_out = [vm["outcome"][i] for i in order]
    vm_ct = np.array(
        [np.nan if vm["closure_time"][i] is None else vm["closure_time"][i] for i in order]
    )
    nb_ct = np.asarray(nb[1], dtype=float)
    both = np.isfinite(vm_ct) & np.isfinite(nb_ct)
    agree = float(np.mean([a == b for a, b in zip(vm_out, nb_out)]))
    rel = np.abs(vm_ct[both] - nb_ct[both]) / nb_ct[both]

    def med(key, sub="t_sweep"):
        return statistics.median(r[key][sub] for r in reps)

    ratio_cold = statistics.median(r["cold"]["t_sweep"] / r["t_numba_mean"] for r in reps)
    ratio_warm = statistics.median(r["warm"]["t_sweep"] / r["t_numba_mean"] for r in reps)
    result = dict(
        case="Fig. 4a grid: hex 225 cells, N_W=1, gamma=1.429, p0 2.90..3.80/0.03, "
        "lambda_W 0..1.5/0.1 (496 runs), t_max=10; vmjax T1 on, Euler dt=0.01",
        devices=args.devices,
        repeat=args.repeat,
        numba_compile_s=numba_compile,
        numba_sweep_s_median=statistics.median(t for r in reps for t in r["numba_s"]),
        vmjax_cold_sweep_s_median=med("cold"),
        vmjax_warm_sweep_s_median=med("warm"),
        vmjax_import_s_median=med("cold", "t_import"),
        vmjax_cold_process_s_median=med("cold", "t_process"),
        ratio_cold_median=ratio_cold,
        ratio_warm_median=ratio_warm,
        target_ratio=2.0,
        outcome_agreement_with_numba=agree,
        closure_time_rel_diff_max=float(rel.max()) if rel.size else None,
        vmjax_n_t1=vm["n_t1"],
        vmjax_member_steps=vm["n_steps"],
        repetitions=[
            dict(
                numba_s=r["numba_s"],
                cold_sweep_s=r["cold"]["t_sweep"],
                warm_sweep_s=r["warm"]["t_sweep"],
                import_s=r["cold"]["t_import"],
            )
            for r in reps
        ],
        machine=dict(
            python=platform.python_version(), platform=platform.platform(), cpus=os.cpu_count()
        ),
        date=time.strftime("%Y-%m-%d %H:%M"),
    )
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(result, f, indent=2)
        f.write("\n")
    print(json.dumps({k: v for k, v in result.items() if k != "repetitions"}, indent=2))


if __name__ == "__main__":
    main()
