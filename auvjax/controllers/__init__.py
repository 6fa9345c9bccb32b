"""The controllers (protocol in :mod:`.base`); the paper's is :class:`PaperController`;
the table of them by name is :mod:`.registry`."""

from .base import BasicTrajectory as BasicTrajectory
from .base import Controller as Controller
from .base import ControllerOutput as ControllerOutput
from .configured import Configured as Configured
from .paper import PaperController as PaperController
from .paper import Trajectory as Trajectory
from .paper import check_stiffness as check_stiffness
from .paper import stiffness_limit as stiffness_limit
from .paper_laws import ControlOutput as ControlOutput
from .paper_laws import ControllerParams as ControllerParams
from .paper_laws import Gains as Gains
from .paper_laws import Reference as Reference
from .paper_laws import control as control
from .paper_laws import gains_at as gains_at
from .paper_laws import f_beta as f_beta
from .paper_laws import tau_v_full as tau_v_full
from .paper_laws import yaw_rates as yaw_rates
from .paper_laws import yaw_reference as yaw_reference
from .registry import CONTROLLERS as CONTROLLERS
from .registry import DEFAULT_CONTROLLER as DEFAULT_CONTROLLER
from .registry import ControllerSpec as ControllerSpec
from .registry import build_controller as build_controller
from .registry import check_controller_section as check_controller_section
from .registry import controller_names as controller_names
from .registry import controller_spec as controller_spec
from .registry import describe_controller as describe_controller
from .registry import describe_controllers as describe_controllers
