"""Whether a fit's end point describes the data: its residuals against the noise the data show,
and its estimates against the physical range and the bounds.

A solver that has converged has found a point where the cost no longer falls, which may be a
local minimum far from a good fit (a wound that closes before the data's second sample) or a
point at the edge of the parameters. Two checks tell: the residuals' root mean square against
the data's own noise, estimated from neighbouring samples (so that it needs no model: for a
smooth curve with independent noise of standard deviation sigma, each sample minus the
interpolation of its two neighbours has standard deviation sigma sqrt(1 + a^2 + b^2), with a, b
the interpolation weights; the curve's curvature only inflates the estimate, which makes the
check more lenient, never stricter), and each estimate against its physical range
(`vmjax._domains.DOMAINS`) and the fit's bounds.
"""

from __future__ import annotations

import numpy as np

from .._domains import DOMAINS, ArgumentError
from ._model import POSITIVE

# The noise estimate's floor, relative to the data's RMS: a model within 1e-4 of the data is a
# good fit whatever their noise (noise-free synthetic curves, rounded values).
_NOISE_FLOOR = 1e-4
# Fewer neighbour differences than this give no estimate (and no check).
_MIN_DIFFERENCES = 8


def data_noise(t, y, w, first) -> np.ndarray:
    """The noise each measured column shows, in the units of the weighted residuals.

    **Arguments:** `t` `(n,)` the data times sorted, `y` and `w` `(n, k)` the observations and
    their weights `1 / sigma`, `first` `(n,)` the row of each row's curve's first observation
    (a curve's label).

    **Returns:** `(k,)` the robust standard deviation (1.4826 times the median absolute value)
    of each sample minus the linear interpolation of its neighbours in its curve, each scaled
    to unit variance under the weights; NaN where there are too few samples. Exact zeros (a
    wound closed throughout a stretch, repeated values) carry no information and are left out.
    """
    t, y, w, first = (np.asarray(a) for a in (t, y, w, first))
    out = np.full(y.shape[1], np.nan)
    for j in range(y.shape[1]):
        e_all = []
        for c in np.unique(first):
            rows = np.flatnonzero(first == c)
            if rows.size < 3:
                continue
            tc, yc, sc = t[rows], y[rows, j], 1.0 / w[rows, j]
            a = (tc[2:] - tc[1:-1]) / (tc[2:] - tc[:-2])
            b = 1.0 - a
            e = yc[1:-1] - a * yc[:-2] - b * yc[2:]
            scale = np.sqrt(sc[1:-1] ** 2 + (a * sc[:-2]) ** 2 + (b * sc[2:]) ** 2)
            e_all.append(e / scale)
        e = np.concatenate(e_all) if e_all else np.zeros(0)
        e = np.abs(e[np.isfinite(e) & (e != 0)])
        if e.size < _MIN_DIFFERENCES:
            continue
        rms_y = float(np.sqrt(np.mean((y[:, j] * w[:, j]) ** 2)))
        out[j] = max(1.4826 * float(np.median(e)), _NOISE_FLOOR * rms_y)
    return out


def misfit(r, noise, measures, limit) -> tuple[np.ndarray, str | None]:
    """The residuals' RMS over the noise, per measure, and the finding where it passes `limit`.

    **Arguments:** `r` `(n, k)` weighted residuals (NaN where the model has no value: left
    out); `noise` `(k,)` from `data_noise`;
    `measures` the columns' names; `limit` the largest acceptable ratio (`None`: no check).

    **Returns:** `(ratio, text)`: `(k,)` ratios (NaN where unknown) and `None`, or a text
    naming the worst measure.
    """
    r = np.asarray(r, dtype=np.float64).reshape(-1, len(measures))
    known = np.isfinite(r)
    count = known.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.sqrt(np.sum(np.where(known, r, 0.0) ** 2, axis=0) / count)
        ratio = rms / np.asarray(noise)
    if limit is None or not np.any(np.isfinite(ratio)):
        return ratio, None
    j = int(np.nanargmax(ratio))
    if not ratio[j] > limit:
        return ratio, None
    text = (
        f"not a good fit: the {measures[j]} residuals' RMS ({rms[j]:.3g}) is {ratio[j]:.3g} "
        f"times the noise the data show ({noise[j]:.3g}, from neighbouring samples): a local "
        "minimum, or a model that does not describe these data; try other starts (start, "
        "n_starts) or another model"
    )
    return ratio, text


def _physical(name: str, value: float, allow_unphysical: bool) -> str | None:
    dom = DOMAINS.get(name)
    if dom is None:
        return None
    try:
        dom.check(name, value, unphysical=allow_unphysical)
    except ArgumentError as e:
        return f"{name} = {value:.4g} is outside the model's physical range ({e.allowed})"
    return None


def bound_problems(names, estimates, step, bounds, allow_unphysical) -> list[str]:
    """The estimates past their physical range, or pinned at a physical or a given bound.

    An estimate is pinned at a bound when the Gauss-Newton step from it (the minimum of the
    cost's local quadratic model, in natural units) lies at or beyond that bound: the data pull
    it there, and the fit has stopped at the bound (the transforms keep it inside), not at a
    minimum.

    **Arguments:** `names`, `estimates` (natural units), `step` (the Gauss-Newton step per
    parameter, natural units), `bounds` (`{name: (lo, hi)}` of the fit), `allow_unphysical`
    (then only the hard bounds hold).

    **Returns:** one text per problem (empty: none).
    """
    out = []
    for name, value, d in zip(names, estimates, step):
        value, d = float(value), float(d)
        outside = _physical(name, value, allow_unphysical)
        if outside:
            out.append(outside)
            continue
        limits = []
        dom = DOMAINS.get(name)
        if dom is not None and dom.physical and not allow_unphysical:
            limits.append(("physical", dom.lo, dom.hi))
        elif dom is not None and dom.hard_lo is not None:
            limits.append(("physical", dom.hard_lo, None))
        elif name in POSITIVE:  # fitted through a logarithm
            limits.append(("physical", 0.0, None))
        if name in bounds:
            limits.append(("given", *bounds[name]))
        for kind, lo, hi in limits:
            side = None
            if lo is not None and np.isfinite(d) and value + d <= lo:
                side, b = "lower", lo
            elif hi is not None and np.isfinite(d) and value + d >= hi:
                side, b = "upper", hi
            if side:
                out.append(
                    f"{name} = {value:.4g} is pinned at its {side} {kind} bound {b:g} (the "
                    f"cost falls towards {value + d:.3g}): not a minimum inside the range; fix "
                    "it at the bound if that is meant, or check the model, the units and the "
                    "start"
                )
                break
    return out
