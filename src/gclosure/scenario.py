"""Scenario files: the object, the environment, the robots and the task, in TOML.

The schema is documented in ``docs/scenario-reference.md``.  Every problem is reported as a
:class:`~gclosure.errors.ScenarioError` whose message starts with the file and the key, e.g.
``corner.toml: environment.solid[2].faces[1].mu: friction must be >= 0, got -0.2``.
Files are data: they are parsed with :mod:`tomllib`, never evaluated; mesh paths are resolved
relative to the scenario file.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from collections.abc import Callable
from typing import Any

import numpy as np

from .contacts import CF, PC, Mode, parse_cf
from .errors import GClosureError, LabelError, ScenarioError
from .geometry import ConvexObject, Environment, Solid

__all__ = [
    "MODELS",
    "ROLES",
    "Robot",
    "RobotType",
    "Scenario",
    "load_scenario",
    "shipped_scenarios",
]

#: robots in one scenario, all types together: labels r1..rN are built one by one, and the
#: labelled counts (n!/(n-K)! per class) must stay exact in the 64-bit arrays of tier 1
MAX_ROBOTS = 100
#: a step cost; the search weighs a path as cost·B + steps in 64-bit integers and doubles
MAX_COST = 10**6
ROLES = ("active", "passive", "switchable")
MODELS = ("actuator-line", "universal-joint", "six-axis")
_PRIM_GROUPS = ("faces", "edges", "vertices", "all")


@dataclass(frozen=True)
class RobotType:
    """A kind of robot (method.md §4).  ``labels`` are its individuals ``r…`` in scenario order."""

    name: str
    role: str
    model: str
    count: int
    primitives: tuple[str, ...]
    max_per_primitive: int
    mu: float
    pad: tuple[float, float] = (0.0, 0.0)
    labels: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        where = f"robot type '{self.name}'"
        if self.role not in ROLES:
            raise ScenarioError(f"{where}: role '{self.role}' is not one of {', '.join(ROLES)}")
        if self.model not in MODELS:
            raise ScenarioError(f"{where}: model '{self.model}' is not one of {', '.join(MODELS)}")
        for k in ("count", "max_per_primitive"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ScenarioError(f"{where}: {k} must be a whole number >= 1, got {v!r}")
        if self.count > MAX_ROBOTS:
            raise ScenarioError(f"{where}: count {self.count} is more than {MAX_ROBOTS} robots")
        if not _finite(self.mu) or self.mu < 0:
            raise ScenarioError(f"{where}: friction must be a finite number >= 0, got {self.mu!r}")
        if self.labels and len(self.labels) != self.count:
            raise ScenarioError(f"{where}: {len(self.labels)} labels for {self.count} robots")
        # No more than `count` robots of a type can share a primitive: a larger bound means
        # the same and would only make the class enumeration loop over impossible numbers.
        object.__setattr__(self, "max_per_primitive", min(self.max_per_primitive, self.count))


@dataclass(frozen=True)
class Robot:
    label: str
    type: RobotType


@dataclass
class Scenario:
    """A loaded, validated scenario."""

    name: str
    source: str
    description: str
    obj: ConvexObject
    env: Environment
    robot_types: list[RobotType]
    initial: Mode | None = None
    goal: Mode | None = None
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def robots(self) -> list[Robot]:
        return [Robot(lab, rt) for rt in self.robot_types for lab in rt.labels]

    def robot(self, label: str) -> Robot:
        for rt in self.robot_types:
            if label in rt.labels:
                return Robot(label, rt)
        from .errors import LabelError

        n = len(self.robots)
        raise LabelError(f"unknown robot '{label}' (this scenario has r1..r{n})" if n else
                         f"unknown robot '{label}' (this scenario has no robots)")


def shipped_scenarios() -> dict[str, str]:
    """Name → one-line description of every scenario shipped with gclosure."""
    out = {}
    root = resources.files("gclosure") / "scenarios"
    for entry in sorted(root.iterdir(), key=lambda p: p.name.removesuffix(".toml")):
        if entry.name.endswith(".toml"):
            data = tomllib.loads(entry.read_text(encoding="utf-8"))
            out[entry.name[:-5]] = str(data.get("description", "")).strip().splitlines()[0] \
                if data.get("description") else ""
    return out


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a shipped scenario by name (``corner``) or a scenario file by path."""
    text: str
    src = str(name_or_path)
    base: Path
    p = Path(src)
    shipped = resources.files("gclosure") / "scenarios" / f"{src}.toml"
    if p.suffix == ".toml" or _ok(p.exists) or "/" in src or "\\" in src:
        if not _ok(p.is_file):
            raise ScenarioError(f"{src}: no such scenario file")
        try:
            text = p.read_text(encoding="utf-8-sig")  # a byte-order mark some editors write
        except (OSError, UnicodeDecodeError) as exc:
            raise ScenarioError(f"{src}: cannot read the file ({exc})") from None
        where = p.name
        base = p.resolve().parent
        name_default = p.stem
    elif _ok(shipped.is_file):
        text = shipped.read_text(encoding="utf-8")
        where = f"{src}.toml"
        base = Path(str(shipped)).parent
        name_default = src
    else:
        known = ", ".join(shipped_scenarios())
        raise ScenarioError(
            f"{src}: no such scenario (shipped: {known}; or give the path of a .toml file)")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: not valid TOML: {exc}") from None
    try:
        return _build(data, where, base, name_default, src)
    except ScenarioError:
        raise
    except GClosureError as exc:
        msg = str(exc)
        raise ScenarioError(msg if msg.startswith(where) else f"{where}: {msg}") from None


