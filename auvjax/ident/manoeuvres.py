"""Standard trials (ITTC style) that produce logs in the format of :mod:`auvjax.ident.logs`.

The vehicle is fully actuated (surge force, tunnel-thruster sway force, yaw torque), so
a "rudder angle" of the ship trials is a yaw torque here. Kinds (``T`` the duration,
every trial starts at ``psi = 0`` and surge speed ``u0``):

``speed-steps``
    ``tau_u`` stepped through ``(0.3, 1, 2, 0.6) * tau_u`` in four equal parts; no
    sway force or torque (surge only: ``m_u, X_u, X_uu``).
``turning-circle``
    ``tau_u`` throughout; ``tau_r`` from ``0.1 T`` on (a straight approach first).
``zigzag-10``, ``zigzag-20``
    ``tau_u`` throughout; from ``0.1 T`` ``tau_r = +tau_r`` until the heading has turned
    by +10 deg (20 deg), then ``-tau_r`` until it is -10 deg (-20 deg), and so on: the
    ITTC zig-zag, the switch decided at each log row from the heading at that row.
``prbs``
    a pseudo-random binary sequence on every channel: ``tau_u (1 +- 0.5)``,
    ``+-tau_v``, ``+-tau_r``, each level held for a random whole number (1 to 8) of
    ``prbs_period`` (seeded).

The forces are decided at each log row and held until the next (zero-order hold, the
log's convention), and the plant is integrated by :func:`auvjax.ident.model.propagate`'s
RK4 (``n_sub`` steps per row). Under a controller (:func:`run_manoeuvre` with
``controller``), the forces are the controller's command at each row plus the trial's
excitation (the signal above, without the surge mean), the controller's own state
advanced by Euler over the row: a closed-loop trial. Sensor noise and biases are added
after the run (:func:`add_noise`, per column, seeded).
"""

from __future__ import annotations

import math
from functools import partial
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import check_seed
from .._errors import ConfigError
from .._state import State
from ..plants.base import check_is_plant
from .logs import COLUMNS, STATE_COLUMNS, Log, make_log
from .model import hold_step

__all__ = ["KINDS", "Manoeuvre", "check_manoeuvre", "run_manoeuvre", "add_noise", "select_columns"]

KINDS = ("speed-steps", "turning-circle", "zigzag-10", "zigzag-20", "prbs")


class Manoeuvre(NamedTuple):
    """A trial's design (SI units).

    Attributes:
        kind: one of :data:`KINDS`.
        duration: length of the trial [s]. dt: log period [s]. n_sub: RK4 steps per row.
        u0: initial surge speed [m/s]. tau_u: surge force [N]. tau_v: sway force
        amplitude of ``prbs`` [N]. tau_r: yaw torque ("rudder") [N m].
        prbs_period: the PRBS clock [s]. seed: the PRBS seed.
    """

    kind: str = "turning-circle"
    duration: float = 30.0
    dt: float = 0.1
    n_sub: int = 10
    u0: float = 0.8
    tau_u: float = 150.0
    tau_v: float = 40.0
    tau_r: float = 20.0
    prbs_period: float = 1.0
    seed: int = 0


def check_manoeuvre(m: Manoeuvre) -> int:
    """The number of log rows of ``m``; :class:`auvjax.ConfigError` naming the key of a
    bad field."""
    if m.kind not in KINDS:
        raise ConfigError(f"--kind must be one of {', '.join(KINDS)}; got {m.kind!r}")
    for k in ("duration", "dt", "prbs_period"):
        v = getattr(m, k)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ConfigError(f"manoeuvre.{k} must be > 0 [s], got {v!r}")
    check_seed("manoeuvre.seed", m.seed)
    if not (isinstance(m.n_sub, int) and m.n_sub >= 1):
        raise ConfigError(f"manoeuvre.n_sub must be an integer >= 1, got {m.n_sub!r}")
    for k in ("u0", "tau_u", "tau_v", "tau_r"):
        if not math.isfinite(getattr(m, k)):
            raise ConfigError(f"manoeuvre.{k} must be finite, got {getattr(m, k)!r}")
    n = int(round(m.duration / m.dt))
    if n < 2:
        raise ConfigError(f"manoeuvre.duration ({m.duration!r} s) must be at least 2 rows of "
                          f"dt = {m.dt!r} s")
    return n


