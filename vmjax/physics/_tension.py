"""Wound tensions that build up in time: lambda_W(t) as an equinox Module (`docs/model.md`).

A real wound's actomyosin cable assembles over minutes after the ablation, so its line tension
rises in time. `Params.lambda_w` is a number (the paper's constant tension) or one of these
profiles: PyTrees whose fields are array leaves, so that they are traced, vmapped, swept and
differentiated like gamma and p0. Every profile is a function of time, `profile(t)`, and says
when it has (nearly) reached its final value (`t_settled`, used by the outcome rules: a wound
is not called open while its tension is still rising).
"""

from __future__ import annotations

import abc
import dataclasses
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._domains import ArgumentError, check

#: A ramp has settled once within tanh(3) = 99.5% of its way: at t_on + 3 t_ramp.
SETTLE_WIDTHS = 3.0


def _concrete(*xs) -> bool:
    return not any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(xs))


class AbstractTension(eqx.Module):
    """A wound tension lambda_W(t) (dimensionless, like the paper's lambda_W; t in tau_mu).

    Subclasses define `__call__(t)` (a JAX scalar; `t` may be traced), `t_settled` (when the
    tension has reached its final value to 0.5%), `final` and `maximum` (its largest value, for
    the stiffness check), `parameters()` (the names of the fields a fit or sweep may vary) and
    `as_dict()` (its JSON record, with `kind`).
    """

    kind: ClassVar[str]

    @abc.abstractmethod
    def __call__(self, t):
        raise NotImplementedError

    @property
    @abc.abstractmethod
    def t_settled(self):
        raise NotImplementedError

    @property
    @abc.abstractmethod
    def final(self):
        raise NotImplementedError

    @property
    @abc.abstractmethod
    def maximum(self):
        raise NotImplementedError

    @classmethod
    @abc.abstractmethod
    def parameters(cls) -> tuple[str, ...]:
        raise NotImplementedError

    def as_dict(self) -> dict:
        """The JSON record: `{"kind": ..., <field>: value, ...}` (lists for arrays)."""
        out: dict = {"kind": self.kind}
        for f in dataclasses.fields(self):
            a = np.asarray(getattr(self, f.name), dtype=np.float64)
            out[f.name] = float(a) if a.ndim == 0 else a.tolist()
        return out

    def astype(self, dtype):
        """The same profile with its leaves as arrays of `dtype` (numpy when concrete)."""
        conv = np.asarray if _concrete(self) else jnp.asarray
        return jax.tree.map(lambda x: conv(x, dtype), self)


class Ramp(AbstractTension):
    r"""A smooth step of the wound tension from `lambda_0` to `lambda_1`, centred at `t_on`:

    $$\lambda_W(t) = \lambda_0 + (\lambda_1 - \lambda_0)\,\tfrac12\left[1 +
    \tanh\!\left(\frac{t - t_\mathrm{on}}{t_\mathrm{ramp}}\right)\right]$$

    It goes from 12% to 88% of the way between `t_on - t_ramp` and `t_on + t_ramp`, and is
    within 0.5% of `lambda_1` from `t_settled = t_on + 3 t_ramp`. Smooth in t and in all four
    parameters (so closure and T1 times move smoothly with `t_on` and `t_ramp`); with
    `lambda_0 == lambda_1` it is the constant tension exactly. The delayed step and the delayed
    ramp of the field's fitting codes are its limits (`t_ramp` small; `t_on` late).

    **Fields:** `lambda_0` (the tension before the cable assembles, >= 0), `lambda_1` (after,
    >= 0), `t_on` (tau_mu, the middle of the rise), `t_ramp` (tau_mu, > 0, its half-width).

    **Raises:** `vmjax.ArgumentError` for concrete values outside their domains.
    """

    lambda_0: jax.Array | float
    lambda_1: jax.Array | float
    t_on: jax.Array | float
    t_ramp: jax.Array | float
    kind: ClassVar[str] = "ramp"

    def __check_init__(self):
        if _concrete(self):
            for name in self.parameters():
                v = np.asarray(getattr(self, name), dtype=np.float64)
                if v.ndim:
                    raise ArgumentError(name, f"an array of shape {v.shape}", "must be a scalar")
                check(name, float(v), unphysical=True)

    def __call__(self, t):
        x = (t - self.t_on) / self.t_ramp
        return self.lambda_0 + (self.lambda_1 - self.lambda_0) * 0.5 * (1.0 + jnp.tanh(x))

    @property
    def t_settled(self):
        # A ramp from a value to itself is the constant tension: settled from the start.
        settled = self.t_on + SETTLE_WIDTHS * self.t_ramp
        return jnp.where(self.lambda_0 == self.lambda_1, -jnp.inf, settled)

    @property
    def final(self):
        return self.lambda_1

    @property
    def maximum(self):
        return jnp.maximum(self.lambda_0, self.lambda_1)

    @classmethod
    def parameters(cls) -> tuple[str, ...]:
        return ("lambda_0", "lambda_1", "t_on", "t_ramp")


