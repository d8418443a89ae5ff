"""`vmjax reproduce`: the re-readings of a sweep, the report's reasoning, and a small run end to
end (every file written, resume, the CLI's refusal to overwrite)."""

import dataclasses
import json

import numpy as np
import pytest

import vmjax
from vmjax.cli import main
from vmjax.reproduce import PAPER, Study, reproduce
from vmjax.reproduce._analysis import as_paper, n_invalid, reclassify
from vmjax.reproduce._report import b_at_long_times, explain_line


def _table():
    return dict(
        outcome=np.array(["closed", "closed", "partial", "open", "failed"]),
        closure_time=np.array([3.0, 9.0, np.nan, np.nan, np.nan]),
        status=np.array(["ok", "ok", "cell 3 folded at t = 2", "ok", "step limit"]),
    )


def test_reclassify_by_end_time():
    tab = reclassify(_table(), np.linspace(0, 10, 11), np.ones((5, 11)), t_max=5.0)
    assert list(tab["outcome"]) == ["closed", "partial", "partial", "open", "failed"]
    assert tab["closure_time"][0] == 3.0 and np.isnan(tab["closure_time"][1])


def test_reclassify_by_closure_ratio():
    t = np.linspace(0, 10, 11)
    area = np.ones((5, 11))
    area[2, 4:] = 0.05  # the partial run falls below 1/16 of its start at t = 4
    area[1, :] = np.linspace(1.0, 0.5, 11)  # closed (at 1/64) between saved times
    tab = reclassify(_table(), t, area, ratio=1.0 / 16.0)
    assert list(tab["outcome"]) == ["closed", "closed", "closed", "open", "failed"]
    assert tab["closure_time"][2] == 4.0
    assert tab["closure_time"][1] == 9.0  # never seen below 1/16: its own closure bounds it


def test_runs_through_folds_count_by_outcome():
    tab = _table()
    assert n_invalid(tab) == 1
    status = as_paper(tab)["status"]
    assert list(status) == ["ok", "ok", "ok", "ok", "step limit"]


def _study_summary(b_on, b_err, **variants):
    return dict(
        paper=dict(PAPER["hex-nw1"]),
        t1_on=dict(A=1.43, A_stderr=0.04, B=b_on, B_stderr=b_err),
        t1_off=dict(A=1.43, A_stderr=0.04, B=b_on, B_stderr=b_err),
        mean_field=dict(A=1.429, B=3.722),
        variants={k: dict(B=v) for k, v in variants.items()},
        n_runs=100,
        n_invalid=0,
        t_max=10.0,
        n_runs_with_t1=3,
    )


def test_report_says_when_the_model_does_not_give_the_printed_line():
    st = _study_summary(3.80, 0.02, t_max_5=3.85, t_max_8=3.81, closed_at_1_16=3.79)
    text = explain_line("hex-nw1", st)
    assert "does not give the printed line" in text
    assert "+0.462" in text  # the gap, signed
    # Long runs lower B a little (linear in 1/t_max through 5, 8, 10).
    assert 3.70 < b_at_long_times(st) < 3.80


def test_report_says_when_the_printed_value_agrees():
    text = explain_line("hex-nw1", _study_summary(3.35, 0.01))
    assert "within two standard errors" in text


def test_report_says_when_a_variant_explains_the_gap():
    text = explain_line("hex-nw1", _study_summary(3.60, 0.02, closed_at_1_16=3.40))
    assert "('closed' at 1/16 of the initial area instead of 1/64) goes most of the way" in text


def test_report_says_when_a_variant_overshoots():
    """A variation far past the printed value explains nothing: said as an overshoot."""
    text = explain_line("hex-nw1", _study_summary(3.376, 0.01, closed_at_1_16=3.0))
    assert "overshoot it ('closed' at 1/16" in text and "most of the way" not in text
    text = explain_line("hex-nw1", _study_summary(3.40, 0.01, closed_at_1_16=3.32))
    assert "goes most of the way" in text


TINY = (
    Study(
        "hex-nw1",
        "hexagonal, 49 cells, N_W = 1",
        "hex",
        1,
        1.429,
        p0={"quick": (3.2, 3.8, 0.2)},
        lambda_w={"quick": (0.0, 1.5, 0.5)},
        size=7,
    ),
)


@pytest.mark.slow
def test_reproduce_end_to_end(tmp_path):
    out = tmp_path / "r"
    res = reproduce(out, studies=TINY, progress=False)
    s = json.loads((out / "summary.json").read_text())
    st = s["studies"]["hex-nw1"]
    assert st["n_runs"] == 4 * 4 * 2
    assert st["paper"] == {"equation": "Eq. 14", "A": 1.265, "B": 3.338}
    for key in ("t1_on", "t1_off", "mean_field", "variants", "outcomes"):
        assert key in st
    assert abs(st["mean_field"]["B"] - 3.7224) < 1e-3  # Eq. 10 at the regular hexagon
    for name, rel in s["figures"].items():
        assert (out / rel).stat().st_size > 5_000, name
    assert {"fig1_tissues", "fig2_energy", "fig3_regimes", "fig4_hex-nw1"} <= set(s["figures"])
    report = (out / "REPORT.md").read_text()
    assert "| Eq. 14: hexagonal, 49 cells, N_W = 1 | 1.265 (3.338 − p0) |" in report
    assert (out / "data" / "thresholds_hex-nw1.csv").exists()
    assert res.report == out / "REPORT.md"
    marker = json.loads((out / "reproduce.json").read_text())
    assert marker["mode"] == "quick" and list(marker["studies"]) == ["hex-nw1"]
    # A second call resumes the finished sweep (reads it back) and gives the same lines.
    again = reproduce(out, studies=TINY, progress=False, resume=True)
    assert again.summary["studies"]["hex-nw1"]["t1_on"] == st["t1_on"]
    with pytest.raises(ValueError, match="resume"):
        reproduce(out, studies=TINY, progress=False)


