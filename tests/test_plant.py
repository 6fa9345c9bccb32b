"""The realistic plant (issue 5): current, model error, actuators, thruster loss and
failure; the named scenarios and the mode comparison.

Compiles are the cost here, so the closed-loop runs share a few compiled functions:
every ``RealisticPlant`` run with ``saturation="clip", told=False`` and the options
``_OPTS`` (150 s, saved every 10 steps) reuses one program per controller mode.
"""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import auvjax as aj
from auvjax import (ConfigError, Current, LateralThruster, RealisticPlant, list_scenarios,
                    load_config, perturb_vehicle, plant_from_config)
from auvjax.config import scenario_file
from auvjax.plants import lateral_efficiency, saturate
from auvjax.cli import main
from auvjax.jobs import compare_job as compare

INF = math.inf
SHIPPED = ("paper", "paper-ku05", "circle", "lawnmower", "current", "current-steady",
           "current-strong", "model-error",
           "thruster-limited", "thruster-failure")
_OPTS = aj.SimOptions(save_every=10, precision="float64")  # same program as paper_run
T_FAIL = 5.0


def _run(plant, sc=None, opts=_OPTS, controller=None, params=None):
    sc = aj.paper_scenario() if sc is None else sc
    return jax.tree.map(np.asarray, aj.simulate(sc, opts, plant, controller, params))


@pytest.fixture(scope="session")
def default_plant_run():
    sc = aj.paper_scenario()
    return _run(RealisticPlant(sc.vehicle))


# --- the nominal world is unchanged ---------------------------------------------------

def test_all_off_reproduces_the_nominal_plant(paper_run, default_plant_run):
    """Zero current, exact model, ideal actuators: the paper's trajectory to 1e-12.

    (The plant computes the same operations; XLA may fuse the two programs differently,
    so agreement is to rounding, not guaranteed bit for bit.)"""
    ref, got = paper_run.trajectory, default_plant_run.trajectory
    for name in aj.PaperTrajectory._fields:
        a, b = np.asarray(getattr(ref, name)), getattr(got, name)
        scale = max(1.0, float(np.max(np.abs(a))))
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-12 * scale, err_msg=name)
    for name in aj.Metrics._fields:
        a = float(getattr(paper_run.metrics, name))
        b = float(getattr(default_plant_run.metrics, name))
        assert b == pytest.approx(a, rel=1e-12, abs=1e-12), name
    assert default_plant_run.status == 0


def test_config_with_plant_off_gives_the_nominal_plant():
    assert plant_from_config(load_config()) is None
    assert plant_from_config(load_config(files=[scenario_file("paper")])) is None


# --- ocean current ----------------------------------------------------------------------

def _integrate_rhs(plant, q0, t_end, dt=0.01):
    """RK4 of the plant alone with zero commanded forces (no controller)."""
    zero = jnp.zeros(())
    tau0 = (zero, zero, zero)

    def f(t, q):
        body, _, _ = plant.rhs(t, q, plant.init(q), tau0)
        return aj.State(*body, zero, zero)

    def step(carry, _):
        t, q = carry
        k1 = f(t, q)
        k2 = f(t + dt / 2, jax.tree.map(lambda a, b: a + dt / 2 * b, q, k1))
        k3 = f(t + dt / 2, jax.tree.map(lambda a, b: a + dt / 2 * b, q, k2))
        k4 = f(t + dt, jax.tree.map(lambda a, b: a + dt * b, q, k3))
        q = jax.tree.map(lambda a, b1, b2, b3, b4: a + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4),
                         q, k1, k2, k3, k4)
        return (t + dt, q), None

    n = round(t_end / dt)
    (_, q), _ = jax.jit(lambda q: jax.lax.scan(step, (jnp.zeros(()), q), None, length=n))(q0)
    return q


def _state(x, y, psi, u, v, r=0.0):
    return aj.State(*(jnp.asarray(a, jnp.float64) for a in (x, y, psi, u, v, r, 0.0, 0.0)))


