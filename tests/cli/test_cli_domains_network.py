"""Table-driven: `vmjax network from-image` and `vmjax network show` given hostile inputs (files
that are no image or too large, flags outside their domain or for the other kind of image,
outputs that cannot be written) exit 2 with one line naming the input, before anything is
written (issue 21)."""

import os

import numpy as np
import pytest
from helpers import assert_one_line_error

import vmjax
from vmjax.cli import main
from vmjax.mesh import _image_io

pytest.importorskip("skimage", reason="image import needs the images extra: vmjax[images]")
import tifffile  # noqa: E402
from image_files import big_npy, big_png, big_tiff  # noqa: E402
from PIL import Image  # noqa: E402
from skimage.draw import polygon as draw_polygon  # noqa: E402
from skimage.segmentation import find_boundaries  # noqa: E402


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A 25-cell label image (.npy, .png) and its skeleton (.tif), hostile files beside them,
    and two tissue files (one imported from the label image)."""
    d = tmp_path_factory.mktemp("hostile")
    t = vmjax.voronoi_tissue(25, 2)
    ppu, margin, side = 20, 10, 5.0
    n = int(side * ppu) + 2 * margin
    lab = np.zeros((n, n), np.int32)
    for k, c in enumerate(t.cells):
        xy = t.vertices[list(c)]
        rows, cols = margin + (side - xy[:, 1]) * ppu - 0.5, margin + xy[:, 0] * ppu - 0.5
        rr, cc = draw_polygon(rows, cols, lab.shape)
        lab[rr, cc] = k + 1
    np.save(d / "labels.npy", lab)
    Image.fromarray(lab.astype(np.uint8)).save(d / "labels.png")
    tifffile.imwrite(d / "skeleton.tif", find_boundaries(lab, mode="inner").astype(np.uint8))
    (d / "empty.npy").write_bytes(b"")
    (d / "empty.tif").write_bytes(b"")
    (d / "text.npy").write_text("1 2 3\n4 5 6\n")
    (d / "notes.txt").write_text("not an image\n")
    np.save(d / "one.npy", np.array([[7]]))
    np.save(d / "scalar.npy", np.array(3))
    np.save(d / "object.npy", np.array([[1, None]], dtype=object), allow_pickle=True)
    np.save(d / "stack.npy", np.stack([lab] * 3))
    tifffile.imwrite(
        d / "stack.tif", np.stack([lab] * 3).astype(np.uint16), photometric="minisblack"
    )
    np.save(d / "zeros.npy", np.zeros((50, 50), np.int32))
    np.save(d / "one_label.npy", np.pad(np.ones((20, 20), np.int32), 5))
    np.save(d / "negative.npy", -lab)
    np.save(d / "fractional.npy", lab + 0.5)
    np.save(d / "binary.npy", lab > 3)
    np.save(d / "renamed.npy", lab)
    os.replace(d / "renamed.npy", d / "npy_named.png")
    big_npy(d / "big.npy")
    big_tiff(d / "big.tif")
    big_png(d / "big.png")
    (d / "folder").mkdir()
    (d / "a_file").write_text("x")
    vmjax.hexagonal_tissue(3, 3).save(d / "hex.json")
    vmjax.from_label_image(lab).save(d / "imported.json")
    return d


@pytest.fixture(autouse=True)
def eight_gib(monkeypatch):
    """The memory guard sees 8 GiB available on every machine."""
    monkeypatch.setattr(_image_io, "memory_available", lambda: 8 * 2**30)


L, S = ["--kind", "labels"], ["--kind", "skeleton"]
LAB = ["labels.npy", *L]

#: (id, arguments after `network from-image` (file names in the fixture's folder), the word
#: that the one line must contain).
FROM_IMAGE = [
    ("missing file", ["missing.npy", *L], "missing.npy: no such image file"),
    ("a folder", ["folder", *L], "folder: is a folder, not an image file"),
    ("empty .npy", ["empty.npy", *L], "empty.npy: the file is empty"),
    ("empty .tif", ["empty.tif", *S], "empty.tif: the file is empty"),
    ("text named .npy", ["text.npy", *L], "text.npy: not a NumPy .npy file"),
    ("text named .txt", ["notes.txt", *L], "notes.txt: cannot read it as an image"),
    (".npy named .png", ["npy_named.png", *L], "name it .npy"),
    ("1 x 1 .npy", ["one.npy", *L], "one.npy: a 1 x 1 px image is too small"),
    ("0-d .npy", ["scalar.npy", *L], "scalar.npy: the array holds a single number"),
    ("pickled .npy", ["object.npy", *L], "object.npy: the array holds Python objects"),
    ("3-D .npy", ["stack.npy", *L], "stack.npy: an array of shape (3, 120, 120) is not one 2-D"),
    ("3-D .tif", ["stack.tif", *S], "stack.tif: an array of shape (3, 120, 120) is not one 2-D"),
    ("all-zero labels", ["zeros.npy", *L], "zeros.npy: the image has no cells"),
    ("all-zero skeleton", ["zeros.npy", *S], "zeros.npy: the image is empty"),
    ("one-label image", ["one_label.npy", *L], "one_label.npy: the image has one label"),
    ("negative labels", ["negative.npy", *L], "negative.npy: labels must be >= 0"),
    ("float labels", ["fractional.npy", *L], "fractional.npy: labels must be whole numbers"),
    ("binary labels", ["binary.npy", *L], "binary.npy: a binary (boolean) image"),
    ("labels as skeleton", ["labels.npy", *S], "labels.npy: no closed cells"),
    ("skeleton as labels", ["skeleton.tif", *L], "skeleton.tif: the image has one label"),
    ("20000^2 .npy", ["big.npy", *L], "big.npy: a 20000 x 20000 px image would need about"),
    ("20000^2 .tif", ["big.tif", *L], "big.tif: a 20000 x 20000 px image would need about"),
    ("20000^2 .png", ["big.png", *S], "big.png: a 20000 x 20000 px image would need about"),
    ("--kind", ["labels.npy", "--kind", "mask"], "--kind"),
    ("--pixel-size huge", [*LAB, "--pixel-size", "1e308"], "--pixel-size 1e+308"),
    ("--pixel-size negative", [*LAB, "--pixel-size", "-1"], "--pixel-size -1"),
    ("--pixel-size zero", [*LAB, "--pixel-size", "0"], "--pixel-size 0"),
    ("--pixel-size nan", [*LAB, "--pixel-size", "nan"], "--pixel-size"),
    ("--min-area huge", [*LAB, "--min-area", "1e308"], "--min-area 1e+308"),
    ("--min-area negative", [*LAB, "--min-area", "-1"], "--min-area -1"),
    ("--min-area empty", [*LAB, "--min-area", ""], "--min-area"),
    ("--wound-cells huge", [*LAB, "--wound-cells", "1000000000000"], "--wound-cells 1000000000000"),
    ("--wound-cells too many", [*LAB, "--wound-cells", "60"], "--wound-cells 60"),
    ("--wound-cells zero", [*LAB, "--wound-cells", "0"], "--wound-cells"),
    ("--wound-at huge", [*LAB, "--wound-at", "1e300,5"], "--wound-at"),
    ("--wound-at nan", [*LAB, "--wound-at", "nan,5"], "--wound-at"),
    ("--wound-at one number", [*LAB, "--wound-at", "5"], "--wound-at"),
    ("--wound-at off the cells", [*LAB, "--wound-at", "2,2"], "--wound-at"),
    (
        "--wound-at, --wound-cells huge",
        [*LAB, "--wound-at", "60,60", "--wound-cells", "100000"],
        "--wound-cells 100000",
    ),
    ("--wound-labels huge", [*LAB, "--wound-labels", "99999999999999999999999"], "--wound-labels"),
    ("--wound-labels twice", [*LAB, "--wound-labels", "13,13"], "--wound-labels"),
    ("--wound-labels letters", [*LAB, "--wound-labels", "a,b"], "--wound-labels"),
    (
        "--wound-labels and -cells",
        [*LAB, "--wound-labels", "9,13", "--wound-cells", "3"],
        "--wound-cells 3",
    ),
    ("--background huge float", [*LAB, "--background", "1e20"], "--background"),
    ("--background for a skeleton", ["skeleton.tif", *S, "--background", "0"], "--background"),
    ("--invert for labels", [*LAB, "--invert"], "--invert"),
    ("--border", [*LAB, "--border", "keep"], "--border"),
    ("--fixed", [*LAB, "--fixed", "all"], "--fixed"),
    ("--out a folder", [*LAB, "--out", "folder"], "--out"),
    ("--out below a file", [*LAB, "--out", "a_file/tissue.json"], "is a file, not a folder"),
    ("--out in no folder", [*LAB, "--out", "nowhere/tissue.json"], "does not exist"),
    ("--out the image", [*LAB, "--out", "labels.npy"], "--out"),
    ("--out an image name", [*LAB, "--out", "tissue.png"], "--out"),
    ("--plot not a figure", [*LAB, "--plot", "tissue.json2"], "--plot"),
    ("--plot the image", ["labels.png", *L, "--plot", "labels.png"], "--plot"),
    ("--plot a folder", [*LAB, "--plot", "folder"], "--plot"),
]

#: (id, arguments after `network show`, the word).
SHOW = [
    ("an image as network", ["labels.npy"], "labels.npy: not a vmjax network file"),
    ("a folder as network", ["folder"], "folder"),
    ("text as network", ["text.npy"], "text.npy: not a JSON network file"),
    ("missing network", ["missing.json"], "missing.json"),
    ("--labels without --plot", ["imported.json", "--labels"], "--labels"),
    ("--labels of no image", ["hex.json", "--labels", "--plot", "p.png"], "--labels"),
    ("--image without --plot", ["imported.json", "--image", "labels.npy"], "--image"),
    ("--image of no image", ["hex.json", "--image", "labels.npy", "--plot", "p.png"], "--image"),
    (
        "--image of another size",
        ["imported.json", "--image", "big.npy", "--plot", "p.png"],
        "big.npy: the image is 20000 x 20000 px",
    ),
    ("--image a 3-D stack", ["imported.json", "--image", "stack.tif", "--plot", "p.png"], "stack"),
    ("--image missing", ["imported.json", "--image", "no.tif", "--plot", "p.png"], "no.tif"),
    ("--plot not a figure", ["imported.json", "--plot", "p.bogus"], "--plot"),
    ("--plot in no folder", ["imported.json", "--plot", "nowhere/p.png"], "--plot"),
]


def _in(folder, args):
    """The arguments with the fixture's file names made paths in `folder`."""
    flags_with_files = {"--out", "--plot", "--image"}
    out, after_flag = [], False
    for i, a in enumerate(args):
        is_file = (i == 0) or after_flag
        out.append(str(folder / a) if is_file and not a.startswith("-") else a)
        after_flag = a in flags_with_files
    return out


