"""Independent brute-force oracle for gravity closure of a mode (method.md section 6).

Self-contained: numpy + scipy only.  From the package under test it uses nothing but the *data*
of a scenario returned by ``gclosure.load_scenario`` (object vertices / faces / primitive vertex
sets / centre of mass, environment half-space rows and face friction, robot types).  Poses,
contact checks, generators and the closure LP are written here from first principles.

Specification implemented
-------------------------
Scope: a convex polyhedral object (the shipped scenarios use a box) and environment solids that
are single half-spaces ``{x : a.x <= b}`` (``a`` the outward normal, pointing into free space).
ECF contacts pair an object face / edge / vertex with an environment *face*; robots touch object
*faces* only.

A **configuration** of the mode (ECF, RCF) is

* an object pose (R, t), world point = ``R x + t``, at which, for every environment solid, the
  object touches it exactly in the object primitive the ECF lists for it (or not at all when it
  lists none) and nowhere penetrates it.  This is checked from first principles by
  ``ecf_at_pose``: the contact set of a convex polytope with a supporting plane is the convex
  hull of the vertices on the plane, so the touched primitive is the one whose vertex set is
  exactly the set of vertices at distance 0;
* for each robot of the RCF a point strictly inside its face with the face's inward normal, and
  - ``actuator-line``: a unit push axis strictly inside the robot's friction cone
    (angle to the inward normal below ``atan(mu)``), giving one ray;
  - ``universal-joint``: the friction cone (robot mu) at the point;
  - ``six-axis``: a pad of side lengths ``pad`` centred at the point, in the face plane, turned by
    a random in-plane angle and lying inside the face, with a friction cone at each corner.
  The state letter (``ac`` / ``ps``) does not change a robot's generators: its model does.

Sampling (``sample_configuration``, ``iter_configurations``)
-----------------------------------
* Orientation: a Haar-uniform random rotation is projected by Gauss-Newton onto the equality
  constraints of the ECF (a face contact: ``R n_f = -N``; an edge contact: ``(R d_e).N = 0``; a
  vertex contact: none), with minimum-norm steps of a left perturbation ``R <- exp(w) R``.  These
  steps commute with rotations about the world normals and about the constrained body axes, so
  for one contact the projected orientation is uniform in the free angles: yaw for a face, yaw
  and the tilt angle over the whole circle for an edge, the whole sphere for a vertex.  Which
  orientations really give the ECF (for an edge: the tilt range in which that edge is the lowest)
  is then decided by ``ecf_at_pose``; the rest are rejected.  Several contacts: the same
  projection, not exactly uniform but with full support on the constraint set.
* Translation: along each touched plane's normal it is fixed by the support function; every
  untouched plane gets a random clearance in (0.02 L, L); the remaining directions are random
  in (-L, L).
* Robot points: uniform in the face polygon (area-weighted triangle fan).  Push axes: uniform on
  the open spherical cap of half-angle ``atan(axis_fraction * mu)``.

Closure (``closure_test``)
--------------------------
Generators, as unit wrench columns ``(f, (p - c) x f / L)`` in the world frame with moments about
the world centre of mass c and L the object's diameter:

* static environment contact: an inscribed ``sides``-sided pyramid of the friction cone (env
  face mu) at every contact vertex (all corners of a contact face, both ends of an edge, the
  vertex); a dynamic contact (or mu = 0): the normal ray at each of those points;
* robots as above (cones again as inscribed pyramids);
* gravity: the ray ``(0, 0, -1)`` through the centre of mass (the weight's size is free).

The configuration is closed iff the columns positively span R^6: rank 6 (SVD, singular values
relative to the largest, tolerance ``1e-8``) and a balance ``W lam = 0`` with every multiplier
strictly positive.  The LP writes ``lam = tau 1 + s`` (``s >= 0``), normalises ``sum(lam) = 1``
and maximises ``tau`` (HiGHS).  The reported margin is ``m * min(lam)`` (``m`` = number of
columns; 1 means all multipliers equal) after an exact re-projection of ``lam`` onto
``W lam = 0``; closed iff margin > 1e-7 and rank 6.  Since every pyramid lies inside its cone
and strictly positive pyramid weights put each force strictly inside its cone, a "closed" answer
is a valid certificate for the true cones; "not closed" is conservative (a configuration closed
only with forces between the pyramid and the cone is missed).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linprog

__all__ = [
    "parse_cf",
    "ecf_at_pose",
    "sample_configuration",
    "configuration_generators",
    "closure_test",
    "iter_configurations",
    "find_closing",
]

# ----------------------------------------------------------------------------------------------
# tolerances (relative to the object diameter L where they are lengths)
# ----------------------------------------------------------------------------------------------
TOUCH_TOL = 1e-9  # |distance| <= TOUCH_TOL * L: the vertex lies on the plane
CLEAR_TOL = 1e-6  # every other vertex must be at least this far (no near-ambiguous contacts)
GN_TOL = 1e-13  # Gauss-Newton residual accepted as an exact orientation constraint
RANK_TOL = 1e-8  # singular values below RANK_TOL * sigma_max count as zero
MARGIN_TOL = 1e-7  # closed iff the normalised minimum multiplier exceeds this


# ----------------------------------------------------------------------------------------------
# contact-formation strings
# ----------------------------------------------------------------------------------------------
_PC_RE = re.compile(r"\(\s*([A-Za-z]+\d+)\s*,\s*([A-Za-z]+\d+)\s*\)\s*(st|dn|ac|ps)")


def parse_cf(text: str) -> list[tuple[str, str, str]]:
    """Parse ``{(f2,F1)st, (e5,F3)dn}`` (or ``∅`` / ``{}`` / ``""``) into a list of
    ``(object primitive, other primitive, state)`` triples."""
    body = text.strip()
    if body in ("", "∅", "{}", "{∅}"):
        return []
    if body.startswith("{") and body.endswith("}"):
        body = body[1:-1]
    pcs = _PC_RE.findall(body)
    # everything that is not a PC must be separators only
    rest = _PC_RE.sub("", body).replace(",", "").strip()
    if rest:
        raise ValueError(f"cannot parse contact formation {text!r} (left over: {rest!r})")
    return [(a, b, s) for a, b, s in pcs]


# ----------------------------------------------------------------------------------------------
# small geometry helpers
# ----------------------------------------------------------------------------------------------
def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _cross(a, b) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross is slow on single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _expm_so3(w: np.ndarray) -> np.ndarray:
    """Rodrigues' formula: the rotation exp([w]x)."""
    th = float(np.linalg.norm(w))
    if th < 1e-15:
        return np.eye(3) + _skew(w)
    k = _skew(w / th)
    return np.eye(3) + math.sin(th) * k + (1.0 - math.cos(th)) * (k @ k)


