"""Every `vmjax ...` command of the README runs as written and succeeds (exit status 0), in order,
in one scratch folder, with the input files the README names made the way it says (a label
image, a TOML file, a network file, a fit's curve made like the README's Python example).
Slow: it runs every command for real (the quick start's `vmjax simulate`, the Fig. 4a sweep,
the Voronoi preset, `vmjax reproduce`, fits, animations...)."""

import os
import shlex
import shutil
import subprocess
import sys

import numpy as np
import pytest
from test_readme import BASH, DATA

pytestmark = pytest.mark.slow


def _commands() -> list[str]:
    out = []
    for block in BASH:
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split("  #")[0].strip()
            for part in line.split("&&"):
                part = part.strip()
                if part.startswith("vmjax "):
                    out.append(part)
    return out


def _inputs(folder) -> None:
    """The files the README's commands read, made as the README describes them."""
    import vmjax

    # A label image (one integer per cell), as `notebooks/06_image_wound.py` makes one.
    rng = np.random.default_rng(0)
    seeds = rng.uniform(0, 200, size=(60, 2))
    yy, xx = np.mgrid[0:200, 0:200]
    d = (yy[..., None] - seeds[:, 1]) ** 2 + (xx[..., None] - seeds[:, 0]) ** 2
    np.save(folder / "my_labels.npy", (np.argmin(d, axis=-1) + 1).astype(np.int32))
    (folder / "my_sweep.toml").write_text(
        '[sweep]\np0 = "3.4:3.7:0.1"\nlambda_w = [0.3, 0.8]\nrows = 9\ncols = 9\nt_max = 5\n'
    )
    vmjax.hexagonal_tissue(9, 9).save(folder / "my_tissue.json")
    # The fitting example's curve: a 64-cell Voronoi wound, 1% noise, as a CSV.
    tissue64 = vmjax.make_wound(vmjax.voronoi_tissue(64, 1), 1)
    run = vmjax.simulate(tissue64, vmjax.Params(1.0, 3.55, 0.7), 5.0, rtol=1e-8, atol=1e-10)
    t = np.linspace(0.0, 0.95 * run.closure_time, 30)
    y = np.interp(t, run.t, run.wound_perimeter) * (1 + 0.01 * rng.standard_normal(30))
    rows = "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in zip(t, y))
    (folder / "curve.csv").write_text("t,perimeter\n" + rows + "\n")
    # The laboratory curve: `notebooks/08_fit_a_recoil.py`'s (a ramp, seconds and um^2, 2% noise).
    params = vmjax.Params(1.0, 3.5, vmjax.Ramp(0.0, 1.5, 0.5, 0.2))
    run = vmjax.simulate(tissue64, params, 4.0, rtol=1e-10, atol=1e-12)
    t = np.linspace(0.0, 0.95 * run.closure_time, 20)
    exact = vmjax.simulate(tissue64, params, 4.0, rtol=1e-10, atol=1e-12, save_ts=t)
    area = np.interp(t, exact.t, exact.wound_area) * 25.0
    area = area * (1 + 0.02 * np.random.default_rng(1).standard_normal(area.size))
    rows = "\n".join(f"{float(a)!r},{float(b)!r}" for a, b in zip(t * 30.0, area))
    (folder / "recoil.csv").write_text("t,area\n" + rows + "\n")
    for name, source in DATA.items():
        if source.exists():
            shutil.copy(source, folder / name)


def test_every_readme_command_runs(tmp_path):
    _inputs(tmp_path)
    env = dict(os.environ, VMJAX_CACHE="1", VMJAX_CACHE_DIR=str(tmp_path / "cache"))
    failed = []
    for line in _commands():
        if any(name in line for name in DATA) and not any((tmp_path / n).exists() for n in DATA):
            continue  # needs data from outside the repository
        argv = [sys.executable, "-m", "vmjax.cli._main", *shlex.split(line)[1:]]
        r = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True)
        if r.returncode != 0:
            failed.append((line, r.returncode, r.stderr[-600:]))
    assert not failed, "\n\n".join(f"{c}\n  exit {rc}\n{err}" for c, rc, err in failed)
