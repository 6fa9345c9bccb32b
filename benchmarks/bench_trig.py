"""Step speed with XLA's library sin/cos/atan2 against auvjax's polynomial ones.

Each configuration runs in its own subprocess (``AUVJAX_TRIG=library``, ``auto`` -- the
default: polynomial atan2, and sincos in float32 -- or ``poly`` -- every polynomial --
is read at import), alternating, ``--repeats`` times; the figures are medians. Measured on
one XLA CPU device: ``jit(vmap(auvjax.simulate))`` of the paper scenario (start x
spread over +-10 m, batch ``--batch``, ``--horizon`` s, dt 0.01, metrics only) and one
unbatched run, in trajectory-steps per second of wall time and per second of the
process's CPU time (steadier on a shared machine), compile apart; and the elementwise
throughput of ``auvjax.sincos`` / ``auvjax.atan2`` on 4M elements.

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


def _timed(fn, arg, reps):
    import jax

    t0, c0 = time.perf_counter(), time.process_time()
    compiled = fn.lower(arg).compile()
    compile_wall, compile_cpu = time.perf_counter() - t0, time.process_time() - c0
    jax.block_until_ready(compiled(arg))
    walls, cpus = [], []
    for _ in range(reps):
        t0, c0 = time.perf_counter(), time.process_time()
        jax.block_until_ready(compiled(arg))
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return {"compile_s": compile_wall, "compile_cpu_s": compile_cpu,
            "run_s": statistics.median(walls), "run_cpu_s": statistics.median(cpus)}


def child(args):
    import jax

    jax.config.update("jax_num_cpu_devices", 1)
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    import auvjax as aj

    out = {"trig": os.environ.get("AUVJAX_TRIG", "auto"), "devices": len(jax.devices())}
    B, n_steps = args.batch, round(args.horizon / 0.01)
    for prec in ("float64", "float32"):
        sc = aj.paper_scenario()
        opts = aj.SimOptions(horizon=args.horizon, precision=prec, save_every=None)
        one = lambda dx: aj.simulate(  # noqa: E731
            sc._replace(initial=sc.initial._replace(x=sc.initial.x + dx)), opts).metrics.ise_y_e
        r = _timed(jax.jit(jax.vmap(one)), jnp.linspace(-10.0, 10.0, B), 3)
        r["traj_steps_per_s"] = B * n_steps / r["run_s"]
        r["traj_steps_per_cpu_s"] = B * n_steps / r["run_cpu_s"]
        out[f"batch_{prec}"] = r
        r = _timed(jax.jit(one), jnp.float64(0.0), 20)
        r["steps_per_s"] = n_steps / r["run_s"]
        r["steps_per_cpu_s"] = n_steps / r["run_cpu_s"]
        out[f"single_{prec}"] = r
        dt = jnp.float64 if prec == "float64" else jnp.float32
        x = jnp.asarray(np.random.default_rng(0).uniform(-20, 20, 1 << 22), dt)
        y = jnp.asarray(np.random.default_rng(1).uniform(-20, 20, 1 << 22), dt)
        for name, (fn, a) in {"sincos": (jax.jit(aj.sincos), (x,)),
                              "atan2": (jax.jit(aj.atan2), (y, x))}.items():
            jax.block_until_ready(fn(*a))
            cs = []
            for _ in range(5):
                c0 = time.process_time()
                jax.block_until_ready(fn(*a))
                cs.append(time.process_time() - c0)
            out[f"{name}_{prec}_M_per_cpu_s"] = x.size / statistics.median(cs) / 1e6
    print("RESULT " + json.dumps(out))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=4096)
    ap.add_argument("--horizon", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", default=os.path.join(HERE, "results", "trig.json"))
    args = ap.parse_args()
    if args.child:
        return child(args)
    runs = {"library": [], "auto": [], "poly": []}
    for _ in range(args.repeats):
        for trig in runs:
            env = dict(os.environ, AUVJAX_TRIG=trig)
            env["PYTHONPATH"] = os.path.dirname(HERE) + os.pathsep + env.get("PYTHONPATH", "")
            cmd = [sys.executable, __file__, "--child", "--batch", str(args.batch),
                   "--horizon", str(args.horizon)]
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
            b, o = f"batch_{prec}", f"single_{prec}"
            summary[f"{trig}_{prec}"] = {
                "batch_traj_steps_per_s": med(trig, b, "traj_steps_per_s"),
                "batch_traj_steps_per_cpu_s": med(trig, b, "traj_steps_per_cpu_s"),
                "batch_compile_cpu_s": med(trig, b, "compile_cpu_s"),
                "single_steps_per_s": med(trig, o, "steps_per_s"),
                "single_steps_per_cpu_s": med(trig, o, "steps_per_cpu_s"),
                "single_compile_cpu_s": med(trig, o, "compile_cpu_s"),
                "sincos_M_per_cpu_s": med(trig, f"sincos_{prec}_M_per_cpu_s"),
                "atan2_M_per_cpu_s": med(trig, f"atan2_{prec}_M_per_cpu_s"),
            }
        for what in ("batch_traj_steps_per_cpu_s", "single_steps_per_cpu_s",
                     "batch_traj_steps_per_s", "single_steps_per_s"):
            for trig in ("auto", "poly"):
                summary[f"speedup_{trig}_{what}_{prec}"] = (
                    summary[f"{trig}_{prec}"][what] / summary[f"library_{prec}"][what])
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
