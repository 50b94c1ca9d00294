"""Plans a robot team can read: per step of a least-cost path, where the object is, where each
robot touches it and every contact force in newtons (docs/plans.md).

A plan is built from a run (:func:`gclosure.pipeline.run`): each step's mode at the
configuration tier 2 decided it at (:func:`gclosure.configuration.configuration`), with the
force distribution of :func:`gclosure.forces.distribute` (robot force limits from the robot
types' ``max_force``).  :func:`plan_json` gives the documented JSON document of one path;
:func:`write_plans` writes ``DIR/plans/path-K.json``; :func:`check_plan` re-checks one in plain
numpy (what ``gclosure verify`` runs).

World frame: z up, gravity along −z, metres and newtons.  The object's ``position`` is its
centre of mass, ``quaternion`` its orientation (w, x, y, z; scalar first).  Every contact lists
its contact points with the force at each, so balance can be re-checked exactly.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import GClosureError

__all__ = ["FORMAT", "VERSION", "centred_robots", "check_plan", "free_axes", "plan_json", "write_plans"]

FORMAT = "gclosure-plan"
VERSION = 1
FloatArray = NDArray[np.float64]

#: re-check tolerances: balance residual per unit of the weight; friction and feature distance
BALANCE_TOL = 1e-6
CONE_TOL = 1e-6
POINT_TOL = 1e-6


def _r(v: Any, nd: int = 9) -> Any:
    if v is None:
        return None
    a = np.asarray(v, float)
    if a.ndim == 0:
        return round(float(a), nd) + 0.0
    return [round(float(x), nd) + 0.0 for x in a.ravel()]


def _quaternion(R: FloatArray) -> list[float]:
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(R).as_quat()
    q = np.array([w, x, y, z])
    if q[0] < 0:  # one of the two: scalar part non-negative
        q = -q
    return [round(float(v), 12) + 0.0 for v in q]


def step_json(t2: Any, mode: Any, cost: int, rule: str | None, index: int) -> dict[str, Any]:
    """One step: the mode, its configuration and its forces (world frame, N)."""
    from .configuration import configuration

    sc = t2.ms.sc
    cfg = configuration(t2, mode, None)
    closed = str(cfg.verdict.status) == "closed" and cfg.posed
    obj, contacts, forces = _at(sc, cfg.pose, cfg.gens, cfg.placements, closed,
                                choose_axes=True)
    if not cfg.posed:
        forces = {"status": "no-configuration"}
    # among the configurations tier 2 knows for the mode (the one it decided at and its
    # structured samples), the plan takes the closed one whose largest robot force is least
    best = forces.get("largest_robot_force") if forces.get("status") == "balanced" else None
    for s in range(t2.st.samples):
        if best == 0.0:
            break
        alt = configuration(t2, mode, s)
        if not (alt.posed and str(alt.verdict.status) == "closed"):
            continue
        got = _at(sc, alt.pose, alt.gens, alt.placements, True, choose_axes=True)
        f = got[2]
        if f.get("status") == "balanced" and (best is None or f["largest_robot_force"] < best):
            best, cfg, (obj, contacts, forces) = f["largest_robot_force"], alt, got
    # and at the chosen pose, the robots on faces moved to their faces' centres (a push through
    # the middle of a face often needs the least torque from the others)
    if best is not None and best > 0.0 and cfg.posed:
        gens, placed = centred_robots(sc, cfg.gens, cfg.placements)
        if gens is not None:
            got = _at(sc, cfg.pose, gens, placed, True, choose_axes=True)
            f = got[2]
            if f.get("status") == "balanced" and f["largest_robot_force"] < best:
                obj, contacts, forces = got
                how = cfg.found if cfg.s is None else f"structured sample {cfg.s}"
                cfg_how = f"{how}, robots moved to their faces' centres"
                return _step(index, mode, rule, cost, cfg, obj, contacts, forces, cfg_how)
    return _step(index, mode, rule, cost, cfg, obj, contacts, forces,
                 cfg.found if cfg.s is None else f"structured sample {cfg.s}")


def _step(index: int, mode: Any, rule: str | None, cost: int, cfg: Any, obj: dict[str, Any],
          contacts: list[dict[str, Any]], forces: dict[str, Any], how: Any) -> dict[str, Any]:
    return {
        "index": index,
        "mode": {"ecf": mode.ecf.strings(), "rcf": mode.rcf.strings()},
        "rule": rule,
        "cost": cost,
        "tier2": {"status": str(cfg.verdict.status), "margin": _r(cfg.verdict.margin, 9),
                  "how": how},
        "object": obj,
        "contacts": contacts,
        "forces": forces,
    }


def centred_robots(sc: Any, gens: list[Any], placements: dict[str, Any]
                   ) -> tuple[list[Any] | None, dict[str, Any]]:
    """``gens`` with every single-point robot (a pusher, a transporter) on a face moved to the
    face's centroid, with its placements; (None, placements) when no robot moves.  A pusher's
    axis is then left to :func:`free_axes`."""
    from dataclasses import replace

    com = sc.obj.center_of_mass
    out, placed, moved = [], dict(placements), False
    counts: dict[str, int] = {}
    for g in gens:
        if g.source == "robot":
            counts[str(g.robot)] = counts.get(str(g.robot), 0) + 1
    for g in gens:
        if g.source == "robot" and counts[str(g.robot)] == 1:
            prim = sc.obj.primitive(g.pc.obj)
            if prim.kind == "face":
                c = sc.obj.vertices[sorted(prim.vertices)].mean(axis=0) - com
                g = replace(g, point=c)
                p, n, axis = placed.get(str(g.robot), (None, None, None))
                placed[str(g.robot)] = (c, _inward_normal(sc.obj, g.pc.obj) if n is None else n,
                                        axis)
                moved = True
        out.append(g)
    return (out if moved else None), placed


def transition_json(verifier: Any, a: Any, b: Any, rule: str, index: int) -> dict[str, Any]:
    """The transition from step ``index`` to the next: verified or not, and the configuration
    that links the two modes, with the forces of each mode there."""
    t2 = verifier.t2
    sc = t2.ms.sc
    tr = verifier.check(a, b, rule)
    out: dict[str, Any] = {"from": index, "to": index + 1, "rule": rule,
                           "verified": bool(tr.verified), "reason": tr.reason}
    if not tr.verified:
        return out
    for side, mode, pose, margin in (("from_mode", a, tr.pose_a, tr.margins[0]),
                                     ("to_mode", b, tr.pose_b, tr.margins[1])):
        gens = verifier.generators(mode, pose, tr.robots)
        obj, contacts, forces = _at(sc, pose, gens, {}, True)
        out[side] = {"mode": {"ecf": mode.ecf.strings(), "rcf": mode.rcf.strings()},
                     "tier2_margin": _r(margin, 9), "object": obj, "contacts": contacts,
                     "forces": forces}
    return out


def free_axes(sc: Any, gens: list[Any], placements: dict[str, Any]) -> list[Any]:
    """``gens`` with every pusher on a face free to choose its axis: an ``actuator-line``
    robot's force is along its axis, and the axis may lie anywhere inside the robot's friction
    cone about the face's inward normal (tier 2's axis set), so at a step the plan takes the
    force direction as the axis — the pusher's ray becomes that cone."""
    from dataclasses import replace

    out = []
    for g in gens:
        if g.source == "robot" and g.kind == "ray":
            rt = sc.robot(str(g.robot)).type
            prim = sc.obj.primitive(g.pc.obj)
            if rt.model == "actuator-line" and prim.kind == "face" and rt.mu > 0:
                nrm = placements.get(str(g.robot), (None, None, None))[1]
                n = _inward_normal(sc.obj, g.pc.obj) if nrm is None else np.asarray(nrm, float)
                g = replace(g, kind="cone", direction=n / np.linalg.norm(n), mu=float(rt.mu))
        out.append(g)
    return out


