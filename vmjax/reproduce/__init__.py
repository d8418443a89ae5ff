"""The paper, reproduced: its Figs. 1-6 and fitted laws from one call, set beside the printed
values and the mean field (`docs/reproduce.md`).

- `reproduce(out, mode="quick" | "full", resume=False)` runs the studies and writes every
  figure (PNG), the data behind it (CSV), `summary.json` and `REPORT.md` -> `ReproduceResult`;
- `STUDIES`: the networks and grids of each mode; `PAPER`: the printed laws (read-only).
"""

from ._studies import PAPER as PAPER
from ._studies import PRESETS as PRESETS
from ._studies import STUDIES as STUDIES
from ._studies import Study as Study


def __getattr__(name: str):
    # `reproduce` and its result load JAX and equinox: only on first use, so that the command
    # line can read `PRESETS` while it builds its parser (before equinox is configured).
    if name in ("reproduce", "ReproduceResult"):
        import importlib

        return getattr(importlib.import_module("._run", __name__), name)
    raise AttributeError(f"module 'vmjax.reproduce' has no attribute {name!r}")
