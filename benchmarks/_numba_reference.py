"""Hand-written numba explicit Euler of the vertex model: speed baseline and physics cross-check.

This is deliberately independent of ``vmjax``: it shares only the network format
(``Tissue.to_dict()``) and the energy (`docs/model.md` section 1, Eq. 3 with per-cell A0),

    F = sum_c [1/2 (A_c/A0_c - 1)^2 + gamma/2 (P_c/sqrt(A0_c) - p0)^2] + lambda_w P_W / sqrt(<A0>),

with hand-derived forces (vmjax itself only ever uses ``jax.grad``), fixed-step explicit Euler for
``dr/dt = -dF/dr`` with the ``fixed`` vertices held in place, no T1 transitions, and the outcome
rule of `docs/model.md` section 4 (closed below ``closure_ratio`` times the initial wound area,
open above ``open_ratio`` times it, otherwise partial/open by the final area at ``t_max``).

Usage as a benchmark: ``python benchmarks/_numba_reference.py network.json`` (a network dict
serialised with lists) prints compile time and microseconds per Euler step.

Numba functions take the packed network unpacked, so call them as
``forces(x, *pack(net), gamma, p0, lambda_w, out)``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

OUTCOME_NO_WOUND = -1
OUTCOME_PARTIAL = 0
OUTCOME_CLOSED = 1
OUTCOME_OPEN = 2
OUTCOME_DIVERGED = 3
OUTCOME_NAMES = {
    OUTCOME_NO_WOUND: "no_wound",
    OUTCOME_PARTIAL: "partial",
    OUTCOME_CLOSED: "closed",
    OUTCOME_OPEN: "open",
    OUTCOME_DIVERGED: "diverged",
}


# --------------------------------------------------------------------------------------------------
# Host side: packing a network dict into flat arrays.


def _signed_area(xy: np.ndarray) -> float:
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def pack(network: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Flatten a network dict (the ``Tissue.to_dict()`` format) into arrays numba can take.

    **Arguments:**

    - `network`: dict with `vertices` (V x 2), `cells` (list of CCW vertex-index lists), `wound`
      (CCW vertex-index list, or None / empty for no wound), `fixed` (V booleans), `A0` (per cell).

    **Returns:** `(cell_ptr, cell_idx, wound_idx, fixed, A0)`: CSR cell lists
    (`cell_idx[cell_ptr[c]:cell_ptr[c + 1]]` are cell c's vertices, int64), the wound's vertices
    (int64, possibly empty), the fixed mask (bool, V) and the preferred areas (float64, C). The
    positions are not packed: use `np.asarray(network["vertices"], dtype=np.float64)`.

    **Raises:** `ValueError` on inconsistent sizes, out-of-range indices, a polygon with fewer
    than 3 vertices, a non-positive A0, or a cell or wound that is not counter-clockwise (negative
    shoelace area), since the energy's area term assumes positive signed areas.
    """
    vertices = np.asarray(network["vertices"], dtype=np.float64)
    if vertices.ndim != 2 or vertices.shape[1] != 2:
        raise ValueError(f"`vertices` must have shape (V, 2), got {vertices.shape}")
    n_vertices = vertices.shape[0]
    cells = [list(map(int, c)) for c in network["cells"]]
    if not cells:
        raise ValueError("`cells` is empty")
    lengths = np.array([len(c) for c in cells], dtype=np.int64)
    if np.any(lengths < 3):
        raise ValueError(f"cell {int(np.argmin(lengths))} has fewer than 3 vertices")
    cell_ptr = np.zeros(len(cells) + 1, dtype=np.int64)
    np.cumsum(lengths, out=cell_ptr[1:])
    cell_idx = np.array([v for c in cells for v in c], dtype=np.int64)

    wound = network.get("wound")
    wound_idx = np.array([] if wound is None else list(map(int, wound)), dtype=np.int64)
    if 0 < wound_idx.size < 3:
        raise ValueError("`wound` must have at least 3 vertices (or be None / empty)")

    fixed = np.asarray(network["fixed"], dtype=np.bool_).reshape(-1)
    if fixed.shape[0] != n_vertices:
        raise ValueError(f"`fixed` has {fixed.shape[0]} entries for {n_vertices} vertices")
    A0 = np.asarray(network["A0"], dtype=np.float64).reshape(-1)
    if A0.shape[0] != len(cells):
        raise ValueError(f"`A0` has {A0.shape[0]} entries for {len(cells)} cells")
    if np.any(~(A0 > 0)):
        raise ValueError("`A0` must be positive")

    for name, idx in (("cells", cell_idx), ("wound", wound_idx)):
        if idx.size and (idx.min() < 0 or idx.max() >= n_vertices):
            raise ValueError(f"`{name}` has a vertex index outside [0, {n_vertices})")
    for c in range(len(cells)):
        if _signed_area(vertices[cell_idx[cell_ptr[c] : cell_ptr[c + 1]]]) <= 0:
            raise ValueError(f"cell {c} is not counter-clockwise (signed area <= 0)")
    if wound_idx.size and _signed_area(vertices[wound_idx]) <= 0:
        raise ValueError("`wound` is not counter-clockwise (signed area <= 0)")
    return cell_ptr, cell_idx, wound_idx, np.ascontiguousarray(fixed), np.ascontiguousarray(A0)


