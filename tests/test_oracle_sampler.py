"""Self-checks of the brute-force CF oracle (tests/oracle_sampler.py).

These tests do not use the package under test: they check the oracle against hand-derivable
facts (counts for simple scenes, specific contact formations, exact poses) and against
symmetries that the sampler knows nothing about.
"""

from __future__ import annotations

import itertools
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))

from oracle_sampler import cf_at_pose, pc_type, sampled_cfs

# ----------------------------------------------------------------------------------------------
# scenes
# ----------------------------------------------------------------------------------------------
# cuboid 0.8 x 0.6 x 0.5 centred at the origin; vertex index = 4*(x>0) + 2*(y>0) + (z>0)
BOX = np.array(list(itertools.product([-0.4, 0.4], [-0.3, 0.3], [-0.25, 0.25])))
FLOOR = [((0.0, 0.0, 1.0), 0.0)]
WALL_X = [((1.0, 0.0, 0.0), 0.0)]
WALL_Y = [((0.0, 1.0, 0.0), 0.0)]
STEP = [((-1.0, 0.0, 0.0), 0.0), ((0.0, 0.0, 1.0), 0.15)]  # {x >= 0, z <= 0.15}
STEP_ENV = [FLOOR, STEP]

F0 = (0, frozenset({0}))  # floor facet
TOP = (1, frozenset({1}))  # step top facet
SIDE = (1, frozenset({0}))  # step side facet
EDGE = (1, frozenset({0, 1}))  # step edge


def prism(side=0.6, length=0.8):
    r = side / np.sqrt(3.0)
    ang = np.pi / 2 + 2 * np.pi * np.arange(3) / 3
    tri = np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)
    return np.array([[x, p[0], p[1]] for x in (-length / 2, length / 2) for p in tri])


def irregular(n=10, seed=7):
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    return p * np.array([0.4, 0.3, 0.25])


def box_face(axis, positive):
    return frozenset(i for i in range(8) if (BOX[i, axis] > 0) == positive)


BOX_FACES = [box_face(a, p) for a in range(3) for p in (False, True)]
BOX_EDGES = [frozenset((i, j)) for i in range(8) for j in range(i + 1, 8)
             if (i ^ j).bit_count() == 1]
BOTTOM = box_face(2, False)


