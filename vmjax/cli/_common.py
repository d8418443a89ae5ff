"""What the commands share: argument types, output-folder checks, the compilation cache, devices.

Nothing here imports JAX or equinox at module level: `vmjax.cli.main` must be able to set
`EQX_ON_ERROR` before they load (see `main`).
"""

from __future__ import annotations

import argparse
import math
import os
import sys

#: Exit status of a run that failed (or of an internal error).
EXIT_FAILED = 1
#: Exit status of a usage error: bad flags, values or input files.
EXIT_USAGE = 2


class Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line naming the problem (no usage dump)."""

    def error(self, message):  # noqa: D102
        sys.stderr.write(f"vmjax: error: {message} (see '{self.prog} --help')\n")
        sys.exit(EXIT_USAGE)


def flag(argument: str) -> str:
    """The command-line flag of an API argument (`rtol` -> `--rtol`; `t_relax` ->
    `--relax-time`): `vmjax._domains.flag_of`, from the one table of arguments. An argument of
    the API only (or of no table) is shown as `--name-with-dashes`."""
    from .._domains import flag_of

    return flag_of(argument) or "--" + argument.replace("_", "-")


def add_option_flags(p, names, context: str = "simulate", *, suppress: bool = False) -> None:
    """Add one flag per option in `names` to the argparse parser `p`, from its definition in
    `vmjax._domains.DOMAINS` (type, domain, default and help): the one source of the run flags
    of `vmjax simulate` and `vmjax sweep`. A flag not given is `None` (or absent with
    `suppress`), so that the API's (or a preset's) default applies.
    """
    from .._domains import DOMAINS

    omit = argparse.SUPPRESS if suppress else None
    for name in names:
        dom = DOMAINS[name]
        fl = flag(name)
        default = dom.default_for(context)
        shown = f"{default:g}" if isinstance(default, float) else default
        # argparse formats help with %: a literal one (as in "12% to 88%") must be doubled.
        text = (dom.why + ("" if default is None else f" (default {shown})")).replace("%", "%%")
        if dom.kind == "bool" and name == "t1":
            group = p.add_mutually_exclusive_group()
            group.add_argument("--t1", dest="t1", action="store_const", const=True,
                               default=omit, help=text)  # fmt: skip
            group.add_argument("--no-t1", dest="t1", action="store_const", const=False,
                               default=omit, help="switch T1s off")  # fmt: skip
        elif dom.kind == "bool":
            p.add_argument(fl, dest=name, action="store_const", const=True, default=omit,
                           help=dom.why.replace("%", "%%"))  # fmt: skip
        elif dom.kind == "choice":
            p.add_argument(fl, dest=name, choices=dom.choices, default=omit, help=text)
        else:
            p.add_argument(fl, dest=name, type=domain(fl, name), default=omit, help=text)


def domain(flag_name: str, argument: str | None = None):
    """An argparse type: a value in the documented domain of `argument` (`vmjax._domains`),
    or a one-line error naming the flag. Physical ranges are checked later, by the API, so that
    `--allow-unphysical` can lift them."""
    from .._domains import DOMAINS, ArgumentError

    name = argument or flag_name.lstrip("-").replace("-", "_")
    dom = DOMAINS[name]

    def conv(s):
        if dom.kind == "int":
            try:
                v = int(s)
            except ValueError:
                raise argparse.ArgumentTypeError(f"{s!r}: must be an integer") from None
        else:
            try:
                v = float(s)
            except ValueError:
                raise argparse.ArgumentTypeError(f"{s!r}: must be a number") from None
        try:
            return dom.check(name, v, unphysical=True)
        except ArgumentError as e:
            raise argparse.ArgumentTypeError(f"{s}: {e.allowed}") from None

    return conv


def finite_float(name):
    """An argparse type: a finite number, or an error naming the flag `name`."""

    def conv(s):
        try:
            v = float(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {s!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} must be finite, got {s!r}")
        return v

    return conv


def positive_int(name):
    """An argparse type: an integer >= 1, or an error naming the flag `name`."""

    def conv(s):
        try:
            v = int(s)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {s!r}") from None
        if v < 1:
            raise argparse.ArgumentTypeError(f"{name} must be >= 1, got {v}")
        return v

    return conv


#: What each command writes into its `--out` folder (names, or patterns): a folder that holds
#: anything else (hidden files aside) belongs to something else, and the command does not write
#: there. Animations of a run (`vmjax animate ... --out DIR/x.gif`) may sit beside it.
OUTPUTS = {
    "simulate": ("result.json", "trajectory.npz", "initial_tissue.json", "final_tissue.json",
                 "*.png", "*.gif", "*.mp4"),
    "fit": ("fit.json", "*.png"),
    "sensitivity": ("sensitivity.json", "*.png"),
    "sweep": ("runs.csv", "traces.npz", "sweep.json", "tissues", "traces.parts", "*.png",
              "*.gif", "*.mp4"),
}  # fmt: skip


def check_writable(path, command: str | None = None):
    """Raise a `vmjax.ArgumentError` naming `--out` unless `path` is (or can become) a
    writable folder, and, for a `command` of `OUTPUTS`, unless it is new, empty or holds only
    what that command writes (its own earlier result, which it replaces)."""
    from .._domains import ArgumentError

    if os.path.exists(path) and not os.path.isdir(path):
        raise ArgumentError("out", path, "exists and is not a folder")
    parent = os.path.dirname(os.path.abspath(path)) or "."
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise ArgumentError("out", path, f"{parent!r} is a file, not a folder")
    if not os.access(parent, os.W_OK):
        raise ArgumentError("out", path, f"cannot write in {parent!r}")
    if command is not None and os.path.isdir(path):
        foreign = _foreign_entries(path, OUTPUTS[command])
        if foreign:
            shown = ", ".join(foreign[:5]) + (
                f", ... ({len(foreign)} entries)" if len(foreign) > 5 else ""
            )
            raise ArgumentError(
                "out",
                path,
                f"holds files of something else ({shown}), not a vmjax {command} result: "
                f"{command} writes only into a new or empty folder, or one of its own; choose "
                "another folder",
            )


def _foreign_entries(path, patterns) -> list[str]:
    """The entries of folder `path` that match none of `patterns` (hidden ones aside)."""
    import fnmatch

    out = []
    for name in sorted(os.listdir(path)):
        if name.startswith(".") or any(fnmatch.fnmatch(name, p) for p in patterns):
            continue
        out.append(name + ("/" if os.path.isdir(os.path.join(path, name)) else ""))
    return out


def enable_compilation_cache():
    """Persistent XLA cache, so a second CLI run skips most of the compilation.

    In `$VMJAX_CACHE_DIR`, else `$XDG_CACHE_HOME/vmjax/jax` (`~/.cache/vmjax/jax`);
    `VMJAX_CACHE=0` turns it off (the test suite does, for the commands it runs in-process).
    """
    import jax

    if os.environ.get("VMJAX_CACHE", "1").strip().lower() in ("0", "off", "no", "false"):
        return

    cache = os.environ.get("VMJAX_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "vmjax", "jax"
    )
    try:
        os.makedirs(cache, exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", cache)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", -1)
    except OSError:  # a read-only home: run without the cache
        pass


def set_cpu_devices(n):
    """Split the CPU into `n` JAX devices (before JAX starts), so the batch uses every core."""
    import jax

    if "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return
    try:
        jax.config.update("jax_num_cpu_devices", int(n))
    except (RuntimeError, AttributeError, ValueError):  # backend already started, old JAX
        pass
