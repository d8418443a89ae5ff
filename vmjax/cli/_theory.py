"""The `vmjax theory` command: mean-field thresholds, regimes, closure times and figures.

`add_theory_parser(subparsers)` adds the command to the `vmjax` parser. Every leaf parser sets
`func`, a callable `(args) -> int`; bad input raises `vmjax.InputError` naming the option (the
entry point turns it into one line on stderr and exit code 2). The command line takes a constant
wound tension only; a profile lambda_W(t) is for Python (`vmjax.theory.closure_time(p0,
vmjax.Ramp(...))`, `docs/theory.md`).
"""

import argparse
import functools
import json
import math
import re
from collections.abc import Callable
from typing import Any

from .._domains import ArgumentError, InputError
from ._common import domain

_NULL_NOTE = "null where there is none"

# The theory functions name their arguments; the command line names its options.
_OPTION_NAMES = {
    "n_wound": "--wound-cells",
    "n_cells": "--n-cells",
    "gamma": "--gamma",
    "p0": "--p0",
    "lambda_w": "--lambda-w",
    "lambda_ps": "--lambda-ps",
    "rho_w": "--rho-w",
    "rho": "--rho",
    "n": "--polygon",
    "phi_w": "--phi-w",
    "p0_range": "--p0-min/--p0-max",
    "lambda_range": "--lambda-max",
    "resolution": "--resolution",
    "x_range": "--x-max",
}


def _option_names(message: str) -> str:
    for name, option in _OPTION_NAMES.items():
        message = re.sub(rf"`{name}`", option, message)
        message = re.sub(rf"(?<![\w-]){name}( ?)=", rf"{option}\1=", message)
    return message


