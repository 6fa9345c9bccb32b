"""The 6-DOF model (auvjax.sixdof): its restriction to the 3-DOF model (1)-(2), energy
invariants with RK4's order, the structure of M and C, REMUS 100 against a published
turn rate (at constant depth), float32/float64 agreement, gradients at rest, the
pitch-singularity status, the [vehicle6] loader, the autopilots (trim, linear stability)
and alos3d-pid following a helix and a dive profile (docs/sixdof.md)."""

import dataclasses
import functools
import math

import jax
import jax.flatten_util
import jax.numpy as jnp
import numpy as np
import pytest

import auvjax as aj
import auvjax.sixdof as s6

REMUS = s6.remus100()
PLANAR = s6.from_planar(aj.VehicleParams())


def _nu_draws(key, n, scale=(1.5, 0.5, 0.5, 1.0, 0.5, 0.5)):
    return jax.random.normal(key, (n, 6)) * jnp.asarray(scale)


@pytest.mark.parametrize("vehicle", [REMUS, PLANAR], ids=["remus", "planar"])
def test_mass_matrix_spd_and_coriolis_skew(vehicle):
    M = np.asarray(s6.mass_matrix(vehicle))
    assert np.array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0
    nus = _nu_draws(jax.random.key(1), 300)
    C = jax.vmap(lambda nu: s6.coriolis(s6.mass_matrix(vehicle), nu))(nus)
    scale = np.abs(C).max()
    assert scale > 1.0  # not trivially zero
    assert np.abs(C + np.swapaxes(C, 1, 2)).max() <= 1e-14 * scale
    # M_RB alone, and C linear in M: C(M_RB) + C(M_A) = C(M)
    C_sum = jax.vmap(lambda nu: s6.coriolis(s6.mass_rigid(vehicle), nu)
                     + s6.coriolis(s6.mass_added(vehicle), nu))(nus)
    np.testing.assert_allclose(C_sum, C, atol=1e-13 * scale)


def test_inconsistent_mass_matrix_refused():
    with pytest.raises(ValueError, match="not positive definite"):
        s6.check_vehicle6(REMUS._replace(X_udot=100.0))
    with pytest.raises(ValueError, match=r"vehicle6\.I_x must be > 0"):
        s6.check_vehicle6(REMUS._replace(I_x=0.0))
    s6.check_vehicle6(REMUS)


def _planar_states(key, n):
    k = jax.random.split(key, 3)
    xyp = jax.random.uniform(k[0], (n, 3), minval=-3.0, maxval=3.0)
    uvr = jax.random.normal(k[1], (n, 3)) * jnp.asarray([1.5, 0.3, 0.3])
    tau = jax.random.normal(k[2], (n, 3)) * jnp.asarray([100.0, 50.0, 30.0])
    return xyp, uvr, tau


def _embed(xyp, uvr):
    z = jnp.zeros_like(xyp[..., 0])
    eta = jnp.stack([xyp[..., 0], xyp[..., 1], z, z, z, xyp[..., 2]], -1)
    nu = jnp.stack([uvr[..., 0], uvr[..., 1], z, z, z, uvr[..., 2]], -1)
    return s6.State6(eta, nu)


def _tau6(t3):
    z = jnp.zeros_like(t3[..., 0])
    return jnp.stack([t3[..., 0], t3[..., 1], z, z, z, t3[..., 2]], -1)


