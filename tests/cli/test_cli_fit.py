"""`vmjax fit`: a fit that is not a good one exits with 1 and says why, its outputs written."""

import json

import numpy as np
import pytest

from vmjax import theory
from vmjax.cli import main


@pytest.mark.slow
def test_a_failed_fit_exits_1_and_says_why(capsys, tmp_path):
    """p0 held far from the curve's (3.0 against 3.55): the solver converges, the residuals
    are ~9 times the noise the data show. The status says so, `converged` is false, exit 1;
    fit.json and fit.png are written (what is known, and why it is not a good fit)."""
    t = np.linspace(0, 8, 30)
    p = np.asarray(theory.wound_perimeter_curve(t, 3.55, 0.7, gamma=1.0))
    p = p * (1 + 0.01 * np.random.default_rng(0).standard_normal(t.size))
    path = tmp_path / "curve.csv"
    np.savetxt(path, np.column_stack([t, p]), delimiter=",", header="t,perimeter", comments="")
    out = tmp_path / "f"
    argv = ["fit", str(path), "--model", "meanfield", "--params", "lambda_w", "--gamma", "1",
            "--p0", "3.0", "--out", str(out)]  # fmt: skip
    assert main(argv) == 1
    printed = capsys.readouterr().out
    assert "not a good fit: the perimeter residuals' RMS" in printed
    summary = json.loads((out / "fit.json").read_text())
    assert summary["converged"] is False and summary["status"].startswith("not a good fit")
    assert summary["quality"]["noise_ratio"]["perimeter"] > 3
    assert (out / "fit.png").stat().st_size > 10_000
