"""Fixed-step RK4 over the closed-loop ODE, scanned with ``lax.scan`` under jit.

Continuous control (the default): the controller (any :class:`auvjax.Controller`) is
evaluated in every RK4 stage, so the integrator sees the true closed-loop vector field;
its own state is integrated with the vehicle's and the plant's. Sampled-data control
(:attr:`auvjax.SimOptions.control_rate`): the controller is evaluated at the control
instants ``t_j = j T_c`` and everything it outputs -- the forces, the virtual target's
rates and its own state's derivative -- is held over the RK4 steps of ``[t_j, t_j +
T_c)`` while the plant stays continuous (docs/guide.md "Sampled-data control"). A run
that diverges is flagged and frozen at its last valid state -- its outputs never
contain NaN -- with a reason from :data:`auvjax.STATUS` (the table is in
:mod:`auvjax._status`).
"""

from __future__ import annotations

import math
from functools import partial, reduce
from typing import Any, NamedTuple, Optional

import jax
import jax.numpy as jnp

from ._checks import check_scenario
from ._guidance import FrenetErrors
from ._hold import Held, apply_hold, held_rhs
from ._navloop import check_navigation, nav_control, nav_init
from ._rk4 import rk4_step, tree_where as _where, zeros_like_output as _zeros_like_output
from ._numerics import TRIG_NAME
from ._options import (SimOptions, cast, check_options, checkpoint_scheme, control_steps,
                       run_dtype)
from ._scenario import Scenario
from ._state import State
from ._status import RK4_STABILITY, STATUS
from .controllers import default_controller
from .controllers.base import Controller, ControllerOutput
from .plants.base import Plant, check_is_plant
from .plants.nominal import NominalPlant

__all__ = ["Metrics", "Solution", "simulate", "closed_loop_rhs", "check_controller", "rk4_step"]


class Metrics(NamedTuple):
    """Running metrics of a run, accumulated at every step (left Riemann sums).

    ``ise_*``/``iae_*``: integrals of squared/absolute errors; ``effort_*``: integral
    of the squared commanded force/torque; ``max_abs_*``: peaks; ``max_dV2``: largest
    increase of V2 between consecutive steps (<= 0 for a run where V2 never rises);
    ``V2_0``: V2 at t = 0 (``V2`` is the controller's Lyapunov function
    :attr:`auvjax.ControllerOutput.V`, (13) for the paper's law); ``max_dtau_v``:
    largest ``|tau_v(t+dt) - tau_v(t)| / dt`` [N/s]; ``t_settle``: time after which ``|y_e| < 0.1 m`` for the rest of the run.
    A diverged run stops accumulating at its divergence.
    """

    ise_x_e: Any
    ise_y_e: Any
    ise_psi_e: Any
    iae_x_e: Any
    iae_y_e: Any
    iae_psi_e: Any
    effort_u: Any
    effort_v: Any
    effort_r: Any
    max_abs_beta: Any
    max_abs_tau_u: Any
    max_abs_tau_v: Any
    max_abs_tau_r: Any
    max_dV2: Any
    V2_0: Any
    max_dtau_v: Any
    t_settle: Any


class Solution(NamedTuple):
    """Result of :func:`simulate`.

    Attributes:
        trajectory: saved samples, stacked over time (None if ``save_every is None``):
            what the controller records (:meth:`auvjax.Controller.record`), an
            :class:`auvjax.PaperTrajectory` for the paper's controller.
        final: last valid :class:`State` (frozen at divergence).
        final_output: the controller's signals at ``final`` (an
            :class:`auvjax.PaperSignals` for the paper's controller).
        status: int index into :data:`STATUS` (0 = ok).
        t_end: time reached: the horizon, or the time of divergence [s].
        metrics: :class:`Metrics`.
        final_errors: the errors (4) at ``final``, an :class:`auvjax.FrenetErrors`.
        controller_state: the controller's own state at ``final`` (``()`` if none).
        navigation: with a navigator (not ``perfect``), the
            :class:`auvjax.navigators.NavRecord` of the last control instant at or
            before each saved sample (stacked like ``trajectory``), or at ``final``
            without saving; ``None`` otherwise.
    """

    trajectory: Optional[Any]
    final: State
    final_output: Any
    status: Any
    t_end: Any
    metrics: Metrics
    final_errors: Any = None
    controller_state: Any = ()
    navigation: Any = None

    @property
    def diverged(self):
        """``status != 0``: the run stopped before the horizon (any leading batch axes)."""
        return self.status != 0

    def status_name(self) -> str:
        """Name of the status of an unbatched run."""
        return STATUS[int(self.status)]