def _at(sc: Any, pose: Any, gens: list[Any], placements: dict[str, Any], closed: bool,
        choose_axes: bool = False) -> tuple[dict[str, Any], list[dict[str, Any]], dict[str, Any]]:
    """The object, the contacts and the forces of one configuration, world frame; with
    ``choose_axes`` the pushers on faces choose their axes (:func:`free_axes`)."""
    from .forces import ForceDistribution, distribute

    R, t = pose.rotation, pose.translation
    com = sc.obj.center_of_mass

    def world_point(p: Any) -> FloatArray:
        return R @ (np.asarray(p, float) + com) + t

    limits = {lab: rt.max_force for rt in sc.robot_types for lab in rt.labels
              if getattr(rt, "max_force", None) is not None}
    dist: ForceDistribution | None = None
    if choose_axes and closed:
        freed = free_axes(sc, gens, placements)
        dist = distribute(freed, sc.obj.mass, limits)
        if dist.status == "balanced":
            gens = freed
        else:  # solver trouble with the freed axes: the configuration's own axes
            dist = distribute(gens, sc.obj.mass, limits)
    elif closed:
        dist = distribute(gens, sc.obj.mass, limits)
    act = [g for g in gens if g.source != "gravity"]
    per_gen = dist.generator_forces if dist is not None and dist.status == "balanced" else None
    weight = sc.obj.mass * 9.81
    contacts: list[dict[str, Any]] = []
    groups: dict[tuple[str, str], list[int]] = {}
    for i, g in enumerate(act):
        key = ("robot", str(g.robot)) if g.source == "robot" else ("environment", str(g.pc))
        groups.setdefault(key, []).append(i)
    for (kind, name), idx in groups.items():
        g0 = act[idx[0]]
        pc = g0.pc
        assert pc is not None  # every environment and robot generator carries its contact
        pts = [world_point(act[i].point) for i in idx]
        fs = [R @ per_gen[i] for i in idx] if per_gen is not None else None
        total = sum(fs, np.zeros(3)) if fs is not None else None
        entry: dict[str, Any] = {"kind": kind}
        at = None
        if kind == "environment":
            n = R @ (np.asarray(g0.direction, float) / np.linalg.norm(g0.direction))
            entry.update({"feature": pc.other, "primitive": pc.obj, "state": pc.state,
                          "mu": _r(g0.mu if g0.kind == "cone" else 0.0)})
        else:
            rt = sc.robot(name).type
            p, nrm, axis = placements.get(name, (None, None, None))
            if nrm is None:  # no placement record: the primitive's normal, the point's mean
                nrm = _inward_normal(sc.obj, pc.obj)
                if rt.model == "actuator-line":
                    axis = np.asarray(g0.direction, float)
                if rt.model != "six-axis":
                    p = g0.point
            n = R @ (np.asarray(nrm, float) / np.linalg.norm(nrm))
            at = None if p is None else world_point(p)
            if g0.kind == "cone" and rt.model == "actuator-line" and per_gen is not None:
                f = sum((per_gen[i] for i in idx), np.zeros(3))  # the axis the plan chose
                # (a robot that only touches keeps the normal: a zero force has no direction)
                axis = f / np.linalg.norm(f) if np.linalg.norm(f) > CONE_TOL * weight else \
                    np.asarray(g0.direction, float)
            entry.update({"feature": name, "robot_type": rt.name, "model": rt.model,
                          "primitive": pc.obj, "state": pc.state, "mu": _r(rt.mu),
                          "axis": _r(None if axis is None else R @ np.asarray(axis, float))})
        if fs is not None and total is not None and kind == "environment":
            fn = np.array([f @ n for f in fs])
            cop = (sum((w * p for w, p in zip(fn, pts)), np.zeros(3)) / fn.sum()
                   if fn.sum() > 1e-12 * weight else np.mean(pts, axis=0))
        else:
            cop = np.mean(pts, axis=0)
        entry["point"] = _r(at if at is not None else cop)
        entry["normal"] = _r(n)
        entry["force"] = _r(total) if total is not None else None
        if total is not None:
            fnt = float(total @ n)
            entry["normal_force"] = _r(fnt, 6)
            entry["tangential_force"] = _r(float(np.linalg.norm(total - fnt * n)), 6)
            if kind == "robot":
                entry["force_mg"] = _r(float(np.linalg.norm(total)) / weight, 6)
        entry["points"] = [{"point": _r(p), "force": _r(f) if fs is not None else None}
                           for p, f in zip(pts, fs if fs is not None else [None] * len(pts))]
        contacts.append(entry)
    obj = {"position": _r(world_point(np.zeros(3))),
           "quaternion": _quaternion(R)}
    if dist is None:
        forces: dict[str, Any] = {"status": "not-closed"}
    else:
        forces = {"status": dist.status, "friction_margin": dist.friction_margin,
                  **({"reason": dist.reason} if dist.reason else {})}
        if dist.status == "balanced":
            forces.update({
                "largest_robot_force": _r(dist.largest_robot_force, 6),
                "largest_robot_force_mg": _r(dist.largest_robot_force / weight, 6),
                "total_robot_force": _r(dist.total_robot_force, 6)})
    return obj, contacts, forces


