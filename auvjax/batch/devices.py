"""Devices and sharding of a batch of independent runs, shared by the Monte Carlo
batch and the tuner.

The batch axis is split over a one-axis device mesh ``('batch',)`` with
``jax.shard_map``; runs never talk to each other, so the sharded program has no
communication at all. On a CPU-only machine, split the host into one XLA device per
core before JAX starts (:func:`set_cpu_devices`, or
``XLA_FLAGS=--xla_force_host_platform_device_count=k``): one CPU device leaves cores
idle.

Several processes (hosts): after :func:`init_distributed` (``jax.distributed``) in
every process, ``jax.devices()`` and so the mesh span the devices of all processes.
Each process samples the same inputs from the same seed, feeds the shards of its own
devices (:func:`put_batch`; replicated inputs may stay host values, which ``jit``
takes as replicated) and gathers the per-run results (:func:`fetch_batch`), so every
process ends with the whole result; process 0 writes the outputs (:func:`is_writer`).
See docs/cluster.md.
"""

from __future__ import annotations

import os
import signal
import warnings
from typing import Any, NamedTuple, Optional

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

__all__ = ["ShardedRuns", "DEFAULT_MAX_CHUNK", "VECTOR_WIDTHS", "batch_jit", "cpu_vector_width",
           "resolve_devices", "batch_devices", "auto_chunk", "shard_runs", "put_batch",
           "fetch_batch", "default_cpu_devices", "set_cpu_devices", "init_distributed",
           "is_writer"]

#: Largest chunk chosen automatically (runs per compiled batch): on a 2-core CPU,
#: chunks of 512-1024 runs were measured as fast as larger ones (cache), and smaller
#: chunks keep memory low.
DEFAULT_MAX_CHUNK = 1024


#: The choices of ``AUVJAX_CPU_VECTOR_WIDTH`` [bits] (:func:`batch_jit`).
VECTOR_WIDTHS = (128, 256, 512)


def cpu_vector_width() -> int:
    """XLA:CPU's preferred vector width for the batch programs [bits]:
    ``AUVJAX_CPU_VECTOR_WIDTH`` (read at each call), default 512."""
    env = os.environ.get("AUVJAX_CPU_VECTOR_WIDTH", "512")
    if env not in map(str, VECTOR_WIDTHS):
        raise ValueError(f"AUVJAX_CPU_VECTOR_WIDTH must be one of "
                         f"{', '.join(map(str, VECTOR_WIDTHS))}; got {env!r}")
    return int(env)


def batch_jit(fn, **jit_kwargs):
    """:func:`jax.jit` of a top-level batch program, with XLA:CPU told to prefer
    512-bit vectors when the default backend is the CPU.

    XLA's CPU backend asks LLVM for 256-bit vectors by default
    (``xla_cpu_prefer_vector_width``), even on AVX-512 cores, where the batched
    closed loop then runs at half the lanes the hardware has. Preferring 512 made
    :func:`auvjax.run_batch` faster (docs/performance.md, "Preferred vector width"),
    with the same results bit for bit (tests/test_montecarlo.py); a CPU without AVX-512
    cannot use wider
    vectors than it has, so the option changes nothing there. ``AUVJAX_CPU_VECTOR_WIDTH``
    (128, 256 or 512) chooses another width.

    The option goes with the compilation of this one function, so ``fn`` must be
    called at the top level, never inside another :func:`jax.jit` (JAX refuses
    compiler options on a nested jit). The single-run :func:`auvjax.simulate` is not
    wrapped: users may call it under their own jit, and one run has no batch to
    vectorise.
    """
    if jax.default_backend() == "cpu":
        opts = dict(jit_kwargs.pop("compiler_options", None) or {})
        opts["xla_cpu_prefer_vector_width"] = cpu_vector_width()
        jit_kwargs["compiler_options"] = opts
    return jax.jit(fn, **jit_kwargs)


def resolve_devices(devices) -> list:
    """``devices`` as a list: ``None`` = all of ``jax.devices()``, a count = the first
    that many, or a non-empty list as given (``ValueError`` otherwise)."""
    if devices is None:
        return list(jax.devices())
    if isinstance(devices, (int, np.integer)):
        avail = jax.devices()
        if not 1 <= devices <= len(avail):
            raise ValueError(f"devices = {devices} must be between 1 and the {len(avail)} "
                             "available JAX devices")
        return list(avail[: int(devices)])
    devices = list(devices)
    if not devices:
        raise ValueError("devices must not be empty")
    return devices


def batch_devices(n: int, devices) -> list:
    """The devices a batch of ``n`` runs is split over without padding: the largest
    leading subset of ``devices`` whose size divides ``n``. With several processes a
    program must span every process, so it is all of ``devices`` if their number
    divides ``n``, else this process's first local device (each process then computes
    the whole batch itself, with the same result)."""
    devices = list(devices)
    if n % len(devices) == 0:
        return devices
    if jax.process_count() > 1:
        return [jax.local_devices()[0]]
    return devices[:max(d for d in range(1, len(devices) + 1) if n % d == 0)]


