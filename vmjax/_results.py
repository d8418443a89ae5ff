"""The one vocabulary of run outcomes and failures, shared by `simulate`, `sweep` and `replay`.

`RESULTS` extends `diffrax.RESULTS` (an equinox `Enumeration`: the solver's own codes, such as
`max_steps_reached`, keep their meaning) with what can go wrong in a vertex-model run outside the
solver. Jitted code returns these items (`RESULTS.promote`, `RESULTS.where`); the host turns one
into its message with `RESULTS[item]` (public equinox API) and adds the details (which time,
which edge) in `failure_status`. A run's `status` is `"ok"` or such a message.

`Outcome` is the one enumeration of a run's outcome (a `str` enumeration: its members compare
equal to, and are written to files as, `"closed"`, `"partial"`, `"open"`, `"failed"`, `"none"`).
"""

from __future__ import annotations

import enum

import diffrax

__all__ = ["RESULTS", "SimulationError", "failure_status", "OK", "Outcome", "OUTCOMES"]

#: The status of a run that did not fail.
OK = "ok"


class Outcome(enum.StrEnum):
    """The outcome of a run (`docs/model.md` section 4).

    - `closed`: the wound measure fell below `closure_ratio` times its initial value (or the
      wound collapsed);
    - `open`: it rose above `open_ratio` times its initial value (once a tension profile has
      settled), or ended above its initial value at `t_max`;
    - `partial`: neither (near the threshold: "long-time closures");
    - `failed`: the run could not be completed (its `status` says why);
    - `none`: a tissue without a wound (nothing to heal).
    """

    closed = "closed"
    partial = "partial"
    open = "open"
    failed = "failed"
    none = "none"


#: Every outcome, in the enumeration's order.
OUTCOMES: tuple[Outcome, ...] = tuple(Outcome)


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
    coarse_step = (
        "The Euler step was too coarse for the dynamics even after refinement (a step's local "
        "error estimate exceeded l_min): the result may be wrong; use a smaller dt or an "
        "adaptive solver."
    )


def failure_status(result, detail: str | None = None) -> str:
    """The `status` text of a failed run: the message of `result` (a concrete `RESULTS` or
    `diffrax.RESULTS` item), then `detail` if given."""
    if not isinstance(result, RESULTS):
        result = RESULTS.promote(result)
    message = RESULTS[result]
    return f"{message} {detail}" if detail else message
