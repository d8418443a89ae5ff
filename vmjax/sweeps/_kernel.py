"""The fixed-step round of a sweep: explicit Euler on the whole batch at once, batch last.

For a fixed step the round does not need diffrax's `diffeqsolve` machinery (an `Event` with a
root find, `SubSaveAt(fn=...)`, per-member bookkeeping under `vmap`): it is one
`lax.while_loop` of `diffrax.Euler().step`, with `diffrax.ConstantStepSize` choosing the step
ends, on positions laid out `(V, 2, B)` (batch last). At every step the stop conditions of
`vmjax.dynamics.segment_impl` (closure, opening, the shortest T1-eligible edge at `l_min`, a
face's star margin at zero) are checked by their signs only; a member whose condition crossed
zero stops with the step that crossed it, whose two ends the round returns: the host locates
the exact crossing on that step's linear interpolant and recognises the stop there
(`vmjax.sweeps._events`), and records the trace from the round's track of the wound.

The controller's state is carried from round to round on the host (`diffrax.ConstantStepSize`
state, opaque here), so a round boundary is invisible: a member takes the steps `simulate`'s
segment would, whatever `steps_per_round`.

Forces are `jax.grad` of Eq. 3 on unique edges in this layout (one scatter of the shoelace
terms and lengths into the faces; the fold watch's star points in a second one, outside the
gradient).
Layouts: with `shared`, one topology serves every member (gathers fetch rows of `2 B`
contiguous values per index); otherwise each member has its own topology, addressed as one
flat network with vertex `v` of member `b` at `v B + b`. `docs/sweep.md` has the measurements.
"""

from __future__ import annotations

from typing import NamedTuple

import diffrax
import jax
import jax.numpy as jnp
import numpy as np

__all__ = ["FixedStepConfig", "clip_floor", "fixed_step_round"]


class FixedStepConfig(NamedTuple):
    """Static configuration of a fixed-step round (hashable: part of the jit cache key)."""

    dt: float
    steps: int  # steps per round at most
    measure: str  # "area" or "perimeter"
    use_t1: bool
    watch_folds: bool
    n_cells: int  # C (faces C + 2: cells, wound, dummy)
    n_vertices: int
    shared: bool


def _sqrt0(l2):
    """`sqrt(l2)` and `1 / sqrt(l2)`, both 0 where `l2 == 0` (as `vmjax._util.safe_sqrt`)."""
    ok = l2 > 0
    ln = jnp.sqrt(jnp.where(ok, l2, 1.0))
    return jnp.where(ok, ln, 0.0), jnp.where(ok, 1.0 / ln, 0.0)


