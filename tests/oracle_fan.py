"""Independent test oracle: primitive contact formations (CFs) of a convex polyhedron
against 1, 2 or 3 MUTUALLY ORTHOGONAL half-space solids, computed analytically from the
object's normal fan (Gauss map).

Only numpy / scipy / itertools / math are used; no project code.

Specification (summary)
-----------------------
* Object O: convex polyhedron (given by its vertices), pose x -> R x + t, R in SO(3).
* Solid i: {x : n_i . x <= d_i} (unit normal).  O touches solid i when min_O n_i.x = d_i.
* Principal contact (a, i): a is the primitive of O exposed in world direction -n_i, i.e.
  the set of O's points minimising n_i.(R x + t).  In object coordinates that is the set
  maximising u_i . x with  u_i := R^T (-n_i).
* CF = set of PCs at one pose; valid if some non-penetrating pose realises exactly it.

Reduction to the normal fan
---------------------------
The exposed primitive of direction u is the primitive whose relatively open outward
normal cone contains u.  On the unit sphere these cells are
    face   -> the point n_F,
    edge   -> the open great-circle arc between its two face normals,
    vertex -> the open spherical polygon spanned by the normals of its incident faces.
Because the planes are mutually orthogonal, translation is never a restriction (the
translation components along the n_i are independent, so any subset of planes can be
touched while the others are avoided).  Hence a CF {(a_i, i)} is valid iff there is an
orthonormal family {u_i} with u_i in cell(a_i), realisable by a PROPER rotation.  With
N = [-n_1, -n_2, -n_3] and U = [u_1, u_2, u_3] we have U = R^T N, so for three planes
det U must equal sigma := sign det N (for one or two planes any orthonormal family
extends to a proper rotation).

One plane:  every primitive is valid (every direction lies in exactly one cell).

Two planes (exact, "M-sign test"):  let a_1..a_p generate cone(a) and b_1..b_q generate
cone(b) (face normals).  The relative interior of a finitely generated cone is the set of
STRICTLY positive combinations of its generators, so u = sum alpha_k a_k, v = sum beta_l b_l
with alpha, beta > 0 and u.v = alpha^T M beta, M_kl = a_k.b_l.  If M has a strictly
positive and a strictly negative entry, the connected set {alpha, beta > 0} contains points
of both signs, hence (intermediate value theorem) a zero: valid.  If M == 0: valid.
Otherwise (M >= 0 or M <= 0, not identically 0) alpha^T M beta has a strict sign: invalid.

Three planes (exact slicing argument over orthonormal frames):
  Put first a plane i whose cell A is a face or an edge ("leading" cell); the other two
  planes j < k get u_k = s u_i x u_j with s = sigma * sign(perm(i, j, k)).  For a FIXED
  u1 := u_i the admissible u2 := u_j run over the great circle u1^perp,
  u2(psi) = cos psi e1 + sin psi e2, and u1 x u2(psi) = u2(psi + pi/2).  The fan cuts this
  circle into points (crossings with edge arcs / face points) and open arcs (vertex cells);
  overlaying this subdivision with its copy shifted by pi/2 and labelling every point and
  every open piece by (cell(u2), cell(u1 x u2)) gives EXACTLY the set of (B, C) realisable
  with this u1 (s = -1 is the transpose).
    - A face: u1 = n_A is fixed -> one slice.
    - A edge: u1(phi), phi in the open arc.  The labelled overlay is combinatorially
      constant as long as (a) the circle u1^perp does not pass through a face normal
      (u1.n_F = 0), (b) it does not coincide with an edge's great circle (u1 = +-m_e),
      (c) no breakpoint coincides with a shifted breakpoint, i.e. there is no frame with
      u2 on the closed arc e and u1 x u2 on the closed arc f.  With u2 ~ u1 x m_e the
      condition (c) reads  (u1.m_e)(u1.m_f) - m_e.m_f = 0, which is a degree-1
      trigonometric polynomial in 2 phi -> roots in closed form.  We slice at every
      critical phi and at the mid-points between consecutive ones: exhaustive.
  Every triple containing at least one face or edge is found this way (lead with it).
  Vertex-vertex-vertex triples (all cells open): (A, B, C) is valid iff for some edge e
  bounding A, (e, B, C) is valid, or for some edge f bounding B, (A, f, C) is valid.
  (<=) a small rotation moves the boundary vector into its open cell and keeps the other
  two in their open cells.  (=>) take a generic feasible frame and rotate it about u_3:
  u_3 stays in C, u_1/u_2 sweep great circles and must leave their cells (each lies in an
  open hemisphere); for a generic start the first exit is through the relative interior
  of one edge of A or of B while the other vector is still inside its open cell (frames
  with both on the boundary, or exiting through a corner, form a set of dimension <= 2
  after sweeping, which cannot cover the open feasible set in SO(3)).

Tolerances: coordinates are normalised to unit circumradius; 1e-9 is used for support
(argmax) ties, zero tests of dot products and closed-arc membership; 1e-10 (radians) for
merging breakpoints on a slice circle.
"""
from __future__ import annotations

