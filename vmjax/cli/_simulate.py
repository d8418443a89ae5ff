"""`vmjax simulate`: one wound, from a generated network or a file, to its outcome."""

from __future__ import annotations

import json
import os
import sys

from ._common import check_writable, finite_float, positive_int

__all__ = ["add_simulate_parser", "add_network_flags", "add_model_flags", "add_run_flags"]


def add_simulate_parser(sub) -> None:
    """Add the `simulate` command to an argparse `subparsers` object."""
    p = sub.add_parser(
        "simulate",
        help="simulate the closure of one wound",
        description=(
            "Simulate one wound in the vertex model (times in units of tau_mu). With no "
            "arguments: the paper's 225-cell hexagonal tissue with a one-cell wound at "
            "gamma=1.429, p0=3.5, lambda_W=0.5, which closes near t=5."
        ),
    )
    add_network_flags(p)
    add_model_flags(p)
    add_run_flags(p)
    p.add_argument("--out", default=None, help="output folder (result.json, trajectory.npz, PNGs)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON to stdout")
    p.add_argument("--no-figures", action="store_true", help="do not draw PNGs in --out")
    p.add_argument("--progress", action="store_true", help="show a progress bar")
    p.set_defaults(func=_cmd_simulate)


def add_network_flags(p) -> None:
    """The flags that choose the tissue: `--network hex|voronoi|FILE`, sizes, the wound."""
    p.add_argument(
        "--network",
        default="hex",
        help="'hex' (regular hexagons), 'voronoi' (irregular) or the path of a "
        "network file written by Tissue.save (default hex)",
    )
    p.add_argument("--rows", type=positive_int("--rows"), default=15, help="hex rows (15)")
    p.add_argument("--cols", type=positive_int("--cols"), default=15, help="hex columns (15)")
    p.add_argument(
        "--n-cells",
        type=positive_int("--n-cells"),
        default=225,
        help="voronoi: number of cells (225)",
    )
    p.add_argument("--seed", type=int, default=0, help="voronoi: random seed (0)")
    p.add_argument("--lloyd", type=int, default=5, help="voronoi: Lloyd iterations (5)")
    p.add_argument(
        "--preferred-area",
        choices=("mean", "own"),
        default="mean",
        help="voronoi: A0 = mean cell area (default) or each cell's own area",
    )
    p.add_argument(
        "--wound-cells",
        type=int,
        default=1,
        help="N_W, cells removed at the centre (1; 0 for no wound)",
    )


def add_model_flags(p) -> None:
    """The model parameters: `--gamma`, `--p0`, `--lambda-w` or `--lambda-ps`."""
    p.add_argument(
        "--gamma",
        type=finite_float("--gamma"),
        default=1.429,
        help="perimeter stiffness gamma (1.429)",
    )
    p.add_argument(
        "--p0", type=finite_float("--p0"), default=3.5, help="target shape index p0 (3.5)"
    )
    p.add_argument(
        "--lambda-w",
        type=finite_float("--lambda-w"),
        default=None,
        help="wound line tension lambda_W (0.5)",
    )
    p.add_argument(
        "--lambda-ps",
        type=finite_float("--lambda-ps"),
        default=None,
        help="purse-string tension instead: lambda_W = lambda_ps + gamma p0",
    )


def add_run_flags(p) -> None:
    """The options of a run: time, T1s and their lengths, solver, outcome rules, precision."""
    p.add_argument(
        "--t-max", type=finite_float("--t-max"), default=10.0, help="final time in tau_mu (10)"
    )
    t1 = p.add_mutually_exclusive_group()
    t1.add_argument(
        "--t1",
        dest="t1",
        action="store_true",
        default=True,
        help="perform T1 transitions (default)",
    )
    t1.add_argument("--no-t1", dest="t1", action="store_false", help="switch T1s off")
    p.add_argument(
        "--l-min", type=finite_float("--l-min"), default=None, help="T1 threshold length (0.0282)"
    )
    p.add_argument(
        "--l-new",
        type=finite_float("--l-new"),
        default=None,
        help="length of the new edge after a T1 (0.0489)",
    )
    p.add_argument(
        "--solver",
        choices=("bosh3", "tsit5", "euler"),
        default=None,
        help="integrator (bosh3: adaptive, default; euler: fixed step --dt)",
    )
    p.add_argument("--rtol", type=finite_float("--rtol"), default=None, help="(1e-5; float32 1e-4)")
    p.add_argument("--atol", type=finite_float("--atol"), default=None, help="(1e-7; float32 1e-6)")
    p.add_argument(
        "--dt",
        type=finite_float("--dt"),
        default=None,
        help="Euler step (0.01; reference preset 0.05)",
    )
    p.add_argument(
        "--save-every",
        type=finite_float("--save-every"),
        default=0.1,
        help="spacing of the recorded series in tau_mu (0.1)",
    )
    p.add_argument(
        "--relax-time",
        type=finite_float("--relax-time"),
        default=0.0,
        help="relax the intact tissue this long before wounding (0; reference 2.5)",
    )
    p.add_argument(
        "--preset",
        choices=("reference",),
        default=None,
        help="'reference': the authors' protocol (Euler dt=0.05, 2.5 relaxation, "
        "A0 = own area for voronoi)",
    )
    p.add_argument("--closure-ratio", type=finite_float("--closure-ratio"), default=1 / 64)
    p.add_argument("--open-ratio", type=finite_float("--open-ratio"), default=2.0)
    p.add_argument(
        "--measure",
        choices=("area", "perimeter"),
        default="area",
        help="wound measure of the outcome rules (area)",
    )
    p.add_argument("--dtype", choices=("float64", "float32"), default="float64")


