"""Benchmarks of the gradient tuner (run by hand; results in benchmarks/README.md).

Part ``grad`` -- cost of the gradient of the batch cost J(θ) (7 gains) relative to the
forward pass, and peak memory, for forward mode (``jax.jacfwd``) and reverse mode
(``jax.grad`` through the ``lax.scan``) with and without ``jax.checkpoint`` per RK4
step. Each gradient mode runs in its own subprocess (so that its peak RSS is its own),
where the forward pass and the gradient are timed alternately and the median of the
per-pair ratios is quoted: the machine's speed drifts within a process.
The target case is B = 256 over the 150 s paper horizon at dt = 0.01 s; where that
is too slow on a shared 2-core machine, pass a smaller ``--batch``/``--horizon``: the
times and the (no-checkpoint) residual memory scale with B x steps, and the script
prints that extrapolation, labelled as such.

Part ``flops`` -- XLA's cost analysis of one vector-field evaluation, its JVP (1 and
7 tangents) and its VJP: the arithmetic floor of each gradient mode.

Parts ``compare`` (Adam against CMA-ES and random search, equal wall budgets) and
``robust`` (schedules against constants, CVaR against mean tuning, on plant
distributions) are in ``bench_tuning_search.py``.

Usage::

    PYTHONPATH=. python benchmarks/bench_tuning.py grad --batch 256 --horizon 150
    PYTHONPATH=. python benchmarks/bench_tuning.py flops
    PYTHONPATH=. python benchmarks/bench_tuning.py grad --batch 16 --horizon 20
    PYTHONPATH=. python benchmarks/bench_tuning.py compare --budget 120
    PYTHONPATH=. python benchmarks/bench_tuning.py robust --variants constants-mean,schedule-mean --tail-bound 30
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

from bench_tuning_common import machine, rss_gib, setup
from bench_tuning_search import bench_compare, bench_robust


def one_config(mode, B, horizon, dt, precision, reps, devices=1):
    """Run in a subprocess: compile the forward pass and the gradient ``mode``, then
    time them alternately (value, gradient, value, ...) so that both see the same
    machine state; print a JSON line with the median of the per-pair ratios."""
    jax, aj, CostModel, CostWeights, build_space, DEFAULT_TUNE, sample_batch = setup(devices)
    assert len(jax.devices()) == devices, jax.devices()
    sc = aj.paper_scenario()
    grad_mode = "forward" if mode == "jacfwd" else "reverse"
    # grad_remat: the per-step jax.checkpoint of before (= grad_step); grad_<scheme>: the
    # SimOptions.checkpoint scheme; grad_best: checkpoint=True; grad: none
    ck = {"grad_remat": "step", "grad_best": True, "grad": False, "jacfwd": False}.get(
        mode, mode[len("grad_"):])
    opts = aj.SimOptions(dt=dt, horizon=horizon, save_every=None, precision=precision,
                         checkpoint=ck)
    params = aj.PaperController().default_params(sc)
    m = CostModel(sc, build_space(DEFAULT_TUNE, params), opts, CostWeights(), gradient=grad_mode,
                  params=params)
    th = m.space.to_theta(params)
    batch = sample_batch(jax.random.key(0), B, sc, None)
    fv = lambda: m.value(th, batch)  # noqa: E731
    fg = lambda: m.value_and_grad(th, batch)  # noqa: E731
    rss0 = rss_gib()
    t = time.perf_counter()
    jax.block_until_ready(fv())
    compile_v = time.perf_counter() - t
    rss_v = rss_gib()
    t = time.perf_counter()
    jax.block_until_ready(fg())
    compile_g = time.perf_counter() - t

    def timed(f):
        t = time.perf_counter()
        jax.block_until_ready(f())
        return time.perf_counter() - t

    tv, tg = [], []
    for _ in range(reps):
        tv.append(timed(fv))
        tg.append(timed(fg))
    med = lambda x: sorted(x)[len(x) // 2]  # noqa: E731
    ratios = [g / v for g, v in zip(tg, tv)]
    print(json.dumps(dict(mode=mode, B=B, horizon=horizon, dt=dt, precision=precision,
                          devices=devices, compile_value_s=compile_v,
                          compile_grad_s=compile_g, value_s=med(tv), grad_s=med(tg),
                          ratio=med(ratios), ratios=ratios, value_runs_s=tv, grad_runs_s=tg,
                          rss_before_gib=rss0, rss_value_gib=rss_v,
                          peak_rss_gib=rss_gib())))


def bench_grad(a):
    res = {}
    print(f"load average before: {os.getloadavg()}", flush=True)
    for mode in a.modes.split(","):
        cmd = [sys.executable, __file__, "_one", mode, str(a.batch), str(a.horizon), str(a.dt),
               a.precision, str(a.reps), str(a.devices)]
        print(f"... forward pass and {mode} (B={a.batch}, {a.horizon} s, dt={a.dt}, "
              f"{a.devices} device(s), {a.reps} alternating pairs)", flush=True)
        t = time.perf_counter()
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=a.timeout)
        line = [l for l in out.stdout.splitlines() if l.startswith("{")]
        if not line:
            print(f"    failed after {time.perf_counter() - t:.0f} s: {out.stderr[-500:]}")
            continue
        r = json.loads(line[-1])
        res[mode] = r
        print(f"    compile {r['compile_value_s']:.1f} s + {r['compile_grad_s']:.1f} s; "
              f"ratios {', '.join(f'{x:.2f}' for x in r['ratios'])}", flush=True)
    steps = round(a.horizon / a.dt)
    scale = (256 * 15000) / (a.batch * steps)
    print(f"\nB={a.batch}, {a.horizon} s at dt={a.dt} ({steps} steps), {a.precision}, "
          f"{a.devices} device(s); medians of {a.reps} alternating forward/gradient pairs:")
    print(f"{'mode':11s} {'forward [s]':>11s} {'gradient [s]':>12s} {'ratio':>6s} "
          f"{'range':>11s} {'peak RSS':>9s}   extrapolated to B=256, 150 s, dt=0.01 (x{scale:.3g})")
    for mode, r in res.items():
        extra = r["peak_rss_gib"] - r["rss_value_gib"]
        print(f"{mode:11s} {r['value_s']:11.3f} {r['grad_s']:12.3f} {r['ratio']:6.2f} "
              f"{min(r['ratios']):5.2f}-{max(r['ratios']):<5.2f} {r['peak_rss_gib']:8.2f}G   "
              f"gradient ~{r['grad_s'] * scale:8.1f} s"
              + (f", memory above forward ~{extra * scale:.2f} GiB (if linear in B x steps)"
                 if mode == "grad" else ""))
    print(f"load average after: {os.getloadavg()}")
    if a.save:
        os.makedirs(os.path.dirname(os.path.abspath(a.save)), exist_ok=True)
        with open(a.save, "w") as fh:
            json.dump(dict(args=vars(a), machine=machine(), results=res), fh, indent=1)
        print(f"saved {a.save}")


def bench_flops(a):
    """XLA's cost analysis of one closed-loop vector-field evaluation (per trajectory):
    the primal, its JVP with 1 and with 7 tangent directions (state and gains, as inside
    ``jacfwd`` of the scan) and its VJP -- the arithmetic floor of each gradient mode,
    independent of timing noise."""
    jax, aj, *_ = setup(1)
    import jax.numpy as jnp

    sc = aj.paper_scenario()
    plant = aj.NominalPlant(sc.vehicle)
    controller = aj.PaperController("transition")
    cp = controller.default_params(sc)
    B = 256
    q = jax.tree.map(lambda x: jnp.full((B,), x, jnp.float64), sc.initial)
    th = {k: jnp.log(jnp.float64(getattr(cp.gains, k))) for k in cp.gains._fields}

    def rhs(q, th):
        g = cp.gains._replace(**{k: jnp.exp(v) for k, v in th.items()})
        # z = (q, plant_state, controller_state): neither the nominal plant nor the
        # paper's controller has a state of its own
        return aj.closed_loop_rhs(0.0, (q, (), ()), sc, plant, controller,
                                  cp._replace(gains=g))[0]

    def jvp(q, th, dq, dth):
        return jax.jvp(rhs, (q, th), (dq, dth))

    def vjp(q, th, ct):
        return jax.vjp(rhs, q, th)[1](ct)

    def geo(e):
        p = aj.path_point(sc.path, e)
        return (p.x, p.y, p.c_c, p.sigma, p.cos_F, p.sin_F) + tuple(
            aj.curvature_derivatives(sc.path, e))

    def cost(f, *args):
        c = jax.jit(f).lower(*args).compile().cost_analysis()
        return c["flops"] / B, c.get("transcendentals", 0.0) / B

    t7 = lambda x: jnp.broadcast_to(x[..., None], x.shape + (7,))  # noqa: E731
    rows = [
        ("vector field", cost(jax.vmap(rhs, in_axes=(0, None)), q, th)),
        ("JVP, 1 tangent", cost(jax.vmap(jvp, in_axes=(0, None, 0, None)), q, th, q, th)),
        ("JVP, 7 tangents", cost(jax.vmap(jax.vmap(jvp, in_axes=(None, None, -1, 0)),
                                          in_axes=(0, None, 0, None)),
                                 q, th, jax.tree.map(t7, q),
                                 {k: jnp.ones(7) for k in th})),
        ("VJP", cost(jax.vmap(vjp, in_axes=(0, None, 0)), q, th, (q, (), ()))),
        ("path geometry", cost(jax.vmap(geo), q.eta)),
        ("path geometry JVP", cost(jax.vmap(lambda e: jax.jvp(geo, (e,), (jnp.ones_like(e),))),
                                   q.eta)),
    ]
    f0, t0 = rows[0][1]
    print(f"per trajectory and vector-field evaluation (XLA cost analysis, float64, B={B}):")
    print(f"{'':18s} {'FLOPs':>8s} {'x primal':>8s} {'transc.':>8s} {'x primal':>8s}")
    for name, (f, t) in rows:
        print(f"{name:18s} {f:8.0f} {f / f0:8.2f} {t:8.1f} {t / t0:8.2f}")


def main(argv=None):
    if argv is None:
        argv = sys.argv[1:]
    if argv and argv[0] == "_one":
        _, mode, B, H, dt, prec, reps, ndev = argv
        return one_config(mode, int(B), float(H), float(dt), prec, int(reps), int(ndev))
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="what", required=True)
    g = sub.add_parser("grad")
    g.add_argument("--batch", type=int, default=256)
    g.add_argument("--horizon", type=float, default=150.0)
    g.add_argument("--dt", type=float, default=0.01)
    g.add_argument("--precision", default="float64")
    g.add_argument("--reps", type=int, default=5,
                   help="alternating forward/gradient pairs (median ratio reported)")
    g.add_argument("--devices", type=int, default=1,
                   help="host CPU devices the batch is split over (forward and gradient alike)")
    g.add_argument("--modes", default="jacfwd,grad_remat",
                   help="gradient modes: jacfwd, grad_remat (reverse, checkpoint per step), "
                        "grad_<scheme> (SimOptions.checkpoint = scheme: step, pointwise, "
                        "nested, nested_pointwise), grad_best (checkpoint=True), "
                        "grad (reverse, no checkpoint: small problems only)")
    g.add_argument("--timeout", type=float, default=1800)
    g.add_argument("--save", metavar="JSON", help="store the results (benchmarks/results/)")
    sub.add_parser("flops", help="cost analysis of the vector field and its derivatives")
    c = sub.add_parser("compare")
    c.add_argument("--budget", type=float, default=120.0, help="seconds per optimiser")
    c.add_argument("--batch", type=int, default=16)
    c.add_argument("--heldout", type=int, default=64)
    c.add_argument("--horizon", type=float, default=60.0)
    c.add_argument("--dt", type=float, default=0.02)
    c.add_argument("--popsize", type=int, default=10)
    c.add_argument("--sigma", type=float, default=0.3, help="log-space step (CMA, random)")
    c.add_argument("--lr", type=float, default=0.05)
    c.add_argument("--seeds", default="0,1,2", help="comma-separated seeds, one process")
    c.add_argument("--curve-points", type=int, default=20,
                   help="best-so-far points per run scored on the held-out batch")
    c.add_argument("--space", choices=("constants", "schedule"), default="constants",
                   help="7 constant gains, or 57 coordinates: 8-knot schedules of k0-k5 "
                        "and the 8-knot spline transition (with u1, u2)")
    c.add_argument("--gradient", choices=("forward", "reverse"), default=None,
                   help="Adam's gradient mode (default: forward for 7, reverse for 57)")
    c.add_argument("--save", metavar="JSON", help="store the results (benchmarks/results/)")
    c.add_argument("--devices", type=int, default=None,
                   help="host CPU devices (default: one per core, as the tune CLI)")
    r = sub.add_parser("robust", help="schedule vs constants, CVaR vs mean, on plant "
                       "distributions")
    r.add_argument("--dists", default="thruster,current")
    r.add_argument("--variants", default="constants-mean,schedule-mean,constants-cvar")
    r.add_argument("--horizon", type=float, default=30.0)
    r.add_argument("--dt", type=float, default=0.05)
    r.add_argument("--batch", type=int, default=16)
    r.add_argument("--steps", type=int, default=30)
    r.add_argument("--heldout", type=int, default=32)
    r.add_argument("--test", type=int, default=128, help="fresh test runs (starts, plants)")
    r.add_argument("--test-seed", type=int, default=12345)
    r.add_argument("--lr", type=float, default=0.05)
    r.add_argument("--devices", type=int, default=None)
    r.add_argument("--tail-bound", type=int, default=0, metavar="STEPS",
                   help="also bound each variant's CVaR_0.1 from below by tuning each of its "
                        "worst 10%% test runs alone for STEPS steps (tail_bound.py)")
    r.add_argument("--save", metavar="JSON")
    a = p.parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")
    {"grad": bench_grad, "flops": bench_flops, "compare": bench_compare,
     "robust": bench_robust}[a.what](a)


if __name__ == "__main__":
    main()
