"""The options of a fit, grouped by concern, each defined once: its name, default, domain and doc.

`vmjax.fit` takes them as flat keywords (`fit(data, tissue, normalise=True, n_starts=4)`) or as
one `FitOptions` (`fit(data, tissue, options=FitOptions(data=DataOptions(normalise=True)))`);
the command line builds the same objects. Each group is an immutable `equinox.Module` whose
fields are the options: a field's default is the option's default, and its metadata hold the
domain and the one-line doc from which the checks, `vmjax.fit`'s docstring and the table of
`docs/inference.md` are made. A new option (a noise model, a kind of start) is one field in
one group.

- `ModelOptions`: the model and its parameters (which are fitted, fixed, bounded).
- `DataOptions`: the data's units and window, and the largest number of observations.
- `NoiseOptions`: what the residuals are compared with.
- `StartOptions`: where the solves start.
- `SolverOptions`: the limits of the solver loop.
- `ProfileOptions`: the profile likelihoods computed after the fit.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import textwrap
from collections.abc import Mapping
from typing import Any

import equinox as eqx

from .._domains import DOMAINS, ArgumentError, Domain
from ._model import DEFAULT_FIT, FIT_PARAMETERS, PER_CURVE, RAMP_PARAMETERS, TENSIONS

#: The time units a data file may be in (`time_unit`): seconds, minutes, hours.
TIME_UNITS = DOMAINS["time_unit"].choices
#: The noise models (`noise`): a common absolute sigma, or sigma proportional to the value.
NOISE_MODELS = DOMAINS["noise"].choices
# Starts may also name a per-curve parameter of one curve, `t_offset[a]`, or `scale` (every
# curve's scale).
_START_NAMES = (*FIT_PARAMETERS, "scale")
#: The default limit on the observations of one fit (`DataOptions.max_observations`): a vertex
#: fit of 10^4 rows took 0.9 s, a mean-field fit of 10^5 rows 17 s (`docs/inference.md`,
#: "Large data files").
MAX_OBSERVATIONS = 100_000
_RHO_MAX = 1.0 / (4.0 * math.pi)  # the circle's area / perimeter^2, the largest there is


def _option(default, doc: str, domain: Domain | None = None, check=None):
    """A field of an option group: its default, one line of doc, and a `Domain` or a `check`
    function `(name, value) -> value` (`None` passes where it is the default)."""
    return eqx.field(default=default, metadata=dict(doc=doc, domain=domain, check=check))


def _items(name: str, value, allowed) -> tuple:
    if isinstance(value, str):
        value = tuple(v.strip() for v in value.split(","))
    try:
        names = tuple(value)
    except TypeError:
        raise ArgumentError(name, value, "must be a tuple of names") from None
    for n in names:
        if n not in allowed:
            raise ArgumentError(name, n, f"must name items among {', '.join(allowed)}")
    if len(set(names)) != len(names):
        raise ArgumentError(name, ", ".join(names), "names an item twice")
    return names


def _names(name: str, value) -> tuple:
    names = _items(name, value, FIT_PARAMETERS)
    if not names:
        raise ArgumentError(name, ArgumentError.NO_VALUE, "names no parameter")
    return names


def _tensions(name: str, value) -> tuple:
    names = _items(name, value, TENSIONS)
    if len(names) == 1:
        raise ArgumentError(name, names[0], "compares two models or more (e.g. constant,ramp)")
    return names


def _per_curve(name: str, value) -> tuple:
    return _items(name, value, PER_CURVE)


def _start_key(name: str, k) -> None:
    """A start's key: a parameter, `scale`, or one curve's `t_offset[label]` / `scale[label]`."""
    if k in _START_NAMES:
        return
    if isinstance(k, str) and k.endswith("]") and "[" in k and k.split("[")[0] in PER_CURVE:
        return
    raise ArgumentError(
        name, k, f"must name parameters among {', '.join(_START_NAMES)} (or t_offset[curve])"
    )


def _values(name: str, value) -> dict:
    if not isinstance(value, Mapping):
        raise ArgumentError(name, value, "must be a dict {parameter: value}")
    out = {}
    for k, v in value.items():
        if name == "start":
            _start_key(name, k)
        elif k not in FIT_PARAMETERS:
            raise ArgumentError(name, k, f"must name parameters among {', '.join(FIT_PARAMETERS)}")
        try:
            out[k] = _finite(k, v)
        except ArgumentError:
            raise ArgumentError(name, f"{{{k!r}: {v!r}}}", "must give finite numbers") from None
    return out


def _finite(name: str, value) -> float:
    return Domain("real").check(name, value)


def _bounds(name: str, value) -> dict:
    if not isinstance(value, Mapping):
        raise ArgumentError(name, value, "must be a dict {parameter: (lo, hi)}")
    out = {}
    for k, pair in value.items():
        if k not in FIT_PARAMETERS:
            raise ArgumentError(name, k, f"must name parameters among {', '.join(FIT_PARAMETERS)}")
        try:
            lo, hi = (float(x) for x in pair)
        except (TypeError, ValueError):
            raise ArgumentError(name, pair, f"for {k} must be two numbers (lo, hi)") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ArgumentError(name, pair, f"for {k} must be two increasing finite numbers")
        out[k] = (lo, hi)
    return out


def _t_offset(name: str, value):
    if value == "fit":
        return "fit"
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise ArgumentError(name, value, "must be a number or 'fit'") from None
    return _finite(name, value)


def _ratio(name: str, value) -> float | None:
    return None if value is None else Domain("real", 1, None, lo_open=True).check(name, value)


class ModelOptions(eqx.Module):
    """The model and its parameters (`FIT_PARAMETERS`)."""

    model: str = _option(
        "vertex",
        "'vertex' (the vertex model of `tissue`, through exact replays of `simulate`) or "
        "'meanfield' (the mean-field ODE, Eq. 7/8)",
        Domain("choice", choices=("vertex", "meanfield")),
    )
    fit: tuple | None = _option(
        None,
        "the parameters to fit, among FIT_PARAMETERS (time_scale and t_offset are added by "
        "time_unit and t_offset='fit'); default p0 and the tension's: lambda_w, or a ramp's "
        "lambda_1, t_on, t_ramp",
        check=_names,
    )
    tension: str | None = _option(
        None,
        "the wound tension: 'constant' (lambda_w) or 'ramp' (lambda_0 + (lambda_1 - lambda_0)"
        "(1 + tanh((t - t_on) / t_ramp)) / 2; lambda_0 0 unless fitted or fixed); default: "
        "ramp where a ramp's parameter is fitted, fixed or started, else constant",
        Domain("choice", choices=TENSIONS),
    )
    compare: tuple = _option(
        (),
        "tensions to compare (e.g. ('constant', 'ramp')): each fitted to the same data with its "
        "own start; the result is the preferred one's (by AICc), with `comparison`",
        check=_tensions,
    )
    fixed: dict | None = _option(
        None,
        "values of the parameters not fitted (default gamma 1.429, k 1, phi_w 1)",
        check=_values,
    )
    bounds: dict | None = _option(
        None,
        "{name: (lo, hi)} box constraints (through a logistic map); unbounded positive "
        "parameters go through a logarithm",
        check=_bounds,
    )
    n_cells: int | None = _option(
        None, "the mean field's N_C (default: from the tissue, else 225)", DOMAINS["n_cells"]
    )
    n_wound: int | None = _option(
        None, "the mean field's N_W (default: from the tissue, else 1)", DOMAINS["n_wound"]
    )
    rho: float | None = _option(
        None,
        "the mean field's isoperimetric ratio a / p^2 of the cells (default: the tissue's, else "
        "the regular hexagon's)",
        Domain("real", 0, _RHO_MAX, lo_open=True),
    )
    rho_w: float | None = _option(
        None,
        "the wound's a / p^2 (default: the tissue's wound, else rho)",
        Domain("real", 0, _RHO_MAX, lo_open=True),
    )
    rtol: float = _option(
        1e-8,
        "tolerance of the simulations and replays (derivatives need tighter ones than values; "
        "atol = rtol / 100 unless given among the simulate options)",
        Domain("real", 0, 1, True, True),
    )
    allow_unphysical: bool = _option(
        False, "accept a start and estimates outside the model's physical range", Domain("bool")
    )

    def __post_init__(self):
        _check_fields(self)


class DataOptions(eqx.Module):
    """The data's units and window (`docs/inference.md`, "Units and residuals")."""

    time_unit: str | None = _option(
        None,
        "the data's time unit, one of 's', 'min', 'h': frees time_scale (data time units per "
        "tau_mu); default: the data are in tau_mu",
        DOMAINS["time_unit"],
    )
    t_offset: float | str | None = _option(
        None,
        "the data time of the model's t = 0 (the ablation; default 0), or 'fit' to fit it",
        check=_t_offset,
    )
    cell_area: float | None = _option(
        None,
        "the mean cell area in the data's length unit squared (converts lengths); default: the "
        "data are in sqrt(A0) and A0",
        DOMAINS["cell_area"],
    )
    normalise: bool = _option(
        False, "divide each curve, and the model, by its first value in the window", Domain("bool")
    )
    length_unit: str | None = _option(
        None,
        "the name of the data's length unit (e.g. 'um'), for reports and figures",
        check=lambda name, v: str(v),
    )
    per_curve: tuple = _option(
        (),
        "nuisance parameters freed per curve of a file with several (`curve` column): "
        "'t_offset' (each its own time of ablation), 'scale' (each its own length scale)",
        check=_per_curve,
    )
    t_start: float | None = _option(None, "the fit window's first data time", Domain("real"))
    t_end: float | None = _option(None, "the fit window's last data time", Domain("real"))
    max_observations: int = _option(
        MAX_OBSERVATIONS,
        "the most observations (rows in the window) a fit takes: subsample longer curves",
        Domain("int", 1, 10**8),
    )

    def __post_init__(self):
        _check_fields(self)
        if self.t_start is not None and self.t_end is not None and self.t_start >= self.t_end:
            raise ArgumentError(
                "t_end", self.t_end, f"must be after t_start = {self.t_start:g} (the fit window)"
            )


