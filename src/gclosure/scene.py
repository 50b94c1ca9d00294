"""The contact kernel: poses, the pose check and the features a direction exposes.

Every stage that asks "what touches what" asks this module: the enumerator (its witness check
and contact planes), the GCR witness search, the wrench model of tier 1 and tier 2, the
certificates and the figures.

* :class:`Pose` — an object pose, world point = ``R @ x + t``.
* :class:`Scene` — the arrays of one object in one environment, prepared once, with the scene
  scale and the contact tolerance.
* :func:`exposed`, :func:`exposed_many`, :func:`exposed_index` — which feature of an
  environment solid a unit direction exposes (below).
* :func:`pose_cf` — the primitive CF at a pose, from the geometric contact sets (separating
  axes and polygon clipping); :func:`solid_contact` for one solid, :func:`support_axes` for the
  candidate axes, :func:`clip_halfspace` for the clip.
* :func:`alignments` and :func:`contact_planes` — the orientation constraints and the
  configuration-obstacle planes of a CF, from which poses of the CF are constructed.

Exposed features.  One algorithm, scalar and vectorised.  Before, three copies disagreed: two
fast paths stopped at the first edge perpendicular to the direction, so of a crate's four
parallel edges only one could ever be recognised.

A unit direction u exposes the feature of S whose normal cone holds u in its relative interior:

* a facet, when u is (within ``tol``) the facet's unit normal;
* an edge (planes a, b), when u ⟂ the edge and u = α a + β b with α, β > ``tol`` — every edge is
  tried;
* a vertex, when u is a non-negative combination of its planes' normals and none of the above
  (the boundary of a vertex's cone is made of its edges' and facets' cones, tested first; the
  combination need not be unique: four planes meet at a pyramid's apex).

``None`` when the support of S in u is unbounded, or u lies on a cone boundary.
"""

from __future__ import annotations


from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import nnls

from .contacts import CF, PC
from .tolerances import TOL
from .so3 import cross3

if TYPE_CHECKING:
    from .geometry import ConvexObject, EnvFeature, Environment, Solid

__all__ = [
    "PC_TYPES",
    "Pose",
    "Scene",
    "alignments",
    "clip_halfspace",
    "contact_planes",
    "contact_planes_many",
    "exposed",
    "exposed_index",
    "exposed_many",
    "face_pc_planes",
    "in_edge_cone",
    "is_clear",
    "ordered_polygon",
    "pc_planes",
    "pose_cf",
    "pose_cf_many",
    "solid_contact",
    "support_axes",
]

FloatArray = NDArray[np.float64]

#: The (object kind, environment kind) pairs that are enumerated; the degenerate ones
#: (vertex–edge, edge–vertex, vertex–vertex, collinear edge–edge) are not.
PC_TYPES = frozenset({
    ("vertex", "face"), ("edge", "face"), ("face", "face"),
    ("face", "edge"), ("edge", "edge"), ("face", "vertex"),
})


@dataclass(frozen=True)
class Pose:
    """An object pose: world point = ``R @ x + t``."""

    R: tuple[tuple[float, ...], ...]
    t: tuple[float, ...]

    @classmethod
    def of(cls, R: FloatArray, t: FloatArray) -> Pose:
        return cls(tuple(map(tuple, np.asarray(R, float))), tuple(np.asarray(t, float)))

    @property
    def rotation(self) -> FloatArray:
        return np.array(self.R)

    @property
    def translation(self) -> FloatArray:
        return np.array(self.t)


