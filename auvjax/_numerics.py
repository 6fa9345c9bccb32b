"""Gradient-safe elementary functions.

Every function here is finite, with finite first and second derivatives, at the
points where the naive formula has a removable singularity (0/0) or a corner.
The "double where" trick is used: the unsafe branch is fed a harmless input when it
is not selected, so that its (discarded) derivative cannot be NaN, since
``0 * nan = nan`` would otherwise leak through ``jnp.where`` in reverse mode.

The trigonometric functions of the closed loop go through :func:`sincos` and
:func:`atan2`. On CPU, in float32 and float64, they are the polynomial versions of
:mod:`auvjax._trig`, measured to pay there (docs/performance.md, "Polynomial
sin/cos/atan2"). Elsewhere (GPU, other dtypes) XLA's library functions. The float64 results
agree with the library's to round-off (the 150 s paper run to 1e-12 of each signal's
range, tests/test_trig.py); two differently fused programs may then differ in the last
bit, since XLA contracts the polynomials' multiply-adds into FMAs per fusion. The
environment variable ``AUVJAX_TRIG`` (read at import, checked when a program is
traced) selects ``library`` (XLA's everywhere, for comparison), ``poly32`` (the
polynomials in float32 only: XLA compiles the float64 programs faster without them,
which the test suite uses, see tests/conftest.py) or ``poly`` (the same as the default
``auto``).
"""

from __future__ import annotations

import os

import jax
import jax.numpy as jnp
import numpy as np
from jax.ad_checkpoint import checkpoint_name

from ._partials import by_partials
from ._trig import poly_atan2, poly_sincos, poly_sincos_kernel

__all__ = ["sat", "sinc", "sin_difference_quotient", "sin_difference_quotient_given",
           "wrap_angle", "abs_smooth", "sincos", "sincos_quarter_pi", "atan2", "TRIG",
           "TRIG_NAME"]

#: The :func:`jax.ad_checkpoint.checkpoint_name` of the values of :func:`sincos` and
#: :func:`atan2` under differentiation, which the ``"pointwise"`` checkpoint policy
#: saves (auvjax._simulate): on CPU they are polynomials, not XLA primitives, so a policy
#: by primitive would not see them.
TRIG_NAME = "auvjax_trig"

#: The choices of ``AUVJAX_TRIG`` (module docstring).
TRIG_MODES = ("auto", "poly", "poly32", "library")
#: ``"auto"`` (the default), ``"poly"`` (the same), ``"poly32"`` or ``"library"``.
#: Checked where it is used (:func:`poly_selected`, when a program is traced), not at
#: import: the command line then reports a bad value in one line, exit status 2.
TRIG = os.environ.get("AUVJAX_TRIG", "auto")


def poly_selected(dtype, mode: str = TRIG) -> bool:
    """Whether ``mode`` (an ``AUVJAX_TRIG`` value) puts the polynomials of
    :mod:`auvjax._trig` in place of XLA's functions for arrays of ``dtype`` on CPU."""
    if mode not in TRIG_MODES:
        raise ValueError(f"AUVJAX_TRIG must be one of {', '.join(TRIG_MODES)}, got {mode!r}")
    if mode == "library":
        return False
    if mode == "poly32":
        return dtype == np.float32
    return dtype in (np.float32, np.float64)


def _poly_ok(x) -> bool:
    return poly_selected(x.dtype)


def _lib_sincos(x):
    return jnp.sin(x), jnp.cos(x)


def _sincos_function(name: str, poly, doc: str):
    """A ``(sin x, cos x)`` with derivative ``(cos x, -sin x) dx``: ``poly`` on CPU where
    :func:`poly_selected`, XLA's library functions elsewhere."""

    def fn(x):
        x = jnp.asarray(x)
        if not _poly_ok(x):
            return _lib_sincos(x)
        return jax.lax.platform_dependent(x, cpu=poly, default=_lib_sincos)

    fn.__name__ = fn.__qualname__ = name
    fn.__doc__ = doc
    fn = jax.custom_jvp(fn)

    @fn.defjvp
    def _jvp(primals, tangents):
        (x,), (t,) = primals, tangents
        s, c = (checkpoint_name(a, TRIG_NAME) for a in fn(x))  # per array (jax 0.6.1)
        return (s, c), (c * t, -s * t)

    return fn


sincos = _sincos_function("sincos", poly_sincos, """``(sin x, cos x)`` [x in rad], one argument reduction for both (see the module
    docstring for which implementation). Derivative ``(cos x, -sin x) dx``.""")

sincos_quarter_pi = _sincos_function("sincos_quarter_pi", poly_sincos_kernel, """:func:`sincos` of ``|x| <= pi/4`` [rad], with no argument reduction: on CPU the
    polynomials alone (:func:`auvjax._trig.poly_sincos_kernel`), elsewhere as
    :func:`sincos`. Derivative ``(cos x, -sin x) dx``.""")


