"""The paper's closed loop as a CPU user would write it instead of JAX: Numba.

``@njit(parallel=True, fastmath=False)``: ``prange`` over the batch (one trajectory per
iteration, all cores), and inside it the whole run of one trajectory -- RK4 at ``dt``
on the scalar closed loop :func:`baseline_model.closed_loop` (plain float math,
compiled by ``numba.njit``). No metrics and no divergence checks are computed (auvjax
computes both), which favours this baseline. Float64, and float32: the same source
recompiled with its float literals typed ``np.float32`` (:func:`_as_float32`; Numba
would otherwise promote to float64 at the first literal).

Requires the ``bench`` extra (``pip install '.[bench]'``: numba, scipy).

    python benchmarks/numba_baseline.py [--B 4096] [--horizon 150]

checks the loop against auvjax's trajectory (``baseline_check.check_trajectory``) and
then times it.
"""

from __future__ import annotations

import argparse
import inspect
import math
import os
import re
import sys

import numba
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import baseline_model as bm  # noqa: E402

_LITERAL = re.compile(r"(?<![\w.\[])(\d+\.\d*(?:e-?\d+)?|\d+e-?\d+)(?![\w\]])")


def _as_float32(fn, namespace):
    """``fn`` recompiled from its source with every float literal (and pi) wrapped in
    ``np.float32``, so that Numba keeps float32 arguments in float32 throughout."""
    src = _LITERAL.sub(r"_f(\1)", inspect.getsource(fn)).replace("math.pi", "_f(math.pi)")
    ns = dict(namespace, _f=np.float32, math=math, np=np, numba=numba)
    exec(compile(src, f"<float32 {fn.__name__}>", "exec"), ns)
    return ns[fn.__name__]


def _run_py(q0, p, dt, n_steps, save_every, saved):
    """RK4 of every row of ``q0`` (B, 8) for ``n_steps``; the state every
    ``save_every`` steps into ``saved`` (B, n_steps // save_every + 1, 8)."""
    B = q0.shape[0]
    out = np.empty_like(q0)
    h2 = 0.5 * dt
    for i in numba.prange(B):
        x, y, psi, u, v, r, s, eta = (q0[i, 0], q0[i, 1], q0[i, 2], q0[i, 3], q0[i, 4],
                                      q0[i, 5], q0[i, 6], q0[i, 7])
        for j in range(8):
            saved[i, 0, j] = q0[i, j]
        for k in range(n_steps):
            a1, a2, a3, a4, a5, a6, a7, a8 = _rhs(x, y, psi, u, v, r, s, eta, p)[0]
            b1, b2, b3, b4, b5, b6, b7, b8 = _rhs(
                x + h2 * a1, y + h2 * a2, psi + h2 * a3, u + h2 * a4, v + h2 * a5,
                r + h2 * a6, s + h2 * a7, eta + h2 * a8, p)[0]
            c1, c2, c3, c4, c5, c6, c7, c8 = _rhs(
                x + h2 * b1, y + h2 * b2, psi + h2 * b3, u + h2 * b4, v + h2 * b5,
                r + h2 * b6, s + h2 * b7, eta + h2 * b8, p)[0]
            d1, d2, d3, d4, d5, d6, d7, d8 = _rhs(
                x + dt * c1, y + dt * c2, psi + dt * c3, u + dt * c4, v + dt * c5,
                r + dt * c6, s + dt * c7, eta + dt * c8, p)[0]
            x += dt * (a1 / 6.0 + b1 / 3.0 + c1 / 3.0 + d1 / 6.0)
            y += dt * (a2 / 6.0 + b2 / 3.0 + c2 / 3.0 + d2 / 6.0)
            psi += dt * (a3 / 6.0 + b3 / 3.0 + c3 / 3.0 + d3 / 6.0)
            u += dt * (a4 / 6.0 + b4 / 3.0 + c4 / 3.0 + d4 / 6.0)
            v += dt * (a5 / 6.0 + b5 / 3.0 + c5 / 3.0 + d5 / 6.0)
            r += dt * (a6 / 6.0 + b6 / 3.0 + c6 / 3.0 + d6 / 6.0)
            s += dt * (a7 / 6.0 + b7 / 3.0 + c7 / 3.0 + d7 / 6.0)
            eta += dt * (a8 / 6.0 + b8 / 3.0 + c8 / 3.0 + d8 / 6.0)
            if (k + 1) % save_every == 0:
                kk = (k + 1) // save_every
                saved[i, kk, 0] = x
                saved[i, kk, 1] = y
                saved[i, kk, 2] = psi
                saved[i, kk, 3] = u
                saved[i, kk, 4] = v
                saved[i, kk, 5] = r
                saved[i, kk, 6] = s
                saved[i, kk, 7] = eta
        out[i, 0], out[i, 1], out[i, 2], out[i, 3] = x, y, psi, u
        out[i, 4], out[i, 5], out[i, 6], out[i, 7] = v, r, s, eta
    return out




_rhs = numba.njit(fastmath=False, cache=True)(bm.closed_loop)
_RUN = {np.dtype(np.float64): numba.njit(parallel=True, fastmath=False, cache=True)(_run_py)}
_rhs32 = numba.njit(fastmath=False)(_as_float32(bm.closed_loop, {}))
_RUN[np.dtype(np.float32)] = numba.njit(parallel=True, fastmath=False)(
    _as_float32(_run_py, {"_rhs": _rhs32}))


def simulate_batch(q0, p, dt, n_steps, save_every=None, dtype=np.float64):
    """RK4 of a batch ``q0`` (B, 8) [State order] in ``dtype`` (float64 or float32);
    returns ``(final (B, 8), saved)`` with ``saved`` of shape
    (B, n_steps // save_every + 1, 8) (only the start and the end when ``save_every``
    is None)."""
    dtype = np.dtype(dtype)
    q0 = np.ascontiguousarray(q0, dtype=dtype)
    se = n_steps if save_every is None else int(save_every)
    saved = np.empty((q0.shape[0], n_steps // se + 1, 8), dtype=dtype)
    final = _RUN[dtype](q0, np.asarray(p, dtype=dtype), dtype.type(dt), int(n_steps), se, saved)
    return final, saved


def threads() -> int:
    """Numba's thread count (the prange workers)."""
    return numba.get_num_threads()


def main():
    import baseline_check as bc

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--B", type=int, default=4096)
    ap.add_argument("--horizon", type=float, default=150.0)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    print(bc.check_baseline("numba", lambda q0, p, dt, n, se: simulate_batch(q0, p, dt, n, se)[1]))
    print(bc.time_batch("numba", lambda q0, p, dt, n: simulate_batch(q0, p, dt, n),
                        a.B, a.horizon, a.repeats))


if __name__ == "__main__":
    main()
