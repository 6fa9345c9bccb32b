"""Tests of the gradient tuner (`tuning`): gradients against finite differences, finite
gradients at the singular points, the diverged-run penalty, exact resume, descent on a
training batch, parameterisation and outputs, and clear errors for bad settings.

Everything runs in float64 with one batch shape (B = 4, 10 s at dt = 0.05 s), so the
cost and its forward-mode gradient compile once for the whole file.
"""

import math
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _pkg import subprocess_env
from _two_devices import TwoDeviceRun

import auvjax as aj
from auvjax import load_config, to_toml
from auvjax.cli import main
from auvjax.config import controller_spec
from auvjax.controllers.paper import check_params
from tuning import (DEFAULT_TUNE, Batch, CostModel, CostWeights, build_space, make_optimizer,
                    parse_tune, run_cost, sample_batch, sections_of, settings_from_config,
                    tune)

B = 4
# Exactly the options tune() builds from the settings below, so compiles are shared.
OPTS = aj.SimOptions(dt=0.05, horizon=10.0, save_every=None, precision="float64")
MC = aj.MonteCarlo(offset_max=10.0, heading_min=-1.0, heading_max=1.0)
#: Tuned names of the paper's parameters: the seven gains, the transition thresholds and
#: the model's length (gains.*, transition.u1/u2, vehicle.L).
TUNABLE = DEFAULT_TUNE + ("u1", "u2", "L")
TUNING_SET = [
    "tuning.horizon=10.0", "tuning.dt=0.05", "tuning.batch=4", "tuning.heldout=4",
    "tuning.precision=\"float64\"", "tuning.eval_every=2", "tuning.checkpoint_every=1",
    "tuning.steps=4", "montecarlo.offset_max=10.0", "montecarlo.heading_min=-1.0",
    "montecarlo.heading_max=1.0",
]


# The same cost and gradient with the batch split over 2 host devices (shard_map), in a
# subprocess started with the module's first test so that it compiles in parallel.
_TWO_DEVICES = """
    import test_tuning as t
    sc = t.load_config(overrides=t.TUNING_SET).scenario
    p0 = t.aj.PaperController().default_params(sc)
    m = t.CostModel(sc, t.build_space(t.DEFAULT_TUNE, p0), t.OPTS, t.CostWeights())
    batch = t.sample_batch(jax.random.key(1), t.B, sc, t.MC)
    theta = m.space.to_theta(m.params)
    aux, g = m.value_and_grad(theta, batch)
    # the sharded gradient program: no collective (the reductions run after it)
    hlo = m._programs(batch)[1].lower(theta, batch, m._ctx, m._weights).compile().as_text()
    n_coll = sum(hlo.count(op) for op in ("all-gather", "all-reduce", "all-to-all",
                                          "collective-permute", "reduce-scatter"))
    np.savez(OUT, J=aux.J, n_collectives=n_coll, **{k: v for k, v in g.items()})
"""


@pytest.fixture(scope="module", autouse=True)
def two_device_proc(tmp_path_factory):
    run = TwoDeviceRun(_TWO_DEVICES, __file__, tmp_path_factory.mktemp("tune2") / "two.npz")
    yield run
    run.kill()


@pytest.fixture(scope="module")
def cfg():
    return load_config(overrides=TUNING_SET)


@pytest.fixture(scope="module")
def sc(cfg):
    # the paper scenario, as built from the config (same pytree as tune() uses)
    return cfg.scenario


@pytest.fixture(scope="module")
def p0(sc):
    # the paper controller's parameters of the scenario (what tune() starts from)
    return aj.PaperController().default_params(sc)


@pytest.fixture(scope="module")
def model(sc, p0):
    return CostModel(sc, build_space(DEFAULT_TUNE, p0), OPTS, CostWeights(), gradient="forward")


@pytest.fixture(scope="module")
def batch(sc):
    return sample_batch(jax.random.key(1), B, sc, MC)


def _settings_at(model, sc, shift):
    th0 = model.space.to_theta(model.params)
    return {k: np.float64(v + shift.get(k, 0.0)) for k, v in th0.items()}


SETTINGS = [
    {},  # Table 3
    {"k1": 0.4, "k2": -0.3, "k4": 0.5, "k_u": -0.2},
    {"k0": -0.3, "k3": 0.3, "k4": 1.0, "k5": 0.4, "k2": 0.2},
]


