"""Self-checks of the brute-force mode-graph oracle (tests/oracle_modegraph.py).

Every expected figure here is derived by hand from method.md §4, §5, §8, §9 and written out in the
test's docstring, using only the §5 sanity values of tier 1 (static face 6, dynamic face 3, static
edge 5, dynamic edge 2, static vertex 3, dynamic vertex 1, ∅ 0; ``dim W^ac = 1 + #pushers``; an
actuator line adds 1 to an environment span that it leaves generic).  Those tier-1 facts are
asserted first (``ms.dims``), so that a failure says whether the premise or the oracle is wrong.
The search is checked on hand-made graphs against path enumeration.

Box on a floor, labels: a face contact (f,F1) blocks f for robots; GCR = the box's face lattice
plus ∅ (tests/test_gcr.py); a face has 4 edges and 4 vertices, an edge 2 vertices: 24 face–edge,
24 face–vertex, 24 edge–vertex pairs.
"""

from __future__ import annotations

import itertools
import math
import os
import sys
import time
from functools import cache
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))

import oracle_modegraph as o
from gclosure.contacts import EMPTY, Mode, parse_cf
from gclosure.gcr import gcr_graph
from gclosure.scenario import load_scenario
from gclosure.tier1 import ModeSpace

FACES = [f"f{i}" for i in range(1, 7)]

_HEAD = """
name = "{name}"
[object]
box = [0.6, 0.4, 0.8]
mass = 20.0

[[environment.solid]]
name = "floor"
faces = [{{ label = "F1", normal = [0, 0, 1], point = [0, 0, 0], mu = 0.5 }}]

[[robots]]
name = "pusher"
role = "{role}"
model = "actuator-line"
count = {count}
primitives = "faces"
max_per_primitive = 1
mu = 0.5

[task]
initial = {{ ecf = ["(f2,F1)st"], rcf = [] }}
goal = {{ ecf = ["(f3,F1)st"], rcf = [] }}
"""

SCENARIOS = {
    "one-switchable": dict(role="switchable", count=1),
    "two-switchable": dict(role="switchable", count=2),
    "three-pushers": dict(role="active", count=3),
}


@pytest.fixture(scope="module")
def scenario_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("scenarios")
    for name, kw in SCENARIOS.items():
        (d / f"{name}.toml").write_text(_HEAD.format(name=name, **kw), encoding="utf-8")
    return d


_CACHE: dict = {}


def build(name: str, scenario_dir: Path | None = None, **kw):
    """(scenario, mode space, GCR graph, oracle mode graph), cached per (name, options)."""
    key = (name, tuple(sorted(kw.items())))
    if key not in _CACHE:
        sc = load_scenario(name if scenario_dir is None else scenario_dir / f"{name}.toml")
        ms = ModeSpace(sc)
        gcr = gcr_graph(ms.res)
        _CACHE[key] = sc, ms, gcr, o.explicit_mode_graph(ms, gcr, **kw)
    return _CACHE[key]


def M(ecf: str, rcf: str = "") -> Mode:
    return Mode(parse_cf(ecf), parse_cf(rcf))


@cache
def _box():
    return load_scenario("floor-box").obj


def common_edge(f: str, g: str) -> str:
    obj = _box()
    (e,) = [q for q in obj.boundary(f) if q in obj.boundary(g) and obj.primitive(q).kind == "edge"]
    return e


def edge_of(G: nx.Graph, a: Mode, b: Mode) -> str | None:
    assert a in G and b in G, "both ends must be modes for the check to mean anything"
    return G.edges[a, b]["rule"] if G.has_edge(a, b) else None


def edge_set(G: nx.Graph) -> set:
    return {(frozenset((a, b)), r) for a, b, r in G.edges(data="rule")}


def ecf_kind(ms: ModeSpace, ecf) -> str:
    """'face-st', 'edge-dn', 'vertex-st', '∅', … of a one-PC (or empty) ECF on the floor."""
    if not ecf:
        return "∅"
    (pc,) = ecf
    return f"{ms.sc.obj.primitive(pc.obj).kind}-{pc.state}"


def check_invariants(G: nx.Graph) -> None:
    for a, b, d in G.edges(data=True):
        assert d["cost"] == o.COST[d["rule"]]
        assert (a.ecf == b.ecf) != (a.rcf == b.rcf)
        assert d["rule"].startswith("1") == (a.rcf == b.rcf)


