"""Argument checks shared by the mean-field functions.

Two tiers, as in `diffrax/_integrate.py`: concrete (non-traced) inputs are checked eagerly
and raise `ValueError` with the offending value; traced inputs (under `jit`, `vmap`, `grad`)
are checked with `equinox.error_if`, whose return value is threaded through the computation
so that the check cannot be optimised away.
"""

from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

# A regular n-gon of unit area has perimeter sqrt(4 n tan(pi / n)); a/p^2 = 1/(8 sqrt 3) for n = 6.
RHO_HEXAGON = 1.0 / (8.0 * np.sqrt(3.0))
# The isoperimetric inequality: a/p^2 <= 1/(4 pi) for any plane figure, equality for the circle.
RHO_MAX = 1.0 / (4.0 * np.pi)

GAMMA_DEFAULT = 1.429
N_CELLS_DEFAULT = 225
N_WOUND_DEFAULT = 1


def float_dtype():
    """The default float dtype: float64 when x64 is enabled (importing vmjax enables it)."""
    return jnp.result_type(float)


def is_traced(tree: Any) -> bool:
    return any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(tree))


def _show(values: tuple, names: tuple[str, ...]) -> str:
    parts = []
    for name, value in zip(names, values, strict=True):
        arr = np.asarray(value)
        text = repr(arr.item()) if arr.size == 1 else np.array2string(arr, threshold=8)
        parts.append(f"{name}={text}")
    return ", ".join(parts)


def require(
    values: tuple,
    names: tuple[str, ...],
    ok: Callable[..., Any],
    message: str,
) -> tuple:
    """Check that `ok(*values)` holds everywhere and return `values`.

    Eagerly (no tracer among `values`) a failure raises `ValueError(message + got ...)`;
    otherwise the returned values carry an `equinox.error_if` check and must be used in
    place of the inputs.
    """
    if is_traced(values):
        return eqx.error_if(values, jnp.logical_not(jnp.all(ok(*values))), message)
    # Concrete values are checked in numpy: a first call then costs no XLA compilation.
    if not bool(np.all(ok(*(np.asarray(x) for x in values)))):
        raise ValueError(f"{message} (got {_show(values, names)})")
    return values


def as_float(name: str, x: Any) -> jax.Array:
    """Convert `x` to a float array of the default dtype, rejecting non-numeric input."""
    if isinstance(x, (str, bytes)) or x is None:
        raise ValueError(f"`{name}` must be a number or an array of numbers, got {x!r}")
    try:
        return jnp.asarray(x, dtype=float_dtype())
    except (TypeError, ValueError) as e:
        raise ValueError(f"`{name}` must be a number or an array of numbers, got {x!r}") from e


def isfinite(x):
    """`isfinite` of numpy (concrete values) or of JAX (arrays and tracers)."""
    return np.isfinite(x) if isinstance(x, np.ndarray) else jnp.isfinite(x)


def check_finite(name: str, x: jax.Array) -> jax.Array:
    (x,) = require((x,), (name,), isfinite, f"`{name}` must be finite (not NaN or inf)")
    return x


def model_params(gamma, n_cells, n_wound, rho, rho_w) -> tuple[jax.Array, ...]:
    """Validate and convert the parameters every mean-field function takes.

    Returns `(gamma, n_cells, n_wound, rho, rho_w)` as float arrays; `rho=None` is the regular
    hexagon and `rho_w=None` is `rho`.
    """
    rho = RHO_HEXAGON if rho is None else rho
    gamma = check_finite("gamma", as_float("gamma", gamma))
    n_cells = check_finite("n_cells", as_float("n_cells", n_cells))
    n_wound = check_finite("n_wound", as_float("n_wound", n_wound))
    rho = check_finite("rho", as_float("rho", rho))
    rho_w = rho if rho_w is None else check_finite("rho_w", as_float("rho_w", rho_w))
    (gamma,) = require(
        (gamma,), ("gamma",), lambda g: g > 0, "`gamma` (perimeter stiffness) must be positive"
    )
    (n_wound,) = require(
        (n_wound,), ("n_wound",), lambda n: n > 0, "`n_wound` (N_W) must be positive"
    )
    n_cells, n_wound = require(
        (n_cells, n_wound),
        ("n_cells", "n_wound"),
        lambda nc, nw: nc > nw,
        "`n_wound` (N_W) must be smaller than `n_cells` (N_C): the wound is made of removed cells",
    )
    rho, rho_w = (
        require(
            (value,),
            (name,),
            lambda r: (r > 0) & (r <= RHO_MAX * (1 + 1e-12)),
            f"`{name}` (isoperimetric ratio a/p^2) must lie in (0, 1/(4 pi)] = (0, {RHO_MAX:.6f}]",
        )[0]
        for name, value in (("rho", rho), ("rho_w", rho_w))
    )
    return gamma, n_cells, n_wound, rho, rho_w


def check_p0(p0) -> jax.Array:
    p0 = check_finite("p0", as_float("p0", p0))
    (p0,) = require((p0,), ("p0",), lambda p: p > 0, "`p0` (target shape index) must be positive")
    return p0


def check_lambda_w(lambda_w, name: str = "lambda_w") -> jax.Array:
    return check_finite(name, as_float(name, lambda_w))


def check_p_w(p_w, n_cells, rho_w) -> tuple[jax.Array, jax.Array, jax.Array]:
    p_w = check_finite("p_w", as_float("p_w", p_w))
    return require(
        (p_w, n_cells, rho_w),
        ("p_w", "n_cells", "rho_w"),
        lambda p, nc, rw: rw * p**2 < nc,
        "`p_w` must satisfy rho_w * p_w**2 < n_cells (the wound cannot cover the whole tissue)",
    )


def raise_if(x: Any, failed: Any, message: str) -> Any:
    """Raise `RuntimeError(message)` where `failed` holds: eagerly, or through `error_if`."""
    if is_traced((x, failed)):
        return eqx.error_if(x, jnp.any(failed), message)
    if bool(np.any(np.asarray(failed))):
        raise RuntimeError(message)
    return x
