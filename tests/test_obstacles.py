"""Closed obstacles (a crate, a niche between two crates, a ramp), the step with an irregular
polyhedron, an icosphere against a floor and a wall: the enumerator's primitive CFs against
oracles that share no code with it.

Oracles
-------
* ``oracle_sampler.sampled_cfs`` -- brute-force sampler with its own first-principles pose check
  ``cf_at_pose`` (exact polytope O n S per solid); every CF it returns comes with a witness pose.
* ``oracle_obstacles.single_pc_count`` -- the number of one-PC CFs from the object's face / edge /
  vertex counts and the env primitives that can be touched alone (derived by hand per scene).
* ``oracle_fan.orthogonal_plane_cfs`` -- the analytic normal-fan oracle (orthogonal half-spaces:
  the icosphere against a floor and a wall).
* hand-derived impossibilities (a ramp's toe, a crate's bottom edges).

The truth of a scene is the sampler's CFs (each re-checked at its witness) united with the
package's CFs that ``cf_at_pose`` confirms at one of the package's own witnesses (the sampler is
probabilistic and may miss CFs of tiny pose sets).  The package must equal the truth exactly:
nothing missing (a CF proven by a first-principles witness), nothing unconfirmed (a CF whose
every witness the first-principles check rejects).

Labels: the oracles label primitives by geometry -- an object primitive is its vertex set, an
environment primitive (solid index, tight plane indices) -- and the package's labels are mapped
to that form with ``ConvexObject.primitive(label).vertices`` and ``Environment.feature(label)``.
The package's scene is built from the very plane lists the oracles get (same row order).

Every full comparison runs the enumerator with default settings; on the closed solids that takes
tens of minutes (docs/ecf.md, "Limits"), so those tests are marked slow.  A discrepancy these
oracles found -- a box vertex on a ramp's toe read as a vertex-incline contact -- is kept as a
fast regression test on the two witness poses that showed it.
"""

from __future__ import annotations

import functools
import os
import sys
from collections import Counter

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))

from oracle_obstacles import SCENES, single_pc_count  # noqa: E402
from oracle_sampler import cf_at_pose, sampled_cfs  # noqa: E402

from gclosure.ecf import enumerate_ecfs  # noqa: E402
from gclosure.scene import Pose, pose_cf  # noqa: E402
from gclosure.geometry import ConvexObject, Environment, Solid  # noqa: E402

MU = 0.5  # every face has friction: every PC splits into st and dn


# ----------------------------------------------------------------------------------------------
# scenes, both sides
# ----------------------------------------------------------------------------------------------
@functools.cache
def _scene(name):
    make_v, make_solids, access = SCENES[name]
    obj = ConvexObject.from_points(make_v())
    solids = make_solids()
    env = Environment([
        Solid(f"s{i}", np.array([n for n, _ in p], float), np.array([o for _, o in p], float),
              [MU] * len(p), [None] * len(p))
        for i, p in enumerate(solids)])
    # the oracles get the package's own (normalised) rows and the package's vertex order
    planes = [[(s.A[k].copy(), float(s.b[k])) for k in range(len(s.b))] for s in env.solids]
    return obj, env, planes, access


def _geo(obj, env, cf):
    """A package CF in the oracles' label-free form."""
    pcs = []
    for pc in cf:
        f = env.feature(pc.other)
        pcs.append((obj.primitive(pc.obj).vertices, (f.solid, f.planes)))
    return frozenset(pcs)


def _label(obj, env, key):
    """A label-free CF written with the package's labels (for messages)."""
    out = []
    for a, (s, planes) in sorted(key, key=lambda pc: pc[1][0]):
        la = obj.by_vertex_set.get(a, str(sorted(a)))
        lb = [x for x in env.labels()
              if env.feature(x).solid == s and env.feature(x).planes == planes]
        out.append(f"({la},{lb[0] if lb else (s, sorted(planes))})")
    return "{" + ", ".join(out) + "}"


@functools.cache
def _package(name):
    obj, env, _, _ = _scene(name)
    res = enumerate_ecfs(obj, env)
    cfs = {_geo(obj, env, cf): cf for cf in res.primitive_cfs}
    wit = {_geo(obj, env, cf): [(np.asarray(p.rotation, float), np.asarray(p.translation, float))
                                for p in res.witnesses[cf]] for cf in res.primitive_cfs}
    return res, cfs, wit


