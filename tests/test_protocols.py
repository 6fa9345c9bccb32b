"""The controller and plant protocols: a toy controller and a toy plant written here
run through ``simulate`` and ``run_batch`` like the paper's, and the paper's controller
and both plants satisfy the protocols."""

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import auvjax as aj
import auvjax.jobs  # noqa: F401  (aj.jobs)
from auvjax.controllers import default_controller

OPTS = aj.SimOptions(dt=0.01, horizon=2.0, save_every=10, precision="float64")


class YawDamper(aj.Controller):
    """Toy law with a controller state: ``tau_r = -k r``, constant thrust, and an
    integrator ``z_dot = r`` (so z = psi - psi0 exactly). The target stays put."""

    def default_params(self, scenario):
        return {"k": jnp.asarray(50.0), "thrust": jnp.asarray(100.0)}

    def init(self, q, params):
        return {"z": jnp.zeros_like(q.psi)}

    def __call__(self, t, q, state, path, params, *, lateral_lost=None):
        zero = jnp.zeros_like(q.x)
        return aj.ControllerOutput(
            tau_u=params["thrust"] + zero, tau_v=zero, tau_r=-params["k"] * q.r, s_dot=zero,
            eta_dot=zero, x_e=zero, y_e=zero, psi_e=zero, beta=jnp.arctan2(q.v, q.u),
            V=0.5 * q.r * q.r, rate=zero, state_dot={"z": q.r}, signals=(state["z"],))


YawDamper = dataclasses.dataclass(frozen=True)(YawDamper)


@dataclasses.dataclass(frozen=True)
class Drift(aj.Plant):
    """Toy plant: a pure kinematic point that moves at its body speeds, with a surge
    acceleration tau_u / m and r_dot = tau_r / I_z (no hydrodynamics)."""

    m: float = 100.0
    I_z: float = 10.0

    def rhs(self, t, q, plant_state, tau_cmd):
        tau_u, tau_v, tau_r = tau_cmd
        x_dot, y_dot, psi_dot = aj.kinematics(q.psi, q.u, q.v, q.r)
        zero = jnp.zeros_like(q.u)
        return (x_dot, y_dot, psi_dot, tau_u / self.m, zero, tau_r / self.I_z), (), tau_cmd


jax.tree_util.register_dataclass(Drift)


def _scenario():
    return aj.paper_scenario()._replace(initial=aj.paper_initial_state()._replace(r=0.2))


def test_toy_controller_and_plant_run_through_simulate():
    sc = _scenario()
    sol = aj.simulate(sc, OPTS, plant=Drift(), controller=YawDamper())
    assert sol.status_name() == "ok"
    tr = sol.trajectory
    assert isinstance(tr, aj.Trajectory) and tr.t.shape == (21,)
    # closed forms of the toy loop: r(t) = r0 exp(-k t / I_z), u(t) = u0 + thrust t / m
    t = np.asarray(tr.t)
    np.testing.assert_allclose(tr.r, 0.2 * np.exp(-5.0 * t), rtol=2e-6)  # RK4, h lambda = 0.05
    np.testing.assert_allclose(tr.u, 0.1 + 1.0 * t, rtol=1e-12)
    # the controller state is integrated by the same RK4: z = psi - psi0
    np.testing.assert_allclose(tr.signals[0], tr.psi - tr.psi[0], atol=1e-12)
    np.testing.assert_allclose(sol.controller_state["z"], sol.final.psi - sc.initial.psi,
                               atol=1e-12)
    assert np.all(np.asarray(tr.V)[1:] <= np.asarray(tr.V)[:-1])  # its V decreases
    # the toy plant, not the nominal one: no damping of u
    nominal = aj.simulate(sc, OPTS, controller=YawDamper())
    assert abs(float(nominal.final.u) - float(sol.final.u)) > 1e-3


def test_params_are_a_pytree_that_grad_reaches():
    sc = _scenario()
    opts = aj.SimOptions(dt=0.01, horizon=1.0, save_every=None, precision="float64")
    ctl = YawDamper()
    p0 = ctl.default_params(sc)

    def final_r(k):
        return aj.simulate(sc, opts, plant=Drift(), controller=ctl,
                           params={**p0, "k": k}).final.r

    g = float(jax.grad(final_r)(50.0))
    # r(1) = r0 exp(-k / I_z): d/dk = -r(1) / I_z
    expect = -0.2 * math.exp(-5.0) / 10.0
    assert abs(g - expect) < 1e-5 * abs(expect)  # RK4 at h lambda = 0.05