# --------------------------------------------------------------------------------------------------
# Jitted kernels. `_forces_core` is the hot loop: no allocation, derived per-cell constants and the
# per-half-edge scratch are passed in preallocated.

_jit = numba.njit(cache=False, fastmath=False, nogil=True)


@_jit
def _derived(A0):
    inv_A0 = 1.0 / A0
    inv_sqrtA0 = 1.0 / np.sqrt(A0)
    wound_scale = 1.0 / math.sqrt(np.mean(A0))
    return inv_A0, inv_sqrtA0, wound_scale


@_jit
def _forces_core(
    x,
    cell_ptr,
    cell_idx,
    wound_idx,
    inv_A0,
    inv_sqrtA0,
    wound_scale,
    gamma,
    p0,
    lambda_w,
    inv_len,
    out,
):
    """Writes -dF/dx into `out` (all vertices, fixed ones included) and returns F."""
    out[:, :] = 0.0
    energy = 0.0
    n_cells = cell_ptr.shape[0] - 1
    for c in range(n_cells):
        s = cell_ptr[c]
        e = cell_ptr[c + 1]
        # Pass 1: area, perimeter; inv_len[k] = 1 / |r[idx[k]] - r[idx[k-1]]| (cyclic).
        h = cell_idx[e - 1]
        xh = x[h, 0]
        yh = x[h, 1]
        area2 = 0.0
        perim = 0.0
        for k in range(s, e):
            i = cell_idx[k]
            xi = x[i, 0]
            yi = x[i, 1]
            area2 += xh * yi - xi * yh
            dx = xi - xh
            dy = yi - yh
            ell = math.sqrt(dx * dx + dy * dy)
            perim += ell
            inv_len[k] = 1.0 / ell
            xh = xi
            yh = yi
        a = 0.5 * area2 * inv_A0[c]
        p = perim * inv_sqrtA0[c]
        energy += 0.5 * (a - 1.0) ** 2 + 0.5 * gamma * (p - p0) ** 2
        cA = (a - 1.0) * inv_A0[c]  # dF/dA_c
        cP = gamma * (p - p0) * inv_sqrtA0[c]  # dF/dP_c
        hcA = 0.5 * cA
        # Pass 2: corner i with neighbours h (previous) and j (next), rolled through registers.
        h = cell_idx[e - 1]
        i = cell_idx[s]
        xh = x[h, 0]
        yh = x[h, 1]
        xi = x[i, 0]
        yi = x[i, 1]
        for k in range(s, e):
            kn = k + 1 if k + 1 < e else s
            j = cell_idx[kn]
            xj = x[j, 0]
            yj = x[j, 1]
            w_in = inv_len[k]  # edge h -> i
            w_out = inv_len[kn]  # edge i -> j
            # dA/dr_i = 1/2 (y_j - y_h, x_h - x_j); dP/dr_i = unit(r_i - r_h) + unit(r_i - r_j).
            gx = hcA * (yj - yh) + cP * ((xi - xh) * w_in + (xi - xj) * w_out)
            gy = hcA * (xh - xj) + cP * ((yi - yh) * w_in + (yi - yj) * w_out)
            out[i, 0] -= gx
            out[i, 1] -= gy
            xh = xi
            yh = yi
            xi = xj
            yi = yj
            i = j

    n_w = wound_idx.shape[0]
    if n_w > 0:
        tw = lambda_w * wound_scale
        perim_w = 0.0
        i = wound_idx[n_w - 1]
        for k in range(n_w):
            j = wound_idx[k]
            dx = x[j, 0] - x[i, 0]
            dy = x[j, 1] - x[i, 1]
            ell = math.sqrt(dx * dx + dy * dy)
            perim_w += ell
            fx = tw * dx / ell
            fy = tw * dy / ell
            # Line tension pulls both ends of the edge towards each other.
            out[i, 0] += fx
            out[i, 1] += fy
            out[j, 0] -= fx
            out[j, 1] -= fy
            i = j
        energy += tw * perim_w
    return energy


