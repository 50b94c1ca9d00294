"""The GCR graph of primitive ECFs (method.md §7; Xiao & Ji's goal-contact relaxation).

Two primitive CFs A (more constrained) and B are adjacent when the object can pass from one
straight into the other: some pose of A lies in the closure of the poses of B.

* **Necessary (combinatorial)**: every PC (a', b') of B relaxes a PC (a, b) of A on the same
  solid: a' lies in the closure of a on the object and b' in the closure of b in the
  environment.  ∅ relaxes everything.
* **Refuted**: a necessary geometric condition fails at every pose of A
  (:mod:`gclosure.refutations`: B's pairs cannot all touch; B's contacts on two faces cannot
  turn together).
* **Confirmed (geometric witness)**: poses of B arbitrarily close to a pose of A — found by
  stepping from A's witnesses by ever smaller amounts inside B's stratum (B's alignments kept
  exactly, its contact distances re-solved) and re-checking the CF at each step.
* **Undecided**: neither; reported in the graph (``G.graph["undecided"]``), never an edge.

An edge is listed only with a witness; :func:`gcr_graph` records it on the edge, and the
decision counts in ``G.graph`` (see :func:`gcr_graph`).
"""

from __future__ import annotations

import itertools
from typing import NamedTuple

import networkx as nx
import numpy as np
from scipy.optimize import linprog
from scipy.spatial.transform import Rotation

from .contacts import CF, EMPTY, PC
from .progress import stage
from .ecf import ECFEnumeration
from .refutations import RULES, Refuter, tangent_generators
from .scene import (Pose, Scene, alignments, clip_halfspace, contact_planes,
                    contact_planes_many, face_pc_planes, ordered_polygon, pc_planes, pose_cf,
                    pose_cf_many)
from .so3 import cross3, project_rotations
from .tolerances import TOL

__all__ = ["Nodes", "gcr_graph", "gcr_into", "nodes_of", "relaxes", "step_into"]

#: what :func:`_edges_from` says about one candidate pair: a witness pose (confirmed), the name
#: of the refuting rule, or None (undecided)
Outcome = Pose | str | None

#: Step sizes (fractions of the scene scale, and radians) of the witness walk; each must succeed.
WITNESS_STEPS = (1e-2, 1e-4)
#: the batches of :func:`_witness` (random turns per step size and pose of A), which
#: :func:`_first_walks` runs for all pairs at once
FIRST_BATCHES = (4, 16, 64)
#: CFs per chunk of work: the unit of progress, of sharing between workers, and of the batches
#: in which the walks of all the chunk's pairs run
CHUNK = 128


def relaxes(res: ECFEnumeration, a: CF, b: CF) -> bool:
    """The combinatorial condition: every PC of ``b`` relaxes a PC of ``a`` on the same solid."""
    obj, env = res.obj, res.env
    by_solid = {env.feature(pc.other).solid: pc for pc in a}
    for pc in b:
        f = env.feature(pc.other)
        big = by_solid.get(f.solid)
        if big is None:
            return False
        if not (obj.contains(big.obj, pc.obj) and env.contains(big.other, pc.other)):
            return False
    return True


def step_into(ctx: Scene, a: CF, pose: Pose, b: CF, seed: int = 0) -> Pose | None:
    """A pose of ``b`` (a relaxation of ``a``) next to ``pose`` (a pose of ``a``): the witness
    walk of the GCR graph from that one pose, at every step size of WITNESS_STEPS (the last,
    10⁻⁴ of the scale and 10⁻⁴ rad, is what is returned); None when the walk fails."""
    rng = np.random.default_rng([seed, 29])
    return _witness(ctx, a, [pose], b, rng)


def _relaxations(res: ECFEnumeration, pc: PC, valid_pcs: set[PC]) -> list[PC | None]:
    """``pc`` given up (None) or relaxed to a valid PC on the same solid, in PC order."""
    key = ("gcr-relaxations", pc)  # valid_pcs: those of res.primitive_cfs, always
    got: list[PC | None] = res.memo(key, lambda: _relaxations_of(res, pc, valid_pcs))
    return got


def _relaxations_of(res: ECFEnumeration, pc: PC, valid_pcs: set[PC]) -> list[PC | None]:
    obj, env = res.obj, res.env
    out: list[PC | None] = [None]  # the contact may be given up
    for q in sorted(valid_pcs, key=PC.sort_key):
        if (env.feature(q.other).solid == env.feature(pc.other).solid
                and obj.contains(pc.obj, q.obj) and env.contains(pc.other, q.other)):
            out.append(q)
    return out


def _away(ctx: Scene, a: CF, w: Pose, kept: set[int]) -> np.ndarray:
    """The sum of the contact-plane normals, at ``w``, of the solids ``a`` touches and the
    relaxation (touching ``kept``) gives up: the direction the walk moves off them."""
    away = np.zeros(3)
    dropped = CF(pc for pc in a if ctx.env.feature(pc.other).solid not in kept)
    if dropped:
        for u, _ in contact_planes(ctx, w.rotation, dropped) or []:
            away += u
    return away


#: the second stage, for pairs the first walk leaves: poses of A drawn in its stratum (count per
#: spread, radians and fractions of the scale), and the random batches after the aimed turns
DEEP_POSES = ((8, 0.3),)
DEEP_BATCHES = (64,)
#: at most this many pose checks per batch of the second stage (each costs a full pose_cf)
DEEP_CHECKS = 16
#: the shifted poses of A (:func:`_shifted_poses`): how far inside B's features they aim at
#: most (a fraction of the scale), and how many further rotations of A they try
SHIFT_MARGIN = 0.1
SHIFT_TURNS = 24


def _deep_witness(ctx: Scene, res: ECFEnumeration, a: CF, b: CF, rng: np.random.Generator,
                  first: int = 0) -> Pose | None:
    """The second, longer walk for a pair the first one missed, in rounds that stop at the
    first witness: (1) aimed turns (:class:`_Aim`) from every witness of ``a``; (2) from
    witnesses of ``a`` shifted inside its stratum so that B's pairs touch
    (:func:`_shifted_poses`: a vertex that hangs over a step's edge at every witness), aimed
    then random turns; (3) from further poses of ``a`` drawn in its stratum, aimed then larger
    random batches; (4) when ``a`` holds an edge flat on a face, shifted poses turned about
    that face's normal; (5) a first-order motion (:func:`_first_order_witness`), from A's
    witnesses, then from shifted poses that may keep a vertex on a plane of B's solid; (6)
    from the poses of ``a`` drawn across its stratum that are nearest to touching B's features
    (:func:`_drawn_poses`, :func:`_nearest_poses`); (7) the motions of (5) and (5b) from the
    nearest of many more poses of ``a`` drawn at once (:func:`_dense_poses`).  Round (5b),
    after (5): a turn about the line through B's contact points (:func:`_pivot_witness`);
    (5c) turns off a branch point of B's orientations inside A's (:func:`_branch_witness`);
    (5d) from shifted poses where an edge of B lies along its environment edge, a turn that
    tilts it across (:func:`_collinear_witness`); (8), last, the first-order motion from poses
    of A where B's environment corners lie inside the faces B puts on them
    (:func:`_covering_poses`).
    ``first``: round (1) starts at that witness (:func:`_deep_walks` has tried the ones before
    with this stream)."""
    W, D = alignments(ctx, b)
    kept = {ctx.env.feature(pc.other).solid for pc in b}

    def walk(poses: list[Pose], batches: tuple[int, ...]) -> Pose | None:
        for w in poses:
            away = _away(ctx, a, w, kept)
            aim = _Aim(ctx, a, w, b)
            best = None
            for step in WITNESS_STEPS:
                best = _step(ctx, w, b, W, D, away, step, rng, batches, aim, DEEP_CHECKS)
                if best is None:
                    break
            if best is not None:
                return best
        return None

    found = walk(res.witnesses[a][first:], ())
    if found is None:
        found = walk([p for w in res.witnesses[a][:2] for p in _shifted_poses(ctx, a, w, b, rng)],
                     DEEP_BATCHES[:1])
    for n, spread in DEEP_POSES:
        if found is None:
            found = walk(res.sample_poses(a, n, rng, spread), DEEP_BATCHES)
    if found is None and any(ctx.obj.primitive(pc.obj).kind == "edge"
                             and ctx.env.feature(pc.other).kind == "face" for pc in a):
        # (4) A holds an edge flat on a face: its witnesses may all have the wrong end of the
        # edge down (an edge on the step's riser reaching above the step: only its lower vertex
        # can stay on the riser); turns about the face's normal, evenly spaced
        found = walk([p for w in res.witnesses[a][:2]
                      for p in _shifted_poses(ctx, a, w, b, rng, edges=True)], DEEP_BATCHES[:1])
    if found is None:  # (5) the first-order motion that keeps B's contacts and breaks A's others
        for w in res.witnesses[a][:4]:
            found = _first_order_witness(ctx, a, w, b)
            if found is not None:
                break
    lined_up: list[Pose] | None = None
    if found is None:
        # (5, shifted) the same from poses of A where B's pairs touch, a vertex that A holds
        # on a plane of B's solid allowed to stay on it (a box's corner at the foot of a
        # crate's side, which rises up the side as the box tilts onto it); a stream of their
        # own, so that the rounds after draw what they drew before
        own = np.random.default_rng(SHIFT_SEED)
        lined_up = [p for w in res.witnesses[a][:2]
                    for p in _shifted_poses(ctx, a, w, b, own, partial=True)]
        for w in lined_up:
            found = _first_order_witness(ctx, a, w, b)
            if found is not None:
                break
    if found is None:  # (5b) a turn about the line through B's contact points
        for w in res.witnesses[a][:4]:
            found = _pivot_witness(ctx, a, w, b)
            if found is not None:
                break
    if found is None:  # (5c) off a branch point of B's orientations inside A's
        for w in res.witnesses[a][:2]:
            found = _branch_witness(ctx, a, w, b)
            if found is not None:
                break
    if found is None and lined_up:
        # (5d) from the shifted poses where an edge of B's lies along its environment edge: a
        # turn about a point of the common line, tilting the edge across it
        for w in lined_up:
            found = _collinear_witness(ctx, a, w, b)
            if found is not None:
                break
    if found is None:
        # (6) poses of A drawn across its stratum, nearest to touching B's features first: a
        # vertex that reaches the riser below the step's edge only at some turns of A
        found = walk(_nearest_poses(ctx, b, _drawn_poses(res, a))[:NEAR_STARTS],
                     DEEP_BATCHES[:1])
    if found is None:
        # (7) the motions of rounds 5 and 5b from many more poses of A, nearest first: a
        # vertex that is below the step's edge at one drawn pose of A in a hundred
        dense = _nearest_poses(ctx, b, _dense_poses(res, a), crossing=True)
        for w in dense[:DENSE_STARTS]:
            found = _first_order_witness(ctx, a, w, b) or _pivot_witness(ctx, a, w, b)
            if found is not None:
                break
    if found is None:
        # (8) the first-order motion from poses of A where B's environment corners lie inside
        # the object faces B puts on them (a box leaning on an edge, its face flat on a crate's
        # side, tilting onto the side's top corner and a floor vertex: at A's witnesses the
        # face does not cover the corner)
        for cover in [p for wa in res.witnesses[a][:2] for p in _covering_poses(ctx, a, wa, b)]:
            found = _first_order_witness(ctx, a, cover, b)
            if found is not None:
                break
    return found


