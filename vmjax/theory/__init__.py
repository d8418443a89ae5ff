"""Mean-field theory of wound healing in the vertex model (the paper's Sec. 2B).

Pure, jittable, vmappable and differentiable functions of the model parameters
(`gamma`, `p0`, `lambda_w`, `n_cells`, `n_wound`, `rho`, `rho_w`) predicting whether a wound
opens (regime I), closes partially (II) or closes (IIIa, IIIb), its thresholds and its closure
time, with a constant wound tension or a profile lambda_W(t) (`wound_perimeter_curve`,
`closure_time`, `regime`). See `docs/theory.md`. The figures of the energy landscape and of the
regime diagram are drawn by `vmjax.analysis` (`plot_meanfield_energy`,
`plot_meanfield_regimes`); this package imports no matplotlib.
"""

import importlib
import warnings

from ._closure import closure_time as closure_time
from ._closure import closure_time_closed_form as closure_time_closed_form
from ._closure import dimensional_time as dimensional_time
from ._closure import wound_perimeter_curve as wound_perimeter_curve
from ._diagram import regime_diagram_data as regime_diagram_data
from ._meanfield import free_energy as free_energy
from ._meanfield import free_energy_derivative as free_energy_derivative
from ._meanfield import free_energy_second_derivative as free_energy_second_derivative
from ._meanfield import initial_wound_perimeter as initial_wound_perimeter
from ._meanfield import lambda_w_from_purse_string as lambda_w_from_purse_string
from ._meanfield import p0_crit as p0_crit
from ._meanfield import polygon_rho as polygon_rho
from ._meanfield import purse_string_from_lambda_w as purse_string_from_lambda_w
from ._meanfield import regular_polygon_rho as regular_polygon_rho
from ._meanfield import tissue_rho as tissue_rho
from ._regimes import REGIME_NAMES as REGIME_NAMES
from ._regimes import regime as regime
from ._regimes import regime_name as regime_name
from ._thresholds import lambda_bif as lambda_bif
from ._thresholds import lambda_bif_leading_order as lambda_bif_leading_order
from ._thresholds import lambda_clo as lambda_clo
from ._thresholds import p0_bif as p0_bif
from ._thresholds import p0_bif_first_order as p0_bif_first_order
from ._thresholds import p0_star as p0_star
from ._validate import RHO_HEXAGON as RHO_HEXAGON

# A deprecation shim: the figures moved to `vmjax.analysis` (the theory stands alone and
# imports no matplotlib). Their old names here keep working, with a DeprecationWarning, and
# import `vmjax.analysis` only when used (so `import vmjax.theory` stays light and the stages
# keep their order: nothing here imports `vmjax.analysis` at import time).
_MOVED = {
    "plot_energy": "plot_meanfield_energy",
    "energy_figure": "meanfield_energy_figure",
    "plot_regime_diagram": "plot_meanfield_regimes",
    "regime_diagram_figure": "meanfield_regimes_figure",
    "REGIME_COLORS": "REGIME_COLORS",
}


def __getattr__(name: str):
    if name in _MOVED:
        new = _MOVED[name]
        warnings.warn(
            f"vmjax.theory.{name} is deprecated: use vmjax.analysis.{new}",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(importlib.import_module("vmjax.analysis"), new)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