class _Batch:
    """The batch's topology with the gathers and scatters of its layout.

    Positions are `(V, 2, B)`: vertex first, then the coordinate, the batch last, so that the
    gathers and scatters at edge ends move contiguous rows of `2 B` values (measured fastest
    under XLA on a CPU, `docs/sweep.md`); per-edge and per-face values are `(E, B)`, `(F, B)`.
    """

    def __init__(self, cfg: FixedStepConfig, topo: dict, n_b: int):
        self.cfg, self.n_b = cfg, n_b
        self.n_f = cfg.n_cells + 2
        self.n_v = cfg.n_vertices
        if cfg.shared:
            e = topo["edges"]
            self.e0, self.e1 = e[:, 0], e[:, 1]
            self.left, self.right = topo["left"], topo["right"]
            self.wound = topo["wound"]
            col = lambda a: a[:, None]  # noqa: E731  (per-edge/cell/vertex values against B)
        else:
            # Member b's vertex v is v B + b, its face f is f B + b.
            off = jnp.arange(n_b, dtype=jnp.int32)
            flat = lambda idx: idx.T * n_b + off[None]  # noqa: E731  ((B, n) -> (n, B))
            e = topo["edges"]
            self.e0, self.e1 = flat(e[:, :, 0]), flat(e[:, :, 1])
            self.left, self.right = flat(topo["left"]), flat(topo["right"])
            self.wound = flat(topo["wound"])
            col = lambda a: a.T  # noqa: E731
        self.wound_scale = topo["wound_scale"]
        self.inv_A0 = col(topo["inv_A0"])
        self.inv_sqrt_A0 = col(topo["inv_sqrt_A0"])
        self.mobile = col(topo["mobile"])[:, None, :]
        self.t1_ok = col(topo["t1_ok"])
        self.star_left, self.star_right = col(topo["star_left"]), col(topo["star_right"])
        self.watch_left, self.watch_right = col(topo["watch_left"]), col(topo["watch_right"])

    # -- gathers and scatters of the layout (the rows of one scatter or gather move together)
    def at(self, y, idx):
        """Positions `y` `(V, 2, B)` at vertex indices `idx` of the layout: `(n, 2, B)`."""
        if self.cfg.shared:
            return y[idx]
        return jnp.stack([y[:, i].reshape(-1)[idx] for i in range(2)], axis=1)

    def _scatter(self, values, idx, n):
        """Sums of rows `values` `(m, r, B)` into `n` slots by `idx`: `(n, r, B)`."""
        seg = jax.ops.segment_sum
        if self.cfg.shared:
            return seg(values, idx, num_segments=n)
        idx = idx.reshape(-1)
        rows = [values[:, j].reshape(-1) for j in range(values.shape[1])]
        return jnp.stack([seg(v, idx, num_segments=n * self.n_b).reshape(n, -1) for v in rows], 1)

    def to_faces(self, left, right):
        """Sums of per-edge rows `(E, r, B)` into the left and right faces: `(F, r, B)`."""
        sides = jnp.concatenate([self.left, self.right])
        return self._scatter(jnp.concatenate([left, right]), sides, self.n_f)

    def of_faces(self, table):
        """Per-face rows `table` `(F, r, B)` at each edge's left and right face: `(E, r, B)`."""
        if self.cfg.shared:
            return table[self.left], table[self.right]
        flat = [table[:, j].reshape(-1) for j in range(table.shape[1])]
        return tuple(jnp.stack([v[idx] for v in flat], axis=1) for idx in (self.left, self.right))

    def to_vertices(self, ga, gb):
        """Sum of per-edge vectors `(E, 2, B)` at the edges' start and end vertices."""
        ends = jnp.concatenate([self.e0, self.e1])
        return self._scatter(jnp.concatenate([ga, gb]), ends, self.n_v)


def _cross(p, q):
    """`p x q` of points `(n, 2, B)`: `(n, B)`."""
    return p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]


class _Geometry(NamedTuple):
    a: jax.Array  # (E, 2, B) start vertices of the edges
    b: jax.Array  # (E, 2, B) end vertices
    cross: jax.Array  # (E, B) shoelace term a x b
    d: jax.Array  # (E, 2, B) b - a
    l2: jax.Array  # (E, B) squared lengths


def _geometry(bt: _Batch, y) -> _Geometry:
    # Both ends in one gather: under `jax.grad` its transpose is one scatter into the vertices.
    ab = bt.at(y, jnp.concatenate([bt.e0, bt.e1]))
    a, b = ab[: bt.e0.shape[0]], ab[bt.e0.shape[0] :]
    d = b - a
    return _Geometry(a, b, _cross(a, b), d, d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])


