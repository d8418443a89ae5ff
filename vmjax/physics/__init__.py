"""Physics: the model's parameters and its free energy as pure JAX functions of the vertices.

- `Params` (gamma, p0, lambda_W, k; scalars or per cell), `PARAMETERS`, `check_per_cell`;
- wound tensions that build up in time (`Params.lambda_w` a profile): `Ramp`,
  `PiecewiseLinear` (`AbstractTension`), `tension_from_dict` for their JSON records;
- `energy` (Eq. 3) and `forces` (its `jax.grad`), with the kernels they are built from:
  `energy_xy`, `energy_from_faces`, `face_sums`, `face_geometry`, `wound_measures`;
- `star_margin`: how far every face is from folding (the events watch it);

Internal (`vmjax.physics.internal`): the edge geometry every measure is built on (periodic
images, `docs/periodic.md`), the topology changes on positions for the replays, the batched
forces of the sweeps' vmapped solves (`batched_forces`, `shared_forces`, `flat_forces`) and the
profiles' bounds.

Nothing here knows an integrator: the dynamics (`vmjax.dynamics`) calls these.
"""

from ._energy import energy as energy
from ._energy import energy_from_faces as energy_from_faces
from ._energy import energy_xy as energy_xy
from ._energy import face_geometry as face_geometry
from ._energy import face_sums as face_sums
from ._energy import forces as forces
from ._energy import star_margin as star_margin
from ._energy import star_margins as star_margins
from ._energy import wound_measures as wound_measures
from ._params import PARAMETERS as PARAMETERS
from ._params import Params as Params
from ._params import check_per_cell as check_per_cell
from ._tension import TENSION_KINDS as TENSION_KINDS
from ._tension import AbstractTension as AbstractTension
from ._tension import PiecewiseLinear as PiecewiseLinear
from ._tension import Ramp as Ramp
from ._tension import tension_from_dict as tension_from_dict


# Internals (`vmjax.physics.internal`) under their old names here, with a warning.
def __getattr__(name):
    from .._util import moved_to_internal

    return moved_to_internal(__name__, name)
