"""The grid of a sweep: its axes, every (tissue, parameters) combination, the named tissues."""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from collections.abc import Sequence

import equinox as eqx
import numpy as np

from .._domains import ArgumentError
from ..mesh import Tissue
from ..physics import PARAMETERS, AbstractTension, Params, Ramp

#: The model parameters a grid may vary: `vmjax.Params`' fields (lambda_w: numbers, or tension
#: profiles such as `vmjax.PiecewiseLinear`).
PARAM_KEYS = PARAMETERS
#: A ramp's parameters (`vmjax.Ramp`): a grid with them sweeps a ramped wound tension.
RAMP_KEYS = Ramp.parameters()
#: Everything a sweep grid may vary (per-run options included).
GRID_KEYS = PARAM_KEYS + RAMP_KEYS + ("t1",)
#: The defaults of the parameters a grid leaves out: `vmjax.Params`' own.
_DEFAULTS = {f.name: f.default for f in dataclasses.fields(Params)}


class NamedTissue(eqx.Module):
    """A network with the name and seed that label its rows in a sweep's table.

    **Fields:** `name` (e.g. `"hex"`, `"voronoi-3"`), `tissue` (a wounded `Tissue`), `seed`
    (the generator's seed, -1 when there is none), `failure` (why the network could not be
    prepared, e.g. its relaxation before wounding folded a cell; its runs are then recorded as
    failed with this status; `None` when it is fine).
    """

    name: str
    tissue: Tissue
    seed: int = -1
    failure: str | None = None


