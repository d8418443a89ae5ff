"""Sweeps: many runs at once over a parameter grid and several networks, batched and resumable.

- `sweep` -> `SweepResult` (one row per run, `COLUMNS`, then the grid's parameter columns
  and, with a fixed step, `dt`; the traces; the configuration);
  `NamedTissue` labels a network's rows; `GRID_KEYS` are the axes a grid may vary;
- files: `runs.csv`, `traces.npz` and `sweep.json`, written as runs complete, read back by
  `load_sweep`; the networks in `tissues/` (`vmjax.sweeps.internal`: `tissue_path`, and
  `tissue_hash`, which fingerprints one as `sweep.json` records it);
- `NetworkSpec` and `build_networks`: the one builder of the networks of a simulation, a
  sweep and `vmjax reproduce`.

The package is named `sweeps` (not `sweep`) so that `vmjax.sweep` stays the function.
"""

from ._files import load_sweep as load_sweep
from ._grid import GRID_KEYS as GRID_KEYS
from ._grid import NamedTissue as NamedTissue
from ._networks import NetworkSpec as NetworkSpec
from ._networks import build_networks as build_networks
from ._result import COLUMNS as COLUMNS
from ._result import SweepResult as SweepResult
from ._sweep import sweep as sweep


# Internals (`vmjax.sweeps.internal`) under their old names here, with a warning.
def __getattr__(name):
    from .._util import moved_to_internal

    return moved_to_internal(__name__, name)
