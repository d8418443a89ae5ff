"""`vmjax fit`: gamma, p0 and lambda_W from observed wound curves (a CSV file)."""

from __future__ import annotations

import argparse
import json
import os
import sys

from ._common import check_writable, domain, enable_compilation_cache, finite_float
from ._simulate import add_network_flags, build_tissue

__all__ = ["add_fit_parser"]

_MODEL_FLAGS = ("gamma", "p0", "lambda_w", "k", "phi_w")


def add_fit_parser(sub) -> None:
    """Add the `fit` command to an argparse `subparsers` object."""
    p = sub.add_parser(
        "fit",
        help="fit gamma, p0, lambda_W to observed wound curves",
        description=(
            "Fit the model's parameters to observed wound perimeter and/or area curves (a CSV "
            "file with columns t, perimeter and/or area, optional curve and sigma) by "
            "Levenberg-Marquardt, with standard errors and what the data leave undetermined. "
            "The vertex model simulates the tissue of --network (as for `vmjax simulate`); the "
            "mean field integrates Eq. 7/8. Times are in tau_mu and lengths in sqrt(A0) unless "
            "--time-unit / --cell-area / --normalise say otherwise."
        ),
    )
    p.add_argument("data", metavar="DATA.csv", help="the observed curves")
    p.add_argument("--model", choices=("vertex", "meanfield"), default="vertex")
    p.add_argument(
        "--params",
        default="p0,lambda_w",
        help="the parameters to fit, comma-separated among gamma, p0, lambda_w, k, phi_w "
        "(default p0,lambda_w)",
    )
    add_network_flags(p)
    p.add_argument("--gamma", type=domain("--gamma"), default=1.429, help="gamma (1.429)")
    p.add_argument("--p0", type=domain("--p0"), default=3.6, help="p0: start or fixed (3.6)")
    p.add_argument(
        "--lambda-w", type=domain("--lambda-w"), default=0.5, help="lambda_W: start (0.5)"
    )
    p.add_argument("--k", type=domain("--k"), default=1.0, help="area modulus k (1)")
    p.add_argument("--phi-w", type=domain("--phi-w"), default=1.0, help="mean field's phi_W (1)")
    p.add_argument("--no-t1", dest="t1", action="store_false", default=True, help="no T1s")
    p.add_argument(
        "--time-unit",
        default=None,
        help="the data's time unit (e.g. s): fits the time scale (units per tau_mu)",
    )
    p.add_argument(
        "--t-offset",
        default=None,
        help="the data time of the model's t = 0 (the ablation), or 'fit' to fit it",
    )
    p.add_argument(
        "--cell-area",
        type=domain("--cell-area"),
        default=None,
        help="mean cell area in the data's length unit squared (converts lengths)",
    )
    p.add_argument("--normalise", action="store_true", help="divide each curve by its first value")
    p.add_argument("--t-start", type=finite_float("--t-start"), default=None, help="fit window")
    p.add_argument("--t-end", type=finite_float("--t-end"), default=None, help="fit window")
    p.add_argument("--n-starts", type=domain("--n-starts"), default=1, help="restarts (1)")
    p.add_argument(
        "--allow-unphysical", action="store_true", help="parameters outside the physical range"
    )
    p.add_argument("--out", default=None, help="folder for fit.json and fit.png")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=_cmd_fit, relax_time=None, preset=None)


def _names(spec: str) -> tuple:
    from .._domains import ArgumentError

    names = tuple(s.strip() for s in spec.split(","))
    if any(not n for n in names):
        raise ArgumentError("params", spec, "an empty item (a stray comma?)")
    return names


def _cmd_fit(args: argparse.Namespace) -> int:
    import vmjax
    from vmjax.inference import load_data

    names = _names(args.params)
    if args.out is not None:
        check_writable(args.out)
    data = load_data(args.data)  # before any simulation: a bad file fails fast
    enable_compilation_cache()  # a second run skips most of the compilation
    values = {n: getattr(args, n) for n in _MODEL_FLAGS}
    tissue = None
    if args.model == "vertex" or args.network != "hex" or args.wound_cells != 1:
        tissue, _ = build_tissue(args, vmjax.Params(args.gamma, args.p0, 0.0))
    t_offset = args.t_offset
    if t_offset not in (None, "fit"):
        try:
            t_offset = float(t_offset)
        except ValueError:
            raise ValueError(f"--t-offset {t_offset!r}: a number or 'fit'") from None
    result = vmjax.fit(
        data,
        tissue,
        model=args.model,
        fit=names,
        fixed={k: v for k, v in values.items() if k not in names},
        start={k: v for k, v in values.items() if k in names},
        n_starts=args.n_starts,
        time_unit=args.time_unit,
        t_offset=t_offset,
        cell_area=args.cell_area,
        normalise=args.normalise,
        t_start=args.t_start,
        t_end=args.t_end,
        allow_unphysical=args.allow_unphysical,
        t1=args.t1,
    )
    summary = result.summary()
    summary["data"] = os.fspath(args.data)
    summary["version"] = vmjax.__version__
    if args.out is not None:
        from ..analysis import plot_fit
        from ._outputs import write_summary

        write_summary(args.out, "fit", summary, lambda: plot_fit(result))
    if args.json:
        json.dump(summary, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(f"{result.model} fit of {args.data}: {result.status}")
        for n in result.names:
            se = result.stderr[n]
            if se is None:  # a point of the undetermined line is not an estimate
                stop = f"{result.estimates[n]:.4g}"
                print(f"  {n:<10} {'undetermined':>12}  (the fit stopped at {stop})")
            else:
                print(f"  {n:<10} {result.estimates[n]:>12.6g}  +- {se:.3g}")
        for d in result.identifiability.determined if result.identifiability.undetermined else ():
            print(f"  determined: {d['text']}")
        print(f"  cost {result.cost:.6g}, {result.n_iterations} iterations, "
              f"{result.n_rerecords} recordings")  # fmt: skip
        if args.out is not None:
            print(f"wrote {args.out}/fit.json and fit.png")
    return 0 if result.converged else 1
