"""The numbers of the regime diagram (the paper's Fig. 3): the classified grid and its curves.

The figures that draw them are in `vmjax.analysis` (`plot_meanfield_regimes`): the theory
stands alone and computes, the analysis draws.
"""

from typing import Any

import jax.numpy as jnp
import numpy as np

from .._domains import ArgumentError
from ._meanfield import p0_crit
from ._model import Model, takes_model
from ._regimes import regime
from ._thresholds import (
    lambda_bif,
    lambda_bif_leading_order,
    lambda_bif_printed_eq11_v,
    lambda_clo,
    p0_bif,
    p0_bif_first_order,
    p0_star,
)


def check_range(name: str, lo: Any, hi: Any) -> tuple[float, float]:
    """`(lo, hi)` as floats, finite and increasing. **Raises:** `vmjax.ArgumentError`."""
    try:
        lo, hi = float(lo), float(hi)
    except (TypeError, ValueError):
        raise ArgumentError(name, (lo, hi), "must be two finite numbers, increasing") from None
    if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
        raise ArgumentError(name, (lo, hi), "must be two finite numbers, increasing")
    return lo, hi


def check_resolution(resolution: Any) -> int:
    """`resolution`, an int >= 2. **Raises:** `vmjax.ArgumentError`."""
    if isinstance(resolution, bool) or not (isinstance(resolution, int) and resolution >= 2):
        raise ArgumentError("resolution", resolution, "must be an int >= 2")
    return resolution


@takes_model()
def regime_diagram_data(
    p0_range: tuple[float, float] = (3.0, 4.0),
    lambda_range: tuple[float, float] = (0.0, 2.0),
    *,
    resolution: int = 201,
    model: Model,
) -> dict[str, Any]:
    r"""The data of the regime diagram: the classified grid and the boundary curves (Fig. 3).

    The grid is classified by [`vmjax.theory.regime`][] over a `jnp.meshgrid` (the
    classifier is vectorised over the grid); the curves are
    [`vmjax.theory.lambda_clo`][] (Eq. 10), [`vmjax.theory.lambda_bif`][] (exact) and
    [`vmjax.theory.lambda_bif_leading_order`][] (corrected Eq. 11) on the same $p_0$ axis.
    `vmjax.analysis.plot_meanfield_regimes` draws them.

    **Arguments:**

    - `p0_range`: `(min, max)` of $p_0$.
    - `lambda_range`: `(min, max)` of $\lambda_W$.
    - `resolution`: grid points along each axis.
    MODEL_ARGS

    **Returns:**

    A dict of numpy arrays: `p0` (P,), `lambda_w` (L,), `regime` (L, P) codes, `lambda_clo`,
    `lambda_bif`, `lambda_bif_leading_order`, `lambda_bif_printed_eq11` (P,) (NaN where no
    bifurcation), and the scalars `p0_crit`, `p0_bif`, `p0_bif_first_order`, `p0_star`.

    **Raises:**

    - `vmjax.ArgumentError`: for a bad range or resolution.
    MODEL_RAISES
    """
    p0_range = check_range("p0_range", *p0_range)
    lambda_range = check_range("lambda_range", *lambda_range)
    resolution = check_resolution(resolution)
    params = model.kwargs()
    p0 = jnp.linspace(*p0_range, resolution)
    lam = jnp.linspace(*lambda_range, resolution)
    p0_grid, lam_grid = jnp.meshgrid(p0, lam)
    return dict(
        p0=np.asarray(p0),
        lambda_w=np.asarray(lam),
        regime=np.asarray(regime(p0_grid, lam_grid, **params)),
        lambda_clo=np.asarray(lambda_clo(p0, **params)),
        lambda_bif=np.asarray(lambda_bif(p0, **params)),
        lambda_bif_leading_order=np.asarray(lambda_bif_leading_order(p0, **params)),
        lambda_bif_printed_eq11=np.asarray(lambda_bif_printed_eq11_v(p0, *model.astuple())),
        p0_crit=float(p0_crit(model.rho)),
        p0_bif=float(p0_bif(**params)),
        p0_bif_first_order=float(p0_bif_first_order(**params)),
        p0_star=float(p0_star(**params)),
    )
