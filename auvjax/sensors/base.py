"""The sensor protocol: what a navigator reads of the true state, and how.

A suite (:class:`SensorSuite`) holds one :class:`Sensor` per channel, or ``None`` for a
channel the vehicle lacks:

========== ============================== ===== ==========================
channel    measures                       size  unit
========== ============================== ===== ==========================
heading    ``psi`` (compass / AHRS)       1     rad, wrapped to (-pi, pi]
gyro       ``r`` (yaw-rate gyro)          1     rad/s
dvl        ``(u, v)`` (DVL, bottom lock)  2     m/s
fix        ``(x, y)`` (USBL / GNSS)       2     m
========== ============================== ===== ==========================

Each channel's reading at a control instant ``t_j = j T_c`` is

    ``z_j = h(q(t_j - d)) + b_j + sigma w_j``,  ``w_j ~ N(0, I)``,

with ``h`` the row above, ``d`` the delay (the fix only; 0 elsewhere), ``b_j`` the bias:
``b_0 ~ N(bias, bias_sigma^2 I)`` once per run (a constant, unknown turn-on bias) and
``b_{j+1} = b_j + bias_walk sqrt(T_c) w'_j`` (a random walk; ``bias_walk = 0``: constant).
A reading is *available* at ``t_j`` when the sensor has a sample then and it is not
lost: a sensor slower than the controller samples every ``m = f_c / f_s`` instants
(``m`` a whole number), a faster one is read once per control period (its latest
sample); each sample is independently lost with probability ``dropout`` (a DVL's
bottom lock, an acoustic fix). The suite is sampled on the TRUE state at the control
instants only (the navigation runs with the controller, :mod:`auvjax._navloop`).

Noise comes from a per-run ``jax.random`` key: the readings of instant ``j`` from
``fold_in(key, j)``, so a run is reproducible per key, independent of how the batch is
vmapped or sharded, and the noise is a constant of every gradient.

The rates and the delay are static (they set the sampling pattern and the delay
buffer's length: changing them recompiles); every other number is a traced leaf.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from .._numerics import wrap_angle

__all__ = ["Sensor", "SensorSuite", "Reading", "Measurements", "SensorState", "CHANNELS",
           "check_suite", "sample_periods", "delay_periods", "init_sensors", "sample"]

#: ``{channel: (size, unit, the true-state fields it measures)}``.
CHANNELS = {"heading": (1, "rad", ("psi",)), "gyro": (1, "rad/s", ("r",)),
            "dvl": (2, "m/s", ("u", "v")), "fix": (2, "m", ("x", "y"))}


@dataclasses.dataclass(frozen=True)
class Sensor:
    """One sensor channel of a :class:`SensorSuite` (module docstring for the model).

    Attributes:
        rate: sampling rate ``f_s`` [Hz], > 0 and <= the integration rate ``1 / sim.dt``;
            slower than the control rate: ``f_c / f_s`` a whole number. Static.
        sigma: white-noise standard deviation per axis [unit of the channel], >= 0.
        bias: mean of the constant bias [unit], known to a navigator (usually 0).
        bias_sigma: standard deviation of the run's constant bias about ``bias`` [unit], >= 0.
        bias_walk: random-walk intensity of the bias [unit/sqrt(s)], >= 0.
        dropout: probability that a sample is lost, in [0, 1].
        delay: age of a reading when it arrives [s], >= 0, a whole number of control
            periods ``T_c`` (the fix only). Static.
    """

    rate: float = dataclasses.field(default=1.0, metadata=dict(static=True))
    sigma: Any = 0.0
    bias: Any = 0.0
    bias_sigma: Any = 0.0
    bias_walk: Any = 0.0
    dropout: Any = 0.0
    delay: float = dataclasses.field(default=0.0, metadata=dict(static=True))

    replace = dataclasses.replace


@dataclasses.dataclass(frozen=True)
class SensorSuite:
    """The sensors of a vehicle, one :class:`Sensor` per channel of :data:`CHANNELS`
    (``None``: the vehicle has none). A pytree: the rates and delays static."""

    heading: Optional[Sensor] = None
    gyro: Optional[Sensor] = None
    dvl: Optional[Sensor] = None
    fix: Optional[Sensor] = None

    replace = dataclasses.replace

    def present(self) -> tuple:
        """The channels this suite has, in :data:`CHANNELS` order."""
        return tuple(c for c in CHANNELS if getattr(self, c) is not None)


jax.tree_util.register_dataclass(Sensor)
jax.tree_util.register_dataclass(SensorSuite)


class Reading(NamedTuple):
    """One channel's reading at a control instant: ``z`` (its size) and ``available``
    (a boolean: false when there is no sample at this instant or it was lost)."""

    z: Any
    available: Any


class Measurements(NamedTuple):
    """The readings of a suite at one control instant (``None`` for an absent channel)."""

    heading: Optional[Reading] = None
    gyro: Optional[Reading] = None
    dvl: Optional[Reading] = None
    fix: Optional[Reading] = None


class SensorState(NamedTuple):
    """What a suite carries from one instant to the next: ``bias`` (``{channel:
    (size,) array}``, the true biases) and ``past`` (the true positions of the last
    ``D`` instants, oldest first, ``(D, 2)``, for a delayed fix; ``(0, 2)`` without)."""

    bias: dict
    past: Any


def _number(name, x):
    """``x`` as a float when concrete (``None`` for a tracer); ``ValueError`` naming
    ``name`` for a non-finite value."""
    if isinstance(x, jax.core.Tracer):
        return None
    v = float(np.asarray(x).reshape(-1)[0])
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return v


def check_suite(suite: SensorSuite, control_rate: float, dt: float) -> None:
    """Validate a suite's concrete values before tracing, for control at
    ``control_rate`` [Hz] and RK4 steps ``dt`` [s]: ``ValueError`` naming
    ``sensors.<channel>_<field>`` (the configuration's key) and the value."""
    if not isinstance(suite, SensorSuite):
        raise ValueError(f"sensors: expected an auvjax.sensors.SensorSuite, got "
                         f"{type(suite).__name__}")
    for ch in suite.present():
        s = getattr(suite, ch)
        key = f"sensors.{ch}"
        if not isinstance(s, Sensor):
            raise ValueError(f"{key}: expected an auvjax.sensors.Sensor, got {type(s).__name__}")
        rate = _number(f"{key}_rate", s.rate)
        if rate <= 0:
            raise ValueError(f"{key}_rate must be > 0 [Hz] (0 in a configuration: no "
                             f"{ch}), got {rate!r}")
        if rate * dt > 1.0 + 1e-9:
            raise ValueError(f"{key}_rate = {rate!r} Hz must be <= the integration rate "
                             f"1/sim.dt = {1.0 / dt!r} Hz")
        if rate < control_rate * (1 - 1e-9):
            m = control_rate / rate
            if abs(m - round(m)) > 1e-9 * m:
                raise ValueError(f"{key}_rate = {rate!r} Hz: sim.control_rate / rate = "
                                 f"{m:.6g} must be a whole number (a sensor slower than the "
                                 "controller samples every m-th control instant)")
        for f in ("sigma", "bias_sigma", "bias_walk"):
            v = _number(f"{key}_{f}", getattr(s, f))
            if v is not None and v < 0:
                raise ValueError(f"{key}_{f} must be >= 0, got {v!r}")
        _number(f"{key}_bias", s.bias)
        p = _number(f"{key}_dropout", s.dropout)
        if p is not None and not 0.0 <= p <= 1.0:
            raise ValueError(f"{key}_dropout must be in [0, 1] (a probability), got {p!r}")
        d = _number(f"{key}_delay", s.delay)
        if d != 0.0 and ch != "fix":
            raise ValueError(f"{key}_delay: only the fix may be delayed, got {d!r}")
        if d < 0:
            raise ValueError(f"{key}_delay must be >= 0 [s], got {d!r}")
        n = d * control_rate
        if abs(n - round(n)) > 1e-9 * max(1.0, n):
            raise ValueError(f"{key}_delay = {d!r} s must be a whole number of control "
                             f"periods 1/sim.control_rate = {1.0 / control_rate:.6g} s")


def sample_periods(suite: SensorSuite, control_rate: float) -> dict:
    """``{channel: m}``: a present channel has a sample every ``m`` control instants
    (``m = 1`` for a sensor at least as fast as the controller). Static."""
    return {ch: max(1, round(control_rate / getattr(suite, ch).rate)) for ch in suite.present()}


def delay_periods(suite: SensorSuite, control_rate: float) -> int:
    """The fix's delay in control periods, ``D = d f_c`` (0 without a fix). Static."""
    return 0 if suite.fix is None else round(suite.fix.delay * control_rate)


def _true(ch, q):
    return jnp.stack([getattr(q, f) for f in CHANNELS[ch][2]])


def init_sensors(suite: SensorSuite, key, q0, delay: int) -> SensorState:
    """The suite's state at ``t = 0``: each channel's bias drawn from ``N(bias,
    bias_sigma^2)`` with ``key``, and the delay buffer (``delay`` control periods,
    :func:`delay_periods`) filled with the start position."""
    bias = {}
    for i, ch in enumerate(suite.present()):
        s = getattr(suite, ch)
        w = jax.random.normal(jax.random.fold_in(key, i), (CHANNELS[ch][0],), q0.x.dtype)
        bias[ch] = s.bias + s.bias_sigma * w
    past = jnp.tile(jnp.stack([q0.x, q0.y])[None], (delay, 1))
    return SensorState(bias=bias, past=past)


def sample(suite: SensorSuite, periods: dict, key, j, q, state: SensorState, T_c):
    """``(Measurements, state)``: the readings at control instant ``j`` (traced int) of
    the true :class:`auvjax.State` ``q``, and the state at the next instant (biases
    walked by ``T_c`` [s], the delay buffer shifted). ``key``: the run's key; the
    instant's noise is drawn from ``fold_in(key, j)``."""
    kj = jax.random.fold_in(key, j)
    D = state.past.shape[0]
    readings, bias = {}, {}
    for i, ch in enumerate(suite.present()):
        s = getattr(suite, ch)
        size = CHANNELS[ch][0]
        k_noise, k_drop, k_walk = jax.random.split(jax.random.fold_in(kj, i), 3)
        dtype = q.x.dtype
        h = state.past[0] if (ch == "fix" and D) else _true(ch, q)
        z = h + state.bias[ch] + s.sigma * jax.random.normal(k_noise, (size,), dtype)
        if ch == "heading":
            z = wrap_angle(z)
        lag = D if ch == "fix" else 0
        due = ((j - lag) % periods[ch] == 0) & (j >= lag)
        kept = jax.random.uniform(k_drop, (), dtype) >= s.dropout
        readings[ch] = Reading(z=z, available=due & kept)
        bias[ch] = state.bias[ch] + s.bias_walk * jnp.sqrt(T_c) * jax.random.normal(
            k_walk, (size,), dtype)
    past = state.past
    if D:
        past = jnp.concatenate([past[1:], jnp.stack([q.x, q.y])[None]])
    return Measurements(**readings), SensorState(bias=bias, past=past)
