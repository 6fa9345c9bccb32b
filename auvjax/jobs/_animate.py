"""The ``animate`` job: an animated GIF of a run (or of several Monte Carlo runs).

Sources, in order:

``source = DIR`` (``--from DIR``) with ``DIR/trajectory.npz``
    a run written by ``auvjax simulate --out DIR``, drawn in the scenario of its
    ``DIR/config.toml``.
``source = DIR`` with ``DIR/runs.npz``
    a batch written by ``auvjax montecarlo --out DIR``: it stores the sampled initial
    states and each run's plant Table 1 (not trajectories), so the first ``--runs`` of
    them are re-run with saved trajectories (:func:`auvjax.batch_trajectories`) under
    the configuration of ``DIR/config.toml`` (which ``montecarlo`` writes; without it,
    ``--scenario/--config/--set``), whose ``[plant]`` effects apply too.
no ``source``
    simulate the configuration of ``--scenario/--config/--set`` (tip: shorten it with
    ``--set sim.horizon=40``).

Beside a source with its ``config.toml``, ``--scenario``, ``--config`` and ``--set`` are
refused (the directory says what ran), and so is a ``--runs`` beyond the batch. A run
to simulate is costed first (:func:`auvjax.jobs.check_cost`). See
:mod:`auvjax.plots.animate` for what is drawn.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path as _FsPath

import jax
import numpy as np

from .._simulate import simulate
from .._state import State
from .._vehicle import VehicleParams
from ..plots.animate import DEFAULT_FPS, DEFAULT_MAX_FRAMES, animate_runs, load_trajectory
from ..batch import batch_trajectories
from ..config import load_config, plant_from_config
from ._common import samples, save_every_for, trajectory_arrays
from ._cost import check_cost, simulate_cost
from .._userpaths import check_source_dir, prepare_out_file, read_npz

__all__ = ["animate_job", "DEFAULT_RUNS"]

#: Runs of a Monte Carlo source animated by default (``--runs``).
DEFAULT_RUNS = 8


def _config(spec: dict, cfg_file=None):
    """The configuration: ``spec`` (scenario, configs, overrides) or the source's
    ``cfg_file`` (:func:`_check_from` refuses a ``spec`` beside a source)."""
    if cfg_file is not None:
        return load_config(files=[cfg_file])
    return load_config(files=spec["configs"], overrides=spec["overrides"],
                       scenario=spec["scenario"])


def _check_from(spec: dict) -> None:
    """A source directory brings its own configuration: a scenario, a config file or an
    override beside ``--from`` would draw its runs against another world; refused."""
    for flag, given in (("--scenario", spec["scenario"] is not None),
                        ("--config", spec["configs"]),
                        ("--set", spec["overrides"])):
        if given:
            raise ValueError(f"{flag} conflicts with --from: the source directory's "
                             "config.toml is the configuration of its runs; give one of them")


def _from_simulate(spec, d: _FsPath):
    if not (d / "config.toml").is_file():
        raise ValueError(f"--from {d}: trajectory.npz found but no config.toml next to it "
                         "(write both with `auvjax simulate --out DIR`)")
    cfg = _config(spec, d / "config.toml")
    return [load_trajectory(d / "trajectory.npz")], cfg, None


def _from_montecarlo(spec, d: _FsPath, runs, yes: bool):
    cfg_file = d / "config.toml"
    cfg = _config(spec, cfg_file if cfg_file.is_file() else None)
    data = read_npz(d / "runs.npz")
    need = [f"initial_{f}" for f in State._fields] + [f"plant_{f}" for f in
                                                      VehicleParams._fields]
    missing = [k for k in need if k not in data]
    if missing:
        raise ValueError(f"--from {d}: runs.npz lacks {', '.join(missing[:4])}"
                         + (" ..." if len(missing) > 4 else "")
                         + " (write it with `auvjax montecarlo --out DIR`)")
    n = int(np.shape(data["initial_x"])[0])
    if runs is not None and runs > n:
        raise ValueError(f"--runs {runs}: {d / 'runs.npz'} holds {n} runs")
    k = min(DEFAULT_RUNS if runs is None else int(runs), n)
    initial = State(**{f: np.asarray(data[f"initial_{f}"])[:k] for f in State._fields})
    vehicle = VehicleParams(**{f: np.asarray(data[f"plant_{f}"])[:k] for f in
                               VehicleParams._fields})
    status = ([str(s) for s in data["status_name"][:k]] if "status_name" in data
              else [""] * k)
    opts = dataclasses.replace(cfg.sim, save_every=None)
    se = save_every_for(opts.n_steps, 600)
    plant = plant_from_config(cfg)
    check_cost(simulate_cost(cfg.scenario, dataclasses.replace(opts, save_every=se), plant,
                             cfg.controller, cfg.params, runs=k), yes=yes, command="animate")
    # runs.npz holds each run's plant Table 1 (model error included); the other [plant]
    # effects come from the config
    traj, _ = batch_trajectories(cfg.scenario, opts, initial, vehicle, save_every=se,
                                 plant=plant, controller=cfg.controller,
                                 params=cfg.params)
    labels = [f"run {i} {s}".rstrip() for i, s in enumerate(status)]
    return [samples(trajectory_arrays(traj))], cfg, labels


def animate_job(out, *, source=None, scenario=None, configs=(), overrides=(), runs=None,
                fps: int = DEFAULT_FPS, every=None, max_frames: int = DEFAULT_MAX_FRAMES,
                echo=print, progress: bool = False, yes: bool = False) -> dict:
    """Write the GIF ``out`` of ``source`` (a directory, see the module docstring) or of
    a fresh run of the configuration (``scenario``, ``configs`` files, ``overrides``);
    ``runs``: the first runs of a Monte Carlo source (default :data:`DEFAULT_RUNS`, or
    all of a smaller batch; more than it holds is refused); ``progress``: a bar over the
    frames; ``yes``: start a run estimated at more than a day. Returns
    :func:`auvjax.plots.animate.animate_runs`'s info."""
    if runs is not None and runs < 1:
        raise ValueError(f"--runs must be >= 1, got {runs}")
    prepare_out_file(out, suffix=".gif")  # a bad --out: refused before the run
    spec = dict(scenario=scenario, configs=list(configs), overrides=list(overrides))
    labels = None
    if source is not None:
        _check_from(spec)
        d = check_source_dir(source)
        if (d / "trajectory.npz").is_file():
            trajs, cfg, labels = _from_simulate(spec, d)
        elif (d / "runs.npz").is_file():
            trajs, cfg, labels = _from_montecarlo(spec, d, runs, yes)
        else:
            raise ValueError(f"--from {d}: found neither trajectory.npz (from `auvjax simulate "
                             "--out DIR`) nor runs.npz (from `auvjax montecarlo --out DIR`)")
    else:
        cfg = _config(spec)
        opts = cfg.sim
        if opts.save_every is None:
            opts = dataclasses.replace(opts, save_every=save_every_for(opts.n_steps, 600))
        plant = plant_from_config(cfg)
        check_cost(simulate_cost(cfg.scenario, opts, plant, cfg.controller, cfg.params),
                   yes=yes, command="animate")
        sol = simulate(cfg.scenario, opts, plant, cfg.controller, cfg.params)
        trajs = [samples(trajectory_arrays(jax.device_get(sol.trajectory)))]
    info = animate_runs(trajs, cfg.scenario, out, fps=fps, every=every,
                        max_frames=max_frames, labels=labels, params=cfg.params,
                        progress=progress)
    echo(f"wrote {info['path']}: {info['frames']} frames at {info['fps']} fps, "
         f"{info['size'][0]}x{info['size'][1]} px, {info['runs']} run(s), "
         f"hull drawn {info['hull_scale']:.3g}x")
    return info
