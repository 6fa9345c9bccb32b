# %% [markdown]
# # 02 - Monte Carlo: many starts, an uncertain vehicle
#
# One run proves little about a controller. Here we draw a batch of initial conditions
# around the path's start (position in a disc, any heading, a low initial surge speed)
# and a **plant that is not the controller's model**: every entry of Table 1 is
# perturbed by up to +-20 % (uniformly, independently), while the controller keeps the
# nominal values. We look at
#
# * how many runs converge, do not converge, or diverge (and why),
# * the envelope of the cross-track error y_e(t) over the batch,
# * the distributions of the per-run metrics (ISE, effort, settling time, peak forces).
#
# The batch is `jax.vmap` of `auvjax.simulate` inside one `jit`, sharded over the host's
# CPU devices (`auvjax.run_batch`); the figures re-run a few runs with saved
# trajectories (`auvjax.batch_trajectories`).
#
# **Size knob.** `AUVJAX_NB_SIZE=ci`: 24 runs of 40 s; `full`: 1000 runs of 150 s.

# %%
import os

SIZE = os.environ.get("AUVJAX_NB_SIZE", "full")
if SIZE not in ("ci", "full"):
    raise ValueError(f"AUVJAX_NB_SIZE must be 'ci' or 'full', got {SIZE!r}")
N_RUNS, HORIZON, N_SHOWN = {"ci": (24, 40.0, 6), "full": (1000, 150.0, 40)}[SIZE]

# %%
%matplotlib inline
import dataclasses
import tempfile
from pathlib import Path

import jax

import auvjax as aj
from auvjax.batch import default_cpu_devices
from auvjax.plots.animate import animate_runs

# One XLA CPU device does not keep several cores busy; ask for one device per core.
# This must happen before JAX's first computation (see `aj.set_cpu_devices`).
aj.set_cpu_devices(default_cpu_devices())
jax.config.update("jax_enable_x64", True)

import numpy as np
from IPython.display import Image, Markdown, display
from matplotlib.figure import Figure

print("JAX devices:", jax.devices())

# %% [markdown]
# ## 1. Sampling the batch
#
# An `aj.MonteCarlo` spec (the typed `[montecarlo]` section, see `docs/guide.md`,
# validated when built) describes the distributions; `check_vehicle` refuses an
# uncertainty box that holds a plant with a non-positive mass. Run `i` uses
# `jax.random.fold_in(key, i)`, so the first m runs of a batch of n are the runs of a
# batch of m.

# %%
sc = aj.paper_scenario()
mc = aj.MonteCarlo(offset="disc", offset_min=5.0, offset_max=30.0, heading_min=-np.pi,
                   heading_max=np.pi, u0_min=0.05, u0_max=1.0, rel_all=0.2)
mc.check_vehicle(sc.vehicle)
initial, plant = aj.sample_runs(jax.random.key(0), N_RUNS, sc, mc)
opts = aj.SimOptions(dt=0.01, horizon=HORIZON, save_every=None, precision="float64")
print({k: np.round(np.asarray(v)[:4], 3).tolist() for k, v in initial._asdict().items()
       if k in ("x", "y", "psi", "u")})
print("plant mass of the first runs [kg]:", np.round(np.asarray(plant.m)[:4], 1))

# %%
batch = aj.run_batch(sc, opts, initial, plant, converge_tol=0.1)
summary = aj.summarize_batch(batch)
print(f"{batch.n} runs: {summary['converged']} converged, {summary['not_converged']} not "
      f"converged, {summary['diverged']} diverged {summary['diverged_by_reason']}")
print(f"compile {summary['compile_s']:.1f} s, run {summary['run_s']:.2f} s, "
      f"{summary['throughput_steps_per_s']:.3g} steps/s on {summary['devices']} device(s)")
for line in [r for r in batch.reasons if r][:5]:
    print("  ", line)

# %% [markdown]
# ## 2. The envelope of y_e(t)
#
# A few runs are re-simulated with saved samples. After a divergence a run's samples
# repeat its last valid state, so diverged runs are left out of the envelope and
# drawn separately.

