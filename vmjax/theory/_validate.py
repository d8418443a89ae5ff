"""Argument checks shared by the mean-field functions.

Two tiers, as in `diffrax/_integrate.py`: concrete (non-traced) inputs are checked eagerly
and raise `vmjax.ArgumentError` naming the argument and its value; traced inputs (under `jit`,
`vmap`, `grad`) are checked with `equinox.error_if`, whose return value is threaded through the
computation so that the check cannot be optimised away.
"""

from collections.abc import Callable
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._domains import ArgumentError

# A regular n-gon of unit area has perimeter sqrt(4 n tan(pi / n)); a/p^2 = 1/(8 sqrt 3) for n = 6.
RHO_HEXAGON = 1.0 / (8.0 * np.sqrt(3.0))
# The isoperimetric inequality: a/p^2 <= 1/(4 pi) for any plane figure, equality for the circle.
RHO_MAX = 1.0 / (4.0 * np.pi)

#: Where a profile of the wound tension is refused: the functions that take one.
PROFILE_HINT = (
    "a profile lambda_W(t) is taken by wound_perimeter_curve, closure_time and regime; "
    "the others take a number"
)


def float_dtype():
    """The default float dtype: float64 when x64 is enabled (importing vmjax enables it)."""
    return jnp.result_type(float)


def is_traced(tree: Any) -> bool:
    return any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(tree))


def _value(x) -> Any:
    arr = np.asarray(x)
    return arr.item() if arr.size == 1 else arr


def _show(x) -> str:
    value = _value(x)
    return f"{value:g}" if isinstance(value, float) else str(value)


def require(values: tuple, names: tuple[str, ...], ok: Callable[..., Any], allowed: str) -> tuple:
    """Check that `ok(*values)` holds everywhere and return `values`.

    The check is about `names[0]`; the other values only enter it. Eagerly (no tracer among
    `values`) a failure raises `ArgumentError(names[0], value, allowed)`, naming the others'
    values too; otherwise the returned values carry an `equinox.error_if` check (message
    `"name: allowed"`) and must be used in place of the inputs.
    """
    if is_traced(values):
        failed = jnp.logical_not(jnp.all(ok(*values)))
        return eqx.error_if(values, failed, f"{names[0]}: {allowed}")
    # Concrete values are checked in numpy: a first call then costs no XLA compilation.
    if not bool(np.all(ok(*(np.asarray(x) for x in values)))):
        others = ", ".join(f"{n} = {_show(x)}" for n, x in zip(names[1:], values[1:], strict=True))
        raise ArgumentError(
            names[0], _value(values[0]), allowed + (f" ({others})" if others else "")
        )
    return values


def as_float(name: str, x: Any) -> jax.Array:
    """Convert `x` to a float array of the default dtype, rejecting non-numeric input."""
    allowed = "must be a number or an array of numbers"
    if callable(x):
        raise ArgumentError(name, type(x).__name__, allowed, PROFILE_HINT)
    if isinstance(x, (str, bytes)) or x is None:
        raise ArgumentError(name, x, allowed)
    try:
        return jnp.asarray(x, dtype=float_dtype())
    except (TypeError, ValueError):
        raise ArgumentError(name, repr(x), allowed) from None


def isfinite(x):
    """`isfinite` of numpy (concrete values) or of JAX (arrays and tracers)."""
    return np.isfinite(x) if isinstance(x, np.ndarray) else jnp.isfinite(x)


def check_finite(name: str, x: Any) -> jax.Array:
    """`x` as a float array, checked finite (not NaN or inf)."""
    (x,) = require((as_float(name, x),), (name,), isfinite, "must be finite (not NaN or inf)")
    return x


def check_positive(name: str, x: Any, what: str = "") -> jax.Array:
    """`x` as a finite, positive float array; `what` says what it is, e.g. "(N_W)"."""
    allowed = f"must be positive{' ' + what if what else ''}"
    (x,) = require((check_finite(name, x),), (name,), lambda y: y > 0, allowed)
    return x


def check_p0(p0) -> jax.Array:
    return check_positive("p0", p0, "(the target shape index)")


def check_p_w(p_w, n_cells, rho_w) -> tuple[jax.Array, jax.Array, jax.Array]:
    return require(
        (check_finite("p_w", p_w), n_cells, rho_w),
        ("p_w", "n_cells", "rho_w"),
        lambda p, nc, rw: rw * p**2 < nc,
        "must satisfy rho_w * p_w**2 < n_cells: the wound cannot cover the whole tissue",
    )


def raise_if(x: Any, failed: Any, message: str) -> Any:
    """Raise `RuntimeError(message)` where `failed` holds: eagerly, or through `error_if`."""
    if is_traced((x, failed)):
        return eqx.error_if(x, jnp.any(failed), message)
    if bool(np.any(np.asarray(failed))):
        raise RuntimeError(message)
    return x
