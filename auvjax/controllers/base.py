"""The controller protocol: what :func:`auvjax.simulate` needs from a controller.

A controller is a small, hashable, static description (a frozen dataclass: its choices
such as a mode are compile-time constants) together with a pure law. Its numbers are a
separate pytree, ``params``, so that ``jax.grad``, ``jax.vmap`` and the tuner reach any
float leaf by its path (``"gains.k2"``, :func:`auvjax.leaf_paths`). It may carry a state of its own (an integrator, an estimate), which
the simulator integrates with the vehicle by the same RK4; under sampled-data control
(``sim.control_rate``, :mod:`auvjax._hold`) the law runs at the control instants only
and its state advances between them with the derivative held from the last one
(forward Euler at the control period).

One evaluation maps ``(t, q, state, path, params)`` -- time [s], the measured
:class:`auvjax.State` (pose, body velocities over ground, the virtual target), the
controller state, the path and the parameters -- to a :class:`ControllerOutput`: the
commanded forces, the virtual target's rates, the derivative of the controller state,
the errors and health signals the simulator monitors, and named diagnostics.

Example (a toy heading controller, under-actuated, that parks the target)::

    @dataclasses.dataclass(frozen=True)
    class Heading(aj.Controller):
        def default_params(self, scenario):
            return jnp.asarray(5.0)                      # a yaw-rate gain [1/s]

        def __call__(self, t, q, state, path, params, *, lateral_lost=None):
            zero = jnp.zeros_like(q.x)
            return aj.ControllerOutput(
                tau_u=zero, tau_v=zero, tau_r=-params * q.r, s_dot=zero, eta_dot=zero,
                x_e=zero, y_e=zero, psi_e=zero, beta=jnp.arctan2(q.v, q.u), V=zero,
                rate=params, state_dot=(), signals=())
"""

from __future__ import annotations

import abc
from typing import Any, NamedTuple

from .._state import State

__all__ = ["Controller", "ControllerOutput", "Trajectory"]


class ControllerOutput(NamedTuple):
    """A controller's output at one state.

    Attributes:
        tau_u, tau_v, tau_r: commanded surge force [N], sway force [N], yaw torque [N m].
        s_dot: speed of the virtual target along the path [m/s]; ``eta_dot`` its
            path-parameter rate ``s_dot / |p'(eta)|`` [1/s]. Both integrate ``q.s``,
            ``q.eta``.
        x_e, y_e, psi_e: the errors (4) to the virtual target [m, m, rad]: the metrics
            (ISE, IAE, convergence) and the ``error_bound`` status read them.
        beta: side-slip ``atan2(v, u)`` [rad] (the metric ``max_abs_beta``).
        V: a Lyapunov function of the closed loop (``V2`` (13) for the paper's law),
            0 if the controller has none; the metrics ``V2_0`` and ``max_dV2`` read it.
        rate: the closed loop's fastest rate [1/s] (``k2 + |y_e| v_t`` for the paper's
            law); a run with ``dt * rate > 2.8`` is flagged ``stiff_step``. 0 if unknown.
        state_dot: time derivative of the controller state (the structure of
            :meth:`Controller.init`; ``()`` for a static law).
        signals: named diagnostics (a NamedTuple of arrays), returned as
            ``Solution.final_output`` and recorded by :meth:`Controller.record`.
    """

    tau_u: Any
    tau_v: Any
    tau_r: Any
    s_dot: Any
    eta_dot: Any
    x_e: Any
    y_e: Any
    psi_e: Any
    beta: Any
    V: Any
    rate: Any
    state_dot: Any
    signals: Any


class Trajectory(NamedTuple):
    """The samples every controller's run records (the default of
    :meth:`Controller.record`; the paper's controller records the richer
    :class:`auvjax.PaperTrajectory`): time [s], the :class:`auvjax.State`, the errors, the
    commanded and produced forces, ``V`` and the controller's ``signals``."""

    t: Any
    x: Any
    y: Any
    psi: Any
    u: Any
    v: Any
    r: Any
    s: Any
    eta: Any
    x_e: Any
    y_e: Any
    psi_e: Any
    beta: Any
    tau_u: Any
    tau_v: Any
    tau_r: Any
    V: Any
    tau_u_act: Any
    tau_v_act: Any
    tau_r_act: Any
    signals: Any


class Controller(abc.ABC):
    """Base class of the controllers (see the module docstring for the protocol).

    Subclasses are frozen dataclasses (hashable: the simulator compiles one program
    per controller) and implement :meth:`default_params` and :meth:`__call__`; the
    other methods have defaults.
    """

    @abc.abstractmethod
    def default_params(self, scenario) -> Any:
        """The parameter pytree of this controller for ``scenario`` (its gains,
        references and model, e.g. from the scenario's fields). Traceable."""

    def init(self, q: State, params) -> Any:
        """The controller state at the initial :class:`auvjax.State` ``q``; ``()``
        (the default) for a controller without one."""
        return ()

    @abc.abstractmethod
    def __call__(self, t, q: State, state, path, params, *, lateral_lost=None) -> ControllerOutput:
        """Evaluate the law. ``lateral_lost``: ``None``, or a boolean (may be traced)
        that is true once the plant has told the controller that its lateral thruster
        is lost (:meth:`auvjax.Plant.lateral_lost`); the law should then command no
        sway force."""

    def check(self, scenario, params, options) -> None:
        """Validate concrete inputs before tracing (``ValueError`` naming the field);
        the default checks nothing."""

    def ordered_params(self) -> tuple:
        """Pairs ``(lower, upper)`` of leaf paths of the parameters that must satisfy
        ``0 < lower < upper`` (the paper's transition thresholds u1 < u2 (28)); the tuner
        keeps them ordered. Default: none."""
        return ()

    def record(self, t, q: State, out: ControllerOutput, tau_act) -> NamedTuple:
        """One trajectory sample (``Solution.trajectory`` stacks them over time);
        ``tau_act``: the forces the plant produced. Default: :class:`Trajectory`."""
        tu, tv, tr = tau_act
        return Trajectory(
            t=t, x=q.x, y=q.y, psi=q.psi, u=q.u, v=q.v, r=q.r, s=q.s, eta=q.eta,
            x_e=out.x_e, y_e=out.y_e, psi_e=out.psi_e, beta=out.beta, tau_u=out.tau_u,
            tau_v=out.tau_v, tau_r=out.tau_r, V=out.V, tau_u_act=tu, tau_v_act=tv,
            tau_r_act=tr, signals=out.signals)
