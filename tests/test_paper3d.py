"""``paper-3d`` (auvjax.sixdof.paper3d): REMUS 100 following the helix and the dive profile
without current, the transition factor (29) and the blend (31) of the tunnel thrusters'
fully-actuated forces, the Lyapunov function V2 along the closed loop, the closed loop's
derivative in a gain against central differences, and a 0.3 m/s current, told and not
told (docs/sixdof.md, "paper-3d").

Compiled programs are shared: one closed loop per path type (the actuators, the start,
the parameters and the current are its arguments) and one program for the signals."""

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import auvjax as aj
import auvjax.sixdof as s6

REMUS = s6.remus100()
CTRL = s6.Paper3D()
PARAMS = CTRL.default_params()
HELIX = s6.Helix(x_c=0.0, y_c=0.0, z0=10.0, radius=30.0, rise=1.0, direction=1.0)
DIVE = s6.DiveProfile(heading=0.3, z0=5.0, depths=(15.0, 8.0), at=(80.0, 220.0), width=15.0)
#: Lateral and vertical tunnel thrusters at CO, 20 N each, efficiency halved at 1 m/s.
TUNNELS = s6.Actuators6(tunnels=s6.Tunnels(max_lateral=20.0, max_vertical=20.0,
                                           efficiency=aj.LateralThruster(u_half=1.0)))
T_END, LATE = 300.0, 200.0  # horizon [s]; "late" is the last 100 s


def _start(case, u=1.5):
    """A few metres off the path (as tests/test_sixdof.py starts alos3d-pid)."""
    pos, heading = {"helix": ((33.0, -5.0, 12.0), math.pi / 2),
                    "dive": ((-3.0, 4.0, 3.0), 0.0)}[case]
    return s6.PlantState6(
        s6.State6(jnp.asarray([*pos, 0.0, 0.0, heading]), jnp.asarray([u, 0, 0, 0, 0, 0.0])),
        (jnp.asarray(0.0), jnp.asarray(0.0)))


PATHS = {"helix": HELIX, "dive": DIVE}


@jax.jit
def _run(path, x0, act, params, current):
    """300 s of paper-3d on REMUS (dt 0.05 s, saved every 1 s)."""
    return s6.simulate6(REMUS, act, CTRL, params, path, x0, 0.0, 0.05, round(T_END / 0.05),
                        save_every=20, current=current)


_signals = jax.jit(functools.partial(s6.paper3d_signals, CTRL))


@functools.cache
def _case(case, slow=False, current=(0.0, 0.0, 0.0), told=False):
    """A run and its signals, as NumPy, cached across tests."""
    act = TUNNELS if slow else s6.Actuators6()
    params = PARAMS._replace(current=tuple(jnp.asarray(c) for c in current)) if told else PARAMS
    run = _run(PATHS[case], _start(case, 0.3 if slow else 1.5), act, params,
               jnp.asarray(current))
    sig = _signals(params, PATHS[case], REMUS, act, run) if not told else None
    return jax.tree_util.tree_map(np.asarray, (run, sig))


def _late(run):
    return np.asarray(s6.cross_track3(run.errors))[np.asarray(run.t) > LATE]


@pytest.mark.parametrize("case", ["helix", "dive"])
def test_paper3d_follows_the_helix_and_the_dive(case):
    """Without current, from a few metres off: late 3-D cross-track error <= 0.1 m (the
    issue's target), the target point keeps up, the run stays regular (status ok)."""
    run, sig = _case(case)
    late = _late(run)
    assert np.all(np.isfinite(late)) and late.max() <= 0.1, late.max()
    assert np.abs(run.errors.along[run.t > LATE]).max() <= 0.1
    assert int(s6.status6(jax.tree_util.tree_map(lambda a: a[-1], run.state.plant.body))) == 0
    ct = np.asarray(s6.cross_track3(run.errors))
    assert ct[0] > 2.0  # it did start off the path


def test_lyapunov_function_decreases_on_the_helix():
    """V2 (V1 of the position and LOS errors plus the surge and rate errors) sampled every
    second along the helix run: it falls from its start by orders of magnitude and never
    rises by more than 1e-6 of its initial value. The helix is nearly level (climb 1.9
    deg), so the cross-plane term K is small, and the fins are driven at tau_fin = 0.05 s
    through the 1 s servo (conditions C1-C3 of docs/sixdof.md, which also states where V2
    does rise: the dive profile's descent and climb). The design part of V2_dot is <= 0."""
    run, sig = _case("helix")
    V = sig.V2
    assert np.all(np.isfinite(V)) and V[0] > 0.1
    assert np.all(np.diff(V) <= 1e-6 * V[0]), np.diff(V).max()
    assert V[-1] < 1e-6 * V[0]
    assert np.all(sig.V2_dot_design <= 0.0)


