"""Reading image files: the resource guard (from the header, before decoding), and the
messages for files that are not one 2-D image (issue 21)."""

import numpy as np
import pytest

import vmjax
from vmjax.mesh import _image_io

pytest.importorskip("skimage", reason="image import needs the images extra: vmjax[images]")
import tifffile  # noqa: E402
from image_files import BIG, big_npy, big_png, big_tiff  # noqa: E402
from PIL import Image  # noqa: E402

GiB = 2**30


@pytest.fixture
def memory(monkeypatch):
    """This machine has `memory(n)` bytes available, whatever it really has."""

    def set_memory(n):
        monkeypatch.setattr(_image_io, "memory_available", lambda: n)

    return set_memory


def test_the_big_test_images_are_real_images(tmp_path):
    """The writers above make files that decode (here at a small size)."""
    assert not vmjax.read_image(big_png(tmp_path / "s.png", 300, 200)).any()
    assert vmjax.read_image(big_png(tmp_path / "s.png", 300, 200)).shape == (200, 300)
    tif = vmjax.read_image(big_tiff(tmp_path / "s.tif", (300, 500), tile=256))
    assert tif.shape == (300, 500) and tif.dtype == np.uint16 and not tif.any()
    assert vmjax.read_image(big_npy(tmp_path / "s.npy", (30, 50))).shape == (30, 50)


@pytest.mark.parametrize("fmt", ["npy", "tif", "png"])
def test_a_20000_square_image_is_refused_from_its_header(tmp_path, memory, fmt):
    """Importing needs ~200 bytes a pixel: 75 GiB here, refused in one line that names the
    file, the size, the memory needed and available, and the way out; nothing is decoded."""
    memory(8 * GiB)
    path = tmp_path / f"big.{fmt}"
    if fmt == "npy":
        big_npy(path)
    elif fmt == "tif":
        big_tiff(path)
    else:
        big_png(path)
    reader = vmjax.from_skeleton if fmt == "png" else vmjax.from_label_image
    with pytest.raises(vmjax.ImageError) as e:
        reader(path)
    msg = str(e.value)
    assert msg.startswith(f"{path}: a 20000 x 20000 px image would need about ")
    assert "GiB of memory to import" in msg and "8.0 GiB available" in msg
    assert "crop or downsample it (to about" in msg and "\n" not in msg
    if fmt == "tif":
        assert path.stat().st_size < 10e6  # the case: a few MB, compressed


def test_read_image_needs_only_the_decoded_pixels(tmp_path, memory):
    path = big_npy(tmp_path / "big.npy", shape=(2000, 2000))  # 8 MB decoded
    memory(64 * 2**20)
    assert vmjax.read_image(path).shape == (2000, 2000)
    # An import needs ~200 bytes a pixel more: 0.8 GB, refused.
    with pytest.raises(vmjax.ImageError, match="to import, and this machine has 64.0 MiB"):
        vmjax.from_label_image(path)
    memory(8 * 2**20)
    with pytest.raises(vmjax.ImageError, match="7.6 MiB of memory to read"):
        vmjax.read_image(path)
    # An array given directly is checked from its shape before any work.
    with pytest.raises(vmjax.ImageError, match="the label image: a 2000 x 2000 px image"):
        vmjax.from_label_image(np.zeros((2000, 2000), np.int32))


