"""`vmjax.sweep`: batched runs equal single `simulate` runs; resume; failures; sharding; errors."""

import csv
import json
import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from helpers import perturbed

import vmjax
from vmjax.sweeps import COLUMNS

T_MAX = 4.0


@pytest.fixture(scope="module")
def hex_tissue():
    # Perturbed: round-off grows from the perfectly symmetric network (`docs/simulate.md`).
    return vmjax.make_wound(perturbed(vmjax.hexagonal_tissue(9, 9), 0.01, seed=3), 1)


@pytest.fixture(scope="module")
def voronoi_tissues():
    return [
        vmjax.NamedTissue(f"voronoi-{s}", vmjax.make_wound(vmjax.voronoi_tissue(64, s), 1), s)
        for s in (1, 2)
    ]


GRID = dict(p0=[3.5, 3.7], lambda_w=[0.05, 0.3, 0.6])


def _check_against_simulate(result, tissues_by_name, **kw):
    assert len(result) > 0
    for row in result.rows():
        tissue = tissues_by_name[row["tissue"]]
        params = vmjax.Params(row["gamma"], row["p0"], row["lambda_w"])
        ref = vmjax.simulate(tissue, params, T_MAX, t1=row["t1"], solver="euler", dt=0.01, **kw)
        assert row["outcome"] == ref.outcome, row
        assert row["n_t1"] == int(ref.n_t1[-1]), row
        if ref.closure_time is None:
            assert np.isnan(row["closure_time"])
        else:
            assert row["closure_time"] == pytest.approx(ref.closure_time, rel=1e-6)
        assert row["t_final"] == pytest.approx(ref.t_final, rel=1e-6)
        assert row["status"] == ref.status, row
        final = ref.final
        if ref.outcome == "failed":  # a failed row has no final measures
            assert np.isnan(row["area_final"]) and np.isnan(row["perimeter_final"])
            continue
        assert row["area_final"] == pytest.approx(final.wound_area(), rel=1e-6, abs=1e-9)
        assert row["perimeter_final"] == pytest.approx(final.wound_perimeter(), rel=1e-6, abs=1e-9)
        # The trace is simulate's record on the shared grid.
        i = int(np.flatnonzero(result.table["run"] == row["run"])[0])
        on_grid = np.isin(np.round(ref.t, 9), np.round(result.t, 9))
        got = result.area[i][np.isin(np.round(result.t, 9), np.round(ref.t[on_grid], 9))]
        np.testing.assert_allclose(got, ref.wound_area[on_grid], rtol=1e-6, atol=1e-9)


@pytest.mark.slow
def test_vmap_equals_loop_hex(hex_tissue):
    """A sweep's rows equal single runs (same solver and step), with members finishing at
    different times and slots refilled (fewer slots than runs)."""
    res = vmjax.sweep(hex_tissue, dict(GRID, t1=[True, False]), T_MAX, slots=4)
    assert len(res) == 12
    assert set(res.table["outcome"]) >= {"closed", "open"}
    assert list(res.table["run"]) == list(range(12))
    _check_against_simulate(res, {"tissue-0": hex_tissue})


@pytest.mark.slow
def test_vmap_equals_loop_voronoi_with_t1s(voronoi_tissues):
    """Different networks (padded to a common capacity) with T1s: each member's own topology."""
    grid = dict(p0=[3.7, 3.8], lambda_w=[0.1, 0.3])
    # Some of these runs fold a cell: they go on (the same status in sweep and simulate).
    kw = dict(invalid_tissue="continue")
    res = vmjax.sweep(voronoi_tissues, grid, T_MAX, slots=3, steps_per_round=16, **kw)
    assert res.table["n_t1"].sum() > 0
    assert set(res.table["tissue"]) == {"voronoi-1", "voronoi-2"}
    assert list(res.table["seed"][:4]) == [1] * 4
    _check_against_simulate(res, {n.name: n.tissue for n in voronoi_tissues}, **kw)
    # And the default fails them, in both.
    res = vmjax.sweep(voronoi_tissues, grid, T_MAX, slots=3, steps_per_round=16)
    _check_against_simulate(res, {n.name: n.tissue for n in voronoi_tissues})


