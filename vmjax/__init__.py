"""vmjax: a differentiable 2D vertex model of epithelial wound healing, in JAX.

Public API (everything else is private), by stage:

- networks (`vmjax.mesh`): `hexagonal_tissue`, `voronoi_tissue`, `make_wound`, `Tissue`,
  `load_tissue`, `plot_tissue`, `MalformedNetworkError`; from segmented images:
  `from_label_image`, `from_skeleton`, `read_image`;
- topology (`vmjax.topology`): `Topology`, `tissue_topology`;
- physics (`vmjax.physics`): `Params`, `energy`, `forces`; wound tensions that build up in
  time: `Ramp`, `PiecewiseLinear`;
- dynamics (`vmjax.dynamics`): `simulate` -> `SimResult`, `relax`, `RunOptions`, `REFERENCE`,
  `replay` -> `ReplayResult` (differentiable);
- sweeps (`vmjax.sweeps`): `sweep` -> `SweepResult`, `NamedTissue`, `load_sweep`;
- `vmjax.reproduce`: the paper's figures and laws, reproduced;
- inference (`vmjax.inference`): `fit` -> `FitResult` (from `load_data` / `FitData` curves),
  `sensitivity` -> `Sensitivity` (exact derivatives, event shifts included);
- `vmjax.analysis`: thresholds, fits and the paper's Figs. 4-6; `vmjax.theory`: the mean-field
  theory of the paper;
- outcomes and failures: `Outcome` (closed, partial, open, failed, none), `RESULTS` (the
  vocabulary of a run's `result` and `status`), `SimulationError`; bad input: `InputError`
  and its kinds `ArgumentError` (a value outside its documented domain), `DataError`,
  `MalformedNetworkError`, `ImageError`; `LongRunWarning`.

The one list of these names is the `TYPE_CHECKING` block at the end of this file.

The names are loaded on first use (PEP 562), so that `import vmjax` costs only JAX's import and
the command line can configure equinox before it loads. Computations are in float64: importing
vmjax enables JAX's x64 mode (a physics code; `simulate(..., dtype="float32")` stays available
per run).
"""

import ast
import importlib
from typing import TYPE_CHECKING

import jax as _jax

__version__ = "0.1.0"

# Without this JAX silently truncates to float32 (README, "Units and precision").
_jax.config.update("jax_enable_x64", True)


def _exports() -> dict[str, str]:
    """Public name -> the module that defines it, read from the `TYPE_CHECKING` block below:
    the one list of the top-level names (type checkers and IDEs read the same block)."""
    with open(__file__, encoding="utf-8") as f:
        tree = ast.parse(f.read())
    block = next(
        n for n in tree.body if isinstance(n, ast.If) and ast.unparse(n.test) == "TYPE_CHECKING"
    )
    out = {}
    for node in block.body:
        if isinstance(node, ast.ImportFrom):
            for alias in node.names:
                out[alias.asname or alias.name] = node.module or ""
    return out


# Public name -> the stage package (or, for a subpackage, "") that defines it.
_EXPORTS = _exports()
_SUBPACKAGES = tuple(name for name, module in _EXPORTS.items() if module == "")

__all__ = sorted([*_EXPORTS, "__version__"])


def __getattr__(name: str):
    if name in _SUBPACKAGES:
        value = importlib.import_module(f".{name}", __name__)
    elif name in _EXPORTS:
        value = getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    else:
        raise AttributeError(f"module 'vmjax' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return __all__


if TYPE_CHECKING:  # what the names are, for type checkers and IDEs
    from . import analysis as analysis
    from . import cli as cli
    from . import dynamics as dynamics
    from . import inference as inference
    from . import mesh as mesh
    from . import physics as physics
    from . import reproduce as reproduce
    from . import sweeps as sweeps
    from . import theory as theory
    from . import topology as topology
    from ._domains import ArgumentError as ArgumentError
    from ._domains import DataError as DataError
    from ._domains import InputError as InputError
    from ._domains import LongRunWarning as LongRunWarning
    from ._results import RESULTS as RESULTS
    from ._results import Outcome as Outcome
    from ._results import SimulationError as SimulationError
    from .dynamics import REFERENCE as REFERENCE
    from .dynamics import ReplayResult as ReplayResult
    from .dynamics import RunOptions as RunOptions
    from .dynamics import SimResult as SimResult
    from .dynamics import relax as relax
    from .dynamics import replay as replay
    from .dynamics import simulate as simulate
    from .inference import FitData as FitData
    from .inference import FitResult as FitResult
    from .inference import Sensitivity as Sensitivity
    from .inference import fit as fit
    from .inference import load_data as load_data
    from .inference import sensitivity as sensitivity
    from .mesh import ImageError as ImageError
    from .mesh import MalformedNetworkError as MalformedNetworkError
    from .mesh import Tissue as Tissue
    from .mesh import from_label_image as from_label_image
    from .mesh import from_skeleton as from_skeleton
    from .mesh import hexagonal_tissue as hexagonal_tissue
    from .mesh import load_tissue as load_tissue
    from .mesh import make_wound as make_wound
    from .mesh import plot_tissue as plot_tissue
    from .mesh import read_image as read_image
    from .mesh import voronoi_tissue as voronoi_tissue
    from .physics import Params as Params
    from .physics import PiecewiseLinear as PiecewiseLinear
    from .physics import Ramp as Ramp
    from .physics import energy as energy
    from .physics import forces as forces
    from .sweeps import NamedTissue as NamedTissue
    from .sweeps import SweepResult as SweepResult
    from .sweeps import load_sweep as load_sweep
    from .sweeps import sweep as sweep
    from .topology import Topology as Topology
    from .topology import tissue_topology as tissue_topology
