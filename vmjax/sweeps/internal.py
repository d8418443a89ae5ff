"""The internals of `vmjax.sweeps`: the network files of a sweep folder.

Not public: other stages of vmjax import them from here; their names and signatures
may change without notice.
"""

from ._files import tissue_path as tissue_path
from ._grid import tissue_hash as tissue_hash
