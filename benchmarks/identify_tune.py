"""Identify -> tune -> check (issue 26, item 4; run by hand, never in the tests).

For each of ``--plants`` "true" vehicles (Table 1 with hidden errors, drawn from
``--seed``: every damping coefficient off by 30-50 %, every added mass by 20-30 %, each
with a random sign; ``m``, ``I_z`` and ``L`` known, as for a weighed vehicle):

1. **Trials** on the true plant (turning circles at yaw torques 20 and 40 N m, zig-zag
   10/10 and 20/20, speed steps; ``--trial-duration`` s each), with sensor noise of
   u, v 0.02 m/s; psi 0.5 deg; x, y 0.2 m; r 0.005 rad/s.
2. **Fit** the default parameters (added masses, linear and quadratic damping) from
   Table 1 as the start, the residuals weighted by those standard deviations.
3. **Tune** the paper controller's seven gains with the same ``[tuning]`` settings and
   seed (the config defaults unless ``--set tuning.KEY=VALUE``) twice: (a) on the
   nominal model (controller model = plant = Table 1; done once, shared by the
   plants), (b) on the fitted model (controller model = plant = fitted vehicle).
4. **Check** on the true plant, over ``--test`` random starts drawn from another key
   (the same distribution as the tuning's, no part in it): Table 3's gains with each
   controller model, (a) with Table 1's model, (b) with the fitted model, and the two
   crossed pairings (gains of one, model of the other), which separate the effect of
   the model from that of the gains. Per combination: the penalised cost J (mean,
   median, 90th percentile over the runs), its tracking and effort parts, the diverged
   fraction.

Usage: ``PYTHONPATH=. python benchmarks/identify_tune.py [--plants 4] [--test 256]
[--trial-duration 40] [--set tuning.steps=40 ...] [--out FILE]``. Writes
``benchmarks/results/identify_tune.json`` (the settings, per plant the hidden and the
fitted errors and every held-out summary, the aggregate over the plants, the machine),
which docs/guide.md quotes. Public API only.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import auvjax as aj  # noqa: E402
import tuning  # noqa: E402
from auvjax import ident  # noqa: E402
from auvjax.batch import fetch_batch  # noqa: E402
from machine import machine  # noqa: E402

OUT = Path(__file__).resolve().parent / "results" / "identify_tune.json"
SIGMA = {"x": 0.2, "y": 0.2, "psi": math.radians(0.5), "u": 0.02, "v": 0.02, "r": 0.005}
DAMPING = ("X_u", "Y_v", "N_r", "X_uu", "Y_vv", "N_rr")
ADDED = ("X_udot", "Y_vdot", "N_rdot")
RANGES = {**{n: (0.3, 0.5) for n in DAMPING}, **{n: (0.2, 0.3) for n in ADDED}}
#: The trials: (kind, yaw torque [N m]); the manoeuvre's defaults otherwise.
TRIALS = (("turning-circle", 20.0), ("turning-circle", 40.0), ("zigzag-10", 20.0),
          ("zigzag-20", 40.0), ("speed-steps", 20.0))
N_SUB = 4
#: The starts of the tuning and of the check: within 15 m of the path's start, heading
#: within +-1 rad of the path's, u(0) in [0.05, 1] m/s (the [montecarlo] defaults).
STARTS = ["montecarlo.offset_max=15.0", "montecarlo.heading_min=-1.0",
          "montecarlo.heading_max=1.0"]
TEST_KEY = 20260
#: A fit counts as at the noise floor when 2 cost / samples is below this (~1 expected).
FLOOR = 1.5


def hidden_errors(rng) -> dict:
    """``{name: relative error}``: magnitude uniform in :data:`RANGES`, random sign
    (``+`` = larger in magnitude than Table 1)."""
    return {n: float(rng.choice([-1.0, 1.0]) * rng.uniform(*RANGES[n])) for n in ident.DEFAULT_FREE}


def perturbed(vp, errors: dict):
    return vp._replace(**{n: float(getattr(vp, n)) * (1.0 + e) for n, e in errors.items()})


def trials(plant, seed: int, duration: float) -> list:
    """The noisy logs of :data:`TRIALS` on ``plant``."""
    return [ident.add_noise(ident.run_manoeuvre(
        ident.Manoeuvre(kind=k, duration=duration, tau_r=tr, n_sub=N_SUB), plant),
        SIGMA, seed=seed + i) for i, (k, tr) in enumerate(TRIALS)]


def vehicle_overrides(vp) -> list:
    """``--set`` lines making ``vp`` the configured vehicle: the controller's model and,
    with no ``[plant]`` error or ``rel_*`` spread, the tuning's plant too."""
    return [f"vehicle.{n}={float(getattr(vp, n))!r}" for n in ident.DEFAULT_FREE]