import itertools
import math

import numpy as np
from scipy.spatial import ConvexHull

TOL = 1e-9
ANG_TOL = 1e-10
TWO_PI = 2.0 * math.pi

__all__ = [
    "NormalFan",
    "cf_of_rotation",
    "check_witness",
    "orthogonal_plane_cfs",
    "orthogonal_plane_cfs_with_witnesses",
]


def _unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def _orth_basis(u):
    """Orthonormal e1, e2 with e1 x e2 = u (u unit)."""
    a = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = a - (a @ u) * u
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    return e1, e2


class NormalFan:
    """Faces, edges, vertices of a convex polyhedron and its normal fan.

    Attributes
    ----------
    Q            : normalised vertex coordinates (centroid at 0, circumradius 1).  The
                   exposed primitive of a direction is invariant under this normalisation.
    faces        : list of frozensets (vertex indices), face_normals (nf, 3) outward unit.
    edges        : list of frozensets (2 indices), edge_faces (ne, 2) indices into faces,
                   edge_g (ne, 2, 3) the two face normals g1, g2, edge_m unit pole
                   g1 x g2 / |.|, edge_h1 = m x g1, edge_h2 = g2 x m (open arc iff x.m = 0,
                   x.h1 > 0, x.h2 > 0).
    vertex_faces : per vertex, indices of incident faces (generators of the vertex cone).
    generators   : dict primitive -> (k, 3) array of generating face normals.
    """

    def __init__(self, vertices):
        P = np.asarray(vertices, dtype=float)
        if P.ndim != 2 or P.shape[1] != 3 or len(P) < 4:
            raise ValueError("need an (n>=4, 3) vertex array")
        c = P.mean(axis=0)
        r = float(np.max(np.linalg.norm(P - c, axis=1)))
        self.Q = (P - c) / r
        self.nv = len(P)
        hull = ConvexHull(self.Q)
        faces = {}
        for eq in hull.equations:
            n = _unit(eq[:3])
            s = self.Q @ n
            key = frozenset(np.nonzero(s >= s.max() - TOL)[0].tolist())
            if len(key) >= 3:
                faces.setdefault(key, n)
        self.faces = list(faces)
        normals = []
        for key, n0 in faces.items():
            pts = self.Q[sorted(key)]
            # refine the normal by a least-squares plane fit of the (merged) face
            _, _, vt = np.linalg.svd(pts - pts.mean(axis=0))
            n = vt[-1]
            if n @ n0 < 0:
                n = -n
            normals.append(n / np.linalg.norm(n))
        self.face_normals = np.array(normals)
        nf = len(self.faces)
        edges, edge_faces = [], []
        for i, j in itertools.combinations(range(nf), 2):
            inter = self.faces[i] & self.faces[j]
            if len(inter) >= 2:
                if len(inter) != 2:
                    raise ValueError("degenerate polyhedron (non-vertex points on an edge?)")
                edges.append(frozenset(inter))
                edge_faces.append((i, j))
        self.edges = edges
        self.edge_faces = np.array(edge_faces, dtype=int)
        g1 = self.face_normals[self.edge_faces[:, 0]]
        g2 = self.face_normals[self.edge_faces[:, 1]]
        self.edge_g = np.stack([g1, g2], axis=1)
        m = np.cross(g1, g2)
        self.edge_m = m / np.linalg.norm(m, axis=1)[:, None]
        self.edge_h1 = np.cross(self.edge_m, g1)
        self.edge_h2 = np.cross(g2, self.edge_m)
        used = set().union(*self.faces)
        self.vertex_ids = sorted(used)
        self.vertex_faces = {v: [k for k, F in enumerate(self.faces) if v in F]
                             for v in self.vertex_ids}
        self.vprims = [frozenset([v]) for v in self.vertex_ids]
        self.primitives = list(self.faces) + list(self.edges) + self.vprims
        self.prim_set = set(self.primitives)
        gen = {}
        for k, F in enumerate(self.faces):
            gen[F] = self.face_normals[[k]]
        for k, E in enumerate(self.edges):
            gen[E] = self.edge_g[k]
        for v in self.vertex_ids:
            gen[frozenset([v])] = self.face_normals[self.vertex_faces[v]]
        self.generators = gen
        # edges bounding each vertex cell = edges containing the vertex
        self.vertex_edges = {v: [E for E in self.edges if v in E] for v in self.vertex_ids}

    # ------------------------------------------------------------------ cells
    def cell_masks(self, X):
        """Boolean (nv, N) support masks of directions X (N, 3)."""
        S = self.Q @ np.asarray(X, dtype=float).T
        return S >= S.max(axis=0)[None, :] - TOL

    def cell_of(self, x):
        m = self.cell_masks(np.asarray(x, dtype=float)[None, :])[:, 0]
        return frozenset(np.nonzero(m)[0].tolist())

    # ------------------------------------------------------------------ pairs
    def pair_valid(self, a, b):
        """Exact M-sign test (see module docstring)."""
        M = self.generators[a] @ self.generators[b].T
        pos = bool((M > TOL).any())
        neg = bool((M < -TOL).any())
        return (pos and neg) or (not pos and not neg)

    # ------------------------------------------------------------------ slices
    def _slice(self, u1):
        """Sample directions (X2, X3 = u1 x X2) that hit every labelled piece of the overlay
        of the fan subdivision of the circle u1^perp with its copy shifted by pi/2."""
        e1, e2 = _orth_basis(u1)
        D = np.cross(u1[None, :], self.edge_m)
        dn = np.linalg.norm(D, axis=1)
        ok = dn > TOL
        pts = []
        if ok.any():
            X = D[ok] / dn[ok, None]
            h1 = self.edge_h1[ok]
            h2 = self.edge_h2[ok]
            for sgn in (1.0, -1.0):
                Y = sgn * X
                inarc = (np.einsum("ij,ij->i", Y, h1) >= -TOL) & \
                        (np.einsum("ij,ij->i", Y, h2) >= -TOL)
                pts.append(Y[inarc])
        if (~ok).any():  # circle coincides with an edge's great circle: add its end points
            pts.append(self.edge_g[~ok].reshape(-1, 3))
        fon = np.abs(self.face_normals @ u1) < TOL
        if fon.any():
            pts.append(self.face_normals[fon])
        if pts:
            Y = np.vstack(pts)
            psi = np.arctan2(Y @ e2, Y @ e1)
            q = np.concatenate([psi, psi - 0.5 * math.pi]) % TWO_PI
            q.sort()
            keep = [q[0]] if len(q) else []
            for x in q[1:]:
                if x - keep[-1] > ANG_TOL:
                    keep.append(x)
            if len(keep) > 1 and keep[-1] - keep[0] > TWO_PI - ANG_TOL:
                keep.pop()
            q = np.array(keep)
        else:
            q = np.zeros(0)
        if len(q) == 0:
            samples = np.array([0.0])
        else:
            nxt = np.append(q[1:], q[0] + TWO_PI)
            samples = np.concatenate([q, 0.5 * (q + nxt)])
        c, s = np.cos(samples)[:, None], np.sin(samples)[:, None]
        X2 = c * e1 + s * e2
        X3 = c * e2 - s * e1  # = u1 x X2
        return X2, X3

    def _edge_u1_samples(self, ei):
        """Directions u1 in the open arc of edge ei at which to slice: all critical phi and
        mid-points between consecutive critical phi (see module docstring)."""
        g1, g2 = self.edge_g[ei]
        ca = float(np.clip(g1 @ g2, -1.0, 1.0))
        al = math.acos(ca)
        k = g2 - ca * g1
        k /= np.linalg.norm(k)
        mA = self.edge_m[ei]
        ev = []
        # (a) circle passes through a face normal: (g1.n) cos + (k.n) sin = 0
        a = self.face_normals @ g1
        b = self.face_normals @ k
        nz = np.hypot(a, b) > TOL
        p0 = np.arctan2(-a[nz], b[nz])
        ev += [p0, p0 + math.pi]
        # (b) u1 = +- m_e (circle u1^perp equals the great circle of edge e)
        M = self.edge_m
        am = M @ g1
        bm = M @ k
        on = np.abs(M @ mA) < TOL
        p1 = np.arctan2(bm[on], am[on])
        ev += [p1, p1 + math.pi]
        # (c) (u1.m_e)(u1.m_f) - m_e.m_f = c0 + cc cos 2phi + cs sin 2phi = 0
        AA = np.outer(am, am)
        BB = np.outer(bm, bm)
        AB = np.outer(am, bm)
        c0 = 0.5 * (AA + BB) - M @ M.T
        cc = 0.5 * (AA - BB)
        cs = 0.5 * (AB + AB.T)
        r = np.hypot(cc, cs)
        ie, jf = np.nonzero(r > TOL)
        if len(ie):
            rr = r[ie, jf]
            ratio = -c0[ie, jf] / rr
            good = np.abs(ratio) <= 1.0 + TOL
            ie, jf, rr, ratio = ie[good], jf[good], rr[good], ratio[good]
            ratio = np.clip(ratio, -1.0, 1.0)
            ratio[np.abs(np.abs(ratio) - 1.0) < TOL] = np.sign(ratio[np.abs(np.abs(ratio) - 1.0) < TOL])
            de = np.arctan2(cs[ie, jf], cc[ie, jf])
            be = np.arccos(ratio)
            cand_phi, cand_e, cand_f = [], [], []
            for pm in (1.0, -1.0):
                for sh in (0.0, math.pi):
                    cand_phi.append(((de + pm * be) / 2.0 + sh) % TWO_PI)
                    cand_e.append(ie)
                    cand_f.append(jf)
            phi = np.concatenate(cand_phi)
            ce = np.concatenate(cand_e)
            cf = np.concatenate(cand_f)
            inside = (phi > TOL) & (phi < al - TOL)
            phi, ce, cf = phi[inside], ce[inside], cf[inside]
            if len(phi):
                U1 = np.cos(phi)[:, None] * g1 + np.sin(phi)[:, None] * k
                Dv = np.cross(U1, M[ce])
                dn = np.linalg.norm(Dv, axis=1)
                nd = dn > TOL
                real = np.zeros(len(phi), dtype=bool)
                Vn = np.zeros_like(Dv)
                Vn[nd] = Dv[nd] / dn[nd, None]
                for sgn in (1.0, -1.0):
                    V = sgn * Vn
                    W = np.cross(U1, V)
                    okv = (np.einsum("ij,ij->i", V, self.edge_h1[ce]) >= -TOL) & \
                          (np.einsum("ij,ij->i", V, self.edge_h2[ce]) >= -TOL)
                    okw = (np.einsum("ij,ij->i", W, self.edge_h1[cf]) >= -TOL) & \
                          (np.einsum("ij,ij->i", W, self.edge_h2[cf]) >= -TOL)
                    real |= okv & okw & nd
                ev.append(phi[real])
        phis = np.concatenate([np.atleast_1d(np.asarray(x, dtype=float)) for x in ev]) \
            if ev else np.zeros(0)
        phis = phis % TWO_PI
        phis = np.sort(phis[(phis > TOL) & (phis < al - TOL)])
        keep = []
        for x in phis:
            if not keep or x - keep[-1] > ANG_TOL:
                keep.append(x)
        bounds = [0.0] + keep + [al]
        mids = [0.5 * (bounds[t] + bounds[t + 1]) for t in range(len(bounds) - 1)]
        samp = np.array(keep + mids)
        return np.cos(samp)[:, None] * g1 + np.sin(samp)[:, None] * k

    def leading_pairs(self, U1):
        """Union over the directions U1 (rows) of the slice labels.

        Returns dict (B, C) -> witness (u1, u2, u3) with u3 = u1 x u2, u2 in cell B, u3 in C.
        """
        X2s, X3s, idx = [], [], []
        for t, u1 in enumerate(U1):
            X2, X3 = self._slice(u1)
            X2s.append(X2)
            X3s.append(X3)
            idx.append(np.full(len(X2), t))
        X2 = np.vstack(X2s)
        X3 = np.vstack(X3s)
        idx = np.concatenate(idx)
        mB = np.packbits(self.cell_masks(X2), axis=0).T
        mC = np.packbits(self.cell_masks(X3), axis=0).T
        keys = np.hstack([mB, mC])
        _, first = np.unique(keys, axis=0, return_index=True)
        out = {}
        maskB = self.cell_masks(X2[first])
        maskC = self.cell_masks(X3[first])
        for col, r in enumerate(first):
            B = frozenset(np.nonzero(maskB[:, col])[0].tolist())
            C = frozenset(np.nonzero(maskC[:, col])[0].tolist())
            if B not in self.prim_set or C not in self.prim_set:
                raise RuntimeError("support set is not a primitive (tolerance problem)")
            out.setdefault((B, C), (U1[idx[r]], X2[r], X3[r]))
        return out


