"""Table-driven: hostile inputs to `vmjax animate` and `vmjax reproduce` (missing, wrong or
damaged folders and files, flags out of their domain or that do not apply, places that cannot
be written) each exit 2 with one line naming the problem, before anything runs or is written."""

import json
import os
import shutil
from pathlib import Path
from types import SimpleNamespace

import pytest
from helpers import assert_one_line_error

from vmjax.cli import main


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """A real `vmjax simulate` folder and a real `vmjax sweep` folder (tiny, short runs)."""
    root = tmp_path_factory.mktemp("made")
    net = ["--rows", "5", "--cols", "5", "--gamma", "1.0", "--p0", "3.5"]
    assert main(["simulate", *net, "--lambda-w", "0.8", "--t-max", "0.3",
                 "--out", str(root / "sim")]) == 0  # fmt: skip
    assert main(["sweep", *net, "--lambda-w", "0.2,0.8", "--t-max", "0.3", "--no-figures",
                 "--no-progress", "--out", str(root / "sweep")]) == 0  # fmt: skip
    return SimpleNamespace(sim=root / "sim", sweep=root / "sweep")


def _tree(*roots: Path) -> dict:
    """Every file and folder under `roots`, with its size and modification time."""
    out = {}
    for root in roots:
        if not root.exists():
            continue
        for dirpath, dirs, files in os.walk(root):
            for name in dirs + files:
                p = Path(dirpath) / name
                st = p.stat()
                out[str(p)] = (p.is_dir(), st.st_size, st.st_mtime_ns)
    return out


def _check(argv, expect, capsys, *watched: Path):
    before = _tree(*watched)
    texts = [expect] if isinstance(expect, str) else expect
    assert_one_line_error(capsys, [str(a) for a in argv], *texts)
    assert _tree(*watched) == before, "something was written"


# ----------------------------------------------------------------------------------------------
# vmjax animate SOURCE --out FILE ...
# ----------------------------------------------------------------------------------------------


def _copy(src: Path, tmp: Path, name: str = "copy") -> Path:
    dst = tmp / name
    shutil.copytree(src, dst)
    return dst


def _edit_json(path: Path, edit) -> None:
    data = json.loads(path.read_text())
    path.write_text(json.dumps(edit(data)))


def _no_tissue(m, tmp):
    d = _copy(m.sweep, tmp)
    (d / "tissues" / "hex.json").unlink()
    return d


def _text_result(m, tmp):
    d = _copy(m.sim, tmp)
    (d / "result.json").write_text('{"parameters": {"gamma": 1.0,')  # cut short
    return d


def _list_result(m, tmp):
    d = _copy(m.sim, tmp)
    (d / "result.json").write_text("[1, 2, 3]")
    return d


def _no_parameters(m, tmp):
    d = _copy(m.sim, tmp)
    _edit_json(d / "result.json", lambda r: {k: v for k, v in r.items() if k != "parameters"})
    return d


def _bad_t(m, tmp):
    d = _copy(m.sim, tmp)
    _edit_json(d / "result.json", lambda r: dict(r, t="soon"))
    return d


def _other_solver(m, tmp):
    d = _copy(m.sim, tmp)
    _edit_json(d / "result.json", lambda r: dict(r, config=dict(r["config"], solver="Kvaerno5")))
    return d


def _no_initial(m, tmp):
    d = _copy(m.sim, tmp)
    (d / "initial_tissue.json").unlink()
    return d


def _bad_initial(m, tmp):
    d = _copy(m.sim, tmp)
    (d / "initial_tissue.json").write_text("not a network")
    return d


def _bad_sweep_json(m, tmp):
    d = _copy(m.sweep, tmp)
    (d / "sweep.json").write_text("{")
    return d


def _bad_runs_csv(m, tmp):
    d = _copy(m.sweep, tmp)
    with open(d / "runs.csv", "a") as f:
        f.write("1,2,3\n")
    return d


def _no_traces(m, tmp):
    d = _copy(m.sweep, tmp)
    (d / "traces.npz").unlink()
    return d


def _moved_vertex(m, tmp):
    d = _copy(m.sweep, tmp)

    def move(t):
        t["vertices"][0][0] += 1e-3
        return t

    _edit_json(d / "tissues" / "hex.json", move)
    return d


def _half_of_two_processes(m, tmp):
    """The folder of process 0 of a sweep shared by two processes, without process 1's."""
    d = tmp / "shared"
    d.mkdir()
    part = _copy(m.sweep, d, "process-0")
    _edit_json(part / "sweep.json", lambda s: dict(s, config=dict(s["config"], process=[0, 2])))
    return d


def _a_file(m, tmp):
    (tmp / "notes.txt").write_text("hello")
    return tmp / "notes.txt"


def _empty(m, tmp):
    (tmp / "empty").mkdir()
    return tmp / "empty"


