"""`replay`: a pure-JAX, differentiable re-run of a simulation's recorded T1 schedule."""

from __future__ import annotations

import warnings

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from .._domains import ArgumentError, check
from .._results import Outcome
from ..physics import Params
from ..physics.internal import topology_change
from ..topology import Topology
from ..topology.internal import topology_fields, wound_cycle
from ._result import SimResult
from ._segment import observables, vector_field


class ReplayWarning(UserWarning):
    """A replay asked for something the recorded run cannot give (times after its end)."""


class ReplayResult(eqx.Module):
    """Time series of a replayed run (JAX arrays, differentiable).

    **Fields:** `t` (the requested times), `wound_area`, `wound_perimeter`, `energy` at `t`,
    and `vertices`, the `(V, 2)` positions at the end of the schedule.
    """

    t: Float[Array, " n"]
    wound_area: Float[Array, " n"]
    wound_perimeter: Float[Array, " n"]
    energy: Float[Array, " n"]
    vertices: Float[Array, "V 2"]


def replay(
    result: SimResult,
    params: Params,
    vertices=None,
    ts=None,
    *,
    max_steps: int = 200_000,
    adjoint: diffrax.AbstractAdjoint | None = None,
) -> ReplayResult:
    """Re-run `result`'s schedule of segments and topology changes as one pure JAX function.

    `simulate` decides on the host when T1s happen; that decision is not differentiable. `replay`
    takes the recorded schedule (segment times, topologies, T1 edges) as fixed and integrates the
    same equations with the same solver, so that `jax.grad` of any function of its output with
    respect to `params` (gamma, p0, lambda_W, ...) or the initial `vertices` is the derivative of
    the run *at a fixed T1 schedule*: exact for runs without T1s, and for runs whose T1s do not
    change under the perturbation up to the (neglected) shift of the T1 times. At the parameters
    of `result` it reproduces `result`'s series to the solver's tolerance.

    After a T1 the two vertices of the edge are placed by the same map as in `simulate` (a
    perpendicular edge of length `l_new` about the midpoint), which is differentiable.

    **Arguments:**

    - `result`: a `SimResult` from `simulate`.
    - `params`: the parameters to replay with (may be traced: this is what one differentiates).
    - `vertices`: initial `(V, 2)` positions (default: those of `result.initial`).
    - `ts`: times at which to record (default `result.t`); times after the run's final time hold
      the value at the final time (a closed wound stays closed).
    - `max_steps`: step limit per segment (reverse-mode differentiation needs a bound).
    - `adjoint`: a diffrax adjoint (default `RecursiveCheckpointAdjoint`).

    **Returns:** a `ReplayResult`.
    """
    if not isinstance(result, SimResult):
        raise ArgumentError("result", type(result).__name__, "must be a vmjax.SimResult")
    max_steps = check("max_steps", max_steps)
    cfg = result.config
    solver, controller = result.solver
    fixed_step = isinstance(controller, diffrax.ConstantStepSize)
    dtype = jnp.float64 if cfg["dtype"] == "float64" else jnp.float32
    x0 = result.initial.vertices if vertices is None else vertices
    if np.shape(x0) != result.initial.vertices.shape:
        raise ArgumentError(
            "vertices", f"shape {np.shape(x0)}", f"must have shape {result.initial.vertices.shape}"
        )
    y0 = jnp.asarray(x0, dtype=dtype).T
    t_end = float(result.schedule[-1].t1) if result.schedule else 0.0
    if ts is not None and not isinstance(ts, jax.core.Tracer):
        t_np = np.asarray(ts, dtype=np.float64).reshape(-1)
        if t_np.size == 0 or not np.all(np.isfinite(t_np)) or np.any(t_np < 0):
            raise ArgumentError("ts", "the times given", "must be finite, >= 0 and not empty")
        if (
            result.outcome in (Outcome.closed, Outcome.open)
            and t_np.max() > t_end * (1 + 1e-9) + 1e-12
        ):
            warnings.warn(
                f"replay: times after the run's end (t = {t_end:.4g}, where it {result.outcome}) "
                "hold its final value, not a continuation of the dynamics",
                ReplayWarning,
                stacklevel=2,
            )
    ts = jnp.asarray(result.t if ts is None else ts, dtype=dtype)
    plan = _plan(result)
    static = _Static(
        solver,
        controller,
        result.initial.n_cells,
        int(max_steps),
        adjoint,
        float(cfg["dt"]) if fixed_step else None,
    )
    # A topology change at the very end (e.g. the wound's collapse) is part of the final state.
    end_op = bool(result.schedule and result.schedule[-1].ops)
    y, out = _replay_scan(static, plan, params, y0, ts, jnp.asarray(t_end, dtype), end_op)
    return ReplayResult(
        t=ts,
        wound_area=out[:, 0],
        wound_perimeter=out[:, 1],
        energy=out[:, 2],
        vertices=y.T,
    )


