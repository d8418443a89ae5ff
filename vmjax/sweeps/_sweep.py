"""`sweep`: many simulations at once, batched on fixed-capacity padded arrays.

The host keeps a fixed number of *slots* (a multiple of the number of devices). Each slot holds
one run: its own network, positions, time and outcome bookkeeping (`vmjax.sweeps._slots`). A
*round* is one jitted call over every slot, split over the devices: with the default explicit
Euler, the fixed-step round of `vmjax.sweeps._kernel` (a `while_loop` of diffrax's Euler step
over the whole batch, the stop conditions checked every step); with an adaptive solver, a
vmapped `diffrax.diffeqsolve` of `simulate`'s segment. Between rounds the host acts on the
members that stopped (their exact stop, T1s, folds, outcomes), records finished runs (written
to disk as they complete) and refills their slots from the queue, so that finished members
stop costing work and array shapes never change (no recompilation). With the fixed-step round,
two groups of slots can take turns (`GROUPS`): one group's round runs on the devices while the
host acts on the other's members; a member whose Euler step is too coarse for its dynamics is
run again with half the step (`vmjax.dynamics._watch`). `docs/sweep.md` has the design and its
measurements.
"""

from __future__ import annotations

import glob
import math
import os
import time

import diffrax
import jax
import numpy as np

from .. import theory
from .._domains import DOMAINS, ArgumentError, check, check_params, require_memory, warn_if_long
from .._results import Outcome
from .._util import progress_bar
from ..dynamics import RunOptions
from ..dynamics.internal import SegmentConfig, final_outcome, with_run_options
from ..physics import AbstractTension
from ._files import SweepWriter, columns, read_existing
from ._grid import columns_of, expand_grid, grid_values, named_tissues, run_key, tissue_hash
from ._kernel import FixedStepConfig
from ._result import SweepResult
from ._round import Packing, batch_sharding, fixed_round_fn, replicated, round_fn
from ._slots import SlotPool, advance, advance_fixed, batch_capacity, new_member, template

#: Fold-watch crossings the device answers per iteration and device (more stop for the host).
DEVICE_STARS = 4
#: Groups of slots whose fixed-step rounds take turns on the devices (the host's work on one
#: group overlaps the other's round); `None`: two on accelerators, one on CPU devices, whose
#: cores are the host's (there the overlap measured slower, `docs/sweep.md`).
GROUPS = None


