"""`vmjax sensitivity`: exact derivatives of a run's closure time and wound curves."""

from __future__ import annotations

import argparse
import json
import sys

from ._common import check_writable, enable_compilation_cache
from ._simulate import add_model_flags, add_network_flags, add_run_flags, build_tissue

__all__ = ["add_sensitivity_parser"]


def add_sensitivity_parser(sub) -> None:
    """Add the `sensitivity` command to an argparse `subparsers` object."""
    p = sub.add_parser(
        "sensitivity",
        help="exact derivatives of the closure time and wound curves",
        description=(
            "Differentiate one run (the flags of `vmjax simulate`) with respect to gamma, p0, "
            "lambda_W: the derivative of what simulate computes, including how every T1 time "
            "and the closure time move. Prints a table; --json prints the numbers."
        ),
    )
    add_network_flags(p)
    add_model_flags(p)
    add_run_flags(p)
    p.add_argument(
        "--wrt", default="gamma,p0,lambda_w", help="parameters, comma-separated (gamma,p0,lambda_w)"
    )
    p.add_argument(
        "--ts", default=None, help="sample times START:STOP:STEP or a,b,c (40 up to the end)"
    )
    p.add_argument("--mode", choices=("forward", "reverse"), default="forward")
    p.add_argument("--fd-check", action="store_true", help="also central differences of simulate")
    p.add_argument("--out", default=None, help="folder for sensitivity.json and its figure")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=_cmd_sensitivity)


def _cmd_sensitivity(args: argparse.Namespace) -> int:
    import vmjax

    from ._simulate import params_from_args
    from ._sweep import parse_values

    params = params_from_args(args)
    if args.out is not None:
        check_writable(args.out)
    wrt = tuple(s.strip() for s in args.wrt.split(","))
    if any(not s for s in wrt):
        raise ValueError(f"--wrt {args.wrt!r}: an empty item (a stray comma?)")
    ts = None if args.ts is None else parse_values("ts", args.ts)
    tissue, _ = build_tissue(args, params)
    enable_compilation_cache()  # a second run skips most of the compilation
    kw = {k: getattr(args, k) for k in ("l_min", "l_new", "solver", "dt") if getattr(args, k)}
    sens = vmjax.sensitivity(
        tissue,
        params,
        args.t_max,
        wrt=wrt,
        ts=ts,
        mode=args.mode,
        fd_check=args.fd_check,
        t1=args.t1,
        closure_ratio=args.closure_ratio,
        open_ratio=args.open_ratio,
        measure=args.measure,
        allow_unphysical=args.allow_unphysical,
        invalid_tissue=args.invalid_tissue,
        **kw,
    )
    summary = sens.summary()
    summary["version"] = vmjax.__version__
    if args.out is not None:
        from ..analysis import plot_sensitivity
        from ._outputs import write_summary

        write_summary(args.out, "sensitivity", summary, lambda: plot_sensitivity(sens))
    if args.json:
        json.dump(summary, sys.stdout)
        sys.stdout.write("\n")
        return 0
    ct = "-" if sens.closure_time is None else f"{sens.closure_time:.6g}"
    print(f"outcome {sens.outcome}  closure_time {ct}  final_area {sens.final_area:.6g}")
    print(f"  {'d / d':<10} {'closure_time':>14} {'final_area':>14}")
    for n in sens.wrt:
        print(f"  {n:<10} {sens.closure_gradient[n]:>14.6g} {sens.final_area_gradient[n]:>14.6g}")
    if sens.fd is not None:
        print(f"  central differences of simulate agree to {sens.fd['max_relative_error']:.2g}")
    if not sens.valid:
        print(f"  the replay does not hold: {', '.join(sens.reason)}")
    if args.out is not None:
        print(f"wrote {args.out}/sensitivity.json and sensitivity.png")
    return 0
