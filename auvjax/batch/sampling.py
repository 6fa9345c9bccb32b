"""Monte Carlo sampling: the ``[montecarlo]`` distributions of initial conditions and
plant uncertainty, validated before any run.

Randomness: run ``i`` draws everything from ``jax.random.fold_in(key, i)``, so its
inputs do not depend on ``n``, on the chunk size or on the number of devices.
"""

from __future__ import annotations

import math
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import MASSES
from .._errors import ConfigError
from .._numerics import wrap_angle
from .._options import cast, run_dtype
from .._path import path_point
from .._scenario import Scenario
from .._state import State
from .._vehicle import TABLE1, VehicleParams
from ..config.schema import SCHEMA, check_value

__all__ = ["check_montecarlo", "sample_runs"]


def check_montecarlo(mc: Optional[dict] = None, vehicle: VehicleParams = VehicleParams()) -> dict:
    """Validate a ``[montecarlo]`` section; return it with every default filled in.

    Raises :class:`auvjax.ConfigError` naming ``montecarlo.<key>`` and the value for an
    unknown key, a wrong type, ``n <= 0``, an empty or reversed range (min > max), a
    negative radius or uncertainty, ``u0_min <= 0``, or an uncertainty that could make a
    plant mass ``m - X_udot``, ``m - Y_vdot``, ``I_z - N_rdot`` non-positive.
    """
    schema = SCHEMA["montecarlo"]
    mc = dict(mc or {})
    unknown = sorted(set(mc) - set(schema))
    if unknown:
        raise ConfigError(
            f"unknown key montecarlo.{unknown[0]}; valid keys of [montecarlo]: {', '.join(schema)}"
        )
    out = {}
    for key, (default, kind, _doc) in schema.items():
        out[key] = check_value("montecarlo", key, mc.get(key, default), kind)

    def bad(key, cond):
        raise ConfigError(f"montecarlo.{key} {cond}, got {out[key]!r}")

    if out["n"] < 1:
        bad("n", "must be >= 1")
    if out["seed"] < 0:
        bad("seed", "must be >= 0")
    if out["chunk"] is not None and out["chunk"] < 1:
        bad("chunk", "must be >= 1 or none")
    if out["n_trajectories"] < 0:
        bad("n_trajectories", "must be >= 0")
    if out["offset"] == "disc" and out["offset_min"] < 0:
        bad("offset_min", "(a disc radius) must be >= 0")
    for lo, hi in (("offset_min", "offset_max"), ("heading_min", "heading_max"),
                   ("u0_min", "u0_max")):
        if out[lo] > out[hi]:
            raise ConfigError(
                f"montecarlo.{lo} = {out[lo]!r} must be <= montecarlo.{hi} = {out[hi]!r}"
            )
    if out["u0_min"] <= 0:
        bad("u0_min", "must be > 0 (the laws assume u > 0)")
    if out["converge_tol"] <= 0:
        bad("converge_tol", "must be > 0")
    for key in ("rel_all",) + tuple(f"rel_{k}" for k in TABLE1):
        if not 0.0 <= out[key] < 1.0:
            bad(key, "(a relative half-width) must be in [0, 1)")
    # the worst corner of the box for each mass (3): its first term at its smallest,
    # the added mass (subtracted) at its largest
    rel = _rel(out)
    lo = {k: min(getattr(vehicle, k) * (1 - rel[k]), getattr(vehicle, k) * (1 + rel[k]))
          for k in TABLE1}
    hi = {k: max(getattr(vehicle, k) * (1 - rel[k]), getattr(vehicle, k) * (1 + rel[k]))
          for k in TABLE1}
    for name, a, b in MASSES:
        if lo[a] - hi[b] <= 0:
            raise ConfigError(
                f"montecarlo.rel_{a}/rel_{b}: the plant's {name} = {a} - {b} can reach "
                f"{lo[a] - hi[b]:.4g} <= 0 over the uncertainty box; reduce them"
            )
    return out


def _rel(mc: dict) -> dict:
    return {k: max(mc["rel_all"], mc[f"rel_{k}"]) for k in TABLE1}


