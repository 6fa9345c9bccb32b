"""The shared sincos/atan2 (auvjax._numerics, polynomial on CPU: auvjax._trig):
accuracy against NumPy, derivatives, and the paper run against the library functions."""

import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import auvjax as aj
from auvjax import _trig
from auvjax._numerics import sincos

_RNG = np.random.default_rng(14)
_SPECIAL = np.concatenate([
    np.arange(-64, 65) * (np.pi / 4),  # quadrant and octant edges
    [0.0, -0.0, 1e-300, -1e-300, 1e-9, 5e-324, np.pi, -np.pi, 0.5 * np.pi],
    np.nextafter(np.arange(-8, 9) * (np.pi / 2), np.inf),
])
_X = np.concatenate([_SPECIAL, _RNG.uniform(-20, 20, 20000), _RNG.uniform(-1e4, 1e4, 20000),
                     np.logspace(-12, 4, 2000)])


@pytest.mark.parametrize("dtype,atol", [(np.float64, 4.5e-16), (np.float32, 1.8e-7)])
def test_sincos_matches_numpy_over_a_wide_range(dtype, atol):
    x = _X.astype(dtype)
    if dtype == np.float32:
        x = x[np.abs(x) < 2e3]  # float32 reduction is exact for |n| < 2^15 (module doc)
    xd = x.astype(np.float64)  # the exact value of the float32 input
    s, c = jax.jit(_trig.poly_sincos)(jnp.asarray(x))
    assert s.dtype == dtype and c.dtype == dtype
    np.testing.assert_array_less(np.abs(np.asarray(s, np.float64) - np.sin(xd)), atol)
    np.testing.assert_array_less(np.abs(np.asarray(c, np.float64) - np.cos(xd)), atol)
    # and through the public function (the implementation this backend selects)
    s2, c2 = jax.jit(sincos)(jnp.asarray(x))
    np.testing.assert_array_less(np.abs(np.asarray(s2, np.float64) - np.sin(xd)), atol)
    np.testing.assert_array_less(np.abs(np.asarray(c2, np.float64) - np.cos(xd)), atol)


@pytest.mark.parametrize("dtype,atol", [(np.float64, 2.3e-16), (np.float32, 1.2e-7)])
def test_sincos_without_reduction_on_its_range(dtype, atol):
    """sincos_quarter_pi (the polynomials alone, _trig.poly_sincos_kernel on CPU) on
    [-pi/4, pi/4] against NumPy, and its derivative (cos x, -sin x)."""
    from auvjax._numerics import sincos_quarter_pi
    x = np.concatenate([np.linspace(-np.pi / 4, np.pi / 4, 20001), [0.0, -0.0, 1e-300]])
    x = x.astype(dtype)
    xd = x.astype(np.float64)
    s, c = jax.jit(sincos_quarter_pi)(jnp.asarray(x))
    assert s.dtype == dtype
    np.testing.assert_array_less(np.abs(np.asarray(s, np.float64) - np.sin(xd)), atol)
    np.testing.assert_array_less(np.abs(np.asarray(c, np.float64) - np.cos(xd)), atol)
    ds = jax.vmap(jax.grad(lambda t: sincos_quarter_pi(t)[0]))(jnp.asarray(x))
    np.testing.assert_array_less(np.abs(np.asarray(ds, np.float64) - np.cos(xd)), atol)


def test_sincos_exact_where_the_closed_loop_needs_it():
    """sin(pi/2) = 1 exactly (f(u) = 1 makes tau_v exactly 0), sin 0 = 0, cos 0 = 1."""
    for dt in (np.float64, np.float32):
        s, c = sincos(jnp.asarray([0.0, 0.5 * np.pi], dt))
        assert float(s[0]) == 0.0 and float(c[0]) == 1.0 and float(s[1]) == 1.0


def _atan2_points(dtype):
    y = np.concatenate([_RNG.uniform(-20, 20, 20000), _RNG.normal(size=4000) * 1e-8,
                        [0.0, 0.0, 0.0, 1.0, -1.0, 1.0, -1.0, 1e-300, 3.0, -3.0, 0.0, 1.0]])
    x = np.concatenate([_RNG.uniform(-20, 20, 20000), _RNG.normal(size=4000),
                        [0.0, 1.0, -1.0, 0.0, 0.0, 1.0, -1.0, 1.0, 3.0, 3.0, 2.0, 1e-300]])
    t = np.tan(np.linspace(-1.5, 1.5, 3001))  # every reduction interval of atan
    y, x = np.concatenate([y, t, -t]), np.concatenate([x, np.ones_like(t), -np.ones_like(t)])
    return y.astype(dtype), x.astype(dtype)


@pytest.mark.parametrize("dtype,atol", [(np.float64, 4.5e-16), (np.float32, 3.6e-7)])
def test_atan2_matches_numpy(dtype, atol):
    y, x = _atan2_points(dtype)
    ref = np.arctan2(y.astype(np.float64), x.astype(np.float64))
    for fn in (_trig.poly_atan2, aj.atan2):
        a = np.asarray(jax.jit(fn)(jnp.asarray(y), jnp.asarray(x)), np.float64)
        assert a.dtype == np.float64
        np.testing.assert_array_less(np.abs(a - ref), atol)
    assert float(aj.atan2(0.0, 0.0)) == 0.0 and float(aj.atan2(0.0, 5.0)) == 0.0


