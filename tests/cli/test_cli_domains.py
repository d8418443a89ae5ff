"""Table-driven: every flag of every command, given values outside its domain (negative, zero,
NaN, inf, huge, wrong type, empty, malformed), exits 2 with one line naming the flag."""

import pytest
from helpers import assert_one_line_error

from vmjax.cli import main

# Bad values by kind of flag.
INT = ["-1", "x", "1.5", "", "nan", "1e12"]
POSITIVE = ["0", "-1", "nan", "inf", "x", ""]
UNIT = ["0", "-1", "2", "nan", "x", ""]  # (0, 1)

SIMULATE = {
    "--rows": ["0", *INT, "1000000"],
    "--cols": ["0", *INT],
    "--n-cells": ["3", *INT],
    "--seed": INT,
    "--lloyd": INT,
    "--wound-cells": INT,
    "--gamma": ["nan", "inf", "-1", "x", "", "1e9"],
    "--p0": ["nan", "inf", "-3", "0", "x", "", "1e9"],
    "--lambda-w": ["-1", "nan", "inf", "x", "", "1e308"],
    "--lambda-ps": ["nan", "inf", "x", "", "-100"],
    "--t-max": [*POSITIVE, "1e300"],
    "--l-min": [*POSITIVE, "5"],
    "--l-new": [*POSITIVE, "5"],
    "--rtol": UNIT,
    "--atol": UNIT,
    "--dt": [*POSITIVE, "5"],
    "--save-every": POSITIVE,
    "--relax-time": ["-1", "nan", "inf", "x", "", "1e300"],
    "--closure-ratio": ["-1", "1", "nan", "x", ""],
    "--open-ratio": ["1", "0.5", "nan", "inf", "x", ""],
    "--solver": ["rk4", ""],
    "--measure": ["volume"],
    "--dtype": ["float16"],
    "--preset": ["paper"],
    "--preferred-area": ["median"],
    "--invalid-tissue": ["maybe"],
}

SWEEP = {
    "--rows": ["0", "x", "1.5", "1000000"],
    "--n-cells": ["3", "x"],
    "--n-networks": ["0", "x"],
    "--seed": ["-1", "x"],
    "--lloyd": ["-1", "x"],
    "--wound-cells": ["0", "-1", "x"],
    "--relax-time": ["-1", "x"],
    "--gamma": ["-1", "nan", "x", "", "1e9", "1,,2"],
    "--p0": ["3.0,3.3,", "", "nan", "x", "3:2:0.1", "1:2:0", "1:2", "-1", "1e9", "1:1e9:1e-9"],
    "--lambda-w": ["-1", "nan", "0,-0.1", "x"],
    "--t-max": ["0", "-1", "x"],
    "--l-min": ["0", "5", "x"],
    "--l-new": ["0", "x"],
    "--dt": ["0", "-1", "5", "x"],
    "--rtol": ["0", "2", "x"],
    "--atol": ["0", "-1"],
    "--save-every": ["0", "-1"],
    "--closure-ratio": ["-1", "1"],
    "--open-ratio": ["1", "0.5"],
    "--slots": ["0", "-1", "x"],
    "--steps-per-round": ["0", "x"],
    "--devices": ["0", "1000", "x"],
    "--solver": ["rk4"],
    "--measure": ["volume"],
    "--dtype": ["float16"],
    "--invalid-tissue": ["maybe"],
}

THEORY = {
    ("thresholds", "--p0"): ["nan", "-1", "0", "x", ""],
    ("thresholds", "--wound-cells"): ["0", "-1", "x"],
    ("thresholds", "--n-cells"): ["0", "x", "1.5"],
    ("thresholds", "--gamma"): ["nan", "-1", "0", "x"],
    ("thresholds", "--rho"): ["0", "5", "x"],
    ("thresholds", "--rho-w"): ["0", "5", "nan"],
    ("thresholds", "--polygon"): ["2", "x"],
    ("regime", "--lambda-w"): ["nan", "inf", "x"],
    ("closure-time", "--phi-w"): ["0", "-1", "nan", "x"],
    ("energy", "--x-max"): ["0", "-1", "nan", "x"],
    ("energy", "--dpi"): ["0", "-5", "x"],
    ("energy", "--wound-cells"): ["0", "x"],
    ("diagram", "--resolution"): ["1", "x", "1e6"],
    ("diagram", "--lambda-max"): ["0", "-1", "x"],
    ("diagram", "--p0-min"): ["5", "nan"],
    ("diagram", "--p0-max"): ["2", "nan"],
}
THEORY_BASE = {
    "thresholds": ["--p0", "3.5", "--wound-cells", "1"],
    "regime": ["--p0", "3.5", "--lambda-w", "0.2", "--wound-cells", "1"],
    "closure-time": ["--p0", "3.5", "--lambda-w", "0.5", "--wound-cells", "1"],
    "energy": [],
    "diagram": [],
}


