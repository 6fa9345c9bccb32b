"""What the data can tell: standard errors, correlations, and the parameters it cannot.

From the weighted Jacobian ``J = dr/d(unknowns)`` of the fit's residuals (each residual
divided by its column's stated standard deviation, so ``J^T J`` is the Fisher
information at the stated noise) with the parameters in log coordinates
(``theta = log|p|``, so a column is a relative sensitivity):

* the shooting-node columns ``J_n`` are projected out, ``J_p' = (I - U U^T) J_p`` with
  ``U`` the range of ``J_n``: the information about the parameters once the unknown
  states at the nodes are fitted too (the Schur complement ``J_p'^T J_p'``);
* the Gauss-Newton covariance is ``C = s^2 (J_p'^T J_p')^+`` with the residual variance
  ``s^2 = |r|^2 / (m - n)`` (``m`` residuals of the data, ``n`` free unknowns); the
  standard error of ``p`` is ``|p| sqrt(C_ii)`` (delta method), the correlation
  ``C_ij / sqrt(C_ii C_jj)``; the condition number is ``sigma_max / sigma_min`` of
  ``J_p'``;
* a singular value of ``J_p'`` below ``NULL_TOL * sigma_max`` is a direction the data
  cannot see at all: the parameters with weight in its singular vector are named as
  not separable (in (2) only ``m - X_udot``, ``m - Y_vdot`` and ``I_z - N_rdot`` act, so
  a mass and its added mass always form one);
* a parameter whose column of ``J`` vanishes acts on no measured sample (a surge-only
  trial and the sway and yaw parameters); it is named as not identifiable;
* a parameter whose column of ``J`` does not vanish but whose projected column does is
  confounded with the unknown states at the nodes (a constant bias of ``x`` is a shift
  of the start); it is named as such;
* a parameter whose standard error at the stated noise, ``sqrt((J_p'^T J_p')^+_ii)``,
  exceeds ``REL_SE_MAX`` of its value (for the current and the biases, fitted in
  linear coordinates, of the coordinate's unit: :mod:`auvjax.ident.unknowns`) is named
  as not identifiable from these logs (a log without the sway columns, say, hardly
  sees the sway parameters).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import MASSES

__all__ = ["Analysis", "analyse", "explain_group", "to_hold", "statistics", "NULL_TOL",
           "REL_SE_MAX"]

#: Relative singular value below which a direction of the parameters is unseen.
NULL_TOL = 1e-7
#: Relative standard error at the stated noise above which a parameter is unidentifiable.
REL_SE_MAX = 1.0

_PAIRS = {frozenset((a, b)): k for k, a, b in MASSES}


class Analysis(NamedTuple):
    """The identifiability of the free parameters at one point (see the module docstring).

    Attributes:
        names: the free parameters. rel_se_design: their relative standard errors at
        the stated noise. singular: singular values of ``J_p'``. condition: their
        ratio. inseparable: groups (tuples of names) of parameters that are not
        separable. weak: names whose design standard error exceeds ``REL_SE_MAX``.
        cov_log: ``(J_p'^T J_p')^+`` (log coordinates, unit residual variance).
        unseen: names (also in ``weak``) that act on no measured sample at all.
        confounded: names (also in ``weak``) confounded with the node states.
        unit: ``{name: words}`` for the unit of the linear coordinates.
    """

    names: tuple
    rel_se_design: np.ndarray
    singular: np.ndarray
    condition: float
    inseparable: tuple
    weak: tuple
    cov_log: np.ndarray
    unseen: tuple = ()
    confounded: tuple = ()
    unit: dict = {}


@jax.jit
def _qr_project(Jp, Jn):
    Q, R = jnp.linalg.qr(Jn)
    return Jp - Q @ (Q.T @ Jp), jnp.abs(jnp.diag(R))


def _project_out(Jp, Jn):
    """``(I - U U^T) Jp`` with ``U`` an orthonormal basis of the range of ``Jn``: by QR
    (in XLA) when ``Jn`` has full column rank, the usual case, else by SVD."""
    if Jn.shape[1] == 0:
        return Jp
    proj, d = (np.asarray(a) for a in _qr_project(Jp, Jn))
    if d.size and d.min() > 1e-10 * d.max():
        return proj
    U, s, _ = np.linalg.svd(Jn, full_matrices=False)
    U = U[:, s > s[0] * 1e-12] if s.size and s[0] > 0 else U[:, :0]
    return Jp - U @ (U.T @ Jp)


def analyse(J, names, unit=None) -> Analysis:
    """:class:`Analysis` of the weighted Jacobian ``J`` whose first ``len(names)``
    columns are the parameters (log or linear coordinates) and the rest the free node
    states; ``unit``: ``{name: words}`` of the linear coordinates (for messages)."""
    J = np.asarray(J, dtype=float)
    P = len(names)
    Jp = _project_out(J[:, :P], J[:, P:])
    raw = np.linalg.norm(J[:, :P], axis=0)
    norms = np.linalg.norm(Jp, axis=0)
    acts = raw > NULL_TOL * max(raw.max(initial=0.0), 1e-300)
    apart = norms > NULL_TOL * np.maximum(raw, 1e-300)
    seen = acts & apart & (norms > NULL_TOL * max(norms.max(initial=0.0), 1e-300))
    unseen = tuple(n for n, k in zip(names, acts) if not k)
    confounded = tuple(n for n, a, k in zip(names, acts, apart) if a and not k)
    Jq, q_names = Jp[:, seen], [n for n, k in zip(names, seen) if k]
    _, s, Vt = np.linalg.svd(Jq, full_matrices=False)
    smax = s[0] if s.size and s[0] > 0 else 1.0
    null = s < NULL_TOL * smax
    groups = []
    for v in Vt[null]:
        w = np.abs(v) / np.max(np.abs(v))
        groups.append(tuple(n for n, wi in zip(q_names, w) if wi > 0.1))
    inv = np.where(null, 0.0, 1.0 / np.where(null, 1.0, s) ** 2)
    cov = np.zeros((P, P))
    cov[np.ix_(seen, seen)] = (Vt.T * inv) @ Vt
    rel = np.where(seen, np.sqrt(np.clip(np.diag(cov), 0.0, None)), np.inf)
    in_null = {n for g in groups for n in g}
    not_seen = set(unseen) | set(confounded)
    weak = unseen + confounded + tuple(
        n for n, r, k in zip(names, rel, seen)
        if k and n not in in_null and n not in not_seen and r > REL_SE_MAX)
    cond = float(smax / s[-1]) if s.size and s[-1] > 0 else float("inf")
    return Analysis(tuple(names), rel, s, cond, tuple(groups), weak, cov, unseen, confounded,
                    dict(unit or {}))


def explain_group(group) -> str:
    """Words for an inseparable group: the combinations of (3) that act, when the group
    is made of masses and added masses."""
    combos = [(k, a, b) for k, a, b in MASSES if a in group or b in group]
    terms = {x for _, a, b in combos for x in (a, b)}
    if combos and set(group) <= terms:
        acts = " and ".join(f"{k} = {a} - {b}" for k, a, b in combos
                            if a in group and b in group or (a in group) != (b in group))
        return f"{', '.join(group)} are not separable: only {acts} act in (2)"
    return f"{', '.join(group)} are not separable from these logs (one combination acts)"


def to_hold(analysis: Analysis) -> dict:
    """``{name: reason}`` of the parameters to hold at their start values so that the
    rest is identifiable: in each inseparable group, the rigid-body term (``m``,
    ``I_z``) if it is free, else the group's last member; every weak parameter."""
    held = {}
    for g in analysis.inseparable:
        rigid = [n for n in g if n in ("m", "I_z")]
        pick = rigid[0] if rigid else g[-1]
        held.setdefault(pick, explain_group(g) + f"; {pick} held at its start value")
    for n in analysis.unseen:
        held.setdefault(n, f"{n} is not identifiable from these logs (it acts on no measured "
                           "sample); held at its start value")
    for n in analysis.confounded:
        held.setdefault(n, f"{n} is not separable from the logs' unknown initial states (a "
                           "constant offset of a position is a shift of the start); held at "
                           "its start value")
    for n in analysis.weak:
        limit = analysis.unit.get(n, f"{REL_SE_MAX:.0%} of its value")
        held.setdefault(n, f"{n} is not identifiable from these logs (standard error at the "
                           f"stated noise above {limit}); held at its start value")
    return held


def statistics(analysis: Analysis, factors, r_data, n_free: int) -> dict:
    """Estimates' standard errors and correlations with the residual variance
    ``s^2 = |r_data|^2 / (m - n_free)``; ``factors``: per parameter, what a standard
    error in the fit's coordinates is multiplied by (:func:`auvjax.ident.unknowns.se_factors`)."""
    r = np.asarray(r_data)
    dof = max(r.size - n_free, 1)
    s2 = float(r @ r) / dof
    cov = s2 * analysis.cov_log
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    corr = np.where(np.outer(sd, sd) > 0, corr, 0.0)
    np.fill_diagonal(corr, 1.0)
    return {"residual_variance": s2, "dof": dof,
            "se": np.asarray(factors) * sd, "correlation": corr}
