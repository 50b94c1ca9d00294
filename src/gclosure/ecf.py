"""Environment contact formations: complete enumeration with witness poses (method.md §3).

How completeness is reached (the full argument is in ``docs/ecf.md``):

* **Orientation.**  Which object primitive meets which environment primitive changes with the
  orientation R only where R crosses one of finitely many *alignment surfaces* in SO(3):
  ``(R d_e)·n_F = 0`` (object edge e parallel to environment face F) and ``(R n_f)·d_E = 0``
  (object face f parallel to environment edge E); face–face contact is two such conditions.  These
  surfaces cut SO(3) into cells of dimension 3, 2, 1 and 0.  Face–face and edge–face contacts live
  in the lower-dimensional cells, which random orientations never hit, so the enumerator
  *constructs* orientations on them: it projects starting rotations onto every single surface,
  every pair and every triple of surfaces by Gauss–Newton on SO(3), keeps the exact solutions, and
  steps off every solution into each neighbouring cell.
* **Translation.**  At a fixed orientation, the translations where the object touches solid S
  without penetrating it form the boundary of the configuration obstacle CO_S = S ⊕ (−R·O), a
  convex polyhedron.  Each facet of CO_S is one principal contact (a, b); its plane is known in
  closed form from the separating direction (an S face normal, an object face normal, or the
  cross product of an S edge and an object edge).  A contact formation at that orientation is a
  cell of the arrangement of these planes that lies on at least one obstacle's boundary and inside
  none; the enumerator visits every cell of every dimension on those planes (vertices, the
  segments of every line, points beside every segment on either plane) and classifies it exactly
  from the sign vector.
* **Check.**  Every witness pose is re-checked by :func:`pose_cf`, which computes the contact set
  geometrically (separating axes and polygon clipping), independently of the sign-vector
  classification.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from .contacts import CF, EMPTY, PC
from .geometry import ConvexObject, EnvFeature, Environment
from .scene import (PC_TYPES, Pose, Scene, alignments, contact_planes_many,
                    exposed_index, in_edge_cone, is_clear, pose_cf, pose_cf_many)
from .so3 import project_rotations
from .tolerances import TOL

__all__ = [
    "ECFEnumeration",
    "EnumerationSettings",
    "enumerate_ecfs",
    "settle_pose",
    "settle_poses",
    "split_states",
]

FloatArray = NDArray[np.float64]
_TINY = np.finfo(float).tiny  # guards divisions by a norm that may be zero


@dataclass(frozen=True)
class EnumerationSettings:
    """How hard the enumerator looks.  The defaults reach every cell on the shipped scenarios
    (see tests/test_ecf.py); larger values only add witnesses."""

    seed: int = 0
    generic: int = 256          # random orientations (3-D cells)
    # projections onto each alignment surface (2-D cells).  Contacts with two solids carve
    # small metric regions out of these cells (an edge on the floor while another edge crosses
    # the step's edge), so they are sampled densely.
    per_surface: int = 400
    per_curve: int = 24         # projections onto each pair of surfaces (1-D cells)
    walk: bool = True           # walk every closed piece of every curve, and the tilt slabs ...
    trace_step: float = 0.03    # ... in steps of this many radians
    witnesses: int = 8          # witness poses kept per primitive CF
    # step sizes (radians) off each constraint solution into the neighbouring cells: the
    # smallest reaches the cells next to it, the larger ones change the object's extents enough
    # to meet the metric conditions of contacts with several solids
    radii: tuple[float, ...] = (1e-3,)


@dataclass
class ECFEnumeration:
    """The result of :func:`enumerate_ecfs`: primitive CFs with witness poses."""

    obj: ConvexObject
    env: Environment
    witnesses: dict[CF, list[Pose]]
    orientations: int = 0
    cells: int = 0
    settings: EnumerationSettings = field(default_factory=EnumerationSettings)
    #: results derived from this enumeration alone (e.g. the GCR graph per seed); see memo
    _memo: dict[Any, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    def memo(self, key: Any, build: Callable[[], Any]) -> Any:
        """``build()``, computed once per ``key`` for this enumeration (callers treat the value
        as read-only): how later stages keep what depends on the enumeration only."""
        if key not in self._memo:
            self._memo[key] = build()
        return self._memo[key]

    @property
    def primitive_cfs(self) -> list[CF]:
        """Non-empty geometrically valid primitive CFs, in canonical order."""
        return sorted(self.witnesses, key=CF.sort_key)

    def ecfs(self) -> list[CF]:
        """All ECFs: every primitive CF split into static/dynamic states, and ∅ (first)."""
        out = [EMPTY]
        for cf in self.primitive_cfs:
            out.extend(split_states(cf, self.env))
        return out

    def count_ecfs(self) -> int:
        n = 1
        for cf in self.witnesses:
            k = 1
            for pc in cf:
                k *= 2 if self.env.feature(pc.other).mu > 0 else 1
            n += k
        return n

    def sample_poses(self, cf: CF, n: int, rng: np.random.Generator,
                     spread: float = 0.05) -> list[Pose]:
        """Draw up to ``n`` further poses of primitive CF ``cf`` by walking from its witnesses
        inside the CF's stratum (orientation constraints kept exactly, contacts re-solved), each
        re-checked by :func:`pose_cf`.  ∅ gets random free poses."""
        cf = cf.primitive()
        if not cf:
            return _free_poses(self.obj, self.env, n, rng)
        base = self.witnesses.get(cf)
        if not base:
            raise KeyError(f"{cf} is not a geometrically valid contact formation")
        ctx = Scene(self.obj, self.env)
        out: list[Pose] = []
        tries = 0
        while len(out) < n and tries < 20 * n + 20:
            tries += 1
            w = base[int(rng.integers(len(base)))]
            p = _perturb_in_stratum(ctx, cf, w, rng, spread)
            if p is not None:
                out.append(p)
        return out

    def draw_poses(self, cf: CF, n: int, rng: np.random.Generator,
                   spread: float = 1.0) -> list[Pose]:
        """The poses of primitive CF ``cf`` among ``n`` perturbations of its witnesses drawn at
        once (as :meth:`sample_poses` draws one: a witness, a turn and a shift of ``spread``),
        settled in one batch (:func:`settle_poses`, without the clearing program) and kept when
        :func:`pose_cf` gives ``cf``: fewer than ``n``, and much cheaper per pose at a large
        spread, where most perturbations leave the stratum."""
        cf = cf.primitive()
        base = self.witnesses.get(cf)
        if not base or not cf:
            return []
        ctx = Scene(self.obj, self.env)
        k = rng.integers(len(base), size=n)
        Rs = np.array([base[i].rotation for i in k]) @ \
            Rotation.from_rotvec(rng.normal(size=(n, 3)) * spread).as_matrix()
        ts = np.array([base[i].translation for i in k]) + \
            rng.normal(size=(n, 3)) * spread * ctx.scale
        return [p for p in settle_poses(ctx, cf, Rs, ts, clear=False) if p is not None]


def split_states(cf: CF, env: Environment) -> list[CF]:
    """All ECFs isogenous to primitive CF ``cf``: each PC on a face with friction becomes static or
    dynamic, on a frictionless one dynamic only (paper §3.1)."""
    pcs = cf.sorted()
    options = [("st", "dn") if env.feature(pc.other).mu > 0 else ("dn",) for pc in pcs]
    return [CF(pc.with_state(s) for pc, s in zip(pcs, combo))
            for combo in itertools.product(*options)]


# ============================================================================ scene data


def _unique_dirs(D: FloatArray, tol: float = TOL.same_axis) -> FloatArray:
    out: list[FloatArray] = []
    for d in D:
        d = d / np.linalg.norm(d)
        if all(abs(abs(float(d @ e)) - 1) > tol for e in out):
            out.append(d)
    return np.array(out).reshape(-1, 3)


# ============================================================================ orientations


def _dedupe_rotations(R: FloatArray, tol: float = TOL.rotation_group) -> FloatArray:
    if len(R) == 0:
        return R
    key = np.round(R.reshape(len(R), 9) / tol).astype(np.int64)
    _, idx = np.unique(key, axis=0, return_index=True)
    return R[np.sort(idx)]


@dataclass
class _Circles:
    """Alignment surfaces ``w·(R d) = 0`` with the structure used to prune their combinations."""

    W: FloatArray                 # (nc,3) world directions
    D: FloatArray                 # (nc,3) object directions
    group: NDArray[np.int64]      # circles with the same world direction share a group
    kind: list[str]               # "face": w is an environment face normal, d an object edge
                                  # direction; "edge": w an environment edge, d an object normal
    dfaces: list[frozenset[int]]  # for "face" circles: object faces having an edge along d

    def pairs(self) -> list[tuple[int, int]]:
        """Pairs whose curve can matter: different world directions, or two edge directions of
        one object face against the same environment face (that face lying flat on it)."""
        out = []
        for i, j in itertools.combinations(range(len(self.W)), 2):
            if self.group[i] != self.group[j] or self.kind[i] == "face" and self.dfaces[i] & self.dfaces[j]:
                out.append((i, j))
        return out


def _alignment_circles(ctx: Scene) -> _Circles:
    """The alignment surfaces (w, d): rotations with ``w·(R d) = 0``."""
    env = ctx.env
    WF = _unique_dirs(np.array([s.A[k] for s in env.solids for k in range(len(s.b))]))
    edges = [f for f in env.features.values() if f.kind == "edge"]
    WE = _unique_dirs(np.array([f.direction for f in edges])) if edges else np.zeros((0, 3))
    DE = _unique_dirs(ctx.E)
    DF = _unique_dirs(ctx.FN)
    faces_of_dir = []
    for d in DE:
        fs: set[int] = set()
        for e in range(len(ctx.E)):
            if abs(abs(float(ctx.E[e] @ d)) - 1) < TOL.same_axis:
                fs.update(ctx.obj.edge_faces[e])
        faces_of_dir.append(frozenset(fs))
    W, D, group, kind, dfaces = [], [], [], [], []
    worlds: list[FloatArray] = []

    def gid(w: FloatArray) -> int:
        for i, v in enumerate(worlds):
            if abs(abs(float(w @ v)) - 1) < TOL.same_axis:
                return i
        worlds.append(w)
        return len(worlds) - 1

    for w in WF:
        g = gid(w)
        for d, fd in zip(DE, faces_of_dir):
            W.append(w)
            D.append(d)
            group.append(g)
            kind.append("face")
            dfaces.append(fd)
    for w in WE:
        g = gid(w)
        for d in DF:
            if any(group[i] == g and abs(abs(float(D[i] @ d)) - 1) < TOL.same_axis for i in range(len(W))):
                continue
            W.append(w)
            D.append(d)
            group.append(g)
            kind.append("edge")
            dfaces.append(frozenset())
    return _Circles(np.array(W).reshape(-1, 3), np.array(D).reshape(-1, 3),
                    np.array(group, dtype=np.int64), kind, dfaces)


def _frame(a: FloatArray, b: FloatArray) -> FloatArray:
    """Right-handed orthonormal frames (..,3,3) with first column a and b in the first plane."""
    e1 = a / np.linalg.norm(a, axis=-1, keepdims=True)
    e2 = b - np.sum(b * e1, axis=-1, keepdims=True) * e1
    e2 = e2 / np.maximum(np.linalg.norm(e2, axis=-1, keepdims=True), _TINY)
    return np.stack([e1, e2, np.cross(e1, e2)], axis=-1)


def _rotation_from(w1: FloatArray, w2: FloatArray, q1: FloatArray, q2: FloatArray) -> FloatArray:
    """The rotation R with R^T w1 = q1 and R^T w2 = q2 (given q1·q2 = w1·w2)."""
    return _frame(w1, w2) @ np.swapaxes(_frame(q1, q2), -1, -2)


def _sphere_line(q: FloatArray, c: FloatArray, d: FloatArray
                 ) -> tuple[FloatArray, FloatArray, NDArray[np.bool_]]:
    """The unit vectors x with x·q = c and x·d = 0 (q, d unit; broadcast): two branches and a
    mask of where they exist."""
    qd = np.sum(q * d, axis=-1)
    det = 1 - qd**2
    ok = det > TOL.degenerate
    det = np.where(ok, det, 1.0)
    alpha = c / det
    beta = -c * qd / det
    x0 = alpha[..., None] * q + beta[..., None] * d
    m = np.cross(q, d)
    m = m / np.maximum(np.linalg.norm(m, axis=-1, keepdims=True), _TINY)
    r2 = 1 - np.sum(x0 * x0, axis=-1)
    ok &= r2 >= 0
    tau = np.sqrt(np.maximum(r2, 0))[..., None]
    return x0 + tau * m, x0 - tau * m, ok


def _point_solutions(C: _Circles, grid: int = 720) -> tuple[FloatArray, list[tuple[int, ...]]]:
    """Every rotation on three alignment surfaces at once (0-D cells), found in closed form or by
    bracketing the roots of a one-parameter function — not by random starts, which miss some."""
    Rs: list[FloatArray] = []
    subs: list[tuple[int, ...]] = []
    groups = sorted(set(C.group.tolist()))
    by_group = {g: np.flatnonzero(C.group == g) for g in groups}
    pairs = C.pairs()
    # (b) a face lying flat (two circles of one world direction) plus a third circle elsewhere
    for i, j in pairs:
        if C.group[i] != C.group[j]:
            continue
        w1 = C.W[i]
        n = np.cross(C.D[i], C.D[j])
        n /= np.linalg.norm(n)
        others = np.flatnonzero(C.group != C.group[i])
        if len(others) == 0:
            continue
        for sgn in (1.0, -1.0):
            q1 = np.broadcast_to(sgn * n, (len(others), 3))
            w3 = C.W[others]
            xa, xb, ok = _sphere_line(q1, w3 @ w1, C.D[others])
            for x in (xa, xb):
                good = ok & (np.linalg.norm(np.cross(np.broadcast_to(w1, w3.shape), w3), axis=1)
                             > TOL.parallel)
                if good.any():
                    R = _rotation_from(np.broadcast_to(w1, w3[good].shape), w3[good], q1[good],
                                       x[good])
                    Rs.append(R)
                    subs.extend((i, j, int(k)) for k in others[good])
    # (a) three circles of three different world directions
    if len(groups) >= 3:
        ph = np.linspace(0, 2 * np.pi, grid + 1)
        for g1, g2, g3 in itertools.combinations(groups, 3):
            I = np.array(list(itertools.product(by_group[g1], by_group[g2], by_group[g3])))
            w1, w2, w3 = C.W[I[:, 0]][0], C.W[I[:, 1]][0], C.W[I[:, 2]][0]
            d1, d2, d3 = C.D[I[:, 0]], C.D[I[:, 1]], C.D[I[:, 2]]
            a1 = np.cross(d1, np.where(np.abs(d1[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
            a1 /= np.linalg.norm(a1, axis=1, keepdims=True)
            b1 = np.cross(d1, a1)

            def g_of(phi: FloatArray, branch: int, rows: NDArray[np.int64] | slice = slice(None)):
                q1 = np.cos(phi)[..., None] * a1[rows, None] + np.sin(phi)[..., None] * b1[rows, None]
                xa, xb, ok = _sphere_line(q1, np.full(q1.shape[:-1], w1 @ w2),
                                          d2[rows, None])
                q2 = xa if branch == 0 else xb
                Fw = _frame(w1, w2)
                Fq = _frame(q1, q2)
                q3 = Fq @ (Fw.T @ w3)
                return np.sum(q3 * d3[rows, None], axis=-1), ok, q1, q2

            P = np.broadcast_to(ph, (len(I), grid + 1))
            for br in (0, 1):
                gv, ok, _, _ = g_of(P, br)
                # a third constraint that holds along the whole curve adds no point: skip it
                ident = np.all(np.where(ok, np.abs(gv), 0.0) < TOL.curve_identity, axis=1)
                gv = np.where(np.abs(gv) < TOL.grid_zero, TOL.grid_zero, gv)  # grid hits count once
                s = np.sign(gv)
                brk = ok[:, :-1] & ok[:, 1:] & (s[:, :-1] * s[:, 1:] < 0) & ~ident[:, None]
                r, k = np.nonzero(brk)
                if len(r) == 0:
                    continue
                lo, hi = ph[k], ph[k + 1]
                glo, _, _, _ = g_of(lo[:, None], br, r)
                glo = glo[:, 0]
                for _ in range(50):
                    mid = 0.5 * (lo + hi)
                    gm, okm, _, _ = g_of(mid[:, None], br, r)
                    gm = gm[:, 0]
                    left = np.sign(gm) == np.sign(glo)
                    lo = np.where(left, mid, lo)
                    glo = np.where(left, gm, glo)
                    hi = np.where(left, hi, mid)
                _, okf, q1, q2 = g_of(lo[:, None], br, r)
                keep = okf[:, 0]
                R = _rotation_from(w1, w2, q1[keep, 0], q2[keep, 0])
                Rs.append(R)
                subs.extend(tuple(int(v) for v in I[rr]) for rr in r[keep])
    if not Rs:
        return np.zeros((0, 3, 3)), []
    R = np.concatenate(Rs)
    idx = np.array(subs)
    R, res = project_rotations(R, C.W[idx], C.D[idx])
    ok = res < TOL.align_accept
    return R[ok], [subs[i] for i in np.flatnonzero(ok)]


def _orientations(ctx: Scene, st: EnumerationSettings, workers: int = 1) -> FloatArray:
    """The orientations the enumerator analyses (docs/ecf.md): random ones on every alignment
    surface and curve and beside them, walks of the curves of two world directions, every point
    solution of three alignments and the cells around it, and the tilt slabs.  With ``workers``
    > 1 the walks (in parts of the starts) and the point solutions run in that many forked
    processes; the orientations, and their order, are the same for any number."""
    rng = np.random.default_rng(st.seed)
    C = _alignment_circles(ctx)
    Wc, Dc = C.W, C.D
    nc = len(Wc)
    out = [Rotation.random(st.generic, random_state=rng).as_matrix()] if st.generic else []
    radii = st.radii

    def run(subsets: Sequence[tuple[int, ...]], starts: int) -> tuple[FloatArray, list]:
        if not subsets:
            return np.zeros((0, 3, 3)), []
        idx = np.repeat(np.array(subsets), starts, axis=0)
        R0 = Rotation.random(len(idx), random_state=rng).as_matrix()
        R, res = project_rotations(R0, Wc[idx], Dc[idx])
        ok = res < TOL.align_accept
        return R[ok], [tuple(r) for r in idx[ok]]

    # The budget is spread over the surfaces and curves; many-faced objects get fewer samples
    # per surface, never fewer than the floors below.
    pairs = C.pairs()
    per_surface = max(st.per_surface * 9 // max(nc, 9), 60)
    per_curve = max(st.per_curve * 36 // max(len(pairs), 36), 4)
    # 2-D cells: each surface, and both sides of it
    R2, sub2 = run([(i,) for i in range(nc)], per_surface)
    out.append(R2)
    out.extend(_offsets(R2, sub2, Wc, Dc, e) for e in radii)
    # 1-D cells: each pair of surfaces, and the cells around the curve
    R1, sub1 = run(pairs, per_curve)
    out.append(R1)
    out.extend(_offsets(R1, sub1, Wc, Dc, e) for e in radii)
    # Curves of two different world directions carry contacts with two solids, whose metric
    # conditions (a vertex on the riser below the step's height) cut short arcs out of them, and
    # a face flat on a facet turns about the facet's normal.  Every closed piece of every such
    # curve is walked from a constructed start until it is back there, and a step that changes
    # the sign of two or more event functions (alignments, metric levels) is split until every
    # arc between consecutive events holds an orientation.
    cross = [p for p in pairs if C.group[p[0]] != C.group[p[1]]]
    events = _Events(ctx, C)
    cs, csub = _curve_starts(C, cross)
    fs, fsub = _flat_starts(ctx, C, pairs)
    starts, ssub = np.concatenate([cs, fs]), np.concatenate([csub, fsub])
    walk = bool(st.walk and len(starts))
    points = None
    if walk and workers > 1 and len(starts) >= _PARALLEL_WALKERS:
        # the walks in parts, beside the point solutions
        from .parallel import map_chunks

        n = workers
        parts = [(i * len(starts) // n, (i + 1) * len(starts) // n) for i in range(n)]
        parts = [(lo, hi) for lo, hi in parts if hi > lo]
        n = len(parts)
        done: dict[int, Any] = {}
        for got in map_chunks(_trace_job, (C, events, starts, ssub, st.trace_step, parts),
                              [[n]] + [[i] for i in range(n)], workers=workers):
            done.update(got)
        points = done[n]
        Rw, subw, Rx, subx = _merge_walks(parts, [done[i] for i in range(n)])
    elif walk:
        Rw, subw, Rx, subx = _trace(starts, ssub, Wc, Dc, st.trace_step, _LOOP_CAP, events)
    if walk:
        # a walk's orientation where neither alignment is realised is a generic one
        out.append(Rw[_realised(ctx, C, Rw, subw).sum(axis=1) >= _TRACE_REALISED])
        out.append(Rx[_realised(ctx, C, Rx, subx).sum(axis=1) >= _TRACE_REALISED])
    # 0-D cells: every solution of every triple, and every cell around each
    R0, sub0 = points if points is not None else _point_solutions(C)
    if len(R0):
        key = np.round(R0.reshape(len(R0), 9) / TOL.rotation_group).astype(np.int64)
        _, first = np.unique(np.column_stack([key, np.array(sub0)]), axis=0, return_index=True)
        first = np.sort(first)
        R0 = R0[first]
        sub0 = [sub0[i] for i in first]
        out.append(_dedupe_rotations(R0))
        # the cells around a point are cells of the contact arrangement only where all three
        # of its alignments are realised; elsewhere the point lies inside a curve or surface
        # whose cells are sampled on their own
        real = _realised(ctx, C, R0, np.array(sub0)).all(axis=1)
        R0 = R0[real]
        sub0 = [sub0[i] for i in np.flatnonzero(real)]
        out.extend(_offsets(R0, sub0, Wc, Dc, e) for e in radii)
    # 2-D cells cut by metric levels: an edge flat on a facet, tilted between two levels
    if st.walk:
        out.append(_tilt_slabs(ctx, C, events, st.trace_step))
    Rs = np.concatenate([r for r in out if len(r)])
    # No near misses: every alignment must hold exactly or clearly fail.  An orientation a hair's
    # breadth from an alignment would be classified inconsistently by the contact tolerance.
    if nc:
        G = np.abs(np.einsum("ci,nij,cj->nc", Wc, Rs, Dc))
        clean = ((G < TOL.align_accept) | (G > TOL.align_off)).all(axis=1)
        Rs = Rs[clean]
    return _dedupe_rotations(Rs, TOL.rotation_same)


def _curve_starts(C: _Circles, pairs: list[tuple[int, int]], grid: int = 720
                  ) -> tuple[FloatArray, NDArray[np.int64]]:
    """An orientation on every connected piece of every curve of two alignments of different
    world directions (random projections land on the larger pieces only).  With q1 = R^T w1 on
    the great circle perpendicular to d1 (angle phi), q2 = R^T w2 has two closed-form branches
    where they exist; each run of grid angles where a branch exists is a piece, started at its
    middle."""
    Rs: list[FloatArray] = []
    subs: list[tuple[int, int]] = []
    ph = np.linspace(0, 2 * np.pi, grid, endpoint=False)
    for i, j in pairs:
        if C.group[i] == C.group[j]:
            continue
        w1, w2, d1, d2 = C.W[i], C.W[j], C.D[i], C.D[j]
        a1 = np.cross(d1, [1.0, 0, 0] if abs(d1[0]) < 0.9 else [0, 1.0, 0])
        a1 /= np.linalg.norm(a1)
        b1 = np.cross(d1, a1)
        q1 = np.cos(ph)[:, None] * a1 + np.sin(ph)[:, None] * b1
        xa, xb, ok = _sphere_line(q1, np.full(grid, float(w1 @ w2)), np.broadcast_to(d2, q1.shape))
        if not ok.any():
            continue
        if ok.all():
            mids = [0]
        else:
            k0 = int(np.flatnonzero(~ok)[0])  # roll so that no run wraps around
            okr = np.roll(ok, -k0)
            edges = np.diff(np.concatenate([[0], okr.astype(np.int64), [0]]))
            starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
            mids = [int((k0 + (a + b - 1) // 2) % grid) for a, b in zip(starts, ends)]
        for x in (xa, xb):
            for m in mids:
                Rs.append(_rotation_from(w1, w2, q1[m], x[m]))
                subs.append((i, j))
    if not Rs:
        return np.zeros((0, 3, 3)), np.zeros((0, 2), dtype=np.int64)
    idx = np.array(subs, dtype=np.int64)
    R, res = project_rotations(np.array(Rs), C.W[idx], C.D[idx])
    ok = res < TOL.align_accept
    return R[ok], idx[ok]


_LOOP_CAP = 8 * np.pi  # the longest closed piece walked (the irregular step's: 6.2 to 12.2 rad)


def _tilt_slabs(ctx: Scene, C: _Circles, events: _Events, step: float) -> FloatArray:
    """Orientations on every metric cell of the surfaces of an edge flat on a facet.

    With edge e lying on a facet of outward normal w, the object's tilt about e is the angle phi
    of q = R^T(-w) on e's normal cone (the arc between its two faces' normals), and the turn
    theta about w is free.  A vertex's height above e depends on phi only, so the levels cut
    that arc at closed-form angles; between consecutive ones (a slab) the heights are fixed and
    the cells differ in theta.  Each slab's middle tilt is turned through a full circle in steps
    of ``step``, split at events as the walks are."""
    if not len(events.Lc):
        return np.zeros((0, 3, 3))
    out: list[FloatArray] = []
    ev = np.asarray(ctx.obj.edge_vertices, dtype=np.int64).reshape(-1, 2)
    th = np.arange(0.0, 2 * np.pi, step)
    for ws in np.unique(np.round(events.LW, 12), axis=0):
        cs = events.Lc[np.all(np.abs(events.LW - ws) < TOL.same_axis, axis=1)]
        for e in range(len(ev)):
            f1, f2 = sorted(ctx.obj.edge_faces[e])
            n1, n2 = ctx.FN[f1], ctx.FN[f2]
            alpha = float(np.arccos(np.clip(n1 @ n2, -1.0, 1.0)))
            if alpha < TOL.realised_angle:
                continue
            # q(phi) = (sin(alpha - phi) n1 + sin(phi) n2) / sin(alpha) = A cos(phi) + B sin(phi)
            A = n1
            B = (n2 - np.cos(alpha) * n1) / np.sin(alpha)
            rel = ctx.V - ctx.V[ev[e, 0]]
            a, b = rel @ A, rel @ B
            r = np.hypot(a, b)
            base = np.arctan2(b, a)
            roots = []
            for c in cs:  # q·(v - v_a) = -c: a cos(phi) + b sin(phi) = -c
                ok = r > abs(c)
                off = np.arccos(np.clip(-c / np.maximum(r, _TINY), -1.0, 1.0))
                for phi in np.concatenate([base[ok] + off[ok], base[ok] - off[ok]]):
                    phi = float(np.mod(phi, 2 * np.pi))
                    if TOL.realised_angle < phi < alpha - TOL.realised_angle:
                        roots.append(phi)
            if not roots:
                continue
            cuts = np.unique(np.concatenate([[0.0, alpha], roots]))
            for phi in 0.5 * (cuts[:-1] + cuts[1:]):
                q = A * np.cos(phi) + B * np.sin(phi)
                R0 = Rotation.align_vectors(-ws[None], q[None])[0].as_matrix()
                Rs = Rotation.from_rotvec(th[:, None] * ws).as_matrix() @ R0
                out.append(Rs)
                out.append(_split_circle(R0, ws, th, step, events))
    return np.concatenate(out) if out else np.zeros((0, 3, 3))


def _split_circle(R0: FloatArray, w: FloatArray, th: FloatArray, step: float, events: _Events
                  ) -> FloatArray:
    """The points that split the steps of the circle ``Rot(w, theta) R0`` (angles ``th``, one
    step apart) changing the sign of two or more relevant event functions, by bisection in
    theta, until each piece holds at most one change."""
    rot = (lambda t: Rotation.from_rotvec(np.asarray(t)[:, None] * w).as_matrix() @ R0)
    Rs = rot(th)
    f = events(Rs)
    nxt = np.roll(np.arange(len(th)), -1)
    many = np.flatnonzero(_changes(f, f[nxt]) >= 2)
    if not len(many):
        return np.zeros((0, 3, 3))
    mask = events.relevant(Rs[many], Rs[nxt[many]], step)
    sel = _changes(f[many], f[nxt[many]], mask) >= 2
    many, mask = many[sel], mask[sel]
    lo, hi = th[many], th[many] + step
    flo, fhi, out = f[many], f[nxt[many]], []
    while len(lo):
        mid = 0.5 * (lo + hi)
        Rm = rot(mid)
        out.append(Rm)
        fm = events(Rm)
        wide = (hi - lo) > 2 * TOL.event_resolution
        left = wide & (_changes(flo, fm, mask) >= 2)
        right = wide & (_changes(fm, fhi, mask) >= 2)
        lo, hi = np.concatenate([lo[left], mid[right]]), np.concatenate([mid[left], hi[right]])
        flo, fhi = np.concatenate([flo[left], fm[right]]), np.concatenate([fm[left], fhi[right]])
        mask = np.concatenate([mask[left], mask[right]])
    return np.concatenate(out) if out else np.zeros((0, 3, 3))


def _flat_starts(ctx: Scene, C: _Circles, pairs: list[tuple[int, int]]
                 ) -> tuple[FloatArray, NDArray[np.int64]]:
    """One orientation per (object face, environment facet direction) with the face lying flat
    on the facet (outward normal onto the facet's negated normal), and the circle pair it is on."""
    Rs, subs = [], []
    for i, j in pairs:
        if C.group[i] != C.group[j] or C.kind[i] != "face":
            continue
        w = C.W[i]
        for f in sorted(C.dfaces[i] & C.dfaces[j]):
            for sgn in (1.0, -1.0):  # the facet direction is unsigned: either face of it
                R, _ = Rotation.align_vectors(-sgn * w[None], ctx.FN[f][None])
                Rs.append(R.as_matrix())
                subs.append((i, j))
    if not Rs:
        return np.zeros((0, 3, 3)), np.zeros((0, 2), dtype=np.int64)
    R, res = project_rotations(np.array(Rs), C.W[np.array(subs)], C.D[np.array(subs)])
    ok = res < TOL.align_accept
    return R[ok], np.array(subs, dtype=np.int64)[ok]


_TRACE_REALISED = 1  # a walk's orientation is kept where at least this many alignments hold


def _realised(ctx: Scene, C: _Circles, R: FloatArray, subs: NDArray[np.int64],
              margin: float | None = None) -> NDArray[np.bool_]:
    """(N, k): whether alignment ``subs[n, i]`` is *realised* at orientation ``R[n]``, i.e.
    makes a contact degenerate there (within the loose ``TOL.realised_*`` margins).

    A "face" alignment (object edge direction d parallel to environment faces of normal ±w) is
    realised when an object edge along d is among the object's nearest points to one of those
    faces: then it can lie flat on it.  An "edge" alignment (object face normal d perpendicular
    to environment edges along w) is realised when such a face's outward normal, negated, lies in
    one such edge's normal cone: then the face can rest on the edge.  Elsewhere the alignment
    changes no contact: the configuration obstacles' planes that become parallel there expose
    other features, and nothing is tight along them.  ``margin`` (radians) widens both margins
    to what an orientation that far away could still realise."""
    subs = np.asarray(subs, dtype=np.int64)
    if subs.size == 0:
        return np.zeros((len(R), subs.shape[-1] if subs.ndim == 2 else 0), dtype=bool)
    subs = subs.reshape(len(R), -1)
    out = np.zeros(subs.shape, dtype=bool)
    A = np.concatenate([S.A for S in ctx.env.solids])
    edges = [f for f in ctx.env.features.values() if f.kind == "edge"]
    ev = np.asarray(ctx.obj.edge_vertices, dtype=np.int64).reshape(-1, 2)
    angle = TOL.realised_angle if margin is None else max(TOL.realised_angle, margin)
    slack = (TOL.realised_length if margin is None else max(TOL.realised_length, margin)) * ctx.scale
    # computed once per call for every orientation, shared by the alignments that need them:
    # the object's lowest vertices towards each environment face, and each edge's inverse
    lows: dict[int, NDArray[np.bool_]] = {}
    inverse: dict[int, tuple[FloatArray, FloatArray]] = {}

    def low_towards(k: int) -> NDArray[np.bool_]:
        if k not in lows:
            h = np.einsum("vj,nij,i->nv", ctx.V, R, A[k])  # n·(R v): heights above the face
            lows[k] = h <= h.min(axis=1, keepdims=True) + slack
        return lows[k]

    # the (row, column) entries of each alignment, grouped by one sort (row-major within one)
    flat = subs.ravel()
    order = np.argsort(flat, kind="stable")
    ids, first = np.unique(flat[order], return_index=True)
    for ci, grp in zip(ids, np.split(order, first[1:])):
        rows, pos = np.divmod(grp, subs.shape[1])
        w, d = C.W[ci], C.D[ci]
        hit = np.zeros(len(rows), dtype=bool)
        if C.kind[ci] == "face":
            par = ev[np.abs(ctx.E @ d) > 1 - TOL.same_axis]
            for k in np.flatnonzero(np.abs(A @ w) > 1 - TOL.same_axis):
                low = low_towards(int(k))[rows]
                hit |= (low[:, par[:, 0]] & low[:, par[:, 1]]).any(axis=1)
        else:
            fn = ctx.FN[np.abs(ctx.FN @ d) > 1 - TOL.same_axis]
            mn = -np.einsum("nij,fj->nfi", R[rows], fn)  # the faces' outward normals, negated
            for q, f in enumerate(edges):
                if abs(abs(float(np.dot(np.asarray(f.direction), w))) - 1) > TOL.same_axis:
                    continue
                planes = sorted(f.planes)
                if len(planes) != 2:  # not a two-facet edge: count it as realised
                    hit[:] = True
                    continue
                if q not in inverse:
                    M = ctx.env.solids[f.solid].A[planes].T  # (3,2): the edge's facet normals
                    inverse[q] = (M, np.asarray(np.linalg.pinv(M), dtype=float))
                M, Mp = inverse[q]
                ab = mn @ Mp.T  # (n,nf,2)
                res = np.linalg.norm(ab @ M.T - mn, axis=-1)
                hit |= ((ab.min(axis=-1) > -angle) & (res < angle)).any(axis=1)
        out[rows, pos] = hit
    return out


def _levels(ctx: Scene) -> tuple[FloatArray, FloatArray]:
    """Metric levels (w, c) of contacts with two solids.  When the object rests on a facet of
    solid S (outward normal w, plane w·x = b), a feature of another solid on which w·x is
    constant (a vertex, an edge perpendicular to w, a facet parallel to S's) lies at the height
    c = w·x - b above that plane.  The object can touch both exactly where one of its vertices
    rises by at least c above its lowest point in direction w, so the orientations where a
    vertex rises by exactly c bound the metric regions (a vertex on the riser of a step lower
    than the object).  Only heights the object can span count."""
    env = ctx.env
    reach = float(np.linalg.norm(np.ptp(ctx.V, axis=0)))
    slack = TOL.realised_length * ctx.scale
    rows: list[tuple[float, float, float, float]] = []
    for s1, S1 in enumerate(env.solids):
        for k in range(len(S1.b)):
            w, b = S1.A[k], float(S1.b[k])
            for f in env.features.values():
                if f.solid == s1:
                    continue
                if f.kind == "edge" and abs(float(w @ np.asarray(f.direction))) > TOL.same_axis:
                    continue
                if f.kind == "face":
                    n = env.solids[f.solid].A[min(f.planes)]
                    if abs(abs(float(w @ n)) - 1) > TOL.same_axis:
                        continue
                c = float(w @ np.asarray(f.point)) - b
                if slack < c < reach - slack:
                    rows.append((float(w[0]), float(w[1]), float(w[2]), c))
    if not rows:
        return np.zeros((0, 3)), np.zeros(0)
    key = np.round(np.array(rows) / TOL.rotation_group).astype(np.int64)
    _, first = np.unique(key, axis=0, return_index=True)
    L = np.array(rows)[np.sort(first)]
    return L[:, :3], L[:, 3]


class _Events:
    """The event functions along an orientation curve: every alignment ``w·(R d)`` and every
    metric level (a vertex's height above the object's lowest point in direction w, minus c).
    A contact formation can appear or disappear along a curve only where one of them changes
    sign (the level events cover contacts with two solids one of which offers only levels)."""

    def __init__(self, ctx: Scene, C: _Circles) -> None:
        self.ctx, self.C = ctx, C
        self.W, self.D = C.W, C.D
        self.LW, self.Lc = _levels(ctx)
        self.V = ctx.V

    def relevant(self, R0: FloatArray, R1: FloatArray, step: float) -> NDArray[np.bool_]:
        """(N, functions): the events that can change a contact between ``R0[n]`` and ``R1[n]``
        (``step`` radians apart): an alignment that an orientation within a step of either end
        can realise, and every level."""
        nc = len(self.W)
        allc = np.broadcast_to(np.arange(nc), (len(R0), nc))
        real = (_realised(self.ctx, self.C, R0, allc, 2 * step)
                | _realised(self.ctx, self.C, R1, allc, 2 * step))
        lv = np.ones((len(R0), len(self.Lc) * len(self.V)), dtype=bool)
        return np.concatenate([real, lv], axis=1)

    def __call__(self, R: FloatArray) -> FloatArray:
        G = np.einsum("ci,nij,cj->nc", self.W, R, self.D)
        if not len(self.Lc):
            return G
        H = np.einsum("li,nij,vj->nlv", self.LW, R, self.V)
        H = H - H.min(axis=2, keepdims=True) - self.Lc[None, :, None]
        return np.concatenate([G, H.reshape(len(R), -1)], axis=1)


def _sign(f: FloatArray) -> NDArray[np.int64]:
    return np.where(np.abs(f) <= TOL.align_accept, 0, np.sign(f)).astype(np.int64)


def _changes(a: FloatArray, b: FloatArray, mask: NDArray[np.bool_] | None = None
             ) -> NDArray[np.int64]:
    """Per row, how many event functions (those of ``mask``) change sign between ``a`` and
    ``b``."""
    ch = _sign(a) * _sign(b) < 0
    return (ch if mask is None else ch & mask).sum(axis=1)


def _split_steps(R: FloatArray, tan: FloatArray, step: float, W: FloatArray, D: FloatArray,
                 f0: FloatArray, f1: FloatArray, events: _Events, mask: NDArray[np.bool_]
                 ) -> tuple[FloatArray, NDArray[np.int64], NDArray[np.int64]]:
    """Split walk steps ``R[n] -> proj(R[n] exp(step tan[n]))`` that change the sign of two or
    more event functions, by bisection, until every piece changes at most one or is shorter than
    ``TOL.event_resolution``.  Returns the split points (every arc between two consecutive events
    of the step contains one), the step each belongs to, and each point's place in the order:
    its round of bisection and its path (bit r set where round r took the right half).  The
    points come in order of (round, path, step): the order does not depend on which other steps
    were split in the same call."""
    lo = np.zeros(len(R))
    hi = np.full(len(R), float(step))
    base = np.arange(len(R))
    path = np.zeros(len(R), dtype=np.int64)
    flo, fhi = f0, f1
    out: list[FloatArray] = []
    owner: list[NDArray[np.int64]] = []
    order: list[NDArray[np.int64]] = []
    rnd = 0
    while len(base):
        mid = 0.5 * (lo + hi)
        Rm, res = project_rotations(R[base] @ Rotation.from_rotvec(mid[:, None] * tan[base])
                                    .as_matrix(), W[base], D[base])
        ok = res < TOL.align_accept
        out.append(Rm[ok])
        owner.append(base[ok])
        order.append(np.column_stack([np.full(int(ok.sum()), rnd), path[ok]]))
        fm = events(Rm)
        wide = (hi - lo) > 2 * TOL.event_resolution
        left = ok & wide & (_changes(flo, fm, mask[base]) >= 2)
        right = ok & wide & (_changes(fm, fhi, mask[base]) >= 2)
        base = np.concatenate([base[left], base[right]])
        # halvings stop at TOL.event_resolution: far fewer than 62 rounds
        path = np.concatenate([path[left], path[right] + (1 << rnd)])
        rnd += 1
        lo, hi = np.concatenate([lo[left], mid[right]]), np.concatenate([mid[left], hi[right]])
        flo = np.concatenate([flo[left], fm[right]])
        fhi = np.concatenate([fm[left], fhi[right]])
    if not out:
        return np.zeros((0, 3, 3)), np.zeros(0, dtype=np.int64), np.zeros((0, 2), np.int64)
    return np.concatenate(out), np.concatenate(owner), np.concatenate(order)


def _trace(R: FloatArray, idx: NDArray[np.int64], Wc: FloatArray, Dc: FloatArray,
           step: float, length: float, events: _Events
           ) -> tuple[FloatArray, NDArray[np.int64], FloatArray, NDArray[np.int64]]:
    """Walk along the curves ``w_i·(R d_i) = 0`` (two constraints) from every start at once, in
    steps of ``step`` radians over an arc of ``length``: even coverage of a 1-D cell, where
    random projections cluster.  Walkers that reach a singular point of their curve stop, and
    so do walkers back at their start (their piece of curve is closed).  Returns the
    orientations and the constraint pair of each, and the points that split the steps changing
    the sign of two or more event functions (so that every arc of a walked curve between two
    consecutive events holds an orientation) with their pairs."""
    Rw, subw, _, Rx, subx, _ = _trace_keyed(R, idx, Wc, Dc, step, length, events)
    return Rw, subw, Rx, subx


def _trace_keyed(R: FloatArray, idx: NDArray[np.int64], Wc: FloatArray, Dc: FloatArray,
                 step: float, length: float, events: _Events):
    """:func:`_trace`, with every output row's key in the order: (step, walker) for the walk's
    orientations, (step, round, path, walker) for the split points.  A walker's orientations
    do not depend on the other walkers (every operation acts row by row), so walks of parts of
    the starts, merged by these keys, are the walk of all of them (:func:`_merge_walks`)."""
    W, D = Wc[idx], Dc[idx]  # (N,2,3)
    Rc = R.copy()
    alive = np.ones(len(R), bool)
    prev = np.zeros((len(R), 3))
    out, subs, keys = [], [], []
    extra: list[FloatArray] = []
    extra_subs: list[NDArray[np.int64]] = []
    extra_keys: list[NDArray[np.int64]] = []
    fc = events(Rc)
    walker = np.arange(len(R))
    for it in range(int(np.ceil(length / step))):
        RtW = np.einsum("nji,nkj->nki", Rc, W)
        J = np.cross(D, RtW)
        tan = np.cross(J[:, 0], J[:, 1])
        nrm = np.linalg.norm(tan, axis=1)
        alive &= nrm > TOL.transversal
        tan = tan / np.maximum(nrm, _TINY)[:, None]
        flip = np.einsum("ni,ni->n", tan, prev) < 0
        tan[flip] *= -1
        prev = tan
        Rn = Rc @ Rotation.from_rotvec(step * tan).as_matrix()
        Rn, res = project_rotations(Rn, W, D)
        alive &= res < TOL.align_accept
        # a walker back at its start has gone round its closed piece
        back = np.einsum("nij,nij->n", Rc, R) > 1 + 2 * np.cos(0.75 * step)
        alive &= ~back | (it < 2)
        fn = events(Rn)
        many = np.flatnonzero(alive & (_changes(fc, fn) >= 2))
        if len(many):
            mask = events.relevant(Rc[many], Rn[many], step)
            sel = _changes(fc[many], fn[many], mask) >= 2
            many, mask = many[sel], mask[sel]
        if len(many):
            Rx, own, at = _split_steps(Rc[many], tan[many], step, W[many], D[many], fc[many],
                                       fn[many], events, mask)
            extra.append(Rx)
            extra_subs.append(idx[many][own])
            extra_keys.append(np.column_stack([np.full(len(own), it), at, many[own]]))
        fc = np.where(alive[:, None], fn, fc)
        Rc = np.where(alive[:, None, None], Rn, Rc)
        out.append(Rc[alive])
        subs.append(idx[alive])
        keys.append(np.column_stack([np.full(int(alive.sum()), it), walker[alive]]))
    k = idx.shape[1]
    cat = (lambda a, shape: np.concatenate(a) if a else np.zeros(shape))
    return (cat(out, (0, 3, 3)), cat(subs, (0, k)).astype(np.int64),
            cat(keys, (0, 2)).astype(np.int64),
            cat(extra, (0, 3, 3)), cat(extra_subs, (0, k)).astype(np.int64),
            cat(extra_keys, (0, 4)).astype(np.int64))


#: walk starts below which the workers are not used to construct orientations: forking them
#: costs more than the walks (floor-box's 12 starts: 0.2 s in one process, 1.1 s with two)
_PARALLEL_WALKERS = 256


def _trace_job(shared: tuple, ids: list[int]) -> list[tuple[int, tuple]]:
    """One worker's share of :func:`_orientations`' walks: part ``i`` of the starts (``i`` below
    the number of parts) or, for ``i`` equal to it, the point solutions."""
    C, events, starts, ssub, step, parts = shared
    out = []
    for i in ids:
        if i == len(parts):
            out.append((i, _point_solutions(C)))
            continue
        lo, hi = parts[i]
        out.append((i, _trace_keyed(starts[lo:hi], ssub[lo:hi], C.W, C.D, step, _LOOP_CAP,
                                    events)))
    return out


def _merge_walks(parts: list[tuple[int, int]], got: list[tuple]
                 ) -> tuple[FloatArray, NDArray[np.int64], FloatArray, NDArray[np.int64]]:
    """The walks of the parts, merged into the order of one walk of all the starts."""
    def merged(j: int) -> tuple[FloatArray, NDArray[np.int64]]:
        R = np.concatenate([g[j] for g in got])
        sub = np.concatenate([g[j + 1] for g in got])
        key = np.concatenate([g[j + 2] for g in got])
        # the walker (last key column) as an index into all the starts
        key[:, -1] += np.concatenate([np.full(len(g[j + 2]), lo)
                                      for g, (lo, _) in zip(got, parts)])
        order = np.lexsort(key.T[::-1])
        return R[order], sub[order]

    Rw, subw = merged(0)
    Rx, subx = merged(3)
    return Rw, subw, Rx, subx


def _offsets(R: FloatArray, subsets: list[tuple[int, ...]], Wc: FloatArray, Dc: FloatArray,
             eps: float) -> FloatArray:
    """Step off constraint solutions into every neighbouring cell: for each sign pattern of the
    active constraints (zero = stay on that surface), move by ``eps`` along the tangent direction
    that realises the pattern to first order, then project back onto the zero ones."""
    if len(R) == 0:
        return np.zeros((0, 3, 3))
    k = len(subsets[0])
    idx = np.array(subsets)
    W, D = Wc[idx], Dc[idx]  # (N,k,3)
    RtW = np.einsum("nji,nkj->nki", R, W)
    J = np.cross(D, RtW)
    Jp = np.linalg.pinv(J, rcond=TOL.pinv_rcond)  # (N,3,k)
    outs = []
    for signs in itertools.product((-1, 0, 1), repeat=k):
        if not any(signs):
            continue
        s = np.array(signs, float)
        step = np.einsum("nij,j->ni", Jp, s)
        nrm = np.linalg.norm(step, axis=1, keepdims=True)
        step = eps * step / np.maximum(nrm, _TINY)
        Rn = R @ Rotation.from_rotvec(step).as_matrix()
        zero = [i for i in range(k) if signs[i] == 0]
        if zero:
            Rn, res = project_rotations(Rn, W[:, zero], D[:, zero])
            Rn = Rn[res < TOL.align_accept]
        outs.append(Rn)
    return np.concatenate(outs)


# ============================================================================ translations


@dataclass
class _Plane:
    u: FloatArray
    c: float
    solid: int
    pc: tuple[str, str] | None  # None: a supporting plane whose contact is degenerate


def _co_planes(ctx: Scene, R: FloatArray) -> list[_Plane]:
    """Supporting planes ``u·t = c`` of every configuration obstacle at orientation ``R``: per
    solid its facet normals, the object's face normals reversed and both signs of every
    env-edge × object-edge cross product, each direction once (the first of those within
    ``TOL.parallel`` of each other), with the features they expose."""
    X = ctx.V @ R.T
    RN = ctx.FN @ R.T
    RE = ctx.E @ R.T
    planes: list[_Plane] = []
    for si, S in enumerate(ctx.env.solids):
        cand: list[FloatArray] = [S.A, -RN]
        for feat in S.features:
            if feat.kind != "edge":
                continue
            cr = np.cross(np.asarray(feat.direction), RE)
            nr = np.linalg.norm(cr, axis=1)
            ok = nr > TOL.parallel
            v = cr[ok] / nr[ok, None]
            both = np.empty((2 * len(v), 3))
            both[0::2], both[1::2] = v, -v
            cand.append(both)
        U = np.concatenate(cand)
        # the first of every group of directions within TOL.parallel of a kept one
        D = U[:, None, :] - U[None, :, :]
        close = np.sqrt((D * D).sum(axis=-1)) < TOL.parallel
        gone = np.zeros(len(U), dtype=bool)
        keep: list[int] = []
        for i in range(len(U)):
            if not gone[i]:
                keep.append(i)
                gone |= close[i]
        U = U[keep]
        idx = exposed_index(S, U)
        VU = X @ U.T
        low = VU.min(axis=0)
        for j in np.flatnonzero(idx >= 0):
            feat = S.features[idx[j]]
            u = U[j]
            ids = np.flatnonzero(VU[:, j] <= low[j] + ctx.tol)
            a = ctx.obj.by_vertex_set.get(frozenset(int(i) for i in ids))
            c = float(u @ np.asarray(feat.point) - low[j])
            pc = None
            if a is not None and (ctx.kind[a], feat.kind) in PC_TYPES:
                pc = (a, feat.label)
            planes.append(_Plane(u, c, si, pc))
    return planes


# ============================================================================ enumeration


def enumerate_ecfs(obj: ConvexObject, env: Environment,
                   settings: EnumerationSettings | None = None, workers: int = 1
                   ) -> ECFEnumeration:
    """Every geometrically valid non-empty primitive CF of ``obj`` in ``env``, with witnesses.

    ``workers`` > 1 analyses the orientations in that many forked processes of this machine;
    the result (CFs, witnesses, their order) is the same for any number.

    Examples
    --------
    >>> from gclosure.geometry import ConvexObject, Environment, Solid
    >>> import numpy as np
    >>> floor = Solid("floor", np.array([[0., 0., 1.]]), np.array([0.]), [0.5], [None])
    >>> res = enumerate_ecfs(ConvexObject.box([1, 1, 1]), Environment([floor]))
    >>> len(res.primitive_cfs)
    26
    """
    st = settings or EnumerationSettings()
    key = _cache_key(obj, env, st)
    hit = _CACHE.get(key)
    if hit is not None:
        return hit
    ctx = Scene(obj, env)
    Rs = _orientations(ctx, st, workers)
    found, cells = _analyse(ctx, Rs, st, workers)
    # every witness re-checked by the pose check, and with a tighter contact tolerance: a
    # contact that exists only thanks to the tolerance's slack is not witnessed
    cfs = [CF(PC(a, b) for a, b in pairs) for pairs in found]
    flat = [p for poses in found.values() for p in poses]
    want = [cf for cf, poses in zip(cfs, found.values()) for _ in poses]
    ok = _witnesses_hold(ctx, flat, want, workers)
    witnesses: dict[CF, list[Pose]] = {}
    at = 0
    for cf, poses in zip(cfs, found.values()):
        good = [p for i, p in enumerate(poses, at) if ok[i]]
        at += len(poses)
        if good:
            witnesses[cf] = good
    out = ECFEnumeration(obj, env, witnesses, orientations=len(Rs), cells=cells, settings=st)
    while _CACHE and len(_CACHE) >= _CACHE_CAPACITY[0]:
        _CACHE.pop(next(iter(_CACHE)))
    if _CACHE_CAPACITY[0] > 0:
        _CACHE[key] = out
    return out


def _witnesses_hold(ctx: Scene, poses: list[Pose], want: list[CF], workers: int = 1
                    ) -> NDArray[np.bool_]:
    """Whether the pose check gives each pose its formation, at the contact tolerance and at
    the tighter one.  A pose is checked on its own (a batch decides the half-spaces of all its
    poses at once, pose by pose the same), so the poses go to the workers in parts when a closed
    solid makes the check pose by pose and there are enough of them to pay for the forks."""
    n = len(poses)
    per_pose = any(len(S.b) > 1 or S.vertices for S in ctx.env.solids)
    if workers <= 1 or not per_pose or n < _PARALLEL_CHECKS:
        return _hold_job((ctx, poses, want), [0, n])
    from .parallel import map_chunks

    k = 2 * workers  # a few parts per worker: poses near each other cost alike
    cuts = [i * n // k for i in range(k + 1)]
    got: dict[int, NDArray[np.bool_]] = {}
    for lo, part in map_chunks(_hold_part, (ctx, poses, want),
                               [[cuts[i], cuts[i + 1]] for i in range(k)], workers=workers):
        got[lo] = part
    return np.concatenate([got[lo] for lo in cuts[:-1]])


#: witness poses from which a scene with a closed solid re-checks them in the workers (forking
#: costs about 0.5 s; the pose-by-pose check about 0.6 ms a pose, twice)
_PARALLEL_CHECKS = 4096


def _hold_job(shared: tuple[Scene, list[Pose], list[CF]], span: list[int]) -> NDArray[np.bool_]:
    """:func:`_witnesses_hold` of the poses ``span[0]:span[1]``; the tighter check only where
    the first holds."""
    ctx, poses, want = shared
    lo, hi = span
    first = pose_cf_many(ctx, poses[lo:hi])
    ok = np.array([got == cf for got, cf in zip(first, want[lo:hi])], dtype=bool)
    again = np.flatnonzero(ok)
    tight = pose_cf_many(ctx.with_tolerance(TOL.witness_tighter), [poses[lo + i] for i in again])
    ok[again] = [got == want[lo + i] for got, i in zip(tight, again)]
    return ok


def _hold_part(shared: tuple[Scene, list[Pose], list[CF]], span: list[int]
               ) -> tuple[int, NDArray[np.bool_]]:
    return span[0], _hold_job(shared, span)


# Enumerations are pure functions of the geometry and the settings; repeated calls in one process
# (the command line's check after count, a notebook, the tests) reuse the last few results.
_CACHE: dict[str, ECFEnumeration] = {}
_CACHE_CAPACITY = [8]


def set_cache_capacity(n: int) -> int:
    """Keep up to ``n`` enumerations (and the GCR graphs memoised on them) per process; returns
    the previous capacity.  ``0`` turns the cache off.  The default, 8, suits the command line and
    a notebook; a test suite that revisits many scenes keeps more."""
    if n < 0:
        raise ValueError(f"cache capacity must be >= 0, got {n}")
    old = _CACHE_CAPACITY[0]
    _CACHE_CAPACITY[0] = int(n)
    while len(_CACHE) > n:
        _CACHE.pop(next(iter(_CACHE)))
    return old


def _cache_key(obj: ConvexObject, env: Environment, st: EnumerationSettings) -> str:
    import hashlib

    h = hashlib.sha256()
    h.update(np.ascontiguousarray(obj.vertices).tobytes())
    for S in env.solids:
        h.update(np.ascontiguousarray(S.A).tobytes())
        h.update(np.ascontiguousarray(S.b).tobytes())
        h.update(repr(S.face_mu).encode())
    h.update(repr(sorted((f.label, f.kind, f.solid, tuple(sorted(f.planes)), f.mu)
                         for f in env.features.values())).encode())
    h.update(repr(st).encode())
    return h.hexdigest()


def _row_ranks(A: NDArray[np.int64]) -> NDArray[np.int64]:
    """The rank of every row of ``A`` among its distinct rows in lexicographic order (first
    column most significant): ``numpy.unique(A, axis=0, return_inverse=True)[1]``, without its
    sort of the rows as structured records (ten times slower on the enumerator's signatures).
    Columns equal in every row do not change the order and are left out."""
    if len(A) == 0:
        return np.zeros(0, dtype=np.int64)
    S = A[:, (A != A[:1]).any(axis=0)]
    if S.shape[1] == 0:
        return np.zeros(len(A), dtype=np.int64)
    order = np.lexsort(S.T[::-1])
    Ss = S[order]
    ranks = np.empty(len(A), dtype=np.int64)
    ranks[order] = np.cumsum(np.r_[True, (Ss[1:] != Ss[:-1]).any(axis=1)]) - 1
    return ranks


@dataclass
class _Columns:
    """Every candidate supporting plane of every obstacle, for a batch of orientations."""

    u: FloatArray                 # (N, ncol, 3)
    c: FloatArray                 # (N, ncol)
    solid: NDArray[np.int64]      # (ncol,)
    feat: NDArray[np.int64]       # (N, ncol): index into feats, -1 where the support is infinite
    obj: NDArray[np.int64]        # (N, ncol): hash of the exposed object vertex set
    feats: list[EnvFeature]


def _columns(ctx: Scene, Rs: FloatArray) -> _Columns:
    """Candidate planes ``u·t = c`` of every configuration obstacle S ⊕ (−R·O) for all ``Rs``:
    S's face normals, the object's reversed face normals and the cross products of S's edges
    with the object's edges (both signs) — the separating directions of two convex polyhedra."""
    N = len(Rs)
    X = np.einsum("nij,vj->nvi", Rs, ctx.V)  # (N,nv,3)
    RN = np.einsum("nij,fj->nfi", Rs, ctx.FN)
    RE = np.einsum("nij,ej->nei", Rs, ctx.E)
    feats: list[EnvFeature] = []
    fidx: dict[str, int] = {}
    for S in ctx.env.solids:
        for f in S.features:
            fidx[f.label] = len(feats)
            feats.append(f)
    us, feat, solid = [], [], []
    for si, S in enumerate(ctx.env.solids):
        m = len(S.b)
        glob = np.array([fidx[f.label] for f in S.features], dtype=np.int64)
        # S's faces
        for k in range(m):
            us.append(np.broadcast_to(S.A[k], (N, 3)))
            feat.append(np.full(N, fidx[S.facet_of_plane[k].label]))
            solid.append(si)
        # the object's faces
        for fi in range(ctx.FN.shape[0]):
            u = -RN[:, fi]
            loc = exposed_index(S, u)
            code = np.where(loc >= 0, glob[np.maximum(loc, 0)], -1)
            us.append(u)
            feat.append(code)
            solid.append(si)
        # cross products with S's edges
        for key, e in S.edge_of_planes.items():
            d = np.asarray(e.direction)
            cr = np.cross(d, RE)  # (N,ne,3)
            nr = np.linalg.norm(cr, axis=-1)
            cr = cr / np.maximum(nr, _TINY)[..., None]
            for ei in range(RE.shape[1]):
                for sgn in (1.0, -1.0):
                    u = sgn * cr[:, ei]
                    ok = (nr[:, ei] > TOL.parallel) & in_edge_cone(S, key, u)
                    us.append(u)
                    feat.append(np.where(ok, fidx[e.label], -1))
                    solid.append(si)
    U = np.stack(us, axis=1)  # (N,ncol,3)
    F = np.stack(feat, axis=1)
    vals = np.einsum("nvi,nci->ncv", X, U)  # (N,ncol,nv)
    vmin = vals.min(axis=-1)
    mask = vals <= vmin[..., None] + ctx.tol
    objh = (mask.astype(np.int64) * ctx.vhash).sum(axis=-1)
    pts = np.array([f.point for f in feats])  # (nf,3)
    fp = pts[np.maximum(F, 0)]  # (N,ncol,3)
    c = np.einsum("nci,nci->nc", U, fp) - vmin
    return _Columns(U, c, np.array(solid), F, objh, feats)


def _analyse(ctx: Scene, Rs: FloatArray, st: EnumerationSettings, workers: int = 1
             ) -> tuple[dict[frozenset[tuple[str, str]], list[Pose]], int]:
    """Contact formations of all orientations ``Rs``, in chunks of ``_CHUNK`` orientations:
    orientations are grouped by signature (the principal contact of every candidate plane), and
    the groups' arrangements are analysed in batches.  With ``workers`` > 1 the chunks are
    analysed in that many forked processes and their witness candidates taken here in chunk
    order, so the result is the same for any number of workers."""
    from .parallel import map_chunks
    from .progress import stage

    found: dict[frozenset[tuple[str, str]], list[Pose]] = {}
    cells = 0
    n_chunks = -(-len(Rs) // _CHUNK)
    with stage("ECFs", total=len(Rs), unit="orientation") as tick:
        if workers <= 1 or n_chunks <= 1:
            for i in range(n_chunks):
                R = Rs[i * _CHUNK:(i + 1) * _CHUNK]
                got, cands = _chunk_candidates(ctx, R, st)
                cells += got
                _take_witnesses(found, cands, R, st)
                tick(len(R))
            return found, cells
        pending: dict[int, tuple[int, _Candidates]] = {}
        nxt = 0
        for done in map_chunks(_chunk_job, (ctx, Rs, st), [[i] for i in range(n_chunks)],
                               workers=workers):
            for i, got, cands in done:
                pending[i] = (got, cands)
            while nxt in pending:
                got, cands = pending.pop(nxt)
                R = Rs[nxt * _CHUNK:(nxt + 1) * _CHUNK]
                cells += got
                short = _take_witnesses(found, cands, R, st)
                if short:  # a truncated list ran out: the chunk's full lists, here
                    _, full = _chunk_candidates(ctx, R, st)
                    rest = {cf: (ns, ps) for cf, ns, ps, _ in full}
                    for j in short:
                        cf, ns, _, _ = cands[j]
                        fns, fps = rest[cf]
                        _add_witnesses(found[cf], fns[len(ns):], fps[len(ns):], R, st)
                tick(len(R))
                nxt += 1
    return found, cells


_CHUNK = 2048  # orientations analysed together
_CAP = 2  # a worker sends each formation's first _CAP x witnesses candidates of a chunk

# a chunk's witness candidates: per formation, in order of first hit, its candidate
# orientations (chunk indices) and points in the fixed order, and whether the list was cut
_Candidates = list[tuple[frozenset[tuple[str, str]], NDArray[np.int64], FloatArray, bool]]


def _chunk_job(shared: tuple[Scene, FloatArray, EnumerationSettings], ids: list[int]
               ) -> list[tuple[int, int, _Candidates]]:
    """One worker's share: the candidates of the chunks ``ids``."""
    ctx, Rs, st = shared
    out = []
    for i in ids:
        got, cands = _chunk_candidates(ctx, Rs[i * _CHUNK:(i + 1) * _CHUNK], st,
                                       cap=max(1, int(_CAP * st.witnesses)))
        out.append((i, got, cands))
    return out


def _take_witnesses(found: dict[frozenset[tuple[str, str]], list[Pose]], cands: _Candidates,
                    R: FloatArray, st: EnumerationSettings) -> list[int]:
    """Add a chunk's candidates to ``found``, formation by formation in order of first hit;
    returns the positions in ``cands`` of the cut lists that ran out before their formation
    had ``st.witnesses`` witnesses."""
    short = []
    for i, (cf, ns, ps, cut) in enumerate(cands):
        lst = found.setdefault(cf, [])
        if len(lst) >= st.witnesses:
            continue
        _add_witnesses(lst, ns, ps, R, st)
        if cut and len(lst) < st.witnesses:
            short.append(i)
    return short


def _add_witnesses(lst: list[Pose], ns: NDArray[np.int64], ps: FloatArray, R: FloatArray,
                   st: EnumerationSettings) -> None:
    have = np.array([p.rotation for p in lst]).reshape(-1, 3, 3)
    for n, p in zip(ns.tolist(), ps):
        if len(lst) >= st.witnesses:
            break
        # a new orientation only (np.allclose's rule, against every witness so far)
        near_w = np.abs(have - R[n]) <= TOL.witness_atol + TOL.witness_rtol * np.abs(R[n])
        if near_w.all(axis=(1, 2)).any():
            continue
        lst.append(Pose.of(R[n], p))
        have = np.concatenate([have, R[n][None]])


# the formation cells of a slice: orientation, formation row, order keys, point (see _analyse_slice)
_Hits = tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], FloatArray]


def _chunk_candidates(ctx: Scene, R: FloatArray, st: EnumerationSettings,
                      cap: int | None = None) -> tuple[int, _Candidates]:
    """Contact formations of the orientations ``R``: the number of arrangement cells that are
    contact formations, and every formation's witness candidates (the first hit at each of its
    orientations, in order; at most ``cap`` of them).

    Orientations are grouped by signature (the principal contact of every candidate plane); a
    group's planes and their principal contacts are those of its first orientation.  Groups with
    the same number of planes per obstacle are analysed together in batches, and the witnesses are
    then taken in one fixed order -- group, then its sub-batch of at most ``_per_batch(m)``
    orientations, then tight set, then orientation and point -- so the result does not depend on
    how the groups were batched."""
    N = len(R)
    col = _columns(ctx, R)
    grank = _row_ranks(np.concatenate([col.feat, col.obj], axis=1))
    by_group = np.argsort(grank, kind="stable")
    sorted_rank = grank[by_group]
    starts = np.r_[0, np.flatnonzero(np.diff(sorted_rank)) + 1]
    first = by_group[starts]  # each group's first orientation
    pos = np.empty(N, dtype=np.int64)  # position of each orientation within its group
    pos[by_group] = np.arange(N) - np.searchsorted(sorted_rank, sorted_rank)
    # the principal contact each candidate plane names (-1: infinite support, or a degenerate
    # contact such as an object vertex on an environment edge).  A plane of a degenerate contact
    # supports the configuration obstacle along an edge or a vertex of it, never a facet: it
    # bounds nothing the facets do not, and a point on it is tight at two facets or is no
    # principal contact, so it is left out of the arrangement.
    ff = col.feat[first]
    pcid = np.full(ff.shape, -1, dtype=np.int64)
    pcs: list[tuple[str, str]] = []
    gi, ji = np.nonzero(ff >= 0)
    if len(gi):
        pairs, pinv = np.unique(np.stack([col.obj[first[gi], ji], ff[gi, ji]], 1),
                                axis=0, return_inverse=True)
        ids = np.full(len(pairs), -1, dtype=np.int64)
        for q, (h, fi) in enumerate(pairs):
            a = ctx.by_hash.get(int(h))
            f = col.feats[int(fi)]
            if a is not None and (ctx.kind[a], f.kind) in PC_TYPES:
                ids[q] = len(pcs)
                pcs.append((a, f.label))
        pcid[gi, ji] = ids[pinv.reshape(-1)]
    # the planes of each group: its principal contacts' planes, the first of every group of
    # directions within TOL.parallel of a kept one on the same obstacle
    valid = pcid >= 0
    kept = np.zeros_like(valid)
    nval = valid.sum(axis=1)
    V = int(nval.max()) if len(nval) else 0
    if V:
        # each group's candidates, compacted in column order (padding: -1)
        vidx = np.argsort(~valid, axis=1, kind="stable")[:, :V]
        real = np.arange(V)[None, :] < nval[:, None]
        Uv = col.u[first[:, None], vidx]  # (G,V,3)
        sv = np.where(real, col.solid[vidx], -1)
        close = ((np.linalg.norm(Uv[:, :, None] - Uv[:, None, :], axis=-1) < TOL.parallel)
                 & (sv[:, :, None] == sv[:, None, :]))
        kv = np.zeros((len(first), V), dtype=bool)
        for j in range(V):
            kv[:, j] = real[:, j] & ~(close[:, :j, j] & kv[:, :j]).any(axis=1)
        np.put_along_axis(kept, vidx, kv, axis=1)
    nS = len(ctx.env.solids)
    counts = kept.astype(np.int64) @ (col.solid[:, None] == np.arange(nS)[None]).astype(np.int64)
    profiles, prof_of = np.unique(counts, axis=0, return_inverse=True)
    prof_of = prof_of.reshape(-1)
    hits: list[_Hits] = []
    for pi, prof in enumerate(profiles):
        m = int(prof.sum())
        if m == 0:
            continue
        gsel = np.flatnonzero(prof_of == pi)
        # this profile's orientations, by group and in chunk order within a group
        rows = by_group[np.isin(sorted_rank, gsel)]
        per = _per_batch(m)
        sub = pos[rows] // per
        bid = grank[rows] * (N + 1) + sub  # the sub-batch of every orientation
        # slices of whole sub-batches, at most `per` orientations each
        cut = np.r_[0, np.flatnonzero(np.diff(bid)) + 1, len(rows)]
        lo = 0
        while lo < len(rows):
            hi = int(cut[np.searchsorted(cut, lo + per, side="right") - 1])
            hits.extend(_analyse_slice(ctx, col, rows[lo:hi], kept[grank[rows[lo:hi]]],
                                       pcid[grank[rows[lo:hi]]], bid[lo:hi], m, grank, sub[lo:hi],
                                       pos))
            lo = hi
    if not hits:
        return 0, []
    n_h, cfrow, rank_keys, pts = _merge_hits(hits)
    cells = len(n_h)
    # every hit in the fixed order, then the first hit of every (formation, orientation)
    order = np.lexsort(rank_keys[::-1])
    base = len(pcs) + 1
    if base ** cfrow.shape[1] < 2 ** 62:  # one integer per formation, ordered as the rows
        code = (cfrow + 1) @ (base ** np.arange(cfrow.shape[1] - 1, -1, -1, dtype=np.int64))
        _, first_row, cf_inv = np.unique(code, return_index=True, return_inverse=True)
        ucf = cfrow[first_row]
    else:
        ucf, cf_inv = np.unique(cfrow, axis=0, return_inverse=True)
    cf_inv = cf_inv.reshape(-1)[order]
    n_o = n_h[order]
    _, firsts = np.unique(cf_inv * (N + 1) + n_o, return_index=True)
    firsts = np.sort(firsts)
    cand_cf = cf_inv[firsts]
    by_cf = np.argsort(cand_cf, kind="stable")
    cf_starts = np.searchsorted(cand_cf[by_cf], np.arange(len(ucf) + 1))
    pts_o = pts[order]
    out: _Candidates = []
    for u in np.argsort(by_cf[cf_starts[:-1]], kind="stable"):  # formations by first hit
        cf = frozenset(pcs[int(p)] for p in ucf[u] if p >= 0)
        idx = firsts[by_cf[cf_starts[u]:cf_starts[u + 1]]]
        cut = cap is not None and len(idx) > cap
        if cut:
            idx = idx[:cap]
        out.append((cf, n_o[idx], pts_o[idx], cut))
    return cells, out


def _per_batch(m: int) -> int:
    """Orientations analysed at once with ``m`` planes: the arrangement arrays grow as N·m³ and
    stay a few tens of MB."""
    return max(1, int(4e6 // max(1, m * m * (m + 1) // 2)))


def _merge_hits(hits: list[_Hits]
                ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], FloatArray]:
    """Concatenate the slices' hits: orientation, formation row, order keys, points."""
    n = np.concatenate([h[0] for h in hits])
    cfrow = np.concatenate([h[1] for h in hits])
    words = max(h[2].shape[1] for h in hits)
    keys = np.concatenate([np.pad(h[2], ((0, 0), (0, words - h[2].shape[1])))
                           if h[2].shape[1] < words else h[2] for h in hits])
    pts = np.concatenate([h[3] for h in hits])
    return n, cfrow, keys.T, pts


def _analyse_slice(ctx: Scene, col: _Columns, rows: NDArray[np.int64], kept: NDArray[np.bool_],
                   pcid: NDArray[np.int64], bid: NDArray[np.int64], m: int,
                   grank: NDArray[np.int64], sub: NDArray[np.int64], pos: NDArray[np.int64]
                   ) -> list[_Hits]:
    """The formation cells of orientations ``rows`` (same plane count per obstacle, ``m`` in all;
    ``kept``/``pcid`` their groups' planes and principal contacts): per cell point its
    orientation, its formation (the principal contact on every obstacle, -1 for none), its order
    keys (group, sub-batch, tight set, position in the group, point) and the point."""
    idx = np.argsort(~kept, axis=1, kind="stable")[:, :m]  # the kept columns, ascending
    U = col.u[rows[:, None], idx]  # (N,m,3)
    c = col.c[rows[:, None], idx]
    pc = np.take_along_axis(pcid, idx, axis=1)
    solid = col.solid[idx[0]]
    n_all, k_all, P_all = _arrangement_points_batch(ctx, U, c, solid, batch=bid)
    # the sign vectors of the candidate points, in slices that stay a few tens of MB
    tol = ctx.tol
    nS = len(ctx.env.solids)
    onehot = (solid[:, None] == np.arange(nS)[None]).astype(np.int64)  # (m,nS)
    cols = [np.flatnonzero(solid == si) for si in range(nS)]
    step = max(1, int(4e6 // m))
    words = (m + 61) // 62
    wts = np.zeros((m, words), dtype=np.int64)
    for j in range(m):
        wts[j, j // 62] = 1 << (j % 62)
    seg = [int(cs[0]) for cs in cols if len(cs)]
    has = [si for si, cs in enumerate(cols) if len(cs)]
    out: list[_Hits] = []
    for lo in range(0, len(n_all), step):
        nn, Pf, kk = n_all[lo:lo + step], P_all[lo:lo + step], k_all[lo:lo + step]
        G = (Pf[:, None, 0] * U[nn, :, 0] + Pf[:, None, 1] * U[nn, :, 1]
             + Pf[:, None, 2] * U[nn, :, 2]) - c[nn]  # (M,m)
        gmax = np.full((len(nn), nS), np.inf)
        for si, cs in enumerate(cols):
            if len(cs):
                gmax[:, si] = G[:, cs].max(axis=-1)
        pen = (gmax < -tol).any(axis=-1)
        touch = np.abs(gmax) <= tol
        good = ~pen & touch.any(axis=-1)
        if not good.any():
            continue
        nn, Pf, kk = nn[good], Pf[good], kk[good]
        tight = (np.abs(G[good]) <= tol) & touch[good][:, solid]
        # a formation has exactly one tight plane per touched obstacle, each naming a contact
        per_solid = tight.astype(np.int64) @ onehot
        pcn = pc[nn]
        ok = ((per_solid <= 1).all(axis=1) & (per_solid == 1).any(axis=1)
              & ~(tight & (pcn < 0)).any(axis=1))
        if not ok.any():
            continue
        nn, Pf, kk, tight, pcn = nn[ok], Pf[ok], kk[ok], tight[ok], pcn[ok]
        cfrow = np.full((len(nn), nS), -1, dtype=np.int64)
        cfrow[:, has] = np.maximum.reduceat(np.where(tight, pcn, -1), seg, axis=1)
        code = tight.astype(np.int64) @ wts
        keys = np.column_stack([grank[rows[nn]], sub[nn], code, pos[rows[nn]], kk])
        out.append((rows[nn], cfrow, keys, Pf))
    return out


def _arrangement_points_batch(ctx: Scene, U: FloatArray, c: FloatArray,
                              solid: NDArray[np.int64],
                              batch: NDArray[np.int64]
                              ) -> tuple[NDArray[np.int64], NDArray[np.int64], FloatArray]:
    """One point in every cell (of dimension 0, 1 and 2) of the arrangement of the planes
    ``U·t = c`` that lies on at least one plane and may touch an obstacle, for N orientations at
    once (same plane count): every plane's foot point, every line's vertices and the midpoints
    of its segments (and points beyond its ends), and beside each such point, on each of the
    line's two planes, a point at a safe distance (half the way to the nearest other plane).

    ``solid[j]`` is the obstacle of plane j.  A line of two planes of one obstacle is analysed
    where they meet on it at one orientation of the same ``batch``.  Returns
    the orientation index of every point, its index in the fixed layout (foot points; per line,
    its vertices, its line points, the points beside them) and the points (M,3), in no
    particular order.
    """
    N, m, _ = U.shape
    L = 4.0 * ctx.scale + 1.0
    z0 = ctx.center
    foot = z0 - (U @ z0 - c)[..., None] * U  # (N,m,3)
    n_out = [np.repeat(np.arange(N), m)]
    k_out = [np.tile(np.arange(m), N)]
    p_out = [foot.reshape(-1, 3)]
    if m >= 2:
        pairs = np.array(list(itertools.combinations(range(m), 2)))
        k, l = pairs[:, 0], pairs[:, 1]
        uk, ul = U[:, k], U[:, l]  # (N,P,3)
        d = np.cross(uk, ul)
        dn = np.linalg.norm(d, axis=-1)
        lok = dn > TOL.parallel
        d = d / np.maximum(dn, _TINY)[..., None]
        G12 = np.einsum("npi,npi->np", uk, ul)
        r1 = c[:, k] - uk @ z0
        r2 = c[:, l] - ul @ z0
        det = 1 - G12**2  # = |uk × ul|², zero only when round-off makes it so
        lok &= det > 0
        det = np.where(lok, det, 1.0)
        alpha = (r1 - G12 * r2) / det
        beta = (r2 - G12 * r1) / det
        p0 = z0 + alpha[..., None] * uk + beta[..., None] * ul  # (N,P,3)
        UT = U.transpose(0, 2, 1)
        ud = np.matmul(d, UT)  # (N,P,m)
        up = np.matmul(p0, UT)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (c[:, None, :] - up) / ud
        s[np.abs(ud) < TOL.degenerate] = np.nan
        Pn = len(k)
        s[:, np.arange(Pn), k] = np.nan
        s[:, np.arange(Pn), l] = np.nan
        # Two planes of one obstacle matter only where they meet on it (an edge of the
        # obstacle): elsewhere their line, and everything sampled beside it, lies outside that
        # obstacle.  The interval of the line inside the obstacle's other planes decides.
        same = solid[k] == solid[l]
        own = solid[None, :] == solid[k][:, None]  # (P,m): planes of the pair's solid
        up_lim = np.where(own[None] & (ud > TOL.degenerate), s, np.inf).min(axis=-1)
        lo_lim = np.where(own[None] & (ud < -TOL.degenerate), s, -np.inf).max(axis=-1)
        edge = (lo_lim < up_lim) & lok
        _, b_of = np.unique(batch, return_inverse=True)
        b_of = b_of.reshape(-1)
        met = np.zeros((int(b_of.max()) + 1, Pn), dtype=np.int64)
        np.add.at(met, b_of, edge)
        keep_np = ~same[None] | (met[b_of] > 0)  # (N,P)
        # from here on, one row per line that is analysed: (orientation, pair)
        rn, rp = np.nonzero(keep_np & lok)
        kr, lr = k[rp], l[rp]
        d, p0, s, ud, up = d[rn, rp], p0[rn, rp], s[rn, rp], ud[rn, rp], up[rn, rp]
        cr = c[rn]  # (K,m)
        Pfull = Pn  # pairs in the full layout (the keys of the points)
        # The stretch of the line inside facet k of its obstacle (k's obstacle's other planes
        # at most 2·tol positive), and inside facet l.  A point of the line outside both touches
        # neither obstacle, and a point beside it on plane k outside facet k is outside it too
        # (it is no nearer any plane than half the way); a point that touches a third obstacle
        # lies on one of its planes and is a point of that plane's lines with k and with l,
        # inside their stretches.  So only the stretches are analysed.
        slack = 2.0 * ctx.tol
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = (cr + slack - up) / ud  # (K,m)
        # per obstacle, the bounds of its planes (other than the line's own two) on the line;
        # each side of the line takes its plane's obstacle's
        kk = np.arange(len(kr))
        b_hi = np.where(ud > 0, bound, np.inf)
        b_lo = np.where(ud < 0, bound, -np.inf)
        away = (ud == 0) & (up - cr > slack)
        for own in (kr, lr):
            b_hi[kk, own], b_lo[kk, own], away[kk, own] = np.inf, -np.inf, False
        nS = int(solid.max()) + 1
        by_solid = [np.flatnonzero(solid == si) for si in range(nS)]
        his = np.stack([b_hi[:, cs].min(axis=-1) if len(cs) else np.full(len(kr), np.inf)
                        for cs in by_solid])
        los = np.stack([b_lo[:, cs].max(axis=-1) if len(cs) else np.full(len(kr), -np.inf)
                        for cs in by_solid])
        deads = np.stack([away[:, cs].any(axis=-1) if len(cs) else np.zeros(len(kr), bool)
                          for cs in by_solid])
        stretch = []
        for side in (kr, lr):
            sd = solid[side]
            hi, lo, dead = his[sd, kk], los[sd, kk], deads[sd, kk]
            stretch.append((lo[:, None], np.where(dead, -np.inf, hi)[:, None]))

        def inside(sig: FloatArray, which: int) -> NDArray[np.bool_]:
            lo, hi = stretch[which]
            return (sig >= lo) & (sig <= hi)

        s = np.sort(s, axis=-1)
        sv = ~np.isnan(s)
        cnt = sv.sum(axis=-1)
        # the line's vertices
        vv = sv & (inside(s, 0) | inside(s, 1))
        rv, cv = np.nonzero(vv)
        n_out.append(rn[rv])
        k_out.append(m + rp[rv] * m + cv)
        p_out.append(p0[rv] + s[rv, cv][:, None] * d[rv])
        # points on the line: before the first vertex, between vertices, after the last
        mids = 0.5 * (s[:, 1:] + s[:, :-1])
        first = np.where(cnt > 0, s[:, 0] - L, 0.0)
        last = np.where(cnt > 0, np.nanmax(np.where(sv, s, -np.inf), axis=-1) + L, np.nan)
        params = np.concatenate([first[:, None], mids, last[:, None]], axis=-1)
        pin = [inside(params, 0), inside(params, 1)]
        pv = ~np.isnan(params) & (pin[0] | pin[1])
        rl, cl = np.nonzero(pv)
        nl = rn[rl]
        lp = p0[rl] + params[rl, cl][:, None] * d[rl]  # (M,3)
        base = m + Pfull * m
        C = m + 1
        n_out.append(nl)
        k_out.append(base + rp[rl] * C + cl)
        p_out.append(lp)
        # beside them, on each of the two planes, half the way to the nearest other plane
        if len(nl):
            UL = U[nl]  # (M,m,3)
            Gl = np.einsum("Mi,Mmi->Mm", lp, UL) - c[nl]  # (M,m)
            rows = np.arange(len(nl))
            block = 1
            for which, idx in enumerate((kr, lr)):
                w = np.cross(U[nl, idx[rl]], d[rl])
                w /= np.maximum(np.linalg.norm(w, axis=-1, keepdims=True), _TINY)
                uw = np.einsum("Mi,Mmi->Mm", w, UL)
                with np.errstate(divide="ignore", invalid="ignore"):
                    dist = np.abs(Gl) / np.abs(uw)
                dist = np.where(np.abs(uw) < TOL.degenerate, np.inf, dist)
                dist[rows, kr[rl]] = np.inf
                dist[rows, lr[rl]] = np.inf
                eps = np.minimum(0.5 * dist.min(axis=-1), L)  # (M,)
                ok = (eps > 100 * ctx.tol) & pin[which][rl, cl]
                for sgn in (1.0, -1.0):
                    n_out.append(nl[ok])
                    k_out.append(base + block * Pfull * C + rp[rl[ok]] * C + cl[ok])
                    p_out.append((lp + sgn * eps[:, None] * w)[ok])
                    block += 1
    n_idx = np.concatenate(n_out)
    k_idx = np.concatenate(k_out)
    return n_idx, k_idx, np.concatenate(p_out)


# ============================================================================ pose checking


# ============================================================================ pose sampling


def _free_poses(obj: ConvexObject, env: Environment, n: int, rng: np.random.Generator
                ) -> list[Pose]:
    ctx = Scene(obj, env)
    out: list[Pose] = []
    tries = 0
    while len(out) < n and tries < 200 * (n + 1):
        tries += 1
        R = Rotation.random(random_state=rng).as_matrix()
        # lift away from the solids: start at the scene centre and push along a random free-ish
        # direction until nothing touches
        t = ctx.center + rng.normal(size=3) * ctx.scale
        p = Pose.of(R, t)
        if pose_cf(ctx, p) == EMPTY and is_clear(ctx, p):
            out.append(p)
    return out


def _perturb_in_stratum(ctx: Scene, cf: CF, w: Pose, rng: np.random.Generator,
                        spread: float) -> Pose | None:
    """A random pose near witness ``w`` that keeps the orientation constraints of ``cf`` exactly
    and re-solves the contact distances; None when the result is not ``cf``."""
    R = w.rotation @ Rotation.from_rotvec(rng.normal(size=3) * spread).as_matrix()
    t0 = w.translation + rng.normal(size=3) * spread * ctx.scale
    return settle_pose(ctx, cf, R, t0, 1e-3 * spread)


def settle_pose(ctx: Scene, cf: CF, R: FloatArray, t0: FloatArray, clearance: float = 1e-4
                ) -> Pose | None:
    """A pose of primitive CF ``cf`` near orientation ``R`` and translation ``t0``: R projected
    onto the CF's orientation constraints, the contact distances solved from t0 (least squares),
    then, if an untouched solid is hit, the nearest translation that clears it by ``clearance``
    (times the scene scale).  None when the result is not ``cf`` (re-checked by pose_cf).  One
    pose of :func:`settle_poses`."""
    return settle_poses(ctx, cf, np.asarray(R, float)[None], np.asarray(t0, float)[None],
                        clearance)[0]


def settle_poses(ctx: Scene, cf: CF, Rs: FloatArray, t0s: FloatArray, clearance: float = 1e-4,
                 clear: bool = True) -> list[Pose | None]:
    """:func:`settle_pose` for a batch of orientations ``Rs`` (B,3,3) and translations ``t0s``
    (B,3): the projection onto the orientation constraints and the contact planes are computed
    for the whole batch at once, the translation and the pose check per pose.  ``clear=False``:
    a pose whose solved translation hits an untouched solid is None instead of being moved
    clear of it (a linear program per pose)."""
    Rs = np.asarray(Rs, float).reshape(-1, 3, 3)
    t0s = np.asarray(t0s, float).reshape(-1, 3)
    out: list[Pose | None] = [None] * len(Rs)
    W, D = alignments(ctx, cf)
    idx = np.arange(len(Rs))
    if W:
        k = len(W)
        Rr, res = project_rotations(Rs, np.broadcast_to(np.array(W), (len(Rs), k, 3)),
                                    np.broadcast_to(np.array(D), (len(Rs), k, 3)))
        keep = res <= TOL.align_accept
        Rs, idx = Rr[keep], idx[keep]
    if not len(idx):
        return out
    U, C, ok = contact_planes_many(ctx, Rs, cf)
    # the translations solved pose by pose, checked in one batch; the poses that hit an
    # untouched solid are cleared one by one
    first = []
    for kk, R, M, rhs, good in zip(idx, Rs, U, C, ok):
        if good:
            t = (t0s[kk] + np.linalg.lstsq(M, rhs - M @ t0s[kk], rcond=None)[0] if len(M)
                 else np.asarray(t0s[kk], float))
            first.append((int(kk), R, M, rhs, Pose.of(R, t)))
    for (i, R, M, rhs, p), got in zip(first, pose_cf_many(ctx, [f[4] for f in first])):
        out[i] = p if got == cf else (_clear_translation(ctx, cf, R, M, rhs, p.translation,
                                                         clearance) if clear else None)
    return out


def _clear_translation(ctx: Scene, cf: CF, R: FloatArray, M: FloatArray, rhs: FloatArray,
                       t: FloatArray, clearance: float) -> Pose | None:
    """The last step of :func:`settle_pose` at a projected orientation ``R`` whose contact
    planes are ``M t = rhs``, when the translation ``t`` that solves them is not a pose of
    ``cf``."""
    if not len(M):
        M, rhs = np.zeros((0, 3)), np.zeros(0)
    # The contacts hold but an untouched solid may be hit: slide within the contact constraints
    # to the translation nearest t that clears every other solid (on its currently best plane).
    touched = {ctx.env.feature(pc.other).solid for pc in cf}
    allp = _co_planes(ctx, R)
    clear = []
    for si in range(len(ctx.env.solids)):
        if si in touched:
            continue
        cand = [q for q in allp if q.solid == si]
        if cand:
            clear.append(max(cand, key=lambda q: float(q.u @ t - q.c)))
    if not clear:
        return None
    from scipy.optimize import linprog

    # minimise |t' - t|_1 subject to M t' = rhs and u·t' >= c + margin on the clearing planes
    margin = clearance * ctx.scale
    n = 3
    c_obj = np.concatenate([np.zeros(n), np.ones(n)])
    A_ub = [np.concatenate([-q.u, np.zeros(n)]) for q in clear]
    b_ub = [-(q.c + margin) for q in clear]
    for i in range(n):  # |t'_i - t_i| <= e_i
        e = np.zeros(n)
        e[i] = 1
        A_ub.append(np.concatenate([e, -e]))
        b_ub.append(t[i])
        A_ub.append(np.concatenate([-e, -e]))
        b_ub.append(-t[i])
    eq = {"A_eq": np.hstack([M, np.zeros((len(M), n))]), "b_eq": rhs} if len(M) else {}
    r = linprog(c_obj, A_ub=np.array(A_ub), b_ub=np.array(b_ub),
                bounds=[(None, None)] * n + [(0, None)] * n, method="highs", **eq)
    if r.status != 0:
        return None
    p = Pose.of(R, r.x[:n])
    return p if pose_cf(ctx, p) == cf else None

