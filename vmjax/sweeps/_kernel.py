"""The fixed-step round of a sweep: explicit Euler on the whole batch at once, batch last.

For a fixed step the round does not need diffrax's `diffeqsolve` machinery (an `Event` with a
root find, `SubSaveAt(fn=...)`, per-member bookkeeping under `vmap`): it is one
`lax.while_loop` of `diffrax.Euler().step`, with `diffrax.ConstantStepSize` choosing the step
ends, on positions laid out `(V, 2, B)` (batch last). At every step the stop conditions of
`vmjax.dynamics.internal.segment_impl` (closure, opening, the shortest T1-eligible edge at
`l_min`, a
face's star margin at zero) are checked by their signs only; a member whose condition crossed
zero stops with the step that crossed it, whose two ends the round returns: the host locates
the exact crossing on that step's linear interpolant and recognises the stop there
(`vmjax.sweeps._events`), and records the trace from the round's track of the wound.

The controller's state is carried from round to round on the host (`diffrax.ConstantStepSize`
state, opaque here), so a round boundary is invisible: a member takes the steps `simulate`'s
segment would, whatever `steps_per_round`. Each member has its own step (`RoundState.dt`) and
keeps the largest local error estimate of its steps (`step_error`, the accuracy watch of
`vmjax.dynamics._watch`); a crossing of the fold watch alone is answered inside the loop
(`vmjax.sweeps._stars`): the member goes on from there with its face's new star point.

Forces are `jax.grad` of Eq. 3 on unique edges in this layout (one scatter of the shoelace
terms and lengths into the faces; the fold watch's star points in a second one, outside the
gradient).
Layouts: with `shared`, one topology serves every member (gathers fetch rows of `2 B`
contiguous values per index); otherwise each member has its own topology, addressed as one
flat network with vertex `v` of member `b` at `v B + b`. `docs/sweep.md` has the measurements.
Periodic networks (`docs/periodic.md`) take their faces' corners with the edges' image shifts
(`vmjax.topology.image_shifts`) and the wound's cycle unwrapped by minimum images.
"""

from __future__ import annotations

import copy
import functools
from typing import NamedTuple

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ..physics import AbstractTension
from ..topology.internal import PERIODIC_FIELDS, image_shifts
from ._stars import answer_star


class RoundState(eqx.Module):
    """What a round reads of every member, by name (arrays with the members on the first
    axis; numpy buffers on the host, updated in place between rounds).

    **Fields:** `t` (the member's time), `t_next` (the next step's end, fixed-step rounds),
    `t_end` (the end of its current segment: `t_max`) and `t_clip` (`t_end` less 100 ulps,
    where diffrax rounds a step's end to `t_end`), `t_open` (when its open stop is armed: a
    tension profile's `t_settled`, `-inf` for a constant; `open_margin`), `dt` (its Euler
    step: the accuracy watch may have refined it), the
    wound's `close` and `open` levels and its measure scale `m0`, the model's `gamma`, `p0`
    and `k`, `tension`: the wound tension as an `AbstractTension`
    whose leaves carry the members' axis (a constant lambda_W is the `Ramp` from lambda_W to
    lambda_W, which equals it exactly), and `star_ok`: whether the device may answer the
    member's fold-watch crossings (`vmjax.sweeps._stars`; none of its faces is out of the
    watch).
    """

    t: jax.Array
    t_next: jax.Array
    t_end: jax.Array
    t_clip: jax.Array
    t_open: jax.Array
    dt: jax.Array
    close: jax.Array
    open: jax.Array
    m0: jax.Array
    gamma: jax.Array
    p0: jax.Array
    k: jax.Array
    tension: AbstractTension
    star_ok: jax.Array


def tension_values(state: RoundState, t):
    """Every member's lambda_W at its time `t` `(B,)`."""
    return jax.vmap(lambda prof, ti: prof(ti))(state.tension, t)


