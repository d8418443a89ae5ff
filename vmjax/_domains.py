"""The one validation layer: the documented domain of every argument, shared by API and CLI.

Each argument of `simulate`, `relax`, `sweep`, `replay`, the network generators and the command
line has an entry in `DOMAINS`: its kind (real, integer, choice), its allowed range and why.
`check(name, value)` returns the value converted, or raises `ArgumentError` naming the
argument, the value and the allowed range; the command line turns the argument's name into its
flag's (`--rtol`), so the message is the same for a script and a shell. Ranges marked
*physical* (the model's parameters) can be left with an explicit opt-in (`allow_unphysical`).

Resource guards live here too: `require_memory` refuses work that cannot fit in this machine's
memory, saying how much it would need, and `warn_if_long` warns (one line) about very long work.
"""

from __future__ import annotations

import dataclasses
import math
import os
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "NO_DEFAULT",
    "SAME",
    "RUN_OPTIONS",
    "L_MIN_REFERENCE",
    "L_NEW_REFERENCE",
    "flag_of",
    "grid_range",
    "parse_axis",
    "markdown_table",
    "InputError",
    "ArgumentError",
    "DataError",
    "LongRunWarning",
    "Domain",
    "DOMAINS",
    "check",
    "check_params",
    "memory_available",
    "require_memory",
    "warn_if_long",
    "format_bytes",
]


class InputError(ValueError):
    """Bad input: an argument, a data file, a network file or an image that vmjax cannot use.

    The base of every error that is the caller's to fix (`ArgumentError`, `DataError`,
    `vmjax.MalformedNetworkError`, `vmjax.ImageError`); the command line reports one in a line
    and exits with status 2. Any other exception escaping vmjax is a defect of vmjax (the
    command line prints its traceback and exits with 1). A `ValueError`, so that code catching
    `ValueError` keeps working.
    """


class ArgumentError(InputError):
    """An argument outside its documented domain.

    **Fields:** `argument` (its name in the API, e.g. `"rtol"`), `value`, `allowed` (the domain,
    in words) and an optional `hint` (what to do instead). `str(error)` reads
    `"rtol = -1: must be a number in (0, 1)"`; `message(flag)` puts another name (a flag) first.
    `value=ArgumentError.NO_VALUE` leaves the value out (`"grid: has repeated values"`).
    """

    NO_VALUE = object()

    def __init__(self, argument: str, value: Any, allowed: str, hint: str | None = None):
        self.argument, self.value, self.allowed, self.hint = argument, value, allowed, hint
        super().__init__(self.message())

    def message(self, name: str | None = None) -> str:
        """The message with `name` (a flag such as `--rtol`: `"--rtol -1: ..."`) first."""
        name = name or self.argument
        if self.value is ArgumentError.NO_VALUE:
            text = f"{name}: {self.allowed}"
        else:
            sep = " " if name.startswith("-") else " = "
            text = f"{name}{sep}{_show(self.value)}: {self.allowed}"
        return f"{text}; {self.hint}" if self.hint else text


class DataError(InputError):
    """A data file (or `FitData` arrays) that cannot be used: malformed, out of range or too
    large; the message names the file, and the line and column where there is one."""


class LongRunWarning(UserWarning):
    """The work asked for is expected to take very long (the message says about how long)."""


def _show(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, np.ndarray) and value.size > 6:
        return f"array of shape {value.shape}"
    return str(value)


#: A `Domain` without a default (the argument must be given, or has no single default).
NO_DEFAULT = type("NoDefault", (), {"__repr__": lambda self: "NO_DEFAULT"})()
#: `Domain.sweep_default` when `vmjax.sweep` takes the same default as `simulate`.
SAME = type("Same", (), {"__repr__": lambda self: "SAME"})()