def e23() -> str:
    return common_edge("f2", "f3")


# ----------------------------------------------------------------------------------------------
# the shipped floor-box: 2 active pushers
# ----------------------------------------------------------------------------------------------
def test_floor_box_tier1_premises():
    sc, ms, gcr, G = build("floor-box")
    assert G.number_of_nodes() == 690
    assert gcr.number_of_edges() == 26 + 24 + 24 + 24
    e = e23()
    assert ms.dims(parse_cf("(f2,F1)st"), EMPTY) == (6, 1)
    assert ms.dims(parse_cf(f"({e},F1)st"), parse_cf("(f3,r1)ac")) == (5, 2)
    kinds = {}
    for m in G:
        kinds[ecf_kind(ms, m.ecf)] = kinds.get(ecf_kind(ms, m.ecf), 0) + 1
    # face st: ∅, 2 x 5 single pushers, 5*4 ordered pairs = 31 per face; edge st: 12 + 30 per edge
    assert kinds == {"face-st": 6 * 31, "edge-st": 12 * 42}


def test_floor_box_edge_counts():
    """2a: per static-face ECF: ∅–single 10, single–double 2 x 20 = 40 → 6 x 50 = 300; per
    static-edge ECF (∅ is no mode there): 2 x 30 = 60 → 12 x 60 = 720; 1020 in all.
    1a: face f ↔ edge e ⊂ f (24 pairs), same non-empty RCF not touching f: 10 + 20 = 30 (the edge
    has dim W^ps = 5 < 6) → 720.  No dynamic contact is a mode, so no 1b; no passive robot, no 2b;
    no switchable robot, no 2c."""
    _, _, _, G = build("floor-box")
    assert o.edge_count_by_rule(G) == {"1a": 720, "1b": 0, "2a": 1020, "2b": 0, "2c": 0}
    assert G.number_of_edges() == 1740
    check_invariants(G)


def test_floor_box_literal_equals_vectorised():
    sc, ms, gcr, G = build("floor-box")
    G2 = o.explicit_mode_graph(ms, gcr, literal=True)
    assert edge_set(G) == edge_set(G2)
    assert set(G.nodes) == set(G2.nodes)


def test_floor_box_specific_pairs():
    _, _, _, G = build("floor-box")
    e = e23()
    far = common_edge("f4", "f5")  # not on f2
    f2 = "(f2,F1)st"
    assert edge_of(G, M(f2), M(f2, "(f3,r1)ac")) == "2a"
    assert G.edges[M(f2), M(f2, "(f3,r1)ac")]["cost"] == 1
    assert edge_of(G, M(f2, "(f3,r1)ac"), M(f2, "(f3,r1)ac, (f4,r2)ac")) == "2a"
    assert edge_of(G, M(f2, "(f3,r1)ac"), M(f"({e},F1)st", "(f3,r1)ac")) == "1a"
    assert edge_of(G, M(f"({e},F1)st", "(f3,r1)ac"), M("(f3,F1)st", "(f5,r1)ac")) is None
    # the robot on f3 cannot stay when the box lands on f3: that mode does not exist
    assert M("(f3,F1)st", "(f3,r1)ac") not in G
    # no GCR edge between f2 and an edge off f2
    assert edge_of(G, M(f2, "(f3,r1)ac"), M(f"({far},F1)st", "(f3,r1)ac")) is None
    # two PCs change at once / one robot moves
    assert edge_of(G, M(f2), M(f2, "(f3,r1)ac, (f4,r2)ac")) is None
    assert edge_of(G, M(f2, "(f3,r1)ac"), M(f2, "(f3,r2)ac")) is None
    assert edge_of(G, M(f2, "(f3,r1)ac"), M(f2, "(f4,r1)ac")) is None
    # ECF and RCF both change
    assert edge_of(G, M(f2), M(f"({e},F1)st", "(f3,r1)ac")) is None
    # without a robot the ECF cannot change; and ∅ with only pushers is no mode
    assert M(f"({e},F1)st") not in G
    assert M("∅", "(f3,r1)ac, (f4,r2)ac") not in G


