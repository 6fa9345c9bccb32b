"""One classical RK4 step (:func:`rk4_step`), shared by the simulator's closed loop, the
navigation filter's prediction (:mod:`auvjax.navigators.ekf`) and the identification's
zero-order-hold trials; and the pytree helpers it uses."""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["rk4_step", "zeros_like_output", "tree_where"]


def _axpy(a, x, y):
    return jax.tree.map(lambda xi, yi: yi + a * xi, x, y)


def zeros_like_output(f, t, z):
    """Zeros shaped like ``f(t, z)``, from its shapes only (traced, not compiled)."""
    return jax.tree.map(lambda x: jnp.zeros(x.shape, x.dtype), jax.eval_shape(lambda: f(t, z)))


def rk4_step(f, t, z, dt, zero=None):
    """One classical RK4 step of ``dz/dt = f(t, z)``; returns ``(z_next, obs(t, z))``.

    The four stages run in a ``lax.scan``, so the (large) closed-loop vector field is
    traced and compiled once rather than four times. Stage 1 is ``f(t + 0 dt, z + 0 k)``,
    bit for bit ``f(t, z)``; its ``obs`` is kept in the scan's carry. ``zero``:
    :func:`zeros_like_output` of ``f``, when the caller has it already.
    """
    a = jnp.asarray([0.0, 0.5, 0.5, 1.0], dtype=jnp.result_type(dt))
    b = jnp.asarray([1.0, 2.0, 2.0, 1.0], dtype=jnp.result_type(dt)) / 6.0
    k0, obs0 = zeros_like_output(f, t, z) if zero is None else zero

    def stage(carry, i):
        k_prev, acc, obs_1 = carry
        k, obs = f(t + a[i] * dt, _axpy(a[i] * dt, k_prev, z))
        obs_1 = tree_where(i == 0, obs, obs_1)
        return (k, _axpy(b[i], k, acc), obs_1), None

    (_, acc, obs), _ = jax.lax.scan(stage, (k0, k0, obs0), jnp.arange(4))
    return _axpy(dt, acc, z), obs


def tree_where(c, a, b):
    return jax.tree.map(lambda x, y: jnp.where(c, x, y), a, b)
