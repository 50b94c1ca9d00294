"""Independent brute-force oracle for primitive contact formations (CFs).

Self-contained (numpy + scipy only); it does not import or mirror the package under test.

Specification implemented (see ``sampled_cfs``):

* O is a rigid convex polyhedron in pose (R, t) (world points ``R x + t``); its primitives are its
  faces, edges and vertices.  Each environment solid S is a convex polyhedron ``{x : N x <= d}``
  (possibly unbounded); its primitives are its 2-D facets, 1-D edges (segments, rays or lines) and
  vertices.
* A pose is valid if the interior of O meets no solid's interior.  For a touched solid the contact
  set K = O n S is convex and the principal contact (PC) is (smallest primitive of O containing K,
  smallest primitive of S containing K).
* Allowed PC types: vertex-face, edge-face, face-face, face-edge, edge-edge crossing (K a single
  point) and face-vertex.  A pose producing any other (degenerate) type is discarded.
* A CF is the (non-empty) set of PCs at a valid pose.

Method
------
1. Orientations (phase A).  Uniformly random rotations; rotations targeted at every allowed PC
   type (object primitive a, env primitive b): R maps a random direction u of the normal cone of
   a onto -w, w a random direction of the normal cone of b (random spin); rotations targeted at
   every pair of PC types with two different solids: R u1 = -w1, R u2 = -w2 with all four cone
   points in the cones' relative interiors, the angle condition u1.u2 = w1.w2 being solved by
   bisection along segments in cone-weight space.  This reaches the measure-zero orientations of
   face-face, edge-face and face-edge contacts on purpose (a face or env facet has a 1-ray cone,
   an edge a 1-arc cone).  With >= 3 solids, rotations satisfying one alignment condition per
   solid (face anti-parallel to facet, edge parallel to facet, face parallel to env edge) are
   added by a batched Gauss-Newton projection.  Rotations within (1e-13, 1e-7) of an alignment
   without being exactly aligned are dropped (numerically ambiguous contacts).
2. Translations, for each orientation: every C-obstacle C_S = S (+) (-R O) is built exactly in
   H-representation (candidate normals: env plane normals, rotated object face normals, cross
   products of env/object edge directions; offsets from support functions; facets identified
   from the dimension of the support sets).  Every combination of facets of C-obstacles of
   distinct solids is intersected (plane, line or point) and points in the relative interior of
   all chosen facets and outside the other (closed) C-obstacles are generated exactly by interval
   clipping along lines (random lines inside planes).
3. Phase B: for every PC type and pair of PC types whose CF has not been found yet, further
   rounds of targeted orientations are evaluated for exactly the targeted C-facets.
4. Every candidate pose is re-evaluated from first principles (a small budget per predicted CF):
   the exact polytope O n S is computed per solid (vertices of O inside S, edges of O cut by
   planes of S, lines of S cut by face planes of O, vertices of S inside O), validity is checked
   by flatness of that polytope, and the PC is read off from the object faces / env planes tight
   on it (tolerance 1e-9 x scene size).  Only first-principles results are returned.

The search is probabilistic: for shapes with many small faces a few CFs whose feasible pose set
is tiny may be missed (see the counts in test_oracle_sampler.py).  A CF claimed by another
implementation can be checked exactly with ``cf_at_pose`` given a witness pose.
"""

from __future__ import annotations

import itertools
from collections import Counter

import numpy as np
from scipy.spatial import ConvexHull

__all__ = ["cf_at_pose", "pc_type", "sampled_cfs"]

_DTOL = 1e-9  # tolerance on unit-vector dot products


# ----------------------------------------------------------------------------------------------
# small helpers
# ----------------------------------------------------------------------------------------------
def _skew(v):
    z = np.zeros(v.shape[:-1])
    return np.stack(
        [
            np.stack([z, -v[..., 2], v[..., 1]], -1),
            np.stack([v[..., 2], z, -v[..., 0]], -1),
            np.stack([-v[..., 1], v[..., 0], z], -1),
        ],
        -2,
    )


def _rodrigues(w):
    """Rotation vectors (..., 3) -> rotation matrices (..., 3, 3)."""
    th = np.linalg.norm(w, axis=-1)[..., None, None]
    small = th < 1e-12
    ths = np.where(small, 1.0, th)
    a = np.where(small, 1.0, np.sin(ths) / ths)
    b = np.where(small, 0.5, (1.0 - np.cos(ths)) / ths**2)
    k = _skew(w)
    return np.eye(3) + a * k + b * (k @ k)


