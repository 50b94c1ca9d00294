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
1. Orientations: uniformly random rotations, plus "snapped" rotations that satisfy alignment
   conditions (object face anti-parallel to an env facet; object edge parallel to an env facet;
   object face parallel to an env edge), at most one condition per solid, for every combination of
   solids.  Snapped rotations are found by a batched Gauss-Newton projection of random starts onto
   the constraint manifold (rank-deficient / dependent conditions are handled by the
   pseudo-inverse; inconsistent combinations simply do not converge).
2. Translations, for a fixed orientation: each C-obstacle ``C_S = S (+) (-R O)`` is built exactly in
   H-representation (candidate normals: env plane normals, object face normals, cross products of
   edge directions; offsets from support functions).  Every combination of facets of C-obstacles of
   distinct solids is intersected (a plane, line or point) and points in the relative interior of
   all chosen facets and outside every other C-obstacle are generated exactly (interval clipping
   along lines; random lines inside planes).
3. Every generated pose is (up to a small per-prediction budget) re-evaluated from first principles:
   the exact intersection polytope O n S is computed per solid (vertices of O inside S, edges of O
   cut by planes of S, lines of S cut by faces of O, vertices of S inside O), validity is checked by
   flatness of that polytope, and the PC is read off from the planes / faces tight on it.  Only
   first-principles results are returned; the C-space prediction is used only to avoid evaluating
   the same predicted CF over and over.