class Scene:
    """Arrays shared by the enumerator and the pose checker."""

    def __init__(self, obj: ConvexObject, env: Environment) -> None:
        self.obj = obj
        self.env = env
        pts = [obj.vertices - obj.vertices.mean(axis=0)]
        if len(env.finite_points):
            pts.append(env.finite_points)
        allp = np.concatenate(pts)
        self.scale = float(max(obj.scale, np.ptp(allp, axis=0).max() if len(allp) > 1 else 0.0))
        self.tol = TOL.contact * self.scale
        self.V = obj.vertices
        self.FN = obj.face_normals
        self.FD = obj.face_offsets
        self.E = np.array([obj.edge_direction(e) for e in range(obj.n_edges)])
        self.center = (env.finite_points.mean(axis=0) if len(env.finite_points)
                       else np.zeros(3))
        # object primitive kind by label
        self.kind = {p.label: p.kind for p in obj.primitives.values()}
        # a fixed random 62-bit weight per vertex hashes exposed vertex sets
        self.vhash = np.random.default_rng(20190201).integers(1, 2**62, size=len(self.V),
                                                              dtype=np.int64)
        self.by_hash = {int(self.vhash[sorted(p.vertices)].sum()): p.label
                        for p in obj.primitives.values()}
        self._vmask: dict[str, NDArray[np.bool_]] = {}
        self._face_exposes: dict[str, bool] = {}

    def with_tolerance(self, factor: float) -> "Scene":
        """This scene with its contact tolerance multiplied by ``factor`` (the caches, which do
        not depend on it, are shared)."""
        import copy

        other = copy.copy(self)
        other.tol = self.tol * factor
        return other

    def vertex_mask(self, label: str) -> NDArray[np.bool_]:
        """Which object vertices the primitive ``label`` has (a read-only mask, cached)."""
        m = self._vmask.get(label)
        if m is None:
            m = np.zeros(len(self.V), dtype=bool)
            m[sorted(self.obj.primitive(label).vertices)] = True
            m.flags.writeable = False
            self._vmask[label] = m
        return m

    def face_exposes(self, label: str) -> bool:
        """Whether the normal of environment face ``label`` exposes that face on its solid
        (cached: it does not depend on the pose)."""
        got = self._face_exposes.get(label)
        if got is None:
            b = self.env.feature(label)
            S = self.env.solids[b.solid]
            got = bool(exposed_index(S, S.A[next(iter(b.planes))][None])[0]
                       == _cones(S).by_label[b.label])
            self._face_exposes[label] = got
        return got

    # ---------------------------------------------------------------- object exposure
    def exposed_object(self, X: FloatArray, u: FloatArray) -> str | None:
        """Label of the object primitive minimising ``u·x`` over world vertices ``X``."""
        vals = X @ u
        ids = np.flatnonzero(vals <= vals.min() + self.tol)
        return self.obj.by_vertex_set.get(frozenset(int(i) for i in ids))



@dataclass(frozen=True)
class _Cones:
    """A solid's normal cones, prepared once (kept on the solid, :attr:`Solid.cones`)."""

    facet: NDArray[np.int64]   # (m,) index into S.features of each plane's facet, -1 if none
    keys: list[frozenset[int]]  # the edges' plane pairs
    edge: NDArray[np.int64]    # (ne,) index into S.features of each edge
    vertex: NDArray[np.int64]  # (nv,) index into S.features of each vertex
    edge_dirs: FloatArray      # (ne, 3) the edges' directions
    by_label: dict[str, int]   # index into S.features of each label
    edge_planes: NDArray[np.int64]  # (ne, 2) each edge's two planes (k < l), in keys' order
    edge_inv: FloatArray       # (ne, 2, 2) the inverse Gram matrix of each edge's two normals
    key_dirs: FloatArray       # (ne, 3) each edge's direction, in keys' order
    # (nv, 3, 3) per vertex the matrix taking a direction to its coefficients on the vertex's
    # three plane normals (rows act on the right); None when some vertex has four or more
    vertex_inv: FloatArray | None
    facet_rows: NDArray[np.int64]  # the planes that carry a facet
    facet_off: FloatArray          # a·p of each of those planes' normal a and facet point p
    #: the solid's vertices (nv, 3) when it is bounded (every facet bounded), else None
    corners: FloatArray | None
    #: how far an exposed feature's support value can be from the vertices' along a direction
    #: the cone tests accept within TOL.cone of its normal cone: TOL.cone times the solid's
    #: diameter, twice (0 when ``corners`` is None)
    support_slack: float