def _check(argv, needle, capsys):
    assert_one_line_error(capsys, argv, needle)


@pytest.mark.parametrize("args, needle", [pytest.param(a, n, id=i) for i, a, n in FROM_IMAGE])
def test_from_image_refuses(files, tmp_path, capsys, args, needle):
    argv = ["network", "from-image", *_in(files, args)]
    if "--out" not in args:
        argv += ["--out", str(tmp_path / "tissue.json")]
    _check(argv, needle, capsys)
    assert not os.listdir(tmp_path), "nothing is written"
    assert not (files / "tissue.png").exists() and not (files / "tissue.json2").exists()


@pytest.mark.parametrize("args, needle", [pytest.param(a, n, id=i) for i, a, n in SHOW])
def test_show_refuses(files, capsys, args, needle):
    _check(["network", "show", *_in(files, args)], needle, capsys)
    assert not (files / "p.png").exists()


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes in read-only folders")
def test_from_image_into_a_read_only_folder(files, tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    argv = ["network", "from-image", str(files / "labels.npy"), *L]
    _check([*argv, "--out", str(ro / "tissue.json")], "cannot write", capsys)


def test_the_table_images_import_when_they_should(files, tmp_path, capsys):
    """The fixture's good files import (so the refusals above are about the hostile part)."""
    for args in (LAB, ["skeleton.tif", *S], ["labels.png", *L]):
        out = tmp_path / "t.json"
        assert main(["network", "from-image", *_in(files, args), "--out", str(out)]) == 0
        assert vmjax.load_tissue(out).n_cells > 5
    capsys.readouterr()