@_jit
def forces(x, cell_ptr, cell_idx, wound_idx, fixed, A0, gamma, p0, lambda_w, out):
    """Analytic forces -dF/dr of Eq. 3 (per-cell A0) into `out` (V x 2); returns the energy F.

    Forces are given for every vertex, fixed ones included (they are the physical reaction forces
    there); `euler_run` simply does not move fixed vertices. Allocates small per-call scratch; the
    Euler loops reuse preallocated scratch instead. A zero-length edge gives non-finite forces.
    """
    inv_A0, inv_sqrtA0, wound_scale = _derived(A0)
    inv_len = np.empty(cell_idx.shape[0], dtype=np.float64)
    return _forces_core(
        x,
        cell_ptr,
        cell_idx,
        wound_idx,
        inv_A0,
        inv_sqrtA0,
        wound_scale,
        gamma,
        p0,
        lambda_w,
        inv_len,
        out,
    )


@_jit
def energy(x, cell_ptr, cell_idx, wound_idx, fixed, A0, gamma, p0, lambda_w):
    """Free energy F of Eq. 3 with per-cell A0 (areas / A0_c, perimeters / sqrt(A0_c), wound
    perimeter / sqrt(mean A0)). `fixed` is unused; it is accepted so `*pack(net)` can be passed."""
    total = 0.0
    for c in range(cell_ptr.shape[0] - 1):
        s = cell_ptr[c]
        e = cell_ptr[c + 1]
        h = cell_idx[e - 1]
        area2 = 0.0
        perim = 0.0
        for k in range(s, e):
            i = cell_idx[k]
            area2 += x[h, 0] * x[i, 1] - x[i, 0] * x[h, 1]
            perim += math.hypot(x[i, 0] - x[h, 0], x[i, 1] - x[h, 1])
            h = i
        a = 0.5 * area2 / A0[c]
        p = perim / math.sqrt(A0[c])
        total += 0.5 * (a - 1.0) ** 2 + 0.5 * gamma * (p - p0) ** 2
    n_w = wound_idx.shape[0]
    if n_w > 0:
        perim_w = 0.0
        h = wound_idx[n_w - 1]
        for k in range(n_w):
            i = wound_idx[k]
            perim_w += math.hypot(x[i, 0] - x[h, 0], x[i, 1] - x[h, 1])
            h = i
        total += lambda_w * perim_w / math.sqrt(np.mean(A0))
    return total


@_jit
def polygon_area(x, idx):
    """Signed shoelace area of the polygon through vertices `idx` (0 for an empty list)."""
    n = idx.shape[0]
    if n == 0:
        return 0.0
    area2 = 0.0
    h = idx[n - 1]
    for k in range(n):
        i = idx[k]
        area2 += x[h, 0] * x[i, 1] - x[i, 0] * x[h, 1]
        h = i
    return 0.5 * area2