def test_restriction_rates_equal_the_3dof_model():
    xyp, uvr, tau = _planar_states(jax.random.key(2), 500)
    plant = aj.NominalPlant(aj.VehicleParams())

    def three(xyp, uvr, tau):
        q = aj.State(xyp[0], xyp[1], xyp[2], uvr[0], uvr[1], uvr[2], 0.0, 0.0)
        return jnp.stack(plant.rhs(0.0, q, (), tuple(tau))[0])

    ref = jax.vmap(three)(xyp, uvr, tau)  # (x, y, psi, u, v, r) rates
    d = jax.vmap(lambda s, t: s6.rhs(PLANAR, s, t))(_embed(xyp, uvr), _tau6(tau))
    mine = jnp.stack([d.eta[:, 0], d.eta[:, 1], d.eta[:, 5], d.nu[:, 0], d.nu[:, 1],
                      d.nu[:, 5]], -1)
    np.testing.assert_allclose(mine, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    out_of_plane = jnp.stack([d.eta[:, 2], d.eta[:, 3], d.eta[:, 4], d.nu[:, 2],
                              d.nu[:, 3], d.nu[:, 4]])
    assert np.abs(out_of_plane).max() == 0.0


def _forces(t):
    """Time-varying forces [N, N, N m] for the run comparisons."""
    return (60.0 + 20.0 * jnp.sin(0.7 * t), 15.0 * jnp.cos(0.5 * t), 8.0 * jnp.sin(0.9 * t))


@dataclasses.dataclass(frozen=True)
class _OpenLoop(aj.Controller):
    """Commands :func:`_forces` whatever the state; the target stays put."""

    def default_params(self, scenario):
        return ()

    def __call__(self, t, q, state, path, params, *, lateral_lost=None):
        z = jnp.zeros_like(q.x)
        tu, tv, tr = _forces(t)
        return aj.ControllerOutput(tau_u=tu + z, tau_v=tv + z, tau_r=tr + z, s_dot=z,
                                   eta_dot=z, x_e=z, y_e=z, psi_e=z, beta=z, V=z, rate=z,
                                   state_dot=(), signals=())


def test_restriction_run_equals_aj_simulate():
    sc = aj.paper_scenario()
    dt, horizon = 0.01, 6.0
    sol = aj.simulate(sc, aj.SimOptions(dt=dt, horizon=horizon, save_every=None,
                                        precision="float64"), aj.NominalPlant(sc.vehicle),
                      _OpenLoop())
    q0 = sc.initial
    x0 = _embed(jnp.asarray([q0.x, q0.y, q0.psi]), jnp.asarray([q0.u, q0.v, q0.r]))
    f = lambda t, s: s6.rhs(PLANAR, s, _tau6(jnp.stack(_forces(t))))
    xf, _ = jax.jit(lambda x: s6.integrate(f, x, dt, round(horizon / dt), save=False))(x0)
    fin = sol.final
    ref = np.array([fin.x, fin.y, fin.psi, fin.u, fin.v, fin.r])
    mine = np.asarray([xf.eta[0], xf.eta[1], xf.eta[5], xf.nu[0], xf.nu[1], xf.nu[5]])
    assert sol.status_name() == "ok"
    np.testing.assert_allclose(mine, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    assert np.abs(np.asarray(xf.nu[2:5])).max() == 0.0


@jax.jit
def _energy_error(vehicle, x0, dt, n):
    """max_k |E(k dt) - E(0)| / T(0) along n RK4 steps with no force, E = nu^T M nu / 2
    + P(eta) (the maximum over the run: an endpoint error can cross zero as dt changes)."""
    f = lambda t, s: s6.rhs(vehicle, s, jnp.zeros(6))
    energy = lambda s: s6.kinetic_energy(vehicle, s.nu) + s6.potential_energy(vehicle, s.eta)
    e0 = energy(x0)

    def step(i, carry):
        s, worst = carry
        s = s6.rk4_step(f, i * dt, s, dt)
        return s, jnp.maximum(worst, jnp.abs(energy(s) - e0))

    _, worst = jax.lax.fori_loop(0, n, step, (x0, jnp.zeros_like(e0)))
    return worst / s6.kinetic_energy(vehicle, x0.nu)


@pytest.mark.parametrize("restoring", [False, True], ids=["kinetic", "kinetic+potential"])
def test_energy_conserved_to_rk4_order(restoring):
    """No damping, lift or force: E is an invariant of the ODE, so RK4's error in it falls
    as dt^4 (each halving of dt divides it by ~16)."""
    vehicle = s6.without_damping(REMUS)
    if not restoring:
        vehicle = s6.without_restoring(vehicle)
    x0 = s6.State6(jnp.asarray([0.0, 0.0, 5.0, 0.3, -0.2, 0.1]),
                   jnp.asarray([1.5, 0.3, -0.2, 1.0, 0.6, -0.8]))
    T, dts = 2.0, np.array([0.04, 0.02, 0.01, 0.005])
    err = np.array([float(_energy_error(vehicle, x0, dt, round(T / dt))) for dt in dts])
    assert err[-1] > 1e-13 and err[0] < 1e-3  # asymptotic, above round-off
    orders = np.log2(err[:-1] / err[1:])
    assert np.all((orders > 3.7) & (orders < 4.7)), (orders, err)
    assert abs(orders[-1] - 4.0) < 0.3, (orders, err)


TURN_U = 1.54  # m/s, the trial speed (Prestero 2001, Table 8.1, second-hand)
TURN_RUDDER = math.radians(4.0)  # Prestero 2001, Sec. 7.5.1 (second-hand)
TURN_RATE = 10.0  # deg/s: "approximately 10 degrees/second" (Sec. 7.5.1, second-hand)


def _straight_shaft_speed(act, vehicle, U):
    """The shaft speed whose thrust balances the surge drag at ``U`` (bisection)."""
    lo, hi = 0.1, act.propeller.n_max
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if s6.propeller_forces(act.propeller, mid, U)[0] < -vehicle.X_uu * U * U else (lo, mid)
    return 0.5 * (lo + hi)


#: Stern-plane depth hold of the turn, ``delta_s = K_THETA theta + K_Q q - K_Z z``
#: [rad/rad, rad s/rad, rad/m]. Needed: with the stern planes fixed, the vertical plane of
#: the tabled REMUS is unstable at 1.54 m/s (the Munk moment M_uwa beats the fins and the
#: metacentric z_g), so the free run at 4 deg rudder does not settle into a steady turn but
#: porpoises, about +-16 deg of pitch for as long as it is run, and its yaw rate with it. The
#: trial's vehicle ran under its depth autopilot; this loop stands in for it (positive
#: delta_s pitches the nose down: M_uuds = -x_fin Z_uuds < 0).
HOLD = (2.0, 8.0, 0.3)


def _turn_setup():
    vehicle, act = REMUS._replace(B=REMUS.W), s6.Actuators6()
    return vehicle, act, _straight_shaft_speed(act, vehicle, TURN_U)


def _held_rates(vehicle, act, n, rudder, x):
    """Rates of the vehicle at shaft speed ``n`` and rudder ``rudder`` under the depth
    hold :data:`HOLD`."""
    k_theta, k_q, k_z = HOLD
    eta, nu = x.body.eta, x.body.nu
    cmd = s6.Controls6(jnp.asarray(rudder), k_theta * eta[4] + k_q * nu[4] - k_z * eta[2],
                       jnp.asarray(n), jnp.asarray(0.0), jnp.asarray(0.0))
    return s6.plant_rhs(vehicle, act, x, cmd)


def _start():
    return s6.PlantState6(s6.State6(jnp.zeros(6), jnp.asarray([TURN_U, 0, 0, 0, 0, 0.0])),
                          (jnp.asarray(0.0), jnp.asarray(0.0)))


def test_depth_hold_stabilises_the_vertical_plane():
    """The turn test's depth hold makes the straight run's vertical plane (z, theta, w, q
    and the stern-plane servo), linearised at the trim, asymptotically stable; without it
    (stern planes fixed) the same linearisation has an eigenvalue in the right half-plane."""
    vehicle, act, n = _turn_setup()
    x0 = _start()
    flat, unflatten = jax.flatten_util.ravel_pytree(x0)

    def closed(vec, hold):
        x = unflatten(vec)
        d = _held_rates(vehicle, act, n, 0.0, x) if hold else s6.plant_rhs(
            vehicle, act, x, s6.Controls6(*(jnp.asarray(c) for c in (0.0, 0.0, n, 0.0, 0.0))))
        return jax.flatten_util.ravel_pytree(d)[0]

    vertical = [2, 4, 8, 10, 13]  # z, theta, w, q, delta_s in the flattened state
    for hold, stable in ((True, True), (False, False)):
        A = np.asarray(jax.jit(jax.jacfwd(lambda v: closed(v, hold)))(flat))
        growth = np.linalg.eigvals(A[np.ix_(vertical, vertical)]).real.max()
        assert (growth < 0) == stable, (hold, growth)


def _steady_turn():
    """Yaw rate [deg/s] and speed [m/s] over the last 10 s of 60 s at TURN_RUDDER, the
    shaft speed trimmed for TURN_U straight ahead, neutral buoyancy (B = W) and the depth
    held by :data:`HOLD`."""
    vehicle, act, n = _turn_setup()
    f = lambda t, x: _held_rates(vehicle, act, n, TURN_RUDDER, x)
    _, xs = jax.jit(lambda x: s6.integrate(f, x, 0.05, 1200))(_start())
    r = np.degrees(np.asarray(xs.body.nu[-200:, 5]))
    U = np.linalg.norm(np.asarray(xs.body.nu[-200:, :3]), axis=1)
    return r, U


def test_remus_turning_diameter_matches_the_sea_trial():
    """Steady turn at 4 deg rudder and 1.54 m/s at constant depth: yaw rate and turning
    diameter ``2 U / r`` within 10 % of Prestero's trial (about 10 deg/s, so 2 * 1.54 /
    0.1745 = 17.6 m). Steady: the yaw rate varies by less than 1 % over the last 10 s."""
    r, U = _steady_turn()
    assert np.ptp(r) < 0.01 * abs(r[-1]), np.ptp(r)  # steady over the last 10 s
    assert r[-1] < 0  # positive rudder turns to port (Prestero's N_uudr < 0)
    assert abs(abs(r[-1]) / TURN_RATE - 1.0) < 0.10, r[-1]
    diameter = 2.0 * U[-1] / math.radians(abs(r[-1]))
    reference = 2.0 * TURN_U / math.radians(TURN_RATE)
    assert abs(diameter / reference - 1.0) < 0.10, (diameter, reference)


def _random_states(key, n):
    k1, k2 = jax.random.split(key)
    eta = jax.random.normal(k1, (n, 6)) * jnp.asarray([10.0, 10.0, 10.0, 0.3, 0.3, 2.0])
    return s6.State6(eta, _nu_draws(k2, n))


def test_float32_agrees_with_float64():
    """rhs with actuators at random states: float32 within 1e-4 of float64 (relative to
    each component's range)."""
    st = _random_states(jax.random.key(3), 200)
    cmd = s6.Controls6(*(jnp.full(200, c) for c in (0.1, -0.05, 15.0, 0.0, 0.0)))
    act = s6.Actuators6()

    def rates(st, cmd):
        x = s6.PlantState6(st, (cmd.delta_r * 0.5, cmd.delta_s * 0.5))
        d = s6.plant_rhs(REMUS, act, x, cmd)
        return jnp.concatenate([d.body.eta, d.body.nu, jnp.stack(d.delta)])

    batched = jax.jit(jax.vmap(rates))
    r64 = batched(st, cmd)
    cast = lambda t: jax.tree_util.tree_map(lambda a: a.astype(jnp.float32), t)
    r32 = batched(cast(st), cast(cmd))
    assert r32.dtype == jnp.float32
    span = np.abs(np.asarray(r64)).max(axis=0)
    assert np.all(np.abs(np.asarray(r32, float) - np.asarray(r64)) <= 1e-4 * span)


def test_gradients_finite_at_rest():
    """At nu = 0, with tunnels whose efficiency falls with speed: the rates' Jacobian in
    the state, the vehicle and the commands is finite (no 0/0)."""
    act = s6.Actuators6(tunnels=s6.Tunnels(max_lateral=20.0, max_vertical=20.0, x_lateral=0.3,
                                           efficiency=aj.LateralThruster(u_half=1.0)))
    x = s6.PlantState6(s6.State6(jnp.zeros(6), jnp.zeros(6)), (jnp.asarray(0.0), jnp.asarray(0.0)))
    cmd = s6.Controls6(*(jnp.asarray(c) for c in (0.0, 0.0, 0.0, 5.0, -5.0)))
    jac = jax.jit(jax.jacfwd(lambda x, v, c: s6.plant_rhs(v, act, x, c), argnums=(0, 1, 2)))(
        x, REMUS, cmd)
    leaves = jax.tree_util.tree_leaves(jac)
    assert leaves and all(np.all(np.isfinite(np.asarray(l))) for l in leaves)
    g = jax.jit(jax.grad(lambda nu: jnp.sum(s6.actuator_forces(act, nu, cmd) ** 2)))(jnp.zeros(6))
    assert np.all(np.isfinite(np.asarray(g)))


def test_fin_and_tunnel_limits():
    fins = s6.Fins(max_rate=0.5, T_servo=0.1)
    big = 2.0 * fins.max_angle
    d, ds = jax.jvp(lambda a: s6.fin_angles(fins, a, -a)[0], (jnp.asarray(big),), (jnp.asarray(1.0),))
    assert float(d) == pytest.approx(fins.max_angle) and float(ds) == 0.0
    d, ds = jax.jvp(lambda a: s6.fin_angles(fins, a, a)[0], (jnp.asarray(0.1),), (jnp.asarray(1.0),))
    assert float(d) == pytest.approx(0.1, rel=1e-15) and float(ds) == 1.0
    rate = s6.fin_rates(fins, (jnp.asarray(0.0), jnp.asarray(0.0)), (jnp.asarray(big), jnp.asarray(0.01)))
    assert float(rate[0]) == pytest.approx(fins.max_rate)  # rate-limited
    assert float(rate[1]) == pytest.approx(0.01 / fins.T_servo)  # first order inside
    tun = s6.Tunnels(max_lateral=10.0, efficiency=aj.LateralThruster(u_half=1.0, exponent=2.0))
    act = s6.Actuators6(tunnels=tun)
    cmd = s6.Controls6(*(jnp.asarray(c) for c in (0.0, 0.0, 0.0, 50.0, 50.0)))
    Y = lambda u: float(s6.actuator_forces(act, jnp.asarray([u, 0, 0, 0, 0, 0.0]), cmd)[1])
    assert Y(0.0) == pytest.approx(10.0) and Y(1.0) == pytest.approx(5.0)  # eta(u_half) = 1/2
    assert float(s6.actuator_forces(act, jnp.zeros(6), cmd)[2]) == 0.0  # no vertical one


def test_pitch_singularity_is_a_status_and_stays_finite():
    st = s6.State6(jnp.asarray([0, 0, 0, 0.1, math.pi / 2, 0.0]), jnp.asarray([1.0, 0, 0, 0.1, 0.1, 0.1]))
    assert s6.STATUS6[int(s6.status6(st))] == "pitch_singular"
    d = s6.rhs(REMUS, st, jnp.zeros(6))
    assert np.all(np.isfinite(np.asarray(d.eta))) and np.all(np.isfinite(np.asarray(d.nu)))
    assert s6.STATUS6[int(s6.status6(st._replace(eta=st.eta.at[4].set(0.3))))] == "ok"


def test_vehicle6_toml(tmp_path):
    path = tmp_path / "v.toml"
    path.write_text("[vehicle6]\nm = 31\nY_vv = -1000.0\n")
    v = s6.load_vehicle6(path)
    assert v.m == 31.0 and v.Y_vv == -1000.0 and v.N_rr == REMUS.N_rr
    path.write_text("[vehicle6]\nY_vvv = 1.0\n")
    with pytest.raises(ValueError, match=r"vehicle6\.Y_vvv: unknown key"):
        s6.load_vehicle6(path)
    path.write_text("[vehicle6]\nZ_wdot = 100.0\n")
    with pytest.raises(ValueError, match="not positive definite"):
        s6.load_vehicle6(path)
    path.write_text("[vehicle]\nm = 1.0\n")
    with pytest.raises(ValueError, match=r"no \[vehicle6\] section"):
        s6.load_vehicle6(path)


def test_trim_shaft_speed_balances_the_drag():
    """The closed-form trim shaft speed equals the bisection on the propeller's thrust."""
    act = s6.Actuators6()
    for U in (0.8, 1.5, 2.2):
        n = float(s6.trim_shaft_speed(act.propeller, REMUS, U))
        assert n == pytest.approx(_straight_shaft_speed(act, REMUS, U), rel=1e-12)


def test_autopilots_stabilise_the_straight_run():
    """Heading, pitch and speed loops on REMUS at 1.5 m/s, references zero: the closed
    loop linearised at the trim (plant, fin servos, integrators) is asymptotically stable
    in every state but the position, which nothing feeds back (the open loop has a yaw
    and a pitch mode in the right half-plane)."""
    gains, act = s6.AutopilotGains(), s6.Actuators6()
    U = 1.5
    zero = jnp.asarray(0.0)
    ref = s6.Reference6(zero, zero, zero, zero, jnp.asarray(U))
    x0 = (_start()._replace(body=s6.State6(jnp.zeros(6), jnp.asarray([U, 0, 0, 0, 0, 0.0]))),
          s6.AutopilotState(zero, zero, zero))
    flat, unflatten = jax.flatten_util.ravel_pytree(x0)

    def closed(vec):
        x, z = unflatten(vec)
        cmd, z_dot = s6.autopilot(gains, act, REMUS, x, z, ref)
        return jax.flatten_util.ravel_pytree((s6.plant_rhs(REMUS, act, x, cmd), z_dot))[0]

    A = np.asarray(jax.jit(jax.jacfwd(closed))(flat))
    keep = np.arange(3, flat.shape[0])  # all but x, y, z
    growth = np.linalg.eigvals(A[np.ix_(keep, keep)]).real.max()
    assert growth < 0, growth


@jax.jit
def _alos_run(path, x0, current):
    """400 s of ``alos3d-pid`` on REMUS 100 along ``path`` in the NED ``current`` (3,)
    (dt 0.05 s, saved every 1 s): one program per path type, with or without current."""
    ctrl = s6.ALOS3D()
    return s6.simulate6(REMUS, s6.Actuators6(), ctrl, ctrl.default_params(), path, x0, 0.0,
                        0.05, 8000, save_every=20, current=current)


HELIX = s6.Helix(x_c=0.0, y_c=0.0, z0=10.0, radius=30.0, rise=1.0, direction=1.0)
DIVE = s6.DiveProfile(heading=0.3, z0=5.0, depths=(15.0, 8.0), at=(80.0, 220.0), width=15.0)


def _start_at(position, heading):
    return s6.PlantState6(
        s6.State6(jnp.asarray([*position, 0.0, 0.0, heading]), jnp.asarray([1.5, 0, 0, 0, 0, 0.0])),
        (jnp.asarray(0.0), jnp.asarray(0.0)))


@pytest.mark.parametrize("case", ["helix", "dive"])
def test_alos3d_follows_the_helix_and_the_dive(case):
    """From a few metres off the path, without current: the late 3-D cross-track error
    (the last 100 s of 400 s) is at most 0.1 m, and the target point keeps up (along-track
    error small)."""
    if case == "helix":  # radius 30 m, descending 1 m per radian (climb -1.9 deg)
        path, x0 = HELIX, _start_at((33.0, -5.0, 12.0), math.pi / 2)
    else:  # down 10 m and up 7 m, steepest 18 deg
        path, x0 = DIVE, _start_at((-3.0, 4.0, 3.0), 0.0)
    run = _alos_run(path, x0, jnp.zeros(3))
    late = np.asarray(run.t) > 300.0
    ct = np.asarray(s6.cross_track3(run.errors))
    assert np.all(np.isfinite(ct))
    assert ct[late].max() <= 0.1, ct[late].max()
    assert np.abs(np.asarray(run.errors.along)[late]).max() <= 0.1
    assert int(s6.status6(jax.tree_util.tree_map(lambda a: a[-1], run.state.plant.body))) == 0


@pytest.mark.parametrize("current", [(0.0, 0.3, 0.0), (0.3, 0.0, 0.0)], ids=["cross", "along"])
def test_alos3d_on_the_dive_in_a_current(current):
    """A constant 0.3 m/s current across or along the dive profile's straight track: the
    adaptive crab angle and angle of attack take it up, late 3-D cross-track <= 0.1 m
    (Fossen & Aguiar's setting: straight legs, constant current). On the helix the crab
    angle the current needs turns with the path and ALOS leaves about a metre
    (docs/sixdof.md)."""
    run = _alos_run(DIVE, _start_at((-3.0, 4.0, 3.0), 0.0), jnp.asarray(current))
    ct = np.asarray(s6.cross_track3(run.errors))
    assert ct[np.asarray(run.t) > 300.0].max() <= 0.1, ct[np.asarray(run.t) > 300.0].max()


def test_current_restricted_to_the_plane_is_the_3dof_current_model():
    """Planar states of the 3-DOF vehicle in a horizontal current: the 6-DOF rates are
    the 3-DOF model's, ``nu_dot = (2)(nu - nu_c) + (r v_c, -r u_c, 0)`` (Fossen Sec.
    10.3, the form of auvjax.RealisticPlant), to 1e-12."""
    xyp, uvr, tau = _planar_states(jax.random.key(5), 300)
    cur = jnp.asarray([0.4, -0.25, 0.0])
    vp = aj.VehicleParams()

    def three(xyp, uvr, tau):
        c, s = jnp.cos(xyp[2]), jnp.sin(xyp[2])
        u_c, v_c = c * cur[0] + s * cur[1], -s * cur[0] + c * cur[1]
        r = uvr[2]
        a = aj.body_accelerations(vp, uvr[0] - u_c, uvr[1] - v_c, r, *tau)
        return jnp.stack([a[0] + r * v_c, a[1] - r * u_c, a[2]])

    ref = jax.vmap(three)(xyp, uvr, tau)
    d = jax.vmap(lambda s, t: s6.rhs(PLANAR, s, t, cur))(_embed(xyp, uvr), _tau6(tau))
    mine = jnp.stack([d.nu[:, 0], d.nu[:, 1], d.nu[:, 5]], -1)
    np.testing.assert_allclose(mine, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    assert np.abs(np.asarray(d.nu[:, 2:5])).max() == 0.0


def test_a_run_in_a_current_is_the_still_water_run_drifting():
    """REMUS with fixed commands, started with the same velocity through the water in
    still water and in a constant 3-D current v_c: the positions differ by v_c t and the
    attitude and the velocity through the water agree, up to RK4's error, which falls
    as dt^4."""
    act = s6.Actuators6()
    cmd = s6.Controls6(*(jnp.asarray(c) for c in (0.05, -0.03, 18.0, 0.0, 0.0)))
    vc = jnp.asarray([0.2, -0.3, 0.1])
    x0 = s6.PlantState6(s6.State6(jnp.asarray([1.0, 2, 5, 0.1, -0.05, 0.3]),
                                  jnp.asarray([1.2, 0.1, -0.05, 0.2, 0.05, -0.1])),
                        (jnp.asarray(0.0), jnp.asarray(0.0)))
    moved = x0._replace(body=x0.body._replace(nu=x0.body.nu + s6.current_body(x0.body.eta, vc)))

    @functools.partial(jax.jit, static_argnums=1)
    def gap(dt, n):
        still = lambda t, x: s6.plant_rhs(REMUS, act, x, cmd)
        drift = lambda t, x: s6.plant_rhs(REMUS, act, x, cmd, vc)
        a, _ = s6.integrate(still, x0, dt, n, save=False)
        b, _ = s6.integrate(drift, moved, dt, n, save=False)
        shift = jnp.concatenate([vc * dt * n, jnp.zeros(3)])
        nu_r = s6.relative_velocity(b.body, vc)
        return jnp.maximum(jnp.abs(b.body.eta - shift - a.body.eta).max(),
                           jnp.abs(nu_r - a.body.nu).max())

    g = np.array([float(gap(dt, n)) for dt, n in ((0.05, 400), (0.025, 800))])  # 20 s
    assert g[1] < 1e-6 and g[0] / g[1] > 12.0, g  # RK4's error, order ~4


@pytest.mark.parametrize("change, match", [
    (lambda a: a._replace(fins=a.fins._replace(max_angle=0.0)), r"actuators6\.fins\.max_angle must be > 0"),
    (lambda a: a._replace(fins=a.fins._replace(max_angle=-0.1)), r"actuators6\.fins\.max_angle must be > 0"),
    (lambda a: a._replace(fins=a.fins._replace(max_rate=0.0)), r"actuators6\.fins\.max_rate must be > 0"),
    (lambda a: a._replace(fins=a.fins._replace(T_servo=float("nan"))), r"actuators6\.fins\.T_servo must be a number"),
    (lambda a: a._replace(propeller=a.propeller._replace(n_max=-1.0)), r"actuators6\.propeller\.n_max must be > 0"),
    (lambda a: a._replace(tunnels=a.tunnels._replace(max_lateral=-5.0)), r"actuators6\.tunnels\.max_lateral must be >= 0"),
    (lambda a: a._replace(tunnels=a.tunnels._replace(efficiency=aj.LateralThruster(eta_min=1.5))),
     r"actuators6\.tunnels\.efficiency\.eta_min must be in \[0, 1\]"),
])
def test_bad_actuators_refused_naming_the_key(change, match):
    s6.check_actuators6(s6.Actuators6())
    with pytest.raises(ValueError, match=match):
        s6.check_actuators6(change(s6.Actuators6()))


@pytest.mark.parametrize("field, value, match", [
    ("delta_h", 0.0, r"alos3d\.delta_h must be > 0"), ("U_d", -1.0, r"alos3d\.U_d must be > 0"),
    ("gamma_v", -0.1, r"alos3d\.gamma_v must be >= 0"), ("k_s", float("inf"), r"alos3d\.k_s must be a finite"),
])
def test_bad_alos3d_parameters_refused_naming_the_key(field, value, match):
    s6.check_alos3d(s6.ALOS3DParams())
    with pytest.raises(ValueError, match=match):
        s6.check_alos3d(s6.ALOS3DParams()._replace(**{field: value}))


def _alos_cost(theta):
    """Mean squared 3-D cross-track error [m^2] over 60 s of alos3d-pid on HELIX, as a
    function of (delta_h, delta_v, gamma_h, kp_psi)."""
    ctrl = s6.ALOS3D()
    base = ctrl.default_params()
    p = base._replace(delta_h=theta[0], delta_v=theta[1], gamma_h=theta[2],
                      autopilot=base.autopilot._replace(kp_psi=theta[3]))
    run = s6.simulate6(REMUS, s6.Actuators6(), ctrl, p, HELIX, _start_at((33.0, -5.0, 12.0), math.pi / 2),
                       0.0, 0.05, 1200, save_every=20)
    return jnp.mean(s6.cross_track3(run.errors) ** 2)


def test_closed_loop_gradient_matches_finite_differences():
    """The tuner's route: the directional derivative of the closed-loop cost in the
    guidance and autopilot gains, by forward-mode autodiff through plant, servos, path
    frame and controller, equals the central difference (step 1e-4 along it)."""
    theta = jnp.asarray([8.0, 8.0, 0.002, 2.0])
    direction = jnp.asarray([1.0, -0.5, 0.001, 0.3])
    _, slope = jax.jit(lambda t: jax.jvp(_alos_cost, (t,), (direction,)))(theta)
    cost = jax.jit(_alos_cost)
    h = 1e-4
    fd = (cost(theta + h * direction) - cost(theta - h * direction)) / (2 * h)
    assert np.isfinite(float(slope)) and abs(float(slope)) > 1e-3
    assert float(slope) == pytest.approx(float(fd), rel=1e-6)
