"""The configuration schema: every key of every TOML section with its default, its
type and one line of documentation, and the check of one value against its type.

Defaults of the numbers that have a pytree are read from it (Table 1 from
:class:`auvjax.VehicleParams`, Table 3 from :class:`auvjax.Gains`, ...), so each
default is written once.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Iterable

from .._options import SimOptions
from .._path import Polynomial
from .._scenario import paper_initial_state
from .._vehicle import TABLE1, VehicleParams
from ..batch.sampling import MonteCarlo
from ..controllers.paper import (DERIVATIVES, MODES, Gains, PaperController, Reference,
                                 Transition)
from ..navigators import EKF, NAVIGATORS, EKFParams, Navigation
from ..sensors import CHANNELS, SUITES, TYPICAL
from ..plants.realistic import Current, LateralThruster
from .registry import DEFAULT_CONTROLLER, controller_keys, controller_names

__all__ = ["SCHEMA", "PATH_KEYS", "describe_schema", "toml_value"]

_SIM = SimOptions()
_PAPER = PaperController()


def _from_defaults(defaults, docs: dict) -> dict:
    """``{key: (default, "float", doc)}`` with the defaults read from a NamedTuple (class
    or instance)."""
    values = defaults._field_defaults if isinstance(defaults, type) else defaults._asdict()
    return {k: (float(values[k]), "float", doc) for k, doc in docs.items()}


# (default, kind, doc). kinds: float, int, str, bool, floats (list), floats0 (list,
# may be empty), points (list of [x, y]), int? (int or "none"), and choice:a|b|c.
SCHEMA: dict[str, dict[str, tuple[Any, str, str]]] = {
    "vehicle": _from_defaults(VehicleParams, {
        "m": "mass [kg] (Table 1)",
        "I_z": "yaw inertia [kg m^2]",
        "X_u": "linear surge damping [kg/s]",
        "Y_v": "linear sway damping [kg/s]",
        "N_r": "linear yaw damping [kg m^2/s]",
        "X_udot": "surge added mass [kg]",
        "Y_vdot": "sway added mass [kg]",
        "N_rdot": "yaw added inertia [kg m^2]",
        "X_uu": "quadratic surge damping X_|u|u [kg/m]",
        "Y_vv": "quadratic sway damping Y_|v|v [kg/m]",
        "N_rr": "quadratic yaw damping N_|r|r [kg m^2]",
        "L": "vehicle length in the look-ahead (6) [m] (notes B3)",
    }),
    "gains": _from_defaults(Gains, {
        "k0": "look-ahead curvature gain (6) [m], > 0",
        "k1": "virtual-target gain (9) [1/s], > 0",
        "k2": "course gain (9),(12) [1/s], > 0",
        "k3": "yaw-rate gain (14) [1/s], > 0",
        "k4": "surge gain (14) [1/s], > 0",
        "k5": "side-slip gain (24) [1/s], > 0",
        "k_u": "transition slack (29) [-], > 0",
    }),
    "transition": _from_defaults(Transition, {
        "u1": "lower speed threshold of (29) [m/s], 0 < u1 < u2",
        "u2": "upper speed threshold of (29) [m/s] (notes C1)",
    }) | {
        "shape": ([], "floats0", "spline transition: f at uniform knots of [u1, u2], "
                  "increasing from 0 to 1 (>= 2 values); [] = the paper's sine (29)"),
    },
    # Speed schedule of the paper's gains (auvjax/_schedule.py): k_i(u) is the monotone
    # C1 interpolant of the knot values, in log space, clamped outside the knots.
    "schedule": {
        "speeds": ([], "floats0", "knot surge speeds [m/s], increasing (>= 2); [] = none"),
        **{k: ([], "floats0", f"{k} at the knot speeds (> 0, one per speed); [] = the "
                              f"constant gains.{k}")
           for k in ("k0", "k1", "k2", "k3", "k4", "k5")},
    },
    "reference": _from_defaults(Reference, {
        "u_d": "desired surge speed [m/s], > 0",
        "beta_d": "desired side-slip (24) [rad] (notes B5)",
    }),
    "initial": _from_defaults(paper_initial_state(), {
        "x": "x(0) [m]",
        "y": "y(0) [m]",
        "psi": "heading psi(0) [rad]",
        "u": "surge speed u(0) [m/s], > 0",
        "v": "sway speed v(0) [m/s]",
        "r": "yaw rate r(0) [rad/s]",
        "s": "arc length of the virtual target s(0) [m]",
    }),
    "path": {
        "type": ("polynomial", "choice:polynomial|line|circle|waypoints", "path family"),
        "a": (list(Polynomial().a), "floats",
              "polynomial: x_s coefficients, increasing powers of eta (Table 2)"),
        "b": (list(Polynomial().b), "floats", "polynomial: y_s coefficients"),
        "x0": (0.0, "float", "line: start x [m]"),
        "y0": (0.0, "float", "line: start y [m]"),
        "heading": (0.0, "float", "line: heading [rad]"),
        "x_c": (0.0, "float", "circle: centre x [m]"),
        "y_c": (0.0, "float", "circle: centre y [m]"),
        "R": (20.0, "float", "circle: radius [m], > 0"),
        "direction": (1.0, "float", "circle: +1 counter-clockwise, -1 clockwise"),
        "waypoints": ([[0.0, 0.0], [20.0, 10.0], [40.0, 0.0]], "points",
                      "waypoints: [[x, y], ...] [m], >= 3 points (quintic spline)"),
        "abs_eps": (0.0, "float", "smoothing of |c_c| in (6) [1/m], 0 = paper (notes B4)"),
    },
    # The simulated vehicle (auvjax.RealisticPlant, auvjax/plants/realistic.py); every default is "off", and
    # all off gives the nominal plant: the exact model (2) with ideal actuators.
    "plant": {
        "current_speed": (Current().speed, "float", "ocean current speed V_c [m/s] (Fossen 2011 §10.3), "
                          "0 = none; the controller does not know it"),
        "current_direction": (Current().direction, "float", "direction beta_c the current flows towards, "
                              "from the x axis [rad]"),
        "current_time_amplitude": (Current().time_amplitude, "float", "relative amplitude of V_c's sinusoidal "
                                   "variation in time [-]"),
        "current_time_period": (Current().time_period, "float", "its period [s], > 0"),
        "current_space_amplitude": (Current().space_amplitude, "float", "relative amplitude of V_c's sinusoidal "
                                    "variation along beta_c (irrotational) [-]"),
        "current_space_wavelength": (Current().space_wavelength, "float", "its wavelength [m], > 0"),
        **{f"error_{k}": (0.0, "float", f"model error: plant {k} = vehicle.{k} (1 + this); "
                          "the controller keeps vehicle.*, > -1")
           for k in TABLE1},
        "saturation": ("clip", "choice:clip|tanh", "actuator limit shape: clip (exact "
                       "below the limit) or tanh (smooth)"),
        "tau_u_max": (0.0, "float", "surge force limit [N], 0 = unlimited"),
        "tau_v_max": (0.0, "float", "sway force limit of the lateral thruster [N], 0 = unlimited"),
        "tau_r_max": (0.0, "float", "yaw torque limit [N m], 0 = unlimited"),
        "lag_u": (0.0, "float", "first-order actuator time constant, surge [s], 0 = none, "
                  "else >= sim.dt"),
        "lag_v": (0.0, "float", "same, sway [s]"),
        "lag_r": (0.0, "float", "same, yaw [s]"),
        "lateral_u_half": (0.0, "float", "speed through the water at which the lateral "
                           "thruster keeps half its thrust [m/s]; 0 = ideal thruster"),
        "lateral_exponent": (LateralThruster().exponent, "float", "steepness n of eta_v(u) = eta_min + (1 - eta_min)"
                             " / (1 + (u/u_half)^n) [-], > 0"),
        "lateral_eta_min": (LateralThruster().eta_min, "float", "residual lateral-thruster efficiency at speed, "
                            "in [0, 1]"),
        "failure": ("none", "choice:none|silent|told", "lateral thruster lost at "
                    "failure_time: silent, or told (controller forced to f = 1)"),
        "failure_time": (50.0, "float", "time of the lateral thruster failure [s], >= 0"),
    },
    # The controller (auvjax.CONTROLLERS, `auvjax controllers`): its name and the float
    # parameters of its own; a key of another controller is refused
    # (auvjax.check_controller_section). The paper's gains stay in [gains].
    "controller": {
        "type": (DEFAULT_CONTROLLER, "choice:" + "|".join(controller_names()),
                 "the controller (see `auvjax controllers`); paper = the paper's law"),
        **controller_keys(),
    },
    "sim": {
        "dt": (_SIM.dt, "float", "RK4 step [s]"),
        "horizon": (_SIM.horizon, "float", "simulated time [s]"),
        "save_every": (_SIM.save_every, "int?", "save every n-th step (none: metrics only)"),
        "control_rate": (_SIM.control_rate, "float", "sampled-data control: the controller "
                         "runs at this rate [Hz], its outputs held between (1/rate a whole "
                         "number of sim.dt, <= 1/sim.dt); 0 = continuous (every RK4 stage)"),
        "mode": (_PAPER.mode, "choice:" + "|".join(MODES), "the paper controller's mode "
                 "(paper, paper-current)"),
        "precision": ("float64", "choice:float32|float64", "floating-point precision"),
        "max_error": (_SIM.max_error, "float", "|x_e|,|y_e| bound beyond which a run diverged [m]"),
        "derivatives": (_PAPER.derivatives, "choice:" + "|".join(DERIVATIVES),
                        "the paper controller's rates of (12): hand-derived (fast) or "
                        "jax.linearize (definition)"),
        "cpu_devices": (0, "int", "host CPU devices a montecarlo or tune batch is split "
                        "over (a result's last bits depend on it; their config.toml records "
                        "it); 0 = --cpu-devices, else $AUVJAX_CPU_DEVICES, else the cores"),
    },
    # `auvjax compare` (what --controllers sets; its config.toml records it)
    "compare": {
        "controllers": ("", "str", "comma-separated controllers to compare (see `auvjax "
                        "controllers`); empty: the paper controller's four modes"),
    },
    # Monte Carlo (auvjax.batch, `auvjax montecarlo`): the fields of auvjax.MonteCarlo,
    # which validates them and holds their defaults and documentation
    "montecarlo": MonteCarlo.schema(),
    # Gradient tuning (the `tuning` package, `auvjax tune`); validated by
    # tuning._optimize.settings_from_config. J = mean_i [w_x ISE x_e + w_y ISE y_e +
    # w_psi ISE psi_e + lambda sum_k int tau_k^2 dt / tau_k_bar^2], diverged runs -> penalty.
    "tuning": {
        "w_x": (1.0, "float", "weight of int x_e^2 dt [1/(m^2 s)], >= 0"),
        "w_y": (1.0, "float", "weight of int y_e^2 dt [1/(m^2 s)], >= 0"),
        "w_psi": (1.0, "float", "weight of int psi_e^2 dt [1/(rad^2 s)], >= 0"),
        "lambda": (1.0, "float", "weight of the normalised effort [1/s], >= 0"),
        "tau_u_bar": (500.0, "float", "surge force normaliser [N] (~ drag at u_d = 2 m/s), > 0"),
        "tau_v_bar": (100.0, "float", "sway force normaliser [N], > 0"),
        "tau_r_bar": (100.0, "float", "yaw torque normaliser [N m], > 0"),
        "penalty": (1e4, "float", "cost of a diverged run (replaces its J_i; no gradient), > 0"),
        "horizon": (60.0, "float", "simulated time of each training run [s]"),
        "dt": (0.02, "float", "RK4 step of the training runs [s]"),
        "precision": ("float64", "choice:float32|float64", "precision of the training runs"),
        "gradient": ("forward", "choice:forward|reverse",
                     "forward: jax.jacfwd (cost ~ #params, flat memory); reverse: jax.grad"),
        "remat": (True, "bool", "reverse only: jax.checkpoint each RK4 step (less memory)"),
        "batch": (16, "int", "runs per minibatch (fresh draw each step), >= 1"),
        "steps": (80, "int", "optimiser steps, >= 1"),
        "seed": (0, "int", "PRNG seed (held-out batch, minibatches)"),
        "learning_rate": (0.05, "float", "Adam step size on the log-parameters, > 0"),
        "lr_final": (0.1, "float", "cosine schedule: final rate / initial rate, in (0, 1]"),
        "clip_norm": (1000.0, "float", "clip the gradient's global norm to this, > 0"),
        "eval_every": (10, "int", "evaluate the held-out batch every this many steps, >= 1"),
        "heldout": (64, "int", "size of the fixed held-out batch, >= 1"),
        "checkpoint_every": (10, "int", "write DIR/checkpoint every this many steps, >= 1"),
        "tune": (",".join(Gains._fields), "str",
                 "comma-separated names to tune among k0..k5, k_u, u1, u2, L"),
        "objective": ("mean", "choice:mean|cvar", "mean: the batch mean of J_i; cvar: the "
                      "mean plus CVaR_alpha, the mean of the worst alpha fraction of runs"),
        "cvar_alpha": (0.1, "float", "objective = cvar: the tail fraction alpha, in (0, 1]"),
        "method": ("adam", "choice:adam|cmaes|random", "adam: the gradient; cmaes: CMA-ES "
                   "(the cma package, extra auvjax[cmaes]); random: Gaussian random search"),
        "popsize": (16, "int", "cmaes/random: candidates per iteration (one vmapped batch), >= 2"),
        "sigma": (0.3, "float", "cmaes/random: initial step (std) on the log-parameters, > 0"),
        "schedule": ("none", "choice:none|speed", "speed: the tuned gains of schedule_gains "
                     "become functions of the surge speed u (knots from the lowest start "
                     "speed to u_d + 0.5 m/s)"),
        "knots": (8, "int", "schedule = speed: knots per scheduled gain, >= 2"),
        "schedule_gains": ("k0,k1,k2,k3,k4,k5", "str",
                           "schedule = speed: the gains to schedule, among k0..k5"),
        "transition_shape": ("sine", "choice:sine|spline", "spline: tune a monotone C1 "
                             "transition f(u) on [u1, u2] (with u1 and u2) instead of (29)"),
        "shape_knots": (8, "int", "transition_shape = spline: its knots, >= 2"),
    },
}

def _sensor_keys() -> dict:
    """``[sensors]``: ``<channel>_<field>`` for every channel of
    :data:`auvjax.sensors.CHANNELS`, the defaults the typical suite's."""
    out = {"suite": ("typical", "choice:" + "|".join(SUITES), "typical: the keys below "
                     "(defaults: the datasheet suite sensors-typical, docs/navigation.md); "
                     "ideal: their rates, every noise, bias and dropout 0")}
    for ch, (_, unit, measures) in CHANNELS.items():
        s = getattr(TYPICAL, ch)
        what = ", ".join(measures)
        out[f"{ch}_rate"] = (s.rate, "float", f"{ch} ({what}): sampling rate [Hz], <= 1/sim.dt; "
                             "0 = no such sensor; slower than the control rate: "
                             "sim.control_rate / rate a whole number")
        out[f"{ch}_sigma"] = (s.sigma, "float", f"{ch}: white-noise standard deviation [{unit}], >= 0")
        out[f"{ch}_bias"] = (s.bias, "float", f"{ch}: mean of its constant bias [{unit}] (known "
                             "to the filter)")
        out[f"{ch}_bias_sigma"] = (s.bias_sigma, "float", f"{ch}: standard deviation of the "
                                   f"run's constant bias about the mean [{unit}], >= 0")
        out[f"{ch}_bias_walk"] = (s.bias_walk, "float", f"{ch}: random walk of the bias "
                                  f"[{unit}/sqrt(s)], >= 0")
        out[f"{ch}_dropout"] = (s.dropout, "float", f"{ch}: probability that a sample is "
                                "lost, in [0, 1]")
    out["fix_delay"] = (TYPICAL.fix.delay, "float", "fix: age of a fix when it arrives [s], "
                        ">= 0, a whole number of control periods 1/sim.control_rate")
    return out


