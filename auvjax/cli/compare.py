"""``auvjax compare``: the parser of the ``compare`` job; the outputs are described by
:func:`auvjax.jobs.compare_job`. A diverged mode is reported but does not fail the
command (exit 0); bad input exits 2."""

from __future__ import annotations

import argparse

from ..config import controllers_from_config
from ..config.registry import controller_names
from ..jobs import compare_job
from . import add_config_args, add_force_arg, add_yes_arg, config_from_args, locked_out

__all__ = ["register"]


def _main(args) -> int:
    cfg = config_from_args(args)
    names = args.controllers if args.controllers is not None else cfg["compare"]["controllers"]
    controllers = (controllers_from_config(cfg, names)
                   if names or args.controllers is not None else None)
    with locked_out(args):
        compare_job(cfg, args.out, figures=not args.no_figures, name=args.scenario,
                    controllers=controllers, yes=args.yes, progress=not args.no_progress)
    return 0


def register(subparsers) -> None:
    """Add ``compare`` to the ``auvjax`` command line."""
    p = subparsers.add_parser(
        "compare", help="run the four controller modes (or several controllers) on one "
        "plant condition",
        description="Run the paper controller's modes transition, switch, under and full "
        "(or, with --controllers, the named controllers) on one scenario and plant (see "
        "`auvjax scenarios`, `auvjax controllers`, and the [plant] keys of `auvjax "
        "simulate --help`) and write DIR/compare.json, DIR/compare.md and overlaid "
        "figures.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_args(p)
    p.add_argument("--out", metavar="DIR", default="out/compare",
                   help="output directory (default: out/compare)")
    p.add_argument("--controllers", metavar="A,B,...",
                   help="compare these controllers (compare.controllers) instead of the "
                   "paper's modes (any of "
                   f"{', '.join(controller_names())}); the configured one "
                   "([controller] type) runs with its [controller] keys, the others with "
                   "their defaults")
    p.add_argument("--no-figures", action="store_true", help="do not write the figures")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_force_arg(p)
    add_yes_arg(p)
    p.set_defaults(func=_main)
