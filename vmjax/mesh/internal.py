"""The internals of `vmjax.mesh`: the polygon checks of the topology's fold watch
and an image's size from its header (the command line's memory guard).

Not public: other stages of vmjax import them from here; their names and signatures
may change without notice.
"""

from ._image_io import image_size as image_size
from ._tissue import polygon_area as polygon_area
from ._tissue import polygon_is_simple as polygon_is_simple
