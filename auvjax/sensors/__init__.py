"""Sensors: the readings a navigator gets of the true state (:mod:`auvjax.sensors.base`
for the protocol and the noise model, :mod:`auvjax.sensors.typical` for the shipped
suites)."""

from .base import CHANNELS as CHANNELS
from .base import Measurements as Measurements
from .base import Reading as Reading
from .base import Sensor as Sensor
from .base import SensorState as SensorState
from .base import SensorSuite as SensorSuite
from .base import check_suite as check_suite
from .base import init_sensors as init_sensors
from .base import sample as sample
from .typical import SUITES as SUITES
from .typical import TYPICAL as TYPICAL
from .typical import ideal as ideal
from .typical import typical as typical
