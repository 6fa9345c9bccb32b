"""The tables of ``run_all.py``: markdown from the stored section results, and the
rewrite of the blocks between ``<!-- run_all:NAME -->`` and ``<!-- /run_all:NAME -->``
in ``benchmarks/README.md`` and ``README.md``."""

from __future__ import annotations

import json
import os
import re

ALL_SECTIONS = ("baselines", "horizon", "simulate", "montecarlo", "core", "envelope",
                "tune", "cli")


# --- tables ----------------------------------------------------------------------------
def _e(x) -> str:
    """``1e-6`` rather than ``1e-06``."""
    m, e = f"{x:.0e}".split("e")
    return f"{m}e{int(e)}"


def _m(x, unit=1e6, fmt="{:.3f}"):
    return fmt.format(x["median"] / unit)


def machine_line(mach) -> str:
    end = mach.get("load_avg_end")
    end = f", at the end {end[0]:.1f}" if end else ""
    return (f"{mach['cpu_model']}, {mach['usable_cores']} cores, load average at start "
            f"{mach['load_avg_start'][0]:.1f}{end}; JAX {mach['jax']} on {len(mach['devices'])} "
            f"{mach['device_platform']} device(s) ({mach['device_kind']}); commit "
            f"{mach['commit']}{' (dirty)' if mach['dirty'] else ''}, {mach['date_utc']} UTC")


def _link(name: str) -> str:
    """The Markdown link to the stored result ``results/run_all/<name>.json``."""
    return f"[`results/run_all/{name}.json`](results/run_all/{name}.json)"


def table_baselines(r) -> str:
    res, mach = r["result"], r["machine"]
    lines = [f"Measured by `python benchmarks/run_all.py --only baselines` "
             f"({_link('baselines')}) on "
             f"{machine_line(mach)}. Trajectory-steps per second (one RK4 step of one "
             f"run), median of {res['repeats']} repeats (min-max in brackets); auvjax and "
             f"Numba over a {res['horizon_s']:g} s horizon, NumPy over "
             f"{res['numpy_steps']} steps (its cost per step does not depend on the "
             f"horizon); compile excluded. auvjax: `run_batch`, one chunk, on "
             f"{res.get('auvjax_devices')} device(s); Numba: {res.get('numba_threads')} "
             f"threads; NumPy: one thread. The ratios are taken within each repeat.", "",
             "The last column divides by the process's CPU time (all its threads) instead "
             "of the wall time: a view of the work done that depends less on the load of "
             "this shared machine.", "",
             "| B | implementation | M traj-steps/s | auvjax float64 / it | auvjax float32 / it "
             "| M traj-steps per CPU-second |", "|---|---|---|---|---|---|"]
    for B, rec in res["batch"].items():
        rat = res["ratios"][B]
        for name, x in rec.items():
            s, c = x["steps_per_s"], x["cpu_steps_per_s"]
            cols = []
            for num in ("auvjax float64", "auvjax float32"):
                k = f"{num} / {name}"
                cols.append(f"{rat[k]['median']:.2f}× ({rat[k]['min']:.2f}-{rat[k]['max']:.2f})"
                            if k in rat else "")
            lines.append(f"| {B} | {name} | {_m(s)} ({s['min'] / 1e6:.3f}-{s['max'] / 1e6:.3f}) "
                         f"| {cols[0]} | {cols[1]} | {_m(c)} |")
    lines += ["", "Before timing, each baseline's trajectory was checked against auvjax's at "
              "the same precision (same runs; in float32 round-off differs from step to step "
              "between any two implementations, so the check there is loose, and both are "
              "compared with auvjax float64 as well):", "",
              "| baseline | runs | horizon | largest position difference from auvjax | "
              "tolerance | from auvjax float64 (auvjax's own) |", "|---|---|---|---|---|---|"]
    for name, c in res["checks"].items():
        if not c.get("passed"):
            lines.append(f"| {name} | | | FAILED, not timed: {c.get('error', '')} | | |")
            continue
        f64 = (f"{c['vs_auvjax_float64_m']:.1e} m ({c['auvjax_vs_auvjax_float64_m']:.1e} m)"
               if "vs_auvjax_float64_m" in c else "")
        lines.append(f"| {name} | {c['runs']} | {c['horizon_s']:g} s | "
                     f"{c['max_position_difference_m']:.1e} m | {c['tolerance_m']:g} m | {f64} |")
    if "solve_ivp" in res:
        v = res["solve_ivp"]
        r0 = v["runs"][0]
        pt = v["auvjax_float64_per_trajectory_s"]
        lines += ["", f"`solve_ivp` ({v['method']}, rtol {_e(v['rtol'])}, atol {_e(v['atol'])}, "
                  f"plain-float right-hand side), one {v['horizon_s']:g} s run at a time, "
                  f"median of {v['repeats']}:", "",
                  "| | time per trajectory | RHS evaluations | final position vs DOP853 "
                  "(rtol 1e-11) |", "|---|---|---|---|",
                  f"| solve_ivp RK45 | {v['wall_s'] * 1e3:.0f} ms | {r0['nfev']} "
                  f"({r0['us_per_rhs']:.0f} µs each) | {r0['final_position_vs_dop853_m']:.1e} m |",
                  f"| auvjax float64, batch of {v['auvjax_batch']} (RK4, dt 0.01 s) | "
                  f"{pt['median'] * 1e3:.2f} ms ({pt['min'] * 1e3:.2f}-{pt['max'] * 1e3:.2f}) | "
                  f"4 per step | {r0['auvjax_final_position_vs_dop853_m']:.1e} m |", "",
                  f"auvjax per trajectory: {v['ratio']:.0f}× faster than `solve_ivp` "
                  f"(the batch's time per trajectory-step times the "
                  f"{round(v['horizon_s'] / 0.01)} steps of the run). RK45 and auvjax "
                  f"differ by {r0['final_position_vs_auvjax_m']:.1e} m at the end."]
    lines += ["", *targets(res)]
    return "\n".join(lines)