def _haar_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly distributed rotation (normalised Gaussian quaternion)."""
    q = rng.standard_normal(4)
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _tangent_basis(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing the unit vector n to an orthonormal frame."""
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = _cross(n, a)
    t1 /= np.linalg.norm(t1)
    return t1, _cross(n, t1)


def _cone_edges(normal: np.ndarray, mu: float, sides: int) -> list[np.ndarray]:
    """Edges of the pyramid inscribed in the friction cone {f : |f_t| <= mu f_n} (edges on the
    cone's surface, so the pyramid lies inside the cone).  mu = 0: the normal ray alone."""
    if mu <= 0.0:
        return [normal.copy()]
    t1, t2 = _tangent_basis(normal)
    out = []
    for j in range(sides):
        a = 2.0 * math.pi * j / sides
        e = normal + mu * (math.cos(a) * t1 + math.sin(a) * t2)
        out.append(e / np.linalg.norm(e))
    return out


# ----------------------------------------------------------------------------------------------
# scenario data, read once into plain arrays
# ----------------------------------------------------------------------------------------------
@dataclass
class _Scene:
    verts: np.ndarray  # (nv, 3) object frame
    com: np.ndarray  # object frame
    L: float  # object diameter
    face_normals: np.ndarray  # (nf, 3) outward, object frame
    face_polys: list  # per face: (k, 3) polygon corners in cyclic order, object frame
    prim_vertices: dict  # label -> frozenset of vertex indices
    prim_kind: dict  # label -> 'face' | 'edge' | 'vertex'
    face_index: dict  # face label -> index into face_normals
    by_vertex_set: dict  # frozenset of vertex indices -> primitive label
    planes: list  # per env solid: (N unit outward, d, label, mu)
    env_label_to_solid: dict  # env face label -> solid index
    robots: dict  # robot label -> robot type