# (id, source, extra argv, what the line must name); the animation goes to tmp/w.gif unless
# the extra argv has its own --out.
ANIMATE = [
    ("missing folder", lambda m, tmp: tmp / "nope", [], "nope: no such folder"),
    ("a file, not a folder", _a_file, [], "a file, not a folder"),
    ("an empty folder", _empty, [], "no result.json or sweep.json"),
    ("sweep without its network file", _no_tissue, ["--run", "0"], "no tissues/hex.json"),
    ("result.json cut short", _text_result, [], "result.json: not valid JSON"),
    ("result.json a list", _list_result, [], "result.json: malformed result"),
    ("result.json without parameters", _no_parameters, [], "result.json: malformed result"),
    ("result.json with a bad time grid", _bad_t, [], "result.json: malformed result"),
    ("a solver animate cannot re-run", _other_solver, [], "solver 'Kvaerno5'"),
    ("no initial_tissue.json", _no_initial, [], "no initial_tissue.json"),
    ("initial_tissue.json not a network", _bad_initial, [], "initial_tissue.json"),
    ("sweep.json cut short", _bad_sweep_json, ["--run", "0"], "sweep.json"),
    ("runs.csv with a bad line", _bad_runs_csv, ["--run", "0"], "runs.csv"),
    ("sweep without traces", _no_traces, ["--run", "0"], "no finished run"),
    ("network file not the swept one", _moved_vertex, ["--run", "0"], "not the network 'hex'"),
    ("one process of two", _half_of_two_processes, ["--run", "0"], "process-1"),
    ("--run for a simulate folder", lambda m, tmp: m.sim, ["--run", "3"], ["--run 3", "one"]),
    ("--run out of range", lambda m, tmp: m.sweep, ["--run", "7"], ["--run", "no run 7"]),
    ("--run negative", lambda m, tmp: m.sweep, ["--run", "-1"], "--run"),
    ("--run not an integer", lambda m, tmp: m.sweep, ["--run", "x"], "--run"),
    ("--run not whole", lambda m, tmp: m.sweep, ["--run", "1.5"], "--run"),
    ("--run missing for a sweep", lambda m, tmp: m.sweep, [], ["--run", "say which"]),
    ("--frames 1", lambda m, tmp: m.sim, ["--frames", "1"], "--frames"),
    ("--frames 0", lambda m, tmp: m.sim, ["--frames", "0"], "--frames"),
    ("--frames huge", lambda m, tmp: m.sim, ["--frames", "100000"], "--frames"),
    ("--frames not a number", lambda m, tmp: m.sim, ["--frames", "many"], "--frames"),
    ("--fps 0", lambda m, tmp: m.sim, ["--fps", "0"], "--fps"),
    ("--fps negative", lambda m, tmp: m.sim, ["--fps", "-12"], "--fps"),
    ("--fps nan", lambda m, tmp: m.sim, ["--fps", "nan"], "--fps"),
    ("--fps inf", lambda m, tmp: m.sim, ["--fps", "inf"], "--fps"),
]

# (id, --out as a function of tmp, what the line must name), on the simulate folder.
ANIMATE_OUT = [
    ("unknown extension", lambda tmp: tmp / "w.avi", ["--out", "w.avi", ".gif or .mp4"]),
    ("no extension", lambda tmp: tmp / "wound", ["--out", ".gif or .mp4"]),
    ("an existing folder", lambda tmp: _mkdir(tmp / "w.gif"), ["--out", "is a folder"]),
    ("under a file", lambda tmp: _file(tmp / "f") / "w.gif", ["--out", "is a file"]),
    ("an unwritable place", lambda tmp: Path("/sys/w.gif"), ["--out", "cannot write"]),
]


def _mkdir(p: Path) -> Path:
    p.mkdir()
    return p


def _file(p: Path) -> Path:
    p.write_text("x")
    return p


@pytest.mark.parametrize("source, extra, expect", [pytest.param(*c[1:], id=c[0]) for c in ANIMATE])
def test_animate_refuses(source, extra, expect, made, tmp_path, capsys):
    src = source(made, tmp_path)
    argv = ["animate", src, *extra]
    if "--out" not in extra:
        argv += ["--out", tmp_path / "w.gif"]
    _check(argv, expect, capsys, tmp_path, made.sim, made.sweep)
    assert not (tmp_path / "w.gif").exists()


@pytest.mark.parametrize("out, expect", [pytest.param(*c[1:], id=c[0]) for c in ANIMATE_OUT])
def test_animate_refuses_the_output(out, expect, made, tmp_path, capsys):
    target = out(tmp_path)
    if str(target).startswith("/sys") and os.access("/sys", os.W_OK) and _writable("/sys"):
        pytest.skip("/sys is writable here")
    _check(["animate", made.sim, "--out", target], expect, capsys, tmp_path, made.sim)


