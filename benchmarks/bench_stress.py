"""The stress matrix (issue 25): every controller over the current's direction and speed,
with and without model error, with the shipped thrust limits, on a line, a circle and
the S-path (run by hand; never part of the tests).

A cell is (controller, path, model error, current direction, current speed); each holds
``--runs`` runs from starts spread around the path's start (cross-track offset
``U[-5, 5]`` m, heading ``psi_F(0) + U[-0.5, 0.5]`` rad, ``u(0) ~ U[0.5, 1]`` m/s). The
current is steady and uniform (``[plant]`` of the shipped ``current`` scenario with its
time and space variations off: thrust limits 1500 N, 100 N, 600 N m, clipped), its
direction measured from the path's tangent at the start (0: following, pi: head-on),
12 directions x speeds 0, 0.15, 0.3, 0.45, 0.6 m/s: one :class:`auvjax.batch.PlantDraw`
per run, so each (controller, path, model error) is one batch through one compiled
program. Model error: every Table 1 entry of the plant drawn ``U[-30 %, +30 %]`` per run
(the controller keeps the nominal model).

Per cell: converged fraction (status ok, final ``|x_e|, |y_e| < 0.1`` m), the late
window's (last ``--late`` s) ``|y_e|`` median, p95 and max over runs and samples, the
largest late peak-to-peak of ``y_e`` (limit cycles), the fraction of samples with a
command beyond its limit, and the peak ``|u|``. The criterion of issue 25: without
model error, converged >= 99 %, late p95 <= 0.05 m and late peak-to-peak <= 0.05 m; with
it, late p95 <= 0.2 m.

Usage: ``PYTHONPATH=. python benchmarks/bench_stress.py [--runs 8] [--horizon 150]
[--controllers paper,paper-current,ilos-pid,alos-pid] [--paths line,circle,s-path]
[--quick]`` (``--from benchmarks/results/stress/cells.json``: the table and figures
from a stored run). Writes ``benchmarks/results/stress/cells.json`` (every cell and the
machine), ``table.md`` (the table of benchmarks/README.md, "Stress matrix") and one
heat map per controller, ``heatmap_<controller>.png``. Public API only.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import auvjax as aj
from auvjax.batch import PlantDraw
from auvjax.config import build_controller

import jax  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from machine import machine  # noqa: E402

jax.config.update("jax_enable_x64", True)

OUT = Path(__file__).resolve().parent / "results" / "stress"
SPEEDS = (0.0, 0.15, 0.3, 0.45, 0.6)
N_DIRECTIONS = 12
CONTROLLERS = ("paper", "paper-current", "ilos-pid", "alos-pid")
PATHS = {  # name: the [path] and [initial] overrides on the `current` scenario
    "line": ["path.type=line", "path.x0=0.0", "path.y0=0.0", "path.heading=0.0",
             "initial.x=0.0", "initial.y=0.0", "initial.psi=0.0", "initial.s=0.0"],
    "circle": ["path.type=circle", "path.x_c=0.0", "path.y_c=0.0", "path.R=30.0",
               "path.direction=1.0", "initial.x=30.0", "initial.y=0.0",
               "initial.psi=1.5707963267948966", "initial.s=0.0"],
    "s-path": [],  # the paper's path and start
}
STEADY = ["plant.current_time_amplitude=0.0", "plant.current_space_amplitude=0.0"]
START = dict(offset="range", offset_min=-5.0, offset_max=5.0, heading_ref="path",
             heading_min=-0.5, heading_max=0.5, u0_min=0.5, u0_max=1.0)


def grid(runs: int, psi_F0: float):
    """Per-run (direction, speed) of the 12 x 5 cells, ``runs`` each, cell-major; the
    direction relative to the path's start tangent ``psi_F0``."""
    rel = 2.0 * math.pi * np.arange(N_DIRECTIONS) / N_DIRECTIONS
    d, s = np.meshgrid(rel, np.asarray(SPEEDS), indexing="ij")
    rel_dir = np.repeat(d.ravel(), runs)
    return rel_dir, psi_F0 + rel_dir, np.repeat(s.ravel(), runs)


