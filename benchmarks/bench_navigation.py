"""Navigation in the loop (issue 27): a Monte Carlo of the controllers on the estimate.

The shipped ``current-sensors`` scenario (the ``current`` scenario with the typical
sensor suite, the EKF and 20 Hz control) for each controller (paper, paper-current,
ilos-pid): ``n`` runs from the scenario's ``[montecarlo]`` starts, each with its own
noise key (``navigation.seed``); per controller the converged fraction (final |x_e|,
|y_e| < ``converge_tol`` = 0.1 m, true errors), the fraction that reaches the horizon
with a final |y_e| <= 0.5 m, the median and 95th percentile of the final |y_e| at the
horizon, and the median effort. Then the
throughput of the batch with sensors and EKF against the perfect-state batch (the same
runs and 20 Hz control, ``navigation.type = "perfect"``), measured in the same process:
the medians over ``--repeats`` timed repeats after a compiling one.

Only the public API. ``python benchmarks/bench_navigation.py [--n 1000] [--horizon
150] [--repeats 3] [--throughput-n 200] [--throughput-horizon 30]``. Writes
``benchmarks/results/navigation/mc.json`` (with the machine record of
benchmarks/machine.py at the start and the end) and ``table.md`` (the table of
benchmarks/README.md, "Navigation in the loop").
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import time
from pathlib import Path

import auvjax as aj
from auvjax.config import build_controller, navigation_from_config, scenario_file

aj.set_cpu_devices(os.cpu_count() or 1)  # one XLA device per core, before JAX starts

import jax  # noqa: E402
import numpy as np  # noqa: E402

from machine import machine  # noqa: E402

jax.config.update("jax_enable_x64", True)

CONTROLLERS = ("paper", "paper-current", "ilos-pid")
SCENARIO = "current-sensors"
OUT = Path(__file__).resolve().parent / "results" / "navigation"


def setup(n, horizon, navigation_on=True):
    """``(cfg, options, initial, plant, navigation, keys)`` of ``n`` runs."""
    over = [] if navigation_on else ["navigation.type=perfect"]
    cfg = aj.load_config(files=[scenario_file(SCENARIO)], overrides=over)
    mc = aj.MonteCarlo.from_section(cfg["montecarlo"]).replace(n=n)
    initial, _ = aj.sample_runs(jax.random.key(mc.seed), n, cfg.scenario, mc)
    opts = dataclasses.replace(cfg.sim, horizon=horizon, save_every=None)
    nav = navigation_from_config(cfg)
    keys = None if nav is None else aj.navigators.run_keys(cfg["navigation"]["seed"], n)
    return cfg, opts, initial, aj.plant_from_config(cfg), nav, keys, mc.converge_tol


def batch(cfg, opts, initial, plant, nav, keys, tol, name):
    ctl = build_controller(cfg.sections, cfg.scenario, name)
    return aj.run_batch(cfg.scenario, opts, initial, plant=plant, controller=ctl.controller,
                        params=ctl.params, converge_tol=tol, navigation=nav, nav_keys=keys)


def monte_carlo(name, n, horizon):
    args = setup(n, horizon)
    t0 = time.perf_counter()
    b = batch(*args, name)
    wall = time.perf_counter() - t0
    names = np.asarray(b.status_names)
    counts = {s: int(np.sum(names == s)) for s in sorted(set(names))}
    ok = ~np.asarray(b.diverged)
    y = np.abs(np.asarray(b.metrics["final_y_e"]))
    eff = np.asarray(b.metrics["effort"])
    within = ok & (y <= 0.5)
    return {"n": n, "horizon": horizon, "converged_fraction": counts.get("converged", 0) / n,
            "reached_horizon_fraction": float(np.mean(ok)),
            "within_0p5_fraction": float(np.mean(within)),
            "counts": counts, "wall_s": wall, "compile_s": b.info.get("compile_s"),
            "run_s": b.info.get("run_s"),
            "median_final_abs_y_e": float(np.median(y)),
            "p95_final_abs_y_e": float(np.percentile(y, 95)),
            "median_effort": float(np.median(eff[ok])) if ok.any() else None,
            "converge_tol": args[-1]}


def throughput(name, n, horizon, repeats):
    """Runs per second of the EKF batch and the perfect-state batch, interleaved."""
    with_nav, perfect = setup(n, horizon, True), setup(n, horizon, False)
    times = {"ekf": [], "perfect": []}
    for i in range(repeats + 1):  # the first of each compiles
        for kind, args in (("ekf", with_nav), ("perfect", perfect)):
            b = batch(*args, name)
            if i:
                times[kind].append(b.info["run_s"])
    med = {k: statistics.median(v) for k, v in times.items()}
    return {"controller": name, "n": n, "horizon": horizon, "repeats": repeats,
            "run_s": times, "median_run_s": med,
            "runs_per_s": {k: n / v for k, v in med.items()},
            "ratio_ekf_over_perfect": med["perfect"] / med["ekf"]}


def table(mcs, tp) -> str:
    rows = ["| controller | runs | converged (0.1 m) | at horizon, \\|y_e\\| <= 0.5 m | "
            "final \\|y_e\\| median [m] | p95 [m] | effort median | counts |",
            "|---|---|---|---|---|---|---|---|"]
    for name, m in mcs.items():
        eff = "-" if m["median_effort"] is None else f"{m['median_effort']:.3g}"
        rows.append(f"| {name} | {m['n']} | {100 * m['converged_fraction']:.1f} % | "
                    f"{100 * m['within_0p5_fraction']:.1f} % | "
                    f"{m['median_final_abs_y_e']:.3g} | {m['p95_final_abs_y_e']:.3g} | {eff} | "
                    + ", ".join(f"{k} {v}" for k, v in m["counts"].items()) + " |")
    if tp:
        rows.append("")
        rows.append(f"Throughput ({tp['controller']}, {tp['n']} runs x {tp['horizon']:g} s, "
                    f"median of {tp['repeats']}): EKF {tp['runs_per_s']['ekf']:.3g} runs/s, "
                    f"perfect state {tp['runs_per_s']['perfect']:.3g} runs/s, ratio "
                    f"{tp['ratio_ekf_over_perfect']:.2f}.")
    return "\n".join(rows) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--horizon", type=float, default=150.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--throughput-n", type=int, default=200)
    ap.add_argument("--throughput-horizon", type=float, default=30.0)
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    args = ap.parse_args(argv)
    OUT.mkdir(parents=True, exist_ok=True)
    info = {"machine_start": machine(), "scenario": SCENARIO, "n": args.n,
            "horizon": args.horizon}
    mcs = {}
    for name in args.controllers.split(","):
        mcs[name] = monte_carlo(name, args.n, args.horizon)
        print(name, json.dumps(mcs[name]), flush=True)
    tp = None
    if args.repeats > 0:
        best = max(mcs, key=lambda k: mcs[k]["converged_fraction"])
        tp = throughput(best, args.throughput_n, args.throughput_horizon, args.repeats)
        print("throughput", json.dumps(tp), flush=True)
    info["machine_end"] = machine()
    (OUT / "mc.json").write_text(json.dumps({"info": info, "mc": mcs, "throughput": tp},
                                            indent=1))
    (OUT / "table.md").write_text(table(mcs, tp))
    print(table(mcs, tp))


if __name__ == "__main__":
    main()