def _writable(folder) -> bool:
    import tempfile

    try:
        with tempfile.TemporaryFile(dir=folder):
            return True
    except OSError:
        return False


def test_animate_needs_an_output(made, capsys):
    _check(["animate", made.sim], "--out", capsys, made.sim)


# ----------------------------------------------------------------------------------------------
# vmjax reproduce --out DIR [--resume] [--quick | --full]
# ----------------------------------------------------------------------------------------------


def _marker(tmp, mode="quick", studies=None, sweeps=()):
    """A folder marked as a reproduce run of `mode` (optionally with finished sweeps)."""
    from vmjax.reproduce import STUDIES
    from vmjax.reproduce._folder import record, write_marker

    d = tmp / f"rep-{mode}"
    rec = record(mode, STUDIES if studies is None else studies)
    write_marker(d, rec)
    for name in sweeps:
        (d / "sweeps" / name).mkdir(parents=True)
        (d / "sweeps" / name / "runs.csv").write_text("run\n")
    return d


def _other_studies(tmp):
    d = _marker(tmp)
    _edit_json(d / "reproduce.json", lambda r: dict(r, studies={"hex-nw1": {}}))
    return d


def _unrelated(tmp):
    d = tmp / "mine"
    d.mkdir()
    (d / "notes.txt").write_text("keep me")
    return d


def _damaged_marker(tmp):
    d = _marker(tmp)
    (d / "reproduce.json").write_text("{")
    return d


# (id, --out as a function of (made, tmp), extra argv, what the line must name)
REPRODUCE = [
    ("unrelated folder", lambda m, tmp: _unrelated(tmp), [], ["--out", "mine", "notes.txt"]),
    ("a simulate result", lambda m, tmp: _copy(m.sim, tmp), [], ["--out", "simulate result"]),
    ("a sweep", lambda m, tmp: _copy(m.sweep, tmp), [], ["--out", "vmjax sweep"]),
    ("a file", lambda m, tmp: _file(tmp / "f"), [], ["--out", "is a file"]),
    ("under a file", lambda m, tmp: _file(tmp / "f") / "r", [], ["--out", "is a file"]),
    ("an unwritable place", lambda m, tmp: Path("/sys/r"), [], ["--out", "cannot write"]),
    ("a damaged marker", lambda m, tmp: _damaged_marker(tmp), [], ["--out", "reproduce.json"]),
    ("another mode", lambda m, tmp: _marker(tmp, "quick"), ["--full"], ["--out", "'quick'"]),
    (
        "its sweeps, no --resume",
        lambda m, tmp: _marker(tmp, sweeps=["hex-nw1"]),
        [],
        ["--out", "hex-nw1", "--resume"],
    ),  # fmt: skip
    (
        "--resume a new folder",
        lambda m, tmp: tmp / "new",
        ["--resume"],
        ["--resume", "does not exist"],
    ),  # fmt: skip
    (
        "--resume an empty folder",
        lambda m, tmp: _empty(m, tmp),
        ["--resume"],
        ["--resume", "is empty"],
    ),  # fmt: skip
    (
        "--resume an unrelated folder",
        lambda m, tmp: _unrelated(tmp),
        ["--resume"],
        ["--resume", "notes.txt"],
    ),  # fmt: skip
    (
        "--resume a simulate result",
        lambda m, tmp: _copy(m.sim, tmp),
        ["--resume"],
        ["--resume", "simulate result"],
    ),  # fmt: skip
    (
        "--resume a sweep",
        lambda m, tmp: _copy(m.sweep, tmp),
        ["--resume"],
        ["--resume", "vmjax sweep"],
    ),  # fmt: skip
    (
        "--resume another mode",
        lambda m, tmp: _marker(tmp, "full"),
        ["--resume"],
        ["--resume", "mode 'full'", "--full --resume"],
    ),  # fmt: skip
    (
        "--resume other studies",
        lambda m, tmp: _other_studies(tmp),
        ["--resume"],
        ["--resume", "other studies"],
    ),  # fmt: skip
    ("--quick with --full", lambda m, tmp: tmp / "new", ["--quick", "--full"], "--full"),
    ("an unknown flag", lambda m, tmp: tmp / "new", ["--fast"], "--fast"),
]


@pytest.mark.parametrize("out, extra, expect", [pytest.param(*c[1:], id=c[0]) for c in REPRODUCE])
def test_reproduce_refuses(out, extra, expect, made, tmp_path, capsys):
    target = out(made, tmp_path)
    if str(target).startswith("/sys") and _writable("/sys"):
        pytest.skip("/sys is writable here")
    _check(["reproduce", "--out", target, *extra], expect, capsys, tmp_path, made.sim)
    assert not (tmp_path / "new").exists()


def test_reproduce_needs_an_output(capsys):
    _check(["reproduce"], "--out", capsys)
