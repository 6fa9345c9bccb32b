"""Batch runs of the closed loop: ``jax.vmap`` of :func:`auvjax.simulate` inside ``jit``,
sharded over devices (:mod:`auvjax.batch.devices`) and chunked.

The batch keeps only the running :class:`auvjax.Metrics` (``save_every=None``). A
batch larger than a chunk is run chunk by chunk through one compiled executable (the
last chunk is padded), so memory stays flat in ``n``.

Model error: each run may have its own plant :class:`auvjax.VehicleParams` (Table 1
entries perturbed), simulated as ``NominalPlant(perturbed)`` while the controller keeps
the scenario's nominal vehicle. A :class:`auvjax.RealisticPlant` template (``[plant]``:
current, thrust limits, lag, lateral thruster, failure, model error ``error_*``) may be
given too: every run then gets its effects, with the run's vehicle and the ``error_*``
applied on top (:func:`auvjax.batch.plant_of_run`).

Status of a run: :data:`auvjax.MC_STATUS` (the table is in :mod:`auvjax._status`).
"""

from __future__ import annotations

import dataclasses
import time
from functools import lru_cache
from typing import Any, NamedTuple, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec as P
from tqdm.auto import tqdm

from .._checks import check_scenario
from .._signals import check_interrupt
from .._guidance import FrenetErrors
from .._navloop import check_navigation
from .._options import SimOptions, cast, check_options, control_steps, run_dtype
from .._scenario import Scenario
from .._simulate import Metrics, check_controller, simulate
from .._state import State
from .._status import DIVERGED, MC_STATUS, NOT_CONVERGED, REASONS
from .._vehicle import VehicleParams
from ..plants.realistic import RealisticPlant
from .devices import auto_chunk, batch_jit, fetch_batch, put_batch, resolve_devices, shard_runs
from .plants import PlantDraw, plant_context, plant_of_run

__all__ = ["BatchResult", "RunOutcome", "Trajectories", "run_batch", "batch_trajectories"]


class BatchResult(NamedTuple):
    """Per-run results of :func:`run_batch` (NumPy arrays, leading axis: run).

    Attributes:
        metrics: ``{name: (n,) array}``: every field of :class:`auvjax.Metrics` (ISE/IAE
            of ``x_e, y_e, psi_e`` [m^2 s, m s, rad^2 s, rad s], efforts ``int tau^2 dt``
            [N^2 s, N^2 m^2 s], peaks of ``|beta|, |tau_u|, |tau_v|, |tau_r|``, ``max_dV2``,
            ``V2_0``, ``max_dtau_v`` [N/s], ``t_settle`` [s]), ``effort`` (the sum of the
            three efforts), the final errors ``final_x_e, final_y_e`` [m],
            ``final_psi_e`` [rad] and ``t_end`` [s]. A diverged run's values stop at its
            last valid step (finite, but not comparable: :func:`auvjax.summarize_batch`
            skips them).
        status: ``(n,)`` int codes into :data:`MC_STATUS`.
        final: the last valid :class:`auvjax.State` of each run.
        info: ``dict`` with ``n_steps, dt, horizon, precision, plant, devices,
            device_kind, chunk, n_chunks, compile_s, run_s, runs_here`` (the runs this call
            computed in ``run_s``: fewer than ``n`` on a resumed batch), ``converge_tol,
            max_error, mode, controller``.
    """

    metrics: dict
    status: np.ndarray
    final: State
    info: dict

    @property
    def n(self) -> int:
        """Number of runs in the batch."""
        return int(self.status.shape[0])

    @property
    def status_names(self) -> np.ndarray:
        """Name of each run's status (:data:`MC_STATUS`)."""
        return np.asarray(MC_STATUS, dtype=object)[self.status]

    @property
    def diverged(self) -> np.ndarray:
        """``(n,)`` bool: the run stopped before the horizon (a core status other than ok)."""
        return np.isin(self.status, DIVERGED)

    @property
    def reasons(self) -> list:
        """One line per run: why it diverged or did not converge ("" if converged)."""
        out = []
        tol = self.info["converge_tol"]
        for code, t, xe, ye in zip(self.status, self.metrics["t_end"],
                                   self.metrics["final_x_e"], self.metrics["final_y_e"]):
            name = MC_STATUS[code]
            if name == "converged":
                out.append("")
            elif name == "not_converged":
                out.append(f"not_converged: final |x_e| = {abs(xe):.3g} m, |y_e| = "
                           f"{abs(ye):.3g} m (converge_tol = {tol:g} m)")
            else:
                out.append(f"{name}: {REASONS[name]} at t = {t:.4g} s")
        return out


