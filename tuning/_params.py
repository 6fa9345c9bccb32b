"""The tuned parameters θ and their unconstrained coordinates.

Every tunable quantity of the controller is positive (Table 3 gains k0-k5 and k_u of
(29); the vehicle length L of (6); the speed thresholds 0 < u1 < u2 of (29)), so the
optimiser works on unconstrained real coordinates ``θ`` and the physical values are

=============  ======================================================================
k0..k5, k_u    ``exp(θ)``
L              ``exp(θ)``
u1, u2 both    ``u1 = exp(θ_u1)``, ``u2 = u1 + exp(θ_u2)`` (the gap is positive)
u1 alone       ``u1 = u2 · sigmoid(θ_u1)`` (stays below the fixed u2)
u2 alone       ``u2 = u1 + exp(θ_u2)``
=============  ======================================================================

A log parameterisation makes Adam's steps relative changes of the gains, which is
what a gain that spans 0.1 (k1, k4) to 10 (k2) needs.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from auvjax import Gains

__all__ = ["TUNABLE", "DEFAULT_TUNE", "ParamSpace", "parse_tune", "sections_of"]

#: Names accepted by ``--tune`` / ``tuning.tune``.
TUNABLE = Gains._fields + ("u1", "u2", "L")
#: The default selection: the seven gains of Table 3.
DEFAULT_TUNE = Gains._fields
_GAINS = DEFAULT_TUNE


def parse_tune(spec) -> tuple:
    """Parse ``"k1,k2,..."`` (or a list of names) into a tuple in :data:`TUNABLE` order.

    Raises ``ValueError`` naming ``tuning.tune`` for unknown, repeated or no names.
    """
    if isinstance(spec, str):
        names = [n.strip() for n in spec.split(",") if n.strip()]
    else:
        names = [str(n).strip() for n in spec]
    if not names:
        raise ValueError(f"tuning.tune: no parameter to tune in {spec!r}; choose among "
                         f"{', '.join(TUNABLE)}")
    bad = [n for n in names if n not in TUNABLE]
    if bad:
        raise ValueError(f"tuning.tune: unknown parameter {bad[0]!r}; valid names: "
                         f"{', '.join(TUNABLE)}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"tuning.tune: parameter {dup[0]!r} is listed twice")
    return tuple(n for n in TUNABLE if n in names)


def _get(sc, name):
    if name in _GAINS:
        return getattr(sc.gains, name)
    if name in ("u1", "u2"):
        return getattr(sc.transition, name)
    return sc.vehicle.L


def _logit(p):
    return np.log(p) - np.log1p(-p)


class ParamSpace(NamedTuple):
    """The map between unconstrained ``θ`` (a dict name -> scalar) and a scenario.

    Attributes:
        names: the tuned names, in :data:`TUNABLE` order.
    """

    names: tuple

    def to_theta(self, sc) -> dict:
        """``θ`` of the values in scenario ``sc`` (concrete floats, float64)."""
        vals = {n: float(_get(sc, n)) for n in self.names}
        th = {}
        for n, v in vals.items():
            if v <= 0:
                raise ValueError(f"{n} must be > 0 to be tuned, got {v!r}")
            if n == "u1" and "u2" not in self.names:
                th[n] = float(_logit(v / float(sc.transition.u2)))
            elif n == "u2":
                th[n] = float(np.log(v - float(sc.transition.u1)))
            else:
                th[n] = float(np.log(v))
        return {n: np.float64(th[n]) for n in self.names}

    def values(self, theta, sc) -> dict:
        """Physical values ``{name: value}`` of ``θ`` (``sc`` supplies the fixed ones)."""
        out = {}
        for n in self.names:
            t = theta[n]
            if n == "u1" and "u2" not in self.names:
                out[n] = sc.transition.u2 * jax.nn.sigmoid(t)
            elif n == "u2":
                u1 = out["u1"] if "u1" in out else sc.transition.u1
                out[n] = u1 + jnp.exp(t)
            else:
                out[n] = jnp.exp(t)
        return out

    def apply(self, theta, sc):
        """The scenario ``sc`` with the tuned values of ``θ`` substituted (traceable)."""
        v = self.values(theta, sc)
        gains = sc.gains._replace(**{n: v[n] for n in self.names if n in _GAINS})
        tr = sc.transition._replace(**{n: v[n] for n in ("u1", "u2") if n in v})
        veh = sc.vehicle._replace(L=v["L"]) if "L" in v else sc.vehicle
        return sc._replace(gains=gains, transition=tr, vehicle=veh)


def sections_of(values: dict, sc) -> dict:
    """``{section: {key: value}}`` for :func:`auvjax.to_toml`: all seven gains
    (tuned or not) in ``[gains]``; u1/u2 in ``[transition]`` and L in ``[vehicle]``
    only when tuned."""
    gains = {n: float(values.get(n, getattr(sc.gains, n))) for n in _GAINS}
    out = {"gains": gains}
    tr = {n: float(values[n]) for n in ("u1", "u2") if n in values}
    if tr:
        out["transition"] = tr
    if "L" in values:
        out["vehicle"] = {"L": float(values["L"])}
    return out

