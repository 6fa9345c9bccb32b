"""Monte Carlo benchmark: the paper's closed loop, dt = 0.01 s (run by hand).

    PYTHONPATH=. python benchmarks/bench_montecarlo.py                       # everything
    PYTHONPATH=. python benchmarks/bench_montecarlo.py --horizon 10 --repeats 2 \
        --sizes 1,64,1024                                                     # brief
    PYTHONPATH=. python benchmarks/bench_montecarlo.py --compare-devices 1,2 # layouts

Prints medians over ``--repeats`` and the ratios measured in the same process:
  * single run (150 s): steps/s after compile, compile time (float32, float64);
  * batch throughput (trajectory-steps/s, compile excluded) for each B and precision,
    with the process's peak RSS after each (monotone: a high-water mark);
  (the NumPy, Numba and solve_ivp baselines are measured side by side with auvjax by
  ``benchmarks/run_all.py --only baselines``);
  * XLA's cost analysis of one vectorised vector-field evaluation -> FLOP per
    trajectory-step, the achieved FLOP rate, and an elementwise-throughput probe of
    this CPU (fused multiply-adds; sin) for scale.
``--compare-devices 1,2`` runs the largest-B batch in one subprocess per host-device
count (``jax_num_cpu_devices``) and prints the ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))
sys.path.insert(0, HERE)


def rss_mib():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def median_time(fn, repeats):
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts), ts


def parse():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--horizon", type=float, default=150.0, help="batch horizon [s]")
    p.add_argument("--sizes", default="1,64,1024,4096")
    p.add_argument("--precisions", default="float32,float64")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--cpu-devices", type=int, default=None)
    p.add_argument("--compare-devices", default=None, help="e.g. 1,2")
    p.add_argument("--skip", default="", help="comma list of: single,batch,flops")
    p.add_argument("--json", default=None, help="write the results here")
    return p.parse_args()


def compare_devices(args):
    """One subprocess per entry of ``--compare-devices`` (e.g. ``1,2,1,2`` interleaves
    the layouts to average out drifting load); medians per device count."""
    counts = [int(c) for c in args.compare_devices.split(",")]
    res: dict = {}
    for j, k in enumerate(counts):
        path = f"/tmp/bench_mc_dev{k}_{j}.json"
        cmd = [sys.executable, __file__, "--cpu-devices", str(k), "--horizon", str(args.horizon),
               "--sizes", args.sizes.split(",")[-1], "--precisions", args.precisions,
               "--repeats", str(args.repeats), "--skip", "single,flops",
               "--json", path]
        print("$", " ".join(cmd), flush=True)
        subprocess.run(cmd, check=True)
        with open(path) as fh:
            for key, rec in json.load(fh)["batch"].items():
                res.setdefault(key, {}).setdefault(k, []).append(rec["steps_per_s"])
    print("\n== host-device layouts (same machine, consecutive subprocesses) ==")
    uniq = sorted(set(counts))
    for key, per in res.items():
        med = {k: statistics.median(per[k]) for k in uniq}
        base = med[uniq[0]]
        line = ", ".join(f"{k} dev {med[k]:.3g} steps/s ({med[k] / base:.2f}x; runs "
                         f"{', '.join(f'{v:.3g}' for v in per[k])})" for k in uniq)
        print(f"{key}: {line}")
    return res


def main():
    args = parse()
    if args.compare_devices:
        compare_devices(args)
        return
    import jax

    if args.cpu_devices:
        jax.config.update("jax_num_cpu_devices", args.cpu_devices)
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    import auvjax as aj
    from auvjax import run_batch, sample_runs
    from auvjax.batch import DEFAULT_MAX_CHUNK, cast

    skip = set(filter(None, args.skip.split(",")))
    sizes = [int(s) for s in args.sizes.split(",")]
    precisions = args.precisions.split(",")
    sc = aj.paper_scenario()
    out = {"devices": len(jax.devices()), "cpu_count": os.cpu_count(),
           "load_avg_start": os.getloadavg(), "horizon": args.horizon}
    print(f"devices: {jax.devices()}  load average: {os.getloadavg()}")

    # --- single run --------------------------------------------------------------
    if "single" not in skip:
        out["single"] = {}
        for prec in precisions:
            opts = aj.SimOptions(horizon=150.0, save_every=None, precision=prec)
            t0 = time.perf_counter()
            jax.block_until_ready(aj.simulate(sc, opts))
            first = time.perf_counter() - t0
            t_run, _ = median_time(lambda: jax.block_until_ready(aj.simulate(sc, opts)),
                                   max(args.repeats, 3))
            r = dict(compile_s=first - t_run, run_s=t_run, steps_per_s=opts.n_steps / t_run)
            out["single"][prec] = r
            print(f"single run {prec}: {r['steps_per_s']:.3g} steps/s ({t_run * 1e3:.1f} ms "
                  f"for 15000 steps), compile ~{r['compile_s']:.1f} s", flush=True)

    # --- batches -----------------------------------------------------------------
    B_max = max(sizes)
    ini, _ = sample_runs(jax.random.key(0), B_max, sc)  # the default aj.MonteCarlo()
    take = lambda t, k: jax.tree.map(lambda a: a[:k], t)
    batches = {}
    if "batch" not in skip:
        out["batch"] = {}
        for prec in precisions:
            opts = aj.SimOptions(horizon=args.horizon, save_every=None, precision=prec)
            for B in sizes:
                b = run_batch(sc, opts, take(ini, B), chunk=B)  # compiles
                t_run, ts = median_time(lambda: run_batch(sc, opts, take(ini, B), chunk=B),
                                        args.repeats)
                t_run = min(t_run, b.info["run_s"]) if args.repeats == 1 else t_run
                sps = B * opts.n_steps / t_run
                key = f"{prec} B={B}"
                out["batch"][key] = dict(steps_per_s=sps, ns_per_traj_step=1e9 / sps,
                                         compile_s=b.info["compile_s"], run_s=t_run,
                                         devices=b.info["devices"], peak_rss_mib=rss_mib(),
                                         repeats_s=ts)
                batches[(prec, B)] = (b, t_run)
                print(f"batch {key}: {sps:.3g} traj-steps/s ({1e9 / sps:.0f} ns each), compile "
                      f"{b.info['compile_s']:.1f} s, run {t_run:.2f} s, peak RSS {rss_mib():.0f} MiB",
                      flush=True)

    if "batch" not in skip:
        if B_max > DEFAULT_MAX_CHUNK:  # the montecarlo default: equal chunks <= 1024 runs
            for prec in precisions:
                opts = aj.SimOptions(horizon=args.horizon, save_every=None, precision=prec)
                b = run_batch(sc, opts, take(ini, B_max))
                t_run, ts = median_time(lambda: run_batch(sc, opts, take(ini, B_max)),
                                        args.repeats)
                sps = B_max * opts.n_steps / t_run
                key = f"{prec} B={B_max} auto-chunk {b.info['chunk']}"
                out["batch"][key] = dict(steps_per_s=sps, ns_per_traj_step=1e9 / sps,
                                         compile_s=b.info["compile_s"], run_s=t_run,
                                         devices=b.info["devices"], peak_rss_mib=rss_mib(),
                                         repeats_s=ts)
                batches[(prec, "auto")] = (b, t_run)
                print(f"batch {key}: {sps:.3g} traj-steps/s ({1e9 / sps:.0f} ns each), run "
                      f"{t_run:.2f} s", flush=True)

    # --- FLOPs ------------------------------------------------------------------------
    if "flops" not in skip:
        out["flops"] = {}
        B = min(1024, B_max)
        for prec in precisions:
            dt = jnp.dtype(prec)
            scc = cast(sc, dt)
            # z = (q, plant_state, controller_state): the nominal plant and the paper's
            # controller carry no state of their own
            z = (jax.tree.map(lambda a: jnp.asarray(np.asarray(a)[:B], dt), ini), (), ())
            ctrl = aj.PaperController("transition")
            cp = cast(ctrl.default_params(sc), dt)
            f = jax.jit(jax.vmap(lambda t, z_: aj.closed_loop_rhs(t, z_, scc, aj.NominalPlant(
                scc.vehicle), ctrl, cp)[0], in_axes=(None, 0)))
            ca = f.lower(jnp.asarray(0.0, dt), z).compile().cost_analysis()
            ca = ca[0] if isinstance(ca, (list, tuple)) else ca
            flops = float(ca.get("flops", float("nan"))) / B * 4  # 4 RK4 stages
            trans = float(ca.get("transcendentals", 0.0)) / B * 4
            rec = dict(flop_per_traj_step=flops, transcendentals_per_traj_step=trans)
            if (prec, B_max) in batches:
                b, t_run = batches[(prec, B_max)]
                sps = B_max * b.info["n_steps"] / t_run
                rec["achieved_gflops"] = flops * sps / 1e9
            # elementwise probe on 2^16 elements (cache-resident): 64 dependent FMAs and 16
            # dependent sines per element, unrolled so that XLA fuses them into one loop
            x = jnp.linspace(0.1, 1.0, 1 << 16, dtype=dt)

            def fma(y):
                for _ in range(64):
                    y = y * 0.999 + 0.001
                return y

            def sins(y):
                for _ in range(16):
                    y = jnp.sin(y) + 0.5
                return y

            for name, fn, per in (("fma", fma, 64 * 2), ("sin", sins, 16)):
                g = jax.jit(fn)
                jax.block_until_ready(g(x))
                t, _ = median_time(lambda: jax.block_until_ready(g(x)), 5)
                rec[f"probe_{name}_g_per_s"] = x.size * per / t / 1e9
            out["flops"][prec] = rec
            print(f"FLOP {prec}: {flops:.0f} FLOP + {trans:.0f} transcendentals per "
                  f"trajectory-step (XLA cost analysis, 4 vector-field evaluations); achieved "
                  f"{rec.get('achieved_gflops', float('nan')):.2f} GFLOP/s; probe: FMA "
                  f"{rec['probe_fma_g_per_s']:.2f} GFLOP/s, sin {rec['probe_sin_g_per_s']:.3f} "
                  f"G/s (one device)", flush=True)

    out["load_avg_end"] = os.getloadavg()
    out["peak_rss_mib"] = rss_mib()
    print(f"load average at end: {os.getloadavg()}; peak RSS {rss_mib():.0f} MiB")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1, default=float)


if __name__ == "__main__":
    main()
