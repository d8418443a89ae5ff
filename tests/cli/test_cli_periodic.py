"""`--periodic` (docs/periodic.md): `vmjax simulate` and `vmjax sweep` on generated periodic
networks, the record of it, and its one-line errors."""

import csv
import json

import numpy as np
import pytest
from PIL import Image

import vmjax
from vmjax.cli import main

RUN = ["--gamma", "1.429", "--p0", "3.6", "--lambda-w", "0.6", "--t-max", "2"]


@pytest.mark.slow
def test_simulate_periodic_hexagonal(tmp_path, capsys):
    out = tmp_path / "run"
    args = ["simulate", "--periodic", "--rows", "8", "--cols", "6", *RUN]
    rc = main([*args, "--out", str(out), "--json", "--no-figures"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["outcome"] == "closed" and summary["protocol"]["periodic"] is True
    initial = vmjax.load_tissue(out / "initial_tissue.json")
    final = vmjax.load_tissue(out / "final_tissue.json")
    assert initial.is_periodic and final.box == initial.box
    assert initial.n_cells == 47 and not np.any(initial.fixed)
    # The same run as the API's.
    ref = vmjax.simulate(
        vmjax.make_wound(vmjax.hexagonal_tissue(8, 6, periodic=True), 1),
        vmjax.Params(1.429, 3.6, 0.6),
        2.0,
    )
    assert summary["closure_time"] == pytest.approx(ref.closure_time, rel=1e-9)
    # A fixed ring's record has no `periodic` key (as before).
    rc = main(["simulate", "--rows", "8", "--cols", "6", *RUN, "--json", "--no-figures"])
    assert rc == 0 and "periodic" not in json.loads(capsys.readouterr().out)["protocol"]


def test_simulate_periodic_voronoi(tmp_path, capsys):
    args = ["simulate", "--network", "voronoi", "--n-cells", "64", "--seed", "6", "--periodic"]
    rc = main([*args, *RUN, "--out", str(tmp_path / "v"), "--json", "--no-figures"])
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["protocol"]["network"] == "voronoi" and summary["protocol"]["periodic"]
    assert vmjax.load_tissue(tmp_path / "v" / "initial_tissue.json").box == (8.0, 8.0)


def test_sweep_periodic(tmp_path, capsys):
    out = tmp_path / "sweep"
    grid = ["--p0", "3.6,3.7", "--lambda-w", "0.6", "--t-max", "2"]
    rc = main(["sweep", "--periodic", "--rows", "8", "--cols", "6", *grid, "--out", str(out),
               "--no-figures"])  # fmt: skip
    assert rc == 0
    capsys.readouterr()
    with open(out / "runs.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["outcome"] for r in rows] == ["closed", "closed"]
    config = json.loads((out / "sweep.json").read_text())
    assert config["config"]["provenance"]["periodic"] is True
    (saved,) = list((out / "tissues").iterdir())
    assert vmjax.load_tissue(saved).is_periodic
    # The rows are `simulate`'s (the sweep's fixed Euler step).
    tissue = vmjax.make_wound(vmjax.hexagonal_tissue(8, 6, periodic=True), 1)
    for r in rows:
        params = vmjax.Params(1.429, float(r["p0"]), 0.6)
        ref = vmjax.simulate(tissue, params, 2.0, solver="euler", dt=float(r["dt"]))
        assert float(r["closure_time"]) == pytest.approx(ref.closure_time, rel=1e-6)


def test_periodic_errors(tmp_path, capsys):
    # The default 15 rows: no periodic hexagonal lattice (one line, exit 2, naming the flag).
    assert main(["simulate", "--periodic", "--t-max", "1", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "--rows 15" in err and "even" in err and len(err.strip().splitlines()) == 1
    # A fixed-ring network file is not made periodic.
    path = tmp_path / "ring.json"
    vmjax.hexagonal_tissue(6, 6).save(path)
    assert main(["simulate", "--network", str(path), "--periodic", "--no-figures"]) == 2
    err = capsys.readouterr().err
    assert "--periodic" in err and "fixed outer ring" in err


def test_animate_a_periodic_run(tmp_path, capsys):
    """`vmjax animate` re-runs a periodic record (the box and the seam's offsets come back from
    the saved tissue) and draws its frames: the re-run reproduces the record."""
    out = tmp_path / "run"
    assert (
        main(["simulate", "--periodic", "--rows", "8", "--cols", "6", *RUN, "--out", str(out)]) == 0
    )
    gif = tmp_path / "wound.gif"
    assert main(["animate", str(out), "--out", str(gif), "--frames", "4"]) == 0
    with Image.open(gif) as im:
        assert im.n_frames == 4
    assert "4 frames" in capsys.readouterr().out