_EKF, _NAV_FIELDS = EKF(), {f.name: f.default for f in dataclasses.fields(Navigation)
                             if f.default is not dataclasses.MISSING}

# Navigation in the loop (auvjax/navigators, auvjax/sensors, docs/navigation.md):
# the sensors and the navigator whose estimate the controller receives.
SCHEMA["sensors"] = _sensor_keys()
SCHEMA["navigation"] = {
    "type": ("perfect", "choice:" + "|".join(NAVIGATORS), "perfect: the controller reads the "
             "true state; ekf: the multi-rate EKF on the [sensors] (needs sim.control_rate > 0)"),
    "seed": (0, "int", "noise seed: simulate uses jax.random.key(seed); montecarlo run i "
             "fold_in(key(seed), i)"),
    "initial": ("perfect" if _NAV_FIELDS["initial_scale"] == 0 else "sampled",
                "choice:perfect|sampled", "initial estimate: the true start, or the true start "
                "plus an error drawn from the filter's prior (p0_*)"),
    "estimate_current": (_EKF.estimate_current, "bool", "ekf: estimate a constant current "
                         "(V_x, V_y) [m/s]"),
    "estimate_bias": (_EKF.estimate_bias, "bool", "ekf: estimate the heading, gyro and DVL biases"),
    **_from_defaults(EKFParams, {f: line for f, line in (
        ("q_xy", "ekf: position random walk [m/sqrt(s)], >= 0"),
        ("q_psi", "ekf: heading random walk [rad/sqrt(s)], >= 0"),
        ("q_uv", "ekf: white acceleration noise of u, v [m/s/sqrt(s)], >= 0"),
        ("q_r", "ekf: white angular-acceleration noise of r [rad/s/sqrt(s)], >= 0"),
        ("q_current", "ekf: random walk of the current [m/s/sqrt(s)], >= 0"),
        ("p0_xy", "ekf: prior standard deviation of x, y [m], > 0"),
        ("p0_psi", "ekf: prior standard deviation of psi [rad], > 0"),
        ("p0_uv", "ekf: prior standard deviation of u, v [m/s], > 0"),
        ("p0_r", "ekf: prior standard deviation of r [rad/s], > 0"),
        ("p0_current", "ekf: prior standard deviation of each current component [m/s], > 0"),
        ("current0_x", "ekf: prior mean of the current's x component V_x [m/s] (0: unknown)"),
        ("current0_y", "ekf: prior mean of the current's y component V_y [m/s]"),
    )}),
}

PATH_KEYS = {
    "polynomial": {"a", "b"},
    "line": {"x0", "y0", "heading"},
    "circle": {"x_c", "y_c", "R", "direction"},
    "waypoints": {"waypoints"},
}


def describe_schema(sections: Iterable[str] | None = None) -> str:
    """Every key with its default and documentation, for ``--help``."""
    lines = []
    for section in sections or SCHEMA:
        lines.append(f"[{section}]")
        for key, (default, _kind, doc) in SCHEMA[section].items():
            lines.append(f"  {key} = {toml_value(default)}  # {doc}")
    return "\n".join(lines)


def toml_value(v) -> str:
    if v is None:
        return '"none"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return str(v)
