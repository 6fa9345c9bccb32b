"""The benchmark baselines do auvjax's closed loop, so that their timings compare like
with like: the scalar model of ``benchmarks/baseline_model.py`` against
``auvjax.closed_loop_rhs`` at random states, and the vectorised NumPy loop (and, where
installed, the Numba and ``solve_ivp`` ones) against auvjax's trajectory over a short
horizon, through the same check that guards the timings of ``run_all.py``."""

import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import auvjax as aj

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import baseline_check as bc  # noqa: E402
import baseline_model as bm  # noqa: E402
import numpy_baseline as npb  # noqa: E402

H = 5.0  # s: short horizon of the trajectory checks (run_all --quick uses the same)


def _numpy_run(q0, p, dt, n, se):
    return npb.simulate_batch(q0, p, dt, n, se)[1]


@pytest.fixture(scope="module")
def states():
    """Random states around the path, with the corner cases of the laws: psi_e = psi_los
    (the series branch of sinc), u outside [u1, u2] (sat() clipped in (29)), r = 0."""
    rng = np.random.default_rng(1)
    n = 24
    q = np.stack([rng.uniform(-20, 80, n), rng.uniform(-30, 40, n), rng.uniform(-3, 3, n),
                  rng.uniform(0.2, 2.0, n), rng.uniform(-0.3, 0.3, n),
                  rng.uniform(-0.3, 0.3, n), np.zeros(n), rng.uniform(0, 60, n)], axis=1)
    q[0, 5] = 0.0
    q[1, 3], q[2, 3] = 0.3, 1.9
    # a state on the path at eta with the vehicle along it: psi_e = psi_los = 0
    sc = aj.paper_scenario()
    pp = aj.path_point(sc.path, jnp.float64(q[3, 7]))
    q[3, :3] = float(pp.x), float(pp.y), float(pp.psi_F)
    q[3, 4] = 0.0
    return q


def test_scalar_model_equals_auvjax_rhs(states):
    sc = aj.paper_scenario()
    p = bm.params(sc)
    f = jax.jit(jax.vmap(lambda q: aj.closed_loop_rhs(
        0.0, (q, (), ()), sc, aj.NominalPlant(sc.vehicle), aj.PaperController())[0][0]))
    ref = np.stack(f(aj.State(*(jnp.asarray(states[:, i]) for i in range(8)))), axis=1)
    mine = np.array([bm.closed_loop(*row, p)[0] for row in states])
    np.testing.assert_allclose(mine, ref, rtol=1e-12, atol=1e-12)


def test_vectorised_numpy_equals_scalar_model(states):
    p = bm.params(aj.paper_scenario())
    loop = npb.Loop(p, states.shape[0])
    out = np.empty((8, states.shape[0]))
    loop.rhs(np.ascontiguousarray(states.T), out)
    scalar = np.array([bm.closed_loop(*row, p)[0] for row in states]).T
    np.testing.assert_allclose(out, scalar, rtol=1e-12, atol=1e-12)


def test_numpy_baseline_follows_auvjax_trajectory():
    rec = bc.check_baseline("numpy", _numpy_run, horizon=H)
    assert rec["passed"] and rec["max_position_difference_m"] <= bc.RK4_TOL


def test_float32_loops_follow_auvjax_float32():
    """The float32 NumPy (and Numba) loops against auvjax float32: the same closed loop,
    up to float32 round-off, and as far from auvjax float64 as auvjax float32 is."""
    loops = {"numpy": npb.simulate_batch}
    try:
        import numba_baseline as nbb

        loops["numba"] = nbb.simulate_batch
    except ImportError:
        pass
    for name, sim in loops.items():
        rec = bc.check_baseline(
            f"{name} float32", lambda q0, p, dt, n, se: sim(q0, p, dt, n, se, dtype="float32")[1],
            horizon=H, tol=bc.F32_TOL, precision="float32")
        assert rec["max_position_difference_m"] <= bc.F32_TOL
        assert rec["vs_auvjax_float64_m"] <= 2 * rec["auvjax_vs_auvjax_float64_m"] + 1e-4


def test_check_refuses_a_baseline_that_differs():
    """A 0.1 % change of one gain moves the trajectory far beyond the tolerance, so the
    check (which guards every timing) has teeth."""
    def wrong(q0, p, dt, n, se):
        p = p.copy()
        p[bm.PARAM_NAMES.index("k2")] *= 1.001
        return _numpy_run(q0, p, dt, n, se)

    with pytest.raises(bc.BaselineMismatch, match="differs from auvjax"):
        bc.check_baseline("numpy (k2 + 0.1 %)", wrong, horizon=H)


def test_numba_baseline_follows_auvjax_trajectory():
    pytest.importorskip("numba")
    import numba_baseline as nbb

    rec = bc.check_baseline(
        "numba", lambda q0, p, dt, n, se: nbb.simulate_batch(q0, p, dt, n, se)[1], horizon=H)
    assert rec["max_position_difference_m"] <= bc.RK4_TOL


def test_solve_ivp_baseline_close_to_auvjax():
    """RK45 at rtol 1e-6 against RK4 at dt 0.01 s: close, not equal; both within a
    DOP853 reference's 1e-5 m over the short horizon."""
    pytest.importorskip("scipy")
    import scipy_baseline as spb

    rec = spb.measure(horizon=H, repeats=1, k=1)["runs"][0]
    assert rec["final_position_vs_dop853_m"] < 1e-5
    assert rec["auvjax_final_position_vs_dop853_m"] < 1e-5
    assert rec["final_position_vs_auvjax_m"] < 2e-5
