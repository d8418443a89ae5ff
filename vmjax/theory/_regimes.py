"""The healing regimes I, II, IIIa, IIIb of the mean field (Sec. 2B; `docs/model.md` section 5)."""

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Int

from . import _validate as v
from ._meanfield import free_energy_derivative_core
from ._thresholds import lambda_bif_and_inflection_core
from ._validate import GAMMA_DEFAULT, N_CELLS_DEFAULT, N_WOUND_DEFAULT

#: The regime names, indexed by the integer codes [`vmjax.theory.regime`][] returns.
REGIME_NAMES: tuple[str, ...] = ("I", "II", "IIIa", "IIIb")
REGIME_I, REGIME_II, REGIME_IIIA, REGIME_IIIB = 0, 1, 2, 3


def _regime(p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w):
    p_init = jnp.sqrt(n_wound / rho_w)
    slope = free_energy_derivative_core(p_init, p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w)
    # The stationary points of F: for p0 < p0_bif, dF/dp_W - lambda_W falls from 0 to
    # -lambda_bif at the inflection p_m and then rises without bound, so F has two minima (one
    # at p_W < 0, one at p_W > p_m) and a maximum between them iff |lambda_W| < lambda_bif;
    # otherwise a single minimum.
    lam_bif, u_m = lambda_bif_and_inflection_core(p0, gamma, n_cells, n_wound, rho, rho_w)
    two_minima = jnp.abs(lambda_w) < jnp.where(jnp.isnan(lam_bif), -jnp.inf, lam_bif)
    # u_m < N_W iff p_m < p_W(0): the start lies beyond the positive minimum, not before the
    # maximum (NaN compares False, but then two_minima is False too).
    beyond_minimum = u_m < n_wound
    code = jnp.where(
        slope <= 0,
        REGIME_I,  # dF/dp_W < 0 at p_W(0): the wound opens to the minimum above p_W(0).
        jnp.where(
            lambda_w < 0,
            REGIME_II,  # dF/dp_W(0) < 0: p_W = 0 repels, the positive minimum is below p_W(0).
            jnp.where(
                ~two_minima,
                REGIME_IIIA,  # the single minimum is at p_W <= 0.
                jnp.where(beyond_minimum, REGIME_II, REGIME_IIIB),
            ),
        ),
    )
    return code.astype(jnp.int32)


_regime_v = jax.jit(jnp.vectorize(_regime))


def regime(
    p0: ArrayLike,
    lambda_w: ArrayLike,
    *,
    gamma: ArrayLike = GAMMA_DEFAULT,
    n_cells: ArrayLike = N_CELLS_DEFAULT,
    n_wound: ArrayLike = N_WOUND_DEFAULT,
    rho: ArrayLike | None = None,
    rho_w: ArrayLike | None = None,
) -> Int[Array, "..."]:
    r"""The healing regime of $(p_0, \lambda_W)$ in the mean-field theory (Sec. 2B).

    From the stationary points of $F$ (Eq. 6) and the sign of $dF/dp_W$ (Eq. 8) at
    $p_W(0) = \sqrt{N_W/\rho_W}$, under the gradient flow $dp_W/d\tau = -dF/dp_W$:

    - **I** (code 0), the wound opens: $dF/dp_W \leq 0$ at $p_W(0)$, i.e.
        $\lambda_W \leq \lambda_\mathrm{clo}$ (Eq. 10); $p_W$ grows to the minimum above
        $p_W(0)$.
    - **II** (code 1), partial closure: $F$ has two minima, $dF/dp_W > 0$ at $p_W(0)$ and
        $p_W(0)$ lies beyond the positive minimum, to which $p_W$ shrinks; also whenever
        $\lambda_\mathrm{clo} < \lambda_W < 0$, where $p_W = 0$ repels.
    - **IIIa** (code 2), closure beyond the bifurcation: $F$ has a single minimum, at
        $p_W < 0$ ($\lambda_W > \lambda_\mathrm{bif}$, or $p_0 \geq p_{0,\mathrm{bif}}$ and
        $\lambda_W > \max(\lambda_\mathrm{clo}, 0)$; at $\lambda_W = 0$ it is at $p_W = 0$,
        reached only asymptotically).
    - **IIIb** (code 3), closure with a positive minimum above $p_W(0)$: two minima, but
        $p_W(0)$ lies below the maximum, so $p_W$ runs down to 0.

    In the $(p_0, \lambda_W \geq 0)$ plane: I below $\lambda_\mathrm{clo}$, IIIa above
    $\lambda_\mathrm{bif}$, and between the two IIIb for $p_0 < p_0^*$ and II for
    $p_0^* < p_0 < p_{0,\mathrm{bif}}$ (see [`vmjax.theory.p0_star`][]). Points exactly on a
    boundary go to the regime below it ($\lambda_W = \lambda_\mathrm{clo}$ is I).

    **Arguments:**

    - `p0`: the target shape index $p_0 > 0$.
    - `lambda_w`: the wound tension $\lambda_W$ (see
        [`vmjax.theory.lambda_w_from_purse_string`][] for the purse-string parametrisation).
    - `gamma`: $\gamma > 0$ (default 1.429).
    - `n_cells`: $N_C$ (default 225).
    - `n_wound`: $N_W$, $0 < N_W < N_C$ (default 1).
    - `rho`: the cell ratio $a/p^2$ (default the regular hexagon).
    - `rho_w`: the wound ratio $\rho_W$ (default `rho`).

    All broadcast together; to classify a grid, pass two arrays of the grid's shape (as
    `jnp.meshgrid` makes), or `jax.vmap` it.

    **Returns:**

    An `int32` array of codes, indices into [`vmjax.theory.REGIME_NAMES`][]
    (`("I", "II", "IIIa", "IIIb")`). Not differentiable (it is piecewise constant).

    **Raises:**

    - `ValueError`: eagerly, naming the argument, if an argument is NaN or infinite,
        `gamma <= 0`, `p0 <= 0`, `n_wound <= 0`, `n_wound >= n_cells`, or a ratio lies outside
        $(0, 1/(4\pi)]$. Under `jit`/`vmap` the same checks raise at run time through
        `equinox.error_if`.
    """
    gamma, n_cells, n_wound, rho, rho_w = v.model_params(gamma, n_cells, n_wound, rho, rho_w)
    p0 = v.check_p0(p0)
    lambda_w = v.check_lambda_w(lambda_w)
    return _regime_v(p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w)


def regime_name(code: ArrayLike) -> str | np.ndarray:
    """The name ("I", "II", "IIIa" or "IIIb") of a regime code from [`vmjax.theory.regime`][].

    **Arguments:**

    - `code`: an integer code, or an array of them (concrete, not traced).

    **Returns:**

    A `str` for a scalar code, else a numpy array of `str` of the same shape.

    **Raises:**

    - `ValueError`: if a code is not 0, 1, 2 or 3.
    """
    arr = np.asarray(code)
    if not np.issubdtype(arr.dtype, np.integer) or np.any((arr < 0) | (arr > 3)):
        raise ValueError(f"`code` must be a regime code 0, 1, 2 or 3, got {code!r}")
    names = np.asarray(REGIME_NAMES)[arr]
    return str(names) if names.ndim == 0 else names
