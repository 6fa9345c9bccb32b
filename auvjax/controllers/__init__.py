"""The controllers (protocol in :mod:`.base`); the paper's is :class:`PaperController`."""

from .base import BasicTrajectory as BasicTrajectory
from .base import Controller as Controller
from .base import ControllerOutput as ControllerOutput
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
