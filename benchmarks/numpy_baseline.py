"""The paper's closed loop written the way a NumPy user would: vectorised over the batch,
same controller (6), (9), (12), (16), (24)-(31), same fixed-step RK4, same dt.

The only derivative the controller needs beyond closed forms is ``r_d_dot`` (the rate of
the yaw reference (12) along the closed loop, with the algebraic loop through ``r_dot``
solved as in ``auvjax.controllers.paper_laws``): ``r_d_dot = (b + a c) / (1 - a)``
with ``b = d r_d / dt`` along the nominal flow with ``r_dot = 0`` and ``a = d r_d / d r``.
Here ``a`` and ``b`` are **central finite differences** of the NumPy ``r_d(q)``
(step ``H_FLOW`` seconds along the flow, ``H_R`` rad/s in ``r``); everything inside
``r_d`` -- ``psi_los_dot`` (hand-derived below), ``beta_dot``, the path's curvature and
its derivative (analytic for the polynomial) -- is closed form. The wrap of ``psi_e``
is taken relative to the unperturbed state so that a difference never straddles +-pi.
:func:`check_against_auvjax` compares every command with ``auvjax.control`` at random
states (``tau_r`` and ``r_d_dot`` agree to ~2e-9 relative: the FD error;
everything else to round-off).

Hand derivation of ``psi_los_dot`` (6): with ``y_e = -sin psi_F (x - x_P) + cos psi_F
(y - y_P)`` at ``eta``, ``dpsi_F/deta = c_c sigma`` and ``(x_P', y_P') = sigma (cos psi_F,
sin psi_F)``, the time derivative along ``(x_dot, y_dot, eta_dot)`` is
``y_e_dot = -sin psi_F x_dot + cos psi_F y_dot - c_c s_dot x_e`` (``s_dot = sigma
eta_dot``); ``Delta_dot = -L k0 sign(c_c) (dc_c/deta) eta_dot`` where ``k0 |c_c| < 1``;
``psi_los_dot = -(Delta y_e_dot - y_e Delta_dot) / (y_e^2 + Delta^2)``.
"""

from __future__ import annotations

import time

import numpy as np

H_FLOW = 1e-5  # [s]
H_R = 1e-5  # [rad/s]
RK4_STABILITY = 2.8


class Params:
    """Plain-float copies of an ``auvjax.Scenario`` (polynomial path only)."""

    def __init__(self, sc):
        vp, g, tr, ref = sc.vehicle, sc.gains, sc.transition, sc.reference
        self.m_u, self.m_v, self.m_r = vp.m - vp.X_udot, vp.m - vp.Y_vdot, vp.I_z - vp.N_rdot
        self.m_uv = self.m_u - self.m_v
        self.X_u, self.X_uu, self.Y_v, self.Y_vv, self.N_r, self.N_rr = (
            vp.X_u, vp.X_uu, vp.Y_v, vp.Y_vv, vp.N_r, vp.N_rr)
        self.L = vp.L
        self.k0, self.k1, self.k2, self.k3, self.k4, self.k5, self.k_u = g
        self.u1, self.u2 = tr
        self.u_d, self.beta_d = ref
        self.abs_eps = float(sc.abs_eps)
        if self.abs_eps != 0.0:
            raise NotImplementedError("abs_eps > 0")
        a = np.asarray(sc.path.a, float)
        b = np.asarray(sc.path.b, float)
        self.pa = [np.polynomial.polynomial.polyder(a, k)[::-1] for k in range(4)]
        self.pb = [np.polynomial.polynomial.polyder(b, k)[::-1] for k in range(4)]


class Plant:
    """Per-run plant masses/damping (arrays or floats), eq. (2)-(3)."""

    def __init__(self, vp):
        f = lambda x: np.asarray(x, float)
        self.m_u, self.m_v = f(vp.m) - f(vp.X_udot), f(vp.m) - f(vp.Y_vdot)
        self.m_r = f(vp.I_z) - f(vp.N_rdot)
        self.m_uv = self.m_u - self.m_v
        self.X_u, self.X_uu, self.Y_v, self.Y_vv, self.N_r, self.N_rr = (
            f(vp.X_u), f(vp.X_uu), f(vp.Y_v), f(vp.Y_vv), f(vp.N_r), f(vp.N_rr))


