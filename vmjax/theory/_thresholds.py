"""Thresholds of the mean-field theory: p0_bif (Eq. 9), lambda_clo (Eq. 10), lambda_bif (Eq. 11).

Notation shared with `_meanfield.py`: u = rho_w p_W^2 is the wound area, D = N_C - N_W, and
dF/dp_W = rho_w p_W G(u) + lambda_W. G is increasing in u, so for p0 below the lambda_W = 0
bifurcation h(p_W) = rho_w p_W G(u) first falls, then rises: its minimum, at the inflection point
u_m of F (d2F/dp_W^2 = 0), is -lambda_bif.
"""

import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx
from jaxtyping import Array, ArrayLike, Float

from . import _validate as v
from ._meanfield import dg_du
from ._model import Model, takes_model

# ----------------------------------------------------------------------------------------------
# Scalar cores.
# ----------------------------------------------------------------------------------------------


def _p0_bif(gamma, n_cells, n_wound, rho):
    # G(0) = 0: the curvature of F at p_W = 0 changes sign (exact; rho_w drops out).
    d = n_cells - n_wound
    return rho**-0.5 * (1.0 + 2.0 * rho * n_wound / (gamma * d)) / jnp.sqrt(d / n_cells)


def _p0_bif_first_order(gamma, n_cells, n_wound, rho):
    return rho**-0.5 * (1.0 + (0.5 + 2.0 * rho / gamma) * n_wound / n_cells)


def _p0_star(gamma, n_cells, n_wound, rho):
    # d2F/dp_W^2 = 0 at p_W(0), which is linear in p0 (exact).
    return rho**-0.5 * (1.0 - n_wound * (1.0 + 4.0 * rho / gamma) / n_cells)


def lambda_clo_core(p0, gamma, n_wound, rho, rho_w):
    # Plain arithmetic, so that it evaluates in numpy as well as in JAX (see `lambda_clo`).
    return gamma * n_wound**0.5 * (rho_w / rho) ** 0.5 * (rho**-0.5 - p0)


def _inflection_residual(u, args):
    # (G + 2 u G') (N_C - u)^{3/2} / N_C^{3/2}: same zero as d2F/dp_W^2 in u, but finite on the
    # closed interval [0, N_C] and O(1), so bisection can bracket the whole physical range.
    p0, gamma, n_cells, n_wound, rho = args
    d = n_cells - n_wound
    a = (6.0 * u - 2.0 * n_wound) / d - gamma / rho
    return a * (1.0 - u / n_cells) ** 1.5 + (gamma / rho) * p0 * jnp.sqrt(rho * d / n_cells)


def _inflection_area(p0, gamma, n_cells, n_wound, rho):
    """The wound area u_m > 0 at which d2F/dp_W^2 = 0, for 0 < p0 < p0_bif.

    The residual is negative at u = 0 (there it equals G(0) < 0) and positive at u = N_C, and
    increasing in between, so bisection on [0, N_C] finds the unique root. Its derivative with
    respect to the parameters comes from the implicit function theorem (optimistix default).
    """
    dtype = jnp.result_type(p0)
    tol = 1e-12 if dtype == jnp.float64 else 1e-5
    solver = optx.Bisection(rtol=tol, atol=tol, flip=False)
    args = (p0, gamma, n_cells, n_wound, rho)
    sol = optx.root_find(
        _inflection_residual,
        solver,
        0.5 * n_cells,
        args,
        options=dict(lower=jnp.zeros_like(n_cells), upper=n_cells),
        max_steps=256,
    )
    return sol.value


def lambda_bif_and_inflection_core(p0, gamma, n_cells, n_wound, rho, rho_w):
    """(lambda_bif, u_m); NaN for both where p0 >= p0_bif (no bifurcation)."""
    has = p0 < _p0_bif(gamma, n_cells, n_wound, rho)
    # A safe stand-in keeps the untaken branch (and so the gradients) free of NaN.
    p0_safe = jnp.where(has, p0, 0.5 * _p0_bif(gamma, n_cells, n_wound, rho))
    u_m = _inflection_area(p0_safe, gamma, n_cells, n_wound, rho)
    # -h(p_m) = -sqrt(rho_w u_m) G(u_m); with G(u_m) = -2 u_m G'(u_m) this is manifestly
    # positive and free of the cancellation in G near p0_bif.
    lam = 2.0 * jnp.sqrt(rho_w) * u_m**1.5 * dg_du(u_m, p0_safe, gamma, n_cells, n_wound, rho)
    return jnp.where(has, lam, jnp.nan), jnp.where(has, u_m, jnp.nan)


def _lambda_bif(p0, gamma, n_cells, n_wound, rho, rho_w):
    return lambda_bif_and_inflection_core(p0, gamma, n_cells, n_wound, rho, rho_w)[0]


def _lambda_bif_leading_order(p0, gamma, n_cells, n_wound, rho, rho_w):
    delta = _p0_bif_first_order(gamma, n_cells, n_wound, rho) - p0
    has = delta > 0
    delta = jnp.where(has, delta, 1.0)
    lam = (
        (2.0 / (3.0 * jnp.sqrt(3.0)))
        * jnp.sqrt(n_cells * rho_w)
        * (2.0 + gamma / (2.0 * rho)) ** -0.5
        * (gamma * rho**-0.5 * delta) ** 1.5
    )
    return jnp.where(has, lam, jnp.nan)


