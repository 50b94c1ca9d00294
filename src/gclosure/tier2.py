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
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .closure import MARGIN_TOL, Generators, Status, Verdict, closure, closure_cvxpy
from .defaults import BUDGET
from .wrenches import tangents

if TYPE_CHECKING:
    from .checkpoint import Record

__all__ = ["MARGIN_TOL", "Generators", "ModeVerdict", "Status", "Tier2", "Tier2Result",
           "Tier2Settings", "Verdict", "closure", "closure_cvxpy"]

FloatArray = NDArray[np.float64]


# ---------------------------------------------------------------------------- the filter



#: climbs of the margin from the best configurations of a random search that fails
_CLIMBS_DEFAULT = 4
#: a branch and bound whose first this many cells certify none stops there (undetermined)
#: rather than spend the rest of its budget: on corner and corner-small every class it
#: certified had a certified cell among its root cells (at most 12), and a cover with none
#: after 24 never resolved (docs/tier2.md, "Measured")
BARREN_CELLS = 24


@dataclass(frozen=True)
class Tier2Settings:
    """``filter``: ``certified`` (verdicts about the whole mode) or ``sampled`` (K structured
    configurations per class, for comparison); ``samples`` K (the certified filter also starts
    from these configurations), the seed, the cone model (``socp``: exact cones; ``lp``: inner
    and outer pyramids of ``pyramid`` facets), and ``budget``: the largest number of cells the
    certified filter examines for one mode class before calling it undetermined; ``pool`` the
    object poses of each ECF's random search, ``inner`` the searches inside cells per class,
    ``strong`` strong branching (split where the children's relaxations close least),
    ``certificates``: keep every class's certificate (:mod:`gclosure.certificates`)."""

    samples: int = 6
    seed: int = 0
    method: str = "socp"
    pyramid: int = 8
    filter: str = "certified"
    budget: int = BUDGET
    pool: int = 32
    inner: int = 15
    strong: bool = False
    certificates: bool = False
    climbs: int = _CLIMBS_DEFAULT

    def __post_init__(self) -> None:
        from .errors import GClosureError

        if self.filter not in ("certified", "sampled"):
            raise GClosureError(f"tier 2: filter must be certified or sampled, got {self.filter!r}")
        for name in ("budget", "pool", "inner", "climbs"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if name == "budget" else 0):
                raise GClosureError(f"tier 2: {name} must be an integer >= "
                                    f"{1 if name == 'budget' else 0}, got {v!r}")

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
    #: certified filter: cells examined, certificates reused (no solve), and the unresolved share
    #: of the covers summed over undetermined classes
    cells: int = 0
    reused: int = 0
    unresolved: float = 0.0
    #: with ``certificates``: per ECF index, its classes' certificate entries
    certificates: dict | None = None

    @property
    def keep(self) -> NDArray[np.bool_]:
        return self.closed | self.undetermined


@dataclass
class ModeVerdict:
    """The certified verdict of one mode class, with what supports it: for ``closed`` the
    closing configuration (``config``: pose, generators, contacts, robots) and its re-checked
    verdict; for ``not-closed`` the cover, as (cell, separating wrench) pairs; for
    ``undetermined`` the unresolved share of the cover."""

    status: Status
    margin: float
    reason: str
    verdict: Verdict | None
    config: dict | None
    cells: int
    solves: int
    reused: int
    certified: list
    unresolved: float
    largest_radius: float


#: cells of branch and bound the certified filter spends on a class before its random search
#: when no separating wrench of the ECF is known yet: 0, so only the counting certificate on
#: the root cells (no conic program); once some are known, every root cell is also tried
#: against them (still no conic program)
_QUICK_CELLS = 0

#: (ECF, pose) entries of the environment-generator cache before it is emptied
_ENV_CACHE = 4096

#: object poses settled together when an ECF's pose pool grows (any size gives the same pool)
_POOL_BATCH = 24


#: iterations of :meth:`Tier2.climb` and its first step (rad, units of L and μ)
_CLIMB_ITERS = 16
_CLIMB_STEP = 0.3


def _slack(v: Verdict) -> float:
    """The signed optimum of the closure program behind ``v`` (−inf when it was not solved)."""
    return v.slack if v.slack == v.slack else -np.inf


def _disc(rng: np.random.Generator) -> FloatArray:
    """A point uniform in the disc of radius 0.95 (actuator axes in units of μ)."""
    r, a = 0.95 * np.sqrt(rng.uniform()), rng.uniform(0, 2 * np.pi)
    return np.array([r * np.cos(a), r * np.sin(a)])


