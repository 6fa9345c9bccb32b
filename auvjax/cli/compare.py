"""``auvjax compare``: the parser of the ``compare`` job (:func:`auvjax.jobs.compare_job`),
the four controller modes on one plant condition.

Runs ``transition`` (the paper's smooth blend (29)-(31)), ``switch`` (a hard switch of
tau_v at ``u = sqrt(u1 u2)``), ``under`` (f = 1) and ``full`` (f = 0) on the scenario and
plant of the configuration (``--scenario``, ``--config``, ``--set``) and writes, in
``--out DIR``:

``compare.json``
    ``{mode: metrics}`` for the four modes (:func:`auvjax.compare_metrics`; JSON-safe,
    no NaN).
``compare.md``
    the table of those metrics, modes as columns, with the plant condition.
``compare_path.png``, ``compare_signals.png``
    the four runs overlaid: paths in the plane; y_e, psi_e, commanded (solid) and
    produced (dashed) tau_v over the transition, and f against t. The hard switch's jump
    of tau_v shows next to the smooth transition.
``config.toml``
    the resolved configuration.

A diverged mode is reported (status, t_end) but does not fail the command (exit 0);
bad input exits 2.
"""

from __future__ import annotations

import argparse

from ..jobs import compare_job
from . import add_config_args, config_from_args

__all__ = ["register"]


def _main(args) -> int:
    cfg = config_from_args(args)
    compare_job(cfg, args.out, figures=not args.no_figures, name=args.scenario)
    return 0


def register(subparsers) -> None:
    """Add ``compare`` to the ``auvjax`` command line."""
    p = subparsers.add_parser(
        "compare", help="run the four controller modes on one plant condition",
        description="Run the modes transition, switch, under and full on one scenario "
        "and plant (see `auvjax scenarios`, and the [plant] keys of `auvjax simulate "
        "--help`) and write DIR/compare.json, DIR/compare.md and overlaid figures.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_args(p)
    p.add_argument("--out", metavar="DIR", default="out/compare",
                   help="output directory (default: out/compare)")
    p.add_argument("--no-figures", action="store_true", help="do not write the figures")
    p.set_defaults(func=_main)
