"""Navigation in the loop (auvjax.sensors, auvjax.navigators, auvjax._navloop).

* Every noise zero and a perfect initial estimate: the EKF's run is the perfect-state
  run at the same control rate, to 1e-9 (float64).
* Consistency: over 100 seeds of the typical suite, the average NEES of the six vehicle
  states lies in its two-sided 95 % chi-square band at >= 90 % of the control instants,
  in the world the filter assumes (the nominal vehicle, a constant current drawn from
  its prior, the initial error drawn from its prior, no process noise), under a
  controller whose 20 Hz loop is stable (ILOS-PID; the paper's law is not, see
  ``WORLD``) and inside the first-order filter's envelope (see ``PRIOR``).
* A run is a function of its key: the same key, the same run; vmapped keys, the runs
  of a loop over them.
* The gradient of a cost through sensors, filter and controller (a gain and a filter
  noise level) matches central finite differences.
* Bad input is refused in one line naming the key, before tracing (the API, the
  configuration and the CLI: exit status 2).
* ``compare`` and the tuner's cost run with navigation on (a tiny horizon).

Few programs: one unbatched EKF run of the paper's controller (6 s, 20 Hz control,
saved every control period) shared by the zero-noise and finite-difference checks, its
forward-mode derivative and the perfect-state run; the consistency world's run, vmapped
over 100 seeds and unbatched for the reproducibility check.
"""

import contextlib
import io
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.stats import chi2

import auvjax as aj
import tuning
from auvjax.cli import main

SC = aj.paper_scenario()
OPTS = aj.SimOptions(horizon=6.0, dt=0.01, save_every=5, precision="float64",
                     control_rate=20.0)
EKF = aj.navigators.EKF()
N_SEEDS = 100
#: the filter's model is the truth's: no process noise beyond the bias walks
EXACT = EKF.default_params(SC)._replace(q_xy=0.0, q_psi=0.0, q_uv=0.0, q_r=0.0, q_current=0.0)
STATES = ("x", "y", "psi", "u", "v", "r", "s", "eta")
#: The consistency world: the paper's path from its start, but under way (u = 1 m/s) and
#: steered by ILOS-PID. Why not the paper's run as it is: (i) the paper's closed loop has
#: a mode near -44 1/s once u > 1.3 m/s, beyond the 2 / T_c = 40 1/s a 20 Hz zero-order
#: hold can realise, so its 20 Hz run diverges (stiff_step at 21 s with the true state,
#: no current, no noise; sooner where a following current raises u); (ii) from
#: u = 0.1 m/s a following current of more than 0.1 m/s puts the vehicle astern through
#: the water, where the Munk moment m_uv u_r v_r changes sign: the filter, linearised at
#: the wrong sign, collapses its covariance on a wrong current in a few gyro readings.
WORLD = SC._replace(initial=SC.initial._replace(u=1.0))
ILOS = aj.controllers.ILOSPIDController()
#: The filter's prior in that world: errors small enough for its first-order
#: linearisation of the products psi V_c (the body-frame current) and u r, u_r v_r of
#: the process model (with the default prior and a 0.1 m/s current prior the average
#: NEES reaches 7-8 against the band's 6.7; with 0.3 m/s, hundreds).
PRIOR = EXACT._replace(p0_xy=0.2, p0_psi=0.01, p0_uv=0.01, p0_r=0.002, p0_current=0.05)


def _plant(current):
    """The nominal vehicle in a constant current ``(V_x, V_y)`` [m/s] (the EKF's model)."""
    vx, vy = current
    return aj.RealisticPlant(SC.vehicle, current=aj.Current(
        speed=jnp.hypot(vx, vy), direction=jnp.arctan2(vy, vx)))


def _navigation(key, suite=aj.sensors.TYPICAL, params=EXACT, scale=1.0):
    return aj.navigators.Navigation(EKF, suite, params, key, scale)


def _current(i):
    return PRIOR.p0_current * jax.random.normal(jax.random.key(1000 + i), (2,))


def _run(key, current, suite=aj.sensors.TYPICAL, params=EXACT, scale=1.0, controller=None,
         cparams=None, scenario=SC):
    return aj.simulate(scenario, OPTS, _plant(current), controller, cparams,
                       navigation=_navigation(key, suite, params, scale))


