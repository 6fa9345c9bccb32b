r"""A multi-rate extended Kalman filter on the 3-DOF model (docs/navigation.md "The EKF").

State ``x = (x, y, psi, u, v, r[, V_x, V_y][, b_psi, b_r, b_u, b_v])``: the vehicle's
pose and body velocities over ground [m, m, rad, m/s, m/s, rad/s], optionally a
constant inertial current [m/s] (``estimate_current``) and the biases of the heading
[rad], gyro [rad/s] and DVL [m/s] channels the suite has (``estimate_bias``; the fix's
is not estimated).

Process model (the controller's model, (1)-(2), with a constant irrotational current in
the form of Fossen 2011 §10.3, :func:`auvjax._vehicle.current_forces`)::

    (x, y, psi)' = (u c - v s, u s + v c, r)                                  (1)
    (u, v, r)'   = (2) at (u, v, r) under tau + Delta(u, v, r, R(psi)^T V_c)  (2)
    V_c' = w_c,   b' = w_b   (random walks)

Prediction over a control period ``T_c = m dt`` under the held commanded forces,
clipped to the vehicle's thrust limits ``tau_max`` (the filter knows its own actuators'
limits, not the plant's lag or thruster losses): the mean by the simulator's RK4 (:func:`auvjax._rk4.rk4_step`) over the same ``m`` steps,
its Jacobian ``Phi = d x_{j+1} / d x_j`` by ``jax.jacfwd`` of those steps, and

    P^- = Phi P Phi^T + Q_d,   Q_d = (Phi Q_c Phi^T + Q_c) T_c / 2

(trapezoidal rule), ``Q_c = diag(q_xy^2, q_xy^2, q_psi^2, q_uv^2, q_uv^2, q_r^2,
q_current^2, q_current^2, bias_walk^2 ...)``.

Update, one channel at a time, masked by its ``available`` flag, with ``z = h(x) + n``,
``h`` linear (a state plus its bias), ``H = dh/dx`` by ``jax.jacfwd``, ``R = sigma^2 I``::

    nu = z - h(x)  (wrapped to (-pi, pi] for the heading)
    S = H P H^T + R,   K = P H^T S^-1
    x^+ = x + K nu,   P^+ = (I - K H) P (I - K H)^T + K R K^T   (Joseph form,
                                                 evaluated as P - K (P H^T)^T - P H^T K^T + K S K^T)

A fix delayed by ``D`` control periods is compared with the filter's position estimate
of ``D`` instants ago (kept in the state) and applied to the present state with the
present covariance: the first-order treatment that ignores the correlation of the
present and past errors over the delay (exact for ``D = 0``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

from .._numerics import sincos, wrap_angle
from .._rk4 import rk4_step
from .._vehicle import VehicleParams, body_accelerations, current_forces
from ..sensors.base import CHANNELS, SensorSuite
from .base import Navigator

__all__ = ["EKF", "EKFParams", "EKFState", "Layout", "layout", "process_rhs"]


class EKFParams(NamedTuple):
    """The filter's parameters (its noise levels and its model of the vehicle).

    Attributes:
        vehicle: its model of the vehicle (Table 1; the scenario's by default).
        q_xy: position random walk [m/sqrt(s)], >= 0.
        q_psi: heading random walk [rad/sqrt(s)], >= 0.
        q_uv: white acceleration noise of u, v [m/s/sqrt(s)], >= 0.
        q_r: white angular-acceleration noise of r [rad/s/sqrt(s)], >= 0.
        q_current: random walk of the current [m/s/sqrt(s)], >= 0.
        p0_xy: prior standard deviation of x, y [m], > 0.
        p0_psi: of psi [rad], > 0.
        p0_uv: of u, v [m/s], > 0.
        p0_r: of r [rad/s], > 0.
        p0_current: of each current component about its prior mean [m/s], > 0.
        current0_x: prior mean of the current's x component V_x [m/s] (0: unknown).
        current0_y: prior mean of its y component V_y [m/s].
        tau_max: the thrust limits ``(tau_u [N], tau_v [N], tau_r [N m])`` the filter
            clips the commanded forces to before predicting (``inf``: none; from the
            ``[plant]`` limits in a configuration).
    """

    vehicle: Any = VehicleParams()
    q_xy: Any = 0.01
    q_psi: Any = 0.001
    q_uv: Any = 0.02
    q_r: Any = 0.005
    q_current: Any = 0.005
    p0_xy: Any = 1.0
    p0_psi: Any = 0.05
    p0_uv: Any = 0.05
    p0_r: Any = 0.01
    p0_current: Any = 0.3
    current0_x: Any = 0.0
    current0_y: Any = 0.0
    tau_max: Any = (math.inf, math.inf, math.inf)


#: The channels whose bias the filter can estimate, and the states they read.
BIASED = ("heading", "gyro", "dvl")
_READS = {"heading": (2,), "gyro": (5,), "dvl": (3, 4), "fix": (0, 1)}


class Layout(NamedTuple):
    """Where each block sits in the state vector (static): ``n`` states, the current at
    ``current`` (``None``: not estimated), ``bias``: ``{channel: first index}``."""

    n: int
    current: Any
    bias: dict


class EKFState(NamedTuple):
    """``x`` (n,), ``P`` (n, n), ``past``: the position estimates of the last ``D``
    instants, oldest first ``(D, 2)`` [m] (a delayed fix)."""

    x: Any
    P: Any
    past: Any


@dataclasses.dataclass(frozen=True)
class EKF(Navigator):
    """The multi-rate EKF of the module docstring.

    Attributes:
        estimate_current: estimate a constant current ``(V_x, V_y)`` [m/s].
        estimate_bias: estimate the heading, gyro and DVL biases of the suite.
    """

    estimate_current: bool = True
    estimate_bias: bool = True

    requires = ("heading", "dvl")

    def default_params(self, scenario) -> EKFParams:
        return EKFParams(vehicle=scenario.vehicle)

    def check(self, sensors, params) -> None:
        super().check(sensors, params)
        for f in EKFParams._fields[1:-1]:  # the noise levels and the prior
            v = getattr(params, f)
            if isinstance(v, jax.core.Tracer):
                continue
            v = float(v)
            if f.startswith("current0_"):
                if not math.isfinite(v):
                    raise ValueError(f"navigation.{f} must be finite [m/s], got {v!r}")
                continue
            if not (v >= 0 if f.startswith("q_") else v > 0) or v != v or v == float("inf"):
                raise ValueError(f"navigation.{f} must be {'>= 0' if f.startswith('q_') else '> 0'}"
                                 f" and finite, got {v!r}")
        for c, m in zip("uvr", params.tau_max):
            if not isinstance(m, jax.core.Tracer) and not float(m) > 0:
                raise ValueError(f"plant.tau_{c}_max: the filter's thrust limit must be > 0, "
                                 f"got {float(m)!r}")

    def prior_sigma(self, params, sensors):
        p = params
        return jnp.stack([p.p0_xy, p.p0_xy, p.p0_psi, p.p0_uv, p.p0_uv, p.p0_r])

    def init(self, estimate, params, sensors, delay: int) -> EKFState:
        lay = layout(self, sensors)
        mean, sd = [estimate], [self.prior_sigma(params, sensors)]
        if lay.current is not None:
            mean.append(jnp.stack([params.current0_x, params.current0_y]).astype(estimate.dtype))
            sd.append(jnp.full(2, params.p0_current, estimate.dtype))
        for ch in lay.bias:
            s, size = getattr(sensors, ch), CHANNELS[ch][0]
            mean.append(jnp.full(size, s.bias, estimate.dtype))
            sd.append(jnp.full(size, s.bias_sigma, estimate.dtype))
        sd = jnp.concatenate(sd).astype(estimate.dtype)
        past = jnp.tile(estimate[None, :2], (delay, 1))
        return EKFState(x=jnp.concatenate(mean).astype(estimate.dtype), P=jnp.diag(sd * sd),
                        past=past)

    def predict(self, state, tau, dt, steps, params, sensors) -> EKFState:
        lay = layout(self, sensors)
        tau = tuple(jnp.clip(f, -m, m) for f, m in zip(tau, params.tau_max))
        rhs = lambda t, x: (process_rhs(x, tau, params.vehicle, lay), ())  # noqa: E731

        def propagate(x):
            step = lambda xx, _: (rk4_step(rhs, 0.0 * dt, xx, dt, zero=(jnp.zeros_like(xx), ()))[0],
                                  None)
            x1 = jax.lax.scan(step, x, None, length=steps)[0]
            return x1, x1

        Phi, x1 = jax.jacfwd(propagate, has_aux=True)(state.x)
        Qc = jnp.diag(_process_psd(params, sensors, lay, state.x.dtype))
        T = steps * dt
        half = 0.5 * T * Qc  # Phi P Phi^T + (Phi Qc Phi^T + Qc) T / 2 in one product
        P = Phi @ (state.P + half) @ Phi.T + half
        return state._replace(x=x1, P=0.5 * (P + P.T))

    def update(self, state, measurements, params, sensors) -> EKFState:
        lay = layout(self, sensors)
        x, P = state.x, state.P
        for ch in sensors.present():
            reading = getattr(measurements, ch)
            idx = _READS[ch]
            b0 = lay.bias.get(ch)

            def h(xx, idx=idx, b0=b0):
                z = xx[jnp.asarray(idx)]
                return z if b0 is None else z + xx[b0:b0 + len(idx)]

            H = jax.jacfwd(h)(x)
            zhat = h(x)
            if ch == "fix" and state.past.shape[0]:
                zhat = state.past[0]
            nu = reading.z - zhat
            if ch == "heading":
                nu = wrap_angle(nu)
            sigma = getattr(sensors, ch).sigma
            R = (sigma * sigma) * jnp.eye(len(idx), dtype=x.dtype)
            x, P = _joseph(x, P, nu, H, R, reading.available)
        past = state.past
        if past.shape[0]:
            past = jnp.concatenate([past[1:], x[None, :2]])
        return EKFState(x=x, P=P, past=past)

    def estimate(self, state):
        return state.x[:6]

    def covariance(self, state):
        return state.P[:6, :6]

    def variances(self, state):
        return jnp.diag(state.P)


def _joseph(x, P, nu, H, R, available):
    """The masked Joseph-form update (module docstring)."""
    PHt = P @ H.T
    S = H @ PHt + R
    K = PHt @ _inverse_small(S)
    # (I - K H) P (I - K H)^T + K R K^T expanded into (n, m) x (m, n) products: the same
    # form for any gain K, without the (n, n) x (n, n) products that dominate a batch
    KS = K @ S
    P1 = P - K @ PHt.T - PHt @ K.T + KS @ K.T
    return (jnp.where(available, x + K @ nu, x),
            jnp.where(available, 0.5 * (P1 + P1.T), P))


def _inverse_small(S):
    """The inverse of a 1 x 1 or 2 x 2 innovation covariance in closed form (an LU
    factorisation per channel and instant costs more than the rest of the update in a
    batch on a CPU)."""
    if S.shape[0] == 1:
        return 1.0 / S
    a, b, c, d = S[0, 0], S[0, 1], S[1, 0], S[1, 1]
    return jnp.stack([jnp.stack([d, -b]), jnp.stack([-c, a])]) / (a * d - b * c)


def layout(ekf: EKF, sensors: SensorSuite) -> Layout:
    """The :class:`Layout` of ``ekf``'s state for ``sensors`` (static)."""
    n, current, bias = 6, None, {}
    if ekf.estimate_current:
        current, n = n, n + 2
    if ekf.estimate_bias:
        for ch in BIASED:
            if getattr(sensors, ch) is not None:
                bias[ch], n = n, n + CHANNELS[ch][0]
    return Layout(n=n, current=current, bias=bias)


def _process_psd(params, sensors, lay: Layout, dtype):
    """The diagonal of ``Q_c`` (module docstring)."""
    p = params
    q = [p.q_xy, p.q_xy, p.q_psi, p.q_uv, p.q_uv, p.q_r]
    if lay.current is not None:
        q += [p.q_current, p.q_current]
    for ch in lay.bias:
        q += [getattr(sensors, ch).bias_walk] * CHANNELS[ch][0]
    q = jnp.stack([jnp.asarray(v, dtype) for v in q])
    return q * q


def process_rhs(x, tau, vp: VehicleParams, lay: Layout):
    """``dx/dt`` of the process model (module docstring): (1), (2) with the current's
    forces, zero for the current and the biases."""
    _, _, psi, u, v, r = (x[i] for i in range(6))
    s, c = sincos(psi)
    tau_u, tau_v, tau_r = tau
    if lay.current is not None:
        vx, vy = x[lay.current], x[lay.current + 1]
        du, dv, dr = current_forces(vp, u, v, r, vx * c + vy * s, -vx * s + vy * c)
        tau_u, tau_v, tau_r = tau_u + du, tau_v + dv, tau_r + dr
    u_dot, v_dot, r_dot = body_accelerations(vp, u, v, r, tau_u, tau_v, tau_r)
    head = jnp.stack([u * c - v * s, u * s + v * c, r, u_dot, v_dot, r_dot])
    return jnp.concatenate([head, jnp.zeros(lay.n - 6, x.dtype)])
