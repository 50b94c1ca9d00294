"""The domain types of a scenario: robot types, robots, the scenario, and the rules they obey.

A scenario is built either by the TOML loader (:mod:`gclosure.scenario`) or in Python::

    >>> from gclosure import ConvexObject, Environment, RobotType, Scenario, Solid
    >>> import numpy as np
    >>> floor = Solid("floor", np.array([[0.0, 0.0, 1.0]]), np.array([0.0]), [0.5], ["F1"])
    >>> sc = Scenario(ConvexObject.box([0.6, 0.4, 0.8]), Environment([floor]),
    ...               [RobotType("pusher", "active", "actuator-line", 2)],
    ...               initial={"ecf": "(f-z,F1)st"}, goal={"ecf": "(f+x,F1)st"})
    >>> [r.label for r in sc.robots], sc.robot_types[0].primitives[:2], str(sc.initial.ecf)
    (['r1', 'r2'], ('f1', 'f2'), '{(f2,F1)st}')

Both paths apply the same rules with the same defaults (those of docs/scenario-reference.md),
and a problem is a :class:`~gclosure.errors.ScenarioError` (or :class:`LabelError` for a
contact formation) that names where it is: the file and TOML key for a file, the scenario and
the argument for Python (``scenario box: robot_types[1].primitives: 'f9' is not …``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

from .contacts import CF, PC, Mode, parse_cf
from .errors import LabelError, ScenarioError
from .geometry import ConvexObject, Environment

__all__ = ["MAX_COST", "MAX_ROBOTS", "MODELS", "PRIMITIVE_GROUPS", "ROLES", "Robot", "RobotType",
           "Scenario", "check_ecf", "check_rcf", "check_settings", "mode_from", "resolve_primitives"]

#: robots in one scenario, all types together: labels r1..rN are built one by one, and the
#: labelled counts (n!/(n-K)! per class) must stay exact in the 64-bit arrays of tier 1
MAX_ROBOTS = 100
#: a step cost; the search weighs a path as cost·B + steps in 64-bit integers and doubles
MAX_COST = 10**6
ROLES = ("active", "passive", "switchable")
MODELS = ("actuator-line", "universal-joint", "six-axis")
#: the names of primitive groups a robot type may give instead of a list of labels
PRIMITIVE_GROUPS = ("faces", "edges", "vertices", "all")
#: a six-axis robot's pad when none is given (side lengths, m)
DEFAULT_PAD = (0.1, 0.1)
_SETTINGS = ("samples", "seed", "paths", "workers", "costs")
_RULES = ("1a", "1b", "2a", "2b", "2c")


def finite_number(x: Any) -> bool:
    """A finite real number that fits a float (TOML integers are unbounded: 2**70 is one)."""
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        return False
    try:
        return math.isfinite(float(x))
    except OverflowError:
        return False


def _whole(x: Any) -> bool:
    return isinstance(x, int) and not isinstance(x, bool)


@dataclass(frozen=True)
class RobotType:
    """A kind of robot (method.md §4), with the defaults of a ``[[robots]]`` table.

    ``primitives`` is a tuple of object primitive labels or a group name (``"faces"``, the
    default, ``"edges"``, ``"vertices"``, ``"all"``); a :class:`Scenario` resolves group names
    and direction names (``f-z``) against its object.  ``pad`` is a six-axis robot's pad
    (default 0.1 × 0.1 m; other models have none).  ``labels`` are the individuals ``r…`` in
    scenario order, assigned by the scenario.  ``max_force`` (N, optional) bounds each robot's
    force in the plans (:mod:`gclosure.forces`).
    """

    name: str
    role: str
    model: str
    count: int
    primitives: tuple[str, ...] | str = "faces"
    max_per_primitive: int = 1
    mu: float = 0.5
    pad: tuple[float, float] = (0.0, 0.0)
    labels: tuple[str, ...] = ()
    #: the largest force one robot of this type applies (N); None: no limit
    max_force: float | None = None

    def __post_init__(self) -> None:
        where = f"robot type '{self.name}'"
        if not isinstance(self.name, str) or not self.name:
            raise ScenarioError(f"robot type {self.name!r}: name must be a non-empty string")
        if self.role not in ROLES:
            raise ScenarioError(f"{where}: role '{self.role}' is not one of {', '.join(ROLES)}")
        if self.model not in MODELS:
            raise ScenarioError(f"{where}: model '{self.model}' is not one of {', '.join(MODELS)}")
        for k in ("count", "max_per_primitive"):
            v = getattr(self, k)
            if not _whole(v) or v < 1:
                raise ScenarioError(f"{where}: {k} must be a whole number >= 1, got {v!r}")
        if self.count > MAX_ROBOTS:
            raise ScenarioError(f"{where}: count {self.count} is more than {MAX_ROBOTS} robots")
        if not finite_number(self.mu) or self.mu < 0:
            raise ScenarioError(f"{where}: friction must be a finite number >= 0, got {self.mu!r}")
        prims = self.primitives
        if isinstance(prims, str):
            if prims not in PRIMITIVE_GROUPS:
                raise ScenarioError(f"{where}: primitives '{prims}' is not one of "
                                    f"{', '.join(PRIMITIVE_GROUPS)} or a list of labels")
        elif (isinstance(prims, Sequence) and prims
              and all(isinstance(x, str) for x in prims)):
            object.__setattr__(self, "primitives", tuple(prims))
        else:
            raise ScenarioError(f"{where}: primitives must be 'faces', 'edges', 'vertices', "
                                f"'all' or a non-empty list of object primitive labels, got "
                                f"{prims!r}")
        pad = tuple(self.pad) if isinstance(self.pad, Sequence) else ()
        if len(pad) != 2 or not all(finite_number(x) for x in pad):
            raise ScenarioError(f"{where}: pad must be two side lengths, got {self.pad!r}")
        if self.model == "six-axis":
            if pad == (0.0, 0.0):
                pad = DEFAULT_PAD
            if min(pad) <= 0:
                raise ScenarioError(f"{where}: pad side lengths must be > 0, got {list(pad)}")
        elif pad != (0.0, 0.0):
            raise ScenarioError(f"{where}: only six-axis robots have a pad")
        object.__setattr__(self, "pad", (float(pad[0]), float(pad[1])))
        object.__setattr__(self, "mu", float(self.mu))
        if self.max_force is not None:
            if not finite_number(self.max_force) or self.max_force <= 0:
                raise ScenarioError(f"{where}: max_force must be a finite number of newtons > 0, "
                                    f"got {self.max_force!r}")
            object.__setattr__(self, "max_force", float(self.max_force))
        labels = tuple(self.labels)
        if labels and len(labels) != self.count:
            raise ScenarioError(f"{where}: {len(labels)} labels for {self.count} robots")
        object.__setattr__(self, "labels", labels)
        # No more than `count` robots of a type can share a primitive: a larger bound means
        # the same and would only make the class enumeration loop over impossible numbers.
        object.__setattr__(self, "max_per_primitive", min(self.max_per_primitive, self.count))


@dataclass(frozen=True)
class Robot:
    label: str
    type: RobotType


@dataclass
class Scenario:
    """A validated scenario: the object, the environment, the robot types and the task.

    Built by :func:`gclosure.load_scenario` from a file, or directly: construction checks every
    rule the loader checks.  ``initial`` and ``goal`` are a :class:`Mode` or a mapping like a
    ``[task.initial]`` table (``{"ecf": "(f2,F1)st", "rcf": "(f1,r1)ac"}``, strings or lists
    of principal-contact strings; direction names allowed); ``settings`` is like the
    ``[settings]`` table.  ``source`` names the scenario in messages (the file for a loaded
    one).
    """

    obj: ConvexObject
    env: Environment
    robot_types: list[RobotType] = field(default_factory=list)
    initial: Mode | None = None
    goal: Mode | None = None
    name: str = "scenario"
    description: str = ""
    settings: dict[str, Any] = field(default_factory=dict)
    source: str = ""

    def __post_init__(self) -> None:
        w = self.where
        if not isinstance(self.obj, ConvexObject):
            raise ScenarioError(f"{w}: obj must be a ConvexObject, got {type(self.obj).__name__}")
        if not isinstance(self.env, Environment):
            raise ScenarioError(f"{w}: env must be an Environment, got "
                                f"{type(self.env).__name__}")
        if isinstance(self.robot_types, RobotType) or not isinstance(self.robot_types,
                                                                     Sequence):
            raise ScenarioError(f"{w}: robot_types must be a list of RobotType")
        types: list[RobotType] = []
        names: set[str] = set()
        n = 0
        for i, rt in enumerate(self.robot_types, start=1):
            key = f"robot_types[{i}]"
            if not isinstance(rt, RobotType):
                raise ScenarioError(f"{w}: {key}: must be a RobotType, got {type(rt).__name__}")
            if rt.name in names:
                raise ScenarioError(f"{w}: {key}.name: robot type '{rt.name}' is defined twice")
            names.add(rt.name)
            if n + rt.count > MAX_ROBOTS:
                raise ScenarioError(f"{w}: {key}.count: {n + rt.count} robots in all is more "
                                    f"than {MAX_ROBOTS}")
            labels = tuple(f"r{n + j + 1}" for j in range(rt.count))
            if rt.labels and rt.labels != labels:
                raise ScenarioError(f"{w}: {key}.labels: robots are numbered in scenario order, "
                                    f"so this type's are {labels[0]}..{labels[-1]}, not "
                                    f"{', '.join(rt.labels)}")
            def located(msg: str, k: str = key) -> Exception:
                return ScenarioError(f"{w}: {k}.primitives: {msg}")

            prims = resolve_primitives(self.obj, rt.primitives, rt.model, located)
            types.append(replace(rt, primitives=prims, labels=labels))
            n += rt.count
        self.robot_types = types
        if not isinstance(self.settings, Mapping):
            raise ScenarioError(f"{w}: settings must be a mapping like the [settings] table")
        self.settings = dict(self.settings)
        check_settings(self.settings, lambda key, msg: ScenarioError(f"{w}: {key}: {msg}"),
                       "settings")
        for which in ("initial", "goal"):
            spec = getattr(self, which)
            if spec is not None:
                setattr(self, which, mode_from(self, spec, which, w))

    @property
    def where(self) -> str:
        """How messages name this scenario: its file, else ``scenario NAME``."""
        return self.source or f"scenario {self.name}"

    @property
    def robots(self) -> list[Robot]:
        return [Robot(lab, rt) for rt in self.robot_types for lab in rt.labels]

    def robot(self, label: str) -> Robot:
        for rt in self.robot_types:
            if label in rt.labels:
                return Robot(label, rt)
        n = len(self.robots)
        raise LabelError(f"unknown robot '{label}' (this scenario has r1..r{n})" if n else
                         f"unknown robot '{label}' (this scenario has no robots)")


# ---------------------------------------------------------------------------- shared rules


def resolve_primitives(obj: ConvexObject, prims: tuple[str, ...] | str, model: str,
                       err: Callable[[str], Exception]) -> tuple[str, ...]:
    """The object primitive labels a robot type may touch: a group name (``faces``, …) or a
    list of labels and direction names, resolved against ``obj``; ``err(msg)`` makes the
    located error."""
    if isinstance(prims, str):
        if prims not in PRIMITIVE_GROUPS:
            raise err(f"'{prims}' is not one of {', '.join(PRIMITIVE_GROUPS)} or a list of labels")
        kinds = {"faces": ("face",), "edges": ("edge",), "vertices": ("vertex",),
                 "all": ("face", "edge", "vertex")}[prims]
        labels = tuple(p.label for p in obj.primitives.values() if p.kind in kinds)
    else:
        named = []
        for lab in prims:
            try:  # a label, or a direction name such as f-z
                named.append(obj.resolve(lab))
            except LabelError as exc:
                raise err(str(exc) if "ambiguous" in str(exc) else
                          f"'{lab}' is not a primitive of the object (it has "
                          f"f1..f{obj.n_faces}, e1..e{obj.n_edges}, v1..v{obj.n_vertices}; "
                          "or name one by direction, e.g. f-z)") from None
        if len(set(named)) != len(named):
            raise err("lists a primitive twice")
        labels = tuple(named)
    if model == "six-axis" and any(obj.primitives[x].kind != "face" for x in labels):
        raise err("a six-axis robot's pad touches faces only")
    return labels


def check_settings(settings: Mapping[str, Any], err: Callable[[str, str], Exception],
                   key: str) -> None:
    """The ``[settings]`` table: known keys, whole numbers in range, step costs per rule.
    ``err(key, msg)`` makes the located error."""
    for k in settings:
        if k not in _SETTINGS:
            raise err(f"{key}.{k}", f"unknown key (known here: {', '.join(sorted(_SETTINGS))})")
    for k, lo in (("samples", 1), ("workers", 1), ("paths", 0), ("seed", 0)):
        if k in settings:
            v = settings[k]
            if not _whole(v):
                raise err(f"{key}.{k}", f"must be a whole number, got {v!r}")
            if v < lo:
                raise err(f"{key}.{k}", f"must be >= {lo}, got {v}")
    if "costs" in settings:
        costs = settings["costs"]
        ck = f"{key}.costs"
        if not isinstance(costs, Mapping):
            raise err(ck, f"must be a table, got {type(costs).__name__}")
        for k, v in costs.items():
            if k not in _RULES:
                raise err(f"{ck}.{k}", f"unknown key (known here: {', '.join(_RULES)})")
            if not _whole(v):
                raise err(f"{ck}.{k}", f"must be a whole number, got {v!r}")
            if v < 0:
                raise err(f"{ck}.{k}", f"must be >= 0, got {v}")
            if v > MAX_COST:
                raise err(f"{ck}.{k}", f"must be <= {MAX_COST}, got {v}")


def mode_from(sc: Scenario, spec: Any, key: str, where: str) -> Mode:
    """A task mode from a :class:`Mode` or an ``{"ecf": …, "rcf": …}`` mapping (each a string
    or a list of principal-contact strings), checked against the scenario: known primitives and
    robots, allowed states, one contact per robot and per environment solid."""
    if isinstance(spec, Mode):
        ecf, rcf = spec.ecf, spec.rcf
    elif isinstance(spec, Mapping):
        for k in spec:
            if k not in ("ecf", "rcf"):
                raise ScenarioError(f"{where}: {key}.{k}: unknown key (known here: ecf, rcf)")
        ecf = _cf(spec.get("ecf", []), f"{where}: {key}.ecf", sc.obj.resolve)
        rcf = _cf(spec.get("rcf", []), f"{where}: {key}.rcf", sc.obj.resolve)
    else:
        raise ScenarioError(f"{where}: {key}: must be a Mode or a table with 'ecf' and 'rcf', "
                            f"got {type(spec).__name__}")
    check_ecf(sc, ecf, f"{where}: {key}.ecf")
    check_rcf(sc, rcf, f"{where}: {key}.rcf")
    return Mode(ecf, rcf)


def _cf(raw: Any, where: str, resolve: Callable[[str], str]) -> CF:
    if isinstance(raw, CF):
        return raw
    if isinstance(raw, str):
        return parse_cf(raw, where, resolve)
    if not isinstance(raw, list) or not all(isinstance(x, str) for x in raw):
        raise ScenarioError(f"{where}: must be a list of principal-contact strings such as "
                            "\"(f2,F3)st\"")
    return parse_cf(raw, where, resolve)


def check_ecf(sc: Scenario, ecf: CF, where: str) -> None:
    """Labels and states of an environment CF: known primitives, st/dn, dn on frictionless."""
    seen_solids: dict[int, PC] = {}
    for pc in ecf:
        if pc.obj not in sc.obj.primitives:
            raise LabelError(f"{where}: {pc}: unknown object primitive '{pc.obj}' (the object has "
                             f"f1..f{sc.obj.n_faces}, e1..e{sc.obj.n_edges}, "
                             f"v1..v{sc.obj.n_vertices})")
        if pc.other not in sc.env.features:
            raise LabelError(f"{where}: {pc}: unknown environment primitive '{pc.other}' "
                             f"(known: {', '.join(sc.env.labels())})")
        if pc.state not in ("st", "dn"):
            raise LabelError(f"{where}: {pc}: an environment contact is 'st' or 'dn'")
        f = sc.env.features[pc.other]
        if pc.state == "st" and f.mu == 0:
            raise LabelError(f"{where}: {pc}: {pc.other} is frictionless, so the contact can only "
                             "be dynamic (dn)")
        if f.solid in seen_solids:
            raise LabelError(f"{where}: {pc} and {seen_solids[f.solid]} touch the same convex "
                             "solid; a convex object meets a convex solid in one contact")
        seen_solids[f.solid] = pc


def check_rcf(sc: Scenario, rcf: CF, where: str) -> None:
    """Labels and states of a robot CF: known robots and primitives, roles, allowed primitives,
    one contact per robot, max_per_primitive."""
    used: dict[str, PC] = {}
    per: dict[tuple[str, str], int] = {}
    for pc in rcf:
        if pc.obj not in sc.obj.primitives:
            raise LabelError(f"{where}: {pc}: unknown object primitive '{pc.obj}'")
        try:
            robot = sc.robot(pc.other)
        except LabelError as exc:
            raise LabelError(f"{where}: {pc}: {exc}") from None
        rt = robot.type
        if pc.state not in ("ac", "ps"):
            raise LabelError(f"{where}: {pc}: a robot contact is 'ac' or 'ps'")
        if rt.role != "switchable" and pc.state != ("ac" if rt.role == "active" else "ps"):
            raise LabelError(f"{where}: {pc}: {pc.other} is {'an' if rt.role[0] in 'aeiou' else 'a'} "
                             f"{rt.role} {rt.name}; its contact is "
                             f"'{'ac' if rt.role == 'active' else 'ps'}'")
        if pc.obj not in rt.primitives:
            raise LabelError(f"{where}: {pc}: a {rt.name} may not touch {pc.obj} (allowed: "
                             f"{', '.join(rt.primitives)})")
        if pc.other in used:
            raise LabelError(f"{where}: {pc}: robot {pc.other} already touches "
                             f"{used[pc.other].obj}")
        used[pc.other] = pc
        key = (rt.name, pc.obj)
        per[key] = per.get(key, 0) + 1
        if per[key] > rt.max_per_primitive:
            raise LabelError(f"{where}: {pc}: more than {rt.max_per_primitive} {rt.name}(s) on "
                             f"{pc.obj}")