def _cones(S: Solid) -> _Cones:
    if S.cones is None:
        at = {id(f): i for i, f in enumerate(S.features)}
        bounded = bool(S.vertices) and all(f.bounded for f in S.facet_of_plane.values())
        corners = (np.array([v.point for v in S.vertices], float).reshape(-1, 3) if bounded
                   else None)
        keys = sorted(S.edge_of_planes, key=sorted)
        S.cones = _Cones(
            np.array([at[id(S.facet_of_plane[k])] if k in S.facet_of_plane else -1
                      for k in range(len(S.b))], dtype=np.int64),
            keys,
            np.array([at[id(S.edge_of_planes[k])] for k in keys], dtype=np.int64),
            np.array([at[id(v)] for v in S.vertices], dtype=np.int64),
            np.array([f.direction for f in S.features if f.kind == "edge"],
                     float).reshape(-1, 3),
            {g.label: i for i, g in enumerate(S.features)},
            np.array([sorted(k) for k in keys], dtype=np.int64).reshape(-1, 2),
            np.array([_gram_inv(S, k) for k in keys], float).reshape(-1, 2, 2),
            np.array([S.edge_of_planes[k].direction for k in keys], float).reshape(-1, 3),
            (np.array([np.linalg.inv(S.A[sorted(v.planes)].T).T for v in S.vertices],
                      float).reshape(-1, 3, 3)
             if all(len(v.planes) == 3 for v in S.vertices) else None),
            np.array(sorted(S.facet_of_plane), dtype=np.int64),
            np.array([S.A[k] @ np.asarray(S.facet_of_plane[k].point, float)
                      for k in sorted(S.facet_of_plane)], float),
            corners,
            (2 * TOL.cone * float(np.ptp(corners, axis=0).max()) * 3 ** 0.5
             if corners is not None else 0.0))
    return S.cones


def _gram_inv(S: Solid, key: frozenset[int]) -> FloatArray:
    k, l = sorted(key)
    a, b = S.A[k], S.A[l]
    return np.linalg.inv(np.array([[a @ a, a @ b], [a @ b, b @ b]]))


def in_edge_cone(S: Solid, key: frozenset[int], U: FloatArray,
                 tol: float = TOL.cone) -> NDArray[np.bool_]:
    """Rows of ``U`` (unit directions) in the relative interior of the normal cone of the edge
    of ``S`` where the planes ``key`` meet: perpendicular to the edge, and α a + β b with α,
    β > ``tol``."""
    U = np.asarray(U, dtype=float).reshape(-1, 3)
    c = _cones(S)
    e = c.keys.index(key)
    return _edge_cones(S, U, U @ S.A.T, np.array([e]), tol)[:, 0]


def _edge_cones(S: Solid, U: FloatArray, UA: FloatArray, edges: NDArray[np.int64],
                tol: float) -> NDArray[np.bool_]:
    """(n, len(edges)): whether each row of ``U`` (with its products ``UA`` = U Aᵀ with the
    solid's normals) lies in the relative interior of the normal cone of each edge (indices
    into ``_cones(S).keys``): perpendicular to the edge, and α a + β b with α, β > ``tol``."""
    c = _cones(S)
    P, G = c.edge_planes[edges], c.edge_inv[edges]
    ua, ub = UA[:, P[:, 0]], UA[:, P[:, 1]]  # (n, ne)
    ca = ua * G[:, 0, 0] + ub * G[:, 0, 1]
    cb = ua * G[:, 1, 0] + ub * G[:, 1, 1]
    rest = (ca[..., None] * S.A[P[:, 0]][None] + cb[..., None] * S.A[P[:, 1]][None]
            - U[:, None, :])
    resid = np.sqrt((rest * rest).sum(axis=-1))
    perp = np.abs(U @ c.key_dirs[edges].T) <= tol
    return perp & (np.minimum(ca, cb) > tol) & (resid < TOL.cone_residual)


