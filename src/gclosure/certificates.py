"""Tier-2 certificates on file, and their re-check (``gclosure verify``; docs/tier2.md).

A certified run (``--tier2 certified --out DIR``) writes ``DIR/certificates.json``: for every
mode class that tier 2 closed or pruned, the evidence.  Undetermined classes claim nothing and
have none.  Each entry names its class by the ECF label and its robots, and holds one of:

* ``configuration`` (closed): the object pose and every generator's source — each contact point
  (object frame, from the centre of mass) with its normal or ray direction, friction μ, kind
  (``cone`` or ``ray``) and the force the balance puts there.  The re-check rebuilds the
  generators in plain numpy, checks that the pose realises the ECF, that each environment point
  lies on both its object feature and its environment face with that face's normal, that robot
  points lie in their faces with axes inside their cones, and then that the forces balance,
  lie strictly inside their cones and that the generators have rank 6 — which together mean
  the configuration is gravity-closed.
* ``cover`` (pruned): the leaves of the cover as paths from a root cell (up root, normal-cell
  combination, then per split the component kind, its index and the child taken) and a
  separating wrench y per leaf (none for a root certified by counting; ``counting`` says whether
  the counting certificate was tried on the roots).  The re-check rebuilds
  the roots and every cell with :mod:`gclosure.cover`'s public functions, checks that the leaves
  and the children that provably hold no configuration cover every root, and that each y
  separates the outer generators of its cell (y·w <= 1e-7 for all of them) — so no
  configuration of the class closes.
* ``by`` (either verdict): the robots of another class of the same ECF whose certificate
  implies this one — a closed class with fewer robots (adding generators keeps a positive
  spanning set), or a pruned class with more (removing generators keeps a separating wrench).

The re-check imports the scenario loader, the pose check (:func:`gclosure.scene.pose_cf`) and the
cover's geometry, never the tier-2 search or a conic solver.
"""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path
from typing import Any, TypeGuard

import numpy as np

__all__ = ["FORMAT", "VERSION", "ecf_entries", "scenario_fingerprint", "verify_dir",
           "write_certificates"]

FORMAT = "gclosure-certificates"
VERSION = 1
#: relative tolerance of the geometric checks (points on planes, normals, axes)
GEOM_TOL = 1e-6


def _f(a: Any) -> Any:
    return np.asarray(a, float).tolist()


def _robots(t2: Any, c: int) -> list:
    sc = t2.ms.sc
    return [[sc.robot_types[slot.type].name, slot.prim, int(k)]
            for slot, k in t2.ms.robots.classes[c].counts]


def _configuration(conf: dict, verdict: Any) -> dict:
    """A closed configuration as JSON: the pose and every generator's source with its force."""
    from .wrenches import tangents

    lam = np.asarray(verdict.multipliers, float)
    nc = sum(1 for s in conf["sources"] if s[4] == "cone")
    ic = ir = 0
    out = []
    for what, p, d, mu, kind in conf["sources"]:
        d = np.asarray(d, float) / np.linalg.norm(d)
        if kind == "cone":
            fn, f1, f2 = lam[3 * ic: 3 * ic + 3]
            t1, t2 = tangents(d)
            f = fn * d + f1 * t1 + f2 * t2
            ic += 1
        else:
            f = lam[3 * nc + ir] * d
            ir += 1
        out.append({"what": what, "point": _f(p), "direction": _f(d), "mu": float(mu),
                    "kind": kind, "force": _f(f)})
    if ic != nc or 3 * nc + ir != len(lam):
        raise AssertionError("configuration sources do not match its generators")
    pose = conf["pose"]
    return {"rotation": _f(pose.rotation), "translation": _f(pose.translation),
            "margin": float(verdict.margin), "sources": out}