def _f29(u, tr, k_u):
    """Eq. (29) in NumPy: ``1/2 (1 + sin(pi/2 sat(k_u (u^2 - u1 u2) / (u (u2 - u1)))))``."""
    z = np.clip(k_u * (u * u - tr.u1 * tr.u2) / (u * (tr.u2 - tr.u1)), -1.0, 1.0)
    return 0.5 * (1.0 + np.sin(0.5 * np.pi * z))


def test_transition_blends_the_tunnels_into_the_fins():
    """From 0.3 m/s with lateral and vertical tunnel thrusters: f(u) is (29) at the surge
    speed, it rises from fully actuated (f < 0.5) to f = 1; the tunnels' commands are
    (1 - f) of the fully-actuated forces (31), active at the start and exactly zero once
    f = 1; the run converges as without tunnels."""
    run, sig = _case("helix", slow=True)
    u = run.state.plant.body.nu[:, 0]
    np.testing.assert_allclose(sig.f, _f29(u, PARAMS.transition, PARAMS.k_u), atol=1e-12)
    assert sig.f[0] < 0.5 and sig.f[-1] == 1.0
    assert np.all(np.diff(sig.f[:15]) >= 0)  # u rises monotonically at first
    np.testing.assert_allclose(sig.y_tunnel, (1.0 - sig.f) * sig.y2, atol=1e-9)
    np.testing.assert_allclose(sig.z_tunnel, (1.0 - sig.f) * sig.z2, atol=1e-9)
    assert abs(sig.y_tunnel[0]) + abs(sig.z_tunnel[0]) > 0.1
    assert np.all(sig.y_tunnel[sig.f == 1.0] == 0.0) and np.all(sig.z_tunnel[sig.f == 1.0] == 0.0)
    assert _late(run).max() <= 0.1


def _cost(theta):
    """Mean squared 3-D cross-track error [m^2] over 20 s on the helix, as a function of
    (k2, delta_h, k3v)."""
    p = PARAMS._replace(k2=theta[0], delta_h=theta[1], k3v=theta[2])
    run = s6.simulate6(REMUS, s6.Actuators6(), CTRL, p, HELIX, _start("helix"), 0.0, 0.05, 400,
                       save_every=20)
    return jnp.mean(s6.cross_track3(run.errors) ** 2)


def test_gradient_in_the_gains_matches_central_differences():
    """The forward-mode derivative of the closed-loop cost (through plant, servos, path
    frame and the law with its own autodiff rates) along a direction in (k2, delta_h,
    k3v) equals the central difference (step 1e-4 along it) to 1e-6."""
    theta = jnp.asarray([0.5, 6.0, 2.0])
    direction = jnp.asarray([1.0, -0.5, 0.3])
    f = jax.jit(lambda t: jax.jvp(_cost, (t,), (direction,)))
    _, slope = f(theta)
    h = 1e-4
    fd = (f(theta + h * direction)[0] - f(theta - h * direction)[0]) / (2 * h)
    assert np.isfinite(float(slope)) and abs(float(slope)) > 1e-3
    assert float(slope) == pytest.approx(float(fd), rel=1e-6)


def test_in_a_current_told_and_not_told():
    """A 0.3 m/s current across the helix's start. Told (its model is the plant in the
    current): late 3-D cross-track error <= 0.1 m. Not told (its model is the still-water
    plant): the law inverts a model whose velocity through the water is wrong by 0.3 m/s,
    and the late error is metres (docs/sixdof.md gives the figures); only that it is
    finite and reported is asserted here."""
    current = (0.3, 0.0, 0.0)
    told, _ = _case("helix", current=current, told=True)
    assert _late(told).max() <= 0.1, _late(told).max()
    untold, _ = _case("helix", current=current)
    late = _late(untold)
    assert np.all(np.isfinite(late))
    print(f"untold current: late max {late.max():.3g} m, median {np.median(late):.3g} m")


@pytest.mark.parametrize("field, value, match", [
    ("delta_h", 0.0, r"paper3d\.delta_h must be > 0"), ("k2", -1.0, r"paper3d\.k2 must be > 0"),
    ("tau_fin", float("nan"), r"paper3d\.tau_fin must be a finite"),
    ("transition", aj.Transition(1.5, 0.5), r"paper3d\.transition must have 0 < u1 < u2"),
])
def test_bad_paper3d_parameters_refused_naming_the_key(field, value, match):
    s6.check_paper3d(PARAMS)
    with pytest.raises(ValueError, match=match):
        s6.check_paper3d(PARAMS._replace(**{field: value}))
