"""Monte Carlo over initial conditions and plant uncertainty: sampling, sharded and
chunked batch runs of the closed loop, per-run metrics and a NaN-free summary.

The batch is ``jax.vmap`` of :func:`auvjax.simulate` (``save_every=None``: only the
running :class:`auvjax.Metrics` are kept) inside ``jit``, with the batch axis split
over a one-axis device mesh ``('batch',)`` by ``jax.shard_map``; runs never talk to
each other, so the sharded program has no communication at all. A batch larger than
a chunk is run chunk by chunk through one compiled executable (the last chunk is
padded), so memory stays flat in ``n``.

Model error: each run may have its own plant :class:`auvjax.VehicleParams` (Table 1
entries perturbed), simulated as ``NominalPlant(perturbed)`` while the controller of
the scenario keeps the nominal vehicle. A :class:`auvjax.RealisticPlant` template
(``[plant]``: current, thrust limits, lag, lateral thruster, failure, model error
``error_*``) may be given too: every run then gets its effects, with the run's vehicle
and the ``error_*`` applied on top (:func:`auvjax.plant_of_run`).

Randomness: run ``i`` draws everything from ``jax.random.fold_in(key, i)``, so its
inputs do not depend on ``n``, on the chunk size or on the number of devices.

Devices: the mesh spans ``jax.devices()``: all local GPUs on one host, or, after
``jax.distributed.initialize()`` on every host, all devices of all hosts (each process
samples the same inputs from the same seed, feeds its own shards and gathers the
per-run results). On a CPU-only machine, split the host into one XLA device per core
before JAX starts (``jax.config.update("jax_num_cpu_devices", k)`` or
``XLA_FLAGS=--xla_force_host_platform_device_count=k``; ``auvjax montecarlo`` does it):
one CPU device leaves cores idle.

Status of a run (:data:`MC_STATUS`; codes 0-4 are those of :data:`auvjax.STATUS`):

=================  =========================================================
``converged``      reached the horizon with final ``|x_e|, |y_e| < converge_tol``
``non_finite``     diverged: a state became NaN or infinite
``error_bound``    diverged: ``|x_e|`` or ``|y_e|`` exceeded ``sim.max_error``
``u_nonpositive``  diverged: the surge speed reached ``u <= 0``
``stiff_step``     diverged: ``dt (k2 + |y_e| v_t) > 2.8`` (RK4 stability)
``not_converged``  reached the horizon, but not within ``converge_tol``
=================  =========================================================
"""

from __future__ import annotations

import dataclasses
import math
import time
from functools import lru_cache
from typing import NamedTuple, Optional, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from ._checks import check_options, check_scenario
from ._config import SCHEMA, ConfigError, _check_value
from ._controller import State
from ._effects import plant_context, plant_of_run
from ._numerics import wrap_angle
from ._path import path_point
from ._plant import NominalPlant
from ._scenario import Scenario
from ._simulate import STATUS, SimOptions, cast, simulate
from ._vehicle import VehicleParams

__all__ = [
    "MC_STATUS",
    "TABLE1",
    "BatchResult",
    "check_montecarlo",
    "sample_runs",
    "run_batch",
    "summarize",
    "batch_trajectories",
    "DEFAULT_MAX_CHUNK",
]

#: Status names of a Monte Carlo run (codes 0-4 as in :data:`auvjax.STATUS`).
MC_STATUS = ("converged",) + STATUS[1:] + ("not_converged",)
_DIVERGED = tuple(range(1, len(STATUS)))
NOT_CONVERGED = len(STATUS)

#: The Table 1 entries that ``rel_<entry>`` perturbs (L is the controller's, not Table 1).
TABLE1 = ("m", "I_z", "X_u", "Y_v", "N_r", "X_udot", "Y_vdot", "N_rdot", "X_uu", "Y_vv", "N_rr")

#: Largest chunk chosen automatically (runs per compiled batch). Measured on a 2-core
#: CPU: 512-1024 runs per call were as fast as or faster than 4096 (cache), and
#: smaller chunks keep memory low.
DEFAULT_MAX_CHUNK = 1024