def _energy(bt: _Batch, y, par):
    """Eq. 3 summed over the batch's members (each member's gradient is its own), and, as
    auxiliary values, the faces' star points (fold watch) and the unique-edge geometry."""
    cfg = bt.cfg
    gamma, p0, lam, k = par
    c = cfg.n_cells
    g = _geometry(bt, y)
    ln, _ = _sqrt0(g.l2)
    rows_l, rows_r = [g.cross, ln], [-g.cross, ln]
    if cfg.watch_folds:  # the faces' star points ride along in the same scatter
        a, b = jax.lax.stop_gradient(g.a), jax.lax.stop_gradient(g.b)
        rows_l += [bt.star_left * a[:, 0], bt.star_left * a[:, 1]]
        rows_r += [bt.star_right * b[:, 0], bt.star_right * b[:, 1]]
    sums = bt.to_faces(jnp.stack(rows_l, axis=1), jnp.stack(rows_r, axis=1))
    area, perim = 0.5 * sums[:, 0], sums[:, 1]
    e = 0.5 * k[None] * (area[:c] * bt.inv_A0 - 1.0) ** 2
    e = e + 0.5 * gamma[None] * (perim[:c] * bt.inv_sqrt_A0 - p0[None]) ** 2
    energy = jnp.sum(e) + jnp.sum(lam * bt.wound_scale * perim[c])
    stars = jax.lax.stop_gradient(sums[:, 2:]) if cfg.watch_folds else None
    return energy, (jax.tree.map(jax.lax.stop_gradient, g), stars)


def _step(bt: _Batch, y, par, levels, l_min):
    """The forces `-dF/dr` of every member, `(V, 2, B)`, by `jax.grad` of `_energy`, and values
    `(3, B)` with the signs of `segment_impl`'s stop conditions (the wound's levels, the shortest
    T1-eligible edge, the fold watch; `inf` where not watched): the event's condition, their
    minimum, is positive while none is met. Also the wound's vertex cycle.

    The signs reuse the energy's unique-edge geometry; the margins enter without their positive
    factors (the fold watch's star triangles without their normalisation), since the event
    watches signs only.
    """
    cfg = bt.cfg
    grad, (g, stars) = jax.grad(lambda v: _energy(bt, v, par), has_aux=True)(y)
    forces = -grad * bt.mobile
    close, opn, m0 = levels
    p, q = _wound(bt, y)
    m = _wound_measures(bt, p, q)[0 if cfg.measure == "area" else 1]
    inf = jnp.full_like(m, jnp.inf)
    signs = [jnp.minimum((m - close) / m0, (opn - m) / m0), inf, inf]
    if cfg.use_t1:
        l2 = jnp.min(jnp.where(bt.t1_ok, g.l2, jnp.inf), axis=0)
        signs[1] = (l2 - l_min * l_min) / (l_min * l_min)
    if cfg.watch_folds:
        at_l, at_r = bt.of_faces(stars)
        d = g.d
        tri_l = g.cross - (at_l[:, 0] * d[:, 1] - at_l[:, 1] * d[:, 0])
        tri_r = -g.cross + (at_r[:, 0] * d[:, 1] - at_r[:, 1] * d[:, 0])
        ok = g.l2 > 0
        signs[2] = jnp.minimum(
            jnp.min(jnp.where(bt.watch_left & ok, tri_l, jnp.inf), axis=0),
            jnp.min(jnp.where(bt.watch_right & ok, tri_r, jnp.inf), axis=0),
        )
    return forces, jnp.stack(signs), p


def _wound(bt: _Batch, y):
    """The wound's vertex cycle `(W, 2, B)` and the next vertex of each."""
    p = bt.at(y, bt.wound)
    return p, jnp.roll(p, -1, axis=0)


def _wound_measures(bt: _Batch, p, q):
    """Area and perimeter of wound cycles `p` (next vertices `q`): `vmjax.physics.wound_measures`
    with the batch last."""
    area = 0.5 * jnp.sum(_cross(p, q), axis=0)
    d = q - p
    perim = jnp.sum(_sqrt0(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])[0], axis=0)
    return area, perim * bt.wound_scale


