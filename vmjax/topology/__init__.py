"""Topology: padded fixed-capacity arrays of a network, and the host network that changes them.

- `Topology` (device arrays consumed by the jitted energy and events; `TOPOLOGY_FIELDS`),
  `Capacity`, `tissue_topology`;
- `Network`: the mutable host network between jitted segments, with `t1` (neighbour
  exchange), `collapse_wound` (the wound's T2-like removal) and `fold_check`, and
  `t1_positions`; failures raise `TopologyError`.

Internal (`vmjax.topology.internal`): the padded arrays (`allocate`, `pad_to`, `wound_cycle`,
the periodic image offsets and frames of `docs/periodic.md`), the one T1 rule (`t1_eligible`,
`remodel`) and the fold watch's star points (`face_margins`, `polygon_problem`,
`kernel_weights`, `kernel_centre`, `least_norm_weights`).
"""

from ._arrays import TOPOLOGY_FIELDS as TOPOLOGY_FIELDS
from ._arrays import Capacity as Capacity
from ._arrays import Topology as Topology
from ._arrays import tissue_topology as tissue_topology
from ._network import Network as Network
from ._network import TopologyError as TopologyError
from ._network import t1_positions as t1_positions


# Internals (`vmjax.topology.internal`) under their old names here, with a warning.
def __getattr__(name):
    from .._util import moved_to_internal

    return moved_to_internal(__name__, name)
