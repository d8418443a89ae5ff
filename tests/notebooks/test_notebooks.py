"""The notebooks (jupytext percent scripts) run end to end at small scale."""

import os
import runpy
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).parents[2] / "notebooks").glob("*.py"))


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_notebook_runs(path, tmp_path, monkeypatch):
    monkeypatch.setenv("VMJAX_SMALL", "1")
    monkeypatch.setenv("VMJAX_NOTEBOOK_OUT", str(tmp_path / "figure.png"))
    monkeypatch.chdir(tmp_path)
    runpy.run_path(str(path), run_name="__main__")
    assert os.path.getsize(tmp_path / "figure.png") > 5_000