class PiecewiseLinear(AbstractTension):
    """A data-driven wound tension: linear between `values` at the fixed knots `times`, constant
    before the first and after the last (e.g. a measured myosin profile, scaled).

    **Fields:** `times` (`(K,)` increasing knot times, tau_mu; fixed: neither fitted nor swept),
    `values` (`(K,)` the tension at the knots, >= 0; free). Settled at the last knot.

    **Raises:** `vmjax.ArgumentError` for fewer than two knots, knots not increasing, or values
    of another length, non-finite or negative.
    """

    times: jax.Array
    values: jax.Array
    kind: ClassVar[str] = "piecewise"

    def __init__(self, times, values):
        self.times = times if isinstance(times, jax.Array) else np.asarray(times, np.float64)
        self.values = values if not isinstance(values, list | tuple) else np.asarray(values, float)

    def __check_init__(self):
        t = np.asarray(self.times, dtype=np.float64) if _concrete(self.times) else None
        if t is not None:
            if t.ndim != 1 or t.size < 2:
                raise ArgumentError("times", t.tolist(), "must be at least two knot times")
            if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
                raise ArgumentError("times", t.tolist(), "must be finite and increasing")
        if _concrete(self.values):
            v = np.asarray(self.values, dtype=np.float64)
            if t is not None and v.shape != t.shape:
                raise ArgumentError(
                    "values", f"{v.size} values", f"must be one per knot ({t.size})"
                )
            for x in v.reshape(-1):
                check("lambda_w", float(x), unphysical=True)

    def __call__(self, t):
        return jnp.interp(t, self.times, self.values)

    @property
    def t_settled(self):
        return self.times[-1]

    @property
    def final(self):
        return self.values[-1]

    @property
    def maximum(self):
        return jnp.max(jnp.asarray(self.values))

    @classmethod
    def parameters(cls) -> tuple[str, ...]:
        return ("values",)


#: The profiles by their `kind` (the `{"kind": ...}` of `result.json`).
TENSION_KINDS: dict[str, type[AbstractTension]] = {"ramp": Ramp, "piecewise": PiecewiseLinear}


def tension_at(lambda_w, t):
    """lambda_W at time `t`: `lambda_w(t)` for a profile, `lambda_w` itself for a number."""
    return lambda_w(t) if isinstance(lambda_w, AbstractTension) else lambda_w


def tension_settled(lambda_w) -> float:
    """When the tension has reached its final value (`-inf` for a constant), concrete."""
    if isinstance(lambda_w, AbstractTension):
        return float(lambda_w.t_settled)
    return -np.inf


def tension_bound(lambda_w) -> float:
    """The largest value the tension takes (for stiffness and range checks), concrete."""
    if isinstance(lambda_w, AbstractTension):
        return float(lambda_w.maximum)
    return float(np.max(np.asarray(lambda_w)))


def tension_from_dict(d) -> float | AbstractTension:
    """The tension of a JSON record: a number, or `{"kind": "ramp"|"piecewise", ...}`.

    **Raises:** `vmjax.ArgumentError` for an unknown kind or fields.
    """
    if not isinstance(d, dict):
        return float(d)
    kind = d.get("kind")
    if kind not in TENSION_KINDS:
        raise ArgumentError("lambda_w", kind, f"unknown tension kind; use {sorted(TENSION_KINDS)}")
    fields = {k: v for k, v in d.items() if k != "kind"}
    try:
        return TENSION_KINDS[kind](**fields)
    except TypeError as e:
        raise ArgumentError("lambda_w", d, f"is not a {kind} tension ({e})") from None