def test_vehicle_at_rest_in_a_constant_current_drifts_with_it():
    """No forces, at rest relative to the water: x(t) = x0 + V_c t exactly (to rounding),
    and from rest over ground the damping brings the vehicle to the current's velocity."""
    vp = aj.VehicleParams()
    V, beta_c, psi0 = 0.4, 0.7, 2.0
    plant = RealisticPlant(vp, current=Current(speed=V, direction=beta_c))
    Vx, Vy = V * math.cos(beta_c), V * math.sin(beta_c)
    u_c = Vx * math.cos(psi0) + Vy * math.sin(psi0)
    v_c = -Vx * math.sin(psi0) + Vy * math.cos(psi0)
    T = 60.0
    q = _integrate_rhs(plant, _state(3.0, -4.0, psi0, u_c, v_c), T)
    assert float(q.x) == pytest.approx(3.0 + Vx * T, abs=1e-9)
    assert float(q.y) == pytest.approx(-4.0 + Vy * T, abs=1e-9)
    assert float(q.psi) == pytest.approx(psi0, abs=1e-12)
    assert float(q.r) == pytest.approx(0.0, abs=1e-12)

    q = _integrate_rhs(plant, _state(0.0, 0.0, psi0, 0.0, 0.0), 120.0)
    x_dot, y_dot, _ = aj.kinematics(q.psi, q.u, q.v, q.r)
    assert float(x_dot) == pytest.approx(Vx, abs=1e-9)
    assert float(y_dot) == pytest.approx(Vy, abs=1e-9)


def test_constant_current_is_the_model_in_relative_velocity():
    """Fossen's property for a constant irrotational current: the plant's acceleration
    relative to the water is (2) evaluated at nu_r = nu - nu_c (with the plant's own
    parameters), whatever the state and forces."""
    vp = perturb_vehicle(aj.VehicleParams(), {"m": 0.1, "Y_vdot": -0.3, "N_rr": 0.5})
    cur = Current(speed=0.5, direction=-1.2)
    plant = RealisticPlant(vp, current=cur)
    rng = np.random.default_rng(0)
    for _ in range(5):
        x, y, psi, u, v, r, t = rng.normal(size=7) * [30, 30, 2, 1, 0.5, 0.3, 50]
        tau = tuple(jnp.asarray(a) for a in rng.normal(size=3) * [100, 20, 30])
        q = _state(x, y, psi, u, v, r)
        (_, _, _, u_dot, v_dot, r_dot), _, _ = plant.rhs(jnp.asarray(t), q, plant.init(q), tau)
        u_c, v_c = cur.body(x, y, psi, t)
        ur, vr = u - u_c, v - v_c
        au, av, ar = aj.body_accelerations(vp, ur, vr, r, *tau)
        # d(nu_c)/dt = (r v_c, -r u_c) for a constant current
        np.testing.assert_allclose([u_dot - r * v_c, v_dot + r * u_c, r_dot], [au, av, ar],
                                   rtol=1e-12, atol=1e-12)


def test_varying_current_is_irrotational_and_horizontal():
    cur = Current(speed=0.3, direction=0.4, time_amplitude=0.3, time_period=300.0,
                  space_amplitude=0.2, space_wavelength=150.0)
    jac = jax.jacfwd(lambda p, t: jnp.stack(cur.velocity(p[0], p[1], t)))
    rng = np.random.default_rng(1)
    for _ in range(5):
        p, t = jnp.asarray(rng.normal(size=2) * 100), float(rng.uniform(0, 600))
        J = jac(p, t)
        assert abs(float(J[1, 0] - J[0, 1])) < 1e-15  # curl V = dVy/dx - dVx/dy
        V = np.asarray(cur.velocity(p[0], p[1], t))
        assert np.linalg.norm(V) <= 0.3 * 1.5 + 1e-12
    assert float(jnp.linalg.norm(jnp.stack(cur.velocity(0.0, 0.0, 75.0)))) == pytest.approx(0.39)


# --- actuators -------------------------------------------------------------------------

def test_saturation_functions():
    x = jnp.linspace(-1e6, 1e6, 20001)
    for kind in ("clip", "tanh"):
        assert float(jnp.max(jnp.abs(saturate(x, 7.0, kind)))) <= 7.0
        assert np.array_equal(saturate(x, INF, kind), x)  # no limit: unchanged exactly
        g = jax.vmap(jax.grad(lambda a: saturate(a, 7.0, kind)))(jnp.linspace(-50, 50, 101))
        assert np.all(np.isfinite(g)) and np.all(g >= 0)
    np.testing.assert_array_equal(saturate(jnp.asarray([-3.0, 2.0]), 7.0, "clip"), [-3.0, 2.0])
    with pytest.raises(ValueError, match="plant.saturation"):
        saturate(x, 1.0, "soft")