def _covering_poses(ctx: Scene, a: CF, w: Pose, b: CF) -> list[Pose]:
    """Poses of ``a`` at which every environment vertex that ``b`` puts on an object face
    lies inside that face by a margin: at the rotation of ``w`` and at SHIFT_TURNS - 1 turns
    about the normal of A's first face flat on a face (projected onto A's alignments), the
    translation solves a linear program — A's contact planes exactly, each such vertex inside
    every edge of its face's polygon by a margin, which is maximised (up to SHIFT_MARGIN of the
    scale).  Each pose is re-checked by pose_cf; none when ``b`` has no face–vertex pair."""
    corners = [(ctx.obj.primitive(pc.obj), np.asarray(ctx.env.feature(pc.other).point, float))
               for pc in sorted(b, key=PC.sort_key)
               if ctx.obj.primitive(pc.obj).kind == "face"
               and ctx.env.feature(pc.other).kind == "vertex"]
    flat = [pc for pc in a if ctx.env.feature(pc.other).kind == "face"
            and ctx.obj.primitive(pc.obj).kind == "face"]
    if not corners or not flat:
        return []
    W, D = alignments(ctx, a)
    f = ctx.env.feature(flat[0].other)
    n = ctx.env.solids[f.solid].A[next(iter(f.planes))]
    ang = 2 * np.pi * np.arange(SHIFT_TURNS) / SHIFT_TURNS
    turns = Rotation.from_rotvec(ang[:, None] * n[None]).as_matrix() @ w.rotation
    if W:
        turns, r = project_rotations(turns, np.broadcast_to(np.array(W), (len(turns), len(W), 3)),
                                     np.broadcast_to(np.array(D), (len(turns), len(D), 3)))
        turns = turns[r < TOL.align_accept]
    out: list[Pose] = []
    PU, PC_, pok = contact_planes_many(ctx, turns, a)
    for R, U_, C_, good in zip(turns, PU, PC_, pok):
        if not good:
            continue
        A_eq = [np.append(U_[i], 0.0) for i in range(U_.shape[0])]
        b_eq = [float(C_[i]) for i in range(U_.shape[0])]
        A_ub: list[np.ndarray] = []
        b_ub: list[float] = []
        for face, p in corners:
            fn = R @ ctx.FN[next(iter(face.faces))]
            poly = ordered_polygon(ctx.V[sorted(face.vertices)] @ R.T, fn)
            mid = poly.mean(axis=0)
            for j in range(len(poly)):
                m = cross3(fn, poly[(j + 1) % len(poly)] - poly[j])
                m = m / np.linalg.norm(m)
                if m @ (mid - poly[j]) < 0:
                    m = -m
                # m·(p - (x_j + t)) >= mu: the corner inside the edge's side of the face
                A_ub.append(np.append(m, 1.0))
                b_ub.append(float(m @ (p - poly[j])))
        q = _widest(ctx, a, R, A_ub, b_ub, A_eq, b_eq)
        if q is not None:
            out.append(q)
    return out


def _widest(ctx: Scene, a: CF, R: np.ndarray, A_ub: list, b_ub: list, A_eq: list, b_eq: list
            ) -> Pose | None:
    """The pose of ``a`` at rotation ``R`` whose translation t maximises the common margin mu
    (up to SHIFT_MARGIN of the scale) of ``A_ub·(t, mu) <= b_ub`` under ``A_eq·(t, mu) = b_eq``,
    when that margin is positive and pose_cf reads the pose as ``a``; else None."""
    got = linprog(np.array([0, 0, 0, -1.0]), A_ub=np.array(A_ub) if A_ub else None,
                  b_ub=np.array(b_ub) if b_ub else None,
                  A_eq=np.array(A_eq) if A_eq else None, b_eq=np.array(b_eq) if b_eq else None,
                  bounds=[(None, None)] * 3 + [(None, SHIFT_MARGIN * ctx.scale)], method="highs")
    if got.status != 0 or got.x[3] <= 0:
        return None
    q = Pose.of(R, got.x[:3])
    return q if pose_cf(ctx, q) == a else None


#: round (7) of the second stage: perturbations of A's witnesses drawn at once (spread in
#: radians and fractions of the scale), and how many of the nearest poses it starts from
DENSE_DRAWS = 4096
DENSE_SPREAD = 1.0
DENSE_STARTS = 8
#: the stream of round (7)'s poses
DENSE_SEED = 2026_12_25


def _dense_poses(res: ECFEnumeration, a: CF) -> list[Pose]:
    """Round (7)'s poses of ``a`` (:meth:`ECFEnumeration.draw_poses`): drawn once per CF from a
    stream of the CF's own, so they depend on neither the seed nor the order of work."""
    import zlib

    key = zlib.crc32("|".join(sorted(str(pc) for pc in a)).encode())
    return res.memo(("gcr-dense", a), lambda: res.draw_poses(
        a, DENSE_DRAWS, np.random.default_rng([DENSE_SEED, key]), DENSE_SPREAD))


#: round (6) of the second stage: poses of A drawn (spread in radians and fractions of the
#: scale) and how many of the nearest the walk starts from
NEAR_DRAWS = 48
NEAR_SPREAD = 1.0
NEAR_STARTS = 4


def _drawn_poses(res: ECFEnumeration, a: CF) -> list[Pose]:
    """Round (6)'s poses of ``a``: drawn once per CF (many relaxations share it) from a stream of
    the CF's own, so they depend on neither the seed nor the order of work."""
    import zlib

    key = zlib.crc32("|".join(sorted(str(pc) for pc in a)).encode())
    return res.memo(("gcr-near", a), lambda: res.sample_poses(
        a, NEAR_DRAWS, np.random.default_rng([NEAR_SEED, key]), NEAR_SPREAD))


#: the stream of round (6)'s drawn poses
NEAR_SEED = 2026_12_24


def _nearest_poses(ctx: Scene, b: CF, poses: list[Pose], crossing: bool = False
                   ) -> list[Pose]:
    """``poses`` ordered by how far B's primitives are from touching B's features (stable):
    per PC of B, the least over the object primitive's vertices of the largest violation of
    the feature's planes (its own planes as equations, the solid's others as inequalities);
    summed over the PCs.  ``crossing``: for an object edge on an environment edge, the
    violation at the point of the object's segment nearest the environment edge's line
    instead (an edge that straddles the step's edge touches it with neither end near it)."""
    if not poses:
        return []
    Rs = np.array([p.rotation for p in poses])
    ts = np.array([p.translation for p in poses])
    score = np.zeros(len(poses))
    for pc in b:
        f = ctx.env.feature(pc.other)
        S = ctx.env.solids[f.solid]
        V = ctx.V[sorted(ctx.obj.primitive(pc.obj).vertices)]
        Z = np.einsum("nij,vj->nvi", Rs, V) + ts[:, None, :]  # (n, v, 3)
        if crossing and len(V) == 2 and f.kind == "edge":
            d = np.asarray(f.direction, float)
            e = Z[:, 1] - Z[:, 0]
            w0 = Z[:, 0] - np.asarray(f.point, float)
            a_, b_, dd, ee = _dots(e, e), e @ d, _dots(e, w0), w0 @ d
            den = a_ - b_ * b_  # |d| = 1
            sc = np.where(den > TOL.parallel * a_, (b_ * ee - dd) / np.where(den > 0, den, 1.0),
                          0.5)
            Z = (Z[:, 0] + np.clip(sc, 0.0, 1.0)[:, None] * e)[:, None, :]
        G = Z @ S.A.T - S.b  # (n, v, k)
        own = np.zeros(len(S.b), dtype=bool)
        own[sorted(f.planes)] = True
        viol = np.where(own, np.abs(G), np.maximum(G, 0.0)).max(axis=-1)
        score += viol.min(axis=1)
    order = np.argsort(score, kind="stable")
    return [poses[i] for i in order]