def _cases(table, command):
    for flag, values in table.items():
        for v in values:
            yield pytest.param(command, flag, v, id=f"{' '.join(command)} {flag}={v!r}")


def _check(argv, flag, capsys, tmp_path):
    assert_one_line_error(capsys, argv, flag)


@pytest.mark.parametrize("command, flag, value", list(_cases(SIMULATE, ["simulate"])))
def test_simulate_flag_domains(command, flag, value, capsys, tmp_path):
    _check([*command, "--rows", "5", "--cols", "5", flag, value], flag, capsys, tmp_path)


@pytest.mark.parametrize("command, flag, value", list(_cases(SWEEP, ["sweep"])))
def test_sweep_flag_domains(command, flag, value, capsys, tmp_path):
    argv = ["sweep", "--rows", "5", "--cols", "5", "--out", str(tmp_path / "s"), "--no-progress"]
    _check([*argv, flag, value], flag, capsys, tmp_path)


@pytest.mark.parametrize(
    "sub, flag, value",
    [
        pytest.param(sub, flag, v, id=f"theory {sub} {flag}={v!r}")
        for (sub, flag), values in THEORY.items()
        for v in values
    ],
)
def test_theory_flag_domains(sub, flag, value, capsys, tmp_path):
    argv = ["theory", sub, *THEORY_BASE[sub]]
    if sub in ("energy", "diagram"):
        argv += ["--out", str(tmp_path / "f.png")]
    if flag in argv:  # replace the base value
        i = argv.index(flag)
        argv = argv[:i] + argv[i + 2 :]
    _check([*argv, flag, value], flag, capsys, tmp_path)


def test_sweep_resume_into_an_empty_folder(capsys, tmp_path):
    argv = ["sweep", "--rows", "5", "--cols", "5", "--out", str(tmp_path / "e"), "--resume"]
    _check(argv, "--resume", capsys, tmp_path)


def test_reference_preset_on_a_wounded_file(capsys, tmp_path):
    """The reference protocol relaxes the intact tissue: a wounded file is refused with what to
    do instead; with --relax-time 0 it runs, and result.json records the relaxation."""
    import json

    import vmjax

    path = tmp_path / "wounded.json"
    vmjax.make_wound(vmjax.hexagonal_tissue(7, 7), 1).save(path)
    argv = ["simulate", "--network", str(path), "--wound-cells", "0", "--preset", "reference"]
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2 and "intact" in err and "--relax-time 0" in err and "--wound-cells" in err
    rc = main([*argv, "--relax-time", "0", "--t-max", "0.5", "--out", str(tmp_path / "r")])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    result = json.loads((tmp_path / "r" / "result.json").read_text())
    # The protocol is the run's NetworkSpec (the one provenance record) and the preset.
    expect = {"relax_time": 0.0, "preset": "reference", "network": str(path), "wound_cells": 0}
    assert expect.items() <= result["protocol"].items()
    # An intact file under the preset: relaxed 2.5 tau_mu, then wounded; recorded.
    intact = tmp_path / "intact.json"
    vmjax.hexagonal_tissue(7, 7).save(intact)
    argv = ["simulate", "--network", str(intact), "--preset", "reference", "--t-max", "0.5"]
    rc = main([*argv, "--json"])
    assert rc == 0
    assert json.loads(capsys.readouterr().out)["protocol"]["relax_time"] == 2.5


def test_resource_guard_names_the_flag(capsys, tmp_path):
    """A network too large for this machine's memory is refused before it is built."""
    _check(["simulate", "--rows", "3000", "--cols", "3000"], "--rows", capsys, tmp_path)


def test_an_image_given_as_a_network(capsys, tmp_path):
    png = tmp_path / "cells.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(64))
    _check(["simulate", "--network", str(png)], str(png), capsys, tmp_path)
