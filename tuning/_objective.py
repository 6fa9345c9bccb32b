"""The tuning objective over a batch of per-run costs: the mean, or the mean plus the
conditional value at risk (CVaR).

For per-run costs ``J_1..J_n`` (a diverged run counts as the constant penalty) and a
tail fraction ``α ∈ (0, 1]``, Rockafellar & Uryasev (2000, "Optimization of
conditional value-at-risk", J. Risk 2(3)) give

    CVaR_α(J) = min_t  t + 1/(α n) Σ_i max(J_i - t, 0),

attained at ``t*`` = the ``⌈α n⌉``-th largest ``J_i`` (the value at risk). At ``t*`` the
formula is exactly the mean of the worst ``α n`` runs, the boundary run weighted by
the fractional part when ``α n`` is not an integer:

    CVaR_α = (Σ_{j < m} J_(j) + (α n - m + 1) J_(m)) / (α n),  m = ⌈α n⌉,

with ``J_(1) ≥ J_(2) ≥ ...``. It is differentiable wherever the ``J_i`` are distinct:
``∂CVaR/∂J_i`` is ``1/(α n)`` for the ``m - 1`` worst runs, ``(α n - m + 1)/(α n)`` for
the ``m``-th (through ``t*``, which picks that element) and 0 for the rest, so the
tuner's gradient is a weighted sum of the per-run gradients, the weights being this
derivative (:func:`run_weights`). ``α = 1`` gives the mean.

``objective = "cvar"`` minimises ``mean(J) + CVaR_α(J)``: the tail is penalised but the
typical run still counts (CVaR alone can give up the mean entirely).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

__all__ = ["OBJECTIVES", "cvar", "objective", "run_weights", "check_objective"]

#: ``[tuning] objective`` values.
OBJECTIVES = ("mean", "cvar")


def check_objective(kind: str, alpha: float) -> None:
    """``ValueError`` naming ``tuning.objective`` / ``tuning.cvar_alpha``."""
    if kind not in OBJECTIVES:
        raise ValueError(f"tuning.objective must be one of {', '.join(OBJECTIVES)}; "
                         f"got {kind!r}")
    if isinstance(alpha, bool) or not isinstance(alpha, (int, float)) or not 0 < alpha <= 1:
        raise ValueError(f"tuning.cvar_alpha must be in (0, 1], got {alpha!r}")


def cvar(J, alpha):
    """``CVaR_α`` of the vector ``J`` (last axis; module docstring), Rockafellar-Uryasev
    form at its minimiser ``t*``; ``alpha`` in (0, 1], a float or a scalar array (the
    tuner's programs take it as an argument, so the index ``m`` is computed in them)."""
    n = J.shape[-1]
    k = jnp.asarray(alpha) * n
    m = jnp.clip(jnp.ceil(k - 1e-9 * n), 1, n).astype(jnp.int32)
    t = jnp.take(jnp.sort(J, axis=-1), n - m, axis=-1)  # the m-th largest: differentiable
    return t + jnp.sum(jnp.maximum(J - t[..., None], 0.0), axis=-1) / k.astype(J.dtype)


def objective(J, kind: str, alpha: float):
    """``mean(J)`` or ``mean(J) + CVaR_α(J)`` over the last axis."""
    mean = jnp.mean(J, axis=-1)
    return mean if kind == "mean" else mean + cvar(J, alpha)


def run_weights(J, kind: str, alpha: float):
    """``∂ objective / ∂ J_i``: the weight of run ``i``'s gradient (``1/n`` for the
    mean)."""
    return jax.grad(lambda j: objective(j, kind, alpha))(J)