def test_floor_box_least_cost_paths():
    """Add a pusher (r1 or r2) on one of f1, f4, f5, f6 (not f2: blocked; not f3: blocked at the
    end, and the RCF cannot change during the tilt), tilt onto e23, down onto f3, remove the
    pusher: 4 cost-1 steps, 2 x 4 = 8 paths.  Fewer is impossible: two RCF changes (∅ → ∅ via a
    pusher, since the ECF only changes with an active robot) and two ECF changes (f2 and f3 are not
    GCR-adjacent; only edges between them are modes)."""
    sc, _, _, G = build("floor-box")
    assert o.least_cost_paths(G, sc.initial, sc.goal) == (4, 4, 8)
    e = e23()
    for r, a in itertools.product(("r1", "r2"), ("f1", "f4", "f5", "f6")):
        R = f"({a},{r})ac"
        path = [sc.initial, M("(f2,F1)st", R), M(f"({e},F1)st", R), M("(f3,F1)st", R), sc.goal]
        assert nx.is_path(G, path)
        assert nx.path_weight(G, path, "cost") == 4
    assert o.least_cost_paths(G, sc.goal, sc.initial) == (4, 4, 8)
    assert o.least_cost_paths(G, sc.initial, sc.initial) == (0, 0, 1)


# ----------------------------------------------------------------------------------------------
# one switchable pusher: rule 2c and zero-cost detours
# ----------------------------------------------------------------------------------------------
def test_one_switchable(scenario_dir):
    """Modes: static face f: ∅ (6+1), ac on 5 faces (6+2), ps on 5 faces (6+1) = 11 → 66; static
    edge: ac on 6 faces (5+2), ps on 6 faces (5+1 = 6 passive, +1) = 12 → 144; nothing else
    (dynamic face 3+2 < 7, static vertex 3+2 < 7, …).  Edges: 2a ∅–ac on static faces 6 x 5 = 30;
    2c ac–ps at one place: 6 x 5 + 12 x 6 = 102; 1a only with the robot active: 24 (f, e ⊂ f)
    pairs x 5 faces ≠ f = 120; no 2b (the RCF without the passive PC is ∅: no active), no 1b."""
    sc, ms, gcr, G = build("one-switchable", scenario_dir)
    e = e23()
    assert ms.dims(parse_cf(f"({e},F1)st"), parse_cf("(f3,r1)ps")) == (6, 1)
    assert ms.dims(parse_cf(f"({e},F1)st"), parse_cf("(f3,r1)ac")) == (5, 2)
    assert G.number_of_nodes() == 66 + 144
    assert o.edge_count_by_rule(G) == {"1a": 120, "1b": 0, "2a": 30, "2b": 0, "2c": 102}
    check_invariants(G)
    f2 = "(f2,F1)st"
    assert edge_of(G, M(f2, "(f3,r1)ac"), M(f2, "(f3,r1)ps")) == "2c"
    assert G.edges[M(f2, "(f3,r1)ac"), M(f2, "(f3,r1)ps")]["cost"] == 0
    assert edge_of(G, M(f2), M(f2, "(f3,r1)ps")) is None       # adding a passive robot to ∅
    assert edge_of(G, M(f2, "(f3,r1)ps"), M(f2, "(f4,r1)ps")) is None
    assert edge_of(G, M(f2, "(f3,r1)ps"), M(f"({e},F1)st", "(f3,r1)ps")) is None  # no active
    assert edge_of(G, M(f2, "(f4,r1)ac"), M(f"({e},F1)st", "(f4,r1)ac")) == "1a"
    # switching to passive and back is a zero-cost detour: longer, never counted
    assert o.least_cost_paths(G, sc.initial, sc.goal) == (4, 4, 4)
    assert edge_set(G) == edge_set(o.explicit_mode_graph(ms, gcr, literal=True))


