"""Networks from segmented images: round trips, skeleton encodings, borders, bad images, files,
metadata, wounds, drawing, and the real data sets of $VMJAX_TEST_DATA (skipped if absent)."""

import json
import math
import os
import pathlib

import numpy as np
import pytest

import vmjax
from vmjax.mesh import Metadata, Tissue, boundary_vertices, pixels_to_tissue, tissue_to_pixels

skimage = pytest.importorskip(
    "skimage", reason="image import needs the images extra: pip install 'vmjax[images]'"
)
from skimage.draw import polygon as draw_polygon  # noqa: E402
from skimage.segmentation import expand_labels, find_boundaries  # noqa: E402

# Real data under their own licences, outside the repository (never copied into it).
DATA = pathlib.Path(
    os.environ.get(
        "VMJAX_TEST_DATA", pathlib.Path(__file__).resolve().parents[3] / "shared" / "data"
    )
)
EPITOOLS = DATA / "epitools-skeleton" / "Outline_0_000.tif"
WINGDISC = DATA / "pyvertexmodel-wingdisc150" / "wing_disc_150.mat"
L_MIN = 0.05 / math.sqrt(math.pi)


# --------------------------------------------------------------------------- helpers
def render(tissue, ppu, margin):
    """Label image of a tissue's cells (label k + 1 for cell k), `ppu` pixels per unit, with a
    background `margin`; and the map from tissue coordinates to image pixels (X, Y)."""
    lo = tissue.vertices.min(axis=0)
    hi = tissue.vertices.max(axis=0)
    w = int(round((hi[0] - lo[0]) * ppu)) + 2 * margin
    h = int(round((hi[1] - lo[1]) * ppu)) + 2 * margin

    def to_px(xy):
        xy = np.asarray(xy)
        return np.stack([margin + (xy[:, 0] - lo[0]) * ppu, margin + (hi[1] - xy[:, 1]) * ppu], 1)

    lab = np.zeros((h, w), np.int32)
    for k, c in enumerate(tissue.cells):
        p = to_px(tissue.vertices[list(c)])
        # Pixel centres are at half-integer image coordinates.
        rr, cc = draw_polygon(p[:, 1] - 0.5, p[:, 0] - 0.5, lab.shape)
        lab[rr, cc] = k + 1
    return lab, to_px


def neighbours(tissue, ids=None):
    """{cell id: set of neighbouring cell ids} through shared edges."""
    ids = list(range(tissue.n_cells)) if ids is None else list(ids)
    owner = {}
    for k, c in enumerate(tissue.cells):
        for a, b in zip(c, c[1:] + c[:1]):
            owner[(a, b)] = ids[k]
    out = {i: set() for i in ids}
    for (a, b), k in owner.items():
        j = owner.get((b, a))
        if j is not None:
            out[k].add(j)
    return out


def inner_cells(tissue):
    outer = boundary_vertices(tissue.cells, tissue.wound, tissue.n_vertices)
    if tissue.has_wound:
        outer[list(tissue.wound)] = True
    return np.array([not outer[list(c)].any() for c in tissue.cells])


@pytest.fixture(scope="module")
def voronoi():
    # Edges of at least 0.15 (9 px here): every junction is three-way in the image too.
    return vmjax.voronoi_tissue(30, 1, min_edge=0.15)


@pytest.fixture(scope="module")
def voronoi_labels(voronoi):
    return render(voronoi, 60, 20)


