"""`vmjax sweep`: a parameter grid over one or more networks, from flags, a TOML file or a preset.

Settings are merged in this order, later winning: built-in defaults, `--preset`, `--config`
(TOML, keys as the long flags with `_` or `-`), then the flags given on the command line.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

import numpy as np

from ._common import check_writable, enable_compilation_cache, set_cpu_devices

__all__ = ["add_sweep_parser", "parse_values", "PRESETS"]

DEFAULTS = dict(
    network="hex",
    rows=15,
    cols=15,
    n_cells=225,
    n_networks=1,
    seed=0,
    lloyd=5,
    preferred_area="mean",
    wound_cells=1,
    relax_time=0.0,
    gamma="1.429",
    p0="2.90:3.80:0.03",
    lambda_w="0:1.5:0.1",
    t_max=10.0,
    t1=True,
    l_min=None,
    l_new=None,
    solver="euler",
    dt=0.01,
    rtol=None,
    atol=None,
    save_every=0.1,
    closure_ratio=1.0 / 64.0,
    open_ratio=2.0,
    measure="area",
    slots=None,
    steps_per_round=None,
    devices=None,
    dtype="float64",
    out="runs/sweep",
    resume=False,
    figures=True,
    progress=True,
    json=False,
    allow_unphysical=False,
    invalid_tissue="fail",
)

_VORONOI = dict(
    network="voronoi",
    n_cells=225,
    n_networks=10,
    wound_cells=1,
    gamma="1.84",
    p0="3.00:3.80:0.05",
    lambda_w="0:1.5:0.1",
    relax_time=2.5,
)
_HEX = dict(network="hex", rows=15, cols=15, gamma="1.429", p0="2.90:3.80:0.03")
#: The paper's setups (Sec. 3). lambda_W ranges are vmjax's choice: they bracket the mean-field
#: closure threshold lambda_clo(p0), which grows like sqrt(N_W).
PRESETS = {
    "hex-nw1": dict(_HEX, wound_cells=1, lambda_w="0:1.5:0.1", t1=True),
    "hex-nw1-no-t1": dict(_HEX, wound_cells=1, lambda_w="0:1.5:0.1", t1=False),
    "hex-nw10": dict(_HEX, wound_cells=10, lambda_w="0:4.0:0.2", t1=True),
    "hex-nw10-no-t1": dict(_HEX, wound_cells=10, lambda_w="0:4.0:0.2", t1=False),
    "voronoi-nw1": dict(_VORONOI, t1=True),
    "voronoi-nw1-no-t1": dict(_VORONOI, t1=False),
}

_TYPES = dict(
    network=str,
    rows=int,
    cols=int,
    n_cells=int,
    n_networks=int,
    seed=int,
    lloyd=int,
    preferred_area=str,
    wound_cells=int,
    relax_time=float,
    gamma=str,
    p0=str,
    lambda_w=str,
    t_max=float,
    t1=bool,
    l_min=float,
    l_new=float,
    solver=str,
    dt=float,
    rtol=float,
    atol=float,
    save_every=float,
    closure_ratio=float,
    open_ratio=float,
    measure=str,
    slots=int,
    steps_per_round=int,
    devices=int,
    dtype=str,
    out=str,
    resume=bool,
    figures=bool,
    progress=bool,
    json=bool,
    allow_unphysical=bool,
    invalid_tissue=str,
)


def parse_values(name: str, spec) -> list[float]:
    """Values of a grid axis: `START:STOP:STEP` (STOP included), `a,b,c`, or one number.

    `2.90:3.80:0.03` gives the 31 values 2.90, 2.93, ..., 3.80 (rounded to 12 significant
    digits, so that 3.80 is hit exactly despite floating-point steps).
    """
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        vals = [float(spec)]
    elif isinstance(spec, (list, tuple)):
        vals = [_number(name, v) for v in spec]
    else:
        s = str(spec).strip()
        if ":" in s:
            parts = s.split(":")
            if len(parts) != 3:
                raise ValueError(f"--{_flag(name)} {s!r}: use START:STOP:STEP, a,b,c or a number")
            start, stop, step = (_number(name, p) for p in parts)
            if step <= 0:
                raise ValueError(f"--{_flag(name)} {s!r}: STEP must be > 0")
            if stop < start:
                raise ValueError(f"--{_flag(name)} {s!r}: STOP must be >= START")
            n = int(math.floor((stop - start) / step + 1e-9))
            if n > 1_000_000:
                raise ValueError(f"--{_flag(name)} {s!r} has more than a million values")
            # 12 significant digits remove the round-off of start + i * step (3.8000000000000003)
            vals = [float(f"{start + i * step:.12g}") for i in range(n + 1)]
        else:
            items = s.split(",")
            if any(p.strip() == "" for p in items):
                raise ValueError(f"--{_flag(name)} {s!r}: an empty item (a stray comma?)")
            vals = [_number(name, p) for p in items]
    if not vals:
        raise ValueError(f"--{_flag(name)} is empty")
    return vals


def _number(name, v) -> float:
    if isinstance(v, bool):
        raise ValueError(f"--{_flag(name)}: {v!r} is not a number")
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"--{_flag(name)}: {v!r} is not a number") from None
    if not math.isfinite(f):
        raise ValueError(f"--{_flag(name)}: {v!r} is not finite")
    return f


def _flag(name: str) -> str:
    return name.replace("_", "-")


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
    p.add_argument("--network", help="'hex', 'voronoi' or a network file (default hex)")
    p.add_argument("--rows", type=int, help="hex rows (15)")
    p.add_argument("--cols", type=int, help="hex columns (15)")
    p.add_argument("--n-cells", type=int, help="voronoi: cells per network (225)")
    p.add_argument("--n-networks", type=int, help="voronoi: number of networks (1; preset 10)")
    p.add_argument("--seed", type=int, help="voronoi: seed of the first network (0; then +1...)")
    p.add_argument("--lloyd", type=int, help="voronoi: Lloyd iterations (5)")
    p.add_argument("--preferred-area", choices=("mean", "own"), help="voronoi: A0 (mean)")
    p.add_argument("--wound-cells", type=int, help="N_W, cells removed at the centre (1)")
    p.add_argument("--relax-time", type=float, help="relax before wounding, tau_mu (0)")
    p.add_argument("--gamma", help="gamma values (1.429)")
    p.add_argument("--p0", help="p0 values (2.90:3.80:0.03)")
    p.add_argument("--lambda-w", help="lambda_W values (0:1.5:0.1)")
    p.add_argument("--t-max", type=float, help="final time, tau_mu (10)")
    t1 = p.add_mutually_exclusive_group()
    t1.add_argument("--t1", dest="t1", action="store_const", const=True, help="T1s on (default)")
    t1.add_argument("--no-t1", dest="t1", action="store_const", const=False, help="T1s off")
    p.add_argument("--l-min", type=float, help="T1 threshold length, sqrt(A0) (0.0282)")
    p.add_argument("--l-new", type=float, help="new edge length after a T1, sqrt(A0) (0.0489)")
    p.add_argument("--solver", choices=("euler", "bosh3", "tsit5"), help="integrator (euler)")
    p.add_argument("--dt", type=float, help="Euler step, tau_mu (0.01)")
    p.add_argument("--rtol", type=float, help="adaptive solvers: rtol (1e-5; float32 1e-4)")
    p.add_argument("--atol", type=float, help="adaptive solvers: atol (1e-7; float32 1e-6)")
    p.add_argument("--save-every", type=float, help="trace spacing, tau_mu (0.1)")
    p.add_argument("--closure-ratio", type=float, help="closed below this x initial (1/64)")
    p.add_argument("--open-ratio", type=float, help="open above this x initial (2)")
    p.add_argument("--measure", choices=("area", "perimeter"), help="wound measure (area)")
    p.add_argument(
        "--slots", type=int, help="runs integrated at once (16 per device; 32 if adaptive)"
    )
    p.add_argument(
        "--steps-per-round", type=int, help="solver steps per batched call (128; adaptive 64)"
    )
    p.add_argument("--devices", type=int, help="devices to use: CPU cores, or GPUs (all)")
    p.add_argument("--dtype", choices=("float64", "float32"), help="precision (float64)")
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
    p.add_argument(
        "--invalid-tissue",
        choices=("fail", "continue", "ignore"),
        help="when a cell folds: fail the run (default), continue, or ignore (no watch)",
    )
    p.set_defaults(func=_cmd_sweep)


def _load_toml(path: str) -> dict:
    import tomllib

    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{path}: not valid TOML: {e}") from None
    if "sweep" in data and isinstance(data["sweep"], dict):
        data = data["sweep"]
    out = {}
    for k, v in data.items():
        key = k.replace("-", "_")
        if key == "no_t1":
            if not isinstance(v, bool):
                raise ValueError(f"{path}: {k} must be true or false")
            key, v = "t1", not v
        if key not in _TYPES or key in ("resume",):
            raise ValueError(f"{path}: unknown setting {k!r}")
        t = _TYPES[key]
        if key in ("gamma", "p0", "lambda_w"):
            if isinstance(v, bool) or not isinstance(v, (int, float, str, list)):
                raise ValueError(f"{path}: {k} must be a number, a list or 'START:STOP:STEP'")
        elif t is bool and not isinstance(v, bool):
            raise ValueError(f"{path}: {k} must be true or false")
        elif t is int and (isinstance(v, bool) or not isinstance(v, int)):
            raise ValueError(f"{path}: {k} must be an integer")
        elif t is float and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise ValueError(f"{path}: {k} must be a number")
        elif t is str and not isinstance(v, str):
            raise ValueError(f"{path}: {k} must be a string")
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


#: The settings checked against the API's domains (`vmjax._domains`), by API name.
_DOMAIN_OF = dict(
    rows="rows",
    cols="cols",
    n_cells="n_cells",
    n_networks="n_networks",
    seed="seed",
    lloyd="lloyd_iterations",
    wound_cells="wound_cells",
    relax_time="t_relax",
    t_max="t_max",
    l_min="l_min",
    l_new="l_new",
    dt="dt",
    rtol="rtol",
    atol="atol",
    save_every="save_every",
    closure_ratio="closure_ratio",
    open_ratio="open_ratio",
    slots="slots",
    steps_per_round="steps_per_round",
    devices="devices",
)


def check_settings(s: dict) -> None:
    """Every merged setting (defaults, preset, TOML, flags) in its documented domain; the grid
    values in the model's physical ranges unless `allow_unphysical`.

    **Raises:** `vmjax.ArgumentError` naming the setting (the CLI shows it as its flag).
    """
    from .._domains import ArgumentError, check

    for key, dom in _DOMAIN_OF.items():
        if s.get(key) is not None:
            try:
                s[key] = check(key, s[key], domain=dom)
            except ArgumentError as e:
                raise ArgumentError(key, s[key], e.allowed, e.hint) from None
    if s["wound_cells"] < 1:
        raise ArgumentError("wound_cells", s["wound_cells"], "must be >= 1 (a sweep needs a wound)")
    for key in ("gamma", "p0", "lambda_w"):
        for v in parse_values(key, s[key]):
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


def _networks(s, params_for_relax):
    import vmjax

    net = s["network"]
    out = []
    if net == "hex":
        base = [("hex", vmjax.hexagonal_tissue(s["rows"], s["cols"]), -1)]
    elif net == "voronoi":
        base = [
            (
                f"voronoi-{seed}",
                vmjax.voronoi_tissue(
                    s["n_cells"],
                    seed,
                    lloyd_iterations=s["lloyd"],
                    preferred_area=s["preferred_area"],
                ),
                seed,
            )
            for seed in range(s["seed"], s["seed"] + s["n_networks"])
        ]
    elif os.path.exists(net) or net.endswith(".json"):
        tissue = vmjax.load_tissue(net)
        name = os.path.splitext(os.path.basename(net))[0]
        if tissue.has_wound:
            if s["relax_time"] > 0:
                raise ValueError(
                    f"--network {net}: --relax-time relaxes the intact tissue before wounding, "
                    "and this file is already wounded: give an intact network, or drop "
                    "--relax-time to sweep the wounded file as it is"
                )
            return [vmjax.NamedTissue(name, tissue)]
        base = [(name, tissue, -1)]
    else:
        raise ValueError(
            f"--network {net!r}: unknown network; use 'hex', 'voronoi' or a network file"
        )
    for name, tissue, seed in base:
        if s["relax_time"] > 0:
            tissue = vmjax.relax(tissue, params_for_relax, s["relax_time"], t1=bool(s["t1"]))
        out.append(vmjax.NamedTissue(name, vmjax.make_wound(tissue, s["wound_cells"]), seed))
    return out


def _has_sweep(out: str) -> bool:
    import glob

    return os.path.exists(os.path.join(out, "runs.csv")) or bool(
        glob.glob(os.path.join(out, "process-*", "runs.csv"))
    )


def _cmd_sweep(args) -> int:
    s = settings_from_args(args)
    from .._domains import ArgumentError

    check_settings(s)
    grid = {k: parse_values(k, s[k]) for k in ("gamma", "p0", "lambda_w")}
    if s["resume"] and not _has_sweep(s["out"]):
        raise ValueError(
            f"--resume: {s['out']} holds no sweep to resume (no runs.csv); drop --resume to "
            "start one there"
        )
    check_writable(s["out"])
    set_cpu_devices(s["devices"] or os.cpu_count() or 1)
    enable_compilation_cache()
    import jax

    import vmjax

    kwargs = {}
    for k in ("l_min", "l_new"):
        if s[k] is not None:
            kwargs[k] = s[k]
    relax_params = vmjax.Params(grid["gamma"][0], float(np.median(grid["p0"])), 0.0)
    tissues = _networks(s, relax_params)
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
        s["t_max"],
        t1=bool(s["t1"]),
        solver=s["solver"],
        dt=s["dt"],
        rtol=s["rtol"],
        atol=s["atol"],
        save_every=s["save_every"],
        closure_ratio=s["closure_ratio"],
        open_ratio=s["open_ratio"],
        measure=s["measure"],
        slots=s["slots"],
        steps_per_round=s["steps_per_round"],
        devices=devices,
        out=s["out"],
        resume=bool(s["resume"]),
        progress=bool(s["progress"]),
        dtype=s["dtype"],
        allow_unphysical=bool(s["allow_unphysical"]),
        invalid_tissue=s["invalid_tissue"],
        provenance={
            k: s[k]
            for k in (
                "preset",
                "network",
                "rows",
                "cols",
                "n_cells",
                "n_networks",
                "seed",
                "lloyd",
                "preferred_area",
                "wound_cells",
                "relax_time",
            )
        },
        **kwargs,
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