@pytest.mark.slow
def test_adaptive_solver_equals_loop(hex_tissue):
    """With an adaptive solver each member keeps its own step size; with rounds longer than a
    run there are no extra restarts, and rows equal `simulate` with the same solver."""
    res = vmjax.sweep(hex_tissue, GRID, T_MAX, solver="bosh3", steps_per_round=4096, slots=3)
    for row in res.rows():
        params = vmjax.Params(row["gamma"], row["p0"], row["lambda_w"])
        ref = vmjax.simulate(hex_tissue, params, T_MAX, solver="bosh3")
        assert row["outcome"] == ref.outcome
        if ref.closure_time is not None:
            assert row["closure_time"] == pytest.approx(ref.closure_time, rel=1e-6)
        assert row["n_steps"] == ref.n_steps


def test_networks_of_different_sizes():
    """Members padded to a common capacity (different vertex, edge and cell counts: the wound
    and dummy faces are renumbered) give the runs of their own networks."""
    nets = {
        "a": vmjax.make_wound(perturbed(vmjax.hexagonal_tissue(9, 9), 0.01, seed=1), 1),
        "b": vmjax.make_wound(perturbed(vmjax.hexagonal_tissue(7, 8), 0.01, seed=2), 1),
    }
    res = vmjax.sweep(nets, dict(p0=[3.6], lambda_w=[0.1, 0.5]), T_MAX, slots=4)
    assert list(res.table["tissue"]) == ["a", "a", "b", "b"]
    _check_against_simulate(res, nets)


def test_step_limit_boundary(hex_tissue):
    """A run that ends in exactly `max_steps` steps is not a failure."""
    first = vmjax.sweep(hex_tissue, dict(p0=[3.7], lambda_w=[1.5]), T_MAX)
    n = int(first.table["n_steps"][0])
    res = vmjax.sweep(hex_tissue, dict(p0=[3.7], lambda_w=[1.5]), T_MAX, max_steps=n)
    assert res.table["outcome"][0] == "closed" and res.table["status"][0] == "ok"


def test_process_shares_and_layout(hex_tissue, tmp_path):
    """`process=(i, P)` runs every P-th run into out/process-i; load_sweep merges the parts and
    checks the layout; resuming with another process count is refused."""
    out = tmp_path / "mp"
    parts = [vmjax.sweep(hex_tissue, GRID, T_MAX, out=out, process=(i, 2)) for i in range(2)]
    assert list(parts[0].table["run"]) == [0, 2, 4] and list(parts[1].table["run"]) == [1, 3, 5]
    merged = vmjax.load_sweep(out)
    ref = vmjax.sweep(hex_tissue, GRID, T_MAX)
    assert list(merged.table["outcome"]) == list(ref.table["outcome"])
    with pytest.raises(ValueError, match="same number of processes"):
        vmjax.sweep(hex_tissue, GRID, T_MAX, out=out, resume=True)
    with pytest.raises(ValueError, match="different sweep"):
        vmjax.sweep(hex_tissue, GRID, T_MAX, out=out, resume=True, process=(0, 3))
    import shutil

    shutil.rmtree(out / "process-1")
    with pytest.raises(ValueError, match="expected process-0 .. process-1"):
        vmjax.load_sweep(out)


def test_float32_sweep(hex_tissue):
    """float32 members give float64's outcomes (regression: an opening event recognised only to
    float64 precision made a float32 member stall until the step limit)."""
    grid = dict(p0=[3.5, 3.7], lambda_w=[0.1, 0.6])
    a = vmjax.sweep(hex_tissue, grid, T_MAX, dtype="float32")
    b = vmjax.sweep(hex_tissue, grid, T_MAX)
    assert list(a.table["outcome"]) == list(b.table["outcome"])
    assert list(a.table["status"]) == ["ok"] * 4
    np.testing.assert_allclose(
        a.table["closure_time"], b.table["closure_time"], rtol=1e-3, equal_nan=True
    )
    np.testing.assert_allclose(a.table["t_final"], b.table["t_final"], rtol=1e-3)