# --------------------------------------------------------------------------- round trips
@pytest.mark.parametrize("margin", [20, 0], ids=["floating", "filling"])
def test_round_trip_from_voronoi(voronoi, margin):
    ppu = 60.0
    lab, to_px = render(voronoi, ppu, margin)
    if margin:
        # Free outer edge: the box is straight in pixels, so follow it closely.
        t = vmjax.from_label_image(lab, outer_tolerance=0.05)
    else:
        # Every boundary cell is cut by the image border: keep them, fixed.
        t = vmjax.from_label_image(lab, border="fix")
        assert len(t.metadata["cut_labels"]) > 0
        for c, lab_id in zip(t.cells, t.metadata["labels"]):
            if lab_id in t.metadata["cut_labels"]:
                assert t.fixed[list(c)].all()
    t.validate()
    labels = t.metadata["labels"]
    assert sorted(labels) == list(range(1, voronoi.n_cells + 1))
    # The same cells and neighbours.
    assert neighbours(t, labels) == neighbours(voronoi, range(1, voronoi.n_cells + 1))
    assert t.n_vertices == voronoi.n_vertices
    # Vertices within a pixel (all junctions are >= 9 px apart, so nearest is the match).
    got = tissue_to_pixels(t, t.vertices)
    want = to_px(voronoi.vertices)
    err = np.linalg.norm(got[:, None] - want[None], axis=2).min(axis=1)
    assert err.max() < 1.0, err.max()
    assert err.mean() < 0.5
    # Areas are those of the rendered cells, lengths in units of sqrt(mean cell area).
    s = t.metadata["pixels_per_unit"]
    whole = ~np.isin(labels, t.metadata["cut_labels"])  # the unit: cells not cut by the border
    assert t.cell_areas()[whole].mean() == pytest.approx(1.0, rel=1e-9)
    if margin:
        assert s == pytest.approx(ppu, rel=0.02)
    px = np.bincount(lab.ravel(), minlength=voronoi.n_cells + 1)[labels]
    assert np.allclose(t.cell_areas() * s**2, px, rtol=1e-4)
    # Each cell's own area is its preferred area by default (docs/images.md).
    assert np.allclose(t.A0, t.cell_areas(), rtol=1e-12)
    # The outer ring is fixed, and the cut cells (if kept); nothing else.
    fixed = boundary_vertices(t.cells, (), t.n_vertices)
    for c, cut in zip(t.cells, ~whole):
        fixed[list(c)] |= cut
    assert np.array_equal(t.fixed, fixed)


def test_round_trip_without_area_matching_keeps_pixel_corners(voronoi_labels):
    lab, _ = voronoi_labels
    t = vmjax.from_label_image(lab, match_areas=False, outer_tolerance=0.05)
    corners = tissue_to_pixels(t, t.vertices)
    assert np.allclose(corners, np.round(corners), atol=1e-9)
    assert t.metadata["area_match_shift_px"]["max"] == 0.0


def test_label_image_with_gap_lines_and_fragments(voronoi_labels):
    lab, _ = voronoi_labels
    lab = lab.copy()
    lab[find_boundaries(lab, mode="inner")] = 0  # watershed lines, 1-2 px of background
    lab[150:153, 150:153] = 99  # a fragment inside a cell
    t = vmjax.from_label_image(lab)
    assert t.n_cells == 30 and 99 not in t.metadata["labels"]
    assert t.metadata["dropped"] == {"border": 0, "small": 1}
    t.validate()


def test_four_way_junctions_are_split_below_the_t1_length():
    from vmjax.topology import Network

    lab = np.zeros((100, 100), np.int32)
    for i in range(4):
        for j in range(4):
            lab[10 + 20 * i : 30 + 20 * i, 10 + 20 * j : 30 + 20 * j] = 1 + 4 * i + j
    t = vmjax.from_label_image(lab).validate()
    assert t.n_cells == 16
    per_vertex = np.zeros(t.n_vertices, int)
    for c in t.cells:
        per_vertex[list(c)] += 1
    assert per_vertex.max() == 3
    edges = {(min(a, b), max(a, b)) for c in t.cells for a, b in zip(c, c[1:] + c[:1])}
    short = [e for e in edges if np.linalg.norm(np.subtract(*t.vertices[list(e)])) < L_MIN]
    assert len(short) == 9  # the 3 x 3 interior crossings
    net = Network(t)
    assert all(net.may_remodel(a, b) for a, b in short)  # T1s work on them