def _open_loop(m: Manoeuvre, n: int) -> np.ndarray:
    """``(n, 3)`` open-loop forces at the rows (zig-zag: the torque's magnitude)."""
    t = np.arange(n) * m.dt
    tau = np.zeros((n, 3))
    tau[:, 0] = m.tau_u
    on = t >= 0.1 * m.duration
    if m.kind == "speed-steps":
        tau[:, 0] = m.tau_u * np.array([0.3, 1.0, 2.0, 0.6])[np.minimum(
            (4 * t / m.duration).astype(int), 3)]
    elif m.kind in ("turning-circle", "zigzag-10", "zigzag-20"):
        tau[:, 2] = np.where(on, m.tau_r, 0.0)
    else:  # prbs
        rng = np.random.default_rng(m.seed)
        clock = max(1, int(round(m.prbs_period / m.dt)))
        for j, (mean, amp) in enumerate([(m.tau_u, 0.5 * m.tau_u), (0.0, m.tau_v),
                                         (0.0, m.tau_r)]):
            levels, k = np.empty(n), 0
            sign = rng.choice([-1.0, 1.0])
            while k < n:
                hold = clock * int(rng.integers(1, 9))
                levels[k:k + hold] = mean + sign * amp
                sign, k = -sign, k + hold
            tau[:, j] = levels
    return tau


def _trial(f, q0, ps0, cs0, table, dt, n_sub, angle, ctrl):
    """The scan over rows: decide the force at each row, hold it over the row
    (zig-zag: the torque reversed at +-``angle`` of heading; ``inf`` for the others)."""

    def row(carry, k):
        q, ps, cs, sign = carry
        t = k * dt
        sign = jnp.where(q.psi >= angle, -1.0, jnp.where(q.psi <= -angle, 1.0, sign))
        base = table[k].at[2].multiply(sign)
        if ctrl is None:
            tau, cs_next = base, cs
        else:
            out = ctrl(t, q, cs)
            tau = base + jnp.stack([out.tau_u, out.tau_v, out.tau_r])
            cs_next = jax.tree.map(lambda a, d: a + dt * d, cs, out.state_dot)
        q1, ps1 = hold_step(f, t, t + dt, (q, ps), tau, n_sub)
        return (q1, ps1, cs_next, sign), (q, tau)

    return jax.lax.scan(row, (q0, ps0, cs0, jnp.ones_like(dt)), jnp.arange(table.shape[0]))[1]


def _plant_field(plant):
    """The trial's vector field ``f(t, (q, plant_state), tau)`` on ``plant``."""

    def f(t, z, tau):
        q, ps = z
        body, ps_dot, _ = plant.rhs(t, q, ps, (tau[0], tau[1], tau[2]))
        zero = jnp.zeros_like(q.x)
        return State(*body, zero, zero), ps_dot

    return f


@partial(jax.jit, static_argnames=("n_sub",))
def _open_loop_trial(plant, q0, table, dt, angle, n_sub):
    """An open-loop trial, one compiled program for every kind on plants of one type
    (the plant, the forces and the zig-zag angle are arguments, not constants)."""
    return _trial(_plant_field(plant), q0, plant.init(q0), (), table, dt, n_sub, angle, None)


