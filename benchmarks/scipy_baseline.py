"""The paper's closed loop through ``scipy.integrate.solve_ivp``, one trajectory at a time.

The right-hand side is :func:`baseline_model.closed_loop` on plain Python floats (the
``math`` module; no NumPy inside), wrapped to take and return the 8-vector that
``solve_ivp`` passes: what a SciPy user would write. RK45, ``rtol = 1e-6`` (the
issue's setting) and ``atol = ATOL``; the paper's 150 s run. Its final position is
compared with auvjax's RK4 trajectory (dt 0.01 s, float64) and with a DOP853 run at
``rtol = atol = 1e-11`` of the same right-hand side, so that the accuracy of both is
on record next to the speed.

Requires the ``bench`` extra (``pip install '.[bench]'``: numba, scipy).

    python benchmarks/scipy_baseline.py [--horizon 150] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import baseline_model as bm  # noqa: E402

RTOL = 1e-6
#: Absolute tolerance (the issue fixes only rtol): 1e-6 in every state component.
ATOL = 1e-6


def make_rhs(p):
    """``f(t, z) -> list`` for ``solve_ivp``: the plain-float closed loop."""
    f = bm.closed_loop

    def rhs(t, z):
        return f(z[0], z[1], z[2], z[3], z[4], z[5], z[6], z[7], p)[0]

    return rhs


def run(q0, p, horizon, rtol=RTOL, atol=ATOL, method="RK45", t_eval=None):
    """One ``solve_ivp`` run; returns ``(solution, wall seconds)``."""
    rhs = make_rhs([float(c) for c in p])  # a list: faster indexing than an ndarray
    t0 = time.perf_counter()
    sol = solve_ivp(rhs, (0.0, horizon), [float(c) for c in q0], method=method, rtol=rtol,
                    atol=atol, t_eval=t_eval)
    wall = time.perf_counter() - t0
    if sol.status != 0:
        raise RuntimeError(f"solve_ivp failed: {sol.message}")
    return sol, wall


def measure(horizon: float = 150.0, repeats: int = 3, k: int = 1) -> dict:
    """Time ``repeats`` runs of the first ``k`` benchmark starts and check their
    accuracy against auvjax and against DOP853 at 1e-11."""
    import baseline_check as bc

    p = bm.params(bc.scenario())
    q0s = bc.initial_states(max(k, 1))
    n_steps = round(horizon / bc.DT)
    ref = bc.auvjax_reference(max(k, 1), horizon, n_steps)  # (k, 2, 8): start and end
    runs = []
    for i in range(k):
        times = []
        for _ in range(repeats):
            sol, wall = run(q0s[i], p, horizon)
            times.append(wall)
        fine, _ = run(q0s[i], p, horizon, rtol=1e-11, atol=1e-11, method="DOP853")
        end, end_fine, end_jax = sol.y[:, -1], fine.y[:, -1], ref[i, -1]
        dist = lambda a, b: float(np.hypot(a[0] - b[0], a[1] - b[1]))
        runs.append(dict(run=i, wall_s=statistics.median(times), runs_s=times,
                         nfev=int(sol.nfev), steps=int(sol.t.size - 1),
                         us_per_rhs=1e6 * statistics.median(times) / sol.nfev,
                         final_position_vs_auvjax_m=dist(end, end_jax),
                         final_position_vs_dop853_m=dist(end, end_fine),
                         auvjax_final_position_vs_dop853_m=dist(end_jax, end_fine)))
    return dict(method="RK45", rtol=RTOL, atol=ATOL, horizon_s=horizon, repeats=repeats,
                runs=runs, wall_s=statistics.median(r["wall_s"] for r in runs))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=150.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--runs", type=int, default=1)
    a = ap.parse_args()
    for r in measure(a.horizon, a.repeats, a.runs)["runs"]:
        print(r)


if __name__ == "__main__":
    main()
