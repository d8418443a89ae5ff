"""Tests of the `vmjax theory` command (vmjax/cli/_theory.py), driven in-process."""

import argparse
import json

import numpy as np
import pytest

import vmjax.theory as T
from vmjax._domains import InputError
from vmjax.cli import main
from vmjax.cli._theory import add_theory_parser


def _parser():
    parser = argparse.ArgumentParser(prog="vmjax")
    add_theory_parser(parser.add_subparsers(dest="command", required=True))
    return parser


def _run(argv, capsys):
    args = _parser().parse_args(["theory", *argv])
    assert args.func(args) == 0
    return capsys.readouterr().out


def _json(argv, capsys):
    out = _run([*argv, "--json"], capsys)
    assert out.count("\n") == 1  # one JSON object
    return json.loads(out)


def test_thresholds(capsys):
    got = _json(["thresholds", "--p0", "3.6", "--wound-cells", "10"], capsys)
    kw = dict(n_wound=10)
    assert set(got) == {
        "p0_crit",
        "p0_bif",
        "p0_bif_first_order",
        "p0_star",
        "lambda_clo",
        "lambda_bif",
        "lambda_bif_leading_order",
    }
    assert np.isclose(got["p0_crit"], 3.7224194, rtol=1e-7)
    assert np.isclose(got["p0_bif"], T.p0_bif(**kw))
    assert np.isclose(got["p0_bif_first_order"], T.p0_bif_first_order(**kw))
    assert np.isclose(got["lambda_clo"], T.lambda_clo(3.6, **kw))
    assert np.isclose(got["lambda_bif"], T.lambda_bif(3.6, **kw))
    assert np.isclose(got["lambda_bif_leading_order"], T.lambda_bif_leading_order(3.6, **kw))
    # Above p0_bif there is no bifurcation: null, not NaN (which JSON lacks).
    got = _json(["thresholds", "--p0", "3.9", "--wound-cells", "1", "--polygon", "5"], capsys)
    assert got["lambda_bif"] is None and got["lambda_bif_leading_order"] is None
    assert np.isclose(got["p0_crit"], 3.8119353, rtol=1e-7)
    got = _json(
        ["thresholds", "--p0", "3.6", "--wound-cells", "1", "--rho", "0.07", "--rho-w", "0.06"],
        capsys,
    )
    assert np.isclose(got["lambda_clo"], T.lambda_clo(3.6, n_wound=1, rho=0.07, rho_w=0.06))
    table = _run(["thresholds", "--p0", "3.6", "--wound-cells", "1"], capsys)
    assert "lambda_bif_leading_order" in table and "{" not in table


@pytest.mark.parametrize(
    "p0, lam, name",
    [("3.3", "0.3", "I"), ("3.3", "2.0", "IIIb"), ("3.3", "3.0", "IIIa"), ("3.7", "0.2", "II")],
)
def test_regime(capsys, p0, lam, name):
    argv = ["regime", "--p0", p0, "--wound-cells", "10", "--lambda-w", lam]
    assert _json(argv, capsys) == {"regime": name}
    assert name in _run(argv, capsys)


def test_regime_purse_string(capsys):
    lam_ps = 2.0 - 1.429 * 3.3  # lambda_W = 2, in regime IIIb as above
    argv = ["regime", "--p0", "3.3", "--wound-cells", "10", "--lambda-ps", str(lam_ps)]
    assert _json(argv, capsys) == {"regime": "IIIb"}


def test_closure_time(capsys):
    argv = ["closure-time", "--p0", "3.6", "--wound-cells", "3", "--lambda-w", "1.0"]
    got = _json([*argv, "--phi-w", "2.5"], capsys)
    assert set(got) == {"tau_closure", "tau_closure_closed_form", "t_closure"}
    tau = float(T.closure_time(3.6, 1.0, n_wound=3))
    assert np.isclose(got["tau_closure"], tau)
    assert np.isclose(
        got["tau_closure_closed_form"], T.closure_time_closed_form(3.6, 1.0, n_wound=3)
    )
    assert np.isclose(got["t_closure"], 2.5 * tau)
    never = ["closure-time", "--p0", "3.0", "--wound-cells", "1", "--lambda-w", "0.1", "--json"]
    assert json.loads(_run(never, capsys)) == {
        "tau_closure": None,
        "tau_closure_closed_form": None,
        "t_closure": None,
    }
    assert "t_closure" in _run(argv, capsys)