def grid_values(name: str, v) -> list:
    """The values of grid axis `name` (a number or a sequence; bools for `t1`; tension
    profiles allowed for `lambda_w`), checked: not empty, finite, distinct.

    **Raises:** `vmjax.ArgumentError` naming `grid[name]`.
    """
    if name == "t1":
        vals = [v] if isinstance(v, (bool, np.bool_)) else list(v)
        if not vals or any(not isinstance(b, (bool, np.bool_)) for b in vals):
            raise ArgumentError("grid['t1']", v, "must be True, False or a list of them")
        return [bool(b) for b in vals]
    items = [v] if isinstance(v, AbstractTension) or np.ndim(v) == 0 else list(v)
    if name == "lambda_w" and any(isinstance(x, AbstractTension) for x in items):
        if not items:
            raise ArgumentError("grid['lambda_w']", ArgumentError.NO_VALUE, "is empty")
        return [x if isinstance(x, AbstractTension) else grid_values(name, x)[0] for x in items]
    try:
        a = np.asarray(items, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ArgumentError(
            f"grid[{name!r}]", v, "must be a number or a sequence of numbers"
        ) from None
    if a.size == 0:
        raise ArgumentError(f"grid[{name!r}]", ArgumentError.NO_VALUE, "is empty")
    if not np.all(np.isfinite(a)):
        raise ArgumentError(f"grid[{name!r}]", a.tolist(), "has NaN or infinite values")
    if name == "gamma" and np.any(a < 0):
        raise ArgumentError("grid['gamma']", a.tolist(), "must be >= 0")
    if len(np.unique(a)) != a.size:
        raise ArgumentError(f"grid[{name!r}]", a.tolist(), "has repeated values")
    return [float(x) for x in a]


def _axes(grid: dict, t1_default: bool) -> dict:
    """The grid's axes, every parameter given (absent ones at their defaults)."""
    if not isinstance(grid, dict):
        raise ArgumentError(
            "grid", type(grid).__name__, "must be a dict such as {'p0': [...], 'lambda_w': [...]}"
        )
    unknown = set(grid) - set(GRID_KEYS)
    if unknown:
        raise ArgumentError(
            "grid", sorted(unknown), f"unknown grid keys; allowed: {list(GRID_KEYS)}"
        )
    ramp = [k for k in RAMP_KEYS if k in grid]
    if ramp and (len(ramp) < len(RAMP_KEYS) or "lambda_w" in grid):
        raise ArgumentError(
            "grid",
            sorted(grid),
            f"a ramped tension needs all of {list(RAMP_KEYS)} (values or lists) and no lambda_w",
        )
    keys = PARAM_KEYS + (RAMP_KEYS if ramp else ())
    axes = {k: grid_values(k, grid[k]) if k in grid else [_DEFAULTS[k]] for k in keys}
    if ramp:
        del axes["lambda_w"]
    axes["t1"] = grid_values("t1", grid.get("t1", t1_default))
    return axes


def columns_of(grid: dict) -> tuple[str, ...]:
    """The parameter columns a sweep of `grid` adds to the contract's (`COLUMNS`): `k` when it
    is swept, a ramp's four parameters, and `tension` (the profile's JSON record) when the
    tension is not a constant."""
    extra = ["k"] if "k" in grid else []
    if any(k in grid for k in RAMP_KEYS):
        extra += list(RAMP_KEYS) + ["tension"]
    elif "lambda_w" in grid and any(
        isinstance(x, AbstractTension) for x in np.atleast_1d(np.asarray(grid["lambda_w"], object))
    ):
        extra += ["tension"]
    return tuple(extra)


def _run_params(values: dict) -> tuple[Params, dict]:
    """The `Params` of one grid point and its columns (`lambda_w`: a profile's final value)."""
    lam = values.get("lambda_w")
    if "lambda_0" in values:
        lam = Ramp(*(values[k] for k in RAMP_KEYS))
    params = Params(gamma=values["gamma"], p0=values["p0"], lambda_w=lam, k=values["k"])
    cols = {k: v for k, v in values.items() if k != "lambda_w"}
    if isinstance(lam, AbstractTension):
        cols["lambda_w"] = float(lam.final)
        cols["tension"] = json.dumps(lam.as_dict())
    else:
        cols["lambda_w"] = float(lam)
        cols["tension"] = ""
    return params, cols


def expand_grid(grid: dict, tissues: Sequence[NamedTissue], t1_default: bool) -> list[dict]:
    """Every combination of the grid with every tissue, in a fixed order (the `run` index).

    **Returns:** one dict per run: `run`, the parameter columns (`gamma`, `p0`, `lambda_w`,
    `k`, and a ramp's parameters and `tension` where swept), `tissue`, `seed`, `wound_cells`,
    `t1`, `tissue_index` and `params` (the run's `vmjax.Params`).
    """
    axes = _axes(grid, t1_default)
    names = [k for k in axes if k != "t1"]
    runs = []
    for ti in range(len(tissues)):
        nt = tissues[ti]
        for combo in itertools.product(*(axes[k] for k in names), axes["t1"]):
            params, cols = _run_params(dict(zip(names, combo[:-1])))
            runs.append(
                dict(
                    run=len(runs),
                    **cols,
                    tissue=nt.name,
                    seed=int(nt.seed),
                    wound_cells=int(nt.tissue.n_wound_cells),
                    t1=combo[-1],
                    tissue_index=ti,
                    params=params,
                )
            )
    return runs


def tissue_hash(t: Tissue) -> str:
    """Fingerprint of a network (geometry, faces, wound, fixed vertices, A0, and the periodic
    box, if any), checked on resume."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(t.vertices, dtype=np.float64).tobytes())
    h.update(repr((tuple(map(tuple, t.cells)), tuple(t.wound))).encode())
    h.update(np.asarray(t.fixed, dtype=bool).tobytes())
    h.update(np.asarray(t.A0, dtype=np.float64).tobytes())
    if t.box is not None:  # (a fixed ring's fingerprint is as before)
        h.update(np.asarray(t.box, dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


def named_tissues(tissues) -> list[NamedTissue]:
    if isinstance(tissues, (Tissue, NamedTissue)):
        tissues = [tissues]
    if isinstance(tissues, dict):
        tissues = [NamedTissue(str(k), v) for k, v in tissues.items()]
    out = []
    for i, t in enumerate(tissues):
        if isinstance(t, Tissue):
            t = NamedTissue(f"tissue-{i}", t)
        if not isinstance(t, NamedTissue):
            raise ArgumentError(
                f"tissues[{i}]", type(t).__name__, "must be a Tissue or NamedTissue"
            )
        if not t.tissue.has_wound:
            raise ArgumentError("tissues", t.name, "has no wound", "use vmjax.make_wound first")
        out.append(t)
    if not out:
        raise ArgumentError("tissues", ArgumentError.NO_VALUE, "no tissues to sweep over")
    names = [t.name for t in out]
    if len(set(names)) != len(names):
        raise ArgumentError("tissues", names, "names must be unique")
    return out


def run_key(spec: dict, extra: Sequence[str] = ()) -> str:
    """Identity of a run (tissue, parameters, the `extra` parameter columns of its sweep and
    `t1`), checked on resume."""
    parts = [str(spec["tissue"])]
    for k in ("gamma", "p0", "lambda_w", *extra):
        v = spec[k]
        parts.append(str(v) if isinstance(v, str) else f"{float(v):.12g}")
    parts.append(str(bool(spec["t1"])))
    return "|".join(parts)