def exposed_index(S: Solid, U: FloatArray, tol: float = TOL.cone) -> NDArray[np.int64]:
    """For each row of ``U`` (unit directions), the index into ``S.features`` of the feature
    it exposes, or -1 (see the module docstring)."""
    U = np.asarray(U, dtype=float).reshape(-1, 3)
    c = _cones(S)
    out = np.full(len(U), -1, dtype=np.int64)
    if len(U) == 0:
        return out
    UA = U @ S.A.T
    k = np.argmax(UA, axis=1)
    facet = np.linalg.norm(S.A[k] - U, axis=1) < tol
    out[facet] = c.facet[k[facet]]
    open_ = ~facet
    if len(c.keys) and open_.any():
        # every edge at once (in_edge_cone for all of them): cones of two edges meet only at a
        # ray, and the first edge in key order whose cone holds the direction is taken
        rows = np.flatnonzero(open_)
        inside = _edge_cones(S, U[rows], UA[rows], np.arange(len(c.keys)), tol)
        any_ = inside.any(axis=1)
        first = np.argmax(inside, axis=1)
        out[rows[any_]] = c.edge[first[any_]]
        open_[rows[any_]] = False
    if c.vertex_inv is not None and len(c.vertex_inv) and open_.any():  # all vertices at once
        rows = np.flatnonzero(open_)
        coef = np.matmul(U[rows][None], c.vertex_inv)  # (nv, n, 3): U = coef · planes
        inside = (coef.min(axis=-1) > tol).T  # strictly inside: the boundary is edges
        any_ = inside.any(axis=1)
        out[rows[any_]] = c.vertex[np.argmax(inside, axis=1)[any_]]
        open_[rows[any_]] = False
    elif c.vertex_inv is None:
        for v, idx in zip(S.vertices, c.vertex):
            rows = np.flatnonzero(open_)
            if len(rows) == 0:
                break
            M = S.A[sorted(v.planes)]
            if len(M) == 3:
                coef = np.linalg.solve(M.T, U[rows].T).T
                inside = coef.min(axis=1) > tol  # strictly inside: the boundary is edges
            else:  # four or more planes: the combination is not unique
                inside = np.array([nnls(M.T, U[r])[1] < tol for r in rows], dtype=bool)
            out[rows[inside]] = idx
            open_[rows[inside]] = False
    return out


def exposed_many(S: Solid, U: FloatArray, tol: float = TOL.cone) -> list[EnvFeature | None]:
    """The feature of ``S`` exposed by each row of ``U`` (unit directions), or None."""
    return [S.features[i] if i >= 0 else None for i in exposed_index(S, U, tol)]


def exposed(S: Solid, u: FloatArray, tol: float = TOL.cone) -> EnvFeature | None:
    """The feature of ``S`` exposed by the unit direction ``u`` (see the module docstring)."""
    return exposed_many(S, np.asarray(u, dtype=float)[None], tol)[0]


# ============================================================================ the pose check


def pose_cf(scene: Scene | tuple[ConvexObject, Environment], pose: Pose) -> CF | None:
    """The primitive CF at ``pose``, computed from the geometric contact sets, or ``None`` when
    the object penetrates a solid or makes a degenerate contact.

    Per solid: separating-axis test (S faces, object faces, edge cross products) for
    penetration/touching; the contact set K = (object face exposed along the separating axis) ∩ S
    by polygon clipping; the PC is (smallest object primitive, smallest solid feature) containing
    K's centroid.
    """
    ctx = scene if isinstance(scene, Scene) else Scene(*scene)
    R, t = pose.rotation, pose.translation
    X = ctx.V @ R.T + t
    tol = ctx.tol
    pcs = []
    for S in ctx.env.solids:
        res = solid_contact(ctx, S, R, X, tol)
        if res == "pen" or res == "deg":
            return None
        if res is not None:
            pcs.append(res)
    return CF(pcs)


def pose_cf_many(scene: Scene | tuple[ConvexObject, Environment], poses: list[Pose]
                 ) -> list[CF | None]:
    """:func:`pose_cf` of each pose, with every half-space decided for all poses at once.

    Touching a half-space (the lowest vertex within ``tol`` of its plane, none below by more),
    the contact set is the polygon of the vertices within ``tol`` of the lowest: it lies on the
    plane within 2 ``tol`` ≤ ``TOL.contact_set`` and on the primitive those vertices span, so
    the PC is that primitive on the facet, or degenerate when they span none — the clip and the
    centroid checks of :func:`solid_contact` cannot fail there.  Other solids pose by pose."""
    ctx = scene if isinstance(scene, Scene) else Scene(*scene)
    n = len(poses)
    if n == 0:
        return []
    Rs = np.array([p.R for p in poses], float)
    ts = np.array([p.t for p in poses], float)
    X = np.matmul(ctx.V, Rs.transpose(0, 2, 1)) + ts[:, None, :]
    tol = ctx.tol
    alive = np.ones(n, dtype=bool)
    pcs: list[list[PC]] = [[] for _ in range(n)]
    for S in ctx.env.solids:
        if len(S.b) == 1 and not S.vertices:
            vals = X @ S.A[0]
            vmin = vals.min(axis=1)
            gap = vmin - S.b[0]
            alive &= gap >= -tol
            ids = vals <= vmin[:, None] + tol
            label = S.facet_of_plane[0].label
            for r in np.flatnonzero(alive & (gap <= tol)):
                a = ctx.obj.by_vertex_set.get(frozenset(int(i) for i in np.flatnonzero(ids[r])))
                if a is None or (ctx.kind[a], "face") not in PC_TYPES:
                    alive[r] = False
                else:
                    pcs[r].append(PC(a, label))
        else:
            for r in np.flatnonzero(alive):
                got = solid_contact(ctx, S, Rs[r], X[r], tol)
                if got == "pen" or got == "deg":
                    alive[r] = False
                elif got is not None:
                    pcs[r].append(got)
    return [CF(pcs[r]) if alive[r] else None for r in range(n)]