class FixedStepConfig(NamedTuple):
    """Static configuration of a fixed-step round (hashable: part of the jit cache key; the
    step `dt` is each member's, in its `RoundState`)."""

    steps: int  # steps per round at most
    measure: str  # "area" or "perimeter"
    use_t1: bool
    watch_folds: bool
    n_cells: int  # C (faces C + 2: cells, wound, dummy)
    n_vertices: int
    shared: bool
    # Fold-watch crossings answered on the device per iteration and device (0: none;
    # `vmjax.sweeps._stars`): the flat layout only.
    device_stars: int = 0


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
        # A periodic batch: the edges' image shifts `(E, 2, B)` (`(E, 2, 1)` shared) and the
        # box `(1, 2, B)`; `None` for fixed rings.
        self.images = self.box = None
        if topo.get("box") is not None:
            shifts = image_shifts(
                topo["offsets"], topo["frame_left"], topo["frame_right"], topo["box"]
            )
            if cfg.shared:
                self.images = tuple(v[:, :, None] for v in shifts)
                self.box = topo["box"][None, :, None]
            else:
                self.images = tuple(jnp.transpose(v, (1, 2, 0)) for v in shifts)
                self.box = topo["box"].T[None]

    def with_stars(self, star_left, star_right) -> _Batch:
        """This batch with other star weights `(E, B)` (the round's own, in its loop)."""
        new = copy.copy(self)
        new.star_left, new.star_right = star_left, star_right
        return new

    # -- gathers and scatters of the layout (the rows of one scatter or gather move together:
    # in the flat layout, member b's entry of vertex or face i is row i B + b of a `(n B, r)`
    # table, so that a gather or scatter moves its `r` values at once, 1.6x faster than `r`
    # scalar ones, `docs/sweep.md`)
    def _rows(self, values):
        """`(n, r, B)` as the flat layout's table `(n B, r)`."""
        n, r, b = values.shape
        return jnp.transpose(values, (0, 2, 1)).reshape(n * b, r)

    def _unrows(self, rows, n):
        """A flat table `(n B, r)` as `(n, r, B)`."""
        return jnp.transpose(rows.reshape(n, self.n_b, -1), (0, 2, 1))

    def at(self, y, idx):
        """Positions `y` `(V, 2, B)` at vertex indices `idx` of the layout: `(n, 2, B)`."""
        if self.cfg.shared:
            return y[idx]
        return jnp.transpose(self._rows(y)[idx], (0, 2, 1))

    def _scatter(self, values, idx, n):
        """Sums of rows `values` `(m, r, B)` into `n` slots by `idx`: `(n, r, B)`."""
        seg = jax.ops.segment_sum
        if self.cfg.shared:
            return seg(values, idx, num_segments=n)
        out = seg(self._rows(values), idx.reshape(-1), num_segments=n * self.n_b)
        return self._unrows(out, n)

    def to_faces(self, left, right):
        """Sums of per-edge rows `(E, r, B)` into the left and right faces: `(F, r, B)`."""
        sides = jnp.concatenate([self.left, self.right])
        return self._scatter(jnp.concatenate([left, right]), sides, self.n_f)

    def of_faces(self, table):
        """Per-face rows `table` `(F, r, B)` at each edge's left and right face: `(E, r, B)`."""
        if self.cfg.shared:
            return table[self.left], table[self.right]
        rows = self._rows(table)
        return tuple(jnp.transpose(rows[idx], (0, 2, 1)) for idx in (self.left, self.right))

    def to_vertices(self, ga, gb):
        """Sum of per-edge vectors `(E, 2, B)` at the edges' start and end vertices."""
        ends = jnp.concatenate([self.e0, self.e1])
        return self._scatter(jnp.concatenate([ga, gb]), ends, self.n_v)


def _cross(p, q):
    """`p x q` of points `(n, 2, B)`: `(n, B)`."""
    return p[:, 0] * q[:, 1] - p[:, 1] * q[:, 0]