def on_plant(batch, vp):
    """``batch`` with every run's plant vehicle replaced by ``vp``."""
    return batch._replace(vehicle=jax.tree.map(lambda a, v: jnp.full_like(a, v),
                                               batch.vehicle, vp))


def summary(model, theta, batch, penalty: float) -> dict:
    """Held-out summary of ``theta`` under ``model`` (its controller's model) on
    ``batch``: penalised J's mean/median/p90, tracking and effort means over the runs
    that reached the horizon, the diverged fraction."""
    t = jax.tree.map(np.asarray, fetch_batch(model.run_terms(theta, batch)))
    J = np.where(t.ok, t.J, penalty)
    ok = t.ok.astype(bool)
    mean_ok = lambda x: float(np.mean(x[ok])) if ok.any() else float("nan")  # noqa: E731
    return {"J_mean": float(np.mean(J)), "J_median": float(np.median(J)),
            "J_p90": float(np.percentile(J, 90)), "tracking": mean_ok(t.tracking),
            "effort": mean_ok(t.effort), "diverged": float(1.0 - ok.mean()), "n": int(J.size)}


def tune_on(vp, extra: list):
    """``(cfg, TuneResult)``: the gains tuned with ``vp`` as controller model and plant."""
    cfg = aj.load_config(overrides=STARTS + extra + vehicle_overrides(vp))
    return cfg, tuning.tune(cfg, tuning.settings_from_config(cfg), progress=False)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plants", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--test", type=int, default=256)
    ap.add_argument("--trial-duration", type=float, default=40.0)
    ap.add_argument("--set", action="append", default=[], dest="sets",
                    help="a [tuning] override, e.g. tuning.steps=40 (repeatable)")
    ap.add_argument("--out", type=Path, default=OUT)
    a = ap.parse_args(argv)
    t_start = time.perf_counter()
    nominal = aj.VehicleParams()
    rng = np.random.default_rng(a.seed)

    t0 = time.perf_counter()
    cfg_a, res_a = tune_on(nominal, a.sets)
    s = res_a.settings
    print(f"(a) tuned on Table 1 in {time.perf_counter() - t0:.0f} s: held-out "
          f"{res_a.baseline['J']:.4g} -> {res_a.best_heldout:.4g}", flush=True)
    mc = aj.MonteCarlo.from_section(cfg_a.sections["montecarlo"])
    test = tuning.sample_batch(jax.random.key(TEST_KEY), a.test, cfg_a.scenario, mc)
    theta3 = res_a.space.to_theta(res_a.params)  # Table 3

    plants = []
    for p in range(a.plants):
        errors = hidden_errors(rng)
        true = perturbed(nominal, errors)
        t0 = time.perf_counter()
        logs = trials(aj.NominalPlant(true), seed=1000 * (a.seed + 1) + 10 * p,
                      duration=a.trial_duration)
        fit = ident.fit(logs, start=nominal, sigma=SIGMA, n_sub=N_SUB)
        t_fit = time.perf_counter() - t0
        fitted = fit.vehicle
        # 2 cost / samples is ~1 at the noise floor (every column of every row measured)
        cost_ratio = 2.0 * fit.cost / sum(6 * len(lg.t) for lg in logs)
        t0 = time.perf_counter()
        cfg_b, res_b = tune_on(fitted, a.sets)
        t_tune = time.perf_counter() - t0
        truth = on_plant(test, true)
        ev = {
            "table3_table1_model": summary(res_a.model, theta3, truth, s.penalty),
            "table3_fitted_model": summary(res_b.model, theta3, truth, s.penalty),
            "a_nominal_tuned": summary(res_a.model, res_a.best_theta, truth, s.penalty),
            "b_fitted_tuned": summary(res_b.model, res_b.best_theta, truth, s.penalty),
            "gains_a_fitted_model": summary(res_b.model, res_a.best_theta, truth, s.penalty),
            "gains_b_table1_model": summary(res_a.model, res_b.best_theta, truth, s.penalty),
        }
        row = {
            "plant": p, "hidden_errors": errors,
            "true": {n: float(getattr(true, n)) for n in ident.DEFAULT_FREE},
            "fit": {"estimates": dict(zip(fit.names, map(float, fit.estimates))),
                    "standard_errors": dict(zip(fit.names, map(float, fit.se))),
                    "relative_errors": {n: float(e / getattr(true, n) - 1.0)
                                        for n, e in zip(fit.names, fit.estimates)},
                    "converged": fit.converged, "steps": fit.steps, "cost": fit.cost,
                    "cost_ratio": cost_ratio, "at_noise_floor": cost_ratio < FLOOR,
                    "warnings": list(fit.warnings), "wall_s": t_fit},
            "b_tuning": {"best_values": res_b.best_values, "heldout_table3": res_b.baseline["J"],
                         "heldout_best": res_b.best_heldout, "best_step": res_b.best_step,
                         "wall_s": t_tune},
            "true_plant": ev,
            "b_beats_a": ev["b_fitted_tuned"]["J_mean"] < ev["a_nominal_tuned"]["J_mean"],
            # fewer diverged runs, or as many and a lower tracking ISE
            "b_tracks_better": (ev["b_fitted_tuned"]["diverged"], ev["b_fitted_tuned"]["tracking"])
                               < (ev["a_nominal_tuned"]["diverged"], ev["a_nominal_tuned"]["tracking"]),
        }
        plants.append(row)
        worst = max(abs(v) for v in row["fit"]["relative_errors"].values())
        print(f"plant {p}: fit {t_fit:.0f} s (worst relative error {worst:.3f}, cost ratio "
              f"{cost_ratio:.3g}), tune "
              f"{t_tune:.0f} s; J on the true plant: Table 3 "
              f"{ev['table3_table1_model']['J_mean']:.4g}, (a) "
              f"{ev['a_nominal_tuned']['J_mean']:.4g}, (b) {ev['b_fitted_tuned']['J_mean']:.4g}",
              flush=True)

    combos = list(plants[0]["true_plant"]) if plants else []
    fitted_ok = [r for r in plants if r["fit"]["converged"] and r["fit"]["at_noise_floor"]]

    def aggregate(rows):
        return {c: {"J_mean_over_plants": float(np.mean([r["true_plant"][c]["J_mean"]
                                                         for r in rows])),
                    "J_median_of_plant_means": float(np.median([r["true_plant"][c]["J_mean"]
                                                                for r in rows])),
                    "diverged_mean": float(np.mean([r["true_plant"][c]["diverged"]
                                                    for r in rows]))}
                for c in combos} if rows else {}

    agg = {"all_plants": aggregate(plants), "plants_fitted_to_the_noise_floor": aggregate(fitted_ok)}
    out = {
        "what": "identify -> tune -> check: held-out cost on the true plant of the paper "
                "controller's gains tuned on Table 1 (a) and on the fitted model (b)",
        "settings": {"plants": a.plants, "seed": a.seed, "test_runs": a.test,
                     "test_key": TEST_KEY, "trial_duration_s": a.trial_duration,
                     "trials": [{"kind": k, "tau_r": tr} for k, tr in TRIALS],
                     "n_sub": N_SUB, "sigma": SIGMA, "error_ranges": RANGES,
                     "starts": STARTS, "tuning_overrides": a.sets,
                     "tuning": s.as_dict()},
        "a_tuning": {"best_values": res_a.best_values, "heldout_table3": res_a.baseline["J"],
                     "heldout_best": res_a.best_heldout, "best_step": res_a.best_step},
        "plants": plants,
        "aggregate": agg,
        "b_beats_a_count": int(sum(r["b_beats_a"] for r in plants)),
        "b_tracks_better_count": int(sum(r["b_tracks_better"] for r in plants)),
        "plants_fitted_to_the_noise_floor": [r["plant"] for r in fitted_ok],
        "wall_s": time.perf_counter() - t_start,
        "machine": machine(),
    }
    a.out.write_text(json.dumps(out, indent=1))
    print(json.dumps({"aggregate": agg, "b_beats_a_count": out["b_beats_a_count"],
                      "b_tracks_better_count": out["b_tracks_better_count"],
                      "plants_fitted_to_the_noise_floor": out["plants_fitted_to_the_noise_floor"],
                      "wall_s": out["wall_s"]}, indent=1))


if __name__ == "__main__":
    main()