def support_axes(ctx: Scene, S: Solid, R: FloatArray) -> FloatArray:
    """Candidate separating axes (k,3): the solid's facet normals, the object's (rotated) face
    normals reversed, and both signs of every env-edge × object-edge cross product."""
    parts = [S.A, -(ctx.FN @ R.T)]
    dirs = _cones(S).edge_dirs
    if len(dirs):
        RE = ctx.E @ R.T
        cr = cross3(dirs[:, None, :], RE[None, :, :]).reshape(-1, 3)  # as np.cross, cheaper
        n = np.linalg.norm(cr, axis=1)
        ok = n > TOL.parallel
        cr = cr[ok] / n[ok, None]
        both = np.empty((2 * len(cr), 3))
        both[0::2], both[1::2] = cr, -cr
        parts.append(both)
    return np.concatenate(parts)


def solid_contact(ctx: Scene, S: Solid, R: FloatArray, X: FloatArray, tol: float
                  ) -> PC | Literal["pen", "deg"] | None:
    """The PC of the object (world vertices ``X``) with solid ``S``: ``None`` if apart, "pen" if
    they interpenetrate, "deg" for a degenerate contact.

    Separating axes decide apart / touching / penetrating.  Every axis that is tight names a pair
    (object primitive exposed along it, feature of S exposed along it); touching along a facet of
    the obstacle means all tight axes name one pair.  The contact set (the exposed object face
    clipped by S) is then computed and must lie on both primitives.
    """
    gaps, pairs = [], []
    if len(S.b) == 1 and not S.vertices:
        # a half-space: its facet normal is the only axis with a finite support value
        u = S.A[0]
        gaps.append(float((X @ u).min() - S.b[0]))
        pairs.append((u, S.facet_of_plane[0]))
    else:
        # the facet normals first: each exposes its facet, so a gap beyond ``tol`` along one of
        # them is a gap of the full test below (which then answers None); the margin keeps
        # round-off at the threshold on the full test's side
        c = _cones(S)
        if len(c.facet_rows):
            fg = (X @ S.A[c.facet_rows].T).min(axis=0) - c.facet_off
            if fg.max() > tol + TOL.degenerate * ctx.scale:
                return None
        U = support_axes(ctx, S, R)
        if c.corners is not None:
            # a bounded solid: every axis's gap from the solid's vertices (the exposed
            # feature's support value up to ``support_slack``: the cone tests accept a
            # direction within TOL.cone of the cone), so only the axes that can be tight or
            # separating need their exposed feature; the others lie below -tol and change
            # neither the verdict nor the tight pairs (their order is kept)
            gv = (X @ U.T).min(axis=0) - (c.corners @ U.T).max(axis=0)
            near = np.flatnonzero(gv >= -tol - c.support_slack - TOL.degenerate * ctx.scale)
            if not len(near):
                return "pen"  # the facet axes (always exposed) are among them: all below -tol
            idx = exposed_index(S, U[near])
            hit = [(int(i), S.features[j]) for i, j in zip(near, idx) if j >= 0]
            if not hit:
                return "pen"
        else:
            feats = exposed_many(S, U)
            hit = [(i, f) for i, f in enumerate(feats) if f is not None]
        if hit:
            Us = U[[i for i, _ in hit]]
            P = np.array([f.point for _, f in hit], float)
            g = (X @ Us.T).min(axis=0) - np.einsum("ij,ij->i", Us, P)
            gaps = g.tolist()
            pairs = [(Us[j], f) for j, (_, f) in enumerate(hit)]
    if not gaps or max(gaps) > tol:
        return None
    if max(gaps) < -tol:
        return "pen"
    found: set[tuple[str | None, str]] = set()
    u_star = None
    at: dict[tuple[str | None, str], FloatArray] = {}
    for gap, (u, feat) in zip(gaps, pairs):
        if gap >= -tol:
            a = ctx.exposed_object(X, u)
            found.add((a, feat.label))
            at[(a, feat.label)] = u
            u_star = u
    if len(found) > 1:
        # an axis within ``tol`` of tight only because it is turned off the separating one by
        # a tiny angle (an object edge nearly in the plane of a face it touches at one end)
        # names a pair whose two features are apart: it is no contact, and left out
        found = {p for p in found if _pair_touches(ctx, S, X, at[p], p, tol)}
        if len(found) == 1:
            u_star = at[next(iter(found))]
    if len(found) != 1:
        return "deg"
    a, blab = next(iter(found))
    if a is None:
        return "deg"
    b = ctx.env.feature(blab)
    if (ctx.kind[a], b.kind) not in PC_TYPES:
        return "deg"
    # the geometric contact set must lie on both primitives
    assert u_star is not None
    vals = X @ u_star
    ids = np.flatnonzero(vals <= vals.min() + tol)
    poly = ordered_polygon(X[ids], u_star)
    exact = poly
    for k in range(len(S.b)):
        exact = clip_halfspace(exact, S.A[k], S.b[k])
    for slack in (TOL.clip_first * ctx.scale, tol):
        if len(exact):
            break
        exact = poly
        for k in range(len(S.b)):
            exact = clip_halfspace(exact, S.A[k], S.b[k] + slack)
    if len(exact) == 0:
        return "deg"
    cpt = exact.mean(axis=0)
    loose = TOL.contact_set * ctx.scale  # a sanity bound: steep clipping moves the centroid by ~tol/slope
    t = X[0] - R @ ctx.V[0]
    xo = R.T @ (cpt - t)
    pa = ctx.obj.primitive(a)
    if np.abs(ctx.FN[sorted(pa.faces)] @ xo - ctx.FD[sorted(pa.faces)]).max() > loose:
        return "deg"
    if np.abs(S.A[sorted(b.planes)] @ cpt - S.b[sorted(b.planes)]).max() > loose:
        return "deg"
    # ... and on no smaller feature of S: a vertex on the edge where two facets meet touches
    # that edge (vertex–edge, degenerate), whichever facet's normal separated the bodies
    if len(b.planes) < len(S.b):
        others = np.array([k for k in range(len(S.b)) if k not in b.planes])
        if (np.abs(S.A[others] @ cpt - S.b[others]) <= tol).any():
            return "deg"
    if ctx.kind[a] == "edge" and b.kind == "edge" and len(exact) >= 2 \
            and np.ptp(exact, axis=0).max() > loose:
        return "deg"  # collinear overlap, not a crossing
    return PC(a, b.label)


