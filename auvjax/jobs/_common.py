"""Small helpers shared by the jobs."""

from __future__ import annotations

__all__ = ["save_every_for"]


def save_every_for(n_steps: int, target: int) -> int:
    """The smallest divisor of ``n_steps`` giving at most ``target`` saved samples (for
    the figures of a run saved with ``sim.save_every = none``)."""
    for se in range(max(1, n_steps // target), n_steps + 1):
        if n_steps % se == 0:
            return se
    return n_steps
