"""Refutations of GCR candidate pairs: arguments the code can state that a relaxation B of a
primitive CF A has no pose next to any pose of A (docs/gcr.md, "What an edge means").

Each rule is a *necessary* condition for "some pose of A lies in the closure of B's poses";
a pair that violates it is refuted.  A rule must never refute a true edge, so every rule uses only
facts that hold at **every** pose of A (not only at A's witnesses), and the geometry of the
object and the environment, which is exact.  Notation: a pose p = (R, t) maps an object point x to
R x + t; N(a) = cone{n_f : f a face of the object whose closure holds a} is the (outward) normal
cone of the object primitive a; a PC (a, F) with an environment face F (unit outward normal n,
plane n·y = h) means that the object lies in n·y >= h and its points on that plane are cl a, so
-Rᵀn lies in the relative interior of N(a).

``touch``
    At a limit pose every PC (a', b') of B touches: R cl a' + t meets cl b'.  (Poses p_k of B
    converge to p; at p_k some z_k = R_k x_k + t_k with x_k in cl a' lies in cl b'; a subsequence
    of x_k converges in the compact cl a', and cl b' is closed.)  The rule looks for such a point
    z with linear constraints that hold at every pose of A: z in cl b'; z = R x + t with x a
    convex combination of the vertices of a'; for every face–face PC (f, F) of A the height of z
    above F is exactly the height of x above the plane of f in the object (Rᵀn = -n_f at every
    pose of A); for every other PC (a, F) of A, z is on or above F, on it when a' lies in cl a.
    The PC is refuted when that linear program is infeasible by more than ``TOL.refute_gap`` of
    the scene scale.
``reach``
    For every PC (a, F) of A on an environment face F (plane n·y = h), the object's height above
    F is fixed by the direction u = -Rᵀn, which lies in cl N(a), and for every face–face PC
    (f, G) of A satisfies u·n_f = n·n_G (a turn keeps dot products): the height of an object
    point x is u·(x_a - x) for any x_a in cl a.  An edge's cl N(a) ∩ S² is a great-circle arc,
    cut by those equations to the whole arc or a few points; a vertex's is a spherical polygon
    (the equations are not used there, which only widens the range); a face's is its normal.
    At a limit pose B's PC (a', b') touches at some z = R x + t, x in cl a', z in cl b', so the
    range of the heights of a''s vertices over those u must meet the range of n·z - h over cl b'
    (a linear program each way).  Refuted when the two ranges are apart by more than
    ``TOL.refute_gap`` of the scene scale: a box leaning on one bottom edge with a face flat on
    the riser cannot touch the riser with its top vertex, 0.5 m up at every roll, when the riser
    is 0.15 m high (the touch program, linear in the pose, cannot see the roll's bound).
``collinear``
    B's PC (a', b') puts an object edge a' on an environment edge b', and A keeps a' parallel to
    b' at every pose of A: by a face–face PC (f, G) with a' ∥ n_f and b' ∥ n_G (R d_a' = ∓n_G),
    or by two non-parallel world directions, each normal to b' and to R d_a' at every pose of A
    (the normal of a face G that A holds an edge parallel to a' on, or a face parallel to a'
    flat on), or by one such direction from an edge of a face f ⊃ a' that A holds on b' (R n_f
    is then normal to both edges and never parallel to that direction).  At a limit pose a'
    meets b' while parallel to it, so lies on the line of b'.  If A touches that solid with
    (a', F), b' an edge of the face F, A's contact set lies in a' and in the line's points in
    the solid, cl b'; if A touches it with (f, b'), f a face whose closure holds a', the
    contact set lies in cl f ∩ cl b', and the line meets the convex face cl f in cl a' alone.
    Either way A's PC on that solid would be on a' or b' or smaller, not the one A has: no pose
    of A is a limit pose.  Third case: A holds a face f ⊃ a' flat on the face F of which b' is
    an edge, and A's orientation is one rotation (two face–face PCs with non-parallel
    normals), at which a' ∥ b'; if f and F lie on the two sides of the common line (their
    inward directions from the edges, turned into the common plane, point apart), then with a'
    on the line cl f ∩ cl F lies in the line, inside cl a': a PC on a' or smaller, not (f, F).
``turn``
    Two PCs (a'ᵢ, Fᵢ), (a'ⱼ, Fⱼ) of B on environment faces that A also touches (A's PCs
    (aᵢ, Fᵢ), (aⱼ, Fⱼ)) need a rotation R near A's with yᵢ = -Rᵀnᵢ in relint N(a'ᵢ) and yⱼ in
    relint N(a'ⱼ); a rotation keeps yᵢ·yⱼ = nᵢ·nⱼ = c.  Near mᵢ = yᵢ(A), relint N(a'ᵢ) is
    mᵢ + relint Tᵢ exactly (a polyhedral cone is locally its tangent cone), with
    Tᵢ = cone{n_f : f ∋ a'ᵢ} + span{n_f : f ∋ aᵢ}.
    *c = ±1* (parallel faces): yⱼ = c yᵢ, so relint Tᵢ and relint(c Tⱼ) must meet; refuted when
    a plane properly separates them (Rockafellar, Thm 11.3), found by a linear program.
    *c = 0* (perpendicular faces): with δᵢ = yᵢ - mᵢ, yᵢ·yⱼ = α + β + δᵢ·δⱼ where α = mⱼ·δᵢ,
    β = mᵢ·δⱼ.  If α >= 0 on Tᵢ, β >= 0 on Tⱼ, and δᵢ·δⱼ >= 0 on Zᵢ × Zⱼ (Zᵢ the face of Tᵢ where
    α = 0, likewise Zⱼ), and α, β are not both identically zero, then yᵢ·yⱼ > 0 for all small
    (δᵢ, δⱼ) in relint Tᵢ × relint Tⱼ: by Hoffman's bound dist(δ, Z) <= H α(δ) on a polyhedral
    cone, |δᵢ·δⱼ| is at most a constant times |δ|(α + β) off Zᵢ × Zⱼ, which the linear part
    α + β > 0 dominates for small steps; so yᵢ·yⱼ = 0 is impossible (the mirror case with all
    signs reversed likewise).  The signs are checked on the generators of the cones, and must be
    the same for every mᵢ in relint N(aᵢ) and mⱼ in relint N(aⱼ) (every pose of A).

Pairs neither rule refutes go to the witness walk; a pair it does not confirm is *undecided*.
"""

