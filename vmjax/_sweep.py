"""`sweep`: many simulations at once, batched on fixed-capacity padded arrays.

The host keeps a fixed number of *slots* (a multiple of the number of devices). Each slot holds
one run: its own network (`Network`), positions, time and outcome bookkeeping. A *round* is one
jitted call that integrates every slot by a vmapped `diffrax.diffeqsolve` of at most
`steps_per_round` steps, each member with its own time, events (closure, opening, T1 candidate)
and topology values; the force evaluation of the whole batch is fused into one disjoint network
(`vmjax._batch`). Between rounds the host performs the members' T1s, records finished runs
(written to disk as they complete) and refills their slots from the queue, so that finished
members stop costing work and array shapes never change (no recompilation).
"""

from __future__ import annotations

import dataclasses
import glob
import hashlib
import itertools
import math
import os
import time
from collections.abc import Sequence
from typing import Any, Literal

import diffrax
import equinox as eqx
import jax
import numpy as np

from . import _dynamics
from ._dynamics import SegmentConfig
from ._params import Params
from ._simulate import (
    _RESULT_OK,
    L_MIN_REFERENCE,
    L_NEW_REFERENCE,
    OutcomeState,
    _check_positive,
    _failure_message,
    _make_solver,
    _remodel,
    _wound_index,
    after_segment,
    default_tolerances,
    final_outcome,
)
from ._sweep_io import SweepWriter, read_existing
from ._topology import Topology
from .mesh._tissue import Tissue
from .remodel._network import Network, TopologyError

__all__ = ["sweep", "SweepResult", "NamedTissue", "GRID_KEYS", "COLUMNS"]

#: Parameters that a sweep grid may vary (per-run options included).
GRID_KEYS = ("gamma", "p0", "lambda_w", "t1")
_DEFAULTS = dict(gamma=1.429, p0=3.7, lambda_w=0.0)

#: Columns of `runs.csv` / `SweepResult.table`, in order.
COLUMNS = (
    "run",
    "gamma",
    "p0",
    "lambda_w",
    "tissue",
    "seed",
    "wound_cells",
    "t1",
    "outcome",
    "closure_time",
    "perimeter_0",
    "perimeter_final",
    "area_0",
    "area_final",
    "n_t1",
    "status",
    "t_final",
    "n_steps",
)


class NamedTissue(eqx.Module):
    """A network with the name and seed that label its rows in a sweep's table.

    **Fields:** `name` (e.g. `"hex"`, `"voronoi-3"`), `tissue` (a wounded `Tissue`), `seed`
    (the generator's seed, -1 when there is none).
    """

    name: str
    tissue: Tissue
    seed: int = -1


class SweepResult(eqx.Module):
    """Every run of a sweep (returned by `sweep`, or read back by `load_sweep`).

    **Fields:**

    - `table`: dict of column arrays, one row per run in grid order (`COLUMNS`; `closure_time`
      NaN when the wound never closed).
    - `t`: `(T,)` the common time grid of the traces (tau_mu).
    - `area`, `perimeter`: `(N, T)` wound area (units of mean A0) and perimeter (units of
      sqrt(mean A0)) of each run on `t`; NaN after the run stopped.
    - `config`: the sweep's configuration (JSON-able; also written to `sweep.json`).
    - `out`: the output directory, or `None`.
    """

    table: dict
    t: np.ndarray
    area: np.ndarray
    perimeter: np.ndarray
    config: dict
    out: str | None = None

    def __len__(self) -> int:
        return len(self.table["run"])

    def rows(self) -> list[dict[str, Any]]:
        """The table as a list of dicts (one per run)."""
        keys = list(self.table)
        return [{k: _py(self.table[k][i]) for k in keys} for i in range(len(self))]

    def select(self, **where) -> np.ndarray:
        """Boolean mask of the rows whose columns equal the given values (floats to 1e-9)."""
        m = np.ones(len(self), dtype=bool)
        for k, v in where.items():
            col = self.table[k]
            if col.dtype.kind == "f":
                m &= np.abs(col - float(v)) <= 1e-9 * max(1.0, abs(float(v)))
            else:
                m &= col == v
        return m

    def counts(self) -> dict[str, int]:
        """Number of runs of each outcome."""
        u, c = np.unique(self.table["outcome"], return_counts=True)
        return {str(k): int(n) for k, n in zip(u, c)}


def _py(v):
    return v.item() if isinstance(v, np.generic) else v


# A round ends with success, an event, or its step budget (the run goes on next round).
_RESULT_CONTINUE = (*_RESULT_OK, int(diffrax.RESULTS.max_steps_reached._value))