# --------------------------------------------------------------------------- skeletons
@pytest.fixture(scope="module")
def skeleton(voronoi_labels):
    lab, _ = voronoi_labels
    return find_boundaries(lab, mode="inner")


@pytest.mark.parametrize("encoding", ["bool", "0/1 uint16", "0/255 uint8", "rgb", "grey"])
def test_skeleton_encodings(skeleton, voronoi_labels, encoding):
    sk_shape = skeleton.shape
    image = {
        "bool": skeleton,
        "0/1 uint16": skeleton.astype(np.uint16),
        "0/255 uint8": skeleton.astype(np.uint8) * 255,
        "rgb": np.stack([skeleton * 200, skeleton * 50, skeleton * 0], -1).astype(np.uint8),
        "grey": np.where(skeleton, 180.0, 20.0) + np.random.default_rng(0).uniform(0, 5, sk_shape),
    }[encoding]
    t = vmjax.from_skeleton(image).validate()
    assert t.n_cells == 30
    assert t.metadata["kind"] == "skeleton"
    ref = vmjax.from_label_image(voronoi_labels[0], outer_tolerance=0.05)
    # The lines are 1-2 px wide: junctions within ~1.5 px of the labels' own.
    got = tissue_to_pixels(t, t.vertices)
    inner = ~boundary_vertices(ref.cells, (), ref.n_vertices)
    want = tissue_to_pixels(ref, ref.vertices[inner])
    assert np.linalg.norm(want[:, None] - got[None], axis=2).min(axis=1).max() < 2.0


def test_skeleton_inverted(skeleton):
    t = vmjax.from_skeleton((~skeleton).astype(np.uint8), invert=True)
    assert t.n_cells == 30


def test_skeleton_border_and_frame(voronoi_labels):
    lab, _ = voronoi_labels
    filling = lab[20:-20, 20:-20]
    n_cut = len({*filling[0], *filling[-1], *filling[:, 0], *filling[:, -1]})
    for frame in (False, True):
        sk = find_boundaries(filling, mode="inner")
        if frame:
            sk[0, :] = sk[-1, :] = sk[:, 0] = sk[:, -1] = True
        dropped = vmjax.from_skeleton(sk)
        assert dropped.n_cells == 30 - n_cut
        assert dropped.metadata["dropped"]["border"] == n_cut
        kept = vmjax.from_skeleton(sk, border="fix").validate()
        assert kept.n_cells == 30 and len(kept.metadata["cut_labels"]) == n_cut
    # A tissue floating in the image inside a frame: the frame encloses the exterior.
    sk = find_boundaries(lab, mode="inner")
    sk[0, :] = sk[-1, :] = sk[:, 0] = sk[:, -1] = True
    t = vmjax.from_skeleton(sk, border="fix")
    assert t.n_cells == 30 and t.metadata["cut_labels"] == []


@pytest.mark.parametrize(
    "fixed, expect",
    [("none", lambda t: not t.fixed.any()), ("rim", lambda t: t.fixed.sum() > 0)],
)
def test_fixed_options(voronoi_labels, fixed, expect):
    t = vmjax.from_label_image(voronoi_labels[0], fixed=fixed)
    assert expect(t)
    if fixed == "rim":
        outer = boundary_vertices(t.cells, (), t.n_vertices)
        rim = [c for c in t.cells if outer[list(c)].any()]
        assert all(t.fixed[list(c)].all() for c in rim)


# --------------------------------------------------------------------------- bad images
def _cross():
    img = np.zeros((40, 40), np.uint8)
    img[20, :] = img[:, 20] = 1
    return img


