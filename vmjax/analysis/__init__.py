"""Analysis of parameter sweeps: closure thresholds, the paper's fits and its Figs. 4-6.

A sweep's result table (`dict[str, numpy.ndarray]`, one row per run; or a `SweepResult` with
`.table`, `.t`, `.perimeter`, `.area`) goes in; thresholds, fits and figures come out. Host code
in numpy and matplotlib; see `docs/analysis.md`.

- `closure_thresholds` brackets $\\lambda_\\mathrm{clo}(p_0)$ per network and across networks,
  `threshold_points` picks the rows to fit;
- `fit_threshold_line` fits $\\lambda_\\mathrm{clo} = A (B - p_0)$ -> `ThresholdFit`;
- `fit_closure_times` fits $t = C (\\lambda_W - \\lambda_\\mathrm{clo})^{-D}$ -> `ClosureTimeFit`;
- `theory_threshold`: the mean-field Eq. 10, for comparison;
- `regime_points` aggregates outcomes per grid point, `plot_regime_diagram` draws them
  (Fig. 4), `plot_perimeter_traces` (Fig. 5), `plot_threshold_fit` and `plot_closure_times`
  (Fig. 6; `mean_field_closure_time` for the mean field's), and `sweep_figures` writing all
  four -> `SweepFigures` (`prepare_sweep_figures`
  does its one-time set-up ahead, e.g. while a sweep runs);
- `plot_perimeter`: the wound perimeter and area of one run (a `SimResult`);
- `plot_fit` (a `FitResult`: data, fitted curve, residuals), `plot_profile` (a profile
  likelihood), `plot_comparison` (the compared tensions) and `plot_sensitivity`;
- `animate`: a run's wound closing or opening as a GIF or MP4 (`load_run` reads a
  `vmjax simulate --out` folder);
- `select` picks rows (one group) of a table.
- `plot_sweep_diagram` is the new name of the sweep's `plot_regime_diagram` (deprecated);
- the mean field's figures (`vmjax.theory`'s numbers): `plot_meanfield_energy` and
  `meanfield_energy_figure` (Fig. 2), `plot_meanfield_regimes` and `meanfield_regimes_figure`
  (Fig. 3), shaded with `REGIME_COLORS`.
"""

from ._animation import animate as animate
from ._animation import load_run as load_run
from ._common import OUTCOME_STYLES as OUTCOME_STYLES
from ._fit_figures import mean_field_closure_time as mean_field_closure_time
from ._fit_figures import plot_closure_times as plot_closure_times
from ._fit_figures import plot_threshold_fit as plot_threshold_fit
from ._fits import ClosureTimeFit as ClosureTimeFit
from ._fits import ThresholdFit as ThresholdFit
from ._fits import fit_closure_times as fit_closure_times
from ._fits import fit_threshold_line as fit_threshold_line
from ._inference_figures import plot_comparison as plot_comparison
from ._inference_figures import plot_fit as plot_fit
from ._inference_figures import plot_profile as plot_profile
from ._inference_figures import plot_sensitivity as plot_sensitivity
from ._regime_figure import plot_regime_diagram as plot_regime_diagram
from ._regime_figure import plot_sweep_diagram as plot_sweep_diagram
from ._regime_figure import regime_points as regime_points
from ._run_figure import plot_perimeter as plot_perimeter
from ._sweep_figures import SweepFigures as SweepFigures
from ._sweep_figures import prepare_sweep_figures as prepare_sweep_figures
from ._sweep_figures import sweep_figures as sweep_figures
from ._theory_figures import REGIME_COLORS as REGIME_COLORS
from ._theory_figures import meanfield_energy_figure as meanfield_energy_figure
from ._theory_figures import meanfield_regimes_figure as meanfield_regimes_figure
from ._theory_figures import plot_meanfield_energy as plot_meanfield_energy
from ._theory_figures import plot_meanfield_regimes as plot_meanfield_regimes
from ._thresholds import GROUP_BY as GROUP_BY
from ._thresholds import OUTCOMES as OUTCOMES
from ._thresholds import closure_thresholds as closure_thresholds
from ._thresholds import select as select
from ._thresholds import theory_threshold as theory_threshold
from ._thresholds import threshold_points as threshold_points
from ._traces_figure import plot_perimeter_traces as plot_perimeter_traces