# ------------------------------------------------------------------------------ the grid
def _grid_values(name: str, v) -> list:
    if name == "t1":
        vals = [v] if isinstance(v, (bool, np.bool_)) else list(v)
        if not vals or any(not isinstance(b, (bool, np.bool_)) for b in vals):
            raise ValueError(f"grid['t1'] must be True, False or a list of them, got {v!r}")
        return [bool(b) for b in vals]
    try:
        a = np.asarray(v, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"grid[{name!r}] must be a number or a sequence of numbers") from None
    if a.size == 0:
        raise ValueError(f"grid[{name!r}] is empty")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"grid[{name!r}] has NaN or infinite values: {a.tolist()}")
    if name == "gamma" and np.any(a < 0):
        raise ValueError(f"grid['gamma'] must be >= 0, got {a.tolist()}")
    if len(np.unique(a)) != a.size:
        raise ValueError(f"grid[{name!r}] has repeated values: {a.tolist()}")
    return [float(x) for x in a]


def expand_grid(grid: dict, tissues: Sequence[NamedTissue], t1_default: bool) -> list[dict]:
    """Every combination of the grid with every tissue, in a fixed order (the `run` index)."""
    if not isinstance(grid, dict):
        raise ValueError("grid must be a dict such as {'p0': [...], 'lambda_w': [...]}")
    unknown = set(grid) - set(GRID_KEYS)
    if unknown:
        raise ValueError(f"unknown grid keys {sorted(unknown)}; allowed: {list(GRID_KEYS)}")
    axes = {k: _grid_values(k, grid[k]) if k in grid else [_DEFAULTS[k]] for k in _DEFAULTS}
    axes["t1"] = _grid_values("t1", grid.get("t1", t1_default))
    runs = []
    for ti, (g, p, lam, t1) in itertools.product(
        range(len(tissues)),
        itertools.product(axes["gamma"], axes["p0"], axes["lambda_w"], axes["t1"]),
    ):
        nt = tissues[ti]
        runs.append(
            dict(
                run=len(runs),
                gamma=g,
                p0=p,
                lambda_w=lam,
                tissue=nt.name,
                seed=int(nt.seed),
                wound_cells=int(nt.tissue.n_wound_cells),
                t1=t1,
                tissue_index=ti,
            )
        )
    return runs


