# %% [markdown]
# # 01 - Reproducing the paper, and why its printed equations had to be corrected
#
# Xiang, Lapierre & Jouvencel, *Smooth transition of AUV motion control: from
# fully-actuated to under-actuated configuration*, RAS 67 (2015) 14-22.
#
# This notebook
#
# 1. runs the scenario of the paper's Section 4 (S-shaped path of Table 2, vehicle of
#    Table 1, gains of Table 3, start at (60, -20) m with u(0) = 0.1 m/s),
# 2. draws the counterparts of the paper's Figs. 3-10 with `auvjax.plots.paper`,
# 3. checks the run against the closed forms the paper's laws imply,
# 4. shows why auvjax does **not** implement the printed yaw-rate derivative (17)-(19):
#    with the printed formulas the Lyapunov function V2 of (13) rises; with the
#    corrected ones it falls monotonically, as the paper's proof (15) says it must.
#
# **Size knob.** `AUVJAX_NB_SIZE=ci` (used by the test suite) shortens the horizon to
# 50 s (the printed law first raises V2 at t = 38.6 s); the default `full` runs the
# paper's 150 s.

# %%
import os

SIZE = os.environ.get("AUVJAX_NB_SIZE", "full")
if SIZE not in ("ci", "full"):
    raise ValueError(f"AUVJAX_NB_SIZE must be 'ci' or 'full', got {SIZE!r}")
HORIZON = {"ci": 50.0, "full": 150.0}[SIZE]  # simulated time [s]

# %%
%matplotlib inline
import math

import jax
import jax.numpy as jnp
import numpy as np
from IPython.display import Markdown, display

jax.config.update("jax_enable_x64", True)

import auvjax as aj
from auvjax.batch import cast
from auvjax.controllers.paper import sin_difference_quotient, yaw_rates
from auvjax.plots import paper as plots

# %% [markdown]
# ## 1. The scenario of Section 4
#
# `aj.paper_scenario()` holds the world of Sec. 4 as a pytree (vehicle, initial state,
# path); the controller's numbers (Table 3 gains, the transition thresholds of (29), the
# references, the controller's model of the vehicle) are the controller's own parameter
# pytree, `aj.PaperController().default_params(sc)`. Where the paper contradicts itself
# we follow the consistent value (u2 = 1.5 m/s, notes C1 in `docs/paper-notes.md`); the
# vehicle length L of the look-ahead (6) is not given and defaults to 2 m (notes B3).

# %%
sc = aj.paper_scenario()
cp = aj.PaperController().default_params(sc)
print("Table 1:", sc.vehicle)
print("Table 3:", cp.gains)
print("transition (29):", cp.transition, " reference:", cp.reference)
print("initial state:", sc.initial)
print("path (32), Table 2:", sc.path)

# %%
opts = aj.SimOptions(dt=0.01, horizon=HORIZON, save_every=10, precision="float64")
sol = aj.simulate(sc, opts)
summary = aj.summarize_run(sol)
traj = jax.tree.map(np.asarray, sol.trajectory)
print(summary["status"], "t_end =", summary["t_end"], "s")
print("transition window 0 < f < 1:", summary["transition"])
print("final errors:", summary["final_errors"])

# %% [markdown]
# ## 2. Figures 3-10
#
# The hull in Fig. 4 is drawn larger than L so that it is visible at the path's scale
# (the legend says by how much). Fig. 10 is Fig. 9 for the slack factor k_u = 0.5: the
# same compiled program reruns with different parameters (the gains are traced leaves of
# the controller's parameters, so no recompilation).

# %%
path_xy, target_xy = plots.path_samples(sc.path, traj.eta)
tr = summary["transition"]
display(plots.fig_transition(cp.transition.u1, cp.transition.u2, k_us=(1.0, 0.5)))
display(plots.fig_path(traj, path_xy, target_xy, L=sc.vehicle.L))
display(plots.fig_errors(traj))
display(plots.fig_velocities(traj, cp.reference.u_d))
display(plots.fig_target_speed(traj))
display(plots.fig_sideslip(traj))
display(plots.fig_controls(traj, 1.0, window=(tr["start"], tr["end"]),
                            full_end=tr["fully_actuated_end"]))