@_jit
def _euler_core(
    x,
    cell_ptr,
    cell_idx,
    wound_idx,
    free_idx,
    inv_A0,
    inv_sqrtA0,
    wound_scale,
    gamma,
    p0,
    lambda_w,
    dt,
    n_steps,
    closure_ratio,
    open_ratio,
    inv_len,
    f,
    trace,
):
    """Euler-integrates `x` in place. Returns (steps, outcome, closure_time, final area / initial).

    `trace` has length 0 (not recorded) or n_steps + 1 (wound area after each step, from step 0).
    """
    has_wound = wound_idx.shape[0] > 0
    record = trace.shape[0] > 0
    a_init = polygon_area(x, wound_idx)
    a_prev = a_init
    if record:
        trace[0] = a_init
    a_close = closure_ratio * a_init
    a_open = open_ratio * a_init
    n_free = free_idx.shape[0]
    for step in range(1, n_steps + 1):
        _forces_core(
            x,
            cell_ptr,
            cell_idx,
            wound_idx,
            inv_A0,
            inv_sqrtA0,
            wound_scale,
            gamma,
            p0,
            lambda_w,
            inv_len,
            f,
        )
        for m in range(n_free):
            v = free_idx[m]
            x[v, 0] += dt * f[v, 0]
            x[v, 1] += dt * f[v, 1]
        if not has_wound:
            continue
        a = polygon_area(x, wound_idx)
        if record:
            trace[step] = a
        if a < a_close:
            # Linear interpolation of the crossing within the bracketing step.
            t_c = (step - 1) * dt + dt * (a_prev - a_close) / (a_prev - a)
            return step, OUTCOME_CLOSED, t_c, a / a_init
        if a > a_open:
            return step, OUTCOME_OPEN, np.nan, a / a_init
        if not math.isfinite(a):
            return step, OUTCOME_DIVERGED, np.nan, np.nan
        a_prev = a
    if not has_wound:
        return n_steps, OUTCOME_NO_WOUND, np.nan, np.nan
    outcome = OUTCOME_OPEN if a_prev > a_init else OUTCOME_PARTIAL
    return n_steps, outcome, np.nan, a_prev / a_init


@_jit
def _free_indices(fixed):
    return np.nonzero(~fixed)[0].astype(np.int64)


@_jit
def euler_run(
    x0,
    cell_ptr,
    cell_idx,
    wound_idx,
    fixed,
    A0,
    gamma,
    p0,
    lambda_w,
    dt,
    n_steps,
    closure_ratio=1.0 / 64.0,
    open_ratio=2.0,
    save_trace=True,
):
    """Fixed-step explicit Euler of dr/dt = -dF/dr from `x0` (not modified), no T1s.

    Each step the wound's shoelace area a is compared with its initial value a_0: the run stops as
    *closed* once a < closure_ratio a_0 (closure time interpolated linearly between the two steps
    that bracket the crossing), as *open* once a > open_ratio a_0; otherwise it runs n_steps and is
    *open* if it ended with a > a_0, else *partial* (`docs/model.md` section 4). A NaN area stops
    the run as *diverged*; a network without a wound runs all steps with outcome `OUTCOME_NO_WOUND`.

    **Returns:** `(x, steps, outcome, closure_time, trace)`: final positions (V x 2), steps taken,
    outcome code (0 partial, 1 closed, 2 open, 3 diverged, -1 no wound), closure time (NaN unless
    closed), wound area after steps 0..steps (length steps + 1; length 0 if `save_trace` is False).
    """
    x = x0.copy()
    inv_A0, inv_sqrtA0, wound_scale = _derived(A0)
    free_idx = _free_indices(fixed)
    inv_len = np.empty(cell_idx.shape[0], dtype=np.float64)
    f = np.empty_like(x)
    trace = np.full(n_steps + 1 if save_trace else 0, np.nan)
    steps, outcome, t_c, _ = _euler_core(
        x,
        cell_ptr,
        cell_idx,
        wound_idx,
        free_idx,
        inv_A0,
        inv_sqrtA0,
        wound_scale,
        gamma,
        p0,
        lambda_w,
        dt,
        n_steps,
        closure_ratio,
        open_ratio,
        inv_len,
        f,
        trace,
    )
    if save_trace:
        trace = trace[: steps + 1].copy()
    return x, steps, outcome, t_c, trace


@_jit
def euler_sweep(
    x0,
    cell_ptr,
    cell_idx,
    wound_idx,
    fixed,
    A0,
    gammas,
    p0s,
    lambdas,
    dt,
    n_steps,
    closure_ratio=1.0 / 64.0,
    open_ratio=2.0,
):
    """`euler_run` from the same `x0` for each parameter point (gammas[k], p0s[k], lambdas[k]),
    one after another on one core, with all buffers allocated once.

    **Returns:** `(outcomes, closure_times, steps, final_ratio)`, arrays of the points' length:
    outcome codes (int64), closure times (NaN unless closed), steps taken (int64), and the wound
    area / initial at the last step taken.
    """
    n = gammas.shape[0]
    if p0s.shape[0] != n or lambdas.shape[0] != n:
        raise ValueError("gammas, p0s and lambdas must have the same length")
    outcomes = np.empty(n, dtype=np.int64)
    t_close = np.empty(n, dtype=np.float64)
    steps = np.empty(n, dtype=np.int64)
    ratio = np.empty(n, dtype=np.float64)
    inv_A0, inv_sqrtA0, wound_scale = _derived(A0)
    free_idx = _free_indices(fixed)
    inv_len = np.empty(cell_idx.shape[0], dtype=np.float64)
    x = np.empty_like(x0)
    f = np.empty_like(x0)
    no_trace = np.empty(0, dtype=np.float64)
    for r in range(n):
        x[:, :] = x0
        steps[r], outcomes[r], t_close[r], ratio[r] = _euler_core(
            x,
            cell_ptr,
            cell_idx,
            wound_idx,
            free_idx,
            inv_A0,
            inv_sqrtA0,
            wound_scale,
            gammas[r],
            p0s[r],
            lambdas[r],
            dt,
            n_steps,
            closure_ratio,
            open_ratio,
            inv_len,
            f,
            no_trace,
        )
    return outcomes, t_close, steps, ratio


