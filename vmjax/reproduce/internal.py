"""The internals of `vmjax.reproduce`: the output folder's rules, for the
command line (light: importing them loads no study).

Not public: other stages of vmjax import them from here; their names and signatures
may change without notice.
"""

from ._folder import check_out as check_out