def _lambda_bif_printed_eq11(p0, gamma, n_cells, n_wound, rho, rho_w):
    # Eq. 11 exactly as printed in the paper (wrong: it falls below lambda_clo); for figures only.
    delta = _p0_bif_first_order(gamma, n_cells, n_wound, rho) - p0
    has = delta > 0
    delta = jnp.where(has, delta, 1.0)
    lam = (
        jnp.sqrt(n_cells)
        * (rho_w / 2.0)
        * (2.0 + gamma / (2.0 * rho)) ** -1.0
        * (3.0 * gamma * rho**-0.5) ** 1.5
        * delta**1.5
    )
    return jnp.where(has, lam, jnp.nan)


_p0_bif_v = jax.jit(jnp.vectorize(_p0_bif))
_p0_bif_first_order_v = jax.jit(jnp.vectorize(_p0_bif_first_order))
_p0_star_v = jax.jit(jnp.vectorize(_p0_star))
_lambda_clo_v = jax.jit(jnp.vectorize(lambda_clo_core))
_lambda_bif_v = jax.jit(jnp.vectorize(_lambda_bif))
_lambda_bif_leading_order_v = jax.jit(jnp.vectorize(_lambda_bif_leading_order))
lambda_bif_printed_eq11_v = jax.jit(jnp.vectorize(_lambda_bif_printed_eq11))
inflection_area_v = jax.jit(jnp.vectorize(_inflection_area))


# ----------------------------------------------------------------------------------------------
# Public functions. The three p0 thresholds share everything but their formula and text.
# ----------------------------------------------------------------------------------------------


def _p0_threshold(core, name: str, summary: str, returns: str):
    """A public p0 threshold of the model alone (rho_W does not enter)."""

    def threshold(*, model: Model) -> Float[Array, "..."]:
        gamma, n_cells, n_wound, rho, _ = model.astuple()
        return core(gamma, n_cells, n_wound, rho)

    threshold.__name__ = threshold.__qualname__ = name
    threshold.__module__ = __name__
    threshold.__doc__ = f"""{summary}

    **Arguments:**

    MODEL_ARGS

    **Returns:**

    {returns}, broadcast over the arguments.

    **Raises:**

    MODEL_RAISES
    """
    return takes_model()(threshold)


p0_bif = _p0_threshold(
    _p0_bif_v,
    "p0_bif",
    r"""The exact $\lambda_W = 0$ bifurcation $p_{0,\mathrm{bif}}$ (Eq. 9 without approximation).

    At $\lambda_W = 0$, $p_W = 0$ is stationary and its curvature is $\rho_W G(0)$; it changes
    sign, turning the double well of $F$ into a single well at $p_W = 0$, where

    $$p_{0,\mathrm{bif}} = \rho^{-1/2}\,
      \frac{1 + 2\rho N_W / (\gamma (N_C - N_W))}{\sqrt{1 - N_W/N_C}}.$$

    Below it (and $\lambda_W$ small) $F$ has two minima; above it the wound closes for any
    $\lambda_W > 0$. $\rho_W$ does not enter.""",
    r"$p_{0,\mathrm{bif}}$",
)

p0_bif_first_order = _p0_threshold(
    _p0_bif_first_order_v,
    "p0_bif_first_order",
    r"""The $\lambda_W = 0$ bifurcation to first order in $\epsilon = 1/N_C$, Eq. 9.

    $$p_{0,\mathrm{bif}} \approx \rho^{-1/2}
      \left[1 + \left(\tfrac12 + \tfrac{2\rho}{\gamma}\right) N_W \epsilon\right],$$

    the expansion of [`vmjax.theory.p0_bif`][]; the error is $O(\epsilon^2)$.""",
    r"The first-order $p_{0,\mathrm{bif}}$",
)

p0_star = _p0_threshold(
    _p0_star_v,
    "p0_star",
    r"""The point $p_0^*$ where $\lambda_\mathrm{bif}$ meets $\lambda_\mathrm{clo}$ (Sec. 2B).

    There the inflection point of $F$ is at $p_W(0)$: $d^2F/dp_W^2 = 0$ at
    $u = \rho_W p_W(0)^2 = N_W$, which is linear in $p_0$ and gives, exactly,

    $$p_0^* = \rho^{-1/2}\left[1 - \left(1 + \frac{4\rho}{\gamma}\right) N_W \epsilon\right].$$

    Since $\lambda_\mathrm{bif} = \max_{p_W > 0} (-(dF/dp_W - \lambda_W)) \geq \lambda_\mathrm{clo}$
    with equality only there, the two curves are tangent at $p_0^*$. Between them lies regime
    IIIb for $p_0 < p_0^*$ and regime II for $p_0^* < p_0 < p_{0,\mathrm{bif}}$. $\rho_W$ does not
    enter.""",
    r"$p_0^*$",
)