@_jit
def polygon_perimeter(x, idx):
    """Perimeter of the polygon through vertices `idx` (0 for an empty list)."""
    n = idx.shape[0]
    total = 0.0
    if n == 0:
        return total
    h = idx[n - 1]
    for k in range(n):
        i = idx[k]
        total += math.sqrt((x[i, 0] - x[h, 0]) ** 2 + (x[i, 1] - x[h, 1]) ** 2)
        h = i
    return total


@_jit
def euler_curve(x0, cell_ptr, cell_idx, wound_idx, fixed, A0, gamma, p0, lambda_w, dt, ts,
                closure_ratio=1.0 / 64.0):  # fmt: skip
    """The wound perimeter and area at the sorted times `ts` (from 0) of a fixed-step Euler run
    from `x0`, without T1s: each sample interpolated linearly between the two steps around it.
    Once the area falls below `closure_ratio` times its initial value the run stops and later
    samples keep the values at that step (the closed wound).

    **Returns:** `(perimeter, area)`, arrays of `ts`'s length.
    """
    # The constant tension is the ramp with equal ends (exactly: lambda_0 + 0 * ...).
    return euler_curve_ramp(x0, cell_ptr, cell_idx, wound_idx, fixed, A0, gamma, p0, lambda_w,
                            lambda_w, 0.0, 1.0, dt, ts, closure_ratio)  # fmt: skip


@_jit
def ramp_tension(t, lambda_0, lambda_1, t_on, t_ramp):
    """The ramped wound tension of `vmjax.Ramp` (`docs/model.md` section 9) at time `t`:
    lambda_0 + (lambda_1 - lambda_0) (1 + tanh((t - t_on) / t_ramp)) / 2."""
    return lambda_0 + (lambda_1 - lambda_0) * 0.5 * (1.0 + math.tanh((t - t_on) / t_ramp))


@_jit
def euler_curve_ramp(x0, cell_ptr, cell_idx, wound_idx, fixed, A0, gamma, p0, lambda_0, lambda_1,
                     t_on, t_ramp, dt, ts, closure_ratio=1.0 / 64.0):  # fmt: skip
    """`euler_curve` with a ramped wound tension (`ramp_tension`): each explicit Euler step
    takes the forces at the tension of its start time. No T1s, as `euler_curve`.

    **Returns:** `(perimeter, area)`, arrays of `ts`'s length.
    """
    x = x0.copy()
    inv_A0, inv_sqrtA0, wound_scale = _derived(A0)
    free_idx = _free_indices(fixed)
    inv_len = np.empty(cell_idx.shape[0], dtype=np.float64)
    f = np.empty_like(x)
    n_ts = ts.shape[0]
    perim = np.empty(n_ts)
    area = np.empty(n_ts)
    a_prev = polygon_area(x, wound_idx)
    p_prev = polygon_perimeter(x, wound_idx)
    a_close = closure_ratio * a_prev
    t = 0.0
    k = 0
    while k < n_ts and ts[k] <= 0.0:
        perim[k] = p_prev
        area[k] = a_prev
        k += 1
    n_free = free_idx.shape[0]
    while k < n_ts:
        lam = ramp_tension(t, lambda_0, lambda_1, t_on, t_ramp)
        _forces_core(x, cell_ptr, cell_idx, wound_idx, inv_A0, inv_sqrtA0, wound_scale, gamma,
                     p0, lam, inv_len, f)  # fmt: skip
        for m in range(n_free):
            v = free_idx[m]
            x[v, 0] += dt * f[v, 0]
            x[v, 1] += dt * f[v, 1]
        a = polygon_area(x, wound_idx)
        p = polygon_perimeter(x, wound_idx)
        t_next = t + dt
        while k < n_ts and ts[k] <= t_next:
            w = (ts[k] - t) / dt
            perim[k] = (1.0 - w) * p_prev + w * p
            area[k] = (1.0 - w) * a_prev + w * a
            k += 1
        if a < a_close or not math.isfinite(a):
            while k < n_ts:
                perim[k] = p
                area[k] = a
                k += 1
        t, a_prev, p_prev = t_next, a, p
    return perim, area