#: (kind, point, normal, solid): a contact point of a pose and the first-order change of its
#: gap under a small motion δx = ω × x + τ of the object: ``"obj"`` an object point against a
#: fixed plane of normal n (δgap = n·δx at the point), ``"env"`` a fixed environment point
#: against a moving object face of outward normal n (δgap = -n·δx at the point)
_Gap = tuple[str, np.ndarray, np.ndarray, int]


def _contact_gaps(ctx: Scene, pose: Pose, cf: CF) -> list[_Gap] | None:
    """The contact points of ``cf``'s pairs at ``pose`` (corners of each contact set), as the
    gaps whose first-order change a small motion gives; None when some pair has none."""
    R, t = pose.rotation, pose.translation
    X = ctx.V @ R.T + t
    out: list[_Gap] = []
    for pc in cf:
        prim = ctx.obj.primitive(pc.obj)
        f = ctx.env.feature(pc.other)
        S = ctx.env.solids[f.solid]
        P = X[sorted(prim.vertices)]
        if prim.kind == "edge" and f.kind == "edge":  # the crossing of the two lines
            d1 = P[1] - P[0]
            d2 = np.asarray(f.direction, float)
            n = cross3(d1, d2)
            if np.linalg.norm(n) <= TOL.parallel:
                return None
            n = n / np.linalg.norm(n)
            q = np.asarray(f.point, float)
            # the point of the object's edge nearest the environment's edge line
            w0 = P[0] - q
            a_, b_, c_ = d1 @ d1, d1 @ d2, d2 @ d2
            sc = (b_ * (d2 @ w0) - c_ * (d1 @ w0)) / (a_ * c_ - b_ * b_)
            cpt = P[0] + sc * d1
            inner = (X.mean(axis=0) - cpt) @ n  # free space lies on the object's side
            out.append(("obj", cpt, n if inner >= 0 else -n, f.solid))
            continue
        if prim.kind == "face":
            u = -(R @ ctx.FN[next(iter(prim.faces))])
        else:
            u = S.A[next(iter(f.planes))] if f.kind == "face" else None
            if u is None:
                return None
        poly = ordered_polygon(P, u)
        for k in range(len(S.b)):
            poly = clip_halfspace(poly, S.A[k], S.b[k] + ctx.tol)
        if not len(poly):
            return None
        if f.kind == "face":
            n = S.A[next(iter(f.planes))]
            out += [("obj", p, n, f.solid) for p in poly]
        else:  # an object face against an edge or vertex: fixed points on a moving plane
            # the points of the feature itself (where A holds the face flat on a facet beside
            # it, the clip above is the whole overlap, not the edge or the corner B keeps)
            for k in sorted(f.planes):
                poly = clip_halfspace(poly, -S.A[k], ctx.tol - S.b[k])
            if not len(poly):
                return None
            n = R @ ctx.FN[next(iter(prim.faces))]
            out += [("env", p, n, f.solid) for p in poly]
    return out


def _first_order_witness(ctx: Scene, a: CF, w: Pose, b: CF) -> Pose | None:
    """A pose of ``b`` near the pose ``w`` of ``a`` along a first-order motion: the linear
    program over small motions (ω, τ) that keeps every contact point of B's pairs at first
    order and opens every other contact point of A by the largest margin; the motion is taken
    at each step size of WITNESS_STEPS, B's alignments and contact planes re-solved exactly and
    the pose re-checked by pose_cf.  When the best margin is zero (a cusp: the second order
    decides) the motion that opens A's points most in sum is tried too.  None when some point
    of A cannot open even at first order, or no motion's poses pass the checks."""
    gaps_a, gaps_b = _contact_gaps(ctx, w, a), _contact_gaps(ctx, w, b)
    if gaps_a is None or gaps_b is None:
        return None
    o = w.translation  # moments about the object's origin: better conditioned
    tol = TOL.contact_set * ctx.scale

    def row(g: _Gap) -> np.ndarray:
        kind, p, n, _ = g
        r = np.concatenate([cross3(p - o, n), n]) if kind == "obj" else \
            -np.concatenate([cross3(p - o, n), n])
        return r  # δgap = r · (ω, τ)

    stay = [row(g) for g in gaps_b]
    leave = [row(g) for g in gaps_a
             if not any(g[3] == h[3] and np.linalg.norm(g[1] - h[1]) <= tol for h in gaps_b)]
    if not leave:
        return None
    # variables (ω, τ/scale, m): maximise m
    L = ctx.scale
    scale = np.array([1, 1, 1, L, L, L], float)
    A_ub = np.array([np.append(-(r * scale), 1.0) for r in leave])
    A_eq = np.array([np.append(r * scale, 0.0) for r in stay]) if stay else None
    b_eq = np.zeros(len(stay)) if stay else None
    got = linprog(np.array([0, 0, 0, 0, 0, 0, -1.0]), A_ub=A_ub, b_ub=np.zeros(len(A_ub)),
                  A_eq=A_eq, b_eq=b_eq, bounds=[(-1, 1)] * 6 + [(None, 1.0)], method="highs")
    if got.status != 0 or got.x[6] < -TOL.refute_cosine:
        return None  # some contact of A cannot open, even at first order
    motions = [got.x[:6]]
    if got.x[6] <= TOL.refute_cosine:
        # no motion opens every contact at first order (a cusp): the second order decides;
        # also try the motion that opens them most in sum
        more = linprog(np.append(A_ub[:, :6].sum(axis=0), 0.0), A_ub=A_ub,
                       b_ub=np.zeros(len(A_ub)), A_eq=A_eq, b_eq=b_eq,
                       bounds=[(-1, 1)] * 6 + [(0.0, 0.0)], method="highs")
        if more.status == 0:
            motions.append(more.x[:6])
    for x in motions:
        found = _along(ctx, w, b, x[:3], x[3:6] * L)
        if found is not None:
            return found
    if got.x[6] <= TOL.refute_cosine:
        # a cusp: the points that do not open at first order open at second order, by
        # ~step² (a box tilting off the floor onto one vertex of the face it held flat on a
        # crate's side: the vertex above it leaves the side by the product of the two turns),
        # which pose_cf cannot tell from touching at WITNESS_STEPS' smallest; checked at
        # CUSP_STEPS instead, where that gap is well above the contact tolerance
        for x in motions:
            found = _along(ctx, w, b, x[:3], x[3:6] * L, CUSP_STEPS)
            if found is not None:
                return found
        return None
    if got.x[6] > TOL.refute_cosine:
        # every point of A opens at first order, by a margin: the poses along the motion are
        # poses of B for every small enough step, but an edge that starts in the plane of a
        # face beside the edge it crosses (an edge of a face flat on the riser, crossing the
        # step's edge) leaves that plane at an angle of order step, and pose_cf reads the
        # crossing as a collinear overlap below ~TOL.contact_set / TOL.contact: checked at
        # the coarser steps instead
        return _along(ctx, w, b, got.x[:3], got.x[3:6] * L, COARSE_STEPS)
    return None


#: the steps at which a motion that opens every point of A at first order by a margin is
#: checked when WITNESS_STEPS' smallest is below what pose_cf resolves (:func:`_along`)
COARSE_STEPS = (1e-1, 3e-2, 1e-2)
#: the steps at which the motions of a cusp (no motion opens every point of A at first order)
#: are checked when WITNESS_STEPS fail: a second-order gap of ~step² stays above pose_cf's
#: contact tolerance down to the last
CUSP_STEPS = (1e-1, 1e-2, 1e-3)


def _along(ctx: Scene, w: Pose, b: CF, om: np.ndarray, tau: np.ndarray,
           steps: tuple[float, ...] = WITNESS_STEPS) -> Pose | None:
    """The pose of ``b`` reached from ``w`` by the motion (ω, τ) (about the object's origin) at
    every step size of ``steps``, B's alignments and contact planes re-solved exactly and each
    pose re-checked; None when some step fails."""
    W, D = alignments(ctx, b)
    best = None
    for step in steps:
        Q = Rotation.from_rotvec(step * om).as_matrix()
        # the turn Q is about the object's origin
        best = _settled(ctx, w, b, W, D, Q @ w.rotation, w.translation + step * tau, step)
        if best is None:
            return None
    return best


def _settled(ctx: Scene, w: Pose, b: CF, W: list, D: list, R: np.ndarray, t0: np.ndarray,
             step: float) -> Pose | None:
    """The pose (R, t0) with B's alignments and contact planes re-solved exactly, when it is
    within ``step`` of ``w`` and its CF is ``b``; else None."""
    if W:
        Rp, r = project_rotations(R[None], np.array(W)[None], np.array(D)[None])
        if r[0] >= TOL.align_accept:
            return None
        R = Rp[0]
    planes = contact_planes(ctx, R, b)
    if planes is None:
        return None
    if planes:
        M = np.array([u for u, _ in planes])
        rhs = np.array([c for _, c in planes])
        t0 = t0 + np.linalg.lstsq(M, rhs - M @ t0, rcond=None)[0]
    p = Pose.of(R, t0)
    if not (_near(ctx, w, p, step) and pose_cf(ctx, p) == b):
        return None
    return p


#: round (5c), :func:`_branch_witness`: the turns of A about its flat face's normal scanned for
#: a branch point, and the turns off it along B's other branch that are checked
BRANCH_SCAN = 720
BRANCH_STEPS = WITNESS_STEPS
#: a turn of A is taken for a branch point when the least singular value of B's alignment
#: gradients there is below BRANCH_GAP of the largest (the bounded search finds a V-shaped
#: minimum to ~10⁻⁸ rad; a turn off a near-miss falls back onto A's branch and fails pose_cf)
BRANCH_GAP = 1e-6


