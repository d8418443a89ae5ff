"""The options of a run, validated once and shared by `simulate` and `sweep`; solver defaults.

Every option of a run is defined once, in `vmjax._domains.DOMAINS` (its name, default, domain
and one line of documentation; `RUN_OPTIONS` lists them). From that table come `RunOptions`
(`RunOptions.create` checks every option and builds the solver), the keyword arguments of
`simulate` and `vmjax.sweep` (their signatures and docstrings, by `with_run_options`), the
command lines' run flags and the table of `docs/simulate.md`: a value means the same thing, and
is rejected for the same reason, everywhere.
"""

from __future__ import annotations

import functools
import inspect
import math
import types
from typing import Any

import diffrax
import equinox as eqx
import numpy as np

from .._domains import (
    DOMAINS,
    L_MIN_REFERENCE,
    L_NEW_REFERENCE,
    RUN_OPTIONS,
    ArgumentError,
    check,
)

#: The reference implementation's protocol (`docs/model.md` section 7) as `simulate` keyword
#: arguments (read-only); the 2.5 tau_mu relaxation before wounding is applied by
#: `vmjax.relax` / the CLI's `--preset reference`.
REFERENCE = types.MappingProxyType(
    dict(
        l_min=L_MIN_REFERENCE,
        l_new=L_NEW_REFERENCE,
        solver="euler",
        dt=0.05,
        closure_ratio=1.0 / 64.0,
        open_ratio=2.0,
        measure="area",
    )
)


def run_option_defaults(context: str = "simulate") -> dict[str, Any]:
    """`{name: default}` of every run option (`RUN_OPTIONS`) in `context` (`"simulate"` or
    `"sweep"`), from `vmjax._domains.DOMAINS`."""
    return {name: DOMAINS[name].default_for(context) for name in RUN_OPTIONS}


def options_doc(context: str = "simulate", skip=()) -> str:
    """The run options as a docstring list (`- name (default): why`), from the table."""
    lines = []
    for name, default in run_option_defaults(context).items():
        if name in skip:
            continue
        shown = f"{default:g}" if isinstance(default, float) else repr(default)
        lines.append(f"- `{name}` (default {shown}): {DOMAINS[name].why}.")
    return "\n    ".join(lines)


def with_run_options(context: str):
    """Decorate `fn(..., **options)` so that its signature and docstring list every run option
    (`RUN_OPTIONS`) with its default in `context`, and an unknown keyword is a `TypeError` as
    for any Python function. The options reach `fn` in `**options` (only those given); the
    docstring's `{run_options}` is replaced by their list."""

    def wrap(fn):
        sig = inspect.signature(fn)
        own = [p for p in sig.parameters.values() if p.kind != inspect.Parameter.VAR_KEYWORD]
        names = {p.name for p in own}
        extra = [
            inspect.Parameter(n, inspect.Parameter.KEYWORD_ONLY, default=d)
            for n, d in run_option_defaults(context).items()
            if n not in names
        ]
        allowed = {p.name for p in extra}

        @functools.wraps(fn)
        def inner(*args, **kwargs):
            for k in kwargs:
                if k not in names and k not in allowed:
                    raise TypeError(f"{fn.__name__}() got an unexpected keyword argument {k!r}")
            return fn(*args, **kwargs)

        inner.__signature__ = sig.replace(parameters=own + extra)
        if fn.__doc__:
            inner.__doc__ = fn.__doc__.replace("{run_options}", options_doc(context, names))
        return inner

    return wrap


def default_solver(rtol: float = 1e-5, atol: float = 1e-7):
    """vmjax's default integrator: Bogacki-Shampine 3(2) with a PI step-size controller.

    The dynamics are mildly stiff only where an edge is short (the perimeter term's curvature
    grows like 1/l), and smooth elsewhere; an adaptive third-order method takes large steps in the
    smooth phases and shrinks them to the stability limit near T1s. See `docs/simulate.md` for
    the measurements behind this choice (accuracy of the closure time and cost against a
    fixed-step Euler).
    """
    # PI coefficients (0.3, 0.4) halve the rejected steps against the plain I controller here.
    return diffrax.Bosh3(), diffrax.PIDController(rtol=rtol, atol=atol, pcoeff=0.3, icoeff=0.4)


def default_tolerances(dtype: str, rtol=None, atol=None) -> tuple[float, float]:
    """`(rtol, atol)`: the given ones, else 1e-5, 1e-7 in float64 and 1e-4, 1e-6 in float32
    (whose resolution, 1.2e-7, the float64 defaults would be below)."""
    f32 = dtype == "float32"
    return (
        (1e-4 if f32 else 1e-5) if rtol is None else float(rtol),
        (1e-6 if f32 else 1e-7) if atol is None else float(atol),
    )


def make_solver(solver, rtol, atol):
    """The `(solver, step-size controller)` pair of a solver name, object or pair."""
    if solver is None or solver == "bosh3":
        return default_solver(rtol, atol)
    if solver == "tsit5":
        return diffrax.Tsit5(), diffrax.PIDController(rtol=rtol, atol=atol, pcoeff=0.3, icoeff=0.4)
    if solver == "euler":
        return diffrax.Euler(), diffrax.ConstantStepSize()
    if isinstance(solver, tuple) and len(solver) == 2:
        return solver
    if isinstance(solver, diffrax.AbstractSolver):
        if isinstance(solver, diffrax.Euler):
            return solver, diffrax.ConstantStepSize()
        return solver, diffrax.PIDController(rtol=rtol, atol=atol)
    raise ArgumentError(
        "solver",
        solver,
        "must be 'bosh3' (default), 'tsit5', 'euler', a diffrax solver or a (solver, step-size "
        "controller) pair",
    )


