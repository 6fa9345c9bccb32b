"""``auvjax manoeuvre``: run a standard trial and write its log
(:func:`auvjax.jobs.manoeuvre_job`); 2 for bad input (one line, nothing written)."""

from __future__ import annotations

import textwrap

from .._errors import ConfigError
from ..config import controllers_from_config
from ..ident.manoeuvres import KINDS, Manoeuvre
from ..jobs import manoeuvre_job
from . import add_config_args, add_yes_arg, config_from_args

__all__ = ["register", "parse_pairs"]


def parse_pairs(text, option: str) -> dict:
    """``"a=1,b=2"`` -> ``{"a": 1.0, "b": 2.0}``; ``ConfigError`` naming ``option``."""
    out = {}
    for item in filter(None, (s.strip() for s in (text or "").split(","))):
        key, eq, val = item.partition("=")
        try:
            out[key.strip()] = float(val)
        except ValueError:
            eq = ""
        if not eq:
            raise ConfigError(f"{option}: expected column=value, got {item!r}")
    return out


def _main(args) -> int:
    cfg = config_from_args(args)
    m = Manoeuvre(kind=args.kind, duration=args.duration, dt=args.dt, n_sub=args.n_sub,
                  seed=args.seed, **{k: v for k, v in (("u0", args.u0), ("tau_u", args.tau_u),
                                                      ("tau_v", args.tau_v),
                                                      ("tau_r", args.tau_r)) if v is not None})
    if m.kind not in KINDS:
        raise ConfigError(f"--kind must be one of {', '.join(KINDS)}; got {m.kind!r}")
    ctrl = None
    if args.controller is not None:
        ctrl = controllers_from_config(cfg, args.controller)[args.controller]
    noise = parse_pairs(args.noise, "--noise")
    bias = parse_pairs(args.bias, "--bias")
    columns = None if args.columns is None else [c.strip() for c in args.columns.split(",")]
    return manoeuvre_job(cfg, m, args.out, noise=noise, columns=columns, controller=ctrl,
                         bias=bias, yes=args.yes)


def register(subparsers) -> None:
    """Add ``manoeuvre`` to the ``auvjax`` command line."""
    d = Manoeuvre()
    p = subparsers.add_parser(
        "manoeuvre", help="run a standard trial (turning circle, zig-zag, ...) and write its log",
        description=textwrap.fill(
            "Run a standard trial on the configured vehicle and plant ([vehicle], [plant]), "
            "open loop or under --controller, and write its log (CSV or .npz, columns t, x, "
            "y, psi, u, v, r, tau_u, tau_v, tau_r; see docs/identification.md), for "
            "`auvjax identify`. Exit statuses as for every command (auvjax --help).", 79))
    add_config_args(p)
    p.add_argument("--kind", default=d.kind, help=f"one of {', '.join(KINDS)} (default {d.kind})")
    p.add_argument("--duration", type=float, default=d.duration, help="[s]")
    p.add_argument("--dt", type=float, default=d.dt, help="log period [s]")
    p.add_argument("--n-sub", type=int, default=d.n_sub, help="RK4 steps per log row")
    p.add_argument("--u0", type=float, help=f"initial surge speed [m/s] (default {d.u0})")
    p.add_argument("--tau-u", type=float, help=f"surge force [N] (default {d.tau_u})")
    p.add_argument("--tau-v", type=float, help=f"PRBS sway force [N] (default {d.tau_v})")
    p.add_argument("--tau-r", type=float, help=f"yaw torque [N m] (default {d.tau_r})")
    p.add_argument("--controller", metavar="NAME",
                   help="close the loop with this configured controller (see `auvjax "
                        "controllers`); the trial's signal is added to its command")
    p.add_argument("--noise", metavar="COL=SIGMA,...",
                   help="sensor noise: standard deviation per state column, e.g. u=0.02,psi=0.0087")
    p.add_argument("--bias", metavar="COL=BIAS,...",
                   help="sensor bias: a constant added per state column, e.g. psi=0.02")
    p.add_argument("--columns", metavar="COL,...",
                   help="state columns to write (default all), e.g. psi,u,r")
    p.add_argument("--seed", type=int, default=d.seed, help="noise and PRBS seed")
    p.add_argument("--out", metavar="FILE.csv|FILE.npz", required=True, help="the log to write")
    add_yes_arg(p)
    p.set_defaults(func=_main)
