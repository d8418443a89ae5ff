"""`vmjax simulate`: one wound, from a generated network or a file, to its outcome."""

from __future__ import annotations

import json
import os
import sys

from ._common import check_writable, domain, finite_float

__all__ = [
    "add_simulate_parser",
    "add_network_flags",
    "add_model_flags",
    "add_run_flags",
    "build_tissue",
    "params_from_args",
]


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
    p.add_argument("--rows", type=domain("--rows"), default=15, help="hex rows (15)")
    p.add_argument("--cols", type=domain("--cols"), default=15, help="hex columns (15)")
    p.add_argument(
        "--n-cells", type=domain("--n-cells"), default=225, help="voronoi: number of cells (225)"
    )
    p.add_argument("--seed", type=domain("--seed"), default=0, help="voronoi: random seed (0)")
    p.add_argument(
        "--lloyd",
        type=domain("--lloyd", "lloyd_iterations"),
        default=5,
        help="voronoi: Lloyd iterations (5)",
    )
    p.add_argument(
        "--preferred-area",
        choices=("mean", "own"),
        default="mean",
        help="voronoi: A0 = mean cell area (default) or each cell's own area",
    )
    p.add_argument(
        "--wound-cells",
        type=domain("--wound-cells"),
        default=1,
        help="N_W, cells removed at the centre (1; 0 for no wound)",
    )


def add_model_flags(p) -> None:
    """The model parameters: `--gamma`, `--p0`, `--lambda-w` or `--lambda-ps`, and the opt-in
    `--allow-unphysical` for values outside the model's physical range."""
    p.add_argument(
        "--gamma", type=domain("--gamma"), default=1.429, help="perimeter stiffness gamma (1.429)"
    )
    p.add_argument("--p0", type=domain("--p0"), default=3.5, help="target shape index p0 (3.5)")
    p.add_argument(
        "--lambda-w",
        type=domain("--lambda-w"),
        default=None,
        help="wound line tension lambda_W (0.5)",
    )
    p.add_argument(
        "--lambda-ps",
        type=finite_float("--lambda-ps"),
        default=None,
        help="purse-string tension instead: lambda_W = lambda_ps + gamma p0",
    )
    p.add_argument(
        "--allow-unphysical",
        action="store_true",
        help="accept gamma, p0, lambda_W outside the physical ranges of docs/simulate.md",
    )


def add_run_flags(p) -> None:
    """The options of a run: time, T1s and their lengths, solver, outcome rules, precision."""
    p.add_argument(
        "--t-max", type=domain("--t-max"), default=10.0, help="final time in tau_mu (10)"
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
        "--l-min", type=domain("--l-min"), default=None, help="T1 threshold length (0.0282)"
    )
    p.add_argument(
        "--l-new",
        type=domain("--l-new"),
        default=None,
        help="length of the new edge after a T1 (0.0489)",
    )
    p.add_argument(
        "--solver",
        choices=("bosh3", "tsit5", "euler"),
        default=None,
        help="integrator (bosh3: adaptive, default; euler: fixed step --dt)",
    )
    p.add_argument("--rtol", type=domain("--rtol"), default=None, help="(1e-5; float32 1e-4)")
    p.add_argument("--atol", type=domain("--atol"), default=None, help="(1e-7; float32 1e-6)")
    p.add_argument(
        "--dt",
        type=domain("--dt"),
        default=None,
        help="Euler step (0.01; reference preset 0.05)",
    )
    p.add_argument(
        "--save-every",
        type=domain("--save-every"),
        default=0.1,
        help="spacing of the recorded series in tau_mu (0.1)",
    )
    p.add_argument(
        "--relax-time",
        type=domain("--relax-time", "t_relax"),
        default=None,
        help="relax the intact tissue this long before wounding (0; reference 2.5)",
    )
    p.add_argument(
        "--preset",
        choices=("reference",),
        default=None,
        help="'reference': the authors' protocol (Euler dt=0.05, 2.5 relaxation of the intact "
        "tissue, A0 = own area for voronoi)",
    )
    p.add_argument("--closure-ratio", type=domain("--closure-ratio"), default=1 / 64)
    p.add_argument("--open-ratio", type=domain("--open-ratio"), default=2.0)
    p.add_argument(
        "--measure",
        choices=("area", "perimeter"),
        default="area",
        help="wound measure of the outcome rules (area)",
    )
    p.add_argument("--dtype", choices=("float64", "float32"), default="float64")
    p.add_argument(
        "--invalid-tissue",
        choices=("fail", "continue", "ignore"),
        default="fail",
        help="when a cell folds: fail the run (default), continue (the status says so), or "
        "ignore (no watch)",
    )


