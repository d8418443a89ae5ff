"""`vmjax reproduce`: the paper's figures and fitted laws, beside the printed values."""

from __future__ import annotations

import argparse
import os

from ._common import enable_compilation_cache, set_cpu_devices


def add_reproduce_parser(sub) -> None:
    p = sub.add_parser(
        "reproduce",
        help="regenerate the paper's Figs. 1-6 and fitted laws, with a report against the paper",
        description="Regenerate the paper's Figs. 1-6 (the networks; the mean-field energy and "
        "regimes; the (p0, lambda_W) diagrams of the hexagonal N_W = 1 and 10 and the Voronoi "
        "networks with T1s on and off; perimeter traces; threshold and closure-time fits) and "
        "write REPORT.md and summary.json, which set each printed law beside vmjax's fit with "
        "standard errors and the mean-field prediction, and say what differs. --quick (the "
        "default) takes coarser grids and 3 Voronoi networks (about 1,450 runs, a "
        "few minutes on 2 cores); --full is the paper's resolution with 10 networks (about "
        "9,900 runs). Sweeps are written as they run; --resume continues. --out must be a new "
        "or empty folder, or one that reproduce wrote in the same mode.",
    )
    g = p.add_mutually_exclusive_group()
    g.add_argument("--quick", dest="mode", action="store_const", const="quick",
                   help="coarser grids, 3 Voronoi networks (the default)")  # fmt: skip
    g.add_argument("--full", dest="mode", action="store_const", const="full",
                   help="the paper's resolution, 10 Voronoi networks")  # fmt: skip
    p.add_argument("--out", required=True, help="output folder (figures, data, REPORT.md): new, "
                   "empty, or one reproduce wrote in the same mode")  # fmt: skip
    p.add_argument("--resume", action="store_true",
                   help="continue the reproduce run in --out (same mode)")  # fmt: skip
    p.add_argument("--no-progress", dest="progress", action="store_false",
                   help="no progress output")  # fmt: skip
    p.set_defaults(func=_cmd_reproduce, mode="quick")


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from ..reproduce import STUDIES
    from ..reproduce.internal import check_out

    # Before JAX starts (`set_cpu_devices`) and before anything is written; `reproduce` checks
    # again for callers of the API.
    check_out(args.out, args.mode, args.resume, STUDIES)
    set_cpu_devices(os.cpu_count() or 1)
    enable_compilation_cache()
    from ..reproduce import reproduce

    res = reproduce(args.out, mode=args.mode, resume=args.resume, progress=args.progress)
    t = res.summary["timings"]["total_s"]
    print(f"wrote {res.report} and summary.json, {len(res.figures)} figures ({t:.0f} s)")
    for st in res.summary["studies"].values():
        on, paper = st["t1_on"], st["paper"]
        got = "no line" if on["A"] is None else f"{on['A']:.3f} ({on['B']:.3f} - p0)"
        print(f"  {paper['equation']} {st['title']}: paper {paper['A']} ({paper['B']} - p0), "
              f"vmjax {got}")  # fmt: skip
    return 0
