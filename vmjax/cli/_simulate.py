"""`vmjax simulate`: one wound, from a generated network or a file, to its outcome."""

from __future__ import annotations

import json
import sys

from .._domains import RUN_OPTIONS
from ._common import add_option_flags, check_writable, domain, finite_float, flag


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


#: The network flags of `vmjax simulate` (and `fit`, `sensitivity`): `NetworkSpec`'s fields
#: (`vmjax.sweeps`) with their arguments in `vmjax._domains.DOMAINS`, which define them.
NETWORK_FLAGS = {
    "rows": "rows",
    "cols": "cols",
    "n_cells": "n_cells",
    "seed": "seed",
    "lloyd": "lloyd_iterations",
    "preferred_area": "preferred_area",
    "periodic": "periodic",
    "wound_cells": "wound_cells",
}


def add_network_flags(p, names=NETWORK_FLAGS, suppress: bool = False) -> None:
    """The flags that choose the tissue: `--network hex|voronoi|FILE`, sizes, the wound (from
    their definitions in `vmjax._domains.DOMAINS`). With `suppress`, a flag not given is
    absent (a sweep merges it with its preset and file)."""
    import argparse

    from .._domains import DOMAINS

    omit = argparse.SUPPRESS if suppress else None
    p.add_argument(
        "--network",
        default=omit if suppress else "hex",
        help="'hex' (regular hexagons), 'voronoi' (irregular) or the path of a network file "
        "written by Tissue.save (default hex)",
    )
    for name, arg in names.items():
        dom = DOMAINS[arg]
        fl = flag(arg)
        text = f"{dom.why} (default {dom.default})".replace("%", "%%")
        default = omit if suppress else dom.default
        if dom.kind == "choice":
            p.add_argument(fl, dest=name, choices=dom.choices, default=default, help=text)
        elif dom.kind == "bool":
            p.add_argument(fl, dest=name, action="store_const", const=True, default=default,
                           help=dom.why.replace("%", "%%"))  # fmt: skip
        else:
            p.add_argument(fl, dest=name, type=domain(fl, arg), default=default, help=text)


def add_model_flags(p) -> None:
    """The model parameters: `--gamma`, `--p0`, the wound tension (`--lambda-w` or
    `--lambda-ps`, or a profile: `add_tension_flags`), and the opt-in `--allow-unphysical` for
    values outside the model's physical range."""
    from .._domains import DOMAINS

    p.add_argument(
        "--gamma",
        type=domain("--gamma"),
        default=DOMAINS["gamma"].default,
        help=f"perimeter stiffness gamma ({DOMAINS['gamma'].default})",
    )
    p.add_argument("--p0", type=domain("--p0"), default=3.5, help="target shape index p0 (3.5)")
    p.add_argument(
        "--lambda-w",
        type=domain("--lambda-w"),
        default=None,
        help="constant wound line tension lambda_W (0.5)",
    )
    p.add_argument(
        "--lambda-ps",
        type=finite_float("--lambda-ps"),
        default=None,
        help="purse-string tension instead: lambda_W = lambda_ps + gamma p0",
    )
    add_tension_flags(p)
    p.add_argument(
        "--allow-unphysical",
        action="store_true",
        help="accept gamma, p0, lambda_W outside the physical ranges of docs/simulate.md",
    )


#: The parameters of a ramped wound tension (`vmjax.Ramp`), each a flag.
RAMP_FLAGS = ("lambda_0", "lambda_1", "t_on", "t_ramp")


def add_tension_flags(p, axes: bool = False) -> None:
    """`--tension constant|ramp|piecewise`, a ramp's `--lambda-0 --lambda-1 --t-on --t-ramp`
    and a piecewise profile's `--lambda-knots t1:v1,t2:v2,...` (`docs/model.md`). With `axes`
    (`vmjax sweep`) each ramp flag takes grid values (`a:b:s`, `a,b,c`) and a flag not given is
    absent."""
    import argparse

    from .._domains import DOMAINS

    omit = argparse.SUPPRESS if axes else None
    p.add_argument(
        "--tension",
        choices=("constant", "ramp", "piecewise"),
        default=omit,
        help="the wound tension: constant (--lambda-w; default), ramp (--lambda-0 --lambda-1 "
        "--t-on --t-ramp: lambda_0 + (lambda_1 - lambda_0)(1 + tanh((t - t_on)/t_ramp))/2) or "
        "piecewise (--lambda-knots)",
    )
    for name in RAMP_FLAGS:
        fl = flag(name)
        kind = "values" if axes else "value"
        p.add_argument(
            fl,
            dest=name,
            type=str if axes else domain(fl, name),
            default=omit,
            help=f"--tension ramp: {DOMAINS[name].why} ({kind})".replace("%", "%%"),
        )
    p.add_argument(
        "--lambda-knots",
        default=omit,
        metavar="T:V,...",
        help="--tension piecewise: the tension V at times T (tau_mu), linear between, e.g. "
        "'0:0.1,2:0.1,4:3'",
    )


def parse_knots(spec: str):
    """The `vmjax.PiecewiseLinear` of `--lambda-knots "t1:v1,t2:v2,..."`.

    **Raises:** `vmjax.ArgumentError` naming `--lambda-knots` for a malformed list.
    """
    from .._domains import ArgumentError
    from ..physics import PiecewiseLinear

    times, values = [], []
    for item in str(spec).split(","):
        parts = item.split(":")
        try:
            if len(parts) != 2:
                raise ValueError
            t, v = float(parts[0]), float(parts[1])
        except ValueError:
            raise ArgumentError(
                "lambda_knots", spec, f"{item.strip()!r} is not TIME:VALUE (e.g. '0:0.1,2:3')"
            ) from None
        times.append(t)
        values.append(v)
    try:
        return PiecewiseLinear(times, values)
    except ArgumentError as e:
        raise ArgumentError("lambda_knots", spec, f"{e.argument}: {e.allowed}") from None


