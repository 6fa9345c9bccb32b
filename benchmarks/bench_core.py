"""Core speed benchmark (run by hand; never part of the tests).

Measures, for the paper scenario (150 s, dt = 0.01 s, 15,000 RK4 steps):

- compile time and single-run steps/s after compile, for both derivative paths
  (``analytic`` fast path, ``autodiff`` = jax.linearize of the laws) in float64 and
  float32, saving every 10th step or nothing;
- the gradient of a tracking + effort cost w.r.t. the seven gains: compile time,
  run time and its ratio to the forward pass, with and without ``jax.checkpoint``.

Timings are medians of ``--repeats`` runs; ratios are measured in the same process.
Usage: ``python benchmarks/bench_core.py [--repeats 5] [--skip-autodiff-grad]``.
Writes ``benchmarks/results/core.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402

import auvjax as aj  # noqa: E402
from auvjax.batch import cast  # noqa: E402

N_STEPS = 15000


def _time(fn, repeats):
    t0 = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - t0
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn())
        runs.append(time.perf_counter() - t0)
    med = statistics.median(runs)
    return {"first_s": first, "compile_s": max(first - med, 0.0), "run_s": med,
            "runs_s": runs}


def forward(derivatives, precision, save_every, repeats):
    sc = aj.paper_scenario()
    opts = aj.SimOptions(save_every=save_every, precision=precision)
    ctrl = aj.PaperController(derivatives=derivatives)
    r = _time(lambda: aj.simulate(sc, opts, controller=ctrl).final.x, repeats)
    r["steps_per_s"] = N_STEPS / r["run_s"]
    r["us_per_step"] = 1e6 * r["run_s"] / N_STEPS
    return r


def gradient(derivatives, checkpoint, repeats):
    opts = aj.SimOptions(save_every=None, precision="float64", checkpoint=checkpoint)
    ctrl = aj.PaperController(derivatives=derivatives)

    def cost(gains):
        sc = aj.paper_scenario()
        params = aj.PaperParams(gains=gains, vehicle=sc.vehicle)
        m = aj.simulate(sc, opts, controller=ctrl, params=params).metrics
        return m.ise_x_e + m.ise_y_e + m.ise_psi_e + 1e-6 * (m.effort_u + m.effort_v + m.effort_r)

    g = jax.jit(jax.grad(cost))
    gains = cast(aj.Gains(), jnp.float64)
    return _time(lambda: g(gains), repeats)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--skip-autodiff-grad", action="store_true",
                    help="skip the gradient through the jvp definition (slow to compile)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "core.json"))
    args = ap.parse_args()

    res = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                       "jax": jax.__version__, "devices": [str(d) for d in jax.devices()]},
           "forward": {}, "gradient": {}}
    for der in ("analytic", "autodiff"):
        for prec in ("float64", "float32"):
            for se in (None, 10):
                key = f"{der}/{prec}/save_every={se}"
                res["forward"][key] = r = forward(der, prec, se, args.repeats)
                print(f"forward  {key:38s} compile {r['compile_s']:6.2f} s   "
                      f"{r['steps_per_s']:9.0f} steps/s  ({r['us_per_step']:.2f} us/step)", flush=True)
    fwd = res["forward"]["analytic/float64/save_every=None"]["run_s"]
    for der in ("analytic", "autodiff"):
        if der == "autodiff" and args.skip_autodiff_grad:
            continue
        for ck in (True, False):
            key = f"{der}/checkpoint={ck}"
            res["gradient"][key] = r = gradient(der, ck, max(1, args.repeats // 2))
            r["ratio_to_forward"] = r["run_s"] / fwd
            print(f"gradient {key:38s} compile {r['compile_s']:6.2f} s   run {r['run_s']:.3f} s"
                  f"  = {r['ratio_to_forward']:.1f}x forward (analytic f64)", flush=True)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(res, fh, indent=1)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
