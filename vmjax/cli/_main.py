"""The `vmjax` program: the parser of every command, and how errors end.

- A usage error (bad flags or values, an unreadable or malformed input file: a
  `vmjax.InputError` or an `OSError` about a file) is one line on stderr, `vmjax: error: ...`,
  and exit status 2, no traceback.
- A run that could not be completed (`vmjax.SimulationError`, a topology failure) is one line
  and exit status 1.
- Anything else is an internal error, a defect of vmjax (a plain `ValueError` from numpy or JAX
  included): its traceback, then one line saying so, exit status 1.
- An interrupt (Ctrl-C) exits with 130; what was finished is on disk (sweeps write as they go).
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback

from .. import __version__
from ._animate import add_animate_parser
from ._common import EXIT_FAILED, EXIT_USAGE, Parser, flag
from ._fit import add_fit_parser
from ._network import add_network_parser
from ._reproduce import add_reproduce_parser
from ._sensitivity import add_sensitivity_parser
from ._simulate import add_simulate_parser
from ._sweep import add_sweep_parser
from ._theory import add_theory_parser


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="vmjax",
        description="vmjax: differentiable vertex model of epithelial wound healing.",
    )
    parser.add_argument("--version", action="version", version=f"vmjax {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    add_simulate_parser(sub)
    add_sweep_parser(sub)
    add_theory_parser(sub)
    add_fit_parser(sub)
    add_sensitivity_parser(sub)
    add_network_parser(sub)
    add_animate_parser(sub)
    add_reproduce_parser(sub)
    return parser


def _message(e: BaseException) -> str:
    msg = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
    if isinstance(e, OSError) and e.filename:
        msg = f"{e.filename}: {e.strerror or msg}"
    return msg


def main(argv=None) -> int:
    """Run the `vmjax` command line (`argv`: the arguments, default `sys.argv[1:]`).

    **Returns:** the exit status.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # usage errors (one line, see Parser.error), --help, --version
        return int(e.code or 0)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USAGE
    if argv is None and "equinox" not in sys.modules:
        # equinox's runtime checks (inside diffrax's solves) otherwise lower to host callbacks,
        # and XLA executables with host callbacks are never written to JAX's persistent
        # compilation cache: every CLI run would compile its solves again (~3-5 s). The CLI's
        # arguments are valid by construction, and a NaN is how a failure already shows in a
        # run (its outcome says "failed"). equinox reads the variable when it is imported, which
        # `import vmjax` does not do, so this must come first; a value the user set is kept.
        # Library users can set `EQX_ON_ERROR=nan` themselves for the same effect (README).
        os.environ.setdefault("EQX_ON_ERROR", "nan")
    from .._domains import ArgumentError, InputError
    from .._results import SimulationError
    from ..topology import TopologyError

    try:
        return int(args.func(args) or 0)
    except ArgumentError as e:  # the API's argument named as the command line's flag
        sys.stderr.write(f"vmjax: error: {e.message(flag(e.argument))}\n")
        return EXIT_USAGE
    except (InputError, OSError) as e:
        sys.stderr.write(f"vmjax: error: {_message(e)}\n")
        return EXIT_USAGE
    except (SimulationError, TopologyError) as e:
        sys.stderr.write(f"vmjax: error: {_message(e)}\n")
        return EXIT_FAILED
    except KeyboardInterrupt:
        sys.stderr.write("vmjax: interrupted\n")
        return 130
    except Exception as e:  # noqa: BLE001  (an internal error: keep its traceback)
        traceback.print_exc()
        sys.stderr.write(
            f"vmjax: internal error ({type(e).__name__}): {_message(e)}\n"
            "this is a bug in vmjax or a library it uses; please report it with the command\n"
        )
        return EXIT_FAILED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