@with_run_options("sweep")
def sweep(
    tissues,
    grid: dict,
    t_max: float = DOMAINS["t_max"].default,
    *,
    slots: int | None = None,
    steps_per_round: int | None = None,
    devices=None,
    out: str | os.PathLike | None = None,
    resume: bool = False,
    progress: bool = False,
    flush_every: float = 2.0,
    process: tuple[int, int] | None = None,
    provenance: dict | None = None,
    **options,
) -> SweepResult:
    """Simulate every combination of a parameter grid with every tissue, batched.

    Each run follows the same rules as `vmjax.simulate` (overdamped dynamics, T1s below
    `l_min`, collapse of a triangular wound, closure below `closure_ratio` and opening above
    `open_ratio` times the initial wound measure, stop at the outcome or `t_max`), and with the
    same solver and step it gives the same outcome and closure time. The runs are integrated
    together: `slots` of them at a time in one batched round, split over `devices`.

    **Arguments:**

    - `tissues`: a wounded `Tissue`, a list of them, a dict `{name: Tissue}`, or a list of
      `NamedTissue` (the name and seed label the rows).
    - `grid`: dict of the values to sweep, keys among `GRID_KEYS` (`gamma`, `p0`, `lambda_w`:
      numbers or sequences; `t1`: bool or list of bools). Absent keys take the defaults of
      `vmjax.Params` and the `t1` option.
    - `t_max`: final time (tau_mu).
    - `slots`: runs integrated at once (default 16 per device with `"euler"`, 32 with an
      adaptive solver; at most the number of runs); rounded up to a multiple of the number of
      devices.
    - `steps_per_round`: solver steps per jitted round at most (default 128 with `"euler"`,
      whose rounds also end once half of a device's members have stopped, and 64 with an
      adaptive solver, whose members restart their step-size control at round boundaries).
    - `devices`: the JAX devices to shard the batch over (default: all local devices; on a CPU
      set `jax.config.update("jax_num_cpu_devices", N)` right after `import jax`, as
      `vmjax sweep` does, to use N cores).
    - `out`: directory for `runs.csv`, `traces.npz` and `sweep.json`, written as runs complete.
    - `resume`: continue the sweep in `out`: runs already in `runs.csv` are kept, not rerun.
    - `progress`: show a progress bar (runs done, outcomes so far, time left) when stderr is a
      terminal.
    - `flush_every`: seconds between writes of completed runs.
    - `process`: `(index, count)` to take only this process's share of the runs (every
      `count`-th run from `index`); default `(jax.process_index(), jax.process_count())`, so
      that after `jax.distributed.initialize` each host runs its share into `out/process-<i>`.
    - `provenance`: a JSON-able dict saying how the tissues were made (generator, seeds,
      relaxation...); recorded in `sweep.json` and compared on resume (`vmjax sweep` fills it
      with its `NetworkSpec`).

    The run's options, as for `simulate` (`docs/simulate.md`); here the default solver is
    `"euler"` (explicit Euler with the fixed step `dt`, the paper's scheme: members never wait
    for each other's step sizes) and `max_steps` counts the steps of one run, as in `simulate`:

    {run_options}

    **Returns:** a `SweepResult`.

    **Raises:** `vmjax.ArgumentError` (a `ValueError`) for a bad grid (empty, NaN, negative
    gamma, unknown keys), bad options, or an `out` directory holding a different sweep. A
    failing member (NaN, step limit, topology error) does not raise: its row has outcome
    `"failed"` and a `status`.
    """
    t_start = time.perf_counter()
    named = named_tissues(tissues)
    t1 = options.get("t1", DOMAINS["t1"].default)
    runs = expand_grid(grid, named, bool(t1))
    opts = RunOptions.create("sweep", t_max=t_max, any_t1=any(r["t1"] for r in runs), **options)
    checked, extra = set(), columns_of(grid)
    for r in runs:  # each distinct point of the grid in the model's physical range
        key = run_key(r, extra)
        if key not in checked:
            checked.add(key)
            check_params(r["params"], opts.allow_unphysical)
    if steps_per_round is None:
        steps_per_round = 128 if _fixed_step(opts) else 64
    steps_per_round = check("steps_per_round", steps_per_round)
    if isinstance(opts.solver, diffrax.AbstractImplicitSolver):
        raise ArgumentError(
            "solver",
            type(opts.solver).__name__,
            "must be an explicit solver (a sweep's batched forces are forward-only); use "
            "simulate for implicit solvers",
        )
    if resume and out is None:
        raise ArgumentError("resume", True, "needs the output directory `out`")
    devices = tuple(jax.local_devices() if devices is None else devices)
    if not devices:
        raise ArgumentError("devices", devices, "no devices to run on")
    if process is None:
        process = (jax.process_index(), jax.process_count())
    p_index, p_count = int(process[0]), int(process[1])
    if not 0 <= p_index < p_count:
        raise ArgumentError("process", process, "must be (index, count) with 0 <= index < count")
    mine = [r for r in runs if r["run"] % p_count == p_index]
    if out is not None:
        out = _process_folder(out, p_index, p_count)
    t_grid = opts.save_grid(100_000)
    config = _config(grid, named, runs, opts, steps_per_round, (p_index, p_count), provenance)

    done_rows: dict[int, dict] = {}
    done_traces: dict[int, np.ndarray] = {}
    writer = None
    if out is not None:
        if resume:
            done_rows, done_traces = read_existing(out, config, runs)
        writer = SweepWriter(out, config, t_grid, fresh=not resume)
        writer.save_tissues(named)
    todo = [r for r in mine if r["run"] not in done_rows]

    n_slots = _n_slots(slots, len(devices), len(todo), _fixed_step(opts))
    _resources(named, mine, todo, n_slots, len(devices), opts, len(t_grid))
    bar = _SweepBar(len(mine), len(mine) - len(todo), progress)
    for row in done_rows.values():
        bar.record(row["outcome"], update=False)
    timing = dict(rounds=0, rounds_s=0.0, stops=0, stops_s=0.0, idle_s=0.0, groups=0)
    try:
        if todo:
            extra = tuple(config["columns"])
            runner = _Runner(named, todo, n_slots, devices, opts, steps_per_round, t_grid, extra)
            runner.run(writer, done_rows, done_traces, bar, float(flush_every))
            timing.update(
                rounds=runner.n_rounds,
                rounds_s=runner.round_s,
                stops=runner.n_events,
                stops_s=runner.events_s,
                idle_s=runner.idle_s,
                groups=len(runner.pools),
            )
    finally:
        bar.close()
    if writer is not None:
        writer.finish(done_rows, done_traces)
    total = time.perf_counter() - t_start
    timing.update(host_s=total - timing["rounds_s"], total_s=total)
    return _result(done_rows, done_traces, t_grid, config, out, timing)


