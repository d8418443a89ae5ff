"""Files of a sweep: `runs.csv`, `traces.npz` and `sweep.json`, written as runs complete, and
the networks as `tissues/<name>.json`.

Crash safety: each flush first writes the traces of the newly completed runs to a new part
file (`traces.parts/part-NNNNNN.npz`, atomically renamed into place), then appends their rows
to `runs.csv` and fsyncs it. A run counts as done once its row is in `runs.csv`; on resume a
torn last line is dropped and the file rewritten clean, so a killed sweep loses at most the runs
of the flush in progress and never duplicates one. `finish` gathers all traces into
`traces.npz` (sorted by run) and removes the parts.
"""

from __future__ import annotations

import csv
import glob
import json
import math
import os
import time

import numpy as np

from .._domains import ArgumentError, DataError
from .._util import atomic_json, json_default, versions
from ._grid import run_key
from ._result import COLUMNS, SweepResult


def tissue_path(out, name: str) -> str:
    """Where a sweep in `out` keeps its network `name`: `tissues/<name>.json` (characters other
    than letters, digits and `._+-` replaced by `_`)."""
    import re

    return os.path.join(os.fspath(out), "tissues", re.sub(r"[^A-Za-z0-9._+-]", "_", name) + ".json")


_FLOAT = (
    "gamma",
    "p0",
    "lambda_w",
    "closure_time",
    "perimeter_0",
    "perimeter_final",
    "area_0",
    "area_final",
    "t_final",
)
_FLOAT = _FLOAT + ("k", "lambda_0", "lambda_1", "t_on", "t_ramp", "dt")
_INT = ("run", "seed", "wound_cells", "n_t1", "n_steps")
_BOOL = ("t1",)


def _fmt(v) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "true" if v else "false"
    if isinstance(v, (float, np.floating)):
        return "" if not math.isfinite(float(v)) else repr(float(v))
    return str(v)


def _parse(col: str, s: str):
    if col in _FLOAT:
        return float(s) if s != "" else math.nan
    if col in _INT:
        return int(s)
    if col in _BOOL:
        if s not in ("true", "false"):
            raise DataError(f"bad boolean {s!r}")
        return s == "true"
    return s


class SweepWriter:
    """Writes a sweep's files under `out` as runs complete."""

    def __init__(self, out, config: dict, t_grid: np.ndarray, fresh: bool):
        self.columns = columns(config)
        self.out = os.fspath(out)
        self.t_grid = np.asarray(t_grid)
        os.makedirs(self.out, exist_ok=True)
        self.csv_path = os.path.join(self.out, "runs.csv")
        self.parts = os.path.join(self.out, "traces.parts")
        if fresh and os.path.exists(self.csv_path):
            raise ArgumentError(
                "out",
                os.fspath(self.out),
                "already holds a sweep (runs.csv)",
                "continue it with resume (--resume) or choose another output directory",
            )
        os.makedirs(self.parts, exist_ok=True)
        if fresh or not os.path.exists(self.csv_path):
            with open(self.csv_path, "w", newline="") as f:
                csv.writer(f).writerow(self.columns)
        self.started = time.time()
        self.meta = dict(
            config=config,
            versions=versions(),
            status="running",
            started=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        )
        atomic_json(os.path.join(self.out, "sweep.json"), self.meta)
        existing = glob.glob(os.path.join(self.parts, "part-*.npz"))
        self.n_parts = 1 + max([int(os.path.basename(p)[5:11]) for p in existing], default=-1)

    def save_tissues(self, named) -> None:
        """Write each network as `tissues/<name>.json` (the wounded initial tissue), so that a
        run can be simulated again from the folder (`vmjax animate DIR --run N`)."""
        os.makedirs(os.path.join(self.out, "tissues"), exist_ok=True)
        for n in named:  # written whole or not at all; always this sweep's networks
            path = tissue_path(self.out, n.name)
            tmp = path + ".tmp"
            n.tissue.save(tmp)
            os.replace(tmp, path)

    def append(self, runs: list[int], rows: dict, traces: dict) -> None:
        """Persist the completed `runs` (traces first, then their rows)."""
        runs = sorted(runs)
        part = os.path.join(self.parts, f"part-{self.n_parts:06d}.npz")
        tmp = os.path.join(self.parts, f"tmp-{self.n_parts:06d}")  # not matched by part-*.npz
        with open(tmp, "wb") as f:
            np.savez(
                f,
                run=np.array(runs, dtype=np.int64),
                trace=np.array([traces[r] for r in runs]).reshape(len(runs), -1, 2),
            )
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, part)
        self.n_parts += 1
        with open(self.csv_path, "a", newline="") as f:
            w = csv.writer(f)
            for r in runs:
                w.writerow([_fmt(rows[r][c]) for c in self.columns])
            f.flush()
            os.fsync(f.fileno())

    def finish(self, rows: dict, traces: dict) -> None:
        """Write `traces.npz` (all runs, sorted), drop the parts, mark `sweep.json` complete."""
        order = sorted(rows)
        tr = np.array([traces[r] for r in order]).reshape(len(order), len(self.t_grid), 2)
        path = os.path.join(self.out, "traces.npz")
        tmp = os.path.join(self.out, "traces.tmp")
        with open(tmp, "wb") as f:
            np.savez_compressed(
                f,
                t=self.t_grid,
                run=np.array(order, dtype=np.int64),
                area=tr[:, :, 0],
                perimeter=tr[:, :, 1],
            )
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        for p in glob.glob(os.path.join(self.parts, "part-*.npz")):
            os.remove(p)
        try:
            os.rmdir(self.parts)
        except OSError:
            pass
        counts: dict[str, int] = {}
        for r in rows.values():
            counts[r["outcome"]] = counts.get(r["outcome"], 0) + 1
        complete = len(rows) >= _my_share(self.meta["config"])
        self.meta.update(
            status="complete" if complete else "incomplete",
            finished=time.strftime("%Y-%m-%dT%H:%M:%S%z"),
            wall_time_s=round(time.time() - self.started, 3),
            n_done=len(rows),
            outcomes=counts,
        )
        atomic_json(os.path.join(self.out, "sweep.json"), self.meta)