@pytest.mark.parametrize(
    "reader, image, message",
    [
        ("labels", np.zeros((20, 20), np.int32), "no cells"),
        ("labels", np.pad(np.ones((10, 10), np.int32), 5), "one label"),
        ("labels", np.full((20, 20), 0.5), "whole numbers"),
        ("labels", np.zeros((20, 20), bool), "binary"),
        ("labels", -np.ones((20, 20), np.int32), ">= 0"),
        ("labels", np.zeros((3, 20, 20), np.int32), "not one 2-D image"),
        ("labels", np.zeros((20, 20), complex), "not an image"),
        ("skeleton", np.zeros((20, 20), np.uint8), "empty"),
        ("skeleton", _cross(), "no closed cells"),
        ("skeleton", np.ones((20, 20), np.uint8) - np.pad(np.ones((4, 4), np.uint8), 8), "96%"),
    ],
)
def test_bad_images_raise_one_clear_error(reader, image, message):
    f = vmjax.from_label_image if reader == "labels" else vmjax.from_skeleton
    with pytest.raises(vmjax.ImageError, match=message):
        f(image)


def test_one_closed_cell_in_a_skeleton():
    img = np.zeros((40, 40), np.uint8)
    img[10, 10:30] = img[29, 10:30] = img[10:30, 10] = img[10:30, 29] = 1
    with pytest.raises(vmjax.ImageError, match="only one cell"):
        vmjax.from_skeleton(img)


def test_bad_options():
    lab = np.zeros((20, 20), np.int32)
    for kw, msg in [
        (dict(fixed="all"), "fixed"),
        (dict(border="keep"), "border"),
        (dict(min_area=2), "min_area"),
        (dict(pixel_size=-1.0), "pixel_size"),
        (dict(pixel_size=1e300), "pixel_size"),
        (dict(preferred_area="median"), "preferred_area"),
        (dict(outer_tolerance=float("nan")), "outer_tolerance"),
        (dict(match_areas="yes"), "match_areas"),
        (dict(background=1.5), "background"),
        (dict(wound=True), "wound"),
        (dict(wound=0), "wound"),
        (dict(wound="centre"), "wound"),
    ]:
        # Refused before any work (the image here has no cells at all).
        with pytest.raises(vmjax.ArgumentError, match=msg) as e:
            vmjax.from_label_image(lab, **kw)
        assert e.value.argument == msg
    with pytest.raises(vmjax.ArgumentError, match="invert"):
        vmjax.from_skeleton(lab, invert="no")


# --------------------------------------------------------------------------- files
def test_readers_tiff_png_npy(tmp_path, voronoi_labels):
    import tifffile
    from skimage.io import imsave

    lab = voronoi_labels[0].astype(np.uint16)
    tifffile.imwrite(tmp_path / "labels.tif", lab)
    imsave(tmp_path / "labels.png", lab.astype(np.uint8), check_contrast=False)
    np.save(tmp_path / "labels.npy", lab)
    for name in ("labels.tif", "labels.png", "labels.npy"):
        arr = vmjax.read_image(tmp_path / name)
        assert np.array_equal(arr, lab), name
    t = vmjax.from_label_image(tmp_path / "labels.tif")
    assert t.n_cells == 30 and t.metadata["source"] == str(tmp_path / "labels.tif")
    sk = (find_boundaries(lab, mode="inner") * 255).astype(np.uint8)
    imsave(tmp_path / "skeleton.png", sk, check_contrast=False)
    assert vmjax.from_skeleton(str(tmp_path / "skeleton.png")).n_cells == 30
    # Colour-coded labels (a colour PNG), black the background.
    rng = np.random.default_rng(1)
    colours = rng.integers(1, 255, size=(31, 3)).astype(np.uint8)
    colours[0] = 0
    imsave(tmp_path / "colour.png", colours[lab], check_contrast=False)
    assert vmjax.from_label_image(tmp_path / "colour.png").n_cells == 30


def test_unreadable_and_missing_files(tmp_path):
    bad = tmp_path / "broken.png"
    bad.write_bytes(b"not a png at all")
    with pytest.raises(ValueError, match="broken.png: cannot read"):
        vmjax.from_label_image(bad)
    with pytest.raises(ValueError, match="missing.tif: no such image file"):
        vmjax.from_skeleton(tmp_path / "missing.tif")
    (tmp_path / "bad.npy").write_bytes(b"garbage")
    with pytest.raises(vmjax.ImageError, match="bad.npy: not a NumPy .npy file"):
        vmjax.read_image(tmp_path / "bad.npy")


