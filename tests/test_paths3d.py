"""3-D paths of auvjax.sixdof: the line, the helix against its closed-form curvature and
torsion, the dive/climb profile against its depths and steepest climb, the 3-D spline
through waypoints (interpolation and continuity of p ... p'''' at the knots), the target
and Frenet-Serret frames (orthonormal, right-handed, the Frenet-Serret equations), and the
3-D errors (docs/sixdof.md)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import auvjax.sixdof as s6

LINE = s6.Line3(x0=1.0, y0=-2.0, z0=3.0, heading=0.7, climb=0.2)
HELIX = s6.Helix(x_c=5.0, y_c=-3.0, z0=2.0, radius=20.0, rise=1.5, direction=1.0)
HELIX_CCW = HELIX._replace(direction=-1.0, rise=-0.8)
DIVE = s6.DiveProfile(heading=0.4, z0=2.0, depths=(12.0, 4.0), at=(50.0, 200.0), width=8.0)
WAYPOINTS = np.array([[0.0, 0.0, 0.0], [20.0, 5.0, 3.0], [35.0, 25.0, 8.0], [30.0, 50.0, 6.0],
                      [10.0, 60.0, 2.0]])
SPLINE = s6.Spline3.through(WAYPOINTS)

ETAS = {  # a grid of each path's parameter
    "line": jnp.linspace(-10.0, 50.0, 13),
    "helix": jnp.linspace(0.0, 4.0 * math.pi, 17),
    "helix_ccw": jnp.linspace(-3.0, 9.0, 17),
    "dive": jnp.linspace(0.0, 280.0, 29),
    "spline": jnp.linspace(0.05, 3.95, 23),
}
PATHS = {"line": LINE, "helix": HELIX, "helix_ccw": HELIX_CCW, "dive": DIVE, "spline": SPLINE}


@jax.jit
def _frames(path, etas):
    """Target and Frenet frames at each of ``etas`` (one program per path type)."""
    return jax.vmap(lambda e: (s6.target_frame(path, e), s6.frenet_frame(path, e)))(etas)


@jax.jit
def _frame_rates(path, etas):
    """d/d(arc length) of the Frenet ``T, N, B`` at each of ``etas``, by jvp."""
    def rates(e):
        fr = lambda e: s6.frenet_frame(path, e)
        f, df = jax.jvp(fr, (e,), (jnp.ones_like(e),))
        return df.T / f.sigma, df.N / f.sigma, df.B / f.sigma
    return jax.vmap(rates)(etas)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_target_frame_orthonormal_right_handed_and_level_cross_axis(name):
    tf, fr = _frames(PATHS[name], ETAS[name])
    R = np.asarray(tf.R)
    eye = np.broadcast_to(np.eye(3), R.shape)
    np.testing.assert_allclose(np.swapaxes(R, 1, 2) @ R, eye, atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)
    assert np.abs(R[:, 2, 1]).max() == 0.0  # e2 horizontal: the cross-track axis
    np.testing.assert_allclose(R[:, :, 0], np.asarray(fr.T), atol=1e-14)  # e1 = T
    # the Frenet frame where it is defined, the target frame's e3, -e2 where not
    F = np.stack([np.asarray(fr.T), np.asarray(fr.N), np.asarray(fr.B)], axis=2)
    np.testing.assert_allclose(np.swapaxes(F, 1, 2) @ F, eye, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(F), 1.0, atol=1e-12)
    undefined = ~np.asarray(fr.defined)
    np.testing.assert_allclose(F[undefined, :, 1], R[undefined, :, 2], atol=1e-15)
    np.testing.assert_allclose(F[undefined, :, 2], -R[undefined, :, 1], atol=1e-15)


@pytest.mark.parametrize("name", ["helix", "helix_ccw", "spline"])
def test_frenet_serret_equations(name):
    """T' = kappa N, N' = -kappa T + tau B, B' = -tau N (derivatives per arc length),
    with kappa, tau and the frame all from autodiff of the same point function."""
    path, etas = PATHS[name], ETAS[name]
    _, fr = _frames(path, etas)
    assert np.all(np.asarray(fr.defined))
    dT, dN, dB = (np.asarray(a) for a in _frame_rates(path, etas))
    k, t = np.asarray(fr.kappa)[:, None], np.asarray(fr.tau)[:, None]
    T, N, B = np.asarray(fr.T), np.asarray(fr.N), np.asarray(fr.B)
    scale = np.abs(k).max() + np.abs(t).max()
    np.testing.assert_allclose(dT, k * N, atol=1e-11 * scale)
    np.testing.assert_allclose(dN, -k * T + t * B, atol=1e-11 * scale)
    np.testing.assert_allclose(dB, -t * N, atol=1e-11 * scale)


@pytest.mark.parametrize("name", ["helix", "helix_ccw"])
def test_helix_closed_form_curvature_and_torsion(name):
    """kappa = a / (a^2 + b^2), tau = direction b / (a^2 + b^2) (a = radius, b = rise per
    radian); constant azimuth rate direction / sqrt(a^2 + b^2) per metre, constant climb
    atan2(-b, a)."""
    h = PATHS[name]
    a, b = h.radius, h.rise
    tf, fr = _frames(h, ETAS[name])
    np.testing.assert_allclose(fr.kappa, a / (a * a + b * b), rtol=1e-13)
    np.testing.assert_allclose(fr.tau, h.direction * b / (a * a + b * b), rtol=1e-12)
    np.testing.assert_allclose(fr.sigma, math.hypot(a, b), rtol=1e-14)
    np.testing.assert_allclose(tf.dheading_ds, h.direction / math.hypot(a, b), rtol=1e-13)
    np.testing.assert_allclose(tf.climb, math.atan2(-b, a), rtol=1e-13)
    np.testing.assert_allclose(tf.dclimb_ds, 0.0, atol=1e-15)
    # the normal points at the axis, horizontally
    p = np.asarray(tf.position)
    inward = np.stack([h.x_c - p[:, 0], h.y_c - p[:, 1], 0 * p[:, 2]], 1) / a
    np.testing.assert_allclose(fr.N, inward, atol=1e-13)


def test_line_frame_and_errors():
    tf, fr = _frames(LINE, ETAS["line"])
    ch, sh, cc, sc = (math.cos(LINE.heading), math.sin(LINE.heading), math.cos(LINE.climb),
                      math.sin(LINE.climb))
    np.testing.assert_allclose(fr.T, np.broadcast_to([cc * ch, cc * sh, -sc], (13, 3)), atol=1e-15)
    np.testing.assert_allclose(tf.heading, LINE.heading, rtol=1e-15)
    np.testing.assert_allclose(tf.climb, LINE.climb, rtol=1e-15)
    assert np.abs(np.asarray(fr.kappa)).max() == 0.0 and not np.any(np.asarray(fr.defined))
    assert np.abs(np.asarray(fr.tau)).max() == 0.0
    assert np.abs(np.asarray(tf.dheading_ds)).max() == 0.0 and np.abs(np.asarray(tf.dclimb_ds)).max() < 1e-16
    np.testing.assert_allclose(tf.sigma, 1.0, rtol=1e-15)  # eta is the arc length
    e2 = [-sh, ch, 0.0]  # starboard of the path, level
    e3 = [sc * ch, sc * sh, cc]  # below it
    frame = s6.target_frame(LINE, 7.0)
    point = np.asarray(frame.position) + 0.3 * np.asarray(fr.T[0]) - 1.5 * np.asarray(e2) + 2.0 * np.asarray(e3)
    err = s6.errors3(frame, point)
    np.testing.assert_allclose([err.along, err.cross, err.vertical], [0.3, -1.5, 2.0], atol=1e-14)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_errors3_are_the_components_in_the_target_frame(name):
    path, etas = PATHS[name], ETAS[name]
    tf, _ = _frames(path, etas)
    e = jax.random.normal(jax.random.key(4), (etas.shape[0], 3)) * 3.0
    points = tf.position + jnp.einsum("nij,nj->ni", tf.R, e)
    err = jax.vmap(lambda f, p: jnp.stack(s6.errors3(f, p)))(tf, points)
    np.testing.assert_allclose(err, e, atol=1e-12)


def test_dive_profile_depths_and_steepest_climb():
    """Level far from the steps at z0, depths[0], depths[1]; the steepest descent (climb)
    at the centre of each step, slope ``dz/deta = (z_i - z_{i-1}) / (2 width)``."""
    d = DIVE
    far = jnp.asarray([d.at[0] - 8 * d.width, 0.5 * (d.at[0] + d.at[1]), d.at[1] + 8 * d.width])
    centres = jnp.asarray(d.at)
    tf, fr = _frames(d, jnp.concatenate([far, centres]))
    z = np.asarray(tf.position[:, 2])
    np.testing.assert_allclose(z[:3], [d.z0, d.depths[0], d.depths[1]], atol=1e-5)
    np.testing.assert_allclose(np.asarray(tf.climb[:3]), 0.0, atol=1e-6)
    steps = np.diff([d.z0, *d.depths])
    np.testing.assert_allclose(np.asarray(tf.climb[3:]), np.arctan2(-steps / (2 * d.width), 1.0),
                               rtol=1e-6)  # the other step's tail: 1 - tanh(150 / 8) ~ 1e-16
    np.testing.assert_allclose(np.asarray(tf.heading), d.heading, rtol=1e-14)
    np.testing.assert_allclose(np.asarray(tf.dheading_ds), 0.0, atol=1e-15)
    # depth between the levels: the dive goes down and the climb up, monotonically
    etas = jnp.linspace(0.0, 280.0, 281)
    zs = np.asarray(jax.vmap(lambda e: d.point(e)[2])(etas))
    mid = int(np.searchsorted(np.asarray(etas), 0.5 * (d.at[0] + d.at[1])))
    assert np.all(np.diff(zs[:mid]) > 0) and np.all(np.diff(zs[mid:]) < 0)


def _spline_derivs(spline, eta, order=4):
    """``p, p', ..., p^(order)`` at ``eta`` (each (3,)) by nested jvp."""
    f = lambda e: jnp.stack(spline.point(e))
    fs = [f]
    for _ in range(order):
        fs.append(lambda e, g=fs[-1]: jax.jvp(g, (e,), (jnp.ones_like(e),))[1])
    return jnp.stack([g(eta) for g in fs])


