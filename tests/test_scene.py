"""The contact kernel's exposed feature (scene.py) against a brute-force one.

Oracle: for a direction u, the exposed face of a solid S = {x : A x <= b} is the set of maximisers
of u·x over S, computed by linear programming (scipy's HiGHS): the support value h, then for each
plane whether its slack can be positive on {x in S : u·x >= h}.  The planes with zero slack on
the whole face name it; the face's dimension (3 − rank of those planes) says facet, edge or
vertex.  Directions are random, and exactly degenerate: facet normals, sums of the two normals of
an edge, sums of every vertex's normals, and directions on the boundary between cones.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from gclosure.geometry import ConvexObject, Environment, Solid
from gclosure.contacts import CF
from gclosure.scene import exposed, exposed_many


_TIGHT = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


def brute_exposed(S: Solid, u: np.ndarray) -> frozenset[int] | None:
    """The planes tight on the face of ``S`` exposed by ``u``; None when unbounded."""
    r = linprog(-u, A_ub=S.A, b_ub=S.b, bounds=[(None, None)] * 3, method="highs", options=_TIGHT)
    if r.status == 3:
        return None
    assert r.status == 0, r.message
    h = -r.fun
    A = np.vstack([S.A, -u[None]])
    b = np.concatenate([S.b, [-h + 1e-12]])
    tight = []
    for i in range(len(S.b)):
        q = linprog(S.A[i], A_ub=A, b_ub=b, bounds=[(None, None)] * 3, method="highs",
                    options=_TIGHT)
        # min of A_i x over the face: tight when it is b_i (slack zero on the whole face)
        if q.status == 0 and S.b[i] - q.fun < 1e-7:
            tight.append(i)
    return frozenset(tight)


def solids() -> list[Solid]:
    rng = np.random.default_rng(11)
    out = []
    shapes = [
        np.array([[x, y, z] for x in (1, 1.5) for y in (2, 2.5) for z in (0, 0.5)]),  # a crate
        np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 0.7]]),     # pyramid
        np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.]]),
    ]
    shapes += [rng.normal(size=(9, 3)) for _ in range(4)]
    for pts in shapes:
        o = ConvexObject.from_points(pts)
        m = len(o.face_offsets)
        out.append(Solid("s", o.face_normals, o.face_offsets, [0.3] * m, [None] * m))
    # unbounded ones: a step (two planes) and a wedge-shaped trough side (three planes)
    out.append(Solid("step", np.array([[0, 0, 1.0], [1, 0, 0]]), np.array([0.2, 0.0]),
                     [0.3, 0.3], [None, None]))
    out.append(Solid("ridge", np.array([[0, 0.6, 0.8], [0, -0.6, 0.8], [1, 0, 0]]),
                     np.array([0.0, 0.0, 1.0]), [0.3] * 3, [None] * 3))
    for s in out:
        Environment([s])  # computes the features
    return out


def directions(S: Solid, rng) -> np.ndarray:
    D = [S.A[k] for k in range(len(S.b))]
    for key in S.edge_of_planes:
        k, l = sorted(key)
        D.append(S.A[k] + S.A[l])
        D.append(S.A[k] + 1e-2 * S.A[l])  # inside the edge cone, next to its boundary
    for v in S.vertices:
        D.append(S.A[sorted(v.planes)].sum(axis=0))
        idx = sorted(v.planes)
        D.append(S.A[idx[0]] + S.A[idx[1]])  # on the cone boundary: an edge's (or nothing)
    D += list(rng.normal(size=(40, 3)))
    D = np.array(D, float)
    return D / np.linalg.norm(D, axis=1, keepdims=True)


@pytest.mark.parametrize("si", range(9))
def test_exposed_feature_agrees_with_linear_programming(si):
    S = solids()[si]
    rng = np.random.default_rng(si)
    U = directions(S, rng)
    many = exposed_many(S, U)
    checked = 0
    for u, got in zip(U, many):
        assert got is exposed(S, u) or got == exposed(S, u)  # scalar and vectorised agree
        want = brute_exposed(S, u)
        if want is None:
            assert got is None
            continue
        dim = 3 - np.linalg.matrix_rank(S.A[sorted(want)]) if want else 3
        if dim == 3:
            continue  # u = 0 cannot happen; an empty tight set means unbounded face
        expected = {2: "face", 1: "edge", 0: "vertex"}[dim]
        if expected == "edge" and frozenset(want) not in S.edge_of_planes:
            assert got is None
            continue
        assert got is not None, (u, want)
        assert got.kind == expected and got.planes == frozenset(want), (u, got, want)
        checked += 1
    assert checked >= len(S.b)


def test_every_edge_of_a_crate_is_exposed_by_its_cone():
    """The bug the kernel fixed: of four parallel edges only the first was recognised."""
    S = solids()[0]
    for key, e in S.edge_of_planes.items():
        k, l = sorted(key)
        u = S.A[k] + S.A[l]
        assert exposed(S, u / np.linalg.norm(u)) is e


# ----------------------------------------------------------------------------------------------
# one kernel, tolerances in one place (read from the source, not from the running code)
# ----------------------------------------------------------------------------------------------
_SRC = __import__("pathlib").Path(__file__).resolve().parents[1] / "src" / "gclosure"


def _float_literals(path):
    import ast

    tree = ast.parse(path.read_text(encoding="utf-8"))
    return [(node.lineno, node.value) for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, float)]


@pytest.mark.parametrize("module", ["ecf.py", "geometry.py", "scene.py", "so3.py"])
def test_no_bare_tolerances(module):
    """Every comparison threshold of the geometry is a named field of TOL: no float literal of a
    tolerance's size (1e-15 .. 1e-5) is left in these modules."""
    bare = [(line, v) for line, v in _float_literals(_SRC / module) if 1e-15 <= abs(v) <= 1e-5]
    assert not bare, f"{module}: bare tolerance literals at {bare}"