_REASON_TEXT = {
    "non_finite": "a state became non-finite",
    "error_bound": "|x_e| or |y_e| exceeded sim.max_error",
    "u_nonpositive": "surge speed reached u <= 0",
    "stiff_step": "dt (k2 + |y_e| v_t) exceeded RK4's stability limit 2.8",
}


# --------------------------------------------------------------------------- settings
def check_montecarlo(mc: Optional[dict] = None, vehicle: VehicleParams = VehicleParams()) -> dict:
    """Validate a ``[montecarlo]`` section; return it with every default filled in.

    Raises :class:`auvjax.ConfigError` naming ``montecarlo.<key>`` and the value for an
    unknown key, a wrong type, ``n <= 0``, an empty or reversed range (min > max), a
    negative radius or uncertainty, ``u0_min <= 0``, or an uncertainty that could make a
    plant mass ``m - X_udot``, ``m - Y_vdot``, ``I_z - N_rdot`` non-positive.
    """
    schema = SCHEMA["montecarlo"]
    mc = dict(mc or {})
    unknown = sorted(set(mc) - set(schema))
    if unknown:
        raise ConfigError(
            f"unknown key montecarlo.{unknown[0]}; valid keys of [montecarlo]: {', '.join(schema)}"
        )
    out = {}
    for key, (default, kind, _doc) in schema.items():
        out[key] = _check_value("montecarlo", key, mc.get(key, default), kind)

    def bad(key, cond):
        raise ConfigError(f"montecarlo.{key} {cond}, got {out[key]!r}")

    if out["n"] < 1:
        bad("n", "must be >= 1")
    if out["seed"] < 0:
        bad("seed", "must be >= 0")
    if out["chunk"] is not None and out["chunk"] < 1:
        bad("chunk", "must be >= 1 or none")
    if out["n_trajectories"] < 0:
        bad("n_trajectories", "must be >= 0")
    if out["offset"] == "disc" and out["offset_min"] < 0:
        bad("offset_min", "(a disc radius) must be >= 0")
    for lo, hi in (("offset_min", "offset_max"), ("heading_min", "heading_max"),
                   ("u0_min", "u0_max")):
        if out[lo] > out[hi]:
            raise ConfigError(
                f"montecarlo.{lo} = {out[lo]!r} must be <= montecarlo.{hi} = {out[hi]!r}"
            )
    if out["u0_min"] <= 0:
        bad("u0_min", "must be > 0 (the laws assume u > 0)")
    if out["converge_tol"] <= 0:
        bad("converge_tol", "must be > 0")
    for key in ("rel_all",) + tuple(f"rel_{k}" for k in TABLE1):
        if not 0.0 <= out[key] < 1.0:
            bad(key, "(a relative half-width) must be in [0, 1)")
    # worst corners of the box for the plant's masses (3)
    rel = _rel(out)
    lo = {k: min(getattr(vehicle, k) * (1 - rel[k]), getattr(vehicle, k) * (1 + rel[k]))
          for k in TABLE1}
    hi = {k: max(getattr(vehicle, k) * (1 - rel[k]), getattr(vehicle, k) * (1 + rel[k]))
          for k in TABLE1}
    for name, a, b in (("m_u", "m", "X_udot"), ("m_v", "m", "Y_vdot"), ("m_r", "I_z", "N_rdot")):
        if lo[a] - hi[b] <= 0:
            raise ConfigError(
                f"montecarlo.rel_{a}/rel_{b}: the plant's {name} = {a} - {b} can reach "
                f"{lo[a] - hi[b]:.4g} <= 0 over the uncertainty box; reduce them"
            )
    return out


def _rel(mc: dict) -> dict:
    return {k: max(mc["rel_all"], mc[f"rel_{k}"]) for k in TABLE1}


def _float():
    return jnp.float64 if jax.config.jax_enable_x64 else jnp.float32


