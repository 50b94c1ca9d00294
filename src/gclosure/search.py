"""Least-cost manipulation sequences on the mode graph (method.md §9).

A path is ranked by (total cost, number of steps), lexicographically: the least cost first, and
among least-cost paths the fewest steps, which rules out zero-cost detours and back-and-forth
moves.  Costs are integers, so the ranking is exact with the integer weight

    w(step) = cost · B + 1,   B = number of class states + 1,

(a simple path has fewer than B steps).  ``least_cost_paths`` counts every path of the optimal
rank, over labelled robots (two paths that differ only in which pusher is used are two paths).

The search runs on class states.  Permuting robots of one type is a symmetry of the mode graph,
and the labelled paths from a mode x0 whose class holds only x0 (e.g. an empty RCF) into a class
C split evenly over the |C| labelled members of C.  So the number of labelled paths to the goal is
the class-level count (each class step weighted by the number of labelled neighbours it stands
for) divided by |C_goal|.  When the initial class has several members but the goal's has one, the
search runs from the goal instead; when both have several, it runs on labelled modes (exact, but
refused above a size limit).
"""

from __future__ import annotations

import functools

import heapq
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import breadth_first_order, connected_components, dijkstra

from .contacts import Mode
from .errors import GClosureError
from .modegraph import RULES, ModeGraph

__all__ = ["SearchResult", "search"]

#: Labelled modes the fallback search (neither end's class a single mode) may visit.
LABELLED_LIMIT = 2_000_000


@dataclass
class SearchResult:
    """The outcome of a search; ``least_cost`` is None when the goal is unreachable."""

    initial: Mode
    goal: Mode
    tier: int
    least_cost: int | None
    steps: int | None
    least_cost_paths: int
    paths: list[list[tuple[Mode, int, str | None]]] = field(default_factory=list)
    reason: str | None = None
    #: with verified transitions: {"checked", "rejected", "rounds"} and the unverified optimum
    transitions: dict[str, Any] | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "tier": self.tier,
            "least_cost": self.least_cost,
            "steps": self.steps,
            "least_cost_paths": self.least_cost_paths,
            "paths": [[{"ecf": m.ecf.strings(), "rcf": m.rcf.strings(), "cost": c,
                        **({"rule": r} if r else {})} for m, c, r in p] for p in self.paths],
            **({"reason": self.reason} if self.reason else {}),
            **({"transitions": self.transitions} if self.transitions is not None else {}),
        }

    def format(self) -> str:
        """The paths as tables in the shape of the paper's Tables 2 and 4."""
        from .report import format_paths

        return format_paths(self.to_json())


def search(mg: ModeGraph, initial: Mode, goal: Mode, k: int = 3, tier: int = 1,
           verifier: Any = None) -> SearchResult:
    """Least (cost, steps) from ``initial`` to ``goal``, the exact number of such labelled
    paths, and the first ``k`` of them in lexicographic order of their modes.

    With a ``verifier`` (:class:`gclosure.transitions.TransitionVerifier`) only verified
    transitions count, found lazily: search, verify every transition of every least-cost path
    (the optimal-step DAG), drop the rejected ones, search again — until the least-cost paths
    use verified transitions only.  Their least cost and count are then exact over the graph of
    verified transitions (a transition off every least-cost path is never needed), and the
    graph is never verified whole.  ``transitions`` reports what was checked and the
    unverified optimum.

    Raises LabelError when either end is not a mode of ``mg``; an unreachable goal is a result.
    """
    e0, c0 = mg.locate(initial)
    eg, cg = mg.locate(goal)
    if initial == goal:
        only: list[tuple[Mode, int, str | None]] = [(initial, 0, None)]
        return SearchResult(initial, goal, tier, 0, 0, 1, [only][:k],
                            transitions=None if verifier is None else
                            {"checked": 0, "rejected": 0, "rounds": 0})
    mult = mg.ms.mult
    if mult[c0] == 1 or mult[cg] == 1:
        if verifier is None:
            return _class_search(mg, initial, goal, (e0, c0), (eg, cg), k, tier)
        return _verified_class_search(mg, initial, goal, (e0, c0), (eg, cg), k, tier, verifier)
    if verifier is not None:
        return _verified_labelled_search(mg, initial, goal, k, tier, verifier)
    return _labelled_search(mg, initial, goal, k, tier)


# ---------------------------------------------------------------------------- class level


def _graph(mg: ModeGraph) -> tuple[csr_matrix, np.ndarray, Any, int]:
    out: tuple[csr_matrix, np.ndarray, Any, int] = mg.memo("search graph", lambda: _build(mg))
    return out


