"""The parameters a fit can estimate, by name, and the coordinates it fits them in.

Three kinds (``--free`` names them, comma separated):

Table 1 parameters
    the fields of :class:`auvjax.VehicleParams` (``"X_u"``, or ``"vehicle.X_u"``: the
    tuner's leaf path), in their units. Fitted as ``p = sign * exp(theta)`` with the
    sign of the start value: the masses and inertia stay positive and the added masses
    and damping derivatives negative (positive added mass and damping), as the physics
    requires. A Jacobian column is then a relative sensitivity.
The current
    ``"current"`` (both components) or ``"current.V_x"``, ``"current.V_y"``: a constant,
    irrotational current, its inertial components [m/s] (the steady case of
    :class:`auvjax.Current`; the equations are :class:`auvjax.RealisticPlant`'s).
    Fitted as ``p = CURRENT_SCALE * theta`` from 0 (components, not speed and direction,
    whose derivatives are undefined at rest).
Sensor biases
    ``"bias.<column>"`` for a state column (``bias.psi``, ``bias.u``, ...): a constant
    added to every sample of that column, in its units (``measured = true + b``).
    Fitted as ``p = sigma_col * theta`` from 0, with ``sigma_col`` the column's stated
    standard deviation.

For the last two kinds the coordinate's unit (``CURRENT_SCALE``, ``sigma_col``) is what
:mod:`auvjax.ident.report` measures a standard error against.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from .._errors import ConfigError
from .._tree import get_leaf, set_leaf
from .._vehicle import TABLE1, VehicleParams
from .logs import STATE_COLUMNS

__all__ = ["CURRENT", "BIASES", "CURRENT_SCALE", "parse_free", "is_table1", "scales",
           "unit_text", "check_start", "start_theta", "apply", "values", "se_factors"]

CURRENT = ("current.V_x", "current.V_y")
BIASES = tuple(f"bias.{c}" for c in STATE_COLUMNS)
#: The unit of the fitted current's coordinates [m/s].
CURRENT_SCALE = 0.1


def parse_free(text_or_names) -> tuple:
    """The canonical names (``"X_u"``, ``"current.V_x"``, ``"bias.psi"``) of ``--free``
    (a comma-separated string or a sequence), checked; ``ConfigError`` naming a bad one."""
    names = (text_or_names.split(",") if isinstance(text_or_names, str) else text_or_names)
    out = []
    for n in (s.strip() for s in names):
        key = n[len("vehicle."):] if n.startswith("vehicle.") else n
        keys = CURRENT if key == "current" else (key,)
        for k in keys:
            if k not in TABLE1 and k not in CURRENT and k not in BIASES:
                raise ConfigError(
                    f"--free: {n!r} is not a Table 1 parameter of the vehicle ({', '.join(TABLE1)}),"
                    f" a current component (current, {', '.join(CURRENT)}) or a sensor bias "
                    f"({', '.join(BIASES)})")
            if k in out:
                raise ConfigError(f"--free: {n!r} is named twice")
            out.append(k)
    if not out:
        raise ConfigError("--free: name at least one parameter")
    return tuple(out)


def is_table1(name: str) -> bool:
    """Whether ``name`` is a Table 1 parameter (fitted in log coordinates)."""
    return name in TABLE1


def scales(names, sigma) -> np.ndarray:
    """The unit of each linear coordinate (1 for Table 1 parameters, unused);
    ``sigma``: the six state columns' standard deviations."""
    col = dict(zip(STATE_COLUMNS, np.asarray(sigma, float)))
    return np.array([1.0 if is_table1(n) else CURRENT_SCALE if n in CURRENT
                     else col[n[len("bias."):]] for n in names])


def unit_text(names, sigma) -> dict:
    """``{name: words}`` for the unit of each linear coordinate (for messages)."""
    unit = scales(names, sigma)
    return {n: (f"{u:.3g} m/s" if n in CURRENT else f"the column's sigma, {u:.3g}")
            for n, u in zip(names, unit) if not is_table1(n)}


def check_start(start: VehicleParams, names) -> None:
    """A Table 1 start value must be finite and nonzero (``sign * exp(theta)``)."""
    for n in filter(is_table1, names):
        v = float(get_leaf(start, n))
        if not (math.isfinite(v) and v != 0.0):
            raise ConfigError(f"vehicle.{n}: the start value must be finite and nonzero (it "
                              f"is fitted as sign * exp(theta)), got {v!r}")


def start_theta(start: VehicleParams, names):
    """``(theta0, signs)``: the coordinates of the start (0 for the current and biases)
    and the sign of each Table 1 parameter (1 for the others)."""
    p = [float(get_leaf(start, n)) if is_table1(n) else 0.0 for n in names]
    theta = [math.log(abs(v)) if is_table1(n) else 0.0 for n, v in zip(names, p)]
    signs = [math.copysign(1.0, v) if is_table1(n) else 1.0 for n, v in zip(names, p)]
    return jnp.asarray(theta), jnp.asarray(signs)


def apply(theta, names, signs, unit, base: VehicleParams):
    """``(vehicle, current, bias)`` at the coordinates ``theta``: the
    :class:`auvjax.VehicleParams` with the Table 1 values set, the current ``(V_x, V_y)``
    [m/s] (``None`` if neither component is free: the model has no current term) and
    the six columns' biases (zeros where not free)."""
    vp, current, bias = base, [0.0, 0.0], [0.0] * len(STATE_COLUMNS)
    for i, n in enumerate(names):
        if is_table1(n):
            vp = set_leaf(vp, n, signs[i] * jnp.exp(theta[i]))
        elif n in CURRENT:
            current[CURRENT.index(n)] = unit[i] * theta[i]
        else:
            bias[BIASES.index(n)] = unit[i] * theta[i]
    has_current = any(n in CURRENT for n in names)
    zero = jnp.zeros_like(theta[0])
    as_array = lambda xs: jnp.stack([zero + x for x in xs])  # noqa: E731
    return vp, (as_array(current) if has_current else None), as_array(bias)


def values(names, vp: VehicleParams, current, bias) -> list:
    """The value of each named parameter, from :func:`apply`'s output."""
    return [get_leaf(vp, n) if is_table1(n) else current[CURRENT.index(n)] if n in CURRENT
            else bias[BIASES.index(n)] for n in names]


def se_factors(names, estimates, unit) -> np.ndarray:
    """What a standard error in the fit's coordinates is multiplied by to be in the
    parameter's units: ``|p|`` (log coordinates, the delta method) or the unit."""
    return np.array([abs(e) if is_table1(n) else u for n, e, u in zip(names, estimates, unit)])
