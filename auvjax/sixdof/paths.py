"""3-D paths ``p(eta) -> (x, y, z)`` (NED, metres) written in JAX, their Frenet-Serret
geometry by autodiff, and the target frame in which the 3-D errors are taken.

Two frames, both from forward-mode derivatives of ``point`` (nothing is hand-coded per
path):

- :func:`frenet_frame`: tangent ``T``, normal ``N``, binormal ``B``, curvature
  ``kappa = |p' x p''| / |p'|^3`` and torsion ``tau = (p' x p'') . p''' / |p' x p''|^2``
  (do Carmo, *Differential Geometry of Curves and Surfaces*, Sec. 1-5). ``N`` is not
  defined where ``kappa = 0`` (a line, the level legs of a dive profile) and flips at
  an inflection; there ``defined`` is false and ``N`` falls back to the target frame's.
- :func:`target_frame`, the frame of the errors: ``e1 = T``, ``e2`` horizontal and to
  the right of the path, ``e3 = e1 x e2`` (down when level): ``R_z(chi_p) R_y(theta_p)``
  with the path's azimuth ``chi_p`` and climb angle ``theta_p`` (the frame of Fossen's 3-D
  LOS guidance, Fossen 2021, Sec. 12.5). It is a closed form of ``eta``, smooth wherever
  the path is not vertical, whatever the curvature, and level it is the 2-D frame of (4)
  (``e2 = (-sin psi_F, cos psi_F, 0)``). Its cross-track axis is horizontal and its
  vertical axis in the vertical plane: the decoupled horizontal (rudder) and vertical
  (stern plane) planes the paper's Sec. 1 extends its law to. A rotation-minimising frame
  would need an integrated twist state and gives its normal no vertical meaning.

``errors3`` are the components of ``position - p(eta)`` in the target frame: along,
cross (positive to starboard of the path) and vertical (positive below it) [m].
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._numerics import atan2, sincos
from .._path import _B5

__all__ = ["Line3", "Helix", "DiveProfile", "Spline3", "FrenetFrame", "TargetFrame",
           "Errors3", "frenet_frame", "target_frame", "errors3", "KAPPA_MIN"]

#: Curvature [1/m] below which the Frenet normal counts as undefined.
KAPPA_MIN = 1e-9


class Line3(NamedTuple):
    """Straight line through ``(x0, y0, z0)`` [m] with azimuth ``heading`` and climb
    angle ``climb`` (positive up, z decreasing) [rad]; eta is the arc length [m]."""

    x0: float = 0.0
    y0: float = 0.0
    z0: float = 0.0
    heading: float = 0.0
    climb: float = 0.0

    def point(self, eta):
        dt = jnp.result_type(eta, float)
        (sh, ch), (sc, cc) = sincos(jnp.asarray(self.heading, dt)), sincos(jnp.asarray(self.climb, dt))
        return self.x0 + eta * cc * ch, self.y0 + eta * cc * sh, self.z0 - eta * sc


class Helix(NamedTuple):
    """Helix about the vertical through ``(x_c, y_c)``: radius ``radius`` [m], depth
    gain ``rise`` [m/rad] (positive descends), ``z = z0 + rise eta``; eta is the polar
    angle [rad], ``direction = +1`` clockwise seen from above (towards east from north).
    Curvature ``a / (a^2 + b^2)`` and torsion ``direction b / (a^2 + b^2)``, ``a =
    radius``, ``b = rise``."""

    x_c: float = 0.0
    y_c: float = 0.0
    z0: float = 0.0
    radius: float = 20.0
    rise: float = 1.0
    direction: float = 1.0

    def point(self, eta):
        s, c = sincos(self.direction * eta)
        return self.x_c + self.radius * c, self.y_c + self.radius * s, self.z0 + self.rise * eta


class DiveProfile(NamedTuple):
    """A straight horizontal track (start ``(x0, y0)``, azimuth ``heading`` [rad]) whose
    depth steps from ``z0`` through ``depths`` [m]: step ``i`` is the smooth ``(z_i -
    z_{i-1}) (1 + tanh((eta - at_i) / width)) / 2`` centred at ``at_i`` [m]; eta is the
    horizontal distance [m]. Dives and climbs; infinitely differentiable."""

    x0: float = 0.0
    y0: float = 0.0
    heading: float = 0.0
    z0: float = 0.0
    depths: tuple = (10.0, 5.0)
    at: tuple = (50.0, 150.0)
    width: float = 10.0

    def point(self, eta):
        dt = jnp.result_type(eta, float)
        sh, ch = sincos(jnp.asarray(self.heading, dt))
        z, prev = self.z0 + 0.0 * eta, self.z0
        for zi, ai in zip(self.depths, self.at):
            z = z + (zi - prev) * 0.5 * (1.0 + jnp.tanh((eta - ai) / self.width))
            prev = zi
        return self.x0 + eta * ch, self.y0 + eta * sh, z


class Spline3(NamedTuple):
    """A C^4 path through 3-D waypoints: the uniform quintic B-spline of
    :class:`auvjax.Waypoints` in each coordinate (``eta = j`` at waypoint ``j``; ends
    ``p'' = p'''' = 0``). Build with :meth:`Spline3.through`."""

    ctrl: jnp.ndarray  # (n + 4, 3) control points [m]

    @staticmethod
    def through(points) -> "Spline3":
        """Interpolate ``points``, an ``(n, 3)`` array of waypoints [m], ``n >= 3``."""
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or pts.shape[0] < 3:
            raise ValueError(f"path.waypoints must be a list of at least 3 [x, y, z] "
                             f"triples, got shape {pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise ValueError(f"path.waypoints must be finite, got {pts.tolist()}")
        if np.any(np.linalg.norm(np.diff(pts, axis=0), axis=1) == 0):
            raise ValueError("path.waypoints has two equal consecutive points")
        n = pts.shape[0]
        P = np.polynomial.polynomial

        def row(seg, t, deriv):
            r = np.zeros(n + 4)
            for l in range(6):
                r[seg + l] = P.polyval(t, P.polyder(_B5[l], deriv) if deriv else _B5[l])
            return r

        A = [row(j, 0.0, 0) for j in range(n - 1)] + [row(n - 2, 1.0, 0)]
        A += [row(0, 0.0, 2), row(0, 0.0, 4), row(n - 2, 1.0, 2), row(n - 2, 1.0, 4)]
        rhs = np.zeros((n + 4, 3))
        rhs[:n] = pts
        return Spline3(jnp.asarray(np.linalg.solve(np.array(A), rhs)))

    def point(self, eta):
        n_seg = self.ctrl.shape[0] - 5
        dtype = jnp.result_type(eta, self.ctrl.dtype)
        j = jnp.clip(jnp.floor(jax.lax.stop_gradient(eta)), 0, n_seg - 1).astype(jnp.int32)
        t = eta - j.astype(dtype)
        weights = jnp.polyval(jnp.asarray(_B5, dtype)[:, ::-1].T, t)  # (6,) B5(t - l)
        c = jax.lax.dynamic_slice(self.ctrl.astype(dtype), (j, jnp.zeros_like(j)), (6, 3))
        return tuple(weights @ c)


def _derivatives(path, eta, order):
    """``(p, p', ..., p^(order))`` at ``eta``, each an array (3,), by nested jvp."""
    def f(e):
        return jnp.stack(path.point(e))

    fs = [f]
    for _ in range(order):
        g = fs[-1]
        fs.append(lambda e, g=g: jax.jvp(g, (e,), (jnp.ones_like(e),))[1])
    return [fk(eta) for fk in fs]


def _safe_unit(x, fallback):
    """``x / |x|`` where ``|x| > 0``, else ``fallback``; finite derivatives (double where)."""
    sq = jnp.sum(x * x)
    pos = sq > 0
    n = jnp.sqrt(jnp.where(pos, sq, 1.0))
    return jnp.where(pos, x / n, fallback), jnp.where(pos, n, 0.0)


class TargetFrame(NamedTuple):
    """The target frame at ``eta``: ``position`` (3,) [m], ``R`` (3, 3) with columns
    ``e1, e2, e3``, azimuth ``heading`` and ``climb`` angle [rad], their rates per arc
    length ``dheading_ds, dclimb_ds`` [rad/m], and ``sigma = |p'(eta)|``."""

    position: jnp.ndarray
    R: jnp.ndarray
    heading: jnp.ndarray
    climb: jnp.ndarray
    dheading_ds: jnp.ndarray
    dclimb_ds: jnp.ndarray
    sigma: jnp.ndarray


class FrenetFrame(NamedTuple):
    """Frenet-Serret frame at ``eta``: ``T, N, B`` (3,), ``kappa`` [1/m], ``tau`` [1/m],
    ``sigma = |p'|``; ``defined``: ``kappa > KAPPA_MIN`` (else ``N, B`` are the target
    frame's ``e3, -e2`` and ``tau = 0``)."""

    position: jnp.ndarray
    T: jnp.ndarray
    N: jnp.ndarray
    B: jnp.ndarray
    kappa: jnp.ndarray
    tau: jnp.ndarray
    sigma: jnp.ndarray
    defined: jnp.ndarray


def _frame_from(p, d1, d2) -> TargetFrame:
    sigma = jnp.sqrt(jnp.sum(d1 * d1))
    h2 = d1[0] ** 2 + d1[1] ** 2
    h = jnp.sqrt(h2)
    heading = atan2(d1[1], d1[0])
    climb = atan2(-d1[2], h)
    (sh, ch), (sc, cc) = sincos(heading), sincos(climb)
    e1 = jnp.stack([cc * ch, cc * sh, -sc])
    e2 = jnp.stack([-sh, ch, jnp.zeros_like(sh)])
    e3 = jnp.stack([sc * ch, sc * sh, cc])
    h2s = jnp.where(h2 > 0, h2, 1.0)
    dh = jnp.where(h2 > 0, (d1[0] * d2[0] + d1[1] * d2[1]) / jnp.sqrt(h2s), 0.0)
    dheading = jnp.where(h2 > 0, (d1[0] * d2[1] - d1[1] * d2[0]) / h2s, 0.0) / sigma
    dclimb = (-d2[2] * h + d1[2] * dh) / (sigma ** 3)
    return TargetFrame(p, jnp.stack([e1, e2, e3], axis=1), heading, climb, dheading,
                       dclimb, sigma)


def target_frame(path, eta) -> TargetFrame:
    """The target frame (module docstring) of ``path`` at ``eta``."""
    eta = jnp.asarray(eta, jnp.result_type(eta, float))
    p, d1, d2 = _derivatives(path, eta, 2)
    return _frame_from(p, d1, d2)


def frenet_frame(path, eta) -> FrenetFrame:
    """Frenet-Serret frame, curvature and torsion of ``path`` at ``eta`` (module
    docstring), from ``p', p'', p'''`` by autodiff."""
    eta = jnp.asarray(eta, jnp.result_type(eta, float))
    p, d1, d2, d3 = _derivatives(path, eta, 3)
    tf = _frame_from(p, d1, d2)
    sigma = tf.sigma
    T = d1 / sigma
    cross = jnp.cross(d1, d2)
    Bv, cn = _safe_unit(cross, -tf.R[:, 1])
    kappa = cn / sigma ** 3
    defined = kappa > KAPPA_MIN
    Bv = jnp.where(defined, Bv, -tf.R[:, 1])
    N = jnp.cross(Bv, T)
    cn2 = jnp.where(defined, cn * cn, 1.0)
    tau = jnp.where(defined, jnp.dot(cross, d3) / cn2, 0.0)
    return FrenetFrame(p, T, N, Bv, kappa, tau, sigma, defined)


class Errors3(NamedTuple):
    """Position error in the target frame [m]: ``along`` (e1), ``cross`` (e2, positive to
    starboard of the path), ``vertical`` (e3, positive below it)."""

    along: jnp.ndarray
    cross: jnp.ndarray
    vertical: jnp.ndarray


def errors3(frame: TargetFrame, position) -> Errors3:
    """``R^T (position - p(eta))`` of a point ``position`` (3,) [m] NED."""
    e = frame.R.T @ (jnp.asarray(position) - frame.position)
    return Errors3(e[0], e[1], e[2])
