"""Command-line interface: `vmjax simulate`, `vmjax sweep`, `vmjax theory ...`.

Every expected error (bad parameters, unreadable or malformed network files) ends in one line on
stderr, `vmjax: error: ...`, and exit status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

from ._version import __version__

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line naming the problem (no usage dump)."""

    def error(self, message):  # noqa: D102
        sys.stderr.write(f"vmjax: error: {message} (see '{self.prog} --help')\n")
        sys.exit(EXIT_USAGE)


def _finite_float(name):
    def conv(s):
        try:
            v = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {s!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got {s!r}")
        return v

    return conv


def _positive_int(name):
    def conv(s):
        try:
            v = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {s!r}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name} must be >= 1, got {v}")
        return v

    return conv


def _add_simulate(sub):
    p = sub.add_parser(
        "simulate",
        help="simulate the closure of one wound",
        description=(
            "Simulate one wound in the vertex model (times in units of tau_mu). With no "
            "arguments: the paper's 225-cell hexagonal tissue with a one-cell wound at "
            "gamma=1.429, p0=3.5, lambda_W=0.5, which closes near t=5."
        ),
    )
    p.add_argument(
        "--network",
        default="hex",
        help="'hex' (regular hexagons), 'voronoi' (irregular) or the path of a "
        "network file written by Tissue.save (default hex)",
    )
    p.add_argument("--rows", type=_positive_int("--rows"), default=15, help="hex rows (15)")
    p.add_argument("--cols", type=_positive_int("--cols"), default=15, help="hex columns (15)")
    p.add_argument(
        "--n-cells",
        type=_positive_int("--n-cells"),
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
    p.add_argument(
        "--gamma",
        type=_finite_float("--gamma"),
        default=1.429,
        help="perimeter stiffness gamma (1.429)",
    )
    p.add_argument(
        "--p0", type=_finite_float("--p0"), default=3.5, help="target shape index p0 (3.5)"
    )
    p.add_argument(
        "--lambda-w",
        type=_finite_float("--lambda-w"),
        default=None,
        help="wound line tension lambda_W (0.5)",
    )
    p.add_argument(
        "--lambda-ps",
        type=_finite_float("--lambda-ps"),
        default=None,
        help="purse-string tension instead: lambda_W = lambda_ps + gamma p0",
    )
    p.add_argument(
        "--t-max", type=_finite_float("--t-max"), default=10.0, help="final time in tau_mu (10)"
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
        "--l-min", type=_finite_float("--l-min"), default=None, help="T1 threshold length (0.0282)"
    )
    p.add_argument(
        "--l-new",
        type=_finite_float("--l-new"),
        default=None,
        help="length of the new edge after a T1 (0.0489)",
    )
    p.add_argument(
        "--solver",
        choices=("bosh3", "tsit5", "euler"),
        default=None,
        help="integrator (bosh3: adaptive, default; euler: fixed step --dt)",
    )
    p.add_argument(
        "--rtol", type=_finite_float("--rtol"), default=None, help="(1e-5; float32 1e-4)"
    )
    p.add_argument(
        "--atol", type=_finite_float("--atol"), default=None, help="(1e-7; float32 1e-6)"
    )
    p.add_argument(
        "--dt",
        type=_finite_float("--dt"),
        default=None,
        help="Euler step (0.01; reference preset 0.05)",
    )
    p.add_argument(
        "--save-every",
        type=_finite_float("--save-every"),
        default=0.1,
        help="spacing of the recorded series in tau_mu (0.1)",
    )
    p.add_argument(
        "--relax-time",
        type=_finite_float("--relax-time"),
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
    p.add_argument("--closure-ratio", type=_finite_float("--closure-ratio"), default=1 / 64)
    p.add_argument("--open-ratio", type=_finite_float("--open-ratio"), default=2.0)
    p.add_argument(
        "--measure",
        choices=("area", "perimeter"),
        default="area",
        help="wound measure of the outcome rules (area)",
    )
    p.add_argument("--dtype", choices=("float64", "float32"), default="float64")
    p.add_argument("--out", default=None, help="output folder (result.json, trajectory.npz, PNGs)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON to stdout")
    p.add_argument("--no-figures", action="store_true", help="do not draw PNGs in --out")
    p.add_argument("--progress", action="store_true", help="show a progress bar")
    p.set_defaults(func=_cmd_simulate)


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
        _check_writable(args.out)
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
        from ._io import write_result

        write_result(result, args.out, figures=not args.no_figures)
    if args.json:
        s = result.summary()
        s["version"] = __version__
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


def _check_writable(path):
    if os.path.exists(path) and not os.path.isdir(path):
        raise ValueError(f"--out {path!r} exists and is not a folder")
    parent = os.path.dirname(os.path.abspath(path)) or "."
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.access(parent, os.W_OK):
        raise ValueError(f"--out {path!r}: cannot write in {parent!r}")


def _enable_compilation_cache():
    """Persistent XLA cache, so a second CLI run skips most of the compilation."""
    import jax

    cache = os.environ.get("VMJAX_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "vmjax", "jax"
    )
    try:
        os.makedirs(cache, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    except OSError:  # a read-only home: run without the cache
        pass


def _checks_without_callbacks():
    """Make equinox's runtime checks return NaN instead of raising through a host callback.

    diffrax checks its arguments (`(t1 - t0) * dt0 >= 0`, save times in `[t0, t1]`) with
    `eqx.error_if`, which by default lowers to a host callback, and XLA executables with host
    callbacks are never written to JAX's persistent compilation cache: every CLI run would
    compile its solve again (~3-5 s). The CLI's arguments are valid by construction, and a NaN
    is how a failure already shows in a run (its outcome says "failed"). Set process-wide, in the
    CLI only (before anything is traced), unless the user set `EQX_ON_ERROR` themselves; library
    users can set `EQX_ON_ERROR=nan` for the same effect.
    """
    if "EQX_ON_ERROR" in os.environ:
        return
    try:
        import equinox._errors as errors  # private: skipped if equinox changes it
    except ImportError:  # pragma: no cover
        return
    if getattr(errors, "EQX_ON_ERROR", None) == "raise":
        errors.EQX_ON_ERROR = "nan"


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="vmjax",
        description="vmjax: differentiable vertex model of epithelial wound healing.",
    )
    parser.add_argument("--version", action="version", version=f"vmjax {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    _add_simulate(sub)
    from ._cli_sweep import add_sweep_parser
    from ._cli_theory import add_theory_parser

    add_sweep_parser(sub)
    add_theory_parser(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # usage errors (one line, see _Parser.error), --help, --version
        return int(e.code or 0)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    from .remodel import TopologyError

    try:
        if args.command in ("simulate", "sweep") and argv is None:  # the program, not a test
            _checks_without_callbacks()
        if args.command == "simulate":
            _enable_compilation_cache()
        return int(args.func(args) or 0)
    except (ValueError, OSError, RuntimeError, MemoryError, TopologyError) as e:
        msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        if isinstance(e, OSError) and e.filename:
            msg = f"{e.filename}: {e.strerror or msg}"
        sys.stderr.write(f"vmjax: error: {msg}\n")
        return EXIT_USAGE
    except KeyboardInterrupt:
        sys.stderr.write("vmjax: interrupted\n")
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