# ----------------------------------------------------------------------------------------------
# two switchable pushers: 2b, and the two readings of 2c
# ----------------------------------------------------------------------------------------------
def test_two_switchable_modes(scenario_dir):
    """Static face f (W^ps already 6): every accessible RCF: 1 + 2·5·2 + 20·4 = 101 → 606.
    Static edge: every non-empty RCF (ac 5+2, ps 6+1, two robots ≥ 6+1): 2·6·2 + 30·4 = 144 →
    1728.  Dynamic face: at most max(3+2, 4+2, 5+1) = 6; static vertex likewise; none."""
    _, ms, _, G = build("two-switchable", scenario_dir)
    e = e23()
    assert ms.dims(parse_cf(f"({e},F1)st"), parse_cf("(f3,r1)ps, (f4,r2)ps"))[0] == 6
    assert ms.dims(parse_cf(f"({e},F1)st"), parse_cf("(f3,r1)ac, (f4,r2)ac")) == (5, 3)
    assert ms.counts()["modes_tier1"] == 606 + 1728 == G.number_of_nodes()


def test_two_switchable_edges(scenario_dir):
    """2a (add/remove an ac PC, both ends modes).  Static face: ∅–single ac 10; double →
    single by removing an ac robot: per placement (20 ordered) 2+1+1+0 = 4 → 80; 90 x 6 = 540.
    Static edge (∅ no mode): 4 x 30 = 120 per edge → 1440.  Total 1980.
    2b (add/remove a ps PC, both ends hold an ac PC, dim W^ps < 6 at one end).  Static face: W^ps
    is 6 everywhere: none.  Static edge: {ac@a} (5) ↔ {ac@a, ps@b}: 2 robots x 6 x 5 = 60 → 720.
    2c (R̂ equal, literal): static face: 10 singles + 20 placements x C(4,2) = 130 → 780; static
    edge: 12 + 30 x 6 = 192 → 2304; total 3084.  With one switch per step: squares, not K4:
    faces 10 + 20 x 4 = 90 → 540, edges 12 + 30 x 4 = 132 → 1584; total 2124.
    1a: face f ↔ edge e ⊂ f with the same RCF, all robots active (a passive one lifts the edge's
    W^ps to 6): 10 + 20 = 30 → 24 x 30 = 720.  No 1b."""
    sc, ms, gcr, G = build("two-switchable", scenario_dir)
    assert o.edge_count_by_rule(G) == {"1a": 720, "1b": 0, "2a": 1980, "2b": 720, "2c": 3084}
    check_invariants(G)
    _, _, _, G1 = build("two-switchable", scenario_dir, single_switch=True)
    assert o.edge_count_by_rule(G1) == {"1a": 720, "1b": 0, "2a": 1980, "2b": 720, "2c": 2124}
    f2, e = "(f2,F1)st", f"({e23()},F1)st"
    both_ac, both_ps = "(f3,r1)ac, (f4,r2)ac", "(f3,r1)ps, (f4,r2)ps"
    assert edge_of(G, M(f2, both_ac), M(f2, both_ps)) == "2c"
    assert edge_of(G1, M(f2, both_ac), M(f2, both_ps)) is None
    assert edge_of(G1, M(f2, both_ac), M(f2, "(f3,r1)ac, (f4,r2)ps")) == "2c"
    assert edge_of(G, M(e, "(f3,r1)ac"), M(e, "(f3,r1)ac, (f4,r2)ps")) == "2b"
    assert G.edges[M(e, "(f3,r1)ac"), M(e, "(f3,r1)ac, (f4,r2)ps")]["cost"] == 1
    # both ends have dim W^ps = 6: no 2b on the face, no 1a with a passive robot on board
    assert edge_of(G, M(f2, "(f3,r1)ac"), M(f2, "(f3,r1)ac, (f4,r2)ps")) is None
    assert edge_of(G, M(f2, "(f3,r1)ac, (f4,r2)ps"), M(e, "(f3,r1)ac, (f4,r2)ps")) is None
    assert edge_of(G, M(f2, "(f3,r1)ac, (f4,r2)ac"), M(e, "(f3,r1)ac, (f4,r2)ac")) == "1a"
    # 2b needs an active robot at both ends
    assert edge_of(G, M(e, "(f3,r1)ps"), M(e, "(f3,r1)ps, (f4,r2)ps")) is None
    assert o.least_cost_paths(G, sc.initial, sc.goal) == (4, 4, 8)
    assert o.least_cost_paths(G1, sc.initial, sc.goal) == (4, 4, 8)


