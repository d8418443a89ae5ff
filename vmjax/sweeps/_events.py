"""Where a member of a fixed-step round stopped: the exact crossing on its last step (host).

The fixed-step round (`vmjax.sweeps._kernel`) stops a member at the step over which one of
`segment_impl`'s stop conditions crossed zero and returns both ends of that step. On the step's
linear interpolant `y(s) = y_a + s (y_b - y_a)` every condition is a quadratic in `s` (the
wound's area, an edge's squared length against `l_min^2`, a face's star triangle), so its first
root in `(0, 1]` is found in closed form; the wound's perimeter (`measure="perimeter"`) is
bisected. The stop mask is then recognised from the exact margins at the crossing, with the
priority and tolerance of `segment_impl` (closure, opening, T1, fold; to 1e-6, 1e-3 in
float32). This is `simulate`'s event (diffrax's `Event` with a bisection to 1e-10) computed
directly, for the few members that stop in a round, in numpy: it keeps the compiled round small.
"""

from __future__ import annotations

import numpy as np

from ..topology.internal import edge_corners, face_margins


class StopPoint:
    """A member's stop on its last step: time `t`, positions `x` `(V, 2)`, `mask`
    `(t1, closed, opened, fold)` and `coeff(t)`, the interpolation weight of a time."""

    def __init__(self, t, x, mask, t_a, t_b):
        self.t, self.x, self.mask = t, x, mask
        self.t_a, self.t_b = t_a, t_b

    def coeff(self, t):
        """diffrax's `LocalLinearInterpolation` weight of time `t` on the step."""
        return 0.0 if self.t_a == self.t_b else (t - self.t_a) / (self.t_b - self.t_a)


def cross(p, q):
    """The z component of `p x q` over the last axis (numpy or JAX)."""
    return p[..., 0] * q[..., 1] - p[..., 1] * q[..., 0]


def first_root(c0, c1, c2, xp=np):
    """The smallest `s` in `(0, 1]` with `c0 + c1 s + c2 s^2 = 0` where `c0 > 0`, else `inf`,
    elementwise (`xp`: numpy on the host, `jax.numpy` on the device)."""
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        disc = c1 * c1 - 4.0 * c2 * c0
        sq = xp.sqrt(xp.maximum(disc, 0.0))
        q = -0.5 * (c1 + xp.where(c1 >= 0, sq, -sq))
        quad = (c2 != 0) & (disc >= 0)
        r1 = xp.where(quad, q / xp.where(c2 != 0, c2, 1.0), xp.inf)
        r2 = xp.where(quad & (q != 0), c0 / xp.where(q != 0, q, 1.0), xp.inf)
        lin = xp.where((c2 == 0) & (c1 < 0), -c0 / xp.where(c1 != 0, c1, 1.0), xp.inf)
    roots = xp.stack([r1, r2, lin])
    roots = xp.where((roots > 0) & (roots <= 1) & (c0 > 0)[None], roots, xp.inf)
    return roots.min(axis=0) if roots.size else xp.inf


def _min(a) -> float:
    return float(a.min()) if a.size else np.inf


def wound_obs(net, x) -> np.ndarray:
    """The trace's record (wound area, perimeter) at positions `x`."""
    return np.array(net.wound_measures(x))


def _star_points(arrays, ne, a, br, n_faces):
    """The faces' star points from the edges' start corners in their left faces `a` and end
    corners in their right faces `br` (`edge_corners`)."""
    left, right = arrays["left"][:ne], arrays["right"][:ne]
    wl, wr = arrays["star_left"][:ne], arrays["star_right"][:ne]
    return np.stack(
        [
            np.bincount(left, wl * a[:, i], n_faces) + np.bincount(right, wr * br[:, i], n_faces)
            for i in range(2)
        ],
        axis=1,
    )


def _gate_fraction(t_open, t_a, t_b) -> float:
    """Where on the step `(t_a, t_b]` the open stop is armed: `s` with `t(s) = t_open`
    (`<= 0`: armed before the step; `> 1`: after it)."""
    if t_open <= t_a:
        return -np.inf
    return (t_open - t_a) / (t_b - t_a) if t_b > t_a else np.inf


def _open_root(c0, c1, c2, s_open) -> float:
    """The first `s` in `(0, 1]` where the opening margin, the level's `c0 + c1 s + c2 s^2`
    armed at `s_open` (`vmjax.dynamics.internal.open_margin`), reaches zero."""
    if s_open > 1:
        return np.inf
    if s_open <= 0:  # armed before the step (a level met at its start: round-off, crossed there)
        return 0.0 if c0 <= 0 else float(first_root(np.array(c0), np.array(c1), np.array(c2)))
    v = c0 + c1 * s_open + c2 * s_open * s_open
    if v <= 0:  # above the level when the stop is armed: it stops there
        return s_open
    # The level's first crossing after `s_open`, on the quadratic about `s_open`.
    r = float(first_root(np.array(v), np.array(c1 + 2.0 * c2 * s_open), np.array(c2)))
    return s_open + r if r <= 1.0 - s_open else np.inf


