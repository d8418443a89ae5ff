"""The command line's wound-tension flags (`--tension constant|ramp|piecewise`), its error
handling (bad input: one line, exit 2; a defect of vmjax: traceback, exit 1) and its progress
bars in redirected logs."""

import json
import subprocess
import sys

import pytest
from helpers import assert_one_line_error

import vmjax
from vmjax.cli import main

_one_line_error = assert_one_line_error


SMALL = ["--rows", "5", "--cols", "5", "--t-max", "0.5"]


@pytest.mark.parametrize(
    "extra, words",
    [
        (["--tension", "ramp", "--lambda-1", "2"], ["--lambda-0", "--t-on", "--t-ramp"]),
        (["--lambda-1", "2"], ["--lambda-1", "--tension ramp"]),
        (["--tension", "piecewise"], ["--lambda-knots"]),
        (["--tension", "piecewise", "--lambda-knots", "0:1,2:x"], ["--lambda-knots", "2:x"]),
        (["--tension", "piecewise", "--lambda-knots", "2:1,1:2"], ["--lambda-knots", "increasing"]),
        (["--lambda-knots", "0:1,2:2"], ["--lambda-knots", "piecewise"]),
        (
            [
                "--tension",
                "ramp",
                "--lambda-w",
                "1",
                "--lambda-0",
                "0",
                "--lambda-1",
                "1",
                "--t-on",
                "1",
                "--t-ramp",
                "0.5",
            ],
            ["--lambda-w", "constant"],
        ),  # fmt: skip
        (
            [
                "--tension",
                "ramp",
                "--lambda-0",
                "0",
                "--lambda-1",
                "1",
                "--t-on",
                "1",
                "--t-ramp",
                "0",
            ],
            ["--t-ramp"],
        ),  # fmt: skip
        (
            [
                "--tension",
                "ramp",
                "--lambda-0",
                "0",
                "--lambda-1",
                "500",
                "--t-on",
                "1",
                "--t-ramp",
                "0.5",
            ],
            ["--lambda-1", "500"],
        ),  # fmt: skip
        (["--tension", "spline"], ["--tension"]),
    ],
)
def test_simulate_tension_flags_refuse_bad_input(capsys, tmp_path, extra, words):
    _one_line_error(capsys, ["simulate", *SMALL, "--out", str(tmp_path / "o"), *extra], *words)
    assert not (tmp_path / "o").exists()


def test_simulate_with_a_ramp_records_the_profile(capsys, tmp_path):
    out = str(tmp_path / "r")
    argv = ["simulate", *SMALL, "--tension", "ramp", "--lambda-0", "0", "--lambda-1", "1.5",
            "--t-on", "0.2", "--t-ramp", "0.05", "--out", out, "--no-figures"]  # fmt: skip
    assert main(argv) == 0, capsys.readouterr().err
    result = json.loads((tmp_path / "r" / "result.json").read_text())
    assert result["parameters"]["lambda_w"] == {
        "kind": "ramp",
        "lambda_0": 0.0,
        "lambda_1": 1.5,
        "t_on": 0.2,
        "t_ramp": 0.05,
    }
    capsys.readouterr()
    assert main(["simulate", *SMALL, "--tension", "piecewise", "--lambda-knots",
                 "0:0,0.2:1.5", "--json"]) == 0  # fmt: skip
    summary = json.loads(capsys.readouterr().out)
    assert summary["parameters"]["lambda_w"]["kind"] == "piecewise"


def test_sweep_over_ramp_parameters(capsys, tmp_path):
    out = tmp_path / "s"
    argv = ["sweep", "--rows", "5", "--cols", "5", "--t-max", "1", "--p0", "3.5",
            "--tension", "ramp", "--lambda-0", "0", "--lambda-1", "0.5,1.5", "--t-on", "0.2",
            "--t-ramp", "0.05,0.1", "--out", str(out), "--no-figures", "--no-progress"]  # fmt: skip
    assert main(argv) == 0, capsys.readouterr().err
    res = vmjax.load_sweep(out)
    assert len(res) == 4 and sorted(set(res.table["t_ramp"])) == [0.05, 0.1]
    assert set(res.table["lambda_w"]) == {0.5, 1.5}
    _one_line_error(capsys, ["sweep", "--out", str(tmp_path / "x"), "--t-on", "1"], "--t-on")
    _one_line_error(
        capsys,
        ["sweep", "--out", str(tmp_path / "x"), "--tension", "ramp", "--lambda-0", "0"],
        "--lambda-1",
    )


def test_a_defect_is_an_internal_error_with_traceback(capsys, monkeypatch):
    """A plain ValueError from inside vmjax (numpy and JAX raise those for shape mismatches) is
    a defect, not the user's mistake: traceback, "please report", exit 1."""

    def broken(*args, **kwargs):
        raise ValueError("operands could not be broadcast together with shapes (3,) (4,)")

    monkeypatch.setattr(vmjax, "simulate", broken)
    rc = main(["simulate", *SMALL])
    err = capsys.readouterr().err
    assert rc == 1
    assert "Traceback" in err and "internal error (ValueError)" in err and "report" in err


def test_bad_input_is_one_line_exit_2(capsys):
    _one_line_error(capsys, ["simulate", *SMALL, "--network", "/no/such/file.json"], "no/such")
    _one_line_error(capsys, ["simulate", *SMALL, "--lambda-w", "nan"], "--lambda-w")


def test_progress_bars_stay_out_of_redirected_logs(tmp_path):
    """With stderr redirected to a file (not a terminal) the bars draw no frames."""
    log = tmp_path / "log"
    with open(log, "w") as f:
        r = subprocess.run(
            [sys.executable, "-m", "vmjax.cli._main", "sweep", "--rows", "5", "--cols", "5",
             "--p0", "3.5,3.6", "--lambda-w", "0.5", "--t-max", "0.5",
             "--out", str(tmp_path / "s"), "--no-figures"],
            stdout=subprocess.PIPE, stderr=f, text=True, timeout=600,
        )  # fmt: skip
    assert r.returncode == 0, log.read_text()
    assert "\r" not in log.read_text()


@pytest.mark.slow
def test_animate_a_run_with_a_ramp(capsys, tmp_path):
    """`vmjax animate` re-simulates a run with a tension profile from its records (a simulate
    folder and a sweep row) and finds it reproduces them."""
    ramp = ["--tension", "ramp", "--lambda-0", "0", "--lambda-1", "2", "--t-on", "0.3",
            "--t-ramp", "0.1"]  # fmt: skip
    sim = tmp_path / "sim"
    assert main(["simulate", *SMALL, *ramp, "--out", str(sim), "--no-figures"]) == 0
    assert main(["animate", str(sim), "--out", str(tmp_path / "a.gif"), "--frames", "3"]) == 0
    sw = tmp_path / "sw"
    argv = ["sweep", "--rows", "5", "--cols", "5", "--t-max", "0.5", "--p0", "3.5", *ramp,
            "--out", str(sw), "--no-figures", "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    out = tmp_path / "b.gif"
    assert main(["animate", str(sw), "--run", "0", "--out", str(out), "--frames", "3"]) == 0
    assert out.stat().st_size > 1000, capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [[c, "--help"] for c in ("simulate", "sweep", "fit", "sensitivity", "animate", "reproduce")]
    + [["theory", "thresholds", "--help"], ["network", "from-image", "--help"], ["--help"]],
)
def test_every_help_text_renders(argv, capsys):
    """argparse formats help strings with %: every flag's help (made from the one table of
    arguments) must render."""
    assert main(argv) == 0
    assert "usage:" in capsys.readouterr().out
