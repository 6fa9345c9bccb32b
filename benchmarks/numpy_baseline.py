"""The paper's closed loop vectorised over the batch in NumPy, written for speed.

The same vector field as :func:`baseline_model.closed_loop` (the default
``auvjax.PaperController()`` -- mode ``transition``, exact analytic rates of (12) --
on the exact model, RK4, dt 0.01 s), term for term, on arrays of shape ``(B,)``. What
makes it fast:

- every buffer is allocated once (:class:`Loop`) and every ufunc writes into one with
  ``out=``: no temporaries in the step;
- the state is one ``(8, B)`` array, so each RK4 stage update is two ufunc calls;
- the path point and its derivatives up to the third are one matrix product of the
  coefficient matrix with the powers of eta;
- angles whose sines and cosines are needed together are stacked: one ``np.sin``
  and one ``np.cos`` call for ``(psi, pi/2 sat(z))`` and one each for
  ``(mid, half)`` of S (12); the three ``atan2`` (beta, psi_e, psi_los) are one call;
- parameter combinations are folded into Python floats once, and a quantity that
  divides several terms is inverted once (7 divisions per evaluation).

No metrics and no divergence checks (auvjax computes both), which favours NumPy.
Float64 or float32 (every buffer in that dtype; the Python-float constants are weak
scalars under NumPy 2's promotion rules, so they do not promote).

    python benchmarks/numpy_baseline.py [--B 4096] [--steps 300]

checks it against auvjax's 150 s trajectory (``baseline_check``) and then times it.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import baseline_model as bm  # noqa: E402

mul, add, sub, div = np.multiply, np.add, np.subtract, np.divide

_SCRATCH = (
    "cF sF S2 sig S3 S5 cross cross1 cross2 gg gg1 c_c c1 c2 dc_ds d2c_ds2 t1 t2 t3 t4 "
    "v_t c_w s_w dx dy x_e y_e kc Delta s_dot d_u d_v tau_u uu vv f_b tau_v2 z zs f "
    "tau_v x_dot y_dot u_dot v_dot v_t2 beta_dot v_t_dot x_e_dot y_e_dot psi_e_dot s_ddot "
    "c_dot c_ddot y_e_ddot D1 N psi_los_dot psi_los_ddot f_dot gu bua Dg Dbua bdd a "
    "S S_a S_b T_dot psi_t r_d rdd0 cc tau_r d_r absv iS2 isig iS3 iS5 iu ivt ivt2 uud iN maskf"
).split()


class Loop:
    """The closed loop for a batch of ``B`` runs with parameters ``p``
    (:func:`baseline_model.params`): buffers and constants, allocated once."""

    def __init__(self, p, B: int, dtype=np.float64):
        self.B = B
        P = dict(zip(bm.PARAM_NAMES, (float(c) for c in p)))
        self.P = P
        a = [P[f"a{i}"] for i in range(5)]
        b = [P[f"b{i}"] for i in range(5)]
        # rows: x_p, y_p, x', y', x'', y'', x''', y''' against powers eta^0..eta^4
        M = np.zeros((8, 5))
        for j, c in enumerate((a, b)):
            M[0 + j] = c
            M[2 + j, :4] = [c[1], 2 * c[2], 3 * c[3], 4 * c[4]]
            M[4 + j, :3] = [2 * c[2], 6 * c[3], 12 * c[4]]
            M[6 + j, :2] = [6 * c[3], 24 * c[4]]
        self.M = M.astype(dtype)
        self.x4, self.y4 = 24.0 * a[4], 24.0 * b[4]  # Python floats: weak scalars (NEP 50)
        self.E = np.ones((5, B), dtype)
        self.G = np.empty((8, B), dtype)  # path rows
        for name in _SCRATCH:
            setattr(self, name, np.empty(B, dtype))
        self.ang = np.empty((2, B), dtype)  # (psi, pi/2 sat(z)) then (mid, half)
        self.sin2, self.cos2 = np.empty((2, B), dtype), np.empty((2, B), dtype)
        self.cbsb = np.empty((2, B), dtype)
        self.Y3, self.X3, self.A3 = (np.empty((3, B), dtype) for _ in range(3))
        self.mask = np.empty(B, dtype=bool)
        self.stage = np.empty((8, B), dtype)
        self.tmp8 = np.empty((8, B), dtype)
        self.k = [np.empty((8, B), dtype) for _ in range(4)]

    def rhs(self, q, out):
        """``out[:] = dq/dt`` for ``q`` of shape ``(8, B)`` (rows in State order)."""
        t, P = self, self.P
        x, y, psi, u, v, r, _, eta = q
        m_u, m_v, m_r, m_uv = P["m_u"], P["m_v"], P["m_r"], P["m_uv"]
        X_u, X_uu, Y_v, Y_vv, N_r, N_rr, L = (P["X_u"], P["X_uu"], P["Y_v"], P["Y_vv"],
                                              P["N_r"], P["N_rr"], P["L"])
        k0, k1, k2, k3, k4, k5, k_u = (P["k0"], P["k1"], P["k2"], P["k3"], P["k4"], P["k5"],
                                       P["k_u"])
        u1, u2 = P["u1"], P["u2"]
        i_mu, i_mv, i_mr = 1.0 / m_u, 1.0 / m_v, 1.0 / m_r
        t1, t2, t3, t4 = t.t1, t.t2, t.t3, t.t4
        # --- path: one matrix product with the powers of eta -----------------------
        E = t.E
        E[1] = eta
        mul(eta, eta, out=E[2])
        mul(E[2], eta, out=E[3])
        mul(E[2], E[2], out=E[4])
        np.dot(t.M, E, out=t.G)
        xp, yp, x1, y1, x2, y2, x3, y3 = t.G
        x4, y4 = t.x4, t.y4
        mul(x1, x1, out=t1); mul(y1, y1, out=t2); add(t1, t2, out=t.S2)
        np.sqrt(t.S2, out=t.sig)
        S2, sig = t.S2, t.sig
        iS2, isig, iS3, iS5 = t.iS2, t.isig, t.iS3, t.iS5
        np.divide(1.0, S2, out=iS2); np.divide(1.0, sig, out=isig)
        mul(iS2, isig, out=iS3); mul(iS3, iS2, out=iS5)
        mul(x1, isig, out=t.cF); mul(y1, isig, out=t.sF)
        cF, sF = t.cF, t.sF
        mul(x1, y2, out=t1); mul(y1, x2, out=t2); sub(t1, t2, out=t.cross)
        mul(x1, y3, out=t1); mul(y1, x3, out=t2); sub(t1, t2, out=t.cross1)
        # cross2 = x1 y4 - y1 x4 + x2 y3 - y2 x3
        mul(x1, y4, out=t1); mul(y1, x4, out=t2); sub(t1, t2, out=t1)
        mul(x2, y3, out=t2); add(t1, t2, out=t1); mul(y2, x3, out=t2); sub(t1, t2, out=t.cross2)
        mul(x1, x2, out=t1); mul(y1, y2, out=t2); add(t1, t2, out=t.gg)
        # gg1 = x2^2 + y2^2 + x1 x3 + y1 y3
        mul(x2, x2, out=t1); mul(y2, y2, out=t2); add(t1, t2, out=t1)
        mul(x1, x3, out=t2); add(t1, t2, out=t1); mul(y1, y3, out=t2); add(t1, t2, out=t.gg1)
        cross, cross1, cross2, gg, gg1 = t.cross, t.cross1, t.cross2, t.gg, t.gg1
        mul(cross, iS3, out=t.c_c)
        c_c = t.c_c
        # c1 = cross1 / S3 - 3 cross gg / S5
        mul(cross, gg, out=t3); mul(t3, iS5, out=t3)  # t3 = cross gg / S5
        mul(cross1, iS3, out=t1); mul(t3, 3.0, out=t2); sub(t1, t2, out=t.c1)
        # c2 = cross2/S3 - 6 cross1 gg/S5 - 3 cross gg1/S5 + 15 cross gg^2/(S5 S2)
        mul(cross2, iS3, out=t1)
        mul(cross1, gg, out=t2); mul(t2, 6.0, out=t2); mul(t2, iS5, out=t2); sub(t1, t2, out=t1)
        mul(cross, gg1, out=t2); mul(t2, 3.0, out=t2); mul(t2, iS5, out=t2); sub(t1, t2, out=t1)
        mul(t3, gg, out=t2); mul(t2, 15.0, out=t2); mul(t2, iS2, out=t2); add(t1, t2, out=t.c2)
        c1, c2 = t.c1, t.c2
        mul(c1, isig, out=t.dc_ds)
        # d2c_ds2 = c2 / S2 - c1 gg / (S2 S2)
        mul(c2, iS2, out=t1); mul(c1, gg, out=t2); mul(t2, iS2, out=t2); mul(t2, iS2, out=t2)
        sub(t1, t2, out=t.d2c_ds2)
        # --- angles of the state: sin/cos of (psi, pi/2 sat(z)) ---------------------
        # z = k_u (u^2 - u1 u2) / (u (u2 - u1))
        np.divide(1.0, u, out=t.iu)
        iu = t.iu
        mul(u, u, out=t1); sub(t1, u1 * u2, out=t1); mul(t1, k_u / (u2 - u1), out=t1)
        mul(t1, iu, out=t.z)
        np.maximum(t.z, -1.0, out=t.zs); np.minimum(t.zs, 1.0, out=t.zs)
        ang = t.ang
        ang[0] = psi
        mul(t.zs, 0.5 * math.pi, out=ang[1])
        np.sin(ang, out=t.sin2); np.cos(ang, out=t.cos2)
        sp, sfz = t.sin2
        cp, cfz = t.cos2
        # --- errors (4), LOS (6) ------------------------------------------------
        mul(u, u, out=t1); mul(v, v, out=t2); add(t1, t2, out=t.v_t2); np.sqrt(t.v_t2, out=t.v_t)
        v_t = t.v_t
        np.divide(1.0, v_t, out=t.ivt); mul(t.ivt, t.ivt, out=t.ivt2)
        ivt, ivt2 = t.ivt, t.ivt2
        mul(q[3:5], ivt, out=t.cbsb)
        cb, sb = t.cbsb
        Y3, X3 = t.Y3, t.X3
        Y3[0] = v
        X3[0] = u
        mul(cp, cb, out=t1); mul(sp, sb, out=t2); sub(t1, t2, out=t.c_w)
        mul(sp, cb, out=t1); mul(cp, sb, out=t2); add(t1, t2, out=t.s_w)
        c_w, s_w = t.c_w, t.s_w
        c_e, s_e = X3[1], Y3[1]
        mul(c_w, cF, out=t1); mul(s_w, sF, out=t2); add(t1, t2, out=c_e)
        mul(s_w, cF, out=t1); mul(c_w, sF, out=t2); sub(t1, t2, out=s_e)
        sub(x, xp, out=t.dx); sub(y, yp, out=t.dy)
        mul(cF, t.dx, out=t1); mul(sF, t.dy, out=t2); add(t1, t2, out=t.x_e)
        mul(cF, t.dy, out=t1); mul(sF, t.dx, out=t2); sub(t1, t2, out=t.y_e)
        x_e, y_e = t.x_e, t.y_e
        np.abs(c_c, out=t.kc); mul(t.kc, k0, out=t.kc)
        np.minimum(t.kc, 1.0, out=t1); mul(t1, -L, out=t1); add(t1, 2.0 * L, out=t.Delta)
        Delta = t.Delta
        X3[2] = Delta
        np.negative(y_e, out=Y3[2])
        np.arctan2(Y3, X3, out=t.A3)
        beta, psi_e, psi_los = t.A3  # psi_los = atan2(-y_e, Delta) = -atan2(y_e, Delta)
        # --- (9), (16), (24)-(26), (29)-(31) ---------------------------------------
        mul(x_e, k1, out=t1); mul(v_t, c_e, out=t2); add(t1, t2, out=t.s_dot)
        s_dot = t.s_dot
        np.abs(u, out=t1); mul(t1, -X_uu, out=t1); add(t1, -X_u, out=t.d_u)
        np.abs(v, out=t.absv); mul(t.absv, -Y_vv, out=t1); add(t1, -Y_v, out=t.d_v)
        d_u, d_v = t.d_u, t.d_v
        # tau_u = m_u (-k4 (u - u_d)) - m_v v r + d_u u
        sub(u, P["u_d"], out=t1); mul(t1, -k4 * m_u, out=t1)
        mul(v, r, out=t2); mul(t2, m_v, out=t2); sub(t1, t2, out=t1)
        mul(d_u, u, out=t2); add(t1, t2, out=t.tau_u)
        tau_u = t.tau_u
        mul(v_t, cb, out=t.uu); mul(v_t, sb, out=t.vv)
        # f_b = -(m_v/m_u r sb^2 + m_u/m_v r cb^2)
        #       + ((-X_u - X_uu|uu|)/m_u - (-Y_v - Y_vv|vv|)/m_v) sb cb
        mul(sb, sb, out=t1); mul(t1, r, out=t1); mul(t1, m_v / m_u, out=t1)
        mul(cb, cb, out=t2); mul(t2, r, out=t2); mul(t2, m_u / m_v, out=t2)
        add(t1, t2, out=t3)
        np.abs(t.uu, out=t1); mul(t1, -X_uu * i_mu, out=t1); add(t1, -X_u * i_mu, out=t1)
        np.abs(t.vv, out=t2); mul(t2, -Y_vv * i_mv, out=t2); add(t2, -Y_v * i_mv, out=t2)
        sub(t1, t2, out=t1); mul(t1, sb, out=t1); mul(t1, cb, out=t1); sub(t1, t3, out=t.f_b)
        # tau_v2 = m_v v_t / cb (sb tau_u / (m_u v_t) - f_b + bfa), bfa = -k5 (beta - beta_d)
        sub(beta, P["beta_d"], out=t4); mul(t4, -k5, out=t4)  # t4 = bfa
        mul(sb, tau_u, out=t1); mul(t1, ivt, out=t1); mul(t1, i_mu, out=t1)
        sub(t1, t.f_b, out=t1); add(t1, t4, out=t1)
        mul(t.v_t2, iu, out=t2); mul(t2, m_v, out=t2); mul(t2, t1, out=t.tau_v2)  # v_t/cb = v_t^2/u
        # f = 0.5 (1 + sin(pi/2 sat z)); tau_v = (1 - f) tau_v2
        add(sfz, 1.0, out=t.f); mul(t.f, 0.5, out=t.f)
        f = t.f
        np.subtract(1.0, f, out=t3); mul(t3, t.tau_v2, out=t.tau_v)  # t3 = 1 - f
        # --- nominal flow ----------------------------------------------------------
        mul(u, cp, out=t1); mul(v, sp, out=t2); sub(t1, t2, out=out[0])
        mul(u, sp, out=t1); mul(v, cp, out=t2); add(t1, t2, out=out[1])
        out[2] = r
        u_dot, v_dot = out[3], out[4]
        mul(v, r, out=t1); mul(t1, m_v, out=t1); add(tau_u, t1, out=t1)
        mul(d_u, u, out=t2); sub(t1, t2, out=t1); mul(t1, i_mu, out=u_dot)
        mul(u, r, out=t1); mul(t1, m_u, out=t1); sub(t.tau_v, t1, out=t1)
        mul(d_v, v, out=t2); sub(t1, t2, out=t1); mul(t1, i_mv, out=v_dot)
        mul(s_dot, isig, out=out[7])
        out[6] = s_dot
        mul(u, v_dot, out=t1); mul(v, u_dot, out=t2); sub(t1, t2, out=t1)
        mul(t1, ivt2, out=t.beta_dot)
        beta_dot = t.beta_dot
        # --- rates along the flow -----------------------------------------------
        mul(u, u_dot, out=t1); mul(v, v_dot, out=t2); add(t1, t2, out=t.uud)  # u u_dot + v v_dot
        mul(t.uud, ivt, out=t.v_t_dot)
        v_t_dot = t.v_t_dot
        # x_e_dot = -s_dot (1 - c_c y_e) + v_t c_e
        mul(c_c, y_e, out=t1); np.subtract(1.0, t1, out=t1); mul(t1, s_dot, out=t1)
        mul(v_t, c_e, out=t2); sub(t2, t1, out=t.x_e_dot)
        # y_e_dot = -c_c s_dot x_e + v_t s_e
        mul(c_c, s_dot, out=t3)  # t3 = c_c s_dot
        mul(t3, x_e, out=t1); mul(v_t, s_e, out=t2); sub(t2, t1, out=t.y_e_dot)
        # psi_e_dot = r + beta_dot - c_c s_dot
        add(r, beta_dot, out=t1); sub(t1, t3, out=t.psi_e_dot)
        x_e_dot, y_e_dot, psi_e_dot = t.x_e_dot, t.y_e_dot, t.psi_e_dot
        # s_ddot = k1 x_e_dot + v_t_dot c_e - v_t s_e psi_e_dot
        mul(x_e_dot, k1, out=t1); mul(v_t_dot, c_e, out=t2); add(t1, t2, out=t1)
        mul(v_t, s_e, out=t2); mul(t2, psi_e_dot, out=t2); sub(t1, t2, out=t.s_ddot)
        s_ddot = t.s_ddot
        mul(t.dc_ds, s_dot, out=t.c_dot)
        c_dot = t.c_dot
        mul(t.d2c_ds2, s_dot, out=t1); mul(t1, s_dot, out=t1)
        mul(t.dc_ds, s_ddot, out=t2); add(t1, t2, out=t.c_ddot)
        # y_e_ddot = -(c_dot s_dot + c_c s_ddot) x_e - c_c s_dot x_e_dot
        #            + v_t_dot s_e + v_t c_e psi_e_dot
        mul(c_dot, s_dot, out=t1); mul(c_c, s_ddot, out=t2); add(t1, t2, out=t1)
        mul(t1, x_e, out=t1); np.negative(t1, out=t1)
        mul(t3, x_e_dot, out=t2); sub(t1, t2, out=t1)
        mul(v_t_dot, s_e, out=t2); add(t1, t2, out=t1)
        mul(v_t, c_e, out=t2); mul(t2, psi_e_dot, out=t2); add(t1, t2, out=t.y_e_ddot)
        # D1 = dDelta/dc_c = -L k0 sign(c_c) where k0 |c_c| < 1
        np.sign(c_c, out=t.D1)
        np.less(t.kc, 1.0, out=t.maskf); mul(t.maskf, -L * k0, out=t.maskf)
        mul(t.D1, t.maskf, out=t.D1)
        D1 = t.D1
        mul(D1, c_dot, out=t3)  # t3 = Delta_dot
        mul(y_e, y_e, out=t1); mul(Delta, Delta, out=t2); add(t1, t2, out=t.N)
        np.divide(1.0, t.N, out=t.iN)
        iN = t.iN
        # psi_los_dot = -(Delta y_e_dot - y_e Delta_dot) / N
        mul(Delta, y_e_dot, out=t1); mul(y_e, t3, out=t2); sub(t2, t1, out=t1)
        mul(t1, iN, out=t.psi_los_dot)
        psi_los_dot = t.psi_los_dot
        # psi_los_ddot = -(Delta y_e_ddot - y_e D1 c_ddot)/N
        #                - 2 psi_los_dot (y_e y_e_dot + Delta Delta_dot)/N
        mul(D1, t.c_ddot, out=t2); mul(y_e, t2, out=t2)
        mul(Delta, t.y_e_ddot, out=t1); sub(t2, t1, out=t1)
        mul(y_e, y_e_dot, out=t2); mul(Delta, t3, out=t3); add(t2, t3, out=t2)
        mul(t2, psi_los_dot, out=t2); mul(t2, 2.0, out=t2); sub(t1, t2, out=t1)
        mul(t1, iN, out=t.psi_los_ddot)
        # f_dot = pi/4 cos(pi/2 sat z) dz/du u_dot where |z| < 1
        mul(iu, iu, out=t1); mul(t1, u1 * u2, out=t1); add(t1, 1.0, out=t1)
        mul(t1, k_u / (u2 - u1), out=t1)
        mul(cfz, 0.25 * math.pi, out=t2); mul(t2, t1, out=t2); mul(t2, u_dot, out=t2)
        np.abs(t.z, out=t1); np.less(t1, 1.0, out=t.maskf); mul(t2, t.maskf, out=t.f_dot)
        # beta_ddot along the flow (r_dot = 0 part)
        mul(u, r, out=t1); mul(t1, -m_u, out=t1); mul(d_v, v, out=t2); sub(t1, t2, out=t1)
        mul(t1, i_mv, out=t.gu)
        gu = t.gu
        mul(u, gu, out=t1); mul(v, u_dot, out=t2); sub(t1, t2, out=t1); mul(t1, ivt2, out=t.bua)
        bua = t.bua
        # Dg_0 = (-m_u u_dot r - (-Y_v - 2 Y_vv |v|) v_dot) / m_v
        mul(u_dot, r, out=t1); mul(t1, -m_u, out=t1)
        mul(t.absv, -2.0 * Y_vv, out=t2); add(t2, -Y_v, out=t2); mul(t2, v_dot, out=t2)
        sub(t1, t2, out=t1); mul(t1, i_mv, out=t.Dg)
        # Dbua = (u_dot gu + u Dg - v_dot h - v Dh) / v_t2 - 2 bua (u u_dot + v v_dot) / v_t2
        mul(u_dot, gu, out=t1); mul(u, t.Dg, out=t2); add(t1, t2, out=t1)
        mul(v_dot, u_dot, out=t2); sub(t1, t2, out=t1)
        mul(v, u_dot, out=t2); mul(t2, -k4, out=t2); sub(t1, t2, out=t1)
        mul(t.uud, bua, out=t2); mul(t2, 2.0, out=t2); sub(t1, t2, out=t1)
        mul(t1, ivt2, out=t.Dbua)
        # bdd = -f_dot (bfa - bua) - (1 - f) k5 beta_dot + f Dbua
        sub(t4, bua, out=t1); mul(t1, t.f_dot, out=t1); np.negative(t1, out=t1)
        np.subtract(1.0, f, out=t2); mul(t2, k5, out=t2); mul(t2, beta_dot, out=t2)
        sub(t1, t2, out=t1); mul(f, t.Dbua, out=t2); add(t1, t2, out=t.bdd)
        # a = f m_u u^2 / (m_v v_t2)
        mul(u, u, out=t1); mul(t1, f, out=t1); mul(t1, m_u / m_v, out=t1)
        mul(t1, ivt2, out=t.a)
        # --- S(psi_e, psi_los) and its partials ----------------------------------
        add(psi_e, psi_los, out=ang[0]); mul(ang[0], 0.5, out=ang[0])
        sub(psi_e, psi_los, out=t.psi_t); mul(t.psi_t, 0.5, out=ang[1])
        half = ang[1]
        np.abs(half, out=t1); np.less(t1, 1e-3, out=t.mask)
        small = t.mask.any()
        if small:
            half[t.mask] = 1.0
        np.sin(ang, out=t.sin2); np.cos(ang, out=t.cos2)
        sm, sh = t.sin2
        cm, ch = t.cos2
        sinc, dsinc = t1, t2
        np.divide(1.0, half, out=t3)
        mul(sh, t3, out=sinc)
        sub(ch, sinc, out=dsinc); mul(dsinc, t3, out=dsinc)
        if small:
            hv = 0.5 * t.psi_t[t.mask]
            w = hv * hv
            sinc[t.mask] = 1.0 - w / 6.0 * (1.0 - w / 20.0 * (1.0 - w / 42.0))
            dsinc[t.mask] = 2.0 * hv * (-1.0 / 6.0 + w / 60.0 - w * w / 1680.0)
        mul(cm, sinc, out=t.S)
        mul(sm, sinc, out=t3); mul(t3, -0.5, out=t3)  # -0.5 sm sinc
        mul(cm, dsinc, out=t4); mul(t4, 0.5, out=t4)  # 0.5 cm dsinc
        add(t3, t4, out=t.S_a); sub(t3, t4, out=t.S_b)
        # S_dot, T_dot
        mul(t.S_a, psi_e_dot, out=t1); mul(t.S_b, psi_los_dot, out=t2); add(t1, t2, out=t1)
        mul(y_e, v_t, out=t3)  # t3 = y_e v_t
        mul(t3, t1, out=t1)
        mul(y_e_dot, v_t, out=t2); mul(y_e, v_t_dot, out=t4); add(t2, t4, out=t2)
        mul(t2, t.S, out=t2); add(t2, t1, out=t.T_dot)
        # r_d = psi_los_dot - y_e v_t S - k2 psi_t - beta_dot + c_c s_dot
        psi_t = t.psi_t
        mul(t3, t.S, out=t1); sub(psi_los_dot, t1, out=t1)
        mul(psi_t, k2, out=t2); sub(t1, t2, out=t1); sub(t1, beta_dot, out=t1)
        mul(c_c, s_dot, out=t2); add(t1, t2, out=t.r_d)
        # rdd0 = psi_los_ddot - T_dot - k2 (psi_e_dot - psi_los_dot) - bdd
        #        + c_dot s_dot + c_c s_ddot
        sub(t.psi_los_ddot, t.T_dot, out=t1)
        sub(psi_e_dot, psi_los_dot, out=t2); mul(t2, k2, out=t2); sub(t1, t2, out=t1)
        sub(t1, t.bdd, out=t1)
        mul(c_dot, s_dot, out=t2); add(t1, t2, out=t1)
        mul(c_c, s_ddot, out=t2); add(t1, t2, out=t.rdd0)
        # --- torque (14), (16) and the plant's r_dot ---------------------------------
        # cc = -k3 (r - r_d) - psi_t ; r_d_dot = (rdd0 + a cc) / (1 - a)
        sub(r, t.r_d, out=t1); mul(t1, -k3, out=t1); sub(t1, psi_t, out=t.cc)
        mul(t.a, t.cc, out=t1); add(t.rdd0, t1, out=t1)
        np.subtract(1.0, t.a, out=t2); div(t1, t2, out=t1)
        add(t1, t.cc, out=t1); mul(t1, m_r, out=t1)  # m_r (r_d_dot + cc)
        mul(u, v, out=t3); mul(t3, m_uv, out=t3)  # t3 = m_uv u v
        np.abs(r, out=t2); mul(t2, -N_rr, out=t2); add(t2, -N_r, out=t.d_r)
        mul(t.d_r, r, out=t4)  # t4 = d_r r
        sub(t1, t3, out=t1); add(t1, t4, out=t.tau_r)
        # r_dot = (tau_r + m_uv u v - d_r r) / m_r
        add(t.tau_r, t3, out=t1); sub(t1, t4, out=t1); mul(t1, i_mr, out=out[5])
        return out

    def step(self, q, dt):
        """One RK4 step of ``q`` (8, B) in place."""
        k1, k2, k3, k4 = self.k
        st, tmp = self.stage, self.tmp8
        self.rhs(q, k1)
        mul(k1, 0.5 * dt, out=tmp); add(q, tmp, out=st)
        self.rhs(st, k2)
        mul(k2, 0.5 * dt, out=tmp); add(q, tmp, out=st)
        self.rhs(st, k3)
        mul(k3, dt, out=tmp); add(q, tmp, out=st)
        self.rhs(st, k4)
        # q += dt (k1/6 + k2/3 + k3/3 + k4/6)
        mul(k1, 1.0 / 6.0, out=tmp); mul(k2, 1.0 / 3.0, out=st); add(tmp, st, out=tmp)
        mul(k3, 1.0 / 3.0, out=st); add(tmp, st, out=tmp)
        mul(k4, 1.0 / 6.0, out=st); add(tmp, st, out=tmp)
        mul(tmp, dt, out=tmp); add(q, tmp, out=q)
        return q


def simulate_batch(q0, p, dt, n_steps, save_every=None, dtype=np.float64):
    """RK4 of a batch ``q0`` (B, 8) [State order] in ``dtype`` (float64 or float32);
    returns ``(final (B, 8), saved)`` with ``saved`` of shape
    (B, n_steps // save_every + 1, 8) (only the start and the end when ``save_every``
    is None)."""
    q0 = np.asarray(q0, dtype=dtype)
    loop = Loop(p, q0.shape[0], dtype)
    q = np.ascontiguousarray(q0.T)
    se = n_steps if save_every is None else int(save_every)
    saved = [q.T.copy()]
    for k in range(n_steps):
        loop.step(q, dt)
        if (k + 1) % se == 0:
            saved.append(q.T.copy())
    return q.T.copy(), np.stack(saved, axis=1)


def main():
    import baseline_check as bc

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--B", type=int, default=4096)
    ap.add_argument("--steps", type=int, default=300, help="steps timed (throughput per step)")
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    print(bc.check_baseline("numpy", lambda q0, p, dt, n, se: simulate_batch(q0, p, dt, n, se)[1]))
    print(bc.time_batch("numpy", lambda q0, p, dt, n: simulate_batch(q0, p, dt, n), a.B,
                        a.steps * bc.DT, a.repeats))


if __name__ == "__main__":
    main()
