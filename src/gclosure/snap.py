"""Exact parallels from inexact input (docs/geometry.md, "Snapping").

A mesh file stores its vertices in single precision: a box written as STL at a few metres from the
origin has opposite faces parallel only to ~1e-7, its four parallel edges likewise.  The contact
enumerator decides alignments exactly (a face flat on a floor, an edge parallel to a wall, two
faces on two walls at once); near-parallel features make those decisions fail silently.  So, once,
when a polyhedron is built, its geometry is moved to the nearest one with exact structure:

* directions — the face normals and the edge directions — that are parallel (or anti-parallel)
  within the input's precision form one class and are made exactly parallel;
* classes whose directions are perpendicular within that precision are made exactly perpendicular;
* optionally, classes near a fixed *anchor* direction (the world axes, for environment solids read
  from a mesh) are made exactly parallel to it;
* every vertex stays exactly on the planes of its faces.

The correction is a Gauss–Newton projection with minimum-norm steps on the unknowns (vertices,
face normals, face offsets), in coordinates scaled by the object's size so that millimetres and
metres behave alike.  The tolerance is the precision of the input itself (``near`` of
:meth:`~gclosure.geometry.ConvexObject.from_points`, divided by the length of each feature), so
genuinely distinct directions are never merged.  The result is reported (:class:`Snap`) and shown
by ``gclosure describe``; when the projection does not converge, or would move a vertex by more
than the input's precision, the geometry is left as it was and the report says so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.linalg import lsqr

__all__ = ["Snap", "snap_structure"]

FloatArray = NDArray[np.float64]

#: Classes of directions are formed at this multiple of the directions' expected noise.
_SPREAD = 4.0
#: Converged when every constraint holds to this (unitless: cosines, sines, scaled lengths).
_DONE = 4e-14


@dataclass(frozen=True)
class Snap:
    """What :func:`snap_structure` did to a polyhedron.

    ``classes`` parallel classes of two or more directions, holding ``directions`` face normals
    and edge directions in all; ``right_angles`` pairs of classes made exactly perpendicular;
    ``anchored`` classes made parallel to an anchor direction; ``turn`` the largest change of a
    face normal (radians) and ``move`` the largest vertex displacement (in the input's length
    unit).  ``applied`` is False when the geometry was left unchanged, ``why`` says why.
    """

    classes: int
    directions: int
    right_angles: int
    anchored: int
    turn: float
    move: float
    applied: bool = True
    why: str = ""

    def describe(self) -> str:
        if not self.applied:
            return f"exact structure: not snapped ({self.why})"
        if self.classes == 0 and self.right_angles == 0:
            return "exact structure: no parallel or perpendicular directions to snap"
        s = (f"exact structure: {self.classes} parallel classes ({self.directions} directions), "
             f"{self.right_angles} right angles")
        if self.anchored:
            s += f", {self.anchored} classes on world axes"
        if self.turn == 0 and self.move == 0:
            return s + "; the input had them exactly"
        return s + f"; normals turned by at most {self.turn:.2g} rad, vertices moved by at most " \
                   f"{self.move:.2g}"


def _skew(a: FloatArray) -> FloatArray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


class _Classes:
    """Union–find over direction indices."""

    def __init__(self, n: int) -> None:
        self.root = np.arange(n)

    def find(self, i: int) -> int:
        r = self.root
        while r[i] != i:
            r[i] = r[r[i]]
            i = int(r[i])
        return i

    def join(self, i: int, j: int) -> None:
        a, b = self.find(i), self.find(j)
        if a != b:
            self.root[max(a, b)] = min(a, b)


def snap_structure(verts: FloatArray, on: NDArray[np.bool_], normals: FloatArray, near: float,
                   precision: float, anchors: FloatArray | None = None, iters: int = 12
                   ) -> tuple[FloatArray, FloatArray, FloatArray, Snap]:
    """Vertices, unit face normals and offsets with exact structure, and the report.

    ``verts`` (nv, 3) and ``on`` (nv, nf), the vertex–face incidence of a convex polyhedron;
    ``normals`` (nf, 3) its unit outward face normals; ``near`` the distance within which a
    point lies on a plane (no vertex may move further); ``precision`` the rounding error of one
    input coordinate, as a length: a direction between points a distance ℓ apart is uncertain by
    about precision / ℓ, and directions are merged within a few times that.  ``anchors`` (k, 3):
    unit directions that classes are snapped to when parallel to one within the precision (they
    stay fixed).
    """
    verts = np.asarray(verts, dtype=float)
    normals = np.asarray(normals, dtype=float)
    nv, nf = on.shape
    centre = verts.mean(axis=0)
    size = float(np.ptp(verts, axis=0).max())
    V = (verts - centre) / size
    noise = precision / size
    offsets = np.array([float(np.mean(V[on[:, f]] @ normals[f])) for f in range(nf)])

    # edges: pairs of faces that share two vertices (the edge's end points)
    pair = on.T.astype(np.int64) @ on.astype(np.int64)
    fa, fb = np.nonzero(np.triu(pair >= 2, 1))
    ends = np.array([np.flatnonzero(on[:, a] & on[:, b])[[0, -1]] for a, b in zip(fa, fb)],
                    dtype=np.int64).reshape(-1, 2)
    ne = len(ends)
    anc = np.zeros((0, 3)) if anchors is None else np.asarray(anchors, dtype=float).reshape(-1, 3)

    # directions: face normals, edge vectors, anchors; each with a length that sets its noise
    D = np.vstack([normals, V[ends[:, 1]] - V[ends[:, 0]], anc])
    length = np.empty(len(D))
    for f in range(nf):
        P = V[on[:, f]]
        length[f] = np.linalg.svd(P - P.mean(axis=0), compute_uv=False)[1] / np.sqrt(len(P))
    length[nf:nf + ne] = np.linalg.norm(D[nf:nf + ne], axis=1)
    length[nf + ne:] = np.inf
    U = D / np.linalg.norm(D, axis=1, keepdims=True)
    tau = _SPREAD * noise * (1.0 / length[:, None] + 1.0 / length[None, :])
    sines = np.linalg.norm(np.cross(U[:, None, :], U[None, :, :]), axis=-1)
    uf = _Classes(len(D))
    for i, j in zip(*np.nonzero(np.triu(sines < tau, 1))):
        uf.join(int(i), int(j))
    lab = np.array([uf.find(i) for i in range(len(D))])
    groups = [np.flatnonzero(lab == g) for g in np.unique(lab)]
    if any((g >= nf + ne).sum() > 1 for g in groups):
        return verts, normals, _offsets(verts, on, normals), \
            Snap(0, 0, 0, 0, 0.0, 0.0, False, "two anchor directions fall in one class")
    multi = [g for g in groups if len(g) > 1]
    # a class's reference: its anchor if it has one, else its first member
    heads = [int(g[-1]) if g[-1] >= nf + ne else int(g[0]) for g in groups]
    Hu = U[heads]
    cosines = np.abs(Hu @ Hu.T)
    ht = tau[np.ix_(heads, heads)]
    ortho = [(heads[a], heads[b]) for a, b in zip(*np.nonzero(np.triu(cosines < ht, 1)))
             if not (heads[a] >= nf + ne and heads[b] >= nf + ne)]

    nvx, nnx = 3 * nv, 3 * nf
    ncol = nvx + nnx + nf

    def rows_of(k: int) -> tuple[list[int], list[float], list[int]]:
        """Sparse (3, ncol) map from the unknowns to direction k: (row, value, column)."""
        if k < nf:
            return [0, 1, 2], [1.0, 1.0, 1.0], [nvx + 3 * k + c for c in range(3)]
        i, j = ends[k - nf]
        return ([0, 1, 2, 0, 1, 2], [1.0, 1.0, 1.0, -1.0, -1.0, -1.0],
                [3 * j, 3 * j + 1, 3 * j + 2, 3 * i, 3 * i + 1, 3 * i + 2])

    def direction(k: int, X: FloatArray) -> FloatArray:
        if k >= nf + ne:
            return anc[k - nf - ne]
        if k < nf:
            return X[nvx + 3 * k:nvx + 3 * k + 3]
        i, j = ends[k - nf]
        return X[3 * j:3 * j + 3] - X[3 * i:3 * i + 3]

    inc_v, inc_f = np.nonzero(on)
    X = np.concatenate([V.ravel(), normals.ravel(), offsets])
    err = np.inf
    for _ in range(iters):
        Vx, Nx, dx = X[:nvx].reshape(nv, 3), X[nvx:nvx + nnx].reshape(nf, 3), X[nvx + nnx:]
        R: list[FloatArray] = []
        rr: list[NDArray[np.int64]] = []
        cc: list[NDArray[np.int64]] = []
        vv: list[FloatArray] = []
        row = 0
        # vertices on their faces' planes: n_f · v − d_f = 0
        m = len(inc_v)
        R.append((Nx[inc_f] * Vx[inc_v]).sum(axis=1) - dx[inc_f])
        ri = np.arange(m) + row
        for c in range(3):
            rr += [ri, ri]
            cc += [3 * inc_v + c, nvx + 3 * inc_f + c]
            vv += [Nx[inc_f, c], Vx[inc_v, c]]
        rr.append(ri)
        cc.append(nvx + nnx + inc_f)
        vv.append(-np.ones(m))
        row += m
        # unit normals: (|n|² − 1) / 2 = 0
        R.append(0.5 * ((Nx * Nx).sum(axis=1) - 1.0))
        ri = np.arange(nf) + row
        for c in range(3):
            rr.append(ri)
            cc.append(nvx + 3 * np.arange(nf) + c)
            vv.append(Nx[:, c])
        row += nf

        def add(res: FloatArray, ks: list[int],
                coef: list[FloatArray]) -> None:
            """Rows d(res)/dX = Σ coef_k · (map of direction k)."""
            nonlocal row
            R.append(res)
            n = len(res)
            for k, C in zip(ks, coef):
                if k >= nf + ne:
                    continue  # anchors are constants
                r3, v3, c3 = rows_of(k)
                for r, v, col in zip(r3, v3, c3):
                    rr.append(np.arange(n) + row)
                    cc.append(np.full(n, col))
                    vv.append(C[:, r] * v)
            row += n

        for gi, g in enumerate(groups):
            if len(g) < 2:
                continue
            h = heads[gi]
            a0 = direction(h, X)
            l0 = np.linalg.norm(a0)
            for k in g:
                if k == h:
                    continue
                ak = direction(int(k), X)
                lk = np.linalg.norm(ak)
                s = 1.0 / (l0 * lk)
                # r = (a_k × a_0) s;  dr = (−[a_0]× da_k + [a_k]× da_0) s
                add(np.cross(ak, a0) * s, [int(k), h],
                    [-_skew(a0) * s, _skew(ak) * s])
        for a, b in ortho:
            va, vb = direction(a, X), direction(b, X)
            s = 1.0 / (np.linalg.norm(va) * np.linalg.norm(vb))
            add(np.array([va @ vb * s]), [a, b], [vb[None] * s, va[None] * s])
        res = np.concatenate(R)
        last, err = err, float(np.abs(res).max())
        if err < _DONE or err > 0.5 * last:  # converged, or stalled: inconsistent constraints
            break
        J = coo_matrix((np.concatenate(vv), (np.concatenate(rr), np.concatenate(cc))),
                       shape=(row, ncol))
        # LSQR from zero converges to the minimum-norm least-squares step
        step = lsqr(J.tocsr(), -res, atol=1e-15, btol=1e-15, iter_lim=2000)[0]
        X = X + step

    n_dir = sum(len(g) for g in multi) - sum(int((g >= nf + ne).sum()) for g in multi)
    n_anc = sum(1 for g in multi if g[-1] >= nf + ne)
    if not err < _DONE:
        return verts, normals, _offsets(verts, on, normals), Snap(
            len(multi), n_dir, len(ortho), n_anc, 0.0, 0.0, False,
            f"the projection did not converge (residual {err:.1e})")
    Vs = X[:nvx].reshape(nv, 3) * size + centre
    Ns = X[nvx:nvx + nnx].reshape(nf, 3)
    Ns = Ns / np.linalg.norm(Ns, axis=1, keepdims=True)
    move = float(np.linalg.norm(Vs - verts, axis=1).max())
    turn = float(np.arccos(np.clip((Ns * normals).sum(axis=1), -1.0, 1.0)).max())
    ds = _offsets(Vs, on, Ns)
    inside = Vs @ Ns.T - ds  # (nv, nf): 0 on incident faces, clearly negative elsewhere
    if move > 4 * near or not (inside[~on] < -near).all():
        return verts, normals, _offsets(verts, on, normals), Snap(
            len(multi), n_dir, len(ortho), n_anc, turn, move, False,
            f"it would move a vertex by {move:.2g}, more than the input's precision {near:.2g}")
    return Vs, Ns, ds, Snap(len(multi), n_dir, len(ortho), n_anc, turn, move)


def _offsets(verts: FloatArray, on: NDArray[np.bool_], normals: FloatArray) -> FloatArray:
    return np.array([float(np.mean(verts[on[:, f]] @ normals[f])) for f in range(on.shape[1])])
