"""The output folder of `reproduce`: what it holds, and whether a call may write there.

A `reproduce` folder is marked by `reproduce.json` (its mode and studies, written before
anything else), so that a later call can tell its own folder, to continue or redo, from an
unrelated one, which it never writes into. Folders written before the marker existed are
recognised by `summary.json` or by the provenance of their sweeps. Nothing here imports JAX:
the command line checks its `--out` before JAX starts.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from pathlib import Path
from typing import NoReturn

from .._domains import ArgumentError

#: The marker file of a `reproduce` folder.
MARKER = "reproduce.json"
_FORMAT = "vmjax-reproduce"


def _settings(study, mode: str) -> dict:
    """A study's settings in `mode`: every field of the `Study` but its name and title (a
    per-mode field, such as the grid axes, at `mode`), and the grid it sweeps."""
    out = {}
    for f in dataclasses.fields(study):
        if f.name in ("name", "title"):
            continue
        value = getattr(study, f.name)
        out[f.name] = value.get(mode) if isinstance(value, dict) else value
    return dict(out, grid=study.grid(mode))


def record(mode: str, studies) -> dict:
    """What a `reproduce` folder records of the call that wrote it (`reproduce.json`): the
    mode and each study's settings; a call may continue (`resume`) only the same."""
    return _plain(dict(format=_FORMAT, mode=mode,
                       studies={s.name: _settings(s, mode) for s in studies}))  # fmt: skip


def write_marker(out: Path, rec: dict) -> None:
    """Write `reproduce.json` into `out` (created), whole or not at all."""
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / (MARKER + ".tmp")
    tmp.write_text(json.dumps(rec, indent=2) + "\n")
    os.replace(tmp, out / MARKER)


def _read_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None


def _found(out: Path) -> dict | None:
    """The record of the reproduce run in `out` (mode, and the studies where known), or
    `None` when `out` holds none."""
    marker = _read_json(out / MARKER)
    if isinstance(marker, dict) and marker.get("format") == _FORMAT:
        return marker
    summary = _read_json(out / "summary.json")  # a folder written before the marker
    if isinstance(summary, dict) and "mode" in summary and isinstance(summary.get("studies"), dict):
        return dict(mode=summary["mode"], studies=None)
    for meta in sorted((out / "sweeps").glob("*/sweep.json")):
        prov = (_read_json(meta) or {}).get("config", {}).get("provenance") or {}
        if isinstance(prov, dict) and prov.get("study") and prov.get("mode"):
            return dict(mode=prov["mode"], studies=None)
    return None


def _contents(out: Path) -> str:
    """What an unrelated folder holds, in a few words."""
    names = sorted(p.name + ("/" if p.is_dir() else "") for p in out.iterdir())
    if (out / "result.json").is_file():
        what = "a vmjax simulate result"
    elif (out / "sweep.json").is_file() or any(out.glob("process-*/sweep.json")):
        what = "a vmjax sweep"
    else:
        what = "files of something else"
    shown = ", ".join(names[:5]) + (f", ... ({len(names)} entries)" if len(names) > 5 else "")
    return f"{what} ({shown})"


def _check_writable(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise ArgumentError("out", str(out), "is a file, not a folder")
    parent = out.absolute()
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ArgumentError("out", str(out), f"cannot be made: {parent} is a file, not a folder")
    try:  # access() says yes to root where the file system refuses (/proc): try it
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as e:
        raise ArgumentError("out", str(out), f"cannot write in {parent} ({e.strerror})") from None


def _plain(x):
    return json.loads(json.dumps(x))


def _refuse(out: Path, resume: bool, text: str, hint: str) -> NoReturn:
    """Refuse `out`, naming `--resume` when that is what cannot be done there."""
    if resume:
        raise ArgumentError("resume", ArgumentError.NO_VALUE, f"{out} {text}", hint=hint)
    raise ArgumentError("out", str(out), text, hint=hint)


def check_out(out, mode: str, resume: bool, studies) -> dict:
    """Refuse an output folder `reproduce` must not write into, before anything runs.

    - Without `resume`: a new or empty folder, or the folder of a `reproduce` run of the same
      mode and studies that has no sweeps yet, is fine; the sweeps of one are continued with
      `resume` (refused without it); a folder of another mode, a `vmjax simulate` or
      `vmjax sweep` result, or any other files are refused, so that outputs never mix.
    - With `resume`: only the folder of a `reproduce` run of the same mode and studies.

    **Returns:** the record to write into `reproduce.json` (`write_marker`).

    **Raises:** `vmjax.ArgumentError` naming `out` (or `resume`), what the folder holds and
    what to do instead.
    """
    out = Path(out)
    _check_writable(out)
    entries = list(out.iterdir()) if out.is_dir() else []
    if not entries:
        if resume:
            state = "is empty" if out.is_dir() else "does not exist"
            raise ArgumentError(
                "resume",
                ArgumentError.NO_VALUE,
                f"{out} {state}: there is no reproduce run there to continue",
                hint="leave out --resume to start one",
            )
        return record(mode, studies)
    found = _found(out)
    if found is None:
        _refuse(
            out,
            resume,
            f"holds {_contents(out)}, not a vmjax reproduce run: reproduce writes only into a "
            "new or empty folder, or one of its own",
            "choose another folder",
        )
    other = found.get("mode")
    if other != mode:
        _refuse(
            out,
            resume,
            f"holds a reproduce run of mode {other!r} (--{other}), not {mode!r}",
            f"continue it with --{other} --resume, or choose another folder",
        )
    rec = record(mode, studies)
    if found.get("studies") is not None and _plain(found["studies"]) != _plain(rec["studies"]):
        _refuse(out, resume, "holds a reproduce run of other studies or settings",
                "choose another folder")  # fmt: skip
    done = sorted(p.parent.name for p in (out / "sweeps").glob("*/runs.csv"))
    if done and not resume:
        raise ArgumentError(
            "out",
            str(out),
            f"already holds the sweeps of {', '.join(done)}",
            hint="continue them with --resume (resume=True), or choose another folder",
        )
    return rec