def _world_run(key, current):
    """A run of the consistency world (``WORLD``, ``ILOS``, ``PRIOR``)."""
    return _run(key, current, params=PRIOR, controller=ILOS, scenario=WORLD)


@pytest.fixture(scope="module")
def batch():
    """100 seeds: keys, currents and the vmapped runs (one program)."""
    keys = aj.navigators.run_keys(7, N_SEEDS)
    currents = jnp.stack([_current(i) for i in range(N_SEEDS)])
    sols = jax.jit(jax.vmap(_world_run))(keys, currents)
    return keys, currents, jax.tree.map(np.asarray, sols)


def test_zero_noise_ekf_is_the_perfect_run():
    current = jnp.asarray([0.15, -0.1])
    perfect = aj.simulate(SC, OPTS, _plant(current))
    # a perfect initial estimate is one of the filter's whole state: the vehicle's
    # (initial_scale = 0) and the current's (its prior mean); the biases are 0 already
    known = EKF.default_params(SC)._replace(current0_x=current[0], current0_y=current[1])
    ekf = _run(jax.random.key(3), current, suite=aj.sensors.ideal(), params=known, scale=0.0)
    assert perfect.status_name() == ekf.status_name() == "ok"
    for f in STATES:
        a, b = np.asarray(getattr(perfect.trajectory, f)), np.asarray(getattr(ekf.trajectory, f))
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * max(1.0, np.max(np.abs(a))),
                                   err_msg=f)
    for f in ("tau_u", "tau_v", "tau_r"):
        a, b = np.asarray(getattr(perfect.trajectory, f)), np.asarray(getattr(ekf.trajectory, f))
        np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * np.max(np.abs(a)), err_msg=f)
    # and the filter knew it: its estimate is the truth, its current the plant's
    assert np.max(np.abs(np.asarray(ekf.navigation.error))) < 1e-9
    # a run with noise differs (the check above could not pass by ignoring the estimate),
    # and so does one whose filter does not know the current: between the DVL's samples
    # its prediction of (u, v) drifts, and the controller acts on the drift
    noisy = _run(jax.random.key(3), current, scale=0.0)
    assert abs(float(noisy.final.y - perfect.final.y)) > 1e-4
    unknown = _run(jax.random.key(3), current, suite=aj.sensors.ideal(),
                   params=EKF.default_params(SC), scale=0.0)
    assert np.max(np.abs(np.asarray(unknown.navigation.error)[:, 3])) > 1e-4


def test_nees_in_its_chi_square_band(batch):
    _, _, sols = batch
    assert np.all(sols.status == 0)
    nees = sols.navigation.nees  # (seeds, samples): each sample is a control instant
    t = sols.navigation.t
    assert np.allclose(t, t[:1]) and np.allclose(np.diff(t[0]), 1 / OPTS.control_rate)
    mean = nees.mean(axis=0)
    n = 6 * N_SEEDS
    lo, hi = chi2.ppf(0.025, n) / N_SEEDS, chi2.ppf(0.975, n) / N_SEEDS
    inside = np.mean((mean >= lo) & (mean <= hi))
    assert inside >= 0.9, (inside, lo, hi, mean.min(), mean.max())
    # the band is a real test: a filter that claims half its uncertainty fails it
    assert np.mean((2 * mean >= lo) & (2 * mean <= hi)) < 0.5


def test_a_run_is_a_function_of_its_key(batch):
    keys, currents, sols = batch
    for i in (0, 1):  # the loop's runs are the vmapped ones
        one = _world_run(keys[i], currents[i])
        for f in ("x", "y", "psi", "tau_r"):  # to rounding (vmap reorders the sums)
            b = getattr(sols.trajectory, f)[i]
            np.testing.assert_allclose(np.asarray(getattr(one.trajectory, f)), b, rtol=0,
                                       atol=1e-11 * np.max(np.abs(b)), err_msg=f)
        np.testing.assert_allclose(np.asarray(one.navigation.nees), sols.navigation.nees[i],
                                   rtol=1e-9, atol=1e-12)
    again = _world_run(keys[0], currents[0])
    for a, b in zip(jax.tree.leaves(_world_run(keys[0], currents[0]).navigation),
                    jax.tree.leaves(again.navigation)):
        np.testing.assert_array_equal(a, b)
    # another key, other readings
    assert not np.allclose(sols.navigation.error[0], sols.navigation.error[1])


