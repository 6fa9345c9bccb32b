# %% [markdown]
# # 05 - Identify, tune, check: gains tuned on a fitted model, judged on the true vehicle
#
# Every gain the tuner returns is tuned on a model, and a user's real vehicle is not
# Table 1. This notebook runs the workflow an engineer would follow with a new
# vehicle:
#
# 1. a **true vehicle** whose errors against Table 1 we hide from the workflow (the
#    damping coefficients 30-50 % off, the added masses 20-30 % off, each with a random
#    sign; the mass and yaw inertia known, as for a weighed vehicle);
# 2. **trials** on it (turning circles, zig-zag 10/10 and 20/20, speed steps), logged
#    with realistic sensor noise;
# 3. a **fit** of the added masses and damping to those logs, from Table 1
#    (`auvjax.ident`, docs/identification.md);
# 4. the paper controller's seven gains **tuned twice** with the same settings and
#    seed: (a) on the nominal model (controller model = plant = Table 1), (b) on the
#    fitted model (controller model = plant = fitted vehicle);
# 5. a **check** of both on the true plant, over random starts that played no part in
#    the tuning, each with its own controller model, with Table 3's gains for
#    reference.
#
# `benchmarks/identify_tune.py` runs the same workflow on several hidden vehicles and
# stores the result (`benchmarks/results/identify_tune.json`, quoted in
# docs/guide.md).
#
# **Size knob.** `AUVJAX_NB_SIZE=ci`: 10 s trials, two tuning steps on 6 s runs, 4
# test runs: it exercises every step, its numbers mean little; `full`: 40 s trials,
# the `[tuning]` defaults (80 steps of 16 runs x 60 s) and 256 test runs.

# %%
import os

SIZE = os.environ.get("AUVJAX_NB_SIZE", "full")
if SIZE not in ("ci", "full"):
    raise ValueError(f"AUVJAX_NB_SIZE must be 'ci' or 'full', got {SIZE!r}")
TRIAL_S, N_SUB = {"ci": (10.0, 2), "full": (40.0, 4)}[SIZE]  # trial length [s], RK4 steps a row
TUNING = {
    "ci": ["tuning.steps=2", "tuning.batch=2", "tuning.heldout=4", "tuning.eval_every=2",
           "tuning.horizon=6.0", "tuning.dt=0.05", "tuning.learning_rate=0.2"],
    "full": [],
}[SIZE]
N_TEST = {"ci": 4, "full": 256}[SIZE]  # ci: the held-out size, so its program is reused
SIM_HORIZON = {"ci": 6.0, "full": 60.0}[SIZE]

# %%
%matplotlib inline
import math

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import numpy as np
from IPython.display import Markdown, display
from matplotlib.figure import Figure

import auvjax as aj
import tuning
from auvjax import ident

# %% [markdown]
# ## 1. The true vehicle
#
# Each fitted quantity of Table 1 is multiplied by `1 + e`, `|e|` uniform in 30-50 %
# (damping) or 20-30 % (added masses), the sign at random (`+`: larger in magnitude
# than Table 1). The draw is seeded: the same vehicle as plant 0 of
# `benchmarks/identify_tune.py`. From here on the workflow sees this vehicle only
# through the trials' logs.

# %%
NOMINAL = aj.VehicleParams()
NAMES = ident.DEFAULT_FREE  # added masses, linear and quadratic damping
DAMPING = ("X_u", "Y_v", "N_r", "X_uu", "Y_vv", "N_rr")
rng = np.random.default_rng(0)
hidden = {n: float(rng.choice([-1.0, 1.0]) * rng.uniform(*((0.3, 0.5) if n in DAMPING
                                                        else (0.2, 0.3)))) for n in NAMES}
TRUE = NOMINAL._replace(**{n: float(getattr(NOMINAL, n)) * (1.0 + e)
                           for n, e in hidden.items()})
true_plant = aj.NominalPlant(TRUE)

# %% [markdown]
# ## 2. Trials on the true plant, with sensor noise
#
# Open-loop ITTC-style trials (`ident.run_manoeuvre`; a yaw torque plays the rudder
# of a fully actuated vehicle): turning circles at 20 and 40 N m (two yaw rates, so the
# linear and quadratic yaw damping separate), zig-zag 10/10 and 20/20, and speed steps
# for surge. Noise as from a DVL, a compass and USBL: u, v 0.02 m/s; psi 0.5 deg; x, y
# 0.2 m; r 0.005 rad/s.