def _tissue_hash(t: Tissue) -> str:
    """Fingerprint of a network (geometry, faces, wound, fixed vertices, A0), checked on resume."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(t.vertices, dtype=np.float64).tobytes())
    h.update(repr((tuple(map(tuple, t.cells)), tuple(t.wound))).encode())
    h.update(np.asarray(t.fixed, dtype=bool).tobytes())
    h.update(np.asarray(t.A0, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


def _named(tissues) -> list[NamedTissue]:
    if isinstance(tissues, (Tissue, NamedTissue)):
        tissues = [tissues]
    if isinstance(tissues, dict):
        tissues = [NamedTissue(str(k), v) for k, v in tissues.items()]
    out = []
    for i, t in enumerate(tissues):
        if isinstance(t, Tissue):
            t = NamedTissue(f"tissue-{i}", t)
        if not isinstance(t, NamedTissue):
            raise ValueError(
                f"tissues[{i}] must be a Tissue or NamedTissue, got {type(t).__name__}"
            )
        if not t.tissue.has_wound:
            raise ValueError(f"tissue {t.name!r} has no wound: use vmjax.make_wound first")
        out.append(t)
    if not out:
        raise ValueError("no tissues to sweep over")
    names = [t.name for t in out]
    if len(set(names)) != len(names):
        raise ValueError(f"tissue names must be unique, got {names}")
    return out


# ------------------------------------------------------------------------------ one slot
@dataclasses.dataclass
class _Member:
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


@dataclasses.dataclass
class _Caps:
    v: int
    e: int
    c: int
    w: int


def _pad_arrays(a: dict, n_cells: int, caps: _Caps) -> dict:
    """Topology arrays of one member padded to the batch's capacities.

    Cell faces keep their ids; the wound (`n_cells`) becomes `caps.c` and the dummy
    `caps.c + 1`. Padded cells have no edges and `1/A0 = 0`: they add a constant energy and no
    force. Padded vertices are immobile and on no edge.
    """

    def faces(f):
        f = f.astype(np.int32)
        return np.where(f == n_cells, caps.c, np.where(f == n_cells + 1, caps.c + 1, f))

    def pad(v, n, fill=0):
        out = np.full((n,) + v.shape[1:], fill, dtype=v.dtype)
        out[: len(v)] = v
        return out

    return dict(
        edges=a["edges"],
        left=faces(a["left"]),
        right=faces(a["right"]),
        inv_A0=pad(a["inv_A0"], caps.c),
        inv_sqrt_A0=pad(a["inv_sqrt_A0"], caps.c),
        wound_scale=a["wound_scale"],
        mobile=pad(a["mobile"], caps.v),
        t1_ok=a["t1_ok"],
    )


_TOPO_FIELDS = ("edges", "left", "right", "inv_A0", "inv_sqrt_A0", "wound_scale", "mobile", "t1_ok")


# ------------------------------------------------------------------------------ the round
def _member_segment(cfg, t_max, l_min, ts, y0, t0, topo, par, wound_idx, close, opn, m0):
    params = Params(gamma=par[0], p0=par[1], lambda_w=par[2], k=par[3])
    out = _dynamics.segment_impl(
        cfg, y0, t0, t_max, topo, params, wound_idx, close, opn, m0, l_min, ts, ts[:1]
    )
    return {k: out[k] for k in ("t_end", "y", "obs", "obs_end", "mask", "result", "n_steps")}


_ROUND_CACHE: dict = {}


def _round_fn(cfg: SegmentConfig, n_cells: int, devices: tuple, shared: bool):
    """The jitted round: vmap of one member's segment, sharded over `devices` by `shard_map`.

    With `shared`, one topology (unbatched) serves every member, and the forces take the
    faster batch-last layout (`vmjax._batch.shared_forces`).
    """
    key = (cfg, n_cells, devices, shared)
    fn = _ROUND_CACHE.get(key)
    if fn is not None:
        return fn

    def batch(t_max, l_min, ts, topo_leaves, y0, t0, par, wound_idx, close, opn, m0):
        topo = Topology(**dict(zip(_TOPO_FIELDS, topo_leaves)), n_cells=n_cells)
        f = jax.vmap(
            lambda tp, *a: _member_segment(cfg, t_max, l_min, ts, a[0], a[1], tp, *a[2:]),
            in_axes=(None if shared else 0, 0, 0, 0, 0, 0, 0, 0),
        )
        return f(topo, y0, t0, par, wound_idx, close, opn, m0)

    if len(devices) > 1:
        from jax.sharding import Mesh
        from jax.sharding import PartitionSpec as P

        mesh = Mesh(np.array(devices), ("batch",))
        rep, bat = P(), P("batch")
        batch = jax.shard_map(
            batch,
            mesh=mesh,
            in_specs=(rep, rep, rep, rep if shared else bat) + (bat,) * 7,
            out_specs=bat,
            check_vma=False,
        )
    fn = jax.jit(batch)
    _ROUND_CACHE[key] = fn
    return fn


# ------------------------------------------------------------------------------ sweep
def sweep(
    tissues,
    grid: dict,
    t_max: float = 10.0,
    *,
    t1: bool = True,
    l_min: float = L_MIN_REFERENCE,
    l_new: float = L_NEW_REFERENCE,
    solver: Any = "euler",
    dt: float = 0.01,
    rtol: float | None = None,
    atol: float | None = None,
    save_every: float = 0.1,
    closure_ratio: float = 1.0 / 64.0,
    open_ratio: float = 2.0,
    measure: Literal["area", "perimeter"] = "area",
    slots: int | None = None,
    steps_per_round: int = 64,
    max_steps: int = 200_000,
    devices=None,
    out: str | os.PathLike | None = None,
    resume: bool = False,
    progress: bool = False,
    flush_every: float = 2.0,
    dtype: Literal["float64", "float32"] = "float64",
    process: tuple[int, int] | None = None,
    provenance: dict | None = None,
    _stop_after: int | None = None,
) -> SweepResult:
    """Simulate every combination of a parameter grid with every tissue, batched.

    Each run follows the same rules as `vmjax.simulate` (overdamped dynamics, T1s below
    `l_min`, collapse of a triangular wound, closure below `closure_ratio` and opening above
    `open_ratio` times the initial wound measure, stop at the outcome or `t_max`), and with the
    same solver and step it gives the same outcome and closure time. The runs are integrated
    together: `slots` of them at a time in one vmapped diffrax solve, split over `devices`.

    **Arguments:**

    - `tissues`: a wounded `Tissue`, a list of them, a dict `{name: Tissue}`, or a list of
      `NamedTissue` (the name and seed label the rows).
    - `grid`: dict of the values to sweep, keys among `gamma`, `p0`, `lambda_w` (numbers or
      sequences) and `t1` (bool or list of bools). Absent keys take gamma = 1.429, p0 = 3.7,
      lambda_w = 0 and `t1` the argument below.
    - `t_max`: final time (tau_mu).
    - `t1`, `l_min`, `l_new`, `closure_ratio`, `open_ratio`, `measure`: as for `simulate`.
    - `solver`: `"euler"` (default here: explicit Euler with the fixed step `dt` = 0.01, the
      paper's scheme; members never wait for each other's step sizes), `"bosh3"`, `"tsit5"`, a
      diffrax solver or a `(solver, controller)` pair (adaptive members keep their own steps).
    - `dt`, `rtol`, `atol`: Euler's step; adaptive solvers' tolerances (as for `simulate`).
    - `save_every`: spacing of the trace grid (tau_mu).
    - `slots`: runs integrated at once (default 32 per device, at most the number of runs);
      rounded up to a multiple of the number of devices.
    - `steps_per_round`: solver steps per jitted round; a member that stops on an event waits at
      most this long for the round to end.
    - `max_steps`: step limit of one run; a run that reaches it is recorded as failed.
    - `devices`: the JAX devices to shard the batch over (default: all local devices; on a CPU
      set `XLA_FLAGS=--xla_force_host_platform_device_count=N` or `jax_num_cpu_devices` before
      JAX starts, as `vmjax sweep` does, to use N cores).
    - `out`: directory for `runs.csv`, `traces.npz` and `sweep.json`, written as runs complete.
    - `resume`: continue the sweep in `out`: runs already in `runs.csv` are kept, not rerun.
    - `progress`: show a progress bar (runs done, outcomes so far, time left).
    - `flush_every`: seconds between writes of completed runs.
    - `dtype`: `"float64"` (default) or `"float32"`.
    - `process`: `(index, count)` to take only this process's share of the runs (every
      `count`-th run from `index`); default `(jax.process_index(), jax.process_count())`, so
      that after `jax.distributed.initialize` each host runs its share into `out/process-<i>`.
    - `provenance`: a JSON-able dict saying how the tissues were made (generator, seeds,
      relaxation...); recorded in `sweep.json` and compared on resume (`vmjax sweep` fills it).

    **Returns:** a `SweepResult`.

    **Raises:** `ValueError` for a bad grid (empty, NaN, negative gamma, unknown keys), bad
    options, or an `out` directory holding a different sweep. A failing member (NaN, step
    limit, topology error) does not raise: its row has outcome `"failed"` and a `status`.
    """
    named = _named(tissues)
    runs = expand_grid(grid, named, bool(t1))
    t_max = _check_positive("t_max", t_max)
    l_min = _check_positive("l_min", l_min)
    l_new = _check_positive("l_new", l_new)
    if any(r["t1"] for r in runs) and l_new <= l_min:
        raise ValueError(f"l_new ({l_new}) must exceed l_min ({l_min}), or T1s would repeat")
    closure_ratio = _check_positive("closure_ratio", closure_ratio, allow_zero=True)
    open_ratio = _check_positive("open_ratio", open_ratio)
    if not closure_ratio < 1.0 < open_ratio:
        raise ValueError(f"need closure_ratio < 1 < open_ratio, got {closure_ratio}, {open_ratio}")
    if measure not in ("area", "perimeter"):
        raise ValueError(f"measure must be 'area' or 'perimeter', got {measure!r}")
    if dtype not in ("float64", "float32"):
        raise ValueError(f"dtype must be 'float64' or 'float32', got {dtype!r}")
    save_every = _check_positive("save_every", save_every)
    steps_per_round = int(_check_positive("steps_per_round", steps_per_round))
    rtol, atol = default_tolerances(dtype, rtol, atol)
    solver_obj, controller = _make_solver(solver, rtol, atol, dt)
    fixed_step = isinstance(controller, diffrax.ConstantStepSize)
    if isinstance(solver_obj, diffrax.AbstractImplicitSolver):
        raise ValueError(
            f"sweep needs an explicit solver (its batched forces are forward-only), got "
            f"{type(solver_obj).__name__}; use simulate for implicit solvers"
        )
    if fixed_step:
        dt = _check_positive("dt", dt)
    if resume and out is None:
        raise ValueError("resume=True needs the output directory `out`")
    if max_steps < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    devices = tuple(jax.local_devices() if devices is None else devices)
    if not devices:
        raise ValueError("no devices to run on")
    if process is None:
        process = (jax.process_index(), jax.process_count())
    p_index, p_count = int(process[0]), int(process[1])
    if not 0 <= p_index < p_count:
        raise ValueError(f"process must be (index, count) with 0 <= index < count, got {process}")
    mine = [r for r in runs if r["run"] % p_count == p_index]
    if out is not None:
        has_parts = bool(glob.glob(os.path.join(os.fspath(out), "process-*")))
        has_root = os.path.exists(os.path.join(os.fspath(out), "runs.csv"))
        if (p_count == 1 and has_parts) or (p_count > 1 and has_root):
            raise ValueError(
                f"{out} holds a sweep run by {'several processes' if has_parts else 'one process'}"
                f"; continue it with the same number of processes, or use another directory"
            )
        if p_count > 1:
            out = os.path.join(os.fspath(out), f"process-{p_index}")

    n_grid = int(math.floor(t_max / save_every + 1e-9))
    if n_grid > 100_000:
        raise ValueError(
            f"save_every = {save_every} gives {n_grid} records per run; use a coarser grid"
        )
    t_grid = np.arange(n_grid + 1) * save_every
    np_dtype = np.float64 if dtype == "float64" else np.float32
    config = dict(
        grid={k: _grid_values(k, v) for k, v in grid.items()},
        tissues=[
            dict(
                name=n.name,
                seed=int(n.seed),
                n_cells=n.tissue.n_cells,
                wound_cells=n.tissue.n_wound_cells,
                sha256=_tissue_hash(n.tissue),
            )
            for n in named
        ],
        n_runs=len(runs),
        t_max=t_max,
        t1=bool(t1),
        l_min=l_min,
        l_new=l_new,
        solver=type(solver_obj).__name__,
        controller=type(controller).__name__,
        dt=dt if fixed_step else None,
        rtol=None if fixed_step else rtol,
        atol=None if fixed_step else atol,
        save_every=save_every,
        steps_per_round=steps_per_round,
        max_steps=int(max_steps),
        closure_ratio=closure_ratio,
        open_ratio=open_ratio,
        measure=measure,
        dtype=dtype,
        process=[p_index, p_count],
        provenance=provenance,
    )

    done_rows: dict[int, dict] = {}
    done_traces: dict[int, np.ndarray] = {}
    writer = None
    if out is not None:
        if resume:
            done_rows, done_traces = read_existing(out, config, runs)
        writer = SweepWriter(out, config, t_grid, fresh=not resume)
    todo = [r for r in mine if r["run"] not in done_rows]

    n_dev = len(devices)
    n_slots = 32 * n_dev if slots is None else int(_check_positive("slots", slots))
    n_slots = max(1, min(n_slots, len(todo)))
    n_slots = int(math.ceil(n_slots / n_dev) * n_dev)

    bar = _SweepBar(len(mine), len(mine) - len(todo), progress)
    for row in done_rows.values():
        bar.record(row["outcome"], update=False)
    if todo:
        plan = _Plan(
            t_max=t_max,
            l_min=l_min,
            l_new=l_new,
            solver=solver_obj,
            controller=controller,
            dt0=dt if fixed_step else None,
            steps_per_round=steps_per_round,
            max_steps=int(max_steps),
            measure=measure,
            closure_ratio=closure_ratio,
            open_ratio=open_ratio,
            t_grid=t_grid,
            np_dtype=np_dtype,
            flush_every=float(flush_every),
            stop_after=_stop_after,
        )
        _run_batched(named, todo, n_slots, devices, plan, writer, done_rows, done_traces, bar)
    bar.close()
    # `_stop_after` (tests) stops as a kill would: the files stay as they are mid-sweep.
    killed = _stop_after is not None and len(done_rows) < len(mine)
    if writer is not None and not killed:
        writer.finish(done_rows, done_traces)

    order = sorted(done_rows)
    table = {c: np.array([done_rows[i][c] for i in order]) for c in COLUMNS}
    if not order:
        table = {c: np.zeros(0) for c in COLUMNS}
    traces = np.array([done_traces[i] for i in order]).reshape(len(order), len(t_grid), 2)
    return SweepResult(
        table=table,
        t=t_grid,
        area=traces[:, :, 0],
        perimeter=traces[:, :, 1],
        config=config,
        out=None if out is None else os.fspath(out),
    )


def _template(nt: NamedTissue, t1: bool, l_min, l_new, k_measure, caps, np_dtype) -> dict:
    """The state shared by every run of one tissue and T1 setting at t = 0.

    Edges already below `l_min` are exchanged first, as in `simulate`; this depends on the
    geometry only, so it is done once per tissue, as are the padded topology arrays.
    """
    tissue = nt.tissue
    net = Network(tissue)
    net._e_cap = caps.e
    x = np.array(tissue.vertices, dtype=np.float64)
    events: list = []
    status = "ok"
    if t1:
        ops: list = []
        try:
            _remodel(net, x, l_min, l_new, 0.0, events, ops)
            if ops and ops[-1][0] == "collapse":
                raise TopologyError("the wound is a triangle shorter than l_min at t = 0")
        except TopologyError as e:
            status = f"initial network: {e}"
    arrays = _pad_arrays(net.arrays(np_dtype), net.n_cells, caps)
    if not t1:
        arrays["t1_ok"] = np.zeros_like(arrays["t1_ok"])
    fixed = np.array(tissue.fixed, dtype=bool)
    m = (tissue.wound_area(), tissue.wound_perimeter())
    return dict(
        net=net,
        x=x,
        events=events,
        status=status,
        arrays=arrays,
        fixed=fixed,
        x_fixed=x[fixed].copy(),
        area0=m[0],
        perim0=m[1],
        m0=m[k_measure],
    )


def _new_member(tpl: dict, spec, closure_ratio, open_ratio, n_t) -> _Member:
    m0 = tpl["m0"]
    st = OutcomeState(close_level=closure_ratio * m0, open_level=open_ratio * m0)
    if tpl["status"] != "ok":
        st.outcome, st.status = "failed", tpl["status"]
    return _Member(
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


@dataclasses.dataclass(frozen=True)
class _Plan:
    """The run settings of a sweep, shared by every member."""

    t_max: float
    l_min: float
    l_new: float
    solver: Any
    controller: Any
    dt0: float | None
    steps_per_round: int
    max_steps: int
    measure: str
    closure_ratio: float
    open_ratio: float
    t_grid: np.ndarray
    np_dtype: Any
    flush_every: float
    stop_after: int | None


def _run_batched(named, todo, n_slots, devices, plan: _Plan, writer, done_rows, done_traces, bar):
    t_max, l_min, l_new = plan.t_max, plan.l_min, plan.l_new
    t_grid, np_dtype, measure = plan.t_grid, plan.np_dtype, plan.measure
    closure_ratio, open_ratio = plan.closure_ratio, plan.open_ratio
    max_steps, flush_every, stop_after = plan.max_steps, plan.flush_every, plan.stop_after
    k_measure = 0 if measure == "area" else 1
    caps = _Caps(
        v=max(n.tissue.n_vertices for n in named),
        e=max(int(Network(n.tissue).arrays()["n_edges"]) for n in named),
        c=max(n.tissue.n_cells for n in named),
        w=max(32, 2 * max(len(n.tissue.wound) for n in named)),
    )
    cfg = SegmentConfig(
        solver=plan.solver,
        controller=plan.controller,
        dt0=plan.dt0,
        max_steps=int(plan.steps_per_round),
        measure=measure,
        use_t1=any(r["t1"] for r in todo),
        watch_wound=True,
        n_snapshots=0,
        batched=True,
        save_energy=False,
    )
    n_t = len(t_grid)
    n_pad = max(16, 1 << int(np.ceil(np.log2(n_t))))
    j_ts = np.full(n_pad, t_max, dtype=np_dtype)
    j_ts[:n_t] = t_grid
    # Batched host buffers (slot-major); a free slot idles at t0 = t_max (zero steps).
    y = np.zeros((n_slots, 2, caps.v), dtype=np_dtype)
    t0 = np.full(n_slots, t_max, dtype=np_dtype)
    topo = {k: None for k in _TOPO_FIELDS}
    par = np.zeros((n_slots, 4), dtype=np_dtype)
    par[:, 3] = 1.0
    close = np.full(n_slots, -np.inf, dtype=np_dtype)
    opn = np.full(n_slots, np.inf, dtype=np_dtype)
    m0 = np.ones(n_slots, dtype=np_dtype)
    wound_idx = np.zeros((n_slots, caps.w), dtype=np.int32)
    members: list[_Member | None] = [None] * n_slots
    templates: dict = {}

    # Runs of one tissue and T1 setting together, so that batches can share a topology; within
    # a group the longest first (longest-processing-time scheduling: the last wave, when slots
    # empty and idle, is short). The length is guessed from the distance to the mean-field
    # closure threshold (Eq. 10, hexagonal rho), where runs are slowest; only the order of the
    # work depends on it, never a result.
    def expected_short(r):
        rho = 1.0 / (8.0 * math.sqrt(3.0))
        lam_clo = r["gamma"] * math.sqrt(r["wound_cells"]) * (rho**-0.5 - r["p0"])
        return abs(r["lambda_w"] - lam_clo)

    queue = sorted(
        todo,
        key=lambda r: (r["tissue_index"], not r["t1"], expected_short(r), r["run"]),
        reverse=True,
    )
    pending: list[int] = []
    last_flush = time.monotonic()
    n_finished = 0

    def load(i, mem):
        if mem.arrays is None:
            mem.arrays = _pad_arrays(mem.net.arrays(np_dtype), mem.net.n_cells, caps)
            if not mem.spec["t1"]:
                mem.arrays["t1_ok"] = np.zeros_like(mem.arrays["t1_ok"])
        a = mem.arrays
        if not mem.spec["t1"]:
            a = dict(a, t1_ok=np.zeros_like(a["t1_ok"]))
        for k in _TOPO_FIELDS:
            if topo[k] is None:
                topo[k] = np.zeros((n_slots,) + np.shape(a[k]), dtype=np.asarray(a[k]).dtype)
            topo[k][i] = a[k]
        y[i] = 0.0
        y[i, :, : len(mem.x)] = mem.x.T
        t0[i] = mem.t
        s = mem.spec
        par[i] = (s["gamma"], s["p0"], s["lambda_w"], 1.0)
        close[i], opn[i], m0[i] = mem.st.close_level, mem.st.open_level, mem.m0
        if len(mem.net.wound) <= caps.w:  # else grown before the next round
            wound_idx[i] = _wound_index(mem.net.wound, caps.w)

    def finish(i, mem):
        nonlocal n_finished
        outcome, closure_time = final_outcome(mem.st, mem.last_ratio, mem.t, closure_ratio)
        area_f, perim_f = mem.net.wound_measures(mem.x)
        failed = outcome == "failed"
        s = mem.spec
        spec_cols = ("run", "gamma", "p0", "lambda_w", "tissue", "seed", "wound_cells", "t1")
        row = dict(
            {k: s[k] for k in spec_cols},
            outcome=outcome,
            closure_time=np.nan if closure_time is None else float(closure_time),
            perimeter_0=mem.perim0,
            perimeter_final=np.nan if failed else perim_f,
            area_0=mem.area0,
            area_final=np.nan if failed else area_f,
            n_t1=mem.n_t1,
            status=mem.st.status,
            t_final=mem.t,
            n_steps=mem.n_steps,
        )
        done_rows[s["run"]] = row
        done_traces[s["run"]] = mem.trace
        pending.append(s["run"])
        members[i] = None
        t0[i] = t_max
        bar.record(outcome)
        n_finished += 1

    def refill():
        for i in range(n_slots):
            while members[i] is None and queue:
                spec = queue.pop()
                key = (spec["tissue_index"], bool(spec["t1"]))
                if key not in templates:
                    templates[key] = _template(
                        named[key[0]], key[1], l_min, l_new, k_measure, caps, np_dtype
                    )
                mem = _new_member(templates[key], spec, closure_ratio, open_ratio, n_t)
                if mem.st.outcome == "failed":
                    finish(i, mem)
                    continue
                members[i] = mem
                load(i, mem)

    try:
        with jax.enable_x64(np_dtype == np.float64):
            j_lmin = np.asarray(l_min, dtype=np_dtype)
            j_tmax = np.asarray(t_max, dtype=np_dtype)
            refill()
            while any(m is not None for m in members):
                need_w = max(len(m.net.wound) for m in members if m is not None)
                if need_w > caps.w:  # a wound gained sides by T1s: grow (one recompile)
                    caps.w = 2 * need_w
                    wound_idx = _grow(wound_idx, caps.w)
                    for i, m in enumerate(members):
                        if m is not None:
                            wound_idx[i] = _wound_index(m.net.wound, caps.w)
                # One topology for the whole batch while every member still has its tissue's
                # initial one (no T1 yet): the faster shared layout; else each member its own.
                active = [m for m in members if m is not None]
                shared = len({m.topo_id for m in active}) == 1 and active[0].topo_id[0] == "tissue"
                if shared:
                    leaves = tuple(active[0].arrays[k] for k in _TOPO_FIELDS)
                else:
                    leaves = tuple(topo[k] for k in _TOPO_FIELDS)
                fn = _round_fn(cfg, caps.c, devices, shared)
                res = fn(j_tmax, j_lmin, j_ts, leaves, y, t0, par, wound_idx, close, opn, m0)
                res = jax.device_get(res)
                for i, mem in enumerate(members):
                    if mem is None:
                        continue
                    _advance(
                        mem,
                        i,
                        res,
                        t_grid,
                        t_max,
                        l_min,
                        l_new,
                        k_measure,
                        max_steps,
                        np_dtype,
                    )
                    if mem.done:
                        finish(i, mem)
                    else:
                        if mem.reload:
                            mem.arrays = None
                            mem.topo_id = ("own", mem.spec["run"])
                        load(i, mem)
                refill()
                now = time.monotonic()
                if writer is not None and pending and now - last_flush >= flush_every:
                    writer.append(pending, done_rows, done_traces)
                    pending.clear()
                    last_flush = now
                if stop_after is not None and n_finished >= stop_after:
                    break
    finally:  # also on an interrupt or error: what has finished is written
        if writer is not None and pending:
            writer.append(pending, done_rows, done_traces)
            pending.clear()


def _grow(wound_idx, w_cap):
    out = np.zeros((wound_idx.shape[0], w_cap), dtype=wound_idx.dtype)
    out[:, : wound_idx.shape[1]] = wound_idx
    out[:, wound_idx.shape[1] :] = wound_idx[:, :1]
    return out


def _advance(mem, i, res, t_grid, t_max, l_min, l_new, k_measure, max_steps, np_dtype):
    """Take one slot's round output: record the trace, act on its event, decide if done."""
    mem.done, mem.reload = False, False
    t_end = float(res["t_end"][i])
    n_v = len(mem.x)
    yv = np.array(res["y"][i][:, :n_v], dtype=np.float64).T.copy()
    yv[mem.pinned] = mem.x_fixed
    obs = np.asarray(res["obs"][i], dtype=np.float64)[: len(t_grid)]
    result = int(res["result"][i])
    mem.n_steps += int(res["n_steps"][i])
    mask = np.asarray(res["mask"][i])
    keep = (t_grid >= mem.t) if mem.first else (t_grid > mem.t)
    keep &= t_grid <= t_end + 1e-12 * max(1.0, t_end)
    keep &= np.all(np.isfinite(obs), axis=1)
    mem.trace[keep] = obs[keep]
    mem.first = mem.first and not t_end > mem.t
    t_start, mem.t = mem.t, t_end
    obs_end = np.asarray(res["obs_end"][i], dtype=np.float64)
    mem.last_ratio = obs_end[k_measure] / mem.m0
    if result not in _RESULT_CONTINUE or not np.all(np.isfinite(yv)):
        mem.st.status = _failure_message(result, yv)
        mem.st.outcome = "failed"
        mem.x = yv
        mem.done = True
        return
    mem.x = yv
    ops: list = []
    if mask.any():
        after_segment(
            mem.st, mem.net, mem.x, mask, t_end, l_min, l_new, mem.events, ops, k_measure, True
        )
        mem.n_t1 = sum(1 for e in mem.events if e[1] == "t1")
    if ops:
        mem.reload = True
        if mem.st.outcome is None:
            mem.last_ratio = mem.net.wound_measures(mem.x)[k_measure] / mem.m0
    # A round that ends on an event at its start time without a recognised condition would
    # repeat forever: count such rounds and give up after a few.
    mem.stalled = mem.stalled + 1 if (t_end <= t_start and not ops and not mask.any()) else 0
    if mem.st.outcome is not None or t_end >= t_max * (1 - 1e-12):
        mem.done = True
    elif mem.stalled >= 3:
        mem.st.status = f"no progress at t = {t_end:.6g}: an event fired but no condition was met"
        mem.st.outcome = "failed"
        mem.done = True
    elif mem.n_steps > max_steps:  # per run (simulate's limit is per segment)
        mem.st.status = f"step limit: more than max_steps = {max_steps} solver steps"
        mem.st.outcome = "failed"
        mem.done = True


class _SweepBar:
    """tqdm bar over runs, with the outcomes so far in its postfix (no-op when disabled)."""

    def __init__(self, total, initial, enabled):
        self.counts: dict[str, int] = {}
        self.bar = None
        if enabled:
            from tqdm.auto import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="run", desc="sweep")

    def record(self, outcome, update=True):
        self.counts[outcome] = self.counts.get(outcome, 0) + 1
        if self.bar is not None:
            if update:
                self.bar.update(1)
            self.bar.set_postfix(self.counts, refresh=False)

    def close(self):
        if self.bar is not None:
            self.bar.close()