def test_saturation_never_exceeds_its_limit_along_a_run():
    sc = aj.paper_scenario()
    lim = (500.0, 5.0, 150.0)
    sol = _run(RealisticPlant(sc.vehicle, tau_max=lim))
    tr = sol.trajectory
    assert sol.status == 0
    for name, L in zip(("tau_u", "tau_v", "tau_r"), lim):
        cmd, act = np.asarray(getattr(tr, name)), np.asarray(getattr(tr, name + "_act"))
        assert np.max(np.abs(cmd)) > L  # the limit is reached: the test is not vacuous
        assert np.max(np.abs(act)) <= L
        inside = np.abs(cmd) <= L
        np.testing.assert_array_equal(act[inside], cmd[inside])  # clip: exact below


def test_lateral_efficiency_curve():
    lt = LateralThruster(u_half=0.5, exponent=2.0, eta_min=0.1)
    u = jnp.linspace(0.0, 3.0, 301)
    eta = lateral_efficiency(u, lt)
    assert float(eta[0]) == 1.0
    assert float(lateral_efficiency(0.5, lt)) == pytest.approx(0.55)
    assert np.all(np.diff(np.asarray(eta)) < 0) and float(eta[-1]) > 0.1
    assert float(lateral_efficiency(2.0, LateralThruster())) == 1.0  # ideal by default
    g = jax.vmap(jax.grad(lambda a: lateral_efficiency(a, lt._replace(exponent=1.0))))(u)
    assert np.all(np.isfinite(g))  # also at u = 0, where |u|^1 has a corner


def test_first_order_lag_state_follows_the_command():
    vp = aj.VehicleParams()
    plant = RealisticPlant(vp, lag=(0.5, 0.0, 2.0))
    q = _state(0.0, 0.0, 0.0, 1.0, 0.0)
    ps = (jnp.asarray(10.0), jnp.asarray(3.0), jnp.asarray(-4.0))
    tau = (jnp.asarray(30.0), jnp.asarray(6.0), jnp.asarray(4.0))
    _, dot, act = plant.rhs(jnp.asarray(0.0), q, ps, tau)
    np.testing.assert_allclose(dot, [(30 - 10) / 0.5, 0.0, (4 + 4) / 2.0])
    np.testing.assert_allclose(act, [10.0, 6.0, -4.0])  # lagged, passed through, lagged


# --- lateral thruster failure ----------------------------------------------------------

@pytest.fixture(scope="session")
def silent_failure_run():
    cfg = load_config(files=[scenario_file("thruster-failure")])
    plant = plant_from_config(cfg)
    assert plant.t_fail == T_FAIL and not plant.told
    return _run(plant, cfg.scenario, controller=cfg.controller, params=cfg.params)


def test_silent_failure_produces_no_sway_force(silent_failure_run):
    tr = silent_failure_run.trajectory
    t, act, cmd = tr.t, tr.tau_v_act, tr.tau_v
    after = t >= T_FAIL
    assert np.all(act[after] == 0.0)
    assert np.max(np.abs(act[(t > 1.0) & (t < T_FAIL)])) > 1.0
    assert np.max(np.abs(cmd[after])) > 1.0  # not told: it keeps commanding
    np.testing.assert_array_equal(act[~after], cmd[~after])


@pytest.mark.slow
def test_told_failure_forces_f_to_one(silent_failure_run):
    cfg = load_config(files=[scenario_file("thruster-failure")], overrides=["plant.failure=told"])
    plant = plant_from_config(cfg)
    assert plant.told and bool(plant.lateral_lost(T_FAIL)) and not bool(plant.lateral_lost(0.99 * T_FAIL))
    sol = _run(plant, cfg.scenario, controller=cfg.controller, params=cfg.params)
    tr, ref = sol.trajectory, silent_failure_run.trajectory
    after = tr.t >= T_FAIL
    assert sol.status == 0
    assert np.all(tr.f[after] == 1.0) and np.all(tr.tau_v[after] == 0.0)
    assert np.all(tr.tau_v_act[after] == 0.0)
    assert np.min(tr.f[~after]) < 0.5  # before: the transition as usual
    for name in ("x", "y", "psi", "u", "v", "r", "tau_v", "f"):  # the same run until t_fail
        a = getattr(ref, name)[~after]
        np.testing.assert_allclose(getattr(tr, name)[~after], a, rtol=0,
                                   atol=1e-12 * max(1.0, float(np.max(np.abs(a)))), err_msg=name)