def _first_crossing(net, x_a, u, levels, l_min, measure, t1, watch_folds, wound, times) -> float:
    """The first `s` in `(0, 1]` at which one of the given stop conditions is met on
    `x_a + s u` (the step over `times = (t_a, t_b)`); 1 if none is found (round-off at the
    step's end, where the round saw it met)."""
    close, opn, m0, t_open = levels
    s_open = _gate_fraction(t_open, *times)
    arrays = net.arrays()
    ne = int(arrays["n_edges"])
    e = arrays["edges"][:ne]
    roots = []
    w = net.wound if wound else []
    if measure == "area" and w:
        # The wound's corners (unwrapped, relative to its first, in a periodic network); the
        # step's displacements are the same in every image.
        p = net.outline(x_a, net.n_cells, local=True)
        du = u[w]
        pn, dun = np.roll(p, -1, axis=0), np.roll(du, -1, axis=0)
        a0 = 0.5 * np.sum(cross(p, pn))
        a1 = 0.5 * np.sum(cross(p, dun) + cross(du, pn))
        a2 = 0.5 * np.sum(cross(du, dun))
        # A level already met at the step's start (by the round's sign, in its precision, it
        # was not: round-off, in float32) is crossed there.
        if np.isfinite(close):
            c0 = a0 - close
            roots.append(0.0 if c0 <= 0 else first_root(np.array(c0), np.array(a1), np.array(a2)))
        if np.isfinite(opn):
            roots.append(_open_root(opn - a0, -a1, -a2, s_open))
    if t1 or watch_folds:
        a0, b0, ar0, br0 = edge_corners(x_a, arrays, ne)
        ua, ub = u[e[:, 0]], u[e[:, 1]]
        d0, dd = b0 - a0, ub - ua
        l2 = np.sum(d0 * d0, axis=1)
    if t1:
        ok = arrays["t1_ok"][:ne]
        c1 = 2.0 * np.sum(d0 * dd, axis=1)
        r = first_root(l2[ok] - l_min * l_min, c1[ok], np.sum(dd * dd, axis=1)[ok])
        roots.append(_min(np.atleast_1d(r)))
    if watch_folds:
        n_f = net.n_cells + 2
        s0, su = _star_points(arrays, ne, a0, br0, n_f), _star_points(arrays, ne, ua, ub, n_f)
        for side, (first, second, uf, us) in (
            ("left", (a0, b0, ua, ub)),
            ("right", (br0, ar0, ub, ua)),
        ):
            f = arrays[side][:ne]
            watch = arrays[f"watch_{side}"][:ne] & (l2 > 0)
            p0, p1 = first - s0[f], uf - su[f]
            q0, q1 = second - s0[f], us - su[f]
            c0 = cross(p0, q0)[watch]
            c1 = (cross(p0, q1) + cross(p1, q0))[watch]
            c2 = cross(p1, q1)[watch]
            roots.append(_min(np.atleast_1d(first_root(c0, c1, c2))))
    s = min(roots, default=np.inf)
    if measure == "perimeter" and w:
        s = _bisect_perimeter(net, x_a, u, min(s, 1.0), levels, s_open)
    return s if np.isfinite(s) else 1.0


def _bisect_perimeter(net, x_a, u, s_hi, levels, s_open) -> float:
    """The first crossing of the perimeter levels in `(0, s_hi]` (bisection; the opening level
    armed from `s_open`); `s_hi` if none."""
    close, opn, m0, _ = levels

    def margin(s):
        m = net.wound_measures(x_a + s * u)[1]
        return min(m - close, max(opn - m, m0 * (s_open - s)))

    if margin(s_hi) > 0:
        return s_hi
    lo, hi = 0.0, s_hi
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if margin(mid) <= 0 else (mid, hi)
    return hi


def _mask(net, x, t, levels, l_min, measure, t1, watch_folds, np_dtype) -> np.ndarray:
    """`(t1, closed, opened, fold)` from the margins at `(t, x)`, as `segment_impl` recognises
    them."""
    hit = 1e-6 if np_dtype == np.float64 else 1e-3
    close, opn, m0, t_open = levels
    m = net.wound_measures(x)[0 if measure == "area" else 1]
    closed = (m - close) / m0 <= hit
    opened = max((opn - m) / m0, t_open - t) <= hit and not closed
    arrays = net.arrays()
    ne = int(arrays["n_edges"])
    mask = np.array([False, closed, opened, False])
    if closed or opened:
        return mask
    if t1:
        ok = arrays["t1_ok"][:ne]
        l2 = _min(np.sum(net.edge_vectors(x)[ok] ** 2, axis=1))
        if (l2 - l_min * l_min) / (l_min * l_min) <= hit:
            mask[0] = True
            return mask
    if watch_folds:
        margins = face_margins(x, arrays, net.n_cells + 2)[: net.n_cells + 1]
        mask[3] = _min(margins) <= hit
    return mask