def _cli_errors(func: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Re-raise bad input (`vmjax.InputError`) with the options' names in place of the API's
    argument names; anything else is a defect and passes unchanged."""

    @functools.wraps(func)
    def wrapper(args: argparse.Namespace) -> int:
        try:
            return func(args)
        except ArgumentError as e:
            message = e.message(_OPTION_NAMES.get(e.argument, e.argument))
            raise InputError(_option_names(message)) from None
        except InputError as e:
            raise InputError(_option_names(str(e))) from None

    return wrapper


def _number(x: Any) -> float | None:
    """A JSON-safe float: None for NaN and inf (JSON has neither)."""
    value = float(x)
    return value if math.isfinite(value) else None


def _emit(args: argparse.Namespace, title: str, rows: list[tuple[str, Any, str]]) -> int:
    """Print `rows` (key, value, meaning) as one JSON object with --json, else as a table."""
    if args.json:
        print(json.dumps({key: value for key, value, _ in rows}, allow_nan=False))
        return 0
    print(title)
    width = max(len(key) for key, _, _ in rows)
    for key, value, meaning in rows:
        if value is None:
            text = "none"
        elif isinstance(value, float):
            text = f"{value:.6g}"
        else:
            text = str(value)
        print(f"  {key:<{width}}  {text:>12}  {meaning}")
    return 0


def _model(args: argparse.Namespace, *, n_wound: bool = True) -> dict[str, Any]:
    """The model keyword arguments of the theory functions, from the parsed options; an option
    not given takes the theory's default (`vmjax.theory`'s one table of them)."""
    from .. import theory
    from ..theory.internal import make_model

    if args.rho is not None:
        rho = args.rho
    else:
        rho = float(theory.regular_polygon_rho(6 if args.polygon is None else args.polygon))
    given = dict(gamma=args.gamma, n_cells=args.n_cells, rho=rho, rho_w=args.rho_w)
    if n_wound:
        given["n_wound"] = args.wound_cells
    model = make_model({k: v for k, v in given.items() if v is not None})
    return {k: float(v) for k, v in model.kwargs().items() if n_wound or k != "n_wound"}


def _describe(params: dict[str, Any], **extra: Any) -> str:
    parts = [f"{k} = {v:g}" for k, v in extra.items()]
    parts += [
        f"gamma = {params['gamma']:g}",
        f"N_C = {params['n_cells']:g}",
    ]
    if "n_wound" in params:
        parts.append(f"N_W = {params['n_wound']:g}")
    parts += [f"rho = {params['rho']:.6g}", f"rho_W = {params['rho_w']:.6g}"]
    return ", ".join(parts)


def _lambda_w(args: argparse.Namespace, params: dict[str, Any]) -> float:
    """lambda_W from --lambda-w, or from --lambda-ps as lambda_ps + gamma p0."""
    from .. import theory

    if args.lambda_w is not None:
        return args.lambda_w
    return float(theory.lambda_w_from_purse_string(args.lambda_ps, args.p0, gamma=params["gamma"]))


# ----------------------------------------------------------------------------------------------
# Sub-commands.
# ----------------------------------------------------------------------------------------------


def _thresholds(args: argparse.Namespace) -> int:
    from .. import theory

    params = _model(args)
    p0 = args.p0
    rows = [
        ("p0_crit", _number(theory.p0_crit(params["rho"])), "critical shape index rho^(-1/2)"),
        ("p0_bif", _number(theory.p0_bif(**params)), "lambda_W = 0 bifurcation, exact"),
        (
            "p0_bif_first_order",
            _number(theory.p0_bif_first_order(**params)),
            "lambda_W = 0 bifurcation, Eq. 9",
        ),
        ("p0_star", _number(theory.p0_star(**params)), "where lambda_bif meets lambda_clo"),
        ("lambda_clo", _number(theory.lambda_clo(p0, **params)), "closure threshold, Eq. 10"),
        (
            "lambda_bif",
            _number(theory.lambda_bif(p0, **params)),
            f"bifurcation threshold, exact ({_NULL_NOTE})",
        ),
        (
            "lambda_bif_leading_order",
            _number(theory.lambda_bif_leading_order(p0, **params)),
            f"bifurcation threshold, corrected Eq. 11 ({_NULL_NOTE})",
        ),
    ]
    return _emit(args, f"Mean-field thresholds ({_describe(params, p0=p0)})", rows)


def _regime(args: argparse.Namespace) -> int:
    from .. import theory

    params = _model(args)
    lam = _lambda_w(args, params)
    code = int(theory.regime(args.p0, lam, **params))
    name = theory.regime_name(code)
    meaning = {
        "I": "the wound opens",
        "II": "partial closure",
        "IIIa": "closure beyond the bifurcation",
        "IIIb": "closure, with a positive minimum above p_W(0)",
    }[name]
    title = f"Mean-field regime ({_describe(params, p0=args.p0, lambda_W=lam)})"
    return _emit(args, title, [("regime", name, meaning)])


def _closure_time(args: argparse.Namespace) -> int:
    from .. import theory

    params = _model(args)
    lam = _lambda_w(args, params)
    tau = float(theory.closure_time(args.p0, lam, throw=False, **params))
    if math.isnan(tau):
        raise ArgumentError(
            "lambda_w",
            lam,
            "the mean-field closure-time ODE solve did not finish",
            "too close to a threshold? move --lambda-w or --p0 away from it",
        )
    tau_cf = float(theory.closure_time_closed_form(args.p0, lam, **params))
    t = float(theory.dimensional_time(tau, phi_w=args.phi_w))
    rows = [
        ("tau_closure", _number(tau), "integrated mean-field ODE, units of tau_p (null: never)"),
        ("tau_closure_closed_form", _number(tau_cf), "Eq. 12 generalised to rho_W != rho, tau_p"),
        ("t_closure", _number(t), "tau_closure * phi_W, units of tau_mu (Eq. 13)"),
    ]
    title = (
        f"Mean-field closure time ({_describe(params, p0=args.p0, lambda_W=lam, phi_W=args.phi_w)})"
    )
    return _emit(args, title, rows)


def _diagram(args: argparse.Namespace) -> int:
    from ..analysis import meanfield_regimes_figure

    params = _model(args, n_wound=False)
    lambda_range = None if args.lambda_max is None else (0.0, args.lambda_max)
    fig = meanfield_regimes_figure(
        args.wound_cells,
        p0_range=(args.p0_min, args.p0_max),
        lambda_range=lambda_range,
        resolution=args.resolution,
        **params,
    )
    fig.savefig(args.out, dpi=args.dpi)
    rows = [
        ("out", str(args.out), "the regime diagram (Fig. 3)"),
        ("wound_cells", list(args.wound_cells), "N_W of the panels"),
    ]
    return _emit(args, f"Regime diagram ({_describe(params)})", rows)


def _energy(args: argparse.Namespace) -> int:
    from ..analysis import meanfield_energy_figure

    params = _model(args)
    fig = meanfield_energy_figure(
        p0_values=args.p0,
        lambda_w_values=args.lambda_w,
        x_range=(0.0, args.x_max),
        **params,
    )
    fig.savefig(args.out, dpi=args.dpi)
    rows = [
        ("out", str(args.out), "F against p_W / p_W(0) (Fig. 2)"),
        ("p0", list(args.p0), "p0 of the curves"),
        ("lambda_w", list(args.lambda_w), "lambda_W of the panels"),
    ]
    return _emit(args, f"Energy landscape ({_describe(params)})", rows)


# ----------------------------------------------------------------------------------------------
# Parsers.
# ----------------------------------------------------------------------------------------------


def _model_parent(*, wound_cells: bool) -> argparse.ArgumentParser:
    parent = argparse.ArgumentParser(add_help=False)
    group = parent.add_argument_group("model")
    # No defaults here: an option not given takes the theory's own (`vmjax.theory`).
    group.add_argument("--gamma", type=float, help="perimeter stiffness gamma (default 1.429)")
    group.add_argument(
        "--n-cells", type=domain("--n-cells"), metavar="NC", help="cells N_C (default 225)"
    )
    if wound_cells:
        group.add_argument(
            "--wound-cells",
            type=domain("--wound-cells", "n_wound"),
            required=True,
            metavar="NW",
            help="wound cells N_W",
        )
    shape = group.add_mutually_exclusive_group()
    shape.add_argument(
        "--polygon",
        type=domain("--polygon"),
        default=None,  # 6; None so that argparse sees "--polygon 6 --rho R" as a conflict
        metavar="N",
        help="cells are regular N-gons: rho = 1/(4 N tan(pi/N)) (default 6)",
    )
    shape.add_argument("--rho", type=float, metavar="R", help="cell isoperimetric ratio a/p^2")
    group.add_argument(
        "--rho-w", type=float, metavar="RW", help="wound isoperimetric ratio (default rho)"
    )
    parent.add_argument("--json", action="store_true", help="print one JSON object")
    return parent


def _lambda_options(parser: argparse.ArgumentParser) -> None:
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument(
        "--lambda-w",
        type=float,
        metavar="L",
        help="wound tension lambda_W, a constant (a profile lambda_W(t) is for Python: "
        "vmjax.theory.closure_time(p0, vmjax.Ramp(...)))",
    )
    group.add_argument(
        "--lambda-ps",
        type=float,
        metavar="L",
        help="purse-string tension lambda_ps, with lambda_W = lambda_ps + gamma p0",
    )


def _leaf(
    sub: Any,
    name: str,
    func: Callable[[argparse.Namespace], int],
    parent: argparse.ArgumentParser,
    help_: str,
) -> argparse.ArgumentParser:
    parser = sub.add_parser(name, parents=[parent], help=help_, description=help_)
    parser.set_defaults(func=_cli_errors(func))
    return parser


def add_theory_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add the `theory` command and its sub-commands to an argparse `subparsers` object.

    Sub-commands: `thresholds`, `regime`, `closure-time`, `diagram`, `energy`. Each leaf
    parser sets `func`, a callable `(args) -> int` that prints its result (one JSON object with
    `--json`, a table otherwise) and raises `vmjax.InputError` for bad input.

    **Arguments:**

    - `subparsers`: the object returned by `ArgumentParser.add_subparsers()`.

    **Returns:**

    The `theory` parser.
    """
    theory = subparsers.add_parser(
        "theory",
        help="mean-field theory: thresholds, regimes, closure times, figures",
        description="Mean-field theory of wound healing (the paper's Sec. 2B), with a constant "
        "wound tension (profiles lambda_W(t): vmjax.theory from Python).",
    )
    sub = theory.add_subparsers(dest="theory_command", metavar="COMMAND", required=True)
    single = _model_parent(wound_cells=True)

    p = _leaf(
        sub,
        "thresholds",
        _thresholds,
        single,
        "p0_crit, p0_bif (exact, Eq. 9), p0*, lambda_clo (Eq. 10), lambda_bif (exact, Eq. 11)",
    )
    p.add_argument("--p0", type=float, required=True, help="target shape index p0")

    p = _leaf(sub, "regime", _regime, single, "the regime I, II, IIIa or IIIb of (p0, lambda_W)")
    p.add_argument("--p0", type=float, required=True, help="target shape index p0")
    _lambda_options(p)

    p = _leaf(
        sub,
        "closure-time",
        _closure_time,
        single,
        "closure time: integrated mean-field ODE and Eq. 12; t = tau phi_W (Eq. 13)",
    )
    p.add_argument("--p0", type=float, required=True, help="target shape index p0")
    _lambda_options(p)
    p.add_argument(
        "--phi-w",
        type=domain("--phi-w"),
        default=1.0,
        metavar="F",
        help="wound shape factor phi_W in tau_p = phi_W tau_mu (default 1)",
    )

    p = _leaf(
        sub,
        "diagram",
        _diagram,
        _model_parent(wound_cells=False),
        "draw the regime diagram in the (p0, lambda_W) plane (Fig. 3)",
    )
    p.add_argument("--out", required=True, metavar="FILE", help="image file to write (.png, ...)")
    p.add_argument(
        "--wound-cells",
        type=domain("--wound-cells", "n_wound"),
        nargs="+",
        default=[1, 10],
        metavar="NW",
        help="N_W of each panel (default 1 10)",
    )
    p.add_argument("--p0-min", type=float, default=3.0, help="p0 axis start (default 3.0)")
    p.add_argument("--p0-max", type=float, default=4.0, help="p0 axis end (default 4.0)")
    p.add_argument(
        "--lambda-max",
        type=domain("--lambda-max"),
        default=None,
        help="lambda_W axis end (default 1.5 lambda_clo(p0_min))",
    )
    p.add_argument(
        "--resolution", type=domain("--resolution"), default=201, help="grid points per axis"
    )
    p.add_argument(
        "--dpi", type=domain("--dpi"), default=150.0, help="image resolution (default 150)"
    )

    energy_parent = _model_parent(wound_cells=False)
    p = _leaf(
        sub,
        "energy",
        _energy,
        energy_parent,
        "draw F against p_W / p_W(0) for several p0 and lambda_W (Fig. 2)",
    )
    p.add_argument("--out", required=True, metavar="FILE", help="image file to write (.png, ...)")
    p.add_argument(
        "--wound-cells",
        type=domain("--wound-cells", "n_wound"),
        default=10,
        metavar="NW",
        help="wound cells N_W (default 10)",
    )
    p.add_argument(
        "--p0",
        type=float,
        nargs="+",
        default=[3.5, 3.6, 3.7, 3.75, 3.85],
        help="p0 of the curves",
    )
    p.add_argument(
        "--lambda-w",
        type=float,
        nargs="+",
        default=[0.0, 0.2],
        metavar="L",
        help="lambda_W of each panel (default 0 0.2)",
    )
    p.add_argument(
        "--x-max",
        type=domain("--x-max"),
        default=2.0,
        help="the p_W / p_W(0) axis runs from 0 to this (default 2)",
    )
    p.add_argument(
        "--dpi", type=domain("--dpi"), default=150.0, help="image resolution (default 150)"
    )
    return theory
