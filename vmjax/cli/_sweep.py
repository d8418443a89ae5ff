"""`vmjax sweep`: a parameter grid over one or more networks, from flags, a TOML file or a preset.

Settings are merged in this order, later winning: built-in defaults, `--preset`, `--config`
(TOML, keys as the long flags with `_` or `-`), then the flags given on the command line.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

from .._domains import DOMAINS, RUN_OPTIONS
from ..reproduce import PRESETS
from ._common import (
    add_option_flags,
    check_writable,
    domain,
    enable_compilation_cache,
    flag,
    set_cpu_devices,
)
from ._simulate import (
    NETWORK_FLAGS,
    RAMP_FLAGS,
    add_network_flags,
    add_tension_flags,
    parse_knots,
)

#: The network settings: `vmjax.sweeps.NetworkSpec`'s fields, by their argument names in
#: `vmjax._domains.DOMAINS` (the one definition of their domain, default and doc).
NETWORK_SETTINGS = dict(NETWORK_FLAGS, n_networks="n_networks", relax_time="t_relax")
#: The grid axes (`START:STOP:STEP`, `a,b,c` or one value); a ramp's with `--tension ramp`.
GRID_AXES = ("gamma", "p0", "lambda_w")
RAMP_AXES = RAMP_FLAGS
#: The tension settings (`--tension`, `--lambda-knots`) and the ramp's axes, unset by default.
TENSION_SETTINGS = dict(tension="constant", lambda_knots=None, **{k: None for k in RAMP_FLAGS})
#: The options of the sweep itself (beyond the run options).
SWEEP_OPTIONS = ("slots", "steps_per_round", "devices")
#: Settings of the command line only, with their defaults.
CLI_SETTINGS = dict(out="runs/sweep", resume=False, figures=True, progress=True, json=False)

#: The built-in settings: the paper's Fig. 4a grid (the `hex-nw1` preset) with every run option
#: at its sweep default.
DEFAULTS = dict(
    PRESETS["hex-nw1"],
    **{k: DOMAINS[k].default_for("sweep") for k in RUN_OPTIONS if k not in PRESETS["hex-nw1"]},
    # Network settings that no preset sets (`--periodic`).
    **{k: DOMAINS[a].default for k, a in NETWORK_SETTINGS.items() if k not in PRESETS["hex-nw1"]},
    **{k: None for k in SWEEP_OPTIONS},
    **TENSION_SETTINGS,
    **CLI_SETTINGS,
)


def _setting_type(key: str):
    """The TOML type of a setting (from its definition in `vmjax._domains.DOMAINS`)."""
    from .._domains import DOMAINS

    if key in GRID_AXES or key in RAMP_AXES:
        return "axis"
    if key in ("network", "out", "tension", "lambda_knots"):
        return str
    if key in CLI_SETTINGS:
        return bool
    kind = DOMAINS[NETWORK_SETTINGS.get(key, key)].kind
    return dict(real=float, int=int, bool=bool, choice=str)[kind]


def parse_values(name: str, spec) -> list[float]:
    """Values of a grid axis: `START:STOP:STEP` (STOP included), `a,b,c`, or one number
    (`vmjax._domains.parse_axis`, the one parser of grid axes)."""
    from .._domains import parse_axis

    return parse_axis(name, spec)


def add_sweep_parser(sub) -> None:
    S = argparse.SUPPRESS
    p = sub.add_parser(
        "sweep",
        help="run a parameter grid (healing-regime diagram)",
        description=(
            "Run every combination of a (gamma, p0, lambda_W) grid on one or more networks, "
            "batched and spread over all cores, writing runs.csv, traces.npz, sweep.json and the "
            "paper's figures to --out as runs complete. With no arguments: the paper's Fig. 4a "
            "grid (225-cell hexagonal tissue, one-cell wound, gamma=1.429, p0 2.90..3.80 step "
            "0.03, lambda_W 0..1.5 step 0.1, 496 runs to t=10 tau_mu, T1s on). Grid axes take "
            "START:STOP:STEP (STOP included), a,b,c or one value."
        ),
        argument_default=S,
    )
    p.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        help="one of the paper's setups (README): its values replace the defaults below",
    )
    p.add_argument("--config", metavar="FILE.toml", help="settings from a TOML file")
    add_network_flags(p, NETWORK_SETTINGS, suppress=True)
    p.add_argument("--gamma", help="gamma values (1.429)")
    p.add_argument("--p0", help="p0 values (2.90:3.80:0.03)")
    p.add_argument("--lambda-w", help="lambda_W values (0:1.5:0.1): the constant tension")
    add_tension_flags(p, axes=True)
    add_option_flags(p, [k for k in RUN_OPTIONS if k != "allow_unphysical"], "sweep", suppress=True)
    p.add_argument(
        "--slots",
        type=domain("--slots"),
        help="runs integrated at once (16 per device; 32 if adaptive)",
    )
    p.add_argument(
        "--steps-per-round",
        type=domain("--steps-per-round"),
        help="solver steps per batched call (128; adaptive 64)",
    )
    p.add_argument(
        "--devices", type=domain("--devices"), help="devices to use: CPU cores, or GPUs (all)"
    )
    p.add_argument("--out", help="output folder (runs/sweep)")
    p.add_argument("--resume", action="store_const", const=True, help="continue a sweep in --out")
    p.add_argument(
        "--no-figures",
        dest="figures",
        action="store_const",
        const=False,
        help="do not draw the figures",
    )
    p.add_argument(
        "--no-progress", dest="progress", action="store_const", const=False, help="no progress bar"
    )
    p.add_argument("--json", action="store_const", const=True, help="print a JSON summary")
    p.add_argument(
        "--allow-unphysical",
        action="store_const",
        const=True,
        help="accept grid values outside the model's physical ranges",
    )
    p.set_defaults(func=_cmd_sweep)


def _load_toml(path: str) -> dict:
    import tomllib

    from .._domains import DataError

    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise DataError(f"{path}: not valid TOML: {e}") from None
    if "sweep" in data and isinstance(data["sweep"], dict):
        data = data["sweep"]
    out = {}
    for k, v in data.items():
        key = k.replace("-", "_")
        if key == "no_t1":
            if not isinstance(v, bool):
                raise DataError(f"{path}: {k} must be true or false")
            key, v = "t1", not v
        if key not in DEFAULTS or key == "resume":
            raise DataError(f"{path}: unknown setting {k!r}")
        t = _setting_type(key)
        if t == "axis":
            if isinstance(v, bool) or not isinstance(v, (int, float, str, list)):
                raise DataError(f"{path}: {k} must be a number, a list or 'START:STOP:STEP'")
        elif t is bool and not isinstance(v, bool):
            raise DataError(f"{path}: {k} must be true or false")
        elif t is int and (isinstance(v, bool) or not isinstance(v, int)):
            raise DataError(f"{path}: {k} must be an integer")
        elif t is float and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise DataError(f"{path}: {k} must be a number")
        elif t is str and not isinstance(v, str):
            raise DataError(f"{path}: {k} must be a string")
        out[key] = v
    return out


def settings_from_args(args) -> dict:
    """The merged settings: defaults < preset < TOML config < command-line flags."""
    given = vars(args)
    s = dict(DEFAULTS)
    if given.get("preset"):
        s.update(PRESETS[given["preset"]])
    if given.get("config"):
        s.update(_load_toml(given["config"]))
    for k, v in given.items():
        if k in DEFAULTS:
            s[k] = v
    s["preset"] = given.get("preset")
    return s


def check_settings(s: dict) -> None:
    """Every merged setting (defaults, preset, TOML, flags) in its documented domain; the grid
    values in the model's physical ranges unless `allow_unphysical`.

    **Raises:** `vmjax.ArgumentError` naming the setting (the CLI shows it as its flag).
    """
    from .._domains import ArgumentError, check, parse_axis

    names = {**NETWORK_SETTINGS, **{k: k for k in RUN_OPTIONS + SWEEP_OPTIONS}}
    for key, dom in names.items():
        if s.get(key) is not None:
            try:
                s[key] = check(dom, s[key])
            except ArgumentError as e:
                raise ArgumentError(dom, s[key], e.allowed, e.hint) from None
    if s["network"] in ("hex", "voronoi") and s["wound_cells"] < 1:
        raise ArgumentError(
            "wound_cells",
            s["wound_cells"],
            "must be >= 1 for a generated network (a sweep needs a wound)",
        )
    if s["tension"] not in TENSION_KINDS:
        raise ArgumentError("tension", s["tension"], f"must be one of {', '.join(TENSION_KINDS)}")
    for key in grid_axes(s):
        for v in parse_axis(key, s[key]):
            check(key, v, unphysical=bool(s.get("allow_unphysical")))
    if s["devices"] is not None and not _accelerator_plugin() and s["devices"] > _cpus():
        # (Checked before JAX starts: the CPU's device count is set from this.)
        raise ArgumentError("devices", s["devices"], f"this machine has {_cpus()} CPU cores")


def _cpus() -> int:
    return os.cpu_count() or 1


def _accelerator_plugin() -> bool:
    """Whether a JAX accelerator plugin (CUDA, ROCm, TPU) is installed."""
    import importlib.util

    names = ("jax_cuda12_plugin", "jax_cuda13_plugin", "jax_rocm60_plugin", "libtpu")
    return any(importlib.util.find_spec(n) is not None for n in names)


TENSION_KINDS = ("constant", "ramp", "piecewise")


def grid_axes(s: dict) -> tuple[str, ...]:
    """The grid axes of the settings: gamma, p0 and lambda_W, or the ramp's four instead of
    lambda_W (`--tension ramp`), or gamma and p0 (`--tension piecewise`).

    **Raises:** `vmjax.ArgumentError` for a tension setting that does not apply, or is
    missing."""
    from .._domains import ArgumentError

    kind = s["tension"]
    given = [k for k in RAMP_AXES if s.get(k) is not None]
    if kind != "ramp" and given:
        raise ArgumentError(given[0], s[given[0]], "applies to --tension ramp only")
    if kind != "piecewise" and s.get("lambda_knots") is not None:
        raise ArgumentError(
            "lambda_knots", s["lambda_knots"], "applies to --tension piecewise only"
        )
    if kind == "constant":
        return GRID_AXES
    if kind == "piecewise" and s.get("lambda_knots") is None:
        raise ArgumentError("tension", kind, "needs --lambda-knots T:V,T:V,...")
    missing = [flag(k) for k in RAMP_AXES if s.get(k) is None]
    if kind == "ramp" and missing:
        raise ArgumentError("tension", kind, f"needs {', '.join(missing)}")
    return ("gamma", "p0") + (RAMP_AXES if kind == "ramp" else ())


def sweep_grid(s: dict) -> dict:
    """The `vmjax.sweep` grid of the settings (`grid_axes`; a piecewise profile as the one value
    of lambda_W)."""
    from .._domains import parse_axis

    grid = {k: parse_axis(k, s[k]) for k in grid_axes(s)}
    if s["tension"] == "piecewise":
        grid["lambda_w"] = [parse_knots(s["lambda_knots"])]
    return grid


def _networks(s, params_for_relax):
    """The wounded networks of the settings (`vmjax.sweeps.build_networks`, the one builder):
    a network whose relaxation before wounding fails has its runs recorded as failed."""
    from ..sweeps import NetworkSpec, build_networks

    spec = NetworkSpec(**{k: s[k] for k in ("network", *NETWORK_SETTINGS)})
    relax = {k: s[k] for k in ("t1", "solver", "dt", "dtype", "invalid_tissue", "allow_unphysical")}
    return spec, build_networks(spec, params_for_relax, relax, on_relax_failure="record")


def _has_sweep(out: str) -> bool:
    import glob

    return os.path.exists(os.path.join(out, "runs.csv")) or bool(
        glob.glob(os.path.join(out, "process-*", "runs.csv"))
    )


def _cmd_sweep(args) -> int:
    s = settings_from_args(args)
    from .._domains import ArgumentError

    check_settings(s)
    grid = sweep_grid(s)
    if s["resume"] and not _has_sweep(s["out"]):
        raise ArgumentError(
            "resume",
            True,
            f"{s['out']} holds no sweep to resume (no runs.csv)",
            "drop --resume to start one there",
        )
    check_writable(s["out"], "sweep")
    set_cpu_devices(s["devices"] or os.cpu_count() or 1)
    enable_compilation_cache()
    import jax

    import vmjax

    relax_params = vmjax.Params(grid["gamma"][0], float(np.median(grid["p0"])), 0.0)
    spec, tissues = _networks(s, relax_params)
    devices = jax.local_devices()
    if s["devices"] is not None:
        if s["devices"] > len(devices):
            kind = devices[0].platform.upper()
            raise ArgumentError("devices", s["devices"], f"this machine has {len(devices)} {kind}s")
        devices = devices[: s["devices"]]
    warm = None
    if s["figures"] and devices[0].platform != "cpu":
        # On an accelerator the host's cores are free while it runs: do the figures' one-time
        # set-up (matplotlib, fonts, the mean-field functions) meanwhile. Not on a CPU, where
        # the devices are the cores (measured: it slowed the sweep by as much as it saved).
        import threading

        from ..analysis import prepare_sweep_figures

        warm = threading.Thread(target=prepare_sweep_figures, daemon=True)
        warm.start()
    result = vmjax.sweep(
        tissues,
        grid,
        slots=s["slots"],
        steps_per_round=s["steps_per_round"],
        devices=devices,
        out=s["out"],
        resume=bool(s["resume"]),
        progress=bool(s["progress"]),
        provenance=dict(spec.as_dict(), preset=s["preset"]),
        **{k: s[k] for k in RUN_OPTIONS},
    )
    figures, skipped = {}, {}
    if warm is not None:
        warm.join()
    if s["figures"] and len(result):
        from ..analysis import sweep_figures

        fig = sweep_figures(result.table, result.t, result.perimeter, result.out)
        figures = {k: str(v) for k, v in fig.paths.items()}
        skipped = dict(fig.skipped)
    counts = result.counts()
    if s["json"]:
        json.dump(
            dict(
                out=result.out,
                n_runs=len(result),
                outcomes=counts,
                figures=figures,
                figures_skipped=skipped,
                config=result.config,
            ),
            sys.stdout,
            default=str,
        )
        sys.stdout.write("\n")
    else:
        print(f"{len(result)} runs: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
        print(f"wrote {result.out}/runs.csv, traces.npz, sweep.json")
        if figures:
            print("figures: " + ", ".join(os.path.basename(p) for p in figures.values()))
        for k, why in skipped.items():
            print(f"figure {k} not drawn: {why}")
    return 0 if len(result) else 1
