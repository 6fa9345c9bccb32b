"""Navigators: the estimate the controller receives in place of the true state
(:mod:`auvjax.navigators.base` for the protocol; ``perfect`` and ``ekf``)."""

from .base import Navigation as Navigation
from .base import NavRecord as NavRecord
from .base import Navigator as Navigator
from .base import VEHICLE_STATES as VEHICLE_STATES
from .base import record_arrays as record_arrays
from .base import run_keys as run_keys
from .ekf import EKF as EKF
from .ekf import EKFParams as EKFParams
from .ekf import EKFState as EKFState
from .perfect import Perfect as Perfect

#: The navigators by ``[navigation] type``.
NAVIGATORS = {"perfect": Perfect, "ekf": EKF}
