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

from .._domains import ArgumentError, DataError, InputError

_NO_VALUE = ArgumentError.NO_VALUE
_KINDS = "vmjax simulate or vmjax sweep"

# `result.json` config keys that are `simulate` keyword arguments (the solver by name).
_SIMULATE_KEYS = ("t1", "l_min", "l_new", "rtol", "atol", "closure_ratio", "open_ratio",
                  "measure", "dtype")  # fmt: skip
_SOLVERS = {"Bosh3": "bosh3", "Tsit5": "tsit5", "Euler": "euler"}


def _sweep_run(folder: Path, run: int | None):
    """The merged sweep of `folder` (one process's, or all its `process-<i>` folders'), the
    index of run `run` in its table and the folders that hold its files."""
    from ..sweeps import load_sweep

    parts = sorted(p for p in folder.glob("process-*") if p.is_dir())
    try:
        res = load_sweep(folder)
    except InputError:
        raise
    except ValueError as e:  # a malformed sweep file (load_sweep names it)
        raise DataError(f"{folder}: not a readable vmjax sweep: {e}") from None
    runs = np.asarray(res.table["run"], dtype=int)
    if runs.size == 0:
        raise DataError(f"{folder}: the sweep has no finished run to animate (runs.csv is empty)")
    if run is None:
        raise ArgumentError(
            "run",
            _NO_VALUE,
            f"{folder} is a sweep of {runs.size} runs: say which to animate (--run N, N from "
            "the run column of runs.csv)",
        )
    at = np.flatnonzero(runs == int(run))
    if at.size == 0:
        raise ArgumentError(
            "run", int(run), f"{folder} has no run {run} (runs {runs.min()} to {runs.max()})"
        )
    # Run r of a sweep shared by n processes is process r % n's (`vmjax.sweep`'s `process`);
    # each process keeps every network in its own tissues/.
    if parts:
        own = folder / f"process-{int(run) % len(parts)}"
        parts = [own, *(p for p in parts if p != own)]
    return res, int(at[0]), parts or [folder]


def _load_sweep_run(folder: Path, run: int | None) -> dict[str, Any]:
    """Run `run` of a sweep folder, from its row, its configuration and `tissues/`."""
    from ..mesh import load_tissue
    from ..physics import Params, tension_from_dict
    from ..sweeps.internal import tissue_hash, tissue_path

    res, i, homes = _sweep_run(folder, run)
    row = {k: v[i] for k, v in res.table.items()}
    name = str(row["tissue"])
    paths = [Path(tissue_path(d, name)) for d in homes]
    path = next((p for p in paths if p.is_file()), None)
    if path is None:
        raise DataError(
            f"{folder}: no {paths[0].relative_to(folder)}, the network of run {run} (a sweep "
            "written before vmjax kept its networks, or the file was removed): run the sweep "
            "again to animate its runs"
        )
    cfg = res.config
    tissue = load_tissue(path)
    recorded_hash = [t.get("sha256") for t in cfg.get("tissues", []) if t.get("name") == name]
    if recorded_hash and recorded_hash[0] != tissue_hash(tissue):
        raise DataError(
            f"{path}: not the network {name!r} that this sweep ran (its fingerprint "
            "differs from sweep.json's)"
        )
    if cfg.get("solver") not in _SOLVERS:
        raise InputError(
            f"{folder}: the sweep used the solver {cfg.get('solver')!r}; animate re-runs "
            f"{', '.join(_SOLVERS)} only"
        )
    try:
        kwargs = {k: cfg[k] for k in _SIMULATE_KEYS if cfg.get(k) is not None}
        kwargs["t1"] = bool(row["t1"])
        kwargs["invalid_tissue"] = cfg.get("invalid_tissue", "fail")
        kwargs["allow_unphysical"] = bool(cfg.get("allow_unphysical", False))
        if cfg.get("max_steps"):
            kwargs["max_steps"] = int(cfg["max_steps"])
        kwargs["solver"] = _SOLVERS[cfg["solver"]]
        if kwargs["solver"] == "euler" and cfg.get("dt"):
            kwargs["dt"] = float(cfg["dt"])
        t_max = float(cfg["t_max"])
    except (KeyError, TypeError, ValueError) as e:
        raise DataError(f"{folder}: malformed sweep.json ({type(e).__name__}: {e})") from None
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
    tension = str(row.get("tension", "") or "")
    lam = tension_from_dict(json.loads(tension)) if tension else float(row["lambda_w"])
    params = Params(gamma=float(row["gamma"]), p0=float(row["p0"]), lambda_w=lam,
                    k=float(row.get("k", 1.0)))  # fmt: skip
    return dict(tissue=tissue, params=params, t_max=t_max,
                t_final=float(row["t_final"]), kwargs=kwargs, recorded=recorded)  # fmt: skip


