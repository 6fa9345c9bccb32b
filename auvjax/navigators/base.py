"""The navigator protocol: what stands between the sensors and the controller.

A navigator is a small, hashable, static description (a frozen dataclass: its choices
are compile-time constants) with a parameter pytree of its own (its noise levels and
its model of the vehicle, :meth:`Navigator.default_params`) and a state that the
simulator carries between control instants. At every control instant ``t_j``
(:mod:`auvjax._navloop`) the simulator

1. samples the sensors on the true state (:func:`auvjax.sensors.sample`);
2. calls :meth:`Navigator.update` with the readings available now (each a
   :class:`auvjax.sensors.Reading` with its ``available`` flag: the update is masked,
   never skipped by Python control flow, so a batch stays one program);
3. hands the controller :meth:`Navigator.estimate` in place of the true pose and body
   velocities (the virtual target's ``s``, ``eta`` and the controller's own state stay
   the controller's: it integrates them itself);
4. calls :meth:`Navigator.predict` with the forces the controller commands, which are
   held over ``[t_j, t_{j+1})``: the state it returns is the prior for ``t_{j+1}``.

The state vector of a navigator starts with the vehicle's ``(x, y, psi, u, v, r)`` [m,
m, rad, m/s, m/s, rad/s]; :meth:`Navigator.covariance` is the covariance of that block.
"""

from __future__ import annotations

import abc
import dataclasses
from typing import Any, ClassVar, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..sensors.base import SensorSuite

__all__ = ["Navigator", "Navigation", "NavRecord", "VEHICLE_STATES", "check_navigator",
           "record_arrays", "run_keys"]

#: The vehicle states every navigator estimates, in the order of its state vector.
VEHICLE_STATES = ("x", "y", "psi", "u", "v", "r")


class Navigator(abc.ABC):
    """Base class of the navigators (see the module docstring for the protocol).

    ``requires``: the sensor channels it cannot work without (a suite lacking one is
    refused before tracing, naming ``sensors.<channel>_rate``). ``reads_truth``: true
    for :class:`auvjax.navigators.Perfect`, which the simulator replaces by the true
    state (the loop without navigation).
    """

    requires: ClassVar[tuple] = ()
    reads_truth: ClassVar[bool] = False

    @abc.abstractmethod
    def default_params(self, scenario) -> Any:
        """The parameter pytree for ``scenario`` (its vehicle as the navigator's model)."""

    def check(self, sensors: SensorSuite, params) -> None:
        """Validate concrete parameters before tracing (``ValueError`` naming
        ``navigation.<key>``); the default checks ``requires``."""
        for ch in self.requires:
            if getattr(sensors, ch) is None:
                raise ValueError(f"sensors.{ch}_rate: navigation.type = {self.name!r} needs "
                                 f"a {ch} sensor, and the suite has none")

    @property
    def name(self) -> str:
        """Its ``[navigation] type``."""
        return type(self).__name__.lower()

    @abc.abstractmethod
    def prior_sigma(self, params, sensors: SensorSuite):
        """``(6,)``: the standard deviations of the initial estimate of
        :data:`VEHICLE_STATES` that the navigator assumes (its prior)."""

    @abc.abstractmethod
    def init(self, estimate, params, sensors: SensorSuite, delay: int) -> Any:
        """The state at ``t = 0`` from the initial ``(6,)`` estimate of
        :data:`VEHICLE_STATES`; ``delay``: the fix's delay in control periods (static)."""

    @abc.abstractmethod
    def update(self, state, measurements, params, sensors: SensorSuite) -> Any:
        """The state after the available readings of
        :class:`auvjax.sensors.Measurements` (masked by their ``available``)."""

    @abc.abstractmethod
    def predict(self, state, tau, dt, steps: int, params, sensors: SensorSuite) -> Any:
        """The state one control period ``steps dt`` [s] later under the commanded forces
        ``tau = (tau_u, tau_v, tau_r)`` [N, N, N m], held over it (``steps`` static)."""

    @abc.abstractmethod
    def estimate(self, state):
        """``(6,)``: the estimate of :data:`VEHICLE_STATES`."""

    @abc.abstractmethod
    def covariance(self, state):
        """``(6, 6)``: its covariance (the vehicle block)."""

    def variances(self, state):
        """The diagonal of the full covariance (every state of the navigator)."""
        return jnp.diag(self.covariance(state))


def check_navigator(navigator) -> Navigator:
    """``ValueError`` naming ``navigation.type`` unless ``navigator`` is a
    :class:`Navigator`."""
    if not isinstance(navigator, Navigator):
        raise ValueError(f"navigation.type: expected an auvjax.navigators.Navigator, got "
                         f"{type(navigator).__name__}")
    return navigator


@dataclasses.dataclass(frozen=True)
class Navigation:
    """Navigation in the loop, the argument ``navigation`` of :func:`auvjax.simulate`.

    Attributes:
        navigator: the :class:`Navigator` (static).
        sensors: the :class:`auvjax.sensors.SensorSuite` it reads.
        params: its parameters (``navigator.default_params(scenario)``).
        key: the run's ``jax.random`` key (sensor noise, biases, initial error); vmap
            over keys for a batch of noise seeds.
        initial_scale: the initial estimate is the true start plus ``initial_scale``
            times a draw from the navigator's prior (:meth:`Navigator.prior_sigma`):
            0 = a perfect initial estimate, 1 = an error as large as assumed.
    """

    navigator: Navigator = dataclasses.field(metadata=dict(static=True))
    sensors: SensorSuite
    params: Any
    key: Any
    initial_scale: Any = 0.0

    replace = dataclasses.replace


jax.tree_util.register_dataclass(Navigation)


class NavRecord(NamedTuple):
    """The navigation at a control instant ``t`` [s] (after its update).

    Attributes:
        t: the instant [s].
        estimate: ``(6,)`` estimate of :data:`VEHICLE_STATES`.
        error: ``(6,)`` estimate minus truth (the heading's wrapped to (-pi, pi]).
        variance: the diagonal of the navigator's covariance (all its states).
        nees: ``error^T P^-1 error`` with ``P`` the ``(6, 6)`` vehicle block [-]: chi-square
            with 6 degrees of freedom for a consistent filter.
    """

    t: Any
    estimate: Any
    error: Any
    variance: Any
    nees: Any


def record_arrays(record: NavRecord) -> dict:
    """``{name: NumPy array}`` of stacked :class:`NavRecord` s, for ``trajectory.npz``:
    ``nav_t`` [s] (the control instant of each sample's estimate), ``est_<state>`` (the
    estimate) and ``nav_true_<state>`` (the truth at that instant) of every
    :data:`VEHICLE_STATES`, ``nav_var`` (the covariance diagonal, one column per filter
    state) and ``nav_nees``."""
    est, err = np.asarray(record.estimate), np.asarray(record.error)
    out = {"nav_t": np.asarray(record.t)}
    for i, f in enumerate(VEHICLE_STATES):
        out[f"est_{f}"] = est[..., i]
        out[f"nav_true_{f}"] = est[..., i] - err[..., i]
    out["nav_var"] = np.asarray(record.variance)
    out["nav_nees"] = np.asarray(record.nees)
    return out


def run_keys(seed: int, n: int):
    """The noise keys of ``n`` runs: run ``i`` gets ``fold_in(jax.random.key(seed), i)``
    (the same key whatever ``n``, the chunking or the devices)."""
    base = jax.random.key(seed)
    return jax.vmap(lambda i: jax.random.fold_in(base, i))(jnp.arange(n, dtype=jnp.uint32))
