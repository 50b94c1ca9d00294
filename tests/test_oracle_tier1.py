"""Self-checks of the brute-force tier-1 oracle (tests/oracle_tier1.py).

They use only the oracle's own wrench code, hand-derivable facts (method.md §5 sanity values,
closed-form RCF and combination counts) and the already-tested scenario loader and ECF
enumerator — never the package's robot, wrench or tier-1 code.
"""

from __future__ import annotations

import itertools
import math
import os
import sys
from types import SimpleNamespace

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))

import oracle_tier1 as o
from gclosure.contacts import parse_cf
from gclosure.scenario import RobotType

# cuboid 0.6 x 0.4 x 0.8 (the floor-box object) built by hand, centroid at the origin;
# vertex index = 4*(x>0) + 2*(y>0) + (z>0)
HALF = np.array([0.3, 0.2, 0.4])
BOX = np.array(list(itertools.product(*[[-h, h] for h in HALF])))
SCALE = 0.8
COM = np.zeros(3)
Z0 = np.zeros((6, 0))


def box_vertices(axis: int, sign: int) -> np.ndarray:
    return BOX[BOX[:, axis] * sign > 0]


def env_block(points, normal, static: bool) -> np.ndarray:
    P, F = [], []
    for p in points:
        a, b = o.point_contact_forces(p, normal, static)
        P.append(a)
        F.append(b)
    return o.wrenches(np.concatenate(P), np.concatenate(F), COM, SCALE)


def random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


# ----------------------------------------------------------------------------------------------
# linear algebra
# ----------------------------------------------------------------------------------------------
def test_rank_tolerance_is_absolute_1e8() -> None:
    assert o.RANK_TOL == 1e-8
    assert o.rank(np.zeros((6, 0))) == 0
    assert o.rank(np.diag([1, 1, 1, 1, 1, 1e-9])) == 5
    assert o.rank(np.diag([1, 1, 1, 1, 1, 1e-7])) == 6


def test_wrench_is_force_and_scaled_moment_about_com() -> None:
    w = o.wrenches([1.0, 2.0, 3.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0], 2.0)
    assert w.shape == (6, 1)
    np.testing.assert_allclose(w[:, 0], [0, 0, 1, 1.0, 0.0, 0.0])  # (0,2,3) x (0,0,1) / 2


def test_eq12_is_dimension_of_intersection_plus_base() -> None:
    # base = e1; C = span(e2, e3); K = span(e3, e4): (base + C) n (base + K) = span(e1, e3)
    I = np.eye(6)
    assert o.dim_ps(I[:, [0]], I[:, [1, 2]], I[:, [2, 3]]) == 2
    assert o.dim_ps(Z0, Z0, Z0) == 0
    assert o.dim_ac(I[:, [0]], Z0, Z0) == 1


# ----------------------------------------------------------------------------------------------
# method.md §5 sanity values, generic configurations, the oracle's own wrench code
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("static,expected", [(True, 6), (False, 3)])
def test_face_contact(static, expected) -> None:
    E = env_block(box_vertices(2, -1), [0, 0, 1], static)  # bottom face on a floor
    assert o.dim_ps(E, Z0, Z0) == expected
    E3 = env_block(box_vertices(2, -1)[:3], [0, 0, 1], static)  # 3 non-collinear: same span
    assert o.rank(E3) == o.rank(E) == o.rank(np.concatenate([E, E3], axis=1))


@pytest.mark.parametrize("static,expected", [(True, 5), (False, 2)])
def test_edge_contact(static, expected) -> None:
    rng = np.random.default_rng(1)
    edge = BOX[(BOX[:, 1] < 0) & (BOX[:, 2] < 0)]     # the edge along x at y<0, z<0
    for _ in range(5):
        n = rng.normal(size=3)
        n[0] = 0.0                                        # any normal perpendicular to the edge
        assert o.dim_ps(env_block(edge, n, static), Z0, Z0) == expected


@pytest.mark.parametrize("static,expected", [(True, 3), (False, 1)])
def test_vertex_contact(static, expected) -> None:
    rng = np.random.default_rng(2)
    for _ in range(5):
        assert o.dim_ps(env_block(BOX[:1], rng.normal(size=3), static), Z0, Z0) == expected


def test_transporters_on_one_face_span_3_5_6() -> None:
    sc = o._scenario("corner-small")[0]
    rng = np.random.default_rng(3)
    for _trial in range(5):
        cs = [o.robot_config(sc.obj, "f2", "universal-joint", 0.8, rng) for _ in range(3)]
        for t, expected in zip((1, 2, 3), (3, 5, 6)):
            Pc = np.concatenate([c.contact for c in cs[:t]], axis=1)
            Pk = np.concatenate([c.kinematic for c in cs[:t]], axis=1)
            assert o.dim_ps(Z0, Pc, Pk) == expected
            # with a passive robot the contact and kinematic spans coincide
            assert o.rank(Pc) == o.rank(Pk) == expected