# %%
SIGMA = {"x": 0.2, "y": 0.2, "psi": math.radians(0.5), "u": 0.02, "v": 0.02, "r": 0.005}
TRIALS = (("turning-circle", 20.0), ("turning-circle", 40.0), ("zigzag-10", 20.0),
          ("zigzag-20", 40.0), ("speed-steps", 20.0))
logs = [ident.add_noise(ident.run_manoeuvre(
    ident.Manoeuvre(kind=k, duration=TRIAL_S, tau_r=tr, n_sub=N_SUB), true_plant),
    SIGMA, seed=1000 + i) for i, (k, tr) in enumerate(TRIALS)]
fig = Figure(figsize=(7.0, 3.2), layout="constrained")
ax_xy, ax_u = fig.subplots(1, 2)
for lg, (k, tr) in zip(logs, TRIALS):
    ax_xy.plot(lg.state[:, 0], lg.state[:, 1], ".", ms=1.5, label=f"{k} ({tr:g} N m)")
    ax_u.plot(lg.t, lg.state[:, 3], ".", ms=1.5)
ax_xy.set_aspect("equal", adjustable="datalim")
ax_xy.set_xlabel("x [m]")
ax_xy.set_ylabel("y [m]")
ax_xy.legend(fontsize=7)
ax_u.set_xlabel("t [s]")
ax_u.set_ylabel("u (measured) [m/s]")
display(fig)

# %% [markdown]
# ## 3. The fit, from Table 1
#
# Multiple shooting and Levenberg-Marquardt with exact Jacobians (`ident.fit`), the
# residuals weighted by the sensors' standard deviations. The table compares Table 1,
# the hidden truth and the estimate with its standard error.

# %%
fit = ident.fit(logs, start=NOMINAL, sigma=SIGMA, n_sub=N_SUB)
FITTED = fit.vehicle
print(f"converged: {fit.converged} in {fit.steps} steps; cost {fit.cost:.4g} "
      f"({sum(len(lg.t) for lg in logs) * 6} residuals of unit variance)")
for w in fit.warnings:
    print("warning:", w)
rows = ["| parameter | Table 1 | true | fitted +- se | error of Table 1 | error of the fit |",
        "|---|---|---|---|---|---|"]
err_nom, err_fit = [], []
for n, est, se in zip(fit.names, fit.estimates, fit.se):
    tv = float(getattr(TRUE, n))
    err_nom.append(float(getattr(NOMINAL, n)) / tv - 1.0)
    err_fit.append(float(est) / tv - 1.0)
    rows.append(f"| {n} | {float(getattr(NOMINAL, n)):.4g} | {tv:.4g} | {est:.4g} +- "
                f"{se:.2g} | {err_nom[-1]:+.1%} | {err_fit[-1]:+.1%} |")
display(Markdown("\n".join(rows)))
rms = lambda e: float(np.sqrt(np.mean(np.square(e))))  # noqa: E731
print(f"rms relative error: Table 1 {rms(err_nom):.1%}, fitted {rms(err_fit):.1%}")
assert fit.converged and set(fit.names) == set(NAMES), (fit.names, fit.warnings)
# the fit must be far closer to the truth than the start (at full size: within 10 %)
assert rms(err_fit) < 0.5 * rms(err_nom), (rms(err_fit), rms(err_nom))
if SIZE == "full":
    assert max(map(abs, err_fit)) < 0.10, err_fit

# %%
zz = 3  # the zig-zag 20/20: the fitted model's run over the log
fig = Figure(figsize=(7.0, 4.0), layout="constrained")
axs = fig.subplots(3, 1, sharex=True)
for ax, (i, lab) in zip(axs, ((2, "psi [rad]"), (5, "r [rad/s]"), (4, "v [m/s]"))):
    ax.plot(logs[zz].t, logs[zz].state[:, i], ".", ms=1.5, color="0.6", label="log")
    ax.plot(logs[zz].t, fit.predictions[zz][:, i], lw=1.2, label="fitted model")
    ax.set_ylabel(lab)
    ax.grid(alpha=0.3)