class _Static(eqx.Module):
    solver: diffrax.AbstractSolver
    controller: diffrax.AbstractStepSizeController
    n_cells: int
    max_steps: int
    adjoint: diffrax.AbstractAdjoint | None
    dt: float | None


@eqx.filter_jit
def _replay_scan(static: _Static, plan, params, y0, ts, t_end, end_op):
    solver, controller, n_cells = static.solver, static.controller, static.n_cells
    max_steps, adjoint = static.max_steps, static.adjoint
    dt0 = None if static.dt is None else jnp.asarray(static.dt, y0.dtype)

    def body(carry, seg):
        y, out = carry
        topo = Topology.from_arrays(seg["topology"], n_cells, device=True)
        args = (topo, params)
        t0, t1 = seg["t0"], seg["t1"]

        def integrate(y):
            sol = diffrax.diffeqsolve(
                diffrax.ODETerm(vector_field),
                solver,
                t0,
                t1,
                dt0,
                y,
                args=args,
                saveat=diffrax.SaveAt(
                    subs=[
                        diffrax.SubSaveAt(ts=jnp.clip(ts, t0, t1), fn=observables),
                        diffrax.SubSaveAt(t1=True),
                    ]
                ),
                stepsize_controller=controller,
                max_steps=max_steps,
                adjoint=adjoint or diffrax.RecursiveCheckpointAdjoint(),
            )
            return sol.ys[0], sol.ys[1][-1]

        def skip(y):
            return jnp.broadcast_to(observables(t0, y, args), (ts.shape[0], 3)), y

        obs, y = jax.lax.cond(t1 > t0, integrate, skip, y)
        inside = jnp.where(seg["first"], ts >= t0, ts > t0) & (ts <= t1)
        out = jnp.where(inside[:, None], obs, out)
        # The topology change at the end of the segment (kind 0: none, 1: T1, 2: collapse).
        y = topology_change(y, seg["kind"], seg["verts"], seg["l_new"], topo)
        last = observables(t1, y, args)
        return (y, out), last

    out0 = jnp.full((ts.shape[0], 3), jnp.nan, dtype=y0.dtype)
    (y, out), lasts = jax.lax.scan(body, (y0, out0), plan)
    after = (ts >= t_end) if end_op else (ts > t_end)
    out = jnp.where(after[:, None], lasts[-1][None, :], out)
    return y, out


def _plan(result: SimResult) -> dict:
    """The schedule as stacked arrays, one row per segment with at most one topology change.

    A segment followed by several changes at the same time is split into itself and
    zero-length segments (the integration is skipped when `t1 == t0`), so that the whole replay
    is one `lax.scan` that compiles once, whatever the number of T1s.
    """
    w_cap = result.config.get("wound_capacity", max(32, 2 * len(result.initial.wound)))
    rows = []
    for seg in result.schedule:
        ops = list(seg.ops) or [None]
        for j, op in enumerate(ops):
            kind, verts, l_new = 0, (0, 0, 0), 1.0
            if op is not None and op[0] == "t1":
                kind, verts, l_new = 1, (op[1], op[2], op[2]), float(op[3])
            elif op is not None and op[0] == "collapse":
                kind, verts = 2, (op[1], op[2], op[3])
            topo = seg.topology if j == 0 else None
            rows.append(
                dict(
                    t0=seg.t0 if j == 0 else seg.t1,
                    t1=seg.t1,
                    topology=topo,
                    wound=seg.wound,
                    kind=kind,
                    verts=verts,
                    l_new=l_new,
                    first=(not rows),
                )
            )
    # Zero-length rows carry the topology of their segment (it is not used for integration,
    # only for the observables after the change).
    for i, r in enumerate(rows):
        if r["topology"] is None:
            r["topology"] = rows[i - 1]["topology"]
    # The wound's capacity may have grown during the run: every row at the final one.
    fields = topology_fields(rows[0]["topology"])
    topology = {k: np.stack([r["topology"][k] for r in rows]) for k in fields if k != "wound"}
    topology["wound"] = np.stack([wound_cycle(r["wound"], w_cap) for r in rows])
    return dict(
        t0=np.array([r["t0"] for r in rows]),
        t1=np.array([r["t1"] for r in rows]),
        topology=topology,
        kind=np.array([r["kind"] for r in rows], dtype=np.int32),
        verts=np.array([r["verts"] for r in rows], dtype=np.int32),
        l_new=np.array([r["l_new"] for r in rows]),
        first=np.array([r["first"] for r in rows]),
    )