def _wrap(a):
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def _sinc(x):
    small = np.abs(x) < 1e-3
    xs = np.where(small, 1.0, x)
    x2 = x * x
    return np.where(small, 1.0 - x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0)), np.sin(xs) / xs)


def _path(P, eta):
    pv = lambda c: np.polyval(c, eta)
    xp, yp = pv(P.pa[0]), pv(P.pb[0])
    x1, y1, x2, y2, x3, y3 = (pv(P.pa[1]), pv(P.pb[1]), pv(P.pa[2]), pv(P.pb[2]),
                              pv(P.pa[3]), pv(P.pb[3]))
    sig2 = x1 * x1 + y1 * y1
    sig = np.sqrt(sig2)
    cross = x1 * y2 - y1 * x2
    c_c = cross / (sig2 * sig)
    dc_deta = (x1 * y3 - y1 * x3) / (sig2 * sig) - 3.0 * cross * (x1 * x2 + y1 * y2) / (
        sig2 * sig2 * sig)
    psi_F = np.arctan2(y1, x1)
    return xp, yp, psi_F, c_c, sig, dc_deta


def yaw_reference(P, x, y, psi, u, v, r, eta, psi_e_ref=None):
    """``r_d`` (12), ``s_dot`` (9) and the signals the torque law needs, at a state."""
    xp, yp, psi_F, c_c, sig, dc_deta = _path(P, eta)
    cF, sF = np.cos(psi_F), np.sin(psi_F)
    v_t = np.sqrt(u * u + v * v)
    beta = np.arctan2(v, u)
    dx, dy = x - xp, y - yp
    x_e = cF * dx + sF * dy
    y_e = -sF * dx + cF * dy
    psi_e = _wrap(psi + beta - psi_F)
    if psi_e_ref is not None:
        psi_e = psi_e_ref + _wrap(psi_e - psi_e_ref)
    kc = P.k0 * np.abs(c_c)
    Delta = 2.0 * P.L - P.L * np.clip(kc, -1.0, 1.0)
    psi_los = -np.arctan2(y_e, Delta)
    s_dot = P.k1 * x_e + v_t * np.cos(psi_e)
    cp, sp = np.cos(psi), np.sin(psi)
    x_dot, y_dot = u * cp - v * sp, u * sp + v * cp
    eta_dot = s_dot / sig
    y_e_dot = -sF * x_dot + cF * y_dot - c_c * s_dot * x_e
    Delta_dot = np.where(kc < 1.0, -P.L * P.k0 * np.sign(c_c) * dc_deta * eta_dot, 0.0)
    psi_los_dot = -(Delta * y_e_dot - y_e * Delta_dot) / (y_e * y_e + Delta * Delta)
    # (16) surge force, (24)-(26) sway force, (29)-(31) blend
    d_u = -P.X_u - P.X_uu * np.abs(u)
    d_v = -P.Y_v - P.Y_vv * np.abs(v)
    tau_u = P.m_u * (-P.k4 * (u - P.u_d)) - P.m_v * v * r + d_u * u
    sb, cb = np.sin(beta), np.cos(beta)
    uu, vv = v_t * cb, v_t * sb
    f_beta = -(P.m_v / P.m_u * r * sb * sb + P.m_u / P.m_v * r * cb * cb) + (
        (-P.X_u - P.X_uu * np.abs(uu)) / P.m_u - (-P.Y_v - P.Y_vv * np.abs(vv)) / P.m_v) * sb * cb
    tau_v2 = P.m_v * v_t / cb * (sb * tau_u / (P.m_u * v_t) - f_beta - P.k5 * (beta - P.beta_d))
    z = P.k_u * (u * u - P.u1 * P.u2) / (u * (P.u2 - P.u1))
    f = 0.5 * (1.0 + np.sin(0.5 * np.pi * np.clip(z, -1.0, 1.0)))
    tau_v = (1.0 - f) * tau_v2
    u_dot = (tau_u + P.m_v * v * r - d_u * u) / P.m_u
    v_dot = (tau_v - P.m_u * u * r - d_v * v) / P.m_v
    beta_dot = (u * v_dot - v * u_dot) / (v_t * v_t)
    psi_t = psi_e - psi_los
    S = np.cos(0.5 * (psi_e + psi_los)) * _sinc(0.5 * (psi_e - psi_los))
    r_d = psi_los_dot - y_e * v_t * S - P.k2 * psi_t - beta_dot + c_c * s_dot
    flow = (x_dot, y_dot, r, u_dot, v_dot, eta_dot)
    return r_d, s_dot, tau_u, tau_v, x_e, y_e, psi_e, psi_t, beta, v_t, flow