def _branch_witness(ctx: Scene, a: CF, w: Pose, b: CF) -> Pose | None:
    """A pose of ``b`` from a branch point of B's orientation set inside A's.  B's alignments
    (w_i·(R d_i) = 0, :func:`gclosure.scene.alignments`) have gradients g_i = (R d_i) × w_i
    with respect to a small turn; where they are independent, B's orientations near a pose of
    A are a manifold, and when A's orientations lie in it (A pins more), every nearby
    orientation of B may be one of A's.  Where they become dependent, a second branch can
    cross: a wedge standing on its triangular end face with an edge of that face on the floor
    and a vertical edge on the wall can tilt about the floor edge, keeping the other edge on
    the wall, only at the turn of A that puts the floor edge square to the wall.  The turns of
    A about the normal of its first face flat on a face (which keep it flat) are scanned for
    the least singular value of the gradients; at each turn where it vanishes, the pose of A
    is re-solved and re-checked, and B's tangent directions there that are not A's give the
    turns (each step of BRANCH_STEPS, both senses; projected onto B's alignments, contact
    planes re-solved, pose re-checked).  None when A holds no face flat, B has fewer than two
    alignments, or no branch gives a pose of B."""
    from scipy.optimize import minimize_scalar

    flat = [pc for pc in a if ctx.env.feature(pc.other).kind == "face"
            and ctx.obj.primitive(pc.obj).kind == "face"]
    W, D = alignments(ctx, b)
    if not flat or len(W) < 2:
        return None
    f = ctx.env.feature(flat[0].other)
    n = ctx.env.solids[f.solid].A[next(iter(f.planes))]
    Wb, Db = np.array(W), np.array(D)
    k = min(len(W), 3)

    def turned(phi: float | np.ndarray) -> np.ndarray:
        return Rotation.from_rotvec(np.multiply.outer(np.atleast_1d(phi), n)).as_matrix() \
            @ w.rotation

    def least(Rs: np.ndarray) -> np.ndarray:
        """The least singular value of B's alignment gradients, relative to the largest."""
        G = np.cross(np.einsum("nij,kj->nki", Rs, Db), Wb[None])  # (n, k, 3)
        sv = np.linalg.svd(G, compute_uv=False)
        return sv[:, k - 1] / np.maximum(sv[:, 0], TOL.parallel)

    phis = 2 * np.pi * np.arange(BRANCH_SCAN) / BRANCH_SCAN - np.pi
    sig = least(turned(phis))
    lows = [i for i in range(BRANCH_SCAN)
            if sig[i] <= sig[i - 1] and sig[i] <= sig[(i + 1) % BRANCH_SCAN]]
    Wa, Da = alignments(ctx, a)
    for i in sorted(lows, key=lambda i: (abs(phis[i]), i)):
        h = 2 * np.pi / BRANCH_SCAN
        got = minimize_scalar(lambda x: float(least(turned(x))[0]),
                              bounds=(phis[i] - h, phis[i] + h), method="bounded",
                              options={"xatol": 1e-13})
        R = turned(got.x)[0]
        if float(least(R[None])[0]) > BRANCH_GAP:
            continue  # no branch point here
        start = _settled(ctx, Pose.of(R, w.translation), a, Wa, Da, R, w.translation, 10.0)
        if start is None:
            continue  # not a pose of A at that turn
        R = start.rotation
        G = np.cross((R @ Db.T).T, Wb)
        Ga = np.cross((R @ np.array(Da).T).T, np.array(Wa)) if Wa else np.zeros((0, 3))
        _, sa, Va = np.linalg.svd(np.vstack([Ga, np.zeros((1, 3))]))
        ta = Va[int(np.sum(sa > TOL.refute_cosine * max(sa[0], TOL.parallel))):]  # A's turns
        _, sv, Vt = np.linalg.svd(G)
        for t in Vt[int(np.sum(sv > TOL.refute_cosine * sv[0])):]:  # B's turns
            t = t - ta.T @ (ta @ t)
            if np.linalg.norm(t) <= TOL.refute_cosine:
                continue  # a turn A makes too
            t = t / np.linalg.norm(t)
            for sense in (1.0, -1.0):
                best = None
                for step in BRANCH_STEPS:
                    Q = Rotation.from_rotvec(sense * step * t).as_matrix()
                    best = _settled(ctx, start, b, W, D, Q @ R, start.translation, step)
                    if best is None:
                        break
                if best is not None:
                    return best
    return None


#: the turns about B's contact line (:func:`_pivot_witness`) at which the pose is checked:
#: large enough for pose_cf to resolve an opening of second order (an edge that leaves a face
#: at an angle of order θ² lies within the contact tolerance of the face along ~tol/θ² of its
#: length, which pose_cf reads as a collinear overlap once that exceeds TOL.contact_set)
PIVOT_TURNS = (0.4, 0.3, 0.2)


def _pivot_witness(ctx: Scene, a: CF, w: Pose, b: CF) -> Pose | None:
    """A pose of ``b`` from the pose ``w`` of ``a`` by a turn about the line through B's
    contact points at ``w``, when they are collinear (a vertex on the floor and the crossing of
    an edge with the step's edge; an edge kept on a face).  A turn by θ about the line keeps
    each of them where it is, exactly, and moves every other point r (from a point on the line,
    u the line's unit direction) of A's contact sets on a circle: its gap to a fixed plane of
    normal n changes by g(θ) = a·sin θ + c·(1 - cos θ), a = n·(u × r),
    c = (n·u)(u·r) - n·r (an environment point against a moving face: the same with -θ).
    g is linear in r, so the corners of the contact sets decide, and its sign is known on a
    whole interval: positive on (0, π) when a > 0 and c ≥ 0, or when a = 0 and c > 0 (the
    first-order motion slides the point in its plane: the cusp that
    :func:`_first_order_witness` cannot open); on (0, 2·atan(a/|c|)) when a > 0 > c.  When
    every corner off the line opens on (0, max PIVOT_TURNS] in one sense, the pose at each
    turn of PIVOT_TURNS is re-solved and re-checked by pose_cf, and the pose at the smallest is
    the witness.  None when B's points are not collinear, A has an edge–edge contact (its gap
    is not of that form), some corner does not open, or a check fails."""
    if any(ctx.obj.primitive(pc.obj).kind == "edge" and ctx.env.feature(pc.other).kind == "edge"
           for pc in a):
        return None
    gaps_a, gaps_b = _contact_gaps(ctx, w, a), _contact_gaps(ctx, w, b)
    if not gaps_a or not gaps_b:
        return None
    on = TOL.contact_set * ctx.scale
    P = np.array([g[1] for g in gaps_b])
    far = np.linalg.norm(P - P[0], axis=1)
    if far.max() <= on:
        return None  # one point: no line to turn about
    c0 = P[0]
    u = (P[int(np.argmax(far))] - c0) / far.max()

    def off_line(x: np.ndarray) -> np.ndarray:
        return x - c0 - np.outer((x - c0) @ u, u)

    if np.linalg.norm(off_line(P), axis=1).max() > on:
        return None  # the points span a plane: every turn moves one of them
    first, second, size = [], [], []
    for kind, x, n, _ in gaps_a:
        r = x - c0
        if np.linalg.norm(off_line(x[None])) <= on:
            continue  # on the line: it stays (B's own points, or a point of A's edge on it)
        first.append((1.0 if kind == "obj" else -1.0) * (n @ cross3(u, r)))
        second.append((n @ u) * (u @ r) - n @ r)
        size.append(np.linalg.norm(r))
    a_, c_, r_ = np.array(first), np.array(second), np.array(size)
    flat = np.abs(a_) <= TOL.refute_cosine * r_
    if np.any(c_[flat] <= TOL.refute_cosine * r_[flat]):
        return None  # a point that neither order opens
    top = max(PIVOT_TURNS)
    W, D = alignments(ctx, b)
    for sense in (1.0, -1.0):
        sa = sense * a_[~flat]
        if np.any(sa <= 0):
            continue
        cs = c_[~flat]
        late = cs < 0
        if np.any(2 * np.arctan2(sa[late], -cs[late]) <= top):
            continue  # some corner opens, then closes again within the turns
        best = None
        for turn in PIVOT_TURNS:
            Q = Rotation.from_rotvec(sense * turn * u).as_matrix()
            best = _settled(ctx, w, b, W, D, Q @ w.rotation, Q @ (w.translation - c0) + c0,
                            turn)
            if best is None:
                break
        if best is not None:
            return best
    return None


#: round (5d), :func:`_collinear_witness`: the turns (radians, and the slide along the line as
#: a fraction of the scale) at which its poses are checked.  The tilted edge leaves the plane
#: of the face beside the environment edge at an angle of order step², which pose_cf resolves
#: only above ~3·10⁻³ (below, the edge lies within the contact tolerance of that face along
#: its whole length)
COLLINEAR_STEPS = COARSE_STEPS
#: the stream of the shifted poses of rounds (5, shifted) and (5d)
SHIFT_SEED = 2026_12_24


