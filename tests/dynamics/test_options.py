"""One definition of every run option (`vmjax._domains.DOMAINS`, `RUN_OPTIONS`): the signatures
and docstrings of `simulate` and `sweep`, `RunOptions`, the command lines' flags and the docs'
table are made from it; one meaning of `max_steps`; typed outcomes and results; no retrace when
the number of records or snapshots changes."""

import inspect

import equinox as eqx
import numpy as np
import pytest

import vmjax
from vmjax._domains import DOMAINS, RUN_OPTIONS
from vmjax.dynamics import RunOptions, _segment, run_option_defaults

HEX = vmjax.make_wound(vmjax.hexagonal_tissue(5, 5), 1)
P = vmjax.Params(1.429, 3.5, 0.6)


@pytest.mark.parametrize("fn, context", [(vmjax.simulate, "simulate"), (vmjax.sweep, "sweep")])
def test_signatures_and_docs_come_from_the_table(fn, context):
    sig = inspect.signature(fn)
    for name in RUN_OPTIONS:
        assert name in sig.parameters, name
        assert sig.parameters[name].default == DOMAINS[name].default_for(context), name
        assert f"`{name}`" in fn.__doc__, name
    assert "{run_options}" not in fn.__doc__
    assert sig.parameters["solver"].default == ("euler" if context == "sweep" else "bosh3")


def test_unknown_options_are_type_errors():
    with pytest.raises(TypeError, match="rtoll"):
        vmjax.simulate(HEX, P, 1.0, rtoll=1e-6)
    with pytest.raises(TypeError, match="unknown run option"):
        RunOptions.create(foo=1)


def test_run_options_hold_every_option():
    opts = RunOptions.create("sweep", t_max=3.0, dt=0.005)
    defaults = run_option_defaults("sweep")
    for name in RUN_OPTIONS:
        if name not in ("solver", "rtol", "atol", "t_max", "dt"):
            assert getattr(opts, name) == defaults[name], name
    assert opts.t_max == 3.0 and opts.dt == 0.005 and opts.fixed_step
    assert set(opts.config()) >= set(RUN_OPTIONS)
    # None stands for the default (as the command lines pass options that were not given).
    assert RunOptions.create(rtol=None, solver=None).rtol == 1e-5


@pytest.mark.slow
def test_max_steps_counts_the_whole_run():
    """`max_steps` is a run's budget in simulate as in sweep (not a segment's)."""
    t = vmjax.make_wound(vmjax.voronoi_tissue(64, 1), 1)
    full = vmjax.simulate(t, vmjax.Params(1.0, 3.6, 0.6), 5.0, solver="euler")
    assert len(full.schedule) > 2 and full.outcome == "closed"
    # Checked after each segment (a segment's own limit is the same number): a run that has
    # used its budget before its last segment fails, whichever segment it is in.
    cut = vmjax.simulate(
        t, vmjax.Params(1.0, 3.6, 0.6), 5.0, solver="euler", max_steps=full.n_steps // 2
    )
    assert cut.outcome == "failed" and cut.t_final < full.t_final
    limits = (vmjax.RESULTS.step_limit, vmjax.RESULTS.max_steps_reached)
    assert any(bool(cut.result == r) for r in limits), cut.status


def test_typed_outcome_and_result():
    r = vmjax.simulate(HEX, P, 6.0)
    assert isinstance(r.outcome, vmjax.Outcome) and r.outcome == "closed"
    assert bool(r.result == vmjax.RESULTS.successful) and r.status == "ok"
    assert r.summary()["outcome"] == "closed"
    assert tuple(vmjax.Outcome) == ("closed", "partial", "open", "failed", "none")


def test_numbers_of_records_and_snapshots_share_a_compilation():
    def traces():
        return eqx.debug.get_num_traces(_segment.counted_segment)

    vmjax.simulate(HEX, P, 1.0, save_ts=np.linspace(0, 1, 5), snapshot_times=(0.5,))
    before = traces()
    for n_save, snaps in (
        (7, (0.1, 0.3)),
        (11, (0.2, 0.4, 0.6)),
        (16, tuple(np.linspace(0, 1, 9))),
    ):
        r = vmjax.simulate(HEX, P, 1.0, save_ts=np.linspace(0, 1, n_save), snapshot_times=snaps)
        assert len(r.t) >= n_save and len(r.snapshots) == len(snaps)
        assert [s for s, _ in r.snapshots] == pytest.approx(sorted(snaps))
    assert traces() == before, "the number of records or snapshots triggered a new trace"
