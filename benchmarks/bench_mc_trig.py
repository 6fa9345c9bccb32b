"""``auvjax montecarlo`` of the paper (150 s, default float32) with each trig mode.

Runs ``python -m auvjax montecarlo --scenario paper --n N --no-figures --no-progress``
in a fresh process per ``AUVJAX_TRIG`` mode (``library``: XLA's sin/cos/atan2;
``auto``: the default), the compile cache off so that compilation is included, and
stores the wall time, the child's CPU time and the job's own summary (throughput,
compile time, peak RSS). The issue's target is N = 10,000: <= 45 s wall, <= 1 GiB.

Usage: ``python benchmarks/bench_mc_trig.py [--n 10000] [--modes library,auto]``;
writes ``benchmarks/results/mc_trig.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--modes", default="library,auto")
    ap.add_argument("--out", default=os.path.join(HERE, "results", "mc_trig.json"))
    args = ap.parse_args()
    res = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                       "processor": platform.processor(), "loadavg_start": os.getloadavg()},
           "n": args.n, "runs": {}}
    for mode in args.modes.split(","):
        out = tempfile.mkdtemp(prefix="auvjax-bench-mc-")
        env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
        env.update(AUVJAX_TRIG=mode, AUVJAX_CACHE_DIR="off",
                   PYTHONPATH=ROOT + os.pathsep + env.get("PYTHONPATH", ""))
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "auvjax", "montecarlo", "--scenario", "paper",
                        "--n", str(args.n), "--no-figures", "--no-progress", "--out", out],
                       env=env, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        with open(os.path.join(out, "summary.json")) as fh:
            summary = json.load(fh)
        res["runs"][mode] = {"wall_s": wall,
                             "cpu_s": (after.ru_utime - before.ru_utime)
                             + (after.ru_stime - before.ru_stime),
                             "max_rss_mib": after.ru_maxrss / 1024.0, "summary": summary}
        print(mode, json.dumps({k: v for k, v in res["runs"][mode].items() if k != "summary"}),
              flush=True)
    res["machine"]["loadavg_end"] = os.getloadavg()
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(res, fh, indent=1)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