class NoiseOptions(eqx.Module):
    """The noise model, and what the residuals are compared with to say whether a fit
    describes the data (`docs/inference.md`, "Noise")."""

    noise: str | None = _option(
        None,
        "the noise model: 'abs' (a common sigma) or 'rel' (sigma proportional to the model's "
        "value, for sizes spanning a decade); its scale is estimated. Default: the data's "
        "`sigma` column where given, else 'abs'",
        DOMAINS["noise"],
    )
    max_noise_ratio: float | None = _option(
        3.0,
        "a fit whose residuals' RMS exceeds this many times the noise the data show (estimated "
        "from neighbouring samples) is reported as not a good fit; None: no such check",
        check=_ratio,
    )

    def __post_init__(self):
        _check_fields(self)


class StartOptions(eqx.Module):
    """Where the solves start."""

    start: dict | None = _option(
        None,
        "starting values of some or all fitted parameters (the others from the data: the time "
        "scale and offset from the curve's half-time, the model's from the mean-field fit, a "
        "ramp's from the curve's shape)",
        check=_values,
    )
    n_starts: int | None = _option(
        None,
        "solves ending at a good fit to make (the best kept), from the data-driven start, the "
        "mean field's, a space-filling design over the parameters' ranges; default 1 for the "
        "vertex model, 3 for the mean field (cheap; its cost has local minima where closure "
        "crosses a sample)",
        DOMAINS["n_starts"],
    )
    max_starts: int = _option(
        6,
        "solves at most: where the first start does not end at a good fit, the others (and "
        "a design of twice as many points) are screened by their cost, those where the model "
        "fails (a fold, no response) set aside, and the cheapest solved",
        Domain("int", 1, 10**4),
    )
    seed: int = _option(0, "the random seed of the space-filling design", DOMAINS["seed"])

    def __post_init__(self):
        _check_fields(self)


