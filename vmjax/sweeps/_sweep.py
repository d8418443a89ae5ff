"""`sweep`: many simulations at once, batched on fixed-capacity padded arrays.

The host keeps a fixed number of *slots* (a multiple of the number of devices). Each slot holds
one run: its own network, positions, time and outcome bookkeeping (`vmjax.sweeps._slots`). A
*round* is one jitted call over every slot, split over the devices: with the default explicit
Euler, the fixed-step round of `vmjax.sweeps._kernel` (a `while_loop` of diffrax's Euler step
over the whole batch, the stop conditions checked every step); with an adaptive solver, a
vmapped `diffrax.diffeqsolve` of `simulate`'s segment. Between rounds the host acts on the
members that stopped (their exact stop, T1s, folds, outcomes), records finished runs (written
to disk as they complete) and refills their slots from the queue, so that finished members
stop costing work and array shapes never change (no recompilation).
"""

from __future__ import annotations

import glob
import math
import os
import time
from typing import Any, Literal

import diffrax
import jax
import numpy as np

from .. import theory
from .._domains import check, require_memory, warn_if_long
from .._util import progress_bar
from ..dynamics import (
    L_MIN_REFERENCE,
    L_NEW_REFERENCE,
    RunOptions,
    SegmentConfig,
    final_outcome,
)
from ..topology import TOPOLOGY_FIELDS
from ._files import SweepWriter, read_existing
from ._grid import expand_grid, grid_values, named_tissues, tissue_hash
from ._kernel import FixedStepConfig, clip_floor
from ._result import COLUMNS, SweepResult
from ._round import fixed_round_fn, replicated, round_fn
from ._slots import SlotPool, advance, advance_fixed, batch_capacity, new_member, template

__all__ = ["sweep"]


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
    steps_per_round: int | None = None,
    max_steps: int = 200_000,
    devices=None,
    out: str | os.PathLike | None = None,
    resume: bool = False,
    progress: bool = False,
    flush_every: float = 2.0,
    dtype: Literal["float64", "float32"] = "float64",
    process: tuple[int, int] | None = None,
    provenance: dict | None = None,
    allow_unphysical: bool = False,
    invalid_tissue: Literal["fail", "continue", "ignore"] = "fail",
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
    - `slots`: runs integrated at once (default 16 per device with `"euler"`, 32 with an
      adaptive solver; at most the number of runs); rounded up to a multiple of the number of
      devices.
    - `steps_per_round`: solver steps per jitted round at most (default 128 with `"euler"`,
      whose rounds also end once half of a device's members have stopped, and 64 with an
      adaptive solver, whose members restart their step-size control at round boundaries).
    - `max_steps`: step limit of one run; a run that reaches it is recorded as failed.
    - `devices`: the JAX devices to shard the batch over (default: all local devices; on a CPU
      set `jax.config.update("jax_num_cpu_devices", N)` right after `import jax`, as
      `vmjax sweep` does, to use N cores).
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
    t_start = time.perf_counter()
    named = named_tissues(tissues)
    runs = expand_grid(grid, named, bool(t1))
    opts = RunOptions.create(
        t_max,
        t1=t1,
        l_min=l_min,
        l_new=l_new,
        solver=solver,
        rtol=rtol,
        atol=atol,
        dt=dt,
        save_every=save_every,
        closure_ratio=closure_ratio,
        open_ratio=open_ratio,
        measure=measure,
        max_steps=max_steps,
        dtype=dtype,
        allow_unphysical=allow_unphysical,
        invalid_tissue=invalid_tissue,
        any_t1=any(r["t1"] for r in runs),
    )
    for name in ("gamma", "p0", "lambda_w"):
        for v in sorted({r[name] for r in runs}):
            check(name, v, unphysical=opts.allow_unphysical)
    if steps_per_round is None:
        steps_per_round = 128 if _fixed_step(opts) else 64
    steps_per_round = check("steps_per_round", steps_per_round)
    if isinstance(opts.solver, diffrax.AbstractImplicitSolver):
        raise ValueError(
            f"sweep needs an explicit solver (its batched forces are forward-only), got "
            f"{type(opts.solver).__name__}; use simulate for implicit solvers"
        )
    if resume and out is None:
        raise ValueError("resume=True needs the output directory `out`")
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
    timing = dict(rounds=0, rounds_s=0.0, stops=0, stops_s=0.0)
    try:
        if todo:
            runner = _Runner(named, todo, n_slots, devices, opts, steps_per_round, t_grid)
            runner.run(writer, done_rows, done_traces, bar, float(flush_every))
            timing.update(
                rounds=runner.n_rounds,
                rounds_s=runner.round_s,
                stops=runner.n_events,
                stops_s=runner.events_s,
            )
    finally:
        bar.close()
    if writer is not None:
        writer.finish(done_rows, done_traces)
    result = _result(done_rows, done_traces, t_grid, config, out, timing)
    total = time.perf_counter() - t_start
    timing.update(host_s=total - timing["rounds_s"], total_s=total)
    return result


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
        timing=timing,
    )


