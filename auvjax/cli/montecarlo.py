"""``auvjax montecarlo``: many closed-loop runs over sampled starts and plants.

Writes ``OUT/runs.npz`` (sampled inputs, each run's plant Table 1, per-run metrics,
status), ``OUT/summary.json`` (counts by status, percentiles of every metric over the
finished runs, throughput, compile time, devices, precision, plant, peak RSS),
``OUT/config.toml`` (the resolved configuration, which ``auvjax animate --from OUT``
reads) and ``OUT/figures/`` (spaghetti plot, start positions by status, metric CDFs).

The ``[plant]`` section applies to every run: its effects (current, thrust limits,
lag, lateral thruster, failure) and its ``error_*`` model error on top of the vehicle
each run samples from ``[montecarlo]`` (:func:`auvjax.plant_of_run`).

Devices on CPU: one XLA CPU device does not keep both cores of a small machine busy;
splitting the host into one device per core and sharding the batch over them is
faster (see benchmarks/README.md). This command therefore asks JAX for
``--cpu-devices`` host devices (default: ``$AUVJAX_CPU_DEVICES``, else the number of
usable cores) through ``jax.config.update("jax_num_cpu_devices", k)``, which is only
possible before JAX has initialised its backends. ``auvjax``'s ``main`` only imports jax
and enables x64, which does not initialise a backend, so the setting takes effect; from
Python, call it yourself before the first JAX computation (or set
``XLA_FLAGS=--xla_force_host_platform_device_count=k``). If an explicit XLA flag is
present it wins.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import time
from pathlib import Path

import jax
import numpy as np

from .._status import MC_STATUS, NOT_CONVERGED
from .._vehicle import TABLE1
from ..batch import batch_trajectories, check_montecarlo, run_batch, sample_runs, summarize
from ..config import plant_errors, plant_from_config, to_toml
from ..plants import perturb_vehicle
from . import (add_config_args, add_cpu_devices_arg, apply_cpu_devices, config_from_args,
               save_every_for)


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "montecarlo",
        help="batch of runs over sampled initial conditions and plant uncertainty",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_args(p)
    p.add_argument("--n", type=int, default=None, help="number of runs (montecarlo.n)")
    p.add_argument("--seed", type=int, default=None, help="random seed (montecarlo.seed)")
    p.add_argument("--chunk", type=int, default=None,
                   help="runs per compiled batch (montecarlo.chunk; default auto)")
    p.add_argument("--precision", choices=("float32", "float64"), default="float32",
                   help="floating-point precision (default float32; overrides sim.precision)")
    add_cpu_devices_arg(p, "the runs")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--no-figures", action="store_true", help="skip DIR/figures/")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def run(args) -> int:
    t_start = time.perf_counter()
    apply_cpu_devices(args)
    cfg = config_from_args(args)
    mc = dict(cfg["montecarlo"])
    for key in ("n", "seed", "chunk"):
        if getattr(args, key) is not None:
            mc[key] = getattr(args, key)
    mc = check_montecarlo(mc, cfg.scenario.vehicle)
    opts = dataclasses.replace(cfg.sim, precision=args.precision, save_every=None)
    sc = cfg.scenario
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    t0 = time.perf_counter()
    initial, vehicle = sample_runs(jax.random.key(mc["seed"]), mc["n"], sc, mc)
    sample_s = time.perf_counter() - t0
    perturbed = any(mc[f"rel_{e}"] > 0 for e in TABLE1) or mc["rel_all"] > 0
    # [plant]: every run gets its effects; its error_* act on top of the run's vehicle
    template, errors = plant_from_config(cfg), plant_errors(cfg)
    plant_vehicle = vehicle if perturbed else None
    plant_kw = dict(plant=template, plant_errors=errors if perturbed else None)
    batch = run_batch(sc, opts, initial, plant_vehicle, chunk=mc["chunk"],
                      progress=not args.no_progress,
                      converge_tol=mc["converge_tol"], **plant_kw)
    if template is not None:  # record the Table 1 each run's plant actually had
        vehicle = perturb_vehicle(vehicle, errors) if perturbed else jax.tree.map(
            lambda a, p: np.full(np.shape(a), p), vehicle, template.vehicle)
    summary = summarize(batch)

    arrays = {f"initial_{f}": np.asarray(v) for f, v in initial._asdict().items()}
    arrays.update({f"plant_{f}": np.asarray(v) for f, v in vehicle._asdict().items()})
    arrays.update({f"final_{f}": np.asarray(v) for f, v in batch.final._asdict().items()})
    arrays.update({f"metric_{k_}": v for k_, v in batch.metrics.items()})
    arrays.update(status=batch.status, status_name=batch.status_names.astype(str),
                  status_names=np.asarray(MC_STATUS), run_index=np.arange(batch.n),
                  seed=np.asarray(mc["seed"]))
    np.savez_compressed(out / "runs.npz", **arrays)
    (out / "config.toml").write_text(to_toml(cfg.sections))

    fig_s = 0.0
    if not args.no_figures:
        t0 = time.perf_counter()
        from ..plots_mc import plot_metric_cdfs, plot_spaghetti, plot_starts

        figs = out / "figures"
        figs.mkdir(exist_ok=True)
        k_traj = min(mc["n_trajectories"], batch.n)
        if k_traj:
            se = save_every_for(batch.info["n_steps"], 500)
            idx = np.arange(k_traj)
            traj, _ = batch_trajectories(sc, opts, initial, plant_vehicle,
                                         indices=idx, save_every=se, **plant_kw)
            plot_spaghetti(sc.path, traj, batch.status_names[idx], figs / "spaghetti.png",
                           title=f"first {k_traj} of {batch.n} runs")
        plot_starts(sc.path, np.asarray(initial.x), np.asarray(initial.y),
                    batch.status_names, figs / "starts.png")
        finished = (batch.status == 0) | (batch.status == NOT_CONVERGED)
        plot_metric_cdfs(batch.metrics, finished, figs / "metrics_cdf.png")
        fig_s = time.perf_counter() - t0

    reasons = batch.reasons
    summary.update(
        seed=mc["seed"],
        montecarlo=mc,
        sample_s=sample_s,
        figures_s=fig_s,
        wall_s=time.perf_counter() - t_start,
        peak_rss_mib=_peak_rss_mib(),
        jax_version=jax.__version__,
        diverged_examples=[{"run": int(i), "reason": reasons[i]}
                           for i in np.flatnonzero(batch.diverged)[:20]],
    )
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default))
    print(f"{batch.n} runs: {summary['converged']} converged, {summary['not_converged']} "
          f"not converged, {summary['diverged']} diverged {summary['diverged_by_reason']}; "
          f"{summary['throughput_steps_per_s']:.3g} steps/s on {summary['devices']} "
          f"device(s), compile {summary['compile_s']:.1f} s, wall {summary['wall_s']:.1f} s "
          f"-> {out}")
    return 0


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o).__name__)