class SolverOptions(eqx.Module):
    """The limits of the solver loop (`docs/inference.md`, "The solver")."""

    max_iterations: int = _option(
        200, "Levenberg-Marquardt steps of each solve at most", Domain("int", 1, 10**6)
    )
    max_rerecords: int = _option(
        200,
        "new recordings of the vertex model in a fit at most (each costs one simulate)",
        Domain("int", 0, 10**6),
    )

    def __post_init__(self):
        _check_fields(self)


class ProfileOptions(eqx.Module):
    """The profile likelihoods computed after the fit (`FitResult.profile`)."""

    profile: tuple = _option(
        (),
        "parameters whose profile likelihood to compute (each stepped on both sides of the "
        "optimum, the others re-optimised, until the 95% level or a bound)",
        check=lambda name, v: _items(name, v, FIT_PARAMETERS),
    )
    profile_points: int = _option(
        15, "points of each profile at most (the optimum included)", Domain("int", 3, 1001)
    )

    def __post_init__(self):
        _check_fields(self)


#: The option groups of `FitOptions`, by its field name.
OPTION_GROUPS = dict(
    model=ModelOptions,
    data=DataOptions,
    noise=NoiseOptions,
    starts=StartOptions,
    solver=SolverOptions,
    profiles=ProfileOptions,
)


