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

from ..topology.internal import (
    STAR_LENGTH_FLOOR,
    STAR_TOL,
    image_shifts,
    kernel_centre,
    least_norm_weights,
)
from ._events import cross, first_root

#: The largest face the device answers for (its centre solves `n (n-1) (n-2) / 6` systems).
MAX_SIDES = 12


def _corners(x, e0, e1, images):
    """The edges' ends at `x` `(V, 2)` as corners of their faces: `(a, b, ar, br)`, in the left
    face's outline and the right face's (`vmjax.topology.edge_corners`; `images` the edges'
    image shifts in a periodic network, else `None`)."""
    a, b = x[e0], x[e1]
    if images is None:
        return a, b, a, b
    start, end, right = images
    a, b = a + start, b + end
    return a, b, a + right, b + right


def _stars(a, br, left, right, star_l, star_r, n_faces):
    """The faces' star points `(F, 2)` from the edges' start corners in their left faces `a`
    and end corners in their right faces `br`."""
    seg = jax.ops.segment_sum
    return seg(star_l[:, None] * a, left, num_segments=n_faces) + seg(
        star_r[:, None] * br, right, num_segments=n_faces
    )


def _margins(x, e0, e1, left, right, star_l, star_r, watch_l, watch_r, n_faces, images=None):
    """Every face's star margin at `x` `(F,)` (`vmjax.topology.internal.face_margins`)."""
    seg = jax.ops.segment_sum
    a, b, ar, br = _corners(x, e0, e1, images)
    s = _stars(a, br, left, right, star_l, star_r, n_faces)
    tri_l = cross(a - s[left], b - s[left])
    tri_r = cross(br - s[right], ar - s[right])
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


def _wound_measure(x, topo, measure, images):
    """The wound's area or perimeter at `x` (its cycle unwrapped by minimum images in a
    periodic network)."""
    w = x[topo["wound"]]
    step = jnp.roll(w, -1, axis=0) - w
    if images is not None:
        L = topo["box"][None]
        step = step - L * jnp.round(step / jnp.where(L > 0, L, 1.0))
        w = jnp.cumsum(step, axis=0) - step
    wn = w + step if images is not None else jnp.roll(w, -1, axis=0)
    if measure == "area":
        return 0.5 * jnp.sum(cross(w, wn))
    return jnp.sum(jnp.sqrt(jnp.sum((wn - w) ** 2, axis=1))) * topo["wound_scale"]


def answer_star(x0, x1, t0, t1, t_end, topo, star_l, star_r, levels, l_min, measure, hit):
    """One member's crossing of the fold watch over the step `x0 -> x1` (`(V, 2)`, times
    `t0 -> t1`), answered as the host would: where it is, and whether the device can go on.

    `topo` holds the member's own topology arrays (`edges`, `left`, `right`, `t1_ok`, `wound`,
    `watch_left`, `watch_right`, `n_cells` as the wound's face), `star_l`, `star_r` its star
    weights, `levels` its `(close, open, m0, t_open)` (the opening level armed from `t_open`),
    `hit` the tolerance that recognises a condition (`_stop_mask`'s).

    **Returns:** `(ok, t, x, star_l, star_r)`: `ok` when the member may go on from `(t, x)`
    with the new weights (no condition but the fold watch's at the crossing, and at most one
    face at zero, which is simple and star-shaped about its new point).
    """
    e0, e1 = topo["edges"][:, 0], topo["edges"][:, 1]
    left, right, n_c = topo["left"], topo["right"], topo["n_cells"]
    n_f = n_c + 2
    dtype = x0.dtype
    images = None
    if topo.get("box") is not None:  # a periodic network: the faces' corners unwrapped
        images = image_shifts(topo["offsets"], topo["frame_left"], topo["frame_right"], topo["box"])
    # The crossing: the first root of every watched star triangle on the step's interpolant
    # (the step's displacements `u` are the same in every image).
    u = x1 - x0
    a0, b0, ar0, br0 = _corners(x0, e0, e1, images)
    ua, ub = u[e0], u[e1]
    s0 = _stars(a0, br0, left, right, star_l, star_r, n_f)
    su = _stars(ua, ub, left, right, star_l, star_r, n_f)
    l2 = jnp.sum((b0 - a0) ** 2, axis=1)
    roots = []
    for side, first, second, uf, us, watch in (
        (left, a0, b0, ua, ub, topo["watch_left"]),
        (right, br0, ar0, ub, ua, topo["watch_right"]),
    ):
        p0, p1 = first - s0[side], uf - su[side]
        q0, q1 = second - s0[side], us - su[side]
        r = first_root(cross(p0, q0), cross(p0, q1) + cross(p1, q0), cross(p1, q1), jnp)
        roots.append(jnp.min(jnp.where(watch & (l2 > 0), r, jnp.inf)))
    s = jnp.minimum(roots[0], roots[1])
    s = jnp.where(jnp.isfinite(s), s, 1.0).astype(dtype)
    t = t0 + s * (t1 - t0)
    c = jnp.where(t1 == t0, 0.0, (t - t0) / jnp.where(t1 == t0, 1.0, t1 - t0)).astype(dtype)
    x = x0 + c * (x1 - x0)
    # The conditions there (`_stop_mask`): the wound's levels and a T1 edge go to the host.
    close, opn, m0, t_open = levels
    m = _wound_measure(x, topo, measure, images)
    other = ((m - close) / m0 <= hit) | (jnp.maximum((opn - m) / m0, t_open - t) <= hit)
    a, b, ar, br = _corners(x, e0, e1, images)
    d = b - a
    l2 = jnp.min(jnp.where(topo["t1_ok"], jnp.sum(d * d, axis=1), jnp.inf))
    other |= (l2 - l_min * l_min) / (l_min * l_min) <= hit
    margins = _margins(
        x, e0, e1, left, right, star_l, star_r, topo["watch_left"], topo["watch_right"], n_f,
        images,
    )[: n_c + 1]  # fmt: skip
    fold = jnp.min(margins) <= hit
    suspects = margins <= STAR_TOL
    n_suspects = jnp.sum(suspects)
    f = jnp.argmax(suspects).astype(left.dtype)
    # The face's directed edges (as many as its sides), its kernel's centre and new weights.
    mine = (left == f) | (right == f)
    rows = jnp.nonzero(mine, size=MAX_SIDES, fill_value=0)[0]
    valid = jnp.arange(MAX_SIDES) < jnp.sum(mine)
    fwd = left[rows] == f
    pa = jnp.where(fwd[:, None], a[rows], br[rows])  # the face's corners, edge by edge
    pb = jnp.where(fwd[:, None], b[rows], ar[rows])
    if images is not None:  # relative to a corner, as the host's `Network.outline(local=True)`
        pa, pb = pa - pa[0][None], pb - pa[0][None]
    p, depth, found = kernel_centre(pa, pb, valid, jnp)
    area = 0.5 * jnp.sum(jnp.where(valid, cross(pa, pb), 0.0))
    scale = jnp.sqrt(jnp.abs(area))
    # Star-shaped about p (every triangle positive: p is `depth` inside every edge's line) and
    # winding once around it: simple and counter-clockwise, as the host's exact check finds.
    ang = jnp.arctan2(
        cross(pa - p[None], pb - p[None]), jnp.sum((pa - p[None]) * (pb - p[None]), axis=1)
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