# --------------------------------------------------------------------------- sampling
def sample_runs(key, n: int, scenario: Scenario, mc: Optional[dict] = None):
    """Draw ``n`` initial states and plant vehicles from a ``[montecarlo]`` section.

    Run ``i`` uses only ``jax.random.fold_in(key, i)``: the first ``m`` runs of
    ``sample_runs(key, n, ...)`` equal ``sample_runs(key, m, ...)``.

    * position: ``offset = "disc"`` uniform (by area) in the annulus
      ``offset_min <= |p - P(s0)| <= offset_max`` [m] around the virtual target's start
      ``P(s0)`` (``s0 = initial.s``); ``"range"``: ``P(s0) + d n_F`` with
      ``d ~ U[offset_min, offset_max]`` along the path's left normal, i.e. the initial
      cross-track error ``y_e(0) = d`` and ``x_e(0) = 0`` (eq. 4); ``"none"``: the
      scenario's ``initial.x, initial.y``.
    * heading ``psi(0) ~ psi_F(s0) + U[heading_min, heading_max]`` (``heading_ref =
      "path"``) or ``U[heading_min, heading_max]`` (``"absolute"``) [rad], wrapped.
    * surge speed ``u(0) ~ U[u0_min, u0_max]`` [m/s]; ``v, r, s, eta`` as the scenario.
    * plant: every Table 1 entry ``p_k (1 + delta_k w)``, ``w ~ U[-1, 1]``,
      ``delta_k = max(rel_all, rel_<k>)``; ``L`` nominal.

    Args:
        key: a ``jax.random`` key (or an int seed).
        n: number of runs, >= 1.
        scenario: the nominal :class:`auvjax.Scenario` (its vehicle is the controller's).
        mc: the ``[montecarlo]`` section (missing keys take their defaults; validated).

    Returns:
        ``(initial, plant_vehicle)``: a :class:`auvjax.State` and a
        :class:`auvjax.VehicleParams` whose leaves have shape ``(n,)``.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ConfigError(f"montecarlo.n must be an integer >= 1, got {n!r}")
    n = int(n)
    mc = check_montecarlo(mc, scenario.vehicle)
    if isinstance(key, (int, np.integer)):
        key = jax.random.key(int(key))
    dtype = _float()
    ini = cast(scenario.initial, dtype)
    p0 = path_point(cast(scenario.path, dtype), ini.eta)
    keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.arange(n, dtype=jnp.uint32))
    rel = jnp.asarray([_rel(mc)[k] for k in TABLE1], dtype)
    nominal = jnp.asarray([getattr(scenario.vehicle, k) for k in TABLE1], dtype)

    def one(k):
        k_pos, k_ang, k_head, k_u, k_veh = jax.random.split(k, 5)
        uni = lambda kk, lo, hi: jax.random.uniform(kk, (), dtype, lo, hi)
        if mc["offset"] == "disc":
            r2 = uni(k_pos, mc["offset_min"] ** 2, mc["offset_max"] ** 2)
            th = uni(k_ang, 0.0, 2.0 * math.pi)
            x, y = p0.x + jnp.sqrt(r2) * jnp.cos(th), p0.y + jnp.sqrt(r2) * jnp.sin(th)
        elif mc["offset"] == "range":
            d = uni(k_pos, mc["offset_min"], mc["offset_max"])
            x, y = p0.x - d * jnp.sin(p0.psi_F), p0.y + d * jnp.cos(p0.psi_F)
        else:
            x, y = ini.x, ini.y
        base = p0.psi_F if mc["heading_ref"] == "path" else jnp.zeros((), dtype)
        psi = wrap_angle(base + uni(k_head, mc["heading_min"], mc["heading_max"]))
        u = uni(k_u, mc["u0_min"], mc["u0_max"])
        w = jax.random.uniform(k_veh, (len(TABLE1),), dtype, -1.0, 1.0)
        veh = nominal * (1.0 + rel * w)
        return (x, y, psi, u), veh

    (x, y, psi, u), veh = jax.jit(jax.vmap(one))(keys)
    full = lambda v: jnp.broadcast_to(jnp.asarray(v, dtype), (n,))
    initial = State(x, y, psi, u, full(ini.v), full(ini.r), full(ini.s), full(ini.eta))
    vehicle = VehicleParams(*(veh[:, j] for j in range(len(TABLE1))),
                            L=full(scenario.vehicle.L))
    return initial, vehicle


# --------------------------------------------------------------------------- batch runs
class BatchResult(NamedTuple):
    """Per-run results of :func:`run_batch` (NumPy arrays, leading axis: run).

    Attributes:
        metrics: ``{name: (n,) array}``: every field of :class:`auvjax.Metrics` (ISE/IAE
            of ``x_e, y_e, psi_e`` [m^2 s, m s, rad^2 s, rad s], efforts ``int tau^2 dt``
            [N^2 s, N^2 m^2 s], peaks of ``|beta|, |tau_u|, |tau_v|, |tau_r|``, ``max_dV2``,
            ``V2_0``, ``max_dtau_v`` [N/s], ``t_settle`` [s]), ``effort`` (the sum of the
            three efforts), the final errors ``final_x_e, final_y_e`` [m],
            ``final_psi_e`` [rad] and ``t_end`` [s]. A diverged run's values stop at its
            last valid step (finite, but not comparable: :func:`summarize` skips them).
        status: ``(n,)`` int codes into :data:`MC_STATUS`.
        final: the last valid :class:`auvjax.State` of each run.
        info: ``dict`` with ``n_steps, dt, horizon, precision, devices, chunk,
            n_chunks, compile_s, run_s, converge_tol, max_error``.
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
        return np.isin(self.status, _DIVERGED)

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
                out.append(f"{name}: {_REASON_TEXT[name]} at t = {t:.4g} s")
        return out


