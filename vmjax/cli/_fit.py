"""`vmjax fit`: the model's parameters from observed wound curves (a CSV file)."""

from __future__ import annotations

import argparse
import json
import os
import sys

from ._common import check_writable, domain, enable_compilation_cache, finite_float
from ._simulate import RAMP_FLAGS, add_network_flags, add_tension_flags, build_tissue

_MODEL_FLAGS = ("gamma", "p0", "lambda_w", "k", "phi_w", *RAMP_FLAGS)
# The API's arguments that the command line spells otherwise.
_FLAGS = {"fit": "params", "t_offset": "t_offset", "max_starts": "max_starts"}
_TENSIONS = ("constant", "ramp")
_PER_CURVE = ("t_offset", "scale")


def add_fit_parser(sub) -> None:
    """Add the `fit` command to an argparse `subparsers` object."""
    from .._domains import DOMAINS

    p = sub.add_parser(
        "fit",
        help="fit gamma, p0, lambda_W (or a ramped tension) to observed wound curves",
        description=(
            "Fit the model's parameters to observed wound perimeter and/or area curves (a CSV "
            "file with columns t, perimeter and/or area, optional curve and sigma) by "
            "Levenberg-Marquardt, with standard errors, profile likelihoods (--profile), a "
            "comparison of tensions (--compare constant,ramp) and what the data leave "
            "undetermined. The vertex model simulates the tissue of --network (as for `vmjax "
            "simulate`); the mean field integrates Eq. 7/8. Every fitted parameter not given "
            "(--start, or its flag) starts from the data: the time scale from the curve's "
            "half-time, a ramp's rise from its recoil peak, p0 and the tension from the mean "
            "field; a start where the model fails is replaced by others (--max-starts). Times "
            "are in tau_mu and lengths in sqrt(A0) unless --time-unit / --cell-area / "
            "--normalise say otherwise. Exits with 1 when the fit fails (the status says why)."
        ),
    )
    p.add_argument("data", metavar="DATA.csv", help="the observed curves")
    p.add_argument("--model", choices=("vertex", "meanfield"), default="vertex")
    p.add_argument(
        "--params",
        default=None,
        help="the parameters to fit, comma-separated among gamma, p0, lambda_w, k (vertex), "
        "phi_w (mean field), a ramp's lambda_0, lambda_1, t_on, t_ramp (default: p0 and the "
        "tension's: lambda_w, or lambda_1, t_on, t_ramp)",
    )
    add_network_flags(p)
    p.add_argument("--gamma", type=domain("--gamma"), default=None, help="gamma (1.429)")
    p.add_argument("--p0", type=domain("--p0"), default=None, help="p0: a start, or fixed")
    p.add_argument(
        "--lambda-w", type=domain("--lambda-w"), default=None, help="lambda_W: start or fixed"
    )
    p.add_argument("--k", type=domain("--k"), default=None, help="vertex: area modulus k (1)")
    p.add_argument("--phi-w", type=domain("--phi-w"), default=None, help="mean field: phi_W (1)")
    # A ramp's flags: each value a start (fitted) or fixed; lambda_0 is 0 unless given.
    add_tension_flags(p)
    p.add_argument("--no-t1", dest="t1", action="store_false", default=None, help="vertex: no T1s")
    p.add_argument(
        "--time-unit",
        choices=DOMAINS["time_unit"].choices,
        default=None,
        help="the data's time unit: fits the time scale (data units per tau_mu)",
    )
    p.add_argument(
        "--t-offset",
        default=None,
        help="the data time of the model's t = 0 (the ablation; 0), or 'fit' to fit it",
    )
    p.add_argument(
        "--cell-area",
        type=domain("--cell-area"),
        default=None,
        help="mean cell area in the data's length unit squared (converts lengths)",
    )
    p.add_argument("--length-unit", default=None, help="the data's length unit, e.g. um (labels)")
    p.add_argument("--normalise", action="store_true", help="divide each curve by its first value")
    p.add_argument("--t-start", type=finite_float("--t-start"), default=None, help="fit window")
    p.add_argument("--t-end", type=finite_float("--t-end"), default=None, help="fit window")
    p.add_argument(
        "--noise",
        choices=DOMAINS["noise"].choices,
        default=None,
        help="the noise model: abs (a common sigma) or rel (proportional to the value); "
        "default: the data's sigma column, else abs",
    )
    p.add_argument(
        "--per-curve",
        default=None,
        help="nuisance parameters freed per curve (curve column): t_offset, scale",
    )
    p.add_argument(
        "--start",
        default=None,
        metavar="NAME=VALUE,...",
        help="starting values, e.g. 'p0=3.4,time_scale=30' (the others from the data)",
    )
    p.add_argument(
        "--n-starts", type=domain("--n-starts"), default=None,
        help="good fits to make, the best kept (1; the mean field 3)",
    )  # fmt: skip
    p.add_argument(
        "--max-starts", type=domain("--max-starts", "n_starts"), default=None,
        help="solves at most, failed starts replaced (6)",
    )  # fmt: skip
    p.add_argument(
        "--profile",
        default=None,
        help="profile likelihoods of these fitted parameters, comma-separated (95%% intervals)",
    )
    p.add_argument(
        "--profile-points", type=domain("--profile-points", "n_starts"), default=None,
        help="points of each profile at most (15)",
    )  # fmt: skip
    p.add_argument(
        "--compare",
        default=None,
        help="fit each tension and compare them (AIC, AICc, BIC, likelihood ratio), e.g. "
        "constant,ramp; the output is the preferred one's",
    )
    p.add_argument(
        "--allow-unphysical", action="store_true", help="parameters outside the physical range"
    )
    p.add_argument("--out", default=None, help="folder for fit.json and the figures")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=_cmd_fit, relax_time=None, preset=None)


