"""The result of a sweep: one row per run, the traces, the configuration."""

from __future__ import annotations

from typing import Any

import equinox as eqx
import numpy as np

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


class SweepResult(eqx.Module):
    """Every run of a sweep (returned by `sweep`, or read back by `load_sweep`).

    **Fields:**

    - `table`: dict of column arrays, one row per run in grid order (`COLUMNS`, then the
      grid's parameter columns and, with a fixed step, `dt`: the step the run used, which the
      accuracy watch may have refined; `closure_time` NaN when the wound never closed).
    - `t`: `(T,)` the common time grid of the traces (tau_mu).
    - `area`, `perimeter`: `(N, T)` wound area (units of mean A0) and perimeter (units of
      sqrt(mean A0)) of each run on `t`; NaN after the run stopped.
    - `config`: the sweep's configuration (JSON-able; also written to `sweep.json`).
    - `out`: the output directory, or `None`.
    - `timing`: where this call's time went (seconds; empty for `load_sweep`): `rounds`,
      `rounds_s` (dispatching the jitted rounds and waiting for them, the first one's tracing
      and compilation included), `host_s` (the host's work around them: set-up, refills,
      files, and the members that stopped), of which `stops_s` on the `stops` members that
      stopped on an event or finished (with a fixed step: locating the stop, T1s, fold checks,
      outcomes), `idle_s` (with a fixed step: the time the devices had no round to run, an
      estimate), `groups` (the groups of slots taking turns on the devices) and `total_s`;
      not written to the files.
    """

    table: dict
    t: np.ndarray
    area: np.ndarray
    perimeter: np.ndarray
    config: dict
    out: str | None = None
    timing: dict = eqx.field(default_factory=dict)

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
