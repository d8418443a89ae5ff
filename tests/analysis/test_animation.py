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


def test_animate_a_run_of_a_multi_process_sweep(tmp_path, capsys):
    """A sweep shared by two processes (`out/process-0/`, `out/process-1/`, each with its own
    tissues/): `--run N` finds run N in whichever folder holds it."""
    import vmjax

    tissue = vmjax.make_wound(vmjax.hexagonal_tissue(7, 7), 1)  # as `sweep_dir`: compiled once
    grid = dict(gamma=[1.0], p0=[3.5], lambda_w=[0.2, 0.8])
    out = tmp_path / "shared"
    for i in range(2):
        vmjax.sweep([tissue], grid, 4.0, out=out, process=(i, 2), progress=False)
    assert sorted(p.name for p in out.iterdir()) == ["process-0", "process-1"]
    gif = tmp_path / "run1.gif"  # run 1 is process 1's
    argv = ["animate", str(out), "--run", "1", "--out", str(gif), "--frames", "2"]
    assert main(argv) == 0, capsys.readouterr().err
    with Image.open(gif) as im:
        assert im.n_frames == 2
    assert main(["animate", str(out), "--run", "2", "--out", str(tmp_path / "w.gif")]) == 2
    assert "no run 2 (runs 0 to 1)" in capsys.readouterr().err


def test_animate_refuses_a_run_number_for_a_simulate_folder(run_dir, tmp_path, capsys):
    gif = tmp_path / "w.gif"
    assert main(["animate", str(run_dir), "--run", "3", "--out", str(gif)]) == 2
    err = capsys.readouterr().err
    assert "--run 3" in err and "one vmjax simulate run" in err and not gif.exists()


def test_frame_legend_lies_inside_the_figure(run_dir, tmp_path):
    """The legend under the tissue panel fits in the frame (it was cut off by the bottom
    edge): drawn, written to a PNG, and its box checked against the figure's."""
    from types import SimpleNamespace

    import matplotlib.pyplot as plt

    from vmjax.analysis import load_run
    from vmjax.analysis._animation import _frame_drawer

    run = load_run(run_dir)
    rec = run["recorded"]  # what the frames read of a re-run: its record
    res = SimpleNamespace(t=rec["t"], wound_area=rec["wound_area"], outcome=rec["outcome"],
                          wound_perimeter=rec["wound_perimeter"],
                          closure_time=rec["closure_time"])  # fmt: skip
    fig, draw = _frame_drawer(run["tissue"], res, [0.5])
    try:
        draw(1.0, run["tissue"])
        fig.savefig(tmp_path / "frame.png", dpi=90)
        renderer = fig.canvas.get_renderer()
        for ax in fig.axes:
            box = ax.get_legend().get_window_extent(renderer)
            assert box.y0 >= 0 and box.x0 >= 0, box
            assert box.x1 <= fig.bbox.x1 and box.y1 <= fig.bbox.y1, box
    finally:
        plt.close(fig)
    assert (tmp_path / "frame.png").stat().st_size > 10_000