class _Obs(NamedTuple):
    t: Any
    q: State
    out: ControllerOutput
    tau_act: Any


def closed_loop_rhs(t, z, sc: Scenario, plant: Plant, controller: Controller, params=None):
    """The closed-loop vector field ``dz/dt`` at ``z = (q, plant_state, controller_state)``.

    ``params``: the controller's parameters (default ``controller.default_params(sc)``).
    Returns ``(dz, obs)`` where ``obs`` holds the controller's output at ``z``.
    """
    q, ps, cs = z
    if params is None:
        params = controller.default_params(sc)
    out = controller(t, q, cs, sc.path, params, lateral_lost=plant.lateral_lost(t))
    dz, tau_act = held_rhs(t, z, Held.of(out), plant)
    return dz, _Obs(t, q, out, tau_act)


def _sampled_obs(t, z, held, instant, sc, plant, controller, params):
    """``(obs, held)`` at ``(t, z)`` under sampled-data control (:func:`apply_hold`)."""
    q, _, cs = z
    out = controller(t, q, cs, sc.path, params, lateral_lost=plant.lateral_lost(t))
    out, held = apply_hold(out, held, instant)
    return _Obs(t, q, out, held_rhs(t, z, held, plant)[1]), held


class _Carry(NamedTuple):
    z: Any
    k: Any  # steps taken
    t: Any
    status: Any
    metrics: Metrics
    prev: Any  # (V2, tau_v) at the start of the last valid step (unset before step 1)
    held: Any = ()  # sampled-data control: the Held outputs of the last step
    nav: Any = ()  # navigation: the auvjax._navloop.NavCarry
    i: Any = ()  # navigation: steps started, never frozen (the same in every run of a batch)


def _all_finite(tree):
    # a chain of ands, not jnp.all of a stack: under vmap the stack would be a
    # concatenation on the minor (batch) axis, slow on XLA:CPU
    return reduce(jnp.logical_and,
                  [jnp.all(jnp.isfinite(x)) for x in jax.tree_util.tree_leaves(tree)])


def _metric_inputs(out: ControllerOutput):
    """The controller signals that the metrics and checks read (the rest of the
    output is only computed where it is saved)."""
    return (out.x_e, out.y_e, out.psi_e, out.beta, out.tau_u, out.tau_v, out.tau_r, out.V,
            out.rate)


def _init_metrics(zero) -> Metrics:
    """Zero metrics (``zero``: a zero like V); ``V2_0`` is filled in by the first step
    (:func:`_step`)."""
    return Metrics(**{k: zero for k in Metrics._fields})


def _accumulate(m: Metrics, o: _Obs, prev, dt, valid) -> Metrics:
    out = o.out
    sq = lambda a: a * a
    new = Metrics(
        ise_x_e=m.ise_x_e + dt * sq(out.x_e),
        ise_y_e=m.ise_y_e + dt * sq(out.y_e),
        ise_psi_e=m.ise_psi_e + dt * sq(out.psi_e),
        iae_x_e=m.iae_x_e + dt * jnp.abs(out.x_e),
        iae_y_e=m.iae_y_e + dt * jnp.abs(out.y_e),
        iae_psi_e=m.iae_psi_e + dt * jnp.abs(out.psi_e),
        effort_u=m.effort_u + dt * sq(out.tau_u),
        effort_v=m.effort_v + dt * sq(out.tau_v),
        effort_r=m.effort_r + dt * sq(out.tau_r),
        max_abs_beta=jnp.maximum(m.max_abs_beta, jnp.abs(out.beta)),
        max_abs_tau_u=jnp.maximum(m.max_abs_tau_u, jnp.abs(out.tau_u)),
        max_abs_tau_v=jnp.maximum(m.max_abs_tau_v, jnp.abs(out.tau_v)),
        max_abs_tau_r=jnp.maximum(m.max_abs_tau_r, jnp.abs(out.tau_r)),
        max_dV2=jnp.maximum(m.max_dV2, out.V - prev[0]),
        V2_0=m.V2_0,
        max_dtau_v=jnp.maximum(m.max_dtau_v, jnp.abs(out.tau_v - prev[1]) / dt),
        t_settle=jnp.where(jnp.abs(out.y_e) >= 0.1, o.t + dt, m.t_settle),
    )
    return _where(valid, new, m)