def _inward_normal(obj: Any, prim: str) -> FloatArray:
    """The inward normal of a face; of an edge or vertex, the mean of its faces' (unit)."""
    faces = sorted(obj.primitive(prim).faces)
    n = -np.mean(obj.face_normals[faces], axis=0)
    return np.asarray(n / np.linalg.norm(n), float)


def plan_json(result: Any, k: int) -> dict[str, Any]:
    """The plan of listed path ``k`` (1-based) of a run."""
    found = result.search
    if found is None or not found.paths:
        raise GClosureError("no least-cost path was found, so there is no plan")
    if not 1 <= k <= len(found.paths):
        raise GClosureError(f"path {k}: the run lists paths 1..{len(found.paths)}")
    t2 = result.evaluator()
    sc = t2.ms.sc
    path = found.paths[k - 1]
    steps = [step_json(t2, m, c, r, i) for i, (m, c, r) in enumerate(path)]
    doc = {"format": FORMAT, "version": VERSION, "scenario": sc.name, "path": k,
           "least_cost": found.least_cost, "tier": found.tier,
           "units": {"length": "m", "force": "N"}, "gravity": [0.0, 0.0, -9.81],
           "mass": sc.obj.mass, "weight": _r(sc.obj.mass * 9.81, 9), "steps": steps}
    verifier = getattr(result, "verifier", None)
    doc["transitions"] = ([transition_json(verifier, a, b, str(r), i)
                           for i, ((a, _, _), (b, _, r)) in enumerate(zip(path, path[1:]))]
                          if verifier is not None else None)
    # a step may also be held at the configurations its transitions link it by: the plan
    # takes, of those and its own, the one whose largest robot force is least
    for tr in doc["transitions"] or []:
        for side, i in (("to_mode", tr["to"]), ("from_mode", tr["from"])):
            link = tr.get(side)
            if link is None or link["forces"].get("status") != "balanced":
                continue
            st = steps[i]
            own = st["forces"].get("largest_robot_force") \
                if st["forces"].get("status") == "balanced" else None
            if own is None or link["forces"]["largest_robot_force"] < own:
                other = tr["from"] if side == "to_mode" else tr["to"]
                st.update({"object": link["object"], "contacts": link["contacts"],
                           "forces": link["forces"]})
                st["tier2"] = {"status": "closed", "margin": link["tier2_margin"],
                               "how": f"the configuration linking it to step {other}"}
    return doc


