"""Independent brute-force oracle for tier 1 (method.md §4, §5, §10; paper §3.3, Eqs. 1-13).

It uses only already-tested inputs of the package — the scenario loader, the ECF enumerator (its
ECF list and witness poses) and the CF/PC value types for canonical strings — and none of the
code under test (robot contact formations, wrenches, tier 1, mode counting).  Everything else is
written here from the definitions, as literally as possible.

What is computed, for the half-space scenarios ``floor-box`` and ``corner-small``
------------------------------------------------------------------------------------
* **RCFs**: every labelled assignment of each robot to "no contact" or to one of its type's
  allowed object primitives (``ac`` for an active, ``ps`` for a passive robot, either for a
  switchable one), with at most ``max_per_primitive`` robots of one type on one primitive.  The
  empty RCF counts.
* **Combinations**: (ECF, RCF) pairs over every ECF of ``enumerate_ecfs(...).ecfs()`` (the empty
  ECF included) such that no robot touches an object primitive that is the object side of an
  environment PC whose environment primitive is a face (face–face, edge–face, vertex–face).
* **Tier 1** (paper Eqs. 12-13), for every accessible combination and every sampled
  configuration::

      dim W^ps = rank[E, Pc] + rank[E, Pk] - rank[E, Pc, Pk]
      dim W^ac = rank[g, Ac] + rank[g, Ak] - rank[g, Ac, Ak]

  E: environment contact wrenches; Pc/Ac: contact wrenches of passive/active robots; Pk/Ak:
  kinematic wrenches of passive/active robots; g: the gravity wrench.  Each of the two dimensions
  is maximised separately over ``samples`` configurations; the combination is a mode iff
  ``max dim W^ps + max dim W^ac >= 7`` (Eq. 5).
* **All-pairs transitions**: C(combinations, 2).

Conventions
-----------
* Everything is expressed in the **object frame**.  A wrench of force f at point p is
  ``(f, (p - c) x f / scale)`` with c the centre of mass and ``scale`` the object's largest
  extent (so that force and torque rows are comparable: forces are unit vectors, torque rows are
  at most ~1).
* **Rank tolerance**: a singular value counts iff it exceeds ``RANK_TOL = 1e-8`` (absolute; the
  columns are O(1) by the scaling above).  Generic configurations give singular values of order
  1e-3 or more, numerically aligned ones (witness-pose round-off) of order 1e-12 or less.
* **Environment contacts** (paper Fig. 7), from a witness pose (R, t) of the ECF's primitive CF
  (sample s uses witness s mod #witnesses; every witness used is checked: exactly the primitive's
  vertices lie on the plane, no vertex below it): the contact points are the object primitive's
  vertices (vertex: 1, edge: its 2 ends, face: all its vertices — same span as 3 non-collinear
  ones); the normal is ``R^T a`` (a: the half-space's outward unit normal); static: normal and two
  orthogonal tangents per point, dynamic: the normal only.
* **Robots**: for each (sample, robot label, primitive) one configuration is drawn with its own
  deterministic generator (so different robots get different points).  Point: a Dirichlet(1,…,1)
  convex combination of the primitive's vertices.  Contact normal n: the inward face normal on a
  face; on an edge or vertex, minus a random positive combination of its adjacent faces' outward
  normals (normalised).  Contact basis: n and two tangents at p (robot contacts are static).
  Kinematic basis: ``actuator-line``: one force along u = n + r·d at p (d a random unit tangent,
  r uniform in [0, mu)); ``universal-joint``: the unit forces x, y, z at p; ``six-axis``: the six
  unit wrenches.
* **Gravity**: the force ``R^T (0, 0, -1)`` at the centre of mass; for the empty ECF R is a
  random rotation per sample.

The dimensions of W^ps depend only on (ECF, the passive robots' assignment) and of W^ac only on
(ECF, the active robots' assignment), so they are memoised per ECF on those sub-assignments; the
result is the same as evaluating every labelled combination separately.
"""

from __future__ import annotations

import functools
import itertools
import math
import zlib
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

import gclosure
from gclosure.contacts import CF, PC

__all__ = [
    "RANK_TOL",
    "SCENARIOS",
    "brute_force_counts",
    "brute_force_modes",
    "brute_force_table",
    "dim_ac",
    "dim_ps",
    "env_contact_wrenches",
    "gravity_wrench",
    "labelled_rcfs",
    "point_contact_forces",
    "rank",
    "robot_config",
    "wrenches",
]

