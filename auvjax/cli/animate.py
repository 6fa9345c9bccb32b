"""``auvjax animate``: the parser of the ``animate`` job; its sources are described by
:func:`auvjax.jobs.animate_job`. Exit statuses as for every command (``auvjax --help``)."""

from __future__ import annotations

import textwrap

from ..plots.animate import DEFAULT_FPS, DEFAULT_MAX_FRAMES
from ..jobs import animate_job
from ..jobs._animate import DEFAULT_RUNS
from . import add_config_args, add_yes_arg

__all__ = ["register"]


def _main(args) -> int:
    animate_job(args.out, source=args.source, scenario=args.scenario, configs=args.config,
                overrides=args.overrides, runs=args.runs, fps=args.fps, every=args.every,
                max_frames=args.max_frames, progress=not args.no_progress, yes=args.yes)
    return 0


def register(subparsers) -> None:
    """Add ``animate`` to the ``auvjax`` command line."""
    p = subparsers.add_parser(
        "animate",
        help="animated GIF: hull along the path, virtual target, LOS point, f(t)",
        description=textwrap.fill(
            "Write an animated GIF of a run: the vehicle's hull (scaled up, factor in the "
            "legend) along the path, the virtual target P, the LOS point at distance Delta "
            "(6) along the path tangent, and the transition factor f(t) (29). Source: "
            "--from DIR (auvjax simulate or auvjax montecarlo output) or, without it, a "
            "fresh simulation of --scenario/--config/--set.", 79),
    )
    add_config_args(p)
    p.add_argument("--out", metavar="FILE.gif", required=True, help="GIF file to write")
    p.add_argument("--from", dest="source", metavar="DIR",
                   help="directory written by `auvjax simulate --out DIR` (trajectory.npz + "
                   "config.toml) or `auvjax montecarlo --out DIR` (runs.npz)")
    p.add_argument("--runs", type=int, default=None, metavar="K",
                   help=f"Monte Carlo source: animate the first K runs (default {DEFAULT_RUNS} "
                   "or all of a smaller batch)")
    p.add_argument("--fps", type=int, default=DEFAULT_FPS,
                   help=f"frames per second (default {DEFAULT_FPS})")
    p.add_argument("--every", type=int, default=None, metavar="K",
                   help="one frame every K saved samples (default: at most --max-frames)")
    p.add_argument("--max-frames", type=int, default=DEFAULT_MAX_FRAMES, metavar="N",
                   help=f"bound on the number of frames (default {DEFAULT_MAX_FRAMES})")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_yes_arg(p)
    p.set_defaults(func=_main)
