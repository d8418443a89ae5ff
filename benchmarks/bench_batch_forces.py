"""Cost per system-step of batched force evaluations (explicit Euler in a jitted `fori_loop`)
for the layouts vmjax can use, against one system in a loop, in the same run.

    python benchmarks/bench_batch_forces.py [--batch 8 32 128]
        [--out benchmarks/results/batch_forces.json]

Case: 225-cell hexagonal tissue with a one-cell wound, float64, 200 Euler steps per call.
Layouts: `single` (one system), `naive_vmap` (`jax.vmap` of the single-system force),
`shared` (one topology, batch on the last axis: `vmjax.physics.internal.shared_forces`, what
a sweep uses while members share their network), `flat` (each member its own topology, laid
out as one disjoint network: `vmjax.physics.internal.flat_forces`, after T1s or across
networks) and `lax_map`.
Each is timed 7 times interleaved; the median per system-step is reported.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
N_STEPS = 200


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, nargs="+", default=[8, 32, 128])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--out", default=str(HERE / "results" / "batch_forces.json"))
    args = ap.parse_args(argv)

    import jax
    import jax.numpy as jnp

    from vmjax.dynamics import vector_field
    from vmjax.physics.internal import flat_forces, shared_forces
    from vmjax.topology import tissue_topology

    def _single_forces(y, topo, params):
        return vector_field(0.0, y, (topo, params))

    import vmjax

    tissue = vmjax.make_wound(vmjax.hexagonal_tissue(15, 15), 1)
    topo = tissue_topology(tissue)
    x = jnp.asarray(np.array(tissue.vertices).T)

    def loop(f):
        @jax.jit
        def run(y, *a):
            return jax.lax.fori_loop(0, N_STEPS, lambda i, y: y + 0.01 * f(y, *a), y)

        return run

    results = {}
    for b in args.batch:
        # One Params with batched leaves (built under vmap, as the sweep's members are).
        par = jax.vmap(vmjax.Params)(
            jnp.full(b, 1.429), jnp.linspace(3.0, 3.8, b), jnp.full(b, 0.1), jnp.ones(b)
        )
        y = jnp.broadcast_to(x, (b,) + x.shape)
        tb = jax.tree.map(lambda a, b=b: jnp.broadcast_to(a, (b,) + jnp.shape(a)), topo)
        p1 = vmjax.Params(1.429, 3.4, 0.1)
        cases = {
            "single": (loop(_single_forces), (x, topo, p1), 1),
            "naive_vmap": (
                loop(jax.vmap(_single_forces, in_axes=(0, None, 0))),
                (y, topo, par),
                b,
            ),
            "shared": (loop(shared_forces), (y, topo, par), b),
            "flat": (loop(flat_forces), (y, tb, par), b),
            "lax_map": (
                loop(lambda y, t, p: jax.lax.map(lambda q: _single_forces(q[0], t, q[1]), (y, p))),
                (y, topo, par),
                b,
            ),
        }
        for f, a, _ in cases.values():
            jax.block_until_ready(f(*a))
        times = {k: [] for k in cases}
        for _ in range(args.repeat):
            for k, (f, a, _) in cases.items():
                t = time.perf_counter()
                jax.block_until_ready(f(*a))
                times[k].append(time.perf_counter() - t)
        row = {k: statistics.median(v) / N_STEPS / cases[k][2] * 1e6 for k, v in times.items()}
        results[str(b)] = row
        print(
            f"batch {b}: " + ", ".join(f"{k} {v:.1f}" for k, v in row.items()) + " us/system-step"
        )
    out = dict(
        case="hex 225 cells, N_W=1, float64, explicit Euler in fori_loop, us per system-step",
        results=results,
        machine=dict(
            python=platform.python_version(),
            platform=platform.platform(),
            cpus=os.cpu_count(),
            jax=jax.__version__,
        ),
        date=time.strftime("%Y-%m-%d %H:%M"),
    )
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(out, f, indent=2)
        f.write("\n")


if __name__ == "__main__":
    main()
