"""The GCR graph of primitive ECFs (method.md §7; Xiao & Ji's goal-contact relaxation).

Two primitive CFs A (more constrained) and B are adjacent when the object can pass from one
straight into the other: some pose of A lies in the closure of the poses of B.

* **Necessary (combinatorial)**: every PC (a', b') of B relaxes a PC (a, b) of A on the same
  solid: a' lies in the closure of a on the object and b' in the closure of b in the
  environment.  ∅ relaxes everything.
* **Sufficient (geometric witness)**: poses of B arbitrarily close to a pose of A — found by
  stepping from A's witnesses by ever smaller amounts inside B's stratum (B's alignments kept
  exactly, its contact distances re-solved) and re-checking the CF at each step.

An edge is listed only with a witness; :func:`gcr_graph` records it on the edge.
"""

from __future__ import annotations

import itertools

import networkx as nx
import numpy as np

from .contacts import CF, EMPTY, PC
from .ecf import ECFEnumeration, Pose, _perturb_in_stratum, _Scene, pose_cf

__all__ = ["relaxes", "gcr_graph"]

#: Step sizes (fractions of the scene scale, and radians) of the witness walk; each must succeed.
WITNESS_STEPS = (1e-2, 1e-3, 1e-4)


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


def _relaxations(res: ECFEnumeration, pc: PC, valid_pcs: set[PC]) -> list[PC | None]:
    obj, env = res.obj, res.env
    out: list[PC | None] = [None]  # the contact may be given up
    for q in valid_pcs:
        if (env.feature(q.other).solid == env.feature(pc.other).solid
                and obj.contains(pc.obj, q.obj) and env.contains(pc.other, q.other)):
            out.append(q)
    return out


def _witness(ctx: _Scene, a_poses: list[Pose], b: CF, rng: np.random.Generator,
             tries: int = 24) -> Pose | None:
    """A pose of ``b`` close to a pose of ``a``, at every step size of WITNESS_STEPS; returns the
    closest one found (None when some step size fails)."""
    best = None
    for w in a_poses[:3]:
        ok = True
        for step in WITNESS_STEPS:
            got = None
            for _ in range(tries):
                if b == EMPTY:
                    got = _lift(ctx, w, step, rng)
                else:
                    got = _perturb_in_stratum(ctx, b, w, rng, step)
                if got is not None and not _near(ctx, w, got, step):
                    got = None  # a pose of B, but not close to A's: no witness
                if got is not None:
                    break
            if got is None:
                ok = False
                break
            best = got
        if ok:
            return best
    return None


def _near(ctx: _Scene, a: Pose, b: Pose, step: float) -> bool:
    cosang = (np.trace(a.rotation.T @ b.rotation) - 1) / 2
    ang = float(np.arccos(np.clip(cosang, -1, 1)))
    dist = float(np.linalg.norm(a.translation - b.translation))
    return ang <= 20 * step and dist <= 20 * step * ctx.scale


def _lift(ctx: _Scene, w: Pose, step: float, rng: np.random.Generator) -> Pose | None:
    """Move straight off every contact: along the mean of the contact normals, slightly
    randomised."""
    cf = pose_cf(ctx, w) or EMPTY
    n = np.zeros(3)
    for pc in cf:
        f = ctx.env.feature(pc.other)
        S = ctx.env.solids[f.solid]
        n += S.A[sorted(f.planes)].mean(axis=0)
    d = n / (np.linalg.norm(n) or 1.0) + 0.3 * rng.normal(size=3)
    d /= np.linalg.norm(d)
    p = Pose.of(w.rotation, w.translation + step * ctx.scale * d)
    return p if pose_cf(ctx, p) == EMPTY else None


def gcr_graph(res: ECFEnumeration, seed: int = 0) -> nx.Graph:
    """The GCR graph: nodes are the primitive CFs and ∅; an edge joins two CFs that meet the
    combinatorial condition and have a geometric witness (stored as the edge's ``witness``)."""
    ctx = _Scene(res.obj, res.env)
    rng = np.random.default_rng(seed)
    nodes = [EMPTY, *res.primitive_cfs]
    valid = set(nodes)
    valid_pcs = {pc for cf in res.primitive_cfs for pc in cf}
    G = nx.Graph()
    G.add_nodes_from(nodes)
    for a in res.primitive_cfs:
        pcs = a.sorted()
        options = [_relaxations(res, pc, valid_pcs) for pc in pcs]
        for combo in itertools.product(*options):
            b = CF(q for q in combo if q is not None)
            if b == a or b not in valid or G.has_edge(a, b):
                continue
            w = _witness(ctx, res.witnesses[a], b, rng)
            if w is not None:
                G.add_edge(a, b, witness=w)
    return G