from __future__ import annotations

import weakref

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from .contacts import CF, PC
from .geometry import EnvFeature, Solid
from .scene import Scene
from .tolerances import TOL

__all__ = ["RULES", "Refuter", "refute", "tangent_generators"]

FloatArray = NDArray[np.float64]

#: the refutation rules, in the order they are tried
RULES = ("touch", "reach", "collinear", "turn")


class Refuter:
    """The refutations of one primitive CF ``a`` against its relaxations (per-PC results kept:
    many relaxations share a PC)."""

    def __init__(self, ctx: Scene, a: CF) -> None:
        self.ctx = ctx
        self.a = a
        env = ctx.env
        self.by_solid = {env.feature(pc.other).solid: pc for pc in a}
        # the touch program reads only A's PCs on faces: shared by the CFs that have the same
        self._faces = frozenset(pc for pc in a if env.feature(pc.other).kind == "face")
        self._touch = _TOUCH.setdefault(ctx, {})
        self._reach = _REACH.setdefault(ctx, {})
        self._turn = _TURN.setdefault(ctx, {})

    def refute(self, b: CF) -> str | None:
        """The first rule of :data:`RULES` that refutes ``a`` → ``b``, or None."""
        pcs = list(b)
        env = self.ctx.env
        # a half-space's face, kept: A holds its primitive, which holds a', on the plane
        placed = [pc for pc in pcs if pc.other != self._big(pc).other
                  or len(env.solids[env.feature(pc.other).solid].b) > 1]
        for rule, memo, test in (("touch", self._touch, _touch_refuted),
                                 ("reach", self._reach, _reach_refuted)):
            for pc in placed:
                key = (pc, self._faces)
                if key not in memo:
                    memo[key] = test(self.ctx, self.a, pc)
                if memo[key]:
                    return rule
        for pc in pcs:
            if _collinear_refuted(self.ctx, self.a, self._big(pc), pc):
                return "collinear"
        faced = [pc for pc in pcs if self._same_face(pc)]
        for i in range(len(faced)):
            for j in range(i + 1, len(faced)):
                four = (self._big(faced[i]), faced[i], self._big(faced[j]), faced[j])
                if four not in self._turn:
                    self._turn[four] = _turn_refuted(self.ctx, *four)
                if self._turn[four]:
                    return "turn"
        return None

    def _big(self, pc: PC) -> PC:
        return self.by_solid[self.ctx.env.feature(pc.other).solid]

    def _same_face(self, pc: PC) -> bool:
        f = self.ctx.env.feature(pc.other)
        return f.kind == "face" and self._big(pc).other == pc.other