@functools.cache
def _oracle(name, seed=0):
    obj, _, planes, _ = _scene(name)
    wit = {}
    cfs = sampled_cfs(obj.vertices, planes, seed=seed, witnesses=wit)
    return frozenset(cfs), wit


@functools.cache
def _truth(name):
    """(truth, package CFs, package CFs rejected at every witness)."""
    obj, env, planes, _ = _scene(name)
    theirs, owit = _oracle(name)
    for cf in theirs:  # the sampler's witnesses, first principles
        R, t = owit[cf]
        assert cf_at_pose(obj.vertices, planes, R, t) == cf
    _, ours, pwit = _package(name)
    confirmed, rejected = set(), {}
    for key, poses in pwit.items():
        # the witnesses in order until one confirms (a CF can have thousands of witnesses)
        first = None
        for R, t in poses:
            seen = cf_at_pose(obj.vertices, planes, R, t)
            first = seen if first is None else first
            if seen == key:
                confirmed.add(key)
                break
        else:
            rejected[key] = (poses[0], first)
    return frozenset(theirs) | frozenset(confirmed), frozenset(ours), rejected


def _compare(name, truth=None):
    """The package's primitive CFs equal the truth; explain every difference."""
    obj, env, planes, access = _scene(name)
    sampled_truth, ours, rejected = _truth(name)
    truth = sampled_truth if truth is None else truth
    # the oracles among themselves
    if access is not None:
        assert sum(1 for cf in truth if len(cf) == 1) == single_pc_count(obj.vertices, access)
    res, _, _ = _package(name)
    missing = truth - ours
    extra = ours - truth
    msg = [f"missing {_label(obj, env, key)}"
           for key in sorted(missing, key=lambda k: (len(k), _label(obj, env, k)))]
    for key in sorted(extra, key=lambda k: (len(k), _label(obj, env, k))):
        if key in rejected:
            (R, t), seen = rejected[key]
            msg.append(f"unconfirmed {_label(obj, env, key)}: cf_at_pose at the package's "
                       f"witness R={R.tolist()} t={t.tolist()} gives {seen}")
        else:
            msg.append(f"not in the truth {_label(obj, env, key)}")
    assert not msg, (f"package {len(ours)} {_sizes(ours)}, truth {len(truth)} {_sizes(truth)}: "
                     f"{len(missing)} missing, {len(extra)} extra\n" + "\n".join(msg))
    # the ECF count: every PC (all faces have friction) splits into st/dn, plus the empty CF
    assert res.count_ecfs() == 1 + sum(2 ** len(cf) for cf in truth)


def _sizes(cfs):
    return dict(sorted(Counter(len(cf) for cf in cfs).items()))


# ----------------------------------------------------------------------------------------------
# fast: exact poses on the crate's edges (the package's own pose check, pose_cf)
# ----------------------------------------------------------------------------------------------
# crate planes: 0 +x, 1 -x, 2 +y, 3 -y, 4 +z, 5 -z.  The 8 edges off the floor (the 4 bottom
# edges lie in the floor plane and cannot be touched alone).  Before 1aab4aa ("every edge is
# tried") the package's exposed-feature test missed most of a crate's edge cones: enumerate_ecfs
# reported no CF on E2, E5, E6, E7, E11.
CRATE_EDGES = [pytest.param(kl, id=lab) for kl, lab in [
    ((0, 2), "E1"), ((0, 3), "E2"), ((0, 4), "E3"), ((1, 2), "E5"), ((1, 3), "E6"),
    ((1, 4), "E7"), ((2, 4), "E9"), ((3, 4), "E11")]]


def _frame(z_to, x_hint):
    z = z_to / np.linalg.norm(z_to)
    x = x_hint - z * (z @ x_hint)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _face_on_edge_pose(env, planes_kl):
    """The box's bottom face (object normal -z) resting on a crate edge: world normal of the face
    = -(0.6 n_k + 0.4 n_l), contact segment through the face centre, on the edge's upper half."""
    crate = env.solids[1]
    k, l_ = planes_kl
    nk, nl = crate.A[k], crate.A[l_]
    u = 0.6 * nk + 0.4 * nl
    d = np.cross(nk, nl)
    d /= np.linalg.norm(d)
    R = _frame(u, d + 0.3 * np.cross(u / np.linalg.norm(u), d))  # object z -> u, a little spin
    # a point of the edge: half-way up a vertical edge, the midpoint of a top edge
    p0 = np.linalg.solve(np.vstack([nk, nl, d]), [crate.b[k], crate.b[l_], 0.0])
    if abs(d[2]) > 0.5:
        p = p0 + d * (0.25 - p0[2]) / d[2]
    else:
        p = p0 + d * (np.asarray(crate.edge_of_planes[frozenset(planes_kl)].point) @ d - p0 @ d)
    t = p - R @ np.array([0.0, 0.0, -0.1])
    return R, t