def _scene(scenario) -> _Scene:
    obj = scenario.obj
    verts = np.asarray(obj.vertices, float)
    com = np.asarray(obj.center_of_mass, float)
    L = float(max(np.linalg.norm(a - b) for a in verts for b in verts))
    fn = np.asarray(obj.face_normals, float)
    fn = fn / np.linalg.norm(fn, axis=1, keepdims=True)
    prims = obj.primitives if isinstance(obj.primitives, dict) else obj.primitives()
    prim_vertices = {lab: frozenset(p.vertices) for lab, p in prims.items()}
    prim_kind = {lab: p.kind for lab, p in prims.items()}
    face_index = {}
    for lab, p in prims.items():
        if p.kind == "face":
            (fi,) = tuple(p.faces)
            face_index[lab] = fi
    # polygon of each face in cyclic order: sort its vertices by angle about the face centroid
    # (own ordering, so nothing depends on how the package lists them)
    face_polys = [None] * len(fn)
    for lab, fi in face_index.items():
        pts = verts[sorted(prim_vertices[lab])]
        c = pts.mean(axis=0)
        t1, t2 = _tangent_basis(fn[fi])
        ang = np.arctan2((pts - c) @ t2, (pts - c) @ t1)
        face_polys[fi] = pts[np.argsort(ang)]
    by_vertex_set = {vs: lab for lab, vs in prim_vertices.items()}
    planes, env_label_to_solid = [], {}
    for si, solid in enumerate(scenario.env.solids):
        A = np.asarray(solid.A, float)
        b = np.asarray(solid.b, float)
        if A.shape[0] != 1:
            raise NotImplementedError("oracle_closure handles half-space solids only")
        nrm = float(np.linalg.norm(A[0]))
        label = solid.face_labels[0]
        planes.append((A[0] / nrm, float(b[0]) / nrm, label, float(solid.face_mu[0])))
        env_label_to_solid[label] = si
    robots = {}
    for rt in scenario.robot_types:
        for lab in rt.labels:
            robots[lab] = rt
    return _Scene(verts, com, L, fn, face_polys, prim_vertices, prim_kind, face_index,
                  by_vertex_set, planes, env_label_to_solid, robots)


# ----------------------------------------------------------------------------------------------
# first-principles contact check
# ----------------------------------------------------------------------------------------------
def _ecf_at_pose(sc: _Scene, R: np.ndarray, t: np.ndarray):
    """{env label: object primitive label} touched at pose (R, t), or None when the object
    penetrates a solid or a contact is numerically ambiguous (a vertex almost, but not exactly,
    on a plane) or the touched vertex set is not a primitive."""
    world = sc.verts @ R.T + t
    out = {}
    for N, d, label, _mu in sc.planes:
        dist = world @ N - d  # >= 0 in free space
        if dist.min() < -TOUCH_TOL * sc.L:
            return None  # penetration
        on = np.abs(dist) <= TOUCH_TOL * sc.L
        if not on.any():
            if dist.min() < CLEAR_TOL * sc.L:
                return None  # grazing: ambiguous
            continue
        if dist[~on].size and dist[~on].min() < CLEAR_TOL * sc.L:
            return None  # another vertex nearly on the plane: ambiguous
        prim = sc.by_vertex_set.get(frozenset(np.flatnonzero(on).tolist()))
        if prim is None:
            return None
        out[label] = prim
    return out


def ecf_at_pose(scenario, R, t) -> dict | None:
    """Public form of the contact check: ``{env face label: object primitive label}`` at the pose
    (world point = R x + t), or None for penetration / ambiguous contact."""
    return _ecf_at_pose(_scene(scenario), np.asarray(R, float), np.asarray(t, float))


