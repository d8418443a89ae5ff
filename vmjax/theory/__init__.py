"""Mean-field theory of wound healing in the vertex model (the paper's Sec. 2B).

Pure, jittable, vmappable and differentiable functions of the model parameters
(`gamma`, `p0`, `lambda_w`, `n_cells`, `n_wound`, `rho`, `rho_w`) predicting whether a wound
opens (regime I), closes partially (II) or closes (IIIa, IIIb), its thresholds and its closure
time; plus the figures of the energy landscape and of the regime diagram. See `docs/theory.md`.
"""

from ._closure import closure_time as closure_time
from ._closure import closure_time_closed_form as closure_time_closed_form
from ._closure import dimensional_time as dimensional_time
from ._closure import wound_perimeter_curve as wound_perimeter_curve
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
from ._plot import REGIME_COLORS as REGIME_COLORS
from ._plot import energy_figure as energy_figure
from ._plot import plot_energy as plot_energy
from ._plot import plot_regime_diagram as plot_regime_diagram
from ._plot import regime_diagram_data as regime_diagram_data
from ._plot import regime_diagram_figure as regime_diagram_figure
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