# ---------------------------------------------------------------------------- helpers


def _ok(test: Any) -> bool:
    """A file-system test that is False, not an OSError, for names the system refuses (too
    long, a NUL byte)."""
    try:
        return bool(test())
    except (OSError, ValueError):
        return False


def _finite(x: int | float) -> bool:
    """A finite number that fits a float (TOML integers are unbounded: 2**70 is one)."""
    try:
        return math.isfinite(float(x))
    except OverflowError:
        return False


def _join(key: str, k: str) -> str:
    return f"{key}.{k}" if key else k


class _Ctx:
    def __init__(self, where: str) -> None:
        self.where = where

    def err(self, key: str, msg: str) -> ScenarioError:
        return ScenarioError(f"{self.where}: {key}: {msg}" if key else f"{self.where}: {msg}")

    def table(self, d: Any, key: str) -> dict[str, Any]:
        if not isinstance(d, dict):
            raise self.err(key, f"must be a table, got {type(d).__name__}")
        return d

    def keys(self, d: dict[str, Any], key: str, allowed: set[str]) -> None:
        for k in d:
            if k not in allowed:
                raise self.err(f"{key}.{k}" if key else k,
                               f"unknown key (known here: {', '.join(sorted(allowed))})")

    def number(self, d: dict[str, Any], k: str, key: str, default: float | None = None,
               minimum: float | None = None, strict: bool = False) -> float:
        if k not in d:
            if default is None:
                raise self.err(_join(key, k), "is required")
            return default
        v = d[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not _finite(v):
            raise self.err(_join(key, k), f"must be a finite number, got {v!r}")
        if minimum is not None and (v < minimum or (strict and v <= minimum)):
            what = ">" if strict else ">="
            noun = "friction" if k == "mu" else "value"
            raise self.err(_join(key, k), f"{noun} must be {what} {minimum}, got {v}")
        return float(v)

    def integer(self, d: dict[str, Any], k: str, key: str, default: int | None = None,
                minimum: int = 0, maximum: int | None = None) -> int:
        if k not in d:
            if default is None:
                raise self.err(_join(key, k), "is required")
            return default
        v = d[k]
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.err(_join(key, k), f"must be a whole number, got {v!r}")
        if v < minimum:
            raise self.err(_join(key, k), f"must be >= {minimum}, got {v}")
        if maximum is not None and v > maximum:
            raise self.err(_join(key, k), f"must be <= {maximum}, got {v}")
        return v

    def vector(self, d: dict[str, Any], k: str, key: str, n: int = 3,
               default: list[float] | None = None) -> np.ndarray:
        if k not in d:
            if default is None:
                raise self.err(_join(key, k), "is required")
            return np.array(default, float)
        v = d[k]
        if (not isinstance(v, list) or len(v) != n
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v)
                or not all(_finite(x) for x in v)):
            raise self.err(_join(key, k), f"must be a list of {n} numbers, got {v!r}")
        return np.array(v, float)

    def string(self, d: dict[str, Any], k: str, key: str, default: str | None = None,
               choices: tuple[str, ...] | None = None) -> str:
        if k not in d:
            if default is None:
                raise self.err(_join(key, k), "is required")
            return default
        v = d[k]
        if not isinstance(v, str):
            raise self.err(_join(key, k), f"must be a string, got {v!r}")
        if choices and v not in choices:
            raise self.err(_join(key, k), f"'{v}' is not one of {', '.join(choices)}")
        return v