# ----------------------------------------------------------------------------------------------
# sampling one configuration
# ----------------------------------------------------------------------------------------------
def _project_orientation(sc: _Scene, R: np.ndarray, contacts) -> np.ndarray | None:
    """Gauss-Newton projection of R onto the orientation equalities of the contacts
    (list of (object primitive label, env unit normal N)); None if it does not converge."""
    eqs = []
    for prim, N in contacts:
        kind = sc.prim_kind[prim]
        if kind == "face":
            eqs.append(("face", sc.face_normals[sc.face_index[prim]], N))
        elif kind == "edge":
            i, j = sorted(sc.prim_vertices[prim])
            dvec = sc.verts[j] - sc.verts[i]
            eqs.append(("edge", dvec / np.linalg.norm(dvec), N))
        # vertex: no equality
    if not eqs:
        return R
    for _ in range(60):
        res, jac = [], []
        for kind, v, N in eqs:
            Rv = R @ v
            if kind == "face":  # R n_f + N = 0 ; d(R n_f) = w x R n_f = -[R n_f]x w
                res.extend(Rv + N)
                jac.extend(-_skew(Rv))
            else:  # (R d).N = 0 ; d/dw = (R d x N)^T
                res.append(Rv @ N)
                jac.append(_cross(Rv, N))
        res = np.asarray(res)
        if np.linalg.norm(res) < GN_TOL:
            u, _, vt = np.linalg.svd(R)  # remove round-off drift from orthonormality
            return u @ vt
        w = -np.linalg.lstsq(np.asarray(jac), res, rcond=1e-10)[0]
        step = np.linalg.norm(w)
        if step > 1.0:  # damp huge steps (far from the constraint set)
            w *= 1.0 / step
        R = _expm_so3(w) @ R
    return None


def _sample_translation(sc: _Scene, R: np.ndarray, touched: set, rng) -> np.ndarray:
    """t such that every touched plane supports the object, every other plane is at a random
    clearance in (0.02 L, L); free directions random in (-L, L)."""
    Ns, rhs = [], []
    for N, d, label, _mu in sc.planes:
        h = float((sc.verts @ R.T @ N).min())  # support of R*object in direction N (min)
        clearance = 0.0 if label in touched else rng.uniform(0.02, 1.0) * sc.L
        Ns.append(N)
        rhs.append(d - h + clearance)
    M = np.asarray(Ns).reshape(-1, 3)
    if np.linalg.matrix_rank(M) < M.shape[0]:
        raise NotImplementedError("oracle_closure needs linearly independent environment planes")
    t = np.linalg.lstsq(M, np.asarray(rhs), rcond=None)[0] if len(Ns) else np.zeros(3)
    # random component in the null space of the plane normals
    null = np.linalg.svd(M)[2][M.shape[0]:] if len(Ns) else np.eye(3)
    for z in null:
        t = t + rng.uniform(-1.0, 1.0) * sc.L * z
    return t


def _uniform_in_polygon(poly: np.ndarray, rng) -> np.ndarray:
    """A uniform random point of a convex polygon (area-weighted fan triangulation)."""
    a = poly[0]
    tris = [(a, poly[i], poly[i + 1]) for i in range(1, len(poly) - 1)]
    areas = np.array([np.linalg.norm(np.cross(b - a, c - a)) for a, b, c in tris])
    k = rng.choice(len(tris), p=areas / areas.sum())
    p0, p1, p2 = tris[k]
    r1, r2 = rng.random(2)
    if r1 + r2 > 1.0:
        r1, r2 = 1.0 - r1, 1.0 - r2
    return p0 + r1 * (p1 - p0) + r2 * (p2 - p0)


def _inside_polygon(poly: np.ndarray, normal: np.ndarray, p: np.ndarray, margin: float) -> bool:
    """p (in the plane of the convex polygon) strictly inside it, by more than margin."""
    c = poly.mean(axis=0)
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        inward = np.cross(normal, b - a)
        inward /= np.linalg.norm(inward)
        if inward @ (c - a) < 0:
            inward = -inward
        if inward @ (p - a) <= margin:
            return False
    return True


