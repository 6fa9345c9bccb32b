"""The search parts of ``bench_tuning.py`` (its command line runs them).

Part ``compare`` -- the batch cost J(θ) (fixed training batch) minimised from the Table 3
gains by (a) Adam on the gradient (the tuner's optimiser), (b) CMA-ES (the ``cma``
package, an optional dependency: ``pip install cma``), its population evaluated as one
vmapped batch, and (c) random search (Gaussian around the paper gains in log space,
same population size), each for the same wall-clock budget after compilation. Prints
the best training cost and its held-out cost against wall time.

Part ``robust`` -- tuned schedule against tuned constants, and CVaR against mean tuning,
through ``tuning.tune`` on plant distributions, scored on a fresh test set; with
``--tail-bound`` a lower bound on any gains' tail cost (``tail_bound.py``).
"""

from __future__ import annotations

import json
import os
import time

from bench_tuning_common import machine, setup


def _space(a, sc, params, mc):
    """The tuned parameter space of ``--space`` around the paper controller's parameters
    ``params``: ``constants`` (the 7 gains of Table 3) or ``schedule`` (8-knot speed
    schedules of k0-k5 and the 8-knot spline transition with u1, u2: 57 coordinates),
    built by the tuner's own ``[tuning]`` settings."""
    import dataclasses

    import auvjax as aj
    import tuning

    s = tuning.settings_from_config(aj.load_config())
    if a.space == "schedule":
        s = dataclasses.replace(s, schedule="speed", knots=8, transition_shape="spline",
                                shape_knots=8)
    return s.space(params, scenario=sc, mc=mc)


