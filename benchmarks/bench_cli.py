"""Wall time of ``auvjax simulate --scenario paper`` with and without the compile cache.

Runs the command line in fresh processes: ``--repeats`` times with the cache off
(``AUVJAX_CACHE_DIR=off``), then once into an empty cache directory (the first run,
which fills it) and ``--repeats`` times again with it (the second and later runs).
For each it records the wall time, the CPU time (user + system, of the child) and
the ``wall``/``compile`` the command itself reports in ``summary.json``; with
``--no-figures`` too, to show what the figures cost. The load average is recorded
before and after: on a shared machine the CPU time is the steadier figure.

Usage: ``python benchmarks/bench_cli.py [--repeats 3]``; writes
``benchmarks/results/cli.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def _run(env, out, extra=()):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "auvjax", "simulate", "--scenario", "paper",
                    "--out", out, *extra], env=env, cwd=ROOT, check=True,
                   stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    with open(os.path.join(out, "summary.json")) as fh:
        s = json.load(fh)
    return {"wall_s": wall, "cpu_s": cpu, "sim_wall_s": s["wall_time_s"],
            "sim_compile_s": s["compile_time_s"]}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", default=os.path.join(HERE, "results", "cli.json"))
    args = ap.parse_args()
    tmp = tempfile.mkdtemp(prefix="auvjax-bench-cli-")
    base = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    base["PYTHONPATH"] = ROOT + os.pathsep + base.get("PYTHONPATH", "")
    off = dict(base, AUVJAX_CACHE_DIR="off")
    on = dict(base, AUVJAX_CACHE_DIR=os.path.join(tmp, "cache"))
    res = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                       "processor": platform.processor(), "loadavg_start": os.getloadavg()},
           "command": "python -m auvjax simulate --scenario paper --out DIR"}
    try:
        out = os.path.join(tmp, "out")
        res["no_cache"] = [_run(off, out) for _ in range(args.repeats)]
        res["first_with_cache"] = _run(on, out)
        res["second_with_cache"] = [_run(on, out) for _ in range(args.repeats)]
        res["second_with_cache_no_figures"] = [_run(on, out, ("--no-figures",))
                                               for _ in range(args.repeats)]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    res["machine"]["loadavg_end"] = os.getloadavg()
    summary = {}
    for k in ("no_cache", "second_with_cache", "second_with_cache_no_figures"):
        summary[k] = {m: statistics.median(r[m] for r in res[k]) for m in res[k][0]}
    summary["first_with_cache"] = res["first_with_cache"]
    res["summary"] = summary
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(res, fh, indent=1)
    print(json.dumps(summary, indent=1))
    print("wrote", args.out)


if __name__ == "__main__":
    main()
