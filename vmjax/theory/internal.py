"""The internals of `vmjax.theory`: its model record and argument checks, for the figures of
`vmjax.analysis` and the command line.

Not public: other stages of vmjax import them from here; their names and signatures
may change without notice.
"""

from ._diagram import check_range as check_range
from ._diagram import check_resolution as check_resolution
from ._model import Model as Model
from ._model import make_model as make_model
from ._model import takes_model as takes_model
