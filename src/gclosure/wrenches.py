"""Wrench bases of contacts and robots, and their ranks (paper Eqs. 1–3, Figs. 7 and 9).

Everything is expressed in the object frame with the centre of mass as origin.  A force f at p
has the wrench (f, (p × f) / L), where L is the object's largest extent: forces are unit vectors
and the torque rows are of the same order, so one absolute tolerance serves every scenario.
"""

from __future__ import annotations

import math

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .contacts import CF, PC
from .scene import Pose, Scene, clip_halfspace
from .geometry import ConvexObject

__all__ = [
    "RANK_TOL",
    "EnvContact",
    "env_contacts",
    "in_cone",
    "normal_allowed",
    "point_bases",
    "cross",
    "rank",
    "robot_bases",
    "wrench",
]

FloatArray = NDArray[np.float64]

#: Singular values below this count as zero.  Columns are unit forces with torques scaled by the
#: object size, so generic configurations have their smallest non-zero singular value far above
#: it (tests/test_tier1.py records the gap); exact dependencies sit at ~1e-15.
RANK_TOL = 1e-8


def cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """a × b over the last axis (length 3), broadcast: numpy.cross without its per-call axis
    bookkeeping, which dominates for the small arrays of the hot paths."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    out = np.empty(a.shape if a.shape == b.shape else np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def vnorm(v: FloatArray) -> float:
    """numpy.linalg.norm of a vector (any shape, flattened), bit for bit, without its
    dispatch: the square root of v·v."""
    v = np.asarray(v, float).ravel()
    return math.sqrt(v.dot(v))


def rnorm(X: FloatArray, keepdims: bool = False) -> FloatArray:
    """numpy.linalg.norm(X, axis=-1, keepdims=keepdims), bit for bit, without its dispatch."""
    X = np.asarray(X, float)
    return np.sqrt((X * X).sum(axis=-1, keepdims=keepdims))


def wrench(p: FloatArray, f: FloatArray, L: float) -> FloatArray:
    """Eq. 1: the wrench (f, p × f / L) of force(s) ``f`` at point(s) ``p`` (..., 3) → (..., 6)."""
    p, f = np.asarray(p, float), np.asarray(f, float)
    if p.shape != f.shape:
        f = np.broadcast_to(f, np.broadcast_shapes(p.shape, f.shape))
    return np.concatenate([f, cross(p, f) / L], axis=-1)


def tangents(n: FloatArray) -> tuple[FloatArray, FloatArray]:
    n = np.asarray(n, float)
    a = np.where(np.abs(n[..., :1]) < 0.9, [1.0, 0, 0], [0, 1.0, 0])
    t1 = cross(n, a)
    t1 /= rnorm(t1, keepdims=True)
    return t1, cross(n, t1)


def point_bases(p: FloatArray, n: FloatArray, static: bool, L: float) -> FloatArray:
    """Eq. 2: contact wrench bases at point(s) ``p`` with inward normal ``n``: the normal force,
    and for a static contact the two tangential ones.  Returns (k, 6) columns as rows."""
    p = np.atleast_2d(p)
    n = np.broadcast_to(n, p.shape)
    rows = [wrench(p, n, L)]
    if static:
        t1, t2 = tangents(n)
        rows += [wrench(p, t1, L), wrench(p, t2, L)]
    return np.concatenate(rows, axis=0)


def rank(M: FloatArray) -> NDArray[np.int64]:
    """Rank of wrench sets: ``M`` is (..., k, 6) with rows as wrenches; empty sets have rank 0."""
    if M.shape[-2] == 0:
        return np.zeros(M.shape[:-2], dtype=np.int64)
    s = np.linalg.svd(M, compute_uv=False)
    return (s > RANK_TOL).sum(axis=-1)


@dataclass(frozen=True)
class EnvContact:
    """Contact points and the inward normal of one environment PC at one pose, object frame."""

    points: FloatArray  # (k,3)
    normal: FloatArray  # (3,)
    static: bool


def env_contacts(ctx: Scene, ecf: CF, pose: Pose, all_points: bool = False
                 ) -> list[EnvContact]:
    """Contact points (paper Fig. 7) of every PC of ``ecf`` (in sorted order) at ``pose`` (a witness of its
    primitive CF): a vertex or a crossing → 1 point, an edge or a face on an edge → the 2 ends of
    the contact segment, a face on a face → 3 non-collinear corners of the contact polygon (every
    corner with ``all_points``: tier 2 needs the whole contact wrench cone)."""
    R, t = pose.rotation, pose.translation
    obj = ctx.obj
    X = obj.vertices @ R.T + t
    com = R @ obj.center_of_mass + t
    out = []
    for pc in ecf.sorted():  # the order callers pair the results with
        feat = ctx.env.feature(pc.other)
        S = ctx.env.solids[feat.solid]
        a = obj.primitive(pc.obj)
        ids = sorted(a.vertices)
        if a.kind == "face":
            f = next(iter(a.faces))
            poly = X[list(obj.face_vertices[f])]  # counter-clockwise: ready for clipping
        else:
            poly = X[ids]
        if feat.kind == "face":
            k = next(iter(feat.planes))
            normal = S.A[k]
        elif a.kind == "face":
            normal = -(R @ obj.face_normals[next(iter(a.faces))])
        else:  # edge–edge crossing: the common normal, out of the solid
            d = np.cross(np.asarray(feat.direction), R @ ctx.E[int(pc.obj[1:]) - 1])
            d /= np.linalg.norm(d)
            mid = X[ids].mean(axis=0)
            normal = d if (mid - np.asarray(feat.point)) @ d > 0 else -d
        K = poly
        for k in range(len(S.b)):
            K = clip_halfspace(K, S.A[k], S.b[k] + ctx.tol)
        if len(K) == 0:
            K = X[ids[:1]]
        if a.kind == "vertex":
            K = X[ids[:1]]                                   # the vertex itself
        elif feat.kind == "vertex":
            K = np.asarray(feat.point, float)[None]          # the environment's vertex
        elif a.kind == "edge" and feat.kind == "edge":
            # the crossing: the closest points of the two lines (the clip keeps a stretch of
            # the object's edge within tolerance, long for nearly parallel edges)
            u = np.asarray(feat.direction, float)
            p0 = np.asarray(feat.point, float)
            q0, q1 = X[ids[0]], X[ids[1]]
            v = (q1 - q0) / np.linalg.norm(q1 - q0)
            w0 = q0 - p0
            b = float(u @ v)
            den = 1.0 - b * b
            if den > 1e-12:
                s_ = (float(u @ w0) - b * float(v @ w0)) / den
                t_ = (b * float(u @ w0) - float(v @ w0)) / den
                K = (0.5 * (p0 + s_ * u + q0 + t_ * v))[None]
        elif a.kind == "face" and feat.kind == "edge":
            # the contact is the stretch of the edge's line inside the face: the clip above also
            # keeps the sliver of the face within the tolerance of the edge's faces, which for a
            # face nearly flush with one of them reaches tolerance / angle away from the line
            u = np.asarray(feat.direction, float)
            p0 = np.asarray(feat.point, float)
            K = p0 + np.outer((K - p0) @ u, u)
        pts = _pick_points(K, a.kind, feat.kind, all_points)
        out.append(EnvContact((pts - com) @ R, R.T @ normal, pc.state == "st"))
    return out


def _pick_points(K: FloatArray, akind: str, bkind: str, all_points: bool = False) -> FloatArray:
    if len(K) == 1 or (akind == "edge" and bkind == "edge") or "vertex" in (akind, bkind):
        return K.mean(axis=0, keepdims=True)
    if all_points and akind == "face" and bkind == "face":
        return K  # every corner of the contact polygon: its friction cones generate the patch's
    # farthest pair, then (for a polygon) the point farthest from their line
    D = np.linalg.norm(K[:, None] - K[None], axis=-1)
    i, j = np.unravel_index(np.argmax(D), D.shape)
    if akind == "face" and bkind == "face" and len(K) >= 3:
        d = K[j] - K[i]
        d /= np.linalg.norm(d)
        off = K - K[i]
        dist = np.linalg.norm(off - np.outer(off @ d, d), axis=1)
        k = int(np.argmax(dist))
        return K[[int(i), int(j), k]]
    return K[[i, j]]


def robot_point(obj: ConvexObject, prim: str, rng: np.random.Generator
                ) -> tuple[FloatArray, FloatArray]:
    """A random point strictly inside primitive ``prim`` and an inward contact normal there (for
    an edge or a vertex: a random direction strictly inside the cone of its faces' inward
    normals).  Object frame, relative to the object origin."""
    p = obj.primitive(prim)
    V = obj.vertices[sorted(p.vertices)]
    w = rng.dirichlet(np.ones(len(V)))
    pt = w @ V
    fn = obj.face_normals[sorted(p.faces)]
    c = rng.dirichlet(np.ones(len(fn)))
    n = -(c @ fn)
    return pt, n / np.linalg.norm(n)


def robot_bases(obj: ConvexObject, model: str, prim: str, mu: float, pad: tuple[float, float],
                rng: np.random.Generator, L: float) -> tuple[FloatArray, FloatArray]:
    """(contact bases, kinematic bases) of one robot on ``prim`` (paper Fig. 9), rows as wrenches,
    points relative to the centre of mass.

    * ``actuator-line``: contact = static point contact; kinematics = one wrench along an axis
      inside the contact's friction cone.
    * ``universal-joint``: contact = static point contact; kinematics = the three forces through
      the joint, placed at the contact point.
    * ``six-axis``: contact = static point contacts at the four corners of the pad (a square of
      side ``pad`` centred at the point, inside the face plane); kinematics = all six wrenches.
    """
    pt, n = robot_point(obj, prim, rng)
    pt = pt - obj.center_of_mass
    if model == "six-axis":
        t1, t2 = tangents(n)
        ang = rng.uniform(0, np.pi / 2)
        e1 = np.cos(ang) * t1 + np.sin(ang) * t2
        e2 = np.cross(n, e1)
        corners = np.array([pt + sa * pad[0] / 2 * e1 + sb * pad[1] / 2 * e2
                            for sa in (-1, 1) for sb in (-1, 1)])
        contact = point_bases(corners, n, True, L)
        return contact, np.eye(6)
    contact = point_bases(pt, n, True, L)
    if model == "actuator-line":
        t1, t2 = tangents(n)
        ang = rng.uniform(0, 2 * np.pi)
        r = rng.uniform(0, mu) if mu > 0 else 0.0
        u = n + r * (np.cos(ang) * t1 + np.sin(ang) * t2)
        u /= np.linalg.norm(u)
        return contact, wrench(pt, u, L)[None]
    if model == "universal-joint":
        return contact, wrench(np.broadcast_to(pt, (3, 3)), np.eye(3), L)
    raise ValueError(model)


def in_cone(d: FloatArray, gens: FloatArray, tol: float) -> bool:
    """Whether unit vector ``d`` lies in the cone of the rows of ``gens``: the non-negative
    least-squares residual of ``d`` from them is at most ``tol``.  One or two generators (a
    face's normal, an edge's two face normals: nearly every call) are solved in closed form —
    the least-squares point, or when it needs a negative weight the better of the two clamped
    one-generator projections, which is where the optimum then lies — and more by scipy's nnls."""
    A = np.asarray(gens, float).reshape(-1, 3)
    d = np.asarray(d, float)
    if len(A) <= 2:
        best = vnorm(d)  # the zero combination
        for a in A:
            aa = float(a @ a)
            x = float(a @ d) / aa if aa > 0 else 0.0
            if x > 0:
                best = min(best, vnorm(x * a - d))
        if len(A) == 2:
            M = A @ A.T
            det = float(M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0])
            if det > 0:
                r = A @ d
                x0 = (M[1, 1] * r[0] - M[0, 1] * r[1]) / det
                x1 = (M[0, 0] * r[1] - M[1, 0] * r[0]) / det
                if x0 >= 0 and x1 >= 0:
                    best = min(best, vnorm(x0 * A[0] + x1 * A[1] - d))
        return bool(best <= tol)
    from scipy.optimize import nnls

    _, res = nnls(A.T, d)
    return bool(res <= tol)


def normal_allowed(ctx: Scene, pc: PC, normal: FloatArray, R: FloatArray, tol: float) -> bool:
    """Whether ``normal`` (object frame, the push of environment feature ``pc.other`` on object
    feature ``pc.obj`` at a pose of rotation ``R``) is a contact normal both features allow: in
    the cone of the environment feature's outward normals, and its opposite in the cone of the
    object feature's outward normals — the test ``gclosure verify`` applies to a certificate.
    An edge crossing an edge at a very small angle, or a face on an edge nearly flush with one
    of its faces, can be read as that contact within the contact tolerance while the normal it
    gives lies just outside one cone."""
    feat = ctx.env.feature(pc.other)
    S = ctx.env.solids[feat.solid]
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    faces = sorted(ctx.obj.primitive(pc.obj).faces)
    return (in_cone(R @ n, S.A[sorted(feat.planes)], tol)
            and in_cone(-n, ctx.obj.face_normals[faces], tol))
