"""Tier 2: sampled gravity closure with friction cones (method.md §6; not in the paper).

At one configuration the **generators** are: a friction cone per static environment contact
point (its feature's μ), the normal ray of a dynamic one, a friction cone at the point of a robot
whose kinematics pass forces through a joint (``universal-joint``; robot μ), the ray of an
``actuator-line`` robot along its axis, friction cones at the pad corners of a ``six-axis``
robot, and the gravity ray (a pure force through the centre of mass).  The configuration is
**gravity-closed** when the generators positively span R^6:

    rank [all generator wrenches] = 6   and   Σ_i G_i λ_i = 0 with every λ_i strictly inside
                                              its cone (rays: λ > 0; cones: f_n > 0, ‖f_t‖ < μ f_n).

The second condition is the conic program (one variable block per generator, and t)

    maximise t  s.t.  Σ G_i λ_i = 0,  Σ f_n + Σ λ_ray = 1,
                      λ_ray − t ≥ 0,  f_n − t ≥ 0,  (μ f_n − t, f_t) ∈ SOC(3)      (exact cones)
                      or  μ' f_n − d_j·f_t − t ≥ 0 for the k facet directions d_j   (pyramids)

solved with Clarabel's Python API directly (one solver per problem shape, matrix values updated
between solves).  The **margin** is N·t* ∈ (0, 1] (N generators): 1 means every generator carries
the same, well-interior share.  Verdicts, each re-checked in numpy:

* ``closed``: t* > MARGIN_TOL, the returned multipliers satisfy the equations (residual) and the
  strict cone inequalities, and the rank is 6;
* ``not-closed``: rank < 6 (SVD), or a dual certificate: a dual-feasible z bounding t ≤ bᵀz ≤
  MARGIN_TOL, or a primal-infeasibility certificate (Aᵀz = 0, bᵀz < 0, z in the dual cone);
* ``undetermined``: anything else (solver trouble, a certificate that does not check out).

Soundness: a mode is pruned only on ``not-closed`` from the exact cones (``socp``) or from the
*outer* pyramid (``lp``: inradius μ, containing the cone); ``closed`` from ``lp`` uses the
*inner* pyramid (circumradius μ, inside the cone).  Between the two the LP verdict is undetermined.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import clarabel
import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from .wrenches import RANK_TOL, tangents, wrench

__all__ = ["MARGIN_TOL", "Generators", "Verdict", "closure", "closure_cvxpy"]

FloatArray = NDArray[np.float64]

#: Normalised strict-interiority slack below which a configuration does not count as closed.
MARGIN_TOL = 1e-6
#: Largest equation residual (per unit of Σ f_n) accepted for a "closed" certificate.
RESID_TOL = 1e-7


@dataclass
class Generators:
    """The generators of one configuration, object frame (wrenches as in wrenches.py)."""

    cone_w: list[FloatArray] = field(default_factory=list)  # (6,3): normal, t1, t2 wrenches
    cone_mu: list[float] = field(default_factory=list)
    rays: list[FloatArray] = field(default_factory=list)    # (6,)

    def add_cone(self, p: FloatArray, n: FloatArray, mu: float, L: float) -> None:
        n = n / np.linalg.norm(n)
        if mu <= 0:
            self.add_ray(p, n, L)
            return
        t1, t2 = tangents(n)
        self.cone_w.append(np.stack([wrench(p, n, L), wrench(p, t1, L), wrench(p, t2, L)], 1))
        self.cone_mu.append(float(mu))

    def add_ray(self, p: FloatArray, u: FloatArray, L: float) -> None:
        self.rays.append(wrench(p, u / np.linalg.norm(u), L))

    def extend(self, other: Generators) -> Generators:
        return Generators(self.cone_w + other.cone_w, self.cone_mu + other.cone_mu,
                          self.rays + other.rays)

    def matrix(self) -> FloatArray:
        cols = [w for w in self.cone_w] + [r[:, None] for r in self.rays]
        return np.concatenate(cols, axis=1) if cols else np.zeros((6, 0))

    def __len__(self) -> int:
        return len(self.cone_w) + len(self.rays)


@dataclass(frozen=True)
class Verdict:
    status: str          # "closed" | "not-closed" | "undetermined"
    margin: float        # normalised margin N·t* (0 unless closed)
    reason: str
    #: for "closed": the multipliers (per cone f_n, f_t1, f_t2, then per ray), re-checkable
    multipliers: FloatArray | None = field(default=None, repr=False, compare=False)


# ---------------------------------------------------------------------------- problem shapes


class _Shape:
    """One Clarabel solver for ``nc`` cones and ``nr`` rays; only matrix values change."""

    def __init__(self, nc: int, nr: int, method: str, k: int) -> None:
        self.nc, self.nr, self.method, self.k = nc, nr, method, k
        nv = 3 * nc + nr + 1
        self.nv = nv
        t = nv - 1
        rows: list[int] = []
        cols: list[int] = []
        vals: list[float] = []

        def put(r: int, c: int, v: float) -> None:
            rows.append(r)
            cols.append(c)
            vals.append(v)

        var = [3 * i for i in range(nc)] + [3 * nc + j for j in range(nr)]
        # equality block: G λ (dense pattern; values filled per problem) and normalisation
        self.g_pos = []
        for i in range(nc):
            for c in range(3):
                for r in range(6):
                    self.g_pos.append(len(vals))
                    put(r, 3 * i + c, 0.0)
        for j in range(nr):
            for r in range(6):
                self.g_pos.append(len(vals))
                put(r, 3 * nc + j, 0.0)
        for v in var:
            put(6, v, 1.0)
        row = 7
        for v in var:  # λ − t >= 0 / f_n − t >= 0
            put(row, v, -1.0)
            put(row, t, 1.0)
            row += 1
        nn = nc + nr
        self.mu_pos: list[list[int]] = []
        cones = [clarabel.ZeroConeT(7)]
        if method == "socp":
            cones.append(clarabel.NonnegativeConeT(nn))
            for i in range(nc):
                self.mu_pos.append([len(vals)])
                put(row, 3 * i, 0.0)  # −μ
                put(row, t, 1.0)
                put(row + 1, 3 * i + 1, -1.0)
                put(row + 2, 3 * i + 2, -1.0)
                cones.append(clarabel.SecondOrderConeT(3))
                row += 3
        else:
            ang = 2 * np.pi * (np.arange(k) + 0.5) / k
            D = np.stack([np.cos(ang), np.sin(ang)], 1)
            pos = []
            for i in range(nc):
                mine = []
                for j in range(k):
                    mine.append(len(vals))
                    put(row, 3 * i, 0.0)  # −μ'
                    put(row, 3 * i + 1, float(D[j, 0]))
                    put(row, 3 * i + 2, float(D[j, 1]))
                    put(row, t, 1.0)
                    row += 1
                pos.append(mine)
            self.mu_pos = pos
            cones.append(clarabel.NonnegativeConeT(nn + k * nc))
        self.m = row
        self.vals = np.array(vals)
        coo = sparse.coo_matrix((np.arange(1, len(vals) + 1, dtype=float), (rows, cols)),
                                shape=(row, nv))
        A = coo.tocsc()
        self.perm = A.data.astype(np.int64) - 1
        self.A = A
        self.b = np.zeros(row)
        self.b[6] = 1.0
        self.q = np.zeros(nv)
        self.q[t] = -1.0
        self.cones = cones
        self.solver: clarabel.DefaultSolver | None = None

    def solve(self, gens: Generators, mu_scale: float) -> tuple[Any, FloatArray]:
        vals = self.vals.copy()
        G = gens.matrix()
        vals[self.g_pos] = G.T.reshape(-1)  # column by column, rows 0..5
        for i, mu in enumerate(gens.cone_mu):
            for p in self.mu_pos[i]:
                vals[p] = -mu * mu_scale
        data = vals[self.perm]
        if self.solver is None:
            A = self.A.copy()
            A.data = data
            st = clarabel.DefaultSettings()
            st.verbose = False
            st.presolve_enable = False
            st.input_sparse_dropzeros = False
            st.max_iter = 100
            st.equilibrate_enable = False  # no scaling kept from the first problem: history-free
            st.time_limit = SOLVE_TIME_LIMIT_S
            self.solver = clarabel.DefaultSolver(sparse.csc_matrix((self.nv, self.nv)), self.q,
                                                 A, self.b, self.cones, st)
        else:
            self.solver.update(A=data)
        return self.solver.solve(), data

    def At(self, data: FloatArray, z: FloatArray) -> FloatArray:
        """Aᵀz for the matrix values ``data`` (CSC order), without building a matrix."""
        A = self.A
        return np.add.reduceat(data * z[A.indices], A.indptr[:-1])


_SHAPES: dict[tuple[int, int, str, int], _Shape] = {}

#: Wall-clock limit of one conic program (solves take ~0.2 ms; one that runs out of time is
#: reported undetermined, and its mode class is kept)
SOLVE_TIME_LIMIT_S = 5.0


def _shape(nc: int, nr: int, method: str, k: int) -> _Shape:
    key = (nc, nr, method, k)
    s = _SHAPES.get(key)
    if s is None:
        s = _SHAPES[key] = _Shape(nc, nr, method, k)
    return s


# ---------------------------------------------------------------------------- the test


def closure(gens: Generators, method: str = "socp", pyramid: int = 8) -> Verdict:
    """The gravity-closure verdict of one configuration (see the module docstring)."""
    if 3 * len(gens.cone_w) + len(gens.rays) < 6:
        return Verdict("not-closed", 0.0, "the generators span fewer than 6 dimensions")
    if method == "socp":
        return _solve(gens, "socp", pyramid, 1.0, "exact cones")
    if method != "lp":
        raise ValueError(f"unknown tier-2 method {method!r} (socp or lp)")
    inner = _solve(gens, "lp", pyramid, math.cos(math.pi / pyramid), "inner pyramid")
    if inner.status == "closed":
        return inner
    outer = _solve(gens, "lp", pyramid, 1.0, "outer pyramid")
    if outer.status == "not-closed":
        return outer
    return Verdict("undetermined", 0.0, f"inner pyramid: {inner.reason}; outer pyramid: "
                   f"{outer.reason}")


def _solve(gens: Generators, method: str, k: int, mu_scale: float, what: str) -> Verdict:
    nc, nr = len(gens.cone_w), len(gens.rays)
    shape = _shape(nc, nr, method, k)
    try:
        sol, data = shape.solve(gens, mu_scale)
    except Exception as exc:  # a solver failure is never a verdict
        return Verdict("undetermined", 0.0, f"{what}: solver error {type(exc).__name__}")
    status = str(sol.status)
    x = np.asarray(sol.x)
    z = np.asarray(sol.z)
    N = nc + nr
    if status == "Solved":
        t = float(x[-1])
        if t > MARGIN_TOL / N:
            ok, m = _check_primal(gens, x, mu_scale, method, k)
            if ok and m > MARGIN_TOL:
                if np.linalg.matrix_rank(gens.matrix(), tol=RANK_TOL) < 6:
                    return Verdict("not-closed", 0.0, "balanced strictly inside the cones, but "
                                   "the generators span fewer than 6 dimensions")
                return Verdict("closed", float(m), f"{what}: strictly interior balance, "
                               f"margin {m:.3g}", x[:-1].copy())
            return Verdict("undetermined", 0.0, f"{what}: the multipliers do not re-check")
        bound = _check_dual(shape, data, z)
        if bound is not None and bound * N <= MARGIN_TOL:  # certified: no margin above the tol
            return Verdict("not-closed", 0.0, f"{what}: no strictly interior balance "
                           f"(dual bound {bound * N:.2g})")
        return Verdict("undetermined", 0.0, f"{what}: margin ~0 without a checked certificate")
    if status == "PrimalInfeasible":
        if _check_infeasible(shape, data, z):
            return Verdict("not-closed", 0.0, f"{what}: no balance at all (infeasibility "
                           "certificate)")
        return Verdict("undetermined", 0.0, f"{what}: infeasibility certificate does not check")
    return Verdict("undetermined", 0.0, f"{what}: solver status {status}")


def _check_primal(gens: Generators, x: FloatArray, mu_scale: float, method: str, k: int
                  ) -> tuple[bool, float]:
    nc, nr = len(gens.cone_w), len(gens.rays)
    G = gens.matrix()
    lam = x[:-1]
    scale = sum(lam[3 * i] for i in range(nc)) + lam[3 * nc:].sum()
    if scale <= 0:
        return False, 0.0
    if np.linalg.norm(G @ lam) > RESID_TOL * scale:
        return False, 0.0
    slack = []
    for i in range(nc):
        fn, ft = lam[3 * i], lam[3 * i + 1:3 * i + 3]
        mu = gens.cone_mu[i] * mu_scale
        if method == "socp":
            slack.append(min(fn, mu * fn - float(np.linalg.norm(ft))))
        else:
            ang = 2 * np.pi * (np.arange(k) + 0.5) / k
            D = np.stack([np.cos(ang), np.sin(ang)], 1)
            slack.append(min(fn, float((mu * fn - D @ ft).min())))
    slack += list(lam[3 * nc:])
    return True, float(min(slack)) / scale * (nc + nr)


def _check_dual(shape: _Shape, data: FloatArray, z: FloatArray) -> float | None:
    """bᵀz when z is dual feasible (Aᵀz + q = 0, z in the dual cone) within tolerance."""
    if not np.isfinite(z).all():
        return None
    r = shape.At(data, z) + shape.q
    if np.abs(r).max() > 1e-6 * max(1.0, np.abs(z).max()):
        return None
    if not _in_dual_cone(shape, z, 1e-9):
        return None
    # absorb the residual: the bound holds for the exact dual point up to |r|·|x| (|x| <= 1)
    return float(shape.b @ z) + float(np.abs(r).sum())


def _check_infeasible(shape: _Shape, data: FloatArray, z: FloatArray) -> bool:
    if not np.isfinite(z).all():
        return False
    bz = float(shape.b @ z)
    if bz >= 0:
        return False
    zs = z / -bz
    return bool(np.abs(shape.At(data, zs)).max() <= 1e-7 and _in_dual_cone(shape, zs, 1e-9))


def _in_dual_cone(shape: _Shape, z: FloatArray, tol: float) -> bool:
    nn = shape.nc + shape.nr
    if shape.method == "socp":
        if (z[7:7 + nn] < -tol).any():
            return False
        for i in range(shape.nc):
            c = z[7 + nn + 3 * i: 7 + nn + 3 * i + 3]
            if c[0] < np.linalg.norm(c[1:]) - tol:
                return False
        return True
    return bool((z[7:] >= -tol).all())


# ---------------------------------------------------------------------------- reference


def closure_cvxpy(gens: Generators, method: str = "socp", pyramid: int = 8,
                  mu_scale: float = 1.0) -> tuple[str, float]:
    """The same program written in cvxpy (the reference of the tests, not the hot path):
    returns (cvxpy status, normalised margin N·t*)."""
    import cvxpy as cp

    nc, nr = len(gens.cone_w), len(gens.rays)
    fn = cp.Variable(nc)
    ft = cp.Variable((nc, 2))
    lr = cp.Variable(nr)
    t = cp.Variable()
    expr = 0
    for i in range(nc):
        expr = expr + gens.cone_w[i][:, 0] * fn[i] + gens.cone_w[i][:, 1:] @ ft[i]
    for j in range(nr):
        expr = expr + gens.rays[j] * lr[j]
    cons = [expr == 0, cp.sum(fn) + cp.sum(lr) == 1, lr >= t, fn >= t]
    ang = 2 * np.pi * (np.arange(pyramid) + 0.5) / pyramid
    D = np.stack([np.cos(ang), np.sin(ang)], 1)
    for i in range(nc):
        mu = gens.cone_mu[i] * mu_scale
        if method == "socp":
            cons.append(cp.SOC(mu * fn[i] - t, ft[i]))
        else:
            cons.append(mu * fn[i] - D @ ft[i] >= t)
    prob = cp.Problem(cp.Maximize(t), cons)
    prob.solve(solver=cp.CLARABEL)
    val = float(t.value) * (nc + nr) if t.value is not None else 0.0
    return prob.status, val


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