def _collinear_witness(ctx: Scene, a: CF, w: Pose, b: CF) -> Pose | None:
    """A pose of ``b`` from a pose ``w`` of ``a`` at which the edge a' of an edge–edge PC
    (a', b') of ``b`` lies along b' (a box flat against a crate's side with its edge on the
    line of the crate's vertical edge, :func:`_shifted_poses`).  B's crossing lives next to
    that collinear pose: turning the object about a point c of the common line (u its
    direction) keeps a' through c, on b'; a turn ε·u (a pivot) opens every point of A's
    contact sets off the line at first order, and a tilt ε·m about the normal m of a face of
    b' turns a' across b' inside that face's plane, so that its points beside c leave the face
    at second order (the pivot moves them off the line by the tilt, then away) — the
    crossing, at no first order.  A slide ε·u along the line, or a turn about the line through
    c and another contact point of B, lifts A's other contacts.  The combinations of pivot,
    tilt and slide (both senses) are tried in a fixed order; the first whose poses at every
    step of COLLINEAR_STEPS, re-solved exactly on B's contact planes, pose_cf reads as ``b``
    is the witness.  None when no edge of B is collinear with its environment edge at ``w``."""
    R0, t0 = np.asarray(w.rotation, float), np.asarray(w.translation, float)
    X = ctx.V @ R0.T + t0
    on = TOL.contact_set * ctx.scale
    W, D = alignments(ctx, b)
    for pc in sorted(b, key=PC.sort_key):
        f = ctx.env.feature(pc.other)
        prim = ctx.obj.primitive(pc.obj)
        if prim.kind != "edge" or f.kind != "edge":
            continue
        u = np.asarray(f.direction, float)
        u = u / np.linalg.norm(u)
        P = X[sorted(prim.vertices)]
        d = (P[1] - P[0]) / np.linalg.norm(P[1] - P[0])
        rel = P - np.asarray(f.point, float)
        if (np.linalg.norm(cross3(d, u)) > TOL.parallel
                or np.abs(rel - np.outer(rel @ u, u)).max() > on):
            continue  # not along b' at this pose
        S = ctx.env.solids[f.solid]
        seg = P
        for k in range(len(S.b)):
            seg = clip_halfspace(seg, S.A[k], S.b[k] + ctx.tol)
        if len(seg) < 2:
            continue  # the segments do not overlap
        c = seg.mean(axis=0)
        axes = [s_p * u for s_p in (1.0, -1.0)]
        for k in sorted(f.planes):
            axes += [s_p * u + s_t * S.A[k] for s_t in (1.0, -1.0) for s_p in (1.0, -1.0)]
        for other in sorted(b - CF([pc]), key=PC.sort_key):
            for g in _contact_gaps(ctx, w, CF([other])) or []:
                r = g[1] - c
                if np.linalg.norm(r) > on:
                    r = r / np.linalg.norm(r)
                    axes += [s_p * u + s_t * r for s_t in (1.0, -1.0) for s_p in (1.0, -1.0)]
        for om in axes:
            for slide in (1.0, -1.0, 0.0):
                best = None
                for step in COLLINEAR_STEPS:
                    Q = Rotation.from_rotvec(step * om).as_matrix()
                    best = _settled(ctx, w, b, W, D, Q @ R0,
                                    Q @ (t0 - c) + c + slide * step * ctx.scale * u, step)
                    if best is None:
                        break
                if best is not None:
                    return best
    return None


def _shifted_poses(ctx: Scene, a: CF, w: Pose, b: CF, rng: np.random.Generator,
                   edges: bool = False, partial: bool = False) -> list[Pose]:
    """Poses of ``a`` where every PC (a', b') of ``b`` has a' inside b' (a vertex that hangs
    over a step's edge at every witness of A): at the rotation of ``w`` and at SHIFT_TURNS - 1
    further rotations of A's orientation set (evenly spaced turns about the normal of A's
    first face flat on a face, else random turns; projected onto A's alignments), the
    translation solves a linear program — A's contact planes exactly, the centroid of each a' on
    the planes of its b' and every vertex of a' inside b's other planes by a margin, the object
    above every half-space A does not touch by
    the same margin, which is maximised (up to SHIFT_MARGIN of the scale).  Each pose is
    re-checked by pose_cf.  ``edges``: an edge flat on a face counts as flat too (a turn about
    the face's normal keeps it on the face, and turning it end over end brings the other
    vertex down).  ``partial``: each of those inequalities has a margin of its own, all
    maximised in sum, so that a vertex that A holds on a plane of b's solid (a box's corner
    on the floor, at the foot of a crate's side) may stay on it while the others go inside;
    and only the centroid of a', not every vertex, need be inside b's other planes (a box's
    edge longer than the crate's, lined up with it)."""
    W, D = alignments(ctx, a)
    Rs = [w.rotation]
    flat = [pc for pc in a if ctx.env.feature(pc.other).kind == "face"
            and ctx.obj.primitive(pc.obj).kind in (("face", "edge") if edges else ("face",))]
    if flat:  # turns about the first flat face's normal keep it flat: evenly spaced
        f = ctx.env.feature(flat[0].other)
        n = ctx.env.solids[f.solid].A[next(iter(f.planes))]
        ang = 2 * np.pi * np.arange(1, SHIFT_TURNS) / SHIFT_TURNS
        turns = Rotation.from_rotvec(ang[:, None] * n[None]).as_matrix() @ w.rotation
    else:
        turns = w.rotation @ Rotation.from_rotvec(rng.normal(size=(SHIFT_TURNS, 3))).as_matrix()
    if W:
        turns, r = project_rotations(turns, np.broadcast_to(np.array(W), (len(turns), len(W), 3)),
                                     np.broadcast_to(np.array(D), (len(turns), len(D), 3)))
        turns = turns[r < TOL.align_accept]
    Rs += list(turns)
    touched = {ctx.env.feature(pc.other).solid for pc in a}
    out: list[Pose] = []
    PU, PC_, pok = contact_planes_many(ctx, np.array(Rs), a)  # every turn's planes at once
    for R, U_, C_, good in zip(Rs, PU, PC_, pok):
        if not good:
            continue
        planes = [(U_[i], float(C_[i])) for i in range(U_.shape[0])]
        # variables t (3), mu (1): maximise mu
        A_ub: list[np.ndarray] = []
        b_ub: list[float] = []
        A_eq = [np.append(u, 0.0) for u, _ in planes]
        b_eq = [float(c) for _, c in planes]
        for pc in b:
            f = ctx.env.feature(pc.other)
            S = ctx.env.solids[f.solid]
            Xa = ctx.V[sorted(ctx.obj.primitive(pc.obj).vertices)] @ R.T
            for k in range(len(S.b)):
                if k not in f.planes:  # A_k (x + t) <= b_k - mu for every vertex x of a'
                    for x in (Xa.mean(axis=0)[None] if partial else Xa):
                        A_ub.append(np.append(S.A[k], 1.0))
                        b_ub.append(float(S.b[k] - S.A[k] @ x))
                else:  # the centroid of a' on b'
                    x = Xa.mean(axis=0)
                    A_eq.append(np.append(S.A[k], 0.0))
                    b_eq.append(float(S.b[k] - S.A[k] @ x))
        X = ctx.V @ R.T
        for si, S in enumerate(ctx.env.solids):
            if si in touched or len(S.b) != 1:
                continue
            for xv in X:  # n.(x + t) >= h + mu
                A_ub.append(np.append(-S.A[0], 1.0))
                b_ub.append(float(S.A[0] @ xv - S.b[0]))
        if partial and A_ub:
            # variables t (3), one margin per inequality in [0, SHIFT_MARGIN·scale]: maximise
            # their sum
            k = len(A_ub)
            Au = np.hstack([np.array(A_ub)[:, :3], np.eye(k)])
            Ae = (np.hstack([np.array(A_eq)[:, :3], np.zeros((len(A_eq), k))])
                  if A_eq else None)
            got = linprog(np.r_[np.zeros(3), -np.ones(k)], A_ub=Au, b_ub=np.array(b_ub),
                          A_eq=Ae, b_eq=np.array(b_eq) if b_eq else None,
                          bounds=[(None, None)] * 3 + [(0.0, SHIFT_MARGIN * ctx.scale)] * k,
                          method="highs")
            if got.status != 0 or got.x[3:].max() <= 0:
                continue
            shifted = Pose.of(R, got.x[:3])
            q: Pose | None = shifted if pose_cf(ctx, shifted) == a else None
        else:
            q = _widest(ctx, a, R, A_ub, b_ub, A_eq, b_eq)
        if q is not None:
            out.append(q)
    return out


def _witness(ctx: Scene, a: CF, a_poses: list[Pose], b: CF, rng: np.random.Generator,
             batches: tuple[int, ...] = FIRST_BATCHES) -> Pose | None:
    """A pose of ``b`` close to a pose of ``a``, at every step size of WITNESS_STEPS; returns the
    closest one found (None when some step size fails for every tried pose of ``a``).

    Per step: a batch of small random rotations projected onto ``b``'s alignment constraints,
    kept when each PC of ``b`` is the exposed pair along its configuration-obstacle plane; then a
    translation that satisfies ``b``'s contact planes and moves off the solids ``b`` no longer
    touches (along their plane normals); the pose's CF is re-checked."""
    W, D = alignments(ctx, b)
    kept = {ctx.env.feature(pc.other).solid for pc in b}
    for w in a_poses[:4]:
        away = _away(ctx, a, w, kept)
        best = None
        for step in WITNESS_STEPS:
            best = _step(ctx, w, b, W, D, away, step, rng, batches)
            if best is None:
                break
        if best is not None:
            return best
    return None