def _build(data: dict[str, Any], where: str, base: Path, name_default: str, src: str
           ) -> Scenario:
    c = _Ctx(where)
    c.keys(data, "", {"name", "description", "object", "environment", "robots", "task",
                      "settings"})
    name = c.string(data, "name", "", default=name_default)
    desc = c.string(data, "description", "", default="")
    obj = _object(c, c.table(data.get("object", None) if "object" in data else
                             _missing(c, "object"), "object"), base)
    env = _environment(c, c.table(data["environment"], "environment")
                       if "environment" in data else _missing(c, "environment"), base)
    robot_types = _robots(c, data.get("robots", []), obj)
    settings = c.table(data.get("settings", {}), "settings")
    c.keys(settings, "settings", {"samples", "seed", "paths", "workers", "costs"})
    for k in ("samples", "workers"):
        if k in settings:
            c.integer(settings, k, "settings", minimum=1)
    if "paths" in settings:
        c.integer(settings, "paths", "settings", minimum=0)
    if "costs" in settings:
        costs = c.table(settings["costs"], "settings.costs")
        c.keys(costs, "settings.costs", {"1a", "1b", "2a", "2b", "2c"})
        for k in costs:
            c.integer(costs, k, "settings.costs", minimum=0, maximum=MAX_COST)
    if "seed" in settings:
        c.integer(settings, "seed", "settings", minimum=0)
    sc = Scenario(name, src, desc, obj, env, robot_types, settings=dict(settings))
    if "task" in data:
        task = c.table(data["task"], "task")
        c.keys(task, "task", {"initial", "goal"})
        if "initial" in task:
            sc.initial = _mode(c, task["initial"], "task.initial", sc)
        if "goal" in task:
            sc.goal = _mode(c, task["goal"], "task.goal", sc)
    return sc


def _missing(c: _Ctx, key: str) -> Any:
    raise c.err(key, "is required (a table)")


def _object(c: _Ctx, d: dict[str, Any], base: Path) -> ConvexObject:
    c.keys(d, "object", {"box", "mesh", "mass", "center_of_mass"})
    mass = c.number(d, "mass", "object", default=1.0, minimum=0.0, strict=True)
    com = c.vector(d, "center_of_mass", "object") if "center_of_mass" in d else None
    if ("box" in d) == ("mesh" in d):
        raise c.err("object", "give exactly one of 'box' (three side lengths) or 'mesh' (a file)")
    if "box" in d:
        size = c.vector(d, "box", "object")
        if (size <= 0).any():
            raise c.err("object.box", f"every side length must be > 0, got {size.tolist()}")
        obj = ConvexObject.box(size.tolist(), mass=mass)
    else:
        rel = c.string(d, "mesh", "object")
        path = (base / rel) if not Path(rel).is_absolute() else Path(rel)
        # the axes are anchors here too: a part drawn axis-aligned in CAD stays exactly so
        obj = ConvexObject.from_mesh(path, mass=mass, where=f"{c.where}: object.mesh",
                                     anchors=np.eye(3))
    if com is not None:
        inside = (obj.face_normals @ com - obj.face_offsets < 0).all()
        if not inside:
            raise c.err("object.center_of_mass", f"{com.tolist()} is not inside the object")
        obj.center_of_mass = np.where(np.abs(com) < 1e-12 * obj.scale, 0.0, com) + 0.0
    return obj