@pytest.mark.parametrize("planes_kl", CRATE_EDGES)
def test_crate_face_resting_on_an_edge(planes_kl):
    obj, env, planes, _ = _scene("crate")
    R, t = _face_on_edge_pose(env, planes_kl)
    bottom = frozenset(i for i, v in enumerate(obj.vertices) if v[2] < 0)
    want = frozenset({(bottom, (1, frozenset(planes_kl)))})
    assert cf_at_pose(obj.vertices, planes, R, t) == want  # first principles: the pose is valid
    got = pose_cf((obj, env), Pose(tuple(map(tuple, R)), tuple(t)))
    assert got is not None and _geo(obj, env, got) == want, got


def _edge_crossing_pose(obj, env, planes_kl):
    """The box's edge along object x at y, z < 0 crossing a crate edge at its midpoint (rotated
    by 0.7 rad about the separating direction), as the single contact point."""
    crate = env.solids[1]
    k, l_ = planes_kl
    nk, nl = crate.A[k], crate.A[l_]
    u = 0.6 * nk + 0.4 * nl
    u /= np.linalg.norm(u)
    d = np.cross(nk, nl)
    d /= np.linalg.norm(d)
    v = np.array([0.0, -1.0, -1.0]) / np.sqrt(2.0)  # middle of the object edge's normal cone
    world_e = np.cos(0.7) * d + np.sin(0.7) * np.cross(u, d)
    # R: object (x, v) -> world (world_e, -u)
    Ro = np.column_stack([[1.0, 0, 0], v, np.cross([1.0, 0, 0], v)])
    Rw = np.column_stack([world_e, -u, np.cross(world_e, -u)])
    R = Rw @ Ro.T
    p0 = np.linalg.solve(np.vstack([nk, nl, d]), [crate.b[k], crate.b[l_], 0.0])
    if abs(d[2]) > 0.5:
        p = p0 + d * (0.3 - p0[2]) / d[2]
    else:
        p = p0 + d * (np.asarray(crate.edge_of_planes[frozenset(planes_kl)].point) @ d - p0 @ d)
    m = np.array([0.0, -0.15, -0.1])
    return R, p - R @ m


@pytest.mark.parametrize("planes_kl", CRATE_EDGES)
def test_crate_edge_crossing_an_edge(planes_kl):
    obj, env, planes, _ = _scene("crate")
    R, t = _edge_crossing_pose(obj, env, planes_kl)
    edge = frozenset(i for i, v in enumerate(obj.vertices) if v[1] < 0 and v[2] < 0)
    want = frozenset({(edge, (1, frozenset(planes_kl)))})
    assert cf_at_pose(obj.vertices, planes, R, t) == want
    got = pose_cf((obj, env), Pose(tuple(map(tuple, R)), tuple(t)))
    assert got is not None and _geo(obj, env, got) == want, got


# ----------------------------------------------------------------------------------------------
# fast: the ramp's toe -- a CF that no pose realises
# ----------------------------------------------------------------------------------------------
# ramp planes: 0 incline, 1 back, 2 +y side, 3 -y side, 4 bottom (on the floor).  If the object
# primitive b touching the incline lies in the closure of the primitive a touching the floor
# (vertex sets b <= a), then b lies in both planes, i.e. on the toe line, so the contact set with
# the ramp (contained in b) lies in the toe edge: the ramp's PC is (b, toe edge) or (b, toe vertex)
# -- degenerate or at least not (b, incline).  So no CF has {(a, floor), (b, incline)}, b <= a.
def _toe_violations(cfs):
    out = []
    for cf in cfs:
        on_floor = [a for a, (s, _) in cf if s == 0]
        on_incline = [b for b, (s, planes) in cf if s == 1 and planes == frozenset({0})]
        if any(b <= a for a in on_floor for b in on_incline):
            out.append(cf)
    return out


