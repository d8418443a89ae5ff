"""The internals of `vmjax.topology`: the padded arrays, the star points and the T1 rule, for the
dynamics and the sweeps.

Not public: other stages of vmjax import them from here; their names and signatures
may change without notice.
"""

from ._arrays import PERIODIC_FIELDS as PERIODIC_FIELDS
from ._arrays import allocate as allocate
from ._arrays import edge_corners as edge_corners
from ._arrays import edge_offsets as edge_offsets
from ._arrays import edge_table as edge_table
from ._arrays import face_frames as face_frames
from ._arrays import image_shifts as image_shifts
from ._arrays import pad_to as pad_to
from ._arrays import topology_fields as topology_fields
from ._arrays import wound_cycle as wound_cycle
from ._folds import STAR_LENGTH_FLOOR as STAR_LENGTH_FLOOR
from ._folds import STAR_TOL as STAR_TOL
from ._folds import face_margins as face_margins
from ._folds import kernel_centre as kernel_centre
from ._folds import kernel_weights as kernel_weights
from ._folds import least_norm_weights as least_norm_weights
from ._folds import polygon_problem as polygon_problem
from ._network import remodel as remodel
from ._network import t1_eligible as t1_eligible
