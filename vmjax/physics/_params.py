"""Model parameters (Eq. 3 of the paper, per-cell arrays allowed as in Eq. 1)."""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._custom_types import PerCell, ScalarLike

__all__ = ["Params"]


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
    - `lambda_w`: the paper's effective wound tension lambda_W = Lambda_W / (K A0^(3/2)) (scalar).
      This is never the reference code's `lw = lambda_W / sqrt(N_W)`.
    - `k`: relative area modulus K_c / K (scalar or per cell; default 1, > 0).

    The fields may be Python floats, numpy or JAX arrays (including tracers: `Params` is a
    PyTree and can be vmapped or differentiated). Concrete values are checked on construction.

    **Raises:** `ValueError` for NaN or infinite values, negative `gamma` or non-positive `k`.
    """

    gamma: PerCell = 1.429
    p0: PerCell = 3.7
    lambda_w: ScalarLike = 0.0
    k: PerCell = 1.0

    def __check_init__(self):
        for name in ("gamma", "p0", "lambda_w", "k"):
            v = getattr(self, name)
            if not _is_concrete(v):
                continue
            try:
                a = np.asarray(v, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be a number or an array of numbers") from None
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be finite, got {v}")
        if _is_concrete(self.gamma) and np.any(np.asarray(self.gamma) < 0):
            raise ValueError(f"gamma must be >= 0, got {self.gamma}")
        if _is_concrete(self.k) and np.any(np.asarray(self.k) <= 0):
            raise ValueError(f"k (area modulus) must be > 0, got {self.k}")
        if _is_concrete(self.lambda_w) and np.ndim(self.lambda_w) != 0:
            raise ValueError("lambda_w must be a scalar (the wound has one line tension)")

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

        return {
            "gamma": conv(self.gamma),
            "p0": conv(self.p0),
            "lambda_w": conv(self.lambda_w),
            "k": conv(self.k),
        }

    def astype(self, dtype) -> Params:
        """The same parameters as arrays of `dtype` (numpy for concrete values, else JAX)."""
        conv = (
            np.asarray
            if all(_is_concrete(getattr(self, n)) for n in ("gamma", "p0", "lambda_w", "k"))
            else jnp.asarray
        )
        return Params(
            gamma=conv(self.gamma, dtype),
            p0=conv(self.p0, dtype),
            lambda_w=conv(self.lambda_w, dtype),
            k=conv(self.k, dtype),
        )


def check_per_cell(params: Params, n_cells: int) -> None:
    """Raise a clear error if a per-cell parameter array does not have one value per cell."""
    for name in ("gamma", "p0", "k"):
        v = getattr(params, name)
        shape = np.shape(v)
        if shape not in ((), (n_cells,)):
            raise ValueError(
                f"{name} must be a scalar or have one value per cell ({n_cells}), got shape {shape}"
            )
