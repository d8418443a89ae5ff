"""Time of the paper's Fig. 4a sweep (496 runs) with `vmjax.sweep` from a cold start, against a
hand-written single-core numba explicit-Euler sweep of the same grid, in the same run; and
where the time goes. With `--voronoi`, the irregular sweep of issue 19 beside the hexagonal one;
with `--watch`, the accuracy watch and float32 against float64.

    python benchmarks/bench_sweep.py [--repeat 3] [--devices 2] [--voronoi] [--watch]
        [--out benchmarks/results/sweep.json]

Case (issue 4): 225-cell hexagonal tissue, N_W = 1, gamma = 1.429, p0 = 2.90..3.80 step 0.03,
lambda_W = 0..1.5 step 0.1 (31 x 16 = 496 runs), t_max = 10; vmjax with T1s on, explicit Euler
dt = 0.01 (its default for sweeps); numba with the same step and stopping rules (closed below
1/64 of the initial area, open above 2x, else t_max) and no T1s.

Each vmjax repetition is a fresh Python process (`cold`: an empty persistent compilation
cache; `warm`: the cache the cold run filled, what a user's second sweep costs; the child sets
`EQX_ON_ERROR=nan` as `vmjax sweep` does). The child times, apart: `import vmjax` (JAX's
import), the first use of the sweep stage (`import vmjax.sweeps`: equinox, diffrax, the
stages), and the `vmjax.sweep` call; "sweep" below is the stage import plus the call, and
"process" adds `import vmjax`. Inside the call, `jax.monitoring` gives the tracing and lowering
and the XLA compilation (or the cache's retrieval); `SweepResult.timing` the time inside the
rounds (less those: the run) and on the host between them. After the sweep the cold child
draws the four figures (`vmjax.analysis.sweep_figures`), as `vmjax sweep` does. The numba
sweep is timed after its JIT compilation (also reported), before and after each repetition;
ratios are against the mean of the two.

`--voronoi` (issue 19's table): two whole `vmjax sweep --no-figures` processes, interleaved,
`--repeat` times: the hexagonal Fig. 4a grid and 10 Voronoi networks (225 cells, 5 Lloyd
iterations, gamma 1.84) x 9 p0 (3.0..3.8) x 11 lambda_W (0..1), 990 runs with T1s,
`--invalid-tissue continue`; per member-step = wall time / the sum of `runs.csv`'s `n_steps`.
Then the Voronoi sweep once more through `vmjax.sweep` in a child, for where its time goes
(`SweepResult.timing`: the rounds, the host's work, the stops and their cost, the estimated
time the devices waited for the host).

`--watch`: the 10-cell wound of issue 19 (hexagonal 15 x 15, N_W = 10, p0 = 3.4, lambda_W =
5.5, dt = 0.01; an adaptive solve closes it at 2.7746 with 8 T1s) and the Fig. 4a grid in
float32 against float64 (outcomes run for run, closure times).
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
events = {}
def _listen(name, seconds, **kw):
    events[name] = events.get(name, 0.0) + seconds
jax.monitoring.register_event_duration_secs_listener(_listen)
import numpy as np
import vmjax
t_import = time.perf_counter() - t0
mode = sys.argv[5]
from vmjax.cli._sweep import parse_values
tissue = vmjax.make_wound(vmjax.hexagonal_tissue(15, 15), 1)
grid = dict(gamma=[1.429], p0=parse_values("p0", sys.argv[3]),
            lambda_w=parse_values("lambda_w", sys.argv[4]))
t1 = time.perf_counter()
import vmjax.sweeps
t_stages = time.perf_counter() - t1
t1 = time.perf_counter()
res = vmjax.sweep(tissue, grid, 10.0, t1=True)
t_call = time.perf_counter() - t1
t_figures = None
if mode == "cold":
    import tempfile
    from vmjax.analysis import sweep_figures
    with tempfile.TemporaryDirectory() as d:
        t1 = time.perf_counter()
        fig = sweep_figures(res.table, res.t, res.perimeter, d)
        t_figures = time.perf_counter() - t1
        assert not fig.skipped, fig.skipped
print(json.dumps(dict(
    t_import=t_import, t_stages=t_stages, t_call=t_call, t_sweep=t_stages + t_call,
    t_figures=t_figures, events=events, timing=res.timing,
    devices=len(jax.local_devices()),
    outcome=[str(o) for o in res.table["outcome"]],
    closure_time=[None if not np.isfinite(c) else float(c) for c in res.table["closure_time"]],
    n_t1=int(res.table["n_t1"].sum()), n_steps=int(res.table["n_steps"].sum()),
    restepped=int(np.sum(res.table["dt"] != 0.01)),
    flagged=int(np.sum(res.table["status"] != "ok")),
    p0=res.table["p0"].tolist(), lambda_w=res.table["lambda_w"].tolist())))
"""

