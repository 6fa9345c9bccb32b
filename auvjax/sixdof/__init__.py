"""6-DOF torpedo AUV: REMUS 100 with published coefficients, its actuators, the
equations of motion of Fossen (2021, Chs. 2-8) as a pure JAX ODE with RK4, and 3-D
paths with their target frames, a closed loop with a controller protocol of its own,
the heading/pitch/speed autopilots, the 3-D adaptive LOS baseline ``alos3d-pid`` and
the paper's law extended to 6 DOF, ``paper-3d`` (docs/sixdof.md). Standalone: not yet a
:class:`auvjax.Plant` of the simulator.
"""

from .actuators import Actuators6 as Actuators6
from .actuators import Controls6 as Controls6
from .actuators import Fins as Fins
from .actuators import Propeller as Propeller
from .actuators import Tunnels as Tunnels
from .actuators import actuator_forces as actuator_forces
from .actuators import check_actuators6 as check_actuators6
from .actuators import fin_angles as fin_angles
from .actuators import fin_rates as fin_rates
from .actuators import propeller_forces as propeller_forces
from .kinematics import eta_dot as eta_dot
from .kinematics import euler_rate_matrix as euler_rate_matrix
from .kinematics import pitch_singular as pitch_singular
from .kinematics import rotation as rotation
from .kinetics import coriolis as coriolis
from .kinetics import hydrodynamic_forces as hydrodynamic_forces
from .kinetics import kinetic_energy as kinetic_energy
from .kinetics import mass_added as mass_added
from .kinetics import mass_matrix as mass_matrix
from .kinetics import mass_rigid as mass_rigid
from .kinetics import potential_energy as potential_energy
from .kinetics import restoring as restoring
from .rhs import STATUS6 as STATUS6
from .rhs import PlantState6 as PlantState6
from .rhs import State6 as State6
from .rhs import body_acceleration as body_acceleration
from .rhs import current_body as current_body
from .rhs import relative_velocity as relative_velocity
from .rhs import integrate as integrate
from .rhs import plant_rhs as plant_rhs
from .rhs import rhs as rhs
from .rhs import rk4_step as rk4_step
from .rhs import status6 as status6
from .vehicle import Vehicle6 as Vehicle6
from .vehicle import check_vehicle6 as check_vehicle6
from .vehicle import from_planar as from_planar
from .vehicle import load_vehicle6 as load_vehicle6
from .vehicle import remus100 as remus100
from .vehicle import vehicle6_from_dict as vehicle6_from_dict
from .vehicle import without_damping as without_damping
from .vehicle import without_restoring as without_restoring
from .paths import KAPPA_MIN as KAPPA_MIN
from .paths import DiveProfile as DiveProfile
from .paths import Errors3 as Errors3
from .paths import FrenetFrame as FrenetFrame
from .paths import Helix as Helix
from .paths import Line3 as Line3
from .paths import Spline3 as Spline3
from .paths import TargetFrame as TargetFrame
from .paths import errors3 as errors3
from .paths import frenet_frame as frenet_frame
from .paths import target_frame as target_frame
from .autopilots import AutopilotGains as AutopilotGains
from .autopilots import AutopilotState as AutopilotState
from .autopilots import Reference6 as Reference6
from .autopilots import autopilot as autopilot
from .autopilots import trim_shaft_speed as trim_shaft_speed
from .loop import Loop6 as Loop6
from .loop import Output6 as Output6
from .loop import Run6 as Run6
from .loop import closed_loop_rhs as closed_loop_rhs
from .loop import cross_track3 as cross_track3
from .loop import simulate6 as simulate6
from .alos3d import ALOS3D as ALOS3D
from .alos3d import ALOS3DParams as ALOS3DParams
from .alos3d import ALOS3DState as ALOS3DState
from .alos3d import check_alos3d as check_alos3d
from .allocation import course as course
from .allocation import course_rates as course_rates
from .paper3d import Paper3D as Paper3D
from .paper3d import Paper3DParams as Paper3DParams
from .paper3d import Paper3DSignals as Paper3DSignals
from .paper3d import check_paper3d as check_paper3d
from .paper3d import paper3d_signals as paper3d_signals
