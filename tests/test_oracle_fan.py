"""Tests of the independent normal-fan oracle (tests/oracle_fan.py)."""
import itertools
import math
import os
import sys

import numpy as np
import pytest
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

sys.path.insert(0, os.path.dirname(__file__))

import oracle_fan as of

FLOOR, WALL_X, WALL_Y = of.FLOOR, of.WALL_X, of.WALL_Y
THREE = [FLOOR, WALL_X, WALL_Y]


def _random_polytope(seed, n=12):
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(n, 3))
    P /= np.linalg.norm(P, axis=1)[:, None]
    P *= np.array([1.0, 0.8, 1.3])  # on an ellipsoid: all points are vertices; chiral
    return P[ConvexHull(P).vertices]


def _n(planes):
    return [of._unit(n) for n, _ in planes]


# ---------------------------------------------------------------- known values
def test_cuboid_one_plane_26():
    cfs = of.orthogonal_plane_cfs(of.cuboid(0.7, 0.6, 1.5), [FLOOR])
    assert len(cfs) == 26
    sizes = sorted(len(next(iter(cf))[0]) for cf in cfs)
    assert sizes.count(4) == 6 and sizes.count(2) == 12 and sizes.count(1) == 8


def test_cuboid_two_planes_292():
    cfs = of.orthogonal_plane_cfs(of.cuboid(0.7, 0.6, 1.5), [FLOOR, WALL_X])
    assert len(cfs) == 292
    assert of.count_by_planes(cfs) == {(0,): 26, (1,): 26, (0, 1): 240}


def test_cuboid_other_dimensions():
    for dims in ((1, 1, 1), (0.2, 3.0, 1.1)):
        assert len(of.orthogonal_plane_cfs(of.cuboid(*dims), [FLOOR])) == 26
        assert len(of.orthogonal_plane_cfs(of.cuboid(*dims), [FLOOR, WALL_X])) == 292


def test_prism_floor_20():
    cfs = of.orthogonal_plane_cfs(of.triangular_prism(1.0, 0.8), [FLOOR])
    assert len(cfs) == 20
    sizes = sorted(len(next(iter(cf))[0]) for cf in cfs)
    assert sizes.count(1) == 6 and sizes.count(2) == 9
    assert sizes.count(3) == 2 and sizes.count(4) == 3


# ---------------------------------------------------------------- three planes
def _check_three_plane_consistency(V):
    cfs = of.orthogonal_plane_cfs(V, THREE)
    fan = of.NormalFan(V)
    for i, j in itertools.combinations(range(3), 2):
        sub = {cf for cf in cfs if {p for _, p in cf} <= {i, j}}
        two = of.orthogonal_plane_cfs(V, [THREE[i], THREE[j]])
        relabel = {0: i, 1: j}
        two = {frozenset((a, relabel[p]) for a, p in cf) for cf in two}
        assert sub == two
        # projections of the full-contact CFs onto planes (i, j) must be exactly the valid
        # (i, j) pairs: any orthonormal pair extends to a frame whose third vector lies in
        # some cell.  (Cross-checks the M-sign test against the frame slicing.)
        proj = {frozenset(pc for pc in cf if pc[1] in (i, j))
                for cf in cfs if len(cf) == 3}
        pairs = {cf for cf in sub if len(cf) == 2}
        assert proj == pairs
    for cf in cfs:
        if len(cf) == 3:
            for pc in itertools.combinations(cf, 2):
                assert frozenset(pc) in cfs
            assert len({p for _, p in cf}) == 3
    return cfs, fan


def test_cuboid_three_planes_consistency():
    cfs, _ = _check_three_plane_consistency(of.cuboid(0.7, 0.6, 1.5))
    counts = of.count_by_planes(cfs)
    print("cuboid, 3 planes:", len(cfs), counts)
    assert counts[(0,)] == counts[(1,)] == counts[(2,)] == 26
    assert counts[(0, 1)] == counts[(0, 2)] == counts[(1, 2)] == 240
    # hand count for the cuboid (octahedral fan): FFF 24, face+2 edges 3*24,
    # edge+2 vertices 3*48, vertex-vertex-vertex 96  ->  336 triples
    assert counts[(0, 1, 2)] == 336
    assert len(cfs) == 1134


def test_prism_three_planes_consistency():
    cfs, _ = _check_three_plane_consistency(of.triangular_prism(1.0, 0.8))
    print("prism, 3 planes:", len(cfs), of.count_by_planes(cfs))


# ---------------------------------------------------------------- soundness / completeness
def _witness_ok_all(V, planes):
    fan = of.NormalFan(V)
    normals = _n(planes)
    res = of.orthogonal_plane_cfs_with_witnesses(V, planes)
    bad = [cf for cf, w in res.items() if w is not None
           and not of.check_witness(fan, cf, w, normals)]
    assert not bad, bad[:3]
    return fan, res


