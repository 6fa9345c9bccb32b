"""Controllers in ocean currents (issues 12 and 25): the targets of ``paper``,
``paper-current``, ``ilos-pid`` and ``alos-pid`` (run by hand; never part of the tests).

1. Single runs (float64, dt = 0.01 s, ``--horizon`` s, default 300) of the three
   controllers in the scenarios paper, current, current-steady, current-strong and
   thruster-limited: final and late-window (last 100 s) cross-track error, peak |u|,
   peak commanded |tau_u|, |tau_v|, |tau_r| against the scenario's thrust limits, and
   the share of the run in which a command exceeded its limit (saturation).
2. Monte Carlo (float32, ``--n`` runs, random starts of the default ``[montecarlo]``
   section, ``--horizon`` s) in current and current-strong: fraction ``converged``
   (final |x_e|, |y_e| < converge_tol = 0.1 m) per controller.

Targets: in ``current``, max |y_e| over the last 100 s <= 0.05 m, |u| <= 3 m/s and no
saturation for paper-current and ilos-pid; in current-steady final |y_e| <= 1e-3 m; in
the ``current`` Monte Carlo >= 99 % converged.

Usage: ``PYTHONPATH=. nice -n 5 python benchmarks/bench_currents.py [--n 1000]
[--horizon 300] [--skip-mc]``. Writes ``benchmarks/results/currents/runs.json``,
``mc.json`` and ``table.md`` (the table of benchmarks/README.md, "Controllers in
currents"). Public API only.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import auvjax as aj
from auvjax.config import build_controller, scenario_file

aj.set_cpu_devices(os.cpu_count() or 1)  # one XLA device per core, before JAX starts

import jax  # noqa: E402
import numpy as np  # noqa: E402
from machine import machine  # noqa: E402

jax.config.update("jax_enable_x64", True)

CONTROLLERS = ("paper", "paper-current", "ilos-pid", "alos-pid")
SCENARIOS = ("paper", "current", "current-steady", "current-strong", "thruster-limited")
MC_SCENARIOS = ("current", "current-strong")
OUT = Path(__file__).resolve().parent / "results" / "currents"


def load(name):
    cfg = aj.load_config(files=[scenario_file(name)])
    return cfg, cfg.scenario, aj.plant_from_config(cfg)


def controller(cfg, name):
    """The controller ``name`` and its parameters on the scenario's configuration (the
    configured type with its keys, another one at its defaults)."""
    return build_controller(cfg.sections, cfg.scenario, name)


def single(name, ctl_name, horizon):
    cfg, sc, plant = load(name)
    limits = plant.tau_max if plant is not None else (float("inf"),) * 3
    opts = aj.SimOptions(horizon=horizon, save_every=10, precision="float64")
    ctl = controller(cfg, ctl_name)
    t0 = time.perf_counter()
    sol = aj.simulate(sc, opts, plant=plant, controller=ctl.controller, params=ctl.params)
    jax.block_until_ready(sol.final.x)
    wall = time.perf_counter() - t0
    tr = sol.trajectory
    t, y_e = np.asarray(tr.t), np.asarray(tr.y_e)
    late = t >= horizon - 100.0
    taus = [np.asarray(getattr(tr, k)) for k in ("tau_u", "tau_v", "tau_r")]
    over = np.zeros_like(t, dtype=bool)
    for tau, lim in zip(taus, limits):
        over |= np.abs(tau) > lim
    return {
        "status": sol.status_name(), "t_end": float(sol.t_end), "wall_s": wall,
        "final_abs_y_e": abs(float(sol.final_errors.y_e)),
        "final_abs_x_e": abs(float(sol.final_errors.x_e)),
        "late_max_abs_y_e": float(np.max(np.abs(y_e[late]))) if late.any() else None,
        "max_abs_u": float(np.max(np.abs(np.asarray(tr.u)))),
        "max_abs_v": float(np.max(np.abs(np.asarray(tr.v)))),
        "max_abs_tau_u": float(sol.metrics.max_abs_tau_u),
        "max_abs_tau_v": float(sol.metrics.max_abs_tau_v),
        "max_abs_tau_r": float(sol.metrics.max_abs_tau_r),
        "limits": [float(x) for x in limits],
        "saturated_fraction": float(np.mean(over)),
        "ise_y_e": float(sol.metrics.ise_y_e),
    }


def monte_carlo(name, ctl_name, n, horizon):
    cfg, sc, plant = load(name)
    mc = aj.MonteCarlo.from_section(cfg["montecarlo"]).replace(n=n)
    initial, _ = aj.sample_runs(jax.random.key(mc.seed), n, sc, mc)
    opts = aj.SimOptions(horizon=horizon, save_every=None, precision="float32")
    ctl = controller(cfg, ctl_name)
    t0 = time.perf_counter()
    batch = aj.run_batch(sc, opts, initial, plant=plant, controller=ctl.controller,
                         params=ctl.params, converge_tol=mc.converge_tol)
    wall = time.perf_counter() - t0
    names = batch.status_names
    counts = {s: int(np.sum(names == s)) for s in sorted(set(names))}
    return {"n": n, "horizon": horizon, "converged_fraction": counts.get("converged", 0) / n,
            "counts": counts, "wall_s": wall, "compile_s": batch.info.get("compile_s"),
            "run_s": batch.info.get("run_s"), "converge_tol": mc.converge_tol,
            "median_final_abs_y_e": float(np.median(np.abs(batch.metrics["final_y_e"]))),
            "p95_final_abs_y_e": float(np.percentile(np.abs(batch.metrics["final_y_e"]), 95))}


def fmt(x, spec=".3g"):
    return "-" if x is None else format(x, spec)


def table(runs, mcs) -> str:
    rows = ["| scenario | controller | status | late max \\|y_e\\| [m] | final \\|y_e\\| [m] | "
            "peak \\|u\\| [m/s] | peak \\|τ_u\\|, \\|τ_v\\|, \\|τ_r\\| [N, N, N m] | saturated | MC converged |",
            "|---|---|---|---|---|---|---|---|---|"]
    for key, r in runs.items():
        name, ctl = key.split("/")
        sat = "-" if all(np.isinf(r["limits"])) else f"{100 * r['saturated_fraction']:.1f} %"
        m = mcs.get(key)
        mc = f"{100 * m['converged_fraction']:.1f} %" if m else ""
        rows.append(f"| {name} | {ctl} | {r['status']} | {fmt(r['late_max_abs_y_e'])} | "
                    f"{fmt(r['final_abs_y_e'])} | {r['max_abs_u']:.2f} | "
                    f"{r['max_abs_tau_u']:.0f}, {r['max_abs_tau_v']:.0f}, "
                    f"{r['max_abs_tau_r']:.0f} | {sat} | {mc} |")
    return "\n".join(rows) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=float, default=300.0)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--skip-mc", action="store_true")
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    info = {"machine_start": machine(), "horizon": args.horizon, "dt": 0.01}
    runs = {}
    for name in SCENARIOS:
        for ctl in CONTROLLERS:
            runs[f"{name}/{ctl}"] = r = single(name, ctl, args.horizon)
            print(f"{name:17s} {ctl:14s} {r['status']:10s} late {fmt(r['late_max_abs_y_e'])} "
                  f"final {fmt(r['final_abs_y_e'])} u {r['max_abs_u']:.2f} "
                  f"tau {r['max_abs_tau_u']:.0f}/{r['max_abs_tau_v']:.0f}/{r['max_abs_tau_r']:.0f} "
                  f"sat {r['saturated_fraction']:.3f} ({r['wall_s']:.0f} s)", flush=True)
    (OUT / "runs.json").write_text(json.dumps({"info": info, "runs": runs}, indent=1))
    mcs = {}
    if not args.skip_mc:
        for name in MC_SCENARIOS:
            for ctl in CONTROLLERS:
                mcs[f"{name}/{ctl}"] = m = monte_carlo(name, ctl, args.n, args.horizon)
                print(f"MC {name:15s} {ctl:14s} converged {m['converged_fraction']:.3f} "
                      f"{m['counts']} ({m['wall_s']:.0f} s)", flush=True)
        info_mc = {"machine_start": info["machine_start"], "machine_end": machine(),
                   "precision": "float32"}
        (OUT / "mc.json").write_text(json.dumps({"info": info_mc, "mc": mcs}, indent=1))
    elif (OUT / "mc.json").exists():
        mcs = json.loads((OUT / "mc.json").read_text())["mc"]
    info["machine_end"] = machine()
    (OUT / "runs.json").write_text(json.dumps({"info": info, "runs": runs}, indent=1))
    (OUT / "table.md").write_text(table(runs, mcs))
    print(table(runs, mcs))


if __name__ == "__main__":
    main()
