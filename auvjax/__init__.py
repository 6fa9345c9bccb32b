"""auvjax: differentiable simulation and gain tuning of AUV path following.

Implements Xiang, Lapierre & Jouvencel, "Smooth transition of AUV motion control: from
fully-actuated to under-actuated configuration", Robotics and Autonomous Systems 67
(2015) 14-22, with the corrections listed in the README.
"""

from ._animate import animate_runs as animate_runs
from ._checks import check_options as check_options
from ._checks import check_scenario as check_scenario
from ._checks import stiffness_limit as stiffness_limit
from ._config import Config as Config
from ._config import ConfigError as ConfigError
from ._config import load_config as load_config
from ._controller import ControlOutput as ControlOutput
from ._controller import ControllerParams as ControllerParams
from ._controller import Gains as Gains
from ._controller import Reference as Reference
from ._controller import State as State
from ._controller import control as control
from ._controller import f_beta as f_beta
from ._controller import tau_v_full as tau_v_full
from ._controller import yaw_reference as yaw_reference
from ._guidance import FrenetErrors as FrenetErrors
from ._guidance import error_dynamics as error_dynamics
from ._guidance import frenet_errors as frenet_errors
from ._guidance import look_ahead as look_ahead
from ._guidance import los_angle as los_angle
from ._montecarlo import MC_STATUS as MC_STATUS
from ._montecarlo import BatchResult as BatchResult
from ._montecarlo import batch_trajectories as batch_trajectories
from ._montecarlo import check_montecarlo as check_montecarlo
from ._montecarlo import run_batch as run_batch
from ._montecarlo import sample_runs as sample_runs
from ._montecarlo import summarize as summarize_batch
from ._numerics import abs_smooth as abs_smooth
from ._numerics import sat as sat
from ._numerics import sin_difference_quotient as sin_difference_quotient
from ._numerics import sinc as sinc
from ._numerics import wrap_angle as wrap_angle
from ._path import Circle as Circle
from ._path import Line as Line
from ._path import Path as Path
from ._path import PathPoint as PathPoint
from ._path import Polynomial as Polynomial
from ._path import Waypoints as Waypoints
from ._path import arc_length as arc_length
from ._path import curvature_derivatives as curvature_derivatives
from ._path import eta_from_s as eta_from_s
from ._path import path_point as path_point
from ._plant import NominalPlant as NominalPlant
from ._plant import plant_from_config as plant_from_config
from ._effects import Current as Current
from ._effects import LateralThruster as LateralThruster
from ._effects import RealisticPlant as RealisticPlant
from ._effects import lateral_efficiency as lateral_efficiency
from ._effects import perturb_vehicle as perturb_vehicle
from ._effects import plant_of_config as plant_of_config
from ._effects import plant_of_run as plant_of_run
from ._effects import saturate as saturate
from ._scenarios import list_scenarios as list_scenarios
from ._scenarios import scenario_file as scenario_file
from ._scenario import Scenario as Scenario
from ._scenario import paper_initial_state as paper_initial_state
from ._scenario import paper_scenario as paper_scenario
from ._simulate import STATUS as STATUS
from ._simulate import Metrics as Metrics
from ._simulate import SimOptions as SimOptions
from ._simulate import Solution as Solution
from ._simulate import Trajectory as Trajectory
from ._simulate import cast as cast
from ._simulate import closed_loop_rhs as closed_loop_rhs
from ._simulate import simulate as simulate
from ._transition import MODES as MODES
from ._transition import Transition as Transition
from ._transition import blend_factor as blend_factor
from ._transition import switch_speed as switch_speed
from ._transition import transition_factor as transition_factor
from ._vehicle import VehicleParams as VehicleParams
from ._vehicle import body_accelerations as body_accelerations
from ._vehicle import kinematics as kinematics

__version__ = "0.1.0"