def control(P, x, y, psi, u, v, r, eta):
    """All commands ``(tau_u, tau_v, tau_r, s_dot)`` and signals at a state."""
    r_d, s_dot, tau_u, tau_v, x_e, y_e, psi_e, psi_t, beta, v_t, fl = yaw_reference(
        P, x, y, psi, u, v, r, eta)
    h = H_FLOW
    fx, fy, fpsi, fu, fv, feta = fl
    rp = yaw_reference(P, x + h * fx, y + h * fy, psi + h * fpsi, u + h * fu, v + h * fv, r,
                       eta + h * feta, psi_e)[0]
    rm = yaw_reference(P, x - h * fx, y - h * fy, psi - h * fpsi, u - h * fu, v - h * fv, r,
                       eta - h * feta, psi_e)[0]
    b = (rp - rm) / (2.0 * h)
    ap = yaw_reference(P, x, y, psi, u, v, r + H_R, eta, psi_e)[0]
    am = yaw_reference(P, x, y, psi, u, v, r - H_R, eta, psi_e)[0]
    a = (ap - am) / (2.0 * H_R)
    c = -P.k3 * (r - r_d) - psi_t
    r_d_dot = (b + a * c) / (1.0 - a)
    d_r = -P.N_r - P.N_rr * np.abs(r)
    tau_r = P.m_r * (r_d_dot + c) - P.m_uv * u * v + d_r * r
    return dict(tau_u=tau_u, tau_v=tau_v, tau_r=tau_r, s_dot=s_dot, r_d=r_d, r_d_dot=r_d_dot,
                x_e=x_e, y_e=y_e, psi_e=psi_e, beta=beta, v_t=v_t, eta_dot=fl[5])


def rhs(P, plant, q):
    """Closed-loop vector field at ``q = (x, y, psi, u, v, r, s, eta)``: plant (1)-(2)."""
    x, y, psi, u, v, r, s, eta = q
    o = control(P, x, y, psi, u, v, r, eta)
    cp, sp = np.cos(psi), np.sin(psi)
    d_u = -plant.X_u - plant.X_uu * np.abs(u)
    d_v = -plant.Y_v - plant.Y_vv * np.abs(v)
    d_r = -plant.N_r - plant.N_rr * np.abs(r)
    dq = (u * cp - v * sp, u * sp + v * cp, r,
          (o["tau_u"] + plant.m_v * v * r - d_u * u) / plant.m_u,
          (o["tau_v"] - plant.m_u * u * r - d_v * v) / plant.m_v,
          (o["tau_r"] + plant.m_uv * u * v - d_r * r) / plant.m_r,
          o["s_dot"], o["eta_dot"])
    return dq, o