def fixed_step_round(cfg: FixedStepConfig, solver, controller):
    """The round of one device's share of the batch, as a function of
    `(scalars, topology, y, state, ctrl, fresh)`:

    - `scalars`: `(t_max, t_clip, l_min, k_exit)` (`t_clip`: `t_max` less 100 ulps, where
      diffrax rounds a step's end to `t_max`; `k_exit`: the round ends once this many members
      have stopped); `topology`: dict of the topology leaves (batched on their first axis
      unless `cfg.shared`);
    - per member (first axis): positions `y` `(B, 2, V)`, `state` `(B, 9)`: time, next step
      end, closure and opening levels, measure scale, gamma, p0, lambda_W and k; the step
      controller's state `ctrl` (a pytree of `(B,)` leaves) and `fresh` (a new segment starts
      at the time: the controller is initialised there).

    `solver` must be `diffrax.Euler()` and `controller` a `diffrax.ConstantStepSize()`.

    **Returns:** a dict, per member (first axis): the new `y` and the state before the last
    step, `y_prev` (a stopped member's last step goes from `y_prev` to `y`); `times` `(B, 3)`:
    the time, the time before the last step and the next step's end; `ctrl`; `flags` `(B, 6)`:
    steps taken, stopped on a condition, which conditions were met at the stop (the wound's
    levels, a T1 edge, the fold watch), and the round's iterations `n` on this device; the
    track `track_t` `(B, S)` and `track_w` `(B, S, W, 2)`: the time and the wound's vertices
    at the start of each of the `n` iterations, from which the host records the trace
    (`record_track`).
    """
    if not isinstance(solver, diffrax.Euler):
        raise ValueError(f"the fixed-step round needs diffrax.Euler, got {type(solver).__name__}")
    # Euler evaluates the field once per step, at the step's start, where the forces have just
    # been computed with the stop conditions (they share the geometry): the term's field is
    # those forces, passed as `args`.
    terms = diffrax.ODETerm(lambda t, y, forces: forces)
    error_order = solver.error_order(terms)
    n_steps_max = cfg.steps

    def sweep_round(scalars, topo, y, state, ctrl, fresh):
        t_max, t_clip, l_min = scalars[0], scalars[1], scalars[2]
        k_exit = scalars[3].astype(jnp.int32)
        y = jnp.transpose(y, (2, 1, 0))  # (B, 2, V) -> (V, 2, B)
        n_b = y.shape[-1]
        bt = _Batch(cfg, topo, n_b)
        state = state.T
        t, t_next = state[0], state[1]
        levels = (state[2], state[3], state[4])
        par = (state[5], state[6], state[7], state[8])
        dtype = y.dtype
        # Per-member times meet the states `(V, 2, B)` in diffrax's solver and controller as
        # `(1, 1, B)` (explicit ranks); they are `(B,)` elsewhere.
        m3 = lambda v: v[None, None]  # noqa: E731
        # A new segment: the controller starts there, as diffeqsolve's would.
        t_first, ctrl0 = controller.init(terms, m3(t), t_max, y, cfg.dt, None, solver.func, None)
        ctrl0 = jax.tree.map(lambda a: jnp.broadcast_to(a, (1, 1, n_b)), ctrl0)
        ctrl = jax.tree.map(lambda a, b: jnp.where(m3(fresh), a, m3(b)), ctrl0, ctrl)
        t_next = jnp.where(fresh, jnp.minimum(t_first[0, 0], t_max), t_next)

        def body(c):
            forces, signs, w = _step(bt, c["y"], par, levels, l_min)
            sign = jnp.min(signs, axis=0)
            i = c["i"]
            track_t = jax.lax.dynamic_update_index_in_dim(c["track_t"], c["t"], i, 0)
            track_w = jax.lax.dynamic_update_index_in_dim(c["track_w"], w, i, 0)
            check = c["run"] & c["pending"]
            # diffrax's test for a terminating event: the condition went from > 0 to <= 0.
            crossed = check & (jnp.sign(c["sign"]) > 0) & (jnp.sign(sign) <= 0)
            finished = check & ~crossed & (c["t"] >= t_max)
            run = c["run"] & ~crossed & ~finished
            n_stopped = c["n_stopped"] + jnp.sum(crossed | finished, dtype=jnp.int32)
            go = run & (i < n_steps_max) & (n_stopped < k_exit)
            # One Euler step of every member (kept where `go`; a `lax.cond` skipping it when
            # no member goes on costs more than it saves), by diffrax's solver, the step's end
            # by its controller (and rounded to t_max as diffeqsolve does).
            t0, t1 = m3(c["t"]), m3(c["t_next"])
            y1 = solver.step(terms, t0, t1, c["y"], forces, None, False)[0]
            _, t1, t2, _, ctrl1, _ = controller.adapt_step_size(
                t0, t1, c["y"], y1, forces, None, error_order, c["ctrl"]
            )
            t1, t2 = jnp.minimum(t1[0, 0], t_max), t2[0, 0]
            t2 = jnp.where(t2 > t_clip, t_max, t2)
            sel = lambda new, old: jnp.where(go, new, old)  # noqa: E731
            sel3 = lambda new, old: jnp.where(m3(go), new, old)  # noqa: E731
            return dict(
                i=i + 1,
                y_prev=sel3(c["y"], c["y_prev"]),
                y=sel3(y1, c["y"]),
                t_prev=sel(c["t"], c["t_prev"]),
                t=sel(t1, c["t"]),
                t_next=sel(t2, c["t_next"]),
                ctrl=jax.tree.map(sel3, ctrl1, c["ctrl"]),
                sign=sel(sign, c["sign"]),
                pending=go,
                run=run,
                # Which conditions are met at the step's end (the host locates those).
                met=jnp.where(crossed[None], signs <= 0, c["met"]),
                n_steps=c["n_steps"] + go.astype(jnp.int32),
                n_stopped=n_stopped,
                track_t=track_t,
                track_w=track_w,
            )

        n_w = bt.wound.shape[0]
        init = dict(
            i=jnp.asarray(0, jnp.int32),
            y_prev=y,
            y=y,
            t_prev=t,
            t=t,
            t_next=t_next,
            ctrl=ctrl,
            sign=jnp.zeros(n_b, dtype),
            pending=jnp.zeros(n_b, bool),
            run=t < t_max,
            met=jnp.zeros((3, n_b), bool),
            n_steps=jnp.zeros(n_b, jnp.int32),
            n_stopped=jnp.asarray(0, jnp.int32),
            track_t=jnp.zeros((n_steps_max + 1, n_b), dtype),
            track_w=jnp.zeros((n_steps_max + 1, n_w, 2, n_b), dtype),
        )
        c = jax.lax.while_loop(lambda c: (c["i"] == 0) | jnp.any(c["pending"]), body, init)
        stopped = jnp.any(c["met"], axis=0)
        n_iter = jnp.broadcast_to(c["i"], (n_b,))
        flags = [c["n_steps"][None], stopped[None], c["met"], n_iter[None]]
        flags = jnp.concatenate([f.astype(jnp.int32) for f in flags])
        return dict(
            y=jnp.transpose(c["y"], (2, 1, 0)),
            y_prev=jnp.transpose(c["y_prev"], (2, 1, 0)),
            times=jnp.stack([c["t"], c["t_prev"], c["t_next"]], axis=1),
            ctrl=jax.tree.map(lambda a: a[0, 0], c["ctrl"]),
            flags=flags.T,  # steps, stopped, the conditions met, the round's iterations
            track_t=c["track_t"].T,
            track_w=jnp.transpose(c["track_w"], (3, 0, 1, 2)),
        )

    return sweep_round


def clip_floor(t_max: float, np_dtype) -> np.ndarray:
    """`t_max` less 100 ulps: diffrax rounds a step's end above it to `t_max`."""
    t = np.asarray(t_max, dtype=np_dtype)
    for _ in range(100):
        t = np.nextafter(t, np.asarray(-np.inf, dtype=np_dtype))
    return t
