"""The slots of a sweep: each holds one run (a `Member`), all of them share the round's buffers.

A `SlotPool` owns the batched host buffers that one jitted round reads (positions, times,
topologies, parameters, event levels) and the members that fill them. Between rounds, `advance`
takes a member's round output: it records the trace, acts on the event (through the same
`after_segment` as `simulate`) and says whether the run is done; the pool then frees or reloads
the slot. Shapes never change, so nothing recompiles, except when a wound outgrows the wound
capacity (doubled once, for every slot).
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from .._results import RESULTS, failure_status
from ..dynamics import OutcomeState, RunOptions, after_segment, check_folds
from ..topology import TOPOLOGY_FIELDS, Capacity, Network, TopologyError, pad_to, remodel
from ._grid import NamedTissue

__all__ = ["Member", "SlotPool", "advance", "batch_capacity", "new_member", "template"]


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


def batch_capacity(named: list[NamedTissue]) -> Capacity:
    """The padded sizes that fit every tissue of a sweep."""
    return Capacity(
        vertices=max(n.tissue.n_vertices for n in named),
        edges=max(int(Network(n.tissue).arrays()["n_edges"]) for n in named),
        cells=max(n.tissue.n_cells for n in named),
        wound=max(32, 2 * max(len(n.tissue.wound) for n in named)),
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
    status = None
    if t1:
        ops: list = []
        try:
            remodel(net, x, opts.l_min, opts.l_new, 0.0, events, ops)
            if ops and ops[-1][0] == "collapse":
                raise TopologyError("the wound is a triangle shorter than l_min at t = 0")
        except TopologyError as e:
            status = failure_status(RESULTS.topology_error, f"(initial network: {e})")
    if opts.watch_folds and status is None:
        problems, _ = net.fold_check(x)
        if problems:
            f, problem = problems[0]
            status = failure_status(
                RESULTS.invalid_tissue, f"(initial network: {net.face_name(f)} {problem})"
            )
    fixed = np.array(tissue.fixed, dtype=bool)
    m = (tissue.wound_area(), tissue.wound_perimeter())
    return dict(
        net=net,
        x=x,
        events=events,
        status=status,
        arrays=_padded(net, t1, caps, opts.np_dtype),
        fixed=fixed,
        x_fixed=x[fixed].copy(),
        area0=m[0],
        perim0=m[1],
        m0=m[opts.k_measure],
    )


def new_member(tpl: dict, spec, opts: RunOptions, n_t: int) -> Member:
    m0 = tpl["m0"]
    st = OutcomeState(close_level=opts.closure_ratio * m0, open_level=opts.open_ratio * m0)
    if tpl["status"] is not None:
        st.outcome, st.status = "failed", tpl["status"]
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
        trace=np.full((n_t, 2), np.nan),
        events=list(tpl["events"]),
        n_t1=sum(1 for e in tpl["events"] if e[1] == "t1"),
        arrays=tpl["arrays"],
        topo_id=("tissue", spec["tissue_index"], bool(spec["t1"])),
    )


class SlotPool:
    """`n_slots` slots and the batched host buffers of a round (slot-major).

    A free slot idles at `t0 = t_max` (zero steps).
    """

    def __init__(self, n_slots: int, caps: Capacity, opts: RunOptions):
        np_dtype = opts.np_dtype
        self.n_slots, self.caps, self.opts = n_slots, caps, opts
        self.members: list[Member | None] = [None] * n_slots
        self.y = np.zeros((n_slots, 2, caps.vertices), dtype=np_dtype)
        self.t0 = np.full(n_slots, opts.t_max, dtype=np_dtype)
        self.topo: dict = {k: None for k in TOPOLOGY_FIELDS}
        self.par = np.zeros((n_slots, 4), dtype=np_dtype)
        self.par[:, 3] = 1.0
        self.close = np.full(n_slots, -np.inf, dtype=np_dtype)
        self.opn = np.full(n_slots, np.inf, dtype=np_dtype)
        self.m0 = np.ones(n_slots, dtype=np_dtype)
        self.wound_grown = False  # the wound capacity grew: templates are stale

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
        for k in TOPOLOGY_FIELDS:
            if self.topo[k] is None:
                shape = (self.n_slots,) + np.shape(a[k])
                self.topo[k] = np.zeros(shape, dtype=np.asarray(a[k]).dtype)
            self.topo[k][i] = a[k]
        self.y[i] = 0.0
        self.y[i, :, : len(mem.x)] = mem.x.T
        self.t0[i] = mem.t
        s = mem.spec
        self.par[i] = (s["gamma"], s["p0"], s["lambda_w"], 1.0)
        self.close[i], self.opn[i], self.m0[i] = mem.st.close_level, mem.st.open_level, mem.m0

    def free(self, i: int) -> None:
        self.members[i] = None
        self.t0[i] = self.opts.t_max

    def _grow_wound(self, n_sides: int) -> None:
        """A wound gained sides by T1s beyond the capacity: widen every slot (one recompile)."""
        self.caps = self.caps.grow_wound(n_sides)
        self.wound_grown = True
        self.topo = {k: None for k in TOPOLOGY_FIELDS}
        for j, m in enumerate(self.members):
            if m is not None:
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
            return True, tuple(active[0].arrays[k] for k in TOPOLOGY_FIELDS)
        return False, tuple(self.topo[k] for k in TOPOLOGY_FIELDS)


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
    if mem.st.outcome == "failed":
        mem.done = True
        return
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
    if opts.watch_folds and mem.st.outcome != "failed" and (mask.any() or mem.net.unwatched):
        # After an event (a fold margin at zero, or new faces after a T1): a changed star
        # point gives this member a topology of its own.
        if check_folds(mem.st, mem.net, mem.x, t_end, opts.invalid_tissue):
            mem.reload = True
    # A round that ends on an event at its start time without a recognised condition would
    # repeat forever: count such rounds and give up after a few.
    mem.stalled = mem.stalled + 1 if (t_end <= t_start and not ops and not mask.any()) else 0
    if mem.st.outcome is not None or t_end >= opts.t_max * (1 - 1e-12):
        mem.done = True
    elif mem.stalled >= 3:
        mem.st.fail(RESULTS.stalled, f"(at t = {t_end:.6g})")
        mem.done = True
    elif mem.n_steps > opts.max_steps:  # per run (simulate's limit is per segment)
        mem.st.fail(RESULTS.step_limit, f"(more than max_steps = {opts.max_steps} solver steps)")
        mem.done = True