_VORONOI = r"""
import json, sys, time
import jax
jax.config.update("jax_num_cpu_devices", int(sys.argv[1]))
import numpy as np
import vmjax
from vmjax.sweeps import NetworkSpec, build_networks
# The networks of `vmjax sweep --network voronoi --n-networks 10` (the one builder).
named = build_networks(NetworkSpec(network="voronoi", n_networks=10))
grid = dict(gamma=[1.84], p0=list(np.round(np.arange(3.0, 3.81, 0.1), 2)),
            lambda_w=list(np.round(np.arange(0.0, 1.01, 0.1), 2)))
t = time.perf_counter()
res = vmjax.sweep(named, grid, 10.0, t1=True, invalid_tissue="continue")
wall = time.perf_counter() - t
print(json.dumps(dict(
    wall_s=wall, timing=res.timing,
    n_runs=len(res), n_t1=int(res.table["n_t1"].sum()), n_steps=int(res.table["n_steps"].sum()),
    outcomes=res.counts(), failed=int(np.sum(res.table["outcome"] == "failed")))))
"""

_CLI_SWEEPS = {
    "hex": ["--p0", P0, "--lambda-w", LAMBDA],
    "voronoi": [
        "--network", "voronoi", "--n-networks", "10", "--gamma", "1.84",
        "--p0", "3.0:3.8:0.1", "--lambda-w", "0:1:0.1", "--invalid-tissue", "continue",
    ],
}  # fmt: skip

_WATCH = r"""
import json, sys
import jax
jax.config.update("jax_num_cpu_devices", int(sys.argv[1]))
import numpy as np
import vmjax
from vmjax.cli._sweep import parse_values
ten = vmjax.make_wound(vmjax.hexagonal_tissue(15, 15), 10)
row = vmjax.sweep(ten, dict(p0=[3.4], lambda_w=[5.5]), 10.0).rows()[0]
sim = vmjax.simulate(ten, vmjax.Params(1.429, 3.4, 5.5), 10.0, solver="euler", dt=0.01)
tissue = vmjax.make_wound(vmjax.hexagonal_tissue(15, 15), 1)
grid = dict(gamma=[1.429], p0=parse_values("p0", sys.argv[2]),
            lambda_w=parse_values("lambda_w", sys.argv[3]))
a = vmjax.sweep(tissue, grid, 10.0, dtype="float32")
b = vmjax.sweep(tissue, grid, 10.0)
rel = np.abs(a.table["closure_time"] - b.table["closure_time"]) / b.table["closure_time"]
print(json.dumps(dict(
    ten_cell=dict(outcome=str(row["outcome"]), closure_time=float(row["closure_time"]),
                  n_t1=int(row["n_t1"]), dt=float(row["dt"]), status=str(row["status"]),
                  simulate=dict(closure_time=sim.closure_time, n_t1=int(sim.n_t1[-1]),
                                dt=sim.config["dt"], status=sim.status)),
    float32=dict(outcome_agreement=float(np.mean(a.table["outcome"] == b.table["outcome"])),
                 closure_time_rel_diff_max=float(np.nanmax(rel)),
                 status_ok=bool(np.all(a.table["status"] == "ok"))))))
"""


def _cli_sweep(kind: str, devices: int) -> dict:
    """One whole `vmjax sweep --no-figures` process: wall time, member-steps, T1s."""
    import csv

    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ)
        env.pop("XLA_FLAGS", None)
        cli = [
            sys.executable,
            "-c",
            "import sys; from vmjax.cli import main; sys.exit(main())",
        ]
        cmd = [*cli, "sweep", *_CLI_SWEEPS[kind], "--no-figures"]
        cmd += ["--devices", str(devices), "--out", os.path.join(d, "s")]
        t = time.perf_counter()
        out = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
        wall = time.perf_counter() - t
        if out.returncode != 0:
            raise RuntimeError(out.stderr[-3000:])
        with open(os.path.join(d, "s", "runs.csv")) as f:
            rows = list(csv.DictReader(f))
    steps = sum(int(r["n_steps"]) for r in rows)
    return dict(
        wall_s=wall,
        runs=len(rows),
        member_steps=steps,
        n_t1=sum(int(r["n_t1"]) for r in rows),
        us_per_member_step=wall / steps * 1e6,
        load=os.getloadavg()[0],
    )