def _build(mg: ModeGraph) -> tuple[csr_matrix, np.ndarray, Any, int]:
    ce = mg.class_edges()
    n = int(mg.M.sum())
    B = n + 1
    cost = np.array([mg.costs.of(r) for r in RULES], dtype=np.int64)[ce.rule]
    w = cost * B + 1
    A = csr_matrix((w.astype(np.float64), (ce.src, ce.dst)), shape=(n, n))
    return (A, w, ce, B)


def _class_search(mg: ModeGraph, initial: Mode, goal: Mode, s0: tuple[int, int],
                  sg: tuple[int, int], k: int, tier: int, banned: np.ndarray | None = None,
                  allowed: Any = None, dag: list | None = None) -> SearchResult:
    """The class-level search; ``banned`` masks class edges out (rejected transitions),
    ``allowed(a, b)`` filters the labelled edges the listed paths may take, and ``dag``
    receives the indices (into the class edges) of the optimal-step DAG."""
    ids = mg.state_ids()
    A, w, ce, B = _graph(mg)
    if banned is not None and banned.any():
        keep = ~banned
        A = csr_matrix((w[keep].astype(np.float64), (ce.src[keep], ce.dst[keep])), shape=A.shape)
    mult = mg.ms.mult
    forward = bool(mult[s0[1]] == 1)
    src, dst = (ids[s0], ids[sg]) if forward else (ids[sg], ids[s0])
    D = dijkstra(A, indices=int(src))
    if not np.isfinite(D[dst]):
        return SearchResult(initial, goal, tier, None, None, 0, [],
                            _unreachable(mg, A, int(ids[s0]), int(ids[sg])))
    Di = np.where(np.isfinite(D), D, -1).astype(np.int64)
    best = int(Di[dst])
    # the optimal-step DAG, restricted to the states that lead to the target
    on = (Di[ce.src] >= 0) & (Di[ce.src] + w == Di[ce.dst])
    if banned is not None:
        on &= ~banned
    s, d, m = ce.src[on], ce.dst[on], ce.mult[on]
    which = np.flatnonzero(on)
    n = A.shape[0]
    rev = csr_matrix((np.ones(len(s)), (d, s)), shape=(n, n))
    anc = breadth_first_order(rev, int(dst), directed=True, return_predecessors=False)
    keep = np.zeros(n, bool)
    keep[anc] = True
    sel = keep[s] & keep[d]
    s, d, m = s[sel], d[sel], m[sel]
    if dag is not None:
        dag.extend(which[sel].tolist())
    order = np.argsort(Di[s], kind="stable")
    count: dict[int, int] = {int(src): 1}
    for a, b, x in zip(s[order].tolist(), d[order].tolist(), m[order].tolist()):
        count[b] = count.get(b, 0) + count.get(a, 0) * x
    total = count[int(dst)]
    end_mult = int(mult[sg[1]] if forward else mult[s0[1]])
    if total % end_mult:
        raise GClosureError("internal: the class-level path count is not divisible by the "
                            "goal class size (please report this)")
    paths = _list_paths(mg, initial, goal, ids, Di, B, forward, k, allowed)
    return SearchResult(initial, goal, tier, best // B, best % B, total // end_mult, paths)


def _verified_class_search(mg: ModeGraph, initial: Mode, goal: Mode, s0: tuple[int, int],
                           sg: tuple[int, int], k: int, tier: int, verifier: Any
                           ) -> SearchResult:
    """The lazy loop of :func:`search` with a verifier, at class level."""
    A, w, ce, B = _graph(mg)
    ids = mg.state_ids()
    states = np.argwhere(mg.M)          # state id → (e, c), row-major like state_ids
    pair = np.minimum(ce.src, ce.dst) * A.shape[0] + np.maximum(ce.src, ce.dst)
    verdict: dict[int, bool] = {}
    near: dict[Mode, list] = {}  # labelled neighbours met by _representative
    banned = np.zeros(len(ce.src), bool)
    first: SearchResult | None = None
    rounds = 0

    def allowed(a: Mode, b: Mode) -> bool:
        la, lb = mg.find(a), mg.find(b)
        if la is None or lb is None:
            return False
        x, y = int(ids[la]), int(ids[lb])
        return verdict.get(min(x, y) * A.shape[0] + max(x, y), False)

    while True:
        rounds += 1
        dag: list[int] = []
        res = _class_search(mg, initial, goal, s0, sg, 0, tier, banned, None, dag)
        if first is None:
            first = res
        if res.least_cost is None:
            break
        todo = sorted({int(pair[i]) for i in dag} - set(verdict))
        at: dict[int, int] = {}  # the first edge of the DAG of each pair
        for j in dag:
            at.setdefault(int(pair[j]), j)
        items = []
        for key in todo:
            i = at[key]
            a, b = _representative(mg, states, int(ce.src[i]), int(ce.dst[i]), RULES[ce.rule[i]],
                                   near)
            items.append((a, b, RULES[ce.rule[i]]))
        for key, tr in zip(todo, verifier.check_many(items)):
            verdict[key] = bool(tr.verified)
        bad = {int(pair[i]) for i in dag if not verdict[int(pair[i])]}
        if not bad:
            res = _class_search(mg, initial, goal, s0, sg, k, tier, banned, allowed)
            break
        banned |= np.isin(pair, list(bad))
    return _verified(res, first, verdict, rounds)


def _verified_labelled_search(mg: ModeGraph, initial: Mode, goal: Mode, k: int, tier: int,
                              verifier: Any) -> SearchResult:
    """The lazy loop of :func:`search` with a verifier, on labelled modes: the verifier's
    verdicts hold per pair of class states, so one rejected transition bans every labelled
    transition of its pair."""
    first: SearchResult | None = None
    rounds = 0
    verdict: dict[frozenset, bool] = {}   # per pair of class states looked at

    def banned(x: Mode, y: Mode) -> bool:
        return verifier.class_verdict(x, y) is False

    while True:
        rounds += 1
        dag: list[tuple[Mode, Mode, str]] = []
        res = _labelled_search(mg, initial, goal, 0, tier, banned, dag)
        if first is None:
            first = res
        if res.least_cost is None:
            break
        bad = False
        fresh, keys = [], set()
        for x, y, rule in dag:  # one labelled transition per pair of class states not known
            key = frozenset((mg.locate(x), mg.locate(y)))
            if verifier.class_verdict(x, y) is None and key not in keys:
                keys.add(key)
                fresh.append((x, y, rule))
        verifier.check_many(fresh)
        for x, y, rule in dag:
            if verifier.class_verdict(x, y) is None:
                verifier.check(x, y, rule)
            ok = verifier.class_verdict(x, y)
            verdict[frozenset((mg.locate(x), mg.locate(y)))] = bool(ok)
            bad |= not ok
        if not bad:
            res = _labelled_search(mg, initial, goal, k, tier, banned)
            break
    return _verified(res, first, verdict, rounds)


def _verified(res: SearchResult, first: SearchResult, verdict: dict[Any, bool], rounds: int
              ) -> SearchResult:
    """The lazy loop's answer with what it checked (``verdict``: per pair of class states) and
    the unverified optimum it started from."""
    checked, rejected = len(verdict), sum(not v for v in verdict.values())
    res.transitions = {"checked": checked, "rejected": rejected, "rounds": rounds,
                       "unverified": {"least_cost": first.least_cost, "steps": first.steps,
                                      "least_cost_paths": first.least_cost_paths}}
    if res.least_cost is None and first.least_cost is not None:
        res.reason = (f"every least-cost path found uses a transition that could not be "
                      f"verified ({rejected} of {checked} checked were rejected; the unverified "
                      f"least cost is {first.least_cost})")
    return res


def _representative(mg: ModeGraph, states: np.ndarray, src: int, dst: int, rule: str,
                    near: dict | None = None) -> tuple[Mode, Mode]:
    """A labelled transition of class edge src → dst with ``rule``: the first labelled mode of
    src's class and its first neighbour in dst.  ``near`` (if given) remembers neighbours
    between calls."""
    e, c = (int(x) for x in states[src])
    ms = mg.ms
    x = Mode(ms.ecf_list[e], next(ms.robots.expand(ms.robots.classes[c])))
    want = tuple(int(v) for v in states[dst])
    if near is None:
        near = {}
    if x not in near:
        near[x] = mg.neighbours(x)
    for ed in near[x]:
        if ed.rule == rule and mg.find(ed.mode) == want:
            return x, ed.mode
    raise GClosureError(f"internal: class edge {src} → {dst} ({rule}) has no labelled "
                        "transition (please report this)")


def _list_paths(mg: ModeGraph, initial: Mode, goal: Mode, ids: np.ndarray, D: np.ndarray, B: int,
                forward: bool, k: int, allowed: Any = None
                ) -> list[list[tuple[Mode, int, str | None]]]:
    """The first ``k`` optimal labelled paths, in lexicographic order of their modes.

    ``D`` is exact per labelled mode: the distance from ``initial`` (forward) or to ``goal``
    (backward).  Forward, the labelled modes that lead to the goal are found first by a walk
    back from the goal."""
    if k <= 0:
        return []

    # both remembered: the walk back and the listing meet the same modes many times
    @functools.cache
    def dist(m: Mode) -> int:
        loc = mg.find(m)
        return -1 if loc is None else int(D[ids[loc]])

    neighbours = functools.cache(mg.neighbours)

    def wt(c: int) -> int:
        return c * B + 1

    def ok(x: Mode, y: Mode) -> bool:
        return allowed is None or bool(allowed(x, y))

    if forward:
        good = {goal}
        stack = [goal]
        while stack:
            x = stack.pop()
            dx = dist(x)
            for ed in neighbours(x):
                if ed.mode not in good and dist(ed.mode) >= 0 and \
                        dist(ed.mode) + wt(ed.cost) == dx and ok(x, ed.mode):
                    good.add(ed.mode)
                    stack.append(ed.mode)

        def nxt(x: Mode) -> Iterator:
            dx = dist(x)
            for ed in neighbours(x):
                if ed.mode in good and dist(ed.mode) == dx + wt(ed.cost) and ok(x, ed.mode):
                    yield ed
    else:

        def nxt(x: Mode) -> Iterator:
            dx = dist(x)
            for ed in neighbours(x):
                dn = dist(ed.mode)
                if dn >= 0 and dn + wt(ed.cost) == dx and ok(x, ed.mode):
                    yield ed

    out: list[list[tuple[Mode, int, str | None]]] = []
    path: list[tuple[Mode, int, str | None]] = [(initial, 0, None)]

    def dfs(x: Mode) -> None:
        if len(out) >= k:
            return
        if x == goal:
            out.append(list(path))
            return
        for ed in nxt(x):
            path.append((ed.mode, ed.cost, ed.rule))
            dfs(ed.mode)
            path.pop()
            if len(out) >= k:
                return

    dfs(initial)
    return out


def _unreachable(mg: ModeGraph, A: csr_matrix, s0: int, sg: int) -> str:
    ncomp, lab = connected_components(A, directed=False)
    size0 = int((lab == lab[s0]).sum())
    sizeg = int((lab == lab[sg]).sum())
    return (f"the initial mode's connected component has {size0} of the {A.shape[0]} mode "
            f"classes and the goal's has {sizeg} ({ncomp} components in all)")


# ---------------------------------------------------------------------------- labelled modes


def _labelled_search(mg: ModeGraph, initial: Mode, goal: Mode, k: int, tier: int,
                     banned: Any = None, dag: list | None = None) -> SearchResult:
    """Dijkstra on labelled modes with (cost, steps) ranks and exact path counts; ``banned(x, y)``
    leaves transitions out (rejected ones), ``dag`` receives the (x, y, rule) transitions of the
    optimal-step DAG into the goal."""
    dist: dict[Mode, tuple[int, int]] = {initial: (0, 0)}
    count: dict[Mode, int] = {initial: 1}
    preds: dict[Mode, list[tuple[Mode, int, str]]] = {initial: []}
    heap = [((0, 0), 0, initial)]
    tick = 1
    done: set[Mode] = set()
    while heap:
        dx, _, x = heapq.heappop(heap)
        if x in done or dist[x] != dx:
            continue
        done.add(x)
        if len(done) > LABELLED_LIMIT:
            raise GClosureError(
                f"search: both the initial and the goal RCF classes have several labelled "
                f"members, so the search runs on labelled modes, and it passed {LABELLED_LIMIT} "
                "modes; start or end with an RCF whose class is unique (e.g. empty)")
        if x == goal:
            break
        for ed in mg.neighbours(x):
            if banned is not None and banned(x, ed.mode):
                continue
            nd = (dx[0] + ed.cost, dx[1] + 1)
            y = ed.mode
            old = dist.get(y)
            if old is None or nd < old:
                dist[y], count[y], preds[y] = nd, count[x], [(x, ed.cost, ed.rule)]
                heapq.heappush(heap, (nd, tick, y))
                tick += 1
            elif nd == old:
                count[y] += count[x]
                preds[y].append((x, ed.cost, ed.rule))
    if goal not in done:
        return SearchResult(initial, goal, tier, None, None, 0, [],
                            "no path on labelled modes from the initial mode to the goal")
    if dag is not None:
        seen, stack = {goal}, [goal]
        while stack:
            y = stack.pop()
            for p, _, r in preds[y]:
                dag.append((p, y, r))
                if p not in seen:
                    seen.add(p)
                    stack.append(p)
    paths: list[list[tuple[Mode, int, str | None]]] = []

    def back(y: Mode, tail: list) -> None:
        if len(paths) >= k:
            return
        if y == initial:
            paths.append([(initial, 0, None), *tail])
            return
        for p, c, r in sorted(preds[y], key=lambda t: (t[0].ecf.sort_key(), t[0].rcf.sort_key())):
            back(p, [(y, c, r), *tail])

    back(goal, [])
    paths.sort(key=lambda p: [(m.ecf.sort_key(), m.rcf.sort_key()) for m, _, _ in p])
    c, s = dist[goal]
    return SearchResult(initial, goal, tier, c, s, count[goal], paths)