#: The speed targets of issue 14: (ratio key, target, what).
TARGETS = (
    ("auvjax float64 / numpy float64", 5.0, "float64 batch / vectorised NumPy float64"),
    ("auvjax float32 / numpy float64", 10.0, "float32 batch / vectorised NumPy float64"),
    ("auvjax float32 / numpy float32", 10.0, "float32 batch / vectorised NumPy float32"),
    ("auvjax float64 / numba float64", 1.5, "float64 batch / Numba float64, both cores"),
    ("auvjax float32 / numba float32", 1.5, "float32 batch / Numba float32, both cores"),
)


def targets(res) -> list:
    """The speed targets against the measured medians, at B = 4096 if measured."""
    B = "4096" if "4096" in res["ratios"] else next(iter(res["ratios"]))
    rat = res["ratios"][B]
    out = [f"Speed targets (issue 14) at B = {B}, medians of the within-repeat ratios:", "",
           "| target | measured | met |", "|---|---|---|"]
    for key, goal, what in TARGETS:
        if key in rat:
            m = rat[key]["median"]
            out.append(f"| {what} ≥ {goal:g}× | {m:.2f}× | {'yes' if m >= goal else 'no'} |")
    if "solve_ivp" in res:
        m = res["solve_ivp"]["ratio"]
        out.append(f"| float64 batch per 150 s trajectory / `solve_ivp` ≥ 50× | {m:.0f}× | "
                   f"{'yes' if m >= 50 else 'no'} |")
    return out


def table_horizon(r) -> str:
    res = r["result"]
    parts = []
    for prec, rec in res["runs"].items():
        (h0, a), (h1, b) = list(rec.items())
        parts.append(f"{prec}: {a['steps_per_s'] / 1e6:.3f} M traj-steps/s over the first "
                     f"{h0} s, {b['steps_per_s'] / 1e6:.3f} M over {h1} s "
                     f"({b['cpu_steps_per_s'] / a['cpu_steps_per_s']:.2f}× per CPU-second)")
    return (f"The Numba loop's scalar branches skip a few transcendentals late in a run "
            f"(sat() clipped in (29), the series of sinc near convergence), so its cost per "
            f"step over a short window may differ from the whole run's. One run each at "
            f"B = {res['B']} (`run_all.py --only horizon`, "
            f"{_link('horizon')}; "
            f"{machine_line(r['machine'])}): " + "; ".join(parts) + ".")