def _resources(named, mine, todo, n_slots, n_dev, opts: RunOptions, n_t: int) -> None:
    """Refuse a sweep that cannot fit in memory; warn when it is expected to take very long."""
    n_v = max(n.tissue.n_vertices for n in named)
    # The traces (kept in memory and written), the rows, and per slot the solver's state,
    # saves and padded topology (measured order of magnitude: 64 copies of the positions).
    need = len(mine) * (n_t * 2 * 8 * 2 + 2048) + n_slots * n_v * 2 * 8 * 64
    require_memory(need, f"a sweep of {len(mine)} runs ({n_t} records each)", "grid", len(mine))
    seconds = len(todo) * opts.expected_steps() * opts.step_cost(n_v) / n_dev
    warn_if_long(seconds, f"this sweep of {len(todo)} runs")


def _n_slots(slots, n_dev: int, n_todo: int, fixed: bool) -> int:
    """Runs integrated at once: by default 16 per device for the fixed-step round (where a
    batch of 16 costs the least per member and step on a CPU, `docs/sweep.md`) and 32 for the
    adaptive one; at most the runs to do, rounded up to a multiple of the number of devices."""
    n_slots = (16 if fixed else 32) * n_dev if slots is None else check("slots", slots)
    n_slots = max(1, min(n_slots, n_todo))
    return int(math.ceil(n_slots / n_dev) * n_dev)


def _result(done_rows, done_traces, t_grid, config, out, timing) -> SweepResult:
    order = sorted(done_rows)
    table = {c: np.array([done_rows[i][c] for i in order]) for c in columns(config)}
    if not order:
        table = {c: np.zeros(0) for c in columns(config)}
    traces = np.array([done_traces[i] for i in order]).reshape(len(order), len(t_grid), 2)
    return SweepResult(
        table=table,
        t=t_grid,
        area=traces[:, :, 0],
        perimeter=traces[:, :, 1],
        config=config,
        out=None if out is None else os.fspath(out),
        timing=timing,
    )


def _process_folder(out, p_index: int, p_count: int) -> str:
    """This process's output folder (`out/process-<i>` when several processes share a sweep)."""
    has_parts = bool(glob.glob(os.path.join(os.fspath(out), "process-*")))
    has_root = os.path.exists(os.path.join(os.fspath(out), "runs.csv"))
    if (p_count == 1 and has_parts) or (p_count > 1 and has_root):
        raise ArgumentError(
            "out",
            os.fspath(out),
            f"holds a sweep run by {'several processes' if has_parts else 'one process'}",
            "continue it with the same number of processes, or use another directory",
        )
    return os.path.join(os.fspath(out), f"process-{p_index}") if p_count > 1 else out


def _config(grid, named, runs, opts: RunOptions, steps_per_round, process, provenance) -> dict:
    """The JSON-able configuration of a sweep (`sweep.json`; compared on resume)."""
    return dict(
        grid={k: _json_axis(grid_values(k, v)) for k, v in grid.items()},
        columns=list(columns_of(grid)),
        # With a fixed step, the step each run used (the accuracy watch may refine it).
        result_columns=["dt"] if _fixed_step(opts) else [],
        tissues=[
            dict(
                name=n.name,
                seed=int(n.seed),
                n_cells=n.tissue.n_cells,
                wound_cells=n.tissue.n_wound_cells,
                sha256=tissue_hash(n.tissue),
            )
            for n in named
        ],
        n_runs=len(runs),
        **opts.config(),
        steps_per_round=steps_per_round,
        process=list(process),
        provenance=provenance,
    )