"""

from __future__ import annotations

import itertools
from collections import Counter

import numpy as np
from scipy.spatial import ConvexHull

__all__ = ["sampled_cfs", "cf_at_pose", "pc_type"]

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

        self.facets = [k for k in range(m) if face_dim([k])[0] == 2]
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
            _, sv, vt = np.linalg.svd(X, full_matrices=False)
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


def _solve_group(combos, n_starts, rng, iters=30):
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
        delta = -np.einsum("bij,bj->bi", np.linalg.pinv(J, rcond=1e-9), g)
        nrm = np.linalg.norm(delta, axis=1, keepdims=True)
        delta = np.where(nrm > 0.5, delta * 0.5 / np.maximum(nrm, 1e-300), delta)
        R = _rodrigues(delta) @ R
    u, _, vt = np.linalg.svd(R)
    R = u @ vt
    g, _ = residual(R)
    ok = np.max(np.abs(g), axis=1) < 1e-10
    out = []
    for i in range(nc):
        sel = R[i * S:(i + 1) * S][ok[i * S:(i + 1) * S]]
        keep = []
        for r in sel:
            if not any(np.linalg.norm(r - k) < 1e-6 for k in keep):
                keep.append(r)
        out.append(np.array(keep).reshape(-1, 3, 3))
    return out


def _snapped_orientations(obj, sols, rng, n_snap, n_snap_single):
    per_solid = [_conditions(obj, s) for s in sols]
    combos = []
    # at most one condition per solid, any non-empty subset of solids
    for k in range(1, len(sols) + 1):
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
        # only one scalar condition (2-D family) or a single FF (1-D family): more samples
        n_st = n_snap_single if sig in ((0, 1), (1, 0)) else n_snap
        chunk = max(1, 20000 // n_st)
        for i in range(0, len(cbs), chunk):
            for arr in _solve_group(cbs[i:i + chunk], n_st, rng):
                rots.extend(arr)
    return rots


# ----------------------------------------------------------------------------------------------
# translations for a fixed orientation (exact C-obstacles)
# ----------------------------------------------------------------------------------------------
def _cobstacles(obj, sols, R, scale):
    tol = 1e-9 * scale
    RV = obj.V @ R.T
    fnw = obj.fn @ R.T
    Re = obj.edirs @ R.T
    res = []
    for s, sol in enumerate(sols):
        Wl = [sol.N, -fnw]
        if len(sol.edirs) and len(Re):
            C = np.cross(sol.edirs[:, None, :], Re[None, :, :]).reshape(-1, 3)
            nr = np.linalg.norm(C, axis=1)
            C = C[nr > 1e-9] / nr[nr > 1e-9, None]
            Wl += [C, -C]
        W = np.concatenate(Wl, axis=0)
        if len(sol.rays):
            W = W[np.all(W @ sol.rays.T <= _DTOL, axis=1)]
        PU = W @ sol.U.T
        hS = PU.max(axis=1)
        P = W @ RV.T
        mn = P.min(axis=1)
        h = hS - mn
        # remove duplicate planes
        same = (np.linalg.norm(W[:, None] - W[None], axis=2) < 1e-9) & \
            (np.abs(h[:, None] - h[None]) < tol)
        dup = np.triu(same, 1).any(axis=0)
        W, h, P, PU, hS, mn = W[~dup], h[~dup], P[~dup], PU[~dup], hS[~dup], mn[~dup]
        osup = P <= mn[:, None] + tol
        esup = PU >= hS[:, None] - tol
        rsup = np.abs(W @ sol.rays.T) <= _DTOL if len(sol.rays) else np.zeros((len(W), 0), bool)
        fo = np.argmax(osup, axis=1)
        fe = np.argmax(esup, axis=1)
        X = np.concatenate(
            [
                (RV[None] - RV[fo][:, None]) * osup[..., None] / scale,
                (sol.U[None] - sol.U[fe][:, None]) * esup[..., None] / scale,
                sol.rays[None] * rsup[..., None],
            ],
            axis=1,
        )
        sv = np.linalg.svd(X, compute_uv=False)
        dim = np.sum(sv > 1e-7, axis=1)
        facets = np.flatnonzero(dim == 2)
        tight = np.all(sol.TU[None] | ~esup[:, None, :], axis=2) & \
            np.all(sol.TR[None] | ~rsup[:, None, :], axis=2)
        keys = {}
        for i in facets:
            keys[int(i)] = (frozenset(np.flatnonzero(osup[i]).tolist()),
                            (s, frozenset(np.flatnonzero(tight[i]).tolist())))
        res.append((W, h, [int(i) for i in facets], keys))
    return res


def _free_interval_points(p0, u, G, g, others, eps, lam_max, minlen):
    """Points p0 + lam u with G p < g - eps (strict) and outside each closed (W, h) in others."""
    a = G @ u
    c = g - eps - G @ p0
    lo, hi = -lam_max, lam_max
    pos = a > 1e-12
    neg = a < -1e-12
    zer = ~(pos | neg)
    if np.any(c[zer] <= 0):
        return [], False
    if pos.any():
        hi = min(hi, float(np.min(c[pos] / a[pos])))
    if neg.any():
        lo = max(lo, float(np.max(c[neg] / a[neg])))
    if hi - lo <= minlen:
        return [], False
    pieces = [(lo, hi)]
    for W, h in others:
        a2 = W @ u
        c2 = h + eps - W @ p0
        l2, h2 = -np.inf, np.inf
        p2 = a2 > 1e-12
        n2 = a2 < -1e-12
        z2 = ~(p2 | n2)
        if np.any(c2[z2] < 0):
            continue
        if p2.any():
            h2 = float(np.min(c2[p2] / a2[p2]))
        if n2.any():
            l2 = float(np.max(c2[n2] / a2[n2]))
        if h2 < l2:
            continue
        new = []
        for pl, ph in pieces:
            if h2 <= pl or l2 >= ph:
                new.append((pl, ph))
                continue
            if l2 > pl:
                new.append((pl, l2))
            if h2 < ph:
                new.append((h2, ph))
        pieces = new
    pts = [p0 + 0.5 * (pl + ph) * u for pl, ph in pieces if ph - pl > minlen]
    return pts, True


def _candidate_poses(obj, sols, R, scale, rng, n_lines, center, halfsize):
    """Yield (predicted CF, t) for the orientation R."""
    cob = _cobstacles(obj, sols, R, scale)
    eps = 1e-9 * scale
    minlen = 1e-7 * scale
    lam_max = 4.0 * halfsize
    nS = len(sols)
    tcenter = center - R @ obj.center
    out = []

    def strict_and_others(subset):
        Gs, gs = [], []
        chosen = dict(subset)
        for s, i in subset:
            W, h, _, _ = cob[s]
            mask = np.ones(len(h), bool)
            mask[i] = False
            Gs.append(W[mask])
            gs.append(h[mask])
        others = [(cob[s][0], cob[s][1]) for s in range(nS) if s not in chosen]
        return np.concatenate(Gs), np.concatenate(gs), others

    def process(subset):
        A = np.array([cob[s][0][i] for s, i in subset])
        b = np.array([cob[s][1][i] for s, i in subset])
        _, sv, vt = np.linalg.svd(A)
        r = int(np.sum(sv > 1e-9))
        p0 = np.linalg.lstsq(A, b, rcond=None)[0]
        if np.max(np.abs(A @ p0 - b)) > eps:
            return False
        G, g, others = strict_and_others(subset)
        key = frozenset(cob[s][3][i] for s, i in subset)
        if r == 3:
            if np.all(G @ p0 < g - eps):
                if all(np.max(W @ p0 - h) > eps for W, h in others):
                    out.append((key, p0))
                return True
            return False
        if r == 2:
            pts, feas = _free_interval_points(p0, vt[2], G, g, others, eps, lam_max, minlen)
            out.extend((key, p) for p in pts)
            return feas
        # r == 1: a plane; random lines in it
        e1, e2 = vt[1], vt[2]
        for _ in range(n_lines):
            q = tcenter + rng.uniform(-halfsize, halfsize, 3)
            q = p0 + e1 * np.dot(q - p0, e1) + e2 * np.dot(q - p0, e2)
            th = rng.uniform(0, np.pi)
            u = np.cos(th) * e1 + np.sin(th) * e2
            pts, _ = _free_interval_points(q, u, G, g, others, eps, lam_max, minlen)
            out.extend((key, p) for p in pts)
        return True

    def rec(start, subset):
        for s in range(start, nS):
            for i in cob[s][2]:
                new = subset + [(s, i)]
                if process(new) and len(new) < nS:
                    rec(s + 1, new)

    rec(0, [])
    return out


# ----------------------------------------------------------------------------------------------
# main entry point
# ----------------------------------------------------------------------------------------------
def sampled_cfs(vertices, solids, n_orient=300, seed=0, n_snap=10, n_snap_single=40, n_lines=3,
                max_attempts=3, stats=None):
    """Brute-force set of non-empty primitive contact formations of a convex polyhedron among
    convex environment solids.

    vertices: (n, 3) array, vertices of a convex polyhedron O (object frame; all true vertices).
    solids:   list of environment solids; each solid is a list of (normal, offset) pairs and means
              the convex set {x : normal_k . x <= offset_k for all k} (possibly unbounded).
    n_orient: number of uniformly random (generic) orientations.
    n_snap / n_snap_single: Gauss-Newton starts per combination of alignment conditions
              (n_snap_single for the 1- and 2-parameter families of a single condition).
    n_lines:  random lines per planar translation region and orientation.
    max_attempts: first-principles evaluations per predicted CF before giving up on it.
    stats:    optional dict that receives counters.

    Returns a set of CFs; CF = frozenset of PCs; PC = (frozenset of object vertex indices,
    (solid index, frozenset of tight plane indices)).
    """
    rng = np.random.default_rng(seed)
    obj = _Object(vertices)
    scale = _scene_scale(obj, None, solids)
    sols = [_Solid(p, scale) for p in solids]
    feat = np.concatenate([s.U for s in sols], axis=0)
    center = feat.mean(axis=0)
    halfsize = float(np.max(np.abs(feat - center))) + 3.0 * obj.radius

    rots = list(_random_rotations(rng, n_orient))
    rots += _snapped_orientations(obj, sols, rng, n_snap, n_snap_single)

    found = set()
    confirmed = set()
    attempts = Counter()
    st = Counter()
    for R in rots:
        for key, t in _candidate_poses(obj, sols, R, scale, rng, n_lines, center, halfsize):
            st["candidates"] += 1
            if key in confirmed or attempts[key] >= max_attempts:
                continue
            attempts[key] += 1
            status, cf = _cf_from_first_principles(obj, sols, R, t, scale)
            st[status] += 1
            if status != "ok" or not cf:
                continue
            found.add(cf)
            if cf == key:
                confirmed.add(key)
            else:
                st["mismatch"] += 1
    if stats is not None:
        stats.update(st)
        stats["orientations"] = len(rots)
        stats["predicted"] = len(attempts)
        stats["unconfirmed"] = len(set(attempts) - confirmed)
        stats["unconfirmed_keys"] = set(attempts) - confirmed
    return found