axs[0].legend(fontsize=8)
axs[-1].set_xlabel("t [s]")
display(fig)

# %% [markdown]
# ## 4. Two tunings, same settings and seed
#
# The `[vehicle]` section sets the controller's model and, with no `[plant]` error and
# no `rel_*` spread, the tuning's plant: (a) tunes with Table 1 in both roles, (b) with
# the fitted vehicle in both. Starts within 15 m of the path's start, heading within
# +-1 rad of the path's (`[montecarlo]`); everything else as `auvjax tune` would use.

# %%
STARTS = ["montecarlo.offset_max=15.0", "montecarlo.heading_min=-1.0",
          "montecarlo.heading_max=1.0"]


def tune_on(vp):
    cfg = aj.load_config(overrides=STARTS + TUNING + [
        f"vehicle.{n}={float(getattr(vp, n))!r}" for n in NAMES])
    return cfg, tuning.tune(cfg, tuning.settings_from_config(cfg), progress=False)


cfg_a, res_a = tune_on(NOMINAL)
cfg_b, res_b = tune_on(FITTED)
rows = ["| gain | Table 3 | (a) tuned on Table 1 | (b) tuned on the fit |", "|---|---|---|---|"]
for k in res_a.best_values:
    rows.append(f"| {k} | {getattr(cfg_a.params.gains, k):.4g} | {res_a.best_values[k]:.4g} | "
                f"{res_b.best_values[k]:.4g} |")
display(Markdown("\n".join(rows)))
for name, r in (("(a)", res_a), ("(b)", res_b)):
    print(f"{name} held-out cost on its own model: Table 3 {r.baseline['J']:.4g} -> "
          f"{r.best_heldout:.4g} (step {r.best_step})")
    assert r.best_heldout <= r.baseline["J"]  # the selection keeps the start if nothing is better

# %% [markdown]
# ## 5. The check: held-out cost on the true plant
#
# A test batch from another key (no part in either tuning), every run's plant vehicle
# replaced by the true one. Each set of gains runs with its own controller model; the
# crossed pairings separate what the model does from what the gains do. J is the
# tuner's cost (tracking ISE plus normalised effort; a diverged run costs the penalty,
# 1e4).

# %%
mc = aj.MonteCarlo.from_section(cfg_a.sections["montecarlo"])
test = tuning.sample_batch(jax.random.key(20260), N_TEST, cfg_a.scenario, mc)
test = test._replace(vehicle=jax.tree.map(lambda a, v: jnp.full_like(a, v), test.vehicle,
                                          TRUE))
theta3 = res_a.space.to_theta(res_a.params)
combos = {"Table 3, Table 1 model": (res_a.model, theta3),
          "Table 3, fitted model": (res_b.model, theta3),
          "(a) tuned on Table 1": (res_a.model, res_a.best_theta),
          "(b) tuned on the fit": (res_b.model, res_b.best_theta),
          "gains (a), fitted model": (res_b.model, res_a.best_theta),
          "gains (b), Table 1 model": (res_a.model, res_b.best_theta)}
penalty = res_a.settings.penalty
check = {}
for name, (model, th) in combos.items():
    t = jax.tree.map(np.asarray, model.run_terms(th, test))
    check[name] = (np.where(t.ok, t.J, penalty), t.ok.astype(bool), t)
rows = ["| on the true plant | mean J | median J | p90 J | tracking | effort | diverged |",
        "|---|---|---|---|---|---|---|"]
for name, (J, ok, t) in check.items():
    tr = np.mean(t.tracking[ok]) if ok.any() else float("nan")
    ef = np.mean(t.effort[ok]) if ok.any() else float("nan")
    rows.append(f"| {name} | {J.mean():.4g} | {np.median(J):.4g} | {np.percentile(J, 90):.4g}"
                f" | {tr:.4g} | {ef:.4g} | {1 - ok.mean():.2f} |")