def test_two_devices_give_the_one_device_gradient(model, sc, batch, two_device_proc):
    """Splitting the batch over 2 devices changes nothing but the summation order, and
    the devices never wait for each other: the compiled gradient program has no
    collective (one in it aborted 2-device tunes, tuning/_cost.py)."""
    two = two_device_proc.results()
    assert int(two.pop("n_collectives")) == 0
    aux, g = model.value_and_grad(model.space.to_theta(model.params), batch)
    np.testing.assert_allclose(two["J"], aux.J, rtol=1e-12)
    for k, v in g.items():
        np.testing.assert_allclose(two[k], v, rtol=1e-10, err_msg=k)


@pytest.mark.parametrize("shift", SETTINGS, ids=["paper", "set1", "set2"])
def test_gradient_matches_central_differences(model, sc, batch, shift):
    theta = _settings_at(model, sc, shift)
    aux, g = model.value_and_grad(theta, batch)
    assert float(aux.diverged) == 0.0 and int(aux.bad_grad) == 0
    # the reported value is the cost whose gradient we check
    assert float(aux.J) == pytest.approx(float(model.value(theta, batch).J), rel=1e-12)
    h = 1e-5
    gnorm = math.sqrt(sum(float(v) ** 2 for v in g.values()))
    for k in theta:
        tp, tm = dict(theta), dict(theta)
        tp[k] = theta[k] + h
        tm[k] = theta[k] - h
        fd = (float(model.value(tp, batch).J) - float(model.value(tm, batch).J)) / (2 * h)
        # float64: relative 1e-4, with a floor for components far below the norm
        assert abs(float(g[k]) - fd) <= 1e-4 * max(abs(fd), 1e-3 * gnorm), (k, float(g[k]), fd)


PLANT_SET = ["plant.current_speed=0.1", "plant.current_direction=1.0",
             "plant.saturation=\"tanh\"", "plant.tau_u_max=800.0", "plant.error_N_r=0.2"]


def test_plant_section_reaches_the_cost(model, sc, batch):
    """[plant] effects are applied in every run, on top of the sampled vehicle: with
    every effect off the cost is the nominal one; with a current, tanh thrust limits
    and a yaw-damping error it differs, and its gradient still matches central
    differences (float64, 1e-4)."""
    from auvjax.config import plant_errors, plant_from_config

    def plant_of_config(cfg):
        p = plant_from_config(cfg)
        return (None, None) if p is None else (p, plant_errors(cfg))

    assert plant_of_config(load_config(overrides=TUNING_SET)) == (None, None)
    theta = model.space.to_theta(model.params)
    off = CostModel(sc, model.space, OPTS, CostWeights(), plant=aj.RealisticPlant(sc.vehicle))
    assert float(off.value(theta, batch).J) == pytest.approx(
        float(model.value(theta, batch).J), rel=1e-12)
    plant, errors = plant_of_config(load_config(overrides=TUNING_SET + PLANT_SET))
    assert isinstance(plant, aj.RealisticPlant) and errors["N_r"] == 0.2
    m = CostModel(sc, model.space, OPTS, CostWeights(), plant=plant, plant_errors=errors)
    aux, g = m.value_and_grad(theta, batch)
    assert float(aux.diverged) == 0.0 and int(aux.bad_grad) == 0
    assert abs(float(aux.J) / float(model.value(theta, batch).J) - 1.0) > 1e-3
    h = 1e-5
    gnorm = math.sqrt(sum(float(v) ** 2 for v in g.values()))
    for k in ("k1", "k2", "k4"):
        tp, tm = dict(theta), dict(theta)
        tp[k], tm[k] = theta[k] + h, theta[k] - h
        fd = (float(m.value(tp, batch).J) - float(m.value(tm, batch).J)) / (2 * h)
        assert abs(float(g[k]) - fd) <= 1e-4 * max(abs(fd), 1e-3 * gnorm), (k, float(g[k]), fd)
    with pytest.raises(ValueError, match="N_rr_typo"):
        CostModel(sc, model.space, OPTS, CostWeights(), plant=plant,
                  plant_errors={"N_rr_typo": 0.1})
    # errors without a plant template were ignored before; now refused (the one check
    # the Monte Carlo batch uses too)
    with pytest.raises(ValueError, match="plant_errors: given without a plant template"):
        CostModel(sc, model.space, OPTS, CostWeights(), plant_errors={"N_r": 0.1})


def _state(**kw):
    base = dict(x=60.0, y=-20.0, psi=3 * math.pi / 4, u=0.1, v=0.0, r=0.0, s=0.0, eta=0.0)
    base.update(kw)
    return base


