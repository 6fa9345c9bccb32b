"""Validation of user input, before tracing.

Each check names the field as ``section.key`` (the config's spelling) and the value.
Values that are JAX tracers (inside ``jit``, ``vmap`` or ``grad``) are skipped: checks
are for the boundary, where values are concrete.
"""

from __future__ import annotations

import math

import jax
import numpy as np

from ._errors import ConfigError

__all__ = ["check_scenario", "check_masses", "check_value", "concrete", "require_finite",
           "require_positive", "fmt_array", "MASSES", "MAX_SEED", "check_seed"]

#: The masses of (3) that must be positive: ``(property, rigid-body term, added mass)``,
#: ``property = term - added mass``.
MASSES = (("m_u", "m", "X_udot"), ("m_v", "m", "Y_vdot"), ("m_r", "I_z", "N_rdot"))

#: The largest seed: ``jax.random.key`` takes a signed 64-bit integer.
MAX_SEED = 2**63 - 1


def check_seed(name: str, seed) -> None:
    """:class:`auvjax.ConfigError` naming ``name`` unless ``seed`` is an integer in
    ``[0, MAX_SEED]`` (every seed of a batch, a tune or a manoeuvre)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise ConfigError(f"{name} must be an integer, got {seed!r}")
    if not 0 <= int(seed) <= MAX_SEED:
        raise ConfigError(f"{name} must be in [0, 2^63 - 1 = {MAX_SEED}], got {seed}")


def concrete(x):
    """``x`` as a NumPy array, or ``None`` for a tracer or a non-numeric leaf."""
    if isinstance(x, jax.core.Tracer):
        return None
    arr = np.asarray(x)
    if arr.dtype.kind not in "fiub":
        return None
    return arr


def require_finite(name, x):
    """``x`` as a NumPy array (``None`` for a tracer); ``ValueError`` naming ``name`` if
    it is not finite."""
    arr = concrete(x)
    if arr is not None and not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {fmt_array(arr)}")
    return arr


def fmt_array(arr):
    """A value for an error message: a float, or a short array."""
    arr = np.asarray(arr)
    return repr(float(arr)) if arr.ndim == 0 else np.array2string(arr, threshold=6)


def require_positive(name, x):
    """``ValueError`` naming ``name`` unless the concrete ``x`` is finite and > 0."""
    arr = require_finite(name, x)
    if arr is not None and not np.all(arr > 0):
        raise ValueError(f"{name} must be > 0, got {fmt_array(arr)}")


def check_masses(vp, where: str = "vehicle", hint: str = "") -> None:
    """Raise :class:`auvjax.ConfigError` unless the masses (3) of the Table 1 ``vp`` are
    positive: ``m``, ``m_u = m - X_udot``, ``m_v = m - Y_vdot``, ``m_r = I_z - N_rdot``.
    ``where`` names the vehicle in the message (``vehicle``, ``plant``, ...)."""
    m = concrete(vp.m)
    if m is not None and not np.all(m > 0):
        raise ConfigError(f"{where}.m must be > 0, got {fmt_array(m)}{hint}")
    for key, a, b in MASSES:
        val = concrete(getattr(vp, key))
        if val is not None and not np.all(val > 0):
            raise ConfigError(f"{where}: {key} = {a} - {b} must be > 0, got {fmt_array(val)}{hint}")


def check_scenario(sc) -> None:
    """Raise ``ValueError`` for an invalid :class:`auvjax.Scenario` (concrete leaves):
    the world only -- the vehicle (finite, I_z, L and the masses (3) positive), the
    initial state (finite, u > 0) and the path (finite). A controller checks its own
    parameters (:meth:`auvjax.Controller.check`)."""
    for group in ("vehicle", "initial"):
        nt = getattr(sc, group)
        for key, val in zip(nt._fields, nt):
            require_finite(f"{group}.{key}", val)
    vp = sc.vehicle
    for key in ("I_z", "L"):
        require_positive(f"vehicle.{key}", getattr(vp, key))
    check_masses(vp)
    u0 = concrete(sc.initial.u)
    if u0 is not None and not np.all(u0 > 0):
        raise ValueError(f"initial.u must be > 0 (the laws assume u > 0), got {fmt_array(u0)}")
    for leaf in jax.tree_util.tree_leaves(sc.path):
        require_finite("path", leaf)


def check_value(section, key, value, kind):
    """``value`` of the config key ``section.key`` checked against its ``kind`` (the
    kinds of :data:`auvjax.SCHEMA`: float, int, int? (or "none"), str, bool,
    choice:a|b|c, floats, floats0 (may be empty), points); :class:`auvjax.ConfigError`
    naming the key otherwise. Returns the value (ints given for floats as floats)."""
    name = f"{section}.{key}"
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{name}: expected a number, got {value!r} ({type(value).__name__})")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{name} must be finite, got {value!r}")
        return value
    if kind == "int" or kind == "int?":
        if kind == "int?" and (value is None or (isinstance(value, str) and value.lower() == "none")):
            return None
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{name}: expected an integer, got {value!r} ({type(value).__name__})")
        return value
    if kind == "str":
        if not isinstance(value, str):
            raise ConfigError(f"{name}: expected a string, got {value!r}")
        return value
    if kind == "bool":
        if not isinstance(value, bool):
            raise ConfigError(f"{name}: expected true or false, got {value!r}")
        return value
    if kind.startswith("choice:"):
        choices = kind[len("choice:"):].split("|")
        if value not in choices:
            raise ConfigError(f"{name} must be one of {', '.join(choices)}; got {value!r}")
        return value
    if kind == "floats0" and isinstance(value, list) and not value:
        return []
    if kind in ("floats", "floats0"):
        if not isinstance(value, list) or not value:
            raise ConfigError(f"{name}: expected a non-empty list of numbers, got {value!r}")
        return [check_value(section, f"{key}[{i}]", v, "float") for i, v in enumerate(value)]
    if kind == "points":
        if not isinstance(value, list) or not all(isinstance(p, list) and len(p) == 2 for p in value):
            raise ConfigError(f"{name}: expected a list of [x, y] pairs, got {value!r}")
        return [[check_value(section, f"{key}[{i}]", c, "float") for c in p]
                for i, p in enumerate(value)]
    raise AssertionError(kind)
