"""Star points answered on the device: a fold watch's crossing that is not a fold, without a stop.

The fold watch stops a member where a face's star margin reaches zero (`vmjax.topology`); the
host then checks the face exactly and, if it is still simple and star-shaped about some point,
gives it a new star point (the Chebyshev centre of its kernel, `kernel_centre`) and the run goes
on from there with a fresh step controller. Nothing about the topology changes. For a member
whose crossing is only the fold watch's, the fixed-step round (`vmjax.sweeps._kernel`) does the
same on the device, in the same loop iteration (`answer_star`): it locates the crossing on the
step's interpolant (the first root of every watched star triangle, as `locate_stop`), recognises
the conditions there (as `segment_impl`'s `_stop_mask`), and when the one face at zero is
star-shaped about the centre of its kernel, with the same rule and arithmetic as the host's
`Network.fold_check`, it takes the new weights and restarts the member's segment at the crossing.
Otherwise (another condition, several faces, a face of many sides, a fold) the member stops for
the host as before. The rows equal `simulate`'s, which stops there and asks the host the same
question.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..topology import STAR_LENGTH_FLOOR, STAR_TOL, kernel_centre, least_norm_weights

__all__ = ["MAX_SIDES", "answer_star"]

#: The largest face the device answers for (its centre solves `n (n-1) (n-2) / 6` systems).
MAX_SIDES = 12


def _cross(p, q):
    return p[..., 0] * q[..., 1] - p[..., 1] * q[..., 0]


def _first_root(c0, c1, c2):
    """`vmjax.sweeps._events._first_root` in JAX: the smallest `s` in `(0, 1]` with
    `c0 + c1 s + c2 s^2 = 0` where `c0 > 0`, else `inf`."""
    disc = c1 * c1 - 4.0 * c2 * c0
    sq = jnp.sqrt(jnp.maximum(disc, 0.0))
    q = -0.5 * (c1 + jnp.where(c1 >= 0, sq, -sq))
    quad = (c2 != 0) & (disc >= 0)
    r1 = jnp.where(quad, q / jnp.where(c2 != 0, c2, 1.0), jnp.inf)
    r2 = jnp.where(quad & (q != 0), c0 / jnp.where(q != 0, q, 1.0), jnp.inf)
    lin = jnp.where((c2 == 0) & (c1 < 0), -c0 / jnp.where(c1 != 0, c1, 1.0), jnp.inf)
    roots = jnp.stack([r1, r2, lin])
    roots = jnp.where((roots > 0) & (roots <= 1) & (c0 > 0)[None], roots, jnp.inf)
    return jnp.min(roots, axis=0)


def _stars(x, e0, e1, left, right, star_l, star_r, n_faces):
    """The faces' star points `(F, 2)` at positions `x` `(V, 2)`."""
    seg = jax.ops.segment_sum
    return seg(star_l[:, None] * x[e0], left, num_segments=n_faces) + seg(
        star_r[:, None] * x[e1], right, num_segments=n_faces
    )


def _margins(x, e0, e1, left, right, star_l, star_r, watch_l, watch_r, n_faces):
    """Every face's star margin at `x` `(F,)` (`vmjax.topology.face_margins`)."""
    seg = jax.ops.segment_sum
    a, b = x[e0], x[e1]
    s = _stars(x, e0, e1, left, right, star_l, star_r, n_faces)
    tri_l = _cross(a - s[left], b - s[left])
    tri_r = _cross(b - s[right], a - s[right])
    total = seg(jnp.abs(tri_l), left, num_segments=n_faces) + seg(
        jnp.abs(tri_r), right, num_segments=n_faces
    )
    d = b - a
    length = jnp.sqrt(jnp.sum(d * d, axis=1))
    ok = length > 0
    size_l, size_r = jnp.sqrt(total[left]), jnp.sqrt(total[right])
    den_l = jnp.maximum(length, STAR_LENGTH_FLOOR * size_l) * size_l
    den_r = jnp.maximum(length, STAR_LENGTH_FLOOR * size_r) * size_r
    m_l = jnp.where(watch_l & ok, tri_l / jnp.where(den_l > 0, den_l, 1.0), jnp.inf)
    m_r = jnp.where(watch_r & ok, tri_r / jnp.where(den_r > 0, den_r, 1.0), jnp.inf)
    out = jnp.full(n_faces, jnp.inf, x.dtype)
    return out.at[left].min(m_l).at[right].min(m_r)


