"""What every baseline shares: the runs, auvjax's reference trajectory, the check, the timer.

- :func:`initial_states`: the paper's start (Sec. 4.2) with ``x(0)`` drawn from
  ``60 +- 10`` m, one row per run in ``auvjax.State`` order.
- :func:`auvjax_reference`: auvjax's own float64 trajectory of the same runs (the
  default ``auvjax.PaperController()`` on the exact model, RK4, dt 0.01 s), through the
  public API (``auvjax.batch_trajectories``).
- :func:`check_baseline`: a baseline's trajectory against it; raises
  :class:`BaselineMismatch` (which aborts the timing) when the largest distance
  between the positions exceeds the tolerance (1e-9 m over 150 s for the RK4 loops).
- :func:`time_batch`: the median of several timed runs after a warm-up (compile) run.
"""

from __future__ import annotations

import functools
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np  # noqa: E402

import auvjax as aj  # noqa: E402

import baseline_model as bm  # noqa: E402

DT = 0.01
#: Largest position difference [m] allowed between an RK4 baseline and auvjax (float64).
RK4_TOL = 1e-9
#: The same in float32, where round-off (1e-7 relative) differs from step to step
#: between any two implementations and is carried along the 150 s run: a check that it
#: is the same closed loop, not a bit-level one. Both float32 runs are also compared
#: with auvjax's float64 run (recorded).
F32_TOL = 1e-3


class BaselineMismatch(AssertionError):
    """A baseline does not reproduce auvjax's trajectory: its timing would mean nothing."""


def scenario():
    return aj.paper_scenario()


def initial_states(B: int, seed: int = 0) -> np.ndarray:
    """``(B, 8)`` initial states: the paper's, ``x(0) = 60 + U[-10, 10]`` m."""
    q = np.array([float(getattr(scenario().initial, k)) for k in bm.STATE])
    q0 = np.tile(q, (B, 1))
    q0[:, 0] += np.random.default_rng(seed).uniform(-10.0, 10.0, B)
    return q0


def as_state(q0) -> aj.State:
    return aj.State(*(np.asarray(q0[:, i]) for i in range(8)))


@functools.lru_cache(maxsize=4)
def auvjax_reference(k: int, horizon: float, save_every: int,
                     precision: str = "float64") -> np.ndarray:
    """auvjax's trajectory of the first ``k`` runs: ``(k, n_saved, 8)`` float64."""
    q0 = initial_states(k)
    traj, status = aj.batch_trajectories(
        scenario(), aj.SimOptions(horizon=horizon, precision=precision), as_state(q0),
        save_every=save_every)
    if np.any(status != 0):
        raise RuntimeError(f"auvjax reference runs did not finish: status {status}")
    return np.stack([np.asarray(getattr(traj, f), np.float64) for f in bm.STATE], axis=-1)


def position_difference(saved: np.ndarray, ref: np.ndarray) -> float:
    """Largest distance [m] between the positions of two ``(k, n, 8)`` trajectories."""
    if saved.shape != ref.shape:
        raise BaselineMismatch(f"trajectory shape {saved.shape}, auvjax {ref.shape}")
    d = np.hypot(saved[..., 0] - ref[..., 0], saved[..., 1] - ref[..., 1])
    return float(np.max(d)) if np.all(np.isfinite(d)) else float("inf")


def check_baseline(name: str, run, horizon: float = 150.0, k: int = 4, save_every: int = 100,
                   tol: float = RK4_TOL, precision: str = "float64") -> dict:
    """Run ``run(q0 (k, 8), params, dt, n_steps, save_every) -> (k, n_saved, 8)`` and
    compare it with auvjax at the same precision; :class:`BaselineMismatch` beyond
    ``tol`` metres."""
    n_steps = round(horizon / DT)
    ref = auvjax_reference(k, horizon, save_every, precision)
    saved = np.asarray(run(initial_states(k), bm.params(scenario()), DT, n_steps, save_every),
                       np.float64)
    err = position_difference(saved, ref)
    rec = dict(name=name, precision=precision, runs=k, horizon_s=horizon,
               max_position_difference_m=err, tolerance_m=tol, passed=err <= tol)
    if precision != "float64":
        ref64 = auvjax_reference(k, horizon, save_every, "float64")
        rec["vs_auvjax_float64_m"] = position_difference(saved, ref64)
        rec["auvjax_vs_auvjax_float64_m"] = position_difference(ref, ref64)
    if not err <= tol:
        raise BaselineMismatch(f"{name}: position differs from auvjax by {err:.3g} m over "
                               f"{horizon:g} s (tolerance {tol:g} m); not timing it")
    return rec


def median_time(fn, repeats: int) -> tuple[float, list]:
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), ts


def time_batch(name: str, run, B: int, horizon: float, repeats: int, warmup: bool = True) -> dict:
    """Throughput of ``run(q0 (B, 8), params, dt, n_steps)`` [trajectory-steps/s]: the
    median of ``repeats`` runs after one warm-up run (compile, caches) of 10 steps."""
    n_steps = round(horizon / DT)
    q0, p = initial_states(B), bm.params(scenario())
    warm_s = None
    if warmup:
        t0 = time.perf_counter()
        run(q0, p, DT, 10)
        warm_s = time.perf_counter() - t0
    med, ts = median_time(lambda: run(q0, p, DT, n_steps), repeats)
    return dict(name=name, B=B, horizon_s=horizon, n_steps=n_steps, warmup_s=warm_s,
                run_s=med, runs_s=ts, steps_per_s=B * n_steps / med)
