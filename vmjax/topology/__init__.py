"""Topology: padded fixed-capacity arrays of a network, and the host network that changes them.

- `Topology` (device arrays consumed by the jitted energy and events), `Capacity`, `allocate`
  (arrays of a face list at given capacities), `pad_to` (widen to a batch's capacities),
  `tissue_topology`, `edge_table`, `wound_cycle`;
- `Network`: the mutable host network between jitted segments, with `t1` (neighbour
  exchange) and `collapse_wound` (the wound's T2-like removal), `remodel` (every pending change
  at once), `t1_eligible` (the one rule for which edges may change) and `t1_positions`;
  failures raise `TopologyError`;
- the fold watch: `Network.fold_check` with `face_margins`, `polygon_problem` and
  `kernel_weights` (star points of the faces that the jitted events watch: the Chebyshev centre
  of a face's kernel, `kernel_centre`, as `least_norm_weights` of its vertices; numpy or JAX).
"""

from ._arrays import TOPOLOGY_FIELDS as TOPOLOGY_FIELDS
from ._arrays import Capacity as Capacity
from ._arrays import Topology as Topology
from ._arrays import allocate as allocate
from ._arrays import edge_table as edge_table
from ._arrays import pad_to as pad_to
from ._arrays import tissue_topology as tissue_topology
from ._arrays import wound_cycle as wound_cycle
from ._folds import STAR_LENGTH_FLOOR as STAR_LENGTH_FLOOR
from ._folds import STAR_TOL as STAR_TOL
from ._folds import face_margins as face_margins
from ._folds import kernel_centre as kernel_centre
from ._folds import kernel_weights as kernel_weights
from ._folds import least_norm_weights as least_norm_weights
from ._folds import polygon_problem as polygon_problem
from ._network import Network as Network
from ._network import TopologyError as TopologyError
from ._network import remodel as remodel
from ._network import t1_eligible as t1_eligible
from ._network import t1_positions as t1_positions
