"""The paper, reproduced: its Figs. 1-6 and fitted laws from one call, set beside the printed
values and the mean field (`docs/reproduce.md`).

- `reproduce(out, mode="quick" | "full", resume=False)` runs the studies and writes every
  figure (PNG), the data behind it (CSV), `summary.json` and `REPORT.md` -> `ReproduceResult`;
- `STUDIES`: the networks and grids of each mode; `PAPER`: the printed laws (read-only).
"""

from ._run import ReproduceResult as ReproduceResult
from ._run import reproduce as reproduce
from ._studies import PAPER as PAPER
from ._studies import STUDIES as STUDIES
from ._studies import Study as Study