# ----------------------------------------------------------------------------------------------
# three active pushers: rule 1b and 1a between many kinds of ECF
# ----------------------------------------------------------------------------------------------
def test_three_pushers(scenario_dir):
    """dim W^ac = 1 + k for k pushers.  Modes: static face f: 1 + 15 + 60 + 60 = 136 → 816;
    dynamic face (3): k = 3 only, P(5,3) = 60 → 360; static edge (5): k ≥ 1: 18 + 90 + 120 = 228 →
    2736; static vertex (3): k = 3, P(6,3) = 120 → 960; none else (dynamic edge 2 + 4 < 7).
    1b: static ↔ dynamic face, same 3 pushers: 6 x 60 = 360.
    2a: static face: 15 + 60·2 + 60·3 = 315 → 1890; static edge: 90·2 + 120·3 = 540 → 6480;
    dynamic face and vertex: removing a pusher leaves no mode; 8370.
    1a: f st ↔ e ⊂ f: 24 x 135 = 3240; f dn ↔ e: 24 x 60; f st ↔ v ⊂ f: 24 x 60; f dn ↔ v:
    24 x 60; e ↔ v ⊂ e: 24 x 120 = 2880; 10440 in all (every pair has an end with W^ps < 6)."""
    sc, ms, gcr, G = build("three-pushers", scenario_dir)
    assert ms.dims(parse_cf("(f2,F1)dn"), parse_cf("(f3,r1)ac, (f4,r2)ac, (f5,r3)ac")) == (3, 4)
    assert G.number_of_nodes() == 816 + 360 + 2736 + 960
    assert o.edge_count_by_rule(G) == {"1a": 10440, "1b": 360, "2a": 8370, "2b": 0, "2c": 0}
    check_invariants(G)
    R3 = "(f3,r1)ac, (f4,r2)ac, (f5,r3)ac"
    assert edge_of(G, M("(f2,F1)st", R3), M("(f2,F1)dn", R3)) == "1b"
    assert G.edges[M("(f2,F1)st", R3), M("(f2,F1)dn", R3)]["cost"] == 0
    assert edge_of(G, M("(f2,F1)dn", R3), M(f"({e23()},F1)st", R3)) == "1a"
    v = next(q for q in _box().boundary("f2") if _box().primitive(q).kind == "vertex")
    assert edge_of(G, M("(f2,F1)dn", R3), M(f"({v},F1)st", R3)) == "1a"
    assert edge_of(G, M("(f2,F1)st", R3), M("(f2,F1)st", "(f3,r1)ac, (f4,r2)ac")) == "2a"
    assert edge_of(G, M("(f2,F1)dn", R3), M("(f2,F1)st", "(f3,r1)ac, (f4,r2)ac")) is None
    # 12 = 3 pushers x 4 faces, as for floor-box; the 1b detours are longer and not counted
    assert o.least_cost_paths(G, sc.initial, sc.goal) == (4, 4, 12)
    assert edge_set(G) == edge_set(o.explicit_mode_graph(ms, gcr, literal=True))


def test_modes_argument_restricts_the_node_set():
    """A sub-set of modes (e.g. tier 2's) gives the induced subgraph: edges depend only on the
    pair."""
    _, ms, gcr, G = build("floor-box")
    keep = [m for m in ms.modes() if "f5" not in {pc.obj for pc in m.rcf}]
    H = o.explicit_mode_graph(ms, gcr, modes=keep)
    assert edge_set(H) == edge_set(G.subgraph(keep))
    assert H.number_of_nodes() == len(keep)


def test_active_robot_conditions_on_non_mode_nodes(scenario_dir):
    """On tier-1 modes the "holds an active PC" conditions of 1a and 2b are implied by
    dim W^ps < 6 (without an active robot dim W^ac = 1, so a mode has dim W^ps >= 6), so no mode
    set can tell them apart.  The rules are pair-local, so check them on hand-picked nodes that
    are not modes (``modes=`` takes any accessible combinations)."""
    _, ms, gcr, _ = build("two-switchable", scenario_dir)
    e, v = f"({e23()},F1)st", f"({next(q for q in _box().boundary('f2') if q.startswith('v'))},F1)st"
    nodes = [M("(f2,F1)st"), M(e), M(v, "(f3,r1)ps"), M(v, "(f3,r1)ps, (f4,r2)ps"),
             M(v, "(f3,r1)ac"), M(v, "(f3,r1)ac, (f4,r2)ps")]
    assert ms.dims(parse_cf(e), EMPTY)[0] == 5
    assert ms.dims(parse_cf(v), parse_cf("(f3,r1)ps"))[0] == 4
    H = o.explicit_mode_graph(ms, gcr, modes=nodes)
    assert edge_of(H, nodes[0], nodes[1]) is None                  # 1a without an active robot
    assert edge_of(H, nodes[2], nodes[3]) is None                  # 2b without an active robot
    assert edge_of(H, nodes[4], nodes[5]) == "2b"
    assert edge_set(H) == edge_set(o.explicit_mode_graph(ms, gcr, modes=nodes, literal=True))