def test_table_columns_and_values(hex_tissue, tmp_path):
    res = vmjax.sweep(hex_tissue, GRID, T_MAX, out=tmp_path / "s")
    for c in (
        "gamma",
        "p0",
        "lambda_w",
        "tissue",
        "seed",
        "wound_cells",
        "t1",
        "outcome",
        "closure_time",
        "perimeter_0",
        "perimeter_final",
        "area_0",
        "area_final",
        "n_t1",
        "status",
    ):
        assert c in res.table
    assert np.all(res.table["wound_cells"] == 1)
    assert np.all(res.table["seed"] == -1)
    np.testing.assert_allclose(res.table["area_0"], hex_tissue.wound_area())
    np.testing.assert_allclose(res.table["perimeter_0"], hex_tissue.wound_perimeter())
    closed = res.table["outcome"] == "closed"
    assert closed.any() and np.all(np.isfinite(res.table["closure_time"][closed]))
    assert np.all(np.isnan(res.table["closure_time"][~closed]))
    # Files: runs.csv with an empty closure_time for open runs, traces.npz, sweep.json.
    with open(tmp_path / "s" / "runs.csv") as f:
        rows = list(csv.DictReader(f))
    # The contract's columns, then the step each fixed-step run used (the accuracy watch).
    assert len(rows) == 6 and tuple(rows[0]) == COLUMNS + ("dt",)
    assert all(float(r["dt"]) == 0.01 for r in rows)
    assert all((r["closure_time"] == "") == (r["outcome"] != "closed") for r in rows)
    z = np.load(tmp_path / "s" / "traces.npz")
    assert z["area"].shape == (6, len(res.t)) and np.allclose(z["t"], res.t)
    meta = json.loads((tmp_path / "s" / "sweep.json").read_text())
    assert meta["status"] == "complete" and meta["versions"]["vmjax"] == vmjax.__version__
    assert meta["config"]["grid"]["p0"] == [3.5, 3.7]
    back = vmjax.load_sweep(tmp_path / "s")
    for c in COLUMNS:
        a, b = back.table[c], res.table[c]
        if a.dtype.kind == "f":
            np.testing.assert_allclose(a, b, rtol=1e-15, equal_nan=True)
        else:
            assert list(a) == list(b), c
    np.testing.assert_allclose(back.perimeter, res.perimeter, equal_nan=True)


class _Killed(Exception):
    """Stands for the kill of a process in the middle of a sweep."""


def _kill_after(monkeypatch, n_runs):
    """Make a sweep stop, as a kill would, once `n_runs` runs are on disk: the files stay as
    they are mid-sweep (no `traces.npz`, `sweep.json` still "running")."""
    from vmjax.sweeps._files import SweepWriter

    append, written = SweepWriter.append, [0]

    def killed_append(self, runs, rows, traces):
        if written[0] >= n_runs:
            raise _Killed
        append(self, runs, rows, traces)
        written[0] += len(runs)

    monkeypatch.setattr(SweepWriter, "append", killed_append)


def _interrupted_sweep(monkeypatch, tissue, out, n_runs):
    with monkeypatch.context() as m:
        _kill_after(m, n_runs)
        with pytest.raises(_Killed):
            vmjax.sweep(tissue, GRID, T_MAX, slots=2, out=out, flush_every=0.0)
    return vmjax.load_sweep(out)


def test_resume_after_interruption(hex_tissue, tmp_path, monkeypatch):
    """A sweep killed part-way and resumed gives the uninterrupted table, without duplicates."""
    full = vmjax.sweep(hex_tissue, GRID, T_MAX, slots=2, out=tmp_path / "full")
    out = tmp_path / "cut"
    part = _interrupted_sweep(monkeypatch, hex_tissue, out, 3)
    assert 3 <= len(part) < 6
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["status"] == "running"
    assert not (out / "traces.npz").exists() and list((out / "traces.parts").glob("part-*"))
    # A kill in the middle of a write leaves a torn last line.
    with open(out / "runs.csv", "a") as f:
        f.write("5,1.429,3.7,0.6,tissue-0,-1,1,tr")
    with pytest.raises(ValueError, match="already holds a sweep"):
        vmjax.sweep(hex_tissue, GRID, T_MAX, out=out)
    with pytest.raises(ValueError, match="different sweep"):
        vmjax.sweep(hex_tissue, GRID, T_MAX + 1, out=out, resume=True)
    done = set(part.table["run"])
    res = vmjax.sweep(hex_tissue, GRID, T_MAX, slots=2, out=out, resume=True)
    with open(out / "runs.csv") as f:
        runs = [int(r["run"]) for r in csv.DictReader(f)]
    assert sorted(runs) == list(range(6))  # each run once
    for c in COLUMNS:
        a, b = res.table[c], full.table[c]
        if c == "n_steps":
            continue
        if a.dtype.kind == "f":
            np.testing.assert_allclose(a, b, rtol=1e-12, equal_nan=True, err_msg=c)
        else:
            assert list(a) == list(b), c
    np.testing.assert_allclose(res.area, full.area, rtol=1e-12, equal_nan=True)
    assert done <= set(res.table["run"])
    # A complete sweep resumed reruns nothing, and its files are left as they were.
    before = (out / "runs.csv").read_bytes()

    def no_rerun(*a, **k):
        raise AssertionError("a complete sweep was run again")

    from vmjax.sweeps import _sweep

    monkeypatch.setattr(_sweep._Runner, "run", no_rerun)
    again = vmjax.sweep(hex_tissue, GRID, T_MAX, out=out, resume=True)
    assert list(again.table["run"]) == list(range(6))
    # (resume rewrites runs.csv clean, sorted by run: the same rows)
    assert sorted((out / "runs.csv").read_bytes().splitlines()) == sorted(before.splitlines())


