"""``auvjax identify``: fit the vehicle to logs (:func:`auvjax.jobs.identify_job`);
exit 0 ok, 1 the fit did not converge (outputs written, flagged), 2 bad input."""

from __future__ import annotations

import textwrap

from ..ident import DEFAULT_FREE, DEFAULT_SEGMENT
from ..jobs import identify_job
from . import add_config_args, add_force_arg, config_from_args, locked_out
from .manoeuvre import parse_pairs

__all__ = ["register"]


def _main(args) -> int:
    cfg = config_from_args(args)
    with locked_out(args):
        return identify_job(cfg, args.logs, args.free, args.out,
                            sigma=parse_pairs(args.sigma, "--sigma"), segment=args.segment,
                            n_sub=args.n_sub, max_steps=args.max_steps,
                            progress=not args.no_progress, figures=not args.no_figures)


def register(subparsers) -> None:
    """Add ``identify`` to the ``auvjax`` command line."""
    p = subparsers.add_parser(
        "identify", help="fit the vehicle's Table 1 parameters to logged runs",
        description=textwrap.fill(
            "Fit the vehicle's parameters to logs (CSV or .npz, see `auvjax manoeuvre` and "
            "docs/identification.md) by multiple shooting and Levenberg-Marquardt, starting "
            "from the configured [vehicle], and write DIR/vehicle.toml, DIR/fit.json and "
            "DIR/figures/. Exit status: 0 ok, 1 not converged (flagged), 2 bad input.", 79))
    add_config_args(p, scenario=False)
    p.add_argument("--log", dest="logs", action="append", required=True, metavar="FILE",
                   help="a log (repeatable: one manoeuvre each)")
    p.add_argument("--free", default=",".join(DEFAULT_FREE), metavar="K1,K2,...",
                   help="the parameters to fit: [vehicle] keys, current, current.V_x, "
                        "current.V_y, bias.<column> (default: added masses and damping; m "
                        "and I_z known)")
    p.add_argument("--sigma", metavar="COL=SIGMA,...",
                   help="standard deviation of the state columns (weights), e.g. u=0.02")
    p.add_argument("--segment", type=float, default=DEFAULT_SEGMENT,
                   help=f"shooting segment [s] (default {DEFAULT_SEGMENT:g})")
    p.add_argument("--n-sub", type=int, default=10, help="RK4 steps per log row")
    p.add_argument("--max-steps", type=int, default=200, help="solver steps at most")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-figures", action="store_true", help="do not write figures/")
    p.add_argument("--out", metavar="DIR", default="out/identify",
                   help="output directory (default: out/identify)")
    add_force_arg(p)
    p.set_defaults(func=_main)
