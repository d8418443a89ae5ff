r"""Fits of the paper's Fig. 6: the threshold line and the closure-time power law.

- $\lambda_\mathrm{clo} = A (B - p_0)$, linear in $(AB, -A)$: weighted least squares, exact,
  with the covariance carried to $(A, B)$ by the delta method.
- $t_\mathrm{closure} = C (\lambda_W - \lambda_\mathrm{clo})^{-D}$, fitted on $\log t$: linear
  for a fixed $\lambda_\mathrm{clo}$; with $\lambda_\mathrm{clo}$ free, Levenberg-Marquardt from
  optimistix, with standard errors from the Jacobian.

The linear algebra is numpy (float64 whatever JAX's settings); only the nonlinear solve is JAX.
"""

from typing import Any

import equinox as eqx
import numpy as np

from .._domains import ArgumentError, DataError, InputError

_NO_VALUE = ArgumentError.NO_VALUE

# A fitted slope whose change across the points' p0 range is below this fraction of the
# thresholds' size is round-off of a flat line (equal thresholds give ~1e-16, not exactly 0).
_FLAT_RTOL = 1e-12


def _vector(name: str, x: Any) -> np.ndarray:
    if x is None or isinstance(x, (str, bytes)):
        raise ArgumentError(name, _NO_VALUE, f"must be an array of numbers, got {x!r}")
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError):
        raise ArgumentError(name, _NO_VALUE, f"must be an array of numbers, got {x!r}") from None
    if arr.ndim != 1:
        raise ArgumentError(name, _NO_VALUE, f"must be 1-D, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr))[:10].tolist()
        raise ArgumentError(
            name, _NO_VALUE, f"holds NaN or inf (at indices {bad}); drop those points first"
        )
    return arr


def _same_length(**arrays: np.ndarray) -> int:
    lengths = {name: a.shape[0] for name, a in arrays.items()}
    if len(set(lengths.values())) != 1:
        raise ArgumentError(
            ", ".join(lengths), _NO_VALUE, f"the arrays must have equal lengths, got {lengths}"
        )
    return next(iter(lengths.values()))


def _inv_psd(m: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric positive semi-definite matrix; NaN where singular."""
    try:
        inv = np.linalg.inv(m)
    except np.linalg.LinAlgError:
        return np.full_like(m, np.nan)
    return 0.5 * (inv + inv.T)


# ----------------------------------------------------------------------------------------------
# The threshold line.
# ----------------------------------------------------------------------------------------------


class ThresholdFit(eqx.Module):
    r"""The fitted threshold line $\lambda_\mathrm{clo} = A (B - p_0)$.

    Calling it evaluates the line: `fit(p0)`. `band(p0)` gives the confidence band.

    **Fields:**

    - `A`, `B`: the slope magnitude and the $p_0$ at which the line crosses zero (NaN for a
        flat line, `A = 0`: see `fit_threshold_line`'s `allow_flat`).
    - `A_stderr`, `B_stderr`: their standard errors (delta method for `B`).
    - `cov`: the 2x2 covariance of $(A, B)$.
    - `intercept`, `slope`, `cov_linear`: the exact linear fit $\lambda = a + b p_0$, with
        $a = AB$, $b = -A$, and the covariance of $(a, b)$.
    - `chi2`: $\sum w_i r_i^2$ ($w_i = 1/\sigma_i^2$, or 1 without `sigma`).
    - `dof`: degrees of freedom, $n - 2$ (0 for a line through two points).
    - `n_points`: the number of points fitted.
    - `absolute_sigma`: whether the covariance takes `sigma` as absolute errors (otherwise it
        is scaled by $\chi^2/\mathrm{dof}$).

    **Properties:** `chi2_per_dof`, $\chi^2/\mathrm{dof}$; NaN (undefined, not 0) when
    `dof` is 0.
    """

    A: float
    B: float
    A_stderr: float
    B_stderr: float
    cov: np.ndarray
    intercept: float
    slope: float
    cov_linear: np.ndarray
    chi2: float
    dof: int
    n_points: int
    absolute_sigma: bool

    @property
    def chi2_per_dof(self) -> float:
        r"""$\chi^2/\mathrm{dof}$, or NaN when `dof` is 0: a line through two points fits them
        exactly, so there is no scatter to judge it by (its errors come from `sigma` alone)."""
        return self.chi2 / self.dof if self.dof > 0 else float("nan")

    def __call__(self, p0: Any) -> np.ndarray:
        """$A (B - p_0)$ at `p0` (any shape), as a numpy array."""
        p0 = np.asarray(p0, dtype=np.float64)
        return self.intercept + self.slope * p0

    def stderr(self, p0: Any) -> np.ndarray:
        r"""The standard error of the line at `p0`: $\sqrt{(1, p_0)\,\Sigma_{ab}\,(1, p_0)^T}$.

        Exact, since the line is linear in $(a, b)$.
        """
        p0 = np.asarray(p0, dtype=np.float64)
        c = self.cov_linear
        var = c[0, 0] + 2.0 * c[0, 1] * p0 + c[1, 1] * p0**2
        return np.sqrt(np.maximum(var, 0.0))

    def band(self, p0: Any, n_sigma: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
        """The band `(lower, upper)` = line -/+ `n_sigma` standard errors at `p0`."""
        mid, err = self(p0), self.stderr(p0)
        return mid - n_sigma * err, mid + n_sigma * err


def fit_threshold_line(
    p0: Any,
    lambda_clo: Any,
    sigma: Any = None,
    *,
    absolute_sigma: bool = True,
    allow_flat: bool = False,
) -> ThresholdFit:
    r"""Fit the closure threshold line $\lambda_\mathrm{clo} = A (B - p_0)$ (the paper's Fig. 6a).

    The model is linear in $(a, b) = (AB, -A)$, $\lambda = a + b p_0$, so weighted least
    squares solves it exactly (on $p_0$ centred at its weighted mean, for conditioning):
    minimise $\chi^2 = \sum_i (\lambda_i - a - b p_{0,i})^2/\sigma_i^2$. The covariance of
    $(a, b)$ is $(X^T W X)^{-1}$, times $\chi^2/\mathrm{dof}$ unless `absolute_sigma`; it is
    carried to $A = -b$, $B = -a/b$ by the delta method,
    $\Sigma_{AB} = J \Sigma_{ab} J^T$ with $J = \begin{pmatrix}0 & -1\\ -1/b & a/b^2\end{pmatrix}$.

    The bracket half-widths of [`vmjax.analysis.closure_thresholds`][] are not Gaussian errors
    (a threshold is roughly uniform in its bracket, standard deviation half-width$/\sqrt3$), so
    with them as `sigma` expect $\chi^2/\mathrm{dof} \approx 1/3$ and standard errors on the
    conservative side. Two points with `sigma` are enough: the line passes through both,
    `dof` is 0, `chi2_per_dof` is NaN and the errors come from `sigma` alone.

    **A flat line.** When the thresholds are the same at every $p_0$ (e.g. every bracket is the
    same pair of grid values of $\lambda_W$), the slope is zero up to round-off: the threshold
    does not depend on $p_0$ over the points, $A = 0$ and $B = -a/b$, where the line crosses
    zero, is undefined (a round-off slope would put it at $\pm 10^{15}$). That is refused unless
    `allow_flat=True`, which returns the flat line: `A = 0`, `B` and `B_stderr` NaN, the line and
    its band at the weighted mean threshold.

    **Arguments:**

    - `p0`: the $p_0$ of the points, shape `(n,)`.
    - `lambda_clo`: the thresholds, shape `(n,)`.
    - `sigma`: their standard errors, shape `(n,)`, positive; `None` for an unweighted fit
        whose covariance is scaled by the residual variance.
    - `absolute_sigma`: with `sigma`, take it as absolute (default) rather than relative errors.
    - `allow_flat`: return a flat line (`B` NaN) instead of raising.

    **Returns:**

    A [`vmjax.analysis.ThresholdFit`][].

    **Raises:**

    - `vmjax.ArgumentError`: for arrays that are not 1-D, of unequal length, with NaN or inf,
        or a non-positive `sigma`.
    - `vmjax.DataError`: for fewer than 2 points (3 without `sigma` or with
        `absolute_sigma=False`, which need one degree of freedom for the scatter), all points
        at one $p_0$, or (without `allow_flat`) thresholds that do not depend on $p_0$.
    """
    p0 = _vector("p0", p0)
    lam = _vector("lambda_clo", lambda_clo)
    n = _same_length(p0=p0, lambda_clo=lam)
    if sigma is None:
        w = np.ones(n)
        if n < 3:
            raise DataError(
                f"an unweighted threshold fit needs at least 3 points (got {n}): with 2 the line "
                "passes through both and there is no scatter to estimate errors from; pass "
                "`sigma`"
            )
        absolute = False
    else:
        sig = _vector("sigma", sigma)
        _same_length(p0=p0, sigma=sig)
        if np.any(sig <= 0):
            raise ArgumentError("sigma", _NO_VALUE, "must be positive everywhere")
        w = sig**-2
        absolute = bool(absolute_sigma)
        if not absolute and n < 3:
            raise DataError(
                f"relative errors (`absolute_sigma=False`) need at least 3 points (got {n}): "
                "the covariance is scaled by chi^2/dof, undefined with no degree of freedom"
            )
    if n < 2:
        raise DataError(f"a threshold line needs at least 2 points, got {n}")
    if np.ptp(p0) == 0:
        raise DataError(f"all points share one p0 ({p0[0]!r}); a line needs at least two p0")

    p_bar = float(np.sum(w * p0) / np.sum(w))
    x = p0 - p_bar
    # Centred normal equations: diagonal, so the solve is exact and well conditioned.
    s_w, s_xx = float(np.sum(w)), float(np.sum(w * x * x))
    alpha = float(np.sum(w * lam) / s_w)
    slope = float(np.sum(w * x * lam) / s_xx)
    flat = abs(slope) * float(np.ptp(p0)) <= _FLAT_RTOL * float(np.max(np.abs(lam)))
    if flat:
        if not allow_flat:
            raise DataError(
                f"the closure threshold does not depend on p0 over the points (lambda_clo = "
                f"{alpha:.4g} at each of the {n} points, p0 {p0.min():g} to {p0.max():g}): the "
                "line lambda_clo = A (B - p0) is flat (A = 0) and its B, where it crosses zero, "
                "is undefined; a finer lambda_W grid or a wider p0 range resolves a slope"
            )
        slope = 0.0
    resid = lam - alpha - slope * x
    chi2 = float(np.sum(w * resid**2))
    dof = n - 2
    cov_centred = np.diag([1.0 / s_w, 1.0 / s_xx])
    if not absolute:
        cov_centred = cov_centred * (chi2 / dof)
    # (a, b) = T (alpha, b) with a = alpha - b p_bar.
    t = np.array([[1.0, -p_bar], [0.0, 1.0]])
    cov_ab = t @ cov_centred @ t.T
    a, b = alpha - slope * p_bar, slope
    if flat:  # B undefined: its row and column of the covariance are NaN
        cov = np.array([[cov_ab[1, 1], np.nan], [np.nan, np.nan]])
    else:
        jac = np.array([[0.0, -1.0], [-1.0 / b, a / b**2]])
        cov = jac @ cov_ab @ jac.T
    return ThresholdFit(
        A=-b + 0.0,  # + 0.0: a flat line's A is 0, not -0
        B=float("nan") if flat else -a / b,
        A_stderr=float(np.sqrt(cov[0, 0])),
        B_stderr=float(np.sqrt(cov[1, 1])),
        cov=cov,
        intercept=a,
        slope=b,
        cov_linear=cov_ab,
        chi2=chi2,
        dof=dof,
        n_points=n,
        absolute_sigma=absolute,
    )


# ----------------------------------------------------------------------------------------------
# Closure times.
# ----------------------------------------------------------------------------------------------


class ClosureTimeFit(eqx.Module):
    r"""The fitted closure-time law $t = C (\lambda_W - \lambda_\mathrm{clo})^{-D}$.

    Calling it evaluates the law at $\lambda_W$: `fit(lambda_w)`; `band(lambda_w)` gives the
    band. `at_excess(delta)` and `band_excess(delta)` take $\delta = \lambda_W -
    \lambda_\mathrm{clo}$ instead (conditional on $\lambda_\mathrm{clo}$): use them when the
    fit pooled several $p_0$, each with its own fixed threshold (then `lambda_clo` is NaN).

    **Fields:**

    - `C`, `D`, `lambda_clo`: the parameters (times in units of $\tau_\mu$).
    - `C_stderr`, `D_stderr`, `lambda_clo_stderr`: standard errors (0 for a fixed
        $\lambda_\mathrm{clo}$; NaN for a per-point one).
    - `cov`: the 3x3 covariance of $(C, D, \lambda_\mathrm{clo})$ (delta method for $C$).
    - `cov_log`: the 3x3 covariance of $(\log C, D, \lambda_\mathrm{clo})$, which the bands use.
    - `s2`: the residual variance of $\log t$, $\sum r_i^2 / \mathrm{dof}$.
    - `dof`: degrees of freedom, $n - 2$ (fixed threshold) or $n - 3$ (free).
    - `n_points`: the number of points fitted.
    - `lambda_clo_free`: whether $\lambda_\mathrm{clo}$ was fitted.
    - `converged`: whether the nonlinear solve converged (always true for a fixed threshold).
    - `message`: the solver's result, "successful" or what went wrong.
    """

    C: float
    D: float
    lambda_clo: float
    C_stderr: float
    D_stderr: float
    lambda_clo_stderr: float
    cov: np.ndarray
    cov_log: np.ndarray
    s2: float
    dof: int
    n_points: int
    lambda_clo_free: bool
    converged: bool
    message: str

    def _scalar_threshold(self) -> float:
        if not np.isfinite(self.lambda_clo):
            raise InputError(
                "this fit pooled points with their own fixed thresholds (`lambda_clo` was an "
                "array), so it has no single threshold: use `at_excess` / `band_excess` with "
                "delta = lambda_W - lambda_clo"
            )
        return self.lambda_clo

    def __call__(self, lambda_w: Any) -> np.ndarray:
        r"""$C (\lambda_W - \lambda_\mathrm{clo})^{-D}$; NaN at or below the threshold."""
        return self.at_excess(np.asarray(lambda_w, dtype=np.float64) - self._scalar_threshold())

    def at_excess(self, delta: Any) -> np.ndarray:
        r"""$C \delta^{-D}$ at $\delta = \lambda_W - \lambda_\mathrm{clo}$, NaN if not positive."""
        delta = np.asarray(delta, dtype=np.float64)
        pos = delta > 0
        safe = np.where(pos, delta, 1.0)
        return np.where(pos, self.C * safe ** (-self.D), np.nan)

    def band(self, lambda_w: Any, n_sigma: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
        r"""The band `(lower, upper)` of $t$ at `lambda_w`, `n_sigma` standard errors wide.

        By the delta method in log space: $\log t = \log C - D \log\delta$ with gradient
        $g = (1, -\log\delta, D/\delta)$ in $(\log C, D, \lambda_\mathrm{clo})$, so
        $\mathrm{var}\log t = g^T \Sigma g$ and the band is $\exp(\log t \mp n\sigma)$. It widens
        towards the threshold, where the uncertainty of $\lambda_\mathrm{clo}$ dominates. NaN
        where $\lambda_W \leq \lambda_\mathrm{clo}$.
        """
        delta = np.asarray(lambda_w, dtype=np.float64) - self._scalar_threshold()
        return self._band(delta, n_sigma, with_threshold=True)

    def band_excess(self, delta: Any, n_sigma: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
        r"""The band of $t$ at $\delta = \lambda_W - \lambda_\mathrm{clo}$, the threshold given.

        As `band`, without the threshold's own uncertainty (gradient $(1, -\log\delta, 0)$).
        """
        return self._band(np.asarray(delta, dtype=np.float64), n_sigma, with_threshold=False)

    def _band(self, delta, n_sigma, with_threshold):
        pos = delta > 0
        safe = np.where(pos, delta, 1.0)
        g = np.stack(
            [np.ones_like(safe), -np.log(safe), (self.D / safe) * float(with_threshold)], axis=-1
        )
        cov = np.nan_to_num(self.cov_log)  # a per-point threshold carries NaN: no contribution
        var = np.einsum("...i,ij,...j->...", g, cov, g)
        mid = np.log(self.C) - self.D * np.log(safe)
        half = n_sigma * np.sqrt(np.maximum(var, 0.0))
        lower = np.where(pos, np.exp(mid - half), np.nan)
        upper = np.where(pos, np.exp(mid + half), np.nan)
        return lower, upper


def _linear_log_fit(delta: np.ndarray, log_t: np.ndarray) -> tuple[float, float, np.ndarray, float]:
    """OLS of log t = log C - D log delta: (log C, D, cov of (log C, D), RSS)."""
    x = np.log(delta)
    design = np.stack([np.ones_like(x), -x], axis=1)
    coef, *_ = np.linalg.lstsq(design, log_t, rcond=None)
    resid = log_t - design @ coef
    return float(coef[0]), float(coef[1]), _inv_psd(design.T @ design), float(resid @ resid)


def fit_closure_times(
    lambda_w: Any,
    closure_time: Any,
    lambda_clo: Any = None,
    *,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    max_steps: int = 256,
    throw: bool = True,
) -> ClosureTimeFit:
    r"""Fit closure times with $t = C (\lambda_W - \lambda_\mathrm{clo})^{-D}$ (Fig. 6b).

    The fit is of $\log t$, so the noise is taken as multiplicative (a closure time near the
    threshold is as uncertain in relative terms as one far above it), with residual variance
    $s^2 = \sum r_i^2/\mathrm{dof}$ estimated from the scatter.

    - **Fixed threshold** (`lambda_clo` given): $\log t = \log C - D \log(\lambda_W -
      \lambda_\mathrm{clo})$ is linear; ordinary least squares, covariance $s^2 (X^T X)^{-1}$.
      `lambda_clo` may be one number or one per point: the latter pools several $p_0$, each
      point with its own threshold (e.g. `threshold_fit(p0)` for each run), in one law in
      $\delta = \lambda_W - \lambda_\mathrm{clo}(p_0)$.
    - **Free threshold** (`lambda_clo=None`): $(\log C, D, \lambda_\mathrm{clo})$ jointly, by
      `optimistix.least_squares` with `LevenbergMarquardt` on the residuals of $\log t$. The
      threshold is parametrised as $\lambda_\mathrm{clo} = \lambda_{\min} - s e^{u}$ ($s$ the
      spread of $\lambda_W$) so that every iterate stays below the smallest closing
      $\lambda_W$, where the law is defined. The start is the linear fit at the best of a
      log-spaced scan of $\lambda_\mathrm{clo}$ from just below $\lambda_{\min}$ (at
      $10^{-4} s$) down to $10 s$ below it. Standard errors from the Jacobian $J$ of the
      residuals in $(\log C, D, \lambda_\mathrm{clo})$ at the optimum: $s^2 (J^T J)^{-1}$.
      The threshold is only weakly identified unless some points lie close to it.

    $C$'s standard error and covariance come from those of $\log C$ by the delta method.

    **Arguments:**

    - `lambda_w`: $\lambda_W$ of the closed runs, shape `(n,)`.
    - `closure_time`: their closure times (units of $\tau_\mu$), positive, shape `(n,)`.
    - `lambda_clo`: the fixed threshold, a number or shape `(n,)`; `None` to fit it.
    - `rtol`, `atol`, `max_steps`: of the Levenberg-Marquardt solve (free threshold only).
    - `throw`: if the solve does not converge, raise (default) or return the result with
        `converged = False` and its `message`.

    **Returns:**

    A [`vmjax.analysis.ClosureTimeFit`][].

    **Raises:**

    - `vmjax.ArgumentError`: for arrays that are not 1-D, of unequal length, with NaN or inf
        (select the closed runs first), or non-positive closure times.
    - `vmjax.DataError`: for any $\lambda_W \leq \lambda_\mathrm{clo}$ with a fixed
        threshold, fewer than 3 points (4 with a free threshold), or fewer than 2 (3) distinct
        $\lambda_W$.
    - `RuntimeError`: with `throw=True`, if the nonlinear solve did not converge.
    """
    lam = _vector("lambda_w", lambda_w)
    t = _vector("closure_time", closure_time)
    n = _same_length(lambda_w=lam, closure_time=t)
    if np.any(t <= 0):
        raise ArgumentError(
            "closure_time", _NO_VALUE, "must be positive everywhere (times in units of tau_mu)"
        )
    log_t = np.log(t)

    if lambda_clo is not None:
        lc = np.asarray(lambda_clo, dtype=np.float64)
        if lc.ndim == 0:
            lc_points = np.full(n, float(lc))
        else:
            lc_points = _vector("lambda_clo", lc)
            _same_length(lambda_w=lam, lambda_clo=lc_points)
        if not np.all(np.isfinite(lc_points)):
            raise ArgumentError("lambda_clo", _NO_VALUE, "must be finite")
        delta = lam - lc_points
        if np.any(delta <= 0):
            bad = np.flatnonzero(delta <= 0)[:10].tolist()
            raise DataError(
                f"every lambda_W must exceed lambda_clo for t = C (lambda_W - lambda_clo)^-D; "
                f"points {bad} do not (drop them, or fit lambda_clo with `lambda_clo=None`)"
            )
        if n < 3:
            raise DataError(f"a closure-time fit with fixed lambda_clo needs >= 3 points, got {n}")
        if np.unique(np.round(delta, 12)).size < 2:
            raise DataError("the points must have at least 2 distinct lambda_W - lambda_clo")
        log_c, d, cov2, rss = _linear_log_fit(delta, log_t)
        dof = n - 2
        s2 = rss / dof
        cov_log = np.zeros((3, 3))
        cov_log[:2, :2] = s2 * cov2
        per_point = lc.ndim != 0
        if per_point:
            cov_log[2, 2] = np.nan
        return _closure_result(
            log_c,
            d,
            np.nan if per_point else float(lc),
            cov_log,
            s2,
            dof,
            n,
            free=False,
            converged=True,
            message="successful",
        )

    if n < 4:
        raise DataError(f"a closure-time fit with free lambda_clo needs >= 4 points, got {n}")
    if np.unique(np.round(lam, 12)).size < 3:
        raise DataError("a free lambda_clo needs at least 3 distinct lambda_W")
    return _fit_free(lam, log_t, rtol=rtol, atol=atol, max_steps=max_steps, throw=throw)


def _closure_result(log_c, d, lc, cov_log, s2, dof, n, *, free, converged, message):
    c = float(np.exp(log_c))
    # Delta method: d C / d log C = C.
    scale = np.diag([c, 1.0, 1.0])
    cov = scale @ np.nan_to_num(cov_log, nan=0.0) @ scale
    if not np.isfinite(cov_log[2, 2]):
        cov[2, :] = cov[:, 2] = np.nan
    return ClosureTimeFit(
        C=c,
        D=float(d),
        lambda_clo=float(lc),
        C_stderr=float(np.sqrt(cov[0, 0])),
        D_stderr=float(np.sqrt(cov[1, 1])),
        lambda_clo_stderr=float(np.sqrt(cov[2, 2])) if np.isfinite(cov[2, 2]) else np.nan,
        cov=cov,
        cov_log=cov_log,
        s2=float(s2),
        dof=int(dof),
        n_points=int(n),
        lambda_clo_free=free,
        converged=bool(converged),
        message=str(message),
    )


def _fit_free(lam, log_t, *, rtol, atol, max_steps, throw):
    import jax.numpy as jnp
    import optimistix as optx

    lam_min = float(lam.min())
    spread = float(np.ptp(lam))
    # A profile scan for the start: the law is linear in (log C, D) at fixed lambda_clo.
    gaps = spread * np.logspace(-4, 1, 51)
    rss = [_linear_log_fit(lam - (lam_min - g), log_t)[3] for g in gaps]
    gap0 = gaps[int(np.argmin(rss))]
    log_c0, d0, _, _ = _linear_log_fit(lam - (lam_min - gap0), log_t)

    def residuals(y, args):
        lam_, log_t_ = args
        log_c, d, u = y[0], y[1], y[2]
        lc = lam_min - spread * jnp.exp(u)
        return log_c - d * jnp.log(lam_ - lc) - log_t_

    y0 = jnp.array([log_c0, d0, np.log(gap0 / spread)], dtype=jnp.float64)
    args = (jnp.asarray(lam, dtype=jnp.float64), jnp.asarray(log_t, dtype=jnp.float64))
    sol = optx.least_squares(
        residuals,
        optx.LevenbergMarquardt(rtol=rtol, atol=atol),
        y0,
        args,
        max_steps=max_steps,
        throw=False,
    )
    converged = bool(sol.result == optx.RESULTS.successful)
    message = "successful" if converged else optx.RESULTS[sol.result]
    if throw and not converged:
        raise RuntimeError(
            f"the closure-time fit with free lambda_clo did not converge ({message}); raise "
            "`max_steps`, fix lambda_clo (e.g. from the threshold fit), or pass `throw=False`"
        )
    y = np.asarray(sol.value, dtype=np.float64)
    log_c, d = float(y[0]), float(y[1])
    lc = lam_min - spread * float(np.exp(y[2]))
    delta = lam - lc
    resid = log_c - d * np.log(delta) - log_t
    dof = lam.size - 3
    s2 = float(resid @ resid) / dof
    # Jacobian of the residuals in the natural parameters (log C, D, lambda_clo).
    jac = np.stack([np.ones_like(delta), -np.log(delta), d / delta], axis=1)
    cov_log = s2 * _inv_psd(jac.T @ jac)
    return _closure_result(
        log_c, d, lc, cov_log, s2, dof, lam.size, free=True, converged=converged, message=message
    )
