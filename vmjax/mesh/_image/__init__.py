"""Networks from segmented microscopy images: label images and boundary skeletons.

One module per stage of the pipeline (`docs/images.md`), run by `_pipeline`:

1. *Regions* (`_regions`). A label image gives its cells directly; a skeleton (bright boundary
   lines) is labelled first, its dark 4-connected regions being the cells. The region outside
   the tissue (touching the image edge, or inside a frame drawn round the image) is the
   exterior, never a cell. Cells cut by the image border and regions below `min_area` are
   dropped, or the cut cells kept and fixed.
2. *Territories* (`_territories`). Every pixel that belongs to no region (a boundary line, a
   dropped fragment) goes to the nearest region, so that the cells tile the tissue with no
   gaps; pieces cut off, holes and pinches are then cleaned until each cell is one simply
   connected patch and the tissue one patch without holes.
3. *Junctions and edges* (`_trace`, `_polygons`). On the lattice of pixel corners, a corner
   where three territories meet (counting the exterior) is a vertex; each shared boundary
   between two junctions is a chain of lattice edges, replaced by one straight edge. A corner
   where four meet is split into two three-way vertices joined by an edge shorter than the T1
   length. The free outer edge is followed to `outer_tolerance`; a shared boundary is bent (a
   two-sided vertex at its farthest pixel corner) only where it strays beyond
   `bend_tolerance` from its straight edge or a straight edge would make a polygon invalid.
4. *Areas* (`_areas`). Straight edges over boundaries that wiggle at the pixel scale miss the
   cells' areas by ~5-10%; the vertices are moved (at most 2 px, minimum-norm) so that each
   polygon has its cell's area in the image.
5. *Units* (`_pipeline`, `_frame`). Lengths are in units of sqrt(mean cell area); the scale in
   pixels, the pixel size and each cell's image label are kept in the tissue's metadata, and
   `pixels_to_tissue` / `tissue_to_pixels` convert between the image's pixels and the tissue.

`_pyvertexmodel` imports another program's format (the apical plane of a pyVertexModel 3D
geometry) by rendering it into a label image. Reading the files is `vmjax.mesh._image_io`.
"""

from ._frame import pixels_to_tissue as pixels_to_tissue
from ._frame import tissue_to_pixels as tissue_to_pixels
from ._pipeline import from_label_image as from_label_image
from ._pipeline import from_skeleton as from_skeleton
from ._pyvertexmodel import from_pyvertexmodel as from_pyvertexmodel
