"""`python -m vmjax.cli ...`: the same program as the `vmjax` command."""

import sys

from ._main import main

sys.exit(main())
