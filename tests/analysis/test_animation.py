"""`vmjax animate` / `vmjax.analysis.animate`: frames of a re-run that reproduces the record."""

import json

import pytest
from PIL import Image

from vmjax.cli import main


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("anim") / "run"
    argv = ["simulate", "--rows", "7", "--cols", "7", "--gamma", "1.0", "--p0", "3.5",
            "--lambda-w", "0.8", "--t-max", "5", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    return out


def test_animate_writes_the_frames(run_dir, tmp_path, capsys):
    gif = tmp_path / "wound.gif"
    assert main(["animate", str(run_dir), "--out", str(gif), "--frames", "6"]) == 0
    with Image.open(gif) as im:
        assert im.n_frames == 6
        assert im.size[0] > 400
    assert "6 frames" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv_tail, message",
    [
        (["--out", "w.avi"], "must be a .gif or .mp4"),
        (["--out", "w.gif", "--frames", "1"], "--frames"),
        (["--out", "w.gif", "--fps", "0"], "--fps"),
    ],
)
def test_animate_bad_arguments(run_dir, tmp_path, capsys, argv_tail, message, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["animate", str(run_dir), *argv_tail]) == 2
    assert message in capsys.readouterr().err


def test_animate_refuses_a_folder_that_is_not_a_run(tmp_path, capsys):
    assert main(["animate", str(tmp_path), "--out", str(tmp_path / "w.gif")]) == 2
    assert "no result.json" in capsys.readouterr().err


def test_animate_refuses_a_record_it_cannot_reproduce(run_dir, tmp_path, capsys):
    """A result.json whose parameters were edited no longer describes its run: refused."""
    other = tmp_path / "edited"
    other.mkdir()
    for name in ("initial_tissue.json", "result.json"):
        (other / name).write_text((run_dir / name).read_text())
    result = json.loads((other / "result.json").read_text())
    result["parameters"]["lambda_w"] = 0.1
    (other / "result.json").write_text(json.dumps(result))
    assert main(["animate", str(other), "--out", str(tmp_path / "w.gif")]) == 2
    assert "do not describe the run that wrote them" in capsys.readouterr().err


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("anim") / "sweep"
    argv = ["sweep", "--rows", "7", "--cols", "7", "--gamma", "1.0", "--p0", "3.5",
            "--lambda-w", "0.2,0.8", "--t-max", "4", "--no-figures", "--no-progress",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    return out


def test_animate_a_sweep_run(sweep_dir, tmp_path, capsys):
    """A sweep keeps its networks (`tissues/`): any of its runs can be animated, and the re-run
    (`simulate` with the sweep's Euler step) reproduces its row."""
    assert (sweep_dir / "tissues" / "hex.json").is_file()
    gif = tmp_path / "run1.gif"
    assert main(["animate", str(sweep_dir), "--run", "1", "--out", str(gif), "--frames", "4"]) == 0
    with Image.open(gif) as im:
        assert im.n_frames == 4


@pytest.mark.parametrize(
    "argv_tail, message",
    [([], "say which to animate (--run N"), (["--run", "7"], "no run 7 (runs 0 to 1)")],
)
def test_animate_a_sweep_needs_a_run_that_exists(sweep_dir, tmp_path, capsys, argv_tail, message):
    assert main(["animate", str(sweep_dir), "--out", str(tmp_path / "w.gif"), *argv_tail]) == 2
    assert message in capsys.readouterr().err


def test_animate_refuses_a_sweep_network_file_that_is_not_the_swept_one(
    sweep_dir, tmp_path, capsys
):
    import shutil

    other = tmp_path / "copy"
    shutil.copytree(sweep_dir, other)
    data = json.loads((other / "tissues" / "hex.json").read_text())
    data["vertices"][0][0] += 1e-3  # a moved vertex: another network
    (other / "tissues" / "hex.json").write_text(json.dumps(data))
    assert main(["animate", str(other), "--run", "0", "--out", str(tmp_path / "w.gif")]) == 2
    assert "not the network 'hex' that this sweep ran" in capsys.readouterr().err
