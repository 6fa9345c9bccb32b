"""Step speed with XLA's library sin/cos/atan2 against auvjax's polynomial ones.

Each configuration runs in its own subprocess (``AUVJAX_TRIG=library`` or ``auto`` is
read at import), alternating, ``--repeats`` times; the figure is the median
throughput in trajectory-steps per second of ``auvjax.run_batch`` (paper scenario,
start x spread over +-10 m, batch ``--batch``, ``--horizon`` s, dt 0.01, all host
devices) and of one ``auvjax.simulate`` (150 s, metrics only), plus the elementwise
micro-benchmarks of the functions themselves (4M elements). Compile time is
excluded from the throughput, reported apart.

Usage: ``python benchmarks/bench_trig.py [--batch 4096] [--horizon 20] [--repeats 3]``;
writes ``benchmarks/results/trig.json``. Uses only the public auvjax API.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))


def child(args):
    import jax

    jax.config.update("jax_num_cpu_devices", args.devices)
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    import auvjax as aj

    out = {"trig": os.environ.get("AUVJAX_TRIG", "auto"), "devices": len(jax.devices())}
    for prec in ("float64", "float32"):
        sc = aj.paper_scenario()
        opts = aj.SimOptions(horizon=args.horizon, precision=prec)
        q0 = sc.initial
        B = args.batch
        ini = jax.tree.map(lambda a: np.full(B, float(a)), q0)._replace(
            x=float(q0.x) + np.linspace(-10.0, 10.0, B))
        r = aj.run_batch(sc, opts, ini)
        n_steps = round(args.horizon / opts.dt)
        out[f"batch_{prec}"] = {"traj_steps_per_s": B * n_steps / r.info["run_s"],
                                "run_s": r.info["run_s"], "compile_s": r.info["compile_s"],
                                "ise_y_e_mean": float(np.mean(r.metrics["ise_y_e"]))}
        o1 = aj.SimOptions(precision=prec, save_every=None)
        f = lambda: aj.simulate(sc, o1).final.x
        t0 = time.perf_counter()
        jax.block_until_ready(f())
        first = time.perf_counter() - t0
        ts = []
        for _ in range(3):
            t0 = time.perf_counter()
            jax.block_until_ready(f())
            ts.append(time.perf_counter() - t0)
        out[f"single_{prec}"] = {"steps_per_s": 15000 / min(ts), "first_call_s": first}
        dt = jnp.float64 if prec == "float64" else jnp.float32
        x = jnp.asarray(np.random.default_rng(0).uniform(-20, 20, 1 << 22), dt)
        y = jnp.asarray(np.random.default_rng(1).uniform(-20, 20, 1 << 22), dt)
        fs = {"sincos": (jax.jit(aj.sincos), (x,)), "atan2": (jax.jit(aj.atan2), (y, x))}
        for name, (fn, a) in fs.items():
            jax.block_until_ready(fn(*a))
            ts = []
            for _ in range(5):
                t0 = time.perf_counter()
                jax.block_until_ready(fn(*a))
                ts.append(time.perf_counter() - t0)
            out[f"{name}_{prec}_M_per_s"] = x.size / statistics.median(ts) / 1e6
    print("RESULT " + json.dumps(out))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--horizon", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--devices", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", default=os.path.join(HERE, "results", "trig.json"))
    args = ap.parse_args()
    if args.child:
        return child(args)
    runs = {"library": [], "auto": []}
    for _ in range(args.repeats):
        for trig in runs:
            env = dict(os.environ, AUVJAX_TRIG=trig)
            cmd = [sys.executable, __file__, "--child", "--batch", str(args.batch),
                   "--horizon", str(args.horizon), "--devices", str(args.devices)]
            p = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
            line = [l for l in p.stdout.splitlines() if l.startswith("RESULT ")][-1]
            runs[trig].append(json.loads(line[7:]))
            print(trig, line[7:], flush=True)

    def med(trig, *keys):
        vals = []
        for r in runs[trig]:
            v = r
            for k in keys:
                v = v[k]
            vals.append(v)
        return statistics.median(vals)

    summary = {}
    for prec in ("float64", "float32"):
        for trig in runs:
            summary[f"{trig}_{prec}"] = {
                "batch_traj_steps_per_s": med(trig, f"batch_{prec}", "traj_steps_per_s"),
                "batch_compile_s": med(trig, f"batch_{prec}", "compile_s"),
                "single_steps_per_s": med(trig, f"single_{prec}", "steps_per_s"),
                "sincos_M_per_s": med(trig, f"sincos_{prec}_M_per_s"),
                "atan2_M_per_s": med(trig, f"atan2_{prec}_M_per_s"),
            }
        summary[f"speedup_batch_{prec}"] = (summary[f"auto_{prec}"]["batch_traj_steps_per_s"]
                                            / summary[f"library_{prec}"]["batch_traj_steps_per_s"])
        summary[f"speedup_single_{prec}"] = (summary[f"auto_{prec}"]["single_steps_per_s"]
                                             / summary[f"library_{prec}"]["single_steps_per_s"])
    res = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                       "processor": platform.processor(), "loadavg": os.getloadavg()},
           "batch": args.batch, "horizon_s": args.horizon, "repeats": args.repeats,
           "summary": summary, "runs": runs}
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(res, fh, indent=1)
    print(json.dumps(summary, indent=1))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
