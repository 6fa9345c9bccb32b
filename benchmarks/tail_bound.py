"""How far any one set of gains can lower the worst-α cost of a test set: a bound
from tuning each tail run alone (``bench_tuning.py robust --tail-bound STEPS``).

For gains θ and per-run costs ``J_i(θ)`` on ``n`` test runs, ``CVaR_α`` is (its dual
form) the largest ``Σ w_i J_i(θ)`` over weights ``0 <= w_i <= 1/(α n)``, ``Σ w_i = 1``.
So with ``w*`` the weights that attain it at the mean-tuned gains θ_m (the worst
``⌈α n⌉`` runs of θ_m), every θ of the same family has

    CVaR_α(θ) >= Σ w*_i J_i(θ) >= Σ w*_i min_θ' J_i(θ') =: B.

``B`` is estimated by tuning each of those runs on its own (the tuner's optimiser, from
θ_m and from the paper's gains, ``steps`` gradient steps each, scored by the per-run
penalised cost after every step): an estimate from local searches, not a certificate.
If ``1 - B / CVaR_α(θ_m)`` is below a target reduction, no gains of that family reach
it on that test set, whatever the objective they are tuned for.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import optax

import tuning
from auvjax.batch import fetch_batch


def tail_bound(result, test, alpha: float = 0.1, steps: int = 40, starts=None) -> dict:
    """The bound ``B`` above for a :class:`tuning.TuneResult` ``result`` (θ_m =
    ``result.best_theta``) on the :class:`tuning.Batch` ``test``; ``starts``: starting
    points besides θ_m (``bench_tuning.py robust`` passes the paper's gains)."""
    model = result.model
    J = np.asarray(fetch_batch(model.run_terms(result.best_theta, test)).J)
    # w* = dCVaR/dJ at J: 1/(alpha n) on the worst runs, the fractional rest on the next
    w_all = np.asarray(jax.grad(lambda j: tuning.cvar(j, alpha))(jnp.asarray(J)))
    tail = np.flatnonzero(w_all > 0)
    tail = tail[np.argsort(-J[tail], kind="stable")]
    w = w_all[tail]
    starts = [result.best_theta] + list(starts or [])
    opt = tuning.make_optimizer(dataclasses.replace(result.settings, steps=steps))
    best = []
    for i in tail:
        run = jax.tree.map(lambda a, i=i: a[i:i + 1], test)
        j_min = float(J[i])
        for th in starts:
            state = opt.init(th)
            for _ in range(steps):
                _, g = model.value_and_grad(th, run)
                upd, state = opt.update(g, state, th)
                th = optax.apply_updates(th, upd)
                j = float(np.asarray(fetch_batch(model.run_terms(th, run)).J)[0])
                if np.isfinite(j):
                    j_min = min(j_min, j)
        best.append(j_min)
    best = np.asarray(best)
    cvar_m = float(w @ J[tail])
    bound = float(w @ best)
    return dict(alpha=alpha, n=int(J.size), tail_runs=[int(i) for i in tail], steps=steps,
                starts=len(starts), cvar_tuned=cvar_m, bound=bound,
                max_reduction=1.0 - bound / cvar_m,
                J_tail_tuned=[float(x) for x in J[tail]],
                J_tail_alone=[float(x) for x in best])
