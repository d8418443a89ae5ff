"""`animate`: a wound closing or opening, as a GIF (or MP4 where ffmpeg exists).

The frames are snapshots of the run: `simulate` is re-run from the run's initial tissue with its
recorded parameters and options (`simulate` is deterministic), keeping a full `Tissue` at each
frame time, and the re-run is checked against the recorded outcome, closure time and T1 count
before anything is drawn. Cells are coloured by their number of sides as in the paper's Fig. 1
(`vmjax.plot_tissue`); beside the tissue, the wound's area and perimeter (normalised) with the
frame's time marked and the T1s as ticks.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["animate", "load_run"]

# `result.json` config keys that are `simulate` keyword arguments (the solver by name).
_SIMULATE_KEYS = ("t1", "l_min", "l_new", "rtol", "atol", "closure_ratio", "open_ratio",
                  "measure", "dtype")  # fmt: skip
_SOLVERS = {"Bosh3": "bosh3", "Tsit5": "tsit5", "Euler": "euler"}


def _load_sweep_run(folder: Path, run: int | None) -> dict[str, Any]:
    """Run `run` of a sweep folder, from its row, its configuration and `tissues/`."""
    from ..mesh import load_tissue
    from ..physics import Params
    from ..sweeps import load_sweep, tissue_hash, tissue_path

    res = load_sweep(folder)
    runs = np.asarray(res.table["run"], dtype=int)
    if run is None:
        raise ValueError(
            f"{folder}: a sweep of {runs.size} runs; say which to animate (--run N, N from "
            "the run column of runs.csv)"
        )
    at = np.flatnonzero(runs == int(run))
    if at.size == 0:
        raise ValueError(f"{folder}: no run {run} (runs {runs.min()} to {runs.max()})")
    i = int(at[0])
    row = {k: v[i] for k, v in res.table.items()}
    path = Path(tissue_path(folder, str(row["tissue"])))
    if not path.is_file():
        raise ValueError(
            f"{folder}: no {path.relative_to(folder)} (a sweep written before vmjax kept its "
            "networks): run the sweep again to animate its runs"
        )
    cfg = res.config
    tissue = load_tissue(path)
    name = str(row["tissue"])
    recorded_hash = [t.get("sha256") for t in cfg.get("tissues", []) if t.get("name") == name]
    if recorded_hash and recorded_hash[0] != tissue_hash(tissue):
        raise ValueError(
            f"{path}: not the network {name!r} that this sweep ran (its fingerprint "
            "differs from sweep.json's)"
        )
    if cfg.get("solver") not in _SOLVERS:
        raise ValueError(
            f"{folder}: the sweep used the solver {cfg.get('solver')!r}; animate re-runs "
            f"{', '.join(_SOLVERS)} only"
        )
    kwargs = {k: cfg[k] for k in _SIMULATE_KEYS if cfg.get(k) is not None}
    kwargs["t1"] = bool(row["t1"])
    kwargs["invalid_tissue"] = cfg.get("invalid_tissue", "fail")
    kwargs["allow_unphysical"] = bool(cfg.get("allow_unphysical", False))
    if cfg.get("max_steps"):
        kwargs["max_steps"] = int(cfg["max_steps"])
    kwargs["solver"] = _SOLVERS[cfg["solver"]]
    if kwargs["solver"] == "euler" and cfg.get("dt"):
        kwargs["dt"] = float(cfg["dt"])
    t = np.asarray(res.t, dtype=float)
    ok = np.isfinite(np.asarray(res.area[i], dtype=float))
    closure = float(row["closure_time"])
    recorded = dict(
        outcome=str(row["outcome"]),
        closure_time=closure if np.isfinite(closure) else None,
        n_t1=int(row["n_t1"]),
        t=t[ok],
        wound_area=np.asarray(res.area[i], dtype=float)[ok],
        wound_perimeter=np.asarray(res.perimeter[i], dtype=float)[ok],
        t1_times=[],
        # A fixed step repeats the sweep's run to round-off; an adaptive sweep restarts its
        # step-size control at round boundaries, so it agrees to its tolerance only.
        closure_tol=1e-6 if kwargs["solver"] == "euler" else 1e-2,
    )
    params = Params(gamma=float(row["gamma"]), p0=float(row["p0"]),
                    lambda_w=float(row["lambda_w"]))  # fmt: skip
    return dict(tissue=tissue, params=params, t_max=float(cfg["t_max"]),
                t_final=float(row["t_final"]), kwargs=kwargs, recorded=recorded)  # fmt: skip


def load_run(folder: str | os.PathLike, run: int | None = None) -> dict[str, Any]:
    """The run of a `vmjax simulate --out` folder, or run `run` of a sweep folder (`vmjax
    sweep --out`, which keeps its networks in `tissues/`), ready to be simulated again.

    **Returns:** a dict with `tissue` (the initial `Tissue`), `params` (`Params`), `t_max`
    (the run's requested end), `t_final` (where it ended), `kwargs` (the `simulate` options
    it used) and `recorded` (its `outcome`, `closure_time`, `n_t1`, `t`, `wound_area`,
    `wound_perimeter`, `t1_times`).

    **Raises:** `ValueError` naming the folder or file when it is not such a folder or a file
    in it is malformed.
    """
    from ..mesh import load_tissue
    from ..physics import Params

    folder = Path(folder)
    result_path, tissue_path = folder / "result.json", folder / "initial_tissue.json"
    if not folder.is_dir():
        raise ValueError(f"{folder}: not a folder (expected the --out folder of vmjax simulate)")
    if (folder / "sweep.json").is_file() and not result_path.is_file():
        return _load_sweep_run(folder, run)
    for path in (result_path, tissue_path):
        if not path.is_file():
            raise ValueError(
                f"{folder}: no {path.name} (expected the --out folder of vmjax simulate)"
            )
    try:
        result = json.loads(result_path.read_text())
        par, cfg = result["parameters"], result["config"]
        params = Params(gamma=par["gamma"], p0=par["p0"], lambda_w=par["lambda_w"],
                        k=par.get("k", 1.0))  # fmt: skip
        t_final = float(result["t_final"])
        t_max = float(cfg.get("t_max") or t_final)
        recorded = dict(
            outcome=result["outcome"],
            closure_time=result["closure_time"],
            n_t1=int(result["n_t1"]),
            t=np.asarray(result["t"], dtype=float),
            wound_area=np.asarray(result["wound_area"], dtype=float),
            wound_perimeter=np.asarray(result["wound_perimeter"], dtype=float),
            t1_times=[float(e["t"]) for e in result.get("t1_events", []) if e["kind"] == "t1"],
        )
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"{result_path}: not valid JSON ({e})") from None
    except (KeyError, TypeError, ValueError) as e:
        raise ValueError(f"{result_path}: malformed result ({type(e).__name__}: {e})") from None
    kwargs = {k: cfg[k] for k in _SIMULATE_KEYS if cfg.get(k) is not None}
    kwargs["solver"] = _SOLVERS.get(cfg.get("solver"), "bosh3")
    if kwargs["solver"] == "euler" and cfg.get("dt"):
        kwargs["dt"] = float(cfg["dt"])
    return dict(tissue=load_tissue(tissue_path), params=params, t_max=t_max, t_final=t_final,
                kwargs=kwargs, recorded=recorded)  # fmt: skip


def animate(
    source,
    out: str | os.PathLike,
    *,
    frames: int = 60,
    fps: float = 12.0,
    dpi: int = 90,
    params=None,
    t_max: float | None = None,
    run: int | None = None,
    **simulate_kwargs,
) -> Path:
    """Animate a wound: frames of the tissue over time, written as a GIF or an MP4.

    **Arguments:**

    - `source`: the `--out` folder of `vmjax simulate` (re-run from its `initial_tissue.json`
      with its `result.json` parameters and options), the `--out` folder of `vmjax sweep`
      with `run` (its row's parameters on its network from `tissues/`, the sweep's options),
      or a wounded `Tissue` (then `params` and `t_max` are required, and `**simulate_kwargs`
      go to `simulate`).
    - `run`: the run of a sweep folder (its `run` column).
    - `out`: the file to write: `.gif` (Pillow, always available) or `.mp4` (needs ffmpeg).
    - `frames`: number of frames (2-2000), spread evenly over the run; `fps`: frames per second.
    - `dpi`: resolution of each frame.

    **Returns:** the path written.

    **Raises:** `ValueError` for a bad folder or argument, an `.mp4` without ffmpeg, another
    extension, or a re-run that does not reproduce the recorded one (then the folder's
    options are not those the run used).
    """
    import matplotlib.animation as manimation

    from .._domains import check
    from ..dynamics import simulate

    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"--out {str(out)!r}: the animation must be a .gif or .mp4 file")
    if suffix == ".mp4" and not manimation.writers.is_available("ffmpeg"):
        raise ValueError(f"--out {str(out)!r}: MP4 needs ffmpeg, which is not installed "
                         "(write a .gif instead)")  # fmt: skip
    frames, fps = check("frames", frames), check("fps", fps)
    if isinstance(source, (str, os.PathLike)):
        loaded = load_run(source, run)
        tissue, params = loaded["tissue"], loaded["params"]
        t_end, kwargs = loaded["t_max"], loaded["kwargs"]
        recorded, t_last = loaded["recorded"], loaded["t_final"]
    else:
        if params is None or t_max is None:
            raise ValueError("animate(tissue, ...) needs `params` and `t_max`")
        tissue, t_end = source, float(check("t_max", t_max))
        kwargs, recorded = simulate_kwargs, None
        t_last = simulate(tissue, params, t_end, **kwargs).t_final  # where the run stops
    times = np.linspace(0.0, t_last, int(frames))
    result = simulate(tissue, params, t_end, snapshot_times=times, **kwargs)
    if recorded is not None:
        _check_reproduced(result, recorded, source)
    import matplotlib.pyplot as plt

    from .._plotting import rc

    snaps = list(result.snapshots)
    if len(snaps) < len(times):  # the last frame at the run's stop (a snapshot exactly there
        snaps.append((float(result.t_final), result.final))  # may fall just after it)
    t1_times = [t for t, kind, _ in result.t1_events if kind == "t1"]
    out.parent.mkdir(parents=True, exist_ok=True)
    writer = (manimation.PillowWriter(fps=fps) if suffix == ".gif"
              else manimation.FFMpegWriter(fps=fps))  # fmt: skip
    with rc():
        fig, draw = _frame_drawer(tissue, result, t1_times)
        try:
            with writer.saving(fig, str(out), dpi=dpi):
                for t, snap in snaps:
                    draw(t, snap)
                    writer.grab_frame()
        finally:
            plt.close(fig)
    return out


def _check_reproduced(result, recorded, source) -> None:
    same = result.outcome == recorded["outcome"] and int(result.n_t1[-1]) == recorded["n_t1"]
    c0, c1 = result.closure_time, recorded["closure_time"]
    if same and (c0 is None) != (c1 is None):
        same = False
    tol = recorded.get("closure_tol", 1e-6)
    if same and c0 is not None and abs(c0 - c1) > tol * max(1.0, abs(c1)):
        same = False
    if not same:
        raise ValueError(
            f"{source}: re-running the recorded run gave outcome {result.outcome} with "
            f"{int(result.n_t1[-1])} T1s (closure {c0}), not the recorded {recorded['outcome']} "
            f"with {recorded['n_t1']} T1s (closure {c1}): either the folder's files do not "
            "describe the run that wrote them, or the run is so sensitive to rounding that it "
            "does not repeat (a step too large for its dynamics: compare it with a smaller dt)"
        )


def _frame_drawer(tissue, result, t1_times):
    """A figure (tissue left, wound measures right) and a function drawing one frame on it."""
    import matplotlib.pyplot as plt

    from ..mesh import plot_tissue

    fig, (ax, ax_c) = plt.subplots(1, 2, figsize=(10, 5), gridspec_kw=dict(width_ratios=(1.1, 1)))
    lo, hi = tissue.vertices.min(axis=0), tissue.vertices.max(axis=0)
    pad = 0.03 * float(np.max(hi - lo))
    t, a = np.asarray(result.t), np.asarray(result.wound_area)
    p = np.asarray(result.wound_perimeter)
    a0, p0 = (a[0], p[0]) if a.size and a[0] > 0 else (1.0, 1.0)
    ax_c.plot(t, a / a0, color="C3", label=r"wound area / $A_W(0)$")
    ax_c.plot(t, p / p0, color="C0", label=r"wound perimeter / $P_W(0)$")
    for k, tt in enumerate(t1_times):
        ax_c.axvline(tt, color="0.6", lw=0.8, ls=":", label="T1" if k == 0 else None)
    ax_c.set_xlabel(r"t / $\tau_\mu$")
    ax_c.set_ylim(bottom=0)
    ax_c.set_xlim(0, max(float(t[-1]) if t.size else 1.0, 1e-9))
    ax_c.legend(loc="upper right", fontsize=8)
    ax_c.set_title(f"{result.outcome}" + (f" at t = {result.closure_time:.3g}"
                                          if result.closure_time is not None else ""))  # fmt: skip
    marker = ax_c.axvline(0.0, color="k", lw=1.2)
    fig.tight_layout()

    def draw(time, snap):
        ax.clear()
        plot_tissue(snap, ax=ax, show_fixed=False)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        n_t1 = sum(1 for tt in t1_times if tt <= time + 1e-12)
        ax.set_title(rf"t = {time:.2f} $\tau_\mu$   ({n_t1} T1s)")
        marker.set_xdata([time, time])

    return fig, draw
