"""The shipped suites: ``typical`` (values of common AUV sensors' datasheets) and
``ideal`` (the same rates, every noise, bias and dropout 0).

The sources and what is assumed beyond them are in docs/navigation.md "The typical
suite"; in short (SI units):

* heading, an AHRS of the class of the Xsens MTi-630 (heading 1 deg RMS in a
  homogeneous magnetic field): read at 20 Hz, white noise 0.01 rad and an unknown
  constant bias of 0.5 deg = 0.0087 rad standard deviation (our split of the 1 deg);
* gyro, the same unit's MEMS gyro (noise density 0.007 deg/s/sqrt(Hz), in-run bias
  stability 8 deg/h): 20 Hz, white noise 4e-4 rad/s (the density over a 10 Hz band),
  bias 4e-5 rad/s (8 deg/h) walking at 4e-6 rad/s/sqrt(s);
* dvl, a bottom-tracking DVL of the class of the Nortek DVL1000 or Teledyne Pathfinder
  (long-term accuracy of 0.1-0.4 % of speed +- 1-2 mm/s, pings at 4-10 Hz): 5 Hz, 0.01 m/s
  per ping (an assumed single-ping deviation: datasheets quote the long-term accuracy),
  5 % of pings without bottom lock (assumed);
* fix, a USBL of the class of the Sonardyne Ranger 2 or iXblue Gaps (0.1-0.5 % of slant
  range): 1 Hz, 1 m (0.5 % of a 200 m slant range), 10 % of fixes lost (assumed), no
  delay (set ``sensors.fix_delay`` for the acoustic travel time).
"""

from __future__ import annotations

from .base import Sensor, SensorSuite

__all__ = ["TYPICAL", "SUITES", "typical", "ideal"]

#: The ``sensors-typical`` suite (module docstring for the sources).
TYPICAL = SensorSuite(
    heading=Sensor(rate=20.0, sigma=0.01, bias_sigma=0.0087),
    gyro=Sensor(rate=20.0, sigma=4e-4, bias_sigma=4e-5, bias_walk=4e-6),
    dvl=Sensor(rate=5.0, sigma=0.01, dropout=0.05),
    fix=Sensor(rate=1.0, sigma=1.0, dropout=0.1),
)


def typical() -> SensorSuite:
    """The ``sensors-typical`` suite, :data:`TYPICAL`."""
    return TYPICAL


def ideal() -> SensorSuite:
    """The typical suite's rates with every noise, bias and dropout 0: its readings
    are the true state at its sampling instants."""
    zero = dict(sigma=0.0, bias=0.0, bias_sigma=0.0, bias_walk=0.0, dropout=0.0)
    return SensorSuite(**{ch: getattr(TYPICAL, ch).replace(**zero)
                          for ch in TYPICAL.present()})


#: The suites by name (``[sensors] suite``).
SUITES = {"typical": typical, "ideal": ideal}