def load_run(folder: str | os.PathLike, run: int | None = None) -> dict[str, Any]:
    """The run of a `vmjax simulate --out` folder, or run `run` of a sweep folder (`vmjax
    sweep --out`, which keeps its networks in `tissues/`; a sweep shared by several processes,
    with its `process-<i>` folders, included), ready to be simulated again.

    **Returns:** a dict with `tissue` (the initial `Tissue`), `params` (`Params`), `t_max`
    (the run's requested end), `t_final` (where it ended), `kwargs` (the `simulate` options
    it used) and `recorded` (its `outcome`, `closure_time`, `n_t1`, `t`, `wound_area`,
    `wound_perimeter`, `t1_times`).

    **Raises:**

    - `vmjax.InputError`: `folder` is missing, a file, or neither kind of folder; the run used
        a solver `animate` does not re-run.
    - `vmjax.ArgumentError` (`run`): `run` given for a `simulate` folder (it holds one run),
        missing for a sweep, or not one of its runs.
    - `vmjax.DataError` (or `vmjax.MalformedNetworkError` for a network file): a file in the
        folder is missing or malformed.
    """
    folder = Path(folder)
    result_path = folder / "result.json"
    if not folder.exists():
        raise InputError(f"{folder}: no such folder (expected the --out folder of {_KINDS})")
    if not folder.is_dir():
        raise InputError(f"{folder}: a file, not a folder (expected the --out folder of {_KINDS})")
    if not result_path.is_file():
        if (folder / "sweep.json").is_file() or any(folder.glob("process-*/sweep.json")):
            return _load_sweep_run(folder, run)
        raise InputError(
            f"{folder}: no result.json or sweep.json: not the --out folder of {_KINDS}"
        )
    if run is not None:
        raise ArgumentError(
            "run",
            run,
            f"{folder} is the folder of one vmjax simulate run, which has no runs to choose from",
            hint="leave --run out (it picks a run of a vmjax sweep folder)",
        )
    return _load_simulate_run(folder)


def _load_simulate_run(folder: Path) -> dict[str, Any]:
    """The run of a `vmjax simulate --out` folder (`load_run`)."""
    from ..mesh import load_tissue
    from ..physics import Params, tension_from_dict

    result_path, tissue_path = folder / "result.json", folder / "initial_tissue.json"
    if not tissue_path.is_file():
        raise DataError(f"{folder}: no initial_tissue.json (expected the --out folder of {_KINDS})")
    try:
        result = json.loads(result_path.read_text())
        par, cfg = result["parameters"], result["config"]
        params = Params(gamma=float(par["gamma"]), p0=float(par["p0"]),
                        lambda_w=tension_from_dict(par["lambda_w"]),
                        k=float(par.get("k", 1.0)))  # fmt: skip
        t_final = float(result["t_final"])
        t_max = float(cfg.get("t_max") or t_final)
        recorded = dict(
            outcome=str(result["outcome"]),
            closure_time=None if result["closure_time"] is None else float(result["closure_time"]),
            n_t1=int(result["n_t1"]),
            t=np.asarray(result["t"], dtype=float),
            wound_area=np.asarray(result["wound_area"], dtype=float),
            wound_perimeter=np.asarray(result["wound_perimeter"], dtype=float),
            t1_times=[float(e["t"]) for e in result.get("t1_events", []) if e["kind"] == "t1"],
        )
        kwargs = {k: cfg[k] for k in _SIMULATE_KEYS if cfg.get(k) is not None}
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise DataError(f"{result_path}: not valid JSON ({e})") from None
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise DataError(f"{result_path}: malformed result ({type(e).__name__}: {e})") from None
    solver = cfg.get("solver")
    if solver is not None and solver not in _SOLVERS:
        raise InputError(
            f"{folder}: the run used the solver {solver!r}; animate re-runs "
            f"{', '.join(_SOLVERS)} only"
        )
    kwargs["solver"] = _SOLVERS.get(solver, "bosh3")
    if kwargs["solver"] == "euler" and cfg.get("dt"):
        kwargs["dt"] = float(cfg["dt"])
    return dict(tissue=load_tissue(tissue_path), params=params, t_max=t_max, t_final=t_final,
                kwargs=kwargs, recorded=recorded)  # fmt: skip