def test_gradient_finite_at_singular_points_and_penalty(model, sc, batch):
    p0 = aj.path_point(sc.path, 0.0)
    on_path = dict(x=0.0, y=0.0, psi=float(p0.psi_F), v=0.0, r=0.0)
    u1, u2 = model.params.transition.u1, model.params.transition.u2
    runs = [
        # on the path, aligned: y_e = 0, psi_e = psi_los = 0 -> S(0, 0) is 0/0; v = r = 0
        # -> |v|, |r| at their corners; beta = atan2(0, u) = 0
        _state(u=1.0, **on_path),
        # u(0) = u1: z = -1 in (29), the lower sat() corner of f(u)
        _state(u=u1, **on_path),
        # u(0) = u2: the upper corner (k_u = 1)
        _state(u=u2, **on_path),
        # 100 m off the path at dt = 0.05: beyond RK4's stability limit -> diverges at once
        _state(x=0.0, y=100.0, u=1.0),
    ]
    f64 = jnp.float64
    ini = aj.State(**{k: jnp.array([r[k] for r in runs], f64) for k in aj.State._fields})
    veh = jax.tree.map(lambda a: jnp.full((B,), a, f64), sc.vehicle)
    awkward = Batch(ini, veh)
    theta = model.space.to_theta(model.params)
    aux, g, t = model.value_grad_terms(theta, awkward)
    assert all(np.isfinite(float(v)) for v in g.values())
    assert int(aux.bad_grad) == 0
    status = [aj.STATUS[int(s)] for s in t.status]
    assert status[:3] == ["ok", "ok", "ok"] and status[3] == "stiff_step", status
    # the diverged run enters J as the penalty, not as its (truncated) cost
    J_expected = (float(np.sum(t.J[:3])) + CostWeights().penalty) / B
    assert float(aux.J) == pytest.approx(J_expected, rel=1e-12)
    assert float(aux.diverged) == pytest.approx(0.25)
    # and its gradient is the mean of the converged runs' gradients only
    g3 = model.value_and_grad(theta, Batch(
        jax.tree.map(lambda a: a.at[3].set(a[0]), ini), veh))[1]
    g_first = model.value_and_grad(theta, Batch(jax.tree.map(lambda a: jnp.full(B, a[0], f64), ini),
                                                veh))[1]
    for k in g:
        # replacing run 3 by a copy of run 0 adds run 0's gradient / B
        assert float(g3[k]) == pytest.approx(float(g[k]) + float(g_first[k]) / B,
                                             rel=1e-9, abs=1e-9)


def test_run_cost_definition():
    m = aj.Metrics(*([0.0] * 17))._replace(ise_x_e=2.0, ise_y_e=3.0, ise_psi_e=5.0,
                                            effort_u=4e4, effort_v=1e2, effort_r=9e2)
    w = CostWeights(w_x=1.0, w_y=2.0, w_psi=3.0, lam=0.5, tau_u_bar=200.0, tau_v_bar=10.0,
                    tau_r_bar=30.0)
    J, tr, ef = run_cost(m, w)
    assert tr == pytest.approx(2.0 + 6.0 + 15.0)
    assert ef == pytest.approx(1.0 + 1.0 + 1.0)
    assert J == pytest.approx(23.0 + 1.5)


def test_descent_on_own_training_batch(model, sc, batch):
    s = settings_from_config(load_config(overrides=TUNING_SET + ["tuning.steps=5",
                                                                 "tuning.learning_rate=0.1"]))
    tx = make_optimizer(s)
    theta = model.space.to_theta(model.params)
    J0 = float(model.value(theta, batch).J)
    state = tx.init(theta)
    for _ in range(5):
        _, g = model.value_and_grad(theta, batch)
        upd, state = tx.update(g, state, theta)
        theta = jax.tree.map(lambda a, b: a + b, theta, upd)
    J1 = float(model.value(theta, batch).J)
    assert J1 < 0.95 * J0, (J0, J1)


