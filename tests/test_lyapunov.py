"""The paper's own acceptance test: with the exact model in the loop V2 (13) never
increases, u and (fully actuated) beta follow their closed-form exponentials."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import auvjax as aj
from auvjax.controllers.paper import shape_from_increments, sine_shape

N_RANDOM = 24


def _random_batch(seed):
    rng = np.random.default_rng(seed)
    n = N_RANDOM
    ini = aj.State(
        x=rng.uniform(-40, 100, n), y=rng.uniform(-60, 60, n), psi=rng.uniform(-np.pi, np.pi, n),
        u=rng.uniform(0.1, 1.0, n), v=rng.uniform(-0.2, 0.2, n), r=rng.uniform(-0.1, 0.1, n),
        s=np.zeros(n), eta=np.zeros(n),
    )
    g0 = np.array(aj.Gains())
    gains = aj.Gains(*(g0[:, None] * np.exp(rng.uniform(np.log(0.3), np.log(3.0), (7, n)))))
    return ini, gains


def test_v2_never_increases_paper(paper_run):
    m = paper_run.metrics
    assert paper_run.status_name() == "ok"
    assert float(m.max_dV2) <= 1e-9 * float(m.V2_0)
    V2 = np.asarray(paper_run.trajectory.V2)
    assert np.all(np.diff(V2) <= 1e-9 * V2[0])
    assert V2[-1] < 1e-6 * V2[0]


@pytest.mark.parametrize("mode", ["transition", "under", "full"])
def test_v2_never_increases_random(mode):
    """>= 20 random starts (any heading, up to ~100 m off) with random positive gains."""
    ini, gains = _random_batch(seed=1)
    opts = aj.SimOptions(horizon=60.0, save_every=None)
    sc = aj.paper_scenario()
    ctl = aj.PaperController(mode=mode)
    run = jax.jit(jax.vmap(lambda i, g: aj.simulate(
        sc._replace(initial=i), opts, controller=ctl,
        params=aj.PaperParams(gains=g, vehicle=sc.vehicle))))
    sol = run(ini, gains)
    assert np.all(np.asarray(sol.status) == 0)
    rel = np.asarray(sol.metrics.max_dV2 / sol.metrics.V2_0)
    assert rel.max() <= 1e-9, rel.max()
    # and V2 really decreased a lot: the test is not vacuous
    assert np.all(np.asarray(sol.final_output.V2 / sol.metrics.V2_0) < 0.5)


def test_surge_closed_form(paper_run):
    tr = paper_run.trajectory
    t, u = np.asarray(tr.t), np.asarray(tr.u)
    g, ref, u0 = aj.Gains(), aj.Reference(), aj.paper_initial_state().u
    expected = ref.u_d - (ref.u_d - u0) * np.exp(-g.k4 * t)
    np.testing.assert_allclose(u, expected, rtol=0, atol=1e-9)


@pytest.mark.parametrize("beta_d,v0", [(0.0, 0.05), (0.2, 0.0)])
def test_sideslip_closed_form_full_actuation(beta_d, v0):
    sc = aj.paper_scenario()
    sc = sc._replace(initial=sc.initial._replace(v=v0))
    params = aj.PaperController().default_params(sc)
    params = params._replace(reference=params.reference._replace(beta_d=beta_d))
    sol = aj.simulate(sc, aj.SimOptions(horizon=30.0, save_every=10),
                      controller=aj.PaperController(mode="full"), params=params)
    tr = sol.trajectory
    t, beta = np.asarray(tr.t), np.asarray(tr.beta)
    beta0 = np.arctan2(v0, sc.initial.u)
    expected = beta_d + (beta0 - beta_d) * np.exp(-aj.Gains().k5 * t)
    np.testing.assert_allclose(beta, expected, rtol=0, atol=1e-9)
    assert abs(beta[0] - beta[-1]) > 0.04  # the exponential really moved


def test_fully_actuated_stage_has_zero_sideslip(paper_run):
    """With v(0) = 0 and beta_d = 0, beta stays 0 while f = 0 (notes B5)."""
    tr = paper_run.trajectory
    f, beta = np.asarray(tr.f), np.asarray(tr.beta)
    assert np.max(np.abs(beta[f == 0])) < 1e-12


def test_v2_never_increases_spline_transition():
    """The argument needs only 0 <= f <= 1 and smoothness, not the sine: V2 is
    non-increasing with a non-trivial monotone spline transition (a tuned shape) and
    wider thresholds, on the same random starts and gains."""
    ini, gains = _random_batch(seed=2)
    w = jnp.asarray(np.random.default_rng(5).uniform(-1.5, 1.5, 7))
    shape = shape_from_increments(w)
    assert float(jnp.max(jnp.abs(shape - sine_shape(0.4, 1.8, 8)))) > 0.05  # not the sine
    sc = aj.paper_scenario()
    tr = aj.Transition(0.4, 1.8, shape=shape)
    opts = aj.SimOptions(horizon=60.0, save_every=None)
    run = jax.jit(jax.vmap(lambda i, g: aj.simulate(
        sc._replace(initial=i), opts,
        params=aj.PaperParams(gains=g, transition=tr, vehicle=sc.vehicle))))
    sol = run(ini, gains)
    assert np.all(np.asarray(sol.status) == 0)
    rel = np.asarray(sol.metrics.max_dV2 / sol.metrics.V2_0)
    assert rel.max() <= 1e-9, rel.max()
    assert np.all(np.asarray(sol.final_output.V2 / sol.metrics.V2_0) < 0.5)
