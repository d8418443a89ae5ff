"""Every code block of the README works as written: the Python blocks run, in order, in one
namespace (as a reader would paste them); every `vmjax ...` command line of the shell blocks is
accepted by the command-line parser (the commands themselves are run by the CLI tests)."""

import os
import re
import shlex
import shutil
from pathlib import Path

import pytest

from vmjax.cli import build_parser

README = Path(__file__).resolve().parents[1] / "README.md"
SHARED = Path(
    os.environ.get("VMJAX_TEST_DATA", Path(__file__).resolve().parents[2] / "shared" / "data")
)
# Data files a README block names, and where the test finds them (outside the repository).
DATA = {"Outline_0_000.tif": SHARED / "epitools-skeleton" / "Outline_0_000.tif"}


def _blocks(language: str) -> list[str]:
    text = README.read_text()
    return re.findall(rf"```{language}\n(.*?)```", text, flags=re.S)


PYTHON = _blocks("python")
BASH = _blocks("bash")


def test_the_readme_has_code():
    assert len(PYTHON) >= 4 and len(BASH) >= 4


@pytest.fixture(scope="module")
def namespace(tmp_path_factory):
    """One namespace for all the Python blocks, run in a scratch folder."""
    folder = tmp_path_factory.mktemp("readme")
    old = os.getcwd()
    os.chdir(folder)
    yield {"__name__": "__readme__"}
    os.chdir(old)


# The fitting block (a vertex-model fit, ~30 s) runs with the slow checks; the others always.
@pytest.mark.parametrize(
    "index",
    [pytest.param(i, marks=pytest.mark.slow) if "vmjax.fit(" in code else i
     for i, code in enumerate(PYTHON)],
)  # fmt: skip
def test_python_block_runs(index, namespace):
    code = PYTHON[index]
    for name, source in DATA.items():
        if name in code:
            if not source.exists():
                pytest.skip(f"{name} (test data outside the repository) is not here")
            shutil.copy(source, name)
    exec(compile(code, f"README.md python block {index + 1}", "exec"), namespace)


def _commands():
    for block in BASH:
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split("  #")[0].strip()
            if line.startswith("vmjax "):
                yield line


@pytest.mark.parametrize("line", list(_commands()))
def test_command_line_parses(line):
    argv = shlex.split(line)[1:]
    try:
        build_parser().parse_args(argv)
    except SystemExit as e:  # --help and --version exit 0; a usage error exits 2
        assert e.code == 0, line