def ecf_entries(t2: Any, e: int, how: dict, closed: Any) -> list[dict]:
    """The certificate entries of ECF ``e``'s closed and pruned classes, from what decided each
    (``how``, filled by the run: ("sample", s, verdict), ("config", configuration, verdict),
    ("cover", cells) or ("by", class))."""
    from .closure import closure

    ms = t2.ms
    label = str(ms.ecf_list[e])
    out = []
    for ci in np.flatnonzero(t2.mg.M[e]):
        c = int(ci)
        h = how.get(c)
        if h is None:
            continue  # undetermined: no claim
        verdict = "closed" if closed[c] else "not-closed"
        d: dict = {"ecf": label, "robots": _robots(t2, c), "verdict": verdict}
        if h[0] == "by":
            d["by"] = _robots(t2, h[1])
        elif h[0] == "sample":
            # the generators of sample s are rebuilt (cached pieces, the same values); the
            # verdict is the run's own, so no conic program is solved twice
            conf = t2.sample_configuration(e, c, h[1])
            v = h[2] if len(h) > 2 else (
                closure(conf["generators"], t2.st.method, t2.st.pyramid) if conf else None)
            if conf is None or v is None or v.status != "closed":
                raise AssertionError(f"sample {h[1]} of {label} no longer closes")
            d["configuration"] = _configuration(conf, v)
        elif h[0] == "config":
            d["configuration"] = _configuration(h[1], h[2])
        else:
            cells, ys = [], []
            for _, y, path in h[1]:
                cells.append([int(x) for x in path])
                ys.append(None if y is None else _f(y))
            d["cover"] = {"counting": True, "cells": cells, "y": ys}
        out.append(d)
    return out


def scenario_fingerprint(sc: Any) -> str:
    """SHA-256 over what the certificates are about: object, environment, robot types."""
    h = hashlib.sha256()
    o = sc.obj
    for a in (o.vertices, o.center_of_mass, [o.mass]):
        h.update(np.ascontiguousarray(np.asarray(a, float)).tobytes())
    for s in sc.env.solids:
        h.update(s.name.encode())
        h.update(np.ascontiguousarray(np.asarray(s.A, float)).tobytes())
        h.update(np.ascontiguousarray(np.asarray(s.b, float)).tobytes())
    h.update(repr([(lab, float(sc.env.features[lab].mu)) for lab in sc.env.labels()]).encode())
    h.update(repr(sc.robot_types).encode())
    return h.hexdigest()


def write_certificates(path: str | Path, sc: Any, settings: dict, certificates: dict) -> Path:
    """Write ``certificates`` (per ECF index, its entries) to ``path`` as one JSON document."""
    src = sc.source
    p = Path(src)
    scen = str(p.resolve()) if p.suffix == ".toml" and p.is_file() else src
    doc = {"format": FORMAT, "version": VERSION, "scenario": scen, "name": sc.name,
           "fingerprint": scenario_fingerprint(sc), "settings": settings,
           "classes": [d for e in sorted(certificates) for d in (certificates[e] or [])]}
    out = Path(path)
    out.write_text(json.dumps(doc, separators=(",", ":")) + "\n", encoding="utf-8")
    return out


# ---------------------------------------------------------------------------- the re-check


class Failed(Exception):
    """A certificate that does not hold (exit 1)."""


class Unreadable(Exception):
    """A file that is not a certificates file (exit 2)."""


def _number(v: Any) -> TypeGuard[float]:
    """Whether ``v`` is exactly an int or a float (not a bool or another subclass)."""
    return type(v) in (int, float)


def _vec(v: Any, n: int, what: str) -> np.ndarray:
    a = np.asarray(v, float) if isinstance(v, list) else None
    if a is None or a.shape != (n,) or not np.isfinite(a).all():
        raise Unreadable(f"{what}: expected {n} finite numbers")
    return a


