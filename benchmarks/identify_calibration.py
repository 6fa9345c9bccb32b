"""Are the fit's 95 % intervals calibrated? (issue 26; run by hand, never in the tests.)

Three noiseless trials on the nominal plant (turning circle, zig-zag 10/10, speed
steps; ``--duration`` s each at the manoeuvre's log rate), then, for each of ``--seeds``
noise seeds, Gaussian noise of the issue's size added to every state column (u, v
0.02 m/s; psi 0.5 deg; x, y 0.2 m; r 0.005 rad/s), the default parameters fitted from a
start 30 % off with the residuals weighted by those same standard deviations, and each
parameter's interval ``estimate +- 1.96 se`` checked against the truth. Target: the
intervals cover the truth for >= 90 % of the (seed, parameter) pairs.

Usage: ``PYTHONPATH=. python benchmarks/identify_calibration.py [--seeds 100]
[--duration 40]``. Writes ``benchmarks/results/identify_calibration.json`` (per seed
and parameter: estimate, standard error, covered; the coverage; the machine), which
docs/identification.md quotes. Public API only.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import jax
import numpy as np

import auvjax as aj
from auvjax import ident
from machine import machine

jax.config.update("jax_enable_x64", True)

OUT = Path(__file__).resolve().parent / "results" / "identify_calibration.json"
SIGMA = {"x": 0.2, "y": 0.2, "psi": math.radians(0.5), "u": 0.02, "v": 0.02, "r": 0.005}
KINDS = ("turning-circle", "zigzag-10", "speed-steps")
N_SUB = 4


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args(argv)
    true = aj.VehicleParams()
    names = ident.DEFAULT_FREE
    start = true._replace(**{n: getattr(true, n) * 1.3 for n in names})
    clean = [ident.run_manoeuvre(ident.Manoeuvre(kind=k, duration=a.duration, n_sub=N_SUB),
                                 aj.NominalPlant(true)) for k in KINDS]
    rows, t0 = [], time.perf_counter()
    for seed in range(a.seeds):
        logs = [ident.add_noise(lg, SIGMA, seed=1000 * seed + i) for i, lg in enumerate(clean)]
        res = ident.fit(logs, start=start, sigma=SIGMA, n_sub=N_SUB)
        for n, est, se in zip(res.names, res.estimates, res.se):
            tv = float(getattr(true, n))
            rows.append({"seed": seed, "name": n, "true": tv, "estimate": float(est),
                         "se": float(se), "converged": bool(res.converged),
                         "covered": bool(abs(float(est) - tv) <= 1.96 * float(se))})
        cov = np.mean([r["covered"] for r in rows])
        print(f"seed {seed}: cost {res.cost:.4g}, steps {res.steps}, coverage so far "
              f"{cov:.3f} ({time.perf_counter() - t0:.0f} s)", flush=True)
    by = {n: float(np.mean([r["covered"] for r in rows if r["name"] == n])) for n in names}
    out = {"coverage": float(np.mean([r["covered"] for r in rows])), "by_parameter": by,
           "pairs": len(rows), "seeds": a.seeds, "duration_s": a.duration,
           "sigma": SIGMA, "n_sub": N_SUB, "kinds": KINDS, "segment_s": ident.DEFAULT_SEGMENT,
           "all_converged": all(r["converged"] for r in rows),
           "wall_s": time.perf_counter() - t0,
           "machine": machine(),
           "rows": rows}
    a.out.write_text(json.dumps(out, indent=1))
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=1))


if __name__ == "__main__":
    main()