def sample_runs(key, n: int, scenario: Scenario, mc: Optional[dict] = None):
    """Draw ``n`` initial states and plant vehicles from a ``[montecarlo]`` section.

    Run ``i`` uses only ``jax.random.fold_in(key, i)``: the first ``m`` runs of
    ``sample_runs(key, n, ...)`` equal ``sample_runs(key, m, ...)``.

    * position: ``offset = "disc"`` uniform (by area) in the annulus
      ``offset_min <= |p - P(s0)| <= offset_max`` [m] around the virtual target's start
      ``P(s0)`` (``s0 = initial.s``); ``"range"``: ``P(s0) + d n_F`` with
      ``d ~ U[offset_min, offset_max]`` along the path's left normal, i.e. the initial
      cross-track error ``y_e(0) = d`` and ``x_e(0) = 0`` (eq. 4); ``"none"``: the
      scenario's ``initial.x, initial.y``.
    * heading ``psi(0) ~ psi_F(s0) + U[heading_min, heading_max]`` (``heading_ref =
      "path"``) or ``U[heading_min, heading_max]`` (``"absolute"``) [rad], wrapped.
    * surge speed ``u(0) ~ U[u0_min, u0_max]`` [m/s]; ``v, r, s, eta`` as the scenario.
    * plant: every Table 1 entry ``p_k (1 + delta_k w)``, ``w ~ U[-1, 1]``,
      ``delta_k = max(rel_all, rel_<k>)``; ``L`` nominal.

    Args:
        key: a ``jax.random`` key (or an int seed).
        n: number of runs, >= 1.
        scenario: the nominal :class:`auvjax.Scenario` (its vehicle is the controller's).
        mc: the ``[montecarlo]`` section (missing keys take their defaults; validated).

    Returns:
        ``(initial, plant_vehicle)``: a :class:`auvjax.State` and a
        :class:`auvjax.VehicleParams` whose leaves have shape ``(n,)``.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ConfigError(f"montecarlo.n must be an integer >= 1, got {n!r}")
    n = int(n)
    mc = check_montecarlo(mc, scenario.vehicle)
    if isinstance(key, (int, np.integer)):
        key = jax.random.key(int(key))
    dtype = run_dtype(None)
    ini = cast(scenario.initial, dtype)
    p0 = path_point(cast(scenario.path, dtype), ini.eta)
    keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.arange(n, dtype=jnp.uint32))
    rel = jnp.asarray([_rel(mc)[k] for k in TABLE1], dtype)
    nominal = jnp.asarray([getattr(scenario.vehicle, k) for k in TABLE1], dtype)

    def one(k):
        k_pos, k_ang, k_head, k_u, k_veh = jax.random.split(k, 5)
        uni = lambda kk, lo, hi: jax.random.uniform(kk, (), dtype, lo, hi)
        if mc["offset"] == "disc":
            r2 = uni(k_pos, mc["offset_min"] ** 2, mc["offset_max"] ** 2)
            th = uni(k_ang, 0.0, 2.0 * math.pi)
            x, y = p0.x + jnp.sqrt(r2) * jnp.cos(th), p0.y + jnp.sqrt(r2) * jnp.sin(th)
        elif mc["offset"] == "range":
            d = uni(k_pos, mc["offset_min"], mc["offset_max"])
            x, y = p0.x - d * jnp.sin(p0.psi_F), p0.y + d * jnp.cos(p0.psi_F)
        else:
            x, y = ini.x, ini.y
        base = p0.psi_F if mc["heading_ref"] == "path" else jnp.zeros((), dtype)
        psi = wrap_angle(base + uni(k_head, mc["heading_min"], mc["heading_max"]))
        u = uni(k_u, mc["u0_min"], mc["u0_max"])
        w = jax.random.uniform(k_veh, (len(TABLE1),), dtype, -1.0, 1.0)
        veh = nominal * (1.0 + rel * w)
        return (x, y, psi, u), veh

    (x, y, psi, u), veh = jax.jit(jax.vmap(one))(keys)
    full = lambda v: jnp.broadcast_to(jnp.asarray(v, dtype), (n,))
    initial = State(x=x, y=y, psi=psi, u=u, v=full(ini.v), r=full(ini.r), s=full(ini.s),
                    eta=full(ini.eta))
    vehicle = VehicleParams(**{k: veh[:, j] for j, k in enumerate(TABLE1)},
                            L=full(scenario.vehicle.L))
    return initial, vehicle