class _Checker:
    def __init__(self, sc: Any) -> None:
        from .scene import Scene

        self.sc = sc
        self.obj = sc.obj
        self.env = sc.env
        self.L = float(sc.obj.scale)
        self.ctx = Scene(sc.obj, sc.env)
        self.types = {rt.name: rt for rt in sc.robot_types}
        self.done: dict[int, bool] = {}  # entry index -> checked

    # ---------------------------------------------------------------- class names
    def robots(self, spec: Any, where: str) -> tuple:
        if not isinstance(spec, list):
            raise Unreadable(f"{where}: robots must be a list")
        out = []
        for r in spec:
            if not (isinstance(r, list) and len(r) == 3 and isinstance(r[0], str)
                    and isinstance(r[1], str) and type(r[2]) is int and r[2] > 0):
                raise Unreadable(f"{where}: a robot must be [type, primitive, count]")
            if r[0] not in self.types:
                raise Failed(f"{where}: unknown robot type {r[0]!r}")
            if r[1] not in self.obj.labels():
                raise Failed(f"{where}: unknown object primitive {r[1]!r}")
            out.append((r[0], r[1], r[2]))
        return tuple(out)

    @staticmethod
    def multiset(robots: tuple) -> dict:
        m: dict = {}
        for t, p, k in robots:
            m[(t, p)] = m.get((t, p), 0) + k
        return m

    # ---------------------------------------------------------------- closed
    def closed(self, ecf: Any, robots: tuple, conf: Any, where: str) -> None:
        from .scene import Pose, pose_cf
        from .tolerances import TOL
        from .wrenches import in_cone, tangents, wrench

        if not isinstance(conf, dict):
            raise Unreadable(f"{where}: configuration must be an object")
        R = np.asarray(conf.get("rotation"), float)
        if R.shape != (3, 3) or not np.isfinite(R).all():
            raise Unreadable(f"{where}: rotation must be 3×3 numbers")
        t = _vec(conf.get("translation"), 3, f"{where}: translation")
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or np.linalg.det(R) < 0:
            raise Failed(f"{where}: the rotation is not a rotation")
        got = pose_cf(self.ctx, Pose.of(R, t))
        if got != ecf.primitive():
            raise Failed(f"{where}: the pose realises {got}, not {ecf.primitive()}")
        srcs = conf.get("sources")
        if not isinstance(srcs, list) or not srcs:
            raise Unreadable(f"{where}: sources must be a non-empty list")
        com = self.obj.center_of_mass
        states = {str(pc.primitive()): pc for pc in ecf}
        cols, forces = [], []
        slack: list[float] = []
        scale = 0.0
        robot_src: dict = {}
        gravity = 0
        for i, s in enumerate(srcs):
            w = f"{where}: source {i}"
            if not isinstance(s, dict) or not isinstance(s.get("what"), str) \
                    or s.get("kind") not in ("cone", "ray"):
                raise Unreadable(f"{w}: needs what, kind (cone or ray), point, direction, mu, force")
            p = _vec(s.get("point"), 3, f"{w} point")
            d = _vec(s.get("direction"), 3, f"{w} direction")
            f = _vec(s.get("force"), 3, f"{w} force")
            mu = s.get("mu")
            if not _number(mu) or not math.isfinite(mu) or mu < 0:
                raise Unreadable(f"{w}: mu must be a number >= 0")
            if abs(np.linalg.norm(d) - 1) > 1e-9:
                raise Failed(f"{w}: the direction is not a unit vector")
            what, kind = s["what"], s["kind"]
            world = R @ (p + com) + t
            if what == "gravity":
                gravity += 1
                if kind != "ray" or np.linalg.norm(p) > GEOM_TOL * self.L \
                        or np.abs(d - R.T @ np.array([0.0, 0, -1])).max() > GEOM_TOL:
                    raise Failed(f"{w}: gravity is a ray −u at the centre of mass")
            elif what.startswith("robot "):
                prim = what[6:]
                robot_src.setdefault(prim, []).append((kind, float(mu)))
                self._robot_point(prim, p + com, d, kind, float(mu), robots, w)
            else:
                key = what[:what.rindex(")") + 1] if ")" in what else what
                pc = states.get(key)
                if pc is None or str(pc) != what:
                    raise Failed(f"{w}: {what} is not a contact of the ECF")
                b = self.env.feature(pc.other)
                S = self.env.solids[b.solid]
                planes = sorted(b.planes)
                if np.abs(S.A[planes] @ world - S.b[planes]).max() > GEOM_TOL * self.L \
                        or (S.A @ world - S.b).max() > GEOM_TOL * self.L:
                    raise Failed(f"{w}: the point is not on environment {b.kind} {pc.other}")
                prim = self.obj.primitive(pc.obj)
                on = sorted(prim.faces)
                fo = self.obj.face_offsets[on]
                fnorm = self.obj.face_normals[on]
                if np.abs(fnorm @ (p + com) - fo).max() > GEOM_TOL * self.L \
                        or (self.obj.face_normals @ (p + com) - self.obj.face_offsets).max() \
                        > GEOM_TOL * self.L:
                    raise Failed(f"{w}: the point is not on object feature {pc.obj}")
                # a contact normal (the push on the object, object frame) is one both features
                # allow: in the cone of the environment feature's outward normals, and its
                # opposite in the cone of the object feature's outward normals (for two faces:
                # the face normal; for an edge on an edge: their common normal, its sign fixed)
                if not (in_cone(R @ d, S.A[planes], GEOM_TOL) and in_cone(-d, fnorm, GEOM_TOL)):
                    raise Failed(f"{w}: the direction is not a contact normal of {pc.obj} on "
                                 f"{pc.other}")
                cone = pc.state == "st" and float(b.mu) > 0
                if kind != ("cone" if cone else "ray") or (cone and abs(mu - b.mu) > 1e-12):
                    raise Failed(f"{w}: {what} with μ = {b.mu} is a "
                                 f"{'friction cone' if cone else 'ray'}")
            # generators and the force's place in them
            if kind == "cone":
                t1, t2 = tangents(d)
                cols += [wrench(p, d, self.L), wrench(p, t1, self.L), wrench(p, t2, self.L)]
                fn = float(f @ d)
                ft = float(np.linalg.norm(f - fn * d))
                slack += [fn, mu * fn - ft]
                scale += max(fn, 0.0)
            else:
                cols.append(wrench(p, d, self.L))
                lam = float(f @ d)
                if np.linalg.norm(f - lam * d) > 1e-9 * max(1.0, abs(lam)):
                    raise Failed(f"{w}: the force of a ray is not along it")
                slack.append(lam)
                scale += max(lam, 0.0)
            forces.append(wrench(p, f, self.L))
        if gravity != 1:
            raise Failed(f"{where}: expected one gravity ray, found {gravity}")
        self._robot_counts(robot_src, robots, where)
        if scale <= 0:
            raise Failed(f"{where}: no force at all")
        res = float(np.linalg.norm(np.sum(forces, axis=0)))
        if res > TOL.closure_residual * scale:
            raise Failed(f"{where}: the forces do not balance (residual {res / scale:.2g})")
        margin = min(slack) / scale * len(srcs)
        if margin <= TOL.closure_margin:
            raise Failed(f"{where}: the forces are not strictly inside their cones "
                         f"(margin {margin:.2g})")
        G = np.array(cols).T
        sv = np.linalg.svd(G, compute_uv=False)
        if len(sv) < 6 or sv[5] <= TOL.closure_rank:
            raise Failed(f"{where}: the generators do not span the wrench space robustly "
                         f"(σ₆ = {sv[5] if len(sv) >= 6 else 0.0:.2g})")

    def _robot_point(self, prim: str, x: np.ndarray, d: np.ndarray, kind: str, mu: float,
                     robots: tuple, where: str) -> None:
        types = [self.types[t] for t, p, _ in robots if p == prim]
        if not types:
            raise Failed(f"{where}: no robot of the class is on {prim}")
        pr = self.obj.primitive(prim)
        fo = self.obj.face_offsets
        fn = self.obj.face_normals
        on = sorted(pr.faces)
        if np.abs(fn[on] @ x - fo[on]).max() > GEOM_TOL * self.L:
            raise Failed(f"{where}: the robot's point is not on {prim}")
        if (fn @ x - fo).max() > GEOM_TOL * self.L:
            raise Failed(f"{where}: the robot's point is outside the object")
        inward = -fn[on].sum(axis=0)
        inward /= np.linalg.norm(inward)
        for rt in types:
            if kind == "ray" and rt.model == "actuator-line":
                if float(d @ inward) >= math.cos(math.atan(rt.mu)) - 1e-9:
                    return
            elif kind == ("cone" if rt.mu > 0 else "ray") and rt.model != "actuator-line":
                if np.abs(d - inward).max() <= GEOM_TOL and (kind == "ray" or abs(mu - rt.mu) < 1e-12):
                    return
        raise Failed(f"{where}: the robot's force on {prim} is not one its robots can apply "
                     "(axis outside the cone, or a wrong normal or μ)")

    def _robot_counts(self, got: dict, robots: tuple, where: str) -> None:
        want: dict = {}
        for t, p, k in robots:
            rt = self.types[t]
            want[p] = want.get(p, 0) + k * (4 if rt.model == "six-axis" else 1)
        have = {p: len(v) for p, v in got.items()}
        if have != want:
            raise Failed(f"{where}: robot contact points {have} do not match the class {want}")

    # ---------------------------------------------------------------- pruned
    def pruned(self, ecf: Any, robots: tuple, cover: Any, where: str) -> None:
        from .closure import separates
        from .cover import (
            SPLIT_KINDS,
            FaceFrame,
            OuterModel,
            RobotSlot,
            may_hold,
            root_cells,
            up_constraints,
            up_roots,
        )

        if not isinstance(cover, dict) or not isinstance(cover.get("cells"), list) \
                or not isinstance(cover.get("y"), list) or len(cover["cells"]) != len(cover["y"]):
            raise Unreadable(f"{where}: cover needs cells and y of the same length")
        obj, env = self.obj, self.env
        slots, frames = [], []
        for t, p, k in robots:
            rt = self.types[t]
            prim = obj.primitive(p)
            for _ in range(k):
                slots.append(RobotSlot(rt.model, float(rt.mu), tuple(rt.pad), p))
                frames.append(FaceFrame(obj, next(iter(prim.faces))) if prim.kind == "face"
                              else None)
        cf = ecf.primitive()
        cons = up_constraints(obj, env, cf)
        roots = up_roots(cons, obj, env, cf)
        model = OuterModel(obj, env, ecf, self.L, roots)
        leaves: dict[tuple, Any] = {}
        for path, y in zip(cover["cells"], cover["y"]):
            if not (isinstance(path, list) and len(path) >= 2 and len(path) % 3 == 2
                    and all(type(x) is int for x in path)):
                raise Unreadable(f"{where}: a cell path must be [root, combination, "
                                 "(kind, index, child)...] of integers")
            key = tuple(path)
            if key in leaves:
                raise Failed(f"{where}: cell {list(key)} is listed twice")
            leaves[key] = None if y is None else _vec(y, 6, f"{where}: y of cell {path}")
        # a trie of the paths: every prefix that is not a leaf must be split the same way
        split: dict[tuple, tuple[int, int]] = {}
        children: dict[tuple, set] = {}
        for key in leaves:
            for n in range(2, len(key), 3):
                pre, step = key[:n], key[n:n + 2]
                if pre in leaves:
                    raise Failed(f"{where}: cell {list(pre)} is both a leaf and split")
                if split.setdefault(pre, step) != step:
                    raise Failed(f"{where}: cell {list(pre)} is split in two ways")
                children.setdefault(pre, set()).add(key[n + 2])
        counting = cover.get("counting", True)
        if not isinstance(counting, bool):
            raise Unreadable(f"{where}: cover.counting must be true or false")
        for i, k, cell in root_cells(roots, model, slots, frames, counting=counting):
            if cell is None:  # the counting certificate
                if leaves.pop((i, -1), 0) is not None:
                    raise Failed(f"{where}: root {i} is decided by counting; expected the cell "
                                 f"[{i}, -1] without y")
                continue
            self._subtree(cell, (i, k), leaves, split, children, model, slots, frames, cons,
                          where, SPLIT_KINDS, may_hold, separates)
        if leaves:
            raise Failed(f"{where}: cell {list(next(iter(leaves)))} is not part of the cover")

    def _subtree(self, cell, key, leaves, split, children, model, slots, frames, cons, where,
                 kinds, may_hold, separates) -> None:
        stack = [(cell, key)]
        while stack:
            cell, key = stack.pop()
            if key in leaves:
                y = leaves.pop(key)
                if y is None:
                    raise Failed(f"{where}: cell {list(key)} has no separating wrench")
                g, _ = model.outer_generators(cell, slots, frames)
                if not bool(separates(g, y[None])[0]):
                    raise Failed(f"{where}: the wrench of cell {list(key)} does not separate "
                                 "its outer generators")
                continue
            if key not in split:
                raise Failed(f"{where}: cell {list(key)} of the cover is neither certified "
                             "nor split")
            kind, j = split[key]
            if not 0 <= kind < len(kinds):
                raise Unreadable(f"{where}: unknown split kind {kind}")
            try:
                kids = cell.split_along(kinds[kind], j)
            except (IndexError, AttributeError, ValueError):
                raise Failed(f"{where}: cell {list(key)} has no component "
                             f"({kinds[kind]}, {j})") from None
            listed = children.pop(key, set())
            if not listed <= set(range(len(kids))):
                raise Failed(f"{where}: cell {list(key)} has no child {max(listed)}")
            for n, kid in enumerate(kids):
                if n in listed:
                    stack.append((kid, key + (kind, j, n)))
                elif may_hold(kid, cell, cons, model, frames):
                    raise Failed(f"{where}: child {n} of cell {list(key)} is not covered")