# ----------------------------------------------------------------------------------------------
# least_cost_paths on hand-made graphs
# ----------------------------------------------------------------------------------------------
def graph(edges) -> nx.Graph:
    G = nx.Graph()
    for u, v, c in edges:
        G.add_edge(u, v, cost=c)
    return G


def brute_force(G: nx.Graph, s, g):
    """Best (cost, steps) over all simple paths and how many reach it (a least-cost fewest-step
    walk is always simple)."""
    if s == g:
        return 0, 0, 1
    best, n = None, 0
    for p in nx.all_simple_paths(G, s, g):
        key = (nx.path_weight(G, p, "cost"), len(p) - 1)
        if best is None or key < best:
            best, n = key, 1
        elif key == best:
            n += 1
    return (None, None, 0) if best is None else (*best, n)


def lexicographic(G: nx.Graph, s, g):
    """A second method: Dijkstra on cost·(n+1) + 1, counting on its shortest-path DAG."""
    if s not in G or g not in G:
        return None, None, 0
    big = G.number_of_nodes() + 1
    w = {(u, v): d["cost"] * big + 1 for u, v, d in G.edges(data=True)}
    w.update({(v, u): x for (u, v), x in list(w.items())})
    dist = nx.single_source_dijkstra_path_length(G, s, weight=lambda u, v, d: w[(u, v)])
    if g not in dist:
        return None, None, 0
    count = {s: 1}
    for v in sorted(dist, key=dist.get):
        if v != s:
            count[v] = sum(count[u] for u in G[v] if u in dist and dist[u] + w[(u, v)] == dist[v])
    return dist[g] // big, dist[g] % big, count[g]


def test_search_parallel_ties():
    G = graph([("s", x, 1) for x in "abc"] + [(x, "g", 1) for x in "abc"])
    assert o.least_cost_paths(G, "s", "g") == (2, 2, 3)


def test_search_zero_cost_detour_is_not_counted():
    # s-a-g (cost 2, 2 steps) and s-a-b-g (cost 2, 3 steps through a zero-cost step)
    G = graph([("s", "a", 1), ("a", "g", 1), ("a", "b", 0), ("b", "g", 1)])
    assert o.least_cost_paths(G, "s", "g") == (2, 2, 1)
    # a zero-cost back-and-forth (a-b-a) is not a path either
    G = graph([("s", "a", 1), ("a", "g", 1), ("a", "b", 0)])
    assert o.least_cost_paths(G, "s", "g") == (2, 2, 1)


def test_search_cost_before_steps():
    # the direct edge is one step but costs 3; three zero-cost steps win
    G = graph([("s", "g", 3), ("s", "x", 0), ("x", "y", 0), ("y", "g", 0)])
    assert o.least_cost_paths(G, "s", "g") == (0, 3, 1)
    # a cost-1 two-step path beats a cost-2 one-step edge; among cost-1 paths the fewest steps win
    G = graph([("s", "g", 2), ("s", "a", 1), ("a", "g", 0), ("s", "b", 0), ("b", "c", 0),
               ("c", "g", 1), ("s", "d", 0), ("d", "g", 1)])
    assert o.least_cost_paths(G, "s", "g") == (1, 2, 2)  # s-a-g, s-d-g; not s-b-c-g


def test_search_ties_in_cost_and_steps_with_zero_edges():
    # two cost-1 two-step paths, one with the zero step first, one with it last
    G = graph([("s", "a", 0), ("a", "g", 1), ("s", "b", 1), ("b", "g", 0), ("s", "c", 1), ("c", "d", 0),
               ("d", "g", 0)])
    assert o.least_cost_paths(G, "s", "g") == (1, 2, 2)


