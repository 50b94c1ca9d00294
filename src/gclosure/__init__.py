"""gclosure: contact modes, gravity closure and mode transition graphs for cooperative
non-prehensile manipulation by mobile robots, after Fan, Shirafuji & Ota (Applied Sciences, 2019).

The pipeline, one module per stage: :mod:`geometry` → :mod:`contacts` → :mod:`ecf`; scenario
files in :mod:`scenario`; the report and command line at the edge.
"""

from .contacts import CF, EMPTY, PC, Mode, parse_cf, parse_pc
from .ecf import ECFEnumeration, EnumerationSettings, enumerate_ecfs, split_states
from .scene import Pose, pose_cf
from .errors import GClosureError, GeometryError, LabelError, ScenarioError, SolverError
from .geometry import ConvexObject, Environment, Solid
from .scenario import RobotType, Scenario, load_scenario, shipped_scenarios

__version__ = "0.1.0"

__all__ = [
    "CF",
    "EMPTY",
    "PC",
    "ConvexObject",
    "ECFEnumeration",
    "EnumerationSettings",
    "Environment",
    "GClosureError",
    "GeometryError",
    "LabelError",
    "Mode",
    "Pose",
    "RobotType",
    "Scenario",
    "ScenarioError",
    "Solid",
    "SolverError",
    "__version__",
    "enumerate_ecfs",
    "load_scenario",
    "parse_cf",
    "parse_pc",
    "pose_cf",
    "shipped_scenarios",
    "split_states",
]
