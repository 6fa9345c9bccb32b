# %% [markdown]
# # 04 - A realistic plant: currents, thruster limits and failure; four controller modes
#
# The paper simulates its controller on the very model it was designed with. Here the
# controller keeps its nominal model and laws, but drives a `RealisticPlant`
# (`auvjax.plants.realistic`): an ocean current it does not know, forces clipped at the
# actuators' limits, a tunnel thruster whose sway force fades with forward speed, and
# a lateral-thruster failure. Under each condition we run the four controller modes
# (the `mode` field of `aj.PaperController`):
#
# | mode | sway force |
# |---|---|
# | `transition` | the paper's smooth blend (29)-(31): `tau_v = (1 - f(u)) tau_v2` |
# | `switch` | a hard switch of `tau_v2` off at `u = sqrt(u1 u2)` |
# | `under` | never any sway force (f = 1) |
# | `full` | always the fully-actuated law (f = 0) |
#
# The conditions are the shipped scenarios (`auvjax scenarios`), the command line
# equivalent is `auvjax compare --scenario NAME --out DIR`.
#
# **Size knob.** `AUVJAX_NB_SIZE=ci`: 40 s runs; `full`: the paper's 150 s.

# %%
import os

SIZE = os.environ.get("AUVJAX_NB_SIZE", "full")
if SIZE not in ("ci", "full"):
    raise ValueError(f"AUVJAX_NB_SIZE must be 'ci' or 'full', got {SIZE!r}")
HORIZON = {"ci": 40.0, "full": 150.0}[SIZE]  # simulated time [s]

# %%
%matplotlib inline
import dataclasses

import jax

jax.config.update("jax_enable_x64", True)
import numpy as np
from IPython.display import Markdown, display
from matplotlib.figure import Figure

import auvjax as aj
from auvjax.config import scenario_description, scenario_file
from auvjax.reports import COMPARE_MODES, compare_metrics, markdown_table

CONDITIONS = ("paper", "current", "thruster-limited", "thruster-failure")
for name in CONDITIONS:
    print(f"{name:18s} {scenario_description(scenario_file(name))}")

# %% [markdown]
# ## 1. The runs
#
# `auvjax.plant_from_config` builds the plant of a config's `[plant]` section (`None`
# when every effect is off). For the nominal condition we pass a `RealisticPlant`
# with every effect off instead: it computes the same forces (to rounding) and has the
# same pytree structure as the other plants, so each mode compiles once for all four
# conditions. The mode is a static field of the controller: `dataclasses.replace` of the
# configured `cfg.controller`, which runs with the configured parameters `cfg.params`.

# %%
runs = {}
for name in CONDITIONS:
    cfg = aj.load_config(files=[scenario_file(name)],
                         overrides=[f"sim.horizon={HORIZON}", "sim.save_every=10"])
    plant = aj.plant_from_config(cfg) or aj.RealisticPlant(cfg.scenario.vehicle)
    for mode in COMPARE_MODES:
        controller = dataclasses.replace(cfg.controller, mode=mode)
        sol = jax.block_until_ready(aj.simulate(cfg.scenario, cfg.sim, plant, controller,
                                                cfg.params))
        runs[name, mode] = (cfg, sol)
    print(name, {m: runs[name, m][1].status_name() for m in COMPARE_MODES})

# %% [markdown]
# ## 2. Metrics, one table per condition
#
# `late_*` rows measure tracking once the initial approach is over (t >= T/3);
# `max_dtau_v` is the largest rate of the commanded sway force: the hard switch jumps,
# the transition does not; `unproduced` is the sway effort commanded but not delivered.

# %%
tables = {}
for name in CONDITIONS:
    res = {m: compare_metrics(runs[name, m][1], HORIZON) for m in COMPARE_MODES}
    tables[name] = res
    display(Markdown(f"### {name}\n\n" + markdown_table(res)))

# %% [markdown]
# ## 3. Paths and signals side by side

# %%
colors = dict(zip(COMPARE_MODES, ("C0", "C3", "C2", "C1")))
fig = Figure(figsize=(10.0, 8.0), layout="constrained")
axes = fig.subplots(2, 2).ravel()
for ax, name in zip(axes, CONDITIONS):
    cfg = runs[name, "transition"][0]
    eta_max = max(float(np.max(np.asarray(runs[name, m][1].trajectory.eta)))
                  for m in COMPARE_MODES)
    px, py = jax.vmap(cfg.scenario.path.point)(np.linspace(0.0, eta_max * 1.05 + 1.0, 400))
    ax.plot(px, py, "k--", lw=1, label="path")
    for m in COMPARE_MODES:
        tr = runs[name, m][1].trajectory
        ax.plot(np.asarray(tr.x), np.asarray(tr.y), color=colors[m], lw=1.0, label=m)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(name, fontsize=10)
    ax.legend(fontsize=7)
display(fig)

# %%
fig = Figure(figsize=(10.0, 9.0), layout="constrained")
grid = fig.subplots(3, len(CONDITIONS), sharex=True, squeeze=False)
for j, name in enumerate(CONDITIONS):
    for m in COMPARE_MODES:
        tr = jax.tree.map(np.asarray, runs[name, m][1].trajectory)
        grid[0, j].plot(tr.t, tr.y_e, color=colors[m], lw=1.0, label=m)
        grid[1, j].plot(tr.t, tr.tau_v, color=colors[m], lw=1.0)
        grid[1, j].plot(tr.t, tr.tau_v_act, color=colors[m], lw=0.8, ls="--")
        grid[2, j].plot(tr.t, tr.f, color=colors[m], lw=1.0)
    grid[0, j].set_title(name, fontsize=10)
    grid[0, j].set_yscale("symlog", linthresh=0.1)
    grid[2, j].set_xlabel("t [s]")
grid[0, 0].set_ylabel("y_e [m]")
grid[1, 0].set_ylabel("tau_v [N]: commanded, - - produced")
grid[2, 0].set_ylabel("f (29)")
grid[0, 0].legend(fontsize=7)
for ax in grid.ravel():
    ax.grid(alpha=0.3)
display(fig)

# %% [markdown]
# ## 4. What the numbers say
#
# Computed from the tables above (not written by hand), for this horizon:

# %%
lines = []
for name in CONDITIONS:
    res = tables[name]
    ok = [m for m in COMPARE_MODES if res[m]["status"] == "ok"]
    bad = [f"{m} ({res[m]['status']})" for m in COMPARE_MODES if res[m]["status"] != "ok"]
    best = min(ok, key=lambda m: res[m]["late_ise_y_e"]) if ok else None
    jump = res["switch"]["max_dtau_v"], res["transition"]["max_dtau_v"]
    lines.append(
        f"* **{name}**: diverged: {', '.join(bad) or 'none'}; lowest late ISE of y_e: "
        f"{best}; largest sway-force rate switch / transition: "
        f"{jump[0]:.3g} / {jump[1]:.3g} N/s.")
display(Markdown("\n".join(lines)))
# the smooth transition never jumps like the hard switch does (same plant, same start)
for name in CONDITIONS:
    r = tables[name]
    if r["switch"]["status"] == r["transition"]["status"] == "ok":
        assert r["transition"]["max_dtau_v"] < r["switch"]["max_dtau_v"]
