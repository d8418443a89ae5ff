"""`vmjax sensitivity`: exact derivatives of a run's closure time and wound curves."""

from __future__ import annotations

import argparse
import json
import sys

from ._common import check_writable, enable_compilation_cache
from ._simulate import add_model_flags, add_network_flags, add_run_flags, build_tissue


def add_sensitivity_parser(sub) -> None:
    """Add the `sensitivity` command to an argparse `subparsers` object."""
    p = sub.add_parser(
        "sensitivity",
        help="exact derivatives of the closure time and wound curves",
        description=(
            "Differentiate one run (the flags of `vmjax simulate`, a ramped wound tension "
            "included: --tension ramp) with respect to gamma, p0, lambda_W or a ramp's lambda_0, "
            "lambda_1, t_on, t_ramp: the derivative of what simulate computes, including how "
            "every T1 time and the closure time move. Prints a table; --json prints the "
            "numbers. Runs at rtol 1e-8 (atol rtol / 100) unless --rtol / --atol say otherwise: "
            "derivatives "
            "need tighter tolerances than values."
        ),
    )
    add_network_flags(p)
    add_model_flags(p)
    add_run_flags(p)
    # A sensitivity samples at --ts and runs in float64: these two are refused when given.
    p.set_defaults(save_every=None, dtype=None)
    p.add_argument(
        "--wrt",
        default=None,
        help="parameters, comma-separated, among gamma, p0, k and the tension's: lambda_w, or a "
        "ramp's lambda_0, lambda_1, t_on, t_ramp (default: gamma, p0 and the tension's)",
    )
    p.add_argument(
        "--ts",
        default=None,
        help="sample times in [0, --t-max], START:STOP:STEP or a,b,c (40 up to the end)",
    )
    p.add_argument("--mode", choices=("forward", "reverse"), default="forward")
    p.add_argument("--fd-check", action="store_true", help="also central differences of simulate")
    p.add_argument("--out", default=None, help="folder for sensitivity.json and its figure")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=_cmd_sensitivity)


def _cmd_sensitivity(args: argparse.Namespace) -> int:
    import vmjax

    from .._domains import DOMAINS, ArgumentError, parse_axis
    from ._simulate import params_from_args, run_kwargs

    # Flags of the run that a sensitivity cannot honour are refused, not ignored.
    if args.save_every is not None:
        raise ArgumentError("save_every", args.save_every, "does not apply: the samples are --ts")
    if args.dtype not in (None, "float64"):
        raise ArgumentError(
            "dtype",
            args.dtype,
            "must be float64 for a sensitivity: exact derivatives need float64 runs (float32 "
            "locates the event times to ~1e-5 only)",
        )
    params = params_from_args(args)
    if args.out is not None:
        check_writable(args.out, "sensitivity")
    wrt = None if args.wrt is None else tuple(s.strip() for s in args.wrt.split(","))
    if wrt is not None and any(not s for s in wrt):
        raise ArgumentError("wrt", args.wrt, "an empty item (a stray comma?)")
    ts = None if args.ts is None else parse_axis("ts", args.ts)
    # The run flags given (a preset's values first), as for `vmjax simulate`; rtol and atol
    # are the sensitivity's own (tighter by default), the rest go to `simulate`.
    kw = run_kwargs(args)
    t_max = kw.pop("t_max", DOMAINS["t_max"].default)
    relax_kwargs = {k: v for k, v in kw.items() if k not in ("rtol", "atol")}
    tissue, _ = build_tissue(args, params, relax_kwargs)
    enable_compilation_cache()  # a second run skips most of the compilation
    sens = vmjax.sensitivity(
        tissue, params, t_max, wrt=wrt, ts=ts, mode=args.mode, fd_check=args.fd_check, **kw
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