def table_simulate(r) -> str:
    res, mach = r["result"], r["machine"]
    w = ", ".join(f"{x:.1f} s" for x in res["wall_s"])
    return (f"`auvjax simulate --out DIR` (the paper, {res['horizon_s']:g} s, 8 figures), "
            f"{len(res['wall_s'])} run(s) in a row: {w} wall "
            f"({_link('simulate')}; "
            f"{machine_line(mach)}).")


def table_montecarlo(r) -> str:
    res, mach = r["result"], r["machine"]
    s = res["summary"]
    k = len(res.get("pairs", [None]))
    figs = (f"; {res['no_figures_wall_s']:.1f} s with `--no-figures`, so its three figures "
            f"cost {res['figures_cost_s']:.1f} s (medians of {k} pairs run back to back)"
            if "figures_cost_s" in res else "")
    return (f"`auvjax montecarlo --n {res['n']} --seed 0` ({s.get('horizon')} s, "
            f"{s.get('precision')}, {s.get('devices')} device(s)): {res['command_wall_s']:.1f} s "
            f"wall for the command with its default figures{figs} (the job reports "
            f"{s.get('wall_s', float('nan')):.0f} s, "
            f"compile {s.get('compile_s', float('nan')):.1f} s, "
            f"{(s.get('throughput_steps_per_s') or float('nan')) / 1e6:.2f} M traj-steps/s), "
            f"peak RSS {s.get('peak_rss_mib') or res['child_peak_rss_mib']:.0f} MiB "
            f"({_link('montecarlo')}; "
            f"{machine_line(mach)}).")


def table_core(r) -> str:
    res, mach = r["result"]["result"], r["machine"]
    lines = [f"`bench_core.py` via `run_all.py --only core` "
             f"({_link('core')}; {machine_line(mach)}):",
             "", "| single 150 s run | steps/s after compile | compile |", "|---|---|---|"]
    for k, v in res["forward"].items():
        lines.append(f"| {k} | {v['steps_per_s'] / 1e3:.0f}k | {v['compile_s']:.1f} s |")
    if res.get("gradient"):
        lines += ["", "| gradient w.r.t. the 7 gains, one 150 s run | compile | run | / forward |",
                  "|---|---|---|---|"]
        for k, v in res["gradient"].items():
            lines.append(f"| {k} | {v['compile_s']:.0f} s | {v['run_s']:.1f} s | "
                         f"{v['ratio_to_forward']:.1f}× |")
    return "\n".join(lines)


def table_tune(r) -> str:
    res, mach = r["result"], r["machine"]
    h = res["report"]["heldout_train_horizon"]
    args = " ".join(res["cmd"][res["cmd"].index("tune"):])
    args = args.split(" --out")[0] + args[args.index("--no-progress") + len("--no-progress"):] \
        if "--no-progress" in args else args
    size = " (smoke size)" if r.get("quick") else " (its defaults)"
    return (f"`auvjax {args}`{size}: {res['wall_s']:.0f} s wall, peak RSS "
            f"{res['peak_rss_mib']:.0f} MiB; held-out cost {h['paper']['J']:.4g} → "
            f"{h['tuned']['J']:.4g} ({h['improvement_pct']['J']:.0f} %) "
            f"({_link('tune')}; {machine_line(mach)}).")


def table_envelope(r) -> str:
    res = r["result"]["result"]
    return (f"`envelope.py --n {res['n']}`: converged fraction {res['converged_fraction']:.2%}, "
            f"counts {res['status_counts']} ([`results/envelope.json`](results/envelope.json); "
            f"{machine_line(r['machine'])}).")