def bench_compare(a):
    """Adam (gradient) vs CMA-ES vs random search on the same cost, equal wall budgets,
    same devices and batch sizes, one process for all seeds (compiled once)."""
    import numpy as np
    from jax.flatten_util import ravel_pytree

    from auvjax.batch import default_cpu_devices

    jax, aj, CostModel, CostWeights, build_space, DEFAULT_TUNE, sample_batch = setup(
        a.devices or default_cpu_devices())
    print(f"{len(jax.devices())} device(s): Adam's gradient batch and the CMA-ES / random "
          f"search populations alike are split over them; load average {os.getloadavg()}",
          flush=True)
    import dataclasses

    import jax.numpy as jnp
    import optax

    import tuning

    sc = aj.paper_scenario()
    params = aj.PaperController().default_params(sc)
    space = _space(a, sc, params, None)
    grad = a.gradient or ("forward" if a.space == "constants" else "reverse")
    opts = aj.SimOptions(dt=a.dt, horizon=a.horizon, save_every=None, precision="float64",
                         checkpoint=grad == "reverse")
    m = CostModel(sc, space, opts, CostWeights(), gradient=grad, params=params)
    th0 = space.to_theta(params)
    x0, unravel = ravel_pytree(jax.tree.map(jnp.asarray, th0))
    x0 = np.asarray(x0)
    d, pop = x0.size, a.popsize
    print(f"space {a.space}: {d} parameters; gradient {grad}; popsize {pop}", flush=True)

    out = dict(args=vars(a), machine=machine(), n_params=int(d), seeds={})
    for seed in [int(x) for x in a.seeds.split(",")]:
        k_train, k_held = jax.random.split(jax.random.key(seed))
        train = sample_batch(k_train, a.batch, sc, None)
        held = sample_batch(k_held, a.heldout, sc, None)
        pop_cost = lambda X: np.asarray(  # noqa: E731
            m.population_value(jax.vmap(unravel)(jnp.asarray(X)), train).J)
        held_cost = lambda x: float(m.value(unravel(jnp.asarray(x)), held).J)  # noqa: E731
        t = time.perf_counter()
        pop_cost(np.tile(x0, (pop, 1)))
        jax.block_until_ready(m.value_and_grad(th0, train))
        h0 = held_cost(x0)
        print(f"seed {seed}: compile/warm-up {time.perf_counter() - t:.0f} s; J_held(paper) = "
              f"{h0:.6g}", flush=True)
        logs = {}
        # (a) Adam: the tuner's optimiser, its steps sized to the budget. Warm up on an
        # updated θ too: the optimiser's output arrays may not hit the same compiled
        # program as θ0's NumPy leaves (seed 0 of the first run lost its budget to it).
        st = tuning.settings_from_config(aj.load_config())
        tx = tuning.make_optimizer(st)
        th_w = optax.apply_updates(th0, tx.update(m.value_and_grad(th0, train)[1],
                                                  tx.init(th0), th0)[0])
        jax.block_until_ready(m.value_and_grad(th_w, train))
        t = time.perf_counter()
        for _ in range(2):
            jax.block_until_ready(m.value_and_grad(th_w, train))
        steps = max(1, int(a.budget / ((time.perf_counter() - t) / 2)))
        st = dataclasses.replace(st, steps=steps, learning_rate=a.lr)
        tx = tuning.make_optimizer(st)
        th, ost = th0, tx.init(th0)
        log, t0 = [], time.perf_counter()
        best_x, best_f = x0.copy(), float("inf")
        while time.perf_counter() - t0 < a.budget:
            aux, g = m.value_and_grad(th, train)
            f = float(aux.J)
            if f < best_f:
                best_f, best_x = f, np.asarray(ravel_pytree(th)[0])
            log.append((time.perf_counter() - t0, best_f, best_x.copy()))
            upd, ost = tx.update(g, ost, th)
            th = optax.apply_updates(th, upd)
        logs["adam"] = log
        # (b) CMA-ES, its population one vmapped, sharded batch
        import cma

        es = cma.CMAEvolutionStrategy(x0, a.sigma, {"popsize": pop, "seed": seed + 1,
                                                    "verbose": -9})
        log, t0 = [], time.perf_counter()
        best_x, best_f = x0.copy(), float("inf")
        while time.perf_counter() - t0 < a.budget:
            X = np.array(es.ask())
            F = pop_cost(X)
            es.tell(list(X), list(F))
            i = int(np.argmin(F))
            if F[i] < best_f:
                best_f, best_x = float(F[i]), X[i].copy()
            log.append((time.perf_counter() - t0, best_f, best_x.copy()))
        logs["cmaes"] = log
        # (c) random search around the paper gains
        rng = np.random.default_rng(seed + 2)
        log, t0 = [], time.perf_counter()
        best_x, best_f = x0.copy(), float(pop_cost(np.tile(x0, (pop, 1)))[0])
        while time.perf_counter() - t0 < a.budget:
            X = x0 + a.sigma * rng.standard_normal((pop, d))
            F = pop_cost(X)
            i = int(np.argmin(F))
            if F[i] < best_f:
                best_f, best_x = float(F[i]), X[i].copy()
            log.append((time.perf_counter() - t0, best_f, best_x.copy()))
        logs["random"] = log
        res = {"heldout_paper": h0}
        for name, lg in logs.items():
            # held-out cost of the best-so-far point at ~40 times along the run
            idx = sorted(set(np.linspace(0, len(lg) - 1, min(len(lg), a.curve_points)).astype(int)))
            curve = [(lg[k][0], lg[k][1], held_cost(lg[k][2])) for k in idx]
            res[name] = dict(iterations=len(lg), curve=curve, final_heldout=curve[-1][2],
                             final_train=lg[-1][1])
        target = res["cmaes"]["final_heldout"]
        hit = next((tm for tm, _, hc in res["adam"]["curve"] if hc <= target), None)
        res["adam_reaches_cmaes_at_s"] = hit
        res["adam_reaches_cmaes_frac"] = None if hit is None else hit / a.budget
        out["seeds"][seed] = res
        print(f"  held-out final: adam {res['adam']['final_heldout']:.6g} "
              f"({res['adam']['iterations']} it), cmaes {target:.6g} "
              f"({res['cmaes']['iterations']} it), random {res['random']['final_heldout']:.6g}; "
              "adam reaches CMA-ES's final held-out cost at "
              + (f"{hit:.1f} s = {100 * hit / a.budget:.0f}% of the budget" if hit is not None
                 else "never within the budget"), flush=True)
    out["machine_after"] = machine()
    if a.save:
        with open(a.save, "w") as fh:
            json.dump(out, fh, indent=1)
        print(f"saved {a.save}")


ROBUST_DISTS = {
    # the thruster-limited plant (clipped forces, a tunnel thruster that loses its force
    # with speed) with its limits and thruster curve drawn per run
    "thruster": ("thruster-limited", ["montecarlo.rel_tau_max=0.3",
                                      "montecarlo.rel_lateral_u_half=0.5"]),
    # an unknown 0.3 m/s current, speed and direction drawn per run, plus model error
    "current": ("current", ["montecarlo.rel_current_speed=0.5",
                            "montecarlo.current_direction_spread=3.141592653589793",
                            "montecarlo.rel_all=0.1"]),
}


