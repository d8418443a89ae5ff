"""`vmjax network from-image` and `vmjax network show`, and `--network FILE` with their output."""

import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import vmjax
from vmjax.cli import main

pytest.importorskip("skimage", reason="image import needs the images extra: vmjax[images]")
import tifffile  # noqa: E402
from skimage.draw import polygon as draw_polygon  # noqa: E402
from skimage.segmentation import find_boundaries  # noqa: E402


@pytest.fixture(scope="module")
def images(tmp_path_factory):
    """A 49-cell Voronoi tissue as a label image (.npy) and as a 0/1 16-bit skeleton (.tif)."""
    t = vmjax.voronoi_tissue(49, 3)
    ppu, margin = 30, 15
    L = 7.0
    n = int(L * ppu) + 2 * margin
    lab = np.zeros((n, n), np.int32)
    for k, c in enumerate(t.cells):
        xy = t.vertices[list(c)]
        rows, cols = margin + (L - xy[:, 1]) * ppu - 0.5, margin + xy[:, 0] * ppu - 0.5
        rr, cc = draw_polygon(rows, cols, lab.shape)
        lab[rr, cc] = k + 1
    d = tmp_path_factory.mktemp("images")
    np.save(d / "labels.npy", lab)
    tifffile.imwrite(d / "skeleton.tif", find_boundaries(lab, mode="inner").astype(np.uint16))
    return d


def test_from_image_labels_writes_tissue_and_plot(images, tmp_path, capsys):
    out, png = tmp_path / "tissue.json", tmp_path / "tissue.png"
    rc = main(
        [
            "network",
            "from-image",
            str(images / "labels.npy"),
            "--kind",
            "labels",
            "--pixel-size",
            "0.2",
            "--wound-cells",
            "1",
            "--out",
            str(out),
            "--plot",
            str(png),
            "--json",
        ]
    )
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["n_cells"] == 48 and s["n_wound_cells"] == 1 and s["pixel_size"] == 0.2
    t = vmjax.load_tissue(out)
    assert t.has_wound and t.metadata["pixel_size"] == 0.2
    assert np.allclose(t.A0, t.cell_areas())  # each cell's own area, by default
    assert t.metadata["source"] == str(images / "labels.npy")
    assert png.stat().st_size > 10_000


