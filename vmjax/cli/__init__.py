"""Command-line interface: `vmjax simulate`, `vmjax sweep`, `vmjax theory ...`.

`main` is the program's entry point (`vmjax = "vmjax.cli:main"`); one module per command, the
shared argument types and checks in `_common`, the files of `simulate --out` in `_outputs`.
Nothing below the CLI imports it.
"""

from ._main import build_parser as build_parser
from ._main import main as main