@dataclass(frozen=True)
class Domain:
    """The definition of one argument: its domain, default and documentation.

    **Fields:** `kind` (`"real"`, `"int"`, `"choice"` or `"bool"`), bounds `lo` / `hi`
    (`None`: none) with `lo_open` / `hi_open`, the `choices` of a choice, `physical` (the bounds
    are the model's physical range, which `allow_unphysical` lifts; finiteness and `hard_lo`
    stay), `hard_lo` (a bound that holds even then, e.g. gamma >= 0), `why` (one line for the
    documentation and the command line's help), `default` (`NO_DEFAULT` where there is none or
    it depends on the caller), `sweep_default` (`vmjax.sweep`'s default where it differs from
    `simulate`'s) and `flag` (the command-line flag: `None` for `--` and the name with dashes,
    `""` for an argument of the API only). `None` is always accepted where it is the default
    (it means "choose for me", e.g. `rtol`).
    """

    kind: str = "real"
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple = ()
    physical: bool = False
    hard_lo: float | None = None
    hard_lo_open: bool = False
    why: str = ""
    default: Any = NO_DEFAULT
    sweep_default: Any = SAME
    flag: str | None = None

    def describe(self, unphysical: bool = False) -> str:
        """The domain in words, e.g. "a number in (0, 1)"."""
        if self.kind == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "bool":
            return "True or False"
        what = "an integer" if self.kind == "int" else "a finite number"
        lo, hi, lo_open, hi_open = self.lo, self.hi, self.lo_open, self.hi_open
        if unphysical and self.physical:
            lo, hi, lo_open, hi_open = self.hard_lo, None, self.hard_lo_open, False
        if lo is None and hi is None:
            return what
        if hi is None:
            return f"{what} {'>' if lo_open else '>='} {_g(lo)}"
        if lo is None:
            return f"{what} {'<' if hi_open else '<='} {_g(hi)}"
        return f"{what} in {'(' if lo_open else '['}{_g(lo)}, {_g(hi)}{')' if hi_open else ']'}"

    def check(self, name: str, value: Any, unphysical: bool = False):
        """`value` converted (float, int, bool or the choice), or an `ArgumentError`."""
        if value is None and self.default is None:
            return None
        if self.kind == "choice":
            if not isinstance(value, str | int | float) or value not in self.choices:
                raise ArgumentError(name, value, f"must be {self.describe()}")
            return value
        if self.kind == "bool":
            if not isinstance(value, bool | np.bool_):
                raise ArgumentError(name, value, f"must be {self.describe()}")
            return bool(value)
        if isinstance(value, bool) or value is None or isinstance(value, str | bytes):
            raise ArgumentError(name, value, f"must be {self.describe(unphysical)}")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ArgumentError(name, value, f"must be {self.describe(unphysical)}") from None
        if not math.isfinite(v):
            raise ArgumentError(name, value, f"must be {self.describe(unphysical)}")
        if self.kind == "int":
            if v != int(v):
                raise ArgumentError(name, value, f"must be {self.describe(unphysical)}")
            v = int(v)
        lo, hi, lo_open, hi_open = self.lo, self.hi, self.lo_open, self.hi_open
        if unphysical and self.physical:
            lo, hi, lo_open, hi_open = self.hard_lo, None, self.hard_lo_open, False
        low = lo is not None and (v <= lo if lo_open else v < lo)
        high = hi is not None and (v >= hi if hi_open else v > hi)
        if low or high:
            hint = None
            if self.physical and not unphysical:
                hint = (
                    "outside the model's physical range (opt in with allow_unphysical=True, "
                    "--allow-unphysical on the command line)"
                )
            raise ArgumentError(name, value, f"must be {self.describe(unphysical)}", hint)
        return v

    def default_for(self, context: str = "simulate"):
        """The default in `context` (`"simulate"` or `"sweep"`)."""
        if context == "sweep" and self.sweep_default is not SAME:
            return self.sweep_default
        return self.default