def _resolve_devices(devices) -> list:
    if devices is None:
        return list(jax.devices())
    if isinstance(devices, (int, np.integer)):
        avail = jax.devices()
        if not 1 <= devices <= len(avail):
            raise ValueError(f"devices = {devices} must be between 1 and the {len(avail)} "
                             "available JAX devices")
        return list(avail[: int(devices)])
    devices = list(devices)
    if not devices:
        raise ValueError("devices must not be empty")
    return devices


def _auto_chunk(n: int, ndev: int, max_chunk: int = DEFAULT_MAX_CHUNK) -> int:
    """Equal chunks of at most ``max_chunk`` runs, a multiple of the device count."""
    n_chunks = -(-n // max_chunk)
    c = -(-n // n_chunks)
    return -(-c // ndev) * ndev


def _one_run(sc, ini, veh, opts, template=None, errors=None):
    sc = sc._replace(initial=ini)
    sol = simulate(sc, opts, plant_of_run(template, errors, veh))
    o = sol.final_output
    return sol.status, sol.t_end, sol.metrics, (o.x_e, o.y_e, o.psi_e), sol.final


def shard_runs(fn, devices, in_specs):
    """``fn`` with the leading (run) axis of its outputs, and of the inputs whose spec
    is ``P("batch")``, split over ``devices``; returns ``(sharded fn, mesh)``.

    Independent runs: each device runs its slice, no collective at all; ``shard_map``
    makes that layout explicit. The core's loop carry starts from constants (step
    counter, t = 0), which shard_map's varying-axis check would reject in ``lax.scan``;
    nothing in the body communicates, so the check is off. Shared by the Monte Carlo
    batch and the tuner's cost.
    """
    mesh = Mesh(np.asarray(devices), ("batch",))
    return jax.shard_map(fn, mesh=mesh, in_specs=in_specs, out_specs=P("batch"),
                         check_vma=False), mesh


@lru_cache(maxsize=16)
def _batch_program(opts: SimOptions, devices: tuple, with_vehicle: bool):
    """``fn(sc, plant_ctx, initial[, vehicle])``; ``plant_ctx = (template, errors)``,
    replicated (``(None, None)``: exact model)."""
    if with_vehicle:
        body = jax.vmap(lambda sc, pc, ini, veh: _one_run(sc, ini, veh, opts, *pc),
                        in_axes=(None, None, 0, 0))
        specs = (P(), P(), P("batch"), P("batch"))
    else:
        body = jax.vmap(lambda sc, pc, ini: _one_run(sc, ini, None, opts, *pc),
                        in_axes=(None, None, 0))
        specs = (P(), P(), P("batch"))
    fn, mesh = shard_runs(body, devices, specs)
    return jax.jit(fn), mesh


def run_batch(scenario: Scenario, options: SimOptions, initial: State,
              plant_vehicle: Optional[VehicleParams] = None, *, plant=None,
              plant_errors: Optional[dict] = None, chunk: Optional[int] = None,
              devices=None, progress: bool = False, converge_tol: float = 0.1) -> BatchResult:
    """Run the closed loop for every initial state (and plant) of a batch.

    ``jax.vmap`` of :func:`auvjax.simulate` with ``save_every=None`` inside ``jit``,
    sharded over ``devices`` along the batch axis, chunk by chunk through one compiled
    executable. The controller always uses ``scenario.vehicle``. Run ``i``'s plant is
    ``NominalPlant(plant_vehicle[i])`` (default: the scenario's vehicle); with a
    ``plant`` template it is ``plant_of_run(plant, plant_errors, plant_vehicle[i])``,
    or ``plant`` itself for every run when ``plant_vehicle`` is None.

    Args:
        scenario: the nominal scenario; its ``initial`` is ignored.
        options: :class:`auvjax.SimOptions` (``save_every`` is ignored: metrics only).
        initial: :class:`auvjax.State` with leaves of shape ``(n,)``.
        plant_vehicle: optional :class:`auvjax.VehicleParams` with leaves of shape ``(n,)``.
        plant: optional :class:`auvjax.RealisticPlant` whose effects every run gets
            (e.g. ``auvjax.plant_from_config(cfg)``, the ``[plant]`` section).
        plant_errors: ``{Table 1 name: relative error}`` applied on top of each run's
            ``plant_vehicle`` (``[plant] error_*``; needs ``plant`` and ``plant_vehicle``).
        chunk: runs per compiled call (rounded up to a multiple of the device count);
            default: equal chunks of at most :data:`DEFAULT_MAX_CHUNK`.
        devices: ``None`` (all of ``jax.devices()``), a count, or a list of devices.
        progress: show a tqdm progress bar over chunks.
        converge_tol: a run reaching the horizon with final ``|x_e|, |y_e|`` below this
            [m] is ``converged``, else ``not_converged``.

    Returns:
        A :class:`BatchResult`.
    """
    opts = dataclasses.replace(options, save_every=None)
    n_steps = check_options(opts)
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
    if not converge_tol > 0:
        raise ValueError(f"montecarlo.converge_tol must be > 0, got {converge_tol!r}")
    check_scenario(scenario._replace(initial=initial))
    dtype = jnp.dtype(opts.precision) if opts.precision else jnp.dtype(_float())
    plant_ctx = plant_context(plant, plant_errors, plant_vehicle is not None, opts.dt, dtype)
    devs = _resolve_devices(devices)
    ndev = len(devs)
    if chunk is None:
        chunk = _auto_chunk(n, ndev)
    else:
        if isinstance(chunk, bool) or not isinstance(chunk, (int, np.integer)) or chunk < 1:
            raise ValueError(f"montecarlo.chunk must be an integer >= 1, got {chunk!r}")
        chunk = -(-min(int(chunk), n) // ndev) * ndev
    n_chunks = -(-n // chunk)

    fn, mesh = _batch_program(opts, tuple(devs), plant_vehicle is not None)
    batch_sh = NamedSharding(mesh, P("batch"))
    rep_sh = NamedSharding(mesh, P())
    sc = cast(scenario._replace(initial=State(*[0.0] * 8)), dtype)
    if jax.process_count() == 1:
        sc, plant_ctx = jax.device_put((sc, plant_ctx), rep_sh)
    host_in = [jax.tree.map(lambda a: np.asarray(a, dtype), initial)]
    if plant_vehicle is not None:
        host_in.append(jax.tree.map(lambda a: np.asarray(a, dtype), plant_vehicle))

    multi = jax.process_count() > 1

    def put(a):
        if not multi:
            return jax.device_put(a, batch_sh)
        # several hosts (after jax.distributed.initialize): every process holds the same
        # sampled inputs (same seed) and provides the shards of its own devices
        return jax.make_array_from_callback(a.shape, batch_sh, lambda ix: a[ix])

    def chunk_args(i):
        lo = i * chunk
        idx = np.minimum(np.arange(lo, lo + chunk), n - 1)  # pad with the last run
        return [jax.tree.map(lambda a: put(a[idx]), t) for t in host_in]

    def fetch(tree):
        if not multi:
            return jax.device_get(tree)
        from jax.experimental import multihost_utils

        return multihost_utils.process_allgather(tree, tiled=True)

    t0 = time.perf_counter()
    compiled = fn.lower(sc, plant_ctx, *chunk_args(0)).compile()
    compile_s = time.perf_counter() - t0

    outs = []
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=n, unit="run", desc=f"montecarlo ({ndev} dev, chunk {chunk})")
    t0 = time.perf_counter()
    pending = compiled(sc, plant_ctx, *chunk_args(0))
    for i in range(n_chunks):
        nxt = compiled(sc, plant_ctx, *chunk_args(i + 1)) if i + 1 < n_chunks else None  # async
        done = fetch(pending)
        lo, hi = i * chunk, min((i + 1) * chunk, n)
        outs.append(jax.tree.map(lambda a: np.asarray(a)[: hi - lo], done))
        if bar is not None:
            bar.update(hi - lo)
        pending = nxt
    run_s = time.perf_counter() - t0
    if bar is not None:
        bar.close()

    cat = jax.tree.map(lambda *a: np.concatenate(a), *outs)
    status, t_end, m, (xe, ye, pe), final = cat
    metrics = {k: v for k, v in m._asdict().items()}
    metrics["effort"] = m.effort_u + m.effort_v + m.effort_r
    metrics.update(final_x_e=xe, final_y_e=ye, final_psi_e=pe, t_end=t_end)
    status = status.astype(np.int32)
    reached = status == 0
    far = (np.abs(xe) >= converge_tol) | (np.abs(ye) >= converge_tol) | ~np.isfinite(xe + ye)
    status = np.where(reached & far, NOT_CONVERGED, status).astype(np.int32)
    info = dict(n_steps=n_steps, dt=opts.dt, horizon=opts.horizon, precision=str(dtype),
                plant="exact" if plant is None else "realistic",
                devices=ndev, device_kind=str(devs[0].platform), chunk=chunk,
                n_chunks=n_chunks, compile_s=compile_s, run_s=run_s,
                converge_tol=float(converge_tol), max_error=opts.max_error, mode=opts.mode)
    return BatchResult(metrics, status, final, info)


# --------------------------------------------------------------------------- summary
_PCTS = (0, 5, 25, 50, 75, 95, 100)


def summarize(batch: BatchResult) -> dict:
    """A JSON-ready summary of a :class:`BatchResult` that never averages a diverged run.

    Counts by status (diverged ones by reason) and, for every metric, percentiles
    (0, 5, 25, 50, 75, 95, 100), mean and count over the runs that reached the horizon
    (``converged`` and ``not_converged``), and over the converged runs alone. Diverged
    runs are counted, never included; an empty set gives ``null`` statistics, never NaN.
    Throughput is ``n * n_steps / run_s`` trajectory-steps per second (compile excluded;
    padded runs of the last chunk not counted).
    """
    st = batch.status
    n = batch.n
    counts = {name: int(np.sum(st == c)) for c, name in enumerate(MC_STATUS)}
    diverged = {MC_STATUS[c]: counts[MC_STATUS[c]] for c in _DIVERGED}
    finished = (st == 0) | (st == NOT_CONVERGED)
    conv = st == 0

    def stats(mask):
        res = {}
        for k, v in batch.metrics.items():
            x = np.asarray(v, np.float64)[mask]
            bad = int(np.sum(~np.isfinite(x)))
            x = x[np.isfinite(x)]
            if x.size == 0:
                res[k] = None
                continue
            p = np.percentile(x, _PCTS)
            res[k] = {f"p{q}": float(val) for q, val in zip(_PCTS, p)}
            res[k].update(mean=float(np.mean(x)), count=int(x.size))
            if bad:
                res[k]["non_finite_excluded"] = bad
        return res

    info = batch.info
    run_s = info["run_s"]
    return {
        "n": n,
        "converged": counts["converged"],
        "converged_fraction": counts["converged"] / n,
        "not_converged": counts["not_converged"],
        "diverged": int(sum(diverged.values())),
        "diverged_by_reason": diverged,
        "status_counts": counts,
        "statistics_over": "finished runs (converged + not_converged); diverged runs are "
                           "counted above and excluded",
        "metrics": stats(finished),
        "metrics_converged": stats(conv),
        "throughput_steps_per_s": (n * info["n_steps"] / run_s) if run_s > 0 else None,
        "compile_s": info["compile_s"],
        "run_s": run_s,
        "devices": info["devices"],
        "device_kind": info["device_kind"],
        "chunk": info["chunk"],
        "n_chunks": info["n_chunks"],
        "precision": info["precision"],
        "n_steps": info["n_steps"],
        "dt": info["dt"],
        "horizon": info["horizon"],
        "mode": info["mode"],
        "plant": info.get("plant", "exact"),
        "converge_tol": info["converge_tol"],
        "max_error": info["max_error"],
    }


# --------------------------------------------------------------------------- trajectories
@lru_cache(maxsize=8)
def _traj_program(opts: SimOptions, with_vehicle: bool):
    def one(sc, pc, ini, veh):
        sol = simulate(sc._replace(initial=ini), opts, plant_of_run(*pc, veh))
        return sol.trajectory, sol.status

    if with_vehicle:
        return jax.jit(jax.vmap(one, in_axes=(None, None, 0, 0)))
    return jax.jit(jax.vmap(lambda sc, pc, ini: one(sc, pc, ini, None), in_axes=(None, None, 0)))


def batch_trajectories(scenario: Scenario, options: SimOptions, initial: State,
                       plant_vehicle: Optional[VehicleParams] = None,
                       indices: Optional[Sequence[int]] = None, save_every: int = 10, *,
                       plant=None, plant_errors: Optional[dict] = None):
    """Decimated trajectories of a subset of a batch (for plots); the plant arguments
    are those of :func:`run_batch`.

    Returns ``(trajectory, status)``: an :class:`auvjax.Trajectory` of NumPy arrays with
    leaves of shape ``(k, n_steps / save_every + 1)`` and the core status of each run.
    Values after a divergence repeat the last valid state.
    """
    n = int(np.shape(jax.tree_util.tree_leaves(initial)[0])[0])
    idx = np.arange(n) if indices is None else np.asarray(indices, dtype=int)
    if idx.size == 0:
        raise ValueError("batch_trajectories: no runs selected")
    if np.any((idx < 0) | (idx >= n)):
        raise ValueError(f"batch_trajectories: indices must be in [0, {n}), got {idx.tolist()}")
    opts = dataclasses.replace(options, save_every=save_every)
    check_options(opts)
    dtype = jnp.dtype(opts.precision) if opts.precision else jnp.dtype(_float())
    sc = cast(scenario._replace(initial=State(*[0.0] * 8)), dtype)
    take = lambda t: jax.tree.map(lambda a: jnp.asarray(np.asarray(a)[idx], dtype), t)
    plant_ctx = plant_context(plant, plant_errors, plant_vehicle is not None, opts.dt, dtype)
    fn = _traj_program(opts, plant_vehicle is not None)
    args = (sc, plant_ctx, take(initial)) + (() if plant_vehicle is None else (take(plant_vehicle),))
    traj, status = jax.device_get(fn(*args))
    return traj, np.asarray(status)