# ---------------------------------------------------------------------- main routines
def _normals(planes):
    ns = [_unit(n) for n, _ in planes]
    if not 1 <= len(ns) <= 3:
        raise ValueError("1, 2 or 3 planes expected")
    for a, b in itertools.combinations(ns, 2):
        if abs(a @ b) > 1e-7:
            raise ValueError("plane normals must be mutually orthogonal")
    return ns


def _perm_sign(p):
    s = 1
    p = list(p)
    for i in range(len(p)):
        for j in range(i + 1, len(p)):
            if p[i] > p[j]:
                s = -s
    return s


def _triples(fan, sigma):
    """All valid (cell_0, cell_1, cell_2) for three planes with orientation sigma.

    Returns dict triple -> U (3x3, columns u_0, u_1, u_2) witness frame, or None for
    vertex-vertex-vertex triples obtained from the boundary reduction."""
    T = {}
    lead_cache = {}
    leads = [(A, None) for A in fan.faces] + [(E, k) for k, E in enumerate(fan.edges)]
    for fi, A in enumerate(fan.faces):
        lead_cache[A] = fan.leading_pairs(fan.face_normals[[fi]])
    for k, E in enumerate(fan.edges):
        lead_cache[E] = fan.leading_pairs(fan._edge_u1_samples(k))
    for i in range(3):
        j, k = [x for x in range(3) if x != i]
        s = sigma * _perm_sign((i, j, k))
        for A, _ in leads:
            for (B, C), (u1, v, w) in lead_cache[A].items():
                cells = [None] * 3
                U = np.zeros((3, 3))
                cells[i] = A
                U[:, i] = u1
                if s > 0:
                    cells[j], cells[k] = B, C
                    U[:, j], U[:, k] = v, w
                else:  # u_k = v, u_j = u1 x v  =>  det[u_i,u_j,u_k] = -1
                    cells[k], cells[j] = B, C
                    U[:, k], U[:, j] = v, w
                T.setdefault(tuple(cells), U)
    # vertex-vertex-vertex by the boundary reduction
    for A, B, C in itertools.product(fan.vprims, repeat=3):
        (a,), (b,) = tuple(A), tuple(B)
        if any((e, B, C) in T for e in fan.vertex_edges[a]) or \
           any((A, f, C) in T for f in fan.vertex_edges[b]):
            T[(A, B, C)] = None
    return T


