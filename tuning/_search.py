"""Gradient-free tuning methods: CMA-ES and random search, with the Adam loop's
minibatches, held-out selection and checkpoint/resume.

Each iteration ``k = 1..steps``:

1. ``key, sub = split(key)``; a fresh minibatch of ``batch`` runs (starts and plants)
   is drawn with ``sub``, exactly as for Adam;
2. ``popsize`` candidates θ_1..θ_P (log-parameters) are proposed and scored on that
   same minibatch (common random numbers) as ONE batch of ``P * batch`` runs, vmapped
   and split over the devices (:meth:`tuning.CostModel.population_value`); the score
   is the tuning objective (mean or mean + CVaR);

   * ``cmaes``: Hansen's CMA-ES (the ``cma`` package, ``pip install 'auvjax[cmaes]'``)
     with initial mean θ_0 (the starting gains) and step ``sigma``; the current θ is the
     distribution mean;
   * ``random``: a (1 + λ) random search: candidate 1 is the current centre, the others
     ``centre + sigma N(0, I)`` (``jax.random``, from ``sub``); the centre moves to the
     best candidate of the minibatch;

3. every ``eval_every`` iterations the current θ is scored on the held-out batch and
   the best one kept (same rule as Adam's); checkpoints as Adam's, with the method's own
   state (CMA-ES: the pickled strategy, which samples from its own NumPy
   ``RandomState``), so a stopped and resumed run ends with exactly the uninterrupted
   result.

History rows have Adam's columns; ``loss`` is the objective of the best candidate of the
iteration, ``grad_norm`` is NaN (no gradient). The loop itself is :func:`tuning._loop.drive`.
"""

from __future__ import annotations

import contextlib
import math
import pickle

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from auvjax import ConfigError

from ._loop import Outcome, checkpoint, drive, initial_state, restore

try:  # optional: the `cmaes` extra
    import cma
except ImportError:  # pragma: no cover - depends on the environment
    cma = None

__all__ = ["METHODS", "check_method", "search"]

#: ``[tuning] method`` values.
METHODS = ("adam", "cmaes", "random")


def check_method(method: str, popsize: int, sigma: float) -> None:
    """:class:`auvjax.ConfigError` naming ``tuning.method`` / ``popsize`` / ``sigma``."""
    if method not in METHODS:
        raise ConfigError(f"tuning.method must be one of {', '.join(METHODS)}; got {method!r}")
    if method == "cmaes" and cma is None:
        raise ConfigError("tuning.method = 'cmaes' needs the cma package: "
                          "pip install 'auvjax[cmaes]' (or pip install cma)")
    if isinstance(popsize, bool) or not isinstance(popsize, int) or popsize < 2:
        raise ConfigError(f"tuning.popsize must be an integer >= 2, got {popsize!r}")
    if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not sigma > 0:
        raise ConfigError(f"tuning.sigma must be > 0, got {sigma!r}")


@contextlib.contextmanager
def _keep_numpy_global_rng():
    """cma's ``seed`` option reseeds NumPy's global generator: put it back."""
    outer = np.random.get_state()
    try:
        yield
    finally:
        np.random.set_state(outer)


class _CMA:
    """CMA-ES sampling from its own ``RandomState`` (the ``randn`` option), which
    pickles with the strategy: the checkpoint holds the whole search state."""

    def __init__(self, x0, s):
        rs = np.random.RandomState(s.seed + 1)
        with _keep_numpy_global_rng():
            self.es = cma.CMAEvolutionStrategy(
                x0, s.sigma, {"popsize": s.popsize, "seed": s.seed + 1, "verbose": -9,
                              "randn": rs.randn})
        self.x = np.asarray(x0, float)

    def ask(self, sub, d):
        with _keep_numpy_global_rng():
            return np.asarray(self.es.ask())

    def tell(self, X, F):
        with _keep_numpy_global_rng():
            self.es.tell(list(X), list(F))
        self.x = np.asarray(self.es.mean, float)

    def dumps(self):
        return np.frombuffer(pickle.dumps((self.es, self.x)), np.uint8)

    def loads(self, a):
        self.es, self.x = pickle.loads(a.tobytes())


class _Random:
    def __init__(self, x0, s):
        self.x, self.sigma, self.P = np.asarray(x0, float), float(s.sigma), s.popsize

    def ask(self, sub, d):
        z = np.asarray(jax.random.normal(jax.random.fold_in(sub, 1), (self.P - 1, d)))
        return np.concatenate([self.x[None], self.x + self.sigma * z])

    def tell(self, X, F):
        self.x = np.asarray(X[int(np.argmin(F))], float)

    def dumps(self):
        return np.frombuffer(self.x.astype(np.float64).tobytes(), np.uint8)

    def loads(self, a):
        self.x = np.frombuffer(a.tobytes(), np.float64).copy()


def search(model, s, heldout, draw, theta0, baseline, *, ckpt, fp, resume, stop_after,
           progress) -> Outcome:
    """The loop of the module docstring from θ0 (``baseline``: θ0's held-out summary,
    None on a resume). Returns the loop's final :class:`tuning._loop.LoopState`
    (θ as dicts of float64 arrays)."""
    # θ is a dict of scalars and vectors (schedules, shape): search on its flat vector
    x0, unravel = ravel_pytree(jax.tree.map(jnp.asarray, theta0))
    x0 = np.asarray(x0, np.float64)
    to_th = lambda x: jax.tree.map(np.asarray, unravel(jnp.asarray(x)))  # noqa: E731
    opt = (_CMA if s.method == "cmaes" else _Random)(x0, s)
    if resume:
        (theta, best_theta), state, ext = restore(ckpt, (theta0, theta0), ("method",))
        opt.loads(ext["method"])
        state = state._replace(theta=theta, best_theta=best_theta)
    else:
        state = initial_state(theta0, jax.random.split(jax.random.key(s.seed))[1], baseline)

    def advance(theta, batch, sub):
        X = opt.ask(sub, x0.size)
        aux = model.population_value(jax.vmap(unravel)(jnp.asarray(X)), batch)
        F = np.asarray(aux.objective, float)
        i = int(np.argmin(F))
        opt.tell(X, F)
        row = dict(loss=float(F[i]), tracking=float(aux.tracking[i]),
                   effort=float(aux.effort[i]), diverged=float(aux.diverged[i]), bad_grad=0,
                   grad_norm=math.nan)
        return to_th(opt.x), row, lambda: None

    def save(st):
        checkpoint(ckpt, st, fp, (st.theta, st.best_theta), {"method": opt.dumps()})

    return drive(model, s, heldout, draw, state, advance, save, stop_after=stop_after,
                 progress=progress, desc=s.method, unit="it")