#: the touch programs' answers per scene, keyed by (B's PC, A's PCs on faces)
_TOUCH: weakref.WeakKeyDictionary[Scene, dict[tuple[PC, frozenset[PC]], bool]] = \
    weakref.WeakKeyDictionary()
#: the reach rule's answers per scene, keyed like the touch programs'
_REACH: weakref.WeakKeyDictionary[Scene, dict[tuple[PC, frozenset[PC]], bool]] = \
    weakref.WeakKeyDictionary()
#: the turn rule's answers per scene, keyed by the two PCs of A and the two of B they relax to
_TURN: weakref.WeakKeyDictionary[Scene, dict[tuple[PC, PC, PC, PC], bool]] = \
    weakref.WeakKeyDictionary()


def refute(ctx: Scene, a: CF, b: CF) -> str | None:
    """The rule that refutes the GCR candidate pair ``a`` → ``b`` (``b`` a relaxation of ``a``,
    :func:`gclosure.gcr.relaxes`), or None when none does (module docstring)."""
    return Refuter(ctx, a).refute(b)


# ---------------------------------------------------------------------------- collinear


def _collinear_refuted(ctx: Scene, a: CF, big: PC, pc: PC) -> bool:
    """B's PC ``pc`` = (a', b'), an object edge on an environment edge, when a' stays parallel
    to b' at every pose of A (:func:`_kept_parallel`) and A touches b''s solid with ``big`` =
    (a, F) such that a contact set of A in the line of b' would lie in cl a' ∩ cl b':
    (i) a = a' and F a face whose closure holds b' (A's contact set lies in a' and, a' on the
    line of b', in the line's points in the solid, cl b'); or (ii) F = b' and a a face whose
    closure holds a' (the contact set lies in cl a ∩ cl b', and the line of b' meets the convex
    face cl a in its edge cl a' alone).  At a limit pose a' meets b' while parallel to it, so
    lies on its line, and A's PC on that solid would be on a' or b' or smaller, not ``big``:
    no pose of A is a limit, refuted."""
    env, obj = ctx.env, ctx.obj
    if obj.primitive(pc.obj).kind != "edge":
        return False
    F, E = env.feature(big.other), env.feature(pc.other)
    if E.kind != "edge":
        return False
    pa = obj.primitive(big.obj)
    held = big.obj == pc.obj and F.kind == "face" and F.solid == E.solid and F.planes <= E.planes
    over = (big.other == pc.other and pa.kind == "face"
            and obj.primitive(pc.obj).vertices <= pa.vertices)
    if held or over:
        return _kept_parallel(ctx, a, pc, big.obj if over else None)
    return _apart_sides(ctx, a, big, pc)


def _apart_sides(ctx: Scene, a: CF, big: PC, pc: PC) -> bool:
    """(iii) of the collinear rule: A holds a face f ⊃ a' flat on the face F of which b' is an
    edge, and A's orientation is one rotation R (two face–face PCs with non-parallel normals).
    If R d_a' ∥ d_b' and, in the common plane, cl f lies on the other side of the line than
    cl F (R m_f · m_F < 0, m the inward directions from the edges), then with a' on b''s line
    cl f ∩ cl F lies in the line, so A's contact with the solid lies in cl a': not (f, F)."""
    env, obj = ctx.env, ctx.obj
    F, E = env.feature(big.other), env.feature(pc.other)
    pa = obj.primitive(big.obj)
    if not (pa.kind == "face" and F.kind == "face" and F.solid == E.solid
            and F.planes <= E.planes and obj.primitive(pc.obj).vertices <= pa.vertices):
        return False
    pairs = []
    for q in a:
        g = env.feature(q.other)
        if g.kind == "face" and obj.primitive(q.obj).kind == "face":
            pairs.append((ctx.FN[next(iter(obj.primitive(q.obj).faces))],
                          -env.solids[g.solid].A[next(iter(g.planes))]))
    two = next(((p, q) for k, p in enumerate(pairs) for q in pairs[k + 1:]
                if np.linalg.norm(np.cross(p[1], q[1])) >= TOL.parallel), None)
    if two is None:
        return False
    R = Rotation.align_vectors([two[0][1], two[1][1]], [two[0][0], two[1][0]])[0].as_matrix()
    if np.abs(R @ two[1][0] - two[1][1]).max() > TOL.parallel ** 0.5:
        return False  # the two pairs admit no common rotation: not A's
    vs = sorted(obj.primitive(pc.obj).vertices)
    d = ctx.V[vs[1]] - ctx.V[vs[0]]
    dE = np.asarray(E.direction, float)
    Rd = R @ d / np.linalg.norm(d)
    if np.linalg.norm(np.cross(Rd, dE)) >= TOL.parallel:
        return False
    S = env.solids[F.solid]
    nF = S.A[next(iter(F.planes))]
    others = E.planes - F.planes
    if len(others) != 1:
        return False
    (other,) = others
    mF = np.cross(nF, dE)
    mF = mF if mF @ S.A[other] < 0 else -mF  # into F, away from its other plane
    nf = ctx.FN[next(iter(pa.faces))]
    mf = np.cross(nf, d)
    inside = ctx.V[sorted(pa.vertices)].mean(axis=0) - ctx.V[vs].mean(axis=0)
    mf = mf if mf @ inside > 0 else -mf  # into f
    return float((R @ mf) @ mF) < -TOL.refute_cosine