def test_resume_with_another_round_length(hex_tissue, tmp_path, monkeypatch):
    """Fixed-step rows do not depend on `steps_per_round`: a sweep started with one round
    length (the old default, 64) resumes with another and gives the same rows."""
    out = tmp_path / "rounds"
    full = vmjax.sweep(hex_tissue, GRID, T_MAX, slots=2, steps_per_round=64)
    _interrupted_sweep(monkeypatch, hex_tissue, out, 3)
    res = vmjax.sweep(hex_tissue, GRID, T_MAX, slots=2, out=out, resume=True,
                      steps_per_round=17)  # fmt: skip
    assert list(res.table["run"]) == list(range(6))
    np.testing.assert_allclose(res.table["closure_time"], full.table["closure_time"],
                               rtol=1e-12, equal_nan=True)  # fmt: skip


def test_resume_skips_a_torn_trace_part(hex_tissue, tmp_path, monkeypatch):
    """A part file truncated by a kill is ignored: its runs are simply run again."""
    out = tmp_path / "torn"
    _interrupted_sweep(monkeypatch, hex_tissue, out, 4)
    parts = sorted((out / "traces.parts").glob("part-*.npz"))
    assert parts
    parts[-1].write_bytes(parts[-1].read_bytes()[:40])
    res = vmjax.sweep(hex_tissue, GRID, T_MAX, slots=2, out=out, resume=True)
    assert list(res.table["run"]) == list(range(6))
    assert np.all(np.isfinite(res.area[:, 0]))


def test_failing_member_is_recorded(hex_tissue):
    """Explicit Euler at dt = 0.01 is unstable at gamma = 1e4: that member's positions overflow
    (no outcome level can stop it: perimeter measure, opening at 1e300 x) and it fails; the
    other member of the batch completes."""
    res = vmjax.sweep(
        hex_tissue,
        dict(gamma=[1.429, 1e4], p0=[3.7], lambda_w=[0.3]),
        T_MAX,
        measure="perimeter",
        open_ratio=1e300,
        allow_unphysical=True,
    )
    bad = res.table["gamma"] == 1e4
    assert res.table["outcome"][bad][0] == "failed"
    assert res.table["status"][bad][0] != "ok"
    assert np.isnan(res.table["area_final"][bad][0])
    assert res.table["outcome"][~bad][0] == "closed"
    assert res.table["status"][~bad][0] == "ok"


def test_step_limit_is_a_failure(hex_tissue):
    """A run over the step limit fails; a fast one in the same batch does not."""
    res = vmjax.sweep(hex_tissue, dict(p0=[3.7], lambda_w=[0.05, 1.5]), T_MAX, max_steps=200)
    assert list(res.table["outcome"]) == ["failed", "closed"]
    assert "max_steps" in res.table["status"][0]


@pytest.mark.parametrize(
    "grid, match",
    [
        (dict(p0=[]), "empty"),
        (dict(p0=[3.5, float("nan")]), "NaN"),
        (dict(gamma=[-1.0]), "gamma"),
        (dict(p0=[3.5, 3.5]), "repeated"),
        (dict(kappa=[1.0]), "unknown grid keys"),
        (dict(t1=[1]), "t1"),
        ([3.5], "dict"),
    ],
)
def test_bad_grids(hex_tissue, grid, match):
    with pytest.raises(ValueError, match=match):
        vmjax.sweep(hex_tissue, grid, T_MAX)