def _step(carry: _Carry, rhs, dt, max_error, z_safe, zero, sampled=None):
    """One RK4 step of the closed loop ``rhs``, or, with ``sampled = (obs_fn, plant_fn,
    hold, nav_fn)``, of the plant under the outputs held since the last control instant
    (one every ``hold`` steps): ``obs_fn`` and ``plant_fn`` are :func:`_sampled_obs` and
    :func:`held_rhs` bound to the run; ``nav_fn`` (``None``: the controller reads the
    true state) is :func:`auvjax._navloop.nav_control` bound to it."""
    ok = carry.status == 0
    z_in = _where(ok, carry.z, z_safe)  # double where: never step a diverged state
    held, nav = carry.held, carry.nav
    if sampled is None:
        z_new, obs = rk4_step(rhs, carry.t, z_in, dt, zero)
    else:
        obs_fn, plant_fn, hold, nav_fn = sampled
        if nav_fn is None:
            obs, held = obs_fn(carry.t, z_in, held, carry.k % hold == 0)
        else:  # the held outputs are the controller's on the estimate (its instants)
            nav, held = nav_fn(carry.t, carry.i, z_in, nav, held)
            obs, held = obs_fn(carry.t, z_in, held, False)
        z_new, _ = rk4_step(partial(plant_fn, held=held), carry.t, z_in, dt, zero)
    out = obs.out
    reason = jnp.select(
        [
            ~_all_finite((z_new, _metric_inputs(out))),
            (jnp.abs(out.x_e) > max_error) | (jnp.abs(out.y_e) > max_error),
            z_new[0].u <= 0,
            dt * out.rate > RK4_STABILITY,
        ],
        [1, 2, 3, 4],
        0,
    ).astype(jnp.int32)
    valid = ok & (reason == 0)
    # Step 1 starts at z0 (a run stopped at step 1 re-evaluates z0 ever after), so its
    # ``obs`` is the closed loop at t = 0: V2(0), and no increment of V2 or tau_v yet.
    # Taken here rather than from an evaluation before the loop, which would put a
    # third copy of the closed loop in every compiled program.
    first = carry.k == 0
    prev = _where(first, (out.V, out.tau_v), carry.prev)
    # the metrics see the state at the step start of valid steps only
    metrics = _accumulate(carry.metrics, obs, prev, dt, valid)
    metrics = metrics._replace(V2_0=jnp.where(first, out.V, metrics.V2_0))
    new = _Carry(
        z=_where(valid, z_new, carry.z),
        k=jnp.where(valid, carry.k + 1, carry.k),
        t=jnp.where(valid, (carry.k + 1).astype(dt.dtype) * dt, carry.t),
        status=jnp.where(ok, reason, carry.status),
        metrics=metrics,
        prev=_where(valid, (out.V, out.tau_v), carry.prev),
        held=_where(valid, held, carry.held),
        nav=_where(valid, nav, carry.nav),
        i=carry.i if isinstance(carry.i, tuple) else carry.i + 1,
    )
    return new, obs


#: The primitives whose outputs the ``"pointwise"`` checkpoint policy saves: the
#: transcendental pointwise operations (each costs 10-100x an add on a CPU), so that
#: the backward pass recomputes only arithmetic; it saves the values named
#: :data:`auvjax._numerics.TRIG_NAME` too (sin, cos and atan2 of the laws, polynomials
#: on CPU).
POINTWISE_SAVED = frozenset({"sin", "cos", "tan", "atan2", "atan", "asin", "acos", "exp",
                             "exp2", "expm1", "log", "log1p", "pow", "sqrt", "rsqrt", "cbrt",
                             "tanh", "logistic", "erf"})


def _save_pointwise(prim, *_, **params):
    """``jax.checkpoint`` policy: save the outputs of :data:`POINTWISE_SAVED` and the
    named trigonometric values."""
    return prim.name in POINTWISE_SAVED or (prim.name == "name"
                                            and params.get("name") == TRIG_NAME)


