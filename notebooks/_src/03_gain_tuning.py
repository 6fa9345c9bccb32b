# %% [markdown]
# # 03 - Tuning the gains by gradient descent through the simulator
#
# The whole closed loop (controller (9)-(31), model (2), RK4) is a JAX function, so the
# cost of a batch of runs can be differentiated with respect to the gains k0..k5, k_u.
# The `tuning` package minimises
#
# `J = mean_i [ w_x ISE x_e + w_y ISE y_e + w_psi ISE psi_e + lambda sum_k int tau_k^2 dt / tau_k_bar^2 ]`
#
# over runs drawn from the `[montecarlo]` distributions (random starts, optionally an
# uncertain plant), with Adam on the log-gains (so they stay positive), a fresh
# minibatch every step, and a fixed held-out batch to select the best gains. A diverged
# run costs `penalty` and contributes no gradient.
#
# We then compare the tuned gains with Table 3 on **new** runs that played no part in
# the tuning, and look at the trajectories before and after.
#
# **Size knob.** `AUVJAX_NB_SIZE=ci`: 10 steps of 4 runs x 20 s at a larger step size
# (0.2), a small run that already lowers the held-out cost (910 -> 331 when we measured
# it); `full`: the `[tuning]` defaults (80 steps of 16 runs x 60 s, step size 0.05).

# %%
import os

SIZE = os.environ.get("AUVJAX_NB_SIZE", "full")
if SIZE not in ("ci", "full"):
    raise ValueError(f"AUVJAX_NB_SIZE must be 'ci' or 'full', got {SIZE!r}")
TUNING = {
    "ci": ["tuning.steps=10", "tuning.batch=4", "tuning.heldout=6", "tuning.eval_every=2",
           "tuning.horizon=20.0", "tuning.dt=0.05", "tuning.learning_rate=0.2"],
    "full": [],
}[SIZE]
N_TEST, SIM_HORIZON = {"ci": 6, "full": 128}[SIZE], {"ci": 40.0, "full": 150.0}[SIZE]

# %%
%matplotlib inline
import dataclasses

import jax

jax.config.update("jax_enable_x64", True)
import jax.numpy as jnp
import numpy as np
from IPython.display import Markdown, display
from matplotlib.figure import Figure

import auvjax as aj
import tuning
from auvjax.config import controller_spec

# %% [markdown]
# ## 1. The configuration
#
# Starts within 15 m of the path's start with a heading within +-60 degrees of the
# path's, u(0) in [0.05, 1] m/s, and a plant whose Table 1 entries are off by up to
# +-10 %. Every key is a `[tuning]` or `[montecarlo]` entry of the config schema
# (`docs/guide.md`); the same run from the shell is
# `auvjax tune --set tuning.steps=10 ... --out DIR`.

# %%
cfg = aj.load_config(overrides=[
    "montecarlo.offset_max=15.0", "montecarlo.heading_min=-1.0",
    "montecarlo.heading_max=1.0", "montecarlo.rel_all=0.1", *TUNING,
])
settings = tuning.settings_from_config(cfg)
print({k: getattr(settings, k) for k in ("steps", "batch", "heldout", "horizon", "dt",
                                         "gradient", "learning_rate", "tune")})

# %%
result = tuning.tune(cfg, settings, out_dir=None, progress=False)
print(f"{result.step} steps; best held-out cost at step {result.best_step}: "
      f"{result.best_heldout:.4g} (Table 3 gains: {result.baseline['J']:.4g})")
rows = ["| gain | Table 3 | tuned |", "|---|---|---|"]
paper = dict(cfg.params.gains._asdict())  # the configured controller's parameters
for k, v in result.best_values.items():
    rows.append(f"| {k} | {paper.get(k, float('nan')):.4g} | {v:.4g} |")
display(Markdown("\n".join(rows)))

# %% [markdown]
# ## 2. Loss curves
#
# The training loss is measured on a fresh minibatch at every step, so it is noisy;
# the held-out batch is fixed, so its curve is the one that selects the gains.

# %%
display(tuning.loss_figure(result))

# %% [markdown]
# ## 3. Table 3 against the tuned gains on new runs
#
# The held-out batch chose the gains, so it is not an unbiased judge. We draw a test
# batch from another key and score both sets of gains on it with the training
# horizon (`CostModel.evaluate`). θ is a dict of the tuned leaves of the controller's
# parameters (`result.space.to_theta(params)`).

# %%
mc = aj.MonteCarlo.from_section(cfg.sections["montecarlo"])
test = tuning.sample_batch(jax.random.key(12345), N_TEST, cfg.scenario, mc)
theta0 = result.space.to_theta(result.params)
before = result.model.evaluate(theta0, test)
after = result.model.evaluate(result.best_theta, test)
rows = ["| on the test batch | Table 3 | tuned |", "|---|---|---|"]
for k in ("J", "tracking", "effort", "ise_x_e", "ise_y_e", "ise_psi_e", "diverged",
          "converged"):
    rows.append(f"| {k} | {before[k]:.4g} | {after[k]:.4g} |")
