"""Fixed-step RK4 over the exact closed-loop ODE, scanned with ``lax.scan`` under jit.

The controller is evaluated in every RK4 stage, so the integrator sees the true
closed-loop vector field, not a zero-order hold. A run that diverges is flagged and
frozen at its last valid state -- its outputs never contain NaN -- with a reason:

=================  =========================================================
``ok``             the run reached the horizon
``non_finite``     a state became NaN or infinite
``error_bound``    ``|x_e|`` or ``|y_e|`` exceeded ``SimOptions.max_error``
``u_nonpositive``  the surge speed reached ``u <= 0`` (the laws assume u > 0)
``stiff_step``     ``dt (k2 + |y_e| v_t) > 2.8``: beyond RK4's stability limit
=================  =========================================================
"""

from __future__ import annotations

import dataclasses
from functools import partial
from typing import Any, NamedTuple, Optional

import jax
import jax.numpy as jnp
import numpy as np

from ._checks import RK4_STABILITY, check_options, check_scenario, check_stiffness
from ._controller import ControlOutput, State, control
from ._plant import NominalPlant
from ._scenario import Scenario

__all__ = [
    "SimOptions",
    "Trajectory",
    "Metrics",
    "Solution",
    "STATUS",
    "simulate",
    "closed_loop_rhs",
    "cast",
]

STATUS = ("ok", "non_finite", "error_bound", "u_nonpositive", "stiff_step")


@dataclasses.dataclass(frozen=True)
class SimOptions:
    """Static options of a run (hashable; changing them recompiles).

    Attributes:
        dt: RK4 step [s].
        horizon: simulated time [s]; must be a whole number of steps.
        save_every: store every n-th step in :attr:`Solution.trajectory`; ``None``
            stores nothing (only :class:`Metrics`), for batches and gradients.
        mode: ``"transition"`` (default), ``"under"``, ``"full"`` or ``"switch"``.
        precision: ``"float32"``, ``"float64"`` or ``None`` (JAX's default float).
        max_error: bound on ``|x_e|, |y_e|`` [m] beyond which a run is diverged.
        checkpoint: rematerialise each step in reverse mode (``jax.checkpoint``),
            trading compute for memory in gradients.
        derivatives: ``"analytic"`` (default, the hand-derived rates) or
            ``"autodiff"`` (``jax.linearize`` of the laws, the definition): equal to
            round-off, the first compiles and differentiates much faster.
    """

    dt: float = 0.01
    horizon: float = 150.0
    save_every: Optional[int] = 10
    mode: str = "transition"
    precision: Optional[str] = None
    max_error: float = 1000.0
    checkpoint: bool = False
    derivatives: str = "analytic"

    @property
    def n_steps(self) -> int:
        """Number of RK4 steps, ``horizon / dt`` (validated: a whole number)."""
        return check_options(self)


class Trajectory(NamedTuple):
    """Saved samples of a run (leading axis: time). SI units, radians.

    The names of issue #2's list, plus the rates of the controller's internal signals
    and the forces actually applied by the plant (``*_act``).
    """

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
    psi_los: Any
    beta: Any
    s_dot: Any
    r_d: Any
    tau_u: Any
    tau_v: Any
    tau_r: Any
    f: Any
    V2: Any
    psi_los_dot: Any
    beta_dot: Any
    r_d_dot: Any
    s_ddot: Any
    V2_dot: Any
    tau_u_act: Any
    tau_v_act: Any
    tau_r_act: Any


class Metrics(NamedTuple):
    """Running metrics of a run, accumulated at every step (left Riemann sums).

    ``ise_*``/``iae_*``: integrals of squared/absolute errors; ``effort_*``: integral
    of the squared commanded force/torque; ``max_abs_*``: peaks; ``max_dV2``: largest
    increase of V2 between consecutive steps (<= 0 for a run where V2 never rises);
    ``V2_0``: V2 at t = 0; ``max_dtau_v``: largest ``|tau_v(t+dt) - tau_v(t)| / dt``
    [N/s]; ``t_settle``: time after which ``|y_e| < 0.1 m`` for the rest of the run.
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
        trajectory: saved :class:`Trajectory` (None if ``save_every is None``).
        final: last valid :class:`State` (frozen at divergence).
        final_output: the :class:`ControlOutput` at ``final``.
        status: int index into :data:`STATUS` (0 = ok).
        t_end: time reached: the horizon, or the time of divergence [s].
        metrics: :class:`Metrics`.
    """

    trajectory: Optional[Trajectory]
    final: State
    final_output: ControlOutput
    status: Any
    t_end: Any
    metrics: Metrics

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
    out: ControlOutput
    tau_act: Any


