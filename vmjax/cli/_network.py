"""`vmjax network`: a network from a segmented image (`from-image`), and a look at one (`show`).

The tissue JSON written here is what `--network FILE` of `simulate` and `sweep` reads.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

from .._domains import ArgumentError
from ._common import EXIT_FAILED, EXIT_USAGE, finite_float, positive_int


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
        choices=("own", "mean"),
        default="own",
        help="each cell's preferred area A0: its own area in the image (default), or the mean "
        "cell area for every cell (docs/images.md says why)",
    )
    fi.add_argument("--background", type=int, default=None, help="labels: the id of no cell (0)")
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
    if not (math.isfinite(x) and math.isfinite(y)):
        raise argparse.ArgumentTypeError(f"--wound-at must be finite X,Y in pixels, got {s!r}")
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


#: What each kind of output may be called: the network is JSON, the drawing a figure.
_IMAGE_EXTENSIONS = (".png", ".tif", ".tiff", ".npy", ".jpg", ".jpeg", ".pdf", ".svg")


def _check_file_out(path: str, flag: str) -> None:
    """Refuse an output file that cannot be written, before any work.

    **Raises:** `vmjax.ArgumentError` naming `flag`.
    """
    name = flag.lstrip("-").replace("-", "_")
    if os.path.isdir(path):
        raise ArgumentError(name, path, "is a folder; give a file name")
    parent = os.path.dirname(os.path.abspath(path))
    above = parent
    while not os.path.exists(above):
        above = os.path.dirname(above)
    if os.path.isfile(above):
        raise ArgumentError(name, path, f"{above!r} is a file, not a folder")
    if not os.path.isdir(parent):
        raise ArgumentError(name, path, f"the folder {parent!r} does not exist")
    if not os.access(parent, os.W_OK) or (os.path.exists(path) and not os.access(path, os.W_OK)):
        raise ArgumentError(name, path, f"cannot write in {parent!r}")


def _check_plot_out(path: str) -> None:
    """`--plot`: a writable file of a format matplotlib writes."""
    from matplotlib.backend_bases import FigureCanvasBase

    _check_file_out(path, "--plot")
    ext = os.path.splitext(path)[1].lower().lstrip(".")
    formats = FigureCanvasBase.get_supported_filetypes()
    if ext not in formats:
        raise ArgumentError(
            "plot", path, f"must end in a figure format ({', '.join(sorted(formats))}), e.g. .png"
        )


def _check_outputs(args) -> None:
    """`--out` and `--plot` of `from-image`: writable, distinct, and not the input image."""
    _check_file_out(args.out, "--out")
    if os.path.splitext(args.out)[1].lower() in _IMAGE_EXTENSIONS:
        raise ArgumentError(
            "out", args.out, "is the tissue JSON to write: give a .json name (--plot draws)"
        )
    if os.path.exists(args.image) and os.path.exists(args.out):
        if os.path.samefile(args.image, args.out):
            raise ArgumentError("out", args.out, "is the input image; give another file name")
    if args.plot:
        _check_plot_out(args.plot)
        same = os.path.abspath(args.plot) in (
            os.path.abspath(args.out),
            os.path.abspath(args.image),
        )
        if same:
            raise ArgumentError("plot", args.plot, "is the input image or --out; give another name")


def _check_kind_flags(args) -> None:
    """Flags of one kind of image are refused for the other, not ignored."""
    if args.kind == "skeleton" and args.background is not None:
        raise ArgumentError(
            "background", args.background, "applies to --kind labels, not to a skeleton"
        )
    if args.kind == "labels" and args.invert:
        raise ArgumentError(
            "invert", ArgumentError.NO_VALUE, "applies to --kind skeleton, not to a label image"
        )
    if args.wound_at is not None and args.wound_cells is None:
        args.wound_cells = 1


def _wound(args):
    if args.wound_labels is not None:
        if args.wound_cells is not None and args.wound_cells != len(args.wound_labels):
            raise ArgumentError(
                "wound_cells",
                args.wound_cells,
                f"disagrees with the {len(args.wound_labels)} --wound-labels; give one of them",
            )
        return args.wound_labels
    if args.wound_at is not None:
        return {"at": args.wound_at, "n_cells": args.wound_cells}
    return args.wound_cells


#: The API's names of the parts of `wound=`, as the flags that set them.
_WOUND_FLAGS = {"wound['at']": "wound_at", "wound['n_cells']": "wound_cells"}


def _import(args):
    """The tissue of `from-image`, its wound errors named by the flag that set the wound."""
    from ..mesh import from_label_image, from_skeleton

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
            background = 0 if args.background is None else args.background
            return from_label_image(args.image, background=background, **common)
        return from_skeleton(args.image, invert=args.invert, **common)
    except ArgumentError as e:
        if e.argument == "wound":
            which = "wound_labels" if args.wound_labels is not None else "wound_cells"
        elif e.argument in _WOUND_FLAGS:
            which = _WOUND_FLAGS[e.argument]
        else:
            raise
        value = {"wound_labels": args.wound_labels, "wound_at": args.wound_at}.get(
            which, args.wound_cells
        )
        raise ArgumentError(which, _flag_value(value), e.allowed, e.hint) from None


def _flag_value(value) -> str | int:
    if isinstance(value, list | tuple):
        return ",".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value)
    return value


def _cmd_from_image(args) -> int:
    from .._plotting import save
    from ..mesh import read_image

    _check_kind_flags(args)
    _check_outputs(args)
    try:
        tissue = _import(args)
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
    from ..mesh import ImageError, load_tissue, read_image
    from ..mesh.internal import image_size

    for used, name in ((args.image, "image"), (args.labels, "labels")):
        if used and not args.plot:
            raise ArgumentError(name, ArgumentError.NO_VALUE, "is for drawing: give --plot too")
    tissue = load_tissue(args.tissue)
    if args.plot:
        _check_plot_out(args.plot)
    meta = tissue.metadata
    labels = meta.get("labels")
    if args.labels and (labels is None or len(labels) != tissue.n_cells):
        raise ArgumentError(
            "labels",
            ArgumentError.NO_VALUE,
            f"{args.tissue} has no image labels (it was not imported from an image)",
        )
    if args.image and "image_shape" not in meta:
        raise ArgumentError(
            "image",
            args.image,
            f"{args.tissue} was not imported from an image, so it cannot be drawn over one",
        )
    image = None
    if args.image:
        try:
            # The size from the header first: a wrong image is refused before it is decoded.
            size = image_size(args.image)
            h, w = meta["image_shape"]
            if size != (h, w):
                raise ImageError(
                    f"{args.image}: the image is {size[1]} x {size[0]} px, but {args.tissue} "
                    f"was imported from one of {w} x {h} px"
                )
            image = _backdrop(read_image(args.image), meta.get("kind"))
        except ImportError as e:
            sys.stderr.write(f"vmjax: error: {e}\n")
            return EXIT_FAILED
    summary = _summary(tissue)
    summary["tissue"] = args.tissue
    if args.plot:
        fig = _draw(tissue, image, labels=args.labels)
        summary["plot"] = save(fig, args.plot, dpi=150)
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
    # plot_tissue's legend sits under the axes: leave room for it in the saved figure.
    ax.figure.subplots_adjust(bottom=0.16, top=0.92)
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
