"""``auvjax tune``: gradient tuning of the gains (the optional ``tuning`` package).

A thin layer: ``tuning`` is imported only when the command runs, so ``import auvjax``
never imports it.
"""

from __future__ import annotations

import os

from .._signals import note_saved
from ._distributed import add_distributed_args, apply_distributed
from ..batch import is_writer
from . import (add_config_args, add_cpu_devices_arg, add_force_arg, apply_cpu_devices,
               add_yes_arg, config_from_args, locked_out)

__all__ = ["register"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "tune",
        help="tune the gains by gradient descent through the simulator",
        description="Tune k0..k5, k_u (and optionally u1, u2, L) by Adam on the gradient "
        "of a Monte Carlo tracking + effort cost; settings in the [tuning] section.",
        epilog="exit status: 0 done (or stopped by --stop-after), 2 bad input (one line, "
        "nothing run), 3 an internal or environment failure, 130 Ctrl-C, 143 SIGTERM (both "
        "checkpoint first: continue with --resume)",
    )
    add_config_args(p)
    p.add_argument("--steps", type=int, help="optimiser steps (tuning.steps)")
    p.add_argument("--batch", type=int, help="runs per minibatch (tuning.batch)")
    p.add_argument("--seed", type=int, help="PRNG seed (tuning.seed)")
    p.add_argument("--tune", metavar="k1,k2,...",
                   help="parameters to tune among k0..k5, k_u, u1, u2, L (tuning.tune)")
    p.add_argument("--method", choices=("adam", "cmaes", "random"),
                   help="adam (the gradient), cmaes (CMA-ES, extra auvjax[cmaes]) or random "
                   "search (tuning.method)")
    p.add_argument("--resume", action="store_true",
                   help="continue from DIR/checkpoint (same settings)")
    p.add_argument("--out", metavar="DIR", default="out/tune", help="output directory")
    p.add_argument("--stop-after", type=int, metavar="N",
                   help="stop after N steps of this call, checkpoint written (resume later)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--no-figures", action="store_true", help="do not write figures/")
    add_cpu_devices_arg(p, "each batch")
    add_distributed_args(p)
    add_force_arg(p)
    add_yes_arg(p)

    def func(args):
        apply_cpu_devices(args)  # before JAX starts: a batch is split over the devices
        apply_distributed(args)  # jax.distributed, if asked (cli/_distributed.py)
        cfg = config_from_args(args)
        from tuning import run_command  # the optional tuning package, loaded on use

        try:
            with locked_out(args, hold=is_writer()):
                return run_command(cfg, args)
        except KeyboardInterrupt as exc:  # Ctrl-C or SIGTERM: tune() checkpointed
            ckpt = os.path.join(args.out, "checkpoint")
            if os.path.isfile(os.path.join(ckpt, "state.npz")):
                note_saved(exc, f"checkpoint in {ckpt} (continue with --resume)")
            raise

    p.set_defaults(func=func)
