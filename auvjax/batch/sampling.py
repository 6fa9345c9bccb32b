"""Monte Carlo sampling: the ``[montecarlo]`` distributions of initial conditions and
plant uncertainty, validated before any run.

Randomness: run ``i`` draws everything from ``jax.random.fold_in(key, i)``, so its
inputs do not depend on ``n``, on the chunk size or on the number of devices.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Optional

import jax
import jax.numpy as jnp
import numpy as np

from .._checks import MASSES, check_seed, check_value
from .._errors import ConfigError
from .._numerics import wrap_angle
from .._options import cast, run_dtype
from .._path import path_point
from .._scenario import Scenario
from .._state import State
from .._vehicle import TABLE1, VehicleParams

__all__ = ["MonteCarlo", "sample_runs"]


def _key(default, kind: str, doc: str):
    """A field of :class:`MonteCarlo` with its config kind and documentation (which
    :data:`auvjax.SCHEMA` reads: written once, here)."""
    return dataclasses.field(default=default, metadata={"kind": kind, "doc": doc})



@dataclasses.dataclass(frozen=True)
class MonteCarlo:
    """The distributions of a Monte Carlo batch: the ``[montecarlo]`` section, typed.

    Validated at construction (:class:`auvjax.ConfigError` naming ``montecarlo.<key>``
    and the value: a wrong type, ``n <= 0``, an empty or reversed range, a negative
    radius or uncertainty, ``u0_min <= 0``). ``rel`` holds the per-entry uncertainties
    ``rel_<k>`` of Table 1 (config keys ``rel_m``, ``rel_X_u``, ...; missing = 0).
    :meth:`from_section` reads a TOML section, :meth:`section` writes one.
    Offsets and headings are relative to the path's Frenet frame at the virtual
    target's start (``initial.s``).
    """

    n: int = _key(1000, "int", "number of runs, >= 1")
    seed: int = _key(0, "int", "seed of jax.random.key; run i uses fold_in(key, i)")
    chunk: Optional[int] = _key(None, "int?", "runs per compiled batch (none: auto); memory "
                                "stays flat")
    offset: str = _key("disc", "choice:disc|range|none",
                       "start position: uniform in a disc/annulus around the path point at "
                       "s(0), signed cross-track range along its normal, or none (initial.x,y)")
    offset_min: float = _key(0.0, "float", "disc: inner radius [m] (>= 0); range: lowest "
                             "cross-track offset y_e(0) [m]")
    offset_max: float = _key(20.0, "float", "disc: outer radius [m] (>= offset_min); range: "
                             "highest y_e(0) [m]")
    heading_ref: str = _key("path", "choice:path|absolute", "heading range relative to the "
                            "path heading psi_F at s(0), or absolute")
    heading_min: float = _key(-math.pi, "float", "lowest initial heading psi(0) [rad]")
    heading_max: float = _key(math.pi, "float", "highest initial heading psi(0) [rad]")
    u0_min: float = _key(0.05, "float", "lowest initial surge speed u(0) [m/s], > 0")
    u0_max: float = _key(1.0, "float", "highest initial surge speed u(0) [m/s], >= u0_min")
    rel_all: float = _key(0.0, "float", "plant: +-relative half-width, uniform, of every "
                          "Table 1 entry (controller keeps nominal), in [0, 1)")
    rel: dict = dataclasses.field(default_factory=dict, metadata={
        "kind": "float", "doc": "plant: +-relative uncertainty of {k}; the larger of this "
        "and rel_all applies"})
    # per-run plant draws around [plant] (auvjax.batch.plants: the Monte Carlo batch, the
    # tuner's minibatches and held-out set)
    rel_current_speed: float = _key(0.0, "float", "plant: current speed "
                                    "plant.current_speed (1 + this w), w ~ U[-1, 1], in [0, 1]")
    current_direction_spread: float = _key(0.0, "float", "plant: current direction "
                                           "plant.current_direction + U[-this, this] [rad], "
                                           "in [0, pi]")
    rel_lateral_u_half: float = _key(0.0, "float", "plant: lateral thruster u_half "
                                     "(1 + this w) (an ideal thruster stays ideal), in [0, 1)")
    rel_lateral_eta_min: float = _key(0.0, "float", "plant: lateral thruster eta_min "
                                      "(1 + this w), clipped to [0, 1], in [0, 1)")
    rel_tau_max: float = _key(0.0, "float", "plant: each thrust limit tau_*_max (1 + this w) "
                              "(unlimited stays unlimited), in [0, 1)")
    converge_tol: float = _key(0.1, "float", "a run that reaches the horizon is converged if "
                               "the final |x_e| and |y_e| are below this [m], else "
                               "not_converged")
    n_trajectories: int = _key(20, "int", "runs (the first ones) re-run with saved "
                               "trajectories for the figures, >= 0")

    @classmethod
    def schema(cls) -> dict:
        """``{key: (default, kind, doc)}`` of the ``[montecarlo]`` section, in order (the
        ``rel_<k>`` keys of Table 1 after ``rel_all``)."""
        out = {}
        for f in dataclasses.fields(cls):
            kind, doc = f.metadata["kind"], f.metadata["doc"]
            if f.name == "rel":
                out.update({f"rel_{k}": (0.0, kind, doc.format(k=k)) for k in TABLE1})
            else:
                out[f.name] = (f.default, kind, doc)
        return out

    @classmethod
    def from_section(cls, section: Optional[dict] = None) -> "MonteCarlo":
        """The spec of a ``[montecarlo]`` section (a dict of TOML keys; missing keys take
        their defaults; :class:`auvjax.ConfigError` naming an unknown key)."""
        section = dict(section or {})
        schema = cls.schema()
        unknown = sorted(set(section) - set(schema))
        if unknown:
            raise ConfigError(f"unknown key montecarlo.{unknown[0]}; valid keys of "
                              f"[montecarlo]: {', '.join(schema)}")
        rel = {k: section.pop(f"rel_{k}") for k in TABLE1 if f"rel_{k}" in section}
        return cls(rel=rel, **section)

    def section(self) -> dict:
        """The ``[montecarlo]`` section of this spec (every key, TOML-ready)."""
        out = {}
        for f in dataclasses.fields(self):
            if f.name == "rel":
                out.update({f"rel_{k}": float(self.rel.get(k, 0.0)) for k in TABLE1})
            else:
                out[f.name] = getattr(self, f.name)
        return out

    def replace(self, **changes) -> "MonteCarlo":
        """A copy with ``changes`` (validated again)."""
        return dataclasses.replace(self, **changes)

    def __post_init__(self):
        schema = type(self).schema()
        for f in dataclasses.fields(self):
            if f.name == "rel":
                bad = sorted(set(self.rel) - set(TABLE1))
                if bad:
                    raise ConfigError(f"unknown key montecarlo.rel_{bad[0]}; Table 1 has "
                                      f"{', '.join(TABLE1)}")
                rel = {k: check_value("montecarlo", f"rel_{k}", v, "float")
                       for k, v in self.rel.items()}
                object.__setattr__(self, "rel", rel)
            else:
                value = check_value("montecarlo", f.name, getattr(self, f.name),
                                    schema[f.name][1])
                object.__setattr__(self, f.name, value)

        def bad(key, cond):
            raise ConfigError(f"montecarlo.{key} {cond}, got {getattr(self, key)!r}")

        if self.n < 1:
            bad("n", "must be >= 1")
        check_seed("montecarlo.seed", self.seed)
        if self.chunk is not None and self.chunk < 1:
            bad("chunk", "must be >= 1 or none")
        if self.n_trajectories < 0:
            bad("n_trajectories", "must be >= 0")
        if self.offset == "disc" and self.offset_min < 0:
            bad("offset_min", "(a disc radius) must be >= 0")
        for lo, hi in (("offset_min", "offset_max"), ("heading_min", "heading_max"),
                       ("u0_min", "u0_max")):
            if getattr(self, lo) > getattr(self, hi):
                raise ConfigError(f"montecarlo.{lo} = {getattr(self, lo)!r} must be <= "
                                  f"montecarlo.{hi} = {getattr(self, hi)!r}")
        if self.u0_min <= 0:
            bad("u0_min", "must be > 0 (the laws assume u > 0)")
        if self.converge_tol <= 0:
            bad("converge_tol", "must be > 0")
        for key, v in [("rel_all", self.rel_all)] + [(f"rel_{k}", v) for k, v in self.rel.items()]:
            if not 0.0 <= v < 1.0:
                raise ConfigError(f"montecarlo.{key} (a relative half-width) must be in "
                                  f"[0, 1), got {v!r}")

    def relative(self) -> dict:
        """``{Table 1 name: delta_k}``, ``delta_k = max(rel_all, rel_<k>)``."""
        return {k: max(self.rel_all, self.rel.get(k, 0.0)) for k in TABLE1}

    @property
    def perturbs_vehicle(self) -> bool:
        """Whether the plants' Table 1 entries are perturbed at all."""
        return any(v > 0 for v in self.relative().values())

    def check_vehicle(self, vehicle: VehicleParams) -> None:
        """:class:`auvjax.ConfigError` if the uncertainty box around ``vehicle`` holds a
        plant whose mass ``m - X_udot``, ``m - Y_vdot`` or ``I_z - N_rdot`` is <= 0 (the
        worst corner: its first term at its smallest, the added mass at its largest)."""
        rel = self.relative()
        val = {k: float(getattr(vehicle, k)) for k in TABLE1}
        lo = {k: min(val[k] * (1 - rel[k]), val[k] * (1 + rel[k])) for k in TABLE1}
        hi = {k: max(val[k] * (1 - rel[k]), val[k] * (1 + rel[k])) for k in TABLE1}
        for name, a, b in MASSES:
            if lo[a] - hi[b] <= 0:
                raise ConfigError(
                    f"montecarlo.rel_{a}/rel_{b}: the plant's {name} = {a} - {b} can reach "
                    f"{lo[a] - hi[b]:.4g} <= 0 over the uncertainty box; reduce them")