@pytest.mark.parametrize("pushers", range(8))
def test_pushers_give_min_6_1_plus_p(pushers) -> None:
    sc = o._scenario("floor-box")[0]
    rng = np.random.default_rng(10 + pushers)
    for _trial in range(4):
        R = random_rotation(rng)
        g = o.gravity_wrench(sc.obj, R)
        faces = rng.choice(6, size=pushers, replace=pushers > 6)
        cs = [o.robot_config(sc.obj, f"f{f + 1}", "actuator-line", 0.5, rng) for f in faces]
        Ac = np.concatenate([c.contact for c in cs], axis=1) if cs else Z0
        Ak = np.concatenate([c.kinematic for c in cs], axis=1) if cs else Z0
        assert o.dim_ac(g, Ac, Ak) == min(6, 1 + pushers)


def test_robot_configurations_lie_on_their_primitive_inside_the_cone() -> None:
    sc = o._scenario("floor-box")[0]
    obj = sc.obj
    rng = np.random.default_rng(4)
    for label, prim in obj.primitives.items():
        for model in ("actuator-line", "universal-joint", "six-axis"):
            c = o.robot_config(obj, label, model, 0.5, rng)
            V = obj.vertices[sorted(prim.vertices)]
            # the point is in the primitive: on every adjacent face plane, inside the box
            for f in prim.faces:
                assert abs(obj.face_normals[f] @ c.point - obj.face_offsets[f]) < 1e-12
            assert np.all(np.abs(c.point) <= HALF + 1e-12)
            free = np.ptp(V, axis=0) > 0               # strictly inside along the primitive
            assert np.all(np.abs(c.point)[free] < HALF[free] - 1e-9)
            # the normal points into the object, strictly inside the inward normal cone
            N = obj.face_normals[sorted(prim.faces)]
            assert np.all(N @ c.normal < -1e-6)
            assert c.contact.shape == (6, 3)
            assert c.kinematic.shape[1] == {"actuator-line": 1, "universal-joint": 3,
                                            "six-axis": 6}[model]
            if model == "actuator-line":
                u = c.kinematic[:3, 0]
                cos = u @ c.normal
                assert cos > 1 / math.sqrt(1 + 0.5**2)  # strictly inside the friction cone
                assert o.rank(np.concatenate([c.contact, c.kinematic], axis=1)) == 3


def test_six_axis_literal_equation_13() -> None:
    # W^ac = g + [contact n six-axis kinematics] = g + contact span (3 forces at p)
    sc = o._scenario("floor-box")[0]
    rng = np.random.default_rng(5)
    c = o.robot_config(sc.obj, "f3", "six-axis", 0.5, rng)
    g = o.gravity_wrench(sc.obj, random_rotation(rng))
    assert o.dim_ac(g, c.contact, c.kinematic) == 4


# ----------------------------------------------------------------------------------------------
# frames and witness poses
# ----------------------------------------------------------------------------------------------
def test_env_wrenches_of_every_floor_box_ecf_match_their_type() -> None:
    sc, en = o._scenario("floor-box")
    expected = {("face", "st"): 6, ("face", "dn"): 3, ("edge", "st"): 5, ("edge", "dn"): 2,
                ("vertex", "st"): 3, ("vertex", "dn"): 1}
    n = 0
    for ecf in en.ecfs():
        if not ecf:
            continue
        (pc,) = list(ecf)
        kind = sc.obj.primitives[pc.obj].kind
        for pose in en.witnesses[ecf.primitive()]:
            R, t = pose.rotation, pose.translation
            E = o.env_contact_wrenches(sc.obj, sc.env, ecf, R, t)
            assert o.dim_ps(E, Z0, Z0) == expected[kind, pc.state]
            # on the floor, gravity is anti-parallel to the contact normal (object frame)
            np.testing.assert_allclose(o.gravity_wrench(sc.obj, R)[:3, 0], -E[:3, 0], atol=1e-9)
            n += 1
    assert n > 0


def test_witness_check_rejects_a_wrong_pose() -> None:
    sc, en = o._scenario("floor-box")
    ecf = parse_cf(["(f2,F1)st"])
    pose = en.witnesses[ecf.primitive()][0]
    with pytest.raises(AssertionError):
        o.env_contact_wrenches(sc.obj, sc.env, ecf, pose.rotation, pose.translation + [0, 0, 0.1])
    with pytest.raises(AssertionError):
        o.env_contact_wrenches(sc.obj, sc.env, parse_cf(["(f3,F1)st"]),
                               pose.rotation, pose.translation)


