"""The multi-process options of ``montecarlo`` and ``tune``: ``--coordinator HOST:PORT
--num-processes N --process-id I``, the arguments of ``jax.distributed.initialize``.

When auvjax joins a multi-process run: when any of the three options is given, or
when ``AUVJAX_DISTRIBUTED=1`` is set. Options left out are filled in by JAX from its
environment: ``JAX_COORDINATOR_ADDRESS``, or its cluster detection (Slurm, Open MPI,
Kubernetes, Cloud TPU), so under ``srun`` ``AUVJAX_DISTRIBUTED=1`` alone is enough.
Otherwise the command runs in one process, as before. Every process runs the same
command; process 0 writes the outputs (docs/cluster.md).
"""

from __future__ import annotations

import os

from ..batch.devices import init_distributed

__all__ = ["add_distributed_args", "apply_distributed"]

ENV = "AUVJAX_DISTRIBUTED"


def add_distributed_args(p) -> None:
    """Add ``--coordinator``, ``--num-processes``, ``--process-id`` to parser ``p``."""
    g = p.add_argument_group(
        "multi-process (jax.distributed; see docs/cluster.md)",
        f"Used when one of these is given or ${ENV}=1; missing values come from JAX's "
        "cluster detection (Slurm, Open MPI, Kubernetes) or $JAX_COORDINATOR_ADDRESS. "
        "Process 0 writes the outputs.")
    g.add_argument("--coordinator", metavar="HOST:PORT",
                   help="address of process 0's coordinator service")
    g.add_argument("--num-processes", type=int, metavar="N", help="number of processes")
    g.add_argument("--process-id", type=int, metavar="I", help="this process, 0..N-1")


def _check(args) -> None:
    c, n, i = args.coordinator, args.num_processes, args.process_id
    if c is not None:
        host, sep, port = c.rpartition(":")
        if not (sep and host and port.isdigit() and 1 <= int(port) <= 65535):
            raise ValueError(f"--coordinator must be HOST:PORT with a port in 1..65535, "
                             f"got {c!r}")
    if n is not None and n < 1:
        raise ValueError(f"--num-processes must be >= 1, got {n}")
    if i is not None and (i < 0 or (n is not None and i >= n)):
        raise ValueError(f"--process-id must be in 0..{'N-1' if n is None else n - 1}, "
                         f"got {i}")
    env = os.environ.get(ENV, "")
    if env not in ("", "0", "1"):
        raise ValueError(f"{ENV} must be 0 or 1, got {env!r}")


def apply_distributed(args) -> bool:
    """Validate the options and join the multi-process run if asked (module docstring),
    before JAX starts. Returns True if ``jax.distributed`` was initialised."""
    _check(args)
    flags = (args.coordinator, args.num_processes, args.process_id)
    if all(v is None for v in flags) and os.environ.get(ENV, "") != "1":
        return False
    try:
        init_distributed(*flags)
    except ValueError as exc:  # JAX could not find a missing value in the environment
        raise ValueError(f"multi-process run: {exc} (give --coordinator, --num-processes "
                         "and --process-id, or run under a scheduler JAX detects)") from None
    return True