def _build_tissue(args, params, relax_kwargs):
    import vmjax

    if args.network == "hex":
        tissue = vmjax.hexagonal_tissue(args.rows, args.cols)
    elif args.network == "voronoi":
        pa = "own" if args.preset == "reference" else args.preferred_area
        tissue = vmjax.voronoi_tissue(
            args.n_cells, args.seed, lloyd_iterations=args.lloyd, preferred_area=pa
        )
    elif os.path.exists(args.network) or os.sep in args.network or args.network.endswith(".json"):
        tissue = vmjax.load_tissue(args.network)
    else:
        raise ValueError(
            f"unknown network {args.network!r}: use 'hex', 'voronoi' or the path of a network file"
        )
    relax_time = args.relax_time or (2.5 if args.preset == "reference" else 0.0)
    if relax_time < 0:
        raise ValueError(f"--relax-time must be >= 0, got {relax_time}")
    if args.wound_cells < 0:
        raise ValueError(f"--wound-cells must be >= 0, got {args.wound_cells}")
    if args.wound_cells and tissue.has_wound:
        raise ValueError(
            "the network file already has a wound; pass --wound-cells 0 to simulate it as it is"
        )
    if relax_time > 0:
        tissue = vmjax.relax(
            tissue, vmjax.Params(params.gamma, params.p0, 0.0), relax_time, **relax_kwargs
        )
    if args.wound_cells:
        tissue = vmjax.make_wound(tissue, args.wound_cells)
    return tissue


def _cmd_simulate(args) -> int:
    import vmjax

    if args.lambda_w is not None and args.lambda_ps is not None:
        raise ValueError("give either --lambda-w or --lambda-ps, not both")
    if args.lambda_ps is not None:
        params = vmjax.Params.from_purse_string(args.gamma, args.p0, args.lambda_ps)
    else:
        lw = 0.5 if args.lambda_w is None else args.lambda_w
        params = vmjax.Params(gamma=args.gamma, p0=args.p0, lambda_w=lw)
    if args.lambda_w is not None and args.lambda_w < 0:
        raise ValueError(f"--lambda-w must be >= 0, got {args.lambda_w}")
    if args.t_max <= 0:
        raise ValueError(f"--t-max must be > 0, got {args.t_max}")
    if args.out is not None:
        check_writable(args.out)
    # The preset supplies defaults; explicit flags override it.
    kwargs = dict(vmjax.REFERENCE) if args.preset == "reference" else {}
    for key in ("l_min", "l_new", "solver", "dt"):
        v = getattr(args, key)
        if v is not None:
            kwargs[key] = v
    kwargs.update(
        closure_ratio=args.closure_ratio, open_ratio=args.open_ratio, measure=args.measure
    )
    # The relaxation before wounding uses the run's own integrator, T1 setting and precision.
    relax_kwargs = {k: kwargs[k] for k in ("solver", "dt", "l_min", "l_new") if k in kwargs}
    relax_kwargs.update(t1=args.t1, rtol=args.rtol, atol=args.atol, dtype=args.dtype)
    tissue = _build_tissue(args, params, relax_kwargs)
    result = vmjax.simulate(
        tissue,
        params,
        args.t_max,
        t1=args.t1,
        rtol=args.rtol,
        atol=args.atol,
        save_every=args.save_every,
        dtype=args.dtype,
        progress=args.progress,
        **kwargs,
    )
    if args.out is not None:
        from ._outputs import write_result

        write_result(result, args.out, figures=not args.no_figures)
    if args.json:
        s = result.summary()
        s["version"] = vmjax.__version__
        json.dump(s, sys.stdout)
        sys.stdout.write("\n")
    else:
        ct = "-" if result.closure_time is None else f"{result.closure_time:.4f}"
        print(
            f"outcome {result.outcome}  closure_time {ct}  t_final {result.t_final:.4g}  "
            f"n_t1 {int(result.n_t1[-1])}  steps {result.n_steps}  status {result.status}"
        )
        if args.out is not None:
            print(f"wrote {args.out}/result.json, trajectory.npz and figures")
    return 0 if result.outcome != "failed" else 1