class _Geometry(NamedTuple):
    a: jax.Array  # (E, 2, B) start vertices of the edges (corners of their left faces)
    b: jax.Array  # (E, 2, B) end vertices
    cross: jax.Array  # (E, B) shoelace term a x b (left face)
    d: jax.Array  # (E, 2, B) b - a
    l2: jax.Array  # (E, B) squared lengths
    cross_r: jax.Array  # (E, B) the right face's shoelace term (-cross with a fixed ring)
    right: jax.Array | None  # (E, 2, B) the right face's corners less the left's (periodic)


def _geometry(bt: _Batch, y) -> _Geometry:
    # Both ends in one gather: under `jax.grad` its transpose is one scatter into the vertices.
    ab = bt.at(y, jnp.concatenate([bt.e0, bt.e1]))
    a, b = ab[: bt.e0.shape[0]], ab[bt.e0.shape[0] :]
    right = None
    if bt.images is not None:  # the corners of the faces' unwrapped outlines
        start, end, right = bt.images
        a, b = a + start, b + end
    d = b - a
    cross = _cross(a, b)
    # The right face's corners are the left's shifted by `right`: (b + s) x (a + s).
    cross_r = -cross if right is None else -cross + _cross(d, right)
    return _Geometry(a, b, cross, d, d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1], cross_r, right)


def _energy(bt: _Batch, y, par):
    """Eq. 3 summed over the batch's members (each member's gradient is its own), and, as
    auxiliary values, the faces' star points (fold watch) and the unique-edge geometry.
    `par` is `(gamma, p0, lambda_W, k)` per member (lambda_W at the member's time)."""
    cfg = bt.cfg
    gamma, p0, lam, k = par
    c = cfg.n_cells
    g = _geometry(bt, y)
    ln, _ = _sqrt0(g.l2)
    rows_l, rows_r = [g.cross, ln], [g.cross_r, ln]
    if cfg.watch_folds:  # the faces' star points ride along in the same scatter
        a, b = jax.lax.stop_gradient(g.a), jax.lax.stop_gradient(g.b)
        if g.right is not None:  # the right face's corner
            b = b + g.right
        rows_l += [bt.star_left * a[:, 0], bt.star_left * a[:, 1]]
        rows_r += [bt.star_right * b[:, 0], bt.star_right * b[:, 1]]
    sums = bt.to_faces(jnp.stack(rows_l, axis=1), jnp.stack(rows_r, axis=1))
    area, perim = 0.5 * sums[:, 0], sums[:, 1]
    e = 0.5 * k[None] * (area[:c] * bt.inv_A0 - 1.0) ** 2
    e = e + 0.5 * gamma[None] * (perim[:c] * bt.inv_sqrt_A0 - p0[None]) ** 2
    energy = jnp.sum(e) + jnp.sum(lam * bt.wound_scale * perim[c])
    stars = jax.lax.stop_gradient(sums[:, 2:]) if cfg.watch_folds else None
    return energy, (jax.tree.map(jax.lax.stop_gradient, g), stars)


def _step(bt: _Batch, y, t, par, levels, l_min):
    """The forces `-dF/dr` of every member, `(V, 2, B)`, by `jax.grad` of `_energy`, and values
    `(3, B)` at the members' times `t` with the signs of `segment_impl`'s stop conditions (the
    wound's levels, the opening one armed from `t_open`, the shortest
    T1-eligible edge, the fold watch; `inf` where not watched): the event's condition, their
    minimum, is positive while none is met. Also the wound's vertex cycle.

    The signs reuse the energy's unique-edge geometry; the margins enter without their positive
    factors (the fold watch's star triangles without their normalisation), since the event
    watches signs only.
    """
    cfg = bt.cfg
    grad, (g, stars) = jax.grad(lambda v: _energy(bt, v, par), has_aux=True)(y)
    forces = -grad * bt.mobile
    close, opn, m0, t_open = levels
    p, q = _wound(bt, y)
    m = _wound_measures(bt, p, q)[0 if cfg.measure == "area" else 1]
    inf = jnp.full_like(m, jnp.inf)
    # The opening level is armed from `t_open` on (`vmjax.dynamics.internal.open_margin`).
    signs = [jnp.minimum((m - close) / m0, jnp.maximum((opn - m) / m0, t_open - t)), inf, inf]
    if cfg.use_t1:
        l2 = jnp.min(jnp.where(bt.t1_ok, g.l2, jnp.inf), axis=0)
        signs[1] = (l2 - l_min * l_min) / (l_min * l_min)
    if cfg.watch_folds:
        at_l, at_r = bt.of_faces(stars)
        d = g.d
        tri_l = g.cross - (at_l[:, 0] * d[:, 1] - at_l[:, 1] * d[:, 0])
        tri_r = g.cross_r + (at_r[:, 0] * d[:, 1] - at_r[:, 1] * d[:, 0])
        ok = g.l2 > 0
        signs[2] = jnp.minimum(
            jnp.min(jnp.where(bt.watch_left & ok, tri_l, jnp.inf), axis=0),
            jnp.min(jnp.where(bt.watch_right & ok, tri_r, jnp.inf), axis=0),
        )
    return forces, jnp.stack(signs), p