def _centroid2(P: FloatArray) -> FloatArray:
    """Area centroid of a 2-D convex polygon (vertex mean when degenerate), as a (1, 2) array."""
    if len(P) < 3:
        return P.mean(axis=0, keepdims=True)
    x, y = P[:, 0], P[:, 1]
    xs, ys = np.roll(x, -1), np.roll(y, -1)
    cr = x * ys - xs * y
    A = cr.sum() / 2
    if abs(A) < 1e-300:
        return P.mean(axis=0, keepdims=True)
    return np.array([[((x + xs) * cr).sum() / (6 * A), ((y + ys) * cr).sum() / (6 * A)]])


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
        self._env_cache: dict = {}
        #: per (primitive CF, pose): the contacts and whether their normals are allowed — the
        #: geometry, which the ECFs of one primitive CF (same pool, other states) share
        self._geo_cache: dict = {}
        self._shut_cache: dict = {}
        #: indices of the pose pool at which the random search closed a class of the current
        #: ECF, latest first (tried first by the next search)
        self._good: list[int] = []
        #: the best signed optimum the climbs of the last random search reached
        self.climbed = -np.inf

    # -------------------------------------------------------------- configuration pieces
    def env_generators(self, e: int, s: int) -> Generators | None:

        ms = self.ms
        pi = int(ms.ecf_pcf[e])
        poses = self.poses[pi]
        if not poses:
            return None
        return self.env_at(e, poses[s % len(poses)])[0]

    def _skip_sample(self, e: int, s: int) -> bool:
        """The certified filter does not use structured sample ``s`` of ECF ``e`` when a contact
        normal at its pose lies outside the cones its features allow (:meth:`usable`): a closure
        found there could not be re-checked.  The sampled filter uses every sample."""
        poses = self.poses[int(self.ms.ecf_pcf[e])]
        return (self.st.filter == "certified" and bool(poses)
                and not self.usable(e, poses[s % len(poses)]))

    def env_at(self, e: int, pose) -> tuple[Generators, list]:
        """The generators of ECF ``e``'s contacts at ``pose`` (friction cones at every corner of
        each contact polygon or segment end for static contacts, normal rays for dynamic ones)
        and gravity; and the contacts as (PC, points, normal, μ, "cone" or "ray"), object
        frame (points from the centre of mass).  A fresh Generators each call (callers add the
        robots to it); the geometry is computed once per ECF and pose (the searches of an ECF's
        classes visit the same poses again and again)."""
        g, contacts, _ = self._env_entry(e, pose)
        return Generators(list(g.cone_w), list(g.cone_mu), list(g.rays)), list(contacts)

    @staticmethod
    def _pose_key(e: int, pose) -> tuple:
        return (e, pose.rotation.tobytes(), pose.translation.tobytes())

    def _env_entry(self, e: int, pose) -> tuple[Generators, list, bool]:
        """The cached (generators, contacts, usable) of ECF ``e`` at ``pose``."""
        key = self._pose_key(e, pose)
        got = self._env_cache.get(key)
        if got is None:
            if len(self._env_cache) > _ENV_CACHE:
                self._env_cache.clear()
            got = self._env_cache[key] = self._env_at(e, pose)
        return got

    def usable(self, e: int, pose) -> bool:
        """Whether every contact of ECF ``e`` at ``pose`` has a normal both its features allow
        (:func:`gclosure.wrenches.normal_allowed`, to ``TOL.cone_residual``, ten times stricter
        than ``gclosure verify``): a configuration at a pose that fails is never reported closed,
        since its certificate would not re-check."""
        return self._env_entry(e, pose)[2]

    def _env_at(self, e: int, pose) -> tuple[Generators, list, bool]:
        from .tolerances import TOL
        from .wrenches import env_contacts, normal_allowed

        ms = self.ms
        pi = int(ms.ecf_pcf[e])
        ecf = ms.ecf_list[e]
        g = Generators()
        contacts = []
        ok = True
        if ecf:
            order = ms.pcf_list[pi].sorted()
            state = {pc.primitive(): pc.state for pc in ecf}
            gkey = (pi, pose.rotation.tobytes(), pose.translation.tobytes())
            geo = self._geo_cache.get(gkey)
            if geo is None:  # a pure function of (primitive CF, pose): shared by its ECFs
                cts = env_contacts(ms.ctx, ms.pcf_list[pi], pose, all_points=True)
                good = all(normal_allowed(ms.ctx, pc, ct.normal, pose.rotation,
                                          TOL.cone_residual) for pc, ct in zip(order, cts))
                if len(self._geo_cache) > _ENV_CACHE:
                    self._geo_cache.clear()
                geo = self._geo_cache[gkey] = (cts, good)
            cts, ok = geo
            for pc, ct in zip(order, cts):
                mu = ms.sc.env.feature(pc.other).mu
                cone = state[pc] == "st" and mu > 0
                if cone:
                    g.add_cones(ct.points, ct.normal, mu, self.L)
                else:
                    g.add_rays(ct.points, ct.normal, self.L)
                contacts.append((str(pc.with_state(state[pc])), ct.points, ct.normal,
                                 float(mu), "cone" if cone else "ray"))
        g.add_ray(np.zeros(3), pose.rotation.T @ np.array([0.0, 0.0, -1.0]), self.L)
        return g, contacts, ok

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
        g = Generators()
        _add_sources(g, self.robot_sources(slot, j, s), self.L)
        self._robot_cache[key] = g
        return g

    def robot_sources(self, slot, j: int, s: int) -> list[tuple[FloatArray, FloatArray, float, str]]:
        """Robot ``j`` of ``slot`` at structured sample ``s``: its generators' sources as
        (point from the centre of mass, normal or ray direction, μ, "cone" or "ray"), object
        frame, in the order the generators are built."""
        return self.robot_placement(slot, j, s)[3]

    def robot_placement(self, slot, j: int, s: int) -> tuple:
        """Robot ``j`` of ``slot`` at structured sample ``s``: (point from the centre of mass,
        inward normal, actuator axis or None, generator sources), object frame."""
        sc = self.ms.sc
        rt = sc.robot_types[slot.type]
        obj = sc.obj
        rng = np.random.default_rng([self.st.seed, 7, slot.type, j, s,
                                     sum(ord(ch) for ch in slot.prim) * 31 + len(slot.prim)])
        pt, n = _robot_point(obj, slot.prim, j, s, rng)
        pt = pt - obj.center_of_mass
        if rt.model == "six-axis":
            t1, t2 = tangents(n)
            a = 0.0 if s == 0 else rng.uniform(0, np.pi / 2)
            e1 = np.cos(a) * t1 + np.sin(a) * t2
            return pt, n, None, _robot_sources(rt.model, rt.mu, rt.pad, pt, n, e1,
                                               np.cross(n, e1), None)
        # actuator-line: one ray along an axis inside the friction cone
        u = n
        if rt.model == "actuator-line" and s > 0 and rt.mu > 0:
            t1, t2 = tangents(n)
            a = rng.uniform(0, 2 * np.pi)
            r = (0.9 * rt.mu) if s == 1 else rng.uniform(0, 0.9 * rt.mu)
            u = n + r * (np.cos(a) * t1 + np.sin(a) * t2)
        axis = u / np.linalg.norm(u)
        return (pt, n, axis if rt.model == "actuator-line" else None,
                _robot_sources(rt.model, rt.mu, rt.pad, pt, n, None, None, axis))

    def sample_configuration(self, e: int, c: int, s: int) -> dict | None:
        """Structured sample ``s`` of class (``e``, ``c``) as a configuration: the pose, its
        generators (exactly those the sampled test solves) and every generator's source."""
        ms = self.ms
        poses = self.poses[int(ms.ecf_pcf[e])]
        if not poses:
            return None
        pose = poses[s % len(poses)]
        g, contacts = self.env_at(e, pose)
        sources = _env_sources(contacts, pose)
        placed = []
        for slot, k in ms.robots.classes[c].counts:
            for j in range(k):
                pt, n, axis, src = self.robot_placement(slot, j, s)
                g = g.extend(self._robot(slot, j, s))
                sources += [(f"robot {slot.prim}", p, d, mu, kind) for p, d, mu, kind in src]
                placed.append((slot.prim, pt, n, axis))
        return {"pose": pose, "generators": g, "contacts": contacts, "robots": placed,
                "sources": sources}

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
        extra = [0.0, 0.0, 0.0]
        ecfs = [e for e in range(nE) if mg.M[e].any()]
        done = checkpoint.open() if checkpoint is not None else {}

        certs: dict | None = {} if (self.st.certificates and self.st.filter == "certified") \
            else None

        def merge(rec) -> None:
            e, cl, un, ns, ni, st = rec[:6]
            if certs is not None:
                certs[e] = rec[6] if len(rec) > 6 else None
            closed[e, cl] = True
            undet[e, un] = True
            totals[0] += ns
            totals[1] += ni
            for i in range(3):
                extra[i] += st[i]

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
        if parallel:  # ECFs of one primitive CF share their pose pool: they go to one chunk
            groups: dict[int, list[int]] = {}
            for e in todo:
                groups.setdefault(int(self.ms.ecf_pcf[e]), []).append(e)
            gl = list(groups.values())
            chunks = [[e for g in part for e in gl[g]]
                      for part in split(range(len(gl)), -(-len(todo) // 8))]
        else:
            chunks = [[e] for e in todo]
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
        return Tier2Result(closed, undet, totals[0], totals[1], int(extra[0]), int(extra[1]),
                           float(extra[2]), certs)

    def __getstate__(self) -> dict:
        """What a worker process needs and no more: the class mask, not the mode graph's edge
        tables and GCR graph; the pieces of the mode space configurations are made of, not its
        enumeration and tier-1 tables (for corner: ~2 MB instead of ~16 MB to send)."""
        d = dict(self.__dict__)
        d["_robot_cache"] = {}
        d["_env_cache"] = {}
        d["_geo_cache"] = {}
        d["_shut_cache"] = {}
        d["_good"] = []
        K = self.st.samples  # sample s < K uses pose s % len: beyond K poses none is used
        if self.st.filter == "sampled":
            d["poses"] = [seq if len(seq) <= K else seq[:K] for seq in self.poses]
        d["mg"] = _Lite(M=self.mg.M)
        ms = self.ms
        d["ms"] = _Lite(sc=ms.sc, ctx=ms.ctx, ecf_list=ms.ecf_list, ecf_pcf=ms.ecf_pcf,
                        pcf_list=ms.pcf_list, robots=_Lite(classes=ms.robots.classes))
        return d

    def _one(self, e: int) -> Record:
        # the pose caches are keyed by ECF, so another ECF's entries are never used: starting
        # each ECF with empty caches keeps what it reuses (a shut pose's wrench, and with it the
        # climbs' starting poses) independent of which ECFs this process did before
        self._env_cache.clear()
        self._forget()
        size = self.CV.sum(axis=1)
        cls = np.flatnonzero(self.mg.M[e])
        cls = cls[np.argsort(size[cls], kind="stable")]
        closed = np.zeros(self.mg.M.shape, bool)
        undet = np.zeros(self.mg.M.shape, bool)
        how: dict = {}
        stats = [0.0, 0.0, 0.0]
        if self.st.filter == "certified":
            cert = self._certify_ecf(e, cls, closed, undet, how)
            ns, ni = cert["solves"], cert["implied"]
            stats = [float(cert["cells"]), float(cert["reused"]), float(cert["unresolved"])]
        else:
            ns, ni = self._ecf(e, cls, closed, undet, how)
        rec: Record = (e, np.flatnonzero(closed[e]).tolist(), np.flatnonzero(undet[e]).tolist(),
                       ns, ni, stats)
        if self.st.filter == "certified" and self.st.certificates:
            from .certificates import ecf_entries

            rec = rec + (ecf_entries(self, e, how, closed[e]),)
        return rec

    def _ecf(self, e: int, cls: NDArray[np.int64], closed, undet, how: dict | None = None
             ) -> tuple[int, int]:
        """The structured samples of ECF ``e``'s classes.  ``how`` (if given) records, per
        closed class, ("sample", s, its verdict) or ("by", a closed sub-class)."""
        how = {} if how is None else how
        solves = implied = 0
        for s in range(self.st.samples):
            env = self.env_generators(e, s)
            if env is None:
                undet[e, cls] = True
                return solves, implied
            if self._skip_sample(e, s):
                continue
            here: list[int] = []
            for c in cls:
                if closed[e, c]:
                    continue
                if here:
                    sub = (self.CV[here] <= self.CV[c]).all(axis=1)
                    if sub.any():
                        closed[e, c] = True
                        how[int(c)] = ("by", here[int(np.argmax(sub))])
                        here.append(int(c))
                        implied += 1
                        continue
                v = closure(env.extend(self.robot_generators(int(c), s)), self.st.method,
                            self.st.pyramid)
                solves += 1
                if v.status == "closed":
                    closed[e, c] = True
                    # the verdict's multipliers (not its generators): certificates need no
                    # second solve
                    how[int(c)] = ("sample", s, Verdict(v.status, v.margin, v.reason,
                                                        v.multipliers))
                    here.append(int(c))
                elif v.status == "undetermined":
                    undet[e, c] = True
            if closed[e, cls].all():
                break
        return solves, implied

    # -------------------------------------------------------------- the certified filter
    def robots_of(self, c: int) -> tuple[list, list]:
        """The robots of class ``c`` as cover.RobotSlot, and the face frame of each."""
        from .cover import FaceFrame, RobotSlot

        sc = self.ms.sc
        obj = sc.obj
        key = ("robots", c)
        got = self._robot_cache.get(key)
        if got is not None:
            return got
        robots, frames = [], []
        for slot, k in self.ms.robots.classes[c].counts:
            rt = sc.robot_types[slot.type]
            prim = obj.primitive(slot.prim)
            for _ in range(k):
                robots.append(RobotSlot(rt.model, float(rt.mu), tuple(rt.pad), slot.prim))
                frames.append(FaceFrame(obj, next(iter(prim.faces))) if prim.kind == "face"
                              else None)
        self._robot_cache[key] = (robots, frames)
        return robots, frames

    def _cover_of(self, e: int):
        """The root cells of ECF ``e``'s up-vector cover (cube faces not excluded by its
        contacts), its outer model and its constraints, cached per ECF."""
        from .cover import OuterModel, up_constraints, up_roots

        key = ("cover", e)
        got = self._robot_cache.get(key)
        if got is None:
            ms = self.ms
            ecf = ms.ecf_list[e]
            cons = up_constraints(ms.sc.obj, ms.sc.env, ecf.primitive())
            roots = up_roots(cons, ms.sc.obj, ms.sc.env, ecf.primitive())
            got = (roots, OuterModel(ms.sc.obj, ms.sc.env, ecf, self.L, roots), cons)
            self._robot_cache[key] = got
        return got

    def _forget(self) -> None:
        """Drop what the searches learnt from the classes before (wrenches that shut a pose,
        the poses that closed a class): what a search decides then depends on its own class
        alone, not on what this object (a worker, or the main process after running ECFs
        itself) did before."""
        self._shut_cache.clear()
        self._good.clear()

    def decide(self, e: int, c: int) -> ModeVerdict:
        """The certified verdict of one mode class as the run reaches it: the structured
        samples, then the random search, then branch and bound (:meth:`certify`).  The same
        verdict whatever this object did before (:meth:`_forget`), though the run may decide
        the class with what it learnt from the ECF's smaller classes."""
        self._forget()
        v, used = self.check(e, c)
        if v.status == "closed":
            conf = self.sample_configuration(e, c, used - 1)
            return ModeVerdict(Status.CLOSED, v.margin, f"closed at structured sample {used - 1}",
                               v, conf, 0, used, 0, [], 0.0, 0.0)
        found, n = self.random_search(e, c)
        if found is not None:
            fv, conf = found
            return ModeVerdict(Status.CLOSED, fv.margin, "closed at a configuration of the random "
                               f"search (margin {fv.margin:.3g})", fv, conf, 0, n, 0, [], 0.0, 0.0)
        stalled = abs(self.climbed) < MARGIN_TOL  # as the run decides (_certify_ecf)
        mv = self.certify(e, c)
        mv.solves += n + used
        if mv.status == "undetermined" and not stalled:
            found, n = self.random_search(e, c, self.st.pool, 4 * self.st.pool)
            mv.solves += n
            if found is not None:
                fv, conf = found
                return ModeVerdict(Status.CLOSED, fv.margin, "closed at a configuration of the "
                                   f"longer random search (margin {fv.margin:.3g})", fv, conf,
                                   mv.cells, mv.solves, mv.reused, [], 0.0, mv.largest_radius)
        return mv

    def certify(self, e: int, c: int, pool: list | None = None, analytic: bool = True,
                budget: int | None = None, inner: int | None = None, solve: bool = True
                ) -> ModeVerdict:
        """Decide mode class (ECF ``e``, RCF class ``c``) over its whole configuration set by
        branch and bound over cells (module :mod:`gclosure.cover`): a cell whose outer generators
        are separated by a re-checked wrench y holds no closed configuration; a cell whose outer
        relaxation closes is searched for a closed configuration (the relaxation's multipliers
        give the orientation, robot points and axes to try) and split otherwise.  ``pool`` holds
        separating wrenches found before (of this ECF): each is tried on a cell before a solve.
        ``analytic``: first try the counting certificate of
        :meth:`gclosure.cover.OuterModel.quotient_rays` on each root cell.  ``budget`` and
        ``inner`` (default: the settings') bound the cells examined and the searches in them;
        ``solve=False``: no conic program — a cell that neither counting nor ``pool`` certifies
        ends the call, undetermined."""
        import heapq

        from .closure import separates
        from .cover import SPLIT_KINDS, Cell, may_hold, root_cells

        roots, model, cons = self._cover_of(e)
        robots, frames = self.robots_of(c)
        pool = [] if pool is None else pool
        rng = np.random.default_rng([self.st.seed, 12, e, c])
        heap: list = []
        order = 0
        stuck = 0.0
        cells = solves = reused = inner = 0
        #: (cell, separating wrench or None for the counting certificate, path from its root)
        certified: list = []
        largest = 0.0
        budget = self.st.budget if budget is None else budget
        inner_max = self.st.inner if inner is None else inner
        for i, k, cell in root_cells(roots, model, robots, frames, counting=analytic):
            if cell is None:  # decided by the counting certificate
                certified.append((Cell(roots[i], (), (), 0.0), None, (i, -1)))
                cells += 1
                continue
            heapq.heappush(heap, (0.0, order, cell, (i, k)))
            order += 1
        while heap:
            barren = cells >= BARREN_CELLS and not certified
            if cells >= budget or barren:
                share = min(1.0, sum(item[2].weight for item in heap) + stuck)
                why = (f"split budget of {budget} cells used up" if cells >= budget else
                       f"no cell of the first {BARREN_CELLS} certified")
                return ModeVerdict(Status.UNDETERMINED, 0.0, f"{why}; {share:.1%} of the cover "
                                   "unresolved", None, None, cells, solves, reused, certified,
                                   share, largest)
            _, _, cell, path = heapq.heappop(heap)
            cells += 1
            g, parts = model.outer_generators(cell, robots, frames)
            if pool:
                ok = separates(g, np.array(pool))
                if ok.any():
                    reused += 1
                    certified.append((cell, pool[int(np.argmax(ok))], path))
                    largest = max(largest, cell.up.radius())
                    continue
            if not solve:
                return ModeVerdict(Status.UNDETERMINED, 0.0, "a cell that no known certificate "
                                   "separates (no conic program solved)", None, None, cells,
                                   solves, reused, certified, 1.0, largest)
            v = closure(g, "socp")
            solves += 1
            if v.status == "not-closed" and v.certificate is not None:
                pool.append(v.certificate)
                certified.append((cell, v.certificate, path))
                largest = max(largest, cell.up.radius())
                continue
            if v.status == "closed" and inner < inner_max:
                inner += 1
                found = self._inner(e, cell, v, parts, model, robots, frames, rng)
                solves += found[1]
                if found[0] is not None:
                    fv, conf = found[0]
                    return ModeVerdict(Status.CLOSED, fv.margin, "closed at a configuration found "
                                       f"in a cell of the cover (margin {fv.margin:.3g})", fv, conf,
                                       cells, solves, reused, [], 0.0, largest)
            prio = -v.margin if v.status == "closed" else 0.0
            if self.st.strong:
                choices = cell.split_options(frames)
            else:
                one = cell.split_choice(frames)
                choices = [] if one is None else [one]
            if not choices:  # one configuration, neither certified nor closed
                stuck += cell.weight
                continue
            options = [(ch, tuple((n, kid) for n, kid in enumerate(cell.split_along(*ch))
                                  if may_hold(kid, cell, cons, model, frames)))
                       for ch in choices]
            if len(options) > 1:
                # strong branching: the split whose children's outer relaxations close least
                best = None
                for ch, kids in options:
                    score = []
                    for _, kd in kids:
                        gk, _ = model.outer_generators(kd, robots, frames)
                        vk = closure(gk, "socp")
                        solves += 1
                        score.append(vk.margin if vk.status == "closed" else
                                     (-1.0 if vk.status == "not-closed" else 0.0))
                    key = (max(score, default=-1.0), sum(score))
                    if best is None or key < best[0]:
                        best = (key, (ch, kids))
                assert best is not None  # options is not empty
                chosen = best[1]
            else:
                chosen = options[0]
            (kind, j), kids = chosen
            for n, kd in kids:
                heapq.heappush(heap, (prio, order, kd, path + (SPLIT_KINDS.index(kind), j, n)))
                order += 1
        if stuck > 0:
            return ModeVerdict(Status.UNDETERMINED, 0.0, f"{stuck:.1%} of the cover is single "
                               "configurations neither certified nor closed", None, None, cells,
                               solves, reused, certified, stuck, largest)
        return ModeVerdict(Status.NOT_CLOSED, 0.0, f"every one of {len(certified)} cells of the "
                           f"cover is certified (largest orientation radius {largest:.3g} rad)",
                           None, None, cells, solves, reused, certified, 0.0, largest)

    def _inner(self, e: int, cell, v: Verdict, parts: dict, model, robots: list, frames: list,
               rng):
        """Try the configuration the outer relaxation's multipliers point at, then the cell's
        centre.  Returns ((verdict, configuration) or None, solves)."""
        lam = v.multipliers
        g = v.generators
        nc = len(g.cone_w) if g is not None else 0
        tries = []
        if lam is not None and g is not None:
            r0, r1 = parts["gravity"]
            U = cell.up.corners()
            w = lam[3 * nc + r0: 3 * nc + r1]
            u = w @ U
            rob = []
            for j, rs in enumerate(robots):
                (c0, c1), (q0, q1) = parts[j]
                pts, _, fr = model.robot_points(robots[j], cell.points[j], frames[j])
                if rs.model == "actuator-line" and cell.axes[j] is not None:
                    W = lam[3 * nc + q0: 3 * nc + q1].reshape(len(pts), 4)
                    AB = cell.axes[j].corners()
                    wp, wa = W.sum(axis=1), W.sum(axis=0)
                    p = (wp @ pts) / max(wp.sum(), 1e-300)
                    ab = (wa @ AB) / max(wa.sum(), 1e-300)
                    rob.append((p, ab))
                else:
                    fn = lam[3 * c0: 3 * c1: 3]
                    if rs.model == "six-axis" or len(fn) != len(pts):
                        rob.append((pts.mean(axis=0), None))
                    else:
                        fn = fn.reshape(len(pts), -1).sum(axis=1)
                        rob.append(((fn @ pts) / max(fn.sum(), 1e-300), None))
            nu = float(np.linalg.norm(u))
            tries.append((u / nu if nu > 0 else cell.up.centre(), rob))
        rob_c = []
        for j in range(len(robots)):
            pts, _, fr = model.robot_points(robots[j], cell.points[j], frames[j])
            ax = cell.axes[j]
            p = pts.mean(axis=0) if fr is None else fr.to3(_centroid2(fr.clip(cell.points[j])))[0]
            rob_c.append((p, ax.centre() if ax is not None else None))
        tries.append((cell.up.centre(), rob_c))
        solves = 0
        walls = self._has_walls(e)
        plan = []  # (robots, candidate (R, t0) list) per pose to try, in order
        for u, rob in tries:
            yaws = [0.0] + (list(rng.uniform(0, 2 * np.pi, 2)) if walls else [])
            if cell.normals:  # the yaw the cell's normal cell stands for first
                yaws = [None] + yaws
            for yaw in yaws:
                plan.append((rob, self._up_candidates(e, u, yaw) if yaw is not None
                             else self._frame_candidates(e, u, cell.normals[0].centre())))
        for rob, pose in zip((r for r, _ in plan), self._settle_first(e, [c for _, c in plan])):
            if pose is None:
                continue
            got, n = self._polish(e, pose, cell, robots, frames, rob)
            solves += n
            if got is not None:
                return got, solves
        return None, solves

    def pose_pool(self, e: int, n: int | None = None, horizon: int | None = None) -> list:
        """The first ``n`` (default: the ``pool`` setting) object poses drawn continuously over
        the configuration set of ECF ``e``'s primitive CF, cached per primitive CF and grown on
        demand: turned about the vertical by a random yaw where walls matter, then alternately a
        witness (its own or a GCR neighbour's) turned by a random rotation (normal, 0.5 rad per
        axis) or a uniformly random orientation; settled onto the contacts (in batches) and
        re-checked by pose_cf.  Fewer when the first ``12 * max(n, horizon)`` draws
        (``horizon`` defaults to ``n``) do not give them.  The draws are one stream per
        primitive CF and a pose is returned only if it came from those first draws, so the
        answer depends on (CF, n, horizon) alone, not on which ECFs grew the pool before."""
        from scipy.spatial.transform import Rotation

        from .ecf import settle_poses

        n = self.st.pool if n is None else n
        ms = self.ms
        pi = int(ms.ecf_pcf[e])
        key = ("pool", pi)
        cf = ms.pcf_list[pi]
        base = self.poses[pi]
        got = self._robot_cache.get(key)
        if got is None:
            got = {"out": [], "tries": 0, "rng": np.random.default_rng([self.st.seed, 13, pi])}
            self._robot_cache[key] = got
        out, rng = got["out"], got["rng"]
        walls = self._has_walls(e)
        cap = 12 * max(n, horizon or 0)
        fresh: list = []  # settled poses of this call, centred in one batch at the end
        while base and sum(1 for t, _ in out if t < cap) + sum(
                1 for t, _ in fresh if t < cap) < n and got["tries"] < cap:
            # the stream draw by draw (a yaw, then a turn near a witness or a uniformly random
            # orientation's quaternion), the rotations built in one batch
            ws: list = []
            yaws: list[float] = []
            near: list[FloatArray | None] = []
            quats: list[FloatArray | None] = []
            tries: list[int] = []
            for _ in range(min(_POOL_BATCH, cap - got["tries"])):
                ws.append(base[got["tries"] % len(base)])
                tries.append(got["tries"])
                got["tries"] += 1
                yaws.append(rng.uniform(0, 2 * np.pi) if walls else 0.0)
                if got["tries"] % 2:  # near a witness, or anywhere (mostly rejected for small CFs)
                    near.append(rng.normal(size=3) * 0.5)
                    quats.append(None)
                else:
                    near.append(None)
                    quats.append(rng.normal(size=4))  # as Rotation.random draws it
            Z = Rotation.from_rotvec(np.array([[0.0, 0.0, y] for y in yaws])).as_matrix()
            kn = [k for k, v in enumerate(near) if v is not None]
            kq = [k for k, q in enumerate(quats) if q is not None]
            D = np.empty((len(ws), 3, 3))
            if kn:
                D[kn] = np.matmul(np.array([ws[k].rotation for k in kn]),
                                  Rotation.from_rotvec(np.array([near[k] for k in kn])).as_matrix())
            if kq:
                D[kq] = Rotation.from_quat(np.array([quats[k] for k in kq])).as_matrix()
            Rs = np.matmul(Z, D)
            ts = np.array([Zk @ w.translation for Zk, w in zip(Z, ws)])
            fresh.extend((t, pose) for t, pose in zip(tries, settle_poses(ms.ctx, cf, Rs, ts))
                         if pose is not None)
        if fresh:
            poses = [p for _, p in fresh]
            if cf:
                poses = _centred_many(ms, cf, poses)
            out.extend((t, p) for (t, _), p in zip(fresh, poses))
        return [p for t, p in out if t < cap][:n]

    def random_search(self, e: int, c: int, start: int = 0, stop: int | None = None,
                      climbs: int | None = None):
        """Closure at random configurations: poses ``start:stop`` of the ECF's pool (default:
        the first ``pool``) with robot points drawn uniformly in their faces and actuator axes
        uniformly in their friction cones, then improved by the exact block steps of
        :meth:`_polish`; when none closes, :meth:`climb` from the ``climbs`` (default: the
        settings') best poses — ranked by the signed optimum of the pose's relaxation
        (:meth:`_shut`; the explicit one where no relaxation is built; a pose shut by a reused
        wrench has neither and is not climbed from), each with its best explicit robot
        placement or the one drawn.  ``self.climbed`` is then the best optimum the climbs
        reached.  Returns ((verdict, configuration) or None, solves)."""
        climbs = self.st.climbs if climbs is None else climbs
        self.climbed = -np.inf
        seen: list = []
        robots, frames = self.robots_of(c)
        rng = np.random.default_rng([self.st.seed, 14, e, c, start])
        solves = 0
        stop = self.st.pool if stop is None else stop
        # the poses at which classes of this ECF closed come first, latest first: a pose that
        # lets one set of robots hold the object often lets a similar set hold it
        good = [i for i in self._good if start <= i < stop]
        order = good + [i for i in range(start, stop) if i not in good]
        for i in order:
            got = self.pose_pool(e, i + 1, stop)  # drawn as needed: often the first poses do
            if len(got) <= i:
                break
            pose = got[i]
            rob: list[tuple[FloatArray, FloatArray | None]] = []
            for j, rs in enumerate(robots):
                fr = frames[j]
                if fr is None:
                    prim = self.ms.sc.obj.primitive(rs.prim)
                    V = self.ms.sc.obj.vertices[sorted(prim.vertices)] - self.ms.sc.obj.center_of_mass
                    rob.append((rng.dirichlet(np.ones(len(V))) @ V, None))
                    continue
                P2 = fr.poly
                rob.append((fr.to3((rng.dirichlet(np.ones(len(P2))) @ P2)[None])[0],
                            _disc(rng) if rs.model == "actuator-line" else None))
            shut, n, relaxed = self._shut(e, pose, robots, frames)
            solves += n
            tried: list = []
            if not shut:
                got, n = self._polish(e, pose, None, robots, frames, rob, tried)
                solves += n
                if got is not None:
                    if i in self._good:
                        self._good.remove(i)
                    self._good.insert(0, i)
                    return got, solves
            # the pose's start for a climb: its best explicit configuration (else the robots as
            # drawn), ranked by the pose's relaxation (how near the pose is to admitting a
            # closure; the explicit optimum where no relaxation is built)
            sl, base = max(((x[0], x[2]) for x in tried), key=lambda x: x[0],
                           default=(-np.inf, rob))
            rank = relaxed if relaxed == relaxed else sl
            if rank > -np.inf and self.usable(e, pose):
                seen.append((rank, i, pose, base))
        seen.sort(key=lambda b: (-b[0], b[1]))
        for _, _, pose, rob in seen[:climbs]:
            got, n = self.climb(e, pose, robots, frames, rob)
            solves += n
            if got is not None:
                return got, solves
        return None, solves

    def _shut(self, e: int, pose, robots: list, frames: list) -> tuple[bool, int, float]:
        """Whether no placement of ``robots`` closes ECF ``e`` at ``pose``, proved by one
        separating wrench of the pose's *relaxation*: each robot's generators at every vertex of
        its face polygon (a universal joint: its friction cone; an actuator: the cone of its
        allowed axes, half-angle atan 0.95 μ).  A robot's wrench at a point of the polygon is a
        convex combination of the same force at the vertices, so the relaxation's cone holds
        every wrench :meth:`_polish` can try at this pose; a wrench separating it separates them
        all.  Wrenches found at a pose are kept and tried first on the next class at the same
        pose (a matrix product).  Returns (shut, solves, the relaxation's signed optimum or NaN
        when it was not solved); never shut for pad robots or robots on edges and vertices (no
        relaxation is built for them)."""
        from .closure import separates

        if not self.usable(e, pose):  # no configuration at this pose is reported closed
            return True, 0, np.nan
        if any(fr is None or rs.model not in ("actuator-line", "universal-joint")
               for rs, fr in zip(robots, frames)):
            return False, 0, np.nan
        g, _ = self.env_at(e, pose)
        for rs, fr in zip(robots, frames):
            mu = 0.95 * rs.mu if rs.model == "actuator-line" else rs.mu
            # the robot's part of the relaxation is fixed in the object frame: built once
            rkey = ("relaxation", rs.prim, mu)
            part = self._robot_cache.get(rkey)
            if part is None:
                part = Generators()
                part.add_cones(fr.to3(fr.poly), fr.n[None], mu, self.L)
                self._robot_cache[rkey] = part
            g.cone_w.extend(part.cone_w)
            g.cone_mu.extend(part.cone_mu)
            g.rays.extend(part.rays)
        key = self._pose_key(e, pose)
        Y = self._shut_cache.get(key)
        if Y and separates(g, np.array(Y)).any():
            return True, 0, np.nan
        v = closure(g, "socp")
        if v.status == "not-closed" and v.certificate is not None:
            if len(self._shut_cache) > _ENV_CACHE:
                self._shut_cache.clear()
            self._shut_cache.setdefault(key, []).append(v.certificate)
            return True, 1, v.slack
        return False, 1, v.slack

    def _has_walls(self, e: int) -> bool:
        """Whether ECF ``e`` touches an environment face that is not horizontal (then the yaw
        changes the generators; otherwise only the up vector does)."""
        env = self.ms.sc.env
        for pc in self.ms.ecf_list[e]:
            b = env.feature(pc.other)
            if b.kind != "face":
                return True
            n = env.solids[b.solid].A[next(iter(b.planes))]
            if abs(n[2]) < 1 - 1e-12:
                return True
        return False

    def _polish(self, e: int, pose, cell, robots: list, frames: list, rob: list,
                seen: list | None = None):
        """Closure at ``pose`` with the robots at ``rob``, improved by block steps that are
        exact convex programs: with the points fixed, an actuator's ray is freed to its friction
        cone (the solved force gives the axis); with the axes fixed, its point is freed to the
        vertices of its cell's polygon, shrunk towards the centroid (the weights give the
        point).  Each candidate is then re-checked as an explicit configuration.  ``seen`` (if
        given) collects (signed optimum, pose, robots) of every explicit configuration tried."""
        rob = list(rob)
        solves = 0
        if not self.usable(e, pose):
            return None, solves
        act = [j for j, rs in enumerate(robots)
               if rs.model == "actuator-line" and frames[j] is not None]
        joints = [j for j, rs in enumerate(robots)
                  if rs.model == "universal-joint" and rs.mu > 0 and frames[j] is not None]
        for _ in range(3):
            conf = self.configuration(e, pose, robots, frames, rob)
            if conf is None:
                return None, solves
            gv = closure(conf["generators"], self.st.method, self.st.pyramid)
            solves += 1
            if gv.status == "closed":
                return (gv, conf), solves
            if seen is not None:
                seen.append((_slack(gv), pose, list(rob)))
            if not act and not joints:
                return None, solves
            if act:  # axes free: a friction cone at each actuator's point
                conf = self.configuration(e, pose, robots, frames, rob, free="axis")
                gv = closure(conf["generators"], "socp")
                solves += 1
                if gv.status == "closed" and gv.multipliers is not None:
                    lam = gv.multipliers
                    for j in act:
                        k = conf["index"][j][0]
                        fn, f1, f2 = lam[3 * k: 3 * k + 3]
                        if fn > 0:
                            rs = robots[j]
                            # the cone's tangents are the face frame's (both wrenches.tangents
                            # of n)
                            rob[j] = (rob[j][0], np.array([f1, f2]) / (rs.mu * fn))
                    conf = self.configuration(e, pose, robots, frames, rob)
                    gv = closure(conf["generators"], self.st.method, self.st.pyramid)
                    solves += 1
                    if gv.status == "closed":
                        return (gv, conf), solves
                    if seen is not None:
                        seen.append((_slack(gv), pose, list(rob)))
            # points free: rays (an actuator's, its axis fixed) or friction cones (a universal
            # joint's) at the shrunk polygon's vertices; the normal forces weigh the new point
            conf = self.configuration(e, pose, robots, frames, rob, free="point", cell=cell)
            gv = closure(conf["generators"], "socp")
            solves += 1
            if gv.status != "closed" or gv.multipliers is None:
                return None, solves
            lam = gv.multipliers
            nc = len(gv.generators.cone_w) if gv.generators is not None else 0
            for j in act:
                q0, q1 = conf["index"][j][1]
                w = lam[3 * nc + q0: 3 * nc + q1]
                V = conf["verts"][j]
                if w.sum() > 0:
                    rob[j] = ((w @ V) / w.sum(), rob[j][1])
            for j in joints:
                k0, k1 = conf["cone_index"][j]
                w = np.maximum(lam[3 * k0: 3 * k1: 3], 0.0)
                V = conf["verts"][j]
                if w.sum() > 0:
                    rob[j] = ((w @ V) / w.sum(), None)
        return None, solves

    def climb(self, e: int, pose, robots: list, frames: list, rob: list,
              iters: int = _CLIMB_ITERS):
        """Closure by a local search that maximises the margin over the configuration, from
        ``pose`` with the robots at ``rob``: the conic program's signed optimum N·t* (negative
        while every balance needs some generator to pull) is differentiated through its
        multipliers λ and the dual y of its balance equations (d t*/dθ = −y·∂(Gλ)/∂θ, the
        envelope theorem): a turn δ of the object (the environment's forces and gravity, fixed in
        the world, turn by −δ in the object frame; δ kept in the tangent space of the contact
        formation's orientation constraints), a robot point moved in its face, an actuator's axis
        turned in its cone.  Each iteration takes one step along the normalised gradient (radians,
        units of L and of μ alike; its length grows ×1.5 after a gain and shrinks ÷3 otherwise,
        up to ``iters`` steps), the turned pose settled onto the contacts (a turn into another
        solid is not taken), and keeps it if the optimum rises.  Every candidate is an explicit
        configuration and a closed verdict is the plain closure test's, so the search can only
        miss a closure, never invent one.  Returns ((verdict, configuration) or None, solves)."""
        from .ecf import settle_poses
        from .scene import alignments
        from .so3 import rotvec_matrix

        ms = self.ms
        cf = ms.pcf_list[int(ms.ecf_pcf[e])]
        if not self.usable(e, pose):
            return None, 0
        W, D = alignments(ms.ctx, cf)
        solves = 0
        rob = list(rob)
        conf = self.configuration(e, pose, robots, frames, rob)
        v = closure(conf["generators"], "socp")
        solves += 1
        alpha = _CLIMB_STEP
        for _ in range(iters):
            if v.status == "closed":
                break
            if v.dual is None or v.balance is None:
                return None, solves
            grad = self._margin_gradient(e, pose, robots, frames, rob, conf, v, W, D)
            size = float(np.sqrt(sum(float(x @ x) for x in grad)))
            if not size > 0:
                return None, solves
            grad = [x / size for x in grad]
            turn = grad[0]
            p = pose
            if turn @ turn > 0:  # a turn that would hit another solid is not taken
                R = pose.rotation @ rotvec_matrix((alpha * turn)[None])[0]
                p = settle_poses(ms.ctx, cf, R[None], pose.translation[None], clear=False)[0]
            better = False
            if p is not None and self.usable(e, p):
                moved = [self._robot_step(rs, fr, r, grad[1 + 2 * j], grad[2 + 2 * j], alpha)
                         for j, (rs, fr, r) in enumerate(zip(robots, frames, rob))]
                cand = self.configuration(e, p, robots, frames, moved)
                cv = closure(cand["generators"], "socp")
                solves += 1
                if _slack(cv) > _slack(v):
                    v, conf, pose, rob, better = cv, cand, p, moved, True
            if better:
                alpha = min(2 * _CLIMB_STEP, 1.5 * alpha)
            else:
                alpha /= 3
                if alpha < _CLIMB_STEP / 100:
                    break
        self.climbed = max(self.climbed, _slack(v))
        if v.status != "closed":
            return None, solves
        if self.st.method != "socp":  # the closed verdict is the configured test's
            v = closure(conf["generators"], self.st.method, self.st.pyramid)
            solves += 1
            if v.status != "closed":
                return None, solves
        return (v, conf), solves

    def _margin_gradient(self, e: int, pose, robots: list, frames: list, rob: list, conf: dict,
                         v: Verdict, W: list, D: list) -> list[FloatArray]:
        """The gradient of the signed optimum of :meth:`climb` at ``conf``: [turn δ (object
        frame, rad), then per robot (point step in its face's 2-D frame, in units of L; axis
        step in units of μ)].  Contact points on environment features (an environment vertex
        on an object face) are taken as fixed: the gradient only steers, the candidates are
        evaluated exactly."""
        from .wrenches import cross

        g = conf["generators"]
        lam = v.balance
        assert lam is not None and v.dual is not None
        y = len(g) * v.dual  # the dual is t*'s; the slack is N·t*
        yf, ym = y[:3], y[3:]
        L = self.L
        nc, nr = len(g.cone_w), len(g.rays)
        # every column's force at the balance: cones (nc,3) then rays (nr,3)
        Fc = (np.einsum("kij,kj->ki", np.array(g.cone_w)[:, :3], lam[:3 * nc].reshape(nc, 3))
              if nc else np.zeros((0, 3)))
        Fr = (np.array(g.rays)[:, :3] * lam[3 * nc:3 * nc + nr, None]) if nr else np.zeros((0, 3))
        contacts = self._env_entry(e, pose)[1]  # read only: no copy of the generators
        cone_pts: list = []
        ray_pts: list = []
        for _, pts, _, _, kind in contacts:
            (cone_pts if kind == "cone" else ray_pts).extend(np.asarray(pts, float))
        ray_pts.append(np.zeros(3))  # gravity, at the centre of mass
        ke, re = len(cone_pts), len(ray_pts)
        F = np.concatenate([Fc[:ke], Fr[:re]])
        P = np.array(cone_pts + ray_pts)
        # Σ over the world-fixed forces of y_f × f + ((y_m × p) × f) / L
        Y = np.broadcast_to(ym, P.shape)
        turn = -(cross(np.broadcast_to(yf, F.shape), F) + cross(cross(Y, P), F) / L).sum(axis=0)
        if W:  # keep the orientation constraints: project onto their tangent space
            J = np.cross(np.array(D), (pose.rotation.T @ np.array(W).T).T)
            _, sv, Vt = np.linalg.svd(J)
            Nb = Vt[int((sv > 1e-9 * max(1.0, sv[0])).sum()):]
            turn = Nb.T @ (Nb @ turn)
        out = [turn]
        starts = [conf["index"][j] for j in range(len(robots))]
        ends = starts[1:] + [(nc, (nr, nr))]
        for j, (rs, fr) in enumerate(zip(robots, frames)):
            (c0, (r0, _)), (c1, (r1, _)) = starts[j], ends[j]
            if fr is None:
                out += [np.zeros(2), np.zeros(2)]
                continue
            f = Fc[c0:c1].sum(axis=0) + Fr[r0:r1].sum(axis=0)
            gp = -np.cross(f, ym)  # d t*/d(point / L)
            out.append(np.array([gp @ fr.t1, gp @ fr.t2]))
            p, ab = rob[j]
            if rs.model == "actuator-line" and r1 - r0 == 1:
                a, b = (0.0, 0.0) if ab is None else (float(ab[0]), float(ab[1]))
                u = g.rays[r0][:3]
                w = fr.n + rs.mu * (a * fr.t1 + b * fr.t2)
                Pm = (np.eye(3) - np.outer(u, u)) / np.linalg.norm(w)
                lr = lam[3 * nc + r0]
                out.append(np.array([-lr * (yf @ du + ym @ np.cross(p, du) / L)
                                     for du in (Pm @ (rs.mu * fr.t1), Pm @ (rs.mu * fr.t2))]))
            else:
                out.append(np.zeros(2))
        return out

    def _robot_step(self, rs, fr, r: tuple, gp: FloatArray, gab: FloatArray, a: float) -> tuple:
        """Robot placement ``r`` moved by ``a`` along (point step ``gp``, axis step ``gab``):
        the point stopped at its face's polygon shrunk 2 % towards the centroid, the axis
        parameters kept inside the disc of radius 0.95."""
        p, ab = r
        if fr is None:
            return r
        A, b = self._face_halfplanes(fr)
        q0 = np.array([(p - fr.c) @ fr.t1, (p - fr.c) @ fr.t2])
        d = a * self.L * gp
        ad = A @ d
        room = b - A @ q0
        hit = ad > 0
        s = float(min(1.0, (np.maximum(room[hit], 0.0) / ad[hit]).min())) if hit.any() else 1.0
        q = q0 + s * d
        p = fr.c + q[0] * fr.t1 + q[1] * fr.t2
        if ab is not None:
            ab = np.asarray(ab, float) + a * gab
            rad = float(np.hypot(ab[0], ab[1]))
            if rad > 0.95:
                ab = ab * 0.95 / rad
        return (p, ab)

    def _face_halfplanes(self, fr) -> tuple[FloatArray, FloatArray]:
        """The face polygon of ``fr`` shrunk 2 % towards its centroid as half-planes A q <= b."""
        key = ("halfplanes", id(fr))
        got = self._robot_cache.get(key)
        if got is None:
            c2 = _centroid2(fr.poly)[0]
            P2 = c2 + 0.98 * (fr.poly - c2)
            d = np.roll(P2, -1, axis=0) - P2
            A = np.stack([d[:, 1], -d[:, 0]], 1)  # outward for a counter-clockwise polygon
            if (A @ c2 - (A * P2).sum(axis=1) > 0).any():
                A = -A
            got = self._robot_cache[key] = (A, (A * P2).sum(axis=1), fr)  # fr: keeps id valid
        return got[0], got[1]

    def pose_with_up(self, e: int, u: FloatArray, yaw: float = 0.0):
        """A pose of ECF ``e``'s primitive CF whose up vector Rᵀe_z is (after projection onto
        the CF's orientation constraints) near ``u``: the witness pose with the nearest up
        vector, turned by the smallest rotation that takes its up vector to ``u``, settled onto
        the contacts (:func:`gclosure.ecf.settle_poses`) and slid to centre the contacts.
        ``yaw`` turns it about the vertical first (the up vector does not change; the normals of
        walls seen from the object do)."""
        return next(iter(self._settle_first(e, [self._up_candidates(e, u, yaw)])))

    def pose_with_frame(self, e: int, u: FloatArray, w: FloatArray):
        """A pose of ECF ``e``'s primitive CF whose up vector is near ``u`` and whose yaw
        reference (the outer model's wall, seen from the object) is near ``w``: the rotation
        taking (u, w', u × w') to (e_z, h, e_z × h), with w' the part of w perpendicular to u and
        h the reference wall's world normal, settled onto the contacts.  None when no pose is
        found or there is no yaw reference."""
        return next(iter(self._settle_first(e, [self._frame_candidates(e, u, w)])))

    def _up_candidates(self, e: int, u: FloatArray, yaw: float) -> list:
        """The unsettled (R, t0) of :meth:`pose_with_up`, nearest witness first."""
        from scipy.spatial.transform import Rotation

        out = []
        Z = Rotation.from_rotvec([0.0, 0.0, yaw]).as_matrix()
        for w in self._near_witnesses(e, u)[1]:
            uw = w.rotation[2]
            ax = np.cross(u, uw)
            s, c = np.linalg.norm(ax), float(np.clip(u @ uw, -1, 1))
            if s > 1e-12:
                Q = Rotation.from_rotvec(ax / s * np.arctan2(s, c)).as_matrix()
            elif c > 0:
                Q = np.eye(3)
            else:  # antipodal: a half turn about any axis perpendicular to u
                perp = tangents(u)[0]
                Q = Rotation.from_rotvec(np.pi * perp).as_matrix()
            out.append((Z @ w.rotation @ Q, Z @ w.translation))
        return out

    def _frame_candidates(self, e: int, u: FloatArray, w: FloatArray) -> list:
        """The unsettled (R, t0) of :meth:`pose_with_frame`, nearest witness first."""
        _, model, _ = self._cover_of(e)
        if model.yaw is None:
            return []
        h = np.asarray(model.pcs[model.ref][3], float)
        u = np.asarray(u, float) / np.linalg.norm(u)
        w = np.asarray(w, float) - (np.asarray(w, float) @ u) * u
        if np.linalg.norm(w) < 1e-9:
            return []
        w /= np.linalg.norm(w)
        B_obj = np.column_stack([u, w, np.cross(u, w)])
        B_world = np.column_stack([[0.0, 0.0, 1.0], h, np.cross([0.0, 0.0, 1.0], h)])
        R = B_world @ B_obj.T
        return [(R, wp.translation) for wp in self._near_witnesses(e, u)[1]]

    def _near_witnesses(self, e: int, u: FloatArray) -> tuple[Any, list]:
        """ECF ``e``'s primitive CF and its two witness poses whose up vectors are nearest u."""
        ms = self.ms
        pi = int(ms.ecf_pcf[e])
        poses = self.poses[pi]
        if not poses:
            return ms.pcf_list[pi], []
        ups = np.array([p.rotation[2] for p in poses])  # rows: Rᵀ e_z
        return ms.pcf_list[pi], [poses[int(i)] for i in np.argsort(-(ups @ u), kind="stable")[:2]]

    def _settle_first(self, e: int, groups: list[list]):
        """Per group of (R, t0) candidates, the first that settles onto ECF ``e``'s primitive CF
        (then slid to centre its contacts) or None: every candidate is settled in one batch, a
        pose is centred only when the caller asks for it (a generator, in group order)."""
        from .ecf import settle_poses

        ms = self.ms
        cf = ms.pcf_list[int(ms.ecf_pcf[e])]
        flat = [c for grp in groups for c in grp]
        got = (settle_poses(ms.ctx, cf, np.array([R for R, _ in flat]),
                            np.array([t for _, t in flat])) if flat else [])
        k = 0
        for grp in groups:
            pose = next((p for p in got[k: k + len(grp)] if p is not None), None)
            k += len(grp)
            yield (_centred(ms, cf, pose) if cf else pose) if pose is not None else None

    def configuration(self, e: int, pose, robots: list, frames: list, rob: list,
                      free: str | None = None, cell=None) -> dict:
        """The generators of ECF ``e`` at ``pose`` with robot j at point rob[j][0] (object frame,
        from the centre of mass) and, for an actuator, axis parameters rob[j][1] (a, b) in units
        of μ; None when the pose has no contacts to speak of."""
        ms = self.ms
        g, contacts = self.env_at(e, pose)
        placed = []
        index: dict = {}
        verts: dict = {}
        cone_index: dict = {}
        robot_src: list = []
        for j, rs in enumerate(robots):
            p, ab = rob[j]
            fr = frames[j]
            index[j] = (len(g.cone_w), (len(g.rays), len(g.rays)))
            if fr is not None:
                n = fr.n
                t1, t2 = fr.t1, fr.t2  # tangents(fr.n), as the frame computed them
            else:
                prim = ms.sc.obj.primitive(rs.prim)
                n = -ms.sc.obj.face_normals[sorted(prim.faces)].sum(axis=0)
                n = n / np.linalg.norm(n)
                t1, t2 = tangents(n)
            axis = None
            if rs.model == "actuator-line":
                a, b = (0.0, 0.0) if ab is None else (float(ab[0]), float(ab[1]))
                r = float(np.hypot(a, b))
                if r > 0.95:
                    a, b = a * 0.95 / r, b * 0.95 / r
                u1, u2 = (fr.t1, fr.t2) if fr is not None else (t1, t2)
                axis = n + rs.mu * (a * u1 + b * u2)
                axis = axis / np.linalg.norm(axis)
            if free == "axis" and axis is not None and fr is not None:
                g.add_cone(p, n, 0.95 * rs.mu, self.L)
            elif (free == "point" and fr is not None and rs.model == "universal-joint"
                  and rs.mu > 0):
                P2 = fr.clip(cell.points[j]) if cell is not None else fr.poly
                c2 = _centroid2(P2)
                V = fr.to3(c2 + 0.9 * (P2 - c2))
                k0 = len(g.cone_w)
                for v in V:
                    g.add_cone(v, n, rs.mu, self.L)
                cone_index[j] = (k0, len(g.cone_w))
                verts[j] = V
            elif free == "point" and axis is not None and fr is not None:
                P2 = fr.clip(cell.points[j]) if cell is not None else fr.poly
                c2 = _centroid2(P2)
                V = fr.to3(c2 + 0.9 * (P2 - c2))
                q0 = len(g.rays)
                for v in V:
                    g.add_ray(v, axis, self.L)
                index[j] = (len(g.cone_w), (q0, len(g.rays)))
                verts[j] = V
            else:
                src = _robot_sources(rs.model, rs.mu, rs.pad, np.asarray(p, float), n, t1, t2, axis)
                _add_sources(g, src, self.L)
                robot_src += [(f"robot {rs.prim}", *x) for x in src]
            placed.append((rs.prim, np.asarray(p, float), n, axis))
        sources = _env_sources(contacts, pose) + robot_src if free is None else []
        return {"pose": pose, "generators": g, "contacts": contacts, "robots": placed,
                "index": index, "cone_index": cone_index, "verts": verts, "sources": sources}

    def _certify_ecf(self, e: int, cls, closed, undet, how: dict | None = None) -> dict:
        """The certified verdict of every class of ECF ``e``, one class at a time, smallest
        first: a class with a closed sub-class is closed (more generators at the same
        configuration); otherwise its structured samples, the counting certificate, the random
        search, branch and bound (not for a class above an undetermined sub-class) and the
        longer search, in that order, until one decides.  Taking
        the classes one by one (not sample by sample, as the sampled filter does) lets a class
        the search closes close its super-classes before their samples are solved.  ``how`` (if
        given) records what decided each class: ("sample", s, verdict), ("by", class),
        ("config", configuration, verdict) or ("cover", certified cells)."""
        how = {} if how is None else how
        CV = self.CV
        size = CV.sum(axis=1)
        todo = [int(c) for c in cls]
        todo.sort(key=lambda c: (size[c], c))
        pool: list = []
        out = {"solves": 0, "implied": 0, "cells": 0, "reused": 0, "unresolved": 0.0}
        # the structured samples this ECF can use: (s, environment generators)
        envs: list[tuple[int, Generators]] = []
        for s in range(self.st.samples):
            env = self.env_generators(e, s)
            if env is None:
                break
            if not self._skip_sample(e, s):
                envs.append((s, env))
        closed_here: list[int] = []
        undet_here: list[int] = []
        # (a pruned class would prune its sub-classes, but those are smaller: decided before)
        for c in todo:
            if closed_here:
                below = (CV[closed_here] <= CV[c]).all(axis=1)
                if below.any():
                    closed[e, c] = True
                    how[c] = ("by", closed_here[int(np.argmax(below))])
                    out["implied"] += 1
                    closed_here.append(c)
                    continue
            for s, env in envs:
                sv = closure(env.extend(self.robot_generators(c, s)), self.st.method,
                             self.st.pyramid)
                out["solves"] += 1
                if sv.status == "closed":
                    closed[e, c] = True
                    # the verdict's multipliers (not its generators): certificates need no
                    # second solve
                    how[c] = ("sample", s, Verdict(sv.status, sv.margin, sv.reason,
                                                   sv.multipliers))
                    break
            if closed[e, c]:
                closed_here.append(c)
                continue
            # the cheap certificates first (counting, and the separating wrenches of the ECF's
            # classes before, on every root cell; no conic program): most classes that are
            # not closed anywhere are decided here
            v = self.certify(e, c, pool, budget=_QUICK_CELLS if not pool else None, inner=0,
                             solve=False)
            if v.status == "not-closed":
                out["cells"] += v.cells  # else the full certify below counts them
                out["reused"] += v.reused
                how[c] = ("cover", v.certified)
                continue
            found, n = self.random_search(e, c)
            out["solves"] += n
            if found is not None:
                closed[e, c] = True
                closed_here.append(c)
                how[c] = ("config", found[1], found[0])
                continue
            # climbs that stalled at an optimum of zero (every balance they met leaves some
            # generator idle, however the configuration moves) are not worth a longer search
            stalled = abs(self.climbed) < MARGIN_TOL
            if undet_here and (CV[undet_here] <= CV[c]).all(axis=1).any():
                # a cover of this class would give one of its undetermined sub-class (separating
                # more generators separates fewer), whose own branch and bound found none: only
                # the longer search below is tried, and the cover counts as wholly unresolved
                v = ModeVerdict(Status.UNDETERMINED, 0.0, "an undetermined sub-class", None, None,
                                0, 0, 0, [], 1.0, 0.0)
            else:
                v = self.certify(e, c, pool)
            out["solves"] += v.solves
            out["cells"] += v.cells
            out["reused"] += v.reused
            if v.status == "undetermined" and not stalled:
                # the cover is not resolved: look further, among more poses of the ECF
                found, n = self.random_search(e, c, self.st.pool, 4 * self.st.pool)
                out["solves"] += n
                if found is not None:
                    closed[e, c] = True
                    closed_here.append(c)
                    how[c] = ("config", found[1], found[0])
                    continue
            if v.status == "closed":
                closed[e, c] = True
                closed_here.append(c)
                how[c] = ("config", v.config, v.verdict)
            elif v.status == "not-closed":
                how[c] = ("cover", v.certified)
            else:
                undet[e, c] = True
                undet_here.append(c)
                out["unresolved"] += v.unresolved
        return out

    def check(self, e: int, c: int) -> tuple[Verdict, int]:
        """The verdict of one mode class: the first closed sample's, else the best reason."""
        last = Verdict(Status.NOT_CLOSED, 0.0, "no sample")
        und = None
        for s in range(self.st.samples):
            env = self.env_generators(e, s)
            if env is None:
                return Verdict(Status.UNDETERMINED, 0.0, "no configuration of this ECF"), s
            if self._skip_sample(e, s):
                continue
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
    witnesses tend to sit at the edges of their cells, e.g. a box half over the step edge.
    One pose of :func:`_centred_many`."""
    return _centred_many(ms, cf, [pose], iters)[0]


def _centred_many(ms, cf, poses: list, iters: int = 6) -> list:
    """:func:`_centred` of each pose: per round, the slide of every pose still moving is
    computed pose by pose and the slid poses are checked in batches (step 1, then ½ for those
    that fail, then ¼), so every pose takes the same steps as it would alone."""
    from .scene import Pose, contact_planes_many, pose_cf_many
    from .wrenches import env_contacts

    ctx = ms.ctx
    thr = 1e-6 * ms.sc.obj.scale
    out = list(poses)
    moving: list[tuple[int, FloatArray, FloatArray]] = []  # (index, R, Q)
    if not poses:
        return out
    Rs = np.array([p.rotation for p in poses])
    # the orientation stays: so do the contact planes
    for i, (R, U, good) in enumerate(zip(Rs, *contact_planes_many(ctx, Rs, cf)[::2])):
        if good:
            moving.append((i, R, np.linalg.qr(np.asarray(U).T)[0]))
    for _ in range(iters):
        steps = []
        for i, R, Q in moving:
            cts = env_contacts(ctx, cf, out[i], all_points=True)
            pts = np.concatenate([c.points for c in cts]) if cts else np.zeros((0, 3))
            if not len(pts):
                continue
            d = R @ pts.mean(axis=0)  # contact centroid relative to the centre of mass (world)
            d = d - Q @ (Q.T @ d)  # keep every contact plane
            if np.linalg.norm(d) >= thr:
                steps.append((i, R, Q, out[i].translation, d))
        moved = []
        for a in (1.0, 0.5, 0.25):
            cands = [Pose.of(R, t + a * d) for _, R, _, t, d in steps]
            left = []
            for st, cand, got in zip(steps, cands, pose_cf_many(ctx, cands)):
                if got == cf:
                    out[st[0]] = cand
                    moved.append(st[:3])
                else:
                    left.append(st)
            steps = left
        moving = sorted(moved, key=lambda m: m[0])
    return out


def _robot_sources(model: str, mu: float, pad, p: FloatArray, n: FloatArray, e1, e2,
                   axis) -> list[tuple[FloatArray, FloatArray, float, str]]:
    """One robot's generator sources (point, normal or ray direction, μ, kind): a six-axis pad's
    four corners (edges ``e1``, ``e2`` in the face) with friction cones, a universal joint's
    cone at ``p``, an actuator's ray along ``axis``."""
    kind = "cone" if mu > 0 else "ray"
    if model == "six-axis":
        return [(p + sa * pad[0] / 2 * e1 + sb * pad[1] / 2 * e2, n, float(mu), kind)
                for sa in (-1, 1) for sb in (-1, 1)]
    if model == "universal-joint":
        return [(p, n, float(mu), kind)]
    return [(p, axis, float(mu), "ray")]


def _add_sources(g: Generators, sources: list, L: float) -> None:
    for p, d, mu, kind in sources:
        if kind == "cone":
            g.add_cone(p, d, mu, L)
        else:
            g.add_ray(p, d, L)


def _env_sources(contacts: list, pose) -> list:
    """The sources of env_at's generators in their order: per contact point a cone or a ray
    about the contact normal, then gravity (a ray −u at the centre of mass)."""
    out = []
    for label, pts, normal, mu, kind in contacts:
        out += [(label, np.asarray(p, float), np.asarray(normal, float), mu, kind) for p in pts]
    out.append(("gravity", np.zeros(3), pose.rotation.T @ np.array([0.0, 0.0, -1.0]), 0.0, "ray"))
    return out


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