def test_selection_by_mode_and_dtype():
    """``auto`` (the default) and ``poly``: polynomials in float32 and float64;
    ``poly32``: float32 only; ``library``: never."""
    sel = aj._numerics.poly_selected
    f32, f64 = np.dtype(np.float32), np.dtype(np.float64)
    assert sel(f32, "auto") and sel(f64, "auto") and sel(f32, "poly") and sel(f64, "poly")
    assert sel(f32, "poly32") and not sel(f64, "poly32")
    assert not sel(f32, "library") and not sel(f64, "library")
    # a bad AUVJAX_TRIG is refused where it is used (at tracing), not at import, so
    # that the command line reports it in one line
    with pytest.raises(ValueError, match=r"AUVJAX_TRIG must be one of auto, poly, poly32, "
                                         r"library, got 'bad'"):
        sel(f64, "bad")


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_polynomials_are_what_the_cpu_runs(dtype):
    """On CPU the compiled functions hold no library sin/cos/atan2 where the session's
    ``AUVJAX_TRIG`` selects the polynomials, and XLA's where it does not."""
    if jax.default_backend() != "cpu":
        pytest.skip("the polynomials are a CPU choice")
    text = jax.jit(lambda x: (sincos(x), aj.atan2(x, 1.0 + x))).lower(
        jnp.ones(4, dtype)).compile().as_text()
    poly = aj._numerics.poly_selected(np.dtype(dtype))
    for op in (" sine(", " cosine(", " atan2("):
        assert (op in text) != poly, op


def test_derivatives_are_the_closed_forms_and_finite_at_the_origin():
    x = jnp.linspace(-7.0, 7.0, 57)
    ds = jax.vmap(jax.grad(lambda a: sincos(a)[0]))(x)
    dc = jax.vmap(jax.grad(lambda a: sincos(a)[1]))(x)
    d2s = jax.vmap(jax.grad(jax.grad(lambda a: sincos(a)[0])))(x)
    np.testing.assert_allclose(ds, np.cos(x), atol=4.5e-16)
    np.testing.assert_allclose(dc, -np.sin(x), atol=4.5e-16)
    np.testing.assert_allclose(d2s, -np.sin(x), atol=4.5e-16)
    gy, gx = jax.grad(aj.atan2, argnums=(0, 1))(0.3, -1.7)
    r2 = 0.3**2 + 1.7**2
    np.testing.assert_allclose([gy, gx], [-1.7 / r2, -0.3 / r2], rtol=1e-15)
    g0 = jax.grad(aj.atan2, argnums=(0, 1))(0.0, 0.0)
    assert np.all(np.isfinite(g0))
    # forward = reverse, and a finite difference
    jf = jax.jacfwd(aj.atan2, argnums=(0, 1))(0.3, -1.7)
    np.testing.assert_allclose(jf, [gy, gx], rtol=1e-15)
    h = 1e-6
    fd = (aj.atan2(0.3 + h, -1.7) - aj.atan2(0.3 - h, -1.7)) / (2 * h)
    np.testing.assert_allclose(fd, gy, rtol=1e-8)


_REFERENCE = """
import json, sys
import jax
jax.config.update("jax_enable_x64", True)
import numpy as np
import auvjax as aj
assert aj._numerics.TRIG == sys.argv[2]
sol = aj.simulate(aj.paper_scenario(), aj.SimOptions(save_every=10, precision="float64"))
out = {k: np.asarray(v).tolist() for k, v in sol.trajectory._asdict().items()}
out.update({"metric_" + k: float(v) for k, v in sol.metrics._asdict().items()})
json.dump(out, open(sys.argv[1], "w"))
"""


def test_paper_run_with_polynomials_equals_the_library_run(paper_run, tmp_path):
    """The whole 150 s paper run (float64) with the polynomial sincos/atan2 (the CPU
    default, ``AUVJAX_TRIG=auto``) equals the one with XLA's library functions to 1e-12
    of each signal's range: one of them is this session's run (XLA's under the suite's
    ``poly32``, tests/conftest.py), the other a subprocess's."""
    path = tmp_path / "ref.json"
    other = "library" if aj._numerics.poly_selected(np.dtype(np.float64)) else "auto"
    env = dict(os.environ, AUVJAX_TRIG=other, JAX_PLATFORMS="cpu")
    subprocess.run([sys.executable, "-c", _REFERENCE, str(path), other], env=env, check=True,
                   cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    ref = json.loads(path.read_text())
    tr = paper_run.trajectory._asdict()
    for k, v in tr.items():
        r = np.asarray(ref[k])
        scale = max(np.max(np.abs(r)), 1e-300)
        np.testing.assert_array_less(np.max(np.abs(np.asarray(v) - r)) / scale, 1e-12,
                                     err_msg=k)
    for k, v in paper_run.metrics._asdict().items():
        r = ref["metric_" + k]
        assert abs(float(v) - r) <= 1e-12 * max(abs(r), 1e-300), k
