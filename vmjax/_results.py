"""The one vocabulary of run failures, shared by `simulate`, `sweep` and `replay`.

`RESULTS` extends `diffrax.RESULTS` (an equinox `Enumeration`: the solver's own codes, such as
`max_steps_reached`, keep their meaning) with what can go wrong in a vertex-model run outside the
solver. Jitted code returns these items (`RESULTS.promote`, `RESULTS.where`); the host turns one
into its message with `RESULTS[item]` (public equinox API) and adds the details (which time,
which edge) in `failure_status`. A run's `status` is `"ok"` or such a message.
"""

from __future__ import annotations

import diffrax

__all__ = ["RESULTS", "SimulationError", "failure_status", "OK"]

#: The status of a run that did not fail.
OK = "ok"


class SimulationError(RuntimeError):
    """A run that had to succeed for the work to go on did not (e.g. the relaxation before
    wounding); its message says why. A failed run inside `simulate` or `sweep` does not raise:
    its outcome is "failed" and its `status` says why."""


class RESULTS(diffrax.RESULTS):  # pyright: ignore[reportGeneralTypeIssues]
    diverged = (
        "NaN or infinite vertex positions: the integration diverged (a step too large for the "
        "stiffness, or a parameter far outside its range)."
    )
    topology_error = "A topology change (a T1 or the wound's collapse) could not be carried out."
    stalled = "No progress: an event stopped the solver but none of its conditions was met."
    step_limit = "The run reached its step limit (`max_steps`)."
    segment_limit = "The run reached its limit on topology changes (`max_segments`)."
    invalid_tissue = (
        "The tissue became invalid: a cell folded over itself (or lost its star shape, the onset "
        "of a fold) or turned clockwise; areas and energies are meaningless from then on."
    )
    stiff = "The dynamics is too stiff for the solver from the start."


def failure_status(result, detail: str | None = None) -> str:
    """The `status` text of a failed run: the message of `result` (a concrete `RESULTS` or
    `diffrax.RESULTS` item), then `detail` if given."""
    if not isinstance(result, RESULTS):
        result = RESULTS.promote(result)
    message = RESULTS[result]
    return f"{message} {detail}" if detail else message