def build_tissue(args, params=None, relax_kwargs=None):
    """The wounded tissue of the network flags (`add_network_flags`): generated or read, relaxed
    intact for `relax_time` when asked (the reference protocol), then wounded.

    **Returns:** `(tissue, relax_time)`.
    """
    import vmjax

    relax_time = getattr(args, "relax_time", None)
    if relax_time is None:
        relax_time = 2.5 if getattr(args, "preset", None) == "reference" else 0.0
    if args.network == "hex":
        tissue = vmjax.hexagonal_tissue(args.rows, args.cols)
    elif args.network == "voronoi":
        pa = "own" if getattr(args, "preset", None) == "reference" else args.preferred_area
        tissue = vmjax.voronoi_tissue(
            args.n_cells, args.seed, lloyd_iterations=args.lloyd, preferred_area=pa
        )
    elif os.path.exists(args.network) or os.sep in args.network or args.network.endswith(".json"):
        tissue = vmjax.load_tissue(args.network)
    else:
        raise ValueError(
            f"--network {args.network!r}: unknown network; use 'hex', 'voronoi' or the path "
            "of a network file"
        )
    if args.wound_cells and tissue.has_wound:
        raise ValueError(
            f"--network {args.network}: the network file already has a wound; pass "
            "--wound-cells 0 to simulate it as it is"
        )
    if tissue.has_wound and relax_time > 0:
        why = "--preset reference relaxes" if args.relax_time is None else "--relax-time relaxes"
        raise ValueError(
            f"--network {args.network}: {why} the intact tissue before wounding, and this file "
            "is already wounded: give an intact network with --wound-cells N, or --relax-time 0 "
            "to run the wounded file as it is"
        )
    if args.wound_cells >= tissue.n_cells:
        raise ValueError(
            f"--wound-cells {args.wound_cells}: the network has only {tissue.n_cells} cells"
        )
    if relax_time > 0:
        tissue = vmjax.relax(
            tissue, vmjax.Params(params.gamma, params.p0, 0.0), relax_time, **(relax_kwargs or {})
        )
    if args.wound_cells:
        tissue = vmjax.make_wound(tissue, args.wound_cells)
    return tissue, relax_time


def params_from_args(args):
    """`vmjax.Params` of the model flags (`add_model_flags`), in their physical ranges unless
    `--allow-unphysical`."""
    import vmjax

    from .._domains import ArgumentError, check, check_params

    if args.lambda_w is not None and args.lambda_ps is not None:
        raise ValueError("give either --lambda-w or --lambda-ps, not both")
    if args.lambda_ps is not None:
        params = vmjax.Params.from_purse_string(args.gamma, args.p0, args.lambda_ps)
        try:
            check("lambda_w", float(params.lambda_w), unphysical=args.allow_unphysical)
        except ArgumentError as e:
            raise ArgumentError(
                "lambda_ps",
                args.lambda_ps,
                f"gives lambda_W = lambda_ps + gamma p0 = {float(params.lambda_w):g}, which "
                f"{e.allowed}",
                e.hint,
            ) from None
    else:
        lw = 0.5 if args.lambda_w is None else args.lambda_w
        params = vmjax.Params(gamma=args.gamma, p0=args.p0, lambda_w=lw)
    check_params(params, args.allow_unphysical)
    return params


def _cmd_simulate(args) -> int:
    import vmjax

    params = params_from_args(args)
    if args.out is not None:
        check_writable(args.out)
    # The preset supplies defaults; explicit flags override it.
    kwargs = dict(vmjax.REFERENCE) if args.preset == "reference" else {}
    for key in ("l_min", "l_new", "solver", "dt"):
        v = getattr(args, key)
        if v is not None:
            kwargs[key] = v
    kwargs.update(
        closure_ratio=args.closure_ratio,
        open_ratio=args.open_ratio,
        measure=args.measure,
        allow_unphysical=args.allow_unphysical,
        invalid_tissue=args.invalid_tissue,
    )
    # The relaxation before wounding uses the run's own integrator, T1 setting and precision.
    relax_kwargs = {k: kwargs[k] for k in ("solver", "dt", "l_min", "l_new") if k in kwargs}
    relax_kwargs.update(
        t1=args.t1,
        rtol=args.rtol,
        atol=args.atol,
        dtype=args.dtype,
        allow_unphysical=args.allow_unphysical,
        invalid_tissue=args.invalid_tissue,
    )
    tissue, relax_time = build_tissue(args, params, relax_kwargs)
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
    protocol = dict(relax_time=relax_time, preset=args.preset, network=args.network)
    if args.out is not None:
        from ._outputs import write_result

        write_result(result, args.out, figures=not args.no_figures, protocol=protocol)
    if args.json:
        s = result.summary()
        s["protocol"] = protocol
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