class RunOptions(eqx.Module):
    """The validated options of a run (`simulate`) or of every run of a sweep.

    Build with `RunOptions.create`, which checks each value against its definition in
    `vmjax._domains.DOMAINS`; the options are then plain, trusted values, read as attributes
    (`opts.t_max`, `opts.l_min`, ...: every name of `RUN_OPTIONS`), with `solver` and
    `controller` the diffrax pair built from the `solver`, `rtol`, `atol` options, `rtol` and
    `atol` the tolerances in use and `dt` the fixed step (`None` for adaptive solvers). See
    `vmjax.simulate` for their meaning and defaults.
    """

    values: dict
    solver: diffrax.AbstractSolver
    controller: diffrax.AbstractStepSizeController

    def __getattr__(self, name: str):
        # Only reached for names that are not fields: the options' values.
        try:
            values = object.__getattribute__(self, "values")
        except AttributeError:
            raise AttributeError(name) from None
        if name in values:
            return values[name]
        raise AttributeError(f"RunOptions has no option {name!r}")

    @classmethod
    def create(
        cls, context: str = "simulate", *, any_t1: bool | None = None, **options
    ) -> RunOptions:
        """Check every option (the given ones; the others take their defaults in `context`,
        `"simulate"` or `"sweep"`) and build the solver.

        `any_t1` says whether some run will perform T1s (a sweep's grid may switch them per
        run); by default the `t1` option.

        **Raises:** `vmjax.ArgumentError` (a `ValueError`) naming the first option outside its
        domain (`vmjax._domains.DOMAINS`, listed in `docs/simulate.md`); `TypeError` for an
        unknown option.
        """
        unknown = set(options) - set(RUN_OPTIONS)
        if unknown:
            raise TypeError(f"unknown run option(s) {sorted(unknown)}; known: {RUN_OPTIONS}")
        # `None` stands for the default (as the command lines pass options not given).
        v = run_option_defaults(context)
        v.update({k: x for k, x in options.items() if x is not None})
        solver = v["solver"]
        for name in RUN_OPTIONS:
            if name == "solver" and not isinstance(solver, str):
                continue  # a diffrax solver or a (solver, controller) pair
            v[name] = check(name, v[name])
        if (v["t1"] if any_t1 is None else any_t1) and v["l_new"] <= v["l_min"]:
            raise ArgumentError(
                "l_new",
                v["l_new"],
                f"must exceed l_min = {v['l_min']:g}, or T1s would repeat at once",
            )
        v["rtol"], v["atol"] = default_tolerances(v["dtype"], v["rtol"], v["atol"])
        if v["dtype"] == "float32" and v["rtol"] < 1e-6:
            raise ArgumentError(
                "rtol", v["rtol"], "must be >= 1e-6 in float32 (its resolution is 1.2e-7)"
            )
        solver_obj, controller = make_solver(v["solver"], v["rtol"], v["atol"])
        if isinstance(controller, diffrax.ConstantStepSize):
            if v["dt"] > v["t_max"]:
                raise ArgumentError("dt", v["dt"], f"must be <= t_max = {v['t_max']:g}")
        else:
            v["dt"] = None
        v["solver"] = solver if isinstance(solver, str) else type(solver_obj).__name__.lower()
        return cls(values=v, solver=solver_obj, controller=controller)

    @property
    def watch_folds(self) -> bool:
        return self.invalid_tissue != "ignore"

    @property
    def fixed_step(self) -> bool:
        return isinstance(self.controller, diffrax.ConstantStepSize)

    @property
    def np_dtype(self):
        return np.float64 if self.dtype == "float64" else np.float32

    @property
    def k_measure(self) -> int:
        """Index of the outcome measure in `(area, perimeter)`."""
        return 0 if self.measure == "area" else 1

    def expected_steps(self) -> float:
        """A rough number of steps per run (for time estimates): `t_max / dt` for a fixed
        step, about 10 per tau_mu for the adaptive solvers (measured on the paper's networks)."""
        return self.t_max / self.dt if self.fixed_step else 10.0 * self.t_max

    def step_cost(self, n_vertices: int) -> float:
        """Rough seconds per step of one run on this kind of CPU: about 85 ns per vertex and
        force evaluation (`docs/simulate.md`), one per Euler step, three per Bosh3 step."""
        stages = 1 if self.fixed_step else (6 if isinstance(self.solver, diffrax.Tsit5) else 3)
        return 85e-9 * n_vertices * stages + 20e-6

    def save_grid(self, limit: int) -> np.ndarray:
        """The record times `0, save_every, ... <= t_max`, refusing more than `limit` of them."""
        n = int(math.floor(self.t_max / self.save_every + 1e-9))
        if n > limit:
            raise ArgumentError(
                "save_every", self.save_every, f"gives {n} records per run; use a coarser grid"
            )
        return np.arange(n + 1) * self.save_every

    def config(self) -> dict:
        """The JSON-able record of every option (`config` of results and files): the run
        options, with the integrator by class name and the tolerances or step actually used
        (`None` where they do not apply)."""
        out = {name: self.values[name] for name in RUN_OPTIONS}
        fixed = self.fixed_step
        out.update(
            solver=type(self.solver).__name__,
            controller=type(self.controller).__name__,
            rtol=None if fixed else self.rtol,
            atol=None if fixed else self.atol,
            dt=self.dt,
        )
        return out
