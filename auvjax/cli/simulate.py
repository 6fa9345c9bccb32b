"""``auvjax simulate``: the parser of the ``simulate`` job; the outputs and the exit
status are described by :func:`auvjax.jobs.simulate_job` (2 for bad input: one line on
stderr, nothing run)."""

from __future__ import annotations

import argparse
import textwrap

from ..config import describe_schema
from ..jobs import simulate_job
from . import add_config_args, add_force_arg, add_yes_arg, config_from_args, locked_out

__all__ = ["register"]


def _main(args) -> int:
    cfg = config_from_args(args)  # ConfigError (ValueError) -> exit 2 in main
    with locked_out(args):
        return simulate_job(cfg, args.out, figures=not args.no_figures, yes=args.yes)


def register(subparsers) -> None:
    """Add ``simulate`` to the ``auvjax`` command line."""
    p = subparsers.add_parser(
        "simulate",
        help="run one scenario; write trajectory, summary and the paper's figures",
        description=textwrap.fill(
            "Run the closed loop of one scenario (default: the paper's Sec. 4, 150 s, "
            "float64) and write DIR/trajectory.npz, DIR/summary.json, DIR/config.toml and "
            "DIR/figures/*.png (the paper's Figs. 3-10). Exit status: 0 ok, 1 the run "
            "diverged (outputs still written), 2 bad input.", 79),
        epilog="configuration keys (TOML sections; --set section.key=value), with defaults:\n\n"
        + describe_schema(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_args(p)
    p.add_argument("--out", metavar="DIR", default="out/simulate",
                   help="output directory (default: out/simulate)")
    p.add_argument("--no-figures", action="store_true", help="do not write figures/*.png")
    add_force_arg(p)
    add_yes_arg(p)
    p.set_defaults(func=_main)
