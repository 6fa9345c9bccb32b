"""Fit a vehicle to logs: Levenberg-Marquardt on the multiple-shooting residuals.

The residuals and their Jacobian are :mod:`auvjax.ident.shooting`'s; the parameters
(Table 1, a constant current, sensor biases) and their coordinates are
:mod:`auvjax.ident.unknowns`'; default :data:`DEFAULT_FREE`, the added masses and the
linear and quadratic damping, with ``m`` and ``I_z`` known. The least-squares solver is
optimistix's Levenberg-Marquardt with the Jacobian from JAX. Before the fit, the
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
import optimistix as optx
from jax.flatten_util import ravel_pytree

from .._errors import ConfigError
from .._vehicle import VehicleParams
from . import report, shooting, unknowns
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
def _cost(y, d, names, n_sub):
    return 0.5 * jnp.sum(shooting.residuals(y, d, names, n_sub)[0] ** 2)


def _flat_residuals(names, n_sub, unravel):
    """The residuals of the flat unknowns, ``r(flat, d)``, whose derivative is the
    materialised Jacobian :func:`auvjax.ident.shooting.jacobian` (``jax.custom_jvp``):
    the solver's linearisation and its transpose are then products with one matrix,
    which compiles far faster than the transpose of the linearised simulation."""

    @jax.custom_jvp
    def r(flat, d):
        return shooting.residuals(unravel(flat), d, names, n_sub)[0]

    @r.defjvp
    def _jvp(primals, tangents):
        flat, d = primals
        J = shooting.jacobian(unravel(flat), d, names, n_sub)
        return r(flat, d), J @ tangents[0]

    return r


@partial(jax.jit, static_argnames=_STATIC + ("tol",))
def _chunk(y, d, names, n_sub, tol):
    """``_CHUNK`` steps of optimistix's Levenberg-Marquardt from ``y``."""
    flat, unravel = ravel_pytree(y)
    fn = _flat_residuals(names, n_sub, unravel)
    solver = optx.LevenbergMarquardt(rtol=tol, atol=tol)
    sol = optx.least_squares(fn, solver, flat, args=d, max_steps=_CHUNK, throw=False)
    y = unravel(sol.value)
    return (y, sol.result == optx.RESULTS.successful, sol.stats["num_steps"],
            _cost(y, d, names, n_sub))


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
    ``(y, converged, steps)``. Converged: optimistix's termination, or a chunk that no
    longer lowers the cost (relative change below ``tol``: a restarted solver at its
    minimum has only rejected steps left)."""
    y, steps, done = y0, 0, False
    cost = float(_cost(y0, d, names, n_sub))
    while steps < max_steps and not done:
        y, ok, k, c = _chunk(y, d, names, n_sub, tol)
        c = float(c)
        done = bool(ok) or (math.isfinite(c) and cost - c <= tol * max(cost, 1e-300))
        steps, cost = steps + int(k), c
        if progress is not None:
            progress(steps, cost)
    return y, done, steps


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
                   seg, rows, logs, node_unknowns, start)


def _result(y, ok, steps, d, names, n_sub, held, an, seg, rows, logs, node_unknowns,
            start) -> FitResult:
    r, data = shooting.residuals(y, d, names, n_sub)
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
    if not (ok and finite):
        warn.append(f"the fit did not converge in {steps} steps"
                    + ("" if finite else " (the model diverged on some segment)")
                    + ": the estimates are not a least-squares solution")
    pred = shooting.predict(y, d, names, n_sub)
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