def _uniform_in_cap(axis: np.ndarray, half_angle: float, rng) -> np.ndarray:
    """A unit vector uniform on the open spherical cap of the given half-angle about axis."""
    while True:
        cz = rng.uniform(math.cos(half_angle), 1.0)
        if math.acos(min(1.0, cz)) < half_angle:
            break
    phi = rng.uniform(0.0, 2.0 * math.pi)
    sz = math.sqrt(max(0.0, 1.0 - cz * cz))
    t1, t2 = _tangent_basis(axis)
    v = cz * axis + sz * (math.cos(phi) * t1 + math.sin(phi) * t2)
    return v / np.linalg.norm(v)


def _check_mode(sc: _Scene, ecf, rcf):
    """Validate labels and scope; return the ECF as {env label: (object prim, state)}."""
    ecf_map = {}
    for prim, env, state in ecf:
        if prim not in sc.prim_kind:
            raise ValueError(f"unknown object primitive {prim!r}")
        if env not in sc.env_label_to_solid:
            raise NotImplementedError(f"{env!r}: only environment faces of half-space solids")
        if state not in ("st", "dn"):
            raise ValueError(f"environment contact state must be st or dn, got {state!r}")
        if env in ecf_map:
            raise ValueError(f"two contacts on {env}")
        ecf_map[env] = (prim, state)
    blocked = {prim for prim, _env, _s in ecf if sc.prim_kind[prim] == "face"}
    seen = set()
    for face, rob, state in rcf:
        if rob not in sc.robots:
            raise ValueError(f"unknown robot {rob!r}")
        if rob in seen:
            raise ValueError(f"robot {rob} listed twice")
        seen.add(rob)
        if sc.prim_kind.get(face) != "face":
            raise NotImplementedError(f"robots on faces only, got {face!r}")
        if face in blocked:
            raise ValueError(f"robot {rob} on {face}, which lies on an environment face")
        if state not in ("ac", "ps"):
            raise ValueError(f"robot contact state must be ac or ps, got {state!r}")
        if sc.robots[rob].model not in ("actuator-line", "universal-joint", "six-axis"):
            raise NotImplementedError(sc.robots[rob].model)
    return ecf_map


def _sample_robot(sc: _Scene, R, t, face: str, rt, rng, axis_fraction: float):
    """One robot contact on the face: dict with world point, inward normal, and model data."""
    fi = sc.face_index[face]
    poly = sc.face_polys[fi]
    n_out = sc.face_normals[fi]
    for _ in range(1000):
        x = _uniform_in_polygon(poly, rng)
        if not _inside_polygon(poly, n_out, x, 1e-9 * sc.L):
            continue
        rec = {"face": face, "model": rt.model, "mu": float(rt.mu),
               "point_object": x, "point": R @ x + t, "normal": -(R @ n_out)}
        if rt.model == "actuator-line":
            half = math.atan(axis_fraction * float(rt.mu))
            rec["axis"] = _uniform_in_cap(rec["normal"], half, rng) if half > 0 else rec["normal"]
        elif rt.model == "six-axis":
            a, b = (float(v) for v in rt.pad)
            t1, t2 = _tangent_basis(n_out)
            ang = rng.uniform(0.0, math.pi)
            u1 = math.cos(ang) * t1 + math.sin(ang) * t2
            u2 = np.cross(n_out, u1)
            corners = [x + sa * a / 2 * u1 + sb * b / 2 * u2 for sa in (-1, 1) for sb in (-1, 1)]
            if not all(_inside_polygon(poly, n_out, c, 1e-9 * sc.L) for c in corners):
                continue  # pad must lie inside the face
            rec["pad_corners_object"] = np.array(corners)
            rec["pad_corners"] = np.array(corners) @ R.T + t
        return rec
    raise ValueError(f"could not place a {rt.model} robot on {face}")


