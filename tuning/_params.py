"""The tuned parameters θ and their unconstrained coordinates.

θ is a dict ``name -> array`` (a scalar for a constant, a vector for knot values).
Every tunable quantity of the paper's controller is positive (Table 3 gains k0-k5 and
k_u of (29); the vehicle length L of (6); the speed thresholds 0 < u1 < u2 of (29)),
so the optimiser works on unconstrained real coordinates and the physical values are

=============  ======================================================================
k0..k5, k_u    ``exp(θ)``
L              ``exp(θ)``
u1, u2 both    ``u1 = exp(θ_u1)``, ``u2 = u1 + exp(θ_u2)`` (the gap is positive)
u1 alone       ``u1 = u2 · sigmoid(θ_u1)`` (stays below the fixed u2)
u2 alone       ``u2 = u1 + exp(θ_u2)``
k_i scheduled  ``θ_ki``: K log-ratios at the knot speeds, ``k_i(u) = k_i exp(pchip(θ)(u))``
               (:class:`auvjax.GainSchedule`; ``k_i`` the scenario's constant, 0 = it)
shape          ``θ_shape``: K - 1 reals, ``f_j = cumsum softmax`` (:func:`auvjax.shape_from_increments`)
=============  ======================================================================

A log parameterisation makes Adam's steps relative changes of the gains, which is
what a gain that spans 0.1 (k1, k4) to 10 (k2) needs.

**Schedules.** With ``[tuning] schedule = "speed"`` each tuned gain of
``schedule_gains`` becomes a function of the surge speed on ``knots`` knots spanning
the runs' speeds, from the lowest start speed (``initial.u`` and ``[montecarlo]
u0_min``) to ``u_d + 0.5`` m/s (:func:`schedule_speeds`), starting from the constant.
**Shape.** With ``transition_shape = "spline"`` the transition (29) becomes a monotone
spline on ``shape_knots`` knots, tuned with u1 and u2 (added to the tuned names; k_u,
which the spline does not use, is dropped), starting from the paper's sine.

**Any controller.** For a controller other than the paper's, ``--tune`` names float
fields of its ``default_params(scenario)`` (a NamedTuple); :meth:`ParamSpace.params`
builds the parameters given to ``auvjax.simulate(..., params=)``: ``exp(θ)`` for a
positive default, ``θ`` itself for one <= 0.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from auvjax import (SCHEDULABLE, GainSchedule, Gains, PaperController, increments_from_shape,
                    pchip, shape_from_increments, shape_knots, sine_shape)

__all__ = ["TUNABLE", "DEFAULT_TUNE", "SCHEDULES", "SHAPES", "ParamSpace", "parse_tune",
           "build_space", "schedule_speeds", "controller_names", "sections_of", "to_python",
           "n_params"]

#: Names accepted by ``--tune`` / ``tuning.tune`` for the paper's controller.
TUNABLE = Gains._fields + ("u1", "u2", "L")
#: The default selection: the seven gains of Table 3.
DEFAULT_TUNE = Gains._fields
_GAINS = DEFAULT_TUNE
#: ``[tuning] schedule`` and ``transition_shape`` choices.
SCHEDULES = ("none", "speed")
SHAPES = ("sine", "spline")
#: Margin of the schedule's top knot above u_d [m/s].
SPEED_MARGIN = 0.5


def controller_names(controller, scenario) -> tuple:
    """The float parameter names ``--tune`` accepts for ``controller`` (None or the
    paper's: :data:`TUNABLE`; otherwise the scalar float fields of its default params)."""
    if controller is None or isinstance(controller, PaperController):
        return TUNABLE
    p = controller.default_params(scenario)
    if not hasattr(p, "_fields"):
        raise ValueError(f"tuning.tune: the parameters of {controller!r} are not a NamedTuple "
                         "of floats; nothing to tune by name")
    return tuple(f for f in p._fields
                 if np.ndim(getattr(p, f)) == 0 and np.asarray(getattr(p, f)).dtype.kind == "f"
                 or isinstance(getattr(p, f), float))


def parse_tune(spec, valid: tuple = TUNABLE) -> tuple:
    """Parse ``"k1,k2,..."`` (or a list of names) into a tuple in ``valid`` order.

    Raises ``ValueError`` naming ``tuning.tune`` for unknown, repeated or no names.
    """
    if isinstance(spec, str):
        names = [n.strip() for n in spec.split(",") if n.strip()]
    else:
        names = [str(n).strip() for n in spec]
    if not names:
        raise ValueError(f"tuning.tune: no parameter to tune in {spec!r}; choose among "
                         f"{', '.join(valid)}")
    bad = [n for n in names if n not in valid]
    if bad:
        raise ValueError(f"tuning.tune: unknown parameter {bad[0]!r}; valid names: "
                         f"{', '.join(valid)}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"tuning.tune: parameter {dup[0]!r} is listed twice")
    return tuple(n for n in valid if n in names)


def schedule_speeds(sc, mc: dict | None, knots: int) -> tuple:
    """``knots`` uniform knot speeds [m/s] from the lowest start speed (``initial.u``,
    and ``u0_min`` of the ``[montecarlo]`` section ``mc``) to ``u_d + 0.5``."""
    lo = float(np.min(np.asarray(sc.initial.u)))
    if mc:
        lo = min(lo, float(mc.get("u0_min", lo)))
    hi = float(np.max(np.asarray(sc.reference.u_d))) + SPEED_MARGIN
    return tuple(float(x) for x in np.linspace(lo, hi, knots))


def _get(sc, name):
    if name in _GAINS:
        return getattr(sc.gains, name)
    if name in ("u1", "u2"):
        return getattr(sc.transition, name)
    return sc.vehicle.L


def _logit(p):
    return np.log(p) - np.log1p(-p)


class ParamSpace(NamedTuple):
    """The map between unconstrained ``θ`` (a dict name -> array) and a scenario (and,
    for another controller, its parameters). Hashable: the compiled cost is cached by it.

    Attributes:
        names: the scalar tuned names (:data:`TUNABLE` order, or the controller's).
        scheduled: gains tuned as speed schedules (each θ entry of shape (K,)).
        speeds: the schedule's knot speeds [m/s] (a tuple of floats).
        shape_knots: > 0: the spline transition with this many knots is tuned
            (θ["shape"] of shape (K - 1,)); 0: the scenario's transition.
        linear: controller parameters tuned in plain (not log) coordinates.
        generic: names are fields of the controller's ``default_params``.
    """

    names: tuple
    scheduled: tuple = ()
    speeds: tuple = ()
    shape_knots: int = 0
    linear: tuple = ()
    generic: bool = False

    def arrays(self, theta) -> dict:
        """θ as float64 NumPy arrays (0-d for scalars), e.g. from the lists of a
        :class:`tuning.TuneResult` or gains.json: the structure :meth:`to_theta` gives,
        so the compiled cost is reused."""
        return {k: np.asarray(theta[k], dtype=np.float64) for k in self.keys}

    @property
    def keys(self) -> tuple:
        """Every key of θ, in order: scalars, schedules, ``"shape"``."""
        return self.names + self.scheduled + (("shape",) if self.shape_knots else ())

    def to_theta(self, sc, controller=None) -> dict:
        """``θ`` of the values in scenario ``sc`` (concrete, float64). A scheduled gain
        starts from the scenario's schedule (resampled at :attr:`speeds`) or constant;
        the shape from the scenario's spline (resampled) or the paper's sine."""
        if self.generic:
            p = controller.default_params(sc)
            th = {}
            for n in self.names:
                v = float(getattr(p, n))
                th[n] = np.float64(v if n in self.linear else np.log(v))
            return th
        vals = {n: float(_get(sc, n)) for n in self.names}
        th = {}
        for n, v in vals.items():
            if v <= 0:
                raise ValueError(f"{n} must be > 0 to be tuned, got {v!r}")
            if n == "u1" and "u2" not in self.names:
                th[n] = np.float64(_logit(v / float(sc.transition.u2)))
            elif n == "u2":
                th[n] = np.float64(np.log(v - float(sc.transition.u1)))
            else:
                th[n] = np.float64(np.log(v))
        old = sc.schedule
        for n in self.scheduled:
            if old is not None and n in old.log_ratio:
                z = pchip(jnp.asarray(old.speeds), jnp.asarray(old.log_ratio[n]),
                          jnp.asarray(self.speeds))
                th[n] = np.asarray(z, dtype=np.float64)
            else:
                th[n] = np.zeros(len(self.speeds))
        if self.shape_knots:
            tr = sc.transition
            u1, u2 = float(tr.u1), float(tr.u2)
            if tr.shape is None:
                f = sine_shape(u1, u2, self.shape_knots)
            else:
                old_k = shape_knots(u1, u2, len(tr.shape))
                f = np.asarray(pchip(old_k, jnp.asarray(tr.shape),
                                     shape_knots(u1, u2, self.shape_knots)))
            th["shape"] = np.asarray(increments_from_shape(f), dtype=np.float64)
        return th

    def values(self, theta, sc) -> dict:
        """Physical values ``{name: value}`` of ``θ`` (``sc`` supplies the fixed ones):
        scalars, the knot values ``k_i(u_j)`` of each schedule, and the knot values
        f_j of the shape."""
        out = {}
        for n in self.names:
            t = theta[n]
            if self.generic:
                out[n] = t if n in self.linear else jnp.exp(t)
            elif n == "u1" and "u2" not in self.names:
                out[n] = sc.transition.u2 * jax.nn.sigmoid(t)
            elif n == "u2":
                u1 = out["u1"] if "u1" in out else sc.transition.u1
                out[n] = u1 + jnp.exp(t)
            else:
                out[n] = jnp.exp(t)
        for n in self.scheduled:
            out[n] = out.get(n, getattr(sc.gains, n)) * jnp.exp(jnp.asarray(theta[n]))
        if self.shape_knots:
            out["shape"] = shape_from_increments(jnp.asarray(theta["shape"]))
        return out

    def apply(self, theta, sc):
        """The scenario ``sc`` with the tuned values of ``θ`` substituted (traceable);
        ``sc`` itself for a generic controller (see :meth:`params`)."""
        if self.generic:
            return sc
        v = self.values(theta, sc)
        gains = sc.gains._replace(**{n: v[n] for n in self.names if n in _GAINS})
        tr = sc.transition._replace(**{n: v[n] for n in ("u1", "u2") if n in v})
        if self.shape_knots:
            tr = tr._replace(shape=v["shape"])
        veh = sc.vehicle._replace(L=v["L"]) if "L" in v else sc.vehicle
        schedule = sc.schedule
        if self.scheduled:
            ratio = {} if schedule is None or tuple(schedule.speeds) != self.speeds else dict(
                schedule.log_ratio)
            ratio.update({n: jnp.asarray(theta[n]) for n in self.scheduled})
            schedule = GainSchedule(speeds=jnp.asarray(self.speeds), log_ratio=ratio)
        return sc._replace(gains=gains, transition=tr, vehicle=veh, schedule=schedule)

    def params(self, theta, sc, controller):
        """The controller parameters of ``θ`` for ``auvjax.simulate(..., params=)``;
        None (the controller's default for the scenario :meth:`apply` gives) unless
        the space is generic."""
        if not self.generic:
            return None
        return controller.default_params(sc)._replace(**self.values(theta, sc))


def n_params(space: ParamSpace) -> int:
    """Number of real coordinates of θ."""
    return (len(space.names) + len(space.scheduled) * len(space.speeds)
            + (space.shape_knots - 1 if space.shape_knots else 0))


def build_space(names, sc, *, controller=None, mc=None, schedule="none", knots=8,
                schedule_gains=SCHEDULABLE, transition_shape="sine", shape_knots=8) -> ParamSpace:
    """The :class:`ParamSpace` of a ``[tuning]`` selection (``ValueError`` naming the
    key for bad input, before any tracing).

    Args:
        names: tuned names (already parsed by :func:`parse_tune`).
        sc: the base scenario (knot speeds, the generic controller's defaults).
        controller: the runs' controller (None: the paper's).
        mc: the ``[montecarlo]`` section (lowest start speed of the schedule).
        schedule: ``"none"`` or ``"speed"``; ``knots``: its knot count K >= 2.
        schedule_gains: the gains to schedule (those also in ``names``).
        transition_shape: ``"sine"`` or ``"spline"``; ``shape_knots``: K >= 2.
    """
    paper = controller is None or isinstance(controller, PaperController)
    if schedule not in SCHEDULES:
        raise ValueError(f"tuning.schedule must be one of {', '.join(SCHEDULES)}; "
                         f"got {schedule!r}")
    if transition_shape not in SHAPES:
        raise ValueError(f"tuning.transition_shape must be one of {', '.join(SHAPES)}; "
                         f"got {transition_shape!r}")
    for key, k in (("knots", knots), ("shape_knots", shape_knots)):
        if isinstance(k, bool) or not isinstance(k, int) or k < 2:
            raise ValueError(f"tuning.{key} must be an integer >= 2, got {k!r}")
    if isinstance(schedule_gains, str):
        schedule_gains = tuple(n.strip() for n in schedule_gains.split(",") if n.strip())
    names = tuple(names)
    if schedule == "speed" or transition_shape == "spline":
        if not paper:
            key = "schedule" if schedule == "speed" else "transition_shape"
            raise ValueError(f"tuning.{key}: controller {type(controller).__name__} has no "
                             "speed-scheduled gains k0-k5 or transition (29); only the paper's")
    if not paper:
        p = controller.default_params(sc)
        lin = tuple(n for n in names if not float(getattr(p, n)) > 0)
        return ParamSpace(names=names, linear=lin, generic=True)
    scheduled, speeds = (), ()
    if schedule == "speed":
        bad = [n for n in schedule_gains if n not in SCHEDULABLE]
        if bad:
            raise ValueError(f"tuning.schedule_gains: the controller has no schedulable gain "
                             f"{bad[0]!r}; valid: {', '.join(SCHEDULABLE)}")
        scheduled = tuple(n for n in SCHEDULABLE if n in schedule_gains and n in names)
        if not scheduled:
            raise ValueError(f"tuning.schedule_gains: none of {', '.join(schedule_gains)} is "
                             "tuned (tuning.tune); nothing to schedule")
        speeds = schedule_speeds(sc, mc, knots)
        if not speeds[0] < speeds[-1]:
            raise ValueError(f"tuning.schedule: the speed range {speeds[0]!r}..{speeds[-1]!r} "
                             "m/s is empty")
        names = tuple(n for n in names if n not in scheduled)
    nk = 0
    if transition_shape == "spline":
        u1, u2 = float(sc.transition.u1), float(sc.transition.u2)
        if not 0 < u1 < u2:
            raise ValueError(f"tuning.transition_shape: the spline needs 0 < transition.u1 < "
                             f"transition.u2, got u1={u1!r}, u2={u2!r}")
        nk = shape_knots
        names = tuple(n for n in TUNABLE if (n in names or n in ("u1", "u2")) and n != "k_u")
    return ParamSpace(names=names, scheduled=scheduled, speeds=speeds, shape_knots=nk)


def to_python(tree):
    """Floats and lists of floats of a θ or values dict (JSON-ready)."""
    out = {}
    for k, v in tree.items():
        a = np.asarray(v, dtype=float)
        out[k] = float(a) if a.ndim == 0 else [float(x) for x in a]
    return out


def sections_of(values: dict, sc, space: ParamSpace | None = None) -> dict:
    """``{section: {key: value}}`` for :func:`auvjax.to_toml`: all seven gains
    (tuned or not) in ``[gains]``; u1/u2 (and the spline ``shape``) in
    ``[transition]`` and L in ``[vehicle]`` only when tuned; the schedule in
    ``[schedule]`` (``speeds`` and the knot values of each scheduled gain); a generic
    controller's tuned parameters in ``[controller]``."""
    if space is not None and space.generic:
        return {"controller": {n: float(values[n]) for n in space.names}}
    gains = {n: float(values[n]) if n in values and np.ndim(values[n]) == 0
             else float(getattr(sc.gains, n)) for n in _GAINS}
    out = {"gains": gains}
    tr = {n: float(values[n]) for n in ("u1", "u2") if n in values}
    if "shape" in values:
        tr["shape"] = [float(x) for x in np.asarray(values["shape"])]
    if tr:
        out["transition"] = tr
    if "L" in values:
        out["vehicle"] = {"L": float(values["L"])}
    if space is not None and space.scheduled:
        out["schedule"] = {"speeds": list(space.speeds),
                           **{n: [float(x) for x in np.asarray(values[n])]
                              for n in space.scheduled}}
    return out