def _kept_parallel(ctx: Scene, a: CF, pc: PC, face: str | None) -> bool:
    """Whether A's PCs keep the object edge a' = ``pc.obj`` parallel to the environment edge
    b' = ``pc.other`` at every pose of A (R d_a' ∥ d_b'), by one of:

    * a face–face PC (f, G) with a' ∥ n_f and b' ∥ n_G (R n_f = -n_G);
    * two non-parallel world directions n, each normal to b' and to R d_a' at every pose of A:
      n_G of a PC (c, G) on an environment face with c an edge parallel to a' (a' itself
      included), or c a face parallel to a' (d_a'·n_c = 0, R n_c = -n_G);
    * ``face``: A holds that face f (which holds a') on b', so R n_f is normal to d_b' and to
      R d_a'; with one direction n_G of an edge c ∥ a' of f on G, R n_f is never parallel to
      n_G (f's plane would be G's and its contact with G a face's, not c's), so the two
      directions normal to both edges span a plane: R d_a' ∥ d_b'."""
    env, obj = ctx.env, ctx.obj
    d = ctx.E[int(pc.obj[1:]) - 1]
    dE = np.asarray(env.feature(pc.other).direction, float)
    normals, of_face = [], False
    for q in a:
        g = env.feature(q.other)
        if g.kind != "face":
            continue
        nG = env.solids[g.solid].A[next(iter(g.planes))]
        c = obj.primitive(q.obj)
        if c.kind == "face":
            nf = ctx.FN[next(iter(c.faces))]
            if (np.linalg.norm(np.cross(d, nf)) < TOL.parallel
                    and np.linalg.norm(np.cross(dE, nG)) < TOL.parallel):
                return True
            if abs(d @ nf) >= TOL.parallel:
                continue
        elif c.kind != "edge" or np.linalg.norm(np.cross(d, ctx.E[int(q.obj[1:]) - 1])) \
                >= TOL.parallel:
            continue
        if abs(dE @ nG) >= TOL.parallel:
            continue  # R d_a' is normal to n_G, d_b' is not: never parallel (no use here)
        normals.append(nG)
        if face is not None and c.kind == "edge" and c.vertices <= obj.primitive(face).vertices:
            of_face = True
    if of_face:
        return True
    return any(np.linalg.norm(np.cross(m, n)) >= TOL.parallel
               for k, m in enumerate(normals) for n in normals[k + 1:])


# ---------------------------------------------------------------------------- touch


def _touch_refuted(ctx: Scene, a: CF, pc: PC) -> bool:
    return not _touch_feasible(ctx, a, pc)