_ZERO_STATE = State(**{k: 0.0 for k in State._fields})


class RunOutcome(NamedTuple):
    """What one run of a batch returns (leading axis: run, once batched)."""

    status: Any
    t_end: Any
    metrics: Metrics
    final_errors: FrenetErrors
    final: State


class Trajectories(NamedTuple):
    """Saved trajectories of some runs of a batch (:func:`batch_trajectories`)."""

    trajectory: Any
    status: np.ndarray


class _Plan(NamedTuple):
    """The checked inputs of a batch (:func:`_plan`)."""

    n: int
    n_steps: int
    opts: SimOptions
    dtype: Any
    controller: Any
    params: Any
    plant_ctx: Any
    devices: tuple
    chunk: int
    n_chunks: int

    def size(self, i: int) -> int:
        """The number of real (not padded) runs of chunk ``i``."""
        return min((i + 1) * self.chunk, self.n) - i * self.chunk


def _plant_kind(plant) -> str:
    """``exact`` (each run's nominal model), ``realistic`` or the plant's class name."""
    if plant is None:
        return "exact"
    return "realistic" if isinstance(plant, RealisticPlant) else type(plant).__name__


class _PerRun(NamedTuple):
    """Which per-run inputs a batch has besides the starts (static: one program each)."""

    vehicle: bool
    draw: bool
    keys: bool = False

    def unpack(self, runs):
        """``(initial, vehicle or None, draw or None, key data or None)`` of the per-run
        arguments."""
        it = iter(runs)
        ini = next(it)
        return (ini, next(it) if self.vehicle else None, next(it) if self.draw else None,
                next(it) if self.keys else None)


def _navigation_of_run(nav, key_data):
    """The batch's navigation template with the run's key (``None``: no navigation)."""
    return None if nav is None else nav.replace(key=jax.random.wrap_key_data(key_data))


def _one_run(sc, params, pc, nav, opts, controller, ini, veh, draw, key) -> RunOutcome:
    sol = simulate(sc._replace(initial=ini), opts, plant_of_run(*pc, veh, draw), controller,
                   params, navigation=_navigation_of_run(nav, key))
    return RunOutcome(sol.status, sol.t_end, sol.metrics, sol.final_errors, sol.final)


@lru_cache(maxsize=16)
def _batch_program(opts: SimOptions, controller, devices: tuple, per_run: _PerRun):
    """``fn(sc, params, plant_ctx, navigation, initial[, vehicle][, draw][, keys])``;
    ``plant_ctx = (template, errors)``, replicated (``(None, None)``: exact model);
    ``navigation``: the template without its key, or ``None``."""
    k = 1 + per_run.vehicle + per_run.draw + per_run.keys
    body = jax.vmap(lambda sc, pa, pc, nav, *runs: _one_run(sc, pa, pc, nav, opts, controller,
                                                            *per_run.unpack(runs)),
                    in_axes=(None, None, None, None) + (0,) * k)
    sharded = shard_runs(body, devices, (P(), P(), P(), P()) + (P("batch"),) * k)
    return sharded._replace(fn=batch_jit(sharded.fn))