def _environment(c: _Ctx, d: dict[str, Any], base: Path) -> Environment:
    c.keys(d, "environment", {"solid", "edges", "vertices", "edge_friction"})
    ef = c.string(d, "edge_friction", "environment", default="min", choices=("min", "max"))
    solids_raw = d.get("solid")
    if not isinstance(solids_raw, list) or not solids_raw:
        raise c.err("environment.solid", "give at least one [[environment.solid]]")
    solids = []
    for i, sd in enumerate(solids_raw, start=1):
        key = f"environment.solid[{i}]"
        sd = c.table(sd, key)
        c.keys(sd, key, {"name", "faces", "box", "mesh", "mu"})
        name = c.string(sd, "name", key, default=f"solid{i}")
        given = [k for k in ("faces", "box", "mesh") if k in sd]
        if len(given) != 1:
            raise c.err(key, "give exactly one of 'faces', 'box' or 'mesh'")
        if "faces" in sd:
            if "mu" in sd:
                raise c.err(f"{key}.mu", "with 'faces', give mu on each face")
            faces = sd["faces"]
            if not isinstance(faces, list) or not faces:
                raise c.err(f"{key}.faces", "must be a non-empty list of face tables")
            A, b, mus, labs = [], [], [], []
            for j, fd in enumerate(faces, start=1):
                fk = f"{key}.faces[{j}]"
                fd = c.table(fd, fk)
                c.keys(fd, fk, {"label", "normal", "point", "mu"})
                n = c.vector(fd, "normal", fk)
                if np.abs(n).max() < 1e-12:
                    raise c.err(f"{fk}.normal", "must not be the zero vector")
                n = n / np.abs(n).max()  # first: the norm of [1e308, 1e308, 0] overflows
                n = n / np.linalg.norm(n)
                p = c.vector(fd, "point", fk)
                mu = c.number(fd, "mu", fk, minimum=0.0)
                lab = c.string(fd, "label", fk) if "label" in fd else None
                if lab is not None and not _is_env_label(lab, "F"):
                    raise c.err(f"{fk}.label", f"'{lab}' is not a face label (F1, F2, …)")
                A.append(n)
                b.append(float(n @ p))
                mus.append(mu)
                labs.append(lab)
            solids.append(Solid(name, np.array(A), np.array(b), mus, labs))
        else:
            mu = c.number(sd, "mu", key, minimum=0.0)
            if "box" in sd:
                bd = c.table(sd["box"], f"{key}.box")
                c.keys(bd, f"{key}.box", {"min", "max"})
                lo, hi = c.vector(bd, "min", f"{key}.box"), c.vector(bd, "max", f"{key}.box")
                if (hi <= lo).any():
                    raise c.err(f"{key}.box", "max must exceed min on every axis")
                pts = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                for z in (lo[2], hi[2])])
                hull = ConvexObject.from_points(pts, where=f"{c.where}: {key}", anchors=np.eye(3))
            else:
                rel = c.string(sd, "mesh", key)
                path = (base / rel) if not Path(rel).is_absolute() else Path(rel)
                # the world axes are anchors: a crate exported in single precision stands
                # exactly upright on an exact floor
                hull = ConvexObject.from_mesh(path, where=f"{c.where}: {key}.mesh",
                                              anchors=np.eye(3))
            A = hull.face_normals
            solids.append(Solid(name, A, hull.face_offsets.copy(), [mu] * len(A),
                                [None] * len(A)))
    edges = c.table(d.get("edges", {}), "environment.edges")
    elabels = {}
    for lab, pair in edges.items():
        if not _is_env_label(lab, "E"):
            raise c.err(f"environment.edges.{lab}", "edge labels are E1, E2, …")
        if (not isinstance(pair, list) or len(pair) != 2
                or not all(isinstance(x, str) for x in pair)):
            raise c.err(f"environment.edges.{lab}", "must name the two faces it joins, e.g. "
                        "[\"F2\", \"F3\"]")
        elabels[lab] = (pair[0], pair[1])
    verts = c.table(d.get("vertices", {}), "environment.vertices")
    vlabels = {}
    for lab, fs in verts.items():
        if not _is_env_label(lab, "V"):
            raise c.err(f"environment.vertices.{lab}", "vertex labels are V1, V2, …")
        if not isinstance(fs, list) or len(fs) < 3 or not all(isinstance(x, str) for x in fs):
            raise c.err(f"environment.vertices.{lab}", "must name at least three faces")
        vlabels[lab] = tuple(fs)
    labels = [lab for s in solids for lab in s.face_labels if lab]
    dup = {x for x in labels if labels.count(x) > 1}
    if dup:
        raise c.err("environment", f"face label {sorted(dup)[0]} is used twice")
    return Environment(solids, elabels, vlabels, edge_friction=ef, where=f"{c.where}: environment")


def _is_env_label(lab: str, head: str) -> bool:
    return lab.startswith(head) and lab[1:].isascii() and lab[1:].isdigit() and int(lab[1:]) >= 1