# --- the comparison --------------------------------------------------------------------

def test_switch_is_less_smooth_than_transition(paper_run):
    """max_dtau_v on the paper scenario: the hard switch jumps by tau_v2 in one step."""
    opts = dataclasses.replace(_OPTS, save_every=None)
    sw = aj.simulate(aj.paper_scenario(), opts, controller=aj.PaperController(mode="switch"))
    smooth, hard = float(paper_run.metrics.max_dtau_v), float(sw.metrics.max_dtau_v)
    assert hard > 3.0 * smooth, (hard, smooth)


@pytest.fixture(scope="session")
def thruster_comparison(tmp_path_factory):
    cfg = load_config(files=[scenario_file("thruster-limited")])
    assert cfg.sim.save_every == _OPTS.save_every and cfg.sim.horizon == _OPTS.horizon
    out = tmp_path_factory.mktemp("compare")
    res = compare(cfg, out, figures=True, modes=("transition", "full"), echo=lambda *a: None,
                  name="thruster-limited")
    return res, out


def test_transition_beats_full_under_the_speed_dependent_thruster(thruster_comparison):
    """With eta_v(u) -> 0 at cruise, pure fully-actuated control keeps commanding a sway
    force it does not get: far more unproduced sway effort, and worse tracking once the
    approach is over (ISE of y_e for t >= T/3, final errors)."""
    res, _ = thruster_comparison
    tr, fu = res["transition"], res["full"]
    assert tr["status"] == fu["status"] == "ok"
    assert tr["unproduced_v"] < 0.1 * fu["unproduced_v"]
    assert tr["late_ise_y_e"] < fu["late_ise_y_e"]
    assert tr["final_abs_y_e"] < fu["final_abs_y_e"]
    assert tr["max_abs_tau_v_act"] <= 10.0 and fu["max_abs_tau_v_act"] <= 10.0  # tau_v_max


def test_compare_writes_json_table_and_figures(thruster_comparison):
    import json

    res, out = thruster_comparison
    data = json.loads((out / "compare.json").read_text())
    assert set(data) == {"transition", "full"}
    assert data["full"]["max_dtau_v"] == pytest.approx(res["full"]["max_dtau_v"])
    md = (out / "compare.md").read_text()
    assert "max_dtau_v" in md and "`transition`" in md and "plant.lateral_u_half = 0.5" in md
    for f in ("compare_path.png", "compare_signals.png", "config.toml"):
        assert (out / f).stat().st_size > 0
    # the written config reloads to the same plant
    assert plant_from_config(load_config(files=[out / "config.toml"])) == plant_from_config(
        load_config(files=[scenario_file("thruster-limited")]))


# --- gradients -------------------------------------------------------------------------

@pytest.mark.slow
def test_gradients_through_saturation_and_thruster_curve_are_finite():
    """d(ISE)/d(k5, u_half, tau_v_max) with a tanh limit active and the speed-dependent
    thruster, 4 s; the gradient w.r.t. u_half agrees with a central difference."""
    sc = aj.paper_scenario()
    # checkpoint=True: measured 55 s to compile against 190 s without, on this machine
    opts = aj.SimOptions(horizon=4.0, save_every=None, checkpoint=True)

    def loss(k5, u_half, tv_max):
        plant = RealisticPlant(sc.vehicle, tau_max=(INF, tv_max, INF),
                               lateral=LateralThruster(u_half=u_half), saturation="tanh")
        params = aj.PaperParams(gains=aj.Gains(k5=k5), vehicle=sc.vehicle)
        m = aj.simulate(sc, opts, plant, params=params).metrics
        return m.ise_y_e + m.ise_psi_e + 1e-2 * m.effort_v

    vg = jax.jit(jax.value_and_grad(loss, argnums=(0, 1, 2)))
    x = (jnp.asarray(1.0), jnp.asarray(0.5), jnp.asarray(5.0))
    val, grads = vg(*x)
    g = np.asarray(grads)
    assert np.all(np.isfinite(g)) and np.all(g != 0.0), g
    h = 1e-4
    lp, _ = vg(x[0], x[1] + h, x[2])
    lm, _ = vg(x[0], x[1] - h, x[2])
    assert g[1] == pytest.approx(float(lp - lm) / (2 * h), rel=1e-4)


