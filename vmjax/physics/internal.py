"""The internals of `vmjax.physics`: the batched forces of the sweeps, the edge geometry every
measure is built on, and the tension profiles' bounds.

Not public: other stages of vmjax import them from here; their names and signatures
may change without notice.
"""

from ._batch import batched_forces as batched_forces
from ._batch import batched_star_margin as batched_star_margin
from ._batch import flat_forces as flat_forces
from ._batch import min_edge_length2 as min_edge_length2
from ._batch import shared_forces as shared_forces
from ._geometry import EdgeGeometry as EdgeGeometry
from ._geometry import edge_ends as edge_ends
from ._geometry import edge_geometry as edge_geometry
from ._geometry import edge_images as edge_images
from ._geometry import edge_shift as edge_shift
from ._geometry import edge_vectors as edge_vectors
from ._geometry import minimum_image as minimum_image
from ._geometry import pair_vector as pair_vector
from ._geometry import topology_change as topology_change
from ._geometry import unwrap_cycle as unwrap_cycle
from ._geometry import wound_corners as wound_corners
from ._tension import tension_bound as tension_bound
from ._tension import tension_settled as tension_settled
