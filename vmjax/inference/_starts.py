"""Where a fit's solves start: from the data, the mean field, and a design over the ranges.

Levenberg-Marquardt finds the nearest minimum, and a vertex model can fail at a start (a cell
folds, the wound does not close before the data end). A fit therefore tries starts in turn
(`candidates`), and a start that fails is replaced by the next one (`docs/inference.md`,
"Starts"):

1. the *data-driven* start (with the given values where `start` names some): the time scale
   (and a ramp's `t_on`, `t_ramp`) from the curve's shape, matching the data's time to half
   closure (or to the midpoint of what they close) with the model's at the start's parameters,
   and a ramp's rise at the recoil peak; p0 and the tensions from the mean-field fit for the
   vertex model, from the best of a few points of their ranges for the mean field;
2. for the vertex model, the mean field's own estimates;
3. the data-driven start pulled halfway towards the middle of the ranges;
4. a space-filling (scrambled Sobol) design over the ranges (`START_BOX`, within the bounds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._model import FIT_PARAMETERS, POSITIVE, offset_index, scale_index

#: The ranges the design draws starts from (natural units; intersected with the bounds). The
#: times are multiples of the data-driven ones: `time_scale` of its value, `t_on` and `t_ramp`
#: of the model time of the data's half-closure.
START_BOX = dict(
    gamma=(0.3, 3.0),
    p0=(3.0, 3.9),
    lambda_w=(0.05, 3.0),
    k=(0.5, 2.0),
    phi_w=(0.3, 3.0),
    time_scale=(0.4, 2.5),
    lambda_0=(0.01, 0.5),
    lambda_1=(0.2, 5.0),
    t_on=(0.05, 0.8),
    t_ramp=(0.02, 0.3),
    scale=(0.7, 1.4),
)
_RELATIVE = {"time_scale", "t_on", "t_ramp"}  # ranges relative to a data-driven value


@dataclass(frozen=True)
class Shape:
    """What the data's curve shows (data units): its reference (first) sample, its peak (a
    recoil if the peak is not the first sample), the level it crosses (`level`, relative to the
    first sample) and when (`t_level`), and whether it falls through it (`falling`)."""

    t_ref: float
    t_peak: float
    recoil: bool
    level: float
    t_level: float | None
    falling: bool
    t_span: float


def _crossing(t, v, level, falling, after=0) -> float | None:
    """The first time after index `after` at which `v` crosses `level` (linear between
    samples), downwards if `falling`."""
    for i in range(max(after, 0), len(v) - 1):
        a, b = v[i] - level, v[i + 1] - level
        if (a > 0 >= b) if falling else (a < 0 <= b):
            return float(t[i] + (t[i + 1] - t[i]) * a / (a - b)) if a != b else float(t[i + 1])
    return None


def curve_shape(t, y) -> Shape:
    """The shape of one curve (`t` sorted, `y` > 0 at its first sample): its recoil peak, and
    the time it reaches half of its first value, or the midpoint between its peak and its
    lowest value after it if it does not (the midpoint between 1 and its largest value for a
    wound that opens)."""
    t, y = np.asarray(t, dtype=np.float64), np.asarray(y, dtype=np.float64)
    v = y / y[0]
    k = int(np.argmax(v))
    v_pk, v_min = float(v[k]), float(np.min(v[k:]))
    falling = v_min < v_pk - 0.02
    if falling:
        level = 0.5 if v_min < 0.45 else 0.5 * (v_pk + v_min)
        t_level = _crossing(t, v, level, True, k)
    else:
        level = 0.5 * (1.0 + v_pk)
        t_level = _crossing(t, v, level, False)
    recoil = k > 0 and v_pk > 1.02
    return Shape(float(t[0]), float(t[k]), recoil, level, t_level, falling,
                 float(t[-1] - t[0]))  # fmt: skip


def match_time(theta, shape: Shape, series, *, fit_scale: bool, ramp: tuple, t0: float,
               ramp_times=None):  # fmt: skip
    """The data-driven time scale (and a ramp's `t_on`, `t_ramp`, unless they are given):
    the model's time to the data's level at `theta` made equal to the data's.

    `series(theta, tau)` is the model's first measure at model times `tau` (or `None` where it
    fails); `ramp` names the ramp times to set (`t_on`, `t_ramp`). Fixed-point iterations:
    each puts a ramp's rise at the data's recoil peak (or at
    `ramp_times = {"t_on": .., "t_ramp": ..}`, durations in data units from the ablation) at
    the current scale, then sets the scale to (data time - t0) / model time of the crossing.

    **Returns:** `(theta, matched)`: `theta` (a copy) with the time scale (and ramp times)
    set, and whether the model's crossing was found (False where the model fails there or
    never crosses the level: then the time scale is not set).
    """
    theta = np.array(theta, dtype=np.float64)
    i_s = FIT_PARAMETERS.index("time_scale")
    i_on, i_ramp = FIT_PARAMETERS.index("t_on"), FIT_PARAMETERS.index("t_ramp")
    if shape.t_level is None or shape.t_level <= t0:
        return theta, False
    for _ in range(8):
        s = theta[i_s]
        if ramp_times:
            on, width = ramp_times.get("t_on"), ramp_times.get("t_ramp")
            on = theta[i_on] if on is None else on / s
            width = theta[i_ramp] if width is None else width / s
        else:
            on = (shape.t_peak - t0) / s if shape.recoil else 0.1 * (shape.t_level - t0) / s
            width = 0.3 * on
        if "t_on" in ramp:
            theta[i_on] = max(on, 1e-3)
        if "t_ramp" in ramp:
            theta[i_ramp] = max(width, 1e-3)
        tau_ref = max((shape.t_ref - t0) / s, 0.0)
        tau_level = (shape.t_level - t0) / s
        tau = np.linspace(0.0, 3.0 * tau_level, 241)
        tau = np.unique(np.concatenate([tau, [tau_ref]]))
        m = series(theta, tau)
        if m is None or not np.all(np.isfinite(m)):
            return theta, False
        m_ref = float(np.interp(tau_ref, tau, m))
        if not m_ref > 0:
            return theta, False
        v = m / m_ref
        k0 = int(np.searchsorted(tau, tau_ref))
        k = k0 + int(np.argmax(v[k0:])) if shape.falling else k0
        cross = _crossing(tau, v, shape.level, shape.falling, k)
        if cross is None:  # the model is slower than the data: shorten its time unit
            if not fit_scale:
                return theta, False
            theta[i_s] = s / 3.0
            continue
        if not fit_scale:
            return theta, True
        s_new = (shape.t_level - t0) / max(cross, 1e-12)
        theta[i_s] = s_new
        if abs(s_new / s - 1) < 1e-3:
            return theta, True
    return theta, cross is not None


def box(name: str, theta, bounds: dict, reference: dict) -> tuple[float, float]:
    """The range the design draws `name` from: `START_BOX`, relative to the data-driven value
    for the times, within the given bounds (a per-curve offset: the span before the data)."""
    base = name.split("[")[0]
    if base == "t_offset":
        t_ref, span = reference["t_ref"], reference["t_span"]
        lo, hi = t_ref - 0.2 * span, t_ref
    else:
        lo, hi = START_BOX.get(base, (0.5 * abs(theta) or -1.0, 2.0 * abs(theta) or 1.0))
        if base in _RELATIVE:
            ref = reference.get(base, 1.0)
            lo, hi = lo * ref, hi * ref
    if name in bounds:
        b_lo, b_hi = bounds[name]
        lo, hi = max(lo, b_lo), min(hi, b_hi)
        if not lo < hi:
            lo, hi = b_lo, b_hi
    return float(lo), float(hi)


def _positive(name: str) -> bool:
    return name.split("[")[0] in POSITIVE


def design(labels, index, theta0, ranges, n: int, seed: int) -> list[np.ndarray]:
    """`n` starts from a scrambled Sobol design over `ranges` (`{label: (lo, hi)}`), in the
    logarithm of the positive parameters; the others at `theta0`."""
    if n <= 0:
        return []
    from scipy.stats import qmc

    d = len(labels)
    m = max(1, math.ceil(math.log2(max(n, 2))))
    points = qmc.Sobol(d, scramble=True, seed=seed).random_base2(m)[:n]
    out = []
    for p in points:
        theta = np.array(theta0, dtype=np.float64)
        for j, (name, i) in enumerate(zip(labels, index)):
            lo, hi = ranges[name]
            if _positive(name) and lo > 0:
                theta[i] = math.exp(math.log(lo) + p[j] * (math.log(hi) - math.log(lo)))
            else:
                theta[i] = lo + p[j] * (hi - lo)
        out.append(theta)
    return out


def pulled(theta, labels, index, ranges, fraction: float = 0.5) -> np.ndarray:
    """`theta` moved `fraction` of the way towards the middle of `ranges` (geometric for the
    positive parameters)."""
    out = np.array(theta, dtype=np.float64)
    for name, i in zip(labels, index):
        lo, hi = ranges[name]
        v = out[i]
        if _positive(name) and lo > 0 and v > 0:
            mid = math.sqrt(lo * hi)
            out[i] = math.exp(math.log(v) + fraction * (math.log(mid) - math.log(v)))
        else:
            out[i] = v + fraction * (0.5 * (lo + hi) - v)
    return out


def curve_scales(theta, prob, model_first, y_first, n_curves: int) -> np.ndarray:
    """Each curve's scale so that the model's first value matches the curve's (a measure's
    ratio, its square root for an area)."""
    theta = np.array(theta, dtype=np.float64)
    area = prob.measures[0] == "area"
    for c in range(n_curves):
        ratio = y_first[c] / model_first[c] if model_first[c] > 0 else 1.0
        theta[scale_index(c)] = math.sqrt(ratio) if area else ratio
    return theta


def with_offsets(theta, t0: float, n_curves: int) -> np.ndarray:
    """Every curve's own offset set to `t0`."""
    theta = np.array(theta, dtype=np.float64)
    for c in range(n_curves):
        theta[offset_index(c)] = t0
    return theta