def parse_names(flag_name: str, spec: str | None, allowed=None) -> tuple | None:
    """A comma-separated list of names (`None` stays `None`).

    **Raises:** `vmjax.ArgumentError` naming the flag for an empty item, a repeated name or one
    outside `allowed`."""
    from .._domains import ArgumentError

    if spec is None:
        return None
    names = tuple(s.strip() for s in spec.split(","))
    if any(not n for n in names):
        raise ArgumentError(flag_name, spec, "an empty item (a stray comma?)")
    if len(set(names)) != len(names):
        raise ArgumentError(flag_name, spec, "names an item twice")
    for n in names:
        if allowed is not None and n not in allowed:
            raise ArgumentError(flag_name, n, f"must be among {', '.join(allowed)}")
    return names


def parse_assignments(flag_name: str, spec: str | None) -> dict | None:
    """`NAME=VALUE,...` as a dict of finite numbers (`None` stays `None`).

    **Raises:** `vmjax.ArgumentError` naming the flag for an item that is not `NAME=NUMBER`."""
    import math

    from .._domains import ArgumentError

    if spec is None:
        return None
    out = {}
    for item in spec.split(","):
        name, sep, value = item.partition("=")
        name = name.strip()
        try:
            if not (sep and name):
                raise ValueError
            v = float(value)
            if not math.isfinite(v):
                raise ValueError
        except ValueError:
            raise ArgumentError(
                flag_name, spec, f"{item.strip()!r} is not NAME=NUMBER (e.g. 'p0=3.4,t_on=2')"
            ) from None
        if name in out:
            raise ArgumentError(flag_name, spec, f"gives {name} twice")
        out[name] = v
    if not out:
        raise ArgumentError(flag_name, spec, "gives no value")
    return out


