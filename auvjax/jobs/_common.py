"""Small helpers shared by the jobs."""

from __future__ import annotations

from collections import namedtuple

import jax
import numpy as np

__all__ = ["save_every_for", "trajectory_arrays", "samples", "devices_used"]


def devices_used() -> dict:
    """``{"sim.cpu_devices": k}``, the host devices this process split a batch over,
    for a saved ``config.toml`` (a batch's last bits depend on it); ``{}`` off the CPU."""
    if jax.default_backend() != "cpu":
        return {}
    return {"sim.cpu_devices": jax.local_device_count()}


def save_every_for(n_steps: int, target: int) -> int:
    """The smallest divisor of ``n_steps`` giving at most ``target`` saved samples (for
    the figures of a run saved with ``sim.save_every = none``)."""
    for se in range(max(1, n_steps // target), n_steps + 1):
        if n_steps % se == 0:
            return se
    return n_steps


def trajectory_arrays(traj) -> dict:
    """``{name: NumPy array}`` of a trajectory record, nested NamedTuples (a
    :class:`auvjax.Trajectory`'s ``signals``) flattened as ``parent_field``; empty
    ones dropped. What ``trajectory.npz`` holds."""
    out = {}
    for k, v in traj._asdict().items():
        if hasattr(v, "_asdict"):
            out.update({f"{k}_{kk}": vv for kk, vv in trajectory_arrays(v).items()})
        elif isinstance(v, tuple) and not v:
            continue
        else:
            out[k] = np.asarray(v)
    return out


def samples(arrays: dict):
    """The arrays of :func:`trajectory_arrays` as one NamedTuple (what the figures read)."""
    return namedtuple("Samples", list(arrays))(**arrays)
