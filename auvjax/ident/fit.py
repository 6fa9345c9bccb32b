"""Fit a vehicle to logs: Levenberg-Marquardt on the multiple-shooting residuals.

The residuals and their Jacobian are :mod:`auvjax.ident.shooting`'s; the parameters
(Table 1, a constant current, sensor biases) and their coordinates are
:mod:`auvjax.ident.unknowns`'; default :data:`DEFAULT_FREE`, the added masses and the
linear and quadratic damping, with ``m`` and ``I_z`` known. The least-squares solver is
Levenberg-Marquardt (:mod:`auvjax.ident.lm`, which says why not optimistix's)
with the Jacobian from JAX. Before the fit, the
parameters the logs cannot determine are found (:mod:`auvjax.ident.report`), named, and
held at their start values; after it, the Gauss-Newton covariance gives the standard
errors. A fit that does not converge, or whose residuals are not finite, is flagged
(``FitResult.converged``), never returned as silent NaN.
"""

from __future__ import annotations

import math
from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.flatten_util import ravel_pytree

from .._errors import ConfigError
from .._vehicle import VehicleParams
from . import lm, report, shooting, unknowns
from .logs import STATE_COLUMNS
from .unknowns import parse_free

__all__ = ["DEFAULT_FREE", "DEFAULT_SIGMA", "DEFAULT_SEGMENT", "FitResult", "fit",
           "parse_free"]

DEFAULT_FREE = ("X_udot", "Y_vdot", "N_rdot", "X_u", "Y_v", "N_r", "X_uu", "Y_vv", "N_rr")
#: Default standard deviations of the columns: x, y [m], psi [rad], u, v [m/s], r [rad/s].
DEFAULT_SIGMA = {"x": 0.2, "y": 0.2, "psi": math.radians(0.5), "u": 0.02, "v": 0.02,
                 "r": 0.005}
#: Default shooting segment [s]: short enough that each segment is nearly linear in the
#: parameters (docs/identification.md has the measured steps against the length).
DEFAULT_SEGMENT = 5.0
_CHUNK = 25
#: Residual variance (in units of the stated noise) above which the fit warns.
NOISE_RATIO_MAX = 4.0


class FitResult(NamedTuple):
    """The outcome of :func:`fit`.

    Attributes:
        vehicle: the fitted :class:`auvjax.VehicleParams` (held parameters at their
            start values). names: the fitted parameters. estimates, se: their values
            and standard errors (units of each parameter). correlation: their
            correlation matrix. condition: the condition number of the reduced
            parameter Jacobian. held: ``{name: reason}`` for parameters held.
        warnings: one line each. cost: ``0.5 |r|^2`` at the end. steps: solver steps.
        converged: the solver met its tolerance and every residual is finite.
        predictions: per log, the fitted segments' states at the rows, ``(N, 6)``.
        residual_variance: ``|r_data|^2 / (m - n)``.
        analysis: the final :class:`auvjax.ident.report.Analysis`.
        current: the fitted current ``(V_x, V_y)`` [m/s], or ``None`` if not fitted.
        bias: ``{column: bias}`` of the fitted sensor biases (units of the column).
    """

    vehicle: VehicleParams
    names: tuple
    estimates: np.ndarray
    se: np.ndarray
    correlation: np.ndarray
    condition: float
    held: dict
    warnings: tuple
    cost: float
    steps: int
    converged: bool
    predictions: tuple
    residual_variance: float
    analysis: Any
    current: Any = None
    bias: dict = {}


_STATIC = ("names", "n_sub")


@partial(jax.jit, static_argnames=_STATIC)
def _final(y, d, names, n_sub):
    """``(residuals, data residuals, predicted states)`` at ``y``."""
    r, data = shooting.residuals(y, d, names, n_sub)
    return r, data, shooting.predict(y, d, names, n_sub)


def _problem(y, d, names, n_sub):
    """``(x0, residuals(x), jacobian(x), unravel)`` of the flat unknowns."""
    x0, unravel = ravel_pytree(y)

    def fun(x):
        return shooting.residuals(unravel(x), d, names, n_sub)[0]

    def jac(x):
        return shooting.jacobian(unravel(x), d, names, n_sub)

    return x0, fun, jac, unravel


def _init(y, d, names, n_sub):
    """The solver's start, from the compiled programs the fit needs anyway (the final
    residuals and the analysis' Jacobian): no program of its own to compile."""
    x0, unravel = ravel_pytree(y)
    return lm.init(lambda x: _final(unravel(x), d, names, n_sub)[0],
                   lambda x: shooting.jacobian(unravel(x), d, names, n_sub), x0)


@partial(jax.jit, static_argnames=_STATIC + ("tol",))
def _chunk(state, y, d, names, n_sub, tol):
    """``_CHUNK`` more Levenberg-Marquardt steps (:mod:`auvjax.ident.lm`)."""
    _, fun, jac, _ = _problem(y, d, names, n_sub)
    return lm.run(fun, jac, state, _CHUNK, tol)


def _check_sigma(sigma: dict) -> np.ndarray:
    for c, s in sigma.items():
        if c not in STATE_COLUMNS:
            raise ConfigError(f"--sigma: {c!r} is not a state column ({', '.join(STATE_COLUMNS)})")
        if not (math.isfinite(s) and s > 0):
            raise ConfigError(f"--sigma {c}: must be > 0, got {s!r}")
    full = {**DEFAULT_SIGMA, **sigma}
    return np.array([full[c] for c in STATE_COLUMNS])