def _step(ctx: Scene, w: Pose, b: CF, W: list, D: list, away: np.ndarray, step: float,
          rng: np.random.Generator, batches: tuple[int, ...],
          aimed: _Aim | None = None, checks: int | None = None) -> Pose | None:
    """One step size of the walk: the ``aimed`` turns (:class:`_Aim`) first when given, then
    random batches; ``checks`` caps the pose checks per batch (the first turns that pass the
    contact-plane test are checked)."""
    todo: list[np.ndarray | int] = [*([aimed.rotations(step)] if aimed is not None else []),
                                    *batches]
    for item in todo:
        if isinstance(item, int):
            batch = item
            Rs = w.rotation @ Rotation.from_rotvec(rng.normal(size=(batch, 3)) * step).as_matrix()
        else:
            batch, Rs = len(item), item
            if not batch:
                continue
        if W:
            Rs, res = project_rotations(Rs, np.broadcast_to(np.array(W), (batch, len(W), 3)),
                               np.broadcast_to(np.array(D), (batch, len(D), 3)))
            Rs = Rs[res < TOL.align_accept]
        if not len(Rs):
            continue
        U, C, ok = contact_planes_many(ctx, Rs, b)
        if checks is not None:  # the pose checks dominate a long search: at most this many
            ok = ok & (np.cumsum(ok) <= checks)
        for R, M, rhs in zip(Rs[ok], U[ok], C[ok]):
            t0 = w.translation + step * ctx.scale * (away + 0.3 * rng.normal(size=3))
            if len(M):
                t0 = t0 + np.linalg.lstsq(M, rhs - M @ t0, rcond=None)[0]
            p = Pose.of(R, t0)
            if _near(ctx, w, p, step) and pose_cf(ctx, p) == b:
                return p
    return None


#: where the aimed turns put the second face's direction inside its cone: fractions of step²
#: (the cusps are about step² wide, see :class:`_Aim`)
AIM_SPLITS = (0.5, 0.25, 0.75, 0.0)


class _Aim:
    """Aimed turns at a pose ``w`` of A for a relaxation B, built exactly rather than sampled.

    Every PC (a', F) of B on an environment face F (normal n) that A touches with (a, F) needs
    the object-frame direction y = -R'ᵀn, now m = -Rᵀn in relint N(a), to enter relint N(a')
    (at m that cone is m + its tangent cone T = cone{n_f : f ∋ a'} + span{n_f : f ∋ a}).  For
    two such PCs i, j the turn must keep yᵢ·yⱼ = nᵢ·nⱼ; when both give up all but one vertex of
    a shared edge (the box in the corner, or on the floor against the step) the directions that
    work form a cusp about step² wide, which random turns almost never hit.  Here yᵢ is put at
    mᵢ + s(dᵢ + κ s gᵢ) (dᵢ a generator of Tᵢ or the sum of all, gᵢ their sum: inside), yⱼ on the
    circle of the right angle about yᵢ nearest mⱼ + s dⱼ, and the turn is the rotation taking
    (mᵢ, mⱼ) to (yᵢ, yⱼ) exactly (:func:`_taking_two`); κ runs over AIM_SPLITS.  With one
    such PC, the smallest turn taking m to m + s d.  Only proposals: each pose is re-checked by
    pose_cf."""

    def __init__(self, ctx: Scene, a: CF, w: Pose, b: CF) -> None:
        env = ctx.env
        self.R = w.rotation
        by_solid = {env.feature(pc.other).solid: pc for pc in a}
        self.faces: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (m, dirs, inside)
        for pc in b:
            f = env.feature(pc.other)
            big = by_solid[f.solid]
            if f.kind != "face" or big.other != pc.other or big.obj == pc.obj:
                continue
            n = env.solids[f.solid].A[next(iter(f.planes))]
            m = -(self.R.T @ n)
            G = tangent_generators(ctx, pc.obj, big.obj)
            G = G - np.outer(G @ m, m)  # tangent to the sphere at m
            inside = G.sum(axis=0)
            dirs = [g for g in (*G, inside) if np.linalg.norm(g) > TOL.parallel]
            if not dirs:
                continue
            D = np.array([d / np.linalg.norm(d) for d in dirs])
            ni = np.linalg.norm(inside)
            self.faces.append((m, D, inside / ni if ni > TOL.parallel else np.zeros(3)))

    def rotations(self, s: float) -> np.ndarray:
        """The aimed rotations (k, 3, 3) for step size ``s``, in a fixed order: the lone-face
        turns of the first two faces, then the pairs (i, j) of them both ways round, by dᵢ, κ,
        dⱼ.  Computed in batches whose rows do not interact, with sums of products taken in
        the order a 3-vector dot product takes them: the same rotations, bit for bit, as one
        at a time (tests/test_gcr.py builds them so)."""
        out: list[np.ndarray] = []
        for m, D, _ in self.faces[:2]:  # one face at a time (all a lone face needs)
            out.append(_taking_one(np.broadcast_to(m, D.shape), _units(m + s * D)))
        for i in range(len(self.faces)):
            for j in range(len(self.faces)):
                if i == j or (i > 1 or j > 1):
                    continue  # the first two faces, both ways round
                mi, Di, gi = self.faces[i]
                mj, Dj, _ = self.faces[j]
                c = float(mi @ mj)
                if 1 - abs(c) <= TOL.same_axis:
                    continue  # parallel faces: one direction turns both
                ks = np.array(AIM_SPLITS)
                # yi for every (di, κ), in that order
                Y = _units((mi + s * (Di[:, None, :] + (ks * s)[None, :, None] * gi)
                            ).reshape(-1, 3))
                T = mj + s * Dj  # (nj, 3)
                Yr = np.repeat(Y, len(Dj), axis=0)
                Tr = np.tile(T, (len(Y), 1))
                perp = Tr - _dots(Tr, Yr)[:, None] * Yr
                good = _norms(perp) > TOL.parallel
                Yr, perp = Yr[good], perp[good]
                Yj = c * Yr + np.sqrt(max(0.0, 1 - c * c)) * _units(perp)
                out.append(_taking_two(mi, mj, Yr, Yj))
        if not out:
            return np.zeros((0, 3, 3))
        P = np.concatenate(out)
        return self.R @ P.transpose(0, 2, 1)


