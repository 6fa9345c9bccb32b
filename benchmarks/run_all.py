"""Run the published benchmarks, store their results, and regenerate the published tables.

    python benchmarks/run_all.py --out benchmarks/results            # the default set
    python benchmarks/run_all.py --out benchmarks/results --only baselines,simulate
    python benchmarks/run_all.py --out /tmp/smoke --quick            # smoke size (CI)
    python benchmarks/run_all.py --out benchmarks/results --docs-only  # tables from stored results

Sections (``--only``; default: baselines, simulate, montecarlo):

- ``baselines``: auvjax float64 and float32 (float64 only with ``--quick``) batches
  over the paper's 150 s (``--horizon``; NumPy over ``--numpy-steps`` steps)
  (``auvjax.run_batch``, all devices,
  one chunk) side by side with the vectorised NumPy loop, the Numba loop and
  ``solve_ivp`` (``numpy_baseline.py``, ``numba_baseline.py``, ``scipy_baseline.py``),
  each checked against auvjax's trajectory first (``baseline_check.py``). Each repeat
  times every implementation once, one after the other, so the ratios are taken within
  a repeat; the tables give medians and the min-max spread.
- ``horizon``: the Numba loop over the first 10 s against the whole 150 s run.
- ``simulate``: wall time of ``auvjax simulate`` (the paper, 150 s), three runs in a row.
- ``montecarlo``: ``auvjax montecarlo --n 10000`` (150 s, default precision): wall time
  with its default figures and with ``--no-figures`` (three pairs, medians), compile,
  throughput, peak RSS.
- ``core``: ``bench_core.py`` (single run, compile, gradient).
- ``envelope``: ``envelope.py --n 10000`` (writes results/envelope.{json,png} itself).
- ``cli``: ``bench_cli.py`` (``auvjax simulate`` without and with the compilation
  cache), its JSON stored whole.
- ``tune``: ``auvjax tune`` with its defaults (only when named: ``--only tune``).

Each section writes ``OUT/run_all/<section>.json`` with the machine it ran on (CPU
model, cores, load average at start and end, JAX version and devices, the device kind
on a GPU, the commit). Then ``OUT/run_all/summary.md`` and the tables between the
``<!-- run_all:NAME -->`` markers of ``benchmarks/README.md`` and ``README.md`` are
rewritten from every stored section result (``--docs ROOT`` chooses the tree). A
smoke-size (``--quick``) result reaches the documents only when ``--docs`` is given.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
if __name__ == "__main__":  # run as a script: this tree's auvjax, ahead of an installed copy
    sys.path.insert(0, ROOT)  # (imported by the tests, it leaves their sys.path alone)

DEFAULT_SECTIONS = ("baselines", "simulate", "montecarlo")
from run_all_docs import ALL_SECTIONS, machine_line, write_docs  # noqa: E402


# --- the machine ---------------------------------------------------------------------
def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def _git(*args) -> str:
    try:
        return subprocess.run(["git", "-C", ROOT, *args], capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def machine() -> dict:
    """The machine and software a result was measured with."""
    import jax
    import numpy as np

    import inspect

    import auvjax

    devs = jax.devices()
    rec = dict(auvjax_path=os.path.dirname(inspect.getfile(auvjax)), cpu_model=_cpu_model(), cpu_count=os.cpu_count(),
               usable_cores=len(os.sched_getaffinity(0)), load_avg_start=os.getloadavg(),
               platform=platform.platform(), python=platform.python_version(),
               jax=jax.__version__, numpy=np.__version__,
               devices=[str(d) for d in devs], device_platform=devs[0].platform,
               device_kind=devs[0].device_kind, commit=_git("rev-parse", "--short", "HEAD"),
               dirty=bool(_git("status", "--porcelain", "--untracked-files=no")),
               date_utc=datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M"))
    for mod in ("numba", "scipy"):
        try:
            rec[mod] = __import__(mod).__version__
        except ImportError:
            rec[mod] = None
    return rec


def spread(xs) -> dict:
    xs = list(xs)
    return dict(median=statistics.median(xs), min=min(xs), max=max(xs), n=len(xs))


# --- baselines -----------------------------------------------------------------------
def _timed(fn):
    c0, t0 = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def section_baselines(a) -> dict:
    import numpy as np

    import auvjax as aj
    import baseline_check as bc
    import baseline_model as bm
    import numpy_baseline as npb

    try:
        import numba_baseline as nbb
    except ImportError:
        nbb = None
    try:
        import scipy_baseline as spb
    except ImportError:
        spb = None
    q = a.quick
    sizes = [256] if q else [int(s) for s in a.sizes.split(",")]
    horizon = 0.5 if q else a.horizon
    check_h = 5.0 if q else 150.0
    repeats = 1 if q else a.repeats
    res = dict(horizon_s=horizon, check_horizon_s=check_h, repeats=repeats, sizes=sizes,
               numpy_steps=a.numpy_steps, checks={}, batch={}, ratios={})
    # 1. every baseline reproduces auvjax's trajectory, or nothing is timed
    runs = {"numpy": npb.simulate_batch}
    if nbb is not None:
        runs["numba"] = nbb.simulate_batch
    precs = ("float64",) if q else ("float64", "float32")
    for name, sim in runs.items():
        for prec in precs:
            tol = bc.RK4_TOL if prec == "float64" else bc.F32_TOL
            run = lambda q0, p, dt, n, se, sim=sim, prec=prec: sim(q0, p, dt, n, se, dtype=prec)[1]
            key = f"{name} {prec}"
            try:
                rec = bc.check_baseline(key, run, horizon=check_h, tol=tol, precision=prec)
            except bc.BaselineMismatch as exc:  # recorded, and this one is not timed
                print(f"check {key} FAILED: {exc}", flush=True)
                res["checks"][key] = dict(name=key, passed=False, error=str(exc))
                continue
            res["checks"][key] = rec
            print(f"check {key}: max position difference from auvjax {prec} "
                  f"{rec['max_position_difference_m']:.2e} m over {check_h:g} s (tolerance "
                  f"{rec['tolerance_m']:g} m)", flush=True)
    res["numba_threads"] = nbb.threads() if nbb is not None else None
    sc = bc.scenario()
    p = bm.params(sc)
    n_steps = round(horizon / bc.DT)
    # 2. throughput side by side
    for B in sizes:
        q0 = bc.initial_states(B)
        ini = bc.as_state(q0)
        impls = {}
        for prec in precs:
            opts = aj.SimOptions(horizon=horizon, save_every=None, precision=prec)
            b = aj.run_batch(sc, opts, ini, chunk=B)  # compile
            bad = int(np.sum(b.diverged))
            res.setdefault("auvjax_compile_s", {})[f"{prec} B={B}"] = b.info["compile_s"]
            res.setdefault("auvjax_devices", b.info["devices"])
            if bad:
                raise RuntimeError(f"auvjax {prec}: {bad} runs diverged in the benchmark batch")
            impls[f"auvjax {prec}"] = (
                lambda opts=opts: aj.run_batch(sc, opts, ini, chunk=B), n_steps)
        np_steps = 10 if q else a.numpy_steps
        for prec in precs:
            if nbb is not None:
                nbb.simulate_batch(q0, p, bc.DT, 2, dtype=prec)  # compile
                if not res["checks"].get(f"numba {prec}", {}).get("passed"):
                    continue
                impls[f"numba {prec}"] = (
                    lambda prec=prec: nbb.simulate_batch(q0, p, bc.DT, n_steps, dtype=prec),
                    n_steps)
        for prec in precs:
            if not res["checks"].get(f"numpy {prec}", {}).get("passed"):
                continue
            impls[f"numpy {prec}"] = (
                lambda prec=prec: npb.simulate_batch(q0, p, bc.DT, np_steps, dtype=prec), np_steps)
        rec = {k: dict(steps=s, wall_s=[], cpu_s=[]) for k, (_, s) in impls.items()}
        for rep in range(repeats):
            for name, (fn, steps) in impls.items():
                _, wall, cpu = _timed(fn)
                rec[name]["wall_s"].append(wall)
                rec[name]["cpu_s"].append(cpu)
                print(f"B={B} repeat {rep}: {name:14s} {B * steps / wall / 1e6:6.3f} M "
                      f"traj-steps/s ({wall:.2f} s wall, {cpu:.2f} s CPU)", flush=True)
        for name, r in rec.items():
            r["steps_per_s"] = spread(B * r["steps"] / w for w in r["wall_s"])
            r["cpu_steps_per_s"] = spread(B * r["steps"] / c for c in r["cpu_s"])
        res["batch"][str(B)] = rec
        # ratios within each repeat
        rat = {}
        rate = lambda k, i: B * rec[k]["steps"] / rec[k]["wall_s"][i]
        for num in ("auvjax float64", "auvjax float32"):
            for den in (k for k in rec if not k.startswith("auvjax")):
                if num in rec:
                    rat[f"{num} / {den}"] = spread(rate(num, i) / rate(den, i)
                                                   for i in range(repeats))
        res["ratios"][str(B)] = rat
        for k, v in rat.items():
            print(f"B={B}: {k} = {v['median']:.2f}x ({v['min']:.2f}-{v['max']:.2f})", flush=True)
    # 3. solve_ivp, one trajectory at a time, against the batched float64 per trajectory
    if spb is not None:
        ivp = spb.measure(horizon=check_h, repeats=repeats, k=1)
        B0 = sizes[0]
        r64 = res["batch"][str(B0)]["auvjax float64"]
        n_ivp = round(check_h / bc.DT)
        per_traj = [w / B0 * n_ivp / r64["steps"] for w in r64["wall_s"]]
        ivp["auvjax_float64_per_trajectory_s"] = spread(per_traj)
        ivp["auvjax_batch"] = B0
        ivp["ratio"] = ivp["wall_s"] / statistics.median(per_traj)
        res["solve_ivp"] = ivp
        r0 = ivp["runs"][0]
        print(f"solve_ivp: {ivp['wall_s']:.3f} s per {check_h:g} s run ({r0['nfev']} RHS "
              f"evaluations, {r0['us_per_rhs']:.0f} us each); auvjax float64 at B={B0}: "
              f"{statistics.median(per_traj) * 1e3:.2f} ms per trajectory -> "
              f"{ivp['ratio']:.0f}x", flush=True)
    return res


def section_horizon(a) -> dict:
    """Numba's cost per step over the first 10 seconds against the whole
    150 s run (one run each, B = the first size): its scalar branches skip a few
    transcendentals once sat() clips in (29) and once psi_e ~ psi_los (the series of
    sinc), so a short window may understate it; auvjax and NumPy compute every branch."""
    import numba_baseline as nbb

    import baseline_check as bc
    import baseline_model as bm

    B = 256 if a.quick else int(a.sizes.split(",")[0])
    q0, p = bc.initial_states(B), bm.params(bc.scenario())
    out = {}
    for prec in ("float64", "float32"):
        nbb.simulate_batch(q0, p, bc.DT, 2, dtype=prec)  # compile
        rec = {}
        for h in ((0.5, 5.0) if a.quick else (10.0, 150.0)):
            n = round(h / bc.DT)
            _, wall, cpu = _timed(lambda: nbb.simulate_batch(q0, p, bc.DT, n, dtype=prec))
            rec[f"{h:g}"] = dict(wall_s=wall, cpu_s=cpu, steps_per_s=B * n / wall,
                                 cpu_steps_per_s=B * n / cpu)
            print(f"numba {prec} B={B} over {h:g} s: {B * n / wall / 1e6:.3f} M traj-steps/s "
                  f"({B * n / cpu / 1e6:.3f} per CPU-second)", flush=True)
        out[prec] = rec
    return dict(B=B, runs=out)


# --- command-line sections (subprocesses) ---------------------------------------------
def _run_cmd(cmd, env=None, cwd=ROOT) -> dict:
    """Run ``cmd``; wall time and the peak RSS of the child [MiB]."""
    print("$", " ".join(cmd), flush=True)
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        sys.stderr.write(proc.stdout[-4000:] + proc.stderr[-4000:])
        raise RuntimeError(f"{' '.join(cmd)} failed with status {proc.returncode}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    return dict(cmd=cmd, wall_s=wall, peak_rss_mib=max(after, before) / 1024.0,
                peak_rss_is_upper_bound=after == before,
                stdout_tail=proc.stdout[-1500:], stderr_tail=proc.stderr[-1500:])


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = ROOT + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("MPLBACKEND", "Agg")
    return env


def section_simulate(a) -> dict:
    out = tempfile.mkdtemp(prefix="run_all_sim_")
    cmd = [sys.executable, "-m", "auvjax", "simulate", "--out", out]
    if a.quick:
        cmd += ["--set", "sim.horizon=2.0"]
    runs = [_run_cmd(cmd, _env()) for _ in range(1 if a.quick else 3)]
    return dict(horizon_s=2.0 if a.quick else 150.0, runs=runs,
                wall_s=[r["wall_s"] for r in runs],
                note="consecutive runs of the same command: the first may compile, "
                     "the later ones may reuse a persistent compilation cache")


def section_montecarlo(a) -> dict:
    """The command with its default figures and with ``--no-figures``, alternately
    (three pairs): the medians, and the figures' cost as the median of the pairs'
    differences (a pair runs back to back, so the machine's load is shared)."""
    n = 64 if a.quick else a.mc_n
    base = [sys.executable, "-m", "auvjax", "montecarlo", "--n", str(n), "--seed", "0",
            "--no-progress"]
    if a.quick:
        base += ["--set", "sim.horizon=2.0"]
    pairs, summaries = [], []
    for _ in range(1 if a.quick else 3):
        pair = {}
        for kind, extra in (("figures", []), ("no_figures", ["--no-figures"])):
            out = tempfile.mkdtemp(prefix="run_all_mc_")
            r = _run_cmd(base + extra + ["--out", out], _env())
            with open(os.path.join(out, "summary.json")) as fh:
                summaries.append(json.load(fh))
            pair[kind] = dict(wall_s=r["wall_s"], peak_rss_mib=r["peak_rss_mib"],
                              job_figures_s=summaries[-1].get("figures_s"), cmd=r["cmd"])
        pairs.append(pair)
    med = statistics.median
    s = summaries[0]
    keep = ("n", "precision", "devices", "compile_s", "wall_s", "throughput_steps_per_s",
            "peak_rss_mib", "status_counts", "horizon", "dt", "chunk")
    return dict(n=n, pairs=pairs,
                command_wall_s=med([p["figures"]["wall_s"] for p in pairs]),
                no_figures_wall_s=med([p["no_figures"]["wall_s"] for p in pairs]),
                figures_cost_s=med([p["figures"]["wall_s"] - p["no_figures"]["wall_s"]
                                    for p in pairs]),
                child_peak_rss_mib=max(p["figures"]["peak_rss_mib"] for p in pairs),
                summary={k: s.get(k) for k in keep}, cmd=pairs[0]["figures"]["cmd"])


def section_core(a) -> dict:
    path = os.path.join(tempfile.mkdtemp(prefix="run_all_core_"), "core.json")
    cmd = [sys.executable, os.path.join(HERE, "bench_core.py"), "--repeats",
           str(a.repeats), "--skip-autodiff-grad", "--out", path]
    r = _run_cmd(cmd, _env())
    with open(path) as fh:
        return dict(result=json.load(fh), wall_s=r["wall_s"], cmd=r["cmd"])


def section_envelope(a) -> dict:
    cmd = [sys.executable, os.path.join(HERE, "envelope.py"), "--n", str(a.mc_n),
           "--out", tempfile.mkdtemp(prefix="run_all_env_")]
    r = _run_cmd(cmd, _env())
    with open(os.path.join(HERE, "results", "envelope.json")) as fh:
        return dict(result=json.load(fh), wall_s=r["wall_s"], cmd=r["cmd"])


def section_tune(a) -> dict:
    out = tempfile.mkdtemp(prefix="run_all_tune_")
    cmd = [sys.executable, "-m", "auvjax", "tune", "--out", out, "--no-progress",
           "--no-figures"]
    if a.quick:
        cmd += ["--steps", "2", "--batch", "4", "--set", "tuning.horizon=2.0"]
    r = _run_cmd(cmd, _env())
    with open(os.path.join(out, "report.json")) as fh:
        rep = json.load(fh)
    with open(os.path.join(out, "gains.json")) as fh:
        gains = json.load(fh)
    return dict(wall_s=r["wall_s"], peak_rss_mib=r["peak_rss_mib"], report=rep,
                gains=gains.get("values"), cmd=r["cmd"])


def _script(script, args) -> dict:
    """Run ``benchmarks/<script> ARGS --out FILE`` (this tree on the path); its JSON."""
    path = os.path.join(tempfile.mkdtemp(prefix="run_all_"), "out.json")
    r = _run_cmd([sys.executable, os.path.join(HERE, script), *args, "--out", path], _env())
    with open(path) as fh:
        return dict(result=json.load(fh), wall_s=r["wall_s"], cmd=r["cmd"])


def section_cli(a) -> dict:
    """``bench_cli.py``: ``auvjax simulate`` without the cache, then twice with it."""
    return _script("bench_cli.py", ["--repeats", "1" if a.quick else str(a.repeats)])


SECTIONS = dict(baselines=section_baselines, horizon=section_horizon, cli=section_cli,
                simulate=section_simulate, montecarlo=section_montecarlo, core=section_core,
                envelope=section_envelope, tune=section_tune)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog=__doc__)
    ap.add_argument("--out", default=os.path.join(HERE, "results"))
    ap.add_argument("--quick", action="store_true", help="smoke size (seconds, not minutes)")
    ap.add_argument("--only", default=None, help=f"comma list of: {', '.join(ALL_SECTIONS)}")
    ap.add_argument("--sizes", default="4096", help="batch sizes of the baselines "
                    "(e.g. 4096,16384)")
    ap.add_argument("--horizon", type=float, default=150.0,
                    help="horizon of the timed auvjax and Numba batches [s]: the paper's "
                         "150 s by default (the Numba loop runs faster late in a run, "
                         "section horizon); the checks use 150 s")
    ap.add_argument("--numpy-steps", type=int, default=200, help="steps of the timed NumPy runs")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--mc-n", type=int, default=10000, help="runs of montecarlo / envelope")
    ap.add_argument("--docs", default=None,
                    help="tree whose README.md and benchmarks/README.md are rewritten "
                         "(default: this repository, except with --quick)")
    ap.add_argument("--docs-only", action="store_true",
                    help="only rewrite the tables from the stored results")
    a = ap.parse_args(argv)
    names = DEFAULT_SECTIONS if a.only is None else tuple(filter(None, a.only.split(",")))
    bad = [n for n in names if n not in SECTIONS]
    if bad:
        ap.error(f"--only: unknown section(s) {bad}; choose from {', '.join(ALL_SECTIONS)}")
    docs = a.docs if a.docs is not None else (None if a.quick else ROOT)
    os.makedirs(os.path.join(a.out, "run_all"), exist_ok=True)
    if not a.docs_only:
        import auvjax as aj
        from auvjax.batch import default_cpu_devices

        aj.set_cpu_devices(default_cpu_devices())  # the montecarlo layout
        import jax

        jax.config.update("jax_enable_x64", True)
        for name in names:
            mach = machine()
            print(f"== {name} ==  {machine_line(mach)}", flush=True)
            t0 = time.perf_counter()
            result = SECTIONS[name](a)
            mach["load_avg_end"] = os.getloadavg()
            rec = dict(section=name, quick=a.quick, machine=mach, result=result,
                       section_wall_s=time.perf_counter() - t0)
            with open(os.path.join(a.out, "run_all", f"{name}.json"), "w") as fh:
                json.dump(rec, fh, indent=1, default=float)
    for path in write_docs(a.out, docs, allow_quick=a.docs is not None):
        print(f"rewrote the tables of {path}")
    print(f"results in {os.path.join(a.out, 'run_all')}")


if __name__ == "__main__":
    main()