def test_resume_equals_uninterrupted(cfg, tmp_path):
    s = settings_from_config(cfg)
    a = tune(cfg, s, out_dir=str(tmp_path / "a"), progress=False)
    assert a.finished and a.step == 4
    b1 = tune(cfg, s, out_dir=str(tmp_path / "b"), stop_after=3, progress=False)
    assert not b1.finished and b1.step == 3
    assert os.path.exists(tmp_path / "b" / "checkpoint" / "state.npz")
    assert not os.path.exists(tmp_path / "b" / "checkpoint" / "state.npz.tmp")
    with pytest.raises(ValueError, match="already holds a checkpoint"):
        tune(cfg, s, out_dir=str(tmp_path / "b"), progress=False)
    b = tune(cfg, s, out_dir=str(tmp_path / "b"), resume=True, progress=False)
    assert b.finished and b.step == 4
    assert b.theta == a.theta  # exact equality
    assert b.best_theta == a.best_theta and b.best_step == a.best_step
    for ra, rb in zip(a.history, b.history):
        for k in ("loss", "grad_norm", "heldout"):
            assert ra[k] == rb[k] or (math.isnan(ra[k]) and math.isnan(rb[k]))
    # the steps moved the gains, and the best held-out cost is no worse than the start
    assert a.theta != a.space.to_theta(a.params)
    assert a.best_heldout <= a.baseline["J"]
    # a resumed run with different settings is refused
    s2 = settings_from_config(cfg, seed=7)
    with pytest.raises(ValueError, match="settings.seed"):
        tune(cfg, s2, out_dir=str(tmp_path / "b"), resume=True, progress=False)


@pytest.mark.parametrize("names", [("k0", "k4"), ("u1",), ("u2",), ("u1", "u2", "L"), TUNABLE])
def test_parameterisation_roundtrip_and_positivity(p0, names):
    sp = build_space(",".join(names), p0)
    th = sp.to_theta(p0)
    vals = sp.values(th, p0)
    for n in names:
        ref = getattr(p0.gains, n, None) if n.startswith("k") else (
            p0.vehicle.L if n == "L" else getattr(p0.transition, n))
        assert float(vals[n]) == pytest.approx(ref, rel=1e-12)
    # any theta gives admissible values: positive, u1 < u2
    far = {k: np.float64(v + 5.0 * (-1) ** i) for i, (k, v) in enumerate(th.items())}
    new = sp.apply(far, p0)
    check_params(jax.tree.map(lambda a: float(a) if np.ndim(a) == 0 else a, new))


def test_gains_toml_is_accepted_by_load_config(p0, tmp_path):
    vals = {"k2": 7.5, "k4": 0.3, "u1": 0.4, "L": 2.5}
    space = build_space(tuple(vals), p0)
    p = tmp_path / "gains.toml"
    p.write_text(to_toml(sections_of(vals, space, controller_spec("paper").keys, p0)))
    c = load_config(files=[p])
    assert c.params.gains.k2 == 7.5 and c.params.gains.k4 == 0.3
    assert c.params.gains.k1 == p0.gains.k1
    assert c.params.transition.u1 == 0.4 and c.params.vehicle.L == c.scenario.vehicle.L == 2.5


def test_parse_tune_errors(p0):
    assert parse_tune("k4, k0", p0) == (("k0", "gains.k0"), ("k4", "gains.k4"))
    with pytest.raises(ValueError, match="unknown parameter 'k9'"):
        parse_tune("k1,k9", p0)
    with pytest.raises(ValueError, match="listed twice"):
        parse_tune("k1,k1", p0)
    with pytest.raises(ValueError, match="no parameter"):
        parse_tune(" , ", p0)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--steps", "0"], "tuning.steps must be an integer >= 1, got 0"),
        (["--steps", "-3"], "tuning.steps must be an integer >= 1, got -3"),
        (["--batch", "0"], "tuning.batch must be an integer >= 1"),
        (["--set", "tuning.w_x=-1.0"], "tuning.w_x must be >= 0, got -1.0"),
        (["--set", "tuning.lambda=-0.5"], "tuning.lambda must be >= 0"),
        (["--set", "tuning.tau_v_bar=0.0"], "tuning.tau_v_bar must be > 0"),
        (["--tune", "k1,kk"], "tuning.tune: unknown parameter 'kk'"),
        (["--set", "tuning.gradient=\"sideways\""], "tuning.gradient must be one of"),
        (["--set", "tuning.horizon=10.01", "--set", "tuning.dt=0.02"],
         "tuning.horizon = 10.01 must be a whole number of steps"),
        (["--resume"], "--resume: no checkpoint"),
    ],
)
def test_cli_bad_settings_exit_2(argv, message, tmp_path, capsys):
    rc = main(["tune", "--out", str(tmp_path / "o"), "--no-progress"] + argv)
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("auvjax: error: ") and message in err, err


def test_auvjax_does_not_import_tuning():
    code = ("import sys, auvjax, auvjax.cli, auvjax.cli.tune; "
            "auvjax.cli.build_parser(); assert 'tuning' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, env=subprocess_env())
