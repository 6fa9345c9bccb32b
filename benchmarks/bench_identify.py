"""Exact Jacobians against finite differences and CMA-ES on one identification (issue 26).

The problem: three 40 s trials on the nominal plant (turning circle, zig-zag 10/10,
speed steps; 10 Hz, 4 RK4 steps a row) with realistic noise (u, v 0.02 m/s; psi
0.5 deg; x, y 0.2 m; r 0.005 rad/s; seed 0), the nine default parameters (added masses,
linear and quadratic damping) from a start 30 % off. The loss is the same for every
method: ``0.5 |r|^2`` of :mod:`auvjax.ident.shooting`'s residuals (multiple shooting,
5 s segments: 9 parameters and 6 states per segment as unknowns, in the fit's scaled
coordinates), jitted; a second, smaller problem is the single-shooting loss (one
segment per log: 9 + 18 unknowns), where CMA-ES has fewer dimensions to search.

Methods:

``exact (ours)``
    :func:`auvjax.ident.fit`: Levenberg-Marquardt (:mod:`auvjax.ident.lm`) on the
    segment-by-segment Jacobian from JAX, identifiability analysis included.
``scipy lm, FD``
    ``scipy.optimize.least_squares(method="lm")`` (MINPACK) with its 2-point
    finite-difference Jacobian, on the same jitted residual.
``scipy trf, sparse FD``
    ``method="trf"`` with ``jac_sparsity`` (the multiple-shooting block pattern, so
    one finite difference serves many columns), the strongest finite-difference fit a
    user would write.
``CMA-ES``
    ``cma`` on the same loss, the population evaluated at once (vmapped), started at
    the same point with step 0.3 in the scaled coordinates, until it stalls or its
    budget of evaluations is spent.

Timings are warm (compiles excluded, reported apart), medians of ``--repeats`` runs (a
method that takes over a minute runs once), in one process; ours is the whole
:func:`auvjax.ident.fit` (its identifiability analysis and standard errors, which the
others do not compute, included), with the solver's part beside it; "residual evaluations" counts every call of the residual, those of the
finite differences included; a Jacobian of ours is ``P + 6`` forward-mode directions.

``--solvers``: only the solver, :mod:`auvjax.ident.lm` against optimistix's
Levenberg-Marquardt (QR, and normal equations) on the same materialised Jacobian
(optimistix installed by hand: it is not a dependency); writes ``solvers.json``
(quoted in docs/identification.md).

Usage: ``PYTHONPATH=. python benchmarks/bench_identify.py [--repeats 3]
[--cma-evals 200000] [--solvers]``. Writes ``benchmarks/results/identify/bench.json``
and ``table.md`` (quoted in benchmarks/README.md). Public API only.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from pathlib import Path

import cma
import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize as so
from jax.flatten_util import ravel_pytree
from scipy.sparse import csr_matrix

import auvjax as aj
from auvjax import ident
from auvjax.ident import lm, shooting, unknowns
from machine import machine

try:  # only for --solvers: optimistix is not a dependency
    import lineax as lx
    import optimistix as optx
except ImportError:
    lx = optx = None

jax.config.update("jax_enable_x64", True)

OUT = Path(__file__).resolve().parent / "results" / "identify"
SIGMA = {"x": 0.2, "y": 0.2, "psi": math.radians(0.5), "u": 0.02, "v": 0.02, "r": 0.005}
KINDS = ("turning-circle", "zigzag-10", "speed-steps")
N_SUB, DURATION = 4, 40.0
NAMES = ident.DEFAULT_FREE
TRUE = aj.VehicleParams()
START = TRUE._replace(**{n: getattr(TRUE, n) * 1.3 for n in NAMES})


def logs():
    clean = [ident.run_manoeuvre(ident.Manoeuvre(kind=k, duration=DURATION, n_sub=N_SUB),
                                 aj.NominalPlant(TRUE)) for k in KINDS]
    return [ident.add_noise(lg, SIGMA, seed=i) for i, lg in enumerate(clean)]


class Problem:
    """The loss of one segment length, as the fit builds it, with counted calls."""

    def __init__(self, lgs, segment):
        seg, _ = shooting.segments(lgs, segment)
        seg = jax.tree.map(jnp.asarray, seg)
        sig = np.array([SIGMA[c] for c in ("x", "y", "psi", "u", "v", "r")])
        theta0, signs = unknowns.start_theta(START, NAMES)
        self.d = shooting.Data(seg, jax.tree.map(lambda v: jnp.asarray(v, jnp.float64), START),
                               signs, jnp.asarray(unknowns.scales(NAMES, sig)), jnp.asarray(sig))
        self.y0 = (theta0, jnp.zeros_like(seg.node0))
        flat, self.unravel = ravel_pytree(self.y0)
        self.x0 = np.asarray(flat)
        res = lambda f: shooting.residuals(self.unravel(f), self.d, NAMES, N_SUB)[0]  # noqa: E731
        self._res = jax.jit(res)
        self._cost = jax.jit(jax.vmap(lambda f: 0.5 * jnp.sum(res(f) ** 2)))
        J = np.asarray(shooting.jacobian(self.y0, self.d, NAMES, N_SUB))
        self.sparsity = csr_matrix((np.abs(J) > 0).astype(np.int8))
        self.segment, self.calls = segment, 0
        self.residuals(self.x0), self.costs(self.x0[None])  # compile

    def residuals(self, x):
        self.calls += 1
        return np.asarray(self._res(jnp.asarray(x)))

    def costs(self, X):
        self.calls += len(X)
        return np.asarray(self._cost(jnp.asarray(X)))

    def cost(self, x):
        return float(0.5 * np.sum(self.residuals(x) ** 2))

    def param_error(self, x):
        theta = x[:len(NAMES)]
        est = -np.exp(theta)  # every default parameter is negative
        return float(np.max(np.abs(est / np.array([getattr(TRUE, n) for n in NAMES]) - 1)))


def run_ours(lgs, segment):
    trace = []
    t0 = time.perf_counter()
    res = ident.fit(lgs, start=START, sigma=SIGMA, n_sub=N_SUB, segment=segment,
                    progress=lambda k, c: trace.append((time.perf_counter() - t0, c)))
    wall = time.perf_counter() - t0
    err = max(abs(getattr(res.vehicle, n) / getattr(TRUE, n) - 1) for n in NAMES)
    return {"wall_s": wall, "solve_s": trace[-1][0], "cost": res.cost, "steps": res.steps,
            "converged": res.converged, "param_error": float(err)}


def run_scipy(p: Problem, method):
    p.calls = 0
    kw = {"method": "lm"} if method == "lm" else {"method": "trf", "jac_sparsity": p.sparsity}
    t0 = time.perf_counter()
    s = so.least_squares(p.residuals, p.x0, jac="2-point", **kw)
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "cost": float(s.cost), "residual_evaluations": p.calls,
            "jacobians": int(s.njev or 0), "status": int(s.status),
            "param_error": p.param_error(s.x)}


def run_cma(p: Problem, evals, target, seed=0):
    p.calls = 0
    es = cma.CMAEvolutionStrategy(p.x0, 0.3, {"seed": seed + 1, "verbose": -9,
                                              "maxfevals": evals, "tolfun": 1e-11})
    t0, best, reached = time.perf_counter(), math.inf, None
    trace = []
    while not es.stop():
        X = np.asarray(es.ask())
        c = p.costs(X)
        es.tell(list(X), c.tolist())
        if c.min() < best:
            best = float(c.min())
        if reached is None and best <= target:
            reached = {"wall_s": time.perf_counter() - t0, "evaluations": p.calls}
        if len(trace) == 0 or p.calls >= 2 * trace[-1][0]:
            trace.append((p.calls, best, time.perf_counter() - t0))
    wall = time.perf_counter() - t0
    trace.append((p.calls, best, wall))
    return {"wall_s": wall, "cost": best, "residual_evaluations": p.calls, "reached": reached,
            "param_error": p.param_error(np.asarray(es.result.xbest)),
            "trace": [{"evaluations": e, "best": b, "wall_s": w} for e, b, w in trace],
            "stop": {k: str(v) for k, v in es.stop().items()}}


def solvers(lgs, repeats):
    """The Levenberg-Marquardt of :mod:`auvjax.ident.lm` against optimistix's (QR and
    normal equations) on the default loss, the same materialised Jacobian for each."""
    if optx is None:
        raise SystemExit("--solvers needs optimistix (pip install optimistix)")
    p = Problem(lgs, ident.DEFAULT_SEGMENT)
    x0 = jnp.asarray(p.x0)

    def raw(x, d):
        return shooting.residuals(p.unravel(x), d, NAMES, N_SUB)[0]

    @jax.custom_jvp
    def r(x, d):
        return raw(x, d)

    @r.defjvp
    def _jvp(primals, tangents):
        x, d = primals
        return r(x, d), shooting.jacobian(p.unravel(x), d, NAMES, N_SUB) @ tangents[0]

    def ours(x):
        fun = lambda z: raw(z, p.d)  # noqa: E731
        jac = lambda z: shooting.jacobian(p.unravel(z), p.d, NAMES, N_SUB)  # noqa: E731
        st = lm.run(fun, jac, lm.init(fun, jac, x), 200, 1e-8)
        return st.x, st.steps

    def optimistix(linear_solver):
        def go(x):
            sol = optx.least_squares(r, optx.LevenbergMarquardt(
                rtol=1e-8, atol=1e-8, linear_solver=linear_solver), x, args=p.d,
                max_steps=200, throw=False)
            return sol.value, sol.stats["num_steps"]
        return go

    out = {}
    for name, f in (("auvjax.ident.lm", ours), ("optimistix LM, QR", optimistix(lx.QR())),
                    ("optimistix LM, Normal(Cholesky)", optimistix(lx.Normal(lx.Cholesky())))):
        f = jax.jit(f)
        x, k = f(x0)  # compile
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            jax.block_until_ready(f(x0))
            times.append(time.perf_counter() - t0)
        out[name] = {"wall_s": statistics.median(times), "steps": int(k),
                     "cost": p.cost(np.asarray(x))}
        print(name, out[name], flush=True)
    return out


def med(runs, key="wall_s"):
    return statistics.median(r[key] for r in runs)


def problem(lgs, segment, repeats, cma_evals):
    p = Problem(lgs, segment)
    t0 = time.perf_counter()
    first = run_ours(lgs, segment)  # includes the compile
    ours = [run_ours(lgs, segment) for _ in range(repeats)]
    out = {"segment_s": segment, "unknowns": int(p.x0.size), "residuals": int(p.d.seg.mask.size),
           "ours_first_call_s": first["wall_s"], "ours": ours,
           "compile_and_setup_s": time.perf_counter() - t0 - sum(r["wall_s"] for r in ours)}
    print(f"segment {segment}: ours {med(ours):.2f} s, cost {ours[0]['cost']:.6f}", flush=True)
    for m in ("lm", "trf-sparse"):
        runs = [run_scipy(p, m)]
        if runs[0]["wall_s"] < 60:  # a slow one once: its spread is not the question
            runs += [run_scipy(p, m) for _ in range(repeats - 1)]
        out[f"scipy_{m}"] = runs
        print(f"  scipy {m}: {med(runs):.2f} s, cost {runs[0]['cost']:.6f}, "
              f"{runs[0]['residual_evaluations']} evaluations", flush=True)
    target = min(out["scipy_lm"][0]["cost"], out["scipy_trf-sparse"][0]["cost"])
    out["cma"] = run_cma(p, cma_evals, target)
    print(f"  cma: {out['cma']['wall_s']:.1f} s, best {out['cma']['cost']:.6f}, "
          f"{out['cma']['residual_evaluations']} evaluations", flush=True)
    return out


def table(res) -> str:
    """The README's table: the time each method takes to its final cost (ours: from the
    call, its identifiability analysis at the start included, to the end of the solve;
    the whole call beside it), and how much longer than ours each takes (CMA-ES: to the
    best finite-difference cost, or a bound if it never gets there)."""
    lines = ["| loss (unknowns) | method | to its final cost [s] | final cost | residual "
             "evaluations | max parameter error | time / ours |",
             "|---|---|---|---|---|---|---|"]
    for pr in res["problems"]:
        kind = "multiple" if pr["segment_s"] < DURATION else "single"
        ours, o = med(pr["ours"], "solve_s"), pr["ours"][0]
        lines.append(f"| {kind} shooting ({pr['unknowns']}) | exact Jacobian, ours (whole "
                     f"fit {med(pr['ours']):.2f} s) | {ours:.2f} | {o['cost']:.4f} | {o['steps']} "
                     f"steps x (1 + {len(NAMES) + 6} directions) | {o['param_error']:.3f} | 1 |")
        for key, label in (("scipy_lm", "SciPy lm, FD"), ("scipy_trf-sparse", "SciPy trf, sparse FD")):
            r = pr[key]
            lines.append(f"| | {label} | {med(r):.2f} | {r[0]['cost']:.4f} | "
                         f"{r[0]['residual_evaluations']} | {r[0]['param_error']:.3f} | "
                         f"{med(r) / ours:.1f} |")
        c = pr["cma"]
        lines.append(f"| | CMA-ES ({c['residual_evaluations']} evaluations"
                     + (")" if c["reached"] is None else
                        f"; the best FD cost after {c['reached']['wall_s']:.1f} s)")
                     + f" | {c['wall_s']:.1f} | {c['cost']:.4f} | {c['residual_evaluations']} | "
                     f"{c['param_error']:.3f} | "
                     + (f">= {c['wall_s'] / ours:.0f}" if c["reached"] is None
                        else f"{c['reached']['wall_s'] / ours:.0f}") + " |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--cma-evals", type=int, default=200_000)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--solvers", action="store_true",
                    help="only the solvers' comparison (needs optimistix): solvers.json")
    ap.add_argument("--table-only", action="store_true",
                    help="rewrite table.md from the stored bench.json")
    a = ap.parse_args(argv)
    if a.table_only:
        (a.out / "table.md").write_text(table(json.loads((a.out / "bench.json").read_text())))
        return
    lgs = logs()
    if a.solvers:
        res = {"machine": machine(), "repeats": a.repeats, "solvers": solvers(lgs, a.repeats)}
        a.out.mkdir(parents=True, exist_ok=True)
        (a.out / "solvers.json").write_text(json.dumps(res, indent=1) + "\n")
        return
    res = {"machine": machine(), "sigma": SIGMA, "kinds": KINDS, "duration_s": DURATION,
           "n_sub": N_SUB, "names": NAMES, "repeats": a.repeats, "cma_evals": a.cma_evals,
           "problems": [problem(lgs, s, a.repeats, a.cma_evals)
                        for s in (ident.DEFAULT_SEGMENT, DURATION)]}
    res["machine_end"] = machine()
    a.out.mkdir(parents=True, exist_ok=True)
    (a.out / "bench.json").write_text(json.dumps(res, indent=1) + "\n")
    (a.out / "table.md").write_text(table(res))
    print(table(res))


if __name__ == "__main__":
    main()
