"""The mode graph (method.md §8–§10): transition rules, costs, exact transition counts.

Edges are undirected.  Two valid modes a = (E_a, R_a) and b = (E_b, R_b) are joined when exactly
one of these holds (^ strips the st/dn/ac/ps states):

* **1a** R_a = R_b, Ê_a ≠ Ê_b, {Ê_a, Ê_b} is a GCR edge, R_a holds an active PC, and
  dim W^ps < 6 in a or in b — an active robot drives the object into a neighbouring CF;
* **1b** R_a = R_b, E_a ≠ E_b, Ê_a = Ê_b — contacts start or stop sliding;
* **2a** E_a = E_b and R_a, R_b differ by one active PC — an active robot makes or breaks contact;
* **2b** E_a = E_b, R_a, R_b differ by one passive PC, both hold an active PC, and dim W^ps < 6
  in a or in b;
* **2c** E_a = E_b, R_a ≠ R_b, R̂_a = R̂_b — switchable robots change role only.

dim W^ps is the tier-1 value.  The graph is never materialised at scale.  Robots of one type are
interchangeable, so the engine works on *class states* (ECF, RCF class) with, per class edge, the
number of labelled neighbours a fixed labelled mode has in the other class:

* rule 1 joins (e1, c) and (e2, c): one labelled edge per labelled RCF of c;
* adding a robot of type t to slot s (2a/2b): from c, ``n_t − K_t(c)`` robots are free; back from
  c + s, the ``k_s`` robots on s can leave;
* 2c between c and c' with the same R̂: on each (type, primitive) the k robots there split into
  the active ones of c' in ``C(k, a')`` ways.

``neighbours(mode)`` gives the labelled edges of one mode on demand, and :meth:`to_networkx`
materialises a small scenario's graph with the same rules (refused above a size limit).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

import networkx as nx
import numpy as np
from numpy.typing import NDArray

from .contacts import CF, PC, Mode
from .errors import GClosureError, LabelError, ResourceError
from .gcr import gcr_graph
from .robots import RCFClass, Slot
from .tier1 import ModeSpace

__all__ = ["RULES", "Costs", "Edge", "ModeGraph"]

#: The transition rules, in the order of method.md §8.
RULES = ("1a", "1b", "2a", "2b", "2c")


@dataclass(frozen=True)
class Costs:
    """Integer cost of a step by rule (method.md §9).  The default charges 1 for a change of
    primitive state (a GCR step, a robot making or breaking contact) and 0 for isogenous steps
    (sliding starts or stops, a role changes)."""

    gcr: int = 1        # 1a
    isogenous: int = 0  # 1b
    active: int = 1     # 2a
    passive: int = 1    # 2b
    role: int = 0       # 2c

    def __post_init__(self) -> None:
        for k, v in self.as_dict().items():
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise GClosureError(f"costs.{k}: must be an integer >= 0, got {v!r}")

    @classmethod
    def from_mapping(cls, d: Mapping[str, object], where: str = "costs") -> Costs:
        names = {"1a": "gcr", "1b": "isogenous", "2a": "active", "2b": "passive", "2c": "role"}
        kw = {}
        for k, v in d.items():
            if k not in names:
                raise GClosureError(f"{where}.{k}: unknown rule; the rules are {', '.join(RULES)}")
            kw[names[k]] = v
        try:
            return cls(**kw)  # type: ignore[arg-type]
        except GClosureError as e:
            raise GClosureError(f"{where}.{str(e).split('.', 1)[1]}") from None

    def as_dict(self) -> dict[str, int]:
        return {"1a": self.gcr, "1b": self.isogenous, "2a": self.active, "2b": self.passive,
                "2c": self.role}

    def of(self, rule: str) -> int:
        return self.as_dict()[rule]


@dataclass(frozen=True)
class Edge:
    """A labelled transition out of a mode."""

    mode: Mode
    rule: str
    cost: int


@dataclass
class ClassEdges:
    """Directed class-state edges of the search graph (both directions listed)."""

    src: NDArray[np.int64]
    dst: NDArray[np.int64]
    rule: NDArray[np.int8]    # index into RULES
    mult: NDArray[np.int64]   # labelled neighbours in dst of one labelled mode of src


class ModeGraph:
    """The implicit mode graph over the tier-1 mode set of a :class:`ModeSpace`.

    ``keep`` optionally restricts the mode set further (a boolean (ECF, class) matrix: tier 2).

    Examples
    --------
    >>> from gclosure import load_scenario
    >>> from gclosure.tier1 import ModeSpace
    >>> mg = ModeGraph(ModeSpace(load_scenario("floor-box")))
    >>> mg.transitions()
    1740
    """

    def __init__(self, ms: ModeSpace, gcr: nx.Graph | None = None, costs: Costs | None = None,
                 seed: int = 0, keep: NDArray[np.bool_] | None = None) -> None:
        self.ms = ms
        self.costs = costs or Costs()
        self.gcr = gcr if gcr is not None else gcr_graph(ms.res, seed)
        nE, nC = len(ms.ecf_list), len(ms.robots)
        self.nE, self.nC = nE, nC
        M = np.zeros((nE, nC), bool)
        for e in range(nE):
            M[e] = ms.mode_mask(e)
        if keep is not None:
            M &= keep
        self.M = M
        #: dim W^ps < 6 per (ECF, class)
        self.low = ms.dps[:, ms.cls_psig] < 6
        self.has_active = ms.has_active
        self._memo: dict[Any, Any] = {}
        self._ecf_pairs()
        self._class_pairs()

    def memo(self, key: Any, build: Callable[[], Any]) -> Any:
        """``build()``, computed once per ``key`` for this graph (callers treat the value as
        read-only): how the search keeps its weighted graph between queries."""
        if key not in self._memo:
            self._memo[key] = build()
        return self._memo[key]

    # ------------------------------------------------------------------ structure
    def _ecf_pairs(self) -> None:
        """ECF pairs of rule 1: (e1, e2, 0 for 1a / 1 for 1b), e1 < e2."""
        ms = self.ms
        by_prim: dict[CF, list[int]] = {}
        for e, ecf in enumerate(ms.ecf_list):
            by_prim.setdefault(ecf.primitive(), []).append(e)
        pairs: list[tuple[int, int, int]] = []
        for group in by_prim.values():
            for e1, e2 in itertools.combinations(group, 2):
                pairs.append((e1, e2, 1))
        for P, Q in self.gcr.edges():
            for e1 in by_prim.get(P, []):
                for e2 in by_prim.get(Q, []):
                    pairs.append((min(e1, e2), max(e1, e2), 0))
        pairs.sort()
        arr = np.array(pairs, dtype=np.int64).reshape(-1, 3)
        self.e1, self.e2, self.ekind = arr[:, 0], arr[:, 1], arr[:, 2]
        self.ecf_adj: list[list[tuple[int, int]]] = [[] for _ in range(len(ms.ecf_list))]
        for a, b, k in pairs:
            self.ecf_adj[a].append((b, k))
            self.ecf_adj[b].append((a, k))

    def _class_pairs(self) -> None:
        """Class pairs of rule 2: (c1, c2, w12, w21, rule index), plus 2c self-pairs (c, w)."""
        rob = self.ms.robots
        types = rob.types
        rows: list[tuple[int, int, int, int, int]] = []
        for c, cls in enumerate(rob.classes):
            counts = dict(cls.counts)
            placed = [0] * len(types)
            for s, k in cls.counts:
                placed[s.type] += k
            for ti, rt in enumerate(types):
                if placed[ti] >= rt.count:
                    continue
                for p in rt.primitives:
                    for state in _states(rt.role):
                        s = Slot(ti, p, state)
                        new = dict(counts)
                        new[s] = new.get(s, 0) + 1
                        c2 = rob.index.get(RCFClass(tuple(sorted(new.items()))))
                        if c2 is None:
                            continue
                        rows.append((c, c2, rt.count - placed[ti], new[s],
                                     RULES.index("2a" if state == "ac" else "2b")))
        # 2c: same (type, primitive) occupancy, different roles
        hat: dict[tuple, list[int]] = {}
        for c, cls in enumerate(rob.classes):
            hat.setdefault(_hat(cls), []).append(c)
        self_pairs: list[tuple[int, int]] = []
        for group in hat.values():
            for c in group:
                w = _role_ways(rob.classes[c], rob.classes[c]) - 1
                if w:
                    self_pairs.append((c, w))
            for c1, c2 in itertools.combinations(group, 2):
                rows.append((c1, c2, _role_ways(rob.classes[c1], rob.classes[c2]),
                             _role_ways(rob.classes[c2], rob.classes[c1]), RULES.index("2c")))
        arr = np.array(rows, dtype=np.int64).reshape(-1, 5)
        self.c1, self.c2, self.w12, self.w21, self.ckind = (arr[:, i] for i in range(5))
        sp = np.array(self_pairs, dtype=np.int64).reshape(-1, 2)
        self.self_c, self.self_w = sp[:, 0], sp[:, 1]

    # ------------------------------------------------------------------ validity masks
    def _rule1_mask(self, sel: slice | NDArray[np.int64]) -> NDArray[np.bool_]:
        """(pairs, classes): which classes carry an edge for each selected ECF pair."""
        e1, e2, k = self.e1[sel], self.e2[sel], self.ekind[sel]
        both = self.M[e1] & self.M[e2]
        cond = self.has_active[None, :] & (self.low[e1] | self.low[e2])
        return both & np.where((k == 0)[:, None], cond, True)

    def _rule2_mask(self, e: NDArray[np.int64] | slice) -> NDArray[np.bool_]:
        """(ECFs, class pairs): which class pairs carry an edge in each selected ECF."""
        M, low = self.M[e], self.low[e]
        both = M[:, self.c1] & M[:, self.c2]
        is2b = self.ckind == RULES.index("2b")
        cond = self.has_active[self.c1][None, :] & (low[:, self.c1] | low[:, self.c2])
        return both & np.where(is2b[None, :], cond, True)

    # ------------------------------------------------------------------ counting
    def transitions(self, by_rule: bool = False) -> int | dict[str, int]:
        """The exact number of undirected labelled edges (``transitions_tier1``)."""
        mult = self.ms.mult
        out = dict.fromkeys(RULES, 0)
        chunk = max(1, 2_000_000 // max(1, self.nC))
        for i in range(0, len(self.e1), chunk):
            sel = slice(i, i + chunk)
            m = self._rule1_mask(sel)
            k = self.ekind[sel]
            for kind, rule in ((0, "1a"), (1, "1b")):
                out[rule] += _dot(m[k == kind].sum(axis=0), mult)
        chunk = max(1, 2_000_000 // max(1, len(self.c1)))
        wmult = mult[self.c1] * self.w12
        for i in range(0, self.nE, chunk):
            m = self._rule2_mask(slice(i, i + chunk))
            col = m.sum(axis=0)
            for r in ("2a", "2b", "2c"):
                sel = self.ckind == RULES.index(r)
                out[r] += _dot(col[sel], wmult[sel])
        if len(self.self_c):
            # role swaps inside one class: each labelled edge is seen from both of its ends
            ins = self.M[:, self.self_c].sum(axis=0)
            out["2c"] += _dot(ins, mult[self.self_c] * self.self_w) // 2
        return out if by_rule else sum(out.values())

    # ------------------------------------------------------------------ class states
    def state_ids(self) -> NDArray[np.int64]:
        """(ECF, class) → state id (−1 where there is no mode), row-major."""
        ids = np.full(self.M.shape, -1, dtype=np.int64)
        ids[self.M] = np.arange(int(self.M.sum()))
        return ids

    def class_edges(self) -> ClassEdges:
        """Every directed class-state edge (self-loops of 2c omitted: they never shorten a
        path)."""
        ids = self.state_ids()
        S, D, R, W = [], [], [], []
        chunk = max(1, 2_000_000 // max(1, self.nC))
        for i in range(0, len(self.e1), chunk):
            sel = slice(i, i + chunk)
            m = self._rule1_mask(sel)
            p, c = np.nonzero(m)
            a, b = self.e1[sel][p], self.e2[sel][p]
            rule = np.where(self.ekind[sel][p] == 0, 0, 1).astype(np.int8)
            sa, sb = ids[a, c], ids[b, c]
            S += [sa, sb]
            D += [sb, sa]
            R += [rule, rule]
            W += [np.ones(len(p), np.int64)] * 2
        chunk = max(1, 2_000_000 // max(1, len(self.c1)))
        for i in range(0, self.nE, chunk):
            m = self._rule2_mask(slice(i, i + chunk))
            ee, q = np.nonzero(m)
            ee = ee + i
            sa, sb = ids[ee, self.c1[q]], ids[ee, self.c2[q]]
            rule = self.ckind[q].astype(np.int8)
            S += [sa, sb]
            D += [sb, sa]
            R += [rule, rule]
            W += [self.w12[q], self.w21[q]]
        return ClassEdges(_cat(S, np.int64), _cat(D, np.int64), _cat(R, np.int8), _cat(W, np.int64))

    # ------------------------------------------------------------------ labelled modes
    def _class_index(self, rcf: CF) -> int:
        # remembered per RCF: a search meets the same few RCFs hundreds of thousands of times
        known = self._memo.setdefault("class index", {})
        c = known.get(rcf)
        if c is None:
            c = known[rcf] = self._class_index_of(rcf)
        return int(c)

    def _class_index_of(self, rcf: CF) -> int:
        counts: dict[Slot, int] = {}
        for pc in rcf:
            s = self._slot_of[(pc.other, pc.obj, pc.state)]
            counts[s] = counts.get(s, 0) + 1
        c = self.ms.robots.index.get(RCFClass(tuple(sorted(counts.items()))))
        if c is None:
            raise LabelError(f"{rcf} is not a robot contact formation of this scenario")
        return c

    @property
    def _slot_of(self) -> dict[tuple[str, str, str | None], Slot]:
        cache = getattr(self, "_slot_cache", None)
        if cache is None:
            cache = {}
            for ti, rt in enumerate(self.ms.robots.types):
                for lab in rt.labels:
                    for p in rt.primitives:
                        for st in _states(rt.role):
                            cache[(lab, p, st)] = Slot(ti, p, st)
            self._slot_cache = cache
        return cache

    def locate(self, mode: Mode) -> tuple[int, int]:
        """(ECF index, class index) of a mode; LabelError if it is not a mode of this graph."""
        e = self.ms.ecf_id(mode.ecf)
        self.ms.class_id(mode.rcf)  # validates labels and capacities with a clear message
        c = self._class_index(mode.rcf)
        if not self.M[e, c]:
            raise LabelError(f"{mode} is not a mode of this scenario ({self._why_not(e, c)})")
        return e, c

    def find(self, mode: Mode) -> tuple[int, int] | None:
        """(ECF index, class index) of a labelled mode, or None when it is not a mode of this
        graph; unlike :meth:`locate`, labels are not validated (for modes known to be
        well-formed, e.g. a search's own)."""
        e = self.ms.ecf_index.get(mode.ecf)
        if e is None:
            return None
        c = self._class_index(mode.rcf)
        return (e, c) if self.M[e, c] else None

    def _why_not(self, e: int, c: int) -> str:
        ms = self.ms
        if not ms.access_mask(e)[c]:
            return "a robot touches an object primitive the environment covers"
        dps, dac = int(ms.dps[e, ms.cls_psig[c]]), int(ms.dac[ms.ecf_pcf[e], ms.cls_asig[c]])
        if dps + dac < 7:
            return f"tier 1: dim W^ps + dim W^ac = {dps} + {dac} < 7"
        return "pruned by tier 2"

    def neighbours(self, mode: Mode) -> list[Edge]:
        """The labelled transitions out of ``mode``, ordered by the neighbour's ECF (its position
        in ``ModeSpace.ecf_list``), then its RCF's canonical form."""
        e, c = self.locate(mode)
        ms = self.ms
        out: list[Edge] = []
        rcf = mode.rcf
        for e2, kind in self.ecf_adj[e]:
            if not self.M[e2, c]:
                continue
            if kind == 1:
                out.append(Edge(Mode(ms.ecf_list[e2], rcf), "1b", self.costs.isogenous))
            elif self.has_active[c] and (self.low[e, c] or self.low[e2, c]):
                out.append(Edge(Mode(ms.ecf_list[e2], rcf), "1a", self.costs.gcr))
        ecf = mode.ecf
        used = {pc.other for pc in rcf}
        for r in (r for rt in ms.robots.types for r in rt.labels):
            if r in used:
                continue
            rt = ms.sc.robot(r).type
            for p in rt.primitives:
                for st in _states(rt.role):
                    self._rule2(out, ecf, rcf, CF(rcf | {PC(p, r, st)}), e, c, st)
        for pc in rcf:
            self._rule2(out, ecf, rcf, CF(rcf - {pc}), e, c, pc.state or "")
        switch = sorted(pc for pc in rcf if ms.sc.robot(pc.other).type.role == "switchable")
        if switch:
            rest = rcf - set(switch)
            for roles in itertools.product(("ac", "ps"), repeat=len(switch)):
                r2 = CF(rest | {pc.with_state(s) for pc, s in zip(switch, roles)})
                if r2 == rcf:
                    continue
                c2 = self._class_index(r2)
                if self.M[e, c2]:
                    out.append(Edge(Mode(ecf, r2), "2c", self.costs.role))
        idx = self.ms.ecf_index
        base = rcf.sort_key()
        out.sort(key=lambda x: (idx[x.mode.ecf], base if x.mode.rcf is rcf else x.mode.rcf.sort_key()))
        return out

    def _rule2(self, out: list[Edge], ecf: CF, rcf: CF, r2: CF, e: int, c: int,
               state: str) -> None:
        try:
            c2 = self._class_index(r2)
        except LabelError:
            return  # over a capacity: not an RCF
        if not self.M[e, c2]:
            return
        if state == "ac":
            out.append(Edge(Mode(ecf, r2), "2a", self.costs.active))
        elif self.has_active[c] and self.has_active[c2] and (self.low[e, c] or self.low[e, c2]):
            out.append(Edge(Mode(ecf, r2), "2b", self.costs.passive))

    def modes(self) -> Iterator[Mode]:
        rob = self.ms.robots
        for e, ecf in enumerate(self.ms.ecf_list):
            for c in np.flatnonzero(self.M[e]):
                for rcf in rob.expand(rob.classes[c]):
                    yield Mode(ecf, rcf)

    def count_modes(self) -> int:
        return _dot(self.M.sum(axis=0), self.ms.mult)

    def to_networkx(self, limit: int = 250_000) -> nx.Graph:
        """The explicit labelled graph (nodes: modes; edge attributes ``rule`` and ``cost``),
        built with :meth:`neighbours`.  Refused above ``limit`` modes."""
        n = self.count_modes()
        if n > limit:
            raise ResourceError(f"the mode graph has {n} modes, above the explicit-graph limit of "
                                f"{limit}; use the implicit engine (ModeGraph.neighbours, "
                                "transitions, search) or raise the limit")
        G = nx.Graph()
        for m in self.modes():
            G.add_node(m)
        for m in list(G.nodes):
            for ed in self.neighbours(m):
                if not G.has_edge(m, ed.mode):
                    G.add_edge(m, ed.mode, rule=ed.rule, cost=ed.cost)
        return G


def _cat(xs: list, dt: type) -> NDArray:
    return np.concatenate(xs).astype(dt) if xs else np.zeros(0, dt)


def _states(role: str) -> tuple[str, ...]:
    return {"active": ("ac",), "passive": ("ps",), "switchable": ("ac", "ps")}[role]


def _hat(cls: RCFClass) -> tuple:
    tot: dict[tuple[int, str], int] = {}
    for s, k in cls.counts:
        tot[(s.type, s.prim)] = tot.get((s.type, s.prim), 0) + k
    return tuple(sorted(tot.items()))


def _role_ways(a: RCFClass, b: RCFClass) -> int:
    """Labelled RCFs of class ``b`` with the same R̂ as one fixed labelled RCF of class ``a``."""
    act: dict[tuple[int, str], int] = {}
    for s, k in b.counts:
        if s.state == "ac":
            act[(s.type, s.prim)] = act.get((s.type, s.prim), 0) + k
    w = 1
    for (t, p), k in _hat(a):
        w *= math.comb(k, act.get((t, p), 0))
    return w


def _dot(a: NDArray[np.int64], b: NDArray[np.int64]) -> int:
    """Exact Σ a·b in Python integers (no int64 overflow)."""
    return sum(int(x) * int(y) for x, y in zip(a.tolist(), b.tolist()) if x and y)