# ----------------------------------------------------------------------------------------------
# RCFs
# ----------------------------------------------------------------------------------------------
def test_rcfs_floor_box_closed_form() -> None:
    sc = o._scenario("floor-box")[0]
    rcfs = o.labelled_rcfs(sc)
    assert len(rcfs) == 1 + 6 + 6 + 6 * 5 == 43
    assert len(set(rcfs)) == len(rcfs)
    for r in rcfs:
        prims = [p for _, p, _ in r]
        assert len(prims) == len(set(prims))          # two pushers never share a face
        assert all(st == "ac" for _, _, st in r)


def test_rcfs_corner_small_closed_form() -> None:
    sc = o._scenario("corner-small")[0]
    rcfs = o.labelled_rcfs(sc)
    assert len(rcfs) == 43 * 2 == 86
    for r in rcfs:
        for lab, prim, st in r:
            assert (lab == "r3") == (st == "ps")
            if lab == "r3":
                assert prim == "f2"
    # a pusher and the transporter (different types) may share f2
    assert (("r1", "f2", "ac"), ("r3", "f2", "ps")) in rcfs


def test_rcfs_switchable_and_max_per_primitive() -> None:
    def sc(count, maxp):
        rt = RobotType("sw", "switchable", "universal-joint", count, ("f1", "f2"), maxp, 0.5,
                       labels=tuple(f"r{i + 1}" for i in range(count)))
        return SimpleNamespace(robot_types=[rt])

    # each robot: none, or one of 2 faces in one of 2 roles (5 options)
    assert len(o.labelled_rcfs(sc(1, 1))) == 5
    # two robots, at most one per face: 25 minus the 2 faces x 2 x 2 states shared
    assert len(o.labelled_rcfs(sc(2, 1))) == 25 - 8
    assert len(o.labelled_rcfs(sc(2, 2))) == 25
    assert o._rcf_string((("r1", "f2", "ps"), ("r2", "f1", "ac"))) == "{(f1,r2)ac, (f2,r1)ps}"
    assert o._rcf_string(()) == "∅"


# ----------------------------------------------------------------------------------------------
# whole-scenario figures
# ----------------------------------------------------------------------------------------------
def test_floor_box_figures_closed_form() -> None:
    # ECFs: ∅ + (6 faces + 12 edges + 8 vertices) x {st, dn} = 53.
    # Accessible RCFs: 43, except 1 + 5 + 5 + 5*4 = 31 with a face on the floor.
    # Modes: static face (dim W^ps 6) with any of its 31 RCFs; static edge (5) with >= 1 pusher
    # (dim W^ac 2 or 3): 42; dynamic face 3, dynamic edge 2, vertex 3/1 with dim W^ac <= 3: none.
    c = o.brute_force_counts("floor-box")
    comb = 43 + 6 * 2 * 31 + (12 + 8) * 2 * 43
    assert c == {"rcfs": 43, "combinations": comb, "modes_tier1": 6 * 31 + 12 * 42,
                 "transitions_all_pairs": math.comb(comb, 2)}
    assert (comb, 6 * 31 + 12 * 42) == (2135, 690)


def test_floor_box_modes_accessibility_and_strings() -> None:
    table = o.brute_force_table("floor-box")
    modes = o.brute_force_modes("floor-box")
    assert ("{(f2,F1)st}", "∅") in modes
    assert ("{(f2,F1)st}", "{(f3,r1)ac, (f5,r2)ac}") in modes
    assert ("{(e1,F1)st}", "∅") not in modes and ("{(e1,F1)st}", "∅") in table
    assert not any(e == "{(f2,F1)st}" and "(f2," in r for e, r in table)
    assert sum(1 for e, _ in table if e == "{(f2,F1)dn}") == 31
    assert table["∅", "{(f3,r1)ac, (f5,r2)ac}"] == (0, 3)


def test_corner_small_figures() -> None:
    c = o.brute_force_counts("corner-small")
    assert c["rcfs"] == 86
    assert c["transitions_all_pairs"] == math.comb(c["combinations"], 2)
    modes = o.brute_force_modes("corner-small")
    assert len(modes) == c["modes_tier1"]
    # the scenario's initial and goal modes are modes
    assert ("{(f1,F2)dn, (f2,F3)st, (f6,F1)dn}", "∅") in modes
    assert ("{(f1,F2)dn, (e5,F3)st}", "{(f2,r3)ps, (f3,r1)ac}") in modes
    table = o.brute_force_table("corner-small")
    # a transporter on f2 alone in the air: W^ps 3, W^ac 1
    assert table["∅", "{(f2,r3)ps}"] == (3, 1)


def test_deterministic_and_sample_robust() -> None:
    a = o.brute_force_table("floor-box", 6, 0)
    # computed again from scratch (the cached function itself, so the cache — and the tables of
    # other scenarios in it, corner-small's ~12 s one among them — is left alone)
    assert dict(o._table.__wrapped__("floor-box", 6, 0)[1]) == a
    # the generic maxima do not depend on the seed or on more samples
    assert o.brute_force_table("floor-box", 4, 7) == a
    assert o.brute_force_table("floor-box", 10, 3) == a