def _scan_steps(step, c, n, scheme):
    """``n`` applications of ``step`` to the carry ``c`` with the reverse-mode
    checkpointing ``scheme`` (:data:`CHECKPOINTS` of :mod:`auvjax._options`, or ``None``)."""
    if scheme is not None:
        policy = _save_pointwise if scheme == "pointwise" else None
        step = jax.checkpoint(step, prevent_cse=False, policy=policy)

    def run(c_, m):
        return jax.lax.scan(lambda cc, _: (step(cc)[0], None), c_, None, length=m)[0]

    if scheme != "nested" or n < 4:
        return run(c, n)
    seg = math.isqrt(n - 1) + 1  # ceil(sqrt(n))
    outer = jax.checkpoint(partial(run, m=seg), prevent_cse=False)
    c = jax.lax.scan(lambda cc, _: (outer(cc), None), c, None, length=n // seg)[0]
    return run(c, n % seg) if n % seg else c


@partial(jax.jit, static_argnames=("n_steps", "save_every", "controller", "checkpoint",
                                   "nav_info"))
def _solve(sc, plant, params, dt, max_error, hold, navigation, *, n_steps, save_every,
           controller, checkpoint, nav_info):
    """The run; ``hold``: ``None`` (continuous control) or the RK4 steps per control
    period, traced (every control rate of one ``dt`` shares a program); ``navigation``
    and its static ``nav_info``: ``None``, or the run's navigation (:mod:`auvjax._navloop`)."""
    q0 = sc.initial
    z0 = (q0, plant.init(q0), controller.init(q0, params))
    t0 = jnp.zeros_like(dt)
    rhs = partial(closed_loop_rhs, sc=sc, plant=plant, controller=controller, params=params)
    zero = _zeros_like_output(rhs, t0, z0)  # (dz, obs) of the closed loop, all zeros
    out0 = zero[1].out
    carry = _Carry(z0, jnp.int32(0), t0, jnp.int32(0), _init_metrics(out0.V),
                   (out0.V, out0.tau_v))
    held0 = nav0 = ()
    if hold is None:
        sampled = None
        obs_at = lambda t, k, z, held, nav: (rhs(t, z)[1], nav)  # noqa: E731
    else:
        obs_fn = partial(_sampled_obs, sc=sc, plant=plant, controller=controller,
                         params=params)
        plant_fn = partial(held_rhs, plant=plant)
        held0 = Held.of(out0)
        zero = _zeros_like_output(partial(plant_fn, held=held0), t0, z0)
        carry = carry._replace(held=held0)
        nav_fn = None
        if nav_info is not None:
            control = lambda t, q, cs: controller(t, q, cs, sc.path, params,  # noqa: E731
                                                  lateral_lost=plant.lateral_lost(t))
            nav_fn = partial(nav_control, navigation=navigation, info=nav_info, dt=dt,
                             control=control)
            nav0 = nav_init(navigation, nav_info, q0, t0)
            carry = carry._replace(nav=nav0, i=jnp.int32(0))
        sampled = (obs_fn, plant_fn, hold, nav_fn)

        def obs_at(t, k, z, held, nav):
            if nav_fn is None:
                return obs_fn(t, z, held, k % hold == 0)[0], nav
            nav, held = nav_fn(t, k, z, nav, held)
            return obs_fn(t, z, held, False)[0], nav
    step = partial(_step, rhs=rhs, dt=dt, max_error=max_error, z_safe=z0, zero=zero,
                   sampled=sampled)
    scheme = checkpoint

    def run(c, n):
        return _scan_steps(step, c, n, scheme)

    if save_every is None:
        carry = run(carry, n_steps)
        traj = None
        final_obs, final_nav = obs_at(carry.t, carry.k, carry.z, carry.held, carry.nav)
        nav_out = final_nav.record if nav_info is not None else None
    else:
        # Save the state at the end of each chunk and evaluate the controller's
        # signals there afterwards: emitting per-step outputs from inside the loop
        # was measured slower on CPU.
        def chunk(c, _):
            c = run(c, save_every)
            return c, (c.z, c.k, c.held, c.nav)

        carry, saved = jax.lax.scan(chunk, carry, None, length=n_steps // save_every)
        # the samples, then the final state at its own time (z is valid), in one
        # vmapped evaluation: one more copy of the closed loop to trace, not two
        zs, ks, helds, navs = jax.tree.map(
            lambda a, b, c: jnp.concatenate([a[None], b, c[None]]),
            (z0, jnp.int32(0), held0, nav0), saved, (carry.z, carry.k, carry.held, carry.nav))
        ts = jnp.arange(n_steps // save_every + 1).astype(dt.dtype) * (save_every * dt)
        obs, navs = jax.vmap(obs_at)(jnp.append(ts, carry.t), ks, zs, helds, navs)
        final_obs = jax.tree.map(lambda a: a[-1], obs)
        nav_out = (jax.tree.map(lambda a: a[:-1], navs.record) if nav_info is not None
                   else None)
        traj = jax.vmap(lambda o: controller.record(o.t, o.q, o.out, o.tau_act))(
            jax.tree.map(lambda a: a[:-1], obs))
    return Solution(trajectory=traj, final=carry.z[0], final_output=final_obs.out.signals,
                    status=carry.status, t_end=carry.t, metrics=carry.metrics,
                    final_errors=FrenetErrors(x_e=final_obs.out.x_e, y_e=final_obs.out.y_e,
                                              psi_e=final_obs.out.psi_e),
                    controller_state=carry.z[2], navigation=nav_out)


def check_controller(controller) -> Controller:
    """``controller``, or the default (the paper's) for ``None``; ``ValueError`` for
    what is not an :class:`auvjax.Controller`."""
    if controller is None:
        return default_controller()
    if not isinstance(controller, Controller):
        raise ValueError(f"controller: expected an auvjax.Controller, got "
                         f"{type(controller).__name__}")
    return controller


def simulate(scenario: Scenario, options: SimOptions = SimOptions(), plant=None,
             controller: Optional[Controller] = None, params=None, *,
             navigation=None) -> Solution:
    """Run the closed loop of ``scenario`` for ``options.horizon`` seconds.

    Pure and traceable: ``jax.vmap`` over any leaves of ``scenario``, ``plant`` or
    ``params`` batches runs, ``jax.grad`` differentiates the metrics. Concrete inputs are
    validated first (``ValueError`` naming the field).

    Args:
        scenario: the :class:`Scenario` (default: the paper's, Sec. 4).
        options: :class:`SimOptions` (dt, horizon, saving, precision, control rate).
        plant: the simulated vehicle, any :class:`auvjax.Plant`; default
            ``NominalPlant(scenario.vehicle)``: the exact model in the loop, as in the
            paper.
        controller: any :class:`auvjax.Controller`; default the paper's,
            ``PaperController()`` (mode ``transition``, analytic rates).
        params: the controller's parameter pytree; default
            ``controller.default_params(scenario)`` (for the paper's controller: Table 3
            gains and the paper's thresholds and references, with the scenario's vehicle
            as its model).
        navigation: ``None`` (the controller reads the true state), or an
            :class:`auvjax.navigators.Navigation`: sensors sampled on the true state and
            a navigator whose estimate the controller receives, at the control instants
            (needs ``options.control_rate > 0``; docs/navigation.md). ``perfect`` is the
            run without navigation, bit for bit.

    Returns:
        A :class:`Solution`.

    Example:
        >>> import auvjax as aj
        >>> sol = aj.simulate(aj.paper_scenario(), aj.SimOptions(horizon=10.0))
        >>> sol.status_name()
        'ok'
    """
    n_steps = check_options(options)
    hold = control_steps(options)
    check_scenario(scenario)
    dtype = run_dtype(options.precision)
    controller = check_controller(controller)
    if plant is None:
        plant = NominalPlant(scenario.vehicle)
    else:
        check_is_plant(plant)
    if params is None:  # resolved here: the parameters are traced, never constants
        params = controller.default_params(scenario)
    controller.check(scenario, params, options)
    nav_info = check_navigation(navigation, options, hold)
    sc, plant, params = cast(scenario, dtype), cast(plant, dtype), cast(params, dtype)
    if nav_info is None:
        navigation = None
    else:  # the key stays a key
        navigation = navigation.replace(**{f: cast(getattr(navigation, f), dtype)
                                           for f in ("sensors", "params", "initial_scale")})
    return _solve(
        sc, plant, params, jnp.asarray(options.dt, dtype), jnp.asarray(options.max_error, dtype),
        None if hold is None else jnp.int32(hold), navigation, n_steps=n_steps,
        save_every=options.save_every, controller=controller,
        checkpoint=checkpoint_scheme(options.checkpoint),  # True and its scheme: one program
        nav_info=nav_info,
    )