def _issue_table(repeat: int, devices: int) -> dict:
    """Issue 19's table: the hexagonal and the Voronoi sweep as whole processes, interleaved;
    then where the Voronoi sweep's time goes."""
    reps = []
    for r in range(repeat):
        hexa, vor = _cli_sweep("hex", devices), _cli_sweep("voronoi", devices)
        ratio = vor["us_per_member_step"] / hexa["us_per_member_step"]
        reps.append(dict(hex=hexa, voronoi=vor, ratio=ratio))
        print(
            f"table rep {r}: hex {hexa['wall_s']:.1f} s ({hexa['us_per_member_step']:.0f} us), "
            f"voronoi {vor['wall_s']:.1f} s ({vor['us_per_member_step']:.0f} us, "
            f"{vor['n_t1']} T1s): x{ratio:.2f}; load {os.getloadavg()[0]:.2f}",
            flush=True,
        )
    v = _child(_VORONOI, devices)
    tm = v["timing"]
    v.pop("t_process", None)
    v.update(
        host_fraction=tm["host_s"] / v["wall_s"],
        device_wait_fraction=tm["idle_s"] / v["wall_s"],
        stop_cost_ms=1e3 * tm["stops_s"] / max(tm["stops"], 1),
    )
    print(json.dumps(v, indent=2), flush=True)
    return dict(
        case="issue 19's table: `vmjax sweep --no-figures` processes; hex: the Fig. 4a grid "
        "(496 runs, T1s on); voronoi: 10 Voronoi networks (225 cells, 5 Lloyd iterations), "
        "gamma 1.84, p0 3.0:3.8:0.1, lambda_W 0:1:0.1 (990 runs), --invalid-tissue continue",
        repetitions=reps,
        ratio_median=statistics.median(r["ratio"] for r in reps),
        target_ratio=2.0,
        voronoi_timing=v,
        target_device_wait_fraction=0.15,
    )


