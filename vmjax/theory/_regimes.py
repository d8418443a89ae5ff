"""The healing regimes I, II, IIIa, IIIb of the mean field (Sec. 2B; `docs/model.md` section 5)."""

import functools
from typing import Any

import equinox as eqx
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Int

from .._domains import ArgumentError
from . import _validate as v
from ._closure import check_solver, profile_settled
from ._flow import Flow, settle
from ._meanfield import free_energy_derivative_core
from ._model import Model, takes_model
from ._thresholds import lambda_bif_and_inflection_core

#: The regime names, indexed by the integer codes [`vmjax.theory.regime`][] returns.
REGIME_NAMES: tuple[str, ...] = ("I", "II", "IIIa", "IIIb")
REGIME_I, REGIME_II, REGIME_IIIA, REGIME_IIIB = 0, 1, 2, 3


def _two_minima(lam, lam_bif):
    # For p0 < p0_bif, dF/dp_W - lambda_W falls from 0 to -lambda_bif at the inflection p_m and
    # then rises without bound, so F has two minima (one at p_W < 0, one at p_W > p_m) and a
    # maximum between them iff |lambda_W| < lambda_bif; otherwise a single minimum.
    return jnp.abs(lam) < jnp.where(jnp.isnan(lam_bif), -jnp.inf, lam_bif)


def _code(slope, lam, u_start, lam_bif, u_m):
    """The regime of the flow from a start of area u_start where dF/dp_W = slope."""
    # u_m < u_start iff p_m < p_start: the start lies beyond the positive minimum, not before
    # the maximum (NaN compares False, but then there are not two minima either).
    beyond_minimum = u_m < u_start
    code = jnp.where(
        slope <= 0,
        REGIME_I,  # dF/dp_W < 0 at the start: the wound opens to the minimum above it.
        jnp.where(
            lam < 0,
            REGIME_II,  # dF/dp_W(0) < 0: p_W = 0 repels, the positive minimum is below the start.
            jnp.where(
                ~_two_minima(lam, lam_bif),
                REGIME_IIIA,  # the single minimum is at p_W <= 0.
                jnp.where(beyond_minimum, REGIME_II, REGIME_IIIB),
            ),
        ),
    )
    return code.astype(jnp.int32)


def _regime(p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w):
    p_init = jnp.sqrt(n_wound / rho_w)
    slope = free_energy_derivative_core(p_init, p0, lambda_w, gamma, n_cells, n_wound, rho, rho_w)
    lam_bif, u_m = lambda_bif_and_inflection_core(p0, gamma, n_cells, n_wound, rho, rho_w)
    return _code(slope, lambda_w, n_wound, lam_bif, u_m)


_regime_v = eqx.filter_jit(jnp.vectorize(_regime))


@functools.cache
def _regime_profile_v(rtol: float, atol: float, max_steps: int):
    def one(p0, profile, phi_w, tau_s, *model):
        flow = Flow(p0, profile, phi_w, Model(*model))
        _, p_s, closed, gone, ok = settle(flow, tau_s, flow.p_init(), rtol, atol, max_steps)
        lam_s = flow.lam(tau_s)
        slope = free_energy_derivative_core(p_s, p0, lam_s, *model)
        lam_bif, u_m = lambda_bif_and_inflection_core(p0, *model)
        code = _code(slope, lam_s, flow.model.rho_w * p_s**2, lam_bif, u_m)
        closing = jnp.where(_two_minima(lam_s, lam_bif), REGIME_IIIB, REGIME_IIIA)
        code = jnp.where(gone, REGIME_I, jnp.where(closed, closing, code))
        return code.astype(jnp.int32), ok

    return eqx.filter_jit(jnp.vectorize(one, excluded={1}))


@takes_model()
def regime(
    p0: ArrayLike,
    lambda_w: Any,
    *,
    phi_w: ArrayLike = 1.0,
    t_settled: ArrayLike | None = None,
    model: Model,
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

    **A profile** $\lambda_W(t)$ is not judged while its tension is still changing: the ODE is
    integrated to the profile's settled time $t_s$, and the regime is that of the flow from
    there, the rules above with $p_W(t_s)$ for $p_W(0)$ and $\lambda_W(t_s)$ for $\lambda_W$. A
    wound that closed before $t_s$ is IIIa or IIIb (by the minima of $F$ at
    $\lambda_W(t_s)$); one whose tissue tore before $t_s$ (95% of it wound) is I. So
    [`vmjax.theory.closure_time`][] is finite where the regime is IIIa or IIIb with a positive
    tension (`docs/theory.md`, "A tension that builds up").

    **Arguments:**

    - `p0`: the target shape index $p_0 > 0$.
    - `lambda_w`: the wound tension $\lambda_W$ (see
        [`vmjax.theory.lambda_w_from_purse_string`][] for the purse-string parametrisation),
        or a profile (a callable of the time, as for [`vmjax.theory.closure_time`][]).
    MODEL_ARGS
    - `phi_w`, `t_settled`: with a profile only, as for [`vmjax.theory.closure_time`][].

    All broadcast together (a profile is not broadcast); to classify a grid, pass two
    arrays of the grid's shape (as `jnp.meshgrid` makes), or `jax.vmap` it.

    **Returns:**

    An `int32` array of codes, indices into [`vmjax.theory.REGIME_NAMES`][]
    (`("I", "II", "IIIa", "IIIb")`). Not differentiable (it is piecewise constant).

    **Raises:**

    MODEL_RAISES
    - `vmjax.ArgumentError` also for a non-finite `lambda_w`, and for a profile as for
        [`vmjax.theory.closure_time`][].
    - `RuntimeError`: with a profile, if the solve to the settled time did not finish within
        `closure_time`'s default 4096 steps.
    """
    p0 = v.check_p0(p0)
    lambda_w, phi_w, tau_s = profile_settled(lambda_w, phi_w, t_settled)
    if not callable(lambda_w):
        return _regime_v(p0, lambda_w, *model.astuple())
    run = _regime_profile_v(*check_solver(1e-10, 1e-10, 4096))
    code, ok = run(p0, lambda_w, phi_w, tau_s, *model.astuple())
    return v.raise_if(
        code, ~ok, "the mean-field solve to the profile's settled time did not finish"
    )


def regime_name(code: ArrayLike) -> str | np.ndarray:
    """The name ("I", "II", "IIIa" or "IIIb") of a regime code from [`vmjax.theory.regime`][].

    **Arguments:**

    - `code`: an integer code, or an array of them (concrete, not traced).

    **Returns:**

    A `str` for a scalar code, else a numpy array of `str` of the same shape.

    **Raises:**

    - `vmjax.ArgumentError`: if a code is not 0, 1, 2 or 3.
    """
    arr = np.asarray(code)
    if not np.issubdtype(arr.dtype, np.integer) or np.any((arr < 0) | (arr > 3)):
        raise ArgumentError("code", code, "must be a regime code 0, 1, 2 or 3")
    names = np.asarray(REGIME_NAMES)[arr]
    return str(names) if names.ndim == 0 else names