def _sample(sc: _Scene, ecf_map, rcf, rng, axis_fraction: float, max_tries: int = 200):
    """One configuration of the mode, or None after max_tries rejected poses."""
    normals = {label: N for N, _d, label, _mu in sc.planes}
    contacts = [(prim, normals[env]) for env, (prim, _s) in ecf_map.items()]
    wanted = {env: prim for env, (prim, _s) in ecf_map.items()}
    for _ in range(max_tries):
        R = _project_orientation(sc, _haar_rotation(rng), contacts)
        if R is None:
            continue
        t = _sample_translation(sc, R, set(wanted), rng)
        if _ecf_at_pose(sc, R, t) != wanted:
            continue  # wrong primitive lowest (e.g. tilt out of the edge's range)
        env = []
        for N, _d, label, mu in sc.planes:
            if label not in wanted:
                continue
            prim, state = ecf_map[label]
            idx = sorted(sc.prim_vertices[prim])
            env.append({"object": prim, "env": label, "state": state, "mu": mu,
                        "normal": N.copy(), "points": sc.verts[idx] @ R.T + t})
        robots = []
        for face, rob, state in rcf:
            rec = _sample_robot(sc, R, t, face, sc.robots[rob], rng, axis_fraction)
            rec.update(robot=rob, state=state)
            robots.append(rec)
        return {"R": R, "t": t, "com": R @ sc.com + t, "L": sc.L,
                "env_contacts": env, "robots": robots}
    return None


def sample_configuration(scenario, ecf: str, rcf: str = "∅", seed: int = 0,
                         axis_fraction: float = 1.0) -> dict | None:
    """One random configuration of the mode (see the module docstring), or None."""
    sc = _scene(scenario)
    ecf_l, rcf_l = parse_cf(ecf), parse_cf(rcf)
    return _sample(sc, _check_mode(sc, ecf_l, rcf_l), rcf_l, np.random.default_rng(seed),
                   axis_fraction)


# ----------------------------------------------------------------------------------------------
# generators and the closure LP
# ----------------------------------------------------------------------------------------------
def configuration_generators(config: dict, sides: int = 8, with_sources: bool = False):
    """6 x m matrix of unit wrench columns (f, (p - c) x f / L) of a configuration.

    With ``with_sources`` also a list giving, per column, ``(source, point)``: source is
    ``("env", i)`` (i-th entry of ``env_contacts``), ``("robot", i)`` or ``("gravity", 0)``,
    and point the world point the force acts at."""
    c, L = config["com"], config["L"]
    pts, forces, sources = [], [], []  # per column: point, force direction, source

    def add(p, fs, src):
        for f in fs:
            pts.append(p)
            forces.append(f)
            sources.append((src, p))

    for i, ct in enumerate(config["env_contacts"]):
        mu = ct["mu"] if ct["state"] == "st" else 0.0
        for p in ct["points"]:
            add(p, _cone_edges(ct["normal"], mu, sides), ("env", i))
    for i, rb in enumerate(config["robots"]):
        if rb["model"] == "actuator-line":
            add(rb["point"], [rb["axis"]], ("robot", i))
        elif rb["model"] == "universal-joint":
            add(rb["point"], _cone_edges(rb["normal"], rb["mu"], sides), ("robot", i))
        else:  # six-axis: cones at the pad corners
            for q in rb["pad_corners"]:
                add(q, _cone_edges(rb["normal"], rb["mu"], sides), ("robot", i))
    add(c, [np.array([0.0, 0.0, -1.0])], ("gravity", 0))  # gravity through the centre of mass
    F = np.array(forces)
    W = np.hstack([F, np.cross(np.array(pts) - c, F) / L])
    W = (W / np.linalg.norm(W, axis=1, keepdims=True)).T
    return (W, sources) if with_sources else W


