"""Navigation in the loop: sensors, a navigator and the controller at the control
instants (docs/navigation.md "In the loop").

Navigation needs sampled-data control (``sim.control_rate > 0``, :mod:`auvjax._hold`).
At each control instant ``t_j = j T_c`` the sensors sample the TRUE state, the
navigator updates with the readings available then, the controller is evaluated on its
estimate of ``(x, y, psi, u, v, r)`` (with the virtual target's ``s``, ``eta`` and its
own state, which it propagates itself), and its outputs are held over ``[t_j,
t_{j+1})``; the navigator then predicts to ``t_{j+1}`` under the held forces. This
runs in a ``lax.cond`` on the step counter, which is the same for every run of a batch,
so under ``vmap`` only the instants pay for the filter. The navigation state and the
run's key ride in the scan's carry (:class:`NavCarry`).
"""

from __future__ import annotations

from typing import Any, NamedTuple, Optional

import jax
import jax.numpy as jnp

from ._hold import Held
from ._numerics import wrap_angle
from ._state import State
from .navigators.base import Navigation, NavRecord, VEHICLE_STATES, check_navigator
from .sensors.base import SensorState, check_suite, delay_periods, init_sensors, sample, \
    sample_periods

__all__ = ["NavInfo", "NavCarry", "check_navigation", "nav_init", "nav_control"]


class NavInfo(NamedTuple):
    """The static facts of a run's navigation: ``periods`` (``((channel, m), ...)``,
    :func:`auvjax.sensors.base.sample_periods`), ``delay`` (the fix's, in control
    periods) and ``steps`` (RK4 steps per control period)."""

    periods: tuple
    delay: int
    steps: int


class NavCarry(NamedTuple):
    """What the loop carries: the sensors' state, the navigator's (the prior for the
    next instant) and the :class:`auvjax.navigators.NavRecord` of the last instant."""

    sensor: SensorState
    filt: Any
    record: NavRecord


def check_navigation(navigation: Optional[Navigation], options, steps) -> Optional[NavInfo]:
    """Validate ``navigation`` for :class:`auvjax.SimOptions` ``options`` before tracing
    (``ValueError`` naming the key); ``None`` for no navigation or ``perfect`` (the loop
    on the true state), else its :class:`NavInfo`. ``steps``: RK4 steps per control
    period (``None``: continuous control)."""
    if navigation is None:
        return None
    if not isinstance(navigation, Navigation):
        raise ValueError(f"navigation: expected an auvjax.navigators.Navigation, got "
                         f"{type(navigation).__name__}")
    nav = check_navigator(navigation.navigator)
    if nav.reads_truth:
        return None
    if steps is None:
        raise ValueError(f"sim.control_rate must be > 0 [Hz] for navigation.type = "
                         f"{nav.name!r}: navigation runs at the control instants")
    f_c = options.control_rate
    check_suite(navigation.sensors, f_c, options.dt)
    nav.check(navigation.sensors, navigation.params)
    scale = navigation.initial_scale
    if not isinstance(scale, jax.core.Tracer) and not float(scale) >= 0:
        raise ValueError(f"navigation.initial_scale must be >= 0, got {scale!r}")
    periods = tuple(sample_periods(navigation.sensors, f_c).items())
    return NavInfo(periods=periods, delay=delay_periods(navigation.sensors, f_c), steps=steps)


def _vector(q):
    return jnp.stack([getattr(q, f) for f in VEHICLE_STATES])


def _record(nav, filt, t, q) -> NavRecord:
    est = nav.estimate(filt)
    err = (est - _vector(q)).at[2].set(wrap_angle(est[2] - q.psi))
    nees = err @ jnp.linalg.solve(nav.covariance(filt), err)
    return NavRecord(t=t, estimate=est, error=err, variance=nav.variances(filt), nees=nees)


def _keys(key):
    """``(initial error, sensor biases, per-instant noise)`` keys of a run."""
    k = jax.random.split(key, 3)
    return k[0], k[1], k[2]


def nav_init(navigation: Navigation, info: NavInfo, q0: State, t0) -> NavCarry:
    """The navigation at ``t = 0``: the initial estimate (the true start plus
    ``initial_scale`` times a draw from the navigator's prior), the filter, the sensors."""
    nav, sensors, params = navigation.navigator, navigation.sensors, navigation.params
    k_init, k_bias, _ = _keys(navigation.key)
    x0 = _vector(q0)
    w = jax.random.normal(k_init, (len(VEHICLE_STATES),), x0.dtype)
    est = x0 + navigation.initial_scale * nav.prior_sigma(params, sensors) * w
    filt = nav.init(est, params, sensors, info.delay)
    sensor = init_sensors(sensors, k_bias, q0, info.delay)
    return NavCarry(sensor=sensor, filt=filt, record=_record(nav, filt, t0, q0))


def nav_control(t, i, z, nc: NavCarry, held: Held, *, navigation: Navigation, info: NavInfo,
                dt, control):
    """``(nav_carry, held)`` after step ``i`` (unbatched) starts at ``(t, z)``: at a
    control instant (``i`` a multiple of ``info.steps``) the sensors, the update, the
    controller on the estimate (``control(t, q_hat, controller_state)``, its
    :class:`auvjax.ControllerOutput`) and the prediction to the next instant; else
    ``(nc, held)`` unchanged."""
    nav, sensors, params = navigation.navigator, navigation.sensors, navigation.params
    q, _, cs = z
    _, _, k_run = _keys(navigation.key)

    def at_instant(ops):
        nc_, _ = ops
        j = i // info.steps
        meas, sensor = sample(sensors, dict(info.periods), k_run, j, q, nc_.sensor,
                              info.steps * dt)
        filt = nav.update(nc_.filt, meas, params, sensors)
        est = nav.estimate(filt)
        q_hat = q._replace(**{f: est[n] for n, f in enumerate(VEHICLE_STATES)})
        h = Held.of(control(t, q_hat, cs))
        record = _record(nav, filt, t, q)
        filt = nav.predict(filt, (h.tau_u, h.tau_v, h.tau_r), dt, info.steps, params, sensors)
        return NavCarry(sensor=sensor, filt=filt, record=record), h

    return jax.lax.cond(i % info.steps == 0, at_instant, lambda ops: ops, (nc, held))