def rot(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * k @ k


def relabel(cfs, vmap=None, smap=None):
    """Apply a vertex permutation / solid permutation to a set of CFs."""
    out = set()
    for cf in cfs:
        out.add(frozenset(
            (frozenset(vmap[i] for i in a) if vmap is not None else a,
             ((smap[s] if smap is not None else s), planes))
            for a, (s, planes) in cf))
    return out


def assert_well_formed(cfs, n_solids):
    for cf in cfs:
        assert cf, "empty CF"
        solids = [s for _, (s, _) in cf]
        assert len(set(solids)) == len(solids), "two PCs with one solid"
        for a, (s, planes) in cf:
            assert 0 <= s < n_solids and planes
            assert len(a) >= 1


@pytest.fixture(scope="module")
def step_result():
    wit = {}
    cfs = sampled_cfs(BOX, STEP_ENV, seed=0, witnesses=wit)
    return cfs, wit


# ----------------------------------------------------------------------------------------------
# counts for simple scenes
# ----------------------------------------------------------------------------------------------
def test_cuboid_on_floor_has_26_cfs():
    cfs = sampled_cfs(BOX, [FLOOR])
    assert len(cfs) == 26
    prims = {frozenset((i,)) for i in range(8)} | set(BOX_EDGES) | set(BOX_FACES)
    assert cfs == {frozenset({(p, F0)}) for p in prims}


def test_cuboid_floor_and_wall_has_292_cfs():
    cfs = sampled_cfs(BOX, [FLOOR, WALL_X])
    assert len(cfs) == 292
    assert_well_formed(cfs, 2)
    # 26 single contacts with each solid
    assert sum(1 for cf in cfs if len(cf) == 1) == 52


def test_deterministic_for_fixed_seed():
    a = sampled_cfs(BOX, [FLOOR, WALL_X], seed=3)
    b = sampled_cfs(BOX, [FLOOR, WALL_X], seed=3)
    assert a == b
    c = sampled_cfs(prism(), STEP_ENV, seed=1)
    d = sampled_cfs(prism(), STEP_ENV, seed=1)
    assert c == d


# ----------------------------------------------------------------------------------------------
# step scenario (a)
# ----------------------------------------------------------------------------------------------
def test_step_hand_derived_cfs(step_result):
    cfs, _ = step_result
    assert_well_formed(cfs, 2)
    # flat on the floor / flat on the step top
    assert frozenset({(BOTTOM, F0)}) in cfs
    assert frozenset({(BOTTOM, TOP)}) in cfs
    # every face flat on floor, step top, against the step side
    for f in BOX_FACES:
        for env in (F0, TOP, SIDE):
            assert frozenset({(f, env)}) in cfs
    # resting on the floor by an edge and on the step edge by the face containing it
    # (all 6 faces x 4 edges, e.g. bottom face and one of its edges)
    for f in BOX_FACES:
        for e in BOX_EDGES:
            if e <= f:
                assert frozenset({(e, F0), (f, EDGE)}) in cfs
    # an edge crossing the step edge at a single point, alone and with a vertex on the floor
    for e in BOX_EDGES:
        assert frozenset({(e, EDGE)}) in cfs
    assert any(len(cf) == 2 and (e, EDGE) in cf and any(len(a) == 1 and env == F0
                                                        for a, env in cf)
               for cf in cfs for e in BOX_EDGES)
    # box flat on the floor with a vertical edge against the step side (contact is the lower
    # part of that edge) -- but never a bottom vertex alone against the side
    vertical = [e for e in BOX_EDGES if len({i & 6 for i in e}) == 1]
    for e in vertical:
        assert frozenset({(BOTTOM, F0), (e, SIDE)}) in cfs
    for v in BOTTOM:
        assert frozenset({(BOTTOM, F0), (frozenset({v}), SIDE)}) not in cfs
    # impossible: touching floor and step top with parallel faces; face on floor + step edge
    for cf in cfs:
        envs = {env for _, env in cf}
        assert not ({F0, TOP} <= envs)
        assert not ((BOTTOM, F0) in cf and any(env == EDGE for _, env in cf))


def test_step_counts_by_type(step_result):
    cfs, _ = step_result
    singles = [cf for cf in cfs if len(cf) == 1]
    # 26 primitives against floor, top and side each; 12 edges crossing + 6 faces on the edge
    assert len(singles) == 26 * 3 + 12 + 6
    assert max(len(cf) for cf in cfs) == 2


def test_step_symmetry(step_result):
    """The box has the 8 symmetries x/y/z -> -x/-y/-z (vertex index bit flips); the step scene is
    mirror symmetric in y, so every symmetry (composed with the mirror if improper) maps the CF
    set onto itself."""
    cfs, _ = step_result
    for mask in range(1, 8):
        assert relabel(cfs, vmap={i: i ^ mask for i in range(8)}) == cfs


def test_step_witnesses_recheck(step_result):
    cfs, wit = step_result
    assert set(wit) == cfs
    for cf, (R, t) in wit.items():
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert cf_at_pose(BOX, STEP_ENV, R, t) == cf


# ----------------------------------------------------------------------------------------------
# first-principles contact computation on exact poses
# ----------------------------------------------------------------------------------------------
def test_pc_type_table():
    assert pc_type(0, 2, 0) == "VF"
    assert pc_type(1, 2, 1) == "EF"
    assert pc_type(2, 2, 2) == "FF"
    assert pc_type(2, 1, 1) == "FE"
    assert pc_type(1, 1, 0) == "EE"
    assert pc_type(2, 0, 0) == "FV"
    for da, db, dk in [(0, 1, 0), (1, 0, 0), (0, 0, 0), (1, 1, 1)]:
        assert pc_type(da, db, dk) is None


def test_exact_poses():
    eye = np.eye(3)
    # flat on the floor, far from the step
    assert cf_at_pose(BOX, STEP_ENV, eye, (-1.0, 0, 0.25)) == {(BOTTOM, F0)}
    # flat on the step top, hanging over the step edge: (face, top facet)
    assert cf_at_pose(BOX, STEP_ENV, eye, (0.1, 0, 0.4)) == {(BOTTOM, TOP)}
    # penetrating the floor
    assert cf_at_pose(BOX, STEP_ENV, eye, (-1.0, 0, 0.2)) is None
    # a bottom vertex exactly on the step edge, rest of the bottom face over the gap:
    # vertex-edge is degenerate -> pose discarded
    R = rot((0, 0, 1), np.pi / 5)
    RV = BOX @ R.T
    i = int(np.argmax(RV[:, 0] - 10 * RV[:, 2]))  # right-most bottom vertex
    t = np.array([0.0, 0.0, 0.15]) - RV[i]
    assert cf_at_pose(BOX, STEP_ENV, R, t) is None
    # flat on the floor, rotated, pushed against the step side: a vertical edge touches the side
    t = np.array([-RV[:, 0].max(), 0.0, 0.25])
    cf = cf_at_pose(BOX, STEP_ENV, R, t)
    assert len(cf) == 2 and (BOTTOM, F0) in cf
    (edge, env), = [pc for pc in cf if pc[1] != F0]
    assert env == SIDE and edge in BOX_EDGES and len({j & 6 for j in edge}) == 1
    # bottom face tilted, resting only on the convex step edge: (face, edge)
    R = rot((0, 1, 0), -0.3)
    t = np.array([0.0, 0.0, 0.15]) - R @ np.array([0.0, 0.0, -0.25])
    assert (BOX @ R.T + t)[:, 2].min() > 0
    assert cf_at_pose(BOX, STEP_ENV, R, t) == {(BOTTOM, EDGE)}
    # an edge (along object x) crossing the step edge at its midpoint: (edge, edge)
    R = rot((0, 1, 0), -0.2) @ rot((1, 0, 0), np.pi / 4)
    e = frozenset({0, 4})  # y = -0.3, z = -0.25, along x
    mid = BOX[[0, 4]].mean(axis=0)
    t = np.array([0.0, 0.0, 0.15]) - R @ mid
    assert (BOX @ R.T + t)[:, 2].min() > 0
    assert cf_at_pose(BOX, STEP_ENV, R, t) == {(e, EDGE)}
    # same, but the edge lies in the step top plane -> (edge, top facet)
    R = rot((1, 0, 0), np.pi / 4)
    t = np.array([0.0, 0.0, 0.15]) - R @ mid
    assert cf_at_pose(BOX, STEP_ENV, R, t) == {(e, TOP)}


# ----------------------------------------------------------------------------------------------
# other objects / scenes
# ----------------------------------------------------------------------------------------------
def _isometry_permutations(V):
    """Vertex permutations induced by isometries (fixing the centroid) of a vertex set."""
    X = V - V.mean(axis=0)
    perms = []
    for p in itertools.permutations(range(len(V))):
        Y = X[list(p)]
        u, _, vt = np.linalg.svd(Y.T @ X)
        Q = u @ vt
        if np.allclose(X @ Q.T, Y, atol=1e-9):
            perms.append(p)
    return perms


def test_prism_step_symmetry():
    V = prism()
    cfs = sampled_cfs(V, STEP_ENV, seed=0)
    assert_well_formed(cfs, 2)
    perms = _isometry_permutations(V)
    assert len(perms) == 12
    for p in perms:
        assert relabel(cfs, vmap=dict(enumerate(p))) == cfs
    # triangular prism: 6 vertices, 9 edges, 5 faces
    singles = [cf for cf in cfs if len(cf) == 1]
    assert len(singles) == 20 * 3 + 9 + 5


def test_corner_symmetries():
    """Floor + two perpendicular walls.  Object rotations by pi about the axes (two bit flips)
    preserve the CF set; the mirror x <-> y swaps the walls and, composed with one object
    reflection, maps the CF set onto itself with walls 1 and 2 exchanged."""
    cfs = sampled_cfs(BOX, [FLOOR, WALL_X, WALL_Y], seed=0)
    assert_well_formed(cfs, 3)
    for mask in (3, 5, 6):
        assert relabel(cfs, vmap={i: i ^ mask for i in range(8)}) == cfs
    # the swap needs an object isometry exchanging x and y extents -- the box has none, so the
    # swapped set is the CF set of the box with x and y axes exchanged
    swapped_box = BOX[:, [1, 0, 2]]
    cfs2 = sampled_cfs(swapped_box, [FLOOR, WALL_X, WALL_Y], seed=0)
    assert relabel(cfs2, smap={0: 0, 1: 2, 2: 1}) == cfs
    assert max(len(cf) for cf in cfs) == 3


@pytest.mark.slow
def test_irregular_polyhedron_step():
    V = irregular()
    wit = {}
    a = sampled_cfs(V, STEP_ENV, seed=0, witnesses=wit)
    assert_well_formed(a, 2)
    for cf, (R, t) in list(wit.items())[::25]:
        assert cf_at_pose(V, STEP_ENV, R, t) == cf
    # a different seed and a different object frame (rotated + shifted vertices) find the same
    # CFs up to a handful of rare ones (sampling is not exhaustive for irregular shapes)
    R0 = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))[0]
    b = sampled_cfs(V @ R0.T + np.array([0.3, -0.2, 0.1]), STEP_ENV, seed=1)
    union = a | b
    assert len(union - a) <= 0.005 * len(union)
    assert len(union - b) <= 0.005 * len(union)
