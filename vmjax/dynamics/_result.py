"""What a run returns: `SimResult` (outcome, time series, tissues, schedule) and its segments."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import equinox as eqx
import numpy as np

from ..mesh import Tissue
from ..physics import Params


@dataclass(frozen=True)
class ScheduleEntry:
    """One segment of a run: integrate `[t0, t1]` on `topology`, then apply `ops` in order.

    Each op is `("t1", u, v, l_new)` (vertex `u` goes to the side of the face that traversed
    `u -> v`) or `("collapse", keep, r1, r2)`. `wound` is the wound polygon during the segment.
    """

    t0: float
    t1: float
    topology: dict
    wound: tuple
    ops: tuple


class SimResult(eqx.Module):
    """Outcome and time series of one simulation (returned by `simulate`).

    **Fields:**

    - `t`: `(n,)` times of the records, in units of tau_mu (the save grid, then the final time).
    - `wound_area`, `wound_perimeter`: wound area (units of mean A0) and perimeter (units of
      sqrt(mean A0)) at `t`.
    - `wound_sides`: number of sides of the wound at `t` (0 once collapsed).
    - `energy`: total free energy at `t`.
    - `n_t1`: cumulative number of T1s at `t`.
    - `outcome`: a `vmjax.Outcome` (a `str` enumeration): `"closed"`, `"partial"`, `"open"`,
      `"failed"` (the run could not be completed: `status` says why), or `"none"` for a tissue
      without a wound (nothing to heal).
    - `closure_time`: the interpolated closure time (tau_mu), or `None` if the wound never closed.
    - `t_final`: the time the run stopped (closure, opening, t_max or failure).
    - `result`: the `vmjax.RESULTS` item of the run (`RESULTS.successful`, or what went wrong:
      divergence, step limit, topology, an invalid tissue...); `status`: its text for files
      and JSON, `"ok"` or the message with its details (a fold that the run went on through
      with `invalid_tissue="continue"` is a `result` too, with an outcome that is not failed).
    - `initial`, `final`: the `Tissue` at the start and at `t_final`.
    - `snapshots`: tuple of `(time, Tissue)` at the requested snapshot times.
    - `t1_events`: tuple of `(time, kind, vertices)`, kind `"t1"` or `"collapse"`.
    - `schedule`: tuple of `ScheduleEntry`, the segments and topology changes of the run, used by
      `vmjax.replay` to differentiate the run.
    - `params`, `config`: what was simulated (config: a JSON-able dict of the options).
    - `solver`: the `(solver, step-size controller)` pair used (`replay` uses the same).
    - `n_steps`: total number of accepted solver steps.
    """

    t: np.ndarray
    wound_area: np.ndarray
    wound_perimeter: np.ndarray
    wound_sides: np.ndarray
    energy: np.ndarray
    n_t1: np.ndarray
    outcome: str
    closure_time: float | None
    t_final: float
    status: str
    result: Any
    initial: Tissue
    final: Tissue
    snapshots: tuple
    t1_events: tuple
    schedule: tuple
    params: Params
    config: dict
    solver: tuple
    n_steps: int

    def summary(self) -> dict[str, Any]:
        """JSON-able summary: parameters, outcome, closure_time, series, n_t1 and options."""

        def clean(a):
            return [None if not np.isfinite(v) else float(v) for v in np.asarray(a, float)]

        return {
            "parameters": self.params.as_dict(),
            "outcome": str(self.outcome),
            "closure_time": self.closure_time,
            "t_final": self.t_final,
            "status": self.status,
            "n_t1": int(self.n_t1[-1]) if len(self.n_t1) else 0,
            "n_steps": self.n_steps,
            "t": clean(self.t),
            "wound_perimeter": clean(self.wound_perimeter),
            "wound_area": clean(self.wound_area),
            "wound_sides": [int(v) for v in self.wound_sides],
            "energy": clean(self.energy),
            "config": self.config,
        }