def _longest_first(named, todo: list[dict]) -> list[dict]:
    """The runs in the order to start them (the queue pops from its end).

    Runs of one tissue and T1 setting together, so that batches can share a topology; within
    a group the longest first (longest-processing-time scheduling: the last wave, when slots
    empty and idle, is short). The length is guessed from the distance to the mean-field
    closure threshold (Eq. 10, hexagonal rho), where runs are slowest; only the order of the
    work depends on it, never a result.
    """
    p0 = np.array([r["p0"] for r in todo])
    n_w = np.array([r["wound_cells"] for r in todo], dtype=np.float64)
    n_c = np.array([named[r["tissue_index"]].tissue.n_cells for r in todo]) + n_w
    gamma = np.array([r["gamma"] for r in todo])
    # Eq. 10 is linear in gamma (which a sweep may set to 0): evaluate at gamma = 1.
    unit = np.asarray(theory.lambda_clo(np.maximum(p0, 1e-9), gamma=1.0, n_cells=n_c, n_wound=n_w))
    distance = np.abs(np.array([r["lambda_w"] for r in todo]) - gamma * unit)
    order = sorted(
        range(len(todo)),
        key=lambda k: (todo[k]["tissue_index"], not todo[k]["t1"], distance[k], todo[k]["run"]),
        reverse=True,
    )
    return [todo[k] for k in order]


