"""Levenberg-Marquardt on a materialised Jacobian, in jitted chunks of steps.

K. Madsen, H. B. Nielsen, O. Tingleff, "Methods for non-linear least squares problems",
2nd ed., IMM DTU 2004, Algorithm 3.16: the damped Gauss-Newton step
``(J^T J + mu I) h = -J^T r``, solved by Cholesky, from ``mu = MU0 max diag(J^T J)``; a
step is accepted when it lowers the cost ``F = 0.5 |r|^2``, then ``mu *= max(1/3, 1 -
(2 rho - 1)^3)`` with ``rho`` the actual over the predicted decrease (Nielsen's
update), else ``mu *= nu, nu *= 2``. The damping is the identity because the unknowns
are already in comparable units (log parameters, node offsets in standard
deviations: :mod:`auvjax.ident.unknowns`, :mod:`auvjax.ident.shooting`); Marquardt's
``diag(J^T J)`` took a nearly unseen unknown to unbounded steps, and with a smaller
``MU0`` the fit of a current from rest fell into a local minimum (docs/identification.md).

Converged: a step shorter than ``tol (|x| + tol)``, or an accepted step that lowers the
cost by less than ``tol F``. Failed: ``mu`` above ``MU_MAX`` (no step lowers the cost).

Why not optimistix's ``LevenbergMarquardt``: it linearises the residual function and
materialises the damped operator ``[J; sqrt(mu) I]`` through ``lineax`` at every step,
which for these fits (thousands of residuals, ~150 unknowns) costs several times the
normal equations of the materialised Jacobian, and its steps are more cautious; with
it the exact-Jacobian fit was no faster than SciPy's MINPACK with finite differences.
docs/identification.md has the measurements.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp

__all__ = ["LMState", "init", "run", "MU0", "MU_MAX"]

MU_MAX = 1e20
#: Initial damping, relative to ``max diag(J^T J)``.
MU0 = 1e-6


class LMState(NamedTuple):
    """The solver's state (arrays): unknowns ``x``, cost ``F``, normal matrix ``A``,
    gradient ``g``, damping ``mu`` and its growth ``nu``, ``steps`` taken (accepted or
    not), ``status`` 0 running, 1 converged, 2 failed."""

    x: Any
    F: Any
    A: Any
    g: Any
    mu: Any
    nu: Any
    steps: Any
    status: Any


def _normal(fun, jac, x):
    r, J = fun(x), jac(x)
    return 0.5 * jnp.sum(r ** 2), J.T @ J, J.T @ r


def init(fun, jac, x, mu0: float = MU0) -> LMState:
    """The state at ``x``; ``fun(x)``: residuals, ``jac(x)``: their Jacobian (dense)."""
    F, A, g = _normal(fun, jac, x)
    z = jnp.zeros((), jnp.int32)
    mu = mu0 * jnp.maximum(jnp.max(jnp.diag(A)), jnp.finfo(x.dtype).tiny)
    return LMState(x, F, A, g, mu, jnp.asarray(2.0, x.dtype), z, z)


def run(fun, jac, state: LMState, n_steps: int, tol: float) -> LMState:
    """Up to ``n_steps`` more steps from ``state`` (stops early once ``status != 0``)."""

    def cond(c):
        st, k = c
        return (st.status == 0) & (k < n_steps)

    def body(c):
        st, k = c
        L = jnp.linalg.cholesky(st.A + st.mu * jnp.eye(st.x.shape[0], dtype=st.x.dtype))
        h = -jax.scipy.linalg.cho_solve((L, True), st.g)
        ok_h = jnp.all(jnp.isfinite(h))
        h = jnp.where(ok_h, h, 0.0)
        small = jnp.linalg.norm(h) <= tol * (jnp.linalg.norm(st.x) + tol)
        x_new = st.x + h
        F_new = 0.5 * jnp.sum(fun(x_new) ** 2)
        predicted = 0.5 * h @ (st.mu * h - st.g)
        rho = (st.F - F_new) / jnp.where(predicted > 0, predicted, 1.0)
        accept = ok_h & jnp.isfinite(F_new) & (F_new < st.F) & (predicted > 0)

        def accepted(_):
            F2, A2, g2 = _normal(fun, jac, x_new)
            mu = st.mu * jnp.maximum(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            flat = st.F - F_new <= tol * st.F
            return st._replace(x=x_new, F=F2, A=A2, g=g2, mu=mu, nu=jnp.asarray(2.0, st.nu.dtype),
                               status=jnp.where(flat, 1, 0).astype(jnp.int32))

        def rejected(_):
            mu = st.mu * st.nu
            return st._replace(mu=mu, nu=2.0 * st.nu,
                               status=jnp.where(mu > MU_MAX, 2, 0).astype(jnp.int32))

        new = jax.lax.cond(accept, accepted, rejected, None)
        status = jnp.where(small & ok_h, 1, new.status).astype(jnp.int32)
        return new._replace(steps=st.steps + 1, status=status), k + 1

    return jax.lax.while_loop(cond, body, (state, jnp.zeros((), jnp.int32)))[0]