def _check_fields(group) -> None:
    """Check and convert every option of `group` against its definition (in `__post_init__`,
    where an equinox Module may still set its fields)."""
    for f in dataclasses.fields(group):
        value = getattr(group, f.name)
        if value is None and f.default is None:  # "choose for me"
            continue
        domain, check = f.metadata.get("domain"), f.metadata.get("check")
        if check is not None:
            value = check(f.name, value)
        elif domain is not None:
            value = domain.check(f.name, value)
        object.__setattr__(group, f.name, value)


def _simulate_keywords() -> set:
    """The keyword arguments of `vmjax.simulate` (those the fit sets are refused later)."""
    from ..dynamics import simulate

    return set(inspect.signature(simulate).parameters) - {"tissue", "params"}


def option_table() -> dict[str, tuple[str, dataclasses.Field]]:
    """`{option: (group, field)}` of every option of `FitOptions`, in the groups' order."""
    out = {}
    for group, cls in OPTION_GROUPS.items():
        for f in dataclasses.fields(cls):
            out[f.name] = (group, f)
    return out


def options_markdown() -> str:
    """Every option as a markdown table (option, group, default, meaning): the table of
    `docs/inference.md`, which the tests keep equal to this."""
    rows = ["| option | group | default | meaning |", "|---|---|---|---|"]
    for name, (group, f) in option_table().items():
        doc = f.metadata["doc"].replace("|", "\\|")
        rows.append(f"| `{name}` | {group} | `{f.default!r}` | {doc} |")
    return "\n".join(rows) + "\n"


def options_doc(indent: str = "    ") -> str:
    """Every option as a docstring list (`- name (default): doc`), grouped."""
    lines = []
    for group, cls in OPTION_GROUPS.items():
        lines.append(f"{indent}*{cls.__name__}* (`FitOptions.{group}`):")
        for f in dataclasses.fields(cls):
            text = f"- `{f.name}` (default {f.default!r}): {f.metadata['doc']}."
            wrapped = textwrap.wrap(text, 96 - len(indent), subsequent_indent="  ")
            lines += [indent + w for w in wrapped]
    return "\n".join(lines).lstrip()


