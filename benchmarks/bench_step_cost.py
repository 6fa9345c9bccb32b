"""Transcendental and FLOP counts of one closed-loop step, from the compiled HLO.

For the paper scenario (nominal plant, paper controller, analytic derivatives) it
compiles, at batch ``B`` (default 1024) and for float64 and float32:

- one evaluation of the closed-loop vector field ``auvjax.closed_loop_rhs`` (what each
  RK4 stage computes), vmapped over the batch;
- one full RK4 step (four evaluations, unrolled here so that every op is counted once
  per step).

and reports, per trajectory (per batch element):

- ``jaxpr``: transcendental primitives in the traced program (what the code asks for);
- ``hlo``: transcendental instructions in XLA's optimised HLO, inside every fusion
  (what the machine executes: an op duplicated into several fusions counts each time);
- ``cost``: XLA's own ``cost_analysis()`` ``flops`` and ``transcendentals``.

"Transcendental" = sin, cos, tan, atan2, exp, log, log1p, expm1, tanh, logistic, pow,
erf (sqrt, rsqrt, cbrt and divide are listed separately: they are single
instructions on AVX-512 and GPUs).

Each ``AUVJAX_TRIG`` mode (``library``: XLA's sin/cos/atan2, as before this change;
``auto``: the default; ``poly``: every polynomial) is counted in its own subprocess.
The ``jaxpr`` counts include both branches of a backend choice, so they count calls,
not cost; ``hlo`` counts what runs.

Usage: ``python benchmarks/bench_step_cost.py [--batch 1024] [--out FILE]``; writes
``benchmarks/results/step_cost.json`` by default. Uses only the public auvjax API.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import platform
import re
import subprocess
import sys

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402

import auvjax as aj  # noqa: E402

TRANSC = ("sine", "cosine", "tan", "atan2", "exponential", "log", "log-plus-one",
          "exponential-minus-one", "tanh", "logistic", "power", "erf")
ROOTS = ("sqrt", "rsqrt", "cbrt", "divide")
_JAXPR_TRANSC = {"sin", "cos", "tan", "atan2", "exp", "log", "log1p", "expm1", "tanh",
                 "logistic", "pow", "erf", "exp2"}
_JAXPR_ROOTS = {"sqrt", "rsqrt", "cbrt", "div"}
_OP = re.compile(r"=\s*([a-z0-9]+)\[([0-9,]*)\][^ ]*\s+([a-z0-9\-]+)\(")


def _batched_state(B, dtype):
    sc = aj.paper_scenario()
    q0 = aj.cast(sc.initial, dtype)
    offs = jnp.linspace(-10.0, 10.0, B, dtype=dtype)
    return sc, jax.tree.map(lambda a: jnp.broadcast_to(a, (B,)), q0)._replace(x=q0.x + offs)


def _fns(precision):
    opts = aj.SimOptions(precision=precision)
    controller = aj.default_controller(opts)

    def rhs(sc, q):
        plant = aj.NominalPlant(sc.vehicle)
        z = (q, plant.init(q), controller.init(q, controller.default_params(sc)))
        dz, obs = aj.closed_loop_rhs(0.0, z, sc, plant, controller)
        return dz[0], obs.out.V

    def rk4(sc, q, dt=0.01):
        f = lambda q_: rhs(sc, q_)[0]
        add = lambda a, x, y: jax.tree.map(lambda xi, yi: yi + a * xi, x, y)
        k1 = f(q)
        k2 = f(add(0.5 * dt, k1, q))
        k3 = f(add(0.5 * dt, k2, q))
        k4 = f(add(dt, k3, q))
        acc = jax.tree.map(lambda a, b, c, d: (a + 2 * b + 2 * c + d) / 6.0, k1, k2, k3, k4)
        return add(dt, acc, q)

    return controller, rhs, rk4


def _jaxpr_counts(jaxpr, mult=1, acc=None):
    """Per-element transcendental/root primitive counts of a (batched) jaxpr."""
    acc = acc if acc is not None else collections.Counter()
    for eqn in jaxpr.eqns:
        name = eqn.primitive.name
        if name in _JAXPR_TRANSC or name in _JAXPR_ROOTS:
            acc[name] += mult
        for p in eqn.params.values():
            subs = p if isinstance(p, (list, tuple)) else [p]
            for s in subs:
                if hasattr(s, "jaxpr") and hasattr(s.jaxpr, "eqns"):
                    _jaxpr_counts(s.jaxpr, mult, acc)
                elif hasattr(s, "eqns"):
                    _jaxpr_counts(s, mult, acc)
    return acc


def _hlo_counts(text, B):
    """Transcendental instructions in optimised HLO, weighted by elements / B."""
    acc = collections.Counter()
    for line in text.splitlines():
        m = _OP.search(line)
        if not m:
            continue
        _, dims, op = m.groups()
        if op in TRANSC or op in ROOTS:
            n = 1
            for d in filter(None, dims.split(",")):
                n *= int(d)
            acc[op] += n / B
    return acc


def measure(precision, B):
    dtype = jnp.float64 if precision == "float64" else jnp.float32
    sc, q = _batched_state(B, dtype)
    sc = aj.cast(sc, dtype)
    _, rhs, rk4 = _fns(precision)
    res = {}
    for name, fn in (("rhs", rhs), ("rk4_step", rk4)):
        batched = jax.vmap(fn, in_axes=(None, 0))
        jaxpr = jax.make_jaxpr(batched)(sc, q)
        jc = _jaxpr_counts(jaxpr.jaxpr)
        compiled = jax.jit(batched).lower(sc, q).compile()
        hc = _hlo_counts(compiled.as_text(), B)
        ca = compiled.cost_analysis()
        ca = ca[0] if isinstance(ca, list) else ca
        res[name] = {
            "jaxpr": dict(sorted(jc.items())),
            "jaxpr_transcendentals": sum(v for k, v in jc.items() if k in _JAXPR_TRANSC),
            "hlo": {k: round(v, 3) for k, v in sorted(hc.items())},
            "hlo_transcendentals": round(sum(v for k, v in hc.items() if k in TRANSC), 3),
            "cost_flops": ca.get("flops", 0.0) / B,
            "cost_transcendentals": ca.get("transcendentals", 0.0) / B,
        }
    return res


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results",
                                                  "step_cost.json"))
    args = ap.parse_args()
    if args.child:
        res = {p: measure(p, args.batch) for p in ("float64", "float32")}
        print("RESULT " + json.dumps(res))
        return
    out = {"machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                       "processor": platform.processor(), "jax": jax.__version__,
                       "backend": jax.default_backend(),
                       "devices": [d.device_kind for d in jax.devices()]},
           "batch": args.batch, "units": "per trajectory (per batch element)",
           "modes": "AUVJAX_TRIG: library = XLA's sin/cos/atan2; auto = the default; "
                    "poly = every polynomial"}
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    for mode in ("library", "auto", "poly"):
        env = dict(os.environ, AUVJAX_TRIG=mode,
                   PYTHONPATH=root + os.pathsep + os.environ.get("PYTHONPATH", ""))
        p = subprocess.run([sys.executable, __file__, "--child", "--batch", str(args.batch)],
                           env=env, capture_output=True, text=True, check=True)
        out[mode] = json.loads([l for l in p.stdout.splitlines()
                                if l.startswith("RESULT ")][-1][7:])
        for prec, r in out[mode].items():
            for k, v in r.items():
                print(f"{mode:8s} {prec} {k}: jaxpr transc {v['jaxpr_transcendentals']}, "
                      f"hlo library transc {v['hlo_transcendentals']}, "
                      f"flops {v['cost_flops']:.0f}  hlo {v['hlo']}")
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    with open(args.out, "w") as fh:
        json.dump(out, fh, indent=1)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
