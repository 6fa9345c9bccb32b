"""Validation of user input, before tracing.

Each check names the field as ``section.key`` (the config's spelling) and the value.
Values that are JAX tracers (inside ``jit``, ``vmap`` or ``grad``) are skipped: checks
are for the boundary, where values are concrete.
"""

from __future__ import annotations

import jax
import numpy as np

from ._errors import ConfigError

__all__ = ["check_scenario", "check_masses", "concrete", "MASSES"]

#: The masses of (3) that must be positive: ``(property, rigid-body term, added mass)``,
#: ``property = term - added mass``.
MASSES = (("m_u", "m", "X_udot"), ("m_v", "m", "Y_vdot"), ("m_r", "I_z", "N_rdot"))


def concrete(x):
    """``x`` as a NumPy array, or ``None`` for a tracer or a non-numeric leaf."""
    if isinstance(x, jax.core.Tracer):
        return None
    arr = np.asarray(x)
    if arr.dtype.kind not in "fiub":
        return None
    return arr


def _finite(name, x):
    arr = concrete(x)
    if arr is not None and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {_fmt(arr)}")
    return arr


def _fmt(arr):
    arr = np.asarray(arr)
    return repr(float(arr)) if arr.ndim == 0 else np.array2string(arr, threshold=6)


def _positive(name, x):
    arr = _finite(name, x)
    if arr is not None and not np.all(arr > 0):
        raise ValueError(f"{name} must be > 0, got {_fmt(arr)}")


def check_masses(vp, where: str = "vehicle", hint: str = "") -> None:
    """Raise :class:`auvjax.ConfigError` unless the masses (3) of the Table 1 ``vp`` are
    positive: ``m``, ``m_u = m - X_udot``, ``m_v = m - Y_vdot``, ``m_r = I_z - N_rdot``.
    ``where`` names the vehicle in the message (``vehicle``, ``plant``, ...)."""
    m = concrete(vp.m)
    if m is not None and not np.all(m > 0):
        raise ConfigError(f"{where}.m must be > 0, got {_fmt(m)}{hint}")
    for key, a, b in MASSES:
        val = concrete(getattr(vp, key))
        if val is not None and not np.all(val > 0):
            raise ConfigError(f"{where}: {key} = {a} - {b} must be > 0, got {_fmt(val)}{hint}")


def check_scenario(sc) -> None:
    """Raise ``ValueError`` for an invalid :class:`auvjax.Scenario` (concrete leaves)."""
    for group in ("vehicle", "gains", "transition", "reference", "initial"):
        nt = getattr(sc, group)
        for key, val in zip(nt._fields, nt):
            _finite(f"{group}.{key}", val)
    for key, val in zip(sc.gains._fields, sc.gains):
        _positive(f"gains.{key}", val)
    vp = sc.vehicle
    for key in ("I_z", "L"):
        _positive(f"vehicle.{key}", getattr(vp, key))
    check_masses(vp)
    m_u, m_v = concrete(vp.m_u), concrete(vp.m_v)
    if m_u is not None and m_v is not None and not np.all(m_u < m_v):
        raise ValueError(
            "vehicle: condition (20) m_u < m_v is violated: m_u = m - X_udot = "
            f"{_fmt(m_u)}, m_v = m - Y_vdot = {_fmt(m_v)} (need X_udot > Y_vdot)"
        )
    u1 = concrete(sc.transition.u1)
    u2 = concrete(sc.transition.u2)
    _positive("transition.u1", sc.transition.u1)
    if u1 is not None and u2 is not None and not np.all(u1 < u2):
        raise ValueError(f"transition.u1 must be < transition.u2, got u1={_fmt(u1)}, u2={_fmt(u2)}")
    _check_shape(sc.transition)
    _check_schedule(getattr(sc, "schedule", None))
    _positive("reference.u_d", sc.reference.u_d)
    u0 = concrete(sc.initial.u)
    if u0 is not None and not np.all(u0 > 0):
        raise ValueError(f"initial.u must be > 0 (the laws assume u > 0), got {_fmt(u0)}")
    eps = _finite("path.abs_eps", sc.abs_eps)
    if eps is not None and not np.all(eps >= 0):
        raise ValueError(f"path.abs_eps must be >= 0, got {_fmt(eps)}")
    leaves = jax.tree_util.tree_leaves(sc.path)
    for leaf in leaves:
        _finite("path", leaf)


def _check_shape(tr) -> None:
    """A spline transition (``Transition.shape``): >= 2 values, 0 to 1, increasing."""
    shape = None if tr.shape is None else concrete(tr.shape)
    if shape is None:
        return
    if shape.ndim != 1 or shape.shape[0] < 2:
        raise ValueError(f"transition.shape needs >= 2 knot values, got {_fmt(shape)}")
    if shape[0] != 0.0 or shape[-1] != 1.0 or not np.all(np.diff(shape) > 0):
        raise ValueError("transition.shape must increase strictly from 0 to 1, got "
                         f"{_fmt(shape)}")


def _check_schedule(sch) -> None:
    """A speed schedule (:class:`auvjax.GainSchedule`): >= 2 increasing knot speeds and
    one finite log-ratio per knot for each gain of k0-k5."""
    if sch is None:
        return
    speeds = concrete(sch.speeds)
    if speeds is None:
        return
    if speeds.ndim != 1 or speeds.shape[0] < 2 or not np.all(np.diff(speeds) > 0):
        raise ValueError("schedule.speeds must be >= 2 strictly increasing speeds, got "
                         f"{_fmt(speeds)}")
    for name, z in sch.log_ratio.items():
        if name not in ("k0", "k1", "k2", "k3", "k4", "k5"):
            raise ValueError(f"schedule.{name}: no such schedulable gain (k0..k5)")
        zc = _finite(f"schedule.{name}", z)
        if zc is not None and zc.shape != speeds.shape:
            raise ValueError(f"schedule.{name} needs one value per speed "
                             f"({speeds.shape[0]}), got shape {zc.shape}")
