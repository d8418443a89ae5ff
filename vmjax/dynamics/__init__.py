"""Dynamics: one run of the overdamped vertex model, and its differentiable replay.

- `simulate` -> `SimResult`: jitted diffrax segments on padded arrays, T1s and the wound's
  collapse on the host between them; `relax` before wounding;
- `RunOptions`: the validated options shared by `simulate` and `vmjax.sweep`, with the solver
  defaults (`default_solver`, `default_tolerances`, `run_option_defaults`) and the reference
  protocol (`REFERENCE`, `L_MIN_REFERENCE`, `L_NEW_REFERENCE`);
- `vector_field`: the right-hand side `-dF/dr` at time t;
- Euler's accuracy watch (`WatchedEuler`, `WATCH_TOL`, `MAX_REFINEMENTS`): a run whose step is
  too coarse for its dynamics starts again with half the step;
- `replay` -> `ReplayResult`: a recorded run re-integrated as one pure JAX function, for
  gradients.

A run never knows a sweep: `vmjax.sweep` batches the jitted segment and the outcome rules,
which are internal (`vmjax.dynamics.internal`: `segment_impl`, `SegmentConfig`,
`OutcomeState`, `after_segment`, ...).
"""

from .._results import OUTCOMES as OUTCOMES
from ._options import L_MIN_REFERENCE as L_MIN_REFERENCE
from ._options import L_NEW_REFERENCE as L_NEW_REFERENCE
from ._options import REFERENCE as REFERENCE
from ._options import RunOptions as RunOptions
from ._options import default_solver as default_solver
from ._options import default_tolerances as default_tolerances
from ._options import run_option_defaults as run_option_defaults
from ._replay import ReplayResult as ReplayResult
from ._replay import ReplayWarning as ReplayWarning
from ._replay import replay as replay
from ._result import ScheduleEntry as ScheduleEntry
from ._result import SimResult as SimResult
from ._segment import vector_field as vector_field
from ._simulate import relax as relax
from ._simulate import simulate as simulate
from ._watch import MAX_REFINEMENTS as MAX_REFINEMENTS
from ._watch import WATCH_TOL as WATCH_TOL
from ._watch import WatchedEuler as WatchedEuler


# Internals (`vmjax.dynamics.internal`) under their old names here, with a warning.
def __getattr__(name):
    from .._util import moved_to_internal

    return moved_to_internal(__name__, name)
