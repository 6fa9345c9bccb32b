"""The ``montecarlo`` job: many closed-loop runs over sampled starts and plants.

Writes ``OUT/runs.npz`` (sampled inputs, each run's plant Table 1, per-run metrics,
status), ``OUT/summary.json`` (counts by status, percentiles of every metric over the
finished runs, throughput, compile time, devices, precision, plant, the controller
and its ``[controller] type``, peak RSS),
``OUT/config.toml`` (the resolved configuration, which ``auvjax animate --from OUT``
reads) and ``OUT/figures/`` (spaghetti plot, start positions by status, metric CDFs).

The ``[plant]`` section applies to every run: its effects (current, thrust limits,
lag, lateral thruster, failure) and its ``error_*`` model error on top of the vehicle
each run samples from ``[montecarlo]`` (:func:`auvjax.batch.plant_of_run`), and, with the
``[montecarlo]`` plant spreads (``current_direction_spread``, ``rel_current_speed``, ...),
its own current, thrust limits and lateral thruster (:mod:`auvjax.batch.plants`).

The batch is split over all JAX devices (:func:`auvjax.run_batch`); on a CPU, ask for one
host device per core first (:func:`auvjax.set_cpu_devices`, which ``auvjax
montecarlo --cpu-devices`` calls).
"""
from __future__ import annotations

import dataclasses
import resource
import time
from typing import Any, NamedTuple

import jax
import numpy as np

from .._status import MC_STATUS
from .._errors import ConfigError
from ..batch import (ChunkStore, MonteCarlo, check_plant_spreads,
                     is_writer, run_batch, run_dtype, sample_plant_draws, sample_runs,
                     summarize_batch)
from ..config import (navigation_from_config, plant_errors, plant_from_config,
                      resolved_sections, to_toml)
from ..navigators import run_keys
from ..plants import perturb_vehicle
from ._mcfigures import start_figures, write_figures
from ._common import devices_used
from ._cost import batch_cost, check_cost
from .._userpaths import prepare_out_dir
from ..outputs import save_npz, write_json, write_text

__all__ = ["montecarlo_job"]


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def batch_precision(cfg, precision=None) -> str:
    """The batch's precision: ``precision`` (``--precision``) or the configuration's
    ``sim.precision`` when it sets one, else float32. Both given and different: refused
    (:class:`auvjax.ConfigError`), rather than one silently winning."""
    from_cfg = "sim.precision" in getattr(cfg, "given", ())
    if precision is None:
        return cfg.sim.precision if from_cfg else "float32"
    if precision not in ("float32", "float64"):
        raise ConfigError(f"--precision must be float32 or float64, got {precision!r}")
    if from_cfg and cfg.sim.precision != precision:
        raise ConfigError(f"--precision {precision} conflicts with sim.precision = "
                          f"{cfg.sim.precision!r} set in the configuration; give only one")
    return precision