# --------------------------------------------------------------------------- metadata
def test_metadata_through_files_wounds_and_simulation(tmp_path, voronoi_labels):
    from vmjax.topology import Network

    t = vmjax.from_label_image(voronoi_labels[0], pixel_size=0.2)
    meta = t.metadata
    assert isinstance(meta, Metadata) and hash(meta) == hash(Metadata(meta.to_dict()))
    assert meta["pixel_size"] == 0.2
    s = meta["pixels_per_unit"]
    assert meta["unit_length"] == pytest.approx(0.2 * s)
    assert meta["mean_cell_area"] == pytest.approx((0.2 * s) ** 2)
    assert meta["mean_cell_area_px"] == pytest.approx(s * s)
    # Immutable: what a lookup returns is a copy.
    meta["labels"].append(-1)
    assert -1 not in t.metadata["labels"]
    with pytest.raises(AttributeError):
        meta.x = 1
    # Files keep it; files without it (written before metadata existed) still load.
    path = tmp_path / "t.json"
    t.save(path)
    assert vmjax.load_tissue(path).metadata == meta
    d = json.loads(path.read_text())
    del d["metadata"]
    path.write_text(json.dumps(d))
    assert dict(vmjax.load_tissue(path).metadata) == {}
    assert Tissue.from_dict(t.to_dict()).metadata == meta
    # Wounds keep it and move the wound's labels; rebuilt tissues keep it.
    w = vmjax.make_wound(t, labels=[14])
    assert w.metadata["wound_labels"] == [14] and 14 not in w.metadata["labels"]
    assert len(w.metadata["labels"]) == w.n_cells
    assert w.with_vertices(w.vertices).metadata == w.metadata
    assert Network(w).to_tissue(w.vertices).metadata == w.metadata
    with pytest.raises(Exception, match="JSON"):
        Metadata({"x": object()})


def test_wound_choices(voronoi, voronoi_labels):
    lab, to_px = voronoi_labels
    t = vmjax.from_label_image(lab)
    # The n cells nearest the image centre, through make_wound.
    w = vmjax.from_label_image(lab, wound=2)
    centre = pixels_to_tissue(t, (lab.shape[1] / 2, lab.shape[0] / 2))
    assert w.metadata["wound_labels"] == vmjax.make_wound(t, 2, at=centre).metadata["wound_labels"]
    assert w.n_wound_cells == 2 and w.n_cells == 28
    # By label ids.
    inner_label = t.metadata["labels"][int(np.flatnonzero(inner_cells(t))[0])]
    w = vmjax.from_label_image(lab, wound=[inner_label])
    assert w.metadata["wound_labels"] == [inner_label]
    # By a point in pixels: the cell under it.
    k = inner_label - 1
    xy = voronoi.vertices[list(voronoi.cells[k])].mean(axis=0)
    X, Y = to_px(xy[None])[0]
    w = vmjax.from_label_image(lab, wound={"at": (X, Y), "n_cells": 1})
    assert w.metadata["wound_labels"] == [inner_label]
    with pytest.raises(
        vmjax.ArgumentError, match=r"wound\['at'\] = \(-5.0, 3.0\): is outside the image"
    ):
        vmjax.from_label_image(lab, wound={"at": (-5, 3)})
    with pytest.raises(vmjax.ArgumentError, match="wound = .*no cell has image label"):
        vmjax.from_label_image(lab, wound=[999])
    with pytest.raises(vmjax.ArgumentError, match=r"wound = 30: must be an integer in \[1, 29\]"):
        vmjax.from_label_image(lab, wound=30)


