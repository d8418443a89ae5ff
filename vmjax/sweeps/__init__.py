"""Sweeps: many runs at once over a parameter grid and several networks, batched and resumable.

- `sweep` -> `SweepResult` (one row per run, `COLUMNS`, then the grid's parameter columns
  and, with a fixed step, `dt`; the traces; the configuration);
  `NamedTissue` labels a network's rows; `GRID_KEYS` are the axes a grid may vary;
- files: `runs.csv`, `traces.npz` and `sweep.json`, written as runs complete, read back by
  `load_sweep`; the networks in `tissues/` (`tissue_path`; `tissue_hash` fingerprints one
  as `sweep.json` records it).

The package is named `sweeps` (not `sweep`) so that `vmjax.sweep` stays the function.
"""

from ._files import load_sweep as load_sweep
from ._files import tissue_path as tissue_path
from ._grid import GRID_KEYS as GRID_KEYS
from ._grid import NamedTissue as NamedTissue
from ._grid import tissue_hash as tissue_hash
from ._networks import NetworkSpec as NetworkSpec
from ._networks import build_networks as build_networks
from ._result import COLUMNS as COLUMNS
from ._result import SweepResult as SweepResult
from ._sweep import sweep as sweep