display(Markdown("\n".join(rows)))

# %% [markdown]
# ## 4. Before and after, on the paper's scenario

# %%
sc0, p0 = cfg.scenario, cfg.params
p1 = result.space.apply(result.best_theta, p0)  # the tuned controller parameters
p1 = jax.tree.map(lambda a: float(a) if np.ndim(a) == 0 else a, p1)
opts = aj.SimOptions(dt=0.01, horizon=SIM_HORIZON, save_every=10, precision="float64")
runs = {"Table 3": aj.simulate(sc0, opts, params=p0),
        "tuned": aj.simulate(sc0, opts, params=p1)}
fig = Figure(figsize=(7.0, 7.5), layout="constrained")
ax0, *axs = fig.subplots(4, 1, gridspec_kw={"height_ratios": (2.2, 1, 1, 1)})
eta_max = max(float(np.max(np.asarray(s.trajectory.eta))) for s in runs.values())
px, py = jax.vmap(sc0.path.point)(jnp.linspace(0.0, eta_max * 1.05 + 1.0, 500))
ax0.plot(px, py, "k--", lw=1, label="path")
for name, sol in runs.items():
    tr = jax.tree.map(np.asarray, sol.trajectory)
    ax0.plot(tr.x, tr.y, label=f"{name} ({sol.status_name()})")
    axs[0].plot(tr.t, tr.y_e, label=name)
    axs[1].plot(tr.t, tr.tau_r, label=name)
    axs[2].plot(tr.t, tr.tau_v, label=name)
ax0.set_aspect("equal", adjustable="datalim")
ax0.legend(fontsize=8)
for a, lab in zip(axs, ("y_e [m]", "tau_r [N m]", "tau_v [N]")):
    a.set_ylabel(lab)
    a.grid(alpha=0.3)
axs[-1].set_xlabel("t [s]")
display(fig)
for name, sol in runs.items():
    m = sol.metrics
    print(f"{name}: ISE y_e = {float(m.ise_y_e):.4g} m^2 s, effort tau_r = "
          f"{float(m.effort_r):.4g} N^2 m^2 s, max |tau_v| = {float(m.max_abs_tau_v):.4g} N")

# %% [markdown]
# **Caveats.** At CI size the tuner takes ten steps on 4-run minibatches, and the test
# batch has 6 runs: the numbers are indicative only; use full size for conclusions.
# The gains were tuned on 20 s runs; section 4 runs longer, where nothing was
# optimised. The cost weighs
# tracking against effort (`tuning.lambda`): lower ISE with higher effort is a
# different trade-off, not necessarily a better controller.

# %% [markdown]
# ## 5. Speed-scheduled gains and a tuned transition shape
#
# The gains that suit a slow, fully-actuated vehicle need not suit a fast,
# under-actuated one. With `[tuning] schedule = "speed"` each gain k0-k5 becomes a
# smooth, positive function of the surge speed (a monotone C1 cubic through K knot
# values, in log space, from the lowest start speed to u_d + 0.5 m/s), and with
# `transition_shape = "spline"` the sine of (29) becomes a monotone C1 spline on
# [u1, u2], tuned with u1 and u2 (`docs/tuning.md`). Both start from the paper's
# controller: constant gains and the sine sampled at the knots. The rates of (12)
# include the dk/du u_dot terms (autodiff of the law), and the Lyapunov argument
# needs only positive gains and 0 <= f <= 1, so V2 still never increases.
#
# At CI size: 4 knots per gain and 4 for the shape (6 x 4 + 3 + 2 = 29 parameters),
# 2 steps of reverse-mode Adam on 10 s runs -- it shows the machinery, not a result;
# `full` uses the 8-knot defaults (57 parameters).

# %%
SCHED = {
    "ci": ["tuning.steps=2", "tuning.batch=2", "tuning.heldout=2", "tuning.eval_every=1",
           "tuning.horizon=10.0", "tuning.dt=0.1", "tuning.knots=4", "tuning.shape_knots=4"],
    "full": [],
}[SIZE]
cfg_s = aj.load_config(overrides=[
    "montecarlo.offset_max=15.0", "montecarlo.heading_min=-1.0",
    "montecarlo.heading_max=1.0", "tuning.schedule=speed", "tuning.transition_shape=spline",
    "tuning.gradient=reverse", "tuning.learning_rate=0.1", *SCHED,
])
settings_s = tuning.settings_from_config(cfg_s)
space_s = settings_s.space(cfg_s.params, scenario=cfg_s.scenario,
                           mc=aj.MonteCarlo.from_section(cfg_s.sections["montecarlo"]))
