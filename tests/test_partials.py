"""``by_partials``: the cheap JVP rule equals autodiff of the raw function, to every
order that the controller and the tuner use, in forward and reverse mode."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import auvjax as aj
from auvjax import _guidance, _numerics, _path
from auvjax._partials import by_partials
from auvjax.batch import cast
from auvjax.controllers.paper import control, transition as _transition, transition_factor

#: float64 throughout (conftest); the rule is the chain rule, so only round-off differs.
RTOL, ATOL = 1e-12, 1e-14


def _close(a, b):
    for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True):
        np.testing.assert_allclose(np.asarray(x), np.asarray(y), rtol=RTOL, atol=ATOL)


def _derivatives(f, args):
    """First derivatives (forward and reverse) and second (forward-over-reverse)."""
    n = tuple(range(len(args)))
    return (jax.jacfwd(f, argnums=n)(*args), jax.jacrev(f, argnums=n)(*args),
            jax.jacfwd(jax.jacrev(f, argnums=0), argnums=n)(*args))


CASES = {
    # wrapped, raw, arguments (each leaf is differentiated, the paths' coefficients too)
    "path_point/polynomial": (aj.path_point, _path._path_point, (aj.Polynomial(), 37.3)),
    "path_point/circle": (aj.path_point, _path._path_point, (aj.Circle(R=12.0), 0.3)),
    "path_point/waypoints": (aj.path_point, _path._path_point, (
        aj.Waypoints.through([(0.0, 0.0), (10.0, 4.0), (20.0, -3.0), (30.0, 0.0)]), 1.4)),
    "curvature_derivatives": (_path.curvature_derivatives, _path._curvature_derivatives,
                              (aj.Polynomial(), 61.0)),
    "look_ahead/smooth": (_guidance.look_ahead, _guidance.look_ahead.__wrapped__,
                          (0.02, 10.0, 5.0, 1e-3)),
    "look_ahead/abs": (_guidance.look_ahead, _guidance.look_ahead.__wrapped__,
                       (-0.03, 10.0, 5.0, 0.0)),
    "transition_factor": (transition_factor, _transition.transition_factor.__wrapped__,
                          (0.9, aj.Transition(0.5, 1.5), 1.0)),
    "S/at 0 over 0": (_numerics.sin_difference_quotient,
                      _numerics.sin_difference_quotient.__wrapped__, (0.3, 0.3)),
    "S": (_numerics.sin_difference_quotient, _numerics.sin_difference_quotient.__wrapped__,
          (0.3, -1.1)),
    "S given sin a, cos a": (_numerics.sin_difference_quotient_given,
                             _numerics.sin_difference_quotient_given.__wrapped__,
                             (2.9, -1.1, np.sin(2.9), np.cos(2.9))),
}


@pytest.mark.parametrize("name", list(CASES))
def test_rule_equals_autodiff_of_the_raw_function(name):
    wrapped, raw, args = CASES[name]
    args = cast(args, jnp.float64)
    _close(wrapped(*args), raw(*args))
    _close(_derivatives(wrapped, args), _derivatives(raw, args))


def test_scalar_argument_broadcast_against_an_array():
    """A scalar gain meeting an array of states (pointwise with broadcasting)."""
    c = jnp.linspace(-0.05, 0.05, 7)
    raw = _guidance.look_ahead.__wrapped__
    for eps in (0.0, 1e-3):
        f = lambda k0, fn: jnp.sum(fn(c, k0, 5.0, eps) ** 2)
        for d in (jax.grad, jax.jacfwd):
            np.testing.assert_allclose(d(f)(10.0, _guidance.look_ahead), d(f)(10.0, raw), rtol=RTOL)


def test_only_live_arguments_are_differentiated():
    """Arguments without a tangent are not differentiated: a partial that is infinite
    (d/dy sqrt(y) at y = 0) never meets a zero tangent to make a NaN in a derivative
    that does not ask for it."""

    @by_partials
    def g(x, y):
        return jnp.sin(x) * jnp.sqrt(y)

    assert float(jax.grad(g, argnums=0)(0.4, 0.0)) == 0.0  # as a plain jvp: no NaN
    assert np.isinf(float(jax.grad(g, argnums=1)(0.4, 0.0)))
    np.testing.assert_allclose(jax.grad(g, argnums=0)(0.4, 2.0), np.cos(0.4) * np.sqrt(2.0))


def test_controller_rates_unchanged_by_the_rule():
    """The hand-derived rates still match jax.linearize of (12) (which now also runs
    through the rule), and both match the raw functions' autodiff via finite
    differences elsewhere in the suite; here: the closed-loop gradient of one step's
    torque w.r.t. the gains, forward against reverse mode."""
    sc = cast(aj.paper_scenario(), jnp.float64)
    cp = cast(aj.PaperController().default_params(sc), jnp.float64)
    q = sc.initial._replace(u=jnp.float64(1.1), v=jnp.float64(0.05), r=jnp.float64(0.02))

    def tau(gains, derivatives):
        out = control(q, cp._replace(gains=gains), sc.path, "transition", derivatives)
        return out.tau_r + out.tau_v + out.r_d_dot

    for d in ("analytic", "autodiff"):
        _close(jax.jacfwd(tau)(cp.gains, d), jax.jacrev(tau)(cp.gains, d))
    _close(jax.jacfwd(tau)(cp.gains, "analytic"), jax.jacfwd(tau)(cp.gains, "autodiff"))