def _robots(c: _Ctx, raw: Any, obj: ConvexObject) -> list[RobotType]:
    if not isinstance(raw, list):
        raise c.err("robots", "must be a list of [[robots]] tables")
    out = []
    n = 0
    names = set()
    for i, rd in enumerate(raw, start=1):
        key = f"robots[{i}]"
        rd = c.table(rd, key)
        c.keys(rd, key, {"name", "role", "model", "count", "primitives", "max_per_primitive",
                         "mu", "pad"})
        name = c.string(rd, "name", key)
        if name in names:
            raise c.err(f"{key}.name", f"robot type '{name}' is defined twice")
        names.add(name)
        role = c.string(rd, "role", key, choices=ROLES)
        model = c.string(rd, "model", key, choices=MODELS)
        count = c.integer(rd, "count", key, minimum=1)
        if n + count > MAX_ROBOTS:
            raise c.err(f"{key}.count", f"{n + count} robots in all is more than {MAX_ROBOTS}")
        mpp = c.integer(rd, "max_per_primitive", key, default=1, minimum=1)
        mu = c.number(rd, "mu", key, default=0.5, minimum=0.0)
        pad = (0.0, 0.0)
        if model == "six-axis":
            pv = c.vector(rd, "pad", key, n=2, default=[0.1, 0.1])
            if (pv <= 0).any():
                raise c.err(f"{key}.pad", f"pad side lengths must be > 0, got {pv.tolist()}")
            pad = (float(pv[0]), float(pv[1]))
        elif "pad" in rd:
            raise c.err(f"{key}.pad", "only six-axis robots have a pad")
        prims = rd.get("primitives", "faces")
        if isinstance(prims, str):
            if prims not in _PRIM_GROUPS:
                raise c.err(f"{key}.primitives",
                            f"'{prims}' is not one of {', '.join(_PRIM_GROUPS)} or a list of labels")
            kinds = {"faces": ("face",), "edges": ("edge",), "vertices": ("vertex",),
                     "all": ("face", "edge", "vertex")}[prims]
            labels = tuple(p.label for p in obj.primitives.values() if p.kind in kinds)
        elif isinstance(prims, list) and prims and all(isinstance(x, str) for x in prims):
            named = []
            for lab in prims:
                try:  # a label, or a direction name such as f-z
                    named.append(obj.resolve(lab))
                except LabelError as exc:
                    raise c.err(f"{key}.primitives", str(exc) if "ambiguous" in str(exc) else
                                f"'{lab}' is not a primitive of the object (it has "
                                f"f1..f{obj.n_faces}, e1..e{obj.n_edges}, v1..v{obj.n_vertices}; "
                                "or name one by direction, e.g. f-z)") from None
            prims = named
            if len(set(prims)) != len(prims):
                raise c.err(f"{key}.primitives", "lists a primitive twice")
            labels = tuple(prims)
        else:
            raise c.err(f"{key}.primitives", "must be 'faces', 'edges', 'vertices', 'all' or a "
                        "list of object primitive labels")
        if model == "six-axis" and any(obj.primitives[x].kind != "face" for x in labels):
            raise c.err(f"{key}.primitives", "a six-axis robot's pad touches faces only")
        rl = tuple(f"r{n + j + 1}" for j in range(count))
        n += count
        out.append(RobotType(name, role, model, count, labels, mpp, mu, pad, rl))
    return out


def _mode(c: _Ctx, raw: Any, key: str, sc: Scenario) -> Mode:
    d = c.table(raw, key)
    c.keys(d, key, {"ecf", "rcf"})
    ecf = _cf(c, d.get("ecf", []), f"{key}.ecf", sc.obj.resolve)
    rcf = _cf(c, d.get("rcf", []), f"{key}.rcf", sc.obj.resolve)
    check_ecf(sc, ecf, f"{c.where}: {key}.ecf")
    check_rcf(sc, rcf, f"{c.where}: {key}.rcf")
    return Mode(ecf, rcf)


def _cf(c: _Ctx, raw: Any, key: str, resolve: Callable[[str], str]) -> CF:
    if isinstance(raw, str):
        return parse_cf(raw, f"{c.where}: {key}", resolve)
    if not isinstance(raw, list) or not all(isinstance(x, str) for x in raw):
        raise c.err(key, "must be a list of principal-contact strings such as \"(f2,F3)st\"")
    return parse_cf(raw, f"{c.where}: {key}", resolve)


def check_ecf(sc: Scenario, ecf: CF, where: str) -> None:
    """Labels and states of an environment CF: known primitives, st/dn, dn on frictionless."""
    from .errors import LabelError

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
    from .errors import LabelError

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
