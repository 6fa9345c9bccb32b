"""Multiple shooting: the logs cut into segments, the residuals, and their Jacobian.

Each log is cut into segments of ``segment`` seconds (``K`` rows); each segment is
integrated by the model (:mod:`auvjax.ident.model`, forces held) from its own initial
state, a free unknown (a shooting node), so a long or unstable log never has to be
integrated in one piece. The residuals, each divided by its column's standard deviation
``sigma[col]``, are

* data: ``(z_pred + b - z_meas) / sigma`` at every measured sample, each sample once
  (a join's row belongs to the later segment), with ``b`` the sensor biases (0 unless
  fitted) and the heading difference wrapped to ``(-pi, pi]``;
* continuity: ``W (z_end,s - z_node,s+1) / sigma`` between consecutive segments of one
  log, ``W = CONTINUITY_WEIGHT``, on the node states that are unknowns.

The unknowns are ``y = (theta, dn)``: the parameters' coordinates
(:mod:`auvjax.ident.unknowns`) and the nodes' offsets, ``node = node0 + free sigma dn``
(``node0`` interpolated from the log; ``free`` 0 for a pose no column measures).

:func:`jacobian` is the residuals' Jacobian by forward-mode autodiff of one segment
at a time (the parameters and that segment's own node: ``P + 6`` directions, whatever
the number of segments), placed in the block structure that the residuals have; a test
holds it equal to ``jax.jacfwd`` of :func:`residuals`.
"""

from __future__ import annotations

from functools import partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._vehicle import VehicleParams
from . import unknowns
from .logs import Log
from .model import current_rhs, propagate, vehicle_rhs

__all__ = ["CONTINUITY_WEIGHT", "Segments", "Data", "segments", "residuals", "jacobian",
           "predict", "unsegment"]

CONTINUITY_WEIGHT = 100.0
BIG = 1e6  # what a non-finite residual counts as: the solver rejects such a step


class Segments(NamedTuple):
    """The logs cut into ``S`` segments of ``K`` rows (arrays)."""

    t: Any       # (S, K+1) times [s]; padding repeats the last time
    tau: Any     # (S, K, 3)
    meas: Any    # (S, K+1, 6), 0 where missing
    mask: Any    # (S, K+1, 6) 1 where measured (each sample in one segment only)
    node0: Any   # (S, 6) start of each node
    free: Any    # (S, 6) 1 where the node state is an unknown
    cont: Any    # (S,) 1 if segment s continues into s + 1


class Data(NamedTuple):
    """Everything the residuals need besides the unknowns (a pytree of arrays)."""

    seg: Segments
    base: VehicleParams  # the start: the held parameters' values
    signs: Any           # (P,) sign of each Table 1 parameter (1 for the others)
    unit: Any            # (P,) the unit of each linear coordinate
    sigma: Any           # (6,) standard deviation of each state column


def segments(logs, segment: float):
    """``(Segments, rows)``: ``rows[s] = (log index, row indices, valid)``."""
    dt = float(np.median(np.concatenate([np.diff(lg.t) for lg in logs])))
    K = max(1, int(round(segment / dt)))
    rows, parts = [], {k: [] for k in Segments._fields}
    for li, lg in enumerate(logs):
        n = len(lg.t)
        meas_cols = np.isfinite(lg.state)
        seen = meas_cols.any(axis=0)
        starts = list(range(0, n - 1, K))
        for j, a in enumerate(starts):
            idx = np.minimum(np.arange(a, a + K + 1), n - 1)
            valid = np.arange(a, a + K + 1) <= n - 1
            rows.append((li, idx, valid))
            parts["t"].append(lg.t[idx])
            parts["tau"].append(lg.tau[idx[:-1]])
            m = meas_cols[idx] & valid[:, None]
            if j + 1 < len(starts):  # the join's row is the next segment's first
                m[-1] = False
            parts["mask"].append(m.astype(float))
            parts["meas"].append(np.where(m, lg.state[idx], 0.0))
            parts["node0"].append(_node_start(lg, a, seen))
            pose = seen[0] or seen[1]
            parts["free"].append(np.array([pose, pose, pose or seen[2], 1, 1, 1], float))
            parts["cont"].append(float(j + 1 < len(starts)))
    return Segments(*(np.asarray(parts[k]) for k in Segments._fields)), rows


def _node_start(lg: Log, a: int, seen) -> np.ndarray:
    z = np.zeros(6)
    for i in range(6):
        if seen[i]:
            ok = np.isfinite(lg.state[:, i])
            z[i] = np.interp(lg.t[a], lg.t[ok], lg.state[ok, i])
    return z