def orthogonal_plane_cfs_with_witnesses(vertices, planes):
    """Like orthogonal_plane_cfs, but returns dict CF -> witness.

    The witness is a dict plane_index -> u_i (object-frame unit vector R^T(-n_i)) or None
    where no explicit frame is kept (pairs from the M-sign test, V-V-V triples)."""
    fan = NormalFan(vertices)
    ns = _normals(planes)
    res = {}
    P = len(ns)
    for i in range(P):
        for a in fan.primitives:
            res[frozenset([(a, i)])] = None
    for i, j in itertools.combinations(range(P), 2):
        for a in fan.primitives:
            for b in fan.primitives:
                if fan.pair_valid(a, b):
                    res[frozenset([(a, i), (b, j)])] = None
    if P == 3:
        sigma = int(np.sign(np.linalg.det(-np.column_stack(ns))))
        for cells, U in _triples(fan, sigma).items():
            cf = frozenset((c, i) for i, c in enumerate(cells))
            res[cf] = None if U is None else {i: U[:, i] for i in range(3)}
    return res


def orthogonal_plane_cfs(vertices, planes):
    """vertices: (n,3) float array, vertices of a convex polyhedron O (object frame; all are
    true vertices).  planes: list of (normal, offset) pairs, each a half-space solid
    {x : normal.x <= offset} with unit normal; the normals are MUTUALLY ORTHOGONAL
    (1, 2 or 3 planes).  Returns the set of all geometrically valid non-empty primitive
    contact formations (CFs): frozensets of (primitive_frozenset, plane_index).

    Method (see module docstring for the proofs): one plane -> every primitive; two
    planes -> exact M-sign test on the generators of the two normal cones; three planes ->
    exhaustive slicing of orthonormal frames led by a face/edge cell (critical angles in
    closed form) plus the boundary reduction for vertex-vertex-vertex triples."""
    return set(orthogonal_plane_cfs_with_witnesses(vertices, planes))