def _random_rotations(rng, n):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _align(a, b):
    """Batched rotations mapping unit vectors a -> b (both (B, 3))."""
    v = np.cross(a, b)
    s = np.linalg.norm(v, axis=1)
    c = np.sum(a * b, axis=1)
    ang = np.arctan2(s, c)
    axis = np.where(s[:, None] > 1e-12, v / np.maximum(s, 1e-300)[:, None], 0.0)
    # anti-parallel: any axis perpendicular to a
    anti = (s <= 1e-12) & (c < 0)
    if np.any(anti):
        aa = a[anti]
        t = np.where(np.abs(aa[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
        p = np.cross(aa, t)
        axis[anti] = p / np.linalg.norm(p, axis=1, keepdims=True)
        ang[anti] = np.pi
    return _rodrigues(axis * ang[:, None])


def _dedupe_dirs(dirs, signed=False):
    out = []
    for d in dirs:
        d = np.asarray(d, float)
        d = d / np.linalg.norm(d)
        if any(
            np.linalg.norm(d - e) < 1e-7 or (not signed and np.linalg.norm(d + e) < 1e-7)
            for e in out
        ):
            continue
        out.append(d)
    return np.array(out).reshape(-1, 3)


def _rank(vectors, thr):
    if len(vectors) == 0:
        return 0
    sv = np.linalg.svd(np.asarray(vectors, float), compute_uv=False)
    return int(np.sum(sv > thr))


# ----------------------------------------------------------------------------------------------
# geometry of the object and of the solids
# ----------------------------------------------------------------------------------------------
class _Object:
    def __init__(self, vertices):
        V = np.asarray(vertices, dtype=float)
        if V.ndim != 2 or V.shape[1] != 3:
            raise ValueError("vertices must be (n, 3)")
        self.V = V
        self.center = V.mean(axis=0)
        self.radius = float(np.max(np.linalg.norm(V - self.center, axis=1)))
        hull = ConvexHull(V)
        if len(set(hull.vertices.tolist())) != len(V):
            raise ValueError("every given point must be a vertex of the convex hull")
        tol = 1e-9 * max(self.radius, 1e-12)
        normals, offsets, fsets = [], [], []
        for eq in hull.equations:
            n = eq[:3] / np.linalg.norm(eq[:3])
            off = -eq[3] / np.linalg.norm(eq[:3])
            if any(np.linalg.norm(n - m) < 1e-7 and abs(off - o) < 1e3 * tol
                   for m, o in zip(normals, offsets)):
                continue
            normals.append(n)
            offsets.append(off)
        for n, off in zip(normals, offsets):
            fsets.append(frozenset(np.flatnonzero(np.abs(V @ n - off) <= 1e3 * tol).tolist()))
        self.fn = np.array(normals)
        self.foff = np.array(offsets)
        self.faces = fsets
        edges = []
        for a, b in itertools.combinations(range(len(fsets)), 2):
            inter = fsets[a] & fsets[b]
            if len(inter) >= 3:
                raise ValueError("degenerate polyhedron (collinear vertices?)")
            if len(inter) == 2:
                edges.append(tuple(sorted(inter)))
        self.edges = np.array(sorted(set(edges)), dtype=int).reshape(-1, 2)
        self.edirs = _dedupe_dirs([V[j] - V[i] for i, j in self.edges])
        self.vface = [[f for f, s in enumerate(fsets) if i in s] for i in range(len(V))]
        # primitives: (dim, vertex set, normal-cone generators)
        prims = [(2, fsets[f], self.fn[[f]]) for f in range(len(fsets))]
        for i, j in self.edges:
            fs = [f for f in range(len(fsets)) if i in fsets[f] and j in fsets[f]]
            prims.append((1, frozenset((int(i), int(j))), self.fn[fs]))
        for i in range(len(V)):
            prims.append((0, frozenset((i,)), self.fn[self.vface[i]]))
        self.prims = prims


class _Solid:
    def __init__(self, planes, scale):
        N = np.array([np.asarray(n, float) for n, _ in planes]).reshape(-1, 3)
        d = np.array([float(o) for _, o in planes])
        nn = np.linalg.norm(N, axis=1)
        N = N / nn[:, None]
        d = d / nn
        self.N, self.d = N, d
        m = len(d)
        tol = 1e-9 * scale
        self.tol = tol
        _, sv, vt = np.linalg.svd(N)
        r = int(np.sum(sv > 1e-9))
        B = vt[:r]
        L = vt[r:]
        NB = N @ B.T
        pts = []
        for sub in itertools.combinations(range(m), r):
            A = NB[list(sub)]
            if _rank(A, 1e-9) < r:
                continue
            x = B.T @ np.linalg.solve(A, d[list(sub)])
            if np.all(N @ x - d <= tol) and not any(np.linalg.norm(x - p) < tol for p in pts):
                pts.append(x)
        if not pts:
            raise ValueError("empty solid")
        rays = []
        for sub in itertools.combinations(range(m), r - 1):
            if r - 1 == 0:
                cands = [np.ones(1)]
            else:
                A = NB[list(sub)]
                if _rank(A, 1e-9) < r - 1:
                    continue
                cands = [np.linalg.svd(A)[2][-1]]
            for rho in cands:
                for sg in (1.0, -1.0):
                    ray = sg * rho
                    if np.all(NB @ ray <= _DTOL):
                        rays.append(B.T @ ray)
        for l_ in L:
            rays += [l_, -l_]
        self.U = np.array(pts)
        self.rays = _dedupe_dirs(rays, signed=True) if rays else np.zeros((0, 3))
        # tightness of generators on planes
        self.TU = np.abs(self.U @ N.T - d).T <= tol  # (m, nU)
        self.TR = np.abs(self.rays @ N.T).T <= _DTOL  # (m, nR)
        self.scale = scale

        def face_dim(T):
            T = list(T)
            vu = np.all(self.TU[T], axis=0)
            vr = np.all(self.TR[T], axis=0)
            if not vu.any():
                return -1, None
            P = self.U[vu]
            vecs = list((P - P[0]) / scale) + list(self.rays[vr])
            if not vecs:
                return 0, None
            _, s_, vt_ = np.linalg.svd(np.array(vecs))
            k = int(np.sum(s_ > 1e-7))
            return k, vt_[0]

        def face_tight(T):
            T = list(T)
            vu = np.all(self.TU[T], axis=0)
            vr = np.all(self.TR[T], axis=0)
            return frozenset(np.flatnonzero(np.all(self.TU[:, vu], axis=1)
                                            & np.all(self.TR[:, vr], axis=1)).tolist())

        self.facets = [k for k in range(m) if face_dim([k])[0] == 2]
        # primitives: (dim, tight plane set, normal-cone generators)
        prims = {}
        for k in self.facets:
            prims.setdefault(face_tight([k]), 2)
        for k, l_ in itertools.combinations(range(m), 2):
            if face_dim([k, l_])[0] == 1:
                prims.setdefault(face_tight([k, l_]), 1)
        for j in range(len(self.U)):
            T = frozenset(np.flatnonzero(self.TU[:, j]).tolist())
            if _rank(N[sorted(T)], 1e-9) == 3:
                prims.setdefault(T, 0)
        self.prims = [(dim, T, N[sorted(T)]) for T, dim in prims.items()]
        self.facet_normals = _dedupe_dirs(N[self.facets], signed=True) if self.facets else \
            np.zeros((0, 3))
        edirs = []
        for k, l_ in itertools.combinations(range(m), 2):
            dim, direc = face_dim([k, l_])
            if dim == 1:
                edirs.append(direc)
        self.edirs = _dedupe_dirs(edirs) if edirs else np.zeros((0, 3))
        # data for first-principles intersection: lines of plane pairs, points of plane triples
        lines = []
        for k, l_ in itertools.combinations(range(m), 2):
            c = np.cross(N[k], N[l_])
            if np.linalg.norm(c) < 1e-9:
                continue
            A = N[[k, l_]]
            q = np.linalg.lstsq(A, d[[k, l_]], rcond=None)[0]
            lines.append((q, c / np.linalg.norm(c)))
        self.line_q = np.array([q for q, _ in lines]).reshape(-1, 3)
        self.line_u = np.array([u for _, u in lines]).reshape(-1, 3)
        tri = []
        for sub in itertools.combinations(range(m), 3):
            A = N[list(sub)]
            if _rank(A, 1e-9) < 3:
                continue
            tri.append(np.linalg.solve(A, d[list(sub)]))
        self.tri_pts = np.array(tri).reshape(-1, 3)


# ----------------------------------------------------------------------------------------------
# first-principles contact formation of one pose
# ----------------------------------------------------------------------------------------------
def pc_type(da, db, dk):
    """Name of a PC type from dims of object primitive, env primitive and contact set (or None)."""
    table = {(0, 2): "VF", (1, 2): "EF", (2, 2): "FF", (2, 1): "FE", (2, 0): "FV"}
    if (da, db) in table:
        return table[(da, db)]
    if (da, db) == (1, 1) and dk == 0:
        return "EE"
    return None


def _contact_points(obj, RV, fnw, foffw, sol, tol):
    """Vertices (with repetitions) of the polytope O n S, all within tol of both sets."""
    N, d = sol.N, sol.d
    out = []
    gv = RV @ N.T - d  # (n, m)
    insideS = np.all(gv <= tol, axis=1)
    if insideS.any():
        out.append(RV[insideS])
    # edges of O cut by planes of S
    if len(obj.edges):
        i, j = obj.edges[:, 0], obj.edges[:, 1]
        ga, gb = gv[i], gv[j]  # (E, m)
        cross = ((ga < -tol) & (gb > tol)) | ((ga > tol) & (gb < -tol))
        if cross.any():
            ei, ki = np.nonzero(cross)
            lam = ga[ei, ki] / (ga[ei, ki] - gb[ei, ki])
            P = RV[i[ei]] + lam[:, None] * (RV[j[ei]] - RV[i[ei]])
            ok = np.all(P @ N.T - d <= tol, axis=1)
            out.append(P[ok])
    # lines of S cut by face planes of O
    if len(sol.line_q):
        den = sol.line_u @ fnw.T  # (nl, F)
        num = foffw[None, :] - sol.line_q @ fnw.T
        li, fi = np.nonzero(np.abs(den) > 1e-12)
        if len(li):
            s = num[li, fi] / den[li, fi]
            P = sol.line_q[li] + s[:, None] * sol.line_u[li]
            ok = np.all(P @ N.T - d <= tol, axis=1) & np.all(P @ fnw.T - foffw <= tol, axis=1)
            out.append(P[ok])
    # vertices of S inside O
    if len(sol.tri_pts):
        P = sol.tri_pts
        ok = np.all(P @ N.T - d <= tol, axis=1) & np.all(P @ fnw.T - foffw <= tol, axis=1)
        out.append(P[ok])
    if not out:
        return np.zeros((0, 3))
    return np.concatenate(out, axis=0)


def _cf_from_first_principles(obj, sols, R, t, scale):
    """Return ('ok', CF) / ('invalid', None) / ('degenerate', None)."""
    tol = 1e-9 * scale
    tight_tol = 1e-8 * scale
    flat_tol = 1e-7 * scale
    RV = obj.V @ R.T + t
    fnw = obj.fn @ R.T
    foffw = obj.foff + fnw @ t
    pcs = []
    degenerate = False
    for s, sol in enumerate(sols):
        P = _contact_points(obj, RV, fnw, foffw, sol, tol)
        if len(P) == 0:
            continue
        c = P.mean(axis=0)
        X = P - c
        if len(P) >= 4:
            vt = np.linalg.svd(X, full_matrices=False)[2]
            if np.max(np.abs(X @ vt[-1])) > flat_tol:
                return "invalid", None
        # object primitive: intersection of the vertex sets of the faces tight on K
        gf = np.abs(P @ fnw.T - foffw)  # (p, F)
        tight_faces = np.flatnonzero(np.all(gf <= tight_tol, axis=0))
        if len(tight_faces) == 0:
            return "invalid", None  # K reaches the interior of O
        verts = frozenset.intersection(*[obj.faces[f] for f in tight_faces])
        if not verts:
            return "invalid", None
        da = 2 if len(verts) >= 3 else len(verts) - 1
        gs = np.abs(P @ sol.N.T - sol.d)
        T = np.flatnonzero(np.all(gs <= tight_tol, axis=0))
        if len(T) == 0:
            return "invalid", None  # K reaches the interior of S
        db = 3 - _rank(sol.N[T], 1e-9)
        dk = _rank(X, tight_tol) if len(P) > 1 else 0
        if pc_type(da, db, dk) is None:
            degenerate = True
            continue
        pcs.append((verts, (s, frozenset(int(k) for k in T))))
    if degenerate:
        return "degenerate", None
    return "ok", frozenset(pcs)


def cf_at_pose(vertices, solids, R, t):
    """First-principles CF of one pose; returns None for invalid or degenerate poses."""
    obj = _Object(vertices)
    scale = _scene_scale(obj, None, solids)
    sols = [_Solid(p, scale) for p in solids]
    status, cf = _cf_from_first_principles(obj, sols, np.asarray(R, float),
                                           np.asarray(t, float), scale)
    return cf if status == "ok" else None


def _scene_scale(obj, sols, solids):
    pts = []
    for planes in solids:
        for n, o in planes:
            n = np.asarray(n, float)
            pts.append(n * float(o) / np.dot(n, n))
    pts = np.array(pts).reshape(-1, 3)
    spread = float(np.max(np.linalg.norm(pts - pts.mean(0), axis=1))) if len(pts) else 0.0
    return max(2.0 * obj.radius, spread, 1e-6)


# ----------------------------------------------------------------------------------------------
# orientations
# ----------------------------------------------------------------------------------------------
def _conditions(obj, sol):
    """Alignment conditions available for one solid: ('FF', a, b): R a = -b ; ('dot', a, b):
    (R a) . b = 0."""
    conds = []
    for f in range(len(obj.fn)):
        for m in sol.facet_normals:
            conds.append(("FF", obj.fn[f], m))
    dots = []
    for e in obj.edirs:
        for m in sol.facet_normals:
            dots.append((e, m))
    for f in range(len(obj.fn)):
        for de in sol.edirs:
            dots.append((obj.fn[f], de))
    seen = []
    for a, b in dots:
        if any((np.linalg.norm(a - a2) < 1e-9 or np.linalg.norm(a + a2) < 1e-9)
               and (np.linalg.norm(b - b2) < 1e-9 or np.linalg.norm(b + b2) < 1e-9)
               for a2, b2 in seen):
            continue
        seen.append((a, b))
        conds.append(("dot", a, b))
    return conds


def _solve_group(combos, n_starts, rng, iters=60):
    """combos: list of condition tuples with the same signature (FF conditions first).
    Returns list (per combo) of arrays of rotations satisfying all conditions."""
    nff = sum(1 for c in combos[0] if c[0] == "FF")
    ndot = len(combos[0]) - nff
    nc = len(combos)
    S = n_starts
    Aff = np.array([[c[1] for c in cb[:nff]] for cb in combos]).reshape(nc, nff, 3)
    Mff = np.array([[c[2] for c in cb[:nff]] for cb in combos]).reshape(nc, nff, 3)
    Ad = np.array([[c[1] for c in cb[nff:]] for cb in combos]).reshape(nc, ndot, 3)
    Bd = np.array([[c[2] for c in cb[nff:]] for cb in combos]).reshape(nc, ndot, 3)
    Aff, Mff, Ad, Bd = (np.repeat(x, S, axis=0) for x in (Aff, Mff, Ad, Bd))
    nb = nc * S
    if nff:
        R0 = _align(Aff[:, 0], -Mff[:, 0])
        spin = rng.uniform(0, 2 * np.pi, nb)
        R = _rodrigues(-Mff[:, 0] * spin[:, None]) @ R0
    else:
        R = _random_rotations(rng, nb)

    def residual(R):
        res, jac = [], []
        if nff:
            RA = np.einsum("bij,bkj->bki", R, Aff)
            res.append((RA + Mff).reshape(nb, -1))
            jac.append((-_skew(RA)).reshape(nb, 3 * nff, 3))
        if ndot:
            RA = np.einsum("bij,bkj->bki", R, Ad)
            res.append(np.sum(RA * Bd, axis=-1))
            jac.append(np.cross(RA, Bd))
        return np.concatenate(res, axis=1), np.concatenate(jac, axis=1)

    for _ in range(iters):
        g, J = residual(R)
        if np.max(np.abs(g)) < 1e-15:
            break
        delta = -np.einsum("bij,bj->bi", np.linalg.pinv(J, rcond=1e-9), g)
        nrm = np.linalg.norm(delta, axis=1, keepdims=True)
        delta = np.where(nrm > 0.5, delta * 0.5 / np.maximum(nrm, 1e-300), delta)
        R = _rodrigues(delta) @ R
    u, _, vt = np.linalg.svd(R)
    R = u @ vt
    g, _ = residual(R)
    ok = np.max(np.abs(g), axis=1) < 1e-13
    out = []
    for i in range(nc):
        sel = R[i * S:(i + 1) * S][ok[i * S:(i + 1) * S]]
        keep = []
        for r in sel:
            if not any(np.linalg.norm(r - k) < 1e-6 for k in keep):
                keep.append(r)
        out.append(np.array(keep).reshape(-1, 3, 3))
    return out


def _snapped_orientations(obj, sols, rng, n_snap, min_size=3):
    """Rotations satisfying one alignment condition for each solid of every subset of at least
    min_size solids (single conditions and pairs are covered by the normal-cone sampling)."""
    per_solid = [_conditions(obj, s) for s in sols]
    combos = []
    # at most one condition per solid
    for k in range(min_size, len(sols) + 1):
        for subset in itertools.combinations(range(len(sols)), k):
            for choice in itertools.product(*[per_solid[s] for s in subset]):
                combos.append(tuple(sorted(choice, key=lambda c: c[0] != "FF")))
    groups = {}
    for cb in combos:
        nff = sum(1 for c in cb if c[0] == "FF")
        groups.setdefault((nff, len(cb) - nff), []).append(cb)
    rots = []
    for sig in sorted(groups):
        cbs = groups[sig]
        chunk = max(1, 20000 // n_snap)
        for i in range(0, len(cbs), chunk):
            for arr in _solve_group(cbs[i:i + chunk], n_snap, rng):
                rots.extend(arr)
    return np.array(rots).reshape(-1, 3, 3)


# ----------------------------------------------------------------------------------------------
# targeted orientations: normal-cone sampling for single PCs and pairs of PCs
# ----------------------------------------------------------------------------------------------
_ALLOWED = {(0, 2), (1, 2), (2, 2), (2, 1), (1, 1), (2, 0)}


def _templates(obj, sol):
    """(object cone generators, env cone generators, object vertex set, env plane set) of every
    allowed PC type with this solid."""
    out = []
    for da, va, gu in obj.prims:
        for db, tb, gw in sol.prims:
            if (da, db) in _ALLOWED:
                out.append((gu, gw, va, tb))
    return out


def _pad(gens_list, K):
    G = np.zeros((len(gens_list), K, 3))
    k = np.zeros(len(gens_list), dtype=int)
    for i, g in enumerate(gens_list):
        G[i, :len(g)] = g
        k[i] = len(g)
    return G, k


def _cone_points(rng, G, k):
    """Random points in the relative interior of the cones spanned by G[i, :k[i]]."""
    K = G.shape[1]
    e = rng.exponential(size=(len(k), K)) * (np.arange(K)[None, :] < k[:, None])
    x = np.einsum("nk,nki->ni", e, G)
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def _frames_rotation(u1, u2, w1, w2):
    """Rotations with R u1 = -w1, R u2 = -w2 (angles assumed equal)."""
    def frame(a, b):
        e1 = a
        e2 = b - np.sum(a * b, axis=1, keepdims=True) * a
        e2 = e2 / np.linalg.norm(e2, axis=1, keepdims=True)
        return np.stack([e1, e2, np.cross(e1, e2)], axis=2)  # columns
    Fu = frame(u1, u2)
    Fw = frame(-w1, -w2)
    u, _, vt = np.linalg.svd(Fw @ np.transpose(Fu, (0, 2, 1)))
    return u @ vt  # exactly orthonormal


def _single_targeted(rng, templates, n):
    if not templates or n <= 0:
        return np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros(0, int)
    K = max(max(len(t[0]), len(t[1])) for t in templates)
    GU, ku = _pad([t[0] for t in templates], K)
    GW, kw = _pad([t[1] for t in templates], K)
    GU, ku, GW, kw = (np.repeat(x, n, axis=0) for x in (GU, ku, GW, kw))
    u = _cone_points(rng, GU, ku)
    w = _cone_points(rng, GW, kw)
    spin = rng.uniform(0, 2 * np.pi, len(u))
    R = _rodrigues(-w * spin[:, None]) @ _align(u, -w)
    ok = np.abs(np.einsum("nij,nj->ni", R, u) + w).max(1) < 1e-13
    return R[ok], w[ok], np.repeat(np.arange(len(templates)), n)[ok]


def _pair_targeted(rng, pairs, n, pool=None):
    """pairs: list of (template1, template2) for two different solids.  For each pair, up to n
    rotations R with R u1 = -w1 and R u2 = -w2 where u_i / w_i lie in the relative interiors of the
    object / env normal cones of the two PC types.  A pool of random cone points is drawn; the
    angle condition  u1.u2 = w1.w2  is then solved by bisection along segments (in cone-weight
    space) joining a pool sample where u1.u2 < w1.w2 to one where u1.u2 > w1.w2.
    Returns R, w1, w2 (env cone points = normals of the wanted C-facets), pair index."""
    empty = (np.zeros((0, 3, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0, int))
    if not pairs or n <= 0:
        return empty
    P = len(pairs)
    cones = [[p[0][0] for p in pairs], [p[0][1] for p in pairs],
             [p[1][0] for p in pairs], [p[1][1] for p in pairs]]
    Kg = max(len(g) for c in cones for g in c)
    Gs, ks = zip(*[_pad(c, Kg) for c in cones])
    # pool: random cone points (uniform-ish, and concentrated near faces / generators of the
    # cones, where the extremes of the angle condition lie) plus random generator combinations
    Kr = pool or max(2 * n, 48)
    Kc = 64
    K = Kr + Kc
    vecs = []
    for j in range(4):
        mask = np.arange(Kg)[None, None, :] < ks[j][:, None, None]
        conc = np.array([1.0, 0.3, 0.05])[rng.integers(0, 3, (P, Kr, 1))]
        al = rng.gamma(np.broadcast_to(conc, (P, Kr, Kg))) + 1e-300
        al = al / np.where(mask, al, 0.0).max(axis=2, keepdims=True)
        al = np.where(mask, np.maximum(al, 1e-5), 0.0)  # keep clear of the cone boundary
        gi = np.floor(rng.random((P, Kc)) * ks[j][:, None]).astype(int)
        onehot = (np.arange(Kg)[None, None, :] == gi[..., None]).astype(float)
        al = np.concatenate([al / al.sum(axis=2, keepdims=True), onehot], axis=1)
        vecs.append(np.einsum("pkg,pgi->pki", al, Gs[j]))  # unnormalised
    def fval(x):
        nx = [v / np.linalg.norm(v, axis=-1, keepdims=True) for v in x]
        return np.sum(nx[0] * nx[2], -1) - np.sum(nx[1] * nx[3], -1)
    F = fval(vecs)  # (P, K)
    zero = np.abs(F) <= 1e-13
    zero[:, Kr:] = False  # generator combinations lie on cone boundaries: only segment ends
    neg, pos = F < -1e-13, F > 1e-13
    # attempts: n per pair; zero samples are used directly, otherwise neg/pos segments
    # one end of each segment is an interior pool point, the other any pool point of the
    # opposite sign (so the root is in the relative interior of all cones)
    inter = np.zeros(K, bool)
    inter[:Kr] = True

    def pick(mask):
        """n random indices (per pair) among the True entries of mask (P, K)."""
        cnt = mask.sum(axis=1)
        order = np.argsort(~mask, axis=1, kind="stable")
        r = np.floor(rng.random((P, n)) * np.maximum(cnt, 1)[:, None]).astype(int)
        return np.take_along_axis(order, r, axis=1), (cnt > 0)[:, None] & np.ones((P, n), bool)
    flip = rng.random((P, n)) < 0.5
    n_in, ok_n_in = pick(neg & inter)
    n_all, ok_n_all = pick(neg)
    p_in, ok_p_in = pick(pos & inter)
    p_all, ok_p_all = pick(pos)
    ineg = np.where(flip, n_in, n_all)
    ipos = np.where(flip, p_all, p_in)
    seg_ok = np.where(flip, ok_n_in & ok_p_all, ok_n_all & ok_p_in)
    izer, _ = pick(zero)
    use_zero = zero.any(1)[:, None] & (~seg_ok | (rng.random((P, n)) < 0.5))
    pi = np.arange(P)[:, None]
    A = [vecs[j][pi, ineg] for j in range(4)]  # (P, n, 3)
    D = [vecs[j][pi, ipos] - A[j] for j in range(4)]

    def quad(i, j):
        return (np.sum(A[i] * A[j], -1), np.sum(A[i] * D[j] + D[i] * A[j], -1),
                np.sum(D[i] * D[j], -1))
    Q = {ij: quad(*ij) for ij in [(0, 2), (1, 3), (0, 0), (1, 1), (2, 2), (3, 3)]}

    def fl(lam):
        def q(ij):
            c0, c1, c2 = Q[ij]
            return c0 + lam * (c1 + lam * c2)
        return q((0, 2)) / np.sqrt(q((0, 0)) * q((2, 2))) - \
            q((1, 3)) / np.sqrt(q((1, 1)) * q((3, 3)))
    lo = np.zeros((P, n))
    hi = np.ones((P, n))
    for _ in range(55):
        mid = 0.5 * (lo + hi)
        left = fl(mid) < 0
        lo = np.where(left, mid, lo)
        hi = np.where(left, hi, mid)
    lam = 0.5 * (lo + hi)
    seg_ok &= (lam > 1e-6) & (lam < 1 - 1e-6)
    X = [A[j] + lam[..., None] * D[j] for j in range(4)]
    Z = [vecs[j][pi, izer] for j in range(4)]
    X = [np.where(use_zero[..., None], Z[j], X[j]) for j in range(4)]
    ok = (seg_ok | use_zero).reshape(-1)
    u1, w1, u2, w2 = [(x / np.linalg.norm(x, axis=-1, keepdims=True)).reshape(-1, 3) for x in X]
    ns = len(u1)
    cu = np.linalg.norm(np.cross(u1, u2), axis=1)
    cw = np.linalg.norm(np.cross(w1, w2), axis=1)
    regular = (cu > 1e-6) & (cw > 1e-6)
    R = np.tile(np.eye(3), (ns, 1, 1))
    if regular.any():
        R[regular] = _frames_rotation(u1[regular], u2[regular], w1[regular], w2[regular])
    # both pairs parallel (same object direction against parallel env normals)
    par = ~regular & (cu <= 1e-9) & (cw <= 1e-9) & \
        (np.abs(np.sum(u1 * u2, 1) - np.sum(w1 * w2, 1)) < 1e-9)
    if par.any():
        spin = rng.uniform(0, 2 * np.pi, par.sum())
        R[par] = _rodrigues(-w1[par] * spin[:, None]) @ _align(u1[par], -w1[par])
    ok &= regular | par
    res = np.maximum(np.abs(np.einsum("nij,nj->ni", R, u1) + w1).max(1),
                     np.abs(np.einsum("nij,nj->ni", R, u2) + w2).max(1))
    ok &= res < 1e-10
    return R[ok], w1[ok], w2[ok], np.repeat(np.arange(P), n)[ok]


# ----------------------------------------------------------------------------------------------
# vectorized exact C-obstacles for a batch of orientations
# ----------------------------------------------------------------------------------------------
def _cobst_normals(sol, fnw, Re):
    """Candidate facet normals of C_S = S (+) (-R O) for a batch (fnw, Re: rotated object face
    normals and edge directions), and which of them have a finite support value."""
    B = len(fnw)
    parts = [np.broadcast_to(sol.N, (B, len(sol.d), 3)), -fnw]
    if len(sol.edirs) and Re.shape[1]:
        C = np.cross(sol.edirs[None, :, None, :], Re[:, None, :, :]).reshape(B, -1, 3)
        parts += [C, -C]
    W = np.concatenate(parts, axis=1)
    nr = np.linalg.norm(W, axis=2)
    ok = nr > 1e-9
    W = W / np.where(ok, nr, 1.0)[..., None]
    if len(sol.rays):
        ok &= np.all(W @ sol.rays.T <= _DTOL, axis=2)
    # compact: valid columns first, drop columns that are invalid for the whole batch
    mv = max(1, int(ok.sum(axis=1).max())) if B else 1
    order = np.argsort(~ok, axis=1, kind="stable")[:, :mv]
    return np.take_along_axis(W, order[..., None], axis=1), np.take_along_axis(ok, order, axis=1)


def _cobst_planes(obj, sols, Rs):
    """H-representations of all C-obstacles (concatenated): W (B, M, 3), h (B, M), ok, sid."""
    RV = np.einsum("bij,nj->bni", Rs, obj.V)
    fnw = np.einsum("bij,fj->bfi", Rs, obj.fn)
    Re = np.einsum("bij,ej->bei", Rs, obj.edirs)
    Ws, hs, oks, sids = [], [], [], []
    for s, sol in enumerate(sols):
        W, ok = _cobst_normals(sol, fnw, Re)
        h = (W @ sol.U.T).max(axis=2) - (W @ np.swapaxes(RV, 1, 2)).min(axis=2)
        Ws.append(W)
        hs.append(np.where(ok, h, 0.0))
        oks.append(ok)
        sids.append(np.full(W.shape[1], s))
    return np.concatenate(Ws, 1), np.concatenate(hs, 1), np.concatenate(oks, 1), \
        np.concatenate(sids), RV


def _targeted_candidates(obj, sols, Rs, targets, scale, rng, geo_base):
    """Translations realising given C-facets: targets is a list of (solid index array, normal
    array (N, 3)) -- one entry per contacted solid, the normal being the env normal-cone point
    used to build the orientation (it is the normal of the wanted C-facet).
    Returns (sample index, translation)."""
    eps, lam_max, minlen, n_lines, center, halfsize = geo_base
    N = len(Rs)
    nS = len(sols)
    W, h, ok, sid, RV = _cobst_planes(obj, sols, Rs)
    tcenter = center[None, :] - Rs @ obj.center
    A, bvec, chosen = [], [], np.zeros((N, nS), bool)
    excl = np.zeros(W.shape[:2], bool)
    for s_arr, w in targets:
        hSv = np.zeros(N)
        for s in np.unique(s_arr):
            m_ = s_arr == s
            hSv[m_] = np.max(w[m_] @ sols[s].U.T, axis=1)
        hv = hSv - np.min(np.einsum("nvi,ni->nv", RV, w), axis=1)
        A.append(w)
        bvec.append(hv)
        chosen[np.arange(N), s_arr] = True
        excl |= (np.max(np.abs(W - w[:, None, :]), axis=2) < 1e-9) & \
            (np.abs(h - hv[:, None]) < 1e-9 * scale) & (sid[None, :] == s_arr[:, None])
    A = np.stack(A, 1)
    bvec = np.stack(bvec, 1)
    strict = ok & chosen[:, sid] & ~excl
    others = [ok & (sid == s)[None, :] & ~chosen[:, s:s + 1] for s in range(nS)]
    cs = {"W": W, "h": h}
    bidx = np.arange(N)
    k = A.shape[1]
    if k == 1:
        w = A[:, 0]
        t_ = np.where(np.abs(w[:, :1]) < 0.9, np.array([[1.0, 0, 0]]), np.array([[0, 1.0, 0]]))
        e1 = np.cross(w, t_)
        e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
        e2 = np.cross(w, e1)
        rep = np.repeat(bidx, n_lines)
        q = tcenter[rep] + rng.uniform(-halfsize, halfsize, (len(rep), 3))
        p = q - w[rep] * (np.sum(w[rep] * q, 1) - bvec[rep, 0])[:, None]
        th = rng.uniform(0, np.pi, len(rep))[:, None]
        u = np.cos(th) * e1[rep] + np.sin(th) * e2[rep]
        _, pts, li = _eval_lines(cs, rep, p, u, strict[rep], [o_[rep] for o_ in others],
                                 eps, lam_max, minlen)
        return rep[li], pts
    if k == 2:
        u = np.cross(A[:, 0], A[:, 1])
        nu = np.linalg.norm(u, axis=1)
        good = nu > 1e-9
        u = u / np.where(good, nu, 1.0)[:, None]
        M3 = np.concatenate([A, u[:, None, :]], axis=1)
        rhs = np.concatenate([bvec, np.sum(u * tcenter, 1)[:, None]], axis=1)
        M3[~good] = np.eye(3)
        p0 = np.linalg.solve(M3, rhs[..., None])[..., 0]
        sel = np.flatnonzero(good)
        _, pts, li = _eval_lines(cs, sel, p0[sel], u[sel], strict[sel],
                                 [o_[sel] for o_ in others], eps, lam_max, minlen)
        return sel[li], pts
    raise ValueError("targeted evaluation supports one or two contacts")


def _cspace_batch(obj, sols, Rs, scale):
    B = len(Rs)
    tol = 1e-9 * scale
    RV = np.einsum("bij,nj->bni", Rs, obj.V)
    fnw = np.einsum("bij,fj->bfi", Rs, obj.fn)
    Re = np.einsum("bij,ej->bei", Rs, obj.edirs)
    n = len(obj.V)
    pow_o = np.left_shift(np.int64(1), np.arange(n, dtype=np.int64))
    blocks = []
    for _s, sol in enumerate(sols):
        m = len(sol.d)
        W, ok = _cobst_normals(sol, fnw, Re)
        PU = W @ sol.U.T
        hS = PU.max(axis=2)
        P = W @ np.swapaxes(RV, 1, 2)
        mn = P.min(axis=2)
        h = hS - mn
        osup = P <= mn[..., None] + tol
        esup = PU >= hS[..., None] - tol
        rsup = (np.abs(W @ sol.rays.T) <= _DTOL) if len(sol.rays) else \
            np.zeros(W.shape[:2] + (0,), bool)
        fo = np.argmax(osup, axis=2)
        fe = np.argmax(esup, axis=2)
        base_o = RV[np.arange(B)[:, None], fo]
        Do = (RV[:, None] - base_o[:, :, None]) * (osup[..., None] / scale)
        De = (sol.U[None, None] - sol.U[fe][:, :, None]) * (esup[..., None] / scale)
        Gm = np.swapaxes(Do, 2, 3) @ Do + np.swapaxes(De, 2, 3) @ De
        if len(sol.rays):
            Dr = rsup[..., None] * sol.rays[None, None]
            Gm += np.swapaxes(Dr, 2, 3) @ Dr
        ev = np.linalg.eigvalsh(Gm)
        dim = np.sum(ev > 1e-14, axis=2)
        facet = ok & (dim == 2)
        # drop duplicate facet planes (keep the first column of each plane)
        Kf = max(1, int(facet.sum(axis=1).max()) if B else 1)
        fidx = np.argsort(~facet, axis=1, kind="stable")[:, :Kf]
        fval = np.take_along_axis(facet, fidx, axis=1)
        Wf = np.take_along_axis(W, fidx[..., None], axis=1)
        hf = np.take_along_axis(h, fidx, axis=1)
        samef = (np.max(np.abs(Wf[:, :, None] - Wf[:, None, :]), axis=3) < 1e-9) & \
            (np.abs(hf[:, :, None] - hf[:, None, :]) < tol) & fval[:, :, None] & fval[:, None, :]
        dupf = np.any(samef & np.tril(np.ones((Kf, Kf), bool), -1)[None], axis=2) & fval
        if dupf.any():
            bi, ki = np.nonzero(dupf)
            facet[bi, fidx[bi, ki]] = False
        tight = np.all(sol.TU[None, None] | ~esup[:, :, None, :], axis=3) & \
            np.all(sol.TR[None, None] | ~rsup[:, :, None, :], axis=3)
        pow_e = np.left_shift(np.int64(1), np.arange(m, dtype=np.int64))
        ocode = np.sum(osup * pow_o, axis=2)
        ecode = np.sum(tight * pow_e, axis=2)
        blocks.append((W, np.where(ok, h, 0.0), ok, facet, ocode, ecode))
    Wt = np.concatenate([b_[0] for b_ in blocks], axis=1)
    ht = np.concatenate([b_[1] for b_ in blocks], axis=1)
    okt = np.concatenate([b_[2] for b_ in blocks], axis=1)
    fac = np.concatenate([b_[3] for b_ in blocks], axis=1)
    ocode = np.concatenate([b_[4] for b_ in blocks], axis=1)
    ecode = np.concatenate([b_[5] for b_ in blocks], axis=1)
    sizes = [b_[0].shape[1] for b_ in blocks]
    sid = np.repeat(np.arange(len(sols)), sizes)
    return {"W": Wt, "h": ht, "ok": okt, "facet": fac, "sid": sid, "ocode": ocode,
            "ecode": ecode, "tol": 1e-9 * scale}


def _eval_lines(cs, b, p0, u, strict, others, eps, lam_max, minlen):
    """Free points on lines p0 + lam u: strict interior of the chosen C-facets' other constraints,
    outside the closed other C-obstacles.  Returns (feasible, points, line index)."""
    W = cs["W"][b]
    h = cs["h"][b]
    a = (W @ u[:, :, None])[..., 0]
    c = h - (W @ p0[:, :, None])[..., 0]
    tiny = 1e-12
    pos, neg = a > tiny, a < -tiny
    zer = ~(pos | neg)
    asafe = np.where(zer, 1.0, a)
    r1 = (c - eps) / asafe
    bad = np.any(strict & zer & (c - eps <= 0), axis=1)
    hi = np.minimum(lam_max, np.min(np.where(strict & pos, r1, np.inf), axis=1))
    lo = np.maximum(-lam_max, np.max(np.where(strict & neg, r1, -np.inf), axis=1))
    feas = ~bad & (hi - lo > minlen)
    r2 = (c + eps) / asafe
    bounds = [lo, hi]
    ins = []
    for ms in others:
        bad_s = np.any(ms & zer & (c + eps < 0), axis=1)
        hs = np.min(np.where(ms & pos, r2, np.inf), axis=1)
        ls = np.max(np.where(ms & neg, r2, -np.inf), axis=1)
        empty = bad_s | (hs < ls) | ~ms.any(axis=1)
        ls = np.where(empty, lo, np.clip(ls, lo, np.maximum(lo, hi)))
        hs = np.where(empty, lo, np.clip(hs, lo, np.maximum(lo, hi)))
        ins.append((ls, hs, empty))
        bounds += [ls, hs]
    Bd = np.sort(np.stack(bounds, axis=1), axis=1)
    mids = 0.5 * (Bd[:, 1:] + Bd[:, :-1])
    good = feas[:, None] & (np.diff(Bd, axis=1) > minlen)
    for ls, hs, empty in ins:
        good &= empty[:, None] | (mids < ls[:, None]) | (mids > hs[:, None])
    li, mi = np.nonzero(good)
    pts = p0[li] + mids[li, mi][:, None] * u[li]
    return feas, pts, li


def _eval_tasks(cs, b, cols, nS, rng, geo):
    """Evaluate tasks (orientation b, chosen C-facet columns cols (T, k)).
    Returns feasible (T,), points (P, 3), task index (P,)."""
    eps, lam_max, minlen, n_lines, tcenter, halfsize = geo
    W, h, sid = cs["W"], cs["h"], cs["sid"]
    T, k = cols.shape
    A = W[b[:, None], cols]
    bb = h[b[:, None], cols]
    _, sv, vt = np.linalg.svd(A)
    r = np.sum(sv > 1e-9, axis=1)
    p0 = np.einsum("tij,tj->ti", np.linalg.pinv(A, rcond=1e-9), bb)
    consistent = np.max(np.abs(np.einsum("tki,ti->tk", A, p0) - bb), axis=1) <= eps
    chosen = np.zeros((T, nS), bool)
    for j in range(k):
        chosen[np.arange(T), sid[cols[:, j]]] = True
    okb = cs["ok"][b]
    Wb = W[b]
    hb = h[b]
    excl = np.zeros((T, W.shape[1]), bool)
    for j in range(k):
        cj = cols[:, j]
        excl |= (np.max(np.abs(Wb - W[b, cj][:, None, :]), axis=2) < 1e-9) & \
            (np.abs(hb - h[b, cj][:, None]) < cs["tol"]) & (sid[None, :] == sid[cj][:, None])
    strict = okb & chosen[:, sid] & ~excl
    others = [okb & (sid == s)[None, :] & ~chosen[:, s:s + 1] for s in range(nS)]
    feas = np.zeros(T, bool)
    pts_all, idx_all = [], []
    tc = tcenter[b]
    # points
    sel = np.flatnonzero(consistent & (r == 3))
    if len(sel):
        p = p0[sel]
        g = (W[b[sel]] @ p[:, :, None])[..., 0] - h[b[sel]]
        fs = ~np.any(strict[sel] & (g >= -eps), axis=1)
        out = fs.copy()
        for ms in others:
            msel = ms[sel]
            out &= ~msel.any(axis=1) | (np.max(np.where(msel, g, -np.inf), axis=1) > eps)
        feas[sel] = fs
        pts_all.append(p[out])
        idx_all.append(sel[out])
    # lines
    sel = np.flatnonzero(consistent & (r == 2))
    if len(sel):
        u = vt[sel, 2]
        p = p0[sel] + u * np.sum(u * (tc[sel] - p0[sel]), axis=1, keepdims=True)
        fs, pts, li = _eval_lines(cs, b[sel], p, u, strict[sel], [o_[sel] for o_ in others],
                                  eps, lam_max, minlen)
        feas[sel] = fs
        pts_all.append(pts)
        idx_all.append(sel[li])
    # planes: random lines inside
    sel = np.flatnonzero(consistent & (r == 1))
    if len(sel):
        feas[sel] = True
        rep = np.repeat(sel, n_lines)
        e1, e2 = vt[rep, 1], vt[rep, 2]
        q = tc[rep] + rng.uniform(-halfsize, halfsize, (len(rep), 3))
        d = q - p0[rep]
        p = p0[rep] + e1 * np.sum(d * e1, 1, keepdims=True) + e2 * np.sum(d * e2, 1, keepdims=True)
        th = rng.uniform(0, np.pi, len(rep))[:, None]
        u = np.cos(th) * e1 + np.sin(th) * e2
        _, pts, li = _eval_lines(cs, b[rep], p, u, strict[rep], [o_[rep] for o_ in others],
                                 eps, lam_max, minlen)
        pts_all.append(pts)
        idx_all.append(rep[li])
    if pts_all:
        return feas, np.concatenate(pts_all), np.concatenate(idx_all)
    return feas, np.zeros((0, 3)), np.zeros(0, int)


def _batch_candidates(obj, sols, Rs, scale, rng, geo_base):
    """All (orientation index, translation, predicted key row) of a batch of orientations."""
    eps, lam_max, minlen, n_lines, center, halfsize = geo_base
    cs = _cspace_batch(obj, sols, Rs, scale)
    nS = len(sols)
    B = len(Rs)
    tcenter = center[None, :] - Rs @ obj.center
    geo = (eps, lam_max, minlen, n_lines, tcenter, halfsize)
    sid = cs["sid"]
    fac = cs["facet"]
    # padded facet column lists per solid
    fcols = []
    for s in range(nS):
        cols_s = np.flatnonzero(sid == s)
        f_s = fac[:, cols_s]
        K = max(1, int(f_s.sum(axis=1).max()) if B else 1)
        arr = np.full((B, K), -1, dtype=int)
        for bi in range(B):
            c_ = cols_s[f_s[bi]]
            arr[bi, :len(c_)] = c_
        fcols.append(arr)
    out_b, out_t, out_k = [], [], []

    def emit(bt, cols, pts, idx):
        if not len(idx):
            return
        key = np.full((len(idx), 2 * nS), -1, dtype=np.int64)
        for j in range(cols.shape[1]):
            cj = cols[idx, j]
            sj = sid[cj]
            key[np.arange(len(idx)), 2 * sj] = cs["ocode"][bt[idx], cj]
            key[np.arange(len(idx)), 2 * sj + 1] = cs["ecode"][bt[idx], cj]
        out_b.append(bt[idx])
        out_t.append(pts)
        out_k.append(key)

    # level 1
    bt_list, cols_list = [], []
    for s in range(nS):
        bi, ki = np.nonzero(fcols[s] >= 0)
        bt_list.append(bi)
        cols_list.append(fcols[s][bi, ki][:, None])
    bt = np.concatenate(bt_list)
    cols = np.concatenate(cols_list)
    level = 1
    while len(bt):
        feas, pts, idx = _eval_tasks(cs, bt, cols, nS, rng, geo)
        emit(bt, cols, pts, idx)
        if level >= nS:
            break
        # extend feasible tasks by a facet of a later solid
        fb, fc = bt[feas], cols[feas]
        last = sid[fc[:, -1]]
        nb_list, nc_list = [], []
        for s in range(1, nS):
            sel = np.flatnonzero(last < s)
            if not len(sel):
                continue
            cand = fcols[s][fb[sel]]
            ti, ki = np.nonzero(cand >= 0)
            nb_list.append(fb[sel][ti])
            nc_list.append(np.concatenate([fc[sel][ti], cand[ti, ki][:, None]], axis=1))
        if not nb_list:
            break
        bt = np.concatenate(nb_list)
        cols = np.concatenate(nc_list)
        level += 1
    if not out_b:
        return np.zeros(0, int), np.zeros((0, 3)), np.zeros((0, 2 * nS), np.int64)
    return np.concatenate(out_b), np.concatenate(out_t), np.concatenate(out_k)


def _near_special(obj, sols, Rs, lo=1e-13, hi=1e-7):
    """Orientations that are within (lo, hi) of an alignment (object edge parallel to an env
    facet, object face parallel to an env edge, object edge parallel to an env edge) without
    being exactly aligned.  Their contacts are numerically ambiguous, so they are dropped."""
    bad = np.zeros(len(Rs), bool)
    if not len(Rs):
        return bad
    Re = np.einsum("bij,ej->bei", Rs, obj.edirs)
    Rf = np.einsum("bij,fj->bfi", Rs, obj.fn)
    for sol in sols:
        vals = []
        if len(sol.facet_normals):
            vals.append(np.abs(Re @ sol.facet_normals.T).reshape(len(Rs), -1))
        if len(sol.edirs):
            vals.append(np.abs(Rf @ sol.edirs.T).reshape(len(Rs), -1))
            vals.append(np.linalg.norm(np.cross(Re[:, :, None, :], sol.edirs[None, None]),
                                       axis=3).reshape(len(Rs), -1))
        for v in vals:
            bad |= np.any((v > lo) & (v < hi), axis=1)
    return bad


def _key_to_cf(row):
    pcs = []
    for s in range(len(row) // 2):
        oc, ec = int(row[2 * s]), int(row[2 * s + 1])
        if oc < 0:
            continue
        ov = frozenset(i for i in range(63) if oc >> i & 1)
        ev = frozenset(i for i in range(63) if ec >> i & 1)
        pcs.append((ov, (s, ev)))
    return frozenset(pcs)


# ----------------------------------------------------------------------------------------------
# main entry point
# ----------------------------------------------------------------------------------------------
def sampled_cfs(vertices, solids, n_orient=400, seed=0, n_single=30, n_pair=6, n_snap=12,
                n_lines=3, n_target=80, target_rounds=6, max_attempts=3, batch=1000, stats=None,
                witnesses=None):
    """Brute-force set of non-empty primitive contact formations of a convex polyhedron among
    convex environment solids.

    vertices: (n, 3) array, vertices of a convex polyhedron O (object frame; all true vertices;
              at most 62).
    solids:   list of environment solids; each solid is a list of (normal, offset) pairs and means
              the convex set {x : normal_k . x <= offset_k for all k} (possibly unbounded).
    n_orient: number of uniformly random (generic) orientations (phase A).
    n_single: targeted orientations per single PC type (object primitive, env primitive) (phase A).
    n_pair:   targeted attempts per pair of PC types of two different solids (phase A).
    n_snap:   Gauss-Newton starts per combination of >= 3 alignment conditions (>= 3 solids).
    n_lines:  random lines per planar translation region and orientation.
    n_target, target_rounds: phase B -- for every single PC type / pair of PC types whose CF has
              not been found yet, up to target_rounds rounds of n_target further targeted
              orientations, each evaluated only for that CF.
    max_attempts: first-principles evaluations per predicted CF before giving up on it.
    stats:    optional dict that receives counters.
    witnesses: optional dict that receives, for every returned CF, one pose (R, t) realising it
              (world point = R @ x + t); re-checkable with cf_at_pose.

    Returns a set of CFs; CF = frozenset of PCs; PC = (frozenset of object vertex indices,
    (solid index, frozenset of tight plane indices)).
    """
    rng = np.random.default_rng(seed)
    obj = _Object(vertices)
    if len(obj.V) > 62 or any(len(p) > 62 for p in solids):
        raise ValueError("at most 62 vertices / planes per solid supported")
    scale = _scene_scale(obj, None, solids)
    sols = [_Solid(p, scale) for p in solids]
    nS = len(sols)
    feat = np.concatenate([s.U for s in sols], axis=0)
    center = feat.mean(axis=0)
    halfsize = float(np.max(np.abs(feat - center))) + 3.0 * obj.radius
    geo_base = (1e-9 * scale, 4.0 * halfsize, 1e-7 * scale, n_lines, center, halfsize)
    temps = [_templates(obj, s) for s in sols]

    found = set()
    confirmed = set()
    attempts = Counter()
    st = Counter()

    def check(R, t, pred):
        if pred in confirmed or attempts[pred] >= max_attempts:
            return
        attempts[pred] += 1
        status, cf = _cf_from_first_principles(obj, sols, R, t, scale)
        st[status] += 1
        if status != "ok" or not cf:
            return
        found.add(cf)
        if witnesses is not None and cf not in witnesses:
            witnesses[cf] = (np.array(R, float), np.array(t, float))
        if cf == pred:
            confirmed.add(pred)
        else:
            st["mismatch"] += 1

    # ---- phase A: broad sampling, every CF present at each orientation is enumerated
    rot_parts = [_random_rotations(rng, n_orient)]
    for s in range(nS):
        rot_parts.append(_single_targeted(rng, temps[s], n_single)[0])
    for s1, s2 in itertools.combinations(range(nS), 2):
        pairs = [(t1, t2) for t1 in temps[s1] for t2 in temps[s2]]
        for i in range(0, len(pairs), 4000):
            rot_parts.append(_pair_targeted(rng, pairs[i:i + 4000], n_pair)[0])
    if nS >= 3 and n_snap > 0:
        rot_parts.append(_snapped_orientations(obj, sols, rng, n_snap))
    rots = np.concatenate(rot_parts, axis=0)
    n_gen = len(rots)
    rots = rots[~_near_special(obj, sols, rots)]
    st["near_special_dropped"] += n_gen - len(rots)
    st["orientations_A"] = len(rots)
    row_cf = {}
    for i in range(0, len(rots), batch):
        Rs = rots[i:i + batch]
        bidx, T, K = _batch_candidates(obj, sols, Rs, scale, rng, geo_base)
        st["candidates"] += len(bidx)
        if not len(bidx):
            continue
        uk, first = np.unique(K, axis=0, return_index=True)
        order = np.argsort(first)
        _, inv = np.unique(K, axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        for j in order:
            key = tuple(int(x) for x in uk[j])
            if key not in row_cf:
                row_cf[key] = _key_to_cf(uk[j])
            pred = row_cf[key]
            if pred in confirmed or attempts[pred] >= max_attempts:
                continue
            for mi in np.flatnonzero(inv == j)[:max_attempts]:
                check(Rs[bidx[mi]], T[mi], pred)
                if pred in confirmed:
                    break

    # ---- phase B: adaptive targeted search for PC types / pairs of PC types not found yet.
    # Each round draws n_target orientations per pending target in its normal cones and
    # evaluates only the targeted C-facet(s); targets whose cones admit no orientation are dropped.
    def targeted(kind, items):
        pending = list(range(len(items)))
        tried = Counter()
        for rnd in range(target_rounds):
            pending = [i for i in pending if items[i][2] not in found
                       and attempts[items[i][2]] < max_attempts
                       and (rnd == 0 or tried[i] > 0)]
            if not pending:
                break
            for c0 in range(0, len(pending), 2000):
                lst = pending[c0:c0 + 2000]
                if kind == 1:
                    R, w, idx = _single_targeted(rng, [items[i][1][0] for i in lst], n_target)
                    ws = [w]
                else:
                    R, w1, w2, idx = _pair_targeted(rng, [items[i][1] for i in lst], n_target)
                    ws = [w1, w2]
                keep = ~_near_special(obj, sols, R)
                R, idx, ws = R[keep], idx[keep], [w[keep] for w in ws]
                st["orientations_B"] += len(R)
                for j in idx:
                    tried[lst[j]] += 1
                if not len(R):
                    continue
                targets = [(np.full(len(R), items[lst[0]][0][q]), ws[q]) for q in range(kind)]
                si, pts = _targeted_candidates(obj, sols, R, targets, scale, rng, geo_base)
                st["candidates_B"] += len(si)
                done = set()
                for q, p in zip(si, pts):
                    it = lst[idx[q]]
                    if it in done:
                        continue
                    pred = items[it][2]
                    check(R[q], p, pred)
                    if pred in found:
                        done.add(it)

    for s in range(nS):
        items = [((s,), (t,), frozenset({(t[2], (s, t[3]))})) for t in temps[s]]
        targeted(1, items)
    for s1, s2 in itertools.combinations(range(nS), 2):
        items = [((s1, s2), (t1, t2), frozenset({(t1[2], (s1, t1[3])), (t2[2], (s2, t2[3]))}))
                 for t1 in temps[s1] for t2 in temps[s2]]
        targeted(2, items)

    if stats is not None:
        stats.update(st)
        stats["predicted"] = len(attempts)
        stats["unconfirmed"] = len(set(attempts) - confirmed)
    return found