# %%
cp05 = cp._replace(gains=cp.gains._replace(k_u=0.5))
sol05 = aj.simulate(sc, opts, params=cp05)
s05 = aj.summarize_run(sol05, params=cp05)
traj05 = jax.tree.map(np.asarray, sol05.trajectory)
t05 = s05["transition"]
display(plots.fig_controls(traj05, 0.5, window=(t05["start"], t05["end"]),
                            full_end=t05["fully_actuated_end"]))
print("k_u = 0.5: fully actuated until", t05["start"], "s; transition ends at", t05["end"],
      "s; speeds", t05["u_start"], t05["u_end"], "m/s")

# %% [markdown]
# ## 3. Closed forms the run must match
#
# * The surge law (16) gives `u_dot = -k4 (u - u_d)` on the exact model, hence
#   `u(t) = u_d - (u_d - u0) exp(-k4 t)`.
# * With k_u = 1, f(u) of (29) is 0 below u1 and 1 above u2, so the transition lasts
#   from `t = ln((u_d - u0)/(u_d - u1)) / k4` to `ln((u_d - u0)/(u_d - u2)) / k4`:
#   [2.364, 13.350] s (the paper reads [2.4, 13.2] s off its figure; notes C1-C2).
# * With v(0) = 0 and beta_d = 0, beta stays exactly 0 while f = 0 (notes B5).

# %%
u0, ud, k4 = sc.initial.u, cp.reference.u_d, cp.gains.k4
u_exact = ud - (ud - u0) * np.exp(-k4 * traj.t)
print("max |u - closed form| =", np.max(np.abs(traj.u - u_exact)), "m/s")
t_start = math.log((ud - u0) / (ud - cp.transition.u1)) / k4
t_end = math.log((ud - u0) / (ud - cp.transition.u2)) / k4
print(f"transition: closed form [{t_start:.3f}, {t_end:.3f}] s, "
      f"run [{tr['start']:.3f}, {tr['end']:.3f}] s")
full = traj.t < t_start
print("max |beta| while fully actuated:", np.max(np.abs(traj.beta[full])), "rad")
assert np.max(np.abs(traj.u - u_exact)) < 1e-6
assert abs(tr["start"] - t_start) < 0.02 and abs(tr["end"] - t_end) < 0.02
display(plots.fig_lyapunov(traj))
print("largest V2 increase over one RK4 step:", float(sol.metrics.max_dV2),
      "(<= 0: V2 never rose)")

# %% [markdown]
# ## 4. The printed yaw-rate derivative (17)-(19) against the corrected one
#
# The torque law (16) needs `r_d_dot`, the time derivative of the desired yaw rate
# (12). The paper writes it out in (17)-(19); four things in that text are wrong
# (`docs/paper-notes.md`, table A):
#
# | # | printed | corrected |
# |---|---------|-----------|
# | A1 | `- k1 (psi_e_dot - psi_los_dot)` in (19) | `- k2 (...)`: (12) has `- k2 psi_tilde` |
# | A2 | no time derivative of `- y_e v_t S(psi_e, psi_los)` | `- d/dt [y_e v_t S]`, large while y_e ~ -50 m |
# | A3 | `- 2 (v_t^2 / v_t) beta_dot` in (17) | `- 2 (v_t_dot / v_t) beta_dot` |
# | A7 | denominator `1 - (m_u/m_v) cos^2 beta` in (18) | `1 - f(u) (m_u/m_v) cos^2 beta` once tau_v is blended by (31) |
#
# **What is implemented here (honestly).** The package contains only the corrected law.
# Below, *in this notebook only*, `control_variant` takes auvjax's corrected rates
# (`auvjax.controllers.paper.yaw_rates` with `derivatives="analytic"`: the rate `b` of
# (12) along the flow and its r-dependence `a`, with `r_d_dot = (b + a c) / (1 - a)`)
# and, for each erratum whose weight `w_i = 1`, replaces the corrected term by the
# printed one:
#
# * A1 adds `(k2 - k1)(psi_e_dot - psi_los_dot)` back;
# * A2 adds `d/dt[y_e v_t S]` back (removing it from `r_d_dot`);
# * A3 changes `-2 (v_t_dot/v_t) beta_dot_UA` inside the f-weighted under-actuated part
#   of beta_ddot into `-2 v_t beta_dot_UA`. The paper gives (17) only for f = 1 (notes B1);
#   we keep auvjax's f-weighting and change only this factor;
# * A7 uses `a = (m_u/m_v) cos^2 beta` instead of `f (m_u/m_v) cos^2 beta`, i.e. the
#   denominator (18).
#
# All four at once is "the printed law". The plant is the exact model (2) with the same
# RK4 step as auvjax, written as a small `lax.scan`; with every weight 0 it reproduces
# `auvjax.simulate` to round-off (checked below). The six variants (corrected, printed,
# each erratum alone) run as one `vmap` over the weight vectors: one compilation.

