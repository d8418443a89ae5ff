"""Meshes: the `Tissue` network (host, numpy), its generators, wounding, invariants, files, drawing.

- `Tissue` (vertices, counter-clockwise cells, the wound, fixed vertices, preferred areas) with
  `validate()`, `save` / `load_tissue` and `to_dict` / `from_dict`; `MalformedNetworkError`;
- generators: `hexagonal_tissue`, `voronoi_tissue`; `make_wound` removes a compact cluster;
- `plot_tissue` draws one, coloured by number of sides (the paper's Fig. 1).

Image import (segmented microscopy) will live here too.
"""

from ._generators import hexagonal_tissue as hexagonal_tissue
from ._generators import make_wound as make_wound
from ._generators import voronoi_tissue as voronoi_tissue
from ._plot import SIDE_COLOURS as SIDE_COLOURS
from ._plot import plot_tissue as plot_tissue
from ._tissue import MalformedNetworkError as MalformedNetworkError
from ._tissue import Tissue as Tissue
from ._tissue import boundary_vertices as boundary_vertices
from ._tissue import load_tissue as load_tissue