def write_plans(result: Any, directory: str | Path) -> list[Path]:
    """``DIR/plans/path-K.json`` for every listed path."""
    found = result.search
    if found is None or not found.paths:
        return []
    d = Path(directory) / "plans"
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise GClosureError(f"{d}: cannot create the directory ({exc.strerror})") from None
    out = []
    for k in range(1, len(found.paths) + 1):
        p = d / f"path-{k}.json"
        try:
            p.write_text(json.dumps(plan_json(result, k), indent=2, ensure_ascii=False) + "\n",
                         encoding="utf-8")
        except OSError as exc:
            raise GClosureError(f"{p}: cannot write ({exc.strerror})") from None
        out.append(p)
    return out


# ---------------------------------------------------------------------------- re-checking


def check_plan(doc: Any, sc: Any = None) -> list[str]:
    """Problems of a plan document, re-checked in plain numpy (empty: it holds): the format;
    per step with forces, force and torque balance with the weight at the centre of mass,
    every environment contact force inside its friction cone (a sliding contact: along its
    normal), robot forces within their limits, and — with the scenario ``sc`` — every contact
    point on the object's primitive and the environment feature it names."""
    bad: list[str] = []
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        return ["not a gclosure plan (format tag missing)"]
    if doc.get("version") != VERSION:
        return [f"plan version {doc.get('version')!r}, this gclosure reads {VERSION}"]
    steps = doc.get("steps")
    if not isinstance(steps, list) or not steps:
        return ["no steps"]
    weight = float(doc["weight"])
    for st in steps:
        where = f"step {st.get('index')}"
        try:
            bad += _check_step(st, weight, sc, where)
        except (KeyError, TypeError, ValueError) as exc:
            bad.append(f"{where}: malformed ({type(exc).__name__}: {exc})")
    for tr in doc.get("transitions") or []:
        where = f"transition {tr.get('from')}→{tr.get('to')}"
        try:
            bad += _check_transition(tr, steps, weight, sc, where)
        except (KeyError, TypeError, ValueError) as exc:
            bad.append(f"{where}: malformed ({type(exc).__name__}: {exc})")
    return bad