def montecarlo_job(cfg, outdir, *, n=None, seed=None, chunk=None, precision=None,
                   figures: bool = True, progress: bool = True, echo=print,
                   controller=None, params=None, resume: bool = False,
                   yes: bool = False) -> dict:
    """Run the ``[montecarlo]`` batch of ``cfg`` and write ``runs.npz``,
    ``summary.json``, ``config.toml`` and ``figures/`` to ``outdir``.

    ``n``, ``seed``, ``chunk`` override the section's keys; ``precision`` is the
    batch's (:func:`batch_precision`: default ``sim.precision`` if the configuration
    sets it, else float32); ``controller`` any :class:`auvjax.Controller` and
    ``params`` its parameters (default: the configured ones, ``cfg.controller`` and
    ``cfg.params``). Returns the summary (:func:`auvjax.summarize_batch` plus timings,
    peak RSS and examples of diverged runs).

    Each completed chunk of runs is saved at once to ``outdir/chunks/``
    (:class:`auvjax.batch.ChunkStore`, removed when the outputs are written);
    ``resume=True`` continues a killed batch from them, with the same results as an
    uninterrupted run (a different configuration, seed, n, chunk or precision is
    refused). A batch that cannot fit in memory or on disk is refused, one estimated
    at more than a day needs ``yes`` (:func:`auvjax.jobs.check_cost`), before any work.
    """
    t_start = time.perf_counter()
    out = prepare_out_dir(outdir)  # before any work
    mc = MonteCarlo.from_section(cfg["montecarlo"]).replace(
        **{k: v for k, v in (("n", n), ("seed", seed), ("chunk", chunk)) if v is not None})
    mc.check_vehicle(cfg.scenario.vehicle)
    precision = batch_precision(cfg, precision)
    opts = dataclasses.replace(cfg.sim, precision=precision, save_every=None)
    check_cost(batch_cost(mc.n, opts, precision), out, yes=yes, echo=echo,
               command="montecarlo")
    fingerprint = {"config": {k: v for k, v in cfg.sections.items() if k != "montecarlo"},
                   "montecarlo": mc.section(), "precision": precision}
    if controller is not None:
        fingerprint["controller"] = repr(controller)
    else:
        controller, params = cfg.controller, cfg.params
    store = ChunkStore(out / "chunks", fingerprint, resume=resume, write=is_writer())

    # [plant]: every run gets its effects; its error_* act on top of the run's vehicle;
    # the [montecarlo] plant spreads draw each run's current, limits, lateral thruster
    template, errors = plant_from_config(cfg), plant_errors(cfg)
    spreads = check_plant_spreads(mc, template)  # before any long work
    t0 = time.perf_counter()
    key = jax.random.key(mc.seed)
    initial, vehicle = sample_runs(key, mc.n, cfg.scenario, mc)
    draws = (sample_plant_draws(key, mc.n, template, spreads, run_dtype(None))
             if spreads else None)
    sample_s = time.perf_counter() - t0
    perturbed = mc.perturbs_vehicle
    runs = _Runs(initial=initial, plant_vehicle=vehicle if perturbed else None,
                 kw=dict(plant=template, plant_errors=errors if perturbed else None,
                         controller=controller, params=params, plant_draw=draws,
                         **_navigation_kw(cfg, mc.n)))
    spaghetti = []  # its re-run starts once the batch is compiled (jobs/_mcfigures.py)
    start = (lambda: spaghetti.append(start_figures(
        cfg.scenario, opts, runs.initial, runs.plant_vehicle, runs.kw, mc.n,
        mc.n_trajectories))) if figures and is_writer() else None
    batch = run_batch(cfg.scenario, opts, runs.initial, runs.plant_vehicle, chunk=mc.chunk,
                      progress=progress, store=store, converge_tol=mc.converge_tol,
                      on_compiled=start, **runs.kw)
    if template is not None:  # record the Table 1 each run's plant actually had
        vehicle = perturb_vehicle(vehicle, errors) if perturbed else jax.tree.map(
            lambda a, p: np.full(np.shape(a), p), vehicle, template.vehicle)
    summary = summarize_batch(batch)
    if not is_writer():  # several processes (jax.distributed): process 0 writes
        return summary
    _write_runs(out / "runs.npz", initial, vehicle, batch, mc.seed, draws)
    write_text(out / "config.toml", to_toml(resolved_sections(
        cfg, {"sim.precision": precision, **devices_used(),
              **{f"montecarlo.{k}": v for k, v in mc.section().items()}})))
    t0 = time.perf_counter()
    if figures:
        write_figures(out / "figures", cfg.scenario, initial, batch, spaghetti[0], progress)
    reasons = batch.reasons
    summary.update(
        seed=mc.seed, controller_type=cfg["controller"]["type"], montecarlo=mc.section(),
        sample_s=sample_s, figures_s=time.perf_counter() - t0 if figures else 0.0,
        wall_s=time.perf_counter() - t_start, peak_rss_mib=_peak_rss_mib(),
        jax_version=jax.__version__,
        diverged_examples=[{"run": int(i), "reason": reasons[i]}
                           for i in np.flatnonzero(batch.diverged)[:20]],
    )
    write_json(out / "summary.json", summary, default=_json_default)
    store.remove()  # the batch is complete: runs.npz holds every chunk
    echo(f"{batch.n} runs: {summary['converged']} converged, {summary['not_converged']} "
          f"not converged, {summary['diverged']} diverged {summary['diverged_by_reason']}; "
          f"{summary['throughput_steps_per_s']:.3g} steps/s on {summary['devices']} "
          f"device(s), compile {summary['compile_s']:.1f} s, wall {summary['wall_s']:.1f} s "
          f"-> {out}")
    return summary


def _navigation_kw(cfg, n: int) -> dict:
    """``run_batch``'s navigation arguments: the ``[navigation]`` (none for ``perfect``)
    and each run's noise key, ``fold_in(key(navigation.seed), i)``."""
    navigation = navigation_from_config(cfg)
    if navigation is None:
        return {}
    return dict(navigation=navigation, nav_keys=run_keys(cfg["navigation"]["seed"], n))


class _Runs(NamedTuple):
    """The per-run inputs of the batch and the arguments that choose its plants and
    controller (shared by the batch and the re-run of its first trajectories)."""

    initial: Any
    plant_vehicle: Any
    kw: dict


def _write_runs(path, initial, vehicle, batch, seed, draws=None) -> None:
    """``runs.npz``: the sampled inputs, each run's plant Table 1 (and, with plant
    spreads, its drawn effects ``plant_current_speed``, ``plant_current_direction``,
    ``plant_tau_max`` (n, 3), ``plant_u_half``, ``plant_eta_min``), the per-run final
    states, metrics and status."""
    arrays = {f"initial_{f}": np.asarray(v) for f, v in initial._asdict().items()}
    arrays.update({f"plant_{f}": np.asarray(v) for f, v in vehicle._asdict().items()})
    if draws is not None:
        arrays.update({f"plant_{f}": np.asarray(v) for f, v in draws._asdict().items()})
    arrays.update({f"final_{f}": np.asarray(v) for f, v in batch.final._asdict().items()})
    arrays.update({f"metric_{k_}": v for k_, v in batch.metrics.items()})
    arrays.update(status=batch.status, status_name=batch.status_names.astype(str),
                  status_names=np.asarray(MC_STATUS), run_index=np.arange(batch.n),
                  seed=np.asarray(seed))
    save_npz(path, arrays, compressed=True)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)