def closed_loop_rhs(t, z, sc: Scenario, plant, mode: str, derivatives: str = "analytic"):
    """The closed-loop vector field ``dz/dt`` at ``z = (q, plant_state)``.

    Returns ``(dz, obs)`` where ``obs`` holds the controller's signals at ``z``.
    """
    q, ps = z
    # Optional plant hook (issue 5): a plant whose ``told_time`` is not None tells the
    # controller that the lateral thruster is lost; from then on it runs under-actuated
    # (f = 1). NominalPlant has no such attribute: nothing changes for it.
    t_told = getattr(plant, "told_time", None)
    under = None if t_told is None or mode == "under" else t >= t_told
    out = control(q, sc.controller(), sc.path, mode, derivatives, under)
    body, ps_dot, tau_act = plant.rhs(t, q, ps, (out.tau_u, out.tau_v, out.tau_r))
    dq = State(*body, out.s_dot, out.eta_dot)
    return (dq, ps_dot), _Obs(t, q, out, tau_act)


def _axpy(a, x, y):
    return jax.tree.map(lambda xi, yi: yi + a * xi, x, y)


def _rk4(f, t, z, dt):
    """One classical RK4 step of ``dz/dt = f(t, z)``; returns ``(z_next, obs(t, z))``.

    Stages 2-4 run in a ``lax.scan`` so that the (large) closed-loop vector field is
    compiled twice rather than four times: this halved compile time, at equal speed.
    """
    a = jnp.asarray([0.0, 0.5, 0.5, 1.0], dtype=jnp.result_type(dt))
    b = jnp.asarray([1.0, 2.0, 2.0, 1.0], dtype=jnp.result_type(dt)) / 6.0
    k1, obs = f(t, z)

    def stage(carry, i):
        k_prev, acc = carry
        k, _ = f(t + a[i] * dt, _axpy(a[i] * dt, k_prev, z))
        return (k, _axpy(b[i], k, acc)), None

    (_, acc), _ = jax.lax.scan(stage, (k1, jax.tree.map(lambda k: b[0] * k, k1)), jnp.arange(1, 4))
    return _axpy(dt, acc, z), obs


def _where(c, a, b):
    return jax.tree.map(lambda x, y: jnp.where(c, x, y), a, b)


class _Carry(NamedTuple):
    z: Any
    k: Any  # steps taken
    t: Any
    status: Any
    metrics: Metrics
    prev: Any  # (V2, tau_v) at the start of the last valid step


def _all_finite(tree):
    leaves = jax.tree_util.tree_leaves(tree)
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in leaves]))


def _metric_inputs(out: ControlOutput):
    """The controller signals that the metrics and checks read (the rest of the
    output is only computed where it is saved)."""
    return (out.x_e, out.y_e, out.psi_e, out.beta, out.tau_u, out.tau_v, out.tau_r, out.V2,
            out.v_t)


def _init_metrics(obs: _Obs) -> Metrics:
    zero = jnp.zeros_like(obs.out.V2)
    return Metrics(*([zero] * 13), zero, obs.out.V2, zero, zero)


def _accumulate(m: Metrics, o: _Obs, prev, dt, valid) -> Metrics:
    out = o.out
    sq = lambda a: a * a
    new = Metrics(
        m.ise_x_e + dt * sq(out.x_e),
        m.ise_y_e + dt * sq(out.y_e),
        m.ise_psi_e + dt * sq(out.psi_e),
        m.iae_x_e + dt * jnp.abs(out.x_e),
        m.iae_y_e + dt * jnp.abs(out.y_e),
        m.iae_psi_e + dt * jnp.abs(out.psi_e),
        m.effort_u + dt * sq(out.tau_u),
        m.effort_v + dt * sq(out.tau_v),
        m.effort_r + dt * sq(out.tau_r),
        jnp.maximum(m.max_abs_beta, jnp.abs(out.beta)),
        jnp.maximum(m.max_abs_tau_u, jnp.abs(out.tau_u)),
        jnp.maximum(m.max_abs_tau_v, jnp.abs(out.tau_v)),
        jnp.maximum(m.max_abs_tau_r, jnp.abs(out.tau_r)),
        jnp.maximum(m.max_dV2, out.V2 - prev[0]),
        m.V2_0,
        jnp.maximum(m.max_dtau_v, jnp.abs(out.tau_v - prev[1]) / dt),
        jnp.where(jnp.abs(out.y_e) >= 0.1, o.t + dt, m.t_settle),
    )
    return _where(valid, new, m)


def _step(carry: _Carry, rhs, sc, dt, max_error, z_safe):
    ok = carry.status == 0
    z_in = _where(ok, carry.z, z_safe)  # double where: never step a diverged state
    z_new, obs = _rk4(rhs, carry.t, z_in, dt)
    out = obs.out
    reason = jnp.select(
        [
            ~_all_finite((z_new, _metric_inputs(out))),
            (jnp.abs(out.x_e) > max_error) | (jnp.abs(out.y_e) > max_error),
            z_new[0].u <= 0,
            dt * (sc.gains.k2 + jnp.abs(out.y_e) * out.v_t) > RK4_STABILITY,
        ],
        [1, 2, 3, 4],
        0,
    ).astype(jnp.int32)
    valid = ok & (reason == 0)
    # the metrics see the state at the step start of valid steps only
    metrics = _accumulate(carry.metrics, obs, carry.prev, dt, valid)
    new = _Carry(
        z=_where(valid, z_new, carry.z),
        k=jnp.where(valid, carry.k + 1, carry.k),
        t=jnp.where(valid, (carry.k + 1).astype(dt.dtype) * dt, carry.t),
        status=jnp.where(ok, reason, carry.status),
        metrics=metrics,
        prev=_where(valid, (out.V2, out.tau_v), carry.prev),
    )
    return new, obs