def _check_out(out: Path) -> str:
    """Refuse an animation file that cannot be written, before anything runs: its suffix,
    ffmpeg for an MP4, an existing folder of that name, a place that cannot be written.

    **Returns:** the suffix, `".gif"` or `".mp4"`.
    """
    import tempfile

    import matplotlib.animation as manimation

    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ArgumentError("out", str(out), "the animation must be a .gif or .mp4 file")
    if suffix == ".mp4" and not manimation.writers.is_available("ffmpeg"):
        raise ArgumentError("out", str(out), "MP4 needs ffmpeg, which is not installed",
                            hint="write a .gif instead")  # fmt: skip
    if out.is_dir():
        raise ArgumentError("out", str(out), "is a folder", hint=f"name the file: {out}/wound.gif")
    parent = out.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ArgumentError("out", str(out), f"cannot be written: {parent} is a file, not a folder")
    try:  # access() says yes to root on a file system that refuses it (/proc): try it
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as e:
        raise ArgumentError("out", str(out), f"cannot write in {parent} ({e.strerror})") from None
    return suffix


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
      with `run` (its row's parameters on its network from `tissues/`, the sweep's options;
      a sweep shared by several processes, `process-<i>/` folders, included), or a wounded
      `Tissue` (then `params` and `t_max` are required, and `**simulate_kwargs` go to
      `simulate`).
    - `run`: the run of a sweep folder (its `run` column).
    - `out`: the file to write: `.gif` (Pillow, always available) or `.mp4` (needs ffmpeg).
    - `frames`: number of frames (2-2000), spread evenly over the run; `fps`: frames per second.
    - `dpi`: resolution of each frame.

    **Returns:** the path written (written whole or not at all).

    **Raises:**

    - `vmjax.ArgumentError`: an `out` that is not a `.gif` or `.mp4` file that can be
        written (an `.mp4` without ffmpeg included), `frames`, `fps` or `dpi` out of range,
        `run` given for a `simulate` folder or a `Tissue`, missing or absent for a sweep,
        `params`, `t_max` or `simulate` options given with a folder (its run is re-run with
        its own), or missing with a `Tissue`.
    - `vmjax.InputError`, `vmjax.DataError`: a folder that is not such a folder, or holds a
        malformed file (see `load_run`), or whose re-run does not reproduce the recorded
        run (then the folder's files are not those of the run that wrote them).
    """
    from .._domains import check
    from ..dynamics import simulate
    from ..mesh import Tissue

    out = Path(out)
    suffix = _check_out(out)
    frames, fps, dpi = check("frames", frames), check("fps", fps), check("dpi", dpi)
    if isinstance(source, (str, os.PathLike)):
        given = {"params": params, "t_max": t_max, **simulate_kwargs}
        extra = [k for k, v in given.items() if v is not None or k in simulate_kwargs]
        if extra:
            raise ArgumentError(
                extra[0],
                _NO_VALUE,
                "applies to animate(tissue, ...) only: a folder's run is re-run with the "
                "parameters and options it recorded",
            )
        loaded = load_run(source, run)
        tissue, params = loaded["tissue"], loaded["params"]
        t_end, kwargs = loaded["t_max"], loaded["kwargs"]
        recorded, t_last = loaded["recorded"], loaded["t_final"]
    elif isinstance(source, Tissue):
        if run is not None:
            raise ArgumentError("run", run, "picks a run of a sweep folder; the source is a Tissue")
        if params is None or t_max is None:
            raise ArgumentError("params", _NO_VALUE, "animate(tissue, ...) needs `params` and "
                                "`t_max`")  # fmt: skip
        tissue, t_end = source, float(check("t_max", t_max))
        kwargs, recorded = simulate_kwargs, None
        t_last = simulate(tissue, params, t_end, **kwargs).t_final  # where the run stops
    else:
        raise ArgumentError(
            "source",
            _NO_VALUE,
            f"must be a vmjax simulate or sweep --out folder or a Tissue, got "
            f"{type(source).__name__}",
        )
    times = np.linspace(0.0, t_last, int(frames))
    result = simulate(tissue, params, t_end, snapshot_times=times, **kwargs)
    if recorded is not None:
        _check_reproduced(result, recorded, source)
    snaps = list(result.snapshots)
    if len(snaps) < len(times):  # the last frame at the run's stop (a snapshot exactly there
        snaps.append((float(result.t_final), result.final))  # may fall just after it)
    t1_times = [t for t, kind, _ in result.t1_events if kind == "t1"]
    _write(out, suffix, tissue, result, t1_times, snaps, fps, dpi)
    return out


def _write(out: Path, suffix: str, tissue, result, t1_times, snaps, fps, dpi) -> None:
    """Draw the frames into `out`, by way of a temporary file beside it (renamed when done)."""
    import matplotlib.animation as manimation
    import matplotlib.pyplot as plt

    from .._plotting import rc

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.stem}.partial{suffix}")  # the writers go by the suffix
    writer = (manimation.PillowWriter(fps=fps) if suffix == ".gif"
              else manimation.FFMpegWriter(fps=fps))  # fmt: skip
    with rc():
        fig, draw = _frame_drawer(tissue, result, t1_times)
        try:
            with writer.saving(fig, str(tmp), dpi=dpi):
                for t, snap in snaps:
                    draw(t, snap)
                    writer.grab_frame()
            os.replace(tmp, out)
        finally:
            plt.close(fig)
            tmp.unlink(missing_ok=True)


def _check_reproduced(result, recorded, source) -> None:
    same = result.outcome == recorded["outcome"] and int(result.n_t1[-1]) == recorded["n_t1"]
    c0, c1 = result.closure_time, recorded["closure_time"]
    if same and (c0 is None) != (c1 is None):
        same = False
    tol = recorded.get("closure_tol", 1e-6)
    if same and c0 is not None and abs(c0 - c1) > tol * max(1.0, abs(c1)):
        same = False
    if not same:
        raise DataError(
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

    def draw(time, snap):
        ax.clear()
        plot_tissue(snap, ax=ax, show_fixed=False)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        n_t1 = sum(1 for tt in t1_times if tt <= time + 1e-12)
        ax.set_title(rf"t = {time:.2f} $\tau_\mu$   ({n_t1} T1s)")
        marker.set_xdata([time, time])

    # The layout once, around a drawn frame: the tissue's legend (below its panel, the same
    # on every frame) is part of what must fit.
    draw(0.0, tissue)
    fig.tight_layout()
    _lift_legend(fig, ax)
    return fig, draw


def _lift_legend(fig, ax, pad: float = 0.01) -> None:
    """Raise the panels until the legend below `ax` clears the figure's bottom edge by `pad`
    (a fraction of the figure's height): `tight_layout` places the equal-aspect tissue panel
    first and the legend hanging below it can end up past the edge."""
    legend = ax.get_legend()
    if legend is None:
        return
    box = legend.get_window_extent(fig.canvas.get_renderer())
    short = pad - box.transformed(fig.transFigure.inverted()).y0
    if short > 0:
        fig.subplots_adjust(bottom=fig.subplotpars.bottom + short)