class FitOptions(eqx.Module):
    """Every option of a fit, by concern (each group's fields are its options).

    **Fields:** `model` (`ModelOptions`), `data` (`DataOptions`), `noise` (`NoiseOptions`),
    `starts` (`StartOptions`), `solver` (`SolverOptions`), `profiles` (`ProfileOptions`), and
    `simulate` (a dict of keyword
    arguments of every `vmjax.simulate` of the vertex model, e.g. `t1`, `l_min`).
    `FitOptions.create(**keywords)` builds one from the flat keywords of `vmjax.fit`.
    """

    model: ModelOptions = ModelOptions()
    data: DataOptions = DataOptions()
    noise: NoiseOptions = NoiseOptions()
    starts: StartOptions = StartOptions()
    solver: SolverOptions = SolverOptions()
    profiles: ProfileOptions = ProfileOptions()
    simulate: dict = eqx.field(default_factory=dict)

    def __post_init__(self):
        for group, cls in OPTION_GROUPS.items():
            if not isinstance(getattr(self, group), cls):
                raise ArgumentError(
                    group, type(getattr(self, group)).__name__, f"must be a {cls.__name__}"
                )
        sim = dict(self.simulate)
        unknown = sorted(set(sim) - _simulate_keywords())
        if unknown:  # as Python says it of any function (a misspelt option lands here)
            raise TypeError(f"fit() got an unexpected keyword argument {unknown[0]!r}")
        for key in ("t_max", "save_ts", "allow_unphysical", "rtol"):
            if key in sim:
                raise ArgumentError(
                    key, sim[key], "is set by the fit (rtol and allow_unphysical are fit options)"
                )
        if sim.get("dtype", "float64") != "float64":
            raise ArgumentError(
                "dtype", sim["dtype"], "must be 'float64': a fit differentiates its runs exactly"
            )
        object.__setattr__(self, "simulate", sim)

    @classmethod
    def create(cls, base: FitOptions | None = None, **keywords) -> FitOptions:
        """`base` (default: every default) with the flat keywords of `vmjax.fit` applied: each
        option to its group, the others to `simulate`."""
        base = cls() if base is None else base
        table = option_table()
        per_group: dict[str, dict[str, Any]] = {g: {} for g in OPTION_GROUPS}
        sim = dict(base.simulate)
        for key, value in keywords.items():
            if key in table:
                per_group[table[key][0]][key] = value
            else:
                sim[key] = value
        groups = {
            g: dataclasses.replace(getattr(base, g), **kw) if kw else getattr(base, g)
            for g, kw in per_group.items()
        }
        return cls(**groups, simulate=sim)

    def tension(self) -> str:
        """The wound tension: the option, else ramp where a ramp's parameter is fitted, fixed
        or started, else constant."""
        m = self.model
        used = {*(m.fit or ()), *(m.fixed or {}), *(self.starts.start or {})}
        ramp_used = sorted(used & set(RAMP_PARAMETERS))
        tension = m.tension or ("ramp" if ramp_used else "constant")
        if tension == "constant" and ramp_used:
            raise ArgumentError(
                "tension", "constant", f"takes no ramp parameter ({', '.join(ramp_used)})"
            )
        if tension == "ramp" and "lambda_w" in used:
            raise ArgumentError(
                "fit" if "lambda_w" in (m.fit or ()) else "fixed",
                "lambda_w",
                "is the constant tension: a ramp's are lambda_0, lambda_1, t_on, t_ramp",
            )
        return tension

    def for_tension(self, tension: str) -> FitOptions:
        """These options for one of the compared tensions: its own parameters (the fitted,
        fixed and started ones of the other tension dropped; its defaults where none is
        fitted), no comparison."""
        own = {"constant": ("lambda_w",), "ramp": RAMP_PARAMETERS}[tension]
        other = {"lambda_w", *RAMP_PARAMETERS} - set(own)
        m, st = self.model, self.starts
        shared = tuple(n for n in (m.fit or ("p0",)) if n not in other and n not in own)
        mine = tuple(n for n in (m.fit or ()) if n in own) or DEFAULT_FIT[tension][1:]
        model = dataclasses.replace(
            m,
            fit=shared + mine,
            tension=tension,
            compare=(),
            fixed={k: v for k, v in (m.fixed or {}).items() if k not in other} or None,
        )
        start = {k: v for k, v in (st.start or {}).items() if k not in other} or None
        out = dataclasses.replace(self, model=model, starts=dataclasses.replace(st, start=start))
        fitted = set(out.fitted_names()) | set(self.data.per_curve)
        profile = tuple(n for n in self.profiles.profile if n.split("[")[0] in fitted)
        return dataclasses.replace(out, profiles=dataclasses.replace(out.profiles, profile=profile))

    def fitted_names(self) -> tuple:
        """The fitted parameters (shared by the curves): `model.fit` (default: p0 and the
        tension's) and those that `time_unit` and `t_offset="fit"` add, checked against the
        model."""
        tension = self.tension()
        names = list(self.model.fit or DEFAULT_FIT[tension])
        if self.data.time_unit is not None and "time_scale" not in names:
            names.append("time_scale")
        per_curve = self.data.per_curve
        if self.data.t_offset == "fit" and "t_offset" not in names:
            if "t_offset" in per_curve:
                raise ArgumentError(
                    "t_offset", "fit", "with per_curve t_offset: each curve has its own offset"
                )
            names.append("t_offset")
        if "t_offset" in names and "t_offset" in per_curve:
            raise ArgumentError(
                "fit", "t_offset", "is fitted per curve (per_curve): not also a common one"
            )
        if "scale" in per_curve and self.data.normalise:
            raise ArgumentError(
                "per_curve", "scale",
                "with normalise: the normalisation already removes each curve's size",
            )  # fmt: skip
        model = self.model.model
        if model == "vertex" and "phi_w" in names:
            raise ArgumentError("fit", "phi_w", "is a parameter of the mean field only")
        if model == "meanfield" and "k" in names:
            raise ArgumentError("fit", "k", "is not a parameter of the mean field")
        if "phi_w" in names and "time_scale" in names:
            raise ArgumentError(
                "fit",
                "phi_w and time_scale",
                "only their ratio is determined (phi_w multiplies time): fix one",
            )
        if tension == "constant" and set(names) & set(RAMP_PARAMETERS):
            raise ArgumentError("fit", "a ramp's parameter", "needs tension='ramp'")
        return tuple(names)

    def settings(self) -> dict:
        """The units and options that shaped the result (JSON-able, `FitResult.settings`)."""
        d, m = self.data, self.model
        return dict(time_unit=d.time_unit, cell_area=d.cell_area, normalise=d.normalise,
                    length_unit=d.length_unit, t_offset=d.t_offset, t_start=d.t_start,
                    t_end=d.t_end, per_curve=list(d.per_curve), tension=self.tension(),
                    rtol=m.rtol)  # fmt: skip