def test_spline_interpolates_and_is_c4_at_the_knots():
    """p(j) is waypoint j; at each interior knot, p ... p'''' from the segment before
    (evaluated at t = 1 - h) and the one after (t = 0) agree to O(h); the ends have
    p'' = p'''' = 0."""
    n = WAYPOINTS.shape[0]
    derivs = jax.jit(jax.vmap(lambda e: _spline_derivs(SPLINE, e)))
    knots = jnp.arange(n, dtype=float)
    at = np.asarray(derivs(knots))
    np.testing.assert_allclose(at[:-1, 0], WAYPOINTS[:-1], atol=1e-12)
    end = np.asarray(derivs(jnp.asarray([n - 1.0 - 1e-12])))[0, 0]  # the last segment's t = 1
    np.testing.assert_allclose(end, WAYPOINTS[-1], atol=1e-9)
    h = 1e-7
    before = np.asarray(derivs(knots[1:-1] - h))
    after = at[1:-1]
    scale = np.abs(at).max(axis=(0, 2))  # per derivative order
    for k in range(5):
        np.testing.assert_allclose(before[:, k], after[:, k], atol=1e-5 * scale[k], err_msg=f"p^({k})")
    ends = np.asarray(derivs(jnp.asarray([0.0, n - 1.0 - 1e-12])))
    assert np.abs(ends[:, [2, 4]]).max() < 1e-8 * scale[[2, 4]].max()


@pytest.mark.parametrize("points, match", [
    ([[0, 0, 0], [1, 0, 0]], "at least 3"),
    ([[0, 0], [1, 0], [2, 1]], "at least 3"),
    ([[0, 0, 0], [1, 0, 0], [1, 0, 0]], "two equal consecutive"),
    ([[0, 0, 0], [1, 0, 0], [2, float("nan"), 0]], "finite"),
])
def test_spline_refuses_bad_waypoints(points, match):
    with pytest.raises(ValueError, match=match):
        s6.Spline3.through(points)


def test_frames_have_finite_gradients_where_the_frenet_normal_is_undefined():
    """On the level legs of the dive and on the line the curvature is (numerically) zero;
    the target frame and the Frenet fallback have finite derivatives in eta there."""
    for path, eta in ((LINE, 3.0), (DIVE, 0.5 * (DIVE.at[0] + DIVE.at[1]))):
        g = jax.jit(jax.jacfwd(lambda e: (s6.target_frame(path, e).R,
                                          s6.frenet_frame(path, e).N)))(jnp.asarray(eta))
        assert all(np.all(np.isfinite(np.asarray(x))) for x in g)
