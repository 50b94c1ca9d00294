"""Tier 1: the paper's necessary dimension test (Eq. 5) and the mode space (method.md §5, §10).

A combination of an ECF and an RCF is a **mode** when it passes accessibility and

    dim W^ps + dim W^ac >= 7,

with (Eqs. 12–13, the dimension theorem applied to Eqs. 6–11)

    dim W^ps = rank[E, Pc] + rank[E, Pk] − rank[E, Pc, Pk]
    dim W^ac = rank[g, Ac] + rank[g, Ak] − rank[g, Ac, Ak]

E: environment contact bases; Pc, Ac: contact bases of the passive / active robots; Pk, Ak:
their kinematic bases; g: gravity.  Each dimension is the maximum over ``samples`` sampled
configurations (witness poses of the ECF, robot points inside their primitives, actuator axes
inside the friction cone).

Robots of one type are identical, so everything is evaluated per RCF *class* (see robots.py):
W^ps per (ECF, passive part of the class), W^ac per (primitive ECF, active part), and counts are
multiplied by the number of labelled RCFs in the class.  Nothing per labelled mode is stored.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from .contacts import CF, EMPTY, Mode
from .ecf import ECFEnumeration, EnumerationSettings, enumerate_ecfs
from .scene import Scene
from .guards import check_mode_space
from .errors import LabelError
from .robots import RCFClass, RobotClasses, Slot
from .model import Scenario, check_ecf, check_rcf
from .wrenches import RANK_TOL, env_contacts, point_bases, rank, robot_bases

__all__ = ["BLOCKING", "ModeSpace", "Tier1Settings"]

#: Environment PC types whose object primitive robots cannot reach (paper Fig. 5).
BLOCKING = frozenset({("face", "face"), ("edge", "face"), ("vertex", "face")})


@dataclass(frozen=True)
class Tier1Settings:
    """``samples`` configurations per class; the maximum dimension is reached by generic
    configurations, and tests/test_tier1.py shows 6 already reach it on every shipped scenario."""

    samples: int = 6
    seed: int = 0

    def __post_init__(self) -> None:
        from .errors import GClosureError, ResourceError

        if self.samples < 1:
            raise GClosureError(f"tier 1: samples must be >= 1, got {self.samples}")
        if self.samples > MAX_SAMPLES:
            raise ResourceError(f"samples = {self.samples} is above the limit of {MAX_SAMPLES} "
                                "configurations per mode class (tiers 1 and 2 take time linear in "
                                "it); use fewer samples")


#: configurations per mode class, at most (a guard: time and memory grow linearly in it)
MAX_SAMPLES = 10_000


class ModeSpace:
    """The mode space of a scenario after tier 1: is this a mode, its dimensions, iterate the
    modes lazily, count them exactly.

    Examples
    --------
    >>> from gclosure import load_scenario
    >>> ms = ModeSpace(load_scenario("floor-box"))
    >>> ms.counts()["modes_tier1"]
    690
    """

    def __init__(self, sc: Scenario, ecfs: ECFEnumeration | None = None,
                 settings: Tier1Settings | None = None,
                 ecf_settings: EnumerationSettings | None = None,
                 only: CF | None = None) -> None:
        """``only`` (a primitive CF) restricts tier 1 to the ECFs of that primitive CF: the
        others are then not modes, and :meth:`counts` refuses.  What ``gclosure check`` needs
        for one mode; each (ECF, class) it does evaluate gets the dimensions of the full mode
        space (the same samples)."""
        self.sc = sc
        self.only = only
        self.settings = settings or Tier1Settings()
        self.res = ecfs or enumerate_ecfs(sc.obj, sc.env, ecf_settings)
        self.ctx = Scene(sc.obj, sc.env)
        self.ecf_list: list[CF] = self.res.ecfs()
        check_mode_space(sc, len(self.ecf_list))
        self.robots = RobotClasses(sc)
        self.ecf_index = {e: i for i, e in enumerate(self.ecf_list)}
        self.pcf_list: list[CF] = [EMPTY, *self.res.primitive_cfs]
        pidx = {p: i for i, p in enumerate(self.pcf_list)}
        self.ecf_pcf = np.array([pidx[e.primitive()] for e in self.ecf_list])
        prims = sc.obj.labels()
        self.prim_index = {p: i for i, p in enumerate(prims)}
        # accessibility: object primitives each ECF blocks, primitives each class uses
        self.blocked = np.zeros((len(self.ecf_list), len(prims)), bool)
        for i, e in enumerate(self.ecf_list):
            for pc in e:
                kinds = (sc.obj.primitive(pc.obj).kind, sc.env.feature(pc.other).kind)
                if kinds in BLOCKING:
                    self.blocked[i, self.prim_index[pc.obj]] = True
        self.uses = np.zeros((len(self.robots), len(prims)), bool)
        for c, cls in enumerate(self.robots.classes):
            for p in cls.prims:
                self.uses[c, self.prim_index[p]] = True
        self.mult = np.array(self.robots.multiplicity, dtype=np.int64)
        # signatures of the passive and active parts
        self.psigs: list[tuple[tuple[Slot, int], ...]] = []
        self.asigs: list[tuple[tuple[Slot, int], ...]] = []
        pmap: dict = {}
        amap: dict = {}
        self.cls_psig = np.zeros(len(self.robots), dtype=np.int64)
        self.cls_asig = np.zeros(len(self.robots), dtype=np.int64)
        for c, cls in enumerate(self.robots.classes):
            ps, ac = cls.part("ps"), cls.part("ac")
            self.cls_psig[c] = pmap.setdefault(ps, len(pmap))
            self.cls_asig[c] = amap.setdefault(ac, len(amap))
        self.psigs = list(pmap)
        self.asigs = list(amap)
        self.has_active = np.array([cls.has_active() for cls in self.robots.classes])
        self._poses = self._pose_samples()
        self.dps = self._dim_ps()
        self.dac = self._dim_ac()

    # ------------------------------------------------------------------ sampling
    def _pose_samples(self) -> list[list]:
        S = self.settings.samples
        rng = np.random.default_rng([self.settings.seed, 1])
        out = []
        for pcf in self.pcf_list:
            if not pcf:
                out.append([Rotation.random(random_state=rng).as_matrix() for _ in range(S)])
            else:
                w = self.res.witnesses[pcf]
                out.append([w[s % len(w)] for s in range(S)])
        return out

    def _robot_rows(self, sig: tuple[tuple[Slot, int], ...], s: int, tag: int
                    ) -> tuple[np.ndarray, np.ndarray]:
        """Contact and kinematic bases of the robots of one class part, in sample ``s``."""
        rng = np.random.default_rng([self.settings.seed, tag, s])
        L = self.sc.obj.scale
        C, K = [np.zeros((0, 6))], [np.zeros((0, 6))]
        for slot, k in sig:
            rt = self.sc.robot_types[slot.type]
            for _ in range(k):
                c, kin = robot_bases(self.sc.obj, rt.model, slot.prim, rt.mu, rt.pad, rng, L)
                C.append(c)
                K.append(kin)
        return np.concatenate(C), np.concatenate(K)

    def _dim_ps(self) -> np.ndarray:
        """dim W^ps for every (ECF, passive part), maximised over the samples."""
        S = self.settings.samples
        L = self.sc.obj.scale
        nE = len(self.ecf_list)
        out = np.zeros((nE, len(self.psigs)), dtype=np.int64)
        # environment bases per (primitive CF, sample), static/dynamic per PC
        geo: dict[tuple[int, int], list] = {}
        for i, pcf in enumerate(self.pcf_list):
            if self.only is not None and pcf != self.only:
                continue
            for s in range(S):
                geo[(i, s)] = env_contacts(self.ctx, pcf, self._poses[i][s]) if pcf else []
        rows_P = [[self._robot_rows(sig, s, 1000 + j) for s in range(S)]
                  for j, sig in enumerate(self.psigs)]
        for e, ecf in enumerate(self.ecf_list):
            pi = int(self.ecf_pcf[e])
            if self.only is not None and self.pcf_list[pi] != self.only:
                continue  # zero: not a mode
            order = self.pcf_list[pi].sorted()
            state = {pc.primitive(): pc.state for pc in ecf}
            Es = []
            for s in range(S):
                parts = [np.zeros((0, 6))]
                for pc, g in zip(order, geo[(pi, s)]):
                    parts.append(point_bases(g.points, g.normal, state[pc] == "st", L))
                Es.append(np.concatenate(parts))
            for j in range(len(self.psigs)):
                best = 0
                for s in range(S):
                    Pc, Pk = rows_P[j][s]
                    E = Es[s]
                    d = (int(rank(np.vstack([E, Pc]))) + int(rank(np.vstack([E, Pk])))
                         - int(rank(np.vstack([E, Pc, Pk]))))
                    best = max(best, d)
                out[e, j] = best
        return out

    def _dim_ac(self) -> np.ndarray:
        """dim W^ac for every (primitive ECF, active part), maximised over the samples.  Gravity
        is a pure force through the centre of mass; its direction in the object frame comes from
        the ECF's pose sample, so rank[g, M] = rank M + [g ∉ row space of M]."""
        S = self.settings.samples
        nP = len(self.pcf_list)
        G = np.zeros((nP, S, 6))
        for i in range(nP):
            for s in range(S):
                p = self._poses[i][s]
                R = p if isinstance(p, np.ndarray) else p.rotation
                G[i, s, :3] = R.T @ np.array([0.0, 0.0, -1.0])
        out = np.zeros((nP, len(self.asigs)), dtype=np.int64)
        for j, sig in enumerate(self.asigs):
            best = np.zeros(nP, dtype=np.int64)
            for s in range(S):
                Ac, Ak = self._robot_rows(sig, s, 2000 + j)
                d = np.zeros(nP, dtype=np.int64)
                for M, sign in ((Ac, 1), (Ak, 1), (np.vstack([Ac, Ak]), -1)):
                    d += sign * _rank_with(M, G[:, s])
                best = np.maximum(best, d)
            out[:, j] = best
        return out

    # ------------------------------------------------------------------ queries
    def ecf_id(self, ecf: CF) -> int:
        """The index of an ECF in ``ecf_list``; LabelError (located) when it is not one."""
        try:
            return self.ecf_index[ecf]
        except KeyError:
            check_ecf(self.sc, ecf, "ecf")
            raise LabelError(f"{ecf} is not a geometrically valid contact formation of this "
                             "object in this environment") from None

    def class_id(self, rcf: CF) -> int:
        """The index of a labelled RCF's class in ``robots``; LabelError when it is not an RCF
        of this scenario."""
        check_rcf(self.sc, rcf, "rcf")
        return self.robots.index[self.robots.class_of(rcf)]

    def accessible(self, ecf: CF, rcf: CF) -> bool:
        e, c = self.ecf_id(ecf), self.class_id(rcf)
        return not (self.blocked[e] & self.uses[c]).any()

    def dims(self, ecf: CF, rcf: CF) -> tuple[int, int]:
        """(dim W^ps, dim W^ac) of a combination (maximised over the samples)."""
        e, c = self.ecf_id(ecf), self.class_id(rcf)
        return int(self.dps[e, self.cls_psig[c]]), int(self.dac[self.ecf_pcf[e], self.cls_asig[c]])

    def is_mode(self, mode: Mode) -> bool:
        e, c = self.ecf_id(mode.ecf), self.class_id(mode.rcf)
        return bool(self.mode_mask(e)[c])

    def access_mask(self, e: int) -> NDArray[np.bool_]:
        """Per RCF class: does it pass accessibility with ECF ``e``."""
        return ~(self.uses & self.blocked[e]).any(axis=1)

    def mode_mask(self, e: int) -> NDArray[np.bool_]:
        """Per RCF class: is (ECF ``e``, class) a mode (accessibility and tier 1)."""
        d = self.dps[e, self.cls_psig] + self.dac[self.ecf_pcf[e], self.cls_asig]
        return self.access_mask(e) & (d >= 7)

    def mode_classes(self) -> Iterator[tuple[CF, RCFClass, int]]:
        """(ECF, RCF class, number of labelled modes) of every class that passes tier 1."""
        for e, ecf in enumerate(self.ecf_list):
            for c in np.flatnonzero(self.mode_mask(e)):
                yield ecf, self.robots.classes[c], int(self.mult[c])

    def modes(self) -> Iterator[Mode]:
        """Every labelled mode, lazily, in a deterministic order."""
        for ecf, cls, _ in self.mode_classes():
            for rcf in self.robots.expand(cls):
                yield Mode(ecf, rcf)

    def counts(self) -> dict[str, int]:
        """The exact figures of method.md §10 that tier 1 determines."""
        if self.only is not None:
            raise ValueError("counts() of a mode space restricted to one primitive CF")
        comb = 0
        modes = 0
        for e in range(len(self.ecf_list)):
            comb += int(self.mult[self.access_mask(e)].sum())
            modes += int(self.mult[self.mode_mask(e)].sum())
        return {
            "rcfs": self.robots.total_rcfs(),
            "combinations": comb,
            "modes_tier1": modes,
            "transitions_all_pairs": comb * (comb - 1) // 2,
        }


def _rank_with(M: np.ndarray, g: np.ndarray) -> NDArray[np.int64]:
    """rank of [g_i; M] for every row g_i of ``g`` (n,6) at once."""
    if len(M) == 0:
        return (np.linalg.norm(g, axis=1) > RANK_TOL).astype(np.int64)
    _, s, Vt = np.linalg.svd(M, full_matrices=False)
    r = int((s > RANK_TOL).sum())
    Q = Vt[:r]
    resid = g - (g @ Q.T) @ Q
    return r + (np.linalg.norm(resid, axis=1) > RANK_TOL).astype(np.int64)
