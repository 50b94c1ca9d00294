"""Covers and outer generators (gclosure.cover): each containment the certificates rest on,
checked against brute force — random members of a cell against the cone of its corners, random
wall normals against the rays that should generate them, every witness pose of the shipped
scenes against the root cells of its contact formation."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import nnls

from gclosure import load_scenario
from gclosure.contacts import EMPTY
from gclosure.cover import (
    ArcUp,
    FixedUp,
    OuterModel,
    cone_rays,
    root_up_cells,
    up_constraints,
    up_roots,
    wall_band,
)
from gclosure.ecf import enumerate_ecfs


def in_cone(v: np.ndarray, R: np.ndarray, tol: float = 1e-9) -> bool:
    """v in the cone of R's rows (non-negative least squares residual)."""
    _, res = nnls(np.asarray(R, float).T, v / np.linalg.norm(v))
    return res < tol


def member(cell, u: np.ndarray) -> bool:
    if isinstance(cell, FixedUp):
        return bool(np.linalg.norm(cell.centre() - u) < 1e-7)
    if isinstance(cell, ArcUp):
        a, b = np.asarray(cell.a), np.asarray(cell.b)
        if abs(u @ np.cross(a, b)) > 1e-7:
            return False
        p = math.atan2(u @ b, u @ a) % (2 * math.pi)
        p0, p1 = cell.p0 % (2 * math.pi), cell.p1
        return p0 - 1e-9 <= p <= p0 + (p1 - cell.p0) + 1e-9 or (p1 > 2 * math.pi - 1e-9 and p < 1e-9)
    return in_cone(u, cell.corners(), 1e-12) if u @ cell.centre() > 0 else False


def random_in(cell, rng) -> np.ndarray:
    if isinstance(cell, ArcUp):
        return cell._u(rng.uniform(cell.p0, cell.p1))
    return cell._point(rng.uniform(cell.x0, cell.x1), rng.uniform(cell.y0, cell.y1))


def test_a_cell_lies_in_the_cone_of_its_corners_within_its_radius():
    rng = np.random.default_rng(0)
    cells = root_up_cells(2)
    arcs = [ArcUp((1.0, 0, 0), (0, 1.0, 0), 0.3, 1.2), ArcUp((0, 0, -1.0), (-1.0, 0, 0), 2.0, 3.1)]
    for cell in list(rng.choice(cells, 20)) + arcs:
        c, r = cell.centre(), cell.radius()
        for _ in range(50):
            u = random_in(cell, rng)
            assert in_cone(u, cell.corners())
            assert math.acos(min(1.0, u @ c)) <= r + 1e-12


def test_cone_rays_recover_the_generators_of_a_pointed_cone():
    rng = np.random.default_rng(1)
    for _ in range(30):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        G = axis + 0.6 * rng.normal(size=(3, 3))
        G /= np.linalg.norm(G, axis=1, keepdims=True)
        if np.linalg.det(G) == 0:
            continue
        H = [np.cross(G[i], G[j]) for i, j in ((0, 1), (1, 2), (2, 0))]
        H = [h if h @ G[k] > 0 else -h for h, k in zip(H, (2, 0, 1))]
        R = cone_rays(np.array(H))
        assert len(R) == 3
        for g in G:
            assert min(np.linalg.norm(R - g, axis=1)) < 1e-9


@pytest.mark.parametrize("G", [-np.eye(3), np.array([[0, -1.0, 0], [0, 0, -1.0]]),
                               -np.array([[1.0, 0, 0], [0, 0.6, 0.8], [0, -0.6, 0.8]])])
def test_the_wall_band_holds_every_wall_normal_of_the_cell(G):
    """ν in cone(G) (the inward normals of a vertex or an edge) perpendicular to some u within
    ρ of the cell centre lies in the cone of wall_band's rays."""
    rng = np.random.default_rng(2)
    checked = 0
    for _ in range(200):
        uc = rng.normal(size=3)
        uc /= np.linalg.norm(uc)
        rho = rng.uniform(0, 0.6)
        R = wall_band(G, uc, rho)
        if R is None:
            continue
        for _ in range(30):
            v = rng.normal(size=3)
            v -= (v @ uc) * uc
            v /= np.linalg.norm(v)
            a = rng.uniform(0, rho)
            u = math.cos(a) * uc + math.sin(a) * v
            s = G @ u
            pos, neg = np.flatnonzero(s > 1e-9), np.flatnonzero(s < -1e-9)
            if not len(pos) or not len(neg):
                continue
            i, j = rng.choice(pos), rng.choice(neg)
            nu = -s[j] * G[i] + s[i] * G[j]  # in cone(G) and perpendicular to u
            assert abs(nu @ u) < 1e-9
            assert in_cone(nu, R)
            checked += 1
    assert checked > 100