def _load_reference():
    spec = importlib.util.spec_from_file_location("_numba_reference", HERE / "_numba_reference.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _child(code, *args):
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    env["EQX_ON_ERROR"] = "nan"  # as `vmjax sweep` sets it: the compiled round is cacheable
    t = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", code, *map(str, args)],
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


def _breakdown(d) -> dict:
    """Where a child's time went (seconds)."""
    ev, timing = d["events"], d["timing"]
    trace = ev.get("/jax/core/compile/jaxpr_trace_duration", 0.0) + ev.get(
        "/jax/core/compile/jaxpr_to_mlir_module_duration", 0.0
    )
    compile_ = ev.get("/jax/core/compile/backend_compile_duration", 0.0)
    cache = ev.get("/jax/compilation_cache/cache_retrieval_time_sec", 0.0)
    return dict(
        import_vmjax=d["t_import"],
        import_stages=d["t_stages"],
        trace=trace,
        compile=compile_,
        cache_retrieval=cache,
        # The first round's call includes the tracing and compilation.
        run=timing["rounds_s"] - trace - compile_ - cache,
        host=timing["host_s"],
        host_stops=timing["stops_s"],
        rounds=timing["rounds"],
        figures=d["t_figures"],
    )


def _arguments(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--devices", type=int, default=os.cpu_count() or 1)
    ap.add_argument(
        "--voronoi", action="store_true", help="also issue 19's table (the 990-run Voronoi sweep)"
    )
    ap.add_argument(
        "--watch", action="store_true", help="also the accuracy watch and float32 against float64"
    )
    ap.add_argument("--out", default=str(HERE / "results" / "sweep.json"))
    return ap.parse_args(argv)


def _agreement(nb, vm) -> tuple[float, np.ndarray]:
    """Outcomes and closure times of a vmjax child against the numba reference (no T1s
    there): the fraction of equal outcomes, and the closure times' relative differences."""
    codes = {0: "partial", 1: "closed", 2: "open", 3: "failed"}
    nb_out = [codes[int(c)] for c in nb[0]]
    order = np.lexsort((np.asarray(vm["lambda_w"]), np.asarray(vm["p0"])))
    vm_out = [vm["outcome"][i] for i in order]
    vm_ct = np.array(
        [np.nan if vm["closure_time"][i] is None else vm["closure_time"][i] for i in order]
    )
    nb_ct = np.asarray(nb[1], dtype=float)
    both = np.isfinite(vm_ct) & np.isfinite(nb_ct)
    agree = float(np.mean([a == b for a, b in zip(vm_out, nb_out)]))
    return agree, np.abs(vm_ct[both] - nb_ct[both]) / nb_ct[both]


def main(argv=None):
    args = _arguments(argv)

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
    nb = numba_sweep()
    numba_compile = time.perf_counter() - t
    numba_steps = int(np.sum(nb[2]))

    reps = []
    for r in range(args.repeat):
        with tempfile.TemporaryDirectory() as cache:
            t = time.perf_counter()
            nb = numba_sweep()
            t_numba = time.perf_counter() - t
            runs = {m: _child(_CHILD, args.devices, cache, P0, LAMBDA, m) for m in ("cold", "warm")}
            t = time.perf_counter()
            numba_sweep()
            t_numba2 = time.perf_counter() - t
        t_nb = 0.5 * (t_numba + t_numba2)
        cold, warm = runs["cold"], runs["warm"]
        reps.append(dict(numba_s=[t_numba, t_numba2], t_numba_mean=t_nb, **runs))
        print(
            f"rep {r}: numba {t_numba:.2f}/{t_numba2:.2f} s | vmjax sweep cold "
            f"{cold['t_sweep']:.2f} s (x{cold['t_sweep'] / t_nb:.2f}; with import "
            f"x{(cold['t_sweep'] + cold['t_import']) / t_nb:.2f}), warm {warm['t_sweep']:.2f} s "
            f"(x{warm['t_sweep'] / t_nb:.2f}); figures {cold['t_figures']:.2f} s; "
            f"load {os.getloadavg()[0]:.2f}",
            flush=True,
        )

    vm = reps[-1]["warm"]
    agree, rel = _agreement(nb, vm)

    def med(f):
        return statistics.median(f(r) for r in reps)

    def med_breakdown(kind):
        rows = [_breakdown(r[kind]) for r in reps]
        return {
            k: statistics.median(row[k] for row in rows) for k in rows[0] if rows[0][k] is not None
        }

    numba_med = med(lambda r: r["t_numba_mean"])
    run_cold = med_breakdown("cold")["run"]
    steps = vm["n_steps"]
    result = dict(
        case="Fig. 4a grid: hex 225 cells, N_W=1, gamma=1.429, p0 2.90..3.80/0.03, "
        "lambda_W 0..1.5/0.1 (496 runs), t_max=10; vmjax T1 on, Euler dt=0.01",
        devices=args.devices,
        repeat=args.repeat,
        numba_compile_s=numba_compile,
        numba_sweep_s_median=numba_med,
        vmjax_cold_sweep_s_median=med(lambda r: r["cold"]["t_sweep"]),
        vmjax_cold_process_s_median=med(lambda r: r["cold"]["t_sweep"] + r["cold"]["t_import"]),
        vmjax_warm_sweep_s_median=med(lambda r: r["warm"]["t_sweep"]),
        vmjax_import_s_median=med(lambda r: r["cold"]["t_import"]),
        ratio_cold_median=med(lambda r: r["cold"]["t_sweep"] / r["t_numba_mean"]),
        ratio_cold_with_import_median=med(
            lambda r: (r["cold"]["t_sweep"] + r["cold"]["t_import"]) / r["t_numba_mean"]
        ),
        ratio_warm_median=med(lambda r: r["warm"]["t_sweep"] / r["t_numba_mean"]),
        ratio_run_median=med(lambda r: _breakdown(r["warm"])["run"] / r["t_numba_mean"]),
        figures_s_median=med(lambda r: r["cold"]["t_figures"]),
        target_ratio=2.0,
        breakdown_cold_median=med_breakdown("cold"),
        breakdown_warm_median=med_breakdown("warm"),
        run_us_per_member_step=run_cold / steps * 1e6,
        numba_us_per_member_step=numba_med / numba_steps * 1e6,
        outcome_agreement_with_numba=agree,
        closure_time_rel_diff_max=float(rel.max()) if rel.size else None,
        vmjax_n_t1=vm["n_t1"],
        # The accuracy watch on the grid (issue 19: at most 2% of the rows).
        restepped_rows=vm["restepped"],
        flagged_rows=vm["flagged"],
        vmjax_member_steps=steps,
        numba_member_steps=numba_steps,
        repetitions=[
            dict(
                numba_s=r["numba_s"],
                cold=_breakdown(r["cold"]) | dict(sweep=r["cold"]["t_sweep"]),
                warm=_breakdown(r["warm"]) | dict(sweep=r["warm"]["t_sweep"]),
            )
            for r in reps
        ],
        load_average=os.getloadavg(),
        machine=dict(
            python=platform.python_version(),
            platform=platform.platform(),
            cpus=os.cpu_count(),
            jax=importlib.metadata.version("jax"),
        ),
        date=time.strftime("%Y-%m-%d %H:%M"),
    )
    if args.voronoi:
        result["issue_19_table"] = _issue_table(args.repeat, args.devices)
    if args.watch:
        w = _child(_WATCH, args.devices, P0, LAMBDA)
        w.pop("t_process", None)
        result["watch"] = w
        print(json.dumps(w, indent=2), flush=True)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(result, f, indent=2)
        f.write("\n")
    print(json.dumps({k: v for k, v in result.items() if k != "repetitions"}, indent=2))


if __name__ == "__main__":
    import importlib.metadata

    main()
