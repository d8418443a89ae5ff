"""The internals of `vmjax.inference`: the exact replay's event margins and its padding of
schedules.

Not public: other stages of vmjax import them from here; their names and signatures
may change without notice.
"""

from ._exact import margins as margins
from ._result import observed as observed
from ._schedule import bucket as bucket