@takes_model()
def lambda_clo(p0: ArrayLike, *, model: Model) -> Float[Array, "..."]:
    r"""The closure threshold $\lambda_\mathrm{clo}(p_0)$, Eq. 10 (exact within mean field).

    The wound tension at which $dF/dp_W = 0$ at $p_W(0) = \sqrt{N_W/\rho_W}$:

    $$\lambda_\mathrm{clo} = \gamma \sqrt{N_W} \left(\frac{\rho_W}{\rho}\right)^{1/2}
      (p_{0,\mathrm{crit}} - p_0).$$

    Below it the wound starts to open (regime I); above it, it starts to shrink. It does not
    depend on $N_C$. In the purse-string parametrisation the threshold is
    $\lambda_\mathrm{clo} - \gamma p_0$.

    **Arguments:**

    - `p0`: the target shape index $p_0 > 0$.
    MODEL_ARGS

    **Returns:**

    $\lambda_\mathrm{clo}$, broadcast over the arguments (negative for $p_0 > p_{0,\mathrm{crit}}$).

    **Raises:**

    MODEL_RAISES
    """
    gamma, _, n_wound, rho, rho_w = model.astuple()
    args = (v.check_p0(p0), gamma, n_wound, rho, rho_w)
    if not v.is_traced(args):  # concrete: numpy broadcasting, no compilation on a first call
        return jnp.asarray(lambda_clo_core(*(np.asarray(a) for a in args)))
    return _lambda_clo_v(*args)


@takes_model()
def lambda_bif(p0: ArrayLike, *, model: Model) -> Float[Array, "..."]:
    r"""The exact bifurcation threshold $\lambda_\mathrm{bif}(p_0)$ (what Eq. 11 approximates).

    The wound tension at which the positive minimum of $F$ and its maximum merge:
    $dF/dp_W = d^2F/dp_W^2 = 0$. With $u = \rho_W p_W^2$ and
    $dF/dp_W = \rho_W p_W G(u) + \lambda_W$, the second condition fixes the inflection area
    $u_m$ (found by bisection with optimistix, independent of $\rho_W$ and $\lambda_W$),
    $G(u_m) + 2 u_m G'(u_m) = 0$, and the first gives

    $$\lambda_\mathrm{bif} = -\sqrt{\rho_W u_m}\, G(u_m) = 2 \sqrt{\rho_W}\, u_m^{3/2} G'(u_m).$$

    For $\lambda_W > \lambda_\mathrm{bif}$ the only minimum is at $p_W < 0$ and the wound closes
    (regime IIIa). It exists only for $p_0 < p_{0,\mathrm{bif}}$ and always satisfies
    $\lambda_\mathrm{bif} \geq \lambda_\mathrm{clo}$. Differentiable through the implicit
    function theorem.

    **Arguments:**

    - `p0`: the target shape index $p_0 > 0$.
    MODEL_ARGS

    **Returns:**

    $\lambda_\mathrm{bif}$, broadcast over the arguments; NaN where $p_0 \geq p_{0,\mathrm{bif}}$
    (no bifurcation).

    **Raises:**

    MODEL_RAISES
    """
    return _lambda_bif_v(v.check_p0(p0), *model.astuple())


@takes_model()
def lambda_bif_leading_order(p0: ArrayLike, *, model: Model) -> Float[Array, "..."]:
    r"""The leading-order bifurcation threshold, a corrected Eq. 11.

    For $p_{0,\mathrm{bif}} - p_0 = O(\epsilon)$ the inflection area is $O(1)$, and expanding
    $G(u) \approx -\gamma \rho^{-1/2} \delta + (2 + \gamma/(2\rho))\,\epsilon\, u$ with
    $\delta = p_{0,\mathrm{bif}} - p_0$ gives

    $$\lambda_\mathrm{bif} \approx \frac{2}{3\sqrt 3} \sqrt{N_C \rho_W}
      \left(2 + \frac{\gamma}{2\rho}\right)^{-1/2}
      \left(\gamma \rho^{-1/2} (p_{0,\mathrm{bif}} - p_0)\right)^{3/2},$$

    with $p_{0,\mathrm{bif}}$ from Eq. 9. (The paper's printed Eq. 11, with factors
    $\rho_W/2$, $(2+\gamma/2\rho)^{-1}$ and $(3\gamma\rho^{-1/2})^{3/2}$, lies below
    $\lambda_\mathrm{clo}$ over most of the range and is wrong.) This form touches
    $\lambda_\mathrm{clo}$, tangentially, at the leading-order $p_0^*$, and its relative error
    against [`vmjax.theory.lambda_bif`][] is $O(\epsilon)$ at fixed $\delta N_C$.

    **Arguments:**

    - `p0`: the target shape index $p_0 > 0$.
    MODEL_ARGS

    **Returns:**

    The leading-order $\lambda_\mathrm{bif}$; NaN where $p_0$ is at or above the first-order
    $p_{0,\mathrm{bif}}$.

    **Raises:**

    MODEL_RAISES
    """
    return _lambda_bif_leading_order_v(v.check_p0(p0), *model.astuple())