def _vvv_witness(fan, res, cf, normals):
    """Perturb the witness of a bounding (edge, V, V) triple into the open V-V-V triple."""
    cells = dict((i, a) for a, i in cf)
    for lead in (0, 1):
        (v,) = tuple(cells[lead])
        centre = of._unit(fan.generators[cells[lead]].sum(axis=0))
        for e in fan.vertex_edges[v]:
            key = dict(cells)
            key[lead] = e
            w = res.get(frozenset((a, i) for i, a in key.items()))
            if w is None:
                continue
            u = w[lead]
            axis = np.cross(u, centre)
            if np.linalg.norm(axis) < 1e-12:
                continue
            for eps in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6):
                Rr = Rotation.from_rotvec(of._unit(axis) * eps).as_matrix()
                cand = {i: Rr @ w[i] for i in range(3)}
                if of.check_witness(fan, cf, cand, normals):
                    return cand
    return None


@pytest.mark.parametrize("name", ["cuboid", "prism", "hexprism", "octahedron", "random0",
                                  "random1"])
def test_witnesses_and_sampling(name):
    V = {"cuboid": of.cuboid(), "prism": of.triangular_prism(), "hexprism": _hex_prism(),
         "octahedron": _octahedron(), "random0": _random_polytope(0),
         "random1": _random_polytope(1)}[name]
    normals = _n(THREE)
    fan, res = _witness_ok_all(V, THREE)
    cfs = set(res)
    # every V-V-V triple gets an explicit (perturbed) witness
    for cf, w in res.items():
        if w is None and len(cf) == 3:
            assert _vvv_witness(fan, res, cf, normals) is not None, cf
    # completeness on the open strata: random rotations (V-V-V and V-V pairs)
    rng = np.random.default_rng(1)
    Rs = Rotation.random(20000, random_state=rng).as_matrix()
    for R in Rs[:20000]:
        cf = of.cf_of_rotation(fan, R, normals)
        assert cf in cfs
        for pc in itertools.combinations(cf, 2):
            assert frozenset(pc) in cfs
    # completeness on the face/edge-led strata: u_i in the cell of a face or an edge,
    # random spin about u_i, proper orientation
    N = -np.column_stack(normals)
    sig = np.sign(np.linalg.det(N))
    for i in range(3):
        j, k = [x for x in range(3) if x != i]
        s = sig * of._perm_sign((i, j, k))
        cells = [fan.face_normals[t] for t in range(len(fan.faces))]
        for g1, g2 in fan.edge_g:
            for _ in range(5):
                t = rng.uniform(0.01, 0.99)
                cells.append(of._unit((1 - t) * g1 + t * g2))
        for u in cells:
            e1, e2 = of._orth_basis(u)
            for psi in rng.uniform(0, 2 * math.pi, 8):
                v = math.cos(psi) * e1 + math.sin(psi) * e2
                w = s * np.cross(u, v)
                U = np.zeros((3, 3))
                U[:, i], U[:, j], U[:, k] = u, v, w
                R = N @ U.T
                assert np.linalg.det(R) > 0
                assert of.cf_of_rotation(fan, R, normals) in cfs


def test_three_planes_handedness_matters():
    """For a chiral object the two mirror corners must give mirror-consistent results:
    with the mirrored object and the mirrored plane set the counts coincide."""
    V = _random_polytope(3)
    planes = THREE
    mirrored = [(-n if idx == 1 else n, d) for idx, (n, d) in enumerate(planes)]
    a = of.orthogonal_plane_cfs(V, planes)
    Vm = V * np.array([-1.0, 1.0, 1.0])
    b = of.orthogonal_plane_cfs(Vm, mirrored)
    assert len(a) == len(b)
    # same vertex indices -> CFs must coincide exactly (x -> -x maps one problem to the other)
    assert a == b


@pytest.mark.parametrize("n, nfaces", [(12, 20), (20, 36)])
def test_random_polytope_orthogonal_planes(n, nfaces):
    V = _random_polytope(5, n=n)  # simplicial: n vertices, 2n-4 faces
    fan = of.NormalFan(V)
    assert len(fan.faces) == nfaces
    cfs = of.orthogonal_plane_cfs(V, THREE)
    # one plane: every primitive of a simplicial polytope (n vertices, 2n-4 faces, 3n-6 edges)
    assert sum(1 for cf in cfs if len(cf) == 1) == 3 * (6 * n - 10)
    assert any(len(cf) == 3 for cf in cfs)


def _hex_prism():
    return np.array([[math.cos(t), math.sin(t), z] for z in (0.0, 0.5)
                     for t in np.arange(6) * math.pi / 3])


def _octahedron():
    return np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.0]])


@pytest.mark.parametrize("name", ["cuboid", "prism", "hexprism", "octahedron"])
def test_invariance_under_rotations(name):
    """The CF set depends only on the object's shape and on the (oriented) plane frame:
    rotating the object or rotating all planes by a proper rotation must not change it
    (this exercises the tolerances on non-axis-aligned data for degenerate shapes)."""
    V = {"cuboid": of.cuboid(), "prism": of.triangular_prism(), "hexprism": _hex_prism(),
         "octahedron": _octahedron()}[name]
    ref = of.orthogonal_plane_cfs(V, THREE)
    _check_three_plane_consistency(V)
    Q = Rotation.from_rotvec([0.3, -0.7, 0.45]).as_matrix()
    assert of.orthogonal_plane_cfs(V @ Q.T + 0.3, THREE) == ref
    rot_planes = [(Q @ n, 1.0) for n, _ in THREE]
    assert of.orthogonal_plane_cfs(V, rot_planes) == ref
    print(name, "3 planes:", len(ref), of.count_by_planes(ref))
