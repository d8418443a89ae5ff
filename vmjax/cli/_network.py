"""`vmjax network`: a network from a segmented image (`from-image`), and a look at one (`show`).

The tissue JSON written here is what `--network FILE` of `simulate` and `sweep` reads.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from ._common import EXIT_FAILED, EXIT_USAGE, finite_float, positive_int

__all__ = ["add_network_parser"]


def add_network_parser(sub) -> None:
    """Add the `network` command (`from-image`, `show`) to an argparse `subparsers` object."""
    p = sub.add_parser(
        "network",
        help="import a network from a segmented image, or show one",
        description="Networks from segmented microscopy images, and a look at any network file.",
    )
    p.set_defaults(func=lambda args: _usage(p))
    nsub = p.add_subparsers(dest="network_command", metavar="SUBCOMMAND", parser_class=type(p))
    fi = nsub.add_parser(
        "from-image",
        help="a network from a label image or a boundary skeleton",
        description=(
            "Build a vertex-model network from a segmented image: a label image (one integer "
            "id per cell, 0 for no cell) or a boundary skeleton (bright outlines on a dark "
            "background). TIFF, PNG or .npy. Writes a tissue JSON for --network of simulate and "
            "sweep; lengths in units of sqrt(mean cell area). See docs/images.md."
        ),
    )
    fi.add_argument("image", metavar="IMAGE", help="the image file (.tif, .png, .npy)")
    fi.add_argument("--kind", choices=("labels", "skeleton"), required=True, help="image kind")
    fi.add_argument(
        "--pixel-size",
        type=finite_float("--pixel-size"),
        default=None,
        help="physical size of a pixel (e.g. in um), kept in the tissue's metadata",
    )
    fi.add_argument(
        "--wound-cells",
        type=positive_int("--wound-cells"),
        default=None,
        help="make a wound of N cells: nearest the image centre, or from --wound-at (no wound)",
    )
    where = fi.add_mutually_exclusive_group()
    where.add_argument(
        "--wound-at",
        type=_point,
        default=None,
        metavar="X,Y",
        help="the wound starts at the cell under this pixel (X right, Y down from the top left)",
    )
    where.add_argument(
        "--wound-labels",
        type=_labels,
        default=None,
        metavar="L1,L2,...",
        help="the wound is these cells, by image label id",
    )
    fi.add_argument(
        "--border",
        choices=("drop", "fix"),
        default="drop",
        help="cells cut by the image border: dropped (default) or kept with fixed vertices",
    )
    fi.add_argument(
        "--fixed",
        choices=("boundary", "rim", "none"),
        default="boundary",
        help="fixed vertices: the outer boundary (default), the outer ring of cells, or none",
    )
    fi.add_argument(
        "--min-area",
        type=finite_float("--min-area"),
        default=0.15,
        help="drop regions smaller than this fraction of the median (0.15)",
    )
    fi.add_argument(
        "--preferred-area",
        choices=("mean", "own"),
        default="mean",
        help="A0 = 1, the mean cell area (default), or each cell's own area",
    )
    fi.add_argument("--background", type=int, default=0, help="labels: id of no cell (0)")
    fi.add_argument("--invert", action="store_true", help="skeleton: dark lines on bright")
    fi.add_argument(
        "--no-match-areas",
        dest="match_areas",
        action="store_false",
        help="keep the vertices on their pixel corners (areas then miss by ~5-10%%)",
    )
    fi.add_argument("--out", required=True, help="the tissue JSON to write")
    fi.add_argument("--plot", default=None, help="also draw the network over the image (PNG)")
    fi.add_argument("--json", action="store_true", help="print the summary as JSON")
    fi.set_defaults(func=_cmd_from_image)
    sh = nsub.add_parser(
        "show",
        help="summarise a network file and draw it (over its image)",
        description=(
            "Summarise a tissue JSON (cells, vertices, sides, wound, image frame) and, with "
            "--plot, draw it; with --image, over the image it was imported from."
        ),
    )
    sh.add_argument("tissue", metavar="TISSUE", help="a tissue JSON (Tissue.save, from-image)")
    sh.add_argument("--image", default=None, help="the image the tissue was imported from")
    sh.add_argument("--plot", default=None, help="the PNG to draw")
    sh.add_argument("--labels", action="store_true", help="write each cell's image label")
    sh.add_argument("--json", action="store_true", help="print the summary as JSON")
    sh.set_defaults(func=_cmd_show)


def _usage(p) -> int:
    p.print_help(sys.stderr)
    return EXIT_USAGE


def _point(s: str):
    try:
        x, y = (float(v) for v in s.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--wound-at must be X,Y in pixels, got {s!r}") from None
    return (x, y)


def _labels(s: str):
    try:
        out = [int(v) for v in s.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--wound-labels must be integer label ids L1,L2,..., got {s!r}"
        ) from None
    if not out:
        raise argparse.ArgumentTypeError("--wound-labels is empty")
    return out


def _check_file_out(path: str, flag: str) -> None:
    if os.path.isdir(path):
        raise ValueError(f"{flag} {path!r} is a folder; give a file name")
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise ValueError(f"{flag} {path!r}: the folder {parent!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"{flag} {path!r}: cannot write in {parent!r}")


def _wound(args):
    if args.wound_labels is not None:
        if args.wound_cells is not None and args.wound_cells != len(args.wound_labels):
            raise ValueError(
                f"--wound-cells {args.wound_cells} disagrees with the "
                f"{len(args.wound_labels)} --wound-labels; give one of them"
            )
        return args.wound_labels
    if args.wound_at is not None:
        return {"at": args.wound_at, "n_cells": args.wound_cells or 1}
    return args.wound_cells


def _cmd_from_image(args) -> int:
    from .._plotting import save
    from ..mesh import from_label_image, from_skeleton, read_image

    _check_file_out(args.out, "--out")
    if args.plot:
        _check_file_out(args.plot, "--plot")
    if args.pixel_size is not None and args.pixel_size <= 0:
        raise ValueError(f"--pixel-size must be > 0, got {args.pixel_size}")
    common = dict(
        pixel_size=args.pixel_size,
        wound=_wound(args),
        fixed=args.fixed,
        border=args.border,
        min_area=args.min_area,
        preferred_area=args.preferred_area,
        match_areas=args.match_areas,
    )
    try:
        if args.kind == "labels":
            tissue = from_label_image(args.image, background=args.background, **common)
        else:
            tissue = from_skeleton(args.image, invert=args.invert, **common)
        image = read_image(args.image) if args.plot else None
    except ImportError as e:
        sys.stderr.write(f"vmjax: error: {e}\n")
        return EXIT_FAILED
    tmp = f"{args.out}.tmp"
    tissue.save(tmp)
    os.replace(tmp, args.out)
    summary = _summary(tissue)
    summary["out"] = args.out
    if args.plot:
        fig = _draw(tissue, _backdrop(image, args.kind), labels=False)
        summary["plot"] = save(fig, args.plot, dpi=150)
    _report(summary, args.json)
    return 0


def _cmd_show(args) -> int:
    from .._plotting import save
    from ..mesh import load_tissue, read_image

    tissue = load_tissue(args.tissue)
    if args.plot:
        _check_file_out(args.plot, "--plot")
    image = None
    if args.image:
        try:
            image = _backdrop(read_image(args.image), tissue.metadata.get("kind"))
        except ImportError as e:
            sys.stderr.write(f"vmjax: error: {e}\n")
            return EXIT_FAILED
    summary = _summary(tissue)
    summary["tissue"] = args.tissue
    if args.plot:
        fig = _draw(tissue, image, labels=args.labels)
        summary["plot"] = save(fig, args.plot, dpi=150)
    elif args.image:
        raise ValueError("--image is for drawing: give --plot too")
    _report(summary, args.json)
    return 0


def _backdrop(image, kind):
    """What to draw under the network: a label image as its cell outlines, else the image."""
    import numpy as np

    if kind == "labels" and np.ndim(image) == 2:
        from skimage.segmentation import find_boundaries

        return find_boundaries(image, mode="inner")
    return image


def _draw(tissue, image, labels: bool):
    from ..mesh import plot_tissue

    ax = plot_tissue(tissue, image=image, show_labels=labels)
    meta = tissue.metadata
    source = meta.get("source")
    title = f"{tissue.n_cells} cells" + (f" from {os.path.basename(source)}" if source else "")
    if meta.get("unit_length"):
        title += f"; unit of length {meta['unit_length']:.3g} (pixel size {meta['pixel_size']:g})"
    ax.set_title(title)
    return ax.figure


def _summary(tissue) -> dict:
    import numpy as np

    sides = np.bincount(tissue.n_sides())
    nb, inner = _neighbour_counts(tissue)
    meta = tissue.metadata
    out = {
        "n_cells": tissue.n_cells,
        "n_vertices": int(tissue.n_vertices),
        "n_fixed": int(np.count_nonzero(tissue.fixed)),
        "n_wound_cells": int(tissue.n_wound_cells),
        "sides": {int(k): int(v) for k, v in enumerate(sides) if v},
        "inner_neighbours": {int(k): int(v) for k, v in enumerate(np.bincount(nb[inner])) if v},
    }
    for key in (
        "source",
        "kind",
        "image_shape",
        "pixels_per_unit",
        "pixel_size",
        "unit_length",
        "mean_cell_area",
        "dropped",
        "wound_labels",
        "area_match_shift_px",
    ):
        if key in meta:
            out[key] = meta[key]
    return out


def _neighbour_counts(tissue):
    """Number of neighbouring cells of each cell (sharing an edge), and which cells are inner
    ones (off the outer boundary and the wound), whose count is their number of sides."""
    import numpy as np

    owner = {}
    for k, c in enumerate(tissue.cells):
        for a, b in zip(c, c[1:] + c[:1]):
            owner[(a, b)] = k
    nbrs = [set() for _ in tissue.cells]
    inner = np.ones(tissue.n_cells, dtype=bool)
    for (a, b), k in owner.items():
        j = owner.get((b, a))
        if j is None:
            inner[k] = False  # an edge on the outer boundary or the wound
        else:
            nbrs[k].add(j)
    return np.array([len(n) for n in nbrs], dtype=np.int64), inner


def _report(summary: dict, as_json: bool) -> None:
    if as_json:
        sys.stdout.write(json.dumps(summary) + "\n")
        return
    lines = [
        f"{summary['n_cells']} cells, {summary['n_vertices']} vertices "
        f"({summary['n_fixed']} fixed), {summary['n_wound_cells']} wound cells"
        + (f" (labels {summary['wound_labels']})" if summary.get("wound_labels") else "")
    ]
    if "image_shape" in summary:
        h, w = summary["image_shape"]
        line = (
            f"from {summary.get('source') or 'an image'} ({summary.get('kind')}, {w} x {h} px): "
            f"unit of length sqrt(mean cell area) = {summary['pixels_per_unit']:.4g} px"
        )
        if summary.get("unit_length"):
            line += f" = {summary['unit_length']:.4g} (pixel size {summary['pixel_size']:g})"
        lines.append(line)
    if "dropped" in summary:
        d = summary["dropped"]
        lines.append(f"dropped {d['border']} cells cut by the border, {d['small']} fragments")
    fmt = lambda d: ", ".join(f"{k}: {v}" for k, v in d.items())
    lines.append(f"sides: {fmt(summary['sides'])}")
    lines.append(f"neighbours of inner cells: {fmt(summary['inner_neighbours'])}")
    for key in ("out", "plot"):
        if key in summary:
            lines.append(f"wrote {summary[key]}")
    sys.stdout.write("\n".join(lines) + "\n")
