"""gclosure: contact modes, gravity closure and mode transition graphs for cooperative
non-prehensile manipulation by mobile robots, after Fan, Shirafuji & Ota (Applied Sciences, 2019).

One module per stage: :mod:`geometry` → :mod:`contacts` → :mod:`ecf` → :mod:`tier1` →
:mod:`modegraph` → :mod:`tier2` → :mod:`search`; the domain types in :mod:`model`, filled by
the scenario-file loader :mod:`scenario` or built in Python; :mod:`pipeline` runs the stages and
returns typed results, :mod:`report` formats them, :mod:`cli` is the command line.
"""

from .contacts import CF, EMPTY, PC, Mode, parse_cf, parse_pc
from .ecf import ECFEnumeration, EnumerationSettings, enumerate_ecfs, split_states
from .scene import Pose, pose_cf
from .errors import GClosureError, GeometryError, LabelError, ScenarioError, SolverError
from .geometry import ConvexObject, Environment, Solid
from .model import Robot, RobotType, Scenario
from .pipeline import CheckResult, CountResult, Counts, RunResult, check, count, run
from .scenario import load_scenario, loads_scenario, scenario_from_dict, shipped_scenarios

__version__ = "0.1.0"

__all__ = [
    "CF",
    "CheckResult",
    "CountResult",
    "Counts",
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
    "Robot",
    "RobotType",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "Solid",
    "SolverError",
    "__version__",
    "check",
    "count",
    "enumerate_ecfs",
    "load_scenario",
    "loads_scenario",
    "parse_cf",
    "parse_pc",
    "pose_cf",
    "run",
    "scenario_from_dict",
    "shipped_scenarios",
    "split_states",
]