def _solve(y0, d, names, n_sub, max_steps, tol, progress):
    """Levenberg-Marquardt in chunks of ``_CHUNK`` steps (for the progress report):
    ``(y, converged, steps)``."""
    state = _init(y0, d, names, n_sub)
    while int(state.steps) < max_steps and int(state.status) == 0:
        state = _chunk(state, y0, d, names, n_sub, tol)
        if progress is not None:
            progress(int(state.steps), float(state.F))
    return ravel_pytree(y0)[1](state.x), int(state.status) == 1, int(state.steps)


def _check_options(logs, segment):
    if not logs:
        raise ConfigError("--log: give at least one log")
    if not (math.isfinite(segment) and segment > 0):
        raise ConfigError(f"--segment must be > 0 [s], got {segment!r}")


def fit(logs, free=DEFAULT_FREE, start: VehicleParams = VehicleParams(), *, sigma=None,
        segment: float = DEFAULT_SEGMENT, n_sub: int = 10, max_steps: int = 200,
        tol: float = 1e-8, progress=None) -> FitResult:
    """Fit the parameters ``free`` (names of :mod:`auvjax.ident.unknowns`: Table 1 leaf
    paths, ``current``, ``bias.<column>``) to the :class:`auvjax.ident.Log` s ``logs``
    from ``start`` (the current and biases start at 0).

    ``sigma``: ``{column: standard deviation}`` of the state columns (defaults
    :data:`DEFAULT_SIGMA`), the residuals' weights; ``segment``: the shooting segment
    [s]; ``n_sub``: RK4 steps per log row; ``progress(steps, cost)``: called after
    every few solver steps.
    """
    names = parse_free(free)
    logs = list(logs)
    _check_options(logs, segment)
    unknowns.check_start(start, names)
    sig = _check_sigma(sigma or {})
    seg, rows = shooting.segments(logs, segment)
    seg = jax.tree.map(jnp.asarray, seg)
    base = jax.tree.map(lambda v: jnp.asarray(v, jnp.float64), start)
    free_nodes = np.asarray(seg.free).reshape(-1) > 0
    first = np.concatenate([[True], np.asarray(seg.cont)[:-1] == 0])
    node_unknowns = int(np.asarray(seg.free)[first].sum())  # once continuity holds

    def setup(names):
        theta0, signs = unknowns.start_theta(start, names)
        d = shooting.Data(seg, base, signs, jnp.asarray(unknowns.scales(names, sig)),
                          jnp.asarray(sig))
        return d, (theta0, jnp.zeros_like(seg.node0))

    def analysis_at(y, d, names):
        J = np.asarray(shooting.jacobian(y, d, names, n_sub))
        keep = np.concatenate([np.ones(len(names), bool), free_nodes])
        return report.analyse(J[:, keep], names, unit=unknowns.unit_text(names, sig))

    d, y0 = setup(names)
    held = report.to_hold(analysis_at(y0, d, names))
    names_fit = tuple(n for n in names if n not in held)
    if not names_fit:
        raise ConfigError("--free: none of " + ", ".join(names) + " can be identified from "
                          "these logs: " + "; ".join(held.values()))
    d, y0 = setup(names_fit)
    y, ok, steps = _solve(y0, d, names_fit, n_sub, max_steps, tol, progress)
    return _result(y, ok, steps, d, names_fit, n_sub, held, analysis_at(y, d, names_fit),
                   seg, rows, logs, node_unknowns)


def _result(y, ok, steps, d, names, n_sub, held, an, seg, rows, logs,
            node_unknowns) -> FitResult:
    r, data, pred = _final(y, d, names, n_sub)
    finite = bool(jnp.all(jnp.isfinite(data))) and bool(jnp.all(jnp.abs(r) < shooting.BIG))
    vp, current, bias = unknowns.apply(y[0], names, d.signs, d.unit, d.base)
    est = np.array([float(v) for v in unknowns.values(names, vp, current, bias)])
    measured = np.asarray(data)[np.asarray(seg.mask).reshape(-1) > 0]
    st = report.statistics(an, unknowns.se_factors(names, est, np.asarray(d.unit)), measured,
                           len(names) + node_unknowns)
    warn = list(held.values())
    warn += [report.explain_group(g) for g in an.inseparable]
    warn += [f"{n}: standard error at the stated noise above "
             + an.unit.get(n, f"{report.REL_SE_MAX:.0%} of its value") for n in an.weak]
    if st["residual_variance"] > NOISE_RATIO_MAX:
        warn.append(f"the residuals are {math.sqrt(st['residual_variance']):.3g} times the stated "
                    "noise (--sigma): the sigmas are too small, the model misses something "
                    "(a current, a bias, a force), or the fit is in a local minimum")
    if not (ok and finite):
        warn.append(f"the fit did not converge in {steps} steps"
                    + ("" if finite else " (the model diverged on some segment)")
                    + ": the estimates are not a least-squares solution")
    fitted_bias = {n[len("bias."):]: float(e) for n, e in zip(names, est)
                   if n in unknowns.BIASES}
    return FitResult(
        vehicle=jax.tree.map(float, vp), names=names, estimates=est, se=st["se"],
        correlation=st["correlation"], condition=an.condition, held=held,
        warnings=tuple(warn), cost=float(0.5 * jnp.sum(r ** 2)), steps=steps,
        converged=bool(ok and finite), predictions=shooting.unsegment(pred, rows, logs),
        residual_variance=st["residual_variance"], analysis=an,
        current=None if current is None else tuple(float(c) for c in current),
        bias=fitted_bias)
