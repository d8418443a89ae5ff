"""Polygonal networks: the `Tissue` Module, generators, wounding, invariants and file I/O."""

from ._generators import hexagonal_tissue as hexagonal_tissue
from ._generators import make_wound as make_wound
from ._generators import voronoi_tissue as voronoi_tissue
from ._tissue import MalformedNetworkError as MalformedNetworkError
from ._tissue import Tissue as Tissue
from ._tissue import load_tissue as load_tissue
