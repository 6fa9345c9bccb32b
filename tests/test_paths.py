"""Path geometry by autodiff against closed forms (Sec. 4.1, notes A6, B8)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import auvjax as aj
from auvjax._path import curvature_derivatives
from auvjax._path import polyval_increasing  # the Horner rule, beside its test

ETAS = jnp.linspace(0.0, 120.0, 41)


def test_circle_curvature():
    for direction in (1.0, -1.0):
        c = aj.Circle(3.0, -2.0, 7.5, direction)
        p = jax.vmap(lambda e: aj.path_point(c, e))(ETAS)
        np.testing.assert_allclose(np.asarray(p.c_c), direction / 7.5, rtol=1e-13)
        np.testing.assert_allclose(np.asarray(p.sigma), 7.5, rtol=1e-13)
        dc, d2c = jax.vmap(lambda e: curvature_derivatives(c, e))(ETAS)
        np.testing.assert_allclose(np.asarray(dc), 0.0, atol=1e-13)
        np.testing.assert_allclose(np.asarray(d2c), 0.0, atol=1e-13)


def test_line_curvature_and_heading():
    line = aj.Line(1.0, 2.0, 0.7)
    p = jax.vmap(lambda e: aj.path_point(line, e))(ETAS)
    np.testing.assert_allclose(np.asarray(p.c_c), 0.0, atol=1e-15)
    np.testing.assert_allclose(np.asarray(p.psi_F), 0.7, rtol=1e-14)
    np.testing.assert_allclose(np.asarray(p.sigma), 1.0, rtol=1e-14)


def _poly_closed_form(eta):
    a = np.array(aj.Polynomial().a)
    b = np.array(aj.Polynomial().b)
    d = lambda c: np.array([i * c[i] for i in range(1, len(c))])
    xp, yp = np.polyval(d(a)[::-1], eta), np.polyval(d(b)[::-1], eta)
    xpp, ypp = np.polyval(d(d(a))[::-1], eta), np.polyval(d(d(b))[::-1], eta)
    sigma = np.hypot(xp, yp)
    return np.arctan2(yp, xp), (xp * ypp - yp * xpp) / sigma**3, sigma


def test_polynomial_heading_curvature_closed_form():
    psi_ref, c_ref, sig_ref = _poly_closed_form(np.asarray(ETAS))
    p = jax.vmap(lambda e: aj.path_point(aj.Polynomial(), e))(ETAS)
    np.testing.assert_allclose(np.asarray(p.psi_F), psi_ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.asarray(p.c_c), c_ref, rtol=1e-11, atol=1e-14)
    np.testing.assert_allclose(np.asarray(p.sigma), sig_ref, rtol=1e-13)
    # atan2, not arctan: the heading passes 90 deg on the S-path (notes A6)
    assert np.max(np.asarray(p.psi_F)) > np.deg2rad(130)


def test_polynomial_curvature_derivatives_vs_fd():
    poly = aj.Polynomial()
    eta = jnp.array([5.0, 30.0, 48.0, 70.0, 100.0])
    dc, d2c = jax.vmap(lambda e: curvature_derivatives(poly, e))(eta)
    h = 1e-3

    def c_of(e):
        return aj.path_point(poly, e).c_c

    def sig(e):
        return aj.path_point(poly, e).sigma

    for k, e in enumerate(np.asarray(eta)):
        fd = (c_of(e + h) - c_of(e - h)) / (2 * h) / sig(e)
        np.testing.assert_allclose(float(dc[k]), float(fd), rtol=1e-6, atol=1e-10)
        dcds = lambda x: curvature_derivatives(poly, x)[0]
        fd2 = (dcds(e + h) - dcds(e - h)) / (2 * h) / sig(e)
        np.testing.assert_allclose(float(d2c[k]), float(fd2), rtol=1e-6, atol=1e-10)


def test_polynomial_horner_rule_equals_autodiff_of_polyval():
    """The polynomial path's unrolled Horner rule equals ``jnp.polyval`` and autodiff
    of it to round-off, through the fourth derivative (what d^2 c_c/ds^2 needs), in
    the coefficients too."""
    c = jnp.asarray(aj.Polynomial().a, jnp.float64)
    eta = jnp.array([0.0, 5.0, 37.3, 100.0, -3.0])
    fns = (lambda e, c=c: polyval_increasing(c, e), lambda e, c=c: jnp.polyval(c[::-1], e))
    for _ in range(5):  # value, then d/deta up to the 4th derivative
        a, b = (jax.vmap(f)(eta) for f in fns)
        np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-13, atol=1e-16)
        fns = tuple(lambda e, f=f: jax.jvp(f, (e,), (jnp.ones_like(e),))[1] for f in fns)
    grads = [jax.jacrev(lambda c_, e=e: f(c_, e))(c) for f in (
        polyval_increasing, lambda c_, e: jnp.polyval(c_[::-1], e)) for e in (37.3,)]
    np.testing.assert_allclose(np.asarray(grads[0]), np.asarray(grads[1]), rtol=1e-13)
    d2 = [jax.jacfwd(jax.grad(lambda e, c_: f(c_, e)), argnums=1)(37.3, c) for f in (
        polyval_increasing, lambda c_, e: jnp.polyval(c_[::-1], e))]
    np.testing.assert_allclose(np.asarray(d2[0]), np.asarray(d2[1]), rtol=1e-13)


def test_paper_path_max_curvature():
    """notes B4: max |c_c| = 0.3505 1/m at eta = 68.74."""
    eta = jnp.linspace(60, 80, 20001)
    c = np.abs(np.asarray(jax.vmap(lambda e: aj.path_point(aj.Polynomial(), e).c_c)(eta)))
    assert abs(c.max() - 0.3505) < 5e-4
    assert abs(float(eta[np.argmax(c)]) - 68.74) < 0.02


def test_arc_length_matches_integrated_s(paper_run):
    """s (integrated as s_dot) equals the arc length to the integrated eta."""
    tr = paper_run.trajectory
    for k in (100, 700, len(tr.t) - 1):
        s = float(tr.s[k])
        length = float(aj.arc_length(aj.Polynomial(), 0.0, float(tr.eta[k])))
        np.testing.assert_allclose(length, s, rtol=1e-9, atol=1e-9)
    assert float(tr.s[-1]) > 200.0


def test_arc_length_circle_and_inverse():
    c = aj.Circle(0.0, 0.0, 4.0)
    np.testing.assert_allclose(float(aj.arc_length(c, 0.0, 2.0)), 8.0, rtol=1e-13)
    np.testing.assert_allclose(float(aj.eta_from_s(c, 10.0)), 2.5, rtol=1e-12)
    eta = aj.eta_from_s(aj.Polynomial(), 30.0)
    np.testing.assert_allclose(float(aj.arc_length(aj.Polynomial(), 0.0, eta)), 30.0, rtol=1e-12)


def test_waypoints_interpolate_and_are_c4():
    pts = np.array([[0, 0], [20, 8], [40, -5], [60, 10], [80, 0], [95, 15]], float)
    wp = aj.Waypoints.through(pts)
    got = np.array([np.asarray(wp.point(jnp.asarray(float(j)))) for j in range(len(pts))])
    np.testing.assert_allclose(got, pts, atol=1e-10)
    # curvature and its first two arc-length derivatives are continuous across knots
    for knot in (1.0, 2.0, 3.0, 4.0):
        lo, hi = knot - 1e-7, knot + 1e-7
        for fn in (lambda e: aj.path_point(wp, e).c_c,
                   lambda e: curvature_derivatives(wp, e)[0],
                   lambda e: curvature_derivatives(wp, e)[1]):
            a, b = float(fn(jnp.asarray(lo))), float(fn(jnp.asarray(hi)))
            assert abs(a - b) < 1e-4 * max(1.0, abs(a)), (knot, a, b)
    # natural ends: zero curvature at both ends
    assert abs(float(aj.path_point(wp, 0.0).c_c)) < 1e-10
    assert abs(float(aj.path_point(wp, float(len(pts) - 1)).c_c)) < 1e-10


def test_waypoints_bad_input():
    with pytest.raises(ValueError, match="at least 3"):
        aj.Waypoints.through([[0, 0], [1, 1]])
    with pytest.raises(ValueError, match="equal consecutive"):
        aj.Waypoints.through([[0, 0], [1, 1], [1, 1]])