def _batch_size(initial, plant_vehicle, plant_draw=None) -> int:
    """``n`` of a batch's per-run inputs (``ValueError`` for mismatched shapes)."""
    leaves = jax.tree_util.tree_leaves(initial)
    if not leaves or any(np.ndim(x) != 1 for x in leaves):
        raise ValueError("initial must be a State whose leaves all have shape (n,)")
    n = int(np.shape(leaves[0])[0])
    if n < 1 or any(np.shape(x)[0] != n for x in leaves):
        raise ValueError(f"initial: every leaf must have the same length n >= 1, got "
                         f"{[np.shape(x) for x in leaves]}")
    if plant_vehicle is not None:
        vl = jax.tree_util.tree_leaves(plant_vehicle)
        if any(np.shape(x) != (n,) for x in vl):
            raise ValueError(f"plant_vehicle: every leaf must have shape ({n},), got "
                             f"{sorted({np.shape(x) for x in vl})}")
    if plant_draw is not None:
        shapes = {f: np.shape(v) for f, v in plant_draw._asdict().items()}
        want = {f: (n, 3) if f == "tau_max" else (n,) for f in shapes}
        bad = [f for f in shapes if shapes[f] != want[f]]
        if bad:
            raise ValueError(f"plant_draw.{bad[0]}: expected shape {want[bad[0]]}, got "
                             f"{shapes[bad[0]]}")
    return n


