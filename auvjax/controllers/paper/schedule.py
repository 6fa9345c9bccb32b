"""Smooth monotone interpolation on knots: speed-scheduled gains and a spline transition.

**The interpolant.** :func:`pchip` is the monotone piecewise-cubic Hermite interpolant
of Fritsch & Carlson (SIAM J. Numer. Anal. 17(2), 1980) with the weighted harmonic
slopes of Fritsch & Butland (SIAM J. Sci. Stat. Comput. 5(2), 1984): on each interval
it is monotone where the data are, it never overshoots the knot values (so its
maximum is at a knot), and it is C^1. The end slopes are 0 and the interpolant is
clamped (constant) outside the knots, so it stays C^1 on the whole real line.

**Speed-scheduled gains.** A :class:`GainSchedule` makes gains of the paper's
controller smooth functions of the surge speed u [m/s],

    k_i(u) = k_i * exp(z_i(u)),   z_i = pchip(speeds, log_ratio_i),

with ``k_i`` the constant gain of :class:`auvjax.Gains` and ``log_ratio_i`` the log
of ``k_i(u_j) / k_i`` at the knot speeds ``u_j``. k_i(u) > 0 by construction; a
schedule whose log-ratios are all 0 gives exactly ``k_i`` (``k_i * 1.0``). The
controller's rates differentiate through k_i(u) (``dk_i/du * u_dot``): the hand rates
add these terms, with ``dk_i/du`` by :func:`jax.jvp` of ``u -> k_i(u)``, and equal the
autodiff rates (:func:`auvjax.controllers.paper.yaw_rates`, tests/test_schedule.py).

**Spline transition.** ``Transition.shape`` may hold the values of the transition
factor f at K uniform knots on [u1, u2], 0 = f(u1) < ... < f(u2) = 1; then
f(u) = pchip(knots, shape, u) replaces the sine of (29): monotone, C^1, 0 <= f <= 1,
f' = 0 at u1 and u2, f = 0 below u1 and 1 above u2 (what the paper's Lyapunov
argument uses, Sec. 3.5). :func:`shape_from_increments` maps K - 1 unconstrained
reals to such values (positive increments, normalised: a softmax), and
:func:`sine_shape` samples the paper's (29) at the knots.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np

from ..._checks import concrete

__all__ = ["pchip", "pchip_slopes", "GainSchedule", "SCHEDULABLE", "scheduled_gains",
           "peak_gains", "schedule_from_values", "schedule_values", "shape_knots",
           "spline_factor", "shape_from_increments", "increments_from_shape", "sine_shape"]

#: The gains of :class:`auvjax.Gains` that may be scheduled on the surge speed
#: (``k_u`` shapes the transition instead).
SCHEDULABLE = ("k0", "k1", "k2", "k3", "k4", "k5")


def _safe_div(a, b):
    ok = b != 0
    return jnp.where(ok, a / jnp.where(ok, b, 1.0), 0.0)


def pchip_slopes(xk, yk):
    """Fritsch-Butland slopes at the knots ``xk`` (increasing) of the values ``yk``
    (leading axis the knots): the weighted harmonic mean of the neighbouring secants
    where they have the same sign, else 0; 0 at both ends. Gradient-safe (no 0/0)."""
    h = jnp.diff(xk)
    delta = jnp.diff(yk, axis=0) / h.reshape((-1,) + (1,) * (yk.ndim - 1))
    d0, d1 = delta[:-1], delta[1:]
    h0 = h[:-1].reshape((-1,) + (1,) * (yk.ndim - 1))
    h1 = h[1:].reshape((-1,) + (1,) * (yk.ndim - 1))
    w1, w2 = 2.0 * h1 + h0, h1 + 2.0 * h0
    same = d0 * d1 > 0
    s0 = jnp.where(same, d0, 1.0)
    s1 = jnp.where(same, d1, 1.0)
    inner = jnp.where(same, (w1 + w2) / (w1 / s0 + w2 / s1), 0.0)
    zero = jnp.zeros_like(yk[:1])
    return jnp.concatenate([zero, inner, zero], axis=0)


def pchip(xk, yk, x):
    """The monotone C^1 cubic interpolant of ``(xk, yk)`` at ``x`` (module docstring).

    Args:
        xk: knots, shape (K,), strictly increasing, K >= 2.
        yk: values at the knots, shape (K,).
        x: points (any shape; broadcast), clamped to ``[xk[0], xk[-1]]``.

    A constant ``yk`` gives exactly ``yk[0]`` (the Hermite form
    ``y_i + (y_{i+1} - y_i) H(t) + h t (1-t) (...)`` adds exact zeros).
    """
    xk, yk = jnp.asarray(xk), jnp.asarray(yk)
    d = pchip_slopes(xk, yk)
    xc = jnp.clip(x, xk[0], xk[-1])
    # the interval of xc as a one-hot over the K - 1 intervals: no search loop, no
    # gather (cheap to compile and to differentiate under vmap and scan)
    i = jnp.sum(xc[..., None] >= xk[1:-1], axis=-1)
    hot = (i[..., None] == jnp.arange(xk.shape[0] - 1)).astype(xc.dtype)
    pick = lambda a: jnp.sum(hot * a, axis=-1)  # noqa: E731
    x0, h = pick(xk[:-1]), pick(jnp.diff(xk))
    y0, y1, m0, m1 = pick(yk[:-1]), pick(yk[1:]), pick(d[:-1]), pick(d[1:])
    t = (xc - x0) / h
    s = 1.0 - t
    return y0 + (y1 - y0) * (t * t * (3.0 - 2.0 * t)) + h * t * s * (m0 * s - m1 * t)


class GainSchedule(NamedTuple):
    """Speed schedule of some of the gains k0-k5 (module docstring).

    Attributes:
        speeds: knot speeds u_j [m/s], shape (K,), strictly increasing, K >= 2.
        log_ratio: ``{gain name: log(k_i(u_j) / k_i)}``, each of shape (K,).
    """

    speeds: Any
    log_ratio: Any


def scheduled_gains(gains, schedule: GainSchedule | None, u):
    """``gains`` with each scheduled entry replaced by ``k_i(u)`` at surge speed ``u``;
    ``gains`` itself when ``schedule`` is None."""
    if schedule is None:
        return gains
    # One pchip per gain: one stacked (K, 6) interpolant traced faster, but ran a batch
    # of per-run schedules (a CMA-ES population) about twice as slowly (tried, removed).
    new = {n: getattr(gains, n) * jnp.exp(pchip(schedule.speeds, z, u))
           for n, z in schedule.log_ratio.items()}
    return gains._replace(**new)


def peak_gains(gains, schedule: GainSchedule | None):
    """``gains`` with each scheduled entry at its largest value over all speeds (at a
    knot: the interpolant does not overshoot). Concrete inputs (for checks)."""
    if schedule is None:
        return gains
    new = {}
    for n, z in schedule.log_ratio.items():
        k, zc = concrete(getattr(gains, n)), concrete(z)
        if k is None or zc is None:  # traced: nothing to check here
            return gains
        new[n] = float(np.max(k)) * float(np.exp(np.max(zc)))
    return gains._replace(**new)


def schedule_from_values(gains, speeds, values: dict) -> GainSchedule | None:
    """The :class:`GainSchedule` of physical knot values ``{name: [k_i(u_j)]}``
    (``log_ratio = log(value / gains.k_i)``); None when ``values`` is empty."""
    if not values:
        return None
    return GainSchedule(speeds=np.asarray(speeds, dtype=np.float64),
                        log_ratio={n: np.log(np.asarray(v, dtype=np.float64)
                                             / float(getattr(gains, n)))
                                   for n, v in values.items()})


def schedule_values(gains, schedule: GainSchedule) -> dict:
    """``{name: [k_i(u_j)]}``, the physical knot values (inverse of
    :func:`schedule_from_values`), as lists of floats."""
    return {n: [float(x) for x in float(getattr(gains, n)) * np.exp(np.asarray(z))]
            for n, z in schedule.log_ratio.items()}


def shape_knots(u1, u2, n: int):
    """The ``n`` uniform knots of a spline transition on ``[u1, u2]`` [m/s]."""
    return u1 + (u2 - u1) * jnp.linspace(0.0, 1.0, n, dtype=jnp.result_type(u1, u2))


def spline_factor(u, tr):
    """The spline transition factor ``f(u)`` of ``tr.shape`` (module docstring)."""
    shape = jnp.asarray(tr.shape)
    return pchip(shape_knots(tr.u1, tr.u2, shape.shape[0]), shape, u)


def shape_from_increments(w):
    """Knot values ``0 = f_0 < ... < f_{K-1} = 1`` from K - 1 reals ``w``:
    ``f_j = sum_{l<j} exp(w_l) / sum_l exp(w_l)`` (a softmax, cumulated; the last is
    exactly 1)."""
    w = jnp.asarray(w)
    c = jnp.cumsum(jnp.exp(w - jnp.max(w)))
    return jnp.concatenate([jnp.zeros((1,), c.dtype), c / c[-1]])


def increments_from_shape(shape) -> np.ndarray:
    """The reals ``w`` of :func:`shape_from_increments` for knot values ``shape``
    (strictly increasing from 0 to 1), up to the constant it leaves free."""
    return np.log(np.diff(np.asarray(shape, dtype=float)))


def sine_shape(u1: float, u2: float, n: int) -> np.ndarray:
    """Knot values of the paper's (29) with k_u = 1 on ``n`` uniform knots of
    ``[u1, u2]`` (0 at u1, 1 at u2 exactly)."""
    u = np.linspace(u1, u2, n)
    z = np.clip((u * u - u1 * u2) / (u * (u2 - u1)), -1.0, 1.0)
    f = 0.5 * (1.0 + np.sin(0.5 * np.pi * z))
    f[0], f[-1] = 0.0, 1.0
    return f