def test_toy_controller_and_plant_run_through_run_batch():
    sc = _scenario()
    opts = aj.SimOptions(dt=0.01, horizon=1.0, save_every=None, precision="float64")
    n = 4
    ini = jax.tree.map(lambda a: jnp.full((n,), a), sc.initial)._replace(
        r=jnp.linspace(0.1, 0.4, n))
    b = aj.run_batch(sc, opts, ini, controller=YawDamper(), devices=1)
    one = [aj.simulate(sc._replace(initial=jax.tree.map(lambda a: a[i], ini)), opts,
                       controller=YawDamper()) for i in range(n)]
    np.testing.assert_allclose(b.final.psi, [float(s.final.psi) for s in one], rtol=1e-12)
    np.testing.assert_allclose(b.metrics["effort_r"], [float(s.metrics.effort_r) for s in one],
                               rtol=1e-12)
    # paper controller vs the toy: different programs, different results
    assert not np.allclose(b.final.psi, aj.run_batch(sc, opts, ini, devices=1).final.psi)
    traj, status = aj.batch_trajectories(sc, opts, ini, controller=YawDamper(), save_every=10)
    assert np.all(status == 0) and traj.r.shape == (n, 11)
    # the toy plant, the same for every run of the batch
    bt = aj.run_batch(sc, opts, ini, plant=Drift(), controller=YawDamper(), devices=1)
    one = [aj.simulate(sc._replace(initial=jax.tree.map(lambda a: a[i], ini)), opts,
                       plant=Drift(), controller=YawDamper()) for i in range(n)]
    np.testing.assert_allclose(bt.final.u, [float(s.final.u) for s in one], rtol=1e-12)
    np.testing.assert_allclose(bt.final.u, 0.1 + 1.0 * 1.0, rtol=1e-12)  # u0 + thrust t / m
    assert bt.info["plant"] == "Drift"
    with pytest.raises(ValueError, match=r"plant: expected an auvjax\.Plant, got object"):
        aj.run_batch(sc, opts, ini, plant=object())


def test_paper_controller_and_plants_satisfy_the_protocols():
    sc = aj.paper_scenario()
    assert isinstance(aj.PaperController(), aj.Controller)
    assert isinstance(aj.NominalPlant(sc.vehicle), aj.Plant)
    assert isinstance(aj.RealisticPlant(sc.vehicle), aj.Plant)
    # the default controller is the paper's (the options have no mode), hashable (static)
    assert default_controller() == aj.PaperController()
    assert hash(aj.PaperController("switch", "autodiff")) == hash(aj.PaperController("switch", "autodiff"))
    # an explicit PaperController gives the default run exactly
    a = aj.simulate(sc, OPTS)
    b = aj.simulate(sc, OPTS, controller=aj.PaperController())
    assert jax.tree.all(jax.tree.map(lambda x, y: bool(np.array_equal(x, y)), a, b))
    # told failure reaches the controller through the protocol only
    told = aj.RealisticPlant(sc.vehicle, t_fail=1.0, told=True)
    assert told.lateral_lost(0.5) is not None and not bool(told.lateral_lost(0.5))
    assert aj.RealisticPlant(sc.vehicle, t_fail=1.0).lateral_lost(5.0) is None
    assert aj.NominalPlant(sc.vehicle).lateral_lost(5.0) is None


@pytest.mark.parametrize("kwargs, match", [
    (dict(controller="paper"), r"controller: expected an auvjax.Controller, got str"),
    (dict(plant=object()), r"plant: expected an auvjax.Plant, got object"),
])
def test_bad_protocol_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        aj.simulate(aj.paper_scenario(), OPTS, **kwargs)


def test_bad_mode_of_the_paper_controller_is_refused():
    # (the mode is the controller's own field: SimOptions has none to contradict it)
    with pytest.raises(ValueError, match=r"sim.mode must be one of"):
        aj.PaperController(mode="fast")


def test_compare_and_tuning_cost_take_any_controller():
    import tuning

    cfg = aj.load_config(overrides=["sim.horizon=1.0", "sim.save_every=10",
                                    "initial.r=0.2"])
    res = aj.jobs.compare_job(cfg, None, figures=False, echo=lambda *_: None,
                              controllers={
                                  "paper": aj.ConfiguredController(aj.PaperController(),
                                                                   cfg.params),
                                  "toy": aj.ConfiguredController(
                                      YawDamper(), YawDamper().default_params(cfg.scenario))})
    assert set(res) == {"paper", "toy"} and res["toy"]["status"] == "ok"
    toy = aj.simulate(cfg.scenario, cfg.sim, controller=YawDamper())
    assert res["toy"]["effort_r"] == pytest.approx(float(toy.metrics.effort_r), rel=1e-12)
    assert res["toy"]["effort_r"] != pytest.approx(res["paper"]["effort_r"], rel=1e-3)
    # the tuning cost of the toy controller: its runs, and a leaf of its parameters it
    # does not read (θ names leaves of the controller's own parameters)
    opts = aj.SimOptions(dt=0.01, horizon=1.0, save_every=None, precision="float64")
    params = {**YawDamper().default_params(cfg.scenario), "k3": jnp.asarray(2.0)}
    space = tuning.build_space(("k3",), params, YawDamper())
    batch = tuning.sample_batch(jax.random.key(0), 2, cfg.scenario, aj.MonteCarlo(u0_min=0.5))
    model = tuning.CostModel(cfg.scenario, space, opts, tuning.CostWeights(),
                             controller=YawDamper(), params=params, devices=jax.devices()[:1])
    aux, g = model.value_and_grad(space.to_theta(params), batch)
    runs = [aj.simulate(cfg.scenario._replace(initial=jax.tree.map(lambda a: a[i], batch.initial)),
                        opts, aj.NominalPlant(jax.tree.map(lambda a: a[i], batch.vehicle)),
                        YawDamper()) for i in range(2)]
    expect = np.mean([float(tuning.run_cost(s.metrics, tuning.CostWeights())[0]) for s in runs])
    assert float(aux.J) == pytest.approx(expect, rel=1e-12)
    assert float(g["k3"]) == 0.0  # the toy law does not read k3