def _plan(scenario, options, initial, plant_vehicle, plant, plant_errors, chunk, devices,
          converge_tol, controller, params, plant_draw=None, navigation=None,
          nav_keys=None) -> _Plan:
    """Check every input of :func:`run_batch` before tracing; choose the chunks."""
    opts = dataclasses.replace(options, save_every=None)
    n_steps = check_options(opts)
    n = _batch_size(initial, plant_vehicle, plant_draw)
    _check_nav_keys(navigation, nav_keys, opts, n)
    if not converge_tol > 0:
        raise ValueError(f"montecarlo.converge_tol must be > 0, got {converge_tol!r}")
    batch_sc = scenario._replace(initial=initial)
    check_scenario(batch_sc)
    dtype = run_dtype(opts.precision)
    plant_ctx = plant_context(plant, plant_errors, plant_vehicle is not None, opts.dt, dtype,
                              per_run_draws=plant_draw is not None)
    controller = check_controller(controller)
    if params is None:
        params = controller.default_params(scenario)
    controller.check(batch_sc, params, opts)
    devs = tuple(resolve_devices(devices))
    if chunk is None:
        chunk = auto_chunk(n, len(devs))
    else:
        if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
            raise ValueError(f"montecarlo.chunk must be an integer >= 1, got {chunk!r}")
        chunk = -(-min(int(chunk), n) // len(devs)) * len(devs)
    return _Plan(n=n, n_steps=n_steps, opts=opts, dtype=dtype, controller=controller,
                 params=params, plant_ctx=plant_ctx, devices=devs, chunk=chunk,
                 n_chunks=-(-n // chunk))


def _check_nav_keys(navigation, nav_keys, opts, n) -> None:
    """``ValueError`` for a navigation without per-run keys (or keys without one), or
    keys of another length; the navigation's own checks (naming the key)."""
    check_navigation(navigation, opts, control_steps(opts))
    if (navigation is None) != (nav_keys is None):
        raise ValueError("navigation and nav_keys go together: the per-run keys of the "
                         "sensor noise (e.g. jax.random.split(key, n))")
    if nav_keys is not None and np.shape(jax.random.key_data(nav_keys))[0] != n:
        raise ValueError(f"nav_keys: expected {n} keys, one per run, got "
                         f"{np.shape(jax.random.key_data(nav_keys))[0]}")


def _run_chunks(compiled, shared, chunk_args, todo, plan: _Plan, outs: dict, store, bar):
    """Run the chunks ``todo`` through ``compiled``, each dispatched before the previous
    one is fetched; save each to ``store`` as it arrives. Fills ``outs``; returns the
    wall time [s]."""
    t0 = time.perf_counter()
    pending = compiled(*shared, *chunk_args(todo[0])) if todo else None
    for j, i in enumerate(todo):
        check_interrupt()  # a Ctrl-C lost in a callback during the compile or a chunk
        nxt = (compiled(*shared, *chunk_args(todo[j + 1])) if j + 1 < len(todo)
               else None)  # async
        done = fetch_batch(pending)
        outs[i] = jax.tree.map(lambda a: np.asarray(a)[: plan.size(i)], done)
        if store is not None:
            store.save(i, outs[i])
        if bar is not None:
            bar.update(plan.size(i))
        pending = nxt
    return time.perf_counter() - t0


def _assemble(outs: dict, plan: _Plan, converge_tol, timing: dict, plant) -> BatchResult:
    """The :class:`BatchResult` of the chunks' outcomes: per-run metrics, the status
    with ``not_converged`` for runs that reached the horizon far from the path."""
    cat = jax.tree.map(lambda *a: np.concatenate(a), *(outs[i] for i in range(plan.n_chunks)))
    m, fe = cat.metrics, cat.final_errors
    metrics = dict(m._asdict())
    metrics["effort"] = m.effort_u + m.effort_v + m.effort_r
    metrics.update(final_x_e=fe.x_e, final_y_e=fe.y_e, final_psi_e=fe.psi_e, t_end=cat.t_end)
    status = cat.status.astype(np.int32)
    far = ((np.abs(fe.x_e) >= converge_tol) | (np.abs(fe.y_e) >= converge_tol)
           | ~np.isfinite(fe.x_e + fe.y_e))
    status = np.where((status == 0) & far, NOT_CONVERGED, status).astype(np.int32)
    opts = plan.opts
    info = dict(n_steps=plan.n_steps, dt=opts.dt, horizon=opts.horizon,
                precision=str(plan.dtype), plant=_plant_kind(plant), devices=len(plan.devices),
                device_kind=str(plan.devices[0].platform), chunk=plan.chunk,
                n_chunks=plan.n_chunks, compile_s=timing["compile_s"], run_s=timing["run_s"],
                runs_here=timing["runs_here"],
                converge_tol=float(converge_tol), max_error=opts.max_error,
                mode=getattr(plan.controller, "mode", None), controller=repr(plan.controller))
    return BatchResult(metrics, status, cat.final, info)


def run_batch(scenario: Scenario, options: SimOptions, initial: State,
              plant_vehicle: Optional[VehicleParams] = None, *, plant=None,
              plant_errors: Optional[dict] = None, chunk: Optional[int] = None,
              devices=None, progress: bool = False, converge_tol: float = 0.1,
              controller=None, params=None, store=None,
              plant_draw: Optional[PlantDraw] = None, navigation=None,
              nav_keys=None, on_compiled=None) -> BatchResult:
    """Run the closed loop for every initial state (and plant) of a batch.

    ``jax.vmap`` of :func:`auvjax.simulate` with ``save_every=None`` inside ``jit``,
    sharded over ``devices`` along the batch axis, chunk by chunk through one compiled
    executable. Every run has the same controller and parameters (its model of the
    vehicle included). Run ``i``'s plant is ``NominalPlant(plant_vehicle[i])``
    (default: the scenario's vehicle); with a ``plant`` template it is
    ``plant_of_run(plant, plant_errors, plant_vehicle[i])``, or ``plant`` itself for
    every run when ``plant_vehicle`` is None.

    Args:
        scenario: the nominal scenario; its ``initial`` is ignored.
        options: :class:`auvjax.SimOptions` (``save_every`` is ignored: metrics only).
        initial: :class:`auvjax.State` with leaves of shape ``(n,)``.
        plant_vehicle: optional :class:`auvjax.VehicleParams` with leaves of shape ``(n,)``.
        plant: optional :class:`auvjax.RealisticPlant` whose effects every run gets
            (e.g. ``auvjax.plant_from_config(cfg)``, the ``[plant]`` section), with each
            run's ``plant_vehicle``; without ``plant_vehicle``, any
            :class:`auvjax.Plant`, the same for every run.
        plant_errors: ``{Table 1 name: relative error}`` applied on top of each run's
            ``plant_vehicle`` (``[plant] error_*``; needs ``plant`` and ``plant_vehicle``).
        chunk: runs per compiled call (rounded up to a multiple of the device count);
            default: equal chunks of at most :data:`auvjax.batch.DEFAULT_MAX_CHUNK`.
        devices: ``None`` (all of ``jax.devices()``), a count, or a list of devices.
        progress: show a tqdm progress bar over chunks.
        converge_tol: a run reaching the horizon with final ``|x_e|, |y_e|`` below this
            [m] is ``converged``, else ``not_converged``.
        controller: any :class:`auvjax.Controller` (default: the paper's).
        params: its parameter pytree (default: ``controller.default_params(scenario)``).
        store: optional :class:`auvjax.batch.ChunkStore`: each chunk's results are saved
            there as soon as they are fetched, and chunks already there (a resumed
            batch) are read instead of run.
        plant_draw: optional :class:`auvjax.batch.PlantDraw` with a leading axis ``n``:
            each run's own current, thrust limits and lateral thruster, substituted in the
            ``plant`` template (a :class:`auvjax.RealisticPlant`); e.g. a grid of currents,
            or :func:`auvjax.batch.sample_plant_draws` of the ``[montecarlo]`` spreads.
        navigation: optional :class:`auvjax.navigators.Navigation` (its key ignored):
            sensors and a navigator between the plant and the controller in every run.
        nav_keys: with ``navigation``, ``n`` ``jax.random`` keys: run ``i``'s noise.
        on_compiled: optional ``f()`` called once the program is compiled, before the
            chunks run (to start host work that overlaps them, as XLA runs unlocked).

    Returns:
        A :class:`BatchResult`.
    """
    plan = _plan(scenario, options, initial, plant_vehicle, plant, plant_errors, chunk,
                 devices, converge_tol, controller, params, plant_draw, navigation, nav_keys)
    fn, mesh = _batch_program(plan.opts, plan.controller, plan.devices,
                              _PerRun(plant_vehicle is not None, plant_draw is not None,
                                      nav_keys is not None))  # a ShardedRuns
    shared = (cast(scenario._replace(initial=_ZERO_STATE), plan.dtype),
              cast(plan.params, plan.dtype), plan.plant_ctx, _nav_template(navigation))
    if jax.process_count() == 1:
        shared = jax.device_put(shared, NamedSharding(mesh, P()))
    host_in = [jax.tree.map(lambda a: np.asarray(a, plan.dtype), t)
               for t in (initial, plant_vehicle, plant_draw) if t is not None]
    if nav_keys is not None:
        host_in.append(np.asarray(jax.random.key_data(nav_keys)))

    def chunk_args(i):
        lo = i * plan.chunk
        idx = np.minimum(np.arange(lo, lo + plan.chunk), plan.n - 1)  # pad with the last run
        return [jax.tree.map(lambda a: put_batch(a[idx], mesh), t) for t in host_in]

    stored = (store.begin(plan.n, plan.chunk, plan.n_chunks) if store is not None else set())
    todo = [i for i in range(plan.n_chunks) if i not in stored]
    t0 = time.perf_counter()
    compiled = fn.lower(*shared, *chunk_args(todo[0] if todo else 0)).compile()
    timing = {"compile_s": time.perf_counter() - t0,
              "runs_here": sum(plan.size(i) for i in todo)}  # not those resumed
    if on_compiled is not None:
        on_compiled()
    outs = {i: store.load(i, compiled.out_tree) for i in sorted(stored)}
    bar = None
    if progress:
        bar = tqdm(total=plan.n, unit="run", initial=sum(plan.size(i) for i in stored),
                   desc=f"montecarlo ({len(plan.devices)} dev, chunk {plan.chunk})")
    try:
        timing["run_s"] = _run_chunks(compiled, shared, chunk_args, todo, plan, outs, store,
                                      bar)
    finally:
        if bar is not None:
            bar.close()
    return _assemble(outs, plan, converge_tol, timing, plant)


def _nav_template(navigation):
    """The navigation shared by a batch's runs: without its key (each run has its own)."""
    return None if navigation is None else navigation.replace(key=None)


@lru_cache(maxsize=8)
def _traj_program(opts: SimOptions, controller, per_run: _PerRun):
    def one(sc, params, pc, nav, *runs):
        ini, veh, draw, key = per_run.unpack(runs)
        sol = simulate(sc._replace(initial=ini), opts, plant_of_run(*pc, veh, draw),
                       controller, params, navigation=_navigation_of_run(nav, key))
        return sol.trajectory, sol.status

    k = 1 + per_run.vehicle + per_run.draw + per_run.keys
    return batch_jit(jax.vmap(one, in_axes=(None, None, None, None) + (0,) * k))


def batch_trajectories(scenario: Scenario, options: SimOptions, initial: State,
                       plant_vehicle: Optional[VehicleParams] = None,
                       indices: Optional[Sequence[int]] = None, save_every: int = 10, *,
                       plant=None, plant_errors: Optional[dict] = None, controller=None,
                       params=None, plant_draw: Optional[PlantDraw] = None, navigation=None,
                       nav_keys=None):
    """Decimated trajectories of a subset of a batch (for plots); the plant and
    controller arguments are those of :func:`run_batch`.

    Returns :class:`Trajectories` ``(trajectory, status)``: the controller's trajectory
    record (an :class:`auvjax.PaperTrajectory` for the paper's controller) of NumPy
    arrays with leaves of shape ``(k, n_steps / save_every + 1)`` and the core status of
    each run. Values after a divergence repeat the last valid state.
    """
    n = int(np.shape(jax.tree_util.tree_leaves(initial)[0])[0])
    idx = np.arange(n) if indices is None else np.asarray(indices, dtype=int)
    if idx.size == 0:
        raise ValueError("batch_trajectories: no runs selected")
    if np.any((idx < 0) | (idx >= n)):
        raise ValueError(f"batch_trajectories: indices must be in [0, {n}), got {idx.tolist()}")
    opts = dataclasses.replace(options, save_every=save_every)
    check_options(opts)
    dtype = run_dtype(opts.precision)
    sc = cast(scenario._replace(initial=_ZERO_STATE), dtype)
    take = lambda t: jax.tree.map(lambda a: jnp.asarray(np.asarray(a)[idx], dtype), t)
    plant_ctx = plant_context(plant, plant_errors, plant_vehicle is not None, opts.dt, dtype,
                              per_run_draws=plant_draw is not None)
    controller = check_controller(controller)
    if params is None:
        params = controller.default_params(scenario)
    _check_nav_keys(navigation, nav_keys, opts, n)
    fn = _traj_program(opts, controller, _PerRun(plant_vehicle is not None,
                                                  plant_draw is not None, nav_keys is not None))
    args = (sc, cast(params, dtype), plant_ctx, _nav_template(navigation), take(initial))
    args += tuple(take(t) for t in (plant_vehicle, plant_draw) if t is not None)
    if nav_keys is not None:
        args += (jnp.asarray(np.asarray(jax.random.key_data(nav_keys))[idx]),)
    traj, status = jax.device_get(fn(*args))
    return Trajectories(traj, np.asarray(status))
