"""Writing a command's outputs: a simulation's result.json, trajectory.npz and figures; the
JSON summary and figure of a fit or a sensitivity."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .. import __version__
from .._plotting import new_axes, save
from .._util import atomic_json


def write_summary(out, stem: str, summary: dict, draw) -> None:
    """`out/<stem>.json` (the summary) and `out/<stem>.png` (the figure `draw()` returns)."""
    os.makedirs(out, exist_ok=True)
    atomic_json(os.path.join(out, f"{stem}.json"), summary)
    save(draw(), os.path.join(out, f"{stem}.png"), dpi=130)


def write_result(
    result, out_dir, figures: bool = True, protocol: dict | None = None
) -> dict[str, str]:
    """Write a `SimResult` to `out_dir` (created if needed).

    Files:

    - `result.json`: the summary (`SimResult.summary()`): `parameters` (gamma, p0, lambda_w, k),
      `outcome`, `closure_time` (null if not closed), `t`, `wound_perimeter`, `wound_area`,
      `wound_sides`, `energy`, `n_t1` (total), `t1_events`, `status`, `config`, `version`.
    - `trajectory.npz`: the same series as arrays (`t`, `wound_area`, `wound_perimeter`,
      `wound_sides`, `energy`, `n_t1`), the initial and final vertex positions, the T1 events
      (`t1_times`, `t1_vertices`) and the snapshots (`snapshot_times`, `snapshot_<i>_vertices`).
    - `initial_tissue.json`, `final_tissue.json`: the networks (readable by `vmjax.load_tissue`).
    - `tissue_start.png`, `tissue_end.png`, `perimeter.png` (if `figures`).

    Files are written to a temporary name and renamed, so an interrupted write never leaves a
    truncated file.

    **Returns:** a dict from file role to path.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    summary = result.summary()
    summary["t1_events"] = [
        {"t": float(t), "kind": kind, "vertices": [int(v) for v in verts]}
        for t, kind, verts in result.t1_events
    ]
    if protocol is not None:  # how the tissue was prepared (relaxation, preset, network)
        summary["protocol"] = protocol
    summary["version"] = __version__
    paths["result"] = atomic_json(out / "result.json", summary, indent=1, newline=False)
    arrays = dict(
        t=result.t,
        wound_area=result.wound_area,
        wound_perimeter=result.wound_perimeter,
        wound_sides=result.wound_sides,
        energy=result.energy,
        n_t1=result.n_t1,
        initial_vertices=result.initial.vertices,
        final_vertices=result.final.vertices,
        t1_times=np.array([e[0] for e in result.t1_events], dtype=float),
        t1_vertices=np.array([list(e[2])[:2] for e in result.t1_events], dtype=np.int64).reshape(
            -1, 2
        ),
        snapshot_times=np.array([s[0] for s in result.snapshots], dtype=float),
    )
    for i, (_, tis) in enumerate(result.snapshots):
        arrays[f"snapshot_{i}_vertices"] = tis.vertices
    tmp = out / "trajectory.tmp.npz"
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, out / "trajectory.npz")
    paths["trajectory"] = str(out / "trajectory.npz")
    for name, tis in (("initial_tissue", result.initial), ("final_tissue", result.final)):
        tmp = out / f"{name}.tmp.json"
        tis.save(tmp)
        os.replace(tmp, out / f"{name}.json")
        paths[name] = str(out / f"{name}.json")
    if figures:
        paths.update(_figures(result, out))
    return paths


def _figures(result, out: Path) -> dict[str, str]:
    from ..analysis import plot_perimeter
    from ..mesh import plot_tissue

    paths = {}
    for name, tis, t in (
        ("tissue_start", result.initial, 0.0),
        ("tissue_end", result.final, result.t_final),
    ):
        ax = new_axes(figsize=(6.5, 6.5), layout=None)
        plot_tissue(tis, ax=ax, title=f"t = {t:.3g} $\\tau_\\mu$")
        ax.figure.tight_layout()
        paths[name] = save(ax.figure, out / f"{name}.png", dpi=120)
    ax = new_axes(figsize=(6.5, 4.2), layout=None)
    plot_perimeter(result, ax=ax)
    ax.figure.tight_layout()
    paths["perimeter"] = save(ax.figure, out / "perimeter.png", dpi=120)
    return paths
