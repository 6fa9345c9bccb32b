"""The inputs of issue 29 that used to crash, hang or run for days: each must now get one
line and exit status 2 within 5 s (the two legitimate but huge ones after the estimate,
without ``--yes``). Each command runs as a user would start it (``python -m auvjax``, a
fresh process: imports included), and its wall time, status and stderr are stored.

    python benchmarks/bench_refusals.py --out benchmarks/results/refusals.json
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from machine import machine  # noqa: E402

ROOT = HERE.parent
SMALL = ["--set", "sim.horizon=2.0", "--no-figures", "--no-progress", "--cpu-devices", "1"]


def _env() -> dict:
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _auvjax(args, **kw):
    return [sys.executable, "-m", "auvjax", *args]


def _time(args) -> dict:
    t0 = time.perf_counter()
    p = subprocess.run(_auvjax(args), env=_env(), capture_output=True, text=True, timeout=120)
    wall = time.perf_counter() - t0
    lines = p.stderr.strip().splitlines()
    return dict(cmd="auvjax " + " ".join(args), rc=p.returncode, wall_s=wall,
                stderr_lines=len(lines), line=lines[-1] if lines else "",
                traceback="Traceback" in p.stderr)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(HERE / "results" / "refusals.json"))
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_refusals_"))
    batch = tmp / "mc"
    subprocess.run(_auvjax(["montecarlo", "--n", "8", *SMALL, "--out", str(batch)]),
                   env=_env(), check=True, capture_output=True)
    (tmp / "blocked" / "summary.json").mkdir(parents=True)  # a file that cannot be written
    cases = {
        "simulate sim.horizon=1e7": ["simulate", "--set", "sim.horizon=1e7", "--out",
                                     str(tmp / "s1")],
        "simulate sim.dt=1e-6": ["simulate", "--set", "sim.dt=1e-6", "--out", str(tmp / "s2")],
        "montecarlo --n 1e9": ["montecarlo", "--n", "1000000000", "--out", str(tmp / "m1")],
        "montecarlo --n 10 sim.horizon=1e9": ["montecarlo", "--n", "10", "--set",
                                              "sim.horizon=1e9", "--out", str(tmp / "m2")],
        "montecarlo --seed 99999999999999999999": ["montecarlo", "--seed",
                                                   "99999999999999999999", "--out",
                                                   str(tmp / "m3")],
        "an output file that cannot be written": ["simulate", "--out", str(tmp / "blocked")],
        "animate --runs beyond the batch": ["animate", "--from", str(batch), "--runs", "9",
                                            "--out", str(tmp / "a.gif")],
        "animate --from beside --scenario": ["animate", "--from", str(batch), "--scenario",
                                             "circle", "--out", str(tmp / "b.gif")],
        "simulate --scenario ''": ["simulate", "--scenario", "", "--out", str(tmp / "s3")],
    }
    results = {name: _time(args) for name, args in cases.items()}
    # two montecarlo commands on one --out: the second, started while the first runs
    out = tmp / "shared"
    first = subprocess.Popen(_auvjax(["montecarlo", "--n", "100000", "--no-progress",
                                      "--out", str(out)]), env=_env(),
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        t0 = time.monotonic()
        while not (out / ".auvjax.lock").exists() and time.monotonic() - t0 < 60:
            time.sleep(0.05)
        results["a second montecarlo on the same --out"] = _time(
            ["montecarlo", "--n", "10", "--out", str(out)])
    finally:
        first.kill()
        first.wait()
    ok = all(r["rc"] == 2 and r["stderr_lines"] == 1 and not r["traceback"]
             and r["wall_s"] < 5.0 for r in results.values())
    record = dict(results=results, all_one_line_exit_2_under_5_s=ok, machine=machine(),
                  note="each a fresh `python -m auvjax` process (interpreter and JAX imports "
                       "included); one run each")
    Path(a.out).parent.mkdir(parents=True, exist_ok=True)
    Path(a.out).write_text(json.dumps(record, indent=2) + "\n")
    for name, r in results.items():
        print(f"{r['wall_s']:5.2f} s  rc {r['rc']}  {name}: {r['line'][:110]}")
    print("all one line, exit 2, under 5 s:", ok, "->", a.out)


if __name__ == "__main__":
    main()