print(f"scheduled gains {space_s.scheduled} at {len(space_s.speeds)} speeds "
      f"{np.round(space_s.speeds, 3)} m/s; scalars {space_s.names}; "
      f"{space_s.shape_knots} shape knots")
result_s = tuning.tune(cfg_s, settings_s, progress=False)
print(f"held-out cost: paper {result_s.baseline['J']:.4g} -> {result_s.best_heldout:.4g} "
      f"(best step {result_s.best_step})")

# %%
p_s = result_s.space.apply(result_s.space.arrays(result_s.best_theta), cfg_s.params)
display(tuning.schedule_figure(cfg_s.params, p_s, result_s.space))
display(tuning.transition_figure(cfg_s.params, p_s))

# %% [markdown]
# The tuned schedule and shape go to `gains.toml` as `[schedule]` (knot speeds and the
# gains there) and `[transition] shape`, which `auvjax simulate --config gains.toml`
# reads back. Here is that round trip, and the check that V2 (13) never increases
# along the tuned run:

# %%
keys = controller_spec(cfg_s.sections["controller"]["type"]).keys  # leaf path -> key
text = aj.to_toml(tuning.sections_of(result_s.best_values, result_s.space, keys,
                                     cfg_s.params))
print(text)
import tomllib

back = aj.load_config(doc=tomllib.loads(text))
opts_s = aj.SimOptions(dt=0.02, horizon=SIM_HORIZON / 2, save_every=5, precision="float64")
sol_s = aj.simulate(back.scenario, opts_s, controller=back.controller, params=back.params)
V2 = np.asarray(sol_s.trajectory.V2)
print(f"{sol_s.status_name()}: max increase of V2 over a step = "
      f"{np.max(np.diff(V2)) / V2[0]:.2e} V2(0); V2 falls {V2[0]:.4g} -> {V2[-1]:.4g}")

# %% [markdown]
# ## 6. Robust tuning: plants drawn per minibatch, mean or CVaR
#
# Every minibatch draws plants as well as starts (`[montecarlo] rel_*`,
# `rel_current_speed`, `current_direction_spread`, `rel_tau_max`, ...), and
# `[tuning] objective = "cvar"` minimises the mean plus the mean of the worst
# `cvar_alpha` fraction of runs (Rockafellar-Uryasev). Here: a 0.2 m/s cross current
# whose speed and direction vary per run, thrust limits that vary by +-20 %, and the
# seven constant gains tuned for the mean and for the CVaR. We compare mean and CVaR
# on a fresh test batch (fresh starts, fresh plants).

# %%
ROBUST = ["plant.current_speed=0.2", "plant.current_direction=1.57",
          "montecarlo.rel_current_speed=0.5", "montecarlo.current_direction_spread=0.5",
          "plant.tau_u_max=1500.0", "plant.tau_r_max=600.0", "montecarlo.rel_tau_max=0.2",
          "montecarlo.offset_max=10.0", "montecarlo.heading_min=-1.0",
          "montecarlo.heading_max=1.0", *TUNING, *{"ci": ["tuning.steps=4"], "full": []}[SIZE]]
robust = {}
for obj in ("mean", "cvar"):
    cfg_r = aj.load_config(overrides=ROBUST + [f"tuning.objective={obj}"])
    robust[obj] = (cfg_r, tuning.tune(cfg_r, tuning.settings_from_config(cfg_r),
                                      progress=False))
cfg_r, res_mean = robust["mean"]
plant_r = aj.plant_from_config(cfg_r)
mc_r = aj.MonteCarlo.from_section(cfg_r.sections["montecarlo"])
test_r = tuning.sample_batch(jax.random.key(777), max(N_TEST, 10), cfg_r.scenario, mc_r,
                             plant_r)
rows = ["| on the test batch | mean J | CVaR_0.1 | diverged |", "|---|---|---|---|"]
th0 = res_mean.space.to_theta(res_mean.params)
for name, (c, res) in [("Table 3", robust["mean"])] + list(robust.items()):
    th = th0 if name == "Table 3" else res.space.arrays(res.best_theta)
    ev = res.model.evaluate(th, test_r)
    rows.append(f"| {name if name == 'Table 3' else 'tuned for the ' + name} | "
                f"{ev['J']:.4g} | {ev['cvar']:.4g} | {ev['diverged']:.2f} |")
display(Markdown("\n".join(rows)))

# %% [markdown]
# At CI size these are a few steps on tiny batches: indicative only. The benchmarks in
# `benchmarks/` (`bench_tuning.py`) compare tuned schedules with tuned constants and
# CVaR with mean tuning at realistic sizes, with stored results.