def readme_speed(stored) -> str:
    """The README's speed sentence, from the stored baselines result."""
    r = stored.get("baselines")
    if r is None:
        return "No stored result yet: `python benchmarks/run_all.py --only baselines`."
    res = r["result"]
    B = "4096" if "4096" in res["ratios"] else next(iter(res["ratios"]))
    rat = res["ratios"][B]
    g = lambda k: rat[k]["median"] if k in rat else float("nan")
    txt = (f"Measured side by side on {machine_line(r['machine'])} (B = {B}; "
           f"[benchmarks/README.md](benchmarks/README.md#against-the-baselines)), a float64 "
           f"batch runs {g('auvjax float64 / numpy float64'):.1f}× as fast as the fastest "
           f"vectorised NumPy loop we could write and {g('auvjax float64 / numba float64'):.2f}× "
           f"as fast as a Numba loop over both cores, both in float64; in float32, "
           f"{g('auvjax float32 / numpy float32'):.1f}× and "
           f"{g('auvjax float32 / numba float32'):.2f}× as fast as the same loops in float32 "
           f"({g('auvjax float32 / numpy float64'):.1f}× NumPy float64); throughput over a "
           f"{res['horizon_s']:g} s horizon.")
    if "solve_ivp" in res:
        txt += (f" Per 150 s trajectory the float64 batch is {res['solve_ivp']['ratio']:.0f}× "
                f"faster than `solve_ivp` (RK45, rtol 1e-6) on a plain-float right-hand side.")
    return txt


def _flat(d, prefix="", depth=2):
    """``key: value`` pairs of the numbers in a nested dict (two levels)."""
    out = []
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict) and depth > 1:
            out += _flat(v, key + ".", depth - 1)
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out.append(f"`{key}` {v:.4g}")
    return out


def table_script(name):
    def table(r) -> str:
        res = r["result"]
        parts = [("", res)]
        lines = []
        for label, sub in parts:
            body = sub["result"].get("summary", sub["result"])
            items = _flat(body)[:40]
            lines.append(f"{label + ': ' if label else ''}" + "; ".join(items) + ".")
        return (f"`run_all.py --only {name}` "
                f"({_link(name)}; "
                f"{machine_line(r['machine'])}): " + " ".join(lines))
    return table


TABLES = dict(cli=table_script("cli"), baselines=table_baselines, horizon=table_horizon,
              simulate=table_simulate, montecarlo=table_montecarlo, core=table_core,
              tune=table_tune, envelope=table_envelope)


def load_stored(out) -> dict:
    d = os.path.join(out, "run_all")
    stored = {}
    for name in ALL_SECTIONS:
        p = os.path.join(d, f"{name}.json")
        if os.path.exists(p):
            with open(p) as fh:
                stored[name] = json.load(fh)
    return stored


def replace_between(text: str, name: str, body: str) -> str:
    """Replace what lies between ``<!-- run_all:name -->`` and ``<!-- /run_all:name -->``."""
    n = re.escape(name)
    pat = re.compile(rf"(<!-- run_all:{n} -->\n).*?(\n<!-- /run_all:{n} -->)",
                     re.S)
    if not pat.search(text):
        return text
    return pat.sub(lambda m: m.group(1) + body + m.group(2), text)


def write_docs(out, docs_root, allow_quick: bool = False) -> list:
    """Write ``OUT/run_all/summary.md`` and rewrite the marked blocks under
    ``docs_root`` (None: none); smoke-size (``--quick``) results only reach the
    documents with ``allow_quick``."""
    stored = load_stored(out)
    md = ["# run_all results", ""]
    for name, r in stored.items():
        md += [f"## {name}", "", TABLES[name](r), ""]
    with open(os.path.join(out, "run_all", "summary.md"), "w") as fh:
        fh.write("\n".join(md))
    changed = []
    if docs_root is None:
        return changed
    for rel in ("benchmarks/README.md", "README.md"):
        path = os.path.join(docs_root, rel)
        if not os.path.exists(path):
            continue
        with open(path) as fh:
            text = fh.read()
        new = text
        for name, r in stored.items():
            if r.get("quick") and not allow_quick:
                continue
            new = replace_between(new, name, TABLES[name](r))
        speed = {k: v for k, v in stored.items() if allow_quick or not v.get("quick")}
        new = replace_between(new, "readme-speed", readme_speed(speed))
        if new != text:
            with open(path, "w") as fh:
                fh.write(new)
            changed.append(path)
    return changed