def test_edge_on_wall_normals_cover_the_cell():
    """An edge of direction d on a wall: the normal ±(d × u)/|d × u| for u in the cell lies in
    the cone of the normals the outer model uses."""
    sc = load_scenario("corner-small")
    om = OuterModel(sc.obj, sc.env, EMPTY, sc.obj.scale)
    rng = np.random.default_rng(3)
    K = sc.obj.face_normals[[0, 1]]  # the two faces of an edge along x
    d = np.cross(K[0], K[1])
    d /= np.linalg.norm(d)
    nb = np.array([0.0, 1.0, 0.0])
    n_checked = 0
    for cell in root_up_cells(3):
        N = om.env_normals("edge", "face", nb, K, d, cell)
        for _ in range(10):
            u = random_in(cell, rng)
            nu = np.cross(d, u)
            if np.linalg.norm(nu) < 1e-6:
                continue
            nu /= np.linalg.norm(nu)
            if nu @ (-K.sum(axis=0)) < 0:
                nu = -nu
            if not (nu @ -K[0] > -1e-12 and nu @ -K[1] > -1e-12):
                continue  # not in the edge's normal cone: no such contact
            assert in_cone(nu, N)
            n_checked += 1
    assert n_checked > 50


@pytest.mark.parametrize("name", ["floor-box", "corner-small"])
def test_every_witness_pose_lies_in_a_root_cell_of_its_cf(name):
    """The roots (a point, arcs or cube faces, minus excluded cells) of each primitive CF hold
    the up vector of every witness pose the enumerator found for it."""
    sc = load_scenario(name)
    res = enumerate_ecfs(sc.obj, sc.env)
    n = 0
    for cf, poses in res.witnesses.items():
        if not cf:
            continue
        roots = up_roots(up_constraints(sc.obj, sc.env, cf), sc.obj, sc.env, cf)
        for p in poses:
            u = p.rotation[2]
            assert any(member(r, u) for r in roots), (str(cf), u, roots)
            n += 1
    assert n > 50


def _descend(roots, v, depth):
    """The cell of ``roots`` holding ``v`` split ``depth`` times, always keeping v's child."""
    cell = next((r for r in roots if member(r, v)), None)
    for _ in range(depth):
        if cell is None or cell.radius() == 0:
            break
        cell = next((k for k in cell.split() if member(k, v)), None)
    return cell


@pytest.mark.parametrize("depth", [0, 3])
def test_every_wall_normal_lies_in_its_outer_cone_at_every_witness(depth):
    """The shared yaw (OuterModel.wall_normals): at every witness pose of every corner-small
    contact formation touching a wall, each wall's true normal seen from the object, Rᵀn, lies
    in the cone the outer model gives that contact for a cell (up cell, and the reference
    wall's normal cell where there is one) holding the pose — whether the reference is a face,
    an edge or a normal cell, and for the walls turned from it."""
    from gclosure.cover import Cell, normal_roots

    sc = load_scenario("corner-small")
    res = enumerate_ecfs(sc.obj, sc.env)
    kinds = set()
    n = 0
    for cf, poses in res.witnesses.items():
        if not cf:
            continue
        roots = up_roots(up_constraints(sc.obj, sc.env, cf), sc.obj, sc.env, cf)
        om = OuterModel(sc.obj, sc.env, cf, sc.obj.scale, roots)
        if om.yaw is None:
            continue
        kinds.add(om.yaw)
        # the normal cells of the reference wall: a pure function of the CF (not of the pose),
        # computed once per CF rather than once per witness pose
        nroots = normal_roots(om.free[0]) if om.yaw == "cell" else None
        for p in poses:
            R = p.rotation
            up = _descend(roots, R[2], depth)
            assert up is not None
            normals: tuple = ()
            if om.yaw == "cell":
                w = R.T @ om.pcs[om.ref][3]
                nc = _descend(nroots, w, depth)
                assert nc is not None
                normals = (nc,)
            got = om.wall_normals(Cell(up, (), (), 1.0, normals))
            for i, pc in enumerate(om.pcs):
                if not pc[8]:
                    continue
                assert in_cone(R.T @ pc[3], got[i], 1e-10), (str(cf), i, om.yaw)
                n += 1
    assert kinds == {"face", "edge", "cell"}
    assert n > 1000