def _refuse_inapplicable(args) -> None:
    """Flags that do not apply to the chosen model are refused, not ignored."""
    from .._domains import ArgumentError

    if args.model == "meanfield":
        for flag, given in (("--no-t1", args.t1 is False), ("--k", args.k is not None)):
            if given:
                raise ArgumentError(
                    flag.lstrip("-").replace("-", "_"),
                    ArgumentError.NO_VALUE,
                    "applies to the vertex model only (the mean field has no T1s and no k)",
                )
    elif args.phi_w is not None:
        raise ArgumentError(
            "phi_w", args.phi_w, "applies to the mean field only (--model meanfield)"
        )
    if getattr(args, "tension", None) == "piecewise" or args.lambda_knots is not None:
        raise ArgumentError(
            "tension", "piecewise", "a fit takes a constant or a ramped tension (--tension ramp)"
        )
    ramp = [n for n in RAMP_FLAGS if getattr(args, n) is not None]
    if ramp and args.tension == "constant":
        raise ArgumentError(ramp[0], getattr(args, ramp[0]), "applies to --tension ramp only")


def _options(args):
    """The `FitOptions` of the flags (the API's names of a bad value turned into the flags')."""
    from .._domains import ArgumentError
    from ..inference import FitOptions

    names = parse_names("params", args.params)
    values = {n: getattr(args, n) for n in _MODEL_FLAGS if getattr(args, n) is not None}
    start = parse_assignments("start", args.start) or {}
    compare = parse_names("compare", args.compare, _TENSIONS)
    if compare is not None and len(compare) < 2:
        raise ArgumentError("compare", args.compare, "compares two tensions or more")
    ramp_given = any(n in values for n in RAMP_FLAGS)
    tension = args.tension or ("ramp" if ramp_given and not compare else None)
    # A parameter's flag is its start where it is fitted (by one of the compared tensions),
    # else its fixed value.
    try:
        base = FitOptions.create(model=args.model, fit=names, tension=tension,
                                 compare=compare or (), time_unit=args.time_unit)  # fmt: skip
        fitted = set()
        for t in base.model.compare or (None,):
            fitted |= set((base if t is None else base.for_tension(t)).fitted_names())
    except ArgumentError as e:
        raise _as_flag(e) from None
    keywords = dict(
        model=args.model,
        fit=names,
        tension=tension,
        compare=compare or (),
        fixed={k: v for k, v in values.items() if k not in fitted} or None,
        start={**{k: v for k, v in values.items() if k in fitted}, **start} or None,
        n_starts=args.n_starts,
        time_unit=args.time_unit,
        t_offset=args.t_offset,
        cell_area=args.cell_area,
        length_unit=args.length_unit,
        normalise=args.normalise,
        t_start=args.t_start,
        t_end=args.t_end,
        noise=args.noise,
        per_curve=parse_names("per_curve", args.per_curve, _PER_CURVE) or (),
        profile=parse_names("profile", args.profile) or (),
        allow_unphysical=args.allow_unphysical,
    )
    if args.max_starts is not None:
        keywords["max_starts"] = args.max_starts
    if args.profile_points is not None:
        keywords["profile_points"] = args.profile_points
    if args.model == "vertex":
        keywords["t1"] = args.t1 is not False
    try:
        opts = FitOptions.create(**keywords)
        for tension in opts.model.compare or (None,):
            o = opts if tension is None else opts.for_tension(tension)
            fitted = o.fitted_names()
            bad = [n for n in o.profiles.profile if n not in fitted]
            if bad:
                raise ArgumentError(
                    "profile", bad[0], f"is not fitted (the fitted are {', '.join(fitted)})"
                )
    except ArgumentError as e:
        raise _as_flag(e) from None
    return opts


def _as_flag(e):
    """An `ArgumentError` of the API renamed to the command line's flag."""
    from .._domains import ArgumentError

    if e.argument in _FLAGS:
        return ArgumentError(_FLAGS[e.argument], e.value, e.allowed, e.hint)
    return e