def bench_robust(a):
    """Tuned schedule vs tuned constants, and CVaR vs mean tuning, through
    ``tuning.tune`` on plant distributions; scored on a fresh test set (new starts and
    plants): mean and CVaR_0.1 of the penalised per-run cost."""
    import numpy as np
    from jax.flatten_util import ravel_pytree

    from auvjax.batch import default_cpu_devices

    jax, aj, CostModel, CostWeights, build_space, DEFAULT_TUNE, sample_batch = setup(
        a.devices or default_cpu_devices())
    import tuning
    from auvjax.batch import fetch_batch
    from tail_bound import tail_bound

    common = [f"tuning.horizon={a.horizon}", f"tuning.dt={a.dt}", f"tuning.batch={a.batch}",
              f"tuning.steps={a.steps}", f"tuning.heldout={a.heldout}",
              "tuning.eval_every=5", "tuning.gradient=\"reverse\"",
              f"tuning.learning_rate={a.lr}"]
    variants = {"constants-mean": [], "schedule-mean": [
        "tuning.schedule=\"speed\"", "tuning.transition_shape=\"spline\""],
        "constants-cvar": ["tuning.objective=\"cvar\""],
        # CVaR over the worst 30 % in training (a larger, less noisy tail), scored on
        # the test set's worst 10 % like the others
        "constants-cvar30": ["tuning.objective=\"cvar\"", "tuning.cvar_alpha=0.3"],
        "schedule-cvar": ["tuning.schedule=\"speed\"", "tuning.transition_shape=\"spline\"",
                          "tuning.objective=\"cvar\""]}
    out = dict(args=vars(a), machine=machine(), dists={})
    for dist in a.dists.split(","):
        scen, extra = ROBUST_DISTS[dist]
        res = {}
        for name in a.variants.split(","):
            cfg = aj.load_config(scenario=scen, overrides=common + extra + variants[name])
            s = tuning.settings_from_config(cfg)
            t = time.perf_counter()
            r = tuning.tune(cfg, s, progress=False)
            wall = time.perf_counter() - t
            mc = aj.MonteCarlo.from_section(cfg.sections["montecarlo"])
            test = sample_batch(jax.random.key(a.test_seed), a.test, cfg.scenario, mc,
                                aj.plant_from_config(cfg))
            th_paper = r.space.to_theta(r.params)  # the starting (paper) parameters
            ev = dict(paper=r.model.evaluate(th_paper, test),
                      tuned=r.model.evaluate(r.best_theta, test))
            for k, th in (("paper", th_paper), ("tuned", r.best_theta)):
                # the test set's CVaR_0.1 whatever alpha the variant trained with
                J_runs = fetch_batch(r.model.run_terms(th, test)).J
                ev[k]["cvar"] = float(tuning.cvar(J_runs, 0.1))
                ev[k]["J_runs_mean"] = float(np.mean(np.asarray(J_runs)))
            n_par = int(ravel_pytree(jax.tree.map(np.asarray, r.best_theta))[0].size)
            res[name] = dict(wall_s=wall, n_params=n_par, best_step=r.best_step, test=ev)
            if a.tail_bound:
                t = time.perf_counter()
                res[name]["tail_bound"] = tb = tail_bound(
                    r, test, 0.1, a.tail_bound, [th_paper])
                print(f"  tail bound ({a.tail_bound} steps per run, {time.perf_counter() - t:.0f} s): "
                      f"CVaR_0.1 {tb['cvar_tuned']:.5g}; tuning each tail run alone "
                      f"{tb['bound']:.5g}: at most {100 * tb['max_reduction']:.1f}% lower",
                      flush=True)
            print(f"{dist:8s} {name:15s} {wall:6.0f} s  test mean {ev['paper']['J']:.5g} -> "
                  f"{ev['tuned']['J']:.5g}, CVaR_0.1 {ev['paper']['cvar']:.5g} -> "
                  f"{ev['tuned']['cvar']:.5g}, diverged {ev['tuned']['diverged']:.3f}",
                  flush=True)
        out["dists"][dist] = res
        if "constants-mean" in res and "schedule-mean" in res:
            c, sch = res["constants-mean"]["test"]["tuned"], res["schedule-mean"]["test"]["tuned"]
            print(f"  schedule vs constants: mean {100 * (1 - sch['J'] / c['J']):+.1f}% lower")
        for cv_name, mn_name in (("constants-cvar", "constants-mean"),
                                 ("constants-cvar30", "constants-mean"),
                                 ("schedule-cvar", "schedule-mean")):
            if mn_name in res and cv_name in res:
                mn, cv = res[mn_name]["test"]["tuned"], res[cv_name]["test"]["tuned"]
                print(f"  {cv_name} vs {mn_name}: CVaR_0.1 "
                      f"{100 * (1 - cv['cvar'] / mn['cvar']):+.1f}% lower, "
                      f"mean {100 * (cv['J'] / mn['J'] - 1):+.1f}% higher")
    out["machine_after"] = machine()
    if a.save:
        with open(a.save, "w") as fh:
            json.dump(out, fh, indent=1, default=float)
        print(f"saved {a.save}")
