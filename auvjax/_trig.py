"""Polynomial ``sincos`` and ``atan2`` written in :mod:`jax.numpy` (Cephes).

XLA's CPU backend evaluates ``sin``, ``cos`` and ``atan2`` one call each, with a
generic argument reduction; the closed loop is bound by them (the step runs some
hundred of them per trajectory). These versions share one argument reduction between
sine and cosine and vectorise as plain multiply-adds:

- :func:`poly_sincos`: Cody-Waite reduction ``x = n pi/2 + r`` with ``pi/2`` split in
  three parts (the first ones short, so that ``n * part`` is exact for
  ``|n| < 2^29`` in float64, ``2^15`` in float32), then the Cephes minimax polynomials
  of ``sin`` and ``cos`` on ``[-pi/4, pi/4]`` and a select by the quadrant ``n mod 4``.
  Float64: max abs error ~2e-16 for ``|x|`` up to ~1e8 (tested to 1e4); float32: ~1e-7.
- :func:`poly_atan2`: the Cephes ``atan`` (range reduction at ``tan(3 pi/8)`` and
  ``tan(pi/8)`` with the ``pi/4`` tail correction, rational minimax 4/5 in float64,
  polynomial in float32) of ``min(|x|, |y|) / max(|x|, |y|)`` and the octant fix-up.
  ``atan2(0, 0) = 0``, signs of zeros as NumPy for ``x >= 0``.

Each ends in one exact division by the sign of its result (``_signed``), which XLA's
CPU fusion pass counts as expensive: otherwise it copies the whole polynomial into
every fusion that reads its value, and the closed loop, whose program asks for 4
distinct sine/cosine arguments per evaluation, ran 17 argument reductions (9 with the
division; docs/performance.md, "The cost of one step").

:func:`poly_sincos_kernel` is the polynomial pair alone, for arguments known to lie in
``[-pi/4, pi/4]`` (the transition factor (29) is written in half its angle for this).

These are the primal values only; :mod:`auvjax._numerics` gives them their
derivatives and chooses them per backend and dtype.

References: S. L. Moshier, Cephes Math Library (sin.c, sinf.c, atan.c, atanf.c);
W. J. Cody and W. Waite, Software Manual for the Elementary Functions (1980).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

__all__ = ["poly_sincos", "poly_sincos_kernel", "poly_atan2"]

# pi/2 = P1 + P2 + P3 (Cephes DP1..DP3 of pi/4, times 2: exact in binary)
_PIO2_64 = (1.57079625129699707031e0, 7.54978941586159635335e-8, 5.39030285815811905290e-15)
_PIO2_32 = (1.5703125, 4.837512969970703125e-4, 7.54978995489188216e-8)
_SIN_64 = (1.58962301576546568060e-10, -2.50507477628578072866e-8, 2.75573136213857245213e-6,
           -1.98412698295895385996e-4, 8.33333333332211858878e-3, -1.66666666666666307295e-1)
_COS_64 = (-1.13585365213876817300e-11, 2.08757008419747316778e-9, -2.75573141792967388112e-7,
           2.48015872888517045348e-5, -1.38888888888730564116e-3, 4.16666666666665929218e-2)
_SIN_32 = (-1.9515295891e-4, 8.3321608736e-3, -1.6666654611e-1)
_COS_32 = (2.443315711809948e-5, -1.388731625493765e-3, 4.166664568298827e-2)
_ATAN_P = (-8.750608600031904122785e-1, -1.615753718733365076637e1,
           -7.500855792314704667340e1, -1.228866684490136173410e2,
           -6.485021904942025371773e1)
_ATAN_Q = (1.0, 2.485846490142306297962e1, 1.650270098316988542046e2,
           4.328810604912902668951e2, 4.853903996359136964868e2,
           1.945506571482613964425e2)
_ATAN_32 = (8.05374449538e-2, -1.38776856032e-1, 1.99777106478e-1, -3.33329491539e-1)
_T3P8 = 2.41421356237309504880  # tan(3 pi/8)
_TP8 = 0.41421356237309504880  # tan(pi/8) (Cephes uses 0.66 in float64: see below)
_MOREBITS = 6.123233995736765886130e-17  # pi/2 - fl(pi/2)


def _horner(coeffs, z):
    acc = jnp.asarray(coeffs[0], z.dtype)
    for c in coeffs[1:]:
        acc = acc * z + c
    return acc


def _signed(v, sign):
    """``v`` times ``sign = +-1``, written as the (exact) division ``v / sign``.

    XLA's CPU fusion pass copies a chain of cheap elementwise ops (its ``IsExpensive``
    is false for multiply-adds, selects and even real ``sin``/``cos``) into every
    fusion that consumes it, but never a floating-point division (module docstring).
    A division by a constant would be simplified away; ``sign`` is computed."""
    return v / sign


def _is64(x) -> bool:
    return x.dtype == np.float64


def poly_sincos_kernel(r):
    """``(sin r, cos r)`` for ``|r| <= pi/4`` [rad]: the Cephes polynomials alone, with
    no argument reduction (outside that range the result is not sin/cos)."""
    r = jnp.asarray(r)
    is64 = _is64(r)
    z = r * r
    s = r + r * z * _horner(_SIN_64 if is64 else _SIN_32, z)
    c = 1.0 - 0.5 * z + z * z * _horner(_COS_64 if is64 else _COS_32, z)
    return s, c


def poly_sincos(x):
    """``(sin x, cos x)`` of a real array ``x`` [rad] (see the module docstring)."""
    x = jnp.asarray(x)
    p1, p2, p3 = _PIO2_64 if _is64(x) else _PIO2_32
    n = jnp.round(x * (2.0 / np.pi))
    r = ((x - n * p1) - n * p2) - n * p3
    s, c = poly_sincos_kernel(r)
    q = n.astype(jnp.int32) & 3
    swap = (q & 1) == 1
    one = jnp.ones_like(r)
    sin_x = _signed(jnp.where(swap, c, s), jnp.where(q >= 2, -one, one))
    cos_x = _signed(jnp.where(swap, s, c), jnp.where((q == 1) | (q == 2), -one, one))
    return sin_x, cos_x


def _atan_unit(t):
    """``atan t`` for ``0 <= t <= 1`` (Cephes atan.c / atanf.c after its first
    reduction, ``t <= tan(pi/4)``)."""
    if _is64(t):
        big = t > 0.66  # Cephes' threshold: atan t = pi/4 + atan((t - 1)/(t + 1))
        w = jnp.where(big, (t - 1.0) / (t + 1.0), t)
        z = w * w
        w = w + w * (z * _horner(_ATAN_P, z) / _horner(_ATAN_Q, z))
        return jnp.where(big, w + (0.25 * np.pi + 0.5 * _MOREBITS), w)
    big = t > _TP8
    w = jnp.where(big, (t - 1.0) / (t + 1.0), t)
    z = w * w
    w = w + w * z * _horner(_ATAN_32, z)
    return jnp.where(big, w + np.float32(0.25 * np.pi), w)


def poly_atan2(y, x):
    """``atan2(y, x)`` in ``[-pi, pi]`` of real arrays of one dtype (module docstring)."""
    y, x = jnp.asarray(y), jnp.asarray(x)
    ax, ay = jnp.abs(x), jnp.abs(y)
    hi, lo = jnp.maximum(ax, ay), jnp.minimum(ax, ay)
    t = lo / jnp.where(hi > 0, hi, jnp.ones_like(hi))  # in [0, 1]; 0 at (0, 0)
    a = _atan_unit(t)
    pi = np.pi
    tail = _MOREBITS if _is64(a) else 0.0  # pi/2 - fl(pi/2)
    a = jnp.where(ay > ax, (0.5 * pi - a) + tail, a)
    a = jnp.where(x < 0, (pi - a) + 2.0 * tail, a)
    one = jnp.ones_like(a)
    return _signed(a, jnp.where(jnp.signbit(y), -one, one))