def test_from_image_skeleton_wound_at_and_show(images, tmp_path, capsys):
    out = tmp_path / "skel.json"
    rc = main(
        [
            "network",
            "from-image",
            str(images / "skeleton.tif"),
            "--kind",
            "skeleton",
            "--wound-at",
            "120,120",
            "--wound-cells",
            "2",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "47 cells" in text and "wrote" in text
    t = vmjax.load_tissue(out)
    assert t.n_wound_cells == 2 and len(t.metadata["wound_labels"]) == 2
    png = tmp_path / "show.png"
    rc = main(
        ["network", "show", str(out), "--image", str(images / "skeleton.tif"), "--plot", str(png)]
    )
    assert rc == 0 and png.stat().st_size > 10_000
    assert "47 cells" in capsys.readouterr().out
    # Any tissue file, without an image.
    plain = tmp_path / "hex.json"
    vmjax.hexagonal_tissue(4, 4).save(plain)
    assert main(["network", "show", str(plain), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_cells"] == 16


def test_simulate_accepts_the_imported_network(images, tmp_path, capsys):
    out = tmp_path / "tissue.json"
    args = ["network", "from-image", str(images / "labels.npy"), "--kind", "labels"]
    assert main([*args, "--preferred-area", "own", "--out", str(out)]) == 0
    capsys.readouterr()
    rc = main(
        ["simulate", "--network", str(out), "--gamma", "1", "--p0", "3.6", "--lambda-w", "0.5"]
        + ["--t-max", "0.3", "--json"]
    )
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["config"]["n_cells"] == 48  # 49 imported, one the wound


@pytest.mark.parametrize(
    "make, args, needle",
    [
        (None, ["missing.tif", "--kind", "skeleton"], "no such image file"),
        (lambda p: p.write_bytes(b"junk"), ["bad.png", "--kind", "labels"], "cannot read"),
        (lambda p: np.save(p, np.full((9, 9), 0.5)), ["float.npy", "--kind", "labels"], "whole"),
        (
            lambda p: np.save(p, np.zeros((9, 9), np.uint8)),
            ["z.npy", "--kind", "skeleton"],
            "empty",
        ),
        (None, ["x.npy"], "--kind"),
        (None, ["x.npy", "--kind", "labels", "--wound-at", "3"], "--wound-at"),
    ],
)
def test_bad_inputs_are_one_line(tmp_path, capsys, make, args, needle):
    if make:
        make(tmp_path / args[0])
    args = [str(tmp_path / args[0]), *args[1:]]
    rc = main(["network", "from-image", *args, "--out", str(tmp_path / "o.json")])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("vmjax: error:") and needle in err and len(err.strip().splitlines()) == 1


def test_bad_image_from_a_shell_has_no_traceback(tmp_path):
    bad = tmp_path / "bad.tif"
    bad.write_bytes(b"II*\x00garbage")
    r = subprocess.run(
        [sys.executable, "-m", "vmjax.cli", "network", "from-image", str(bad), "--kind", "labels"]
        + ["--out", str(tmp_path / "o.json")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and r.stderr.startswith("vmjax: error:")
    assert "bad.tif" in r.stderr


# Real data under their own licences, outside the repository (never copied into it).
DATA = pathlib.Path(
    os.environ.get(
        "VMJAX_TEST_DATA", pathlib.Path(__file__).resolve().parents[3] / "shared" / "data"
    )
)
EPITOOLS = DATA / "epitools-skeleton" / "Outline_0_000.tif"
WINGDISC = DATA / "pyvertexmodel-wingdisc150" / "wing_disc_150.mat"


def _import_epitools(tmp_path, capsys, *flags):
    out = tmp_path / "tissue.json"
    argv = ["network", "from-image", str(EPITOOLS), "--kind", "skeleton", "--out", str(out)]
    assert main([*argv, *flags]) == 0
    capsys.readouterr()
    return out


def _simulate(capsys, network, *flags, rc=0):
    got = main(["simulate", "--network", str(network), *flags, "--json"])
    s = json.loads(capsys.readouterr().out)
    assert got == rc, s
    return s


@pytest.mark.slow
@pytest.mark.skipif(not EPITOOLS.exists(), reason=f"EpiTools skeleton not found at {EPITOOLS}")
@pytest.mark.skipif(not WINGDISC.exists(), reason=f"wing-disc geometry not found at {WINGDISC}")
def test_real_segmented_tissues_simulate_with_every_default(tmp_path, capsys):
    """Issue 17: imported with every default and simulated with every default of `simulate`
    (t_max 10), intact and with a one-cell wound, the EpiTools tissue and the wing disc run
    with status ok (each cell's own area its A0: docs/images.md).
    `python -m pytest -m slow tests/cli/test_cli_network.py -k every_default` (~1 min)."""
    wingdisc = tmp_path / "wingdisc.json"
    vmjax.mesh.from_pyvertexmodel(WINGDISC).save(wingdisc)
    for network in (_import_epitools(tmp_path, capsys), wingdisc):
        for wound, outcome in (("0", "none"), ("1", "closed")):
            s = _simulate(capsys, network, "--wound-cells", wound)
            assert s["status"] == "ok" and s["outcome"] == outcome, (network, s["status"])
    # The old default, A0 = the mean area: a cell loses its star shape at once.
    mean = _import_epitools(tmp_path, capsys, "--preferred-area", "mean")
    s = _simulate(capsys, mean, "--wound-cells", "0", rc=1)
    assert s["outcome"] == "failed" and s["t_final"] < 0.1 and "star" in s["status"]