def _touch_feasible(ctx: Scene, a: CF, pc: PC) -> bool:
    """Whether some point z can be where the object primitive ``pc.obj`` touches the environment
    feature ``pc.other`` at a pose of ``a`` (the linear program of the ``touch`` rule)."""
    obj, env = ctx.obj, ctx.env
    feat = env.feature(pc.other)
    S = env.solids[feat.solid]
    prim = obj.primitive(pc.obj)
    verts = sorted(prim.vertices)
    nv = len(verts)
    # variables: z (3), lambda (nv), s (1); minimise s
    n = 3 + nv + 1
    A_ub, b_ub, A_eq, b_eq = [], [], [], []

    def row(zc: FloatArray, lam: FloatArray | None = None, s: float = 0.0) -> FloatArray:
        r = np.zeros(n)
        r[:3] = zc
        if lam is not None:
            r[3:3 + nv] = lam
        r[-1] = s
        return r

    for k in range(len(S.b)):  # z in cl b'
        if k in feat.planes:  # |A_k z - b_k| <= s
            A_ub.append(row(S.A[k], s=-1.0))
            b_ub.append(S.b[k])
            A_ub.append(row(-S.A[k], s=-1.0))
            b_ub.append(-S.b[k])
        else:  # A_k z <= b_k + s
            A_ub.append(row(S.A[k], s=-1.0))
            b_ub.append(S.b[k])
    A_eq.append(row(np.zeros(3), np.ones(nv)))  # sum lambda = 1
    b_eq.append(1.0)
    V = ctx.V[verts]
    for big in a:
        g = env.feature(big.other)
        if g.kind != "face":
            continue
        k = next(iter(g.planes))
        nrm, h = env.solids[g.solid].A[k], float(env.solids[g.solid].b[k])
        pa = obj.primitive(big.obj)
        if pa.kind == "face":
            f = next(iter(pa.faces))
            height = ctx.FD[f] - V @ ctx.FN[f]  # height of each vertex above the plane of f
            # |n.z - h - sum lambda height| <= s
            A_ub.append(row(nrm, -height, -1.0))
            b_ub.append(h)
            A_ub.append(row(-nrm, height, -1.0))
            b_ub.append(-h)
        elif prim.vertices <= pa.vertices:  # a' in cl a: on the plane
            A_ub.append(row(nrm, s=-1.0))
            b_ub.append(h)
            A_ub.append(row(-nrm, s=-1.0))
            b_ub.append(-h)
        else:  # on or above the plane: -n.z <= -h + s
            A_ub.append(row(-nrm, s=-1.0))
            b_ub.append(-h)
    c = np.zeros(n)
    c[-1] = 1.0
    bounds = [(None, None)] * 3 + [(0.0, None)] * nv + [(0.0, None)]
    out = linprog(c, A_ub=np.array(A_ub), b_ub=np.array(b_ub), A_eq=np.array(A_eq),
                  b_eq=np.array(b_eq), bounds=bounds, method="highs")
    if out.status != 0:  # not solved: no refutation
        return True
    return float(out.fun) <= TOL.refute_gap * ctx.scale


# ---------------------------------------------------------------------------- reach


def _reach_refuted(ctx: Scene, a: CF, pc: PC) -> bool:
    """Whether the heights of ``pc.obj`` above some face A touches, over every pose of A, miss
    the heights of ``pc.other`` above that face (the ``reach`` rule)."""
    obj, env = ctx.obj, ctx.env
    feat = env.feature(pc.other)
    S = env.solids[feat.solid]
    V = ctx.V[sorted(obj.primitive(pc.obj).vertices)]
    gap = TOL.refute_gap * ctx.scale
    on_faces = []
    for q in a:
        g = env.feature(q.other)
        if g.kind == "face":
            k = next(iter(g.planes))
            on_faces.append((q, env.solids[g.solid].A[k], float(env.solids[g.solid].b[k])))
    pins = [(ctx.FN[next(iter(obj.primitive(q.obj).faces))], nG) for q, nG, _ in on_faces
            if obj.primitive(q.obj).kind == "face"]
    for q, nF, h in on_faces:
        span = _height_span(S, feat, nF)
        if span is None:
            continue
        lo, hi = span  # of n·z over cl b'; heights above F subtract h
        x_a = ctx.V[min(obj.primitive(q.obj).vertices)]
        got = _extremes(ctx, q.obj, x_a - V, [(nf, float(nF @ nG)) for nf, nG in pins])
        if got is None:
            continue
        hmin, hmax = got
        if hmin > hi - h + gap or hmax < lo - h - gap:
            return True
    return False