def _dots(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Row-wise dot products, summed as ``x @ y`` sums a 3-vector's (left to right)."""
    return X[:, 0] * Y[:, 0] + X[:, 1] * Y[:, 1] + X[:, 2] * Y[:, 2]


def _norms(X: np.ndarray) -> np.ndarray:
    return np.sqrt(_dots(X, X))


def _units(X: np.ndarray) -> np.ndarray:
    return X / _norms(X)[:, None]


def _taking_one(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Row by row, the smallest rotation taking the unit vector ``A[k]`` to ``B[k]`` (the
    identity where they are parallel): (n,3,3)."""
    V = cross3(A, B)
    sn, cs = _norms(V), _dots(A, B)
    out = np.broadcast_to(np.eye(3), (len(A), 3, 3)).copy()
    turn = sn > TOL.parallel
    if turn.any():
        ang = np.arctan2(sn[turn], cs[turn])
        out[turn] = Rotation.from_rotvec(V[turn] / sn[turn, None] * ang[:, None]).as_matrix()
    return out


def _frames(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """Orthonormal frames (n,3,3), columns x, the unit part of y across x, and their cross."""
    E2 = _units(Y - _dots(Y, X)[:, None] * X)
    return np.ascontiguousarray(np.stack([X, E2, cross3(X, E2)], axis=1).transpose(0, 2, 1))


def _taking_two(mi: np.ndarray, mj: np.ndarray, Yi: np.ndarray, Yj: np.ndarray
                ) -> np.ndarray:
    """Row by row, the rotation taking the unit vectors (mi, mj) to (Yi[k], Yj[k]), which make
    the same angle: exactly, as the product of their two frames."""
    src = _frames(np.broadcast_to(mi, Yi.shape).copy(), np.broadcast_to(mj, Yi.shape).copy())
    return _frames(Yi, Yj) @ src.transpose(0, 2, 1)


def _near_many(ctx: Scene, A: list[Pose], B: list[Pose], step: float) -> np.ndarray:
    """:func:`_near` of each pair (A[k], B[k])."""
    RA = np.array([p.R for p in A], float)
    RB = np.array([p.R for p in B], float)
    M = RA.transpose(0, 2, 1) @ RB
    cosang = (M[:, 0, 0] + M[:, 1, 1] + M[:, 2, 2] - 1) / 2
    ang = np.arccos(np.clip(cosang, -1, 1))
    dist = _norms(np.array([p.t for p in A], float) - np.array([p.t for p in B], float))
    return (ang <= 20 * step) & (dist <= 20 * step * ctx.scale)


def _near(ctx: Scene, a: Pose, b: Pose, step: float) -> bool:
    """Whether ``b`` is within 20 steps of ``a`` (radians, and fractions of the scale)."""
    return bool(_near_many(ctx, [a], [b], step)[0])


def gcr_graph(res: ECFEnumeration, seed: int = 0, workers: int = 1,
              scheduler: str | None = None) -> nx.Graph:
    """The GCR graph: nodes are the primitive CFs and ∅; an edge joins two CFs that meet the
    combinatorial condition and have a geometric witness (stored as the edge's ``witness``).

    Every candidate pair is decided or reported: ``G.graph["pairs"]`` counts the ``confirmed``
    (the edges), ``refuted`` and ``undecided`` ones, ``G.graph["refuted_by"]`` the refutations per
    rule (:data:`gclosure.refutations.RULES`), and ``G.graph["undecided"]`` lists the undecided
    pairs (A, B) — A the more constrained — in canonical order.

    The witness searches of different CFs are independent: ``workers`` local processes or the
    Dask cluster at ``scheduler`` share them (:func:`gclosure.parallel.map_chunks`), and the
    graph is the same whichever runs them.  Memoised on ``res`` per seed (treat the returned
    graph as read-only)."""
    graph: nx.Graph = res.memo(("gcr", seed), lambda: _build(res, seed, workers, scheduler))
    return graph


def gcr_into(res: ECFEnumeration, target: CF, seed: int = 0) -> nx.Graph:
    """The part of :func:`gcr_graph` that tier 2 reads for one primitive CF ``target``: every
    node, and the edges from the CFs that ``target`` relaxes, with the same witnesses (each
    pair has its own random stream, so searching one pair alone finds what the whole graph
    does).  What ``gclosure check`` needs, without the whole graph's searches.  ``G.graph``
    holds the decisions of those pairs alone, as :func:`gcr_graph` does for all."""
    ctx, prims, nodes, valid, valid_pcs, index = nodes_of(res)
    G = nx.Graph()
    G.add_nodes_from(nodes)
    found: dict[int, list[tuple[int, Outcome]]] = {}
    if target == EMPTY or target in res.witnesses:
        for ia, a in enumerate(prims):
            if a != target and relaxes(res, a, target):
                found[ia] = _edges_from(res, ctx, ia, a, valid, valid_pcs, index, seed,
                                        only=target)
    _merge(G, prims, nodes, found)
    return G


def _merge(G: nx.Graph, prims: list[CF], nodes: list[CF],
           found: dict[int, list[tuple[int, Outcome]]]) -> None:
    """Edges and decision counts into ``G``, in CF order: the graph (and which side's witness an
    edge keeps) never depends on where or in which order the searches ran."""
    by = dict.fromkeys(RULES, 0)
    undecided = []
    for ia in sorted(found):
        a = prims[ia]
        for ib, out in found[ia]:
            b = nodes[ib]
            if isinstance(out, Pose):
                if not G.has_edge(a, b):
                    G.add_edge(a, b, witness=out)
            elif out is None:
                undecided.append((a, b))
            else:
                by[out] += 1
    G.graph["pairs"] = {"confirmed": G.number_of_edges(), "refuted": sum(by.values()),
                        "undecided": len(undecided)}
    G.graph["refuted_by"] = by
    G.graph["undecided"] = sorted(undecided, key=lambda ab: (ab[0].sort_key(), ab[1].sort_key()))


def _build(res: ECFEnumeration, seed: int, workers: int = 1,
           scheduler: str | None = None) -> nx.Graph:
    from .parallel import map_chunks, split

    prims = res.primitive_cfs
    nodes = [EMPTY, *prims]
    G = nx.Graph()
    G.add_nodes_from(nodes)
    n = len(prims)
    todo = list(range(n))
    parallel = scheduler is not None or workers > 1
    # the first walks of a chunk's pairs run as one batch (:func:`_first_walks`)
    chunks = (split(todo, -(-n // CHUNK)) if parallel
              else [todo[i:i + CHUNK] for i in range(0, n, CHUNK)])
    found: dict[int, list[tuple[int, Outcome]]] = {}
    with stage("GCR graph", total=n, unit="CF") as tick:
        for part in map_chunks(_edges_of, (res, seed), chunks, workers, scheduler):
            for ia, edges in part:
                found[ia] = edges
            tick(len(part))
    _merge(G, prims, nodes, found)
    return G


class Nodes(NamedTuple):
    """What the decisions on one enumeration's pairs read: the scene, the primitive CFs in
    canonical order, the nodes (∅ first, then those), the nodes as a set, every PC of a
    primitive CF, and each node's index (``at``)."""

    ctx: Scene
    prims: list[CF]
    nodes: list[CF]
    valid: set[CF]
    valid_pcs: set[PC]
    at: dict[CF, int]


def nodes_of(res: ECFEnumeration) -> Nodes:
    """:class:`Nodes` of an enumeration (``res.primitive_cfs`` is sorted once here)."""
    prims = res.primitive_cfs
    nodes = [EMPTY, *prims]
    return Nodes(Scene(res.obj, res.env), prims, nodes, set(nodes),
                 {pc for cf in prims for pc in cf}, {cf: i for i, cf in enumerate(nodes)})


_SCENES: dict[int, tuple[ECFEnumeration, Nodes]] = {}


def _edges_of(payload: tuple[ECFEnumeration, int], chunk: list[int]
              ) -> list[tuple[int, list[tuple[int, Outcome]]]]:
    res, seed = payload
    got = _SCENES.get(id(res))
    if got is None or got[0] is not res:
        got = (res, nodes_of(res))
        _SCENES.clear()
        _SCENES[id(res)] = got
    n = got[1]
    return _decide(res, n.ctx, [(ia, n.prims[ia]) for ia in chunk], n.valid, n.valid_pcs,
                   n.at, seed)


def _edges_from(res: ECFEnumeration, ctx: Scene, ia: int, a: CF, valid: set,
                valid_pcs: set[PC], index: dict, seed: int, only: CF | None = None
                ) -> list[tuple[int, Outcome]]:
    """The decision on every relaxation of ``a`` (each CF once; ``only``: that relaxation
    alone): (node index, witness pose | refuting rule | None for undecided)."""
    return _decide(res, ctx, [(ia, a)], valid, valid_pcs, index, seed, only)[0][1]


def _candidates(res: ECFEnumeration, a: CF, valid: set, valid_pcs: set[PC],
                only: CF | None = None) -> list[CF]:
    """The relaxations of ``a`` that are nodes, each once, in the order of the PCs' options."""
    options = [_relaxations(res, pc, valid_pcs) for pc in a.sorted()]
    tried: set[CF] = set()
    out: list[CF] = []
    for combo in itertools.product(*options):
        b = CF(q for q in combo if q is not None)
        if b == a or b not in valid or b in tried or (only is not None and b != only):
            continue
        tried.add(b)
        out.append(b)
    return out


def _decide(res: ECFEnumeration, ctx: Scene, items: list[tuple[int, CF]], valid: set,
            valid_pcs: set[PC], index: dict, seed: int, only: CF | None = None
            ) -> list[tuple[int, list[tuple[int, Outcome]]]]:
    """:func:`_edges_from` for several CFs ``items`` (index, CF) at once.  Refutations are
    tried first (they are cheap); the witness walk runs on the pairs they leave: first the
    batched first walk of all of them (:func:`_first_walks`), then, for the pairs it leaves,
    the rest of :func:`_witness` one pair at a time; the second stage likewise
    (:func:`_deep_walks`, then the rest of :func:`_deep_witness`).  Each pair's outcome is
    what its own walk gives alone, whatever the batch."""
    out: dict[int, list[tuple[int, Outcome]]] = {ia: [] for ia, _ in items}
    pending: list[tuple[int, int, CF, CF]] = []  # (ia, position in out[ia], a, b)
    for ia, a in items:
        refuter = Refuter(ctx, a)
        for b in _candidates(res, a, valid, valid_pcs, only):
            rule = refuter.refute(b)
            out[ia].append((index[b], rule))
            if rule is None:
                pending.append((ia, len(out[ia]) - 1, a, b))
    first, rngs = _first_walks(ctx, res, [(ia, index[b], a, b) for ia, _, a, b in pending],
                               seed)
    deep: list[tuple[int, int, CF, CF]] = []
    for (ia, k, a, b), w, rng in zip(pending, first, rngs):
        if w is None:
            # one random stream per pair (the graph depends on neither the order of work nor
            # the hash order of sets): the walk goes on from A's further witnesses, as
            # _witness does after the first
            w = _witness(ctx, a, res.witnesses[a][1:4], b, rng)
        out[ia][k] = (index[b], w)
        if w is None:
            deep.append((ia, k, a, b))
    # the second stage, a stream of its own per pair, the same for every seed: its first
    # aimed walk batched, then on from A's second witness
    found, rngs = _deep_walks(ctx, res, [(ia, index[b], a, b) for ia, _, a, b in deep])
    for (ia, k, a, b), w, rng in zip(deep, found, rngs):
        if w is None:
            w = _deep_witness(ctx, res, a, b, rng, first=1)
        out[ia][k] = (index[b], w)
    return [(ia, out[ia]) for ia, _ in items]


def _first_walks(ctx: Scene, res: ECFEnumeration, pairs: list[tuple[int, int, CF, CF]],
                 seed: int) -> tuple[list[Pose | None], list[np.random.Generator]]:
    """What :func:`_witness` returns for each pair (ia, ib, A, B) when it succeeds in its
    commonest way — from A's first witness, at each step size some turn of one of its
    batches gives a pose of B — computed for all pairs at once;
    None for the other pairs, with each pair's stream (where :func:`_witness` would be when
    it turns to A's second witness: it goes on from there).

    The same numbers in the same order: each pair's stream is drawn as :func:`_witness` draws
    it (the batch's turns, then one translation per checked turn), and the turns of all pairs
    are projected (grouped by the number of alignment constraints), their contact planes
    computed (grouped by PC, or by environment face) and their poses checked in batches whose
    rows do not interact (:func:`_round`)."""
    n = len(pairs)
    found: list[Pose | None] = [None] * n
    if n == 0:
        return found, []
    rngs = [np.random.default_rng([seed, ia, ib]) for ia, ib, _, _ in pairs]
    starts = [res.witnesses[a][0] if res.witnesses[a] else None for _, _, a, _ in pairs]
    away = _aways(ctx, pairs, starts)
    aligned = _aligned(ctx, pairs)
    alive = [i for i in range(n) if starts[i] is not None]
    for step in WITNESS_STEPS:
        todo, alive = alive, []
        for batch in FIRST_BATCHES:
            if not todo:
                break
            hit = _first_round(ctx, pairs, rngs, starts, away, aligned, todo, step, batch)
            for i, p in hit.items():
                found[i] = p
            alive += [i for i in todo if i in hit]
            todo = [i for i in todo if i not in hit]
        for i in todo:
            found[i] = None
    return found, rngs


def _deep_walks(ctx: Scene, res: ECFEnumeration, pairs: list[tuple[int, int, CF, CF]]
                ) -> tuple[list[Pose | None], list[np.random.Generator]]:
    """Round (1) of :func:`_deep_witness` from A's first witness — its aimed turns at each
    step size — for all pairs (ia, ib, A, B) at once, with each pair's own stream: the pose
    found, or None with the stream where :func:`_deep_witness` would turn to A's second
    witness."""
    n = len(pairs)
    rngs = [np.random.default_rng([ia, ib, 2]) for ia, ib, _, _ in pairs]
    found: list[Pose | None] = [None] * n
    starts = [res.witnesses[a][0] if res.witnesses[a] else None for _, _, a, _ in pairs]
    away = _aways(ctx, pairs, starts)
    aligned = _aligned(ctx, pairs)
    aims = {i: _Aim(ctx, a, starts[i], b) for i, (_, _, a, b) in enumerate(pairs)  # type: ignore[arg-type]
            if starts[i] is not None}
    alive = sorted(aims)
    for step in WITNESS_STEPS:
        if not alive:
            break
        turns = [aims[i].rotations(step) for i in alive]
        owner = np.repeat(np.arange(len(alive)), [len(t) for t in turns])
        Rs = np.concatenate(turns) if len(owner) else np.zeros((0, 3, 3))
        hit = _round(ctx, pairs, rngs, starts, away, aligned, alive, step, Rs, owner,
                     DEEP_CHECKS)
        for i in alive:
            found[i] = hit.get(i)
        alive = [i for i in alive if i in hit]
    return found, rngs


def _aligned(ctx: Scene, pairs: list[tuple[int, int, CF, CF]]
             ) -> dict[CF, tuple[np.ndarray, np.ndarray]]:
    """The alignment constraints (W, D) of every pair's B, as arrays."""
    aligned: dict[CF, tuple[np.ndarray, np.ndarray]] = {}
    for _, _, _, b in pairs:
        if b not in aligned:
            Wb, Db = alignments(ctx, b)
            aligned[b] = (np.array(Wb, float).reshape(-1, 3), np.array(Db, float).reshape(-1, 3))
    return aligned


def _aways(ctx: Scene, pairs: list[tuple[int, int, CF, CF]], starts: list[Pose | None]
           ) -> list[np.ndarray | None]:
    """:func:`_away` of each pair at its start pose (None without one), the dropped contacts'
    planes computed in one batch per dropped CF (summed in the order :func:`_away` sums)."""
    keys: list[tuple[int, frozenset[int]]] = []
    sources: dict[tuple[int, frozenset[int]], tuple[CF, Pose]] = {}
    for (ia, _, a, b), w in zip(pairs, starts):
        kept = frozenset(ctx.env.feature(pc.other).solid for pc in b)
        keys.append((ia, kept))
        if w is not None and (ia, kept) not in sources:
            sources[(ia, kept)] = (a, w)
    aways: dict[tuple[int, frozenset[int]], np.ndarray] = {}
    by_dropped: dict[CF, list[tuple[int, frozenset[int]]]] = {}
    for key, (a, _) in sources.items():
        dropped = CF(pc for pc in a if ctx.env.feature(pc.other).solid not in key[1])
        aways[key] = np.zeros(3)
        if dropped:
            by_dropped.setdefault(dropped, []).append(key)
    for dropped, ks in by_dropped.items():
        Rw = np.stack([sources[k][1].rotation for k in ks])
        U, _, ok = contact_planes_many(ctx, Rw, dropped)
        for r_, k in enumerate(ks):
            if ok[r_]:
                for q in range(U.shape[1]):  # summed in the order _away sums them
                    aways[k] += U[r_, q]
    away: list[np.ndarray | None] = [aways.get(k) for k in keys]
    return away


def _first_round(ctx: Scene, pairs: list[tuple[int, int, CF, CF]], rngs: list,
                 starts: list[Pose | None], away: list,
                 aligned: dict[CF, tuple[np.ndarray, np.ndarray]],
                 alive: list[int], step: float, batch: int) -> dict[int, Pose]:
    """One random batch of :func:`_step` for the pairs ``alive`` at once: the poses found, by
    pair."""
    m = len(alive)
    Z = np.stack([rngs[i].normal(size=(batch, 3)) for i in alive])
    turns = Rotation.from_rotvec(Z.reshape(-1, 3) * step).as_matrix().reshape(m, batch, 3, 3)
    Rs = np.stack([starts[i].rotation for i in alive])[:, None] @ turns  # type: ignore[union-attr]
    return _round(ctx, pairs, rngs, starts, away, aligned, alive, step, Rs.reshape(-1, 3, 3),
                  np.repeat(np.arange(m), batch), None)


def _round(ctx: Scene, pairs: list[tuple[int, int, CF, CF]], rngs: list,
           starts: list[Pose | None], away: list,
           aligned: dict[CF, tuple[np.ndarray, np.ndarray]], alive: list[int], step: float,
           Rs: np.ndarray, owner: np.ndarray, checks: int | None) -> dict[int, Pose]:
    """The part of :func:`_step` after its turns are drawn, for many pairs at once: the turns
    ``Rs`` (N,3,3), ``owner[n]`` the position in ``alive`` of the pair that tries turn n
    (non-decreasing: each pair's turns in its order); ``checks`` caps each pair's pose checks
    as in :func:`_step`.  The poses found, by pair."""
    m = len(alive)
    Rs = Rs.copy()
    lo = np.searchsorted(owner, np.arange(m), side="left")
    hi = np.searchsorted(owner, np.arange(m), side="right")
    keep = np.ones(len(Rs), dtype=bool)
    by_k: dict[int, list[int]] = {}
    for j, i in enumerate(alive):
        k = len(aligned[pairs[i][3]][0])
        if k and hi[j] > lo[j]:
            by_k.setdefault(k, []).append(j)
    for js in by_k.values():
        idx = np.concatenate([np.arange(lo[j], hi[j]) for j in js])
        reps = hi[js] - lo[js]
        W = np.repeat(np.stack([aligned[pairs[alive[j]][3]][0] for j in js]), reps, axis=0)
        D = np.repeat(np.stack([aligned[pairs[alive[j]][3]][1] for j in js]), reps, axis=0)
        P, r = project_rotations(Rs[idx], W, D)
        Rs[idx] = P
        keep[idx] = r < TOL.align_accept
    # the contact planes of the kept turns (rows, pair by pair in turn order), one batch per
    # PC of any B
    kr = np.flatnonzero(keep)
    if not len(kr):
        return {}
    jj = owner[kr]
    RK = Rs[kr]
    RT = RK.transpose(0, 2, 1)
    X0 = np.matmul(ctx.V, RT)
    klo = np.searchsorted(jj, np.arange(m), side="left")
    khi = np.searchsorted(jj, np.arange(m), side="right")
    by_b: dict[CF, list[int]] = {}
    for j, i in enumerate(alive):
        if khi[j] > klo[j]:
            by_b.setdefault(pairs[i][3], []).extend(range(klo[j], khi[j]))
    by_pc: dict[PC, list[int]] = {}
    for b, rr in by_b.items():
        for pc in b:
            by_pc.setdefault(pc, []).extend(rr)
    planes: dict[PC, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
    on_face: dict[str, dict[PC, list[int]]] = {}
    for pc, rr in by_pc.items():
        if ctx.env.feature(pc.other).kind == "face":  # one batch per environment face
            on_face.setdefault(pc.other, {})[pc] = rr
            continue
        at = np.full(len(jj), -1)
        at[rr] = np.arange(len(rr))
        planes[pc] = (at, *pc_planes(ctx, RT[rr], X0[rr], pc))
    for label, groups in on_face.items():
        for pc, got in face_pc_planes(ctx, X0, label, groups).items():
            at = np.full(len(jj), -1)
            at[groups[pc]] = np.arange(len(groups[pc]))
            planes[pc] = (at, *got)
    cands: dict[int, list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = {}
    good_rows: list[tuple[int, np.ndarray, np.ndarray]] = []
    for b, rr in by_b.items():
        idx = np.array(rr)
        M = np.zeros((len(rr), len(b), 3))
        rhs = np.zeros((len(rr), len(b)))
        good = np.ones(len(rr), dtype=bool)
        for q, pc in enumerate(b):  # B's PCs in the order contact_planes_many takes them
            at, U, C, ok = planes[pc]
            k = at[idx]
            M[:, q], rhs[:, q] = U[k], C[k]
            good &= ok[k]
        good_rows += [(int(r_), M[g], rhs[g]) for g, r_ in enumerate(idx) if good[g]]
    for r_, M_, rhs_ in sorted(good_rows, key=lambda x: x[0]):  # each pair's turns in order
        mine = cands.setdefault(int(jj[r_]), [])
        if checks is None or len(mine) < checks:
            mine.append((RK[r_], M_, rhs_))
    # the turns that pass, in order, as _step checks them: the k-th of every pair at once
    hit: dict[int, Pose] = {}
    todo = sorted(cands)
    origin = {j: np.array(starts[alive[j]].t) for j in todo}  # type: ignore[union-attr]
    k = 0
    while todo:
        poses = []
        for j in todo:
            i = alive[j]
            w = starts[i]
            assert w is not None
            R, M, rhs = cands[j][k]
            t0 = origin[j] + step * ctx.scale * (away[i] + 0.3 * rngs[i].normal(size=3))
            if len(M):
                t0 = t0 + np.linalg.lstsq(M, rhs - M @ t0, rcond=None)[0]
            poses.append(Pose.of(R, t0))
        near = _near_many(ctx, [starts[alive[j]] for j in todo], poses, step)  # type: ignore[misc]
        check = [q for q in range(len(todo)) if near[q]]
        for q, cf in zip(check, pose_cf_many(ctx, [poses[q] for q in check])):
            if cf == pairs[alive[todo[q]]][3]:
                hit[alive[todo[q]]] = poses[q]
        k += 1
        todo = [j for j in todo if alive[j] not in hit and k < len(cands[j])]
    return hit