def test_no_module_reaches_into_the_enumerator():
    """The contact kernel is public: no module imports a private name of ecf.py."""
    import ast

    offenders = []
    for path in sorted(_SRC.glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module in ("ecf", "gclosure.ecf"):
                offenders += [f"{path.name}: {a.name}" for a in node.names
                              if a.name.startswith("_")]
    assert not offenders, offenders


@pytest.mark.parametrize("theta", [1e-4, 1e-2, 0.3])
def test_a_face_on_an_edge_touches_along_the_edge_even_nearly_flush(theta):
    """The step's block (x >= 0, z <= 0.15) and its edge E2 (x = 0, z = 0.15, along y); the box's
    face f1 leans on the edge, its plane through the edge line and tilted by ``theta`` from the
    riser.  The contact points tier 2 uses lie on the edge line (both of E2's planes) and on f1:
    the clip of the face against the block alone keeps a sliver within the contact tolerance of
    the riser, tolerance / theta wide, which for a nearly flush face is far off the edge."""
    from gclosure.contacts import parse_cf
    from gclosure.scenario import load_scenario
    from gclosure.scene import Pose, Scene
    from gclosure.wrenches import env_contacts

    sc = load_scenario("step")
    ctx = Scene(sc.obj, sc.env)
    c, s = np.cos(theta), np.sin(theta)
    R = np.array([[0.0, -c, s], [1.0, 0.0, 0.0], [0.0, s, c]])  # x → y (the edge), −y → n
    n = np.array([c, 0.0, -s])                                    # f1's outward normal
    assert np.allclose(R @ np.array([0.0, -1.0, 0.0]), n) and np.isclose(np.linalg.det(R), 1)
    w = R[:, 2]
    t = np.array([0.0, 0.0, 0.15]) + 0.1 * w - R @ np.array([0.0, -0.3, 0.0])
    (ct,) = env_contacts(ctx, parse_cf("(f1,E2)st"), Pose.of(R, t))
    S = sc.env.solids[1]
    X = ct.points @ R.T + t            # relative to the centre of mass, which is the origin
    assert len(X) == 2
    assert np.abs(X @ S.A.T - S.b).max() < 1e-12
    assert np.abs(ct.points @ sc.obj.face_normals[0] - sc.obj.face_offsets[0]).max() < 1e-12
    assert np.isclose(abs(X[0, 1] - X[1, 1]), 0.8)  # the face's whole width along the edge
    assert np.allclose(R @ ct.normal, -n)


@pytest.mark.parametrize("theta", [1e-5, 1e-2, 0.7])
def test_an_edge_crossing_an_edge_touches_at_the_crossing_even_nearly_parallel(theta):
    """The box's edge between f1 and f2 crosses the step's edge E2 at an angle ``theta``: the
    contact point tier 2 uses is the crossing, on both lines, however small the angle (the clip
    keeps a stretch of the object's edge tolerance / angle long)."""
    from gclosure.contacts import parse_cf
    from gclosure.scenario import load_scenario
    from gclosure.scene import Pose, Scene
    from gclosure.wrenches import env_contacts

    sc = load_scenario("step")
    obj = sc.obj
    ctx = Scene(obj, sc.env)
    (edge,) = [lab for lab in obj.labels() if obj.primitive(lab).kind == "edge"
               and set(obj.primitive(lab).faces) == {0, 1}]
    c, s = np.cos(theta), np.sin(theta)
    eu, ep = np.array([s, c, 0.0]), np.array([c, -s, 0.0])
    R = np.column_stack([eu, -ep, np.array([0.0, 0.0, 1.0])])
    assert np.isclose(np.linalg.det(R), 1)
    t = np.array([0.0, 0.0, 0.15]) - R @ np.array([0.1, -0.3, -0.25])
    (ct,) = env_contacts(ctx, parse_cf(f"({edge},E2)st"), Pose.of(R, t))
    (p,) = ct.points
    S = sc.env.solids[1]
    assert np.abs(S.A @ (R @ p + t) - S.b).max() < 1e-12          # on E2's line
    assert abs(p[1] + 0.3) < 1e-12 and abs(p[2] + 0.25) < 1e-12   # on the box's edge
    assert abs(p[0] - 0.1) < 1e-9


@pytest.mark.parametrize("name", ["corner", "step"])
def test_the_batched_pose_check_is_the_pose_check(name):
    """pose_cf_many (half-spaces decided for a whole batch, other solids pose by pose) against
    pose_cf, pose by pose: every witness of every primitive CF, each nudged off its contacts by
    amounts on both sides of the contact tolerance (turns and shifts), and random poses."""
    from scipy.spatial.transform import Rotation

    from gclosure import enumerate_ecfs, load_scenario
    from gclosure.scene import Pose, Scene, pose_cf, pose_cf_many

    sc = load_scenario(name)
    res = enumerate_ecfs(sc.obj, sc.env)
    ctx = Scene(sc.obj, sc.env)
    rng = np.random.default_rng(11)
    poses = []
    for cf in res.primitive_cfs[::3]:
        w = res.witnesses[cf][0]
        poses.append(w)
        for size in (0.3, 1.0, 3.0, 1e3):  # multiples of the contact tolerance
            d = size * ctx.tol
            turn = Rotation.from_rotvec(rng.normal(size=3) * d / ctx.scale).as_matrix()
            poses.append(Pose.of(turn @ w.rotation, w.translation + rng.normal(size=3) * d))
    centre = np.asarray(ctx.center)
    for _ in range(200):
        poses.append(Pose.of(Rotation.random(random_state=rng).as_matrix(),
                             centre + rng.normal(size=3) * ctx.scale))
    got = pose_cf_many(ctx, poses)
    want = [pose_cf(ctx, p) for p in poses]
    assert got == want
    kinds = {"apart" if cf == CF() else "none" if cf is None else "touch" for cf in want}
    assert kinds == {"apart", "none", "touch"}


def test_the_bounded_solid_shortcuts_are_the_full_separating_axis_test():
    """solid_contact decides a bounded solid from the facet normals and, for the other axes, the
    solid's vertices (exposed features only where an axis can be tight): the same CF as with
    every axis's exposed feature, at poses on both sides of the contact tolerance around touching
    a crate and a pyramid (faces, edges and vertices of both, random turns)."""
    import dataclasses

    from scipy.spatial.transform import Rotation

    from gclosure.scene import Pose, Scene, _cones, pose_cf

    obj = ConvexObject.from_points(np.array([[x, y, z] for x in (-0.2, 0.2) for y in (-0.15, 0.15)
                                             for z in (-0.1, 0.1)]))
    rng = np.random.default_rng(5)
    ss = solids()
    checked = touching = 0
    for S in (ss[0], ss[1]):
        env = Environment([Solid("s", S.A, S.b, [0.5] * len(S.b), [None] * len(S.b))])
        ctx = Scene(obj, env)
        solid = env.solids[0]
        corners = np.array([v.point for v in solid.vertices])
        poses = []
        for _ in range(200):
            # a random turn, or a turn about z (object edges parallel to the crate's faces),
            # exactly or tilted by ~1e-10 rad: cross-product axes within the cone tolerance of a
            # facet normal, whose facet's support value is not the vertices' to the last digits
            R = Rotation.from_euler("z", rng.choice([0, np.pi / 2, 0.3])).as_matrix()
            pick = rng.random()
            if pick < 0.4:
                R = Rotation.random(random_state=rng).as_matrix()
            elif pick < 0.7:
                R = Rotation.from_rotvec(rng.normal(size=3) * 3e-10).as_matrix() @ R
            X0 = ctx.V @ R.T
            if rng.random() < 0.5:  # an object vertex or edge or face on a facet of the solid
                k = rng.integers(len(solid.b))
                u = solid.A[k]
                on = corners[np.abs(corners @ u - solid.b[k]) < 1e-12]
                p_s = rng.dirichlet(np.ones(len(on))) @ on
                low = X0 @ u
                p_o = X0[np.flatnonzero(low <= low.min() + 1e-12)].mean(axis=0)
            else:  # a vertex or edge of the solid on an object face
                f = rng.integers(len(obj.face_normals))
                u = -(R @ obj.face_normals[f])
                high = corners @ u
                p_s = corners[np.flatnonzero(high >= high.max() - 1e-12)].mean(axis=0)
                face = X0[np.abs(X0 @ u - (X0 @ u).min()) < 1e-12]
                p_o = rng.dirichlet(np.ones(len(face))) @ face
            for d in (-3, -1.5, -1.05, -0.97, -0.5, 0, 0.5, 1.5, 3, 1e4):
                # the object's point p_o on the solid's p_s, moved by d·tol along u (not by
                # exactly ±tol, where the last bit of a dot product decides either way)
                poses.append(Pose.of(R, p_s - p_o + d * ctx.tol * u))
        fast = [pose_cf(ctx, p) for p in poses]
        solid.cones = dataclasses.replace(_cones(solid), corners=None)
        full = [pose_cf(ctx, p) for p in poses]
        solid.cones = None
        assert fast == full
        checked += len(poses)
        touching += sum(1 for f in full if f)
    assert touching > 0.2 * checked  # the poses do exercise contacts