# two witness poses enumerate_ecfs returned (at 1aab4aa~1) for the box on the ramp: a box vertex
# within ~2e-9 of the toe vertex / the toe edge (slightly inside the floor and the incline)
_TOE_POSES = [
    pytest.param(
        [[0.0007071066633354231, 0.0007071066633354231, 0.9999995000000416],
         [0.7816912467152619, -0.6236656013623638, -0.00011174104267730234],
         [0.6236652105167533, 0.7816909348825071, -0.0009937371916399454]],
        [-0.09975246027623705, 0.5627995774475135, 0.2420860560548907],
        id="v4-at-the-toe-vertex"),
    pytest.param(
        [[1.0000000000000002, -4.202597014632021e-14, 1.6628130619465119e-15],
         [-4.208633690965841e-14, -0.9999999787965103, -0.00020592955338709224],
         [1.6428461978383834e-15, 0.00020592955338699157, -0.9999999787965097]],
        [-0.19999999846432778, 0.20002060143088715, 0.10003088669842859],
        id="v3-on-the-toe-edge"),
]


@pytest.mark.parametrize("R,t", _TOE_POSES)
def test_ramp_toe_is_never_an_incline_contact(R, t):
    obj, env, planes, _ = _scene("ramp_box")
    R, t = np.array(R), np.array(t)
    assert cf_at_pose(obj.vertices, planes, R, t) is None  # first principles: degenerate
    got = pose_cf((obj, env), Pose(tuple(map(tuple, R)), tuple(t)))
    assert got is None or not _toe_violations([_geo(obj, env, got)]), str(got)


# ----------------------------------------------------------------------------------------------
# slow: the full CF sets (enumerate_ecfs with default settings against the oracles)
# ----------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_box_next_to_a_crate():
    _compare("crate")


@pytest.mark.slow
def test_box_in_a_niche_between_two_crates():
    _compare("niche")


@pytest.mark.slow
def test_wedge_on_a_ramp():
    truth, _, _ = _truth("ramp_wedge")
    assert not _toe_violations(truth)
    _compare("ramp_wedge")


@pytest.mark.slow
def test_box_on_a_ramp():
    truth, _, _ = _truth("ramp_box")
    assert not _toe_violations(truth)
    _compare("ramp_box")


@pytest.mark.slow
def test_irregular_polyhedron_on_the_step():
    _compare("irregular_step")


@pytest.mark.slow
def test_icosphere_on_a_floor_against_a_wall():
    """Orthogonal half-spaces: the normal-fan oracle is exact and is the truth; the sampler's CFs
    must be among them, and every package witness must pass the first-principles check."""
    from oracle_fan import orthogonal_plane_cfs

    obj, env, planes, _ = _scene("icosphere_floor_wall")
    fan = {frozenset((a, (i, frozenset({0}))) for a, i in cf)
           for cf in orthogonal_plane_cfs(obj.vertices, [p[0] for p in planes])}
    sampled, _, _ = _truth("icosphere_floor_wall")  # sampler's CFs + confirmed package CFs
    assert sampled <= fan, [_label(obj, env, k) for k in sampled - fan]
    _compare("icosphere_floor_wall", truth=frozenset(fan))


@pytest.mark.slow
def test_the_shipped_crate_scene_against_the_oracles():
    """The geometry of the shipped scenario ``crate`` (a tall box beside the crate), written as
    plane lists and vertices: the package's primitive CFs are the oracles' truth."""
    _compare("crate_shipped")


@pytest.mark.slow
def test_the_shipped_crate_scenario_is_that_scene():
    """The shipped scenario ``crate`` (its crate a ``box = {min, max}`` solid, its box
    ``box = [...]``) has exactly the primitive CFs of the scene the oracles check, compared by
    coordinates (the two builds number planes and vertices differently)."""
    from gclosure import load_scenario

    obj, env, _, _ = _scene("crate_shipped")
    sc = load_scenario("crate")

    def geo(o, e, cf):
        out = []
        for pc in cf:
            f = e.feature(pc.other)
            S = e.solids[f.solid]
            out.append((frozenset(tuple(np.round(o.vertices[i], 9))
                                  for i in o.primitive(pc.obj).vertices),
                        f.solid, frozenset(tuple(np.round(S.A[k], 9)) for k in f.planes)))
        return frozenset(out)
    shipped = {geo(sc.obj, sc.env, cf) for cf in enumerate_ecfs(sc.obj, sc.env).primitive_cfs}
    built = {geo(obj, env, cf) for cf in _package("crate_shipped")[0].primitive_cfs}
    assert shipped == built
