"""vmjax: a differentiable 2D vertex model of epithelial wound healing, in JAX.

Public API (everything else is private):

- networks: `hexagonal_tissue`, `voronoi_tissue`, `make_wound`, `Tissue`, `load_tissue`;
- physics: `Params`, `energy`, `forces`;
- dynamics: `simulate` -> `SimResult`, `relax`, `replay` -> `ReplayResult` (differentiable);
- sweeps: `sweep` -> `SweepResult` (batched runs over a parameter grid and networks),
  `NamedTissue`, `load_sweep`; `analysis`: thresholds, fits and the paper's Figs. 4-6;
- `theory`: the mean-field theory of the paper.
"""

from . import _config as _config  # noqa: F401  (enables float64)
from . import analysis as analysis
from ._energy import energy as energy
from ._energy import forces as forces
from ._params import Params as Params
from ._replay import ReplayResult as ReplayResult
from ._replay import replay as replay
from ._simulate import REFERENCE as REFERENCE
from ._simulate import SimResult as SimResult
from ._simulate import relax as relax
from ._simulate import simulate as simulate
from ._sweep import NamedTissue as NamedTissue
from ._sweep import SweepResult as SweepResult
from ._sweep import sweep as sweep
from ._sweep_io import load_sweep as load_sweep
from ._topology import Topology as Topology
from ._topology import tissue_topology as tissue_topology
from ._version import __version__ as __version__
from .mesh import MalformedNetworkError as MalformedNetworkError
from .mesh import Tissue as Tissue
from .mesh import hexagonal_tissue as hexagonal_tissue
from .mesh import load_tissue as load_tissue
from .mesh import make_wound as make_wound
from .mesh import voronoi_tissue as voronoi_tissue

try:  # the theory module is optional at import time only while it is being built
    from . import theory as theory
except ImportError:  # pragma: no cover
    pass
