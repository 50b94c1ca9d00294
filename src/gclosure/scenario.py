"""Scenario files: the object, the environment, the robots and the task, in TOML.

The schema is documented in ``docs/scenario-reference.md``.  This module only reads: it fills
the domain types of :mod:`gclosure.model`, which apply the rules shared with scenarios built in
Python.  Every problem is reported as a :class:`~gclosure.errors.ScenarioError` whose message
starts with the file and the key, e.g.
``corner.toml: environment.solid[2].faces[1].mu: friction must be >= 0, got -0.2``.
Files are data: they are parsed with :mod:`tomllib`, never evaluated; mesh paths are resolved
relative to the scenario file (or to ``base`` for :func:`loads_scenario` and
:func:`scenario_from_dict`).
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .errors import GClosureError, ScenarioError
from .geometry import ConvexObject, Environment, Solid
from .model import (DEFAULT_PAD, MAX_ROBOTS, MODELS, ROLES, RobotType, Scenario, check_settings,
                    finite_number, mode_from, resolve_primitives)

__all__ = ["load_scenario", "loads_scenario", "scenario_from_dict", "shipped_scenarios"]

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
    return _parse(text, where, base, name_default, src)


def loads_scenario(text: str, base: str | Path = ".", name: str = "scenario",
                   where: str = "<string>") -> Scenario:
    """A scenario from TOML text, with the file's rules and messages (``where`` names it in
    them); mesh paths are relative to ``base``."""
    if not isinstance(text, str):
        raise ScenarioError(f"{where}: the scenario text must be a str, got "
                            f"{type(text).__name__}")
    return _parse(text.removeprefix("\ufeff"), where, Path(base).resolve(), name, where)


def scenario_from_dict(data: dict[str, Any], base: str | Path = ".", name: str = "scenario",
                       where: str = "<dict>") -> Scenario:
    """A scenario from a mapping shaped like a scenario file's TOML (what :mod:`tomllib`
    returns for one), with the file's rules and messages; mesh paths are relative to
    ``base``."""
    return _fill(data, where, Path(base).resolve(), name, where)


def _parse(text: str, where: str, base: Path, name_default: str, src: str) -> Scenario:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{where}: not valid TOML: {exc}") from None
    return _fill(data, where, base, name_default, src)


def _fill(data: Any, where: str, base: Path, name_default: str, src: str) -> Scenario:
    try:
        return _build(_Ctx(where).table(data, ""), where, base, name_default, src)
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
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not finite_number(v):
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
                or not all(finite_number(x) for x in v)):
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
    check_settings(settings, c.err, "settings")
    task = c.table(data.get("task", {}), "task")
    c.keys(task, "task", {"initial", "goal"})
    sc = Scenario(obj, env, robot_types, name=name, description=desc, settings=dict(settings),
                  source=src)
    # the task is read against the scenario (its robots and primitives), with the file's keys
    for which in ("initial", "goal"):
        if which in task:
            c.table(task[which], f"task.{which}")
            setattr(sc, which, mode_from(sc, task[which], f"task.{which}", where))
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
            normals = hull.face_normals
            solids.append(Solid(name, normals, hull.face_offsets.copy(), [mu] * len(normals),
                                [None] * len(normals)))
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
                         "mu", "pad", "max_force"})
        name = c.string(rd, "name", key)
        if not name.strip():
            raise c.err(f"{key}.name", "must be a non-empty string")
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
            pv = c.vector(rd, "pad", key, n=2, default=list(DEFAULT_PAD))
            if (pv <= 0).any():
                raise c.err(f"{key}.pad", f"pad side lengths must be > 0, got {pv.tolist()}")
            pad = (float(pv[0]), float(pv[1]))
        elif "pad" in rd:
            raise c.err(f"{key}.pad", "only six-axis robots have a pad")
        prims = rd.get("primitives", "faces")
        if not (isinstance(prims, str) or (isinstance(prims, list) and prims
                                           and all(isinstance(x, str) for x in prims))):
            raise c.err(f"{key}.primitives", "must be 'faces', 'edges', 'vertices', 'all' or a "
                        "list of object primitive labels")
        def located(msg: str, k: str = key) -> Exception:
            return c.err(f"{k}.primitives", msg)

        labels = resolve_primitives(obj, prims if isinstance(prims, str) else tuple(prims),
                                    model, located)
        rl = tuple(f"r{n + j + 1}" for j in range(count))
        n += count
        fmax = (c.number(rd, "max_force", key, minimum=0.0, strict=True) if "max_force" in rd
                else None)
        out.append(RobotType(name, role, model, count, labels, mpp, mu, pad, rl, fmax))
    return out


