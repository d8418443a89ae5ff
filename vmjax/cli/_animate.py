"""`vmjax animate`: a run's wound closing or opening, as a GIF or MP4."""

from __future__ import annotations

import argparse

from ._common import domain


def add_animate_parser(sub) -> None:
    p = sub.add_parser(
        "animate",
        help="animate a run (a vmjax simulate or sweep --out folder) as a GIF or MP4",
        description="Animate a wound closing or opening: the run of a `vmjax simulate --out` "
        "folder is simulated again from its initial_tissue.json with the parameters and options "
        "of its result.json (a sweep's run N, with --run N, from its row, its network in "
        "tissues/ and the sweep's options; a sweep shared by several processes, with its "
        "process-<i> folders, too), checked to reproduce the recorded outcome, and each frame "
        "shows the tissue, cells coloured by their number of sides as in the paper's Fig. 1, "
        "with the time in tau_mu, beside the wound's area and perimeter. Nothing is written "
        "unless the whole animation is.",
    )
    p.add_argument(
        "result_dir",
        metavar="RESULT_DIR",
        help="a vmjax simulate --out folder, or a vmjax sweep --out folder with --run",
    )
    p.add_argument(
        "--run",
        type=domain("--run", "run"),
        default=None,
        help="the run of a sweep folder to animate (its run column in runs.csv); a simulate "
        "folder holds one run and takes no --run",
    )
    p.add_argument("--out", required=True, help="the animation: wound.gif, or wound.mp4 (ffmpeg)")
    p.add_argument("--frames", type=domain("--frames", "frames"), default=60,
                   help="number of frames (60)")  # fmt: skip
    p.add_argument("--fps", type=domain("--fps", "fps"), default=12.0,
                   help="frames per second (12)")  # fmt: skip
    p.set_defaults(func=_cmd_animate)


def _cmd_animate(args: argparse.Namespace) -> int:
    from ..analysis import animate

    path = animate(args.result_dir, args.out, frames=args.frames, fps=args.fps, run=args.run)
    print(f"wrote {path} ({args.frames} frames)")
    return 0