def sample_runs(key, n: int, scenario: Scenario, mc: Optional[MonteCarlo] = None):
    """Draw ``n`` initial states and plant vehicles from a :class:`MonteCarlo` spec.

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
        mc: the :class:`MonteCarlo` spec (default: ``MonteCarlo()``); its ``n`` is
            not used (``n`` is).

    Returns:
        ``(initial, plant_vehicle)``: a :class:`auvjax.State` and a
        :class:`auvjax.VehicleParams` whose leaves have shape ``(n,)``.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ConfigError(f"montecarlo.n must be an integer >= 1, got {n!r}")
    n = int(n)
    mc = MonteCarlo() if mc is None else mc
    if not isinstance(mc, MonteCarlo):
        raise TypeError(f"sample_runs: mc must be an auvjax.MonteCarlo, got "
                        f"{type(mc).__name__} (MonteCarlo.from_section reads a dict)")
    mc.check_vehicle(scenario.vehicle)
    if isinstance(key, (int, np.integer)):
        key = jax.random.key(int(key))
    dtype = run_dtype(None)
    ini = cast(scenario.initial, dtype)
    p0 = path_point(cast(scenario.path, dtype), ini.eta)
    keys = jax.vmap(lambda i: jax.random.fold_in(key, i))(jnp.arange(n, dtype=jnp.uint32))
    rel = jnp.asarray([mc.relative()[k] for k in TABLE1], dtype)
    nominal = jnp.asarray([getattr(scenario.vehicle, k) for k in TABLE1], dtype)

    def one(k):
        k_pos, k_ang, k_head, k_u, k_veh = jax.random.split(k, 5)
        uni = lambda kk, lo, hi: jax.random.uniform(kk, (), dtype, lo, hi)
        if mc.offset == "disc":
            r2 = uni(k_pos, mc.offset_min ** 2, mc.offset_max ** 2)
            th = uni(k_ang, 0.0, 2.0 * math.pi)
            x, y = p0.x + jnp.sqrt(r2) * jnp.cos(th), p0.y + jnp.sqrt(r2) * jnp.sin(th)
        elif mc.offset == "range":
            d = uni(k_pos, mc.offset_min, mc.offset_max)
            x, y = p0.x - d * jnp.sin(p0.psi_F), p0.y + d * jnp.cos(p0.psi_F)
        else:
            x, y = ini.x, ini.y
        base = p0.psi_F if mc.heading_ref == "path" else jnp.zeros((), dtype)
        psi = wrap_angle(base + uni(k_head, mc.heading_min, mc.heading_max))
        u = uni(k_u, mc.u0_min, mc.u0_max)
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