def _diff(a, b):
    d = a - b
    return d.at[..., 2].set(jnp.arctan2(jnp.sin(d[..., 2]), jnp.cos(d[..., 2])))


def _one_segment(theta, dn, seg: Segments, d: Data, names, n_sub):
    """One segment's ``(data residuals (K+1, 6), end state (6,), states, node)``."""
    vp, current, bias = unknowns.apply(theta, names, d.signs, d.unit, d.base)
    if current is None:
        f = lambda t, z, tau: vehicle_rhs(vp, z, tau)  # noqa: E731
    else:
        f = lambda t, z, tau: current_rhs(vp, current, t, z, tau)  # noqa: E731
    node = seg.node0 + seg.free * d.sigma * dn
    pred = propagate(f, node, seg.t, seg.tau, n_sub)
    data = seg.mask * _diff(pred + bias, seg.meas) / d.sigma
    return data, pred[-1], pred, node


def _segments_map(y, d: Data, names, n_sub):
    theta, dn = y
    return jax.vmap(lambda dn_s, seg_s: _one_segment(theta, dn_s, seg_s, d, names, n_sub))(
        dn, d.seg)


def _continuity(d: Data):
    """``W cont_s free_s+1 / sigma`` (S - 1, 6): the weight of each continuity residual."""
    seg = d.seg
    return CONTINUITY_WEIGHT * seg.cont[:-1, None] * seg.free[1:] / d.sigma


def _raw(data, end, nodes, d: Data):
    """The flat residuals before a non-finite one is replaced."""
    cont = (_continuity(d) * _diff(end[:-1], nodes[1:])).reshape(-1)
    return jnp.concatenate([data.reshape(-1), cont])


def residuals(y, d: Data, names, n_sub):
    """``(all residuals, data residuals)``, flat (see the module docstring)."""
    data, end, _, nodes = _segments_map(y, d, names, n_sub)
    r = _raw(data, end, nodes, d)
    return jnp.where(jnp.isfinite(r), r, BIG), data.reshape(-1)


def predict(y, d: Data, names, n_sub):
    """The segments' states at their rows, ``(S, K+1, 6)``."""
    return _segments_map(y, d, names, n_sub)[2]


@partial(jax.jit, static_argnames=("names", "n_sub"))
def jacobian(y, d: Data, names, n_sub):
    """``d residuals / d (theta, dn)`` as a dense matrix (columns in ``ravel_pytree``
    order of ``y``), built segment by segment (see the module docstring); 0 in the rows
    of non-finite residuals (which :func:`residuals` replaces by a constant)."""
    theta, dn = y
    S, P = dn.shape[0], theta.shape[0]

    def outputs(th, dn_s, seg_s):
        data, end, _, node = _one_segment(th, dn_s, seg_s, d, names, n_sub)
        return (data, end), (data, end, node)

    ((Dp, Dn), (Ep, En)), (data, end, nodes) = jax.vmap(
        jax.jacfwd(outputs, argnums=(0, 1), has_aux=True), in_axes=(None, 0, 0))(
        theta, dn, d.seg)
    eye = jnp.eye(S, dtype=Dn.dtype)
    data_rows = jnp.concatenate(
        [Dp.reshape(-1, P), jnp.einsum("skcj,st->skctj", Dn, eye).reshape(-1, 6 * S)], axis=1)
    w = _continuity(d)                                        # (S-1, 6)
    own = jnp.einsum("scj,st->sctj", w[..., None] * En[:-1], eye[:-1])
    # d node_s+1 / d dn_s+1 = free sigma: the next node's block is -W cont free
    nxt = jnp.einsum("sc,cj,st->sctj", -w * d.sigma * d.seg.free[1:],
                     jnp.eye(6, dtype=Dn.dtype), jnp.eye(S, k=1, dtype=Dn.dtype)[:-1])
    cont_rows = jnp.concatenate(
        [(w[..., None] * Ep[:-1]).reshape(-1, P), (own + nxt).reshape(-1, 6 * S)], axis=1)
    J = jnp.concatenate([data_rows, cont_rows], axis=0)
    finite = jnp.isfinite(_raw(data, end, nodes, d))
    return jnp.where(finite[:, None] & jnp.isfinite(J), J, 0.0)


def unsegment(pred, rows, logs):
    """Per log, the fitted segments' states at its rows, ``(N, 6)``."""
    out = [np.full((len(lg.t), 6), np.nan) for lg in logs]
    pred = np.asarray(pred)
    for s, (li, idx, valid) in enumerate(rows):
        out[li][idx[valid]] = pred[s][valid]
    return tuple(out)