# --------------------------------------------------------------------------------------------------
# Plain-Python convenience.


def run_reference(
    network: dict,
    gamma: float,
    p0: float,
    lambda_w: float,
    dt: float = 0.01,
    t_max: float = 10.0,
    closure_ratio: float = 1.0 / 64.0,
    open_ratio: float = 2.0,
    save_trace: bool = True,
) -> dict:
    """Pack `network` and run `euler_run` for `round(t_max / dt)` steps.

    **Returns:** a dict with `x` (final positions), `steps`, `t_final` (steps * dt), `outcome`
    (name), `outcome_code`, `closure_time` (float, or None unless closed), `area0` (initial wound
    area), `final_ratio` (last wound area / area0), and if `save_trace`, `times` and `wound_area`.
    """
    packed = pack(network)
    x0 = np.ascontiguousarray(network["vertices"], dtype=np.float64)
    n_steps = int(round(t_max / dt))
    x, steps, code, t_c, trace = euler_run(
        x0,
        *packed,
        float(gamma),
        float(p0),
        float(lambda_w),
        float(dt),
        n_steps,
        float(closure_ratio),
        float(open_ratio),
        bool(save_trace),
    )
    wound_idx = packed[2]
    area0 = float(polygon_area(x0, wound_idx))
    area = float(polygon_area(x, wound_idx))
    result = {
        "x": x,
        "steps": int(steps),
        "t_final": steps * dt,
        "outcome": OUTCOME_NAMES[int(code)],
        "outcome_code": int(code),
        "closure_time": None if math.isnan(t_c) else float(t_c),
        "area0": area0,
        "final_ratio": area / area0 if wound_idx.size else math.nan,
    }
    if save_trace:
        result["times"] = dt * np.arange(trace.shape[0])
        result["wound_area"] = trace
    return result


def _main(argv: list[str] | None = None) -> None:
    import argparse
    import json
    import time

    parser = argparse.ArgumentParser(
        description="Time the numba explicit-Euler reference (microseconds per step)."
    )
    parser.add_argument("network", help="JSON file with a network dict (Tissue.to_dict() format)")
    parser.add_argument("--gamma", type=float, default=1.429)
    parser.add_argument("--p0", type=float, default=3.7)
    parser.add_argument("--lambda-w", type=float, default=0.05)
    parser.add_argument("--dt", type=float, default=0.01)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--repeat", type=int, default=5, help="timed repeats; the best is kept")
    parser.add_argument("--out", help="also write the results to this JSON file")
    args = parser.parse_args(argv)

    with open(args.network) as fh:
        network = json.load(fh)
    packed = pack(network)
    x0 = np.ascontiguousarray(network["vertices"], dtype=np.float64)
    params = (args.gamma, args.p0, args.lambda_w, args.dt)

    t = time.perf_counter()
    euler_run(x0, *packed, *params, 1, 1.0 / 64.0, 2.0, False)
    compile_s = time.perf_counter() - t

    best = math.inf
    for _ in range(args.repeat):
        t = time.perf_counter()
        _, steps, code, t_c, _ = euler_run(x0, *packed, *params, args.steps, 1.0 / 64.0, 2.0, False)
        best = min(best, (time.perf_counter() - t) / max(int(steps), 1))
    res = {
        "what": "numba explicit Euler step, analytic forces, single core",
        "n_vertices": int(x0.shape[0]),
        "n_cells": int(packed[0].shape[0] - 1),
        "steps": int(steps),
        "outcome": OUTCOME_NAMES[int(code)],
        "compile_s": compile_s,
        "us_per_step": best * 1e6,
    }
    print(
        f"{res['n_cells']} cells, {res['n_vertices']} vertices, {res['steps']} steps "
        f"({res['outcome']}): compile {compile_s:.2f} s, {res['us_per_step']:.2f} us/step"
    )
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(res, fh, indent=2)


if __name__ == "__main__":
    _main()