RANK_TOL = 1e-8
SCENARIOS = ("floor-box", "corner-small")
_ROLE_STATES = {"active": ("ac",), "passive": ("ps",), "switchable": ("ac", "ps")}


# ---------------------------------------------------------------------------------- linear algebra
def rank(M: np.ndarray) -> int:
    """Number of singular values of M above RANK_TOL (0 for a matrix without columns)."""
    M = np.asarray(M, float)
    if M.size == 0:
        return 0
    return int((np.linalg.svd(M, compute_uv=False) > RANK_TOL).sum())


def _cat(*blocks: np.ndarray) -> np.ndarray:
    return np.concatenate([np.asarray(b, float).reshape(6, -1) for b in blocks], axis=1)


def _eq12(base: np.ndarray, C: np.ndarray, K: np.ndarray) -> int:
    """rank[base, C] + rank[base, K] - rank[base, C, K] (paper Eqs. 12 and 13)."""
    return rank(_cat(base, C)) + rank(_cat(base, K)) - rank(_cat(base, C, K))


def dim_ps(E: np.ndarray, Pc: np.ndarray, Pk: np.ndarray) -> int:
    """dim W^ps by Eq. 12: E environment wrenches, Pc/Pk passive robots' contact/kinematic."""
    return _eq12(E, Pc, Pk)


def dim_ac(g: np.ndarray, Ac: np.ndarray, Ak: np.ndarray) -> int:
    """dim W^ac by Eq. 13: g gravity wrench, Ac/Ak active robots' contact/kinematic."""
    return _eq12(g, Ac, Ak)


def wrenches(points: np.ndarray, forces: np.ndarray, com: np.ndarray, scale: float) -> np.ndarray:
    """6xN matrix of the wrenches (f, (p - com) x f / scale) (paper Eq. 1)."""
    P = np.asarray(points, float).reshape(-1, 3)
    F = np.asarray(forces, float).reshape(-1, 3)
    tau = np.cross(P - np.asarray(com, float), F) / scale
    return np.concatenate([F, tau], axis=1).T