def test_gradient_through_sensors_filter_and_controller():
    key, current = jax.random.key(5), jnp.asarray([0.1, 0.2])
    ctrl = aj.PaperController()
    base = ctrl.default_params(SC)
    filt = EKF.default_params(SC)

    def cost(theta):
        cp = base._replace(gains=base.gains._replace(k2=theta[0]))
        m = _run(key, current, params=filt._replace(q_uv=theta[1]), controller=ctrl,
                 cparams=cp).metrics
        return m.ise_y_e + m.ise_psi_e + 1e-6 * m.effort_r

    theta = jnp.asarray([base.gains.k2, filt.q_uv])
    g = np.asarray(jax.jacfwd(cost)(theta))
    assert np.all(np.isfinite(g)) and np.all(g != 0)
    for i, h in enumerate((1e-4 * float(theta[0]), 1e-3 * float(theta[1]))):
        e = jnp.zeros(2).at[i].set(h)
        fd = (float(cost(theta + e)) - float(cost(theta - e))) / (2 * h)
        assert g[i] == pytest.approx(fd, rel=2e-4), (i, g[i], fd)


EKF_ON = ["navigation.type=ekf", "sim.control_rate=20"]


@pytest.mark.parametrize("override, key, needle", [
    ("sensors.heading_sigma=-0.1", "sensors.heading_sigma", ">= 0"),
    ("sensors.gyro_bias_walk=-1", "sensors.gyro_bias_walk", ">= 0"),
    ("sensors.dvl_rate=200", "sensors.dvl_rate", "<= the integration rate"),
    ("sensors.fix_rate=3", "sensors.fix_rate", "whole number"),
    ("sensors.dvl_dropout=1.5", "sensors.dvl_dropout", "in [0, 1]"),
    ("sensors.fix_dropout=-0.1", "sensors.fix_dropout", "in [0, 1]"),
    ("sensors.dvl_rate=0", "sensors.dvl_rate", "needs a dvl sensor"),
    ("sensors.fix_delay=0.07", "sensors.fix_delay", "whole number of control periods"),
    ("navigation.p0_xy=0", "navigation.p0_xy", "> 0"),
])
def test_bad_input_names_the_key(override, key, needle):
    with pytest.raises(aj.ConfigError, match=key.replace(".", r"\.")) as e:
        aj.load_config(overrides=EKF_ON + [override])
    assert needle in str(e.value) and "\n" not in str(e.value)


def test_navigation_needs_sampled_control_and_the_api_checks_too():
    with pytest.raises(aj.ConfigError, match=r"sim\.control_rate must be > 0"):
        aj.load_config(overrides=["navigation.type=ekf"])
    with pytest.raises(aj.ConfigError, match=r"sensors\.dvl_sigma"):  # also when perfect
        aj.load_config(overrides=["sensors.dvl_sigma=-1"])
    bad = aj.sensors.TYPICAL.replace(dvl=aj.sensors.TYPICAL.dvl.replace(sigma=-1.0))
    with pytest.raises(ValueError, match=r"sensors\.dvl_sigma must be >= 0"):
        aj.simulate(SC, OPTS, navigation=_navigation(jax.random.key(0), suite=bad))
    lacking = aj.sensors.TYPICAL.replace(heading=None)
    with pytest.raises(ValueError, match=r"sensors\.heading_rate: .*needs a heading"):
        aj.simulate(SC, OPTS, navigation=_navigation(jax.random.key(0), suite=lacking))


@pytest.mark.parametrize("override", [
    "sensors.dvl_sigma=-1",  # a negative noise level
    "sensors.gyro_rate=200",  # above the integration rate 1 / sim.dt
    "sensors.dvl_dropout=2",  # a probability outside [0, 1]
    "sensors.heading_rate=0",  # the EKF needs a heading sensor
])
def test_bad_input_one_line_exit_2(tmp_path, override):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["simulate", "--scenario", "current-sensors", "--set", override,
                   "--no-figures", "--out", str(tmp_path / "o")])
    lines = err.getvalue().strip().splitlines()
    key = override.split("=")[0]
    assert rc == 2 and len(lines) == 1 and key in lines[0], err.getvalue()
    assert not (tmp_path / "o").exists()  # refused before any work