#: a contact change (1a) moves the object by the GCR witness walk's last step: at most this, in
#: units of the object's size and in radians
NEAR = 5e-3


def _check_transition(tr: dict[str, Any], steps: list[dict[str, Any]], weight: float, sc: Any,
                      where: str) -> list[str]:
    """A verified transition: both modes balanced at the linking configuration, the modes
    those of the two steps, and the configurations as the rule requires — one configuration
    for a robot change or a change of sliding, two next to each other (the robots' contact
    points unchanged on the object) for a contact change."""
    from scipy.spatial.transform import Rotation

    if not tr.get("verified"):
        return []
    bad: list[str] = []
    i, j = int(tr["from"]), int(tr["to"])
    if j != i + 1 or not 0 <= i < len(steps) - 1:
        return [f"{where}: not between consecutive steps"]
    a, b = tr["from_mode"], tr["to_mode"]
    if a["mode"] != steps[i]["mode"] or b["mode"] != steps[j]["mode"]:
        bad.append(f"{where}: its modes are not those of steps {i} and {j}")
    for side, cfg in (("from", a), ("to", b)):
        if cfg["forces"]["status"] != "balanced":
            bad.append(f"{where}: the {side} mode has no balance at the linking configuration")
        else:
            bad += _check_step(cfg, weight, sc, f"{where} ({side})")
    pa, pb = np.asarray(a["object"]["position"], float), np.asarray(b["object"]["position"], float)
    qa, qb = (np.asarray(c["object"]["quaternion"], float) for c in (a, b))
    Ra = Rotation.from_quat([qa[1], qa[2], qa[3], qa[0]])
    Rb = Rotation.from_quat([qb[1], qb[2], qb[3], qb[0]])
    ang = float((Ra.inv() * Rb).magnitude())
    size = float(sc.obj.scale) if sc is not None else 1.0
    dist = float(np.linalg.norm(pa - pb))
    if tr["rule"] == "1a":
        if dist > NEAR * size or ang > NEAR:
            bad.append(f"{where}: the two configurations of a contact change are not next to "
                       f"each other ({dist:.3g} m, {ang:.3g} rad)")
    elif dist > 1e-9 * size or ang > 1e-9:
        bad.append(f"{where}: a {tr['rule']} transition needs one configuration, got two "
                   f"({dist:.3g} m, {ang:.3g} rad apart)")
    # robots in both modes keep their contact points on the object
    pts: dict[str, list[np.ndarray]] = {}
    for cfg, R, p in ((a, Ra, pa), (b, Rb, pb)):
        for c in cfg["contacts"]:
            if c["kind"] == "robot":
                local = [R.inv().apply(np.asarray(x["point"], float) - p) for x in c["points"]]
                pts.setdefault(c["feature"], []).append(np.array(local))
    for lab, both in pts.items():
        if len(both) == 2 and (both[0].shape != both[1].shape
                               or np.abs(both[0] - both[1]).max() > 1e-6 * size):
            bad.append(f"{where}: robot {lab} moves on the object across the transition")
    return bad