def _load(directory: str | Path, scenario: str | None) -> tuple[dict, Any]:
    from .errors import GClosureError
    from .scenario import load_scenario

    path = Path(directory) / "certificates.json"
    if Path(directory).is_file():
        path = Path(directory)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise Unreadable(f"{path}: cannot read ({getattr(exc, 'strerror', None) or exc})") from None
    try:
        doc = json.loads(text)
    except ValueError as exc:
        raise Unreadable(f"{path}: not JSON ({exc})") from None
    if not (isinstance(doc, dict) and doc.get("format") == FORMAT):
        raise Unreadable(f"{path}: not a gclosure certificates file")
    if doc.get("version") != VERSION:
        raise Unreadable(f"{path}: version {doc.get('version')!r}, this gclosure reads "
                         f"{VERSION}")
    if not isinstance(doc.get("classes"), list):
        raise Unreadable(f"{path}: classes must be a list")
    src = scenario or doc.get("scenario")
    if not isinstance(src, str):
        raise Unreadable(f"{path}: no scenario named")
    try:
        sc = load_scenario(src)
    except GClosureError as exc:
        raise Unreadable(f"{path}: its scenario: {exc}") from None
    if scenario_fingerprint(sc) != doc.get("fingerprint"):
        raise Unreadable(f"{path}: written for another version of scenario {src} "
                         "(object, environment or robots differ)")
    return doc, sc