def _height_span(S: Solid, feat: EnvFeature, n: FloatArray) -> tuple[float, float] | None:
    """min and max of n·z over the closure of the solid's feature (±inf when unbounded; None
    when a program is not solved)."""
    A_eq = S.A[sorted(feat.planes)]
    b_eq = S.b[sorted(feat.planes)]
    rest = [k for k in range(len(S.b)) if k not in feat.planes]
    A_ub = S.A[rest] if rest else None
    b_ub = S.b[rest] if rest else None
    out = []
    for sgn in (1.0, -1.0):
        r = linprog(sgn * n, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq,
                    bounds=[(None, None)] * 3, method="highs")
        if r.status == 3:
            out.append(-np.inf)
        elif r.status == 0:
            out.append(float(r.fun))
        else:
            return None
    return out[0], -out[1]


def _extremes(ctx: Scene, label: str, D: FloatArray, pins: list[tuple[FloatArray, float]]
              ) -> tuple[float, float] | None:
    """min and max of u·d over the rows d of ``D`` and the unit u in cl N(label) (object frame)
    with u·n_f = c for every pin (n_f, c) (pins are used for edges only); None when the pins
    leave no direction (round-off: no bound is claimed)."""
    obj = ctx.obj
    prim = obj.primitive(label)
    faces = sorted(prim.faces)
    if prim.kind == "face":
        vals = D @ ctx.FN[faces[0]]
        return float(vals.min()), float(vals.max())
    if prim.kind == "edge":
        p, q = ctx.FN[faces[0]], ctx.FN[faces[1]]
        phi, w = _arc(p, q)
        pts = None  # None: the whole arc
        for nf, c in pins:
            al, be = float(p @ nf), float(w @ nf)
            r = float(np.hypot(al, be))
            if r <= TOL.refute_cosine:
                if abs(c) <= TOL.refute_cosine:
                    continue
                return None
            if pts is None:
                if abs(c) > r + TOL.refute_cosine:
                    return None
                psi, off = np.arctan2(be, al), np.arccos(np.clip(c / r, -1.0, 1.0))
                cand = [(psi + s * off) % (2 * np.pi) for s in (1.0, -1.0)]
                cand = [x - 2 * np.pi if x > np.pi else x for x in cand]
                pts = [min(max(x, 0.0), phi) for x in cand
                       if -TOL.refute_cosine <= x <= phi + TOL.refute_cosine]
            else:
                pts = [x for x in pts
                       if abs(np.cos(x) * al + np.sin(x) * be - c) <= np.sqrt(TOL.refute_cosine)]
            if not pts:
                return None
        if pts is not None:
            U = np.array([np.cos(x) * p + np.sin(x) * w for x in pts])
            vals = D @ U.T
            return float(vals.min()), float(vals.max())
        lo, hi = _arc_range(p, w, phi, D)
        return float(lo.min()), float(hi.max())
    # a vertex: the spherical polygon of its faces' normals, bounded by the arcs of its edges
    N = ctx.FN[faces]
    lo_all, hi_all = [], []
    for e in range(obj.n_edges):
        pe = obj.primitive(f"e{e + 1}")
        if not prim.vertices <= pe.vertices:
            continue
        f1, f2 = sorted(pe.faces)
        p, q = ctx.FN[f1], ctx.FN[f2]
        phi, w = _arc(p, q)
        lo, hi = _arc_range(p, w, phi, D)
        lo_all.append(lo)
        hi_all.append(hi)
    lo = np.min(lo_all, axis=0)
    hi = np.max(hi_all, axis=0)
    # inside the polygon: u = ±d/|d| when that direction is in the cone of the normals
    for i, d in enumerate(D):
        nd = float(np.linalg.norm(d))
        if nd == 0.0:
            lo[i], hi[i] = min(lo[i], 0.0), max(hi[i], 0.0)
            continue
        if _in_cone(N, d / nd):
            hi[i] = nd
        if _in_cone(N, -d / nd):
            lo[i] = -nd
    return float(lo.min()), float(hi.max())


def _arc(p: FloatArray, q: FloatArray) -> tuple[float, FloatArray]:
    """The great-circle arc from unit p to unit q: its angle and the unit w ⟂ p towards q."""
    w = q - (p @ q) * p
    return float(np.arccos(np.clip(p @ q, -1.0, 1.0))), w / np.linalg.norm(w)


