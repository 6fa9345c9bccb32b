"""Path-following errors in the Frenet-Serret frame (4)-(5) and LOS guidance (6)."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp

from ._numerics import abs_smooth, atan2, sat, sincos
from ._partials import by_partials

__all__ = ["FrenetErrors", "frenet_errors", "frenet_errors_from_directions", "error_dynamics", "look_ahead", "los_angle"]


class FrenetErrors(NamedTuple):
    """``p_eF = (x_e, y_e, psi_e)`` of (4): along-track [m], cross-track [m], course [rad]."""

    x_e: jnp.ndarray
    y_e: jnp.ndarray
    psi_e: jnp.ndarray


def frenet_errors(x, y, psi, beta, x_F, y_F, psi_F) -> FrenetErrors:
    """Eq. (4): vehicle Q = (x, y, psi_W = psi + beta) expressed in the frame {F} of P.

    ``psi_e = wrap(psi + beta - psi_F)`` in ``(-pi, pi]`` (notes B6). Angles in rad.
    """
    unit = lambda a: sincos(a)[::-1]
    return frenet_errors_from_directions(x, y, unit(psi), unit(beta), x_F, y_F, unit(psi_F))[0]


def frenet_errors_from_directions(x, y, heading, slip, x_F, y_F, tangent):
    """Eq. (4) with the three angles given as unit vectors ``(cos, sin)``.

    ``heading = (cos psi, sin psi)``, ``slip = (cos beta, sin beta) = (u, v) / v_t``,
    ``tangent = (cos psi_F, sin psi_F) = p' / |p'|``. The course error is one
    ``atan2`` of the rotated course direction, which is already wrapped into
    ``(-pi, pi]``; its cosine and sine are returned too (angle-sum identities, no
    further transcendental).

    Returns:
        ``(FrenetErrors, (cos psi_e, sin psi_e))``.
    """
    (c_p, s_p), (c_b, s_b), (c_f, s_f) = heading, slip, tangent
    c_w, s_w = c_p * c_b - s_p * s_b, s_p * c_b + c_p * s_b  # course psi_W = psi + beta
    c_e, s_e = c_w * c_f + s_w * s_f, s_w * c_f - c_w * s_f  # psi_W - psi_F
    dx, dy = x - x_F, y - y_F
    e = FrenetErrors(c_f * dx + s_f * dy, -s_f * dx + c_f * dy, atan2(s_e, c_e))
    return e, (c_e, s_e)


def error_dynamics(e: FrenetErrors, c_c, s_dot, v_t, r, beta_dot, *, cos_e=None, sin_e=None):
    """Eq. (5): ``(x_e_dot, y_e_dot, psi_e_dot)`` for a target moving at ``s_dot`` [m/s].

    ``cos_e, sin_e`` (of psi_e) may be passed when already known.
    """
    if cos_e is None or sin_e is None:
        sin_e, cos_e = sincos(e.psi_e)
    x_e_dot = -s_dot * (1.0 - c_c * e.y_e) + v_t * cos_e
    y_e_dot = -c_c * s_dot * e.x_e + v_t * sin_e
    psi_e_dot = r + beta_dot - c_c * s_dot
    return x_e_dot, y_e_dot, psi_e_dot


@by_partials
def look_ahead(c_c, k0, L, abs_eps=0.0):
    """Curvature-dependent look-ahead ``Delta = 2L - L sat(k0 |c_c|)`` [m] of (6).

    ``abs_eps > 0`` replaces ``|c_c|`` by a smooth surrogate (notes B4); the default 0
    is the paper's law, which is not differentiable where ``c_c`` changes sign.
    """
    return 2.0 * L - L * sat(k0 * abs_smooth(c_c, abs_eps))


def los_angle(y_e, Delta):
    """LOS guidance (6): ``psi_los = -arcsin(y_e / sqrt(y_e^2 + Delta^2))`` [rad].

    Evaluated as the identical ``-atan2(y_e, Delta)`` (``Delta > 0``), which has no
    square root to differentiate at ``y_e = 0``.
    """
    return -atan2(y_e, Delta)