def test_make_wound_options():
    t = vmjax.voronoi_tissue(64, 2)
    assert vmjax.make_wound(t, 3).wound == vmjax.make_wound(t, n_cells=3).wound
    inner = np.flatnonzero(inner_cells(t))
    k = int(inner[len(inner) // 2])
    by_index = vmjax.make_wound(t, cells=[k])
    assert by_index.n_wound_cells == 1 and by_index.n_cells == 63
    at = t.vertices[list(t.cells[k])].mean(axis=0)
    assert vmjax.make_wound(t, at=at).wound_area() == pytest.approx(by_index.wound_area())
    two = sorted(neighbours(t)[k] & set(inner.tolist()))[:1] + [k]
    assert vmjax.make_wound(t, cells=two).n_wound_cells == 2
    far = [j for j in inner if j not in neighbours(t)[k] and j != k][-1]
    for kw, argument, msg in [
        (dict(cells=[k, int(far)]), "cells", "not one connected cluster"),
        (dict(at=(-10.0, -10.0)), "at", "in no cell"),
        (dict(at=(np.nan, 1.0)), "at", "finite point"),
        (dict(labels=[1]), "labels", "needs a tissue imported from an image"),
        (dict(cells=[k], at=at), "at", "only one of"),
        (dict(n_cells=2, cells=[k]), "n_cells", "but 1 cells"),
        (dict(n_cells=64), "n_cells", r"integer in \[1, 63\]"),
        (dict(n_cells=float("nan")), "n_cells", "integer"),
        (dict(cells=[k, k]), "cells", "twice"),
        (dict(cells=[99]), "cells", "does not exist"),
    ]:
        with pytest.raises(vmjax.ArgumentError, match=msg) as e:
            vmjax.make_wound(t, **kw)
        assert e.value.argument == argument
    # A cluster that would break the network's invariants: a malformed network.
    with pytest.raises(vmjax.MalformedNetworkError, match="outer boundary"):
        vmjax.make_wound(t, 40)


def test_preferred_area_own_by_default(voronoi_labels):
    t = vmjax.from_label_image(voronoi_labels[0])
    assert np.allclose(t.A0, t.cell_areas())
    assert np.array_equal(t.A0, vmjax.from_label_image(voronoi_labels[0], preferred_area="own").A0)
    assert np.allclose(vmjax.from_label_image(voronoi_labels[0], preferred_area="mean").A0, 1.0)


# --------------------------------------------------------------------------- drawing
def test_plot_over_the_image(voronoi_labels):
    lab, _ = voronoi_labels
    t = vmjax.from_label_image(lab, wound=1)
    ax = vmjax.plot_tissue(t, image=find_boundaries(lab), show_labels=True)
    assert len(ax.images) == 1
    assert ax.get_xlim() == pytest.approx((0, lab.shape[1] / t.metadata["pixels_per_unit"]))
    with pytest.raises(vmjax.ImageError, match="px but the tissue"):
        vmjax.plot_tissue(t, image=lab[:-1])
    with pytest.raises(vmjax.ArgumentError, match="not imported from an image"):
        vmjax.plot_tissue(vmjax.hexagonal_tissue(3, 3), image=lab)
    with pytest.raises(vmjax.ArgumentError, match="show_labels"):
        vmjax.plot_tissue(vmjax.hexagonal_tissue(3, 3), show_labels=True)
    with pytest.raises(vmjax.ArgumentError, match="no image frame"):
        pixels_to_tissue(vmjax.hexagonal_tissue(3, 3), (1.0, 2.0))


# --------------------------------------------------------------------------- real data
def _neighbour_distribution(t):
    nb = neighbours(t)
    inner = inner_cells(t)
    counts = np.array([len(nb[k]) for k in range(t.n_cells)])[inner]
    return {int(k): int(v) for k, v in enumerate(np.bincount(counts)) if v}


@pytest.mark.skipif(not EPITOOLS.exists(), reason=f"EpiTools skeleton not found at {EPITOOLS}")
def test_epitools_skeleton_imports_and_heals(tmp_path):
    import tifffile

    from vmjax._plotting import save

    image = tifffile.imread(EPITOOLS)
    t = vmjax.from_skeleton(EPITOOLS).validate()
    assert np.allclose(t.A0, t.cell_areas())  # each cell's own area, by default
    meta = t.metadata
    # The image's regions, on their own: dark 4-connected regions, fragments below 15% of the
    # median dropped, every boundary pixel given to the nearest region (the exterior included).
    regions = skimage.measure.label(image == 0, connectivity=1)
    size = np.bincount(regions.ravel())
    closed = np.setdiff1d(np.arange(1, regions.max() + 1), np.unique(regions[[0, -1]]))
    small = closed[size[closed] < 0.15 * np.median(size[closed])]
    regions[np.isin(regions, small)] = 0
    territory = np.bincount(expand_labels(regions, distance=5).ravel())
    area_px = t.cell_areas() * meta["mean_cell_area_px"]
    err = area_px / territory[meta["labels"]] - 1
    print(
        f"\n{t.n_cells} cells from {size.size - 1} regions; area error: mean "
        f"{np.abs(err).mean():.2%}, max {np.abs(err).max():.2%}; vertex shift "
        f"{meta['area_match_shift_px']}; inner-cell neighbours {_neighbour_distribution(t)}"
    )
    assert 140 <= t.n_cells <= 170
    assert np.abs(err).max() < 0.05
    # Without moving the vertices off their pixel corners the areas are off by more.
    raw = vmjax.from_skeleton(EPITOOLS, match_areas=False)
    raw_err = (
        raw.cell_areas() * raw.metadata["mean_cell_area_px"] / territory[raw.metadata["labels"]] - 1
    )
    print(
        f"without match_areas: mean {np.abs(raw_err).mean():.2%}, max {np.abs(raw_err).max():.1%}"
    )
    assert np.abs(raw_err).mean() < 0.1
    dist = _neighbour_distribution(t)
    mean_sides = sum(k * v for k, v in dist.items()) / sum(dist.values())
    assert 5.7 < mean_sides < 6.3  # Euler: ~6 for a large planar network
    # A one-cell wound at the image centre closes, with T1s (every import default).
    wounded = vmjax.from_skeleton(EPITOOLS, wound=1)
    res = vmjax.simulate(wounded, vmjax.Params(gamma=1.0, p0=3.6, lambda_w=0.5), t_max=5)
    assert res.outcome == "closed", res.status
    assert len(res.t1_events) > 0
    assert res.final.metadata["wound_labels"] == wounded.metadata["wound_labels"]
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 5), layout="constrained")
    a, b = fig.subplots(1, 2)
    vmjax.plot_tissue(wounded, ax=a, image=image, title="t = 0")
    vmjax.plot_tissue(res.final, ax=b, image=image, title=f"t = {res.t_final:.2f}")
    out = save(fig, tmp_path / "epitools.png")
    assert pathlib.Path(out).stat().st_size > 20_000