def _pair_touches(ctx: Scene, S: Solid, X: FloatArray, u: FloatArray,
                  pair: tuple[str | None, str], tol: float) -> bool:
    """Whether the object primitive of ``pair`` (exposed along ``u``; world vertices ``X``)
    has a point within ``tol`` of every plane of the pair's feature of ``S`` and inside ``S``'s
    other planes up to ``tol``: the two features touch."""
    a, label = pair
    if a is None:
        return True  # no primitive: degenerate whatever else is found
    P = X[sorted(ctx.obj.primitive(a).vertices)]
    poly = ordered_polygon(P, u)
    f = ctx.env.feature(label)
    for k in range(len(S.b)):
        poly = clip_halfspace(poly, S.A[k], S.b[k] + tol)
        if k in f.planes:
            poly = clip_halfspace(poly, -S.A[k], tol - S.b[k])
    return len(poly) > 0


def ordered_polygon(P: FloatArray, n: FloatArray) -> FloatArray:
    """The points ``P`` of a convex polygon in the plane normal to ``n``, in angular order."""
    if len(P) <= 2:
        return P
    c = P.mean(axis=0)
    ref = cross3(n, np.array([1.0, 0, 0])) if abs(n[0]) < 0.9 else cross3(n, np.array([0, 1.0, 0]))
    ref /= np.linalg.norm(ref)
    ref2 = cross3(n, ref)
    ang = np.arctan2((P - c) @ ref2, (P - c) @ ref)
    return P[np.argsort(ang)]