def _cmd_fit(args: argparse.Namespace) -> int:
    import vmjax
    from vmjax.inference import load_data

    from .._domains import DOMAINS, ArgumentError

    _refuse_inapplicable(args)
    opts = _options(args)
    if args.out is not None:
        check_writable(args.out, "fit")
    data = load_data(args.data)  # before any simulation: a bad file fails fast
    tissue = None
    if args.model == "vertex" or args.network != "hex" or args.wound_cells != 1:
        gamma = DOMAINS["gamma"].default if args.gamma is None else args.gamma
        tissue, _ = build_tissue(args, vmjax.Params(gamma, args.p0 or 3.6, 0.0))
        if not tissue.has_wound:
            raise ArgumentError(
                "wound_cells", 0, "a fit needs a wounded tissue: give --wound-cells N >= 1"
            )
    enable_compilation_cache()  # a second run skips most of the compilation
    try:
        result = vmjax.fit(data, tissue, options=opts)
    except ArgumentError as e:
        raise _as_flag(e) from None
    summary = result.summary()
    summary["data"] = os.fspath(args.data)
    summary["version"] = vmjax.__version__
    if args.out is not None:
        _write(args.out, result, summary)
    if args.json:
        json.dump(summary, sys.stdout)
        sys.stdout.write("\n")
    else:
        _print(result, args)
    return 0 if result.converged else 1


def _write(out, result, summary) -> None:
    """fit.json and fit.png; a figure per profile; the comparison's figure."""
    from .._plotting import save
    from ..analysis import plot_comparison, plot_fit, plot_profile
    from ._outputs import write_summary

    write_summary(out, "fit", summary, lambda: plot_fit(result))
    for name in result.profiles:
        save(plot_profile(result, name), os.path.join(out, f"profile_{name}.png"), dpi=130)
    if result.comparison is not None:
        save(plot_comparison(result), os.path.join(out, "comparison.png"), dpi=130)


def _print(result, args) -> None:
    print(f"{result.model} fit ({result.tension} tension) of {args.data}: {result.status}")
    for n in result.names:
        se = result.stderr[n]
        if se is None:  # a point of the undetermined line is not an estimate
            stop = f"{result.estimates[n]:.4g}"
            print(f"  {n:<14} {'undetermined':>12}  (the fit stopped at {stop})")
        else:
            print(f"  {n:<14} {result.estimates[n]:>12.6g}  +- {se:.3g}")
        prof = result.profiles.get(n)
        if prof is not None:
            lo, hi = prof["interval"] or (None, None)
            show = [("not identified" if x is None else f"{x:.4g}") for x in (lo, hi)]
            print(f"  {'':<14} 95% profile interval [{show[0]}, {show[1]}]")
    tau = result.tau_mu
    if tau is not None:
        se = "" if tau["stderr"] is None else f" +- {tau['stderr']:.3g}"
        print(f"  tau_mu = {tau['value']:.4g}{se} {tau['unit']}")
    for d in result.identifiability.determined if result.identifiability.undetermined else ():
        print(f"  determined: {d['text']}")
    aicc = "-" if result.aicc is None else f"{result.aicc:.2f}"
    print(f"  noise {result.noise['model']}, log L {result.log_likelihood:.6g}, AICc {aicc}, "
          f"{result.n_iterations} iterations, {result.n_rerecords} recordings, "
          f"{result.n_starts} starts")  # fmt: skip
    if result.comparison is not None:
        c = result.comparison
        for name, m in c["models"].items():
            mark = "*" if name == c["preferred"] else " "
            aicc = "-" if m["aicc"] is None else f"{m['aicc']:.2f}"
            print(f"  {mark} {name:<9} AICc {aicc}, delta {m['delta_aicc']:.3g}, log L "
                  f"{m['log_likelihood']:.6g}, k {m['n_params']}: {m['status'][:60]}")  # fmt: skip
        lr = c.get("lr_test")
        if lr:
            print(f"  likelihood ratio {lr['statistic']:.4g} on {lr['dof']} dof: "
                  f"p = {lr['p_value']:.3g}")  # fmt: skip
    if args.out is not None:
        print(f"wrote {args.out}/fit.json and the figures")