def _my_share(config: dict) -> int:
    n = int(config["n_runs"])
    i, p = config.get("process", [0, 1])
    return len(range(i, n, p))


def columns(config: dict) -> tuple[str, ...]:
    """The columns of a sweep's `runs.csv`: the contract's `COLUMNS`, then the parameter
    columns its grid adds (`config["columns"]`: a ramp's parameters, `k`, `tension`) and the
    results it adds (`config["result_columns"]`: `dt`, the step of a fixed-step run)."""
    return COLUMNS + tuple(config.get("columns", ())) + tuple(config.get("result_columns", ()))


def _read_csv(path: str, extra: tuple = ()) -> list[dict]:
    with open(path, newline="") as f:
        text = f.read()
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]  # a line torn by a kill during the write
    reader = csv.reader(lines)
    try:
        header = next(reader)
    except StopIteration:
        return []
    missing = [c for c in COLUMNS + tuple(extra) if c not in header]
    if missing:
        raise DataError(f"{path} is not a vmjax runs.csv: missing columns {missing}")
    rows = []
    for n, rec in enumerate(reader, start=2):
        if len(rec) != len(header):
            raise DataError(f"{path}, line {n}: expected {len(header)} fields, got {len(rec)}")
        try:
            rows.append({c: _parse(c, v) for c, v in zip(header, rec)})
        except ValueError as e:
            raise DataError(f"{path}, line {n}: {e}") from None
    return rows


def _read_traces(out: str) -> dict[int, np.ndarray]:
    """Traces in `out`: `traces.npz` and the part files of an unfinished sweep.

    A part file torn by a kill (it cannot be read) is skipped: its runs have no traces and are
    rerun on resume.
    """
    traces: dict[int, np.ndarray] = {}
    path = os.path.join(out, "traces.npz")
    if os.path.exists(path):
        try:
            with open(path, "rb") as fh, np.load(fh) as z:
                tr = np.stack([z["area"], z["perimeter"]], axis=-1)
                runs = z["run"]
        except Exception as e:  # zipfile, pickle or key errors of a damaged file
            raise DataError(f"{path} is damaged or not a vmjax traces.npz ({e})") from None
        for r, v in zip(runs, tr):
            traces[int(r)] = v
    for p in sorted(glob.glob(os.path.join(out, "traces.parts", "part-*.npz"))):
        try:
            with open(p, "rb") as fh, np.load(fh) as z:
                pairs = list(zip(z["run"], z["trace"]))
        except Exception:
            continue
        for r, v in pairs:
            traces[int(r)] = v
    return traces


def _comparable(config: dict) -> dict:
    # The process index differs between the folders of one sweep; their count must not.
    out = dict(config)
    out["process"] = list(config.get("process", [0, 1]))[1:]
    if out.get("controller") == "ConstantStepSize":
        # Fixed-step rows do not depend on the round length (`_kernel.py`): a sweep started
        # with another `steps_per_round` (the default was 64 before it became 128) resumes.
        out.pop("steps_per_round", None)
    return out


