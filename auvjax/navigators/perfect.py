"""``perfect``: the controller reads the true state (the loop without navigation)."""

from __future__ import annotations

import dataclasses

from .base import Navigator

__all__ = ["Perfect"]


@dataclasses.dataclass(frozen=True)
class Perfect(Navigator):
    """The true state, exactly: :func:`auvjax.simulate` runs its loop without sensors or
    filter (bit for bit the run without ``navigation``), so its methods are never
    called there; as a filter it is the identity on a state that is the estimate."""

    reads_truth = True

    def default_params(self, scenario):
        return ()

    def prior_sigma(self, params, sensors):
        raise NotImplementedError("perfect navigation has no prior: it reads the truth")

    def init(self, estimate, params, sensors, delay):
        return estimate

    def update(self, state, measurements, params, sensors):
        return state

    def predict(self, state, tau, dt, steps, params, sensors):
        return state

    def estimate(self, state):
        return state

    def covariance(self, state):
        raise NotImplementedError("perfect navigation has no covariance")
