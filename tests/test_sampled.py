"""Sampled-data control (``sim.control_rate``, :mod:`auvjax._hold`).

* The default (``control_rate = 0``) is the continuous loop, unchanged: the numbers of
  a run are those of the code before sampled-data control existed.
* The zero-order hold converges to the continuous loop at first order in the control
  period ``T_c`` (the slope of log error against log ``T_c``, fitted over 3-4 rates).
* Between control instants the forces are constant and the controller's states (the
  virtual target's ``s`` and its own) are affine in time; at the instants they jump.
* A negative, non-finite or too high rate, or a period that is not a whole number of
  ``sim.dt``, is refused in one line naming ``sim.control_rate`` (exit 2 on the CLI).

Few shapes: the paper's controller on a 2 s horizon without saving, ``ilos-pid``
(which has a state of its own) on 10 s saved at every step; each rate of one ``dt``
shares the sampled program (the steps per period are traced).
"""

import contextlib
import io

import jax
import numpy as np
import pytest

import auvjax as aj
from auvjax.cli import main
from tuning import settings_from_config

SC = aj.paper_scenario()
DT = 0.01
PAPER = dict(horizon=2.0, dt=DT, save_every=None, precision="float64")
ILOS = dict(horizon=10.0, dt=DT, save_every=1, precision="float64")
STATE = ("x", "y", "psi", "u", "v", "r", "s")

#: The paper run of ``PAPER`` (continuous) computed by the code before sampled-data
#: control was added, under this suite's trigonometry (``AUVJAX_TRIG=poly32``,
#: conftest.py): bit-identical there; the tolerance leaves room for another platform.
BEFORE_FINAL = {"x": 59.64202158107671, "y": -19.574945095074803, "psi": 2.30621780710688,
                "u": 0.4444115691518319, "v": 5.276809003812337e-19,
                "r": 0.09619028849741172, "s": 6.764450444793287, "eta": 7.784647025147554}
BEFORE_METRICS = {"ise_y_e": 5048.779148112466, "effort_u": 8689.518046375902,
                  "effort_r": 4603.774280726182, "max_dtau_v": 81.92724228364808}


def _slope(periods, errors):
    """Least-squares slope of log(error) against log(period): the convergence order."""
    return float(np.polyfit(np.log(periods), np.log(errors), 1)[0])


def _state_error(a, b):
    return max(abs(float(getattr(a.final, f) - getattr(b.final, f))) for f in STATE)


@pytest.fixture(scope="module")
def paper_continuous():
    return aj.simulate(SC, aj.SimOptions(**PAPER))


def test_default_is_the_continuous_loop_unchanged(paper_continuous):
    sol = paper_continuous
    assert aj.SimOptions().control_rate == 0.0
    explicit = aj.simulate(SC, aj.SimOptions(**PAPER, control_rate=0.0))
    for a, b in zip(jax.tree.leaves(sol), jax.tree.leaves(explicit)):
        np.testing.assert_array_equal(a, b)
    for k, v in BEFORE_FINAL.items():
        assert float(getattr(sol.final, k)) == pytest.approx(v, rel=1e-12, abs=1e-15), k
    for k, v in BEFORE_METRICS.items():
        assert float(getattr(sol.metrics, k)) == pytest.approx(v, rel=1e-12), k


def test_paper_law_converges_at_first_order(paper_continuous):
    rates = (25.0, 50.0, 100.0)  # 4, 2, 1 steps per period
    errs = [_state_error(aj.simulate(SC, aj.SimOptions(**PAPER, control_rate=f)),
                         paper_continuous) for f in rates]
    assert _slope([1 / f for f in rates], errs) == pytest.approx(1.0, rel=0.1), errs


@pytest.fixture(scope="module")
def ilos_runs():
    ctl = aj.ILOSPIDController()
    ref = aj.simulate(SC, aj.SimOptions(**ILOS), controller=ctl)
    runs = {f: aj.simulate(SC, aj.SimOptions(**ILOS, control_rate=f), controller=ctl)
            for f in (12.5, 25.0, 50.0, 100.0)}  # 8, 4, 2, 1 steps per period
    return ref, runs


