"""auvjax: differentiable simulation and gain tuning of AUV path following.

Implements Xiang, Lapierre & Jouvencel, "Smooth transition of AUV motion control: from
fully-actuated to under-actuated configuration", Robotics and Autonomous Systems 67
(2015) 14-22, with the corrections listed in ``docs/paper-notes.md``.

The data flow, one module per stage: the world (:class:`Scenario`: vehicle, path,
initial state) -> errors and guidance (:mod:`auvjax._guidance`) -> a controller
(:mod:`auvjax.controllers`, each with its own parameter pytree) -> a plant
(:mod:`auvjax.plants`) -> RK4 and ``lax.scan`` (:func:`simulate`) -> batches
(:mod:`auvjax.batch`) -> tuning (the ``tuning`` package). Configuration is
:mod:`auvjax.config`; the work of each command is :mod:`auvjax.jobs`, its figures
:mod:`auvjax.plots` (both load matplotlib, so they are imported on demand); the command
line is :mod:`auvjax.cli`.

This namespace holds the entry points and the types a user sees; the helpers stay in
their submodules (e.g. :mod:`auvjax.controllers.paper` for the paper's laws and
transition, :mod:`auvjax.batch` for devices and chunks).
"""

from ._errors import ConfigError as ConfigError
from ._guidance import FrenetErrors as FrenetErrors
from ._guidance import error_dynamics as error_dynamics
from ._guidance import frenet_errors as frenet_errors
from ._numerics import atan2 as atan2
from ._numerics import sat as sat
from ._numerics import wrap_angle as wrap_angle
from ._options import SimOptions as SimOptions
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
from ._scenario import Scenario as Scenario
from ._scenario import paper_initial_state as paper_initial_state
from ._scenario import paper_scenario as paper_scenario
from ._simulate import Metrics as Metrics
from ._simulate import Solution as Solution
from ._simulate import closed_loop_rhs as closed_loop_rhs
from ._simulate import simulate as simulate
from ._state import State as State
from ._status import MC_STATUS as MC_STATUS
from ._status import STATUS as STATUS
from ._tree import get_leaf as get_leaf
from ._tree import leaf_paths as leaf_paths
from ._tree import set_leaf as set_leaf
from ._vehicle import TABLE1 as TABLE1
from ._vehicle import VehicleParams as VehicleParams
from ._vehicle import body_accelerations as body_accelerations
from ._vehicle import kinematics as kinematics
from .batch import BatchResult as BatchResult
from .batch import MonteCarlo as MonteCarlo
from .batch import batch_trajectories as batch_trajectories
from .batch import init_distributed as init_distributed
from .batch import run_batch as run_batch
from .batch import sample_runs as sample_runs
from .batch import set_cpu_devices as set_cpu_devices
from .batch import summarize_batch as summarize_batch
from .config import SCHEMA as SCHEMA
from .config import Config as Config
from .config import ConfiguredController as ConfiguredController
from .config import controllers_from_config as controllers_from_config
from .config import list_scenarios as list_scenarios
from .config import load_config as load_config
from .config import plant_from_config as plant_from_config
from .config import to_toml as to_toml
from .controllers import ALOSPIDController as ALOSPIDController
from .controllers import ALOSPIDParams as ALOSPIDParams
from .controllers import Controller as Controller
from .controllers import ControllerOutput as ControllerOutput
from .controllers import ILOSPIDController as ILOSPIDController
from .controllers import ILOSPIDParams as ILOSPIDParams
from .controllers import PaperController as PaperController
from .controllers import PaperCurrentController as PaperCurrentController
from .controllers import PaperCurrentParams as PaperCurrentParams
from .controllers import PaperParams as PaperParams
from .controllers import Trajectory as Trajectory
from .controllers.paper import GainSchedule as GainSchedule
from .controllers.paper import Gains as Gains
from .controllers.paper import PaperSignals as PaperSignals
from .controllers.paper import PaperTrajectory as PaperTrajectory
from .controllers.paper import Reference as Reference
from .controllers.paper import Transition as Transition
from .plants import Current as Current
from .plants import LateralThruster as LateralThruster
from .plants import NominalPlant as NominalPlant
from .plants import Plant as Plant
from .plants import RealisticPlant as RealisticPlant
from .plants import perturb_vehicle as perturb_vehicle
from .reports import compare_metrics as compare_metrics
from .reports import summarize_run as summarize_run
from . import navigators as navigators  # noqa: E402  (subpackages: aj.navigators.EKF, ...)
from . import sensors as sensors  # noqa: E402

__version__ = "0.1.0"