def run_manoeuvre(m: Manoeuvre, plant, controller=None, scenario=None, params=None) -> Log:
    """Run the trial ``m`` on ``plant`` (any :class:`auvjax.Plant`), open loop or under
    ``controller`` (with its ``scenario``, whose path it follows, and ``params``), and
    return the noiseless :class:`Log` of every column."""
    n = check_manoeuvre(m)
    check_is_plant(plant)
    plant.check(m.dt / m.n_sub)
    table = _open_loop(m, n)
    if controller is not None:
        table[:, 0] -= m.tau_u  # the controller sets the speed; the trial adds excitation
        table[:, 0] *= 1.0 if m.kind == "prbs" else 0.0
        q0 = scenario.initial
    else:
        q0 = State(*(0.0,) * 3, m.u0, *(0.0,) * 4)
    q0 = jax.tree.map(lambda a: jnp.asarray(a, jnp.float64), q0)
    angle = jnp.float64({"zigzag-10": math.radians(10.0),
                         "zigzag-20": math.radians(20.0)}.get(m.kind, math.inf))
    dt = jnp.float64(m.dt)
    if controller is None:
        qs, tau = _open_loop_trial(plant, q0, jnp.asarray(table), dt, angle, m.n_sub)
    else:
        params = controller.default_params(scenario) if params is None else params
        cs0 = controller.init(q0, params)

        def ctrl(t, q, cs):
            return controller(t, q, cs, scenario.path, params,
                              lateral_lost=plant.lateral_lost(t))

        run = jax.jit(lambda table: _trial(_plant_field(plant), q0, plant.init(q0), cs0, table,
                                           dt, m.n_sub, angle, ctrl))
        qs, tau = run(jnp.asarray(table))
    state = np.stack([np.asarray(getattr(qs, c)) for c in STATE_COLUMNS], axis=1)
    if not np.all(np.isfinite(state)):
        raise ConfigError(f"manoeuvre {m.kind!r}: the run diverged (non-finite state); "
                          "lower tau_u/tau_v/tau_r or the duration")
    cols = {"t": np.arange(n) * m.dt, **{c: state[:, i] for i, c in enumerate(STATE_COLUMNS)},
            "tau_u": np.asarray(tau[:, 0]), "tau_v": np.asarray(tau[:, 1]),
            "tau_r": np.asarray(tau[:, 2])}
    return make_log(cols, name=m.kind)


def add_noise(log: Log, sigma: dict, seed: int = 0, bias=None) -> Log:
    """``log`` with independent Gaussian noise of standard deviation ``sigma[col]`` added
    to each named state column (units of the column), drawn from ``seed``, and the
    constant sensor bias ``bias[col]`` (``measured = true + bias + noise``)."""
    bias = bias or {}
    for opt, vals, ok in (("--noise", sigma, lambda s: s >= 0), ("--bias", bias, lambda s: True)):
        for c, s in vals.items():
            if c not in STATE_COLUMNS:
                raise ConfigError(f"{opt}: {c!r} is not a state column ({', '.join(STATE_COLUMNS)})")
            if not (math.isfinite(s) and ok(s)):
                raise ConfigError(f"{opt} {c}: must be finite"
                                  + (" and >= 0" if opt == "--noise" else "") + f", got {s!r}")
    rng = np.random.default_rng(seed)
    state = log.state.copy()
    for i, c in enumerate(STATE_COLUMNS):
        e = rng.standard_normal(len(log.t))  # drawn for every column: one seed, one stream
        state[:, i] = state[:, i] + sigma.get(c, 0.0) * e + bias.get(c, 0.0)
    return log._replace(state=state)


def select_columns(log: Log, keep) -> Log:
    """``log`` with only the state columns named in ``keep`` measured (the others become
    unmeasured; ``t`` and the forces, which were applied, are always kept)."""
    keep = set(keep)
    bad = [c for c in keep if c not in COLUMNS]
    if bad:
        raise ConfigError(f"--columns: unknown column {bad[0]!r} (columns: {', '.join(COLUMNS)})")
    if not keep & set(STATE_COLUMNS):
        raise ConfigError("--columns: keep at least one state column")
    state = log.state.copy()
    for i, c in enumerate(STATE_COLUMNS):
        if c not in keep:
            state[:, i] = np.nan
    return log._replace(state=state)
