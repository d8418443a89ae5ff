"""Meshes: the `Tissue` network (host, numpy), its generators, wounding, invariants, files, drawing.

- `Tissue` (vertices, counter-clockwise cells, the wound, fixed vertices, preferred areas, a
  periodic `box` or none) with `validate()`, `save` / `load_tissue` and `to_dict` /
  `from_dict`; `MalformedNetworkError`;
- generators: `hexagonal_tissue`, `voronoi_tissue` (with a fixed outer ring, or `periodic`);
  `make_wound` removes a compact cluster;
- periodic boxes (`docs/periodic.md`): `minimum_image`, `wrap`, `unwrap`, `image_offsets`,
  `shift_origin`;
- `plot_tissue` draws one, coloured by number of sides (the paper's Fig. 1), over its image if
  it came from one;
- networks from segmented microscopy images (`docs/images.md`): `from_label_image`,
  `from_skeleton`, `from_pyvertexmodel`, `read_image` (each refusing an image too large for the
  memory from its header), `ImageError`, and `pixels_to_tissue` / `tissue_to_pixels` between
  the image's pixels and the tissue's coordinates.
"""

from ._generators import hexagonal_tissue as hexagonal_tissue
from ._generators import make_wound as make_wound
from ._generators import voronoi_tissue as voronoi_tissue
from ._image import from_label_image as from_label_image
from ._image import from_pyvertexmodel as from_pyvertexmodel
from ._image import from_skeleton as from_skeleton
from ._image import pixels_to_tissue as pixels_to_tissue
from ._image import tissue_to_pixels as tissue_to_pixels
from ._image_io import ImageError as ImageError
from ._image_io import read_image as read_image
from ._periodic import image_offsets as image_offsets
from ._periodic import minimum_image as minimum_image
from ._periodic import unwrap as unwrap
from ._periodic import wrap as wrap
from ._plot import SIDE_COLOURS as SIDE_COLOURS
from ._plot import plot_tissue as plot_tissue
from ._tissue import MalformedNetworkError as MalformedNetworkError
from ._tissue import Metadata as Metadata
from ._tissue import Tissue as Tissue
from ._tissue import boundary_vertices as boundary_vertices
from ._tissue import load_tissue as load_tissue
from ._tissue import shift_origin as shift_origin


# Internals (`vmjax.mesh.internal`) under their old names here, with a warning.
def __getattr__(name):
    from .._util import moved_to_internal

    return moved_to_internal(__name__, name)