@jax.custom_jvp
def atan2(y, x):
    """``atan2(y, x)`` [rad] in ``[-pi, pi]``, of arrays of one real dtype. Derivative
    ``(x dy - y dx) / (x^2 + y^2)``, taken as 0 at the origin (where atan2 is 0)."""
    y, x = jnp.asarray(y), jnp.asarray(x)
    y, x = jnp.broadcast_arrays(*[a.astype(jnp.result_type(y, x)) for a in (y, x)])
    if not _poly_ok(x):
        return jnp.arctan2(y, x)
    return jax.lax.platform_dependent(y, x, cpu=poly_atan2, default=jnp.arctan2)


@atan2.defjvp
def _atan2_jvp(primals, tangents):
    (y, x), (ty, tx) = primals, tangents
    out = checkpoint_name(atan2(y, x), TRIG_NAME)
    r2 = x * x + y * y
    r2_safe = jnp.where(r2 > 0, r2, jnp.ones_like(r2))
    return out, jnp.where(r2 > 0, (x * ty - y * tx) / r2_safe, jnp.zeros_like(r2))


@jax.custom_jvp
def sat(x):
    """Saturation ``sat(x) = min(1, max(-1, x))`` of Secs. 3.2 and (29).

    Its derivative is 1 inside (-1, 1), 0 outside and 1/2 at the corners, the values
    JAX gives ``jnp.clip``; here they are selected, where JAX's rule for min/max
    divides by 1 or 2 (a floating-point division per use, in every derivative of the
    laws).
    """
    return jnp.clip(x, -1.0, 1.0)


@sat.defjvp
def _sat_jvp(primals, tangents):
    (x,), (t,) = primals, tangents
    x = jnp.asarray(x)
    ax, one = jnp.abs(x), jnp.ones_like(x)
    slope = jnp.where(ax < 1.0, one, jnp.where(ax == 1.0, 0.5 * one, 0.0 * one))
    return sat(x), slope * t


def sinc(x):
    """Unnormalised ``sin(x) / x`` with ``sinc(0) = 1``, safe to differentiate at 0.

    For ``|x| < 1e-3`` (float64) or ``|x| < 0.05`` (float32) the Maclaurin series
    ``1 - x^2/6 + x^4/120 - x^6/5040`` is used, whose truncation error there is far
    below the working precision; elsewhere ``sin(x) / x`` with ``x`` replaced by 1 in
    the unselected branch (double where).
    """
    return _sinc_of(x, None)


def _sinc_of(x, sin_x):
    """``sinc x`` (:func:`sinc`), from ``sin_x = sin x`` when given."""
    x = jnp.asarray(x)
    eps = 1e-3 if x.dtype == jnp.float64 else 5e-2
    small = jnp.abs(x) < eps
    x_safe = jnp.where(small, jnp.ones_like(x), x)
    x2 = x * x
    series = 1.0 - x2 / 6.0 * (1.0 - x2 / 20.0 * (1.0 - x2 / 42.0))
    sin_safe = sincos(x_safe)[0] if sin_x is None else sin_x
    return jnp.where(small, series, sin_safe / x_safe)


def _sin_difference_quotient(a, b, sin_a, cos_a):
    """:func:`sin_difference_quotient` ``S(a, b)`` where ``(sin a, cos a)`` is known.

    With ``d = (a - b)/2``, ``cos((a + b)/2) = cos(a - d) = cos a cos d + sin a sin d``,
    so one argument reduction (of ``d``) serves both factors, and ``sinc d`` reuses
    ``sin d``. A JVP must give ``sin_a, cos_a`` their tangents ``cos_a da, -sin_a da``.
    """
    d = 0.5 * (a - b)
    sin_d, cos_d = sincos(d)
    return (cos_a * cos_d + sin_a * sin_d) * _sinc_of(d, sin_d)


@by_partials
def sin_difference_quotient(a, b):
    """``S(a, b) = (sin a - sin b) / (a - b)``, the quotient of (9) and (12).

    Written as ``cos((a + b)/2) * sinc((a - b)/2)`` (a product-to-sum identity), which
    removes the 0/0 at ``a = b`` where ``S(a, a) = cos a`` (paper notes B7). Its
    derivatives are those of this smooth expression, so they are finite everywhere.
    Evaluated as :func:`sin_difference_quotient_given` with ``sincos(a)``.
    """
    return _sin_difference_quotient(a, b, *sincos(a))


sin_difference_quotient_given = by_partials(_sin_difference_quotient)


def wrap_angle(angle):
    """Wrap an angle (rad) into ``(-pi, pi]`` (paper notes B6).

    ``pi - mod(pi - angle, 2 pi)``: no transcendental, derivative 1 almost everywhere.
    """
    two_pi = 2.0 * jnp.pi
    return jnp.pi - jnp.mod(jnp.pi - angle, two_pi)


def abs_smooth(x, eps):
    """``|x|``, or its smooth surrogate ``sqrt(x^2 + eps^2) - eps`` when ``eps > 0``.

    ``eps`` may be a traced value; ``eps = 0`` gives exactly ``|x|`` (paper notes B4:
    the look-ahead distance of (6) is not differentiable where the curvature changes
    sign; the smoothing is optional, the default is the paper's ``|c_c|``).
    """
    eps_safe = jnp.where(eps > 0, eps, jnp.ones_like(eps))
    smooth = jnp.sqrt(x * x + eps_safe * eps_safe) - eps_safe
    return jnp.where(eps > 0, smooth, jnp.abs(x))
