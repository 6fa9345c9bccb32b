"""``auvjax montecarlo``: the parser of the ``montecarlo`` job; the outputs are described
by :func:`auvjax.jobs.montecarlo_job`, whose module docstring opens ``--help``."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..jobs import montecarlo_job
from .._signals import note_saved
from ._distributed import add_distributed_args, apply_distributed
from ..batch import is_writer
from . import (add_config_args, add_cpu_devices_arg, add_force_arg, apply_cpu_devices,
               add_yes_arg, config_from_args, locked_out, plain_text)

__all__ = ["register"]

_DEVICES_HELP = """\
Devices on CPU: one XLA CPU device does not keep both cores of a small machine busy;
splitting the host into one device per core and sharding the batch over them is
faster (see benchmarks/README.md). This command therefore asks JAX for
``--cpu-devices`` host devices (default: ``$AUVJAX_CPU_DEVICES``, else the number of
usable cores) through ``jax.config.update("jax_num_cpu_devices", k)``, which is only
possible before JAX has initialised its backends. ``auvjax``'s ``main`` only imports jax
and enables x64, which does not initialise a backend, so the setting takes effect; from
Python, call it yourself before the first JAX computation (or set
``XLA_FLAGS=--xla_force_host_platform_device_count=k``). If an explicit XLA flag is
present it wins.
"""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "montecarlo",
        help="batch of runs over sampled initial conditions and plant uncertainty",
        description=plain_text(sys.modules[montecarlo_job.__module__].__doc__ + "\n"
                               + _DEVICES_HELP),
        epilog="exit status: 0 done, 2 bad input (one line, nothing run), 3 an internal or\n"
        "environment failure, 130 Ctrl-C, 143 SIGTERM (the completed chunks are kept in\n"
        "DIR/chunks/: continue with --resume)",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_args(p)
    p.add_argument("--n", type=int, default=None, help="number of runs (montecarlo.n)")
    p.add_argument("--seed", type=int, default=None, help="random seed (montecarlo.seed)")
    p.add_argument("--chunk", type=int, default=None,
                   help="runs per compiled batch (montecarlo.chunk; default auto)")
    p.add_argument("--precision", choices=("float32", "float64"), default=None,
                   help="floating-point precision (default: sim.precision if the "
                   "configuration sets it, else float32; both given and different: refused)")
    add_cpu_devices_arg(p, "the runs")
    add_distributed_args(p)
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--no-figures", action="store_true", help="skip DIR/figures/")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--resume", action="store_true",
                   help="continue a killed batch from DIR/chunks/ (same settings; the "
                   "result equals an uninterrupted run)")
    add_force_arg(p)
    add_yes_arg(p)
    p.set_defaults(func=_main)


def _main(args) -> int:
    apply_cpu_devices(args)  # before JAX starts
    apply_distributed(args)  # jax.distributed, if asked (cli/_distributed.py)
    cfg = config_from_args(args)
    out = Path(args.out)
    try:
        with locked_out(args, hold=is_writer()):
            montecarlo_job(cfg, out, n=args.n, seed=args.seed, chunk=args.chunk,
                           precision=args.precision, figures=not args.no_figures,
                           progress=not args.no_progress, resume=args.resume, yes=args.yes)
    except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: the completed chunks stay
        k = len(list((out / "chunks").glob("chunk-*.npz")))
        if k:
            note_saved(exc, f"{k} completed chunk(s) in {out / 'chunks'} (continue with "
                       "--resume)")
        raise
    return 0