def batch(path: str, error: bool, name: str, runs: int, horizon: float, late: float):
    """The cells of one (path, model error, controller): one batch of 60 x ``runs``."""
    cfg = aj.load_config(scenario="current", overrides=PATHS[path] + STEADY + [
        f"sim.horizon={horizon}"])
    sc, template = cfg.scenario, aj.plant_from_config(cfg)
    ctl = build_controller(cfg.sections, sc, name, cfg.sim)
    n = N_DIRECTIONS * len(SPEEDS) * runs
    mc = aj.MonteCarlo(n=runs, seed=11, rel_all=0.3 if error else 0.0, **START)
    ini1, veh1 = aj.sample_runs(jax.random.key(mc.seed), runs, sc, mc)
    tile = lambda t: jax.tree.map(lambda a: np.tile(np.asarray(a), n // runs), t)  # noqa: E731
    initial, vehicle = tile(ini1), tile(veh1)  # the same starts in every cell
    psi_F0 = float(aj.path_point(sc.path, sc.initial.eta).psi_F)
    rel_dir, direction, speed = grid(runs, psi_F0)
    draw = PlantDraw.of(template, n, current_speed=speed, current_direction=direction)
    opts = aj.SimOptions(dt=cfg.sim.dt, horizon=horizon, save_every=None,
                         precision="float64")
    t0 = time.perf_counter()
    traj, status = aj.batch_trajectories(sc, opts, initial, vehicle, save_every=50,
                                         plant=template, controller=ctl.controller,
                                         params=ctl.params, plant_draw=draw)
    wall = time.perf_counter() - t0
    t, y_e, x_e = np.asarray(traj.t[0]), np.asarray(traj.y_e), np.asarray(traj.x_e)
    w = t >= horizon - late
    limits = np.asarray(template.tau_max, float)
    over = np.zeros(y_e.shape, bool)
    for k, lim in zip(("tau_u", "tau_v", "tau_r"), limits):
        over |= np.abs(np.asarray(getattr(traj, k))) > lim * (1 + 1e-9)
    ok = (status == 0) & (np.abs(x_e[:, -1]) < 0.1) & (np.abs(y_e[:, -1]) < 0.1)
    cells = []
    for c in range(N_DIRECTIONS * len(SPEEDS)):
        r = slice(c * runs, (c + 1) * runs)
        lw = np.abs(y_e[r][:, w])
        finite = np.isfinite(lw).all()
        cells.append({
            "direction_rel": float(rel_dir[c * runs]), "speed": float(speed[c * runs]),
            "converged": float(np.mean(ok[r])),
            "late_median": float(np.median(lw)) if finite else math.inf,
            "late_p95": float(np.percentile(lw, 95)) if finite else math.inf,
            "late_max": float(np.max(lw)) if finite else math.inf,
            "late_ptp": float(np.max(np.ptp(y_e[r][:, w], axis=1))) if finite else math.inf,
            "saturated": float(np.mean(over[r])),
            "max_abs_u": float(np.nanmax(np.abs(np.asarray(traj.u)[r]))),
        })
    return {"path": path, "model_error": error, "controller": name, "runs": runs,
            "horizon": horizon, "late": late, "wall_s": wall, "cells": cells}


def passes(cell, error: bool) -> bool:
    """Issue 25's criterion for a cell (module docstring)."""
    if error:
        return cell["late_p95"] <= 0.2
    return (cell["converged"] >= 0.99 and cell["late_p95"] <= 0.05
            and cell["late_ptp"] <= 0.05)


def table(results) -> str:
    lines = ["| controller | path | model error | cells passing | worst late p95 [m] "
             "(direction, speed) | worst late p-p [m] | converged (min) | saturated (max) "
             "| peak \\|u\\| [m/s] |", "|---|---|---|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        cs = r["cells"]
        worst = max(cs, key=lambda c: c["late_p95"])
        npass = sum(passes(c, r["model_error"]) for c in cs)
        lines.append(
            f"| {r['controller']} | {r['path']} | {'±30 %' if r['model_error'] else 'none'} "
            f"| {npass}/{len(cs)} | {worst['late_p95']:.3g} "
            f"({math.degrees(worst['direction_rel']):.0f}°, {worst['speed']:g} m/s) "
            f"| {max(c['late_ptp'] for c in cs):.3g} | {min(c['converged'] for c in cs):.2f} "
            f"| {max(c['saturated'] for c in cs):.2f} | {max(c['max_abs_u'] for c in cs):.2f} |")
    return "\n".join(lines) + "\n"


def compact(results) -> str:
    """Cells passing of 60 (worst late p95 |y_e| [m]) by controller, path, model error:
    the table of benchmarks/README.md."""
    by = {}
    for r in results:
        by.setdefault(r["controller"], {})[(r["path"], r["model_error"])] = r
    cols = [(p, e) for p in PATHS for e in (False, True)]
    head = " | ".join(f"{p}{' ±30 %' if e else ''}" for p, e in cols)
    lines = [f"| controller | {head} |", "|---|" + "---:|" * len(cols)]
    for name, rs in by.items():
        cells = []
        for p, e in cols:
            r = rs.get((p, e))
            cells.append("-" if r is None else
                         f"{sum(passes(c, e) for c in r['cells'])}/{len(r['cells'])} "
                         f"({max(c['late_p95'] for c in r['cells']):.2g})")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_tables(results, out: Path) -> None:
    (out / "table.md").write_text(compact(results) + "\n" + table(results))


def heatmap(results, name: str, path: Path) -> None:
    """Late p95 |y_e| over direction x speed, one panel per (path, model error)."""
    rs = [r for r in results if r["controller"] == name]
    if not rs:
        return
    fig, axes = plt.subplots(2, len(rs) // 2 or 1, figsize=(4 * max(len(rs) // 2, 1), 6),
                             squeeze=False, constrained_layout=True)
    for ax, r in zip(axes.T.ravel(), rs):
        z = np.array([c["late_p95"] for c in r["cells"]]).reshape(N_DIRECTIONS, len(SPEEDS))
        im = ax.imshow(np.log10(np.clip(z, 1e-6, 10.0)).T, origin="lower", aspect="auto",
                       vmin=-6, vmax=1, cmap="viridis",
                       extent=(-15, 345, -0.075, 0.675))
        ax.set_title(f"{r['path']}, model error {'±30 %' if r['model_error'] else 'none'}",
                     fontsize=9)
        ax.set_xlabel("current from the start tangent [deg] (180: head-on)", fontsize=8)
        ax.set_ylabel("current speed [m/s]", fontsize=8)
    fig.colorbar(im, ax=axes, label="log10 late p95 |y_e| [m]")
    fig.suptitle(f"{name}: late-window p95 cross-track error")
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--horizon", type=float, default=150.0)
    ap.add_argument("--late", type=float, default=30.0)
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    ap.add_argument("--paths", default=",".join(PATHS))
    ap.add_argument("--quick", action="store_true", help="1 run per cell, 40 s")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--from", dest="source", type=Path,
                    help="redraw the table and heat maps from a stored cells.json")
    a = ap.parse_args(argv)
    if a.source:
        results = json.loads(a.source.read_text())["results"]
        write_tables(results, a.out)
        for name in sorted({r["controller"] for r in results}):
            heatmap(results, name, a.out / f"heatmap_{name}.png")
        print(compact(results))
        return
    if a.quick:
        a.runs, a.horizon, a.late = 1, 40.0, 10.0
    a.out.mkdir(parents=True, exist_ok=True)
    results, info = [], machine()
    for path in a.paths.split(","):
        for error in (False, True):
            for name in a.controllers.split(","):
                r = batch(path, error, name, a.runs, a.horizon, a.late)
                results.append(r)
                print(table([r]).splitlines()[-1], f"({r['wall_s']:.0f} s)", flush=True)
    info["load_average_end"] = list(os.getloadavg())
    (a.out / "cells.json").write_text(json.dumps({"machine": info, "results": results},
                                                 indent=1))
    write_tables(results, a.out)
    for name in a.controllers.split(","):
        heatmap(results, name, a.out / f"heatmap_{name}.png")
    print(table(results))


if __name__ == "__main__":
    main()
