"""The options of a run, validated once and shared by `simulate` and `sweep`; solver defaults.

`RunOptions.create` checks every option and builds the solver; `simulate` and `vmjax.sweep`
both take their keyword arguments through it, so a value means the same thing, and is rejected
for the same reason, in both.
"""

from __future__ import annotations

import math
import types
from typing import Any, Literal

import diffrax
import equinox as eqx
import numpy as np

from .._domains import ArgumentError, check

__all__ = [
    "L_MIN_REFERENCE",
    "L_NEW_REFERENCE",
    "REFERENCE",
    "RunOptions",
    "default_solver",
    "default_tolerances",
    "make_solver",
]

#: Reference-protocol T1 threshold: 0.05 r0 with r0 = sqrt(A0 / pi) (`docs/model.md` section 7).
L_MIN_REFERENCE = 0.05 / math.sqrt(math.pi)
#: Reference-protocol new-edge length: sqrt(3) times the threshold.
L_NEW_REFERENCE = math.sqrt(3.0) * L_MIN_REFERENCE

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
    raise ValueError(
        f"unknown solver {solver!r}: use 'bosh3' (default), 'tsit5', 'euler', a diffrax solver "
        "or a (solver, step-size controller) pair"
    )


class RunOptions(eqx.Module):
    """The validated options of a run (`simulate`) or of every run of a sweep.

    Build with `RunOptions.create`, which checks each value; the fields are then plain,
    trusted values. **Fields:** `t_max`, `t1`, `l_min`, `l_new`, `solver` and `controller` (the
    diffrax pair), `rtol`, `atol`, `dt` (the fixed step; `None` for adaptive solvers),
    `save_every`, `closure_ratio`, `open_ratio`, `measure`, `max_steps`, `dtype`,
    `allow_unphysical` (parameters outside the model's physical range are accepted) and
    `invalid_tissue` (when a cell folds: `"fail"`, `"continue"`, or `"ignore"`, which does
    not watch); see `vmjax.simulate` for their meaning and defaults.
    """

    t_max: float
    t1: bool
    l_min: float
    l_new: float
    solver: diffrax.AbstractSolver
    controller: diffrax.AbstractStepSizeController
    rtol: float
    atol: float
    dt: float | None
    save_every: float
    closure_ratio: float
    open_ratio: float
    measure: str
    max_steps: int
    dtype: str
    allow_unphysical: bool = False
    invalid_tissue: str = "fail"

    @classmethod
    def create(
        cls,
        t_max: float,
        *,
        t1: bool = True,
        l_min: float = L_MIN_REFERENCE,
        l_new: float = L_NEW_REFERENCE,
        solver: Any = None,
        rtol: float | None = None,
        atol: float | None = None,
        dt: float = 0.01,
        save_every: float = 0.1,
        closure_ratio: float = 1.0 / 64.0,
        open_ratio: float = 2.0,
        measure: Literal["area", "perimeter"] = "area",
        max_steps: int = 200_000,
        dtype: Literal["float64", "float32"] = "float64",
        allow_unphysical: bool = False,
        invalid_tissue: Literal["fail", "continue", "ignore"] = "fail",
        any_t1: bool | None = None,
    ) -> RunOptions:
        """Check every option and build the solver.

        `any_t1` says whether some run will perform T1s (a sweep's grid may switch them per
        run); by default `t1`.

        **Raises:** `vmjax.ArgumentError` (a `ValueError`) naming the first option outside its
        domain (`vmjax._domains.DOMAINS`, listed in `docs/simulate.md`).
        """
        t_max = check("t_max", t_max)
        l_min = check("l_min", l_min)
        l_new = check("l_new", l_new)
        if (t1 if any_t1 is None else any_t1) and l_new <= l_min:
            raise ArgumentError(
                "l_new", l_new, f"must exceed l_min = {l_min:g}, or T1s would repeat at once"
            )
        closure_ratio = check("closure_ratio", closure_ratio)
        open_ratio = check("open_ratio", open_ratio)
        measure = check("measure", measure)
        dtype = check("dtype", dtype)
        save_every = check("save_every", save_every)
        max_steps = check("max_steps", max_steps)
        if isinstance(solver, str):
            solver = check("solver", solver)
        rtol = None if rtol is None else check("rtol", rtol)
        atol = None if atol is None else check("atol", atol)
        rtol, atol = default_tolerances(dtype, rtol, atol)
        if dtype == "float32" and rtol < 1e-6:
            raise ArgumentError(
                "rtol", rtol, "must be >= 1e-6 in float32 (its resolution is 1.2e-7)"
            )
        solver_obj, controller = make_solver(solver, rtol, atol)
        fixed_step = isinstance(controller, diffrax.ConstantStepSize)
        dt = check("dt", dt) if fixed_step else None
        if dt is not None and dt > t_max:
            raise ArgumentError("dt", dt, f"must be <= t_max = {t_max:g}")
        if invalid_tissue not in ("fail", "continue", "ignore"):
            raise ArgumentError(
                "invalid_tissue", invalid_tissue, "must be 'fail', 'continue' or 'ignore'"
            )
        return cls(
            t_max=t_max,
            t1=bool(t1),
            l_min=l_min,
            l_new=l_new,
            solver=solver_obj,
            controller=controller,
            rtol=rtol,
            atol=atol,
            dt=dt,
            save_every=save_every,
            closure_ratio=closure_ratio,
            open_ratio=open_ratio,
            measure=measure,
            max_steps=max_steps,
            dtype=dtype,
            allow_unphysical=bool(allow_unphysical),
            invalid_tissue=invalid_tissue,
        )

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
            raise ValueError(
                f"save_every = {self.save_every} gives {n} records per run; use a coarser grid"
            )
        return np.arange(n + 1) * self.save_every

    def solver_config(self) -> dict:
        """The JSON-able description of the integrator (`config` of results and files)."""
        return dict(
            solver=type(self.solver).__name__,
            controller=type(self.controller).__name__,
            rtol=None if self.fixed_step else self.rtol,
            atol=None if self.fixed_step else self.atol,
            dt=self.dt,
        )