def clip_halfspace(poly: FloatArray, a: FloatArray, b: float) -> FloatArray:
    """Clip a point, segment or convex polygon by the half-space ``a·x <= b``."""
    if len(poly) == 0:
        return poly
    v = poly @ a - b
    if (v <= 0).all():
        return poly
    if len(poly) == 1:
        return poly[:0]
    out = []
    n = len(poly)
    closed = n > 2
    for i in range(n if closed else n - 1):
        p, q = poly[i], poly[(i + 1) % n]
        vp, vq = v[i], v[(i + 1) % n]
        if vp <= 0:
            out.append(p)
        if (vp < 0 < vq) or (vq < 0 < vp):
            out.append(p + (vp / (vp - vq)) * (q - p))
    if not closed and v[-1] <= 0:
        out.append(poly[-1])
    return np.array(out).reshape(-1, 3)


def is_clear(ctx: Scene, pose: Pose) -> bool:
    R, t = pose.rotation, pose.translation
    X = ctx.V @ R.T + t
    for S in ctx.env.solids:
        if solid_contact(ctx, S, R, X, ctx.tol) is not None:
            return False
    return True


# ============================================================================ constructing poses of a CF


def alignments(ctx: Scene, cf: CF) -> tuple[list[FloatArray], list[FloatArray]]:
    """The orientation constraints ``w·(R d) = 0`` of a CF's stratum: an object edge or face
    flat on an environment face, an object face against an environment edge."""
    W, D = [], []
    for pc in cf:
        a = ctx.obj.primitive(pc.obj)
        b = ctx.env.feature(pc.other)
        S = ctx.env.solids[b.solid]
        if b.kind == "face":
            n = S.A[next(iter(b.planes))]
            if a.kind in ("edge", "face"):
                for e in _prim_edges(ctx, pc.obj):
                    W.append(n)
                    D.append(ctx.E[e])
        elif b.kind == "edge" and a.kind == "face":
            f = next(iter(a.faces))
            W.append(np.asarray(b.direction))
            D.append(ctx.FN[f])
    return W, D


def contact_planes(ctx: Scene, R: FloatArray, cf: CF) -> list[tuple[FloatArray, float]] | None:
    """The configuration-obstacle plane ``u·t = c`` realising each PC of ``cf`` at orientation
    ``R`` (the planes the enumerator lists for the configuration obstacle, built directly from the
    PC's type); None when some PC has no such plane at ``R``.  One orientation of
    :func:`contact_planes_many`."""
    U, C, ok = contact_planes_many(ctx, np.asarray(R, float)[None], cf)
    if not ok[0]:
        return None
    return [(U[0, i], float(C[0, i])) for i in range(U.shape[1])]