# %%
from functools import partial


ERRATA = ("A1 k1 for k2", "A2 no d/dt[y_e v_t S]", "A3 v_t^2/v_t", "A7 f-unaware (18)")


def control_variant(q, sc, cp, w, mode="transition"):
    """Forces of (16)/(31) and V2 (13), with the printed terms weighted in by w (4,);
    cp: the controller's parameters (aj.PaperParams)."""
    vp, g = cp.vehicle, cp.gains
    sg, rt = yaw_rates(q, cp, sc.path, mode, derivatives="analytic")  # the corrected law
    u, v, r = q.u, q.v, q.r
    fl, v_t, e = sg.flow, sg.v_t, sg.e
    v_t_dot = (u * fl.u + v * fl.v) / v_t
    # the error dynamics (5): y_e_dot and psi_e_dot along the flow
    _, y_e_dot, psi_e_dot = aj.error_dynamics(e, sg.geo.c_c, sg.s_dot, v_t, r, sg.beta_dot)
    # A1: -k1 instead of -k2 in front of (psi_e_dot - psi_los_dot)
    d_a1 = (g.k2 - g.k1) * (psi_e_dot - rt.psi_los_dot)
    # A2: the printed law lacks -d/dt[y_e v_t S(psi_e, psi_los)]
    S, S_dot = jax.jvp(sin_difference_quotient, (e.psi_e, sg.psi_los),
                       (psi_e_dot, rt.psi_los_dot))
    d_a2 = (y_e_dot * v_t + e.y_e * v_t_dot) * S + e.y_e * v_t * S_dot
    # A3: -2 (v_t^2/v_t) beta_dot instead of -2 (v_t_dot/v_t) beta_dot in (17);
    # r_d_dot contains -beta_ddot, and (17) enters beta_ddot with the weight f
    g_ua = (-vp.m_u * u * r - vp.d_v(v) * v) / vp.m_v
    beta_dot_ua = (u * g_ua - v * fl.u) / (v_t * v_t)
    d_a3 = 2.0 * sg.f * beta_dot_ua * (v_t - v_t_dot / v_t)
    b = rt.r_d_dot_0 + w[0] * d_a1 + w[1] * d_a2 + w[2] * d_a3
    # A7: the printed denominator (18) ignores the blend f
    a = rt.a + w[3] * (vp.m_u * u * u / (vp.m_v * v_t * v_t) - rt.a)
    psi_t = e.psi_e - sg.psi_los
    c = -g.k3 * (r - rt.r_d) - psi_t
    r_d_dot = (b + a * c) / (1.0 - a)
    tau_r = vp.m_r * (r_d_dot + c) - vp.m_uv * u * v + vp.d_r(r) * r  # (16)
    V2 = 0.5 * (e.x_e**2 + e.y_e**2 + psi_t**2 + (u - cp.reference.u_d) ** 2
                + (r - rt.r_d) ** 2)  # (13)
    return (sg.tau_u, sg.tau_v, tau_r), sg.s_dot, fl.eta, V2


def rhs(q, sc, cp, w):
    """Closed loop: kinematics (1), exact dynamics (2), target s_dot (9), eta_dot."""
    (tu, tv, tr_), s_dot, eta_dot, V2 = control_variant(q, sc, cp, w)
    xd, yd, pd = aj.kinematics(q.psi, q.u, q.v, q.r)
    ud, vd, rd = aj.body_accelerations(sc.vehicle, q.u, q.v, q.r, tu, tv, tr_)
    return aj.State(xd, yd, pd, ud, vd, rd, s_dot, eta_dot), V2