def test_perfect_navigation_is_the_run_without_navigation():
    cfg = aj.load_config(scenario="current-sensors", overrides=["navigation.type=perfect"])
    assert aj.config.navigation_from_config(cfg) is None
    nav = aj.navigators.Navigation(aj.navigators.Perfect(), aj.sensors.TYPICAL, (),
                                   jax.random.key(0))
    opts = aj.SimOptions(horizon=0.5, dt=0.01, save_every=None, precision="float64",
                         control_rate=20.0)
    a, b = aj.simulate(SC, opts), aj.simulate(SC, opts, navigation=nav)
    assert b.navigation is None
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)):
        np.testing.assert_array_equal(x, y)


def test_compare_runs_every_controller_on_the_estimate(tmp_path):
    """``compare`` with navigation on: each controller's row is its EKF run (the same
    noise key), which is not the perfect-state run."""
    over = ["sim.horizon=0.2", "sim.save_every=4"]
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["compare", "--scenario", "current-sensors", "--controllers", "paper,ilos-pid",
                   "--no-figures", "--no-progress", "--out", str(tmp_path)]
                  + [a for o in over for a in ("--set", o)])
    assert rc == 0, err.getvalue()
    rows = json.loads((tmp_path / "compare.json").read_text())
    cfg = aj.load_config(scenario="current-sensors", overrides=over)
    plant, nav = aj.plant_from_config(cfg), aj.config.navigation_from_config(cfg)
    ctl = aj.config.build_controller(cfg.sections, cfg.scenario, "ilos-pid")
    runs = [aj.simulate(cfg.scenario, cfg.sim, plant, ctl.controller, ctl.params, navigation=n)
            for n in (nav, None)]
    ise = [float(r.metrics.ise_y_e) for r in runs]
    assert rows["ilos-pid"]["ise_y_e"] == pytest.approx(ise[0], rel=1e-9)
    assert abs(ise[0] - ise[1]) > 1e-6 * ise[1]
    assert rows["paper"]["ise_y_e"] != rows["ilos-pid"]["ise_y_e"]


def test_tuning_through_the_filter():
    """The tuner's cost with navigation on: every run reads its own noise key from the
    batch (fresh with each minibatch), and the gradient through sensors, filter and
    controller is finite (tests/test_tuning.py checks the gradients by differences)."""
    cfg = aj.load_config(scenario="current-sensors")
    plant, nav = aj.plant_from_config(cfg), aj.config.navigation_from_config(cfg)
    ctl = aj.config.build_controller(cfg.sections, cfg.scenario, "paper")
    mc = aj.MonteCarlo.from_section(cfg["montecarlo"]).replace(u0_min=0.5)
    space = tuning.build_space(("k2",), ctl.params, ctl.controller, scenario=cfg.scenario, mc=mc)
    opts = aj.SimOptions(horizon=0.3, dt=0.01, save_every=None, precision="float64",
                         control_rate=20.0)
    model = tuning.CostModel(cfg.scenario, space, opts, tuning.CostWeights(), plant=plant,
                             controller=ctl.controller, params=ctl.params, navigation=nav,
                             devices=jax.devices()[:1])
    batch = tuning.sample_batch(jax.random.key(0), 2, cfg.scenario, mc, plant, navigation=True)
    again = tuning.sample_batch(jax.random.key(1), 2, cfg.scenario, mc, plant, navigation=True)
    assert not np.array_equal(np.asarray(batch.keys), np.asarray(again.keys))
    theta = space.to_theta(ctl.params)
    aux, g, terms = model.value_grad_terms(theta, batch)
    gk = np.asarray(jax.tree.leaves(g)[0])
    assert np.all(terms.ok) and np.all(np.isfinite(gk)) and np.any(gk != 0)
    # the same starts with the runs' keys swapped: the same program, other noise
    swapped = model.value_grad_terms(theta, batch._replace(keys=batch.keys[::-1]))[2]
    assert not np.allclose(np.asarray(swapped.ise_y_e), np.asarray(terms.ise_y_e),
                           rtol=1e-9, atol=0)