def locate_stop(
    net,
    x_a,
    x_b,
    t_a,
    t_b,
    levels,
    l_min,
    measure,
    t1,
    watch_folds,
    np_dtype,
    wound=True,
    use_t1=True,
):
    """The stop of a member whose round ended on a crossing over the step `(t_a, t_b]` from
    positions `x_a` to `x_b` (`(V, 2)` float64): a `StopPoint`.

    `levels` are the member's `(closure level, opening level, measure scale, t_open)` (the
    opening level armed from `t_open`: `open_margin`); `wound`, `t1`
    and `watch_folds` say which conditions to locate (those the round saw met at the step's
    end: the wound's levels, the shortest T1-eligible edge, the fold watch); `np_dtype` is the
    run's precision (the time and the positions are interpolated in it, as the round's diffrax
    interpolation would). The stop mask is recognised among all of the run's conditions
    (a T1 only if `use_t1`: the run performs T1s).
    """
    u = x_b - x_a
    times = (t_a, t_b)
    s = _first_crossing(net, x_a, u, levels, l_min, measure, t1, watch_folds, wound, times)
    ta, tb = np_dtype(t_a), np_dtype(t_b)
    t = ta + np_dtype(s) * (tb - ta)
    stop = StopPoint(float(t), None, None, float(ta), float(tb))
    c = np_dtype(stop.coeff(t))
    xa = x_a.astype(np_dtype)
    stop.x = (xa + c * (x_b.astype(np_dtype) - xa)).astype(np.float64)
    stop.mask = _mask(net, stop.x, stop.t, levels, l_min, measure, use_t1, True, np_dtype)
    return stop


def record_track(track_t, track_w, n_iter, t_from, t_to, k_next, t_grid, wound_scale):
    """The trace records of a round's slots, from their tracks.

    Slot `i` records the grid points `t_grid[k]`, `k >= k_next[i]`, in `(t_from[i], t_to[i]]`:
    the wound's area and perimeter on the linear interpolant of the step that contains each
    (diffrax's `LocalLinearInterpolation`, as `SubSaveAt(ts=..., fn=...)` saves them), from the
    track `track_t` `(n, S)`, `track_w` `(n, S, W, 2)` (time and wound cycle at the start of
    each of the slot's first `n_iter[i]` iterations). Vectorised over slots and grid points.

    **Returns:** `(obs, count)`: `obs` `(n, K, 2)` for the grid points `k_next[i] + j` and
    `count` `(n,)`, how many of them each slot recorded.
    """
    n, n_s = track_t.shape
    valid = np.arange(n_s)[None] < n_iter[:, None]
    track_t = np.where(valid, track_t, np.inf)
    k_max = n_s + 1
    grid = np.concatenate([t_grid, np.full(k_max, np.inf)])
    k = k_next[:, None] + np.arange(k_max)[None]
    g = grid[np.minimum(k, len(grid) - 1)]
    ok = (g <= t_to[:, None]) & (g > t_from[:, None])
    count = ok.sum(axis=1)
    if not count.any():
        return np.zeros((n, 0, 2)), count
    k_max = int(count.max())
    g, ok = g[:, :k_max], ok[:, :k_max]
    last = np.maximum(n_iter - 1, 1)[:, None]
    hi = np.clip((track_t[:, None, :] < g[:, :, None]).sum(axis=2), 1, last)
    rows = np.arange(n)[:, None]
    t0, t1 = track_t[rows, hi - 1], track_t[rows, hi]
    with np.errstate(invalid="ignore", divide="ignore"):
        c = np.where(t1 > t0, (g - t0) / np.where(t1 > t0, t1 - t0, 1.0), 0.0)
    w0 = track_w[rows, hi - 1].astype(np.float64)
    w1 = track_w[rows, hi].astype(np.float64)
    with np.errstate(invalid="ignore", over="ignore"):  # slots without records: masked below
        p = w0 + c[:, :, None, None] * (w1 - w0)  # (n, K, W, 2)
        q = np.roll(p, -1, axis=2)
        area = 0.5 * np.sum(p[..., 0] * q[..., 1] - p[..., 1] * q[..., 0], axis=2)
        perim = np.sum(np.sqrt(np.sum((q - p) ** 2, axis=3)), axis=2) * wound_scale[:, None]
    obs = np.stack([area, perim], axis=2)
    return np.where(ok[:, :, None], obs, np.nan), count
