"""The likelihood of a fit's noise model, the information criteria, and model comparison.

With Gaussian noise of unknown scale (`noise="abs"`: a common sigma), the maximised
log-likelihood is `-n/2 (1 + log 2 pi + log(RSS / n))`; with relative noise (`"rel"`, sigma_i =
c max(|m_i|, floor)) the same formula holds for the residuals the fit minimises, which are
scaled by the geometric mean of the floored model (`_model.weighted`), so that the
`-sum log|m_i|` term of the likelihood is in them; with the data's `sigma` column (`"given"`),
`-1/2 (sum r_i^2 + sum log(2 pi sigma_i^2))`. AIC = 2k - 2 log L, AICc = AIC + 2k(k+1)/(n-k-1),
BIC = k log n - 2 log L, with k counting every fitted quantity, the noise scale included
(`docs/inference.md`, "Likelihood, profiles, comparison").
"""

from __future__ import annotations

import math

import numpy as np

#: The 95% quantile of chi^2 with one degree of freedom: a profile's interval is where the
#: likelihood ratio stays below it.
CHI2_95 = 3.841458820694124


def log_likelihood(r, noise: str, w=None) -> float:
    """The maximised log-likelihood of the residuals `r` the fit minimises (flat), under the
    noise model `noise` ("abs", "rel": scale estimated; "given": `w` = 1 / sigma)."""
    r = np.asarray(r, dtype=np.float64).reshape(-1)
    n = r.size
    rss = float(np.sum(r**2))
    if noise == "given":
        w = np.asarray(w, dtype=np.float64).reshape(-1)
        return -0.5 * (rss + float(np.sum(np.log(2 * math.pi / w**2))))
    if not rss > 0:
        return math.inf
    return -0.5 * n * (1.0 + math.log(2 * math.pi) + math.log(rss / n))


def n_estimated(n_params: int, noise: str) -> int:
    """k of the criteria: the fitted parameters, and the noise scale where it is estimated."""
    return int(n_params) + (noise != "given")


def criteria(ll: float, k: int, n: int) -> dict:
    """AIC, AICc (None where n <= k + 1) and BIC of a maximised log-likelihood `ll` with `k`
    estimated quantities and `n` observations."""
    aic = 2 * k - 2 * ll
    aicc = aic + 2 * k * (k + 1) / (n - k - 1) if n > k + 1 else None
    return dict(aic=aic, aicc=aicc, bic=k * math.log(n) - 2 * ll)


def delta_chi2(rss: float, rss_min: float, noise: str, n: int) -> float:
    """2 (log L_max - log L) of a point whose residuals' sum of squares is `rss`, against the
    optimum's `rss_min` (the noise scale re-estimated at each: `n log(rss / rss_min)`; with
    given sigmas `rss - rss_min`)."""
    if noise == "given":
        return float(rss - rss_min)
    return float(n * math.log(max(rss, 1e-300) / max(rss_min, 1e-300)))


def comparison(fits: dict, nested: tuple | None = ("constant", "ramp")) -> dict:
    """The comparison of fits of one data set (`{name: FitResult}`): each one's criteria,
    the preferred model (the smallest AICc, else AIC, among those that converged; among all
    where none did), and for the nested pair `nested` (small, big) a likelihood-ratio test.

    The constant tension is the ramp with lambda_0 = lambda_1 (or t_on -> -inf): the nesting is
    at the boundary of the ramp's parameters, where t_on and t_ramp are not identified, so the
    chi^2 reference distribution of the statistic is approximate (conservative at a boundary).
    """
    from scipy.stats import chi2

    models = {}
    for name, f in fits.items():
        models[name] = dict(
            aic=f.aic, aicc=f.aicc, bic=f.bic, log_likelihood=f.log_likelihood,
            n_params=f.n_estimated, estimates={k: float(v) for k, v in f.estimates.items()},
            status=f.status, converged=bool(f.converged),
        )  # fmt: skip
    pool = [n for n in fits if fits[n].converged] or list(fits)

    def key(n):
        m = models[n]
        return m["aicc"] if m["aicc"] is not None else m["aic"]

    preferred = min(pool, key=key)
    out = dict(models=models, preferred=preferred, lr_test=None, criterion="aicc")
    best = key(preferred)
    for n in models:
        models[n]["delta_aicc"] = key(n) - best
    if nested and all(n in fits for n in nested):
        small, big = (fits[n] for n in nested)
        stat = max(2.0 * (big.log_likelihood - small.log_likelihood), 0.0)
        dof = big.n_estimated - small.n_estimated
        p = float(chi2.sf(stat, dof)) if dof > 0 else None
        out["lr_test"] = dict(
            models=list(nested), statistic=stat, dof=dof, p_value=p,
            note="constant = ramp at a boundary of its parameters (lambda_0 = lambda_1 or "
                 "t_on -> -inf): the chi^2 reference is approximate",
        )  # fmt: skip
    return out