def _g(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


_REAL = "real"
_INT = "int"
_CHOICE = "choice"
_BOOL = "bool"

#: Reference-protocol T1 threshold: 0.05 r0 with r0 = sqrt(A0 / pi) (`docs/model.md` section 7).
L_MIN_REFERENCE = 0.05 / math.sqrt(math.pi)
#: Reference-protocol new-edge length: sqrt(3) times the threshold.
L_NEW_REFERENCE = math.sqrt(3.0) * L_MIN_REFERENCE

#: The options of a run, shared by `simulate` and `sweep` (and `RunOptions`, the command
#: lines' run flags and the table of `docs/simulate.md`, which are all made from `DOMAINS`).
RUN_OPTIONS = (
    "t_max",
    "t1",
    "l_min",
    "l_new",
    "solver",
    "rtol",
    "atol",
    "dt",
    "save_every",
    "closure_ratio",
    "open_ratio",
    "measure",
    "max_steps",
    "dtype",
    "allow_unphysical",
    "invalid_tissue",
)

#: The definition of every argument, by its name in the API: its domain, default and why (the
#: CLI's flag is the same name with dashes, e.g. `--t-max`, unless `flag` says otherwise).
DOMAINS: dict[str, Domain] = {
    # ---- a run (simulate, relax, sweep): RUN_OPTIONS
    "t_max": Domain(
        _REAL, 0, 1e6, lo_open=True, default=10.0, why="final time in tau_mu (the paper: 10)"
    ),
    "t1": Domain(
        _BOOL, default=True, why="perform T1 transitions (and the wound's final collapse)"
    ),
    "l_min": Domain(
        _REAL,
        0,
        0.5,
        lo_open=True,
        default=L_MIN_REFERENCE,
        why="T1 threshold, sqrt(A0); well below a cell's side (reference: 0.05 r0 = 0.0282)",
    ),
    "l_new": Domain(
        _REAL,
        0,
        1,
        lo_open=True,
        default=L_NEW_REFERENCE,
        why="new edge after a T1, sqrt(A0); > l_min (reference: sqrt(3) l_min = 0.0489)",
    ),
    "solver": Domain(
        _CHOICE,
        choices=("bosh3", "tsit5", "euler"),
        default="bosh3",
        sweep_default="euler",
        why="integrator: bosh3 and tsit5 adaptive, euler fixed step dt (or a diffrax solver)",
    ),
    "rtol": Domain(
        _REAL,
        0,
        1,
        True,
        True,
        default=None,
        why="relative tolerance of adaptive steps (default 1e-5; float32 1e-4)",
    ),
    "atol": Domain(
        _REAL,
        0,
        1,
        True,
        True,
        default=None,
        why="absolute tolerance, units of sqrt(A0) (default 1e-7; float32 1e-6)",
    ),
    "dt": Domain(
        _REAL, 0, 1, lo_open=True, default=0.01, why="Euler step, tau_mu; <= t_max and stable"
    ),
    "save_every": Domain(
        _REAL, 0, 1e6, lo_open=True, default=0.1, why="record spacing, tau_mu; <= t_max"
    ),
    "closure_ratio": Domain(
        _REAL, 0, 1, hi_open=True, default=1.0 / 64.0, why="closed below this x initial (1/64)"
    ),
    "open_ratio": Domain(
        _REAL, 1, None, lo_open=True, default=2.0, why="open above this x initial"
    ),
    "measure": Domain(
        _CHOICE, choices=("area", "perimeter"), default="area", why="wound measure of outcomes"
    ),
    "max_steps": Domain(
        _INT, 1, 10**9, default=200_000, why="solver steps of one run at most (then it fails)"
    ),
    "dtype": Domain(_CHOICE, choices=("float64", "float32"), default="float64", why="precision"),
    "allow_unphysical": Domain(
        _BOOL, default=False, why="accept model parameters outside their physical ranges"
    ),
    "invalid_tissue": Domain(
        _CHOICE,
        choices=("fail", "continue", "ignore"),
        default="fail",
        why="when a cell folds: fail the run, continue (its status says so), ignore (no watch)",
    ),
    # ---- one run only (simulate), many runs only (sweep)
    "t_relax": Domain(
        _REAL,
        0,
        1e6,
        default=0.0,
        why="relaxation before wounding, tau_mu (reference: 2.5)",
        flag="--relax-time",
    ),
    "max_segments": Domain(_INT, 1, 10**8, why="limit on topology changes in one run", flag=""),
    "steps_per_round": Domain(_INT, 1, 10**6, why="solver steps per batched call"),
    "slots": Domain(_INT, 1, 10**6, why="runs integrated at once (and they must fit memory)"),
    "flush_every": Domain(_REAL, 0, 1e6, why="seconds between writes of finished runs", flag=""),
    "devices": Domain(_INT, 1, 10**6, why="devices to use; at most those this machine has"),
    # ---- the model (Eq. 3); physical ranges, which allow_unphysical lifts
    "gamma": Domain(
        _REAL,
        0,
        100,
        physical=True,
        hard_lo=0,
        default=1.429,
        why="perimeter stiffness (paper: 1.429 hexagonal, 1.84 Voronoi)",
    ),
    "p0": Domain(
        _REAL, 0, 10, lo_open=True, physical=True, default=3.7, why="target shape index (~3.5-4)"
    ),
    "lambda_w": Domain(
        _REAL, 0, 100, physical=True, default=0.0, why="wound tension lambda_W (paper: 0-4)"
    ),
    "lambda_0": Domain(
        _REAL, 0, 100, physical=True, why="a ramp's wound tension before the cable assembles"
    ),
    "lambda_1": Domain(
        _REAL, 0, 100, physical=True, why="a ramp's wound tension once the cable is assembled"
    ),
    "t_on": Domain(_REAL, -1e6, 1e6, why="the middle of a ramp's rise, tau_mu"),
    "t_ramp": Domain(
        _REAL, 0, 1e6, lo_open=True, why="a ramp's half-width, tau_mu (12% to 88% over 2 t_ramp)"
    ),
    "k": Domain(
        _REAL,
        0,
        100,
        lo_open=True,
        physical=True,
        hard_lo=0,
        hard_lo_open=True,
        default=1.0,
        why="area modulus",
        flag="",
    ),
    # ---- networks
    "rows": Domain(_INT, 1, 3000, default=15, why="hexagon rows (memory is also checked)"),
    "cols": Domain(_INT, 1, 3000, default=15, why="hexagon columns (memory is also checked)"),
    "n_cells": Domain(
        _INT, 4, 10**7, default=225, why="cells of a Voronoi network (memory is also checked)"
    ),
    "seed": Domain(_INT, 0, 2**32 - 1, default=0, why="random seed of a Voronoi network"),
    "lloyd_iterations": Domain(
        _INT, 0, 1000, default=5, why="Lloyd relaxation steps of a Voronoi network", flag="--lloyd"
    ),
    "n_networks": Domain(_INT, 1, 10**4, default=1, why="Voronoi networks of a sweep"),
    "wound_cells": Domain(
        _INT, 0, 10**7, default=1, why="N_W, cells removed (0: none; < the tissue's)"
    ),
    "preferred_area": Domain(
        _CHOICE, choices=("mean", "own"), default="mean", why="A0 of a Voronoi network"
    ),
    "periodic": Domain(
        _BOOL, default=False, why="a periodic box instead of a fixed outer ring (hex: even rows)"
    ),
    # ---- fits (`vmjax.fit`)
    "cell_area": Domain(_REAL, 0, 1e12, lo_open=True, why="mean cell area in the data's units^2"),
    "n_starts": Domain(_INT, 1, 1000, why="solves of a fit from different starts (best kept)"),
    "noise": Domain(
        "choice",
        choices=("abs", "rel"),
        why="a fit's noise model (abs: common sigma; rel: sigma proportional to the value)",
    ),
    "time_unit": Domain("choice", choices=("s", "min", "h"), why="the time unit of a fit's data"),
    # ---- animations (`vmjax.analysis.animate`)
    "frames": Domain(_INT, 2, 2000, why="frames of an animation"),
    "fps": Domain(_REAL, 0, 100, lo_open=True, why="frames per second of an animation"),
    "run": Domain(_INT, 0, 2**62, why="a run of a sweep (its `run` column)"),
    # ---- the mean-field theory's command line (`vmjax theory ...`; its API checks the rest)
    "n_wound": Domain(_INT, 1, 10**7, why="N_W of the mean field", flag="--wound-cells"),
    "polygon": Domain(_INT, 3, 10**6, why="cells as regular N-gons"),
    "phi_w": Domain(_REAL, 0, 1e6, lo_open=True, why="the wound's shape factor in tau_p"),
    "x_max": Domain(_REAL, 0, 100, lo_open=True, why="end of the p_W / p_W(0) axis (from 0)"),
    "lambda_max": Domain(_REAL, 0, 1e6, lo_open=True, why="end of the lambda_W axis"),
    "resolution": Domain(_INT, 2, 5000, why="grid points per axis of a diagram"),
    "dpi": Domain(_REAL, 0, 2400, lo_open=True, why="image resolution"),
}


def flag_of(name: str) -> str:
    """The command-line flag of an API argument (`rtol` -> `--rtol`; `""` for the API only)."""
    dom = DOMAINS.get(name)
    if dom is not None and dom.flag is not None:
        return dom.flag
    return "--" + name.replace("_", "-")


def grid_range(start: float, stop: float, step: float, name: str = "values") -> list[float]:
    """`start, start + step, ..., stop` (stop included), each rounded to 12 significant digits
    so that `2.90:3.80:0.03` hits 3.80 exactly despite floating-point steps (31 values).

    **Raises:** `ArgumentError` naming `name` for a step <= 0, a stop below the start, or more
    than a million values.
    """
    spec = f"{_g(start)}:{_g(stop)}:{_g(step)}"
    if not step > 0:
        raise ArgumentError(name, spec, "STEP must be > 0")
    if stop < start:
        raise ArgumentError(name, spec, "STOP must be >= START")
    n = int(math.floor((stop - start) / step + 1e-9))
    if n > 1_000_000:
        raise ArgumentError(name, spec, "has more than a million values")
    return [float(f"{start + i * step:.12g}") for i in range(n + 1)]


def parse_axis(name: str, spec) -> list[float]:
    """The values of a grid axis: `START:STOP:STEP` (STOP included, `grid_range`), `a,b,c`, one
    number, or a list of numbers. The one parser of grid axes (the CLI, TOML files, presets).

    **Raises:** `ArgumentError` naming `name` (the CLI shows it as its flag).
    """
    if isinstance(spec, int | float) and not isinstance(spec, bool):
        vals = [_axis_number(name, spec, spec)]
    elif isinstance(spec, list | tuple):
        vals = [_axis_number(name, v, spec) for v in spec]
    else:
        s = str(spec).strip()
        if ":" in s:
            parts = s.split(":")
            if len(parts) != 3:
                raise ArgumentError(name, s, "use START:STOP:STEP, a,b,c or a number")
            start, stop, step = (_axis_number(name, p, s) for p in parts)
            vals = grid_range(start, stop, step, name)
        else:
            items = s.split(",")
            if any(p.strip() == "" for p in items):
                raise ArgumentError(name, s, "an empty item (a stray comma?)")
            vals = [_axis_number(name, p, s) for p in items]
    if not vals:
        raise ArgumentError(name, ArgumentError.NO_VALUE, "is empty")
    return vals


def _axis_number(name: str, v, spec) -> float:
    if isinstance(v, bool):
        raise ArgumentError(name, spec, f"{v!r} is not a number")
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ArgumentError(name, spec, f"{v!r} is not a number") from None
    if not math.isfinite(f):
        raise ArgumentError(name, spec, f"{v!r} is not finite")
    return f


def markdown_table() -> str:
    """The table of every argument (`DOMAINS`) as Markdown: argument, flag, domain, default and
    why; `docs/simulate.md` holds it ("Domains of the arguments"), regenerated by
    `python docs/make_tables.py` and checked by the tests."""
    rows = ["| argument | flag | domain | default | why |", "|---|---|---|---|---|"]
    for name, dom in DOMAINS.items():
        fl = flag_of(name) if dom.flag != "" else "(API only)"
        domain = dom.describe()
        if dom.physical:
            domain += f"; outside it only with `allow_unphysical` ({dom.describe(True)})"
        default = dom.default
        if default is NO_DEFAULT:
            shown = ""
        elif isinstance(default, float):
            shown = f"{default:.4g}"
        else:
            shown = repr(default) if isinstance(default, str) else str(default)
        if dom.sweep_default is not SAME:
            shown += f" (sweep: {dom.sweep_default!r})"
        rows.append(
            f"| `{name}` | `{fl}` | {domain} | {shown} | {dom.why} |".replace(
                "`(API only)`", "(API only)"
            )
        )
    return "\n".join(rows) + "\n"


def check(name: str, value: Any, *, unphysical: bool = False, domain: str | None = None):
    """`value` checked against the domain of `name` (or of `domain`) and converted.

    **Raises:** `ArgumentError` naming `name`, the value and the allowed range.
    """
    return DOMAINS[domain or name].check(name, value, unphysical)


def check_params(params, allow_unphysical: bool = False) -> None:
    """Check the model parameters of a `vmjax.Params` (concrete values) against their physical
    ranges (every element of per-cell arrays; every parameter of a tension profile, its values
    checked as lambda_w); `allow_unphysical` keeps only the hard bounds."""
    values = {f.name: getattr(params, f.name) for f in dataclasses.fields(params)}
    profile = values["lambda_w"]
    if hasattr(profile, "parameters") and callable(profile):  # a tension profile
        del values["lambda_w"]
        for name in profile.parameters():
            key = "lambda_w" if name == "values" else name
            values[key] = getattr(profile, name)
    for name, raw in values.items():
        v = np.asarray(raw, dtype=np.float64)
        for x in np.unique(v.reshape(-1)):
            try:
                check(name, float(x), unphysical=allow_unphysical)
            except ArgumentError as e:
                if v.ndim:  # say it is one element of a per-cell array
                    raise ArgumentError(name, float(x), e.allowed, e.hint) from None
                raise


def memory_available() -> int:
    """Bytes of memory this process can still use (MemAvailable, else physical memory)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover
        return 8 * 2**30


def format_bytes(n: float) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "bytes" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} PiB"  # pragma: no cover


def require_memory(nbytes: float, what: str, argument: str, value: Any) -> None:
    """Refuse work needing more memory than is available, naming the argument responsible.

    **Raises:** `ArgumentError` saying how much `what` would need and how much there is.
    """
    have = memory_available()
    if nbytes > 0.8 * have:
        raise ArgumentError(
            argument,
            value,
            f"{what} would need about {format_bytes(nbytes)} of memory, and this machine has "
            f"{format_bytes(have)} available",
            "ask for less",
        )


#: Work expected to take longer than this (seconds) gets a `LongRunWarning`.
LONG_RUN_SECONDS = 600.0


def warn_if_long(seconds: float, what: str) -> None:
    """One `LongRunWarning` line when `what` is expected to take more than ten minutes."""
    if seconds > LONG_RUN_SECONDS:
        hours = seconds / 3600
        when = f"{hours:.1f} hours" if hours >= 1 else f"{seconds / 60:.0f} minutes"
        warnings.warn(f"{what} is expected to take about {when}", LongRunWarning, stacklevel=3)