class _Runner:
    """The loop of rounds over a queue of runs: refill the slots, run a round, take its output."""

    def __init__(
        self, named, todo, n_slots, devices, opts: RunOptions, steps_per_round, t_grid, extra=()
    ):
        self.named, self.devices, self.opts, self.t_grid = named, tuple(devices), opts, t_grid
        self.extra = tuple(extra)  # the parameter columns of the grid beyond the contract's
        self.steps_per_round = int(steps_per_round)
        use_t1 = any(r["t1"] for r in todo)
        np_dtype = opts.np_dtype
        n_t = len(t_grid)
        n_pad = max(16, 1 << int(np.ceil(np.log2(n_t))))
        # The fixed-step round (explicit Euler) or, for adaptive solvers, a vmap of simulate's
        # diffrax segment.
        self.fixed = _fixed_step(opts)
        ctrl = None
        if self.fixed:
            self.kcfg = dict(
                steps=self.steps_per_round,
                measure=opts.measure,
                use_t1=use_t1,
                watch_folds=opts.watch_folds,
            )
            self.scalars = np.array([opts.l_min, 0.0], dtype=np_dtype)  # l_min, k_exit
            with jax.enable_x64(np_dtype == np.float64):
                ctrl = _controller_state(opts, n_slots)
        else:
            self.cfg = SegmentConfig(
                solver=opts.solver,
                controller=opts.controller,
                dt0=opts.dt,
                max_steps=self.steps_per_round,
                measure=opts.measure,
                use_t1=use_t1,
                watch_wound=True,
                n_snapshots=0,
                batched=True,
                save_energy=False,
                watch_folds=opts.watch_folds,
            )
            self.j_ts = np.full(n_pad, opts.t_max, dtype=np_dtype)
            self.j_ts[:n_t] = t_grid
        tension = _tension_template(todo)
        # Fixed-step rounds overlap the host's work: two groups of slots take turns, one
        # group's round running on the devices while the host acts on the other's members.
        groups = GROUPS
        if groups is None:
            groups = 1 if all(d.platform == "cpu" for d in self.devices) else 2
        n_groups = groups if self.fixed and len(todo) > n_slots else 1
        caps = batch_capacity(named)
        self.pools = [
            SlotPool(n_slots, caps, opts, _copy_tree(ctrl), t_grid, tension)
            for _ in range(n_groups)
        ]
        self.pool, self.caps = self.pools[0], caps
        self.queue = _longest_first(named, todo)
        self.templates: dict = {}
        self.shared_topo: dict = {}  # per group: (topo_id, device arrays)
        self.out_packing: dict = {}  # per compiled round: its outputs' `Packing`
        self.batch_sharding = batch_sharding(self.devices)
        self.n_rounds, self.round_s = 0, 0.0  # rounds run, seconds waited for them (`timing`)
        self.n_events, self.events_s = 0, 0.0  # stopped members acted on, seconds on them
        self.idle_s = 0.0  # seconds the devices waited for the host (estimated, `_take`)

    def _member(self, spec, refinements: int = 0):
        key = (spec["tissue_index"], bool(spec["t1"]))
        if key not in self.templates:
            self.templates[key] = template(self.named[key[0]], key[1], self.opts, self.caps)
        return new_member(self.templates[key], spec, self.opts, len(self.t_grid), refinements)

    def _load(self, pool: SlotPool, i: int, mem) -> None:
        """Put `mem` in slot `i` of `pool`; a wound that outgrew the capacity widens every
        group's (one recompilation) and the templates are made again."""
        pool.load(i, mem)
        if pool.wound_grown:
            pool.wound_grown = False
            self.caps = pool.caps  # the other groups follow when their round is taken
            self.templates.clear()  # they hold arrays of the old capacity

    def run(self, writer, done_rows, done_traces, bar, flush_every) -> None:
        """Integrate every queued run; finished runs go to `done_rows` / `done_traces` and to
        `writer` every `flush_every` seconds (and on the way out, also on an interrupt)."""
        self.writer, self.done_rows, self.done_traces, self.bar = (
            writer,
            done_rows,
            done_traces,
            bar,
        )
        self.pending: list[int] = []
        self.flush_every, self.last_flush = flush_every, time.monotonic()
        try:
            with jax.enable_x64(self.opts.np_dtype == np.float64):
                if self.fixed:
                    self._fixed_rounds()
                    return
                self._refill(self.pool)
                while self.pool.active():
                    self._round()
                    self._refill(self.pool)
                    self._maybe_flush()
        finally:  # also on an interrupt or error: what has finished is written
            self._flush()

    def _maybe_flush(self) -> None:
        now = time.monotonic()
        if self.pending and now - self.last_flush >= self.flush_every:
            self._flush()
            self.last_flush = now

    def _fixed_rounds(self) -> None:
        """The fixed-step rounds of every group, overlapped: while one group's round runs on
        the devices (dispatched asynchronously), the host takes the other's output, acts on its
        stopped members and refills its slots, then dispatches its next round behind the
        running one; the devices wait only when the host's work outlasts a round."""
        running: dict[int, tuple] = {}
        for g, pool in enumerate(self.pools):
            self._refill(pool)
            if pool.active():
                running[g] = self._dispatch(g)
        while running:
            for g, pool in enumerate(self.pools):
                if g not in running:
                    continue
                t = time.perf_counter()
                out, out_packing = running.pop(g)
                res = out_packing.unpack(jax.device_get(out))
                self.round_s += time.perf_counter() - t
                others = [running[h][0] for h in running]
                self._take(pool, res, others)
                self._refill(pool)
                t_idle = self._idle_since
                if pool.active():
                    running[g] = self._dispatch(g)
                if t_idle is not None:  # the devices had nothing to run since then
                    self.idle_s += time.perf_counter() - t_idle
                self._maybe_flush()

    def _round(self) -> None:
        """One jitted round over every slot, then each member's output taken on the host."""
        pool, opts = self.pool, self.opts
        shared, leaves = pool.round_inputs()
        fn = round_fn(self.cfg, pool.caps.cells, self.devices, shared, pool.fields)
        t = time.perf_counter()
        res = fn(np.asarray(opts.l_min, dtype=opts.np_dtype), self.j_ts, leaves, pool.y, pool.state)
        res = jax.device_get(res)
        self.n_rounds, self.round_s = self.n_rounds + 1, self.round_s + time.perf_counter() - t
        for i, mem in enumerate(pool.members):
            if mem is None:
                continue
            advance(mem, i, res, self.t_grid, opts)
            if mem.done:
                self._finish(pool, i, mem)
                continue
            if mem.reload:
                mem.arrays = None
                mem.topo_id = ("own", mem.spec["run"])
            self._load(pool, i, mem)

    def _dispatch(self, g: int):
        """Start group `g`'s next fixed-step round on the devices; returns its (future)
        output. The host's buffers of the group are not touched until it is taken."""
        pool = self.pools[g]
        shared, leaves = pool.round_inputs()
        cfg = FixedStepConfig(
            **self.kcfg,
            n_cells=pool.caps.cells,
            n_vertices=pool.caps.vertices,
            shared=shared,
            # Fold-watch crossings answered on the device (`vmjax.sweeps._stars`), up to this
            # many per device and iteration: the flat layout only.
            device_stars=0 if shared or not self.opts.watch_folds else DEVICE_STARS,
        )
        # The round ends once half of a device's slots wait for the host (against a quarter,
        # with 64 steps at most: ~15% faster on the Fig. 4a grid, `docs/sweep.md`).
        scalars = self.scalars.copy()
        scalars[1] = max(1, pool.n_slots // len(self.devices) // 2)
        shared_topo = None
        if shared:  # kept on the devices while the batch shares it
            key = (pool.active()[0].topo_id, pool.caps)
            if self.shared_topo.get(g, (None,))[0] != key:
                topo = dict(zip(pool.fields, leaves))
                self.shared_topo[g] = (key, jax.device_put(topo, replicated(self.devices)))
            shared_topo = self.shared_topo[g][1]
        # The batched inputs travel packed, a few arrays (`Packing`).
        inputs = (None if shared else dict(zip(pool.fields, leaves)),) + (
            pool.y,
            pool.state,
            pool.ctrl,
            pool.fresh,
        )
        packing = Packing.of(inputs)
        fn, out_packing = fixed_round_fn(
            cfg, self.opts.solver, self.opts.controller, self.devices, packing
        )
        # Put on the devices explicitly: a sharded call given numpy arrays takes ~6 ms to
        # split them itself, against ~0.5 ms here (2 CPU devices).
        arrays = jax.device_put(packing.pack(inputs), self.batch_sharding)
        key = (cfg, packing)
        if key not in self.out_packing:
            self.out_packing[key] = out_packing(scalars, shared_topo, arrays)
        t = time.perf_counter()
        # The group's host buffers are not changed until its output is taken.
        out = fn(scalars, shared_topo, arrays)
        self.n_rounds, self.round_s = self.n_rounds + 1, self.round_s + time.perf_counter() - t
        return out, self.out_packing[key]

    def _take(self, pool: SlotPool, res: dict, others: list) -> None:
        """Take a group's round output: every member's state and trace, then the members that
        stopped (on a condition, at t_max, failing, or re-stepped by the accuracy watch). While
        the host works, `others` (the rounds in flight) are watched: once none is left to run,
        the devices wait for the host (`idle_s`)."""
        self._idle_since = None if others else time.perf_counter()
        res["finite"] = np.isfinite(res["y"]).all(axis=(1, 2))
        pool.store(res)
        if pool.caps != self.caps:  # another group's wound outgrew the capacity
            pool.grow_to(self.caps)
            pool.wound_grown = False
        for i, mem in enumerate(pool.members):
            if self._idle_since is None and all(_ready(o) for o in others):
                self._idle_since = time.perf_counter()
            t = time.perf_counter()
            if mem is None or not advance_fixed(mem, i, res, pool, self.opts):
                continue
            if mem.restep:  # the accuracy watch: the run again from t = 0, its step halved
                self._load(pool, i, self._member(mem.spec, mem.refinements + 1))
            elif mem.done:
                self._finish(pool, i, mem)
            else:
                if mem.reload:
                    mem.arrays = None
                    mem.topo_id = ("own", mem.spec["run"])
                self._load(pool, i, mem)
            self.n_events, self.events_s = (
                self.n_events + 1,
                self.events_s + time.perf_counter() - t,
            )
        if self._idle_since is None and all(_ready(o) for o in others):
            self._idle_since = time.perf_counter()

    def _finish(self, pool: SlotPool, i: int, mem) -> None:
        row, trace = _row(mem, self.opts, self.extra)
        self.done_rows[row["run"]], self.done_traces[row["run"]] = row, trace
        self.pending.append(row["run"])
        pool.free(i)
        self.bar.record(row["outcome"])

    def _refill(self, pool: SlotPool) -> None:
        for i in range(pool.n_slots):
            while pool.members[i] is None and self.queue:
                mem = self._member(self.queue.pop())
                if mem.st.outcome == Outcome.failed:
                    self._finish(pool, i, mem)
                    continue
                self._load(pool, i, mem)

    def _flush(self) -> None:
        if self.writer is not None and self.pending:
            self.writer.append(self.pending, self.done_rows, self.done_traces)
            self.pending.clear()


def _tension_template(runs: list[dict]):
    """The wound-tension structure the members of a sweep share (`batch_tension`): a Ramp, or
    the sweep's `PiecewiseLinear` profiles (all with the same number of knots).

    **Raises:** `vmjax.ArgumentError` for a grid that mixes ramps and piecewise profiles, or
    piecewise profiles of different lengths.
    """
    kinds = {}
    for r in runs:
        lam = r["params"].lambda_w
        if isinstance(lam, AbstractTension):
            kinds.setdefault((lam.kind, np.shape(getattr(lam, "times", ()))), lam)
    if len(kinds) > 1:
        raise ArgumentError(
            "grid['lambda_w']",
            sorted(k for k, _ in kinds),
            "mixes tension profiles of different kinds or sizes; sweep them separately",
        )
    return next(iter(kinds.values()), None)


def _ready(out) -> bool:
    """Whether a dispatched round's output is computed (its first leaf, as they finish
    together)."""
    return jax.tree.leaves(out)[0].is_ready()


def _copy_tree(tree):
    return None if tree is None else jax.tree.map(np.copy, tree)


def _fixed_step(opts: RunOptions) -> bool:
    """Whether the sweep's rounds are the fixed-step kernel (explicit Euler, a constant step)."""
    return opts.fixed_step and isinstance(opts.solver, diffrax.Euler)


def _controller_state(opts: RunOptions, n: int):
    """Host buffers for the step controller's state of `n` slots (its pytree, `(n,)` leaves)."""
    struct = jax.eval_shape(
        lambda t: opts.controller.init(None, t, opts.t_max, None, opts.dt, None, None, None)[1],
        jax.ShapeDtypeStruct((n,), opts.np_dtype),
    )
    return jax.tree.map(lambda s: np.zeros((n,), s.dtype), struct)


_SPEC_COLUMNS = ("run", "gamma", "p0", "lambda_w", "tissue", "seed", "wound_cells", "t1")


def _json_axis(values: list) -> list:
    """A grid axis for `sweep.json` (tension profiles as their records)."""
    return [v.as_dict() if hasattr(v, "as_dict") else v for v in values]


def _row(mem, opts: RunOptions, extra: tuple = ()) -> tuple[dict, np.ndarray]:
    """The table row and trace of a finished member."""
    outcome, closure_time = final_outcome(mem.st, mem.last_ratio, mem.t, opts.closure_ratio)
    area_f, perim_f = mem.net.wound_measures(mem.x)
    failed = outcome == Outcome.failed
    row = dict(
        {k: mem.spec[k] for k in _SPEC_COLUMNS + tuple(extra)},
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
    if opts.fixed_step:  # the step the run used (the accuracy watch may have refined it)
        row["dt"] = mem.dt
    return row, mem.trace


class _SweepBar:
    """Progress over runs, with the outcomes so far in its postfix (no-op when disabled)."""

    def __init__(self, total, initial, enabled):
        self.counts: dict[str, int] = {}
        self.bar = progress_bar(enabled, total=total, initial=initial, unit="run", desc="sweep")

    def record(self, outcome, update=True):
        self.counts[outcome] = self.counts.get(outcome, 0) + 1
        if update:
            self.bar.update(1)
        self.bar.set_postfix(self.counts, refresh=False)

    def close(self):
        self.bar.close()
