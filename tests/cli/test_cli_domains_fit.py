"""Table-driven: every flag of `vmjax fit` and `vmjax sensitivity`, and malformed or unusable
data files, given hostile values: one line on stderr naming the flag (or the file), exit 2,
nothing written."""

import numpy as np
import pytest
from helpers import assert_one_line_error

from vmjax.cli import main

# A valid curve (a wound closing from its initial perimeter), in the model's units.
_T = np.linspace(0.0, 6.0, 25)
_P = 3.72 * np.clip(1.0 - _T / 6.5, 0.05, None) + 0.01 * np.sin(7 * _T)
GOOD = "t,perimeter\n" + "".join(f"{t:.6g},{p:.6g}\n" for t, p in zip(_T, _P))

FIT = {
    "--model": ["vertexx", ""],
    "--params": ["", "p0,", "foo", "p0,p0", "k", "gamma,,p0", "time_scale,phi_w"],
    "--gamma": ["nan", "-1", "x", "1e9"],
    "--p0": ["nan", "0", "x", "21.9", ""],
    "--lambda-w": ["-1", "nan", "x", "1e308"],
    "--k": ["0", "x", "2"],  # 2: the mean field has no k
    "--phi-w": ["0", "-1", "nan", "x"],
    "--time-unit": ["furlongs", "", "sec", "S"],
    "--t-offset": ["x", "nan", "inf", "1e6", "", "fitt"],
    "--cell-area": ["0", "-1", "nan", "x", "1e300"],
    "--t-start": ["nan", "x", "100"],
    "--t-end": ["nan", "x", "-5"],
    "--n-starts": ["0", "-1", "x", "1e9", "1.5"],
    "--rows": ["0", "x"],
    "--n-cells": ["3"],
    "--wound-cells": ["-1", "x", "0"],
    "--seed": ["-1"],
    "--lloyd": ["-1"],
    "--preferred-area": ["median"],
    # The laboratory fits' flags (issue 18): malformed values are one line, exit 2.
    "--start": ["p0", "p0=x", "p0=nan", "=3", "p0=1,p0=2", "foo=1", "p0=3.4,", "gamma=1"],
    "--profile": ["", "p0,", "foo", "p0,p0", "t_on"],
    "--compare": ["", "constant", "constant,sine", "ramp,ramp", "constant,"],
    "--per-curve": ["", "gamma", "scale,scale", "t_offset,"],
    "--noise": ["poisson", ""],
    "--tension": ["piecewise", "sine"],
    "--max-starts": ["0", "x"],
    "--profile-points": ["2", "x"],
    "--lambda-1": ["-1", "x"],
    "--t-ramp": ["0", "nan"],
}

SENSITIVITY = {
    "--wrt": ["", "p0,", "foo", "p0,p0", "phi_w", "t_on"],  # a constant tension has no t_on
    "--ts": ["x", "1,50,100", "-1", "1:0:1", "0,,1", "3,1", "nan", "0:20:1"],
    "--mode": ["sideways"],
    "--dtype": ["float32", "float16"],
    "--save-every": ["0.1", "0"],
    "--t-max": ["0", "-1", "x"],
    "--gamma": ["-1", "nan"],
    "--p0": ["0", "x"],
    "--lambda-w": ["-1"],
    "--lambda-ps": ["nan"],
    "--rtol": ["0", "2"],
    "--atol": ["0"],
    "--l-min": ["0"],
    "--solver": ["rk4"],
    "--closure-ratio": ["1"],
    "--measure": ["volume"],
    "--rows": ["0"],
    "--tension": ["ramp", "sine", "piecewise"],
    "--t-on": ["nan", "x"],
}

