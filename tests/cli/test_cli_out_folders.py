"""`--out` folders: a command writes only into a new or empty folder, or one of its own (which
it replaces); a folder holding anything else is refused in one line, exit 2, before anything
runs, and is left as it was."""

import numpy as np
import pytest

from vmjax.cli import main

SMALL = ["--rows", "5", "--cols", "5"]


def _curve(path):
    t = np.linspace(0.0, 2.0, 12)
    rows = "\n".join(f"{a!r},{3.72 * (1 - a / 2.5)!r}" for a in t.tolist())
    path.write_text("t,perimeter\n" + rows + "\n")


def _argv(command, tmp_path, out):
    if command == "simulate":
        return ["simulate", *SMALL, "--t-max", "0.3", "--out", str(out)]
    if command == "sweep":
        return ["sweep", *SMALL, "--p0", "3.5", "--lambda-w", "0.5", "--t-max", "0.3",
                "--no-figures", "--no-progress", "--out", str(out)]  # fmt: skip
    if command == "sensitivity":
        return ["sensitivity", *SMALL, "--t-max", "0.5", "--wrt", "p0", "--out", str(out)]
    _curve(tmp_path / "curve.csv")
    return ["fit", str(tmp_path / "curve.csv"), "--model", "meanfield", "--out", str(out)]


COMMANDS = ("simulate", "sweep", "sensitivity", "fit")


@pytest.mark.parametrize("command", COMMANDS)
def test_a_folder_of_something_else_is_refused_and_left_alone(command, tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("my notes\n")
    rc = main(_argv(command, tmp_path, out))
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1, err
    assert "--out" in lines[0] and "notes.txt" in lines[0] and f"vmjax {command}" in lines[0]
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


@pytest.mark.slow
def test_each_command_refuses_another_commands_folder_and_reuses_its_own(tmp_path, capsys):
    folders = {}
    for command in COMMANDS:
        folders[command] = tmp_path / command
        assert main(_argv(command, tmp_path, folders[command])) == 0, command
    capsys.readouterr()
    # A simulate folder given to a fit, a fit's to a sensitivity, ...: refused.
    for command, other in zip(COMMANDS, COMMANDS[1:] + COMMANDS[:1]):
        before = sorted(p.name for p in folders[other].iterdir())
        assert main(_argv(command, tmp_path, folders[other])) == 2, (command, other)
        assert "not a vmjax " + command in capsys.readouterr().err
        assert sorted(p.name for p in folders[other].iterdir()) == before
    # Its own folder, again (an animation beside a run is fine): replaced.
    (folders["simulate"] / "wound.gif").write_bytes(b"GIF89a")
    for command in ("simulate", "sensitivity", "fit"):
        assert main(_argv(command, tmp_path, folders[command])) == 0, command