def _process_folder(out, p_index: int, p_count: int) -> str:
    """This process's output folder (`out/process-<i>` when several processes share a sweep)."""
    has_parts = bool(glob.glob(os.path.join(os.fspath(out), "process-*")))
    has_root = os.path.exists(os.path.join(os.fspath(out), "runs.csv"))
    if (p_count == 1 and has_parts) or (p_count > 1 and has_root):
        raise ValueError(
            f"{out} holds a sweep run by {'several processes' if has_parts else 'one process'}"
            f"; continue it with the same number of processes, or use another directory"
        )
    return os.path.join(os.fspath(out), f"process-{p_index}") if p_count > 1 else out


def _config(grid, named, runs, opts: RunOptions, steps_per_round, process, provenance) -> dict:
    """The JSON-able configuration of a sweep (`sweep.json`; compared on resume)."""
    fixed_step = opts.fixed_step
    return dict(
        grid={k: grid_values(k, v) for k, v in grid.items()},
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
        t_max=opts.t_max,
        t1=opts.t1,
        l_min=opts.l_min,
        l_new=opts.l_new,
        solver=type(opts.solver).__name__,
        controller=type(opts.controller).__name__,
        dt=opts.dt,
        rtol=None if fixed_step else opts.rtol,
        atol=None if fixed_step else opts.atol,
        save_every=opts.save_every,
        steps_per_round=steps_per_round,
        max_steps=opts.max_steps,
        closure_ratio=opts.closure_ratio,
        open_ratio=opts.open_ratio,
        measure=opts.measure,
        dtype=opts.dtype,
        allow_unphysical=opts.allow_unphysical,
        invalid_tissue=opts.invalid_tissue,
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

    def __init__(self, named, todo, n_slots, devices, opts: RunOptions, steps_per_round, t_grid):
        self.named, self.devices, self.opts, self.t_grid = named, tuple(devices), opts, t_grid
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
                dt=opts.dt,
                steps=self.steps_per_round,
                measure=opts.measure,
                use_t1=use_t1,
                watch_folds=opts.watch_folds,
            )
            self.scalars = np.array(
                [opts.t_max, clip_floor(opts.t_max, np_dtype), opts.l_min, 0.0], dtype=np_dtype
            )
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
        self.pool = SlotPool(n_slots, batch_capacity(named), opts, ctrl, t_grid)
        self.queue = _longest_first(named, todo)
        self.templates: dict = {}
        self.shared_topo: tuple = (None, None)  # (topo_id, device arrays)
        self.n_rounds, self.round_s = 0, 0.0  # rounds run, seconds in them (`timing`)
        self.n_events, self.events_s = 0, 0.0  # stopped members acted on, seconds on them

    def _member(self, spec):
        key = (spec["tissue_index"], bool(spec["t1"]))
        if self.pool.wound_grown:  # templates hold arrays of the old capacity
            self.templates.clear()
            self.pool.wound_grown = False
        if key not in self.templates:
            self.templates[key] = template(self.named[key[0]], key[1], self.opts, self.pool.caps)
        return new_member(self.templates[key], spec, self.opts, len(self.t_grid))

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
        last_flush = time.monotonic()
        try:
            with jax.enable_x64(self.opts.np_dtype == np.float64):
                self._refill()
                while self.pool.active():
                    if self.fixed:
                        self._fixed_round()
                    else:
                        self._round()
                    self._refill()
                    now = time.monotonic()
                    if self.pending and now - last_flush >= flush_every:
                        self._flush()
                        last_flush = now
        finally:  # also on an interrupt or error: what has finished is written
            self._flush()

    def _round(self) -> None:
        """One jitted round over every slot, then each member's output taken on the host."""
        pool, opts = self.pool, self.opts
        shared, leaves = pool.round_inputs()
        fn = round_fn(self.cfg, pool.caps.cells, self.devices, shared)
        t = time.perf_counter()
        res = fn(
            np.asarray(opts.t_max, dtype=opts.np_dtype),
            np.asarray(opts.l_min, dtype=opts.np_dtype),
            self.j_ts,
            leaves,
            pool.y,
            pool.t0,
            pool.par,
            pool.close,
            pool.opn,
            pool.m0,
        )
        res = jax.device_get(res)
        self.n_rounds, self.round_s = self.n_rounds + 1, self.round_s + time.perf_counter() - t
        for i, mem in enumerate(pool.members):
            if mem is None:
                continue
            advance(mem, i, res, self.t_grid, opts)
            if mem.done:
                self._finish(i, mem)
                continue
            if mem.reload:
                mem.arrays = None
                mem.topo_id = ("own", mem.spec["run"])
            pool.load(i, mem)

    def _fixed_round(self) -> None:
        """One fixed-step round over every slot; only the members that stopped (on a
        condition, at t_max, or failing) need the host afterwards."""
        pool = self.pool
        shared, leaves = pool.round_inputs()
        cfg = FixedStepConfig(
            **self.kcfg,
            n_cells=pool.caps.cells,
            n_vertices=pool.caps.vertices,
            shared=shared,
        )
        fn = fixed_round_fn(cfg, self.opts.solver, self.opts.controller, self.devices)
        # The round ends once half of a device's slots wait for the host (against a quarter,
        # with 64 steps at most: ~15% faster on the Fig. 4a grid, `docs/sweep.md`).
        self.scalars[3] = max(1, pool.n_slots // len(self.devices) // 2)
        if shared:  # kept on the devices while the batch shares it
            key = (pool.active()[0].topo_id, pool.caps)
            if self.shared_topo[0] != key:
                topo = dict(zip(TOPOLOGY_FIELDS, leaves))
                self.shared_topo = (key, jax.device_put(topo, replicated(self.devices)))
            topo = self.shared_topo[1]
        else:
            topo = dict(zip(TOPOLOGY_FIELDS, leaves))
        t = time.perf_counter()
        res = jax.device_get(fn(self.scalars, topo, pool.y, pool.state, pool.ctrl, pool.fresh))
        self.n_rounds, self.round_s = self.n_rounds + 1, self.round_s + time.perf_counter() - t
        res["finite"] = np.isfinite(res["y"]).all(axis=(1, 2))
        pool.store(res)
        for i, mem in enumerate(pool.members):
            t = time.perf_counter()
            if mem is None or not advance_fixed(mem, i, res, pool, self.opts):
                continue
            if mem.done:
                self._finish(i, mem)
            else:
                if mem.reload:
                    mem.arrays = None
                    mem.topo_id = ("own", mem.spec["run"])
                pool.load(i, mem)
            self.n_events, self.events_s = (
                self.n_events + 1,
                self.events_s + time.perf_counter() - t,
            )

    def _finish(self, i: int, mem) -> None:
        row, trace = _row(mem, self.opts)
        self.done_rows[row["run"]], self.done_traces[row["run"]] = row, trace
        self.pending.append(row["run"])
        self.pool.free(i)
        self.bar.record(row["outcome"])

    def _refill(self) -> None:
        pool = self.pool
        for i in range(pool.n_slots):
            while pool.members[i] is None and self.queue:
                mem = self._member(self.queue.pop())
                if mem.st.outcome == "failed":
                    self._finish(i, mem)
                    continue
                pool.load(i, mem)

    def _flush(self) -> None:
        if self.writer is not None and self.pending:
            self.writer.append(self.pending, self.done_rows, self.done_traces)
            self.pending.clear()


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


def _row(mem, opts: RunOptions) -> tuple[dict, np.ndarray]:
    """The table row and trace of a finished member."""
    outcome, closure_time = final_outcome(mem.st, mem.last_ratio, mem.t, opts.closure_ratio)
    area_f, perim_f = mem.net.wound_measures(mem.x)
    failed = outcome == "failed"
    row = dict(
        {k: mem.spec[k] for k in _SPEC_COLUMNS},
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
