"""Inference: exact derivatives of a simulated run, for fits and sensitivities.

- `record(result)` -> `RecordedRun`: a `SimResult`'s schedule of segments and topology changes
  as padded arrays (a PyTree: usable as optimistix `args`; runs in one capacity bucket share a
  compilation);
- `exact_replay(recorded, params, ts, vertices=..., mode=...)` -> `ExactReplay`: the run
  re-integrated with every T1, collapse and closure time located as the root of its condition
  (`diffrax.Event`), so that `jax.jacfwd` (`mode="forward"`) or `jax.grad` (`mode="reverse"`)
  of its wound area and perimeter samples, closure time, event times and final vertices is the
  derivative of `vmjax.simulate`, event shifts included; `valid` (with the `INVALID` bits of
  `reason`) says whether the recorded schedule still holds;
- `vmjax.inference.internal.margins`: the conditions it watches;
- `fit(data, tissue, model="vertex"|"meanfield", fit=(...))` -> `FitResult`: gamma, p0, a
  constant lambda_W or a ramped tension's lambda_0, lambda_1, t_on, t_ramp (and time and length
  scales, per curve if asked) from observed curves (`load_data`, `FitData`), from data-driven
  starts with failed starts replaced, with standard errors, correlations, an `Identifiability`
  report, whether the end point describes the data, the noise model's likelihood and AIC /
  AICc / BIC, profile likelihoods (`FitResult.profile`) and a comparison of tensions
  (`compare=`); its options, grouped by concern, are a `FitOptions` (`ModelOptions`,
  `DataOptions`, `NoiseOptions`, `StartOptions`, `SolverOptions`, `ProfileOptions`);
- `sensitivity(tissue, params, t_max, wrt=(...))` -> `Sensitivity`: exact derivatives of the
  closure time and of the wound perimeter and area, a ramp's parameters included.

`docs/inference.md` gives the maths, the checks against finite differences of `simulate` and the
tolerance advice.
"""

from ._data import FitData as FitData
from ._data import load_data as load_data
from ._exact import INVALID as INVALID
from ._exact import ExactReplay as ExactReplay
from ._exact import exact_replay as exact_replay
from ._fit import FitResult as FitResult
from ._fit import fit as fit
from ._identify import Identifiability as Identifiability
from ._identify import identifiability as identifiability
from ._model import FIT_PARAMETERS as FIT_PARAMETERS
from ._options import DataOptions as DataOptions
from ._options import FitOptions as FitOptions
from ._options import ModelOptions as ModelOptions
from ._options import NoiseOptions as NoiseOptions
from ._options import ProfileOptions as ProfileOptions
from ._options import SolverOptions as SolverOptions
from ._options import StartOptions as StartOptions
from ._schedule import RecordedRun as RecordedRun
from ._schedule import record as record
from ._sensitivity import SENSITIVITY_PARAMETERS as SENSITIVITY_PARAMETERS
from ._sensitivity import Sensitivity as Sensitivity
from ._sensitivity import sensitivity as sensitivity


# Internals (`vmjax.inference.internal`) under their old names here, with a warning.
def __getattr__(name):
    from .._util import moved_to_internal

    return moved_to_internal(__name__, name)