def contact_planes_many(ctx: Scene, Rs: FloatArray, cf: CF
                        ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """:func:`contact_planes` for a batch of orientations ``Rs`` (B,3,3): the planes' normals
    (B,k,3) and offsets (B,k), one per PC of ``cf`` in its iteration order, and whether every PC
    has its plane at each orientation (B,).

    Per PC the candidate normal is the environment face's normal, the object face's reversed
    (turned) normal, or for an edge–edge contact either sign of the edges' cross product (the
    first that works); it must expose the PC's environment feature on its solid and the PC's
    object primitive on the turned object."""
    Rs = np.asarray(Rs, float).reshape(-1, 3, 3)
    RT = Rs.transpose(0, 2, 1)
    X0 = np.matmul(ctx.V, RT)  # (B,nv,3) turned, untranslated vertices
    pcs = list(cf)
    B = len(Rs)
    U = np.zeros((B, len(pcs), 3))
    C = np.zeros((B, len(pcs)))
    ok = np.ones(B, dtype=bool)
    for i, pc in enumerate(pcs):
        U[:, i], C[:, i], done = pc_planes(ctx, RT, X0, pc)
        ok &= done
    return U, C, ok


def pc_planes(ctx: Scene, RT: FloatArray, X0: FloatArray, pc: PC
              ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """The configuration-obstacle plane of one PC at a batch of orientations (given as their
    transposes ``RT`` (B,3,3) and the turned vertices ``X0`` = V Rᵀ (B,nv,3)): normals (B,3),
    offsets (B,) and whether the plane exists (B,); the rows do not interact (one column of
    :func:`contact_planes_many`)."""
    B = len(RT)
    a = ctx.obj.primitive(pc.obj)
    b = ctx.env.feature(pc.other)
    if b.kind == "face":
        return face_pc_planes(ctx, X0, pc.other, {pc: list(range(B))})[pc]
    S = ctx.env.solids[b.solid]
    target = _cones(S).by_label[b.label]
    verts = ctx.vertex_mask(pc.obj)
    U = np.zeros((B, 3))
    C = np.zeros(B)
    ok = np.ones(B, dtype=bool)
    if a.kind == "face":
        cands = [-np.matmul(ctx.FN[next(iter(a.faces))], RT)]
    else:  # edge–edge
        v = cross3(np.asarray(b.direction, float), np.matmul(ctx.E[int(pc.obj[1:]) - 1], RT))
        n = np.array([np.linalg.norm(x) for x in v]).reshape(B)  # as the scalar norm rounds
        ok &= n > TOL.parallel
        v = v / np.maximum(n, np.finfo(float).tiny)[:, None]
        cands = [v, -v]
    done = np.zeros(B, dtype=bool)
    for u in cands:
        vals = np.matmul(X0, u[:, :, None])[..., 0]
        vmin = vals.min(axis=1)
        here = (~done & (exposed_index(S, u) == target)
                & ((vals <= vmin[:, None] + ctx.tol) == verts[None]).all(axis=1))
        U[here] = u[here]
        P, uh = np.asarray(b.point, float), u[here]  # u·p summed as a 3-vector dot sums it
        C[here] = (uh[:, 0] * P[0] + uh[:, 1] * P[1] + uh[:, 2] * P[2]) - vmin[here]
        done |= here
    return U, C, ok & done


def face_pc_planes(ctx: Scene, X0: FloatArray, label: str, groups: dict[PC, list[int]]
                   ) -> dict[PC, tuple[FloatArray, FloatArray, NDArray[np.bool_]]]:
    """:func:`pc_planes` of several PCs on one environment face ``label`` at once: ``groups``
    gives each PC's rows of the batch ``X0`` (turned vertices, (B,nv,3)); the plane's normal is
    the face's, so the support values are computed once per row for all of them."""
    b = ctx.env.feature(label)
    assert b.kind == "face"
    S = ctx.env.solids[b.solid]
    rows = sorted({r for rr in groups.values() for r in rr})
    at = np.full(len(X0), -1)
    at[rows] = np.arange(len(rows))
    u = np.broadcast_to(S.A[next(iter(b.planes))], (len(rows), 3))
    vals = np.matmul(X0[rows], u[:, :, None])[..., 0]
    vmin = vals.min(axis=1)
    exposes = ctx.face_exposes(label)
    tight = vals <= vmin[:, None] + ctx.tol
    P, u0 = np.asarray(b.point, float), S.A[next(iter(b.planes))]
    offset = u0[0] * P[0] + u0[1] * P[1] + u0[2] * P[2]  # u·p as a 3-vector dot sums it
    out = {}
    for pc, rr in groups.items():
        k = at[rr]
        verts = ctx.vertex_mask(pc.obj)
        here = (tight[k] == verts[None]).all(axis=1) & exposes
        U = np.zeros((len(rr), 3))
        U[here] = u0
        C = np.zeros(len(rr))
        C[here] = offset - vmin[k][here]
        out[pc] = (U, C, here)
    return out


def _prim_edges(ctx: Scene, label: str) -> list[int]:
    p = ctx.obj.primitive(label)
    if p.kind == "edge":
        return [int(label[1:]) - 1]
    # a face: two non-parallel edges suffice
    es = [i for i, (a, b) in enumerate(ctx.obj.edge_vertices) if {a, b} <= p.vertices]
    out = [es[0]]
    for e in es[1:]:
        if abs(abs(float(ctx.E[e] @ ctx.E[out[0]])) - 1) > TOL.normal_merge:
            out.append(e)
            break
    return out
