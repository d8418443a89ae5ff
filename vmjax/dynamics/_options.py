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

__all__ = [
    "L_MIN_REFERENCE",
    "L_NEW_REFERENCE",
    "REFERENCE",
    "RunOptions",
    "default_solver",
    "default_tolerances",
    "make_solver",
    "check_positive",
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


def check_positive(name, v, allow_zero=False) -> float:
    """`v` as a float, or a `ValueError` naming `name` unless it is finite and > 0 (>= 0)."""
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {v!r}") from None
    if not math.isfinite(f) or f < 0 or (f == 0 and not allow_zero):
        raise ValueError(f"{name} must be a finite number {'>=' if allow_zero else '>'} 0, got {v}")
    return f


class RunOptions(eqx.Module):
    """The validated options of a run (`simulate`) or of every run of a sweep.

    Build with `RunOptions.create`, which checks each value; the fields are then plain,
    trusted values. **Fields:** `t_max`, `t1`, `l_min`, `l_new`, `solver` and `controller` (the
    diffrax pair), `rtol`, `atol`, `dt` (the fixed step; `None` for adaptive solvers),
    `save_every`, `closure_ratio`, `open_ratio`, `measure`, `max_steps`, `dtype`; see
    `vmjax.simulate` for their meaning and defaults.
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
        any_t1: bool | None = None,
    ) -> RunOptions:
        """Check every option and build the solver.

        `any_t1` says whether some run will perform T1s (a sweep's grid may switch them per
        run); by default `t1`.

        **Raises:** `ValueError` naming the first option outside its domain.
        """
        t_max = check_positive("t_max", t_max)
        l_min = check_positive("l_min", l_min)
        l_new = check_positive("l_new", l_new)
        if (t1 if any_t1 is None else any_t1) and l_new <= l_min:
            raise ValueError(f"l_new ({l_new}) must exceed l_min ({l_min}), or T1s would repeat")
        closure_ratio = check_positive("closure_ratio", closure_ratio, allow_zero=True)
        open_ratio = check_positive("open_ratio", open_ratio)
        if not closure_ratio < 1.0 < open_ratio:
            raise ValueError(
                f"need closure_ratio < 1 < open_ratio, got {closure_ratio} and {open_ratio}"
            )
        if measure not in ("area", "perimeter"):
            raise ValueError(f"measure must be 'area' or 'perimeter', got {measure!r}")
        if dtype not in ("float64", "float32"):
            raise ValueError(f"dtype must be 'float64' or 'float32', got {dtype!r}")
        save_every = check_positive("save_every", save_every)
        rtol, atol = default_tolerances(dtype, rtol, atol)
        solver_obj, controller = make_solver(solver, rtol, atol)
        fixed_step = isinstance(controller, diffrax.ConstantStepSize)
        dt = check_positive("dt", dt) if fixed_step else None
        if int(max_steps) != max_steps or max_steps < 1:
            raise ValueError(f"max_steps must be an integer >= 1, got {max_steps}")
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
            max_steps=int(max_steps),
            dtype=dtype,
        )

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