def tension_from_args(args, lambda_w=None):
    """The wound tension of the tension flags: `lambda_w` (a number) for `--tension constant`,
    a `vmjax.Ramp` or a `vmjax.PiecewiseLinear`.

    **Raises:** `vmjax.ArgumentError` for a missing or inapplicable flag.
    """
    from .._domains import ArgumentError
    from ..physics import Ramp

    kind = getattr(args, "tension", None) or "constant"
    given = [n for n in RAMP_FLAGS if getattr(args, n, None) is not None]
    knots = getattr(args, "lambda_knots", None)
    if kind != "ramp" and given:
        raise ArgumentError(given[0], getattr(args, given[0]), "applies to --tension ramp only")
    if kind != "piecewise" and knots is not None:
        raise ArgumentError("lambda_knots", knots, "applies to --tension piecewise only")
    if kind == "constant":
        return lambda_w
    if getattr(args, "lambda_w", None) is not None or getattr(args, "lambda_ps", None) is not None:
        which = "lambda_w" if getattr(args, "lambda_w", None) is not None else "lambda_ps"
        raise ArgumentError(
            which, getattr(args, which), f"is the constant tension: not with --tension {kind}"
        )
    if kind == "piecewise":
        if knots is None:
            raise ArgumentError("tension", "piecewise", "needs --lambda-knots T:V,T:V,...")
        return parse_knots(knots)
    missing = [flag(n) for n in RAMP_FLAGS if n not in given]
    if missing:
        raise ArgumentError("tension", "ramp", f"needs {', '.join(missing)}")
    return Ramp(*(getattr(args, n) for n in RAMP_FLAGS))


#: The run options `vmjax simulate` offers as flags (all of `RUN_OPTIONS` but
#: `allow_unphysical`, which is among the model flags).
RUN_FLAGS = tuple(name for name in RUN_OPTIONS if name != "allow_unphysical")


def add_run_flags(p) -> None:
    """The options of a run (`RUN_FLAGS`, made from their definitions in
    `vmjax._domains.DOMAINS`), the relaxation before wounding and the reference preset."""
    add_option_flags(p, RUN_FLAGS, "simulate")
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


def run_kwargs(args) -> dict:
    """The `simulate` keyword arguments of the run flags given (a preset's values first, the
    flags given over them; the rest take the API's defaults)."""
    import vmjax

    kwargs = dict(vmjax.REFERENCE) if getattr(args, "preset", None) == "reference" else {}
    for name in RUN_FLAGS:
        v = getattr(args, name, None)
        if v is not None:
            kwargs[name] = v
    kwargs["allow_unphysical"] = bool(getattr(args, "allow_unphysical", False))
    return kwargs


def network_spec(args):
    """The `vmjax.sweeps.NetworkSpec` of the network flags (and the reference preset)."""
    from ..sweeps import NetworkSpec

    reference = getattr(args, "preset", None) == "reference"
    relax_time = getattr(args, "relax_time", None)
    if relax_time is None:
        relax_time = 2.5 if reference else 0.0
    return NetworkSpec(
        network=args.network,
        rows=args.rows,
        cols=args.cols,
        n_cells=args.n_cells,
        seed=args.seed,
        lloyd=args.lloyd,
        preferred_area="own" if reference else args.preferred_area,
        periodic=bool(getattr(args, "periodic", False)),
        wound_cells=args.wound_cells,
        relax_time=relax_time,
    )


def build_tissue(args, params=None, relax_kwargs=None):
    """The wounded tissue of the network flags (`add_network_flags`): generated or read, relaxed
    intact for the relaxation time when asked (the reference protocol), then wounded
    (`vmjax.sweeps.build_networks`, the one network builder).

    **Returns:** `(tissue, relax_time)`.
    """
    import vmjax

    from ..sweeps import build_networks

    spec = network_spec(args)
    relax_params = None
    if params is not None:
        relax_params = vmjax.Params(params.gamma, params.p0, 0.0, params.k)
    (named,) = build_networks(spec, relax_params, relax_kwargs)
    return named.tissue, spec.relax_time


def params_from_args(args):
    """`vmjax.Params` of the model flags (`add_model_flags`), in their physical ranges unless
    `--allow-unphysical`."""
    import vmjax

    from .._domains import ArgumentError, check, check_params

    if args.lambda_w is not None and args.lambda_ps is not None:
        raise ArgumentError(
            "lambda_ps", args.lambda_ps, "give either --lambda-w or --lambda-ps, not both"
        )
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
        lam = tension_from_args(args, lw)
        params = vmjax.Params(gamma=args.gamma, p0=args.p0, lambda_w=lam)
    check_params(params, args.allow_unphysical)
    return params


def _cmd_simulate(args) -> int:
    import vmjax

    params = params_from_args(args)
    if args.out is not None:
        check_writable(args.out, "simulate")
    kwargs = run_kwargs(args)
    # The relaxation before wounding uses the run's own integrator, T1 setting, precision and
    # fold rule.
    relax_kwargs = {k: v for k, v in kwargs.items() if k not in ("t_max", "save_every")}
    tissue, relax_time = build_tissue(args, params, relax_kwargs)
    result = vmjax.simulate(tissue, params, progress=args.progress, **kwargs)
    protocol = dict(network_spec(args).as_dict(), preset=args.preset)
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
