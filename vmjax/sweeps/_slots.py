"""The slots of a sweep: each holds one run (a `Member`), all of them share the round's buffers.

A `SlotPool` owns the batched host buffers that one jitted round reads (positions, times,
topologies, parameters, event levels, and for the fixed-step round the step controller's
state) and the members that fill them. Between rounds, `advance` (adaptive round) or
`advance_fixed` (fixed-step round) takes a member's round output: it records the trace, acts on
the event (through the same `after_segment` as `simulate`) and says whether the run is done;
the pool then frees or reloads the slot. After a fixed-step round the pool's buffers hold every
member's state (`SlotPool.store`), so a member that merely goes on costs no host work. Shapes
never change, so nothing recompiles, except when a wound outgrows the wound capacity (doubled
once, for every slot).
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from .._results import RESULTS, Outcome
from ..dynamics import MAX_REFINEMENTS, RunOptions
from ..dynamics.internal import OutcomeState, after_segment, check_folds, watch_exceeded
from ..physics import AbstractTension, PiecewiseLinear, Ramp
from ..physics.internal import tension_settled
from ..topology import TOPOLOGY_FIELDS, Capacity, Network, TopologyError
from ..topology.internal import PERIODIC_FIELDS, pad_to, remodel
from ._events import locate_stop, record_track, wound_obs
from ._grid import NamedTissue
from ._kernel import RoundState, clip_floor


@dataclasses.dataclass
class Member:
    """Host state of the run held by one slot."""

    spec: dict
    net: Network
    x: np.ndarray  # (V, 2) positions
    pinned: np.ndarray
    x_fixed: np.ndarray
    t: float
    m0: float
    st: OutcomeState
    area0: float
    perim0: float
    trace: np.ndarray  # (T, 2) area, perimeter on the grid; NaN where not reached
    first: bool = True
    n_t1: int = 0
    n_steps: int = 0
    events: list = dataclasses.field(default_factory=list)
    arrays: dict | None = None  # padded topology arrays of the current network
    last_ratio: float = 1.0  # last wound measure / initial
    done: bool = False
    reload: bool = False
    stalled: int = 0  # consecutive rounds that ended where they began
    topo_id: tuple = ()  # ("tissue", index, t1) until the run's first T1, then ("own", run)
    # Fixed-step rounds: the next trace grid index to record, and whether a new segment (a
    # fresh step controller) starts at `t` (at the start and after every event).
    k_next: int = 1
    fresh: bool = True
    wound_scale: float = 1.0  # 1 / sqrt(mean A0): the unit of the wound's perimeter
    dt: float = 0.0  # the Euler step (fixed-step rounds)
    tension: list | None = None  # its wound tension's leaves in the batch's structure
    # The accuracy watch (`vmjax.dynamics._watch`): the largest local error estimate of a step
    # so far, the step's halvings, and whether the run starts again with half the step.
    watch: float = 0.0
    refinements: int = 0
    restep: bool = False


def batch_capacity(named: list[NamedTissue]) -> Capacity:
    """The padded sizes that fit every tissue of a sweep (`periodic` if one of them is: the
    fixed rings then carry zero image offsets)."""
    return Capacity(
        vertices=max(n.tissue.n_vertices for n in named),
        edges=max(int(Network(n.tissue).arrays()["n_edges"]) for n in named),
        cells=max(n.tissue.n_cells for n in named),
        wound=max(32, 2 * max(len(n.tissue.wound) for n in named)),
        periodic=any(n.tissue.is_periodic for n in named),
    )


def _padded(net: Network, t1: bool, caps: Capacity, np_dtype) -> dict:
    arrays = pad_to(net.arrays(np_dtype), net.n_cells, caps)
    if not t1:
        arrays["t1_ok"] = np.zeros_like(arrays["t1_ok"])
    return arrays


def template(nt: NamedTissue, t1: bool, opts: RunOptions, caps: Capacity) -> dict:
    """The state shared by every run of one tissue and T1 setting at t = 0.

    Edges already below `l_min` are exchanged first, as in `simulate`; this depends on the
    geometry only, so it is done once per tissue, as are the padded topology arrays.
    """
    tissue = nt.tissue
    net = Network(tissue, capacity=caps)
    x = np.array(tissue.vertices, dtype=np.float64)
    events: list = []
    status = None  # (RESULTS item, detail) of a run that fails at once
    if nt.failure is not None:
        status = (RESULTS.invalid_tissue, f"(before wounding: {nt.failure})")
    if t1 and status is None:
        ops: list = []
        try:
            remodel(net, x, opts.l_min, opts.l_new, 0.0, events, ops)
            if ops and ops[-1][0] == "collapse":
                raise TopologyError("the wound is a triangle shorter than l_min at t = 0")
        except TopologyError as e:
            status = (RESULTS.topology_error, f"(initial network: {e})")
    note = None  # an invalid initial network under invalid_tissue="continue"
    if opts.watch_folds and status is None:
        problems, _ = net.fold_check(x)
        if problems:
            f, problem = problems[0]
            text = (RESULTS.invalid_tissue, f"(initial network: {net.face_name(f)} {problem})")
            status, note = (None, text) if opts.invalid_tissue == "continue" else (text, None)
    fixed = np.array(tissue.fixed, dtype=bool)
    m = (tissue.wound_area(), tissue.wound_perimeter())
    return dict(
        obs0=np.array(net.wound_measures(x)),  # the trace at t = 0 (after the remodel)
        net=net,
        x=x,
        events=events,
        status=status,
        note=note,
        arrays=_padded(net, t1, caps, opts.np_dtype),
        fixed=fixed,
        x_fixed=x[fixed].copy(),
        area0=m[0],
        perim0=m[1],
        m0=m[opts.k_measure],
    )


def new_member(tpl: dict, spec, opts: RunOptions, n_t: int, refinements: int = 0) -> Member:
    """A run's member at t = 0 from its tissue's `template`; with `refinements`, its Euler step
    is `dt / 2^refinements` (the accuracy watch's re-run)."""
    m0 = tpl["m0"]
    st = OutcomeState(
        close_level=opts.closure_ratio * m0,
        open_level=opts.open_ratio * m0,
        open_from=tension_settled(spec["params"].lambda_w),
    )
    if tpl["status"] is not None:
        st.fail(*tpl["status"])
    elif tpl["note"] is not None:
        st.note(*tpl["note"])
    return Member(
        spec=spec,
        net=tpl["net"].copy(),
        x=tpl["x"].copy(),
        pinned=tpl["fixed"],
        x_fixed=tpl["x_fixed"],
        t=0.0,
        m0=m0,
        st=st,
        area0=tpl["area0"],
        perim0=tpl["perim0"],
        trace=np.concatenate([tpl["obs0"][None], np.full((n_t - 1, 2), np.nan)]),
        events=list(tpl["events"]),
        n_t1=sum(1 for e in tpl["events"] if e[1] == "t1"),
        arrays=tpl["arrays"],
        topo_id=("tissue", spec["tissue_index"], bool(spec["t1"])),
        wound_scale=float(tpl["arrays"]["wound_scale"]),
        dt=(opts.dt or 0.0) / 2**refinements,
        refinements=refinements,
    )


def batch_tension(lam, template=None) -> AbstractTension:
    """The wound tension `lam` (a number or a profile) in the structure that every member of a
    batch shares: a constant lambda_W is `Ramp(lambda_W, lambda_W, 0, 1)` (equal to it exactly),
    or, in a batch of `PiecewiseLinear` profiles (`template`), one with all its values at
    lambda_W."""
    if isinstance(lam, AbstractTension):
        return lam
    lam = float(lam)
    if isinstance(template, PiecewiseLinear):
        return PiecewiseLinear(template.times, np.full(np.shape(template.times), lam))
    return Ramp(lam, lam, 0.0, 1.0)


class SlotPool:
    """`n_slots` slots and the batched host buffers of a round (slot-major).

    A free slot idles at `t = t_end = t_max` (zero steps). `state` is the `RoundState` of every
    slot (numpy buffers, updated in place); `tension` the structure its wound tensions share
    (`batch_tension`).
    """

    def __init__(
        self, n_slots: int, caps: Capacity, opts: RunOptions, ctrl=None, t_grid=None, tension=None
    ):
        np_dtype = opts.np_dtype
        self.t_grid = t_grid
        self.n_slots, self.caps, self.opts = n_slots, caps, opts
        self.members: list[Member | None] = [None] * n_slots
        self.y = np.zeros((n_slots, 2, caps.vertices), dtype=np_dtype)
        #: The topology's fields (with the image offsets of periodic networks).
        self.fields = TOPOLOGY_FIELDS + (PERIODIC_FIELDS if caps.periodic else ())
        self.topo: dict = {k: None for k in self.fields}

        def full(v):
            return np.full(n_slots, v, dtype=np_dtype)

        t_max = opts.t_max
        template = batch_tension(0.0 if tension is None else tension, tension)
        self.state = RoundState(
            t=full(t_max),
            t_next=full(t_max),
            t_end=full(t_max),
            t_clip=full(clip_floor(t_max, np_dtype)),
            t_open=full(-np.inf),
            dt=full(1.0 if opts.dt is None else opts.dt),
            close=full(-np.inf),
            open=full(np.inf),
            m0=full(1.0),
            gamma=full(0.0),
            p0=full(1.0),
            k=full(1.0),
            tension=jax.tree.map(
                lambda a: np.broadcast_to(np.asarray(a, np_dtype), (n_slots,) + np.shape(a)).copy(),
                template,
            ),
            star_ok=np.zeros(n_slots, dtype=bool),
        )
        self.tension = template
        # The state's numpy buffers by name, and the tension's leaves: written slot by slot
        # (plain dict access: an equinox Module's attributes cost more on the hot path).
        self.buffers = {
            f.name: getattr(self.state, f.name)
            for f in dataclasses.fields(self.state)
            if f.name != "tension"
        }
        self.tension_leaves = jax.tree.leaves(self.state.tension)
        self.wound_grown = False  # the wound capacity grew: templates are stale
        # Fixed-step rounds (`ctrl`: the step controller's state, a pytree of (n_slots,) leaves):
        # the buffers then hold the members' current state between rounds.
        self.fixed = ctrl is not None
        self.ctrl = ctrl
        self.fresh = np.ones(n_slots, dtype=bool)

    def active(self) -> list[Member]:
        return [m for m in self.members if m is not None]

    def load(self, i: int, mem: Member) -> None:
        """Put `mem` in slot `i` (its arrays rebuilt if its topology changed)."""
        if not self.caps.fits_wound(len(mem.net.wound)):
            self._grow_wound(len(mem.net.wound))
        self.members[i] = mem
        if mem.arrays is None:
            mem.arrays = _padded(mem.net, mem.spec["t1"], self.caps, self.opts.np_dtype)
        a = mem.arrays
        for k in self.fields:
            if self.topo[k] is None:
                shape = (self.n_slots,) + np.shape(a[k])
                self.topo[k] = np.zeros(shape, dtype=np.asarray(a[k]).dtype)
            self.topo[k][i] = a[k]
        self.y[i] = 0.0
        self.y[i, :, : len(mem.x)] = mem.x.T
        st, params = self.buffers, mem.spec["params"]  # (the state's arrays, by name)
        st["t"][i] = mem.t
        self.set_end(i, mem)
        st["gamma"][i], st["p0"][i], st["k"][i] = params.gamma, params.p0, params.k
        st["dt"][i] = mem.dt
        if mem.tension is None:  # its leaves in the batch's structure, once per run
            mem.tension = jax.tree.leaves(batch_tension(params.lambda_w, self.tension))
        for a, b in zip(self.tension_leaves, mem.tension):
            a[i] = b
        st["close"][i], st["open"][i] = mem.st.close_level, mem.st.open_level
        st["m0"][i] = mem.m0
        # The device answers the fold watch's crossings while every face is in the watch, or
        # once the status has noted a fold (the host's exact checks of the faces out of the
        # watch could then change nothing: a run keeps its first note).
        st["star_ok"][i] = self.opts.watch_folds and (not mem.net.unwatched or not mem.st.ok)
        self.fresh[i] = mem.fresh

    def set_end(self, i: int, mem: Member) -> None:
        """Slot `i`'s segment end (`t_max`) and the time its open stop is armed (a tension
        profile's `t_settled`: part of the segment's event, `open_margin`)."""
        t_end = self.opts.t_max
        self.buffers["t_end"][i] = t_end
        self.buffers["t_clip"][i] = clip_floor(t_end, self.opts.np_dtype)
        self.buffers["t_open"][i] = mem.st.open_from

    def store(self, res: dict) -> None:
        """Take a fixed-step round's state of every slot (positions, times, controller) and
        record the members' traces over the steps it accepted (`record_track`)."""
        self.y[...] = res["y"]
        self.state.t[...] = res["times"][:, 0]
        self.state.t_next[...] = res["times"][:, 2]
        self.fresh[...] = False
        for a, b in zip(jax.tree.leaves(self.ctrl), jax.tree.leaves(res["ctrl"])):
            a[...] = b
        slots = [i for i, m in enumerate(self.members) if m is not None]
        if not slots:
            return
        mems = [self.members[i] for i in slots]
        if "star_left" in res:  # star points the device chose: the members' networks take them
            self.topo["star_left"][...] = res["star_left"]
            self.topo["star_right"][...] = res["star_right"]
            for i, m in zip(slots, mems):
                if res["flags"][i, 6]:
                    m.net.adopt_star_weights(res["star_left"][i], res["star_right"][i])
                    m.arrays, m.topo_id = None, ("own", m.spec["run"])
        times, flags = res["times"][slots], res["flags"][slots]
        # A member stopped on a condition records its last step up to the stop only (host).
        t_to = np.where(flags[:, 1] > 0, times[:, 1], times[:, 0])
        obs, count = record_track(
            res["track_t"][slots],
            res["track_w"][slots],
            flags[:, 5],
            np.array([m.t for m in mems]),
            t_to,
            np.array([m.k_next for m in mems]),
            self.t_grid,
            np.array([m.wound_scale for m in mems]),
        )
        for j, m in enumerate(mems):
            if count[j]:
                m.trace[m.k_next : m.k_next + count[j]] = obs[j, : count[j]]
                m.k_next += int(count[j])

    def positions(self, i: int, mem: Member) -> np.ndarray:
        """Slot `i`'s positions `(V, 2)` (float64; fixed vertices exactly in place)."""
        return _positions(self.y[i], mem)

    def free(self, i: int) -> None:
        self.members[i] = None
        self.state.t[i] = self.state.t_end[i] = self.opts.t_max

    def _grow_wound(self, n_sides: int) -> None:
        """A wound gained sides by T1s beyond the capacity: widen every slot (one recompile)."""
        self.grow_to(self.caps.grow_wound(n_sides))

    def grow_to(self, caps: Capacity) -> None:
        """Widen every slot to the capacity `caps` (another group's, after its wound grew)."""
        self.caps = caps
        self.wound_grown = True
        self.topo = {k: None for k in self.fields}
        for j, m in enumerate(self.members):
            if m is not None:
                if self.fixed:  # the members' positions are in the buffers
                    m.x = self.positions(j, m)
                m.net.set_capacity(self.caps)
                m.arrays = None
                self.load(j, m)

    def round_inputs(self) -> tuple[bool, tuple]:
        """`(shared, topology_leaves)` for the next round.

        One topology for the whole batch while every member still has its tissue's initial one
        (no T1 yet): the faster shared layout; else each member its own.
        """
        active = self.active()
        shared = len({m.topo_id for m in active}) == 1 and active[0].topo_id[0] == "tissue"
        if shared:
            return True, tuple(active[0].arrays[k] for k in self.fields)
        return False, tuple(self.topo[k] for k in self.fields)


def advance(mem: Member, i: int, res: dict, t_grid: np.ndarray, opts: RunOptions) -> None:
    """Take one slot's round output: record the trace, act on its event, decide if done."""
    mem.done, mem.reload = False, False
    t_end = float(res["t_end"][i])
    n_v = len(mem.x)
    yv = np.array(res["y"][i][:, :n_v], dtype=np.float64).T.copy()
    yv[mem.pinned] = mem.x_fixed
    obs = np.asarray(res["obs"][i], dtype=np.float64)[: len(t_grid)]
    mem.n_steps += int(res["n_steps"][i])
    mask = np.asarray(res["mask"][i])
    keep = (t_grid >= mem.t) if mem.first else (t_grid > mem.t)
    keep &= t_grid <= t_end + 1e-12 * max(1.0, t_end)
    keep &= np.all(np.isfinite(obs), axis=1)
    mem.trace[keep] = obs[keep]
    mem.first = mem.first and not t_end > mem.t
    t_start, mem.t = mem.t, t_end
    obs_end = np.asarray(res["obs_end"][i], dtype=np.float64)
    mem.last_ratio = obs_end[opts.k_measure] / mem.m0
    mem.x = yv
    if not np.all(np.isfinite(yv)):
        mem.st.fail(RESULTS.diverged)
    elif not (bool(res["ok"][i]) or bool(res["budget"][i])):  # a round may end on its budget
        mem.st.fail(jax.tree.map(lambda v: v[i], res["result"]))
    if mem.st.outcome == Outcome.failed:
        mem.done = True
        return
    _act(mem, mask, t_start, t_end, opts)


def advance_fixed(mem: Member, i: int, res: dict, pool: SlotPool, opts: RunOptions) -> bool:
    """Take slot `i`'s output of a fixed-step round (after `SlotPool.store`): record the
    trace; for a member stopped by a condition (located exactly on its last step by
    `locate_stop`), at `t_max`, diverged or over its step budget, act as `advance` does.

    **Returns:** whether the slot needs the host (done, or to be loaded again).
    """
    mem.done, mem.reload = False, False
    flags = res["flags"][i]
    mem.n_steps += int(flags[0])
    mem.watch = max(mem.watch, float(res["watch"][i]))
    if watch_exceeded(mem.watch, opts.l_min):  # too coarse: the run starts again, or is flagged
        if mem.refinements < MAX_REFINEMENTS:
            mem.restep = True
            return True
        mem.st.note(RESULTS.coarse_step, f"(dt = {mem.dt:g})")
    mem.fresh = False
    t_start, mem.t = mem.t, float(res["times"][i, 0])
    stopped = bool(flags[1])
    finite = bool(res["finite"][i])
    at_end = mem.t >= float(pool.state.t_end[i]) * (1 - 1e-12)  # t_max
    if not (stopped or at_end or not finite or mem.n_steps > opts.max_steps):
        return False  # goes on: its state stays in the pool's buffers
    mem.x = _positions(res["y"][i], mem)
    if not finite:
        mem.st.fail(RESULTS.diverged)
        mem.done = True
        return True
    mask = np.zeros(4, dtype=bool)
    if stopped:
        levels = (mem.st.close_level, mem.st.open_level, mem.m0, mem.st.open_from)
        met = flags[2:5] > 0
        stop = locate_stop(
            mem.net,
            _positions(res["y_prev"][i], mem),
            mem.x,
            float(res["times"][i, 1]),
            mem.t,
            levels,
            opts.l_min,
            opts.measure,
            bool(mem.spec["t1"]) and bool(met[1]),
            opts.watch_folds and bool(met[2]),
            opts.np_dtype,
            wound=bool(met[0]),
            use_t1=bool(mem.spec["t1"]),
        )
        # The grid points of the last step up to the stop, on the step's interpolant.
        t_grid = pool.t_grid
        x_a = _positions(res["y_prev"][i], mem)
        while mem.k_next < len(t_grid) and t_grid[mem.k_next] <= stop.t:
            c = stop.coeff(t_grid[mem.k_next])
            mem.trace[mem.k_next] = wound_obs(mem.net, x_a + c * (mem.x - x_a))
            mem.k_next += 1
        mem.t, mem.x, mask = stop.t, stop.x, stop.mask
        mem.last_ratio = wound_obs(mem.net, mem.x)[opts.k_measure] / mem.m0
    else:
        mem.last_ratio = wound_obs(mem.net, mem.x)[opts.k_measure] / mem.m0
    _act(mem, mask, t_start, mem.t, opts)
    mem.fresh = True  # a new segment after an event (as `simulate`'s)
    return True


def _positions(y, mem: Member) -> np.ndarray:
    """A slot's positions `(2, V_cap)` as the member's `(V, 2)` float64 (fixed vertices
    exactly in place)."""
    x = np.array(y[:, : len(mem.x)], dtype=np.float64).T.copy()
    x[mem.pinned] = mem.x_fixed
    return x


def _act(mem: Member, mask, t_start: float, t_end: float, opts: RunOptions) -> None:
    """Act on what stopped a member's round (its T1s, outcome, folds) and decide if done."""
    ops: list = []
    if mask.any():
        after_segment(
            mem.st,
            mem.net,
            mem.x,
            mask,
            t_end,
            opts.l_min,
            opts.l_new,
            mem.events,
            ops,
            opts.k_measure,
            True,
        )
        mem.n_t1 = sum(1 for e in mem.events if e[1] == "t1")
    if ops:
        mem.reload = True
        if mem.st.outcome is None:
            mem.last_ratio = mem.net.wound_measures(mem.x)[opts.k_measure] / mem.m0
    if opts.watch_folds and mem.st.outcome != Outcome.failed and (mask.any() or mem.net.unwatched):
        # After an event (a fold margin at zero, or new faces after a T1): a changed star
        # point gives this member a topology of its own. A run that goes on through a fold
        # (`invalid_tissue="continue"`) keeps its first note: once noted (its status has a
        # detail), the exact checks of its faces out of the watch can change nothing.
        if mem.st.detail is not None and opts.invalid_tissue == "continue":
            changed = mem.net.fold_check(mem.x, check_unwatched=False)[1]
        else:
            changed = check_folds(mem.st, mem.net, mem.x, t_end, opts.invalid_tissue)
        if changed:
            mem.reload = True
    # A round that ends on an event at its start time without a recognised condition would
    # repeat forever: count such rounds and give up after a few.
    mem.stalled = mem.stalled + 1 if (t_end <= t_start and not ops and not mask.any()) else 0
    if mem.st.outcome is not None or t_end >= opts.t_max * (1 - 1e-12):
        mem.done = True
    elif mem.stalled >= 3:
        mem.st.fail(RESULTS.stalled, f"(at t = {t_end:.6g})")
        mem.done = True
    elif mem.n_steps > opts.max_steps:  # per run, as in simulate
        mem.st.fail(RESULTS.step_limit, f"(more than max_steps = {opts.max_steps} solver steps)")
        mem.done = True
