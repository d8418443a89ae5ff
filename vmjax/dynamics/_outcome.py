"""The outcome rules of a run (`docs/model.md` sections 3-4), shared by `simulate` and `sweep`.

After each segment the host acts on the condition that stopped it (`after_segment`): closure,
opening, or the T1s and collapse due. At the end, `final_outcome` classifies the run: *closed*,
*open*, *partial* or, for a tissue without a wound, *none* (there is nothing to heal).

With a wound tension that builds up in time (`vmjax.Ramp`, ...), the open stop is armed only
once the tension has settled (`t_settled`): a wound that recoils open while its cable is still
assembling is not "open". A run's segments end at that time, where the opening level is armed
(`OutcomeState.arm_open`); a wound already above it there has opened then.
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
    constant tension); until `arm_open` runs, `open_level` is `+inf` and `armed_level` holds
    the real level.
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
    armed_level: float | None = None

    def __post_init__(self):
        # A profile settled by t = 0 (t_on + 3 t_ramp <= 0) arms the stop from the start: a
        # gate at or before the start would end the first segment before it begins.
        if self.open_from > 0 and self.armed_level is None:
            self.armed_level, self.open_level = self.open_level, np.inf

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

    def gate(self, t_max: float) -> float:
        """The end of the next segment: `t_max`, or the time the open stop is armed."""
        return self.open_from if self.armed_level is not None and self.open_from < t_max else t_max

    def arm_open(self, t: float, measure: float, stop_on_outcome: bool) -> None:
        """Arm the open stop at `t` (>= `open_from`); a wound above its level has opened now."""
        if self.armed_level is None or t < self.open_from:
            return
        self.open_level, self.armed_level = self.armed_level, None
        if self.watch and self.outcome is None and measure > self.open_level:
            self.opened, self.open_level = True, np.inf
            if stop_on_outcome:
                self.outcome = Outcome.open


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