# ---------------------------------------------------------------------- verification helpers
def cf_of_rotation(fan, R, normals):
    """CF (all planes touched) realised by rotation R: plane i -> support set of R^T(-n_i)."""
    return frozenset((fan.cell_of(R.T @ (-np.asarray(n, float))), i)
                     for i, n in enumerate(normals))


def check_witness(fan, cf, witness, normals):
    """Verify an explicit witness frame: orthonormal, proper rotation, exact support sets."""
    idx = sorted(witness)
    U = np.column_stack([witness[i] for i in idx])
    if not np.allclose(U.T @ U, np.eye(len(idx)), atol=1e-9):
        return False
    if len(idx) == 3:
        N = -np.column_stack([normals[i] for i in idx])
        if np.linalg.det(U) * np.linalg.det(N) < 0:
            return False
    got = frozenset((fan.cell_of(witness[i]), i) for i in idx)
    return got == cf


# ---------------------------------------------------------------------- examples
def cuboid(a=0.7, b=0.6, c=1.5):
    return np.array([[x, y, z] for x in (-a / 2, a / 2) for y in (-b / 2, b / 2)
                     for z in (-c / 2, c / 2)])


def triangular_prism(side=1.0, height=0.8):
    tri = [(side * math.cos(t), side * math.sin(t)) for t in
           (math.pi / 2, math.pi / 2 + 2 * math.pi / 3, math.pi / 2 + 4 * math.pi / 3)]
    return np.array([[x, y, z] for z in (0.0, height) for x, y in tri])


FLOOR = (np.array([0.0, 0.0, 1.0]), 0.0)
WALL_X = (np.array([1.0, 0.0, 0.0]), 0.0)
WALL_Y = (np.array([0.0, 1.0, 0.0]), 0.0)


def count_by_planes(cfs):
    out = {}
    for cf in cfs:
        key = tuple(sorted(i for _, i in cf))
        out[key] = out.get(key, 0) + 1
    return out


if __name__ == "__main__":
    import time

    for name, V in (("cuboid", cuboid()), ("prism", triangular_prism())):
        for planes in ([FLOOR], [FLOOR, WALL_X], [FLOOR, WALL_X, WALL_Y]):
            t0 = time.time()
            cfs = orthogonal_plane_cfs(V, planes)
            dt = time.time() - t0
            print(f"{name:7s} {len(planes)} plane(s): {len(cfs):5d} CFs "
                  f"{count_by_planes(cfs)}  ({dt:.2f}s)")
    assert len(orthogonal_plane_cfs(cuboid(), [FLOOR])) == 26
    assert len(orthogonal_plane_cfs(cuboid(), [FLOOR, WALL_X])) == 292
    assert len(orthogonal_plane_cfs(triangular_prism(), [FLOOR])) == 20
    print("self-check OK")
