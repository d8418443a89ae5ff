"""`vmjax sweep`: grid syntax, presets and TOML, outputs, resume, one-line errors."""

import csv
import json

import numpy as np
import pytest

from vmjax.cli import build_parser, main
from vmjax.cli._sweep import PRESETS, parse_values, settings_from_args

SMALL = [
    "sweep",
    "--rows",
    "9",
    "--cols",
    "9",
    "--p0",
    "3.5,3.7",
    "--lambda-w",
    "0.05,0.6",
    "--t-max",
    "3",
    "--no-progress",
    "--no-figures",
]


def test_range_syntax_includes_stop():
    v = parse_values("p0", "2.90:3.80:0.03")
    assert len(v) == 31 and v[0] == 2.90 and v[-1] == 3.80
    assert np.allclose(np.diff(v), 0.03)
    assert parse_values("lambda_w", "0:1.5:0.1")[-1] == 1.5
    assert len(parse_values("lambda_w", "0:1.5:0.1")) == 16
    assert parse_values("gamma", "1.429") == [1.429]
    assert parse_values("p0", "3.5, 3.6,3.7") == [3.5, 3.6, 3.7]
    assert parse_values("p0", [3.5, 4]) == [3.5, 4.0]
    assert parse_values("p0", 3.5) == [3.5]
    assert parse_values("x", "1e-20:5e-20:1e-20") == [1e-20, 2e-20, 3e-20, 4e-20, 5e-20]
    assert parse_values("x", "-1:1:0.5") == [-1.0, -0.5, 0.0, 0.5, 1.0]
    assert parse_values("x", "0.1:0.3:0.1") == [0.1, 0.2, 0.3]
    with pytest.raises(ValueError, match="not a number"):
        parse_values("p0", [True])


@pytest.mark.parametrize(
    "spec, needle",
    [
        ("1:2", "START:STOP:STEP"),
        ("3:2:0.1", "STOP"),
        ("1:2:0", "STEP"),
        ("a,b", "not a number"),
        ("", "empty"),
        ("nan", "not finite"),
    ],
)
def test_range_syntax_errors(spec, needle):
    with pytest.raises(ValueError, match=needle):
        parse_values("p0", spec)


def test_presets_and_precedence(tmp_path):
    parse = build_parser().parse_args
    s = settings_from_args(parse(["sweep", "--preset", "hex-nw10"]))
    assert s["wound_cells"] == 10 and s["t1"] is True and s["network"] == "hex"
    s = settings_from_args(parse(["sweep", "--preset", "hex-nw1-no-t1", "--p0", "3.5"]))
    assert s["t1"] is False and s["p0"] == "3.5"
    assert PRESETS["voronoi-nw1"]["n_networks"] == 10
    cfg = tmp_path / "s.toml"
    cfg.write_text('[sweep]\np0 = [3.5, 3.6]\nt-max = 4.0\nno_t1 = true\nnetwork = "hex"\n')
    s = settings_from_args(parse(["sweep", "--preset", "hex-nw10", "--config", str(cfg)]))
    assert s["p0"] == [3.5, 3.6] and s["t_max"] == 4.0 and s["t1"] is False
    assert s["wound_cells"] == 10  # from the preset, not overridden by the file
    s = settings_from_args(parse(["sweep", "--config", str(cfg), "--t-max", "2", "--t1"]))
    assert s["t_max"] == 2.0 and s["t1"] is True  # flags win over the file


def test_sweep_cli_outputs_and_resume(tmp_path, capsys):
    out = tmp_path / "sw"
    assert main(SMALL + ["--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["n_runs"] == 4 and sum(summary["outcomes"].values()) == 4
    with open(out / "runs.csv") as f:
        rows = list(csv.DictReader(f))
    assert sorted(int(r["run"]) for r in rows) == [0, 1, 2, 3]
    assert {r["tissue"] for r in rows} == {"hex"}
    assert (out / "traces.npz").exists() and (out / "sweep.json").exists()
    # Running again into the same folder is refused (nothing is overwritten)...
    assert main(SMALL + ["--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--resume" in err[0]
    # ... and resuming a complete sweep reruns nothing and gives the same table.
    assert main(SMALL + ["--out", str(out), "--resume", "--json"]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["outcomes"] == summary["outcomes"]
    with open(out / "runs.csv") as f:
        assert sorted(int(r["run"]) for r in csv.DictReader(f)) == [0, 1, 2, 3]
    # A resume with other settings is refused.
    assert main(SMALL + ["--out", str(out), "--resume", "--t-max", "4"]) == 2
    assert "different sweep" in capsys.readouterr().err


def test_sweep_cli_figures(tmp_path, capsys):
    out = tmp_path / "fig"
    args = [a for a in SMALL if a != "--no-figures"] + ["--out", str(out), "--p0", "3.5,3.6,3.7"]
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert "regime_diagram.png" in printed
    assert (out / "regime_diagram.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--p0", "3.8:3.0:0.1"], "STOP"),
        (["--gamma", "-1"], "--gamma"),
        (["--lambda-w", "0,-0.5"], "--lambda-w"),
        (["--t-max", "0"], "--t-max"),
        (["--devices", "0"], "--devices"),
        (["--wound-cells", "0"], "wound"),
        (["--network", "octagons"], "unknown network"),
        (["--network", "/no/such/net.json"], "No such file"),
        (["--preset", "nope"], "invalid choice"),
        (["--rows", "x"], "--rows"),
    ],
)
def test_bad_input_one_line_no_traceback(args, needle, capsys, tmp_path):
    rc = main(["sweep", "--out", str(tmp_path / "x"), "--no-progress"] + args)
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2
    assert len(err) == 1 and err[0].startswith("vmjax: error:") and needle in err[0], err


def test_bad_toml(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("p0 = [3.5,\n")
    assert main(["sweep", "--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    bad.write_text("kappa = 1\n")
    assert main(["sweep", "--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "unknown setting" in capsys.readouterr().err
    bad.write_text("t_max = 'long'\n")
    assert main(["sweep", "--config", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "t_max must be a number" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_round_is_written_to_the_compilation_cache(tmp_path):
    """The program `vmjax sweep` compiles has no host callback, so JAX's persistent cache keeps
    it and a second run skips the compilation (docs/sweep.md)."""
    import os
    import subprocess
    import sys

    env = dict(os.environ, VMJAX_CACHE="1", VMJAX_CACHE_DIR=str(tmp_path / "cache"))
    env.pop("EQX_ON_ERROR", None)
    cmd = [
        sys.executable,
        "-c",
        "import sys; from vmjax.cli import main; sys.exit(main())",
        "sweep",
        "--rows",
        "9",
        "--cols",
        "9",
        "--p0",
        "3.5",
        "--lambda-w",
        "0.5",
        "--t-max",
        "2",
        "--no-figures",
        "--no-progress",
        "--out",
        str(tmp_path / "o"),
    ]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    cached = os.listdir(tmp_path / "cache")
    # The fixed-step round (the default Euler; packed: the state in one array per dtype, so
    # that a round is one transfer each way; `jit_batch` is the adaptive solvers' round).
    assert any(name.startswith("jit_packed_round") for name in cached), cached
