"""`sensitivity`: exact derivatives of one run's closure time and wound curves.

The run is simulated at tight tolerances, recorded, and replayed with every event located
(`exact_replay`); `jax.jacfwd` (or `jax.jacrev`) of the replay gives the derivative of
`simulate` with respect to the chosen parameters, the shift of every T1 and of the closure
included. `fd_check=True` also runs central differences of `simulate` itself and reports how far
they are.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._domains import ArgumentError, check, check_params
from .._results import SimulationError
from ..dynamics import simulate
from ..mesh import Tissue
from ..physics import PARAMETERS, AbstractTension, Params, Ramp
from ._exact import INVALID, exact_replay
from ._schedule import record

#: The parameters a sensitivity may be taken with respect to (scalars): the model's, the
#: constant tension `lambda_w`, or a ramp's (`vmjax.Ramp`) four.
_RAMP = Ramp.parameters()
_MODEL = ("gamma", "p0", "k")
SENSITIVITY_PARAMETERS = (*PARAMETERS, *_RAMP)


class Sensitivity(eqx.Module):
    """What `sensitivity` returns (host numpy).

    **Fields:**

    - `wrt`: the parameters differentiated; `params`: the run's `Params`.
    - `outcome`, `closure_time` (`None` if the wound never closed), `final_area`.
    - `closure_gradient`: `{name: d closure_time / d name}` (NaN when it never closed).
    - `final_area_gradient`: `{name: d final_area / d name}`.
    - `t`: `(n,)` the sample times; `perimeter`, `area`: `(n,)` there; `perimeter_gradient`,
      `area_gradient`: `{name: (n,)}`.
    - `valid`: whether the replay holds at the run's parameters (it should; if not,
      `reason` lists why); `mode`: `"forward"` or `"reverse"`.
    - `fd`: with `fd_check`, `{"closure_time": {name: difference}, "perimeter": {name: (n,)},
      "max_relative_error": e, "h": h}`, else `None`.
    """

    wrt: tuple
    params: Params
    outcome: str
    closure_time: float | None
    final_area: float
    closure_gradient: dict
    final_area_gradient: dict
    t: np.ndarray
    perimeter: np.ndarray
    area: np.ndarray
    perimeter_gradient: dict
    area_gradient: dict
    valid: bool
    reason: tuple
    mode: str
    fd: dict | None

    def summary(self) -> dict[str, Any]:
        """JSON-able, in the layout of `vmjax sensitivity --json`."""

        def num(x):
            x = float(x)
            return x if math.isfinite(x) else None

        def nums(a):
            return [num(x) for x in np.asarray(a)]

        out = {
            "outcome": self.outcome,
            "wrt": list(self.wrt),
            "parameters": self.params.as_dict(),
            "quantities": {
                "closure_time": {
                    "value": None if self.closure_time is None else float(self.closure_time),
                    "gradient": {k: num(v) for k, v in self.closure_gradient.items()},
                },
                "final_area": {
                    "value": num(self.final_area),
                    "gradient": {k: num(v) for k, v in self.final_area_gradient.items()},
                },
            },
            "perimeter": {
                "t": nums(self.t),
                "value": nums(self.perimeter),
                "gradient": {k: nums(v) for k, v in self.perimeter_gradient.items()},
            },
            "area": {
                "t": nums(self.t),
                "value": nums(self.area),
                "gradient": {k: nums(v) for k, v in self.area_gradient.items()},
            },
            "valid": self.valid,
            "mode": self.mode,
        }
        if self.fd is not None:
            out["fd_check"] = {
                "h": self.fd["h"],
                "max_relative_error": num(self.fd["max_relative_error"]),
            }
        return out


def sensitivity(
    tissue: Tissue,
    params: Params,
    t_max: float = 10.0,
    *,
    wrt: tuple | None = None,
    ts=None,
    mode: Literal["forward", "reverse"] = "forward",
    fd_check: bool = False,
    rtol: float = 1e-8,
    atol: float | None = None,
    allow_unphysical: bool = False,
    **simulate_kwargs,
) -> Sensitivity:
    r"""The exact derivatives of a run's closure time, wound perimeter and area.

    Simulates `tissue` at `params` (tolerances `rtol`, `atol`: derivatives need tighter ones
    than values, `docs/inference.md`), records the run and differentiates its replay with
    every event located, so that $\partial\tau_\mathrm{closure}/\partial\theta$ includes the
    shift of every T1 time and of the closure itself.

    **Arguments:**

    - `tissue`, `params`, `t_max`: as for `vmjax.simulate` (scalar parameters; the wound
      tension a number, a `vmjax.Ramp` or a `vmjax.PiecewiseLinear`, held as it is).
    - `wrt`: the parameters to differentiate with respect to, among `gamma`, `p0`, `k` and the
      tension's: `lambda_w` (a constant tension) or `lambda_0`, `lambda_1`, `t_on`, `t_ramp`
      (a ramp; `t_on` and `t_ramp` move the T1, closure and settling times). Default: gamma,
      p0 and the tension's parameters.
    - `ts`: non-decreasing times in `[0, t_max]` (tau_mu) at which to sample the wound
      perimeter and area (default 40 points from 0 to just before the run's end); after the
      run's end (its closure) the values hold the closed wound's.
    - `mode`: `"forward"` (`jax.jacfwd`, the default: few parameters) or `"reverse"`.
    - `fd_check`: also take central differences of `simulate` (2 runs per parameter, h =
      1e-4 relative) and report the largest relative difference (samples within 1% of the
      run's end left out: there the curve has a kink that the differences straddle).
    - `**simulate_kwargs`: passed to `simulate` (e.g. `t1`, `solver`).

    **Returns:** a `Sensitivity`.

    **Raises:** `vmjax.ArgumentError` for bad arguments (among them per-cell parameters, sample
    times outside `[0, t_max]`, `dtype="float32"`: exact derivatives need float64 runs);
    `vmjax.SimulationError` for a failed run.
    """
    wrt = _check_arguments(params, t_max, wrt, ts, mode, simulate_kwargs)
    check_params(params, allow_unphysical)
    atol = rtol * 1e-2 if atol is None else atol
    kw = dict(rtol=rtol, atol=atol, allow_unphysical=allow_unphysical, **simulate_kwargs)
    result = simulate(tissue, params, t_max, **kw)
    if result.outcome == "failed":
        raise SimulationError(f"the run failed, so it has no derivative: {result.status}")
    rec = record(result)
    if ts is None:  # 40 samples before the end (at the end the curve has a kink: closure)
        ts = np.linspace(0.0, result.t_final, 40, endpoint=False)
    ts = np.asarray(ts, np.float64).reshape(-1)
    # The run's end is sampled too (the final area), in its place among the sorted times.
    k_end = int(np.searchsorted(ts, result.t_final, side="right"))
    ts_all = jnp.asarray(np.insert(ts, k_end, result.t_final))
    keep = np.flatnonzero(np.arange(ts.size + 1) != k_end)
    base = _values(params)

    def outputs(theta):
        p = _params(params, {**base, **dict(zip(wrt, theta))})
        out = exact_replay(rec, p, ts_all, mode=mode)
        values = (out.wound_perimeter[keep], out.wound_area[keep], out.closure_time,
                  out.wound_area[k_end])  # fmt: skip
        return values, (values, out.valid, out.reason)

    theta0 = jnp.asarray([base[n] for n in wrt])
    jac_fn = jax.jacfwd if mode == "forward" else jax.jacrev
    jac, (values, valid, reason) = jac_fn(outputs, has_aux=True)(theta0)
    perim, area, closure, final_area = (np.asarray(v) for v in values)
    jp, ja, jc, jf = (np.asarray(j) for j in jac)
    closed = result.closure_time is not None
    fd = _fd_check(tissue, params, t_max, kw, wrt, ts, result, jc, jp) if fd_check else None
    return Sensitivity(
        wrt=wrt,
        params=params,
        outcome=result.outcome,
        closure_time=result.closure_time,
        final_area=float(final_area),
        closure_gradient={n: float(jc[i]) if closed else math.nan for i, n in enumerate(wrt)},
        final_area_gradient={n: float(jf[i]) for i, n in enumerate(wrt)},
        t=ts,
        perimeter=perim,
        area=area,
        perimeter_gradient={n: jp[:, i] for i, n in enumerate(wrt)},
        area_gradient={n: ja[:, i] for i, n in enumerate(wrt)},
        valid=bool(valid),
        reason=tuple(INVALID.describe(int(reason))),
        mode=mode,
        fd=fd,
    )


def _check_arguments(params, t_max, wrt, ts, mode, simulate_kwargs) -> tuple:
    """The checks of `sensitivity`'s own arguments, before anything runs. **Returns:** `wrt`
    (its default: gamma, p0 and the tension's parameters)."""
    if not isinstance(params, Params):
        raise ArgumentError("params", type(params).__name__, "must be a vmjax.Params")
    for n in _MODEL:
        try:
            np.asarray(getattr(params, n), dtype=np.float64)
        except (TypeError, ValueError):
            raise ArgumentError(
                n, type(getattr(params, n)).__name__, "must be a number for a sensitivity"
            ) from None
    if any(np.ndim(getattr(params, n)) for n in _MODEL):
        raise ArgumentError("params", "per-cell arrays", "must be scalars for a sensitivity")
    own = _tension_names(params.lambda_w)
    if wrt is None:
        wrt = ("gamma", "p0", *own)
    if isinstance(wrt, str):
        wrt = (wrt,)
    wrt = tuple(wrt)
    for name in wrt:
        if name not in SENSITIVITY_PARAMETERS:
            raise ArgumentError(
                "wrt", name, f"must name parameters among {', '.join(SENSITIVITY_PARAMETERS)}"
            )
        if name not in (*_MODEL, *own):
            kind = type(params.lambda_w).__name__ if own != ("lambda_w",) else "constant"
            theirs = ", ".join(own) or "none: the profile is held fixed"
            raise ArgumentError(
                "wrt", name, f"is not a parameter of the run's {kind} wound tension ({theirs})"
            )
    if not wrt or len(set(wrt)) != len(wrt):
        raise ArgumentError("wrt", ", ".join(wrt), "must name each parameter once, at least one")
    if mode not in ("forward", "reverse"):
        raise ArgumentError("mode", mode, "must be 'forward' or 'reverse'")
    if simulate_kwargs.get("dtype", "float64") != "float64":
        raise ArgumentError(
            "dtype",
            simulate_kwargs["dtype"],
            "must be 'float64': exact derivatives need float64 runs (float32 locates the event "
            "times to ~1e-5 only)",
        )
    t_max = check("t_max", t_max)
    if ts is not None:
        try:
            arr = np.asarray(ts, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise ArgumentError("ts", ts, "must be an array of times") from None
        if arr.size == 0 or not np.all(np.isfinite(arr)):
            raise ArgumentError("ts", ArgumentError.NO_VALUE, "must be finite times, at least one")
        if arr[0] < 0 or np.any(arr < 0):
            raise ArgumentError("ts", float(arr.min()), "must be times >= 0 (the wounding)")
        if np.any(arr > t_max):
            late = ", ".join(f"{x:g}" for x in arr[arr > t_max][:3])
            raise ArgumentError(
                "ts", ArgumentError.NO_VALUE, f"{late} after the run's end t_max = {t_max:g}"
            )
        if np.any(np.diff(arr) < 0):
            i = int(np.flatnonzero(np.diff(arr) < 0)[0])
            raise ArgumentError(
                "ts", ArgumentError.NO_VALUE,
                f"must be non-decreasing ({arr[i + 1]:g} comes after {arr[i]:g})",
            )  # fmt: skip
    return wrt


def _tension_names(lambda_w) -> tuple:
    """The tension's parameters a sensitivity may take: `lambda_w` for a number, a ramp's four;
    none of a piecewise profile (held fixed)."""
    if isinstance(lambda_w, Ramp):
        return _RAMP
    if isinstance(lambda_w, AbstractTension):
        return ()
    return ("lambda_w",)


def _values(params: Params) -> dict:
    """The scalar parameters of `params` by name (a ramp's fields by theirs)."""
    out = {n: float(np.asarray(getattr(params, n))) for n in _MODEL}
    lam = params.lambda_w
    if isinstance(lam, Ramp):
        out.update({n: float(np.asarray(getattr(lam, n))) for n in _RAMP})
    elif not isinstance(lam, AbstractTension):
        out["lambda_w"] = float(np.asarray(lam))
    return out


def _params(params: Params, values: dict) -> Params:
    """`params` with the named values (traced or not) put in: the model's and the tension's."""
    lam = params.lambda_w
    if isinstance(lam, Ramp):
        lam = Ramp(*(values[n] for n in _RAMP))
    elif not isinstance(lam, AbstractTension):
        lam = values["lambda_w"]
    return Params(gamma=values["gamma"], p0=values["p0"], lambda_w=lam, k=values["k"])


def _fd_check(tissue, params, t_max, kw, wrt, ts, result, jc, jp) -> dict:
    """Central differences of `simulate` itself (not of the replay), at h = 1e-4 relative."""
    fd_c, fd_p, errors = {}, {}, []
    h_rel = 1e-4
    base = _values(params)
    for i, name in enumerate(wrt):
        v = base[name]
        h = h_rel * max(abs(v), 1.0)
        runs = []
        for sign in (1, -1):
            p = _params(params, {**base, name: v + sign * h})
            runs.append(simulate(tissue, p, t_max, save_ts=ts[ts <= t_max], **kw))
        plus, minus = runs
        perim = [np.interp(ts, r.t, r.wound_perimeter) for r in runs]
        fd_p[name] = (perim[0] - perim[1]) / (2 * h)
        scale_p = max(float(np.max(np.abs(jp))), 1e-12)
        # Samples at (or within 1% of) the run's end straddle its end in the differences.
        inside = ts < 0.99 * result.t_final
        errors.append(float(np.max(np.abs(fd_p[name] - jp[:, i])[inside], initial=0)) / scale_p)
        if plus.closure_time is not None and minus.closure_time is not None:
            fd_c[name] = (plus.closure_time - minus.closure_time) / (2 * h)
            scale_c = max(float(np.max(np.abs(jc))), 1e-12)
            errors.append(abs(fd_c[name] - float(jc[i])) / scale_c)
    return dict(closure_time=fd_c, perimeter=fd_p, max_relative_error=max(errors), h=h_rel)
