"""Devices and sharding of a batch of independent runs, shared by the Monte Carlo
batch and the tuner.

The batch axis is split over a one-axis device mesh ``('batch',)`` with
``jax.shard_map``; runs never talk to each other, so the sharded program has no
communication at all. On a CPU-only machine, split the host into one XLA device per
core before JAX starts (:func:`set_cpu_devices`, or
``XLA_FLAGS=--xla_force_host_platform_device_count=k``): one CPU device leaves cores
idle. After ``jax.distributed.initialize()`` on every host the mesh spans all devices
of all hosts (each process samples the same inputs from the same seed, feeds its own
shards and gathers the per-run results).
"""

from __future__ import annotations

import os
import warnings

import jax
import numpy as np
from jax._src import xla_bridge
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

__all__ = ["DEFAULT_MAX_CHUNK", "resolve_devices", "auto_chunk", "shard_runs",
           "put_batch", "fetch_batch", "default_cpu_devices", "set_cpu_devices"]

#: Largest chunk chosen automatically (runs per compiled batch). Measured on a 2-core
#: CPU: 512-1024 runs per call were as fast as or faster than 4096 (cache), and
#: smaller chunks keep memory low.
DEFAULT_MAX_CHUNK = 1024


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


def auto_chunk(n: int, ndev: int, max_chunk: int = DEFAULT_MAX_CHUNK) -> int:
    """Equal chunks of at most ``max_chunk`` runs, a multiple of the device count."""
    n_chunks = -(-n // max_chunk)
    c = -(-n // n_chunks)
    return -(-c // ndev) * ndev


def shard_runs(fn, devices, in_specs):
    """``fn`` with the leading (run) axis of its outputs, and of the inputs whose spec
    is ``P("batch")``, split over ``devices``; returns ``(sharded fn, mesh)``.

    Independent runs: each device runs its slice, no collective at all; ``shard_map``
    makes that layout explicit. The core's loop carry starts from constants (step
    counter, t = 0), which shard_map's varying-axis check would reject in ``lax.scan``;
    nothing in the body communicates, so the check is off. Shared by the Monte Carlo
    batch and the tuner's cost.
    """
    mesh = Mesh(np.asarray(devices), ("batch",))
    return jax.shard_map(fn, mesh=mesh, in_specs=in_specs, out_specs=P("batch"),
                         check_vma=False), mesh


def put_batch(a, mesh):
    """Place the host array ``a`` split along its leading (run) axis over ``mesh``.

    On several hosts every process holds the same sampled inputs (same seed) and
    provides the shards of its own devices."""
    sh = NamedSharding(mesh, P("batch"))
    if jax.process_count() == 1:
        return jax.device_put(a, sh)
    return jax.make_array_from_callback(a.shape, sh, lambda ix: a[ix])


def fetch_batch(tree):
    """The per-run outputs ``tree`` as host arrays (gathered from every process)."""
    if jax.process_count() == 1:
        return jax.device_get(tree)
    return multihost_utils.process_allgather(tree, tiled=True)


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
    ``--xla_force_host_platform_device_count`` in ``XLA_FLAGS`` is left alone.
    """
    if "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return False
    if xla_bridge.backends_are_initialized():
        if len(jax.devices("cpu")) != k:
            warnings.warn(f"JAX is already initialised with {len(jax.devices('cpu'))} CPU "
                          f"device(s); --cpu-devices {k} has no effect", stacklevel=2)
        return False
    jax.config.update("jax_num_cpu_devices", int(k))
    return True
