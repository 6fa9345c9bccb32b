"""Gradient-safe numerics (notes B7): values and derivatives at the 0/0 points."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import auvjax as aj
from auvjax._numerics import abs_smooth, sin_difference_quotient, sinc
from auvjax.controllers.paper import transition_factor


@pytest.mark.parametrize("dtype,rtol", [(jnp.float64, 1e-14), (jnp.float32, 2e-7)])
def test_sinc_series_and_direct_agree(dtype, rtol):
    x = jnp.asarray(np.concatenate([np.logspace(-9, 0, 50), -np.logspace(-9, 0, 50)]), dtype)
    ref = np.where(np.asarray(x, np.float64) == 0, 1.0,
                   np.sin(np.asarray(x, np.float64)) / np.asarray(x, np.float64))
    np.testing.assert_allclose(np.asarray(sinc(x), np.float64), ref, rtol=rtol)


def test_sin_difference_quotient_at_and_near_zero_over_zero():
    a = jnp.array([0.3, 1.0, -2.0, 0.3])
    b = jnp.array([0.3, 1.0 + 1e-9, -2.0 - 1e-5, -1.2])
    S = sin_difference_quotient(a, b)
    ref = np.where(np.asarray(a) == np.asarray(b), np.cos(np.asarray(a)),
                   (np.sin(a) - np.sin(b)) / np.where(a == b, 1, a - b))
    np.testing.assert_allclose(np.asarray(S)[[0, 3]], ref[[0, 3]], rtol=1e-14)
    np.testing.assert_allclose(np.asarray(S)[1], np.cos(1.0), rtol=1e-8)
    # derivatives at a = b: dS/da = dS/db = -sin(a)/2, d2S/da2 = -cos(a)/3
    ga, gb = jax.grad(sin_difference_quotient, argnums=(0, 1))(0.3, 0.3)
    np.testing.assert_allclose([ga, gb], [-np.sin(0.3) / 2] * 2, rtol=1e-12)
    h = jax.grad(jax.grad(sin_difference_quotient))(0.3, 0.3)
    np.testing.assert_allclose(h, -np.cos(0.3) / 3, rtol=1e-10)


@pytest.mark.parametrize("dtype,tol,tol2", [(jnp.float64, 4e-15, 4e-14), (jnp.float32, 2e-6, 1e-4)])
def test_sin_difference_quotient_given_sin_cos_equals_the_two_angle_form(dtype, tol, tol2):
    """S(a, b) from (sin a, cos a) and one sincos of (a - b)/2 (what the paper law
    uses, and sin_difference_quotient with sincos(a)) against the two-angle form
    cos((a + b)/2) sinc((a - b)/2): values, and the first and second derivatives along
    a direction when (sin a, cos a) get their tangents (cos a, -sin a) da."""
    from auvjax._numerics import sin_difference_quotient_given as S_given
    rng = np.random.default_rng(3)
    a = np.concatenate([rng.uniform(-np.pi, np.pi, 200), [0.3, 1.0, -2.0, np.pi, 0.2]])
    b = np.concatenate([rng.uniform(-0.5 * np.pi, 0.5 * np.pi, 200),
                        [0.3, 1.0 + 1e-9, -2.0 - 1e-5, -1.5, 0.2 + 2.1e-3]])
    a, b = jnp.asarray(a, dtype), jnp.asarray(b, dtype)
    da, db = jnp.asarray(rng.normal(size=a.shape), dtype), jnp.asarray(rng.normal(size=a.shape), dtype)

    def given(x, y):
        return S_given(x, y, jnp.sin(x), jnp.cos(x))

    def two_angle(x, y):  # the product-to-sum form, with XLA's own cos (run in float64)
        return jnp.cos(0.5 * (x + y)) * sinc(0.5 * (x - y))

    a64, b64, da64, db64 = (v.astype(jnp.float64) for v in (a, b, da, db))
    np.testing.assert_allclose(given(a, b), two_angle(a64, b64), atol=tol)
    np.testing.assert_allclose(sin_difference_quotient(a, b), two_angle(a64, b64), atol=tol)

    def d1(f, ta, tb):
        return lambda x, y: jax.jvp(f, (x, y), (ta, tb))[1]

    np.testing.assert_allclose(d1(given, da, db)(a, b), d1(two_angle, da64, db64)(a64, b64),
                               atol=tol)
    # float32: sinc'' near its series threshold loses ~eps/x^2 to cancellation
    np.testing.assert_allclose(jax.jvp(d1(given, da, db), (a, b), (da, db))[1],
                               jax.jvp(d1(two_angle, da64, db64), (a64, b64), (da64, db64))[1],
                               atol=tol2)


def test_wrap_angle_range_and_gradient():
    x = jnp.linspace(-20, 20, 4001)
    w = np.asarray(aj.wrap_angle(x))
    assert w.min() > -np.pi and w.max() <= np.pi
    np.testing.assert_allclose(np.cos(w), np.cos(np.asarray(x)), atol=1e-12)
    assert float(aj.wrap_angle(jnp.pi)) == pytest.approx(np.pi)
    assert float(aj.wrap_angle(-jnp.pi)) == pytest.approx(np.pi)
    assert float(jax.grad(aj.wrap_angle)(5.0)) == 1.0


def test_abs_smooth_and_sat_have_finite_gradients():
    for eps in (0.0, 0.01):
        g = jax.grad(lambda c: abs_smooth(c, eps))(0.0)
        assert np.isfinite(float(g))
    np.testing.assert_allclose(float(abs_smooth(-0.3, 0.0)), 0.3)
    np.testing.assert_allclose(float(abs_smooth(-0.3, 0.01)), np.sqrt(0.09 + 1e-4) - 0.01)
    for x in (-1.0, 1.0):
        assert np.isfinite(float(jax.grad(aj.sat)(x)))
    # sat's own rule gives jnp.clip's derivatives (1 inside, 1/2 at the corners, 0
    # outside), and the second derivative 0
    x = jnp.asarray([-3.0, -1.0, -0.4, 0.0, 0.9, 1.0, 2.0])
    d_sat = jax.vmap(jax.grad(aj.sat))(x)
    np.testing.assert_array_equal(d_sat, jax.vmap(jax.grad(lambda v: jnp.clip(v, -1.0, 1.0)))(x))
    np.testing.assert_array_equal(d_sat, [0.0, 0.5, 1.0, 1.0, 1.0, 0.5, 0.0])
    np.testing.assert_array_equal(jax.vmap(jax.grad(jax.grad(aj.sat)))(x), np.zeros(7))


def test_transition_factor_closed_form_thresholds():
    """(29): f = 0 at u <= u1, 1 at u >= u2 for k_u = 1; for k_u = 0.5 the clipping
    points are u = sqrt(1.75) -/+ 1 (notes C3); f is C^1 (continuous slope)."""
    tr = aj.Transition(0.5, 1.5)
    f = lambda u, k: transition_factor(u, tr, k)
    assert float(f(0.5, 1.0)) == 0.0 and float(f(1.5, 1.0)) == 1.0
    assert 0 < float(f(0.51, 1.0)) < 1 and 0 < float(f(1.49, 1.0)) < 1
    lo, hi = np.sqrt(1.75) - 1, np.sqrt(1.75) + 1
    assert float(f(lo - 1e-9, 0.5)) == 0.0 and float(f(lo + 1e-6, 0.5)) > 0.0
    assert float(f(hi + 1e-9, 0.5)) == 1.0 and float(f(hi - 1e-6, 0.5)) < 1.0
    df = jax.grad(f)
    for u in (0.5, 1.5):
        assert abs(float(df(u - 1e-7, 1.0)) - float(df(u + 1e-7, 1.0))) < 1e-5
    np.testing.assert_allclose(float(f(np.sqrt(0.75), 1.0)), 0.5, rtol=1e-14)


@pytest.mark.parametrize("dtype,tol", [(jnp.float64, 4e-16), (jnp.float32, 2.4e-7)])
def test_transition_factor_in_half_the_angle_matches_the_sine_of_29(dtype, tol):
    """f = 1/2 + sin h cos h (h = pi/4 sat z, no argument reduction) against the
    printed 1/2 (1 + sin(pi/2 sat z)) in float64 NumPy, and its slope against the
    closed form (pi/4) cos(pi/2 z) dz/du; exactly 0 and 1 where sat() clips."""
    tr = aj.Transition(0.5, 1.5)
    u = np.linspace(0.3, 1.8, 3001)
    z = (u * u - tr.u1 * tr.u2) / (u * (tr.u2 - tr.u1))
    ref = 0.5 * (1.0 + np.sin(0.5 * np.pi * np.clip(z, -1, 1)))
    uj = jnp.asarray(u, dtype)
    f = np.asarray(transition_factor(uj, tr, 1.0), np.float64)
    np.testing.assert_allclose(f, ref, atol=tol)
    assert np.all(f[u <= tr.u1] == 0.0) and np.all(f[u >= tr.u2] == 1.0)
    dz = (1.0 + tr.u1 * tr.u2 / (u * u)) / (tr.u2 - tr.u1)
    slope_ref = np.where(np.abs(z) < 1, 0.25 * np.pi * np.cos(0.5 * np.pi * z) * dz, 0.0)
    slope = jax.vmap(jax.grad(lambda x: transition_factor(x, tr, 1.0)))(uj)
    np.testing.assert_allclose(np.asarray(slope, np.float64), slope_ref, atol=20 * tol)