def _wound(bt: _Batch, y):
    """The wound's vertex cycle `(W, 2, B)` and the next vertex of each (periodic: its corners
    relative to the first, unwrapped by minimum images, `vmjax.physics.wound_corners`)."""
    p = bt.at(y, bt.wound)
    if bt.box is None:
        return p, jnp.roll(p, -1, axis=0)
    L = bt.box
    step = jnp.roll(p, -1, axis=0) - p
    step = step - L * jnp.round(step / jnp.where(L > 0, L, 1.0))
    rel = jnp.cumsum(step, axis=0) - step
    return rel, rel + step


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

    - `scalars`: `(l_min, k_exit)` (`k_exit`: the round ends once this many members have
      stopped); `topology`: dict of the topology leaves (batched on their first axis unless
      `cfg.shared`);
    - per member (first axis): positions `y` `(B, 2, V)`, `state` a `RoundState` (its time,
      next step end, segment end, step, levels and parameters); the step controller's state
      `ctrl` (a pytree of `(B,)` leaves) and `fresh` (a new segment starts at the time: the
      controller is initialised there).

    `solver` must be `diffrax.Euler()` and `controller` a `diffrax.ConstantStepSize()`.

    **Returns:** a dict, per member (first axis): the new `y` and the state before the last
    step, `y_prev` (a stopped member's last step goes from `y_prev` to `y`); `times` `(B, 3)`:
    the time, the time before the last step and the next step's end; `ctrl`; `flags` `(B, 7)`:
    steps taken, stopped on a condition, which conditions were met at the stop (the wound's
    levels, a T1 edge, the fold watch), the round's iterations `n` on this device and the
    fold-watch crossings answered on the device (`vmjax.sweeps._stars`); `watch`, the largest
    local error estimate of its steps (`step_error`); with `cfg.device_stars`, its star
    weights `star_left`, `star_right` `(B, E)`; the track `track_t` `(B, S)` and `track_w`
    `(B, S, W, 2)`: the time and the wound's vertices at the start of each of the `n`
    iterations, from which the host records the trace (`record_track`).
    """
    if not isinstance(solver, diffrax.Euler):
        raise ValueError(f"the fixed-step round needs diffrax.Euler, got {type(solver).__name__}")
    if cfg.device_stars and (cfg.shared or not cfg.watch_folds):
        raise ValueError("device star points need the flat layout and the fold watch")

    def sweep_round(scalars, topo, y, state: RoundState, ctrl, fresh):
        rnd = _Round(cfg, solver, controller, scalars, topo, y, state)
        c = jax.lax.while_loop(
            lambda c: (c["i"] == 0) | jnp.any(c["pending"]), rnd.body, rnd.init(ctrl, fresh)
        )
        return rnd.outputs(c)

    return sweep_round


def _m3(v):
    """Per-member values `(B,)` as `(1, 1, B)`, where they meet states `(V, 2, B)` in diffrax's
    solver and controller (explicit ranks)."""
    return v[None, None]


class _Round:
    """One round's loop (`fixed_step_round`): its set-up, iteration and outputs."""

    def __init__(self, cfg, solver, controller, scalars, topo, y, state: RoundState):
        self.cfg, self.solver, self.controller = cfg, solver, controller
        # Euler evaluates the field once per step, at the step's start, where the forces have
        # just been computed with the stop conditions (they share the geometry): the term's
        # field is those forces, passed as `args`.
        self.terms = diffrax.ODETerm(lambda t, y, forces: forces)
        self.error_order = solver.error_order(self.terms)
        self.l_min, self.k_exit = scalars[0], scalars[1].astype(jnp.int32)
        self.y0 = jnp.transpose(y, (2, 1, 0))  # (B, 2, V) -> (V, 2, B)
        self.n_b = self.y0.shape[-1]
        self.topo, self.state = topo, state
        self.bt = _Batch(cfg, topo, self.n_b)
        self.levels = (state.close, state.open, state.m0, state.t_open)

    def start(self, t, y):
        """The step controller's state and first step end of segments starting at `t`."""
        t_first, ctrl0 = self.controller.init(
            self.terms, _m3(t), _m3(self.state.t_end), y, _m3(self.state.dt), None,
            self.solver.func, None,
        )  # fmt: skip
        ctrl0 = jax.tree.map(lambda a: jnp.broadcast_to(a, (1, 1, self.n_b)), ctrl0)
        return jnp.minimum(t_first[0, 0], self.state.t_end), ctrl0

    def init(self, ctrl, fresh):
        st, y, n_b, dtype = self.state, self.y0, self.n_b, self.y0.dtype
        # A new segment: the controller starts there, as diffeqsolve's would.
        t_first, ctrl0 = self.start(st.t, y)
        ctrl = jax.tree.map(lambda a, b: jnp.where(_m3(fresh), a, _m3(b)), ctrl0, ctrl)
        n_s, n_w = self.cfg.steps + 1, self.bt.wound.shape[0]
        c = dict(
            i=jnp.asarray(0, jnp.int32),
            y_prev=y,
            y=y,
            t_prev=st.t,
            t=st.t,
            t_next=jnp.where(fresh, t_first, st.t_next),
            ctrl=ctrl,
            sign=jnp.zeros(n_b, dtype),
            pending=jnp.zeros(n_b, bool),
            run=st.t < st.t_end,
            met=jnp.zeros((3, n_b), bool),
            n_steps=jnp.zeros(n_b, jnp.int32),
            n_stopped=jnp.asarray(0, jnp.int32),
            watch=jnp.zeros(n_b, dtype),
            answers=jnp.zeros(n_b, jnp.int32),
            track_t=jnp.zeros((n_s, n_b), dtype),
            track_w=jnp.zeros((n_s, n_w, 2, n_b), dtype),
        )
        if self.cfg.device_stars:
            c.update(star_l=self.bt.star_left, star_r=self.bt.star_right)
        return c

    def body(self, c):
        cfg, st, bt = self.cfg, self.state, self.bt
        if cfg.device_stars:
            bt = bt.with_stars(c["star_l"], c["star_r"])
        par = (st.gamma, st.p0, tension_values(st, c["t"]), st.k)
        forces, signs, w = _step(bt, c["y"], c["t"], par, self.levels, self.l_min)
        sign = jnp.min(signs, axis=0)
        i, t_max = c["i"], st.t_end
        check = c["run"] & c["pending"]
        # The accuracy watch: the local error of the step that ended here (`step_error`).
        err = step_error(forces, c["y"], c["y_prev"], c["t"] - c["t_prev"])
        watch = jnp.maximum(c["watch"], jnp.where(c["pending"], err, 0.0))
        # diffrax's test for a terminating event: the condition went from > 0 to <= 0.
        crossed = check & (jnp.sign(c["sign"]) > 0) & (jnp.sign(sign) <= 0)
        y_cur, t_cur, ctrl_cur, t_next = c["y"], c["t"], c["ctrl"], c["t_next"]
        answered = jnp.zeros(self.n_b, bool)
        extra = {}
        if cfg.device_stars:  # a crossing of the fold watch alone: answered here if it can be
            met = signs <= 0
            alone = crossed & met[2] & ~met[0] & ~met[1] & st.star_ok
            answered, y_cur, t_cur, star_l, star_r = self.answer(c, alone)
            crossed = crossed & ~answered
            t_first, ctrl0 = self.start(t_cur, y_cur)
            ctrl_cur = jax.tree.map(lambda a, b: jnp.where(_m3(answered), a, b), ctrl0, ctrl_cur)
            t_next = jnp.where(answered, t_first, t_next)
            w = jnp.where(answered[None, None], _wound(bt, y_cur)[0], w)
            extra = dict(star_l=star_l, star_r=star_r)
        track_t = jax.lax.dynamic_update_index_in_dim(c["track_t"], t_cur, i, 0)
        track_w = jax.lax.dynamic_update_index_in_dim(c["track_w"], w, i, 0)
        finished = check & ~crossed & ~answered & (t_cur >= t_max)
        run = c["run"] & ~crossed & ~finished
        n_stopped = c["n_stopped"] + jnp.sum(crossed | finished, dtype=jnp.int32)
        # A member answered on the device goes on at the next iteration, from its crossing.
        go = run & ~answered & (i < cfg.steps) & (n_stopped < self.k_exit)
        # One Euler step of every member (kept where `go`; a `lax.cond` skipping it when no
        # member goes on costs more than it saves), by diffrax's solver, the step's end by its
        # controller (and rounded to t_max as diffeqsolve does).
        t0, t1 = _m3(t_cur), _m3(t_next)
        y1 = self.solver.step(self.terms, t0, t1, y_cur, forces, None, False)[0]
        _, t1, t2, _, ctrl1, _ = self.controller.adapt_step_size(
            t0, t1, y_cur, y1, forces, None, self.error_order, ctrl_cur
        )
        t1, t2 = jnp.minimum(t1[0, 0], t_max), t2[0, 0]
        t2 = jnp.where(t2 > st.t_clip, t_max, t2)
        sel = lambda new, old: jnp.where(go, new, old)  # noqa: E731
        sel3 = lambda new, old: jnp.where(_m3(go), new, old)  # noqa: E731
        return dict(
            i=i + 1,
            y_prev=sel3(y_cur, c["y_prev"]),
            y=sel3(y1, y_cur),
            t_prev=sel(t_cur, c["t_prev"]),
            t=sel(t1, t_cur),
            t_next=sel(t2, t_next),
            ctrl=jax.tree.map(sel3, ctrl1, ctrl_cur),
            sign=sel(sign, c["sign"]),
            pending=go,
            run=run,
            # Which conditions are met at the step's end (the host locates those).
            met=jnp.where(crossed[None], signs <= 0, c["met"]),
            n_steps=c["n_steps"] + go.astype(jnp.int32),
            n_stopped=n_stopped,
            watch=watch,
            answers=c["answers"] + answered.astype(jnp.int32),
            track_t=track_t,
            track_w=track_w,
            **extra,
        )

    def answer(self, c, alone):
        """The fold-watch crossings `alone` answered on the device (`answer_star`), for up to
        `cfg.device_stars` members of this iteration (the others stop for the host):
        `(answered, y, t, star_left, star_right)`, the members' state from there."""
        k, n_b, st = self.cfg.device_stars, self.n_b, self.state
        keep = (c["y"], c["t"], c["star_l"], c["star_r"])

        def handle(_):
            idx = jnp.nonzero(alone, size=k, fill_value=0)[0]
            take = jnp.arange(k) < jnp.sum(alone)
            hit = 1e-6 if c["y"].dtype == jnp.float64 else 1e-3

            def one(x0, x1, t0, t1, t_end, tp, sl, sr, lev):
                tp = dict(tp, n_cells=self.cfg.n_cells)
                return answer_star(
                    x0, x1, t0, t1, t_end, tp, sl, sr, lev, self.l_min, self.cfg.measure, hit
                )

            ok, t_e, x_e, sl, sr = jax.vmap(one)(
                jnp.transpose(c["y_prev"][:, :, idx], (2, 0, 1)),
                jnp.transpose(c["y"][:, :, idx], (2, 0, 1)),
                c["t_prev"][idx],
                c["t"][idx],
                st.t_end[idx],
                {key: self.topo[key][idx] for key in _star_fields(self.topo)},
                c["star_l"][:, idx].T,
                c["star_r"][:, idx].T,
                tuple(v[idx] for v in self.levels),
            )
            tgt = jnp.where(ok & take, idx, n_b)  # the others are dropped
            answered = jnp.zeros(n_b, bool).at[tgt].set(True, mode="drop")
            y = c["y"].at[:, :, tgt].set(jnp.transpose(x_e, (1, 2, 0)), mode="drop")
            t = c["t"].at[tgt].set(t_e, mode="drop")
            star_l = c["star_l"].at[:, tgt].set(sl.T, mode="drop")
            star_r = c["star_r"].at[:, tgt].set(sr.T, mode="drop")
            return answered, y, t, star_l, star_r

        def skip(_):
            return (jnp.zeros(n_b, bool),) + keep

        return jax.lax.cond(jnp.any(alone), handle, skip, None)

    def outputs(self, c):
        stopped = jnp.any(c["met"], axis=0)
        n_iter = jnp.broadcast_to(c["i"], (self.n_b,))
        flags = [c["n_steps"][None], stopped[None], c["met"], n_iter[None], c["answers"][None]]
        flags = jnp.concatenate([f.astype(jnp.int32) for f in flags])
        out = dict(
            y=jnp.transpose(c["y"], (2, 1, 0)),
            y_prev=jnp.transpose(c["y_prev"], (2, 1, 0)),
            times=jnp.stack([c["t"], c["t_prev"], c["t_next"]], axis=1),
            ctrl=jax.tree.map(lambda a: a[0, 0], c["ctrl"]),
            # steps, stopped, the conditions met, the round's iterations, device answers
            flags=flags.T,
            watch=c["watch"],
            track_t=c["track_t"].T,
            track_w=jnp.transpose(c["track_w"], (3, 0, 1, 2)),
        )
        if self.cfg.device_stars:
            out.update(star_left=c["star_l"].T, star_right=c["star_r"].T)
        return out


#: The topology fields a device star answer reads (`answer_star`).
_STAR_FIELDS = (
    "edges", "left", "right", "t1_ok", "wound", "wound_scale", "watch_left", "watch_right",
)  # fmt: skip


def _star_fields(topo: dict) -> tuple[str, ...]:
    """`_STAR_FIELDS`, and the `PERIODIC_FIELDS` of a periodic batch."""
    return _STAR_FIELDS + (PERIODIC_FIELDS if topo.get("box") is not None else ())


def step_error(forces, y1, y0, h):
    """The local error estimate of the Euler steps from `y0` to `y1` (`(V, 2, B)`, steps `h`
    `(B,)`), with `forces` the field at `y1`: `max_v |h f(y1) - (y1 - y0)| / 2`, the size of the
    step's second-order term `h^2 |f'| / 2` (`(B,)`, distance units)."""
    d = h[None, None] * forces - (y1 - y0)
    return 0.5 * jnp.sqrt(jnp.max(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1], axis=0))


def clip_floor(t_max, np_dtype) -> np.ndarray:
    """`t_max` (a number or an array) less 100 ulps: diffrax rounds a step's end above it to
    `t_max`."""
    if np.ndim(t_max) == 0:
        return _clip_floor(float(t_max), np.dtype(np_dtype).str)
    return _clip_floor_array(t_max, np_dtype)


@functools.lru_cache(maxsize=256)
def _clip_floor(t_max: float, dtype: str):
    return _clip_floor_array(t_max, np.dtype(dtype).type)


def _clip_floor_array(t_max, np_dtype) -> np.ndarray:
    t = np.asarray(t_max, dtype=np_dtype)
    for _ in range(100):
        t = np.nextafter(t, np.asarray(-np.inf, dtype=np_dtype))
    return t