@pytest.mark.skipif(not WINGDISC.exists(), reason=f"wing-disc geometry not found at {WINGDISC}")
def test_wingdisc_apical_plane_imports():
    t = vmjax.mesh.from_pyvertexmodel(WINGDISC).validate()
    assert t.n_cells == 150
    dist = _neighbour_distribution(t)
    print(f"\nwing disc apical plane: {t.n_cells} cells, inner-cell neighbours {dist}")
    assert max(dist, key=dist.get) == 6


def test_pyvertexmodel_errors(tmp_path, monkeypatch):
    from vmjax.mesh import _image_io

    with pytest.raises(vmjax.MalformedNetworkError, match="no such file"):
        vmjax.mesh.from_pyvertexmodel(tmp_path / "missing.mat")
    (tmp_path / "notes.mat").write_text("not a MATLAB file")
    with pytest.raises(vmjax.MalformedNetworkError, match="not a pyVertexModel geometry"):
        vmjax.mesh.from_pyvertexmodel(tmp_path / "notes.mat")
    for pixels in (10, 10**6, 800.5, True):
        with pytest.raises(vmjax.ArgumentError, match="pixels"):
            vmjax.mesh.from_pyvertexmodel(tmp_path / "notes.mat", pixels=pixels)
    # The label image it would draw is checked against the memory before it is drawn.
    monkeypatch.setattr(_image_io, "memory_available", lambda: 2**30)
    with pytest.raises(vmjax.ImageError, match="a 20000 x 20000 px image would need"):
        vmjax.mesh.from_pyvertexmodel(tmp_path / "notes.mat", pixels=20000)