# --- scenarios and configuration -------------------------------------------------------

def test_every_shipped_scenario_loads():
    names = [n for n, _ in list_scenarios()]
    assert set(SHIPPED) <= set(names)
    for name in names:
        path = scenario_file(name)
        assert path.read_text().startswith("# ")
        cfg = load_config(files=[path])
        plant = plant_from_config(cfg)
        assert plant is None or isinstance(plant, RealisticPlant)
    assert isinstance(load_config(files=[scenario_file("lawnmower")]).scenario.path, aj.Waypoints)
    assert plant_from_config(load_config(files=[scenario_file("current")])).current.speed == 0.3


def test_scenarios_command_lists_all(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out.splitlines()
    listed = {line.split()[0] for line in out}
    assert set(SHIPPED) <= listed
    for line in out:
        assert len(line.split(None, 1)) == 2  # every scenario has a description


def test_unknown_scenario_is_a_clear_error(capsys, tmp_path):
    assert main(["compare", "--scenario", "nope", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown scenario 'nope'" in err and "thruster-limited" in err
    with pytest.raises(ValueError, match="valid scenarios: circle"):
        scenario_file("nope")


@pytest.mark.parametrize("override, match", [
    ("plant.lag_v=0.001", "plant.lag_v .* shorter than sim.dt"),
    ("plant.error_m=-1.5", "plant.error_m must be > -1"),
    ("plant.tau_v_max=-2", "plant.tau_v_max must be >= 0"),
    ("plant.lateral_eta_min=2", "plant.lateral_eta_min must be in"),
    ("plant.current_time_period=0", "plant.current_time_period must be > 0"),
    ("plant.failure=sometimes", "plant.failure must be one of none, silent, told"),
])
def test_bad_plant_config_names_the_field(override, match):
    with pytest.raises(ConfigError, match=match):
        plant_from_config(load_config(overrides=[override, "plant.current_speed=0.1"]))


def test_model_error_from_config():
    cfg = load_config(files=[scenario_file("model-error")])
    plant = plant_from_config(cfg)
    assert plant.vehicle.X_u == pytest.approx(-70.0 * 1.3)
    assert plant.vehicle.m == pytest.approx(185.0 * 1.05)
    assert plant.vehicle.L == cfg.scenario.vehicle.L
    assert cfg.scenario.vehicle == aj.VehicleParams()
    assert cfg.params.vehicle == aj.VehicleParams()  # the controller keeps Table 1


def test_plant_is_a_pytree_with_static_options():
    """Leaves are the numbers (vmap-able, e.g. over a Monte Carlo sample of Table 1);
    saturation and told are static, in the tree structure."""
    vp = aj.VehicleParams()
    plant = RealisticPlant(vp, tau_max=(INF, 5.0, INF), saturation="tanh", told=True, t_fail=3.0)
    leaves, treedef = jax.tree_util.tree_flatten(plant)
    assert len(leaves) == len(vp) + len(Current()) + 3 + 3 + len(LateralThruster()) + 1
    assert jax.tree_util.tree_unflatten(treedef, leaves) == plant
    assert treedef != jax.tree_util.tree_structure(plant.replace(saturation="clip"))
    rel = jnp.asarray([-0.2, 0.0, 0.3])
    plants = jax.vmap(lambda e: plant.replace(vehicle=perturb_vehicle(vp, {"X_u": e})))(rel)
    q = _state(0.0, 0.0, 0.0, 1.0, 0.1, 0.05)
    tau = (jnp.asarray(50.0), jnp.asarray(2.0), jnp.asarray(1.0))
    u_dot = jax.vmap(lambda p: p.rhs(jnp.asarray(0.0), q, p.init(q), tau)[0][3])(plants)
    for e, ud in zip(rel, u_dot):
        p1 = plant.replace(vehicle=perturb_vehicle(vp, {"X_u": e}))
        assert float(ud) == pytest.approx(float(p1.rhs(jnp.asarray(0.0), q, p1.init(q), tau)[0][3]),
                                          rel=1e-14)
    assert len(set(np.round(np.asarray(u_dot), 12))) == 3
