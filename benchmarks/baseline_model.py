"""The paper's closed loop as one scalar function of plain floats, for the baselines.

:func:`closed_loop` is the vector field ``dq/dt`` of the closed loop that
``auvjax.simulate`` integrates by default for the paper scenario: the controller of
``auvjax.PaperController()`` (mode ``transition``, ``derivatives="analytic"``: the
exact rate of the yaw reference (12) along the nominal flow, with the affine loop in
``r_dot`` solved exactly, docs/corrections.md) driving the exact model (1)-(3)
(``auvjax.NominalPlant``). Every term is written out with the ``math`` module on
Python floats, so the same function is

- the right-hand side that ``scipy.integrate.solve_ivp`` calls (``scipy_baseline.py``),
- and, compiled by ``numba.njit``, the inner loop of ``numba_baseline.py``.

The path is the polynomial (32) (Table 2 by default); its derivatives up to the fourth
are closed forms, from which ``c_c``, ``dc_c/ds`` and ``d^2 c_c/ds^2`` follow by the
quotient rule. The vectorised NumPy baseline (``numpy_baseline.py``) writes the same
terms on arrays. Parameters travel as one float64 array (:func:`params`), the layout
Numba needs.
"""

from __future__ import annotations

import math

import numpy as np

#: Names of the entries of the parameter array, in order.
PARAM_NAMES = (
    "m_u", "m_v", "m_r", "m_uv", "X_u", "X_uu", "Y_v", "Y_vv", "N_r", "N_rr", "L",
    "k0", "k1", "k2", "k3", "k4", "k5", "k_u", "u1", "u2", "u_d", "beta_d",
    "a0", "a1", "a2", "a3", "a4", "b0", "b1", "b2", "b3", "b4",
)

#: Names of the state entries, auvjax.State's order.
STATE = ("x", "y", "psi", "u", "v", "r", "s", "eta")


def params(sc, cp=None) -> np.ndarray:
    """The parameter array of an ``auvjax.Scenario`` with a degree-4 polynomial path
    under the paper controller's parameters ``cp`` (an ``auvjax.PaperParams``; default
    ``auvjax.PaperController().default_params(sc)``, the paper's Tables 2-3) with the
    paper's ``|c_c|`` (``abs_eps = 0``), no schedule and the sine transition (29); the
    plant is the scenario's vehicle, which must be the controller's model."""
    if cp is None:
        import auvjax as aj  # the baselines themselves need only NumPy

        cp = aj.PaperController().default_params(sc)
    if type(sc.path).__name__ != "Polynomial" or len(sc.path.a) != 5 or len(sc.path.b) != 5:
        raise ValueError(f"the baselines need a degree-4 aj.Polynomial path, got {sc.path!r}")
    if float(cp.abs_eps) != 0.0:
        raise ValueError(f"the baselines implement abs_eps = 0 only, got {cp.abs_eps!r}")
    if cp.schedule is not None or cp.transition.shape is not None:
        raise ValueError("the baselines implement constant gains and the sine (29) only")
    if tuple(map(float, cp.vehicle)) != tuple(map(float, sc.vehicle)):
        raise ValueError("the baselines need the controller's model to be the plant's vehicle")
    vp, g, tr, ref = sc.vehicle, cp.gains, cp.transition, cp.reference
    m_u, m_v, m_r = vp.m - vp.X_udot, vp.m - vp.Y_vdot, vp.I_z - vp.N_rdot
    vals = dict(m_u=m_u, m_v=m_v, m_r=m_r, m_uv=m_u - m_v, X_u=vp.X_u, X_uu=vp.X_uu,
                Y_v=vp.Y_v, Y_vv=vp.Y_vv, N_r=vp.N_r, N_rr=vp.N_rr, L=vp.L,
                **g._asdict(), u1=tr.u1, u2=tr.u2, u_d=ref.u_d, beta_d=ref.beta_d)
    vals.update({f"a{i}": c for i, c in enumerate(sc.path.a)})
    vals.update({f"b{i}": c for i, c in enumerate(sc.path.b)})
    return np.array([float(vals[k]) for k in PARAM_NAMES], dtype=np.float64)