def closure_test(W: np.ndarray) -> dict:
    """Do the columns of W positively span R^6?  Returns closed, margin, rank, sigma_min and the
    multipliers lam (sum 1) of the best balance W lam = 0."""
    W = np.asarray(W, float)
    m = W.shape[1]
    sv = np.linalg.svd(W, compute_uv=False)
    rank = int((sv > RANK_TOL * sv[0]).sum()) if sv.size else 0
    out = {"closed": False, "margin": 0.0, "rank": rank,
           "sigma_min": float(sv[-1]) / float(sv[0]) if W.shape[0] <= m else 0.0, "lam": None}
    if rank < W.shape[0]:
        return out  # cannot positively span: skip the LP
    # variables (s_1..s_m, tau); lam = s + tau*1 ; W lam = 0 ; sum lam = 1 ; max tau
    Aeq = np.vstack([np.hstack([W, W.sum(axis=1, keepdims=True)]),
                     np.concatenate([np.ones(m), [float(m)]])[None, :]])
    beq = np.concatenate([np.zeros(W.shape[0]), [1.0]])
    cost = np.zeros(m + 1)
    cost[-1] = -1.0
    res = linprog(cost, A_eq=Aeq, b_eq=beq, bounds=[(0, None)] * m + [(None, None)],
                  method="highs")
    if res.status != 0:
        return out
    lam = res.x[:m] + res.x[m]
    # exact re-projection onto W lam = 0 (W has full row rank), then read off the margin
    lam = lam - np.linalg.pinv(W) @ (W @ lam)
    margin = float(m * lam.min())
    out.update(margin=margin, lam=lam, closed=bool(margin > MARGIN_TOL))
    return out


# ----------------------------------------------------------------------------------------------
# the search
# ----------------------------------------------------------------------------------------------
def iter_configurations(scenario, ecf: str, rcf: str = "∅", n: int = 1000, seed: int = 0,
                        axis_fraction: float = 1.0):
    """Yield n random configurations of the mode (dicts as in ``sample_configuration``).

    Raises ValueError when the mode is malformed or the first 2000 candidate poses all fail
    (the ECF is then taken to be geometrically invalid)."""
    sc = _scene(scenario)
    ecf_l, rcf_l = parse_cf(ecf), parse_cf(rcf)
    ecf_map = _check_mode(sc, ecf_l, rcf_l)
    rng = np.random.default_rng(seed)
    made = failed = 0  # configurations produced / sampling rounds (200 poses each) that failed
    while made < n:
        config = _sample(sc, ecf_map, rcf_l, rng, axis_fraction)
        if config is None:
            failed += 1
            if made == 0 and failed >= 10:
                raise ValueError(f"no configuration of ECF {ecf} found: not geometrically valid?")
            if failed > n:
                return
            continue
        made += 1
        yield config


def find_closing(scenario, ecf: str, rcf: str, n: int = 10_000, seed: int = 0,
                 sides: int = 8, axis_fraction: float = 1.0) -> dict | None:
    """Search n random configurations of the mode (ECF, RCF) for one that is gravity-closed.

    Returns a dict describing the first closing configuration found -- ``R`` (object rotation,
    world = R x + t), ``t``, ``com`` (world), ``L``, ``env_contacts`` (per contact: object / env
    label, state, mu, env unit normal, world contact points), ``robots`` (per robot: label,
    state, face, model, mu, world ``point`` and ``point_object``, inward unit ``normal``, unit
    push ``axis`` for actuator-line, ``pad_corners`` for six-axis), ``margin`` (normalised
    minimum multiplier, > 1e-7), ``rank``, ``sigma_min``, ``lam`` (multipliers of the columns of
    ``generators``, the 6 x m unit wrench matrix) and ``sample`` (0-based index of the
    configuration) -- or None if none of the n configurations closes.

    ``sides``: sides of the inscribed friction pyramids; ``axis_fraction``: push axes are drawn
    within ``atan(axis_fraction * mu)`` of the inward normal.  Raises ValueError when the mode is
    malformed or no configuration of the ECF can be produced (geometrically invalid ECF).
    """
    for k, config in enumerate(iter_configurations(scenario, ecf, rcf, n, seed, axis_fraction)):
        W = configuration_generators(config, sides)
        verdict = closure_test(W)
        if verdict["closed"]:
            config.update(verdict, generators=W, sample=k)
            return config
    return None
