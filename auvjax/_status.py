"""Status codes of a run and of a Monte Carlo run, with their messages: one table.

=================  ==========================================================
``ok``             the run reached the horizon
``non_finite``     a state became NaN or infinite
``error_bound``    ``|x_e|`` or ``|y_e|`` exceeded ``SimOptions.max_error``
``u_nonpositive``  the surge speed reached ``u <= 0`` (the laws assume u > 0)
``stiff_step``     ``dt * rate > 2.8``: beyond RK4's stability limit, with ``rate``
                   the controller's fastest closed-loop rate (``k2 + |y_e| v_t`` for
                   the paper's law)
=================  ==========================================================

A Monte Carlo run that reaches the horizon is ``converged`` (final ``|x_e|, |y_e|``
below ``converge_tol``) or ``not_converged``; the codes 1-4 are shared.
"""

from __future__ import annotations

__all__ = ["STATUS", "MC_STATUS", "REASONS", "DIVERGED", "NOT_CONVERGED", "RK4_STABILITY"]

#: RK4's stability limit on the negative real axis is dt * |lambda| < 2.785.
RK4_STABILITY = 2.8

#: ``{status: why a run stopped}`` for the statuses of a diverged run.
REASONS = {
    "non_finite": "a state became NaN or infinite",
    "error_bound": "|x_e| or |y_e| exceeded sim.max_error",
    "u_nonpositive": "the surge speed reached u <= 0 (the laws assume u > 0)",
    "stiff_step": "dt times the loop's fastest rate exceeded RK4's stability limit 2.8; "
                  "lower sim.dt",
}

#: Status names of :func:`auvjax.simulate`; ``Solution.status`` indexes this tuple.
STATUS = ("ok",) + tuple(REASONS)

#: Status names of a Monte Carlo run (codes 0-4 as in :data:`STATUS`, 0 = converged).
MC_STATUS = ("converged",) + STATUS[1:] + ("not_converged",)

#: Codes of a diverged run (in both tuples).
DIVERGED = tuple(range(1, len(STATUS)))

#: Code of a run that reached the horizon but not within the tolerance.
NOT_CONVERGED = len(STATUS)
