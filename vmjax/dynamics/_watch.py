"""The accuracy watch of explicit Euler: a step too coarse for the dynamics is refined, not kept.

A fixed step can be stable and still wrong: where the dynamics is fast (a large wound tension
pulling short edges through T1s), Euler at the default `dt` closes a 10-cell wound at twice the
right time with a quarter of its T1s (`docs/sweep.md`). Every step `y_n -> y_(n+1)` of length `h`
has the local error estimate

    e_n = max_v |h f(y_(n+1))_v - (y_(n+1) - y_n)_v| / 2  ( = h^2 |f'|_v / 2 + O(h^3) ),

the size of the second-order term Euler leaves out, with `f(y_(n+1))` the field the next step
needs anyway (no extra evaluation). A run is *watched*: once some step's `e_n` exceeds
`WATCH_TOL * l_min` (a step may not misplace a vertex by more than the T1 threshold, the
resolution of the topology events), the run starts again from t = 0 with half the step, up to
`MAX_REFINEMENTS` times; a run still too coarse then keeps its last result with a status that
says so (`RESULTS.coarse_step`). `simulate(..., solver="euler")` and `vmjax.sweep` apply the same
rule to the same estimate, so their rows agree, and record the step they used (`config["dt"]`,
the sweep's `dt` column).

Measured (`docs/sweep.md`): the largest `e_n / l_min` of the Fig. 4a grid's 496 runs is 0.005;
of the 10-cell wound at lambda_W = 5.5 it is 4.2 at dt = 0.01 (wrong), 1.45 at 0.005 (5% off)
and 0.59 at 0.0025 (right to 1e-3).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import diffrax
import jax.numpy as jnp

#: A step's local error estimate may reach this many `l_min` (the T1 threshold).
WATCH_TOL = 1.0
#: Halvings of the step before a run that is still too coarse is flagged instead.
MAX_REFINEMENTS = 4


def step_error(f1, y1, y0, h):
    """`max_v |h f1_v - (y1 - y0)_v| / 2` for positions `(2, V)` (a scalar)."""
    d = h * f1 - (y1 - y0)
    return 0.5 * jnp.sqrt(jnp.max(d[0] * d[0] + d[1] * d[1]))


def watch_exceeded(watch: float, l_min: float) -> bool:
    """Whether a run's largest local error estimate `watch` says its step is too coarse."""
    return bool(watch > WATCH_TOL * l_min)


def refined(opts):
    """The run options `opts` (a `RunOptions` with a fixed step) with half the step."""
    return type(opts)(
        values=dict(opts.values, dt=opts.values["dt"] / 2),
        solver=opts.solver,
        controller=opts.controller,
    )


class WatchedEuler(diffrax.AbstractSolver):
    """Explicit Euler (the same steps as `diffrax.Euler`) that also keeps the largest local
    error estimate of its steps (`step_error`) in its solver state `(f(y), watch)`.

    The field at a step's end is the next step's slope, carried in the state (first same as
    last): one evaluation per step, as Euler's.
    """

    term_structure: ClassVar = diffrax.AbstractTerm
    interpolation_cls: ClassVar[Callable[..., diffrax.LocalLinearInterpolation]] = (
        diffrax.LocalLinearInterpolation
    )

    def order(self, terms):
        return 1

    def init(self, terms, t0, t1, y0, args):
        return terms.vf(t0, y0, args), jnp.zeros((), y0.dtype)

    def step(self, terms, t0, t1, y0, args, solver_state, made_jump):
        del made_jump
        f0, watch = solver_state
        control = terms.contr(t0, t1)
        y1 = y0 + terms.prod(f0, control)
        f1 = terms.vf(t1, y1, args)
        watch = jnp.maximum(watch, step_error(f1, y1, y0, control).astype(watch.dtype))
        dense_info = dict(y0=y0, y1=y1)
        return y1, None, dense_info, (f1, watch), diffrax.RESULTS.successful

    def func(self, terms, t0, y0, args):
        return terms.vf(t0, y0, args)
