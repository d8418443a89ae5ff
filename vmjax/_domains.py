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

import math
import os
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = [
    "ArgumentError",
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


class ArgumentError(ValueError):
    """An argument outside its documented domain.

    **Fields:** `argument` (its name in the API, e.g. `"rtol"`), `value`, `allowed` (the domain,
    in words) and an optional `hint` (what to do instead). `str(error)` reads
    `"rtol = -1: must be a number in (0, 1)"`; `message(flag)` puts another name (a flag) first.
    """

    def __init__(self, argument: str, value: Any, allowed: str, hint: str | None = None):
        self.argument, self.value, self.allowed, self.hint = argument, value, allowed, hint
        super().__init__(self.message())

    def message(self, name: str | None = None) -> str:
        """The message with `name` (a flag such as `--rtol`: `"--rtol -1: ..."`) first."""
        name = name or self.argument
        sep = " " if name.startswith("-") else " = "
        text = f"{name}{sep}{_show(self.value)}: {self.allowed}"
        return f"{text}; {self.hint}" if self.hint else text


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


@dataclass(frozen=True)
class Domain:
    """The domain of one argument.

    **Fields:** `kind` (`"real"`, `"int"` or `"choice"`), bounds `lo` / `hi` (`None`: none) with
    `lo_open` / `hi_open`, the `choices` of a choice, `physical` (the bounds are the model's
    physical range, which `allow_unphysical` lifts; finiteness and `hard_lo` stay), `hard_lo`
    (a bound that holds even then, e.g. gamma >= 0) and `why`, one line for the documentation.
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

    def describe(self, unphysical: bool = False) -> str:
        """The domain in words, e.g. "a number in (0, 1)"."""
        if self.kind == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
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
        """`value` converted (float, int or the choice), or an `ArgumentError`."""
        if self.kind == "choice":
            if value not in self.choices:
                raise ArgumentError(name, value, f"must be {self.describe()}")
            return value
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


def _g(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


_REAL = "real"
_INT = "int"

#: The domain of every argument, by its name in the API (the CLI's flag is the same name with
#: dashes, e.g. `--t-max`, except where `vmjax.cli` says otherwise).
DOMAINS: dict[str, Domain] = {
    # ---- a run (simulate, relax, sweep)
    "t_max": Domain(_REAL, 0, 1e6, lo_open=True, why="final time in tau_mu (the paper: 10)"),
    "t_relax": Domain(_REAL, 0, 1e6, why="relaxation before wounding, tau_mu (reference: 2.5)"),
    "dt": Domain(_REAL, 0, 1, lo_open=True, why="fixed step, tau_mu; also <= t_max and stable"),
    "rtol": Domain(_REAL, 0, 1, True, True, why="relative tolerance of adaptive steps"),
    "atol": Domain(_REAL, 0, 1, True, True, why="absolute tolerance, units of sqrt(A0)"),
    "save_every": Domain(_REAL, 0, 1e6, lo_open=True, why="record spacing; also <= t_max"),
    "l_min": Domain(_REAL, 0, 0.5, lo_open=True, why="T1 threshold, well below a cell's side"),
    "l_new": Domain(_REAL, 0, 1, lo_open=True, why="new edge after a T1; also > l_min"),
    "closure_ratio": Domain(_REAL, 0, 1, hi_open=True, why="closed below this x initial"),
    "open_ratio": Domain(_REAL, 1, None, lo_open=True, why="open above this x initial"),
    "measure": Domain("choice", choices=("area", "perimeter"), why="wound measure of outcomes"),
    "dtype": Domain("choice", choices=("float64", "float32"), why="precision"),
    "solver": Domain("choice", choices=("bosh3", "tsit5", "euler"), why="integrator"),
    "max_steps": Domain(_INT, 1, 10**9, why="step limit (per segment; per run in sweeps)"),
    "max_segments": Domain(_INT, 1, 10**8, why="limit on topology changes in one run"),
    "steps_per_round": Domain(_INT, 1, 10**6, why="solver steps per batched call"),
    "slots": Domain(_INT, 1, 10**6, why="runs integrated at once (and they must fit memory)"),
    "flush_every": Domain(_REAL, 0, 1e6, why="seconds between writes of finished runs"),
    "devices": Domain(_INT, 1, 10**6, why="devices to use; at most those this machine has"),
    # ---- the model (Eq. 3); physical ranges, which allow_unphysical lifts
    "gamma": Domain(
        _REAL, 0, 100, physical=True, hard_lo=0, why="perimeter stiffness (paper: 1.43, 1.84)"
    ),
    "p0": Domain(_REAL, 0, 10, lo_open=True, physical=True, why="target shape index (~3.5-4)"),
    "lambda_w": Domain(_REAL, 0, 100, physical=True, why="wound tension lambda_W (paper: 0-4)"),
    "k": Domain(
        _REAL, 0, 100, lo_open=True, physical=True, hard_lo=0, hard_lo_open=True, why="area modulus"
    ),
    # ---- networks
    "rows": Domain(_INT, 1, 3000, why="hexagon rows (memory is also checked)"),
    "cols": Domain(_INT, 1, 3000, why="hexagon columns (memory is also checked)"),
    "n_cells": Domain(_INT, 4, 10**7, why="cells of a Voronoi network (memory is also checked)"),
    "seed": Domain(_INT, 0, 2**32 - 1, why="random seed of a Voronoi network"),
    "lloyd_iterations": Domain(_INT, 0, 1000, why="Lloyd relaxation steps of a Voronoi network"),
    "n_networks": Domain(_INT, 1, 10**4, why="Voronoi networks of a sweep"),
    "wound_cells": Domain(_INT, 0, 10**7, why="N_W, cells removed (0: none; < the tissue's)"),
    "preferred_area": Domain("choice", choices=("mean", "own"), why="A0 of a Voronoi network"),
    # ---- fits (`vmjax.fit`)
    "cell_area": Domain(_REAL, 0, 1e12, lo_open=True, why="mean cell area in the data's units^2"),
    "n_starts": Domain(_INT, 1, 1000, why="restarts of a fit from perturbed starts"),
    # ---- animations (`vmjax.analysis.animate`)
    "frames": Domain(_INT, 2, 2000, why="frames of an animation"),
    "fps": Domain(_REAL, 0, 100, lo_open=True, why="frames per second of an animation"),
    "run": Domain(_INT, 0, 2**62, why="a run of a sweep (its `run` column)"),
    # ---- the mean-field theory's command line (`vmjax theory ...`; its API checks the rest)
    "n_wound": Domain(_INT, 1, 10**7, why="N_W of the mean field"),
    "polygon": Domain(_INT, 3, 10**6, why="cells as regular N-gons"),
    "phi_w": Domain(_REAL, 0, 1e6, lo_open=True, why="the wound's shape factor in tau_p"),
    "x_max": Domain(_REAL, 0, 100, lo_open=True, why="end of the p_W / p_W(0) axis (from 0)"),
    "lambda_max": Domain(_REAL, 0, 1e6, lo_open=True, why="end of the lambda_W axis"),
    "resolution": Domain(_INT, 2, 5000, why="grid points per axis of a diagram"),
    "dpi": Domain(_REAL, 0, 2400, lo_open=True, why="image resolution"),
}


def check(name: str, value: Any, *, unphysical: bool = False, domain: str | None = None):
    """`value` checked against the domain of `name` (or of `domain`) and converted.

    **Raises:** `ArgumentError` naming `name`, the value and the allowed range.
    """
    return DOMAINS[domain or name].check(name, value, unphysical)


def check_params(params, allow_unphysical: bool = False) -> None:
    """Check the model parameters of a `vmjax.Params` (concrete values) against their physical
    ranges (every element of per-cell arrays); `allow_unphysical` keeps only the hard bounds."""
    for name in ("gamma", "p0", "lambda_w", "k"):
        v = np.asarray(getattr(params, name), dtype=np.float64)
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