def _tangents(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = n / np.linalg.norm(n)
    a = np.eye(3)[int(np.argmin(np.abs(n)))]
    t1 = np.cross(n, a)
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


def point_contact_forces(p: np.ndarray, n: np.ndarray, static: bool
                         ) -> tuple[np.ndarray, np.ndarray]:
    """(points, forces) of one point contact: the normal, plus two tangents when static (Eq. 2)."""
    n = np.asarray(n, float) / np.linalg.norm(n)
    if not static:
        return np.asarray(p, float)[None], n[None]
    t1, t2 = _tangents(n)
    return np.repeat(np.asarray(p, float)[None], 3, axis=0), np.stack([n, t1, t2])


def _batched_rank(mats: list[np.ndarray]) -> np.ndarray:
    """Ranks of several 6xk matrices (zero columns padded: they do not change the rank)."""
    width = max(m.shape[1] for m in mats)
    if width == 0:
        return np.zeros(len(mats), int)
    S = np.zeros((len(mats), 6, width))
    for i, m in enumerate(mats):
        S[i, :, : m.shape[1]] = m
    sv = np.linalg.svd(S, compute_uv=False)
    return (sv > RANK_TOL).sum(axis=1)


def _batched_eq12(triples: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> np.ndarray:
    mats = []
    for base, C, K in triples:
        mats += [_cat(base, C), _cat(base, K), _cat(base, C, K)]
    r = _batched_rank(mats).reshape(-1, 3)
    return r[:, 0] + r[:, 1] - r[:, 2]


# ---------------------------------------------------------------------------------- randomness
def _rng(seed: int, *key: object) -> np.random.Generator:
    """A generator that depends only on the seed and the key (not on iteration order)."""
    return np.random.default_rng([int(seed), zlib.crc32(repr(key).encode())])


# ---------------------------------------------------------------------------------- scene pieces
def _check_halfspaces(sc) -> None:
    for s in sc.env.solids:
        assert np.asarray(s.A).shape[0] == 1, (
            f"{sc.name}: oracle_tier1 handles half-space environments only ({s.name})")


def env_contact_wrenches(obj, env, ecf: CF, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """6xN environment contact wrenches of ECF ``ecf`` at pose (R, t), in the object frame.
    Checks that the pose puts exactly the object primitive's vertices on each contact plane."""
    V = np.asarray(obj.vertices, float)
    W = V @ R.T + t
    tol = 1e-7 * obj.scale
    pts, frc = [], []
    for pc in ecf:
        feat = env.feature(pc.other)
        assert feat.kind == "face", f"{pc}: only object-primitive-on-face contacts are handled"
        S = env.solids[feat.solid]
        a, b = np.asarray(S.A, float)[0], float(np.asarray(S.b, float)[0])
        h = W @ a - b                       # >= 0 outside the solid
        assert h.min() > -tol, f"{ecf}: witness pose penetrates {pc.other} by {-h.min():g}"
        prim = obj.primitives[pc.obj]
        on = frozenset(int(i) for i in np.flatnonzero(np.abs(h) <= tol))
        assert on == prim.vertices, (
            f"{ecf}: witness pose puts vertices {sorted(on)} on {pc.other}, "
            f"not those of {pc.obj} {sorted(prim.vertices)}")
        n = R.T @ a                          # force on the object, object frame
        for i in sorted(prim.vertices):
            p, f = point_contact_forces(V[i], n, static=(pc.state == "st"))
            pts.append(p)
            frc.append(f)
    if not pts:
        return np.zeros((6, 0))
    return wrenches(np.concatenate(pts), np.concatenate(frc), obj.center_of_mass, obj.scale)


def gravity_wrench(obj, R: np.ndarray) -> np.ndarray:
    """6x1: the weight (direction R^T (0,0,-1)) at the centre of mass, in the object frame."""
    g = R.T @ np.array([0.0, 0.0, -1.0])
    return wrenches(obj.center_of_mass, g, obj.center_of_mass, obj.scale)


@dataclass(frozen=True)
class RobotConfig:
    point: np.ndarray
    normal: np.ndarray
    contact: np.ndarray      # 6x3
    kinematic: np.ndarray    # 6xk


def robot_config(obj, prim_label: str, model: str, mu: float, rng: np.random.Generator
                 ) -> RobotConfig:
    """A random configuration of a robot touching object primitive ``prim_label``."""
    prim = obj.primitives[prim_label]
    V = np.asarray(obj.vertices, float)[sorted(prim.vertices)]
    w = rng.dirichlet(np.ones(len(V))) if len(V) > 1 else np.ones(1)
    p = w @ V
    N = np.asarray(obj.face_normals, float)[sorted(prim.faces)]
    if prim.kind == "face":
        n = -N[0]
    else:
        n = -(rng.uniform(0.05, 1.0, size=len(N)) @ N)
    n = n / np.linalg.norm(n)
    P, F = point_contact_forces(p, n, static=True)
    contact = wrenches(P, F, obj.center_of_mass, obj.scale)
    if model == "actuator-line":
        d = rng.normal(size=3)
        d -= (d @ n) * n
        d /= np.linalg.norm(d)
        u = n + mu * rng.uniform(0.0, 1.0) * d
        kin = wrenches(p, u / np.linalg.norm(u), obj.center_of_mass, obj.scale)
    elif model == "universal-joint":
        kin = wrenches(np.repeat(p[None], 3, axis=0), np.eye(3), obj.center_of_mass, obj.scale)
    elif model == "six-axis":
        kin = np.eye(6)
    else:
        raise ValueError(f"unknown kinematic model {model!r}")
    return RobotConfig(p, n, contact, kin)


# ---------------------------------------------------------------------------------- RCFs
def labelled_rcfs(sc) -> list[tuple[tuple[str, str, str], ...]]:
    """Every labelled RCF as a tuple of (robot label, object primitive, state), robots without
    contact omitted; the empty RCF included."""
    robots = [(lab, rt) for rt in sc.robot_types for lab in rt.labels]
    options = []
    for lab, rt in robots:
        opts: list = [None]
        for prim in rt.primitives:
            for st in _ROLE_STATES[rt.role]:
                opts.append((lab, prim, st))
        options.append(opts)
    out = []
    for combo in itertools.product(*options):
        used: dict[tuple[str, str], int] = {}
        ok = True
        for (_lab, rt), c in zip(robots, combo):
            if c is None:
                continue
            k = (rt.name, c[1])
            used[k] = used.get(k, 0) + 1
            if used[k] > rt.max_per_primitive:
                ok = False
                break
        if ok:
            out.append(tuple(c for c in combo if c is not None))
    return out


def _rcf_string(rcf: tuple[tuple[str, str, str], ...]) -> str:
    return str(CF(PC(prim, lab, st) for lab, prim, st in rcf))


# ---------------------------------------------------------------------------------- the oracle
@functools.cache
def _scenario(name: str):
    assert name in SCENARIOS, f"oracle_tier1 is written for {SCENARIOS}, not {name!r}"
    sc = gclosure.load_scenario(name)
    _check_halfspaces(sc)
    en = gclosure.enumerate_ecfs(sc.obj, sc.env)
    return sc, en


@functools.cache
def _table(name: str, samples: int, seed: int) -> tuple[int, dict[tuple[str, str], tuple[int, int]]]:
    sc, en = _scenario(name)
    obj, env = sc.obj, sc.env
    types = {lab: rt for rt in sc.robot_types for lab in rt.labels}
    rcfs = labelled_rcfs(sc)

    # robot configurations: one per (sample, robot, primitive), independent of the ECF
    conf: dict[tuple[int, str, str], RobotConfig] = {}
    for s in range(samples):
        for lab, rt in types.items():
            for prim in rt.primitives:
                conf[s, lab, prim] = robot_config(obj, prim, rt.model, rt.mu,
                                                  _rng(seed, "robot", s, lab, prim))

    blocks: dict[tuple[tuple, int], tuple[np.ndarray, np.ndarray]] = {}

    def robot_blocks(sub: tuple, s: int) -> tuple[np.ndarray, np.ndarray]:
        # independent of the ECF: built once per (robots, sample), not once per ECF
        got = blocks.get((sub, s))
        if got is None:
            C = [conf[s, lab, prim].contact for lab, prim in sub]
            K = [conf[s, lab, prim].kinematic for lab, prim in sub]
            got = blocks[sub, s] = (_cat(*C) if C else np.zeros((6, 0)),
                                    _cat(*K) if K else np.zeros((6, 0)))
        return got

    table: dict[tuple[str, str], tuple[int, int]] = {}
    for ecf in en.ecfs():
        # poses for the samples
        if ecf:
            wit = en.witnesses[ecf.primitive()]
            poses = [(wit[s % len(wit)].rotation, wit[s % len(wit)].translation)
                     for s in range(samples)]
        else:
            poses = [(Rotation.random(random_state=_rng(seed, "free", s)).as_matrix(), np.zeros(3))
                     for s in range(samples)]
        E = [env_contact_wrenches(obj, env, ecf, R, t) for R, t in poses]
        G = [gravity_wrench(obj, R) for R, _ in poses]
        blocked = {pc.obj for pc in ecf if env.feature(pc.other).kind == "face"}

        acc = [r for r in rcfs if not any(prim in blocked for _, prim, _ in r)]
        ps_keys = sorted({tuple((lab, prim) for lab, prim, st in r if st == "ps") for r in acc})
        ac_keys = sorted({tuple((lab, prim) for lab, prim, st in r if st == "ac") for r in acc})

        def maxdims(keys: list, base: list[np.ndarray]) -> dict:
            triples = []
            for k in keys:
                for s in range(samples):
                    triples.append((base[s], *robot_blocks(k, s)))
            d = _batched_eq12(triples).reshape(len(keys), samples).max(axis=1)
            return {k: int(v) for k, v in zip(keys, d)}

        dps = maxdims(ps_keys, E)
        dac = maxdims(ac_keys, G)
        es = str(ecf)
        for r in acc:
            kp = tuple((lab, prim) for lab, prim, st in r if st == "ps")
            ka = tuple((lab, prim) for lab, prim, st in r if st == "ac")
            table[es, _rcf_string(r)] = (dps[kp], dac[ka])
    return len(rcfs), table


def brute_force_table(scenario_name: str, samples: int = 6, seed: int = 0
                      ) -> dict[tuple[str, str], tuple[int, int]]:
    """(str(ECF), str(RCF)) -> (max dim W^ps, max dim W^ac) for every accessible combination."""
    return dict(_table(scenario_name, samples, seed)[1])


def brute_force_modes(scenario_name: str, samples: int = 6, seed: int = 0) -> set[tuple[str, str]]:
    """The tier-1 modes: (str(ECF), str(RCF)) with max dim W^ps + max dim W^ac >= 7."""
    return {k for k, (a, b) in _table(scenario_name, samples, seed)[1].items() if a + b >= 7}


def brute_force_counts(scenario_name: str, samples: int = 6, seed: int = 0) -> dict[str, int]:
    """rcfs, combinations, modes_tier1 and transitions_all_pairs by explicit enumeration."""
    n_rcf, table = _table(scenario_name, samples, seed)
    comb = len(table)
    return {
        "rcfs": n_rcf,
        "combinations": comb,
        "modes_tier1": sum(1 for a, b in table.values() if a + b >= 7),
        "transitions_all_pairs": math.comb(comb, 2),
    }