def answer_star(x0, x1, t0, t1, t_end, topo, star_l, star_r, levels, l_min, measure, hit):
    """One member's crossing of the fold watch over the step `x0 -> x1` (`(V, 2)`, times
    `t0 -> t1`), answered as the host would: where it is, and whether the device can go on.

    `topo` holds the member's own topology arrays (`edges`, `left`, `right`, `t1_ok`, `wound`,
    `watch_left`, `watch_right`, `n_cells` as the wound's face), `star_l`, `star_r` its star
    weights, `levels` its `(close, open, m0)`, `hit` the tolerance that recognises a
    condition (`_stop_mask`'s).

    **Returns:** `(ok, t, x, star_l, star_r)`: `ok` when the member may go on from `(t, x)`
    with the new weights (no condition but the fold watch's at the crossing, and at most one
    face at zero, which is simple and star-shaped about its new point).
    """
    e0, e1 = topo["edges"][:, 0], topo["edges"][:, 1]
    left, right, n_c = topo["left"], topo["right"], topo["n_cells"]
    n_f = n_c + 2
    dtype = x0.dtype
    # The crossing: the first root of every watched star triangle on the step's interpolant.
    u = x1 - x0
    s0 = _stars(x0, e0, e1, left, right, star_l, star_r, n_f)
    su = _stars(u, e0, e1, left, right, star_l, star_r, n_f)
    a0, b0, ua, ub = x0[e0], x0[e1], u[e0], u[e1]
    l2 = jnp.sum((b0 - a0) ** 2, axis=1)
    roots = []
    for side, first, second, uf, us, watch in (
        (left, a0, b0, ua, ub, topo["watch_left"]),
        (right, b0, a0, ub, ua, topo["watch_right"]),
    ):
        p0, p1 = first - s0[side], uf - su[side]
        q0, q1 = second - s0[side], us - su[side]
        r = _first_root(_cross(p0, q0), _cross(p0, q1) + _cross(p1, q0), _cross(p1, q1))
        roots.append(jnp.min(jnp.where(watch & (l2 > 0), r, jnp.inf)))
    s = jnp.minimum(roots[0], roots[1])
    s = jnp.where(jnp.isfinite(s), s, 1.0).astype(dtype)
    t = t0 + s * (t1 - t0)
    c = jnp.where(t1 == t0, 0.0, (t - t0) / jnp.where(t1 == t0, 1.0, t1 - t0)).astype(dtype)
    x = x0 + c * (x1 - x0)
    # The conditions there (`_stop_mask`): the wound's levels and a T1 edge go to the host.
    close, opn, m0 = levels
    w = x[topo["wound"]]
    wn = jnp.roll(w, -1, axis=0)
    if measure == "area":
        m = 0.5 * jnp.sum(_cross(w, wn))
    else:
        m = jnp.sum(jnp.sqrt(jnp.sum((wn - w) ** 2, axis=1))) * topo["wound_scale"]
    other = ((m - close) / m0 <= hit) | ((opn - m) / m0 <= hit)
    d = x[e1] - x[e0]
    l2 = jnp.min(jnp.where(topo["t1_ok"], jnp.sum(d * d, axis=1), jnp.inf))
    other |= (l2 - l_min * l_min) / (l_min * l_min) <= hit
    margins = _margins(
        x, e0, e1, left, right, star_l, star_r, topo["watch_left"], topo["watch_right"], n_f
    )[: n_c + 1]
    fold = jnp.min(margins) <= hit
    suspects = margins <= STAR_TOL
    n_suspects = jnp.sum(suspects)
    f = jnp.argmax(suspects).astype(left.dtype)
    # The face's directed edges (as many as its sides), its kernel's centre and new weights.
    mine = (left == f) | (right == f)
    rows = jnp.nonzero(mine, size=MAX_SIDES, fill_value=0)[0]
    valid = jnp.arange(MAX_SIDES) < jnp.sum(mine)
    fwd = left[rows] == f
    start = jnp.where(fwd, e0[rows], e1[rows])
    end = jnp.where(fwd, e1[rows], e0[rows])
    pa, pb = x[start], x[end]
    p, depth, found = kernel_centre(pa, pb, valid, jnp)
    area = 0.5 * jnp.sum(jnp.where(valid, _cross(pa, pb), 0.0))
    scale = jnp.sqrt(jnp.abs(area))
    # Star-shaped about p (every triangle positive: p is `depth` inside every edge's line) and
    # winding once around it: simple and counter-clockwise, as the host's exact check finds.
    ang = jnp.arctan2(
        _cross(pa - p[None], pb - p[None]), jnp.sum((pa - p[None]) * (pb - p[None]), axis=1)
    )
    once = jnp.sum(jnp.where(valid, ang, 0.0)) < 3.0 * jnp.pi
    star_shaped = found & (depth > 1e-3 * scale) & (area > 0) & once
    w = least_norm_weights(pa, p, valid, jnp)
    new_l = star_l.at[jnp.where(valid & fwd, rows, star_l.shape[0])].set(w, mode="drop")
    new_r = star_r.at[jnp.where(valid & ~fwd, rows, star_r.shape[0])].set(w, mode="drop")
    small = jnp.sum(mine) <= MAX_SIDES
    change = fold & (n_suspects == 1)
    ok = ~other & (t < t_end) & (~fold | (n_suspects == 0) | (change & small & star_shaped))
    star_l = jnp.where(ok & change, new_l, star_l)
    star_r = jnp.where(ok & change, new_r, star_r)
    return ok, t, x, star_l, star_r