def _check_step(st: dict[str, Any], weight: float, sc: Any, where: str) -> list[str]:
    from scipy.spatial.transform import Rotation

    bad: list[str] = []
    if st["forces"]["status"] != "balanced":
        return bad  # nothing to re-check: the step says it has no balance
    com = np.asarray(st["object"]["position"], float)
    q = np.asarray(st["object"]["quaternion"], float)
    if abs(np.linalg.norm(q) - 1) > 1e-9:
        bad.append(f"{where}: the quaternion is not a unit quaternion")
    R = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    F = np.array([0.0, 0.0, -weight])
    M = np.zeros(3)
    for c in st["contacts"]:
        n = np.asarray(c["normal"], float)
        mu = float(c["mu"])
        for pt in c["points"]:
            p, f = np.asarray(pt["point"], float), np.asarray(pt["force"], float)
            F += f
            M += np.cross(p - com, f)
            if c["kind"] == "environment":
                fn = float(f @ n)
                ft = float(np.linalg.norm(f - fn * n))
                if fn < -CONE_TOL * weight:
                    bad.append(f"{where}: {c['feature']}: the environment pulls (f_n = {fn:.3g})")
                elif c["state"] == "dn" and ft > CONE_TOL * weight:
                    bad.append(f"{where}: {c['feature']}: a sliding contact carries friction")
                elif ft > mu * fn + CONE_TOL * weight:
                    bad.append(f"{where}: {c['feature']}: a force outside its friction cone")
        if sc is not None:
            bad += _check_points(sc, c, R, com, where)
    scale = weight * max(1.0, float(np.abs(com).max()))
    if np.linalg.norm(F) > BALANCE_TOL * weight:
        bad.append(f"{where}: forces do not balance the weight (residual {np.linalg.norm(F):.3g} N)")
    if np.linalg.norm(M) > BALANCE_TOL * scale:
        bad.append(f"{where}: torques do not balance (residual {np.linalg.norm(M):.3g} N·m)")
    for c in st["contacts"]:
        if c["kind"] == "robot" and c.get("model") == "actuator-line" and c.get("axis"):
            # a pusher pushes along its axis, and its axis lies inside its friction cone
            u, n = np.asarray(c["axis"], float), np.asarray(c["normal"], float)
            f = np.asarray(c["force"], float)
            if float(np.linalg.norm(np.cross(f, u))) > CONE_TOL * weight \
                    or f @ u < -CONE_TOL * weight:
                bad.append(f"{where}: {c['feature']}: a pusher's force is not along its axis")
            if float(np.linalg.norm(np.cross(u, n))) > float(c["mu"]) * float(u @ n) + CONE_TOL:
                bad.append(f"{where}: {c['feature']}: its axis is outside its friction cone")
    if sc is not None:
        for c in st["contacts"]:
            if c["kind"] == "robot":
                cap = getattr(sc.robot(c["feature"]).type, "max_force", None)
                mag = float(np.linalg.norm(np.asarray(c["force"], float)))
                if cap is not None and mag > cap * (1 + 1e-6):
                    bad.append(f"{where}: {c['feature']}: {mag:.4g} N is above its limit {cap} N")
    return bad


def _check_points(sc: Any, c: dict[str, Any], R: FloatArray, com: FloatArray,
                  where: str) -> list[str]:
    """Every contact point on its object primitive (and, for the environment, its feature)."""
    bad = []
    obj = sc.obj
    prim = obj.primitive(c["primitive"])
    V = obj.vertices[list(prim.vertices)]
    for pt in c["points"]:
        x = R.T @ (np.asarray(pt["point"], float) - com) + obj.center_of_mass
        if _distance_to_hull(x, V) > POINT_TOL * obj.scale:
            bad.append(f"{where}: {c['feature']}: a contact point is off {c['primitive']}")
            break
        if c["kind"] == "environment":
            f = sc.env.feature(c["feature"])
            S = sc.env.solids[f.solid]
            w = np.asarray(pt["point"], float)
            planes = sorted(f.planes)
            if (np.abs(S.A[planes] @ w - S.b[planes]).max() > POINT_TOL * obj.scale
                    or (S.A @ w - S.b).max() > POINT_TOL * obj.scale):
                bad.append(f"{where}: {c['feature']}: a contact point is off the feature")
                break
    return bad


def _distance_to_hull(x: FloatArray, V: FloatArray) -> float:
    """Distance from ``x`` to the convex hull of the rows of ``V`` (a point, segment or convex
    polygon), by a small non-negative least-squares problem."""
    from scipy.optimize import nnls

    k = len(V)
    A = np.vstack([V.T, 1e3 * np.ones((1, k))])
    b = np.concatenate([x, [1e3]])
    w, _ = nnls(A, b)
    return float(np.linalg.norm(V.T @ w - x)) + abs(float(w.sum()) - 1) * float(
        np.abs(V).max() + 1)