def test_search_grid_counts_binomials():
    G = nx.grid_2d_graph(4, 5)
    nx.set_edge_attributes(G, 1, "cost")
    assert o.least_cost_paths(G, (0, 0), (3, 4)) == (7, 7, math.comb(7, 3))
    # make every vertical step free: cost = horizontal steps, and all monotone paths still tie
    for u, v in G.edges():
        G.edges[u, v]["cost"] = 0 if u[1] == v[1] else 1
    assert o.least_cost_paths(G, (0, 0), (3, 4)) == (4, 7, math.comb(7, 3))


def test_search_exact_big_counts():
    # a chain of 80 diamonds: 2**80 least-cost paths, beyond int64
    G = nx.Graph()
    for i in range(80):
        for m in ("u", "d"):
            G.add_edge(i, (i, m), cost=1)
            G.add_edge((i, m), i + 1, cost=0)
    got = o.least_cost_paths(G, 0, 80)
    assert got == (80, 160, 2 ** 80)
    assert isinstance(got[2], int)


def test_search_unreachable_and_trivial():
    G = graph([("s", "a", 1), ("b", "g", 1)])
    assert o.least_cost_paths(G, "s", "g") == (None, None, 0)
    assert o.least_cost_paths(G, "s", "nowhere") == (None, None, 0)
    assert o.least_cost_paths(G, "s", "s") == (0, 0, 1)


def test_search_random_graphs_against_enumeration():
    rng = np.random.default_rng(20190201)
    for trial in range(150):
        n = int(rng.integers(2, 10))
        p = float(rng.uniform(0.2, 0.7))
        G = nx.gnp_random_graph(n, p, seed=int(rng.integers(1 << 30)))
        for u, v in G.edges():
            G.edges[u, v]["cost"] = int(rng.choice([0, 0, 1, 1, 2]))
        s, g = 0, n - 1
        want = brute_force(G, s, g)
        assert o.least_cost_paths(G, s, g) == want, trial
        assert lexicographic(G, s, g) == want, trial


def test_search_larger_random_graphs_two_methods():
    rng = np.random.default_rng(7)
    for trial in range(10):
        G = nx.gnm_random_graph(400, 1600, seed=int(rng.integers(1 << 30)))
        for u, v in G.edges():
            G.edges[u, v]["cost"] = int(rng.choice([0, 1], p=[0.4, 0.6]))
        assert o.least_cost_paths(G, 0, 399) == lexicographic(G, 0, 399), trial


def test_search_on_an_oracle_graph_two_methods(scenario_dir):
    _, ms, _, G = build("three-pushers", scenario_dir)
    nodes = sorted(G, key=str)
    rng = np.random.default_rng(3)
    for _ in range(5):
        s, g = (nodes[i] for i in rng.choice(len(nodes), 2, replace=False))
        assert o.least_cost_paths(G, s, g) == lexicographic(G, s, g)


# ----------------------------------------------------------------------------------------------
# corner-small (slow: ~3 minutes, most of it the GCR graph)
# ----------------------------------------------------------------------------------------------
@pytest.mark.slow
def test_corner_small_task():
    """Least cost 3 by hand: the goal needs one ECF change (a GCR step, only with an active
    robot) and two robot PCs added (one per step).  r1 must be on f3 before the tilt (it is in the
    goal's RCF and the RCF is fixed during the tilt); r3 on f2 only after it (f2 lies on the floor
    at the start).  So exactly one path: add r1 on f3, tilt, add r3."""
    t = time.time()
    sc, ms, gcr, G = build("corner-small")
    check_invariants(G)
    assert G.number_of_nodes() == ms.counts()["modes_tier1"]
    assert o.least_cost_paths(G, sc.initial, sc.goal) == (3, 3, 1)
    mid = Mode(sc.initial.ecf, parse_cf("(f3,r1)ac"))
    tilt = Mode(sc.goal.ecf, parse_cf("(f3,r1)ac"))
    assert nx.is_path(G, [sc.initial, mid, tilt, sc.goal])
    print(f"corner-small: {time.time() - t:.0f} s, {o.edge_count_by_rule(G)}")