def auto_chunk(n: int, ndev: int, max_chunk: int = DEFAULT_MAX_CHUNK) -> int:
    """Equal chunks of at most ``max_chunk`` runs, a multiple of the device count."""
    n_chunks = -(-n // max_chunk)
    c = -(-n // n_chunks)
    return -(-c // ndev) * ndev


class ShardedRuns(NamedTuple):
    """A function split over a device mesh (:func:`shard_runs`) and that mesh."""

    fn: Any
    mesh: Mesh


def shard_runs(fn, devices, in_specs) -> ShardedRuns:
    """``fn`` with the leading (run) axis of its outputs, and of the inputs whose spec
    is ``P("batch")``, split over ``devices``; returns :class:`ShardedRuns`.

    Independent runs: each device runs its slice, no collective at all; ``shard_map``
    makes that layout explicit. The core's loop carry starts from constants (step
    counter, t = 0), which shard_map's varying-axis check would reject in ``lax.scan``;
    nothing in the body communicates, so the check is off. Shared by the Monte Carlo
    batch and the tuner's cost.
    """
    mesh = Mesh(np.asarray(devices), ("batch",))
    return ShardedRuns(jax.shard_map(fn, mesh=mesh, in_specs=in_specs, out_specs=P("batch"),
                                     check_vma=False), mesh)


def put_batch(a, mesh):
    """Place the host array ``a`` split along its leading (run) axis over ``mesh``.

    On several hosts every process holds the same sampled inputs (same seed) and
    provides the shards of its own devices."""
    sh = NamedSharding(mesh, P("batch"))
    if jax.process_count() == 1:
        return jax.device_put(a, sh)
    return jax.make_array_from_callback(a.shape, sh, lambda ix: a[ix])


def _identity(x):
    return x


def fetch_batch(tree):
    """The per-run outputs ``tree`` as host arrays. Global arrays that span several
    processes are gathered from all of them in one replicating program (one
    collective for the whole tree); process-local ones are just copied."""
    if jax.process_count() == 1:
        return jax.device_get(tree)
    leaves, treedef = jax.tree.flatten(tree)
    glob = [i for i, a in enumerate(leaves)
            if isinstance(a, jax.Array) and not a.is_fully_addressable]
    if glob:
        rep = NamedSharding(leaves[glob[0]].sharding.mesh, P())
        got = jax.jit(_identity, out_shardings=rep)([leaves[i] for i in glob])
        for i, a in zip(glob, got):
            leaves[i] = a
    return jax.tree.unflatten(treedef, [np.asarray(a) for a in leaves])


def default_cpu_devices() -> int:
    """``$AUVJAX_CPU_DEVICES`` if set, else the number of cores this process may use."""
    env = os.environ.get("AUVJAX_CPU_DEVICES")
    if env:
        try:
            k = int(env)
        except ValueError:
            raise ValueError(f"AUVJAX_CPU_DEVICES must be a positive integer, got {env!r}")
        if k < 1:
            raise ValueError(f"AUVJAX_CPU_DEVICES must be a positive integer, got {env!r}")
        return k
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def set_cpu_devices(k: int) -> bool:
    """Ask JAX for ``k`` host CPU devices if its backends are not initialised yet.

    Returns True if the setting was applied. An explicit
    ``--xla_force_host_platform_device_count`` in ``XLA_FLAGS`` is left alone. Once a
    backend exists JAX refuses a new ``jax_num_cpu_devices`` (``RuntimeError``); the
    devices then stay as they are, with a warning if their number differs from ``k``.
    """
    if "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return False
    try:
        jax.config.update("jax_num_cpu_devices", int(k))
    except RuntimeError:  # JAX's check: the backends are already initialised
        n = len(jax.devices("cpu"))
        if n != k:
            warnings.warn(f"JAX is already initialised with {n} CPU device(s); "
                          f"--cpu-devices {k} has no effect", stacklevel=2)
        return False
    return True


def init_distributed(coordinator: Optional[str] = None, num_processes: Optional[int] = None,
                     process_id: Optional[int] = None) -> None:
    """Join a multi-process run: ``jax.distributed.initialize`` with these arguments.

    Arguments left ``None`` are filled in by JAX from its environment
    (``JAX_COORDINATOR_ADDRESS``, or its cluster detection: Slurm, Open MPI,
    Kubernetes, Cloud TPU). Must be called before the first JAX computation (like
    :func:`set_cpu_devices`), in every process. CPU devices talk through gloo
    collectives. SIGTERM keeps the handler it had before (JAX's preemption service
    would otherwise take it). A second call in the same process does nothing.
    """
    if jax.distributed.is_initialized():
        return
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    # JAX's preemption service installs its own SIGTERM handler, which swallows the
    # signal (the process would not stop); auvjax handles SIGTERM like Ctrl-C, so the
    # Python-level handler in place before is put back.
    term = signal.getsignal(signal.SIGTERM)
    jax.distributed.initialize(coordinator_address=coordinator, num_processes=num_processes,
                               process_id=process_id)
    if term is not None:
        signal.signal(signal.SIGTERM, term)


def is_writer() -> bool:
    """True in the process that writes the outputs: process 0 (the only one when
    ``jax.distributed`` is not used)."""
    return jax.process_index() == 0