def _arc_range(p: FloatArray, w: FloatArray, phi: float, D: FloatArray
               ) -> tuple[FloatArray, FloatArray]:
    """Per row d of ``D``, min and max of u·d over u = cos x p + sin x w, x in [0, phi]."""
    A, B = D @ p, D @ w
    cands = [np.zeros(len(D)), np.full(len(D), phi)]
    base = np.arctan2(B, A)  # the maximum; the minimum is half a turn away (phi < pi)
    for k in (0.0, np.pi, -np.pi):
        x = base + k
        cands.append(np.where((x >= 0.0) & (x <= phi), x, 0.0))
    X = np.stack(cands, axis=1)
    vals = np.cos(X) * A[:, None] + np.sin(X) * B[:, None]
    return vals.min(axis=1), vals.max(axis=1)


def _in_cone(N: FloatArray, u: FloatArray) -> bool:
    """Whether unit u is (within round-off) a non-negative combination of the rows of N."""
    from scipy.optimize import nnls

    _, res = nnls(N.T, u)
    return bool(res <= np.sqrt(TOL.refute_cosine))


# ---------------------------------------------------------------------------- turn


def tangent_generators(ctx: Scene, small: str, big: str) -> FloatArray:
    """Generators (rows) of T = cone{n_f : f ∋ small} + span{n_f : f ∋ big} (object frame):
    the tangent cone of N(small) at a direction in relint N(big), for ``small`` in cl ``big``."""
    ps, pb = ctx.obj.primitive(small), ctx.obj.primitive(big)
    g = [ctx.FN[f] for f in sorted(ps.faces)]
    g += [-ctx.FN[f] for f in sorted(pb.faces)]
    return np.array(g, float).reshape(-1, 3)


def _sign_over(ctx: Scene, g: FloatArray, big: str) -> int | None:
    """The sign of m·g for every m in relint N(big): +1, -1, 0 (identically zero) or None
    (it changes)."""
    vals = ctx.FN[sorted(ctx.obj.primitive(big).faces)] @ g
    tol = TOL.refute_cosine
    if (np.abs(vals) <= tol).all():
        return 0
    if (vals >= -tol).all():
        return 1
    if (vals <= tol).all():
        return -1
    return None


def _turn_refuted(ctx: Scene, big_i: PC, pc_i: PC, big_j: PC, pc_j: PC) -> bool:
    env = ctx.env
    fi, fj = env.feature(pc_i.other), env.feature(pc_j.other)
    ni = env.solids[fi.solid].A[next(iter(fi.planes))]
    nj = env.solids[fj.solid].A[next(iter(fj.planes))]
    c = float(ni @ nj)
    tol = TOL.refute_cosine
    Ti = tangent_generators(ctx, pc_i.obj, big_i.obj)
    Tj = tangent_generators(ctx, pc_j.obj, big_j.obj)
    if abs(abs(c) - 1.0) <= tol:
        return _properly_separated(Ti, np.sign(c) * Tj)
    if abs(c) > tol:
        return False
    sa = [_sign_over(ctx, g, big_j.obj) for g in Ti]  # alpha = m_j . delta_i
    sb = [_sign_over(ctx, g, big_i.obj) for g in Tj]  # beta = m_i . delta_j
    if None in sa or None in sb:
        return False
    if all(x == 0 for x in sa) and all(x == 0 for x in sb):
        return False
    for sgn in (1, -1):
        if all(x in (0, sgn) for x in sa) and all(x in (0, sgn) for x in sb):
            Zi = Ti[[x == 0 for x in sa]]
            Zj = Tj[[x == 0 for x in sb]]
            if not len(Zi) or not len(Zj) or (sgn * (Zi @ Zj.T) >= -tol).all():
                return True
    return False


def _properly_separated(G1: FloatArray, G2: FloatArray) -> bool:
    """Whether a plane through 0 properly separates cone(G1) and cone(G2) (rows generate), i.e.
    their relative interiors are disjoint: max Σ h·g₁ - Σ h·g₂ over h in [-1, 1]³ with h·g₁ >= 0,
    h·g₂ <= 0 is positive."""
    c = -(G1.sum(axis=0) - G2.sum(axis=0))
    A_ub = np.concatenate([-G1, G2])
    out = linprog(c, A_ub=A_ub, b_ub=np.zeros(len(A_ub)), bounds=[(-1.0, 1.0)] * 3,
                  method="highs")
    if out.status != 0:
        return False
    h = out.x
    if (A_ub @ h > TOL.refute_cosine).any():
        return False
    return -float(out.fun) > np.sqrt(TOL.refute_cosine)