def test_cli_refuses_to_overwrite(tmp_path, capsys):
    """The sweeps of a reproduce run of the same mode are continued with --resume only."""
    from vmjax.reproduce import STUDIES
    from vmjax.reproduce._folder import check_out, write_marker

    write_marker(tmp_path, check_out(tmp_path, "quick", False, STUDIES))
    (tmp_path / "sweeps" / "hex-nw1").mkdir(parents=True)
    (tmp_path / "sweeps" / "hex-nw1" / "runs.csv").write_text("run\n")
    assert main(["reproduce", "--out", str(tmp_path)]) == 2
    assert "--resume" in capsys.readouterr().err


def test_unknown_study_is_refused(tmp_path):
    bad = (Study("mine", "x", "hex", 1, 1.0, p0={"quick": (3.0, 3.2, 0.1)},
                 lambda_w={"quick": (0.0, 1.0, 0.5)}),)  # fmt: skip
    with pytest.raises(vmjax.ArgumentError, match="no printed law"):
        reproduce(tmp_path / "r", studies=bad, progress=False)
    assert not (tmp_path / "r").exists()  # refused before anything is written


def test_the_output_folder_must_be_new_empty_or_its_own(tmp_path):
    """An empty or new folder, or one of a reproduce run of the same mode and studies, is
    fine; anything else is refused before anything is written, naming what it holds."""
    from vmjax.reproduce._folder import check_out, write_marker

    check_out(tmp_path / "new", "quick", False, TINY)
    (tmp_path / "empty").mkdir()
    rec = check_out(tmp_path / "empty", "quick", False, TINY)
    assert rec["mode"] == "quick" and set(rec["studies"]) == {"hex-nw1"}
    write_marker(tmp_path / "empty", rec)
    check_out(tmp_path / "empty", "quick", False, TINY)  # its own, no sweeps yet
    check_out(tmp_path / "empty", "quick", True, TINY)  # ... and it may be continued
    both = (
        dataclasses.replace(
            TINY[0],
            p0={"quick": (3.2, 3.8, 0.2), "full": (3.2, 3.8, 0.1)},
            lambda_w={"quick": (0.0, 1.5, 0.5), "full": (0.0, 1.5, 0.25)},
        ),
    )
    write_marker(tmp_path / "empty", check_out(tmp_path / "empty", "quick", False, both))
    with pytest.raises(vmjax.ArgumentError, match="mode 'quick'"):
        check_out(tmp_path / "empty", "full", False, both)
    write_marker(tmp_path / "empty", rec)
    other = (Study("hex-nw1", "x", "hex", 1, 1.429, p0={"quick": (3.0, 3.4, 0.2)},
                   lambda_w={"quick": (0.0, 1.0, 0.5)}, size=7),)  # fmt: skip
    with pytest.raises(vmjax.ArgumentError, match="other studies"):
        check_out(tmp_path / "empty", "quick", True, other)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    for resume in (False, True):
        with pytest.raises(vmjax.ArgumentError, match="notes.txt") as e:
            reproduce(mine, studies=TINY, progress=False, resume=resume)
        assert e.value.argument == ("resume" if resume else "out")
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]
    with pytest.raises(vmjax.ArgumentError, match="no reproduce run there to continue"):
        reproduce(tmp_path / "new", studies=TINY, progress=False, resume=True)
    assert not (tmp_path / "new").exists()


def test_a_folder_written_before_the_marker_is_recognised(tmp_path):
    """A reproduce folder without reproduce.json (older vmjax) is known by its summary.json or
    its sweeps' provenance: the same mode is its own, another is refused."""
    from vmjax.reproduce._folder import check_out

    (tmp_path / "summary.json").write_text(json.dumps(dict(mode="quick", studies={})))
    check_out(tmp_path, "quick", True, TINY)
    with pytest.raises(vmjax.ArgumentError, match="mode 'quick'"):
        check_out(tmp_path, "full", True, TINY)
    (tmp_path / "summary.json").unlink()
    meta = tmp_path / "sweeps" / "hex-nw1" / "sweep.json"
    meta.parent.mkdir(parents=True)
    meta.write_text(json.dumps(dict(config=dict(provenance=dict(study="hex-nw1", mode="quick")))))
    check_out(tmp_path, "quick", True, TINY)
    with pytest.raises(vmjax.ArgumentError, match="mode 'quick'"):
        check_out(tmp_path, "full", True, TINY)
