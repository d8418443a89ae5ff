"""The outcome rules of a run (`docs/model.md` sections 3-4), shared by `simulate` and `sweep`.

After each segment the host acts on the condition that stopped it (`after_segment`): closure,
opening, or the T1s and collapse due. At the end, `final_outcome` classifies the run: *closed*,
*open*, *partial* or, for a tissue without a wound, *none* (there is nothing to heal).

With a wound tension that builds up in time (`vmjax.Ramp`, ...), the open stop is armed only
once the tension has settled (`t_settled`): a wound that recoils open while its cable is still
assembling is not "open". The arming is part of the segment's event (`open_from` is passed to
it: `vmjax.dynamics.internal.open_margin`), so no segment ends at `t_settled`; a wound already
above the level then has opened at `t_settled` itself.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .._results import OK, RESULTS, Outcome, failure_status
from ..topology import TopologyError
from ..topology.internal import remodel


@dataclass
class OutcomeState:
    """Mutable outcome bookkeeping of one run, shared by `simulate` and `sweep`.

    Event levels are latched to +-inf once crossed, so that with `stop_on_outcome=False` the
    run goes on and the closure time stays the first crossing. `result` is the run's
    `vmjax.RESULTS` item (`successful` unless something went wrong) and `detail` what to add to
    its message; `status` is the text of both (`"ok"` when successful). A failure can be
    noted without failing the run (`note`: a fold under `invalid_tissue="continue"`).

    `open_from` is when the open stop is armed (a tension profile's `t_settled`; `-inf` for a
    constant tension): the segments' event watches the opening level only from then on.
    """

    close_level: float
    open_level: float
    watch: bool = True
    closure_time: float | None = None
    opened: bool = False
    outcome: Outcome | None = None
    result: object = field(default_factory=lambda: RESULTS.successful)
    detail: str | None = None
    open_from: float = -np.inf

    # Whether `result` is successful, kept with it (comparing `RESULTS` items runs JAX
    # operations: ~0.5 ms on the host, and the sweeps ask after every member's round).
    ok: bool = True

    @property
    def status(self) -> str:
        """`"ok"`, or the message of `result` with its details."""
        return OK if self.ok else failure_status(self.result, self.detail)

    def fail(self, result, detail: str | None = None) -> None:
        """Mark the run failed with the message of `result` (a `vmjax.RESULTS` item)."""
        self.outcome = Outcome.failed
        self.result, self.detail = _item(result), detail
        self.ok = bool(self.result == RESULTS.successful)

    def note(self, result, detail: str | None = None) -> None:
        """Record a failure the run goes on through (the first one noted is kept)."""
        if self.ok:
            self.result, self.detail = _item(result), detail
            self.ok = bool(self.result == RESULTS.successful)


def _item(result):
    """`result` as a `vmjax.RESULTS` item (a diffrax one promoted)."""
    return result if isinstance(result, RESULTS) else RESULTS.promote(result)


def after_segment(
    st: OutcomeState, net, x, mask, t_end, l_min, l_new, events, ops, k_measure, stop_on_outcome
) -> None:
    """Act on the condition that stopped a segment: closure, opening, or T1s / collapse.

    `mask` is the segment's `(t1, closed, opened)`. Topology changes are applied to `net` and
    `x` in place and appended to `ops` and `events`.
    """
    if mask[1]:
        st.closure_time = t_end if st.closure_time is None else st.closure_time
        st.close_level = -np.inf
        if stop_on_outcome:
            st.outcome = Outcome.closed
    elif mask[2]:
        st.opened, st.open_level = True, np.inf
        if stop_on_outcome:
            st.outcome = Outcome.open
    elif mask[0]:
        try:
            remodel(net, x, l_min, l_new, t_end, events, ops)
        except TopologyError as e:
            st.fail(RESULTS.topology_error, f"(at t = {t_end:.6g}: {e})")
        if ops and ops[-1][0] == "collapse":
            st.closure_time = t_end if st.closure_time is None else st.closure_time
            st.outcome = Outcome.closed
        elif st.watch and st.outcome is None and st.closure_time is None:
            # A T1's jump can carry the wound across the closure threshold by itself.
            if net.wound_measures(x)[k_measure] < st.close_level:
                st.closure_time, st.close_level = t_end, -np.inf
                if stop_on_outcome:
                    st.outcome = Outcome.closed


def check_folds(st: OutcomeState, net, x, t: float, mode: str) -> bool:
    """The fold watch after a segment (`Network.fold_check`): a face that folded makes the run
    fail (`mode="fail"`) or, with `mode="continue"`, leaves its status not ok while the run goes
    on. **Returns:** whether the star points changed (the padded arrays must be rebuilt)."""
    problems, changed = net.fold_check(x)
    if problems:
        f, problem = problems[0]
        more = f" and {len(problems) - 1} more" if len(problems) > 1 else ""
        detail = f"({net.face_name(f)}{more} {problem} at t = {t:.6g})"
        if mode == "fail":
            st.fail(RESULTS.invalid_tissue, detail)
        else:
            st.note(RESULTS.invalid_tissue, detail)
    return changed


def final_outcome(st: OutcomeState, ratio: float, t: float, closure_ratio: float):
    """The outcome and closure time at the end of a run, from the last measure / initial."""
    outcome, closure_time = st.outcome, st.closure_time
    if outcome is None:
        if not st.watch:
            outcome = Outcome.none
        elif closure_time is not None:
            outcome = Outcome.closed
        elif st.opened:
            outcome = Outcome.open
        elif ratio < closure_ratio:
            outcome, closure_time = Outcome.closed, closure_time or t
        elif ratio > 1.0:
            outcome = Outcome.open
        else:
            outcome = Outcome.partial
    return outcome, closure_time