def simulate_batch(P, plant, q0, dt, n_steps, max_error=1000.0):
    """RK4 over ``n_steps`` for a batch (tuple of 8 arrays ``(B,)``), with the running
    metrics (ISE/IAE, efforts, peaks) and the same divergence checks/freezing as auvjax.
    Returns ``(q, metrics, status)``."""
    q = tuple(np.array(a, float) for a in q0)
    B = q[0].shape[0]
    m = {k: np.zeros(B) for k in ("ise_x_e", "ise_y_e", "ise_psi_e", "iae_x_e", "iae_y_e",
                                  "iae_psi_e", "effort_u", "effort_v", "effort_r",
                                  "max_abs_beta", "max_abs_tau_u", "max_abs_tau_v",
                                  "max_abs_tau_r")}
    status = np.zeros(B, np.int32)
    add = lambda a, k: tuple(qi + a * ki for qi, ki in zip(q, k))
    for _ in range(n_steps):
        ok = status == 0
        k1, o = rhs(P, plant, q)
        k2, _ = rhs(P, plant, add(0.5 * dt, k1))
        k3, _ = rhs(P, plant, add(0.5 * dt, k2))
        k4, _ = rhs(P, plant, add(dt, k3))
        qn = tuple(qi + dt * (a + 2 * b + 2 * c + d) / 6.0
                   for qi, a, b, c, d in zip(q, k1, k2, k3, k4))
        fin = np.all(np.isfinite(np.stack(qn)), axis=0)
        reason = np.select(
            [~fin, (np.abs(o["x_e"]) > max_error) | (np.abs(o["y_e"]) > max_error),
             qn[3] <= 0, dt * (P.k2 + np.abs(o["y_e"]) * o["v_t"]) > RK4_STABILITY],
            [1, 2, 3, 4], 0)
        valid = ok & (reason == 0)
        for k, sig in (("x_e", "x_e"), ("y_e", "y_e"), ("psi_e", "psi_e")):
            m["ise_" + k] += np.where(valid, dt * o[sig] ** 2, 0.0)
            m["iae_" + k] += np.where(valid, dt * np.abs(o[sig]), 0.0)
        for k in ("u", "v", "r"):
            m["effort_" + k] += np.where(valid, dt * o["tau_" + k] ** 2, 0.0)
            m["max_abs_tau_" + k] = np.where(valid, np.maximum(m["max_abs_tau_" + k],
                                                               np.abs(o["tau_" + k])),
                                             m["max_abs_tau_" + k])
        m["max_abs_beta"] = np.where(valid, np.maximum(m["max_abs_beta"], np.abs(o["beta"])),
                                     m["max_abs_beta"])
        q = tuple(np.where(valid, a, b) for a, b in zip(qn, q))
        status = np.where(ok, reason, status)
    return q, m, status


def solve_ivp_run(P, plant, q0, horizon, rtol=1e-6, atol=1e-6, method="RK45"):
    """One run with ``scipy.integrate.solve_ivp`` (RK45) on the same vector field."""
    from scipy.integrate import solve_ivp

    def f(t, z):
        dq, _ = rhs(P, plant, tuple(z[i:i + 1] for i in range(8)))
        return np.concatenate(dq)

    t0 = time.perf_counter()
    sol = solve_ivp(f, (0.0, horizon), np.asarray(q0, float), method=method, rtol=rtol,
                    atol=atol)
    return sol, time.perf_counter() - t0


def check_against_auvjax(n_states: int = 6, seed: int = 0) -> dict:
    """Max relative difference of the NumPy commands vs ``auvjax.control`` (float64) at
    random states around the paper's path."""
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp

    import auvjax as aj

    sc = aj.paper_scenario()
    P = Params(sc)
    rng = np.random.default_rng(seed)
    q = dict(x=rng.uniform(-20, 80, n_states), y=rng.uniform(-30, 40, n_states),
             psi=rng.uniform(-np.pi, np.pi, n_states), u=rng.uniform(0.2, 2.0, n_states),
             v=rng.uniform(-0.3, 0.3, n_states), r=rng.uniform(-0.3, 0.3, n_states),
             eta=rng.uniform(0.0, 60.0, n_states))
    mine = control(P, q["x"], q["y"], q["psi"], q["u"], q["v"], q["r"], q["eta"])
    st = aj.State(*(jnp.asarray(q[k]) for k in ("x", "y", "psi", "u", "v", "r")),
                  jnp.zeros(n_states), jnp.asarray(q["eta"]))
    ref = jax.vmap(lambda s: aj.control(s, sc.controller(), sc.path, "transition"))(st)
    out = {}
    for k in ("tau_u", "tau_v", "tau_r", "s_dot", "r_d", "r_d_dot", "x_e", "y_e", "psi_e"):
        a, b = np.asarray(mine[k]), np.asarray(getattr(ref, k))
        out[k] = float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-3)))
    return out


if __name__ == "__main__":
    for k, v in check_against_auvjax().items():
        print(f"{k:8s} max rel diff vs auvjax.control: {v:.2e}")