display(Markdown("\n".join(rows)))
# the fitted model's gains are checked on the plant they were fitted to: none may diverge
assert check["(b) tuned on the fit"][1].all(), "a run diverged under the fitted model's gains"
Ja, oka, ta = check["(a) tuned on Table 1"]
Jb, okb, tb = check["(b) tuned on the fit"]
track = lambda ok, t: float(np.mean(t.tracking[ok])) if ok.any() else float("inf")  # noqa: E731
print(f"mean J: (b) {Jb.mean():.4g} vs (a) {Ja.mean():.4g} -> "
      f"{'(b) lower' if Jb.mean() < Ja.mean() else '(a) lower'}; tracking ISE: (b) "
      f"{track(okb, tb):.4g} vs (a) {track(oka, ta):.4g}; effort: (b) "
      f"{np.mean(tb.effort[okb]):.4g} vs (a) {np.mean(ta.effort[oka]) if oka.any() else float('nan'):.4g}")
if SIZE == "full":  # the fitted model tracks the true vehicle better (fewer divergences or lower ISE)
    assert (1 - okb.mean(), track(okb, tb)) < (1 - oka.mean(), track(oka, ta))

# %%
fig = Figure(figsize=(7.0, 3.0), layout="constrained")
ax = fig.subplots()
for i, name in enumerate(combos):
    J = check[name][0]
    ax.boxplot(np.minimum(J, 2 * np.percentile(np.concatenate(
        [c[0] for c in check.values()]), 75)), positions=[i], widths=0.6)
ax.set_xticks(range(len(combos)), [n.replace(", ", ",\n") for n in combos], fontsize=7)
ax.set_ylabel("J_i on the true plant (clipped)")
ax.grid(alpha=0.3, axis="y")
display(fig)

# %% [markdown]
# ## 6. One run on the true plant, the paper's start
#
# The Sec. 4 start (47 m off the path) on the true vehicle, with the gains and model of
# (a) and of (b).

# %%
opts = aj.SimOptions(dt=0.01, horizon=SIM_HORIZON, save_every=10, precision="float64")
runs = {}
for name, cfg, res in (("(a) Table 1", cfg_a, res_a), ("(b) fitted", cfg_b, res_b)):
    p = res.space.apply(res.best_theta, cfg.params)
    runs[name] = aj.simulate(cfg_a.scenario, opts, true_plant, params=p)
fig = Figure(figsize=(7.0, 5.5), layout="constrained")
ax0, ax1, ax2 = fig.subplots(3, 1, gridspec_kw={"height_ratios": (2, 1, 1)})
for name, sol in runs.items():
    tr = jax.tree.map(np.asarray, sol.trajectory)
    ax0.plot(tr.x, tr.y, label=f"{name} ({sol.status_name()})")
    ax1.plot(tr.t, tr.y_e, label=name)
    ax2.plot(tr.t, tr.u, label=name)
eta_max = max(float(np.max(np.asarray(s.trajectory.eta))) for s in runs.values())
px, py = jax.vmap(cfg_a.scenario.path.point)(jnp.linspace(0.0, eta_max * 1.05 + 1.0, 300))
ax0.plot(px, py, "k--", lw=1, label="path")
ax0.set_aspect("equal", adjustable="datalim")
ax0.legend(fontsize=8)
for a, lab in zip((ax1, ax2), ("y_e [m]", "u [m/s]")):
    a.set_ylabel(lab)
    a.grid(alpha=0.3)
ax2.set_xlabel("t [s]")
display(fig)

# %% [markdown]
# **Reading the result.** The fit brings every parameter within a few per cent of the
# truth. What that buys on the true vehicle depends on the direction of Table 1's
# errors, because the paper's law cancels the model's damping and Coriolis terms
# (feedback linearisation): where Table 1 has *more* surge drag than the vehicle, the
# nominal controller pushes harder as it speeds up, and the surge speed runs away
# (every run diverges); where Table 1 has *less* drag, the nominal controller lets the
# vehicle's own damping work for free, tracks a little worse and spends less effort,
# and the cost J, which charges the effort, can favour it. The gains themselves move
# little between (a) and (b): the crossed pairings land next to the runs with the same
# model, not the same gains. `benchmarks/identify_tune.py` repeats the workflow on
# several hidden vehicles; its stored result is quoted in docs/guide.md ("Identify,
# tune, check").
