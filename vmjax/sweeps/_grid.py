"""The grid of a sweep: its axes, every (tissue, parameters) combination, the named tissues."""

from __future__ import annotations

import hashlib
import itertools
from collections.abc import Sequence

import equinox as eqx
import numpy as np

from ..mesh import Tissue

__all__ = ["GRID_KEYS", "NamedTissue", "expand_grid", "grid_values", "named_tissues", "run_key"]

#: Parameters that a sweep grid may vary (per-run options included).
GRID_KEYS = ("gamma", "p0", "lambda_w", "t1")
_DEFAULTS = dict(gamma=1.429, p0=3.7, lambda_w=0.0)


class NamedTissue(eqx.Module):
    """A network with the name and seed that label its rows in a sweep's table.

    **Fields:** `name` (e.g. `"hex"`, `"voronoi-3"`), `tissue` (a wounded `Tissue`), `seed`
    (the generator's seed, -1 when there is none).
    """

    name: str
    tissue: Tissue
    seed: int = -1


def grid_values(name: str, v) -> list:
    if name == "t1":
        vals = [v] if isinstance(v, (bool, np.bool_)) else list(v)
        if not vals or any(not isinstance(b, (bool, np.bool_)) for b in vals):
            raise ValueError(f"grid['t1'] must be True, False or a list of them, got {v!r}")
        return [bool(b) for b in vals]
    try:
        a = np.asarray(v, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"grid[{name!r}] must be a number or a sequence of numbers") from None
    if a.size == 0:
        raise ValueError(f"grid[{name!r}] is empty")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"grid[{name!r}] has NaN or infinite values: {a.tolist()}")
    if name == "gamma" and np.any(a < 0):
        raise ValueError(f"grid['gamma'] must be >= 0, got {a.tolist()}")
    if len(np.unique(a)) != a.size:
        raise ValueError(f"grid[{name!r}] has repeated values: {a.tolist()}")
    return [float(x) for x in a]


def expand_grid(grid: dict, tissues: Sequence[NamedTissue], t1_default: bool) -> list[dict]:
    """Every combination of the grid with every tissue, in a fixed order (the `run` index)."""
    if not isinstance(grid, dict):
        raise ValueError("grid must be a dict such as {'p0': [...], 'lambda_w': [...]}")
    unknown = set(grid) - set(GRID_KEYS)
    if unknown:
        raise ValueError(f"unknown grid keys {sorted(unknown)}; allowed: {list(GRID_KEYS)}")
    axes = {k: grid_values(k, grid[k]) if k in grid else [_DEFAULTS[k]] for k in _DEFAULTS}
    axes["t1"] = grid_values("t1", grid.get("t1", t1_default))
    runs = []
    for ti, (g, p, lam, t1) in itertools.product(
        range(len(tissues)),
        itertools.product(axes["gamma"], axes["p0"], axes["lambda_w"], axes["t1"]),
    ):
        nt = tissues[ti]
        runs.append(
            dict(
                run=len(runs),
                gamma=g,
                p0=p,
                lambda_w=lam,
                tissue=nt.name,
                seed=int(nt.seed),
                wound_cells=int(nt.tissue.n_wound_cells),
                t1=t1,
                tissue_index=ti,
            )
        )
    return runs


def tissue_hash(t: Tissue) -> str:
    """Fingerprint of a network (geometry, faces, wound, fixed vertices, A0), checked on resume."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(t.vertices, dtype=np.float64).tobytes())
    h.update(repr((tuple(map(tuple, t.cells)), tuple(t.wound))).encode())
    h.update(np.asarray(t.fixed, dtype=bool).tobytes())
    h.update(np.asarray(t.A0, dtype=np.float64).tobytes())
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
            raise ValueError(
                f"tissues[{i}] must be a Tissue or NamedTissue, got {type(t).__name__}"
            )
        if not t.tissue.has_wound:
            raise ValueError(f"tissue {t.name!r} has no wound: use vmjax.make_wound first")
        out.append(t)
    if not out:
        raise ValueError("no tissues to sweep over")
    names = [t.name for t in out]
    if len(set(names)) != len(names):
        raise ValueError(f"tissue names must be unique, got {names}")
    return out


def run_key(spec: dict) -> str:
    """Identity of a run (tissue and parameters), checked on resume."""
    return "|".join(
        [str(spec["tissue"])]
        + [f"{float(spec[k]):.12g}" for k in ("gamma", "p0", "lambda_w")]
        + [str(bool(spec["t1"]))]
    )