# --------------------------------------------------------------------------- accuracy figures
def _interior_edges(tissue):
    """(a, b, k, j) for every edge a-b between cells k and j, each edge once."""
    owner = {}
    for k, c in enumerate(tissue.cells):
        for a, b in zip(c, c[1:] + c[:1]):
            owner[(a, b)] = k
    return [(a, b, k, owner[(b, a)]) for (a, b), k in owner.items() if (b, a) in owner and a < b]


@pytest.mark.slow
def test_accuracy_figures():
    """The accuracy tables of docs/images.md:
    `python -m pytest -m slow -s tests/mesh/test_image.py -k accuracy`."""
    import tifffile

    nets = [vmjax.voronoi_tissue(100, seed) for seed in range(10)]
    print("\nround trip, voronoi_tissue(100, seed 0-9), floating, outer_tolerance=0.05")
    for ppu in (15, 30, 60):
        for match in (True, False):
            errs, same, lost = [], 0, []
            for t in nets:
                lab, to_px = render(t, ppu, 20)
                u = vmjax.from_label_image(lab, outer_tolerance=0.05, match_areas=match)
                got_nb = neighbours(u, u.metadata["labels"])
                same += got_nb == neighbours(t, range(1, 101)) and u.n_vertices == t.n_vertices
                # The true length (px) of each edge whose two cells are no longer neighbours.
                for a, b, k, j in _interior_edges(t):
                    if j + 1 not in got_nb[k + 1]:
                        lost.append(np.linalg.norm(t.vertices[a] - t.vertices[b]) * ppu)
                want = to_px(t.vertices)
                gap = np.linalg.norm(want[:, None] - want[None], axis=2)
                np.fill_diagonal(gap, np.inf)
                clear = gap.min(axis=1) > 3.0  # vertices with no other within 3 px
                got = tissue_to_pixels(u, u.vertices)
                errs.append(np.linalg.norm(want[clear][:, None] - got[None], axis=2).min(axis=1))
            e = np.concatenate(errs)
            print(
                f"  {ppu:3d} px/unit, match_areas={match!s:5}: same cells and neighbours "
                f"{same}/{len(nets)}; vertex error mean {e.mean():.2f}, 95% "
                f"{np.percentile(e, 95):.2f}, max {e.max():.2f} px; longest lost edge "
                f"{max(lost, default=0):.2f} px"
            )
            assert e.max() < 1.0 and max(lost, default=0) < 1.0
    if not EPITOOLS.exists():
        return
    image = tifffile.imread(EPITOOLS)
    regions = skimage.measure.label(image == 0, connectivity=1)
    size = np.bincount(regions.ravel())
    for match in (True, False):
        t = vmjax.from_skeleton(image, match_areas=match)
        m = t.metadata
        area = t.cell_areas() * m["mean_cell_area_px"]
        err = np.abs(area / np.array(m["pixel_areas"]) - 1)
        dark = size[m["labels"]]
        rel = np.abs(area / area.mean() / (dark / dark.mean()) - 1)
        print(
            f"EpiTools, match_areas={match}: {t.n_cells} cells; area error mean {err.mean():.2%}, "
            f"95% {np.percentile(err, 95):.2%}, max {err.max():.2%}; relative area against the "
            f"dark regions {rel.mean():.2%}; vertex shift {m['area_match_shift_px']}; inner-cell "
            f"neighbours {_neighbour_distribution(t)}"
        )