def test_pillow_decompression_limit_is_not_the_guard(tmp_path, monkeypatch):
    """pillow refuses images over `MAX_IMAGE_PIXELS` (imageio: "an unknown error"); the guard
    is this machine's memory instead, and pillow's limit is left as it was."""
    path = tmp_path / "lines.png"
    img = np.zeros((60, 60), np.uint8)
    img[::10] = img[:, ::10] = 255
    Image.fromarray(img).save(path)
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 100)
    assert np.array_equal(vmjax.read_image(path), img)
    assert Image.MAX_IMAGE_PIXELS == 100


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda p: np.save(p, np.array([[7]])), r"a 1 x 1 px image is too small"),
        (lambda p: np.save(p, np.ones((1, 8), np.int32)), r"a 8 x 1 px image is too small"),
        (lambda p: np.save(p, np.array(3)), "the array holds a single number, not an image"),
        (lambda p: np.save(p, np.arange(10)), "a 1-D array of 10 values is not an image"),
        (lambda p: p.write_text("1 2 3\n4 5 6\n"), r"not a NumPy \.npy file"),
        (lambda p: p.write_bytes(b""), r"the file is empty \(0 bytes\)"),
        (
            lambda p: np.save(p, np.array([[1, None]], dtype=object), allow_pickle=True),
            r"the array holds Python objects \(pickled data\), not pixels",
        ),
        (
            lambda p: np.save(p, np.zeros((9, 9), complex)),
            "pixels of type complex128 are not an image",
        ),
        (
            lambda p: np.save(p, np.zeros((3, 20, 20))),
            r"an array of shape \(3, 20, 20\) is not one 2-D image",
        ),
        (lambda p: big_npy(p, shape=(0, 5)), "the file holds no image data"),
    ],
    ids=["1x1", "1x8", "scalar", "1-D", "text", "empty", "object", "complex", "stack", "0x5"],
)
def test_npy_files_that_are_no_image(tmp_path, make, message):
    path = tmp_path / "x.npy"
    make(path)
    with pytest.raises(vmjax.ImageError, match=f"^{tmp_path / 'x.npy'}: {message}"):
        vmjax.read_image(path)


def test_folders_missing_files_and_misnamed_formats(tmp_path):
    with pytest.raises(vmjax.ImageError, match="is a folder, not an image file"):
        vmjax.read_image(tmp_path)
    with pytest.raises(vmjax.ImageError, match="no such image file"):
        vmjax.read_image(tmp_path / "missing.tif")
    np.save(tmp_path / "labels.npy", np.zeros((9, 9), np.int32))
    (tmp_path / "labels.npy").rename(tmp_path / "labels.png")
    with pytest.raises(vmjax.ImageError, match="it is a NumPy .npy array: name it .npy"):
        vmjax.read_image(tmp_path / "labels.png")
    stack = np.zeros((3, 20, 20), np.uint8)
    tifffile.imwrite(tmp_path / "stack.tif", stack, photometric="minisblack")
    with pytest.raises(vmjax.ImageError, match=r"shape \(3, 20, 20\) is not one 2-D image"):
        vmjax.read_image(tmp_path / "stack.tif")
    # Colour in separate planes is a colour image, its samples last.
    rgb = np.random.default_rng(0).integers(0, 255, (3, 20, 30)).astype(np.uint8)
    tifffile.imwrite(tmp_path / "planar.tif", rgb, photometric="rgb", planarconfig="separate")
    assert _image_io.image_size(tmp_path / "planar.tif") == (20, 30)
    assert np.array_equal(vmjax.read_image(tmp_path / "planar.tif"), np.moveaxis(rgb, 0, -1))


def test_image_size_reads_only_the_header(tmp_path):
    path = big_npy(tmp_path / "big.npy")
    assert _image_io.image_size(path) == (BIG, BIG)
    tifffile.imwrite(tmp_path / "t.tif", shape=(300, 400), dtype="uint8")
    assert _image_io.image_size(tmp_path / "t.tif") == (300, 400)
    Image.new("RGB", (40, 30)).save(tmp_path / "c.png")
    assert _image_io.image_size(tmp_path / "c.png") == (30, 40)


def test_labels_too_large_for_int64(tmp_path):
    with pytest.raises(vmjax.ImageError, match="below 2\\^63"):
        vmjax.from_label_image(np.full((9, 9), 2**63, np.uint64))
    with pytest.raises(vmjax.ImageError, match="below 2\\^62"):
        vmjax.from_label_image(np.full((9, 9), 1e30))
