import json
import subprocess
import sys

import numpy as np
import pytest

import vmjax
from vmjax.cli import main


def run_cli(*args):
    """Run the real entry point in a subprocess (what a user types)."""
    return subprocess.run(
        [sys.executable, "-m", "vmjax.cli", *args], capture_output=True, text=True, timeout=600
    )


def test_simulate_writes_outputs(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(
        [
            "simulate",
            "--network",
            "hex",
            "--rows",
            "9",
            "--cols",
            "9",
            "--wound-cells",
            "1",
            "--gamma",
            "1.429",
            "--p0",
            "3.5",
            "--lambda-w",
            "1.0",
            "--t-max",
            "10",
            "--out",
            str(out),
            "--json",
        ]
    )
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    for key in (
        "parameters",
        "outcome",
        "closure_time",
        "t",
        "wound_perimeter",
        "wound_area",
        "n_t1",
    ):
        assert key in summary
    assert summary["parameters"]["lambda_w"] == 1.0
    assert summary["outcome"] == "closed"
    saved = json.loads((out / "result.json").read_text())
    assert saved["closure_time"] == pytest.approx(summary["closure_time"])
    traj = np.load(out / "trajectory.npz")
    assert np.allclose(traj["wound_area"], saved["wound_area"])
    for png in ("tissue_start.png", "tissue_end.png", "perimeter.png"):
        assert (out / png).stat().st_size > 10_000
    # The saved networks load back.
    vmjax.load_tissue(out / "final_tissue.json")


@pytest.mark.slow
def test_simulate_saved_network_and_voronoi(tmp_path, capsys):
    path = tmp_path / "net.json"
    vmjax.make_wound(vmjax.voronoi_tissue(49, 3), 1).save(path)
    rc = main(
        [
            "simulate",
            "--network",
            str(path),
            "--wound-cells",
            "0",
            "--t-max",
            "1",
            "--json",
            "--no-t1",
        ]
    )
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["n_t1"] == 0 and s["config"]["t1"] is False
    rc = main(
        [
            "simulate",
            "--network",
            "voronoi",
            "--n-cells",
            "49",
            "--seed",
            "2",
            "--t-max",
            "0.5",
            "--json",
        ]
    )
    assert rc == 0
    assert json.loads(capsys.readouterr().out)["config"]["n_cells"] == 48


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--gamma", "nan"], "--gamma"),
        (["--gamma", "-1"], "gamma"),
        (["--network", "octagons"], "unknown network"),
        (["--network", "/no/such/file.json"], "No such file"),
        (["--t-max", "0"], "t-max"),
        (["--t-max", "-3"], "t-max"),
        (["--lambda-w", "-1"], "lambda-w"),
        (["--wound-cells", "500"], "wound"),
        (["--rows", "x"], "--rows"),
    ],
)
def test_bad_input_one_line_no_traceback(args, needle, capsys):
    rc = main(["simulate", "--rows", "5", "--cols", "5", *args])
    err = capsys.readouterr().err
    assert rc != 0
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("vmjax: error:") and needle in lines[0]
    assert "Traceback" not in err


def test_malformed_file(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"vertices": [[0, 0], [1, 0], [1, 1]], "cells": [[0, 2, 1]]}))
    rc = main(["simulate", "--network", str(bad), "--wound-cells", "0"])
    err = capsys.readouterr().err
    assert rc == 2 and "clockwise" in err and "Traceback" not in err


def test_entry_point_help_and_version():
    r = run_cli("--version")
    assert r.returncode == 0 and vmjax.__version__ in r.stdout
    r = run_cli("--help")
    assert r.returncode == 0 and "simulate" in r.stdout
    r = run_cli("simulate", "--gamma", "abc")
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


@pytest.mark.slow
def test_reference_preset(capsys):
    rc = main(
        [
            "simulate",
            "--rows",
            "7",
            "--cols",
            "7",
            "--preset",
            "reference",
            "--p0",
            "3.5",
            "--lambda-w",
            "1.0",
            "--json",
        ]
    )
    assert rc in (0, 1)
    s = json.loads(capsys.readouterr().out)
    assert s["config"]["solver"] == "Euler" and s["config"]["dt"] == 0.05
    assert s["config"]["l_min"] == pytest.approx(0.05 / np.sqrt(np.pi))
    # An explicit flag overrides the preset.
    rc = main(
        [
            "simulate",
            "--rows",
            "7",
            "--cols",
            "7",
            "--preset",
            "reference",
            "--dt",
            "0.01",
            "--json",
        ]
    )
    assert json.loads(capsys.readouterr().out)["config"]["dt"] == 0.01