def test_bad_arguments(hex_tissue):
    with pytest.raises(ValueError, match="no wound"):
        vmjax.sweep(vmjax.hexagonal_tissue(5, 5), GRID)
    with pytest.raises(ValueError, match="t_max"):
        vmjax.sweep(hex_tissue, GRID, -1.0)
    with pytest.raises(ValueError, match="resume"):
        vmjax.sweep(hex_tissue, GRID, resume=True)
    with pytest.raises(ValueError, match="unique"):
        vmjax.sweep([vmjax.NamedTissue("a", hex_tissue)] * 2, GRID)


_SHARDED = textwrap.dedent(
    """
    import json, sys
    import jax
    jax.config.update("jax_num_cpu_devices", 2)
    import vmjax
    sys.path.insert(0, {tests!r})
    from helpers import perturbed
    assert len(jax.local_devices()) == 2
    tissue = vmjax.make_wound(perturbed(vmjax.hexagonal_tissue(9, 9), 0.01, seed=3), 1)
    res = vmjax.sweep(tissue, {grid!r}, {t_max!r}, slots=4)
    print(json.dumps({{k: [v.item() if hasattr(v, "item") else v for v in res.table[k]]
                      for k in ("run", "outcome", "closure_time", "n_t1")}}))
    """
)


def test_sharded_over_two_host_devices(hex_tissue):
    """The batch split over 2 forced host devices (shard_map) gives the same rows."""
    code = _SHARDED.format(
        tests=os.path.dirname(os.path.dirname(os.path.abspath(__file__))), grid=GRID, t_max=T_MAX
    )
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=600
    )
    assert out.returncode == 0, out.stderr[-2000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    ref = vmjax.sweep(hex_tissue, GRID, T_MAX, slots=4)
    assert got["run"] == list(ref.table["run"])
    assert got["outcome"] == list(ref.table["outcome"])
    np.testing.assert_allclose(
        np.array(got["closure_time"], dtype=float),
        ref.table["closure_time"],
        rtol=1e-9,
        equal_nan=True,
    )


_DISTRIBUTED = textwrap.dedent(
    """
    import sys
    import jax
    jax.distributed.initialize(coordinator_address="127.0.0.1:{port}", num_processes=2,
                               process_id=int(sys.argv[1]), initialization_timeout=120)
    import vmjax
    sys.path.insert(0, {tests!r})
    from helpers import perturbed
    tissue = vmjax.make_wound(perturbed(vmjax.hexagonal_tissue(9, 9), 0.01, seed=3), 1)
    vmjax.sweep(tissue, {grid!r}, {t_max!r}, out={out!r})
    jax.distributed.shutdown()
    """
)


@pytest.mark.slow
def test_jax_distributed_two_local_processes(hex_tissue, tmp_path):
    """Two processes on the loopback address each run their share; `load_sweep` merges them."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    code = _DISTRIBUTED.format(
        port=port,
        tests=os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
        grid=GRID,
        t_max=T_MAX,
        out=str(tmp_path / "d"),
    )
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", code, str(i)],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i in range(2)
    ]
    for p in procs:
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-2000:]
    assert sorted(os.listdir(tmp_path / "d")) == ["process-0", "process-1"]
    merged = vmjax.load_sweep(tmp_path / "d")
    ref = vmjax.sweep(hex_tissue, GRID, T_MAX)
    assert list(merged.table["run"]) == list(ref.table["run"])
    assert list(merged.table["outcome"]) == list(ref.table["outcome"])
    np.testing.assert_allclose(
        merged.table["closure_time"], ref.table["closure_time"], rtol=1e-9, equal_nan=True
    )


@pytest.mark.slow
def test_float32_outcomes_on_the_fig4a_grid():
    """float32 (as on a GPU) gives float64's outcome in every run of the paper's Fig. 4a grid
    (496 runs) and its closure times to 1e-3."""
    from vmjax.cli._sweep import parse_values

    tissue = vmjax.make_wound(vmjax.hexagonal_tissue(15, 15), 1)
    grid = dict(
        gamma=[1.429],
        p0=parse_values("p0", "2.90:3.80:0.03"),
        lambda_w=parse_values("lambda_w", "0:1.5:0.1"),
    )
    a = vmjax.sweep(tissue, grid, 10.0, dtype="float32")
    b = vmjax.sweep(tissue, grid, 10.0)
    assert list(a.table["outcome"]) == list(b.table["outcome"])
    assert set(a.table["status"]) == {"ok"}
    np.testing.assert_allclose(
        a.table["closure_time"], b.table["closure_time"], rtol=1e-3, equal_nan=True
    )