def verify_dir(directory: str | Path, scenario: str | None = None) -> tuple[int, str]:
    """Re-check every certificate of ``DIR/certificates.json`` (or of that file).  Returns
    (0, summary) when all hold, (1, the first that does not), (2, why the file cannot be
    read)."""
    from .errors import GClosureError

    try:
        doc, sc = _load(directory, scenario)
    except Unreadable as exc:
        return 2, str(exc)
    ck = _Checker(sc)
    entries = doc["classes"]
    index: dict = {}
    try:
        for n, d in enumerate(entries):
            where = f"class {n}"
            if not (isinstance(d, dict) and isinstance(d.get("ecf"), str)
                    and d.get("verdict") in ("closed", "not-closed")):
                raise Unreadable(f"{where}: needs ecf, robots and verdict (closed or not-closed)")
            robots = ck.robots(d.get("robots"), where)
            key = (d["ecf"], tuple(sorted(ck.multiset(robots).items())))
            if key in index:
                raise Failed(f"{where}: {d['ecf']} with these robots is listed twice")
            index[key] = n
        closed = pruned = 0
        for n, d in enumerate(entries):
            closed += d["verdict"] == "closed"
            pruned += d["verdict"] == "not-closed"
            _check_entry(ck, entries, index, n, set())
    except Unreadable as exc:
        return 2, str(exc)
    except Failed as exc:
        return 1, f"certificate does not hold: {exc}"
    except GClosureError as exc:
        return 1, f"certificate does not hold: {exc}"
    msg = (f"all {len(entries)} certificates hold: {closed} closed classes, {pruned} pruned "
           f"classes ({sc.name})")
    plans = Path(directory) / "plans"
    if Path(directory).is_dir() and plans.is_dir():
        from .plans import check_plan

        files = sorted(plans.glob("path-*.json"))
        for p in files:
            try:
                plan = json.loads(p.read_text(encoding="utf-8"))
            except (OSError, UnicodeDecodeError, ValueError) as exc:
                return 2, f"{p}: cannot read the plan ({exc})"
            bad = check_plan(plan, sc)
            if bad:
                return 1, f"plan does not hold: {p.name}: {bad[0]}"
        msg += (f"; {len(files)} plans hold (force and torque balance, friction cones, "
                "contact points on their features)")
    return 0, msg