# Data files that parse but cannot be fitted, or do not parse: (text, what the line says).
DATA = [
    (GOOD.replace("t,perimeter\n0,", "t,perimeter\n-1,3.8\n0,"), "is before the ablation"),
    ("t,perimeter\n" + "".join(f"{t:g},0\n" for t in range(10)), "every perimeter value"),
    (GOOD.replace("\n0,3.72", "\n0,1e300"), "too large"),
    (GOOD.replace("\n0,3.72", "\n0,nan"), "not a finite number"),
    (GOOD.replace("\n0,3.72", "\n0,inf"), "not a finite number"),
    (GOOD.replace("\n0,3.72", "\n0,1e400"), "not a finite number"),
    ("t,perimeter\n" + "".join(f"{t:g},{500 - t:g}\n" for t in range(10)), "another unit"),
    ("t,perimeter\n0,3.7\n1,3.1\n", "2 observations for 2 parameters"),
    ("t;perimeter\n0;3.7\n", "no column 't'"),
    (b"\xff\xfe\x00binary", "not a text (CSV) file"),
    ("", "empty file"),
    ("t,perimeter,sigma\n" + "".join(f"{t:g},{3.7 - 0.1 * t:g},0\n" for t in range(9)), "> 0"),
    ("t,perimeter,curve\n0,3.7,a\n1,3.5,a\n0.5,3.6,a\n", "the time goes back"),
]


def _check(argv, needle, capsys, out):
    line = assert_one_line_error(capsys, argv, needle)
    assert not out.exists(), "nothing is written"
    return line


def _cases(table):
    for flag, values in table.items():
        for v in values:
            yield pytest.param(flag, v, id=f"{flag}={v!r}")


@pytest.fixture
def curve(tmp_path):
    path = tmp_path / "curve.csv"
    path.write_text(GOOD)
    return path


@pytest.mark.parametrize("flag, value", list(_cases(FIT)))
def test_fit_flag_domains(flag, value, curve, capsys, tmp_path):
    out = tmp_path / "out"
    argv = ["fit", str(curve), "--model", "meanfield", "--out", str(out)]
    if flag == "--model":
        argv = ["fit", str(curve), "--out", str(out)]
    _check([*argv, flag, value], flag, capsys, out)


@pytest.mark.parametrize("flag, value", list(_cases(SENSITIVITY)))
def test_sensitivity_flag_domains(flag, value, capsys, tmp_path):
    out = tmp_path / "out"
    argv = ["sensitivity", "--rows", "5", "--cols", "5", "--out", str(out)]
    if flag == "--rows":
        argv = ["sensitivity", "--out", str(out)]
    _check([*argv, flag, value], flag, capsys, out)


@pytest.mark.parametrize("text, needle", DATA, ids=[f"data{i}" for i in range(len(DATA))])
def test_fit_data_files(text, needle, capsys, tmp_path):
    path = tmp_path / "data.csv"
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    out = tmp_path / "out"
    line = _check(["fit", str(path), "--model", "meanfield", "--out", str(out)], needle, capsys,
                  out)  # fmt: skip
    assert str(path) in line


def test_fit_refuses_what_it_cannot_take_in_time(capsys, tmp_path):
    """A curve of more observations than a fit takes (100000: `max_observations`) is refused
    at once, with the limit and the way out (a fit of 10^6 rows printed nothing for 580 s)."""
    path = tmp_path / "long.csv"
    t = np.arange(100_001) * 1e-4
    np.savetxt(path, np.column_stack([t, 3.7 - 0.3 * t]), delimiter=",", fmt="%.6g",
               header="t,perimeter", comments="")  # fmt: skip
    out = tmp_path / "out"
    line = _check(["fit", str(path), "--model", "meanfield", "--out", str(out)], "100000", capsys,
                  out)  # fmt: skip
    assert "100001 observations" in line and "subsample" in line


@pytest.mark.parametrize("command", ["fit", "sensitivity"])
def test_out_is_a_file(command, curve, capsys, tmp_path):
    out = tmp_path / "taken"
    out.write_text("something else")
    argv = ["fit", str(curve), "--model", "meanfield"] if command == "fit" else [command]
    rc = main([*argv, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--out" in err and "not a folder" in err
    assert out.read_text() == "something else"


def test_params_errors_name_params(curve, capsys, tmp_path):
    out = tmp_path / "out"
    line = _check(["fit", str(curve), "--params", "lambda", "--out", str(out)], "--params",
                  capsys, out)  # fmt: skip
    assert "--fit" not in line


def test_ts_beyond_the_run(capsys, tmp_path):
    """`--ts 1,50,100` used to say "ts must be non-decreasing": the real problem is times after
    the run's end."""
    out = tmp_path / "out"
    argv = ["sensitivity", "--rows", "5", "--cols", "5", "--ts", "1,50,100", "--out", str(out)]
    line = _check(argv, "--ts", capsys, out)
    assert "50, 100 after the run's end t_max = 10" in line