def _trajectory(o: _Obs) -> Trajectory:
    q, out, (tu, tv, tr) = o.q, o.out, o.tau_act
    return Trajectory(
        o.t, q.x, q.y, q.psi, q.u, q.v, q.r, q.s, q.eta, out.x_e, out.y_e, out.psi_e,
        out.psi_los, out.beta, out.s_dot, out.r_d, out.tau_u, out.tau_v, out.tau_r, out.f,
        out.V2, out.psi_los_dot, out.beta_dot, out.r_d_dot, out.s_ddot, out.V2_dot, tu, tv, tr,
    )


@partial(jax.jit, static_argnames=("n_steps", "save_every", "mode", "checkpoint", "derivatives"))
def _solve(sc, plant, dt, max_error, *, n_steps, save_every, mode, checkpoint, derivatives):
    q0 = sc.initial
    z0 = (q0, plant.init(q0))
    t0 = jnp.zeros_like(dt)
    rhs = partial(closed_loop_rhs, sc=sc, plant=plant, mode=mode, derivatives=derivatives)
    _, obs0 = rhs(t0, z0)
    carry = _Carry(z0, jnp.int32(0), t0, jnp.int32(0), _init_metrics(obs0),
                   (obs0.out.V2, obs0.out.tau_v))
    step = partial(_step, rhs=rhs, sc=sc, dt=dt, max_error=max_error, z_safe=z0)
    if checkpoint:
        step = jax.checkpoint(step, prevent_cse=False)

    def run(c, n):
        return jax.lax.scan(lambda c_, _: (step(c_)[0], None), c, None, length=n)[0]

    if save_every is None:
        carry = run(carry, n_steps)
        traj = None
    else:
        # Save the state at the end of each chunk and evaluate the controller's
        # signals there afterwards: emitting per-step outputs from inside the loop
        # was measured 3x slower than this on CPU.
        def chunk(c, _):
            c = run(c, save_every)
            return c, c.z

        carry, zs = jax.lax.scan(chunk, carry, None, length=n_steps // save_every)
        zs = jax.tree.map(lambda a, b: jnp.concatenate([a[None], b]), z0, zs)
        ts = jnp.arange(n_steps // save_every + 1).astype(dt.dtype) * (save_every * dt)
        obs = jax.vmap(lambda t, z: rhs(t, z)[1])(ts, zs)
        traj = _trajectory(obs)
    _, final_obs = rhs(carry.t, carry.z)  # z is valid
    return Solution(traj, carry.z[0], final_obs.out, carry.status, carry.t, carry.metrics)


def cast(tree, dtype):
    """Cast every numeric leaf of ``tree`` (Python numbers included) to ``dtype``.

    Integer leaves become floats too, so that a user's ``Gains(k2=10)`` can be
    differentiated; booleans are left alone.
    """

    def f(x):
        if isinstance(x, (bool, np.bool_)):
            return x
        arr = jnp.asarray(x)
        if jnp.issubdtype(arr.dtype, jnp.number):
            return arr.astype(dtype)
        return arr

    return jax.tree.map(f, tree)


def simulate(scenario: Scenario, options: SimOptions = SimOptions(), plant=None) -> Solution:
    """Run the closed loop of ``scenario`` for ``options.horizon`` seconds.

    Pure and traceable: ``jax.vmap`` over any leaves of ``scenario`` (or of ``plant``)
    batches runs, ``jax.grad`` differentiates the metrics. Concrete inputs are
    validated first (``ValueError`` naming the field).

    Args:
        scenario: the :class:`Scenario` (default: the paper's, Sec. 4).
        options: :class:`SimOptions` (dt, horizon, saving, mode, precision).
        plant: the simulated vehicle, default ``NominalPlant(scenario.vehicle)``: the
            exact model in the loop, as in the paper.

    Returns:
        A :class:`Solution`.

    Example:
        >>> import auvjax as aj
        >>> sol = aj.simulate(aj.paper_scenario(), aj.SimOptions(horizon=10.0))
        >>> sol.status_name()
        'ok'
    """
    n_steps = check_options(options)
    check_scenario(scenario)
    dtype = jnp.dtype(options.precision) if options.precision else jnp.result_type(float)
    check_stiffness(scenario, options.dt)
    if plant is None:
        plant = NominalPlant(scenario.vehicle)
    sc, plant = cast(scenario, dtype), cast(plant, dtype)
    return _solve(
        sc, plant, jnp.asarray(options.dt, dtype), jnp.asarray(options.max_error, dtype),
        n_steps=n_steps, save_every=options.save_every, mode=options.mode,
        checkpoint=options.checkpoint, derivatives=options.derivatives,
    )
