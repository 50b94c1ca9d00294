"""Gravity closure at one configuration (method.md §6): generators, the conic program, verdicts.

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
the same, well-interior share.  Verdicts (:class:`Status`), each re-checked in numpy:

* ``closed``: t* > MARGIN_TOL, the returned multipliers satisfy the equations (residual) and the
  strict cone inequalities, and the rank is 6;
* ``not-closed``: a **separating wrench** y ≠ 0 with y·w ≤ 0 for every generator w (every
  force inside every cone), re-checked by :func:`separates`.  It comes from the rank (a left
  null vector of the generator matrix), from the solver's dual vector at t* ≈ 0 or from its
  primal-infeasibility certificate.  The same y is what certifies a whole cell of
  configurations in :mod:`gclosure.cover`;
* ``undetermined``: anything else (solver trouble, a certificate that does not check out).

Clarabel's statuses map to verdicts by :data:`SOLVER_STATUS` and nothing else.

Soundness: ``not-closed`` from the exact cones (``socp``) or from the *outer* pyramid (``lp``:
inradius μ, containing the cone); ``closed`` from ``lp`` uses the *inner* pyramid (circumradius
μ, inside the cone).  Between the two the LP verdict is undetermined.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from .tolerances import TOL
from .wrenches import RANK_TOL, cross, rnorm, tangents, vnorm, wrench

__all__ = ["SOLVER_STATUS", "Generators", "Status", "Verdict", "closure", "closure_cvxpy",
           "separates", "support"]

FloatArray = NDArray[np.float64]

#: Normalised strict-interiority slack below which a configuration does not count as closed.
MARGIN_TOL = TOL.closure_margin
#: Largest equation residual (per unit of Σ f_n) accepted for a "closed" certificate.
RESID_TOL = TOL.closure_residual


class Status(enum.StrEnum):
    """A tier-2 verdict.  A ``str`` enum: ``Status.CLOSED == "closed"``."""

    CLOSED = "closed"
    NOT_CLOSED = "not-closed"
    UNDETERMINED = "undetermined"


#: What each Clarabel status can mean for the verdict.  ``Solved`` is decided by the re-checked
#: primal (closed) or dual (not closed) certificate; ``PrimalInfeasible`` by the re-checked
#: infeasibility certificate; every other status (iteration or time limits, numerical trouble,
#: "almost" solved) is undetermined — solver trouble is never a "no".
SOLVER_STATUS: dict[str, Status | None] = {
    "Solved": None,
    "PrimalInfeasible": None,
    "DualInfeasible": Status.UNDETERMINED,
    "AlmostSolved": Status.UNDETERMINED,
    "AlmostPrimalInfeasible": Status.UNDETERMINED,
    "AlmostDualInfeasible": Status.UNDETERMINED,
    "MaxIterations": Status.UNDETERMINED,
    "MaxTime": Status.UNDETERMINED,
    "NumericalError": Status.UNDETERMINED,
    "InsufficientProgress": Status.UNDETERMINED,
    "CallbackTerminated": Status.UNDETERMINED,
    "Unsolved": Status.UNDETERMINED,
}


@dataclass
class Generators:
    """The generators of one configuration, object frame (wrenches as in wrenches.py)."""

    cone_w: list[FloatArray] = field(default_factory=list)  # (6,3): normal, t1, t2 wrenches
    cone_mu: list[float] = field(default_factory=list)
    rays: list[FloatArray] = field(default_factory=list)    # (6,)

    def add_cone(self, p: FloatArray, n: FloatArray, mu: float, L: float) -> None:
        n = n / vnorm(n)
        if mu <= 0:
            self.add_ray(p, n, L)
            return
        t1, t2 = tangents(n)
        self.cone_w.append(wrench(p, np.stack([n, t1, t2]), L).T)  # columns: normal, t1, t2
        self.cone_mu.append(float(mu))

    def add_ray(self, p: FloatArray, u: FloatArray, L: float) -> None:
        self.rays.append(wrench(p, u / vnorm(u), L))

    def add_cones(self, P: FloatArray, N: FloatArray, mu: float, L: float) -> None:
        """A friction cone of ``mu`` at every pair (point of ``P``, normal of ``N``), points
        major — the same generators as add_cone in a loop, built at once."""
        P, N = np.asarray(P, float).reshape(-1, 3), np.asarray(N, float).reshape(-1, 3)
        if mu <= 0:
            self.add_rays(P, N, L)
            return
        N = N / rnorm(N, keepdims=True)
        t1, t2 = tangents(N)
        pp = np.repeat(P, len(N), axis=0)
        F = np.stack([np.tile(N, (len(P), 1)), np.tile(t1, (len(P), 1)), np.tile(t2, (len(P), 1))], 2)
        W = np.concatenate([F, cross(pp[:, :, None].transpose(0, 2, 1), F.transpose(0, 2, 1))
                            .transpose(0, 2, 1) / L], axis=1)        # (k,6,3)
        self.cone_w.extend(W)
        self.cone_mu.extend([float(mu)] * len(W))

    def add_rays(self, P: FloatArray, U: FloatArray, L: float) -> None:
        """A ray at every pair (point of ``P``, direction of ``U``), points major."""
        P, U = np.asarray(P, float).reshape(-1, 3), np.asarray(U, float).reshape(-1, 3)
        U = U / rnorm(U, keepdims=True)
        pp = np.repeat(P, len(U), axis=0)
        uu = np.tile(U, (len(P), 1))
        self.rays.extend(wrench(pp, uu, L))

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
    """The verdict of one configuration, with its certificate."""

    status: Status
    margin: float        # normalised margin N·t* (0 unless closed)
    reason: str
    #: for ``closed``: the multipliers (per cone f_n, f_t1, f_t2, then per ray), re-checkable
    multipliers: FloatArray | None = field(default=None, repr=False, compare=False)
    #: for ``not-closed``: the separating wrench y (y·w <= 0 for every generator w)
    certificate: FloatArray | None = field(default=None, repr=False, compare=False)
    #: the generators the verdict is about (what render draws)
    generators: Generators | None = field(default=None, repr=False, compare=False)
    #: the program's optimum N·t*, signed (negative: every balance needs some generator to pull
    #: by that much), and its dual on the balance equations; NaN / None when the program was
    #: not solved (the rank test decided, or solver trouble).  What :meth:`Tier2.climb` climbs;
    #: never a verdict by itself.
    slack: float = field(default=float("nan"), compare=False)
    dual: FloatArray | None = field(default=None, repr=False, compare=False)
    #: the program's primal multipliers at that optimum (any status; ``multipliers`` is the
    #: re-checked certificate of a closed verdict)
    balance: FloatArray | None = field(default=None, repr=False, compare=False)


# ---------------------------------------------------------------------------- problem shapes


class _Shape:
    """One Clarabel solver for ``nc`` cones and ``nr`` rays; only matrix values change."""

    def __init__(self, nc: int, nr: int, method: str, k: int) -> None:
        import clarabel  # here, not at import: gclosure.verify re-checks without the solver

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
        self.solver: Any = None

    def solve(self, gens: Generators, mu_scale: float, G: FloatArray | None = None
              ) -> tuple[Any, FloatArray]:
        vals = self.vals.copy()
        G = gens.matrix() if G is None else G
        vals[self.g_pos] = G.T.reshape(-1)  # column by column, rows 0..5
        for i, mu in enumerate(gens.cone_mu):
            for p in self.mu_pos[i]:
                vals[p] = -mu * mu_scale
        data = vals[self.perm]
        if self.solver is None:
            import clarabel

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
    """The gravity-closure verdict of one configuration (see the module docstring).  The verdict
    carries ``gens``; ``not-closed`` verdicts carry their separating wrench when one re-checks."""
    v = _closure(gens, method, pyramid)
    return Verdict(v.status, v.margin, v.reason, v.multipliers, v.certificate, gens, v.slack,
                   v.dual, v.balance)


def _closure(gens: Generators, method: str, pyramid: int) -> Verdict:
    G = gens.matrix()  # built once: the rank test, the program and the re-check share it
    sv = np.linalg.svd(G, compute_uv=False) if G.shape[1] >= 6 else np.zeros(0)
    if len(sv) < 6 or int(np.count_nonzero(sv > RANK_TOL)) < 6:  # numpy's matrix_rank, tol=RANK_TOL
        return Verdict(Status.NOT_CLOSED, 0.0, "the generators span fewer than 6 dimensions",
                       certificate=_null_wrench(gens))
    v = _closed_verdict(gens, method, pyramid, G)
    if v.status == Status.CLOSED:
        smin = float(sv[5])
        if smin <= TOL.closure_rank:
            return Verdict(Status.UNDETERMINED, 0.0, "a strictly interior balance, but the "
                           f"generators are nearly rank-deficient (σ₆ = {smin:.2g})")
    return v


def _closed_verdict(gens: Generators, method: str, pyramid: int, G: FloatArray) -> Verdict:
    if method == "socp":
        return _solve(gens, "socp", pyramid, 1.0, "exact cones", G)
    if method != "lp":
        raise ValueError(f"unknown tier-2 method {method!r} (socp or lp)")
    inner = _solve(gens, "lp", pyramid, math.cos(math.pi / pyramid), "inner pyramid", G)
    if inner.status == "closed":
        return inner
    outer = _solve(gens, "lp", pyramid, 1.0, "outer pyramid", G)
    if outer.status == "not-closed":
        return outer
    return Verdict(Status.UNDETERMINED, 0.0, f"inner pyramid: {inner.reason}; outer pyramid: "
                   f"{outer.reason}")


def _null_wrench(gens: Generators) -> FloatArray:
    """A unit wrench orthogonal to every generator (the generators span fewer than 6 dims)."""
    G = gens.matrix()
    if G.shape[1] == 0:
        return np.eye(6)[0]
    U, _, _ = np.linalg.svd(G)
    return U[:, -1].copy()


def support(gens: Generators, Y: FloatArray, G: FloatArray | None = None) -> FloatArray:
    """max over every generator w of y·w for each row y of ``Y`` (k,6), forces normalised to
    unit normal component: for a friction cone with wrench columns (normal, t1, t2) and μ that is
    y·w_n + μ ‖(y·w_t1, y·w_t2)‖; for a ray y·w.  ``y`` separates (certifies that the generators
    do not positively span R^6) iff y ≠ 0 and this is <= 0.  ``G``: ``gens.matrix()`` if the
    caller has it already."""
    Y = np.atleast_2d(Y)
    P = Y @ (gens.matrix() if G is None else G)          # (k, 3·nc + nr): y·w for every column
    nc = len(gens.cone_w)
    out = np.full(len(Y), -np.inf)
    if nc:
        C = P[:, :3 * nc].reshape(len(Y), nc, 3)
        s = C[..., 0] + np.asarray(gens.cone_mu) * rnorm(C[..., 1:])
        out = np.maximum(out, s.max(axis=1))
    if P.shape[1] > 3 * nc:
        out = np.maximum(out, P[:, 3 * nc:].max(axis=1))
    return out


def separates(gens: Generators, Y: FloatArray, tol: float | None = None,
              G: FloatArray | None = None) -> NDArray[np.bool_]:
    """Which rows y of ``Y`` are separating wrenches of ``gens``: ‖y‖ = 1 (rows are normalised
    here) and y·w <= ``tol`` (default ``TOL.separation``) for every generator w.  ``G``:
    ``gens.matrix()`` if the caller has it already."""
    Y = np.atleast_2d(np.asarray(Y, float))
    n = rnorm(Y)
    ok = n > 0
    Yn = Y / np.where(ok, n, 1.0)[:, None]
    return ok & (support(gens, Yn, G) <= (TOL.separation if tol is None else tol))


def _separating(gens: Generators, z: FloatArray, G: FloatArray) -> FloatArray | None:
    """The solver's multipliers of the balance rows, of either sign, if they separate (on the
    generator matrix ``G`` the program was built from)."""
    if not np.isfinite(z[:6]).all() or vnorm(z[:6]) == 0:
        return None
    y = z[:6] / vnorm(z[:6])
    ok = separates(gens, np.stack([y, -y]), G=G)
    if ok[0]:
        return y
    if ok[1]:
        return -y
    return None


def _solve(gens: Generators, method: str, k: int, mu_scale: float, what: str,
           G: FloatArray) -> Verdict:
    nc, nr = len(gens.cone_w), len(gens.rays)
    shape = _shape(nc, nr, method, k)
    try:
        sol, data = shape.solve(gens, mu_scale, G)
    except Exception as exc:  # a solver failure is never a verdict
        return Verdict(Status.UNDETERMINED, 0.0, f"{what}: solver error {type(exc).__name__}")
    status = str(sol.status)
    x = np.asarray(sol.x)
    z = np.asarray(sol.z)
    N = nc + nr
    table = SOLVER_STATUS.get(status, Status.UNDETERMINED)
    if table is not None:
        return Verdict(table, 0.0, f"{what}: solver status {status}")
    # a separating wrench of the program's cones (exact, or the outer pyramid, which contains
    # the cone) separates the cones: it is re-checked against the exact cones
    sep = method == "socp" or mu_scale >= 1
    if status == "Solved":
        t = float(x[-1])
        slack: dict[str, Any] = (dict(slack=t * N, dual=z[:6].copy(), balance=x[:-1].copy())
                                 if np.isfinite(z[:6]).all() and np.isfinite(x).all() else {})
        if t > MARGIN_TOL / N:
            ok, m = _check_primal(gens, x, mu_scale, method, k, G)
            if ok and m > MARGIN_TOL:
                return Verdict(Status.CLOSED, float(m), f"{what}: strictly interior balance, "
                               f"margin {m:.3g}", x[:-1].copy(), **slack)
            return Verdict(Status.UNDETERMINED, 0.0, f"{what}: the multipliers do not re-check",
                           **slack)
        y = _separating(gens, z, G) if sep else None
        why = None
        if y is not None:
            why = "(separating wrench)"
        else:
            bound = _check_dual(shape, data, z)
            if bound is not None and bound * N <= MARGIN_TOL:
                why = f"(dual bound {bound * N:.2g})"
        if why is not None:
            return Verdict(Status.NOT_CLOSED, 0.0, f"{what}: no strictly interior balance {why}",
                           certificate=y, **slack)
        return Verdict(Status.UNDETERMINED, 0.0, f"{what}: margin ~0 without a checked certificate",
                       **slack)
    # PrimalInfeasible
    if _check_infeasible(shape, data, z):
        y = _separating(gens, z, G) if sep else None
        return Verdict(Status.NOT_CLOSED, 0.0, f"{what}: no balance at all (infeasibility "
                       "certificate)", certificate=y)
    return Verdict(Status.UNDETERMINED, 0.0, f"{what}: infeasibility certificate does not check")


def _check_primal(gens: Generators, x: FloatArray, mu_scale: float, method: str, k: int,
                  G: FloatArray) -> tuple[bool, float]:
    nc, nr = len(gens.cone_w), len(gens.rays)
    lam = x[:-1]
    scale = sum(lam[3 * i] for i in range(nc)) + lam[3 * nc:].sum()
    if scale <= 0:
        return False, 0.0
    if vnorm(G @ lam) > RESID_TOL * scale:
        return False, 0.0
    slack = []
    for i in range(nc):
        fn, ft = lam[3 * i], lam[3 * i + 1:3 * i + 3]
        mu = gens.cone_mu[i] * mu_scale
        if method == "socp":
            slack.append(min(fn, mu * fn - vnorm(ft)))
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
            if c[0] < vnorm(c[1:]) - tol:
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
    expr: Any = 0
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


