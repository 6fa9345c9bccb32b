"""``auvjax animate``: an animated GIF of a run (or of several Monte Carlo runs).

Sources, in order:

``--from DIR`` with ``DIR/trajectory.npz``
    a run written by ``auvjax simulate --out DIR``; its ``DIR/config.toml`` gives the
    scenario (``--set`` applies on top of it: it changes what is drawn, e.g. the LOS
    point's ``gains.k0``, not what ran).
``--from DIR`` with ``DIR/runs.npz``
    a batch written by ``auvjax montecarlo --out DIR``: it stores the sampled initial
    states and each run's plant Table 1 (not trajectories), so the first ``--runs`` of
    them are re-run with saved trajectories (:func:`auvjax.batch_trajectories`) under
    the configuration of ``DIR/config.toml`` (which ``montecarlo`` writes; else
    ``--scenario/--config/--set``), whose ``[plant]`` effects apply too.
no ``--from``
    simulate the configuration of ``--scenario/--config/--set`` (tip: shorten it with
    ``--set sim.horizon=40``).

See :mod:`auvjax._animate` for what is drawn. Exit status 0, or 2 for bad input.
"""

from __future__ import annotations

import dataclasses
import textwrap
from pathlib import Path as _FsPath

import jax
import numpy as np

from .._simulate import simulate
from .._state import State
from .._vehicle import VehicleParams
from ..animate import DEFAULT_FPS, DEFAULT_MAX_FRAMES, animate_runs, load_trajectory
from ..batch import batch_trajectories
from ..config import load_config, plant_from_config
from . import add_config_args, config_from_args, save_every_for

__all__ = ["register", "run"]


def _config(args, cfg_file=None):
    if cfg_file is not None and not args.scenario and not args.config:
        return load_config(files=[cfg_file], overrides=args.overrides)
    return config_from_args(args)


def _from_simulate(args, d: _FsPath):
    if not (d / "config.toml").is_file():
        raise ValueError(f"--from {d}: trajectory.npz found but no config.toml next to it "
                         "(write both with `auvjax simulate --out DIR`)")
    cfg = _config(args, d / "config.toml")
    return [load_trajectory(d / "trajectory.npz")], cfg, None


def _from_montecarlo(args, d: _FsPath):
    cfg_file = d / "config.toml"
    cfg = _config(args, cfg_file if cfg_file.is_file() else None)
    with np.load(d / "runs.npz") as data:
        need = [f"initial_{f}" for f in State._fields] + [f"plant_{f}" for f in
                                                          VehicleParams._fields]
        missing = [k for k in need if k not in data.files]
        if missing:
            raise ValueError(f"--from {d}: runs.npz lacks {', '.join(missing[:4])}"
                             + (" ..." if len(missing) > 4 else "")
                             + " (write it with `auvjax montecarlo --out DIR`)")
        n = int(np.shape(data["initial_x"])[0])
        k = min(int(args.runs), n)
        initial = State(**{f: np.asarray(data[f"initial_{f}"])[:k] for f in State._fields})
        vehicle = VehicleParams(**{f: np.asarray(data[f"plant_{f}"])[:k] for f in
                                   VehicleParams._fields})
        status = ([str(s) for s in data["status_name"][:k]] if "status_name" in data.files
                  else [""] * k)
    opts = dataclasses.replace(cfg.sim, save_every=None)
    se = save_every_for(opts.n_steps, 600)
    # runs.npz holds each run's plant Table 1 (model error included); the other [plant]
    # effects come from the config
    traj, _ = batch_trajectories(cfg.scenario, opts, initial, vehicle, save_every=se,
                                 plant=plant_from_config(cfg))
    labels = [f"run {i} {s}".rstrip() for i, s in enumerate(status)]
    jax.block_until_ready(traj)
    return [traj], cfg, labels


def run(args) -> int:
    if args.runs < 1:
        raise ValueError(f"--runs must be >= 1, got {args.runs}")
    labels = None
    if args.source is not None:
        d = _FsPath(args.source)
        if not d.is_dir():
            raise ValueError(f"--from {d}: no such directory")
        if (d / "trajectory.npz").is_file():
            trajs, cfg, labels = _from_simulate(args, d)
        elif (d / "runs.npz").is_file():
            trajs, cfg, labels = _from_montecarlo(args, d)
        else:
            raise ValueError(f"--from {d}: found neither trajectory.npz (from `auvjax simulate "
                             "--out DIR`) nor runs.npz (from `auvjax montecarlo --out DIR`)")
    else:
        cfg = _config(args)
        opts = cfg.sim
        if opts.save_every is None:
            opts = dataclasses.replace(opts, save_every=save_every_for(opts.n_steps, 600))
        sol = simulate(cfg.scenario, opts, plant=plant_from_config(cfg))
        trajs = [sol.trajectory]
    info = animate_runs(trajs, cfg.scenario, args.out, fps=args.fps, every=args.every,
                        max_frames=args.max_frames, labels=labels)
    print(f"wrote {info['path']}: {info['frames']} frames at {info['fps']} fps, "
          f"{info['size'][0]}x{info['size'][1]} px, {info['runs']} run(s), "
          f"hull drawn {info['hull_scale']:.3g}x")
    return 0


def register(subparsers) -> None:
    """Add ``animate`` to the ``auvjax`` command line."""

    p = subparsers.add_parser(
        "animate",
        help="animated GIF: hull along the path, virtual target, LOS point, f(t)",
        description=textwrap.fill(
            "Write an animated GIF of a run: the vehicle's hull (scaled up, factor in the "
            "legend) along the path, the virtual target P, the LOS point at distance Delta "
            "(6) along the path tangent, and the transition factor f(t) (29). Source: "
            "--from DIR (auvjax simulate or auvjax montecarlo output) or, without it, a "
            "fresh simulation of --scenario/--config/--set.", 79),
    )
    add_config_args(p)
    p.add_argument("--out", metavar="FILE.gif", required=True, help="GIF file to write")
    p.add_argument("--from", dest="source", metavar="DIR",
                   help="directory written by `auvjax simulate --out DIR` (trajectory.npz + "
                   "config.toml) or `auvjax montecarlo --out DIR` (runs.npz)")
    p.add_argument("--runs", type=int, default=8, metavar="K",
                   help="Monte Carlo source: animate the first K runs (default 8)")
    p.add_argument("--fps", type=int, default=DEFAULT_FPS,
                   help=f"frames per second (default {DEFAULT_FPS})")
    p.add_argument("--every", type=int, default=None, metavar="K",
                   help="one frame every K saved samples (default: at most --max-frames)")
    p.add_argument("--max-frames", type=int, default=DEFAULT_MAX_FRAMES, metavar="N",
                   help=f"bound on the number of frames (default {DEFAULT_MAX_FRAMES})")
    p.set_defaults(func=run)