def test_ilos_converges_at_first_order(ilos_runs):
    ref, runs = ilos_runs
    assert ref.status_name() == "ok" and all(r.status_name() == "ok" for r in runs.values())
    periods = [1 / f for f in runs]
    final = [_state_error(r, ref) for r in runs.values()]
    y_e = [float(np.max(np.abs(r.trajectory.y_e - ref.trajectory.y_e))) for r in runs.values()]
    assert _slope(periods, final) == pytest.approx(1.0, rel=0.1), final
    assert _slope(periods, y_e) == pytest.approx(1.0, rel=0.1), y_e


def test_outputs_held_and_states_affine_between_instants(ilos_runs):
    _, runs = ilos_runs
    m = 8  # steps per period at 12.5 Hz
    tr = runs[12.5].trajectory  # sample i at t = i dt, the start of step i
    i = np.arange(len(tr.t))
    held = np.minimum(m * (i // m) + 1, len(i) - 1)  # a step that holds its period's value
    for tau in (tr.tau_u, tr.tau_v, tr.tau_r, tr.tau_r_act):
        tau = np.asarray(tau)
        # the loop's held values, exactly; at an instant the sample is the law evaluated
        # again after the loop (another program: to round-off)
        np.testing.assert_array_equal(tau[i % m != 0], tau[held][i % m != 0])
        np.testing.assert_allclose(tau, tau[held], rtol=1e-12, atol=1e-12 * np.max(np.abs(tau)))
    for tau in (tr.tau_u, tr.tau_r):  # (ilos-pid commands no sway force)
        assert np.count_nonzero(np.diff(tau)) > 0.9 * (len(tau) // m)  # jumps at instants
    # the virtual target and the controller's own state advance with the held
    # derivative: zero second differences inside a period, not across an instant
    states = [np.asarray(tr.s)] + [np.asarray(x) for x in jax.tree.leaves(tr.signals.state)]
    inside = (i[1:-1] % m) != 0
    for x in states:
        d2 = np.abs(x[2:] - 2 * x[1:-1] + x[:-2])
        scale = np.max(np.abs(x)) + 1.0
        assert np.max(d2[inside]) < 1e-12 * scale
        assert np.max(d2[~inside]) > 1e-9 * scale


@pytest.mark.parametrize("value, needle", [
    (-5.0, ">= 0"), (200.0, "<= the integration rate"), (30.0, "whole number of steps"),
    ("inf", "finite"), ('"fast"', "expected a number")])
def test_bad_rate_refused(value, needle):
    with pytest.raises(aj.ConfigError, match="sim.control_rate") as e:
        aj.load_config(overrides=[f"sim.control_rate={value}"])
    assert needle in str(e.value) and "\n" not in str(e.value)
    if not isinstance(value, str):  # the Python API refuses it before tracing too
        with pytest.raises(ValueError, match=needle):
            aj.simulate(SC, aj.SimOptions(**PAPER, control_rate=value))


def test_bad_rate_one_line_exit_2(tmp_path):
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(["simulate", "--set", "sim.control_rate=-1", "--set", "sim.horizon=1.0",
                   "--no-figures", "--out", str(tmp_path / "o")])
    lines = err.getvalue().strip().splitlines()
    assert rc == 2 and len(lines) == 1 and "sim.control_rate" in lines[0], err.getvalue()


def test_tuning_names_both_keys():
    # the tuner's runs take tuning.dt with sim.control_rate: 20 Hz is 2.5 steps of 0.02 s
    cfg = aj.load_config(overrides=["sim.control_rate=20"])
    with pytest.raises(aj.ConfigError, match=r"sim\.control_rate = 20.0 Hz.*tuning\.dt"):
        settings_from_config(cfg)
