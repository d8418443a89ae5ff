"""Meshes: the `Tissue` network (host, numpy), its generators, wounding, invariants, files, drawing.

- `Tissue` (vertices, counter-clockwise cells, the wound, fixed vertices, preferred areas) with
  `validate()`, `save` / `load_tissue` and `to_dict` / `from_dict`; `MalformedNetworkError`;
- generators: `hexagonal_tissue`, `voronoi_tissue`; `make_wound` removes a compact cluster;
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
from ._plot import SIDE_COLOURS as SIDE_COLOURS
from ._plot import plot_tissue as plot_tissue
from ._tissue import MalformedNetworkError as MalformedNetworkError
from ._tissue import Metadata as Metadata
from ._tissue import Tissue as Tissue
from ._tissue import boundary_vertices as boundary_vertices
from ._tissue import load_tissue as load_tissue
from ._tissue import polygon_area as polygon_area
from ._tissue import polygon_is_simple as polygon_is_simple