@partial(jax.jit, static_argnames=("n_steps", "every"))
def run_variant(sc, cp, w, dt, n_steps, every):
    """Classical RK4 (as auvjax), V2 saved every `every` steps."""
    add = lambda q, k, h: jax.tree.map(lambda a_, b_: a_ + h * b_, q, k)

    def step(q, _):
        k1, V2 = rhs(q, sc, cp, w)
        k2, _ = rhs(add(q, k1, dt / 2), sc, cp, w)
        k3, _ = rhs(add(q, k2, dt / 2), sc, cp, w)
        k4_, _ = rhs(add(q, k3, dt), sc, cp, w)
        q = jax.tree.map(lambda a_, b1, b2, b3, b4: a_ + dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4),
                         q, k1, k2, k3, k4_)
        return q, V2

    def chunk(q, _):
        q, V2s = jax.lax.scan(step, q, None, length=every)
        return q, V2s[0]

    return jax.lax.scan(chunk, sc.initial, None, length=n_steps // every)[1]


W = np.array([[0, 0, 0, 0], [1, 1, 1, 1], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0],
              [0, 0, 0, 1]], dtype=float)
names = ["corrected (auvjax)", "printed (17)-(19)"] + [f"only {e}" for e in ERRATA]
sc64, cp64 = cast(sc, jnp.float64), cast(cp, jnp.float64)
V2 = np.asarray(jax.vmap(lambda w: run_variant(sc64, cp64, w, jnp.float64(opts.dt),
                                               n_steps=opts.n_steps, every=10))(jnp.asarray(W)))
t = np.arange(V2.shape[1]) * opts.dt * 10
err = np.max(np.abs(V2[0] - traj.V2[:-1]))
print(f"corrected variant vs auvjax.simulate: max |dV2| = {err:.2e}")
assert err < 1e-8 * traj.V2[0]

# %%
from matplotlib.figure import Figure

fig = Figure(figsize=(7.0, 5.2), layout="constrained")
ax1, ax2 = fig.subplots(2, 1, sharex=True)
for i, style in ((0, "C0-"), (1, "C3-")):
    ok = np.isfinite(V2[i]) & (V2[i] > 0)
    ax1.semilogy(t[ok], V2[i][ok], style, lw=1.3, label=names[i])
    dV = np.diff(V2[i])
    ax2.plot(t[1:], np.where(dV > 0, dV, np.nan), style, lw=1.0, marker=".", ms=2,
             label=f"{names[i]}: increases of V2")
ax1.set_ylabel("V2 (13)")
ax1.legend()
ax1.grid(alpha=0.3, which="both")
ax1.set_title("V2 under the corrected and the printed r_d_dot", fontsize=10)
ax2.set_ylabel("V2(t+0.1 s) - V2(t) > 0")
ax2.set_xlabel("t [s]")
ax2.legend(fontsize=8)
ax2.grid(alpha=0.3)
display(fig)

rows = ["| variant | V2(0) | V2(T) | largest rise over 0.1 s | total of the rises |",
        "|---|---|---|---|---|"]
for name, v2 in zip(names, V2):
    d = np.diff(v2[np.isfinite(v2)])
    rows.append(f"| {name} | {v2[0]:.4g} | {v2[np.isfinite(v2)][-1]:.4g} | "
                f"{max(d.max(), 0.0):.3g} | {d[d > 0].sum():.3g} |")
display(Markdown("\n".join(rows)))
assert np.all(np.diff(V2[0]) <= 1e-9 * V2[0, 0]), "the corrected law must not raise V2"
assert np.diff(V2[1]).max() > 0, "the printed law raises V2"

# %%
rises = {name: float(np.sum(np.clip(np.diff(v2[np.isfinite(v2)]), 0, None)))
         for name, v2 in zip(names, V2)}
print("variants under which V2 rises somewhere in", HORIZON, "s:",
      [n for n, r in rises.items() if r > 0] or "none")

# %% [markdown]
# **Reading the result.** With the corrected law, V2 decreases at every sample, as (15)
# requires. With the printed (17)-(19), V2 rises from t = 38.6 s on, once the vehicle is
# near the path, and it does not go to zero: at full size (150 s) we measured V2(150 s)
# = 0.42 with the printed law against 1.5e-11 with the corrected one (572 rises of V2
# between 0.1 s samples). The Lyapunov argument on which the paper's Propositions 1-3
# rest no longer holds, so nothing guarantees convergence from other starts or with
# other gains. The table shows which errata raise V2 on their own on this path at this
# sampling. An erratum that does not visibly raise V2 here is still an error: each one
# makes the `r_d_dot` used by the torque law (16) a different function from the time
# derivative of (12), and V2_dot then differs from (15) by a term proportional to
# `(r - r_d)` times that difference (for A2 alone: `(r - r_d) d/dt[y_e v_t S] / (1 - a)`),
# which has no sign.
