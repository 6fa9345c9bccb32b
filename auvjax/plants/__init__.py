"""The plants: the vehicle the controller drives (protocol in :mod:`.base`)."""

from .base import Plant as Plant
from .nominal import NominalPlant as NominalPlant
from .realistic import Current as Current
from .realistic import LateralThruster as LateralThruster
from .realistic import RealisticPlant as RealisticPlant
from .realistic import lateral_efficiency as lateral_efficiency
from .realistic import perturb_vehicle as perturb_vehicle
from .realistic import saturate as saturate
