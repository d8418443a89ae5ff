"""The outcome rules of a run (`docs/model.md` sections 3-4), shared by `simulate` and `sweep`.

After each segment the host acts on the condition that stopped it (`after_segment`): closure,
opening, or the T1s and collapse due. At the end, `final_outcome` classifies the run: *closed*,
*open*, *partial* or, for a tissue without a wound, *none* (there is nothing to heal).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._results import OK, RESULTS, failure_status
from ..topology import TopologyError, remodel

__all__ = ["OutcomeState", "after_segment", "check_folds", "final_outcome", "OUTCOMES"]

#: The outcomes of a run: `"failed"` when it could not be completed, `"none"` without a wound.
OUTCOMES = ("closed", "partial", "open", "failed", "none")


@dataclass
class OutcomeState:
    """Mutable outcome bookkeeping of one run, shared by `simulate` and `sweep`.

    Event levels are latched to +-inf once crossed, so that with `stop_on_outcome=False` the
    run goes on and the closure time stays the first crossing.
    """

    close_level: float
    open_level: float
    watch: bool = True
    closure_time: float | None = None
    opened: bool = False
    outcome: str | None = None
    status: str = OK

    def fail(self, result, detail: str | None = None) -> None:
        """Mark the run failed with the message of `result` (a `vmjax.RESULTS` item)."""
        self.outcome = "failed"
        self.status = failure_status(result, detail)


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
            st.outcome = "closed"
    elif mask[2]:
        st.opened, st.open_level = True, np.inf
        if stop_on_outcome:
            st.outcome = "open"
    elif mask[0]:
        try:
            remodel(net, x, l_min, l_new, t_end, events, ops)
        except TopologyError as e:
            st.fail(RESULTS.topology_error, f"(at t = {t_end:.6g}: {e})")
        if ops and ops[-1][0] == "collapse":
            st.closure_time = t_end if st.closure_time is None else st.closure_time
            st.outcome = "closed"
        elif st.watch and st.outcome is None and st.closure_time is None:
            # A T1's jump can carry the wound across the closure threshold by itself.
            if net.wound_measures(x)[k_measure] < st.close_level:
                st.closure_time, st.close_level = t_end, -np.inf
                if stop_on_outcome:
                    st.outcome = "closed"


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
        elif st.status == OK:
            st.status = failure_status(RESULTS.invalid_tissue, detail)
    return changed


def final_outcome(st: OutcomeState, ratio: float, t: float, closure_ratio: float):
    """The outcome and closure time at the end of a run, from the last measure / initial."""
    outcome, closure_time = st.outcome, st.closure_time
    if outcome is None:
        if not st.watch:
            outcome = "none"
        elif closure_time is not None:
            outcome = "closed"
        elif st.opened:
            outcome = "open"
        elif ratio < closure_ratio:
            outcome, closure_time = "closed", closure_time or t
        elif ratio > 1.0:
            outcome = "open"
        else:
            outcome = "partial"
    return outcome, closure_time
