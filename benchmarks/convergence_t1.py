"""Convergence of results in the T1 lengths: closure times as l_min (and l_new = sqrt(3) l_min)
shrink, on irregular networks where T1s matter. Justifies the defaults in docs/simulate.md.

    python benchmarks/convergence_t1.py [--seeds 5] [--out benchmarks/results/convergence_t1.json]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--out", default=str(HERE / "results" / "convergence_t1.json"))
    args = ap.parse_args(argv)
    import vmjax

    base = 0.05 / math.sqrt(math.pi)
    factors = [2.0, 1.0, 0.5, 0.25]
    cases = [(3.6, 0.6), (3.7, 0.4), (3.8, 0.3)]
    rows = []
    for seed in range(args.seeds):
        tissue = vmjax.make_wound(vmjax.voronoi_tissue(225, seed), 1)
        for p0, lw in cases:
            for f in factors:
                r = vmjax.simulate(
                    tissue,
                    vmjax.Params(1.429, p0, lw),
                    10.0,
                    l_min=base * f,
                    l_new=math.sqrt(3) * base * f,
                )
                rows.append(
                    dict(
                        seed=seed,
                        p0=p0,
                        lambda_w=lw,
                        l_min=base * f,
                        factor=f,
                        outcome=r.outcome,
                        closure_time=r.closure_time,
                        n_t1=int(r.n_t1[-1]),
                        area_final=float(r.wound_area[-1]),
                    )
                )
                print(rows[-1])
    summary = []
    for p0, lw in cases:
        for f in factors:
            sel = [r for r in rows if r["p0"] == p0 and r["lambda_w"] == lw and r["factor"] == f]
            ref = [r for r in rows if r["p0"] == p0 and r["lambda_w"] == lw and r["factor"] == 0.25]
            d = [
                abs(a["closure_time"] - b["closure_time"]) / b["closure_time"]
                for a, b in zip(sel, ref)
                if a["closure_time"] is not None and b["closure_time"] is not None
            ]
            same = sum(a["outcome"] == b["outcome"] for a, b in zip(sel, ref))
            summary.append(
                dict(
                    p0=p0,
                    lambda_w=lw,
                    factor=f,
                    l_min=base * f,
                    same_outcome_as_finest=f"{same}/{len(sel)}",
                    max_rel_closure_time_diff=max(d) if d else None,
                    mean_n_t1=float(np.mean([r["n_t1"] for r in sel])),
                )
            )
            print(summary[-1])
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(dict(rows=rows, summary=summary), fh, indent=1)


if __name__ == "__main__":
    main()