def test_figures(tmp_path, capsys):
    out = tmp_path / "diagram.png"
    argv = ["diagram", "--out", str(out), "--resolution", "121", "--dpi", "30"]
    assert _json(argv, capsys) == {"out": str(out), "wound_cells": [1, 10]}
    assert out.stat().st_size > 0
    out = tmp_path / "energy.png"
    got = _json(["energy", "--out", str(out), "--dpi", "30", "--lambda-w", "0.1"], capsys)
    assert got["out"] == str(out) and got["lambda_w"] == [0.1]
    assert out.stat().st_size > 0


@pytest.mark.parametrize(
    "argv, message",
    [
        (["thresholds", "--p0", "3.6", "--wound-cells", "225"], "--wound-cells"),
        (["thresholds", "--p0", "3.6", "--wound-cells", "1", "--gamma", "-1"], "--gamma"),
        (["thresholds", "--p0", "nan", "--wound-cells", "1"], "--p0"),
        (["thresholds", "--p0", "3.6", "--wound-cells", "1", "--polygon", "2"], "--polygon"),
        (["thresholds", "--p0", "3.6", "--wound-cells", "1", "--rho", "0.5"], "--rho"),
        (["regime", "--p0", "3.6", "--wound-cells", "1", "--lambda-w", "inf"], "--lambda-w"),
        (
            [
                "closure-time",
                "--p0",
                "3.6",
                "--wound-cells",
                "1",
                "--lambda-w",
                "1",
                "--phi-w",
                "0",
            ],
            "--phi-w",
        ),
        (["diagram", "--out", "x.png", "--p0-min", "4", "--p0-max", "3"], "--p0-min"),
    ],
)
def test_bad_arguments_raise_input_error(argv, message, capsys):
    try:
        args = _parser().parse_args(["theory", *argv])
    except SystemExit as e:  # refused by the flag's domain already (vmjax._domains)
        assert e.code == 2 and message in capsys.readouterr().err
        return
    with pytest.raises(InputError, match=message) as info:
        args.func(args)
    assert "\n" not in str(info.value)
    # Named by the option, never by the API's argument name.
    assert "n_wound" not in str(info.value) and "p0_range" not in str(info.value)


def test_bad_input_exits_2_with_one_line(capsys):
    argv = ["theory", "thresholds", "--p0", "3.6", "--wound-cells", "225"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--wound-cells 225: must be smaller than --n-cells" in err


def test_defaults_are_the_theorys(capsys):
    # --gamma and --n-cells left out take vmjax.theory's defaults (defined once there).
    got = _json(["thresholds", "--p0", "3.6", "--wound-cells", "3"], capsys)
    assert np.isclose(got["lambda_bif"], T.lambda_bif(3.6, n_wound=3))
    table = _run(["thresholds", "--p0", "3.6", "--wound-cells", "3"], capsys)
    assert "gamma = 1.429" in table and "N_C = 225" in table


def test_help_says_the_tension_is_constant(capsys):
    with pytest.raises(SystemExit):
        _parser().parse_args(["theory", "regime", "--help"])
    assert "a constant" in capsys.readouterr().out


def test_unwritable_output_is_an_os_error(tmp_path):
    args = _parser().parse_args(
        ["theory", "energy", "--out", str(tmp_path / "missing" / "e.png"), "--dpi", "30"]
    )
    with pytest.raises(OSError):
        args.func(args)


@pytest.mark.parametrize(
    "argv",
    [
        ["theory"],
        ["theory", "regime", "--p0", "3.6", "--wound-cells", "1"],  # no tension
        [
            "theory",
            "regime",
            "--p0",
            "3.6",
            "--wound-cells",
            "1",
            "--lambda-w",
            "1",
            "--lambda-ps",
            "1",
        ],
        [
            "theory",
            "thresholds",
            "--p0",
            "3.6",
            "--wound-cells",
            "1",
            "--rho",
            "0.07",
            "--polygon",
            "6",
        ],
        ["theory", "diagram"],  # no --out
    ],
)
def test_usage_errors_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as info:
        _parser().parse_args(argv)
    assert info.value.code == 2
    capsys.readouterr()