def read_existing(out, config: dict, runs: list[dict]):
    """Rows and traces already in `out` for a resumed sweep, after checking it is the same one.

    **Raises:** `ValueError` if `out` holds a sweep of another configuration or a row that
    does not match the grid.
    """
    out = os.fspath(out)
    meta_path = os.path.join(out, "sweep.json")
    csv_path = os.path.join(out, "runs.csv")
    if not os.path.exists(csv_path):
        return {}, {}
    if not os.path.exists(meta_path):
        if _read_csv(csv_path):
            raise DataError(f"{out} has runs.csv but no sweep.json: cannot check it is this sweep")
        return {}, {}
    with open(meta_path) as f:
        try:
            old = json.load(f)["config"]
        except (json.JSONDecodeError, KeyError):
            raise DataError(f"{meta_path} is not a vmjax sweep.json") from None
    a, b = (
        _comparable(json.loads(json.dumps(old))),
        _comparable(json.loads(json.dumps(config, default=json_default))),
    )
    diff = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    if diff:
        raise DataError(
            f"{out} holds a different sweep (differs in {', '.join(diff)}): resume it with "
            "the same settings, or choose another output directory"
        )
    traces = _read_traces(out)
    by_run = {r["run"]: r for r in runs}
    rows: dict[int, dict] = {}
    extra = tuple(config.get("columns", ()))
    for row in _read_csv(csv_path, extra):
        spec = by_run.get(row["run"])
        i, p = config.get("process", [0, 1])
        if spec is None or run_key(spec, extra) != run_key(row, extra) or row["run"] % p != i:
            raise DataError(f"{csv_path}: run {row['run']} does not belong to this sweep's grid")
        if row["run"] in traces:  # a row without its traces is rerun
            rows[row["run"]] = row
    # Rewrite runs.csv clean: no torn line, no duplicates, only runs with traces.
    tmp = csv_path + ".tmp"
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns(config))
        for r in sorted(rows):
            w.writerow([_fmt(rows[r][c]) for c in columns(config)])
    os.replace(tmp, csv_path)
    return rows, {r: traces[r] for r in rows}


def load_sweep(out):
    """Read a sweep's results back from its directory (all `process-*` parts merged).

    **Returns:** a `SweepResult`.

    **Raises:** `ValueError` if `out` holds no sweep or a malformed file.
    """
    out = os.fspath(out)
    dirs = sorted(glob.glob(os.path.join(out, "process-*")))
    if dirs and os.path.exists(os.path.join(out, "runs.csv")):
        raise DataError(f"{out} holds both a single-process sweep and process-* folders")
    dirs = dirs or [out]
    rows: dict[int, dict] = {}
    configs = []
    traces: dict[int, np.ndarray] = {}
    config = None
    t = None
    for d in dirs:
        csv_path = os.path.join(d, "runs.csv")
        meta_path = os.path.join(d, "sweep.json")
        if not os.path.exists(csv_path) or not os.path.exists(meta_path):
            raise DataError(f"{d} holds no vmjax sweep (runs.csv and sweep.json)")
        with open(meta_path) as f:
            try:
                config = json.load(f)["config"]
            except (json.JSONDecodeError, KeyError):
                raise DataError(f"{meta_path} is not a vmjax sweep.json") from None
        configs.append(config)
        tr = _read_traces(d)
        for row in _read_csv(csv_path, tuple(config.get("columns", ()))):
            if row["run"] in tr:
                rows[row["run"]] = row
                traces[row["run"]] = tr[row["run"]]
        n = int(math.floor(config["t_max"] / config["save_every"] + 1e-9))
        t = np.arange(n + 1) * config["save_every"]
    n_proc = int(configs[0].get("process", [0, 1])[1])
    if len(dirs) > 1 or n_proc > 1:
        found = sorted(int(c.get("process", [0, 1])[0]) for c in configs)
        if found != list(range(n_proc)):
            raise DataError(f"{out}: expected process-0 .. process-{n_proc - 1}, found {found}")
        if any(_comparable(c) != _comparable(configs[0]) for c in configs):
            raise DataError(f"{out}: the process-* folders hold different sweeps")
    order = sorted(rows)
    table = {c: np.array([rows[i][c] for i in order]) for c in columns(configs[0])}
    tr = np.array([traces[i] for i in order]).reshape(len(order), len(t), 2)
    return SweepResult(
        table=table,
        t=t,
        area=tr[:, :, 0],
        perimeter=tr[:, :, 1],
        config=dict(config, process=[0, 1]),
        out=out,
    )
