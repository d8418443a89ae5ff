"""Model parameters (Eq. 3 of the paper, per-cell arrays allowed as in Eq. 1)."""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._custom_types import PerCell, ScalarLike
from .._domains import DOMAINS, ArgumentError
from ._tension import AbstractTension


def _is_concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


class Params(eqx.Module):
    """Dimensionless parameters of the vertex-model free energy (Eq. 3).

        F = sum_c [ k_c/2 (a_c - 1)^2 + gamma_c/2 (p_c - p0_c)^2 ] + lambda_w * p_W

    with `a_c = A_c / A0_c`, `p_c = P_c / sqrt(A0_c)` and `p_W` the wound perimeter in units of
    sqrt(mean A0).

    **Fields:**

    - `gamma`: perimeter-to-area stiffness ratio Gamma / (K A0) (scalar or one per cell; >= 0).
    - `p0`: target shape index P0 / sqrt(A0) (scalar or per cell).
    - `lambda_w`: the paper's effective wound tension lambda_W = Lambda_W / (K A0^(3/2)): a
      scalar (constant, the paper's model), or a profile lambda_W(t) that builds up in time
      (`vmjax.Ramp`, `vmjax.PiecewiseLinear`; `docs/model.md`, "A wound tension that builds
      up"). This is never the reference code's `lw = lambda_W / sqrt(N_W)`.
    - `k`: relative area modulus K_c / K (scalar or per cell; default 1, > 0).

    The fields may be Python floats, numpy or JAX arrays (including tracers: `Params` is a
    PyTree and can be vmapped or differentiated). Concrete values are checked on construction.

    **Raises:** `ValueError` for NaN or infinite values, negative `gamma` or non-positive `k`.
    """

    # The defaults: `vmjax._domains.DOMAINS`, the one definition of every argument.
    gamma: PerCell = DOMAINS["gamma"].default
    p0: PerCell = DOMAINS["p0"].default
    lambda_w: ScalarLike | AbstractTension = DOMAINS["lambda_w"].default
    k: PerCell = DOMAINS["k"].default

    def __check_init__(self):
        for name in PARAMETERS:
            v = getattr(self, name)
            if isinstance(v, AbstractTension):
                continue  # a profile checks its own fields
            if not _is_concrete(v):
                continue
            try:
                a = np.asarray(v, dtype=np.float64)
            except (TypeError, ValueError):
                raise ArgumentError(name, v, "must be a number or an array of numbers") from None
            if not np.all(np.isfinite(a)):
                raise ArgumentError(name, v, "must be finite")
        if _is_concrete(self.gamma) and np.any(np.asarray(self.gamma) < 0):
            raise ArgumentError("gamma", self.gamma, "must be >= 0")
        if _is_concrete(self.k) and np.any(np.asarray(self.k) <= 0):
            raise ArgumentError("k", self.k, "must be > 0 (the area modulus)")
        lam = self.lambda_w
        if not isinstance(lam, AbstractTension) and _is_concrete(lam) and np.ndim(lam) != 0:
            raise ArgumentError(
                "lambda_w", self.lambda_w, "must be a scalar (the wound has one line tension)"
            )

    @classmethod
    def from_purse_string(cls, gamma, p0, lambda_ps, k=1.0) -> Params:
        """Build from the purse-string part lambda_ps of the wound tension:
        lambda_W = lambda_ps + gamma p0 (the adhesive part of the wound-edge tension is gamma p0;
        `docs/model.md`, "Wound tension")."""
        return cls(gamma=gamma, p0=p0, lambda_w=lambda_ps + gamma * p0, k=k)

    def as_dict(self) -> dict:
        """Plain-Python form (lists for per-cell arrays), for JSON output."""

        def conv(x):
            a = np.asarray(x, dtype=np.float64)
            return float(a) if a.ndim == 0 else a.tolist()

        out = {name: conv(getattr(self, name)) for name in PARAMETERS if name != "lambda_w"}
        lam = self.lambda_w
        out["lambda_w"] = lam.as_dict() if isinstance(lam, AbstractTension) else conv(lam)
        return {name: out[name] for name in PARAMETERS}

    @property
    def tension(self) -> AbstractTension | None:
        """The tension profile, or `None` for a constant lambda_W."""
        return self.lambda_w if isinstance(self.lambda_w, AbstractTension) else None

    def lambda_at(self, t):
        """lambda_W at time `t` (the constant, or the profile's value)."""
        lam = self.lambda_w
        return lam(t) if isinstance(lam, AbstractTension) else lam

    def astype(self, dtype) -> Params:
        """The same parameters as arrays of `dtype` (numpy for concrete values, else JAX)."""
        leaves = jax.tree.leaves(self)
        conv = np.asarray if all(_is_concrete(x) for x in leaves) else jnp.asarray
        return jax.tree.map(lambda x: conv(x, dtype), self)


def check_per_cell(params: Params, n_cells: int) -> None:
    """Raise a clear error if a per-cell parameter array does not have one value per cell."""
    for name in ("gamma", "p0", "k"):  # the per-cell fields (Eq. 1)
        v = getattr(params, name)
        shape = np.shape(v)
        if shape not in ((), (n_cells,)):
            raise ArgumentError(
                name,
                f"an array of shape {shape}",
                f"must be a scalar or one value per cell ({n_cells})",
            )


#: The model's parameters, in the order of `Params`' fields: the one list of their names.
PARAMETERS = tuple(f.name for f in dataclasses.fields(Params))
