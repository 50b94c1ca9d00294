"""Tier 2: gravity closure over the whole mode (method.md §6; not in the paper).

The test at one configuration is :mod:`gclosure.closure`; covers of a mode's configurations by
cells and the outer generators of a cell are :mod:`gclosure.cover`.  This module searches a mode
and runs the filter over every tier-1 mode class:

* **certified** (the default): a mode class is ``closed`` at a configuration found by search,
  ``not-closed`` when every cell of a cover of its configurations carries a re-checked separating
  wrench (the only verdict that prunes), or ``undetermined`` when the split budget runs out;
* **sampled** (for comparison): K structured configurations per class; pruned when all K are
  certified not closed — a verdict about the samples, not the mode.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .closure import MARGIN_TOL, Generators, Status, Verdict, closure, closure_cvxpy
from .wrenches import tangents

__all__ = ["MARGIN_TOL", "Generators", "Status", "Tier2", "Tier2Result", "Tier2Settings", "Verdict",
           "closure", "closure_cvxpy"]

FloatArray = NDArray[np.float64]


# ---------------------------------------------------------------------------- the filter


@dataclass(frozen=True)
class Tier2Settings:
    """``samples`` configurations per mode class (K), the seed, the cone model (``socp``: exact
    cones; ``lp``: inner and outer pyramids of ``pyramid`` facets)."""

    samples: int = 6
    seed: int = 0
    method: str = "socp"
    pyramid: int = 8

    def __post_init__(self) -> None:
        from .errors import GClosureError

        if self.samples < 1:
            raise GClosureError(f"tier 2: samples must be >= 1, got {self.samples}")
        if self.method not in ("socp", "lp"):
            raise GClosureError(f"tier 2: method must be socp or lp, got {self.method!r}")
        if self.pyramid < 3:
            raise GClosureError(f"tier 2: a pyramid needs >= 3 facets, got {self.pyramid}")


@dataclass
class Tier2Result:
    """Per (ECF, RCF class): ``closed`` (some sample closed), ``undetermined`` (none closed and
    some sample undetermined: kept), the rest of the tier-1 modes are pruned."""

    closed: NDArray[np.bool_]
    undetermined: NDArray[np.bool_]
    solves: int
    implied: int

    @property
    def keep(self) -> NDArray[np.bool_]:
        return self.closed | self.undetermined


class Tier2:
    """Sampled gravity closure over every tier-1 mode class of a mode graph's mode space.

    Configurations: sample s of ECF E uses one object pose (the witnesses of E's primitive CF,
    then the GCR witnesses of E reached from its more constrained neighbours — for ∅ or a lone
    vertex these carry the neighbours' orientations, e.g. the box flat on the floor), the
    corners of E's contact polygons, and for robot j on slot (type, primitive, state) one point,
    normal and axis that depend on (s, slot, j) only.  So a class that closes at sample s makes
    every superset class close at s (the same generators plus more): those are not solved.
    """

    def __init__(self, mg, settings: Tier2Settings | None = None) -> None:
        from .contacts import EMPTY
        from .gcr import relaxes

        self.mg = mg
        self.ms = mg.ms
        self.st = settings or Tier2Settings()
        ms = self.ms
        self.L = ms.sc.obj.scale
        self.slots = sorted({s for cls in ms.robots.classes for s, _ in cls.counts})
        sidx = {s: i for i, s in enumerate(self.slots)}
        self.CV = np.zeros((len(ms.robots), len(self.slots)), dtype=np.int64)
        for c, cls in enumerate(ms.robots.classes):
            for s, k in cls.counts:
                self.CV[c, sidx[s]] = k
        # poses per primitive CF
        gcr = mg.gcr
        self.poses: list[list] = []
        for pcf in ms.pcf_list:
            own = list(ms.res.witnesses.get(pcf, [])) if pcf != EMPTY else []
            nbr = []
            for other in (gcr.neighbors(pcf) if pcf in gcr else ()):  # a partial graph: none
                w = gcr.edges[pcf, other].get("witness")
                if w is not None and relaxes(ms.res, other, pcf):  # w is a pose of pcf
                    nbr.append((_flatness(ms, other), other.sort_key(), w))
            nbr.sort(key=lambda x: (-x[0], x[1]))
            seq = []
            if own:
                own = [_centred(ms, pcf, own[0]), *own]
            for i in range(max(len(own), len(nbr))):
                if i < len(own):
                    seq.append(own[i])
                if i < len(nbr):
                    seq.append(nbr[i][2])
            self.poses.append(seq)
        self._robot_cache: dict = {}

    # -------------------------------------------------------------- configuration pieces
    def env_generators(self, e: int, s: int) -> Generators | None:
        from .wrenches import env_contacts

        ms = self.ms
        pi = int(ms.ecf_pcf[e])
        poses = self.poses[pi]
        if not poses:
            return None
        pose = poses[s % len(poses)]
        ecf = ms.ecf_list[e]
        g = Generators()
        if ecf:
            order = ms.pcf_list[pi].sorted()
            state = {pc.primitive(): pc.state for pc in ecf}
            for pc, ct in zip(order, env_contacts(ms.ctx, ms.pcf_list[pi], pose, all_points=True)):
                mu = ms.sc.env.feature(pc.other).mu
                for p in ct.points:
                    if state[pc] == "st":
                        g.add_cone(p, ct.normal, mu, self.L)
                    else:
                        g.add_ray(p, ct.normal, self.L)
        R = pose.rotation
        g.add_ray(np.zeros(3), R.T @ np.array([0.0, 0.0, -1.0]), self.L)
        return g

    def robot_generators(self, c: int, s: int) -> Generators:
        g = Generators()
        for slot, k in self.ms.robots.classes[c].counts:
            for j in range(k):
                g = g.extend(self._robot(slot, j, s))
        return g

    def _robot(self, slot, j: int, s: int) -> Generators:
        key = (slot, j, s)
        got = self._robot_cache.get(key)
        if got is not None:
            return got
        sc = self.ms.sc
        rt = sc.robot_types[slot.type]
        obj = sc.obj
        rng = np.random.default_rng([self.st.seed, 7, slot.type, j, s,
                                     sum(ord(ch) for ch in slot.prim) * 31 + len(slot.prim)])
        pt, n = _robot_point(obj, slot.prim, j, s, rng)
        pt = pt - obj.center_of_mass
        g = Generators()
        if rt.model == "six-axis":
            t1, t2 = tangents(n)
            a = 0.0 if s == 0 else rng.uniform(0, np.pi / 2)
            e1 = np.cos(a) * t1 + np.sin(a) * t2
            e2 = np.cross(n, e1)
            for sa in (-1, 1):
                for sb in (-1, 1):
                    g.add_cone(pt + sa * rt.pad[0] / 2 * e1 + sb * rt.pad[1] / 2 * e2, n, rt.mu,
                               self.L)
        elif rt.model == "universal-joint":
            g.add_cone(pt, n, rt.mu, self.L)
        else:  # actuator-line: one ray along an axis inside the friction cone
            u = n
            if s > 0 and rt.mu > 0:
                t1, t2 = tangents(n)
                a = rng.uniform(0, 2 * np.pi)
                r = (0.9 * rt.mu) if s == 1 else rng.uniform(0, 0.9 * rt.mu)
                u = n + r * (np.cos(a) * t1 + np.sin(a) * t2)
            g.add_ray(pt, u, self.L)
        self._robot_cache[key] = g
        return g

    # -------------------------------------------------------------- the filter
    def run(self, progress=None, workers: int = 1, scheduler: str | None = None,
            checkpoint=None) -> Tier2Result:
        """Evaluate every tier-1 mode class.

        ECFs are independent, so they are shared out (:func:`gclosure.parallel.map_chunks`):
        ``workers`` local processes, or a Dask cluster at ``scheduler`` (``"local"`` starts a
        ``LocalCluster`` of ``workers`` processes).  With a :class:`~gclosure.checkpoint.Checkpoint`,
        the ECFs it holds are read back and every newly finished ECF is appended to it.  The
        result depends on neither."""
        import time

        from .parallel import map_chunks, split

        mg = self.mg
        nE = mg.M.shape[0]
        closed = np.zeros(mg.M.shape, bool)
        undet = np.zeros(mg.M.shape, bool)
        totals = [0, 0]
        ecfs = [e for e in range(nE) if mg.M[e].any()]
        done = checkpoint.open() if checkpoint is not None else {}

        def merge(rec) -> None:
            e, cl, un, ns, ni = rec
            closed[e, cl] = True
            undet[e, un] = True
            totals[0] += ns
            totals[1] += ni

        todo = []
        for e in ecfs:
            rec = done.get(e)
            if rec is not None and mg.M[e, rec[1]].all() and mg.M[e, rec[2]].all():
                merge(rec)
            else:
                todo.append(e)
        self.resumed = len(ecfs) - len(todo)
        if progress is not None:
            progress(nE - len(todo))
        parallel = scheduler is not None or workers > 1
        chunks = split(todo, -(-len(todo) // 8)) if parallel else [[e] for e in todo]
        last_sync = time.monotonic()
        try:
            for part in map_chunks(_run_chunk, self, chunks, workers, scheduler):
                for rec in part:
                    merge(rec)
                if checkpoint is not None:
                    sync = time.monotonic() - last_sync > 2.0
                    checkpoint.append(part, sync=sync)
                    if sync:
                        last_sync = time.monotonic()
                if progress is not None:
                    progress(len(part))
        finally:
            if checkpoint is not None:
                checkpoint.close()
        undet &= ~closed
        return Tier2Result(closed, undet, totals[0], totals[1])

    def __getstate__(self) -> dict:
        """What a worker process needs and no more: the class mask, not the mode graph's edge
        tables and GCR graph; the pieces of the mode space configurations are made of, not its
        enumeration and tier-1 tables (for corner: ~2 MB instead of ~16 MB to send)."""
        d = dict(self.__dict__)
        d["_robot_cache"] = {}
        K = self.st.samples  # sample s < K uses pose s % len: beyond K poses none is used
        d["poses"] = [seq if len(seq) <= K else seq[:K] for seq in self.poses]
        d["mg"] = _Lite(M=self.mg.M)
        ms = self.ms
        d["ms"] = _Lite(sc=ms.sc, ctx=ms.ctx, ecf_list=ms.ecf_list, ecf_pcf=ms.ecf_pcf,
                        pcf_list=ms.pcf_list, robots=_Lite(classes=ms.robots.classes))
        return d

    def _one(self, e: int) -> tuple[int, list[int], list[int], int, int]:
        size = self.CV.sum(axis=1)
        cls = np.flatnonzero(self.mg.M[e])
        cls = cls[np.argsort(size[cls], kind="stable")]
        closed = np.zeros(self.mg.M.shape, bool)
        undet = np.zeros(self.mg.M.shape, bool)
        ns, ni = self._ecf(e, cls, closed, undet)
        return (e, np.flatnonzero(closed[e]).tolist(), np.flatnonzero(undet[e]).tolist(), ns, ni)

    def _ecf(self, e: int, cls: NDArray[np.int64], closed, undet) -> tuple[int, int]:
        solves = implied = 0
        for s in range(self.st.samples):
            env = self.env_generators(e, s)
            if env is None:
                undet[e, cls] = True
                return solves, implied
            here: list[int] = []
            for c in cls:
                if closed[e, c]:
                    continue
                if here and (self.CV[here] <= self.CV[c]).all(axis=1).any():
                    closed[e, c] = True
                    here.append(int(c))
                    implied += 1
                    continue
                v = closure(env.extend(self.robot_generators(int(c), s)), self.st.method,
                            self.st.pyramid)
                solves += 1
                if v.status == "closed":
                    closed[e, c] = True
                    here.append(int(c))
                elif v.status == "undetermined":
                    undet[e, c] = True
            if closed[e, cls].all():
                break
        return solves, implied

    def check(self, e: int, c: int) -> tuple[Verdict, int]:
        """The verdict of one mode class: the first closed sample's, else the best reason."""
        last = Verdict("not-closed", 0.0, "no sample")
        und = None
        for s in range(self.st.samples):
            env = self.env_generators(e, s)
            if env is None:
                return Verdict("undetermined", 0.0, "no configuration of this ECF"), s
            v = closure(env.extend(self.robot_generators(c, s)), self.st.method, self.st.pyramid)
            if v.status == "closed":
                return v, s + 1
            if v.status == "undetermined":
                und = v
            last = v
        return (und or last), self.st.samples


def _centred(ms, cf, pose, iters: int = 6):
    """Slide a pose of ``cf`` within its contact planes so that the centre of mass moves over
    the centroid of the contact points (kept only while the CF stays ``cf``): enumeration
    witnesses tend to sit at the edges of their cells, e.g. a box half over the step edge."""
    from .ecf import Pose, _pc_planes, pose_cf
    from .wrenches import env_contacts

    ctx = ms.ctx
    obj = ms.sc.obj
    for _ in range(iters):
        R, t = pose.rotation, pose.translation
        cts = env_contacts(ctx, cf, pose, all_points=True)
        pts = np.concatenate([c.points for c in cts]) if cts else np.zeros((0, 3))
        rows = _pc_planes(ctx, R, cf)
        if not len(pts) or rows is None:
            return pose
        d = R @ pts.mean(axis=0)  # contact centroid relative to the centre of mass, world frame
        U = np.array([u for u, _ in rows])
        Q, _ = np.linalg.qr(U.T)
        d = d - Q @ (Q.T @ d)  # keep every contact plane
        if np.linalg.norm(d) < 1e-6 * obj.scale:
            return pose
        for a in (1.0, 0.5, 0.25):
            cand = Pose.of(R, t + a * d)
            if pose_cf(ctx, cand) == cf:
                pose = cand
                break
        else:
            return pose
    return pose


class _Lite:
    """A plain record of attributes (what a pickled Tier2 keeps of its mode graph and space)."""

    def __init__(self, **kw: Any) -> None:
        self.__dict__.update(kw)


def _run_chunk(t2: Tier2, ecfs: list[int]) -> list:
    return [t2._one(e) for e in ecfs]


def _flatness(ms, cf) -> int:
    """How constraining a CF is (face–face PCs count most): neighbours' orientations are tried in
    this order, so ∅ gets the 'lying flat' orientations first."""
    score = 0
    for pc in cf:
        ka = ms.sc.obj.primitive(pc.obj).kind
        kb = ms.sc.env.feature(pc.other).kind
        score += {"face": 3, "edge": 2, "vertex": 1}[ka] + {"face": 3, "edge": 2, "vertex": 1}[kb]
    return score


def _robot_point(obj, prim: str, j: int, s: int, rng: np.random.Generator
                 ) -> tuple[FloatArray, FloatArray]:
    """Point and inward normal of robot ``j`` on ``prim`` in sample ``s`` (object frame).

    Faces: s = 0, 1 are structured — robots at 0.7 of the way from the face centre to its
    boundary, in directions 120° apart (so three robots surround the centre), turned by 30° or
    90°; later samples draw the turn and the radius at random.  Edges: fixed fractions along the
    edge, then random.  Vertices: the vertex.  Normals of edges and vertices: the mean of their
    faces' inward normals for s = 0, a random mix later."""
    p = obj.primitive(prim)
    fn = obj.face_normals[sorted(p.faces)]
    if p.kind == "face":
        V = obj.vertices[list(obj.face_vertices[next(iter(p.faces))])]
        c = V.mean(axis=0)
        n = -fn[0]
        t1, t2 = tangents(n)
        phi = (np.pi / 6, np.pi / 2)[s] if s < 2 else rng.uniform(0, 2 * np.pi)
        frac = 0.7 if s < 2 else rng.uniform(0.3, 0.9)
        th = phi + 2 * np.pi * j / 3 + (np.pi / 3) * (j // 3)
        d = np.cos(th) * t1 + np.sin(th) * t2
        return c + frac * _reach(V, c, d) * d, n
    V = obj.vertices[sorted(p.vertices)]
    if p.kind == "edge":
        f = (0.5, 0.25, 0.75)[j % 3] if s < 2 else rng.uniform(0.1, 0.9)
        pt = V[0] + f * (V[1] - V[0])
    else:
        pt = V[0]
    w = np.ones(len(fn)) / len(fn) if s == 0 else rng.dirichlet(np.ones(len(fn)))
    n = -(w @ fn)
    return pt, n / np.linalg.norm(n)


def _reach(V: FloatArray, c: FloatArray, d: FloatArray) -> float:
    """Distance from ``c`` along ``d`` to the boundary of the convex polygon ``V`` (in order)."""
    best = np.inf
    for i in range(len(V)):
        a, b = V[i], V[(i + 1) % len(V)]
        # solve c + r d = a + u (b - a), least squares in the face plane
        M = np.stack([d, a - b], axis=1)
        sol, *_ = np.linalg.lstsq(M, a - c, rcond=None)
        r, u = sol
        if r > 1e-12 and -1e-9 <= u <= 1 + 1e-9:
            best = min(best, r)
    return float(best if np.isfinite(best) else 0.0)