# %%
idx = np.arange(min(N_SHOWN, batch.n))
traj, status = aj.batch_trajectories(sc, opts, initial, plant, indices=idx, save_every=20)
t = np.asarray(traj.t[0])
ye = np.asarray(traj.y_e)
ok = status == 0
fig = Figure(figsize=(7.0, 6.0), layout="constrained")
ax1, ax2 = fig.subplots(2, 1)
import jax.numpy as jnp

grid = jnp.linspace(0.0, float(np.max(traj.eta)) * 1.05, 400)
px, py = jax.vmap(sc.path.point)(grid)
ax1.plot(px, py, "k--", lw=1.2, label="reference path")
for i in idx:
    ax1.plot(traj.x[i], traj.y[i], lw=0.8, color="C0" if ok[i] else "C3", alpha=0.8)
    ax1.plot(traj.x[i, 0], traj.y[i, 0], "o", ms=3, color="C0" if ok[i] else "C3")
ax1.set_aspect("equal", adjustable="datalim")
ax1.set_xlabel("x [m]")
ax1.set_ylabel("y [m]")
ax1.set_title(f"{idx.size} of {batch.n} runs (red: diverged)", fontsize=10)
ax1.legend(fontsize=8)
if ok.any():
    a = np.abs(ye[ok])
    for lo, hi, alpha in ((0, 100, 0.2), (25, 75, 0.4)):
        ax2.fill_between(t, np.percentile(a, lo, 0), np.percentile(a, hi, 0), color="C0",
                         alpha=alpha, lw=0, label=f"{lo}-{hi} % of |y_e|")
    ax2.plot(t, np.median(a, 0), "C0", lw=1.2, label="median")
ax2.set_yscale("symlog", linthresh=0.01)
ax2.set_xlabel("t [s]")
ax2.set_ylabel("|y_e| [m]")
ax2.grid(alpha=0.3)
ax2.legend(fontsize=8)
display(fig)

# %% [markdown]
# ## 3. Metric distributions
#
# `auvjax.summarize_batch` computes percentiles over the runs that reached the horizon and
# never averages a diverged run. The histograms below use the same runs.

# %%
finished = np.isin(batch.status_names, ["converged", "not_converged"])
keys = [("ise_y_e", "ISE y_e [m^2 s]"), ("effort", "effort sum int tau^2 dt"),
        ("t_settle", "t_settle (|y_e| < 0.1 m) [s]"), ("max_abs_tau_r", "peak |tau_r| [N m]"),
        ("max_abs_beta", "peak |beta| [rad]"), ("final_y_e", "final y_e [m]")]
fig = Figure(figsize=(8.0, 4.8), layout="constrained")
for ax, (k, label) in zip(fig.subplots(2, 3).ravel(), keys):
    x = np.asarray(batch.metrics[k])[finished]
    ax.hist(x[np.isfinite(x)], bins=20, color="C0")
    ax.set_title(label, fontsize=8)
    ax.tick_params(labelsize=7)
display(fig)
rows = ["| metric | p5 | p50 | p95 | mean | runs |", "|---|---|---|---|---|---|"]
for k, _ in keys:
    s = summary["metrics"][k]
    if s:
        rows.append(f"| {k} | {s['p5']:.3g} | {s['p50']:.3g} | {s['p95']:.3g} | "
                    f"{s['mean']:.3g} | {s['count']} |")
display(Markdown("\n".join(rows)))

# %% [markdown]
# Properties worth checking in any batch: the Lyapunov function of (13) is computed
# from the controller's *model*, so with a perturbed plant it may rise (`max_dV2 > 0`);
# with the nominal plant it never does. Below: the fraction of runs where V2 rose.

# %%
rose = np.asarray(batch.metrics["max_dV2"])[finished] > 0
print(f"V2 rose in {rose.mean():.0%} of the finished runs with a +-20 % plant error")
assert np.all(np.isfinite(np.asarray(batch.metrics["ise_y_e"])))  # never NaN

# %% [markdown]
# ## 4. Several runs animated at once
#
# `auvjax.plots.animate.animate_runs` takes a batched trajectory and draws every run's hull,
# virtual target and LOS point (`auvjax animate --from DIR` does the same for the
# output of `auvjax montecarlo --out DIR`).

# %%
gif = Path(tempfile.mkdtemp()) / "mc.gif"
info = animate_runs([traj], sc, gif, fps=8, max_frames=40)  # 40 frames: a small notebook
print(info)
display(Image(filename=str(gif)))