def closed_loop(x, y, psi, u, v, r, s, eta, p):
    """``dq/dt`` of the closed loop at the state ``(x, ..., eta)`` (SI units, rad).

    Returns the 8 rates in :data:`STATE` order, and ``(x_e, y_e, psi_e)`` (4).
    """
    (m_u, m_v, m_r, m_uv, X_u, X_uu, Y_v, Y_vv, N_r, N_rr, L, k0, k1, k2, k3, k4, k5, k_u,
     u1, u2, u_d, beta_d, a0, a1, a2, a3, a4, b0, b1, b2, b3, b4) = (
        p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8], p[9], p[10], p[11], p[12],
        p[13], p[14], p[15], p[16], p[17], p[18], p[19], p[20], p[21], p[22], p[23], p[24],
        p[25], p[26], p[27], p[28], p[29], p[30], p[31])
    # --- path (32) and its Frenet-Serret geometry (Sec. 4.1) -------------------------
    e = eta
    xp = a0 + e * (a1 + e * (a2 + e * (a3 + e * a4)))
    yp = b0 + e * (b1 + e * (b2 + e * (b3 + e * b4)))
    x1 = a1 + e * (2.0 * a2 + e * (3.0 * a3 + e * 4.0 * a4))
    y1 = b1 + e * (2.0 * b2 + e * (3.0 * b3 + e * 4.0 * b4))
    x2 = 2.0 * a2 + e * (6.0 * a3 + e * 12.0 * a4)
    y2 = 2.0 * b2 + e * (6.0 * b3 + e * 12.0 * b4)
    x3 = 6.0 * a3 + e * 24.0 * a4
    y3 = 6.0 * b3 + e * 24.0 * b4
    x4 = 24.0 * a4
    y4 = 24.0 * b4
    S2 = x1 * x1 + y1 * y1
    sig = math.sqrt(S2)
    cF, sF = x1 / sig, y1 / sig
    S3 = S2 * sig
    S5 = S3 * S2
    cross = x1 * y2 - y1 * x2
    cross1 = x1 * y3 - y1 * x3
    cross2 = x1 * y4 - y1 * x4 + x2 * y3 - y2 * x3
    gg = x1 * x2 + y1 * y2
    gg1 = x2 * x2 + y2 * y2 + x1 * x3 + y1 * y3
    c_c = cross / S3
    c1 = cross1 / S3 - 3.0 * cross * gg / S5  # dc_c/deta
    c2 = (cross2 / S3 - 6.0 * cross1 * gg / S5 - 3.0 * cross * gg1 / S5
          + 15.0 * cross * gg * gg / (S5 * S2))
    dc_ds = c1 / sig
    d2c_ds2 = c2 / S2 - c1 * gg / (S2 * S2)
    # --- errors (4), LOS (6) -----------------------------------------------------
    v_t = math.sqrt(u * u + v * v)
    beta = math.atan2(v, u)
    cb, sb = u / v_t, v / v_t
    cp, sp = math.cos(psi), math.sin(psi)
    c_w, s_w = cp * cb - sp * sb, sp * cb + cp * sb
    c_e, s_e = c_w * cF + s_w * sF, s_w * cF - c_w * sF
    dx, dy = x - xp, y - yp
    x_e = cF * dx + sF * dy
    y_e = -sF * dx + cF * dy
    psi_e = math.atan2(s_e, c_e)
    kc = k0 * abs(c_c)
    inside = kc < 1.0
    Delta = 2.0 * L - L * min(kc, 1.0)
    psi_los = -math.atan2(y_e, Delta)
    # --- (9), (16), (24)-(26), (29)-(31) -----------------------------------------
    s_dot = k1 * x_e + v_t * c_e
    d_u = -X_u - X_uu * abs(u)
    d_v = -Y_v - Y_vv * abs(v)
    tau_u = m_u * (-k4 * (u - u_d)) - m_v * v * r + d_u * u
    uu, vv = v_t * cb, v_t * sb
    f_b = -(m_v / m_u * r * sb * sb + m_u / m_v * r * cb * cb) + (
        (-X_u - X_uu * abs(uu)) / m_u - (-Y_v - Y_vv * abs(vv)) / m_v) * sb * cb
    bfa = -k5 * (beta - beta_d)
    tau_v2 = m_v * v_t / cb * (sb * tau_u / (m_u * v_t) - f_b + bfa)
    z = k_u * (u * u - u1 * u2) / (u * (u2 - u1))
    zs = max(-1.0, min(z, 1.0))
    f = 0.5 * (1.0 + math.sin(0.5 * math.pi * zs))
    tau_v = (1.0 - f) * tau_v2
    # --- nominal flow (1)-(2) with r_dot left out --------------------------------
    x_dot = u * cp - v * sp
    y_dot = u * sp + v * cp
    u_dot = (tau_u + m_v * v * r - d_u * u) / m_u
    v_dot = (tau_v - m_u * u * r - d_v * v) / m_v
    eta_dot = s_dot / sig
    v_t2 = v_t * v_t
    beta_dot = (u * v_dot - v * u_dot) / v_t2
    # --- rates along the flow (the analytic path of auvjax) ----------------------
    v_t_dot = (u * u_dot + v * v_dot) / v_t
    x_e_dot = -s_dot * (1.0 - c_c * y_e) + v_t * c_e
    y_e_dot = -c_c * s_dot * x_e + v_t * s_e
    psi_e_dot = r + beta_dot - c_c * s_dot
    s_ddot = k1 * x_e_dot + v_t_dot * c_e - v_t * s_e * psi_e_dot
    c_dot = dc_ds * s_dot
    c_ddot = d2c_ds2 * s_dot * s_dot + dc_ds * s_ddot
    y_e_ddot = (-(c_dot * s_dot + c_c * s_ddot) * x_e - c_c * s_dot * x_e_dot
                + v_t_dot * s_e + v_t * c_e * psi_e_dot)
    # dDelta/dc_c (d^2 Delta/dc_c^2 = 0)
    sgn = 1.0 if c_c > 0.0 else (-1.0 if c_c < 0.0 else 0.0)
    D1 = -L * k0 * sgn if inside else 0.0
    Delta_dot = D1 * c_dot
    Delta_ddot = D1 * c_ddot
    N = y_e * y_e + Delta * Delta
    psi_los_dot = -(Delta * y_e_dot - y_e * Delta_dot) / N
    psi_los_ddot = (-(Delta * y_e_ddot - y_e * Delta_ddot) / N
                    - 2.0 * psi_los_dot * (y_e * y_e_dot + Delta * Delta_dot) / N)
    # df/du of (29), zero where sat() clips
    if -1.0 < z < 1.0:
        dz_du = k_u / (u2 - u1) * (1.0 + u1 * u2 / (u * u))
        f_dot = 0.25 * math.pi * math.cos(0.5 * math.pi * zs) * dz_du * u_dot
    else:
        f_dot = 0.0
    gu = (-m_u * u * r - d_v * v) / m_v
    h = u_dot
    beta_dot_ua = (u * gu - v * h) / v_t2
    dv_damp = -Y_v - 2.0 * Y_vv * abs(v)
    Dg_0 = (-m_u * u_dot * r - dv_damp * v_dot) / m_v
    Dh = -k4 * u_dot
    Dbeta_ua_0 = ((u_dot * gu + u * Dg_0 - v_dot * h - v * Dh) / v_t2
                  - 2.0 * beta_dot_ua * (u * u_dot + v * v_dot) / v_t2)
    beta_ddot_0 = -f_dot * (bfa - beta_dot_ua) - (1.0 - f) * k5 * beta_dot + f * Dbeta_ua_0
    a = f * m_u * u * u / (m_v * v_t2)
    # S(psi_e, psi_los) = cos(mid) sinc(half) and its partials (notes B7)
    mid = 0.5 * (psi_e + psi_los)
    half = 0.5 * (psi_e - psi_los)
    cm, sm = math.cos(mid), math.sin(mid)
    if abs(half) < 1e-3:
        w = half * half
        sinc = 1.0 - w / 6.0 * (1.0 - w / 20.0 * (1.0 - w / 42.0))
        dsinc = 2.0 * half * (-1.0 / 6.0 + w / 60.0 - w * w / 1680.0)
    else:
        sh, ch = math.sin(half), math.cos(half)
        sinc = sh / half
        dsinc = (ch - sinc) / half
    S = cm * sinc
    S_a = -0.5 * sm * sinc + 0.5 * cm * dsinc
    S_b = -0.5 * sm * sinc - 0.5 * cm * dsinc
    S_dot = S_a * psi_e_dot + S_b * psi_los_dot
    T_dot = (y_e_dot * v_t + y_e * v_t_dot) * S + y_e * v_t * S_dot
    psi_t = psi_e - psi_los
    r_d = psi_los_dot - y_e * v_t * S - k2 * psi_t - beta_dot + c_c * s_dot
    r_d_dot_0 = (psi_los_ddot - T_dot - k2 * (psi_e_dot - psi_los_dot) - beta_ddot_0
                 + c_dot * s_dot + c_c * s_ddot)
    # --- (14), (16): yaw torque with the affine loop solved ----------------------
    cc = -k3 * (r - r_d) - psi_t
    r_d_dot = (r_d_dot_0 + a * cc) / (1.0 - a)
    d_r = -N_r - N_rr * abs(r)
    tau_r = m_r * (r_d_dot + cc) - m_uv * u * v + d_r * r
    # --- plant (2): the exact model, same vehicle -------------------------------
    r_dot = (tau_r + m_uv * u * v - d_r * r) / m_r
    return (x_dot, y_dot, r, u_dot, v_dot, r_dot, s_dot, eta_dot), (x_e, y_e, psi_e)


def rk4_run(q0, p, dt, n_steps, save_every, rhs=closed_loop):
    """Plain-Python RK4 of :func:`closed_loop` (slow; for checks): the ``(n_saved, 8)``
    states every ``save_every`` steps, the first row ``q0``."""
    q = [float(c) for c in q0]
    out = [list(q)]
    for k in range(n_steps):
        k1 = rhs(*q, p)[0]
        k2 = rhs(*[qi + 0.5 * dt * ki for qi, ki in zip(q, k1)], p)[0]
        k3 = rhs(*[qi + 0.5 * dt * ki for qi, ki in zip(q, k2)], p)[0]
        k4 = rhs(*[qi + dt * ki for qi, ki in zip(q, k3)], p)[0]
        q = [qi + dt * (a / 6.0 + b / 3.0 + c / 3.0 + d / 6.0)
             for qi, a, b, c, d in zip(q, k1, k2, k3, k4)]
        if (k + 1) % save_every == 0:
            out.append(list(q))
    return np.array(out)
