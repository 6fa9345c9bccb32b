"""The transition factor (29) and controller modes that use it in the blend (31).

The factor is the paper's sine (29), or a monotone C^1 spline when
``Transition.shape`` holds its knot values (:mod:`auvjax.controllers.paper.schedule`)."""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import jax.numpy as jnp

from ..._numerics import sat, sincos_quarter_pi
from ..._partials import by_partials
from .schedule import spline_factor

__all__ = ["Transition", "MODES", "transition_factor", "blend_factor", "switch_speed",
           "transition_speeds"]

#: Controller modes. ``transition``: the paper's smooth blend (29)-(31);
#: ``under``: f = 1, tau_v = 0 (Sec. 3.3); ``full``: f = 0 (Sec. 3.4);
#: ``switch``: a hard switch of tau_v at ``u = sqrt(u1 u2)`` (where (29) gives 1/2),
#: the baseline the paper argues against.
MODES = ("transition", "under", "full", "switch")


class Transition(NamedTuple):
    """Surge-speed thresholds of (28)-(29) [m/s]. Defaults: Sec. 4.3 (notes C1).

    ``shape``: None (the paper's sine (29)) or the values of f at uniform knots on
    [u1, u2], increasing from 0 to 1 (a spline transition, :mod:`auvjax.controllers.paper.schedule`;
    k_u is then unused)."""

    u1: float = 0.5
    u2: float = 1.5
    shape: Any = None


@by_partials
def transition_factor(u, tr: Transition, k_u):
    """Eq. (29): ``f(u) = 1/2 {1 + sin[pi/2 sat(k_u (u^2 - u1 u2) / (u (u2 - u1)))]}``.

    ``f = 0`` is fully actuated, ``f = 1`` under-actuated. f is C^1 in u (its slope
    vanishes where sat() clips). Requires ``u > 0``.

    Evaluated in half the angle, ``f = 1/2 + sin h cos h`` with ``h = pi/4 sat(.)`` in
    ``[-pi/4, pi/4]``, where sin and cos need no argument reduction; exactly 0 and 1
    where sat() clips, so that ``tau_v = (1 - f) tau_v2`` is exactly 0 there.
    """
    z = k_u * (u * u - tr.u1 * tr.u2) / (u * (tr.u2 - tr.u1))
    w = sat(z)
    s, c = sincos_quarter_pi(0.25 * jnp.pi * w)
    return jnp.where(w >= 1.0, jnp.ones_like(w), jnp.where(w <= -1.0, jnp.zeros_like(w), 0.5 + s * c))


def switch_speed(tr: Transition):
    """Threshold of the ``switch`` mode: ``sqrt(u1 u2)`` [m/s], where f(u) = 1/2."""
    return jnp.sqrt(tr.u1 * tr.u2)


def transition_speeds(u1: float, u2: float, k_u: float) -> tuple[float, float]:
    """Surge speeds where the transition factor (29) leaves 0 and reaches 1 [m/s].

    ``sat`` in (29) clips at ``k_u (u^2 - u1 u2) / (u (u2 - u1)) = -1`` and ``+1``, i.e.
    at the positive roots of ``k_u u^2 +- (u2 - u1) u - k_u u1 u2 = 0``:
    ``u = (-+(u2 - u1) + sqrt((u2 - u1)^2 + 4 k_u^2 u1 u2)) / (2 k_u)``. For k_u = 1
    these are u1 and u2; for k_u = 0.5, u1 = 0.5, u2 = 1.5: sqrt(1.75) -+ 1.
    """
    d = u2 - u1
    root = math.sqrt(d * d + 4.0 * k_u * k_u * u1 * u2)
    return (root - d) / (2.0 * k_u), (root + d) / (2.0 * k_u)


def blend_factor(u, tr: Transition, k_u, mode: str, under=None):
    """The weight f of ``tau_v = f tau_v1 + (1 - f) tau_v2`` (31) in a given mode.

    ``under``: optional boolean (may be traced) forcing ``f = 1`` where true -- the
    controller has been told that its lateral thruster is lost (``RealisticPlant.told``).
    """
    if mode == "transition":
        f = transition_factor(u, tr, k_u) if tr.shape is None else spline_factor(u, tr)
    elif mode == "under":
        return jnp.ones_like(u)
    elif mode == "full":
        f = jnp.zeros_like(u)
    elif mode == "switch":
        f = jnp.where(u >= switch_speed(tr), 1.0, 0.0).astype(jnp.result_type(u))
    else:
        raise ValueError(f"sim.mode must be one of {', '.join(MODES)}; got {mode!r}")
    return f if under is None else jnp.where(under, jnp.ones_like(f), f)
