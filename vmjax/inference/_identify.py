"""What the data determine: the eigen-decomposition of `J^T J` in scaled parameters.

With `J` the Jacobian of the residuals at the optimum (natural units) and each parameter scaled
by its estimate's magnitude (so that eigenvalues compare relative changes), `F = J_s^T J_s / s^2`
is the Fisher information. An eigen-direction whose eigenvalue is below `ratio` times the
largest, or along which the standard error exceeds `se_limit` of the parameters' scale, is not
determined by the data: it is reported as a named combination (e.g. on the regular hexagonal
network, `(p0, lambda_W) ~ (1, -gamma)`: only `lambda_W + gamma p0` is seen), and the
covariance is the pseudo-inverse on the determined directions, whose combinations are
reported with their errors.
"""

from __future__ import annotations

from typing import Any

import equinox as eqx
import numpy as np


class Identifiability(eqx.Module):
    """The identifiability report of a fit (`FitResult.identifiability`).

    **Fields:**

    - `names`: the fitted parameters; `scales`: the magnitudes they were scaled by.
    - `eigenvalues`: of the Fisher information in scaled parameters, largest first;
      `eigenvectors`: `(p, p)` its unit eigenvectors (columns, scaled coordinates).
    - `undetermined`: one dict per undetermined direction: `direction` (`{name: coefficient}`
      in natural units, largest 1), `ratio` (its eigenvalue / the largest), `text`.
    - `determined`: one dict per determined direction: `combination` (`{name: coefficient}`,
      largest 1), `value`, `stderr`, `text`.
    - `covariance`: `(p, p)` in natural units, the pseudo-inverse on the determined directions.
    - `undetermined_parameter`: `(p,)` whether a parameter takes part in an undetermined
      direction (its own standard error is then meaningless).
    """

    names: tuple
    scales: np.ndarray
    eigenvalues: np.ndarray
    eigenvectors: np.ndarray
    undetermined: tuple
    determined: tuple
    covariance: np.ndarray
    undetermined_parameter: tuple

    @property
    def degenerate(self) -> bool:
        """Whether some combination of the parameters is not determined by the data."""
        return bool(self.undetermined)

    def summary(self) -> dict[str, Any]:
        """JSON-able form."""
        return {
            "eigenvalues": [float(x) for x in self.eigenvalues],
            "undetermined": [
                {"direction": d["direction"], "ratio": float(d["ratio"]), "text": d["text"]}
                for d in self.undetermined
            ],
            "determined": [
                {
                    "combination": d["combination"],
                    "value": float(d["value"]),
                    "stderr": float(d["stderr"]),
                    "text": d["text"],
                }
                for d in self.determined
            ],
        }


def _combination(coefs: dict[str, float]) -> str:
    parts = []
    for name, c in coefs.items():
        if abs(c) < 5e-4:
            continue
        mag = "" if abs(abs(c) - 1) < 5e-4 else f"{abs(c):.3g} "
        sign = ("- " if c < 0 else "+ ") if parts else ("-" if c < 0 else "")
        parts.append(f"{sign}{mag}{name}")
    return " ".join(parts)


def identifiability(
    jac: np.ndarray,
    estimates: np.ndarray,
    names: tuple,
    s2: float = 1.0,
    *,
    ratio: float = 1e-8,
    se_limit: float = 0.5,
    scales=None,
) -> Identifiability:
    """The report of a fit's Jacobian `jac` `(n, p)` at `estimates` (natural units), with the
    residual scale `s2` (1 when the data give sigma).

    **Arguments:** `scales`, the magnitude of each parameter (default: its estimate's, 1 at
    zero); a location parameter (a time offset, `t_on`) near zero wants a scale of its own
    (the data's time span), or its error would read as larger than "its scale".

    **Returns:** an `Identifiability`.
    """
    jac = np.asarray(jac, dtype=np.float64)
    est = np.asarray(estimates, dtype=np.float64)
    if scales is None:
        scales = np.where(np.abs(est) > 0, np.abs(est), 1.0)
    scales = np.asarray(scales, dtype=np.float64)
    js = jac * scales[None, :]
    fisher = js.T @ js / s2
    lam, vec = np.linalg.eigh(fisher)
    order = np.argsort(lam)[::-1]
    lam, vec = lam[order], vec[:, order]
    lam_max = max(float(lam[0]), 1e-300)
    undetermined, determined = [], []
    cov_s = np.zeros((len(names), len(names)))
    flat = np.zeros(len(names), dtype=bool)
    for i in range(len(names)):
        v = vec[:, i]
        v = v * np.sign(v[np.argmax(np.abs(v))])
        r = float(lam[i]) / lam_max
        se_scaled = 1.0 / np.sqrt(lam[i]) if lam[i] > 0 else np.inf
        if r < ratio or se_scaled > se_limit:
            d = v * scales  # the flat direction in natural units
            d = d / np.max(np.abs(d))
            coefs = {n: float(c) for n, c in zip(names, d)}
            involved = [n for n, c in coefs.items() if abs(c) > 0.1]
            flat |= np.abs(d) > 0.1
            undetermined.append(
                dict(
                    direction=coefs,
                    ratio=r,
                    text=(
                        f"the data do not determine {' and '.join(involved)} separately: the fit"
                        f" is flat along ({', '.join(names)}) ~ "
                        f"({', '.join(f'{c:.3g}' for c in d)}) (eigenvalue {r:.1e} of the "
                        "largest)"
                    ),
                )
            )
            continue
        cov_s += np.outer(v, v) / lam[i]
        c = v / scales  # the combination sum_a c_a theta_a, in natural units
        kappa = 1.0 / np.max(np.abs(c))
        c = c * kappa
        value = float(c @ est)
        se = float(kappa / np.sqrt(lam[i]))
        coefs = {n: float(x) for n, x in zip(names, c)}
        determined.append(
            dict(
                combination=coefs,
                value=value,
                stderr=se,
                text=f"{_combination(coefs)} = {value:.5g} +- {se:.2g}",
            )
        )
    cov = cov_s * np.outer(scales, scales)
    if undetermined and determined:
        seen = "; what they determine: " + "; ".join(d["text"] for d in determined)
        undetermined[0]["text"] += seen
    return Identifiability(
        names=tuple(names),
        scales=scales,
        eigenvalues=lam,
        eigenvectors=vec,
        undetermined=tuple(undetermined),
        determined=tuple(determined),
        covariance=cov,
        undetermined_parameter=tuple(bool(x) for x in flat),
    )