def _check_entry(ck: _Checker, entries: list, index: dict, n: int, seen: set) -> None:
    from .contacts import parse_cf
    from .errors import GClosureError

    d = entries[n]
    robots = ck.robots(d.get("robots"), f"class {n}")
    where = f"class {n} ({d['ecf']}, robots {d.get('robots')})"
    if ck.done.get(n):
        return
    if n in seen:
        raise Failed(f"{where}: its 'by' references go round in a circle")
    seen.add(n)
    try:
        ecf = parse_cf(d["ecf"], where)
    except GClosureError as exc:
        raise Failed(str(exc)) from None
    if "by" in d:
        other = ck.robots(d["by"], where)
        m = index.get((d["ecf"], tuple(sorted(ck.multiset(other).items()))))
        if m is None or entries[m]["verdict"] != d["verdict"]:
            raise Failed(f"{where}: the class it refers to has no {d['verdict']} certificate")
        a, b = ck.multiset(other), ck.multiset(robots)
        if d["verdict"] == "closed":
            ok = all(b.get(k, 0) >= v for k, v in a.items())  # fewer robots close it
        else:
            ok = all(a.get(k, 0) >= v for k, v in b.items())  # more robots cannot close it
        if not ok or m == n:
            raise Failed(f"{where}: the class it refers to does not imply it")
        _check_entry(ck, entries, index, m, seen)
    elif d["verdict"] == "closed":
        ck.closed(ecf, robots, d.get("configuration"), where)
    else:
        ck.pruned(ecf, robots, d.get("cover"), where)
    ck.done[n] = True


