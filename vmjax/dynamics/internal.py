"""The internals of `vmjax.dynamics`: the jitted segment and the outcome rules that `vmjax.sweep`
batches.

Not public: other stages of vmjax import them from here; their names and signatures
may change without notice.
"""

from ._options import make_solver as make_solver
from ._options import with_run_options as with_run_options
from ._outcome import OutcomeState as OutcomeState
from ._outcome import after_segment as after_segment
from ._outcome import check_folds as check_folds
from ._outcome import final_outcome as final_outcome
from ._segment import SegmentConfig as SegmentConfig
from ._segment import observables as observables
from ._segment import open_margin as open_margin
from ._segment import segment_impl as segment_impl
from ._watch import watch_exceeded as watch_exceeded
