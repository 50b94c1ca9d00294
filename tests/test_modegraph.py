"""The mode graph and the search (method.md §8–§10) against independent oracles.

* ``oracle_modegraph.explicit_mode_graph`` (written separately from the engine) tests every pair
  of modes against the rule text; ``oracle_modegraph.least_cost_paths`` counts least-cost paths
  on a networkx graph its own way.
* The engine counts on class states and multiplies; its explicit graph is built from
  ``neighbours``.  All of these must agree exactly.
"""

from __future__ import annotations

import os
import sys
from collections import Counter
from pathlib import Path

import networkx as nx
import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(__file__))

import oracle_modegraph as o
from gclosure import load_scenario
from gclosure.cli import main
from gclosure.contacts import EMPTY, Mode, parse_cf
from gclosure.errors import GClosureError, LabelError, ScenarioError
from gclosure.gcr import gcr_graph
from gclosure.modegraph import RULES, Costs, ModeGraph
from gclosure.search import search
from gclosure.tier1 import ModeSpace

BOX = """
name = "{name}"
[object]
box = [0.6, 0.4, 0.8]
mass = 20.0

[[environment.solid]]
name = "floor"
faces = [{{ label = "F1", normal = [0, 0, 1], point = [0, 0, 0], mu = 0.5 }}]
{robots}
[task]
initial = {{ ecf = ["(f2,F1)st"], rcf = [] }}
goal = {{ ecf = ["(f3,F1)st"], rcf = [] }}
{extra}
"""

ROBOT = """
[[robots]]
name = "{name}"
role = "{role}"
model = "{model}"
count = {count}
primitives = {prims}
max_per_primitive = {maxp}
mu = 0.5
"""


def box_scenario(tmp_path: Path, name: str, robots: list[dict], extra: str = "") -> Path:
    text = "".join(ROBOT.format(**{"model": "actuator-line", "prims": '"faces"', "maxp": 1, **r})
                   for r in robots)
    p = tmp_path / f"{name}.toml"
    p.write_text(BOX.format(name=name, robots=text, extra=extra), encoding="utf-8")
    return p


def M(ecf: str, rcf: str = "") -> Mode:
    return Mode(parse_cf(ecf), parse_cf(rcf))


def rule_edges(G: nx.Graph) -> set:
    return {(frozenset((a, b)), d["rule"]) for a, b, d in G.edges(data=True)}


def agree(sc, ms: ModeSpace, pairs: list[tuple[Mode, Mode]]) -> ModeGraph:
    """Engine, its explicit graph and the brute-force oracle agree on every figure."""
    gcr = gcr_graph(ms.res)
    mg = ModeGraph(ms, gcr)
    G = mg.to_networkx()
    ref = o.explicit_mode_graph(ms, gcr)
    assert set(G.nodes) == set(ref.nodes)
    assert rule_edges(G) == rule_edges(ref)
    assert mg.transitions(by_rule=True) == o.edge_count_by_rule(ref)
    assert mg.count_modes() == ref.number_of_nodes() == ms.counts()["modes_tier1"]
    for a, b in pairs:
        r = search(mg, a, b, k=50)
        c, s, n = o.least_cost_paths(ref, a, b)
        assert (r.least_cost, r.steps, r.least_cost_paths) == (c, s, n), (a, b)
        check_listed(r, ref, min(50, n))
    return mg


def check_listed(r, G: nx.Graph, n: int) -> None:
    """The listed paths are distinct optimal paths of G, in lexicographic order."""
    assert len(r.paths) == n
    seen = set()
    for p in r.paths:
        modes = [m for m, _, _ in p]
        assert modes[0] == r.initial and modes[-1] == r.goal
        assert p[0][1] == 0
        total = 0
        for (a, _, _), (b, c, rule) in zip(p, p[1:]):
            assert G.has_edge(a, b) and G.edges[a, b]["rule"] == rule
            assert G.edges[a, b]["cost"] == c
            total += c
        assert (total, len(p) - 1) == (r.least_cost, r.steps)
        seen.add(tuple(modes))
    assert len(seen) == len(r.paths)


# ---------------------------------------------------------------------------- small scenarios


def test_floor_box_engine_equals_oracle():
    sc = load_scenario("floor-box")
    ms = ModeSpace(sc)
    mg = agree(sc, ms, [(sc.initial, sc.goal), (sc.goal, sc.initial),
                        (sc.initial, M("(f3,F1)st", "(f4,r2)ac"))])
    r = search(mg, sc.initial, sc.goal)
    assert (r.least_cost, r.steps, r.least_cost_paths) == (4, 4, 8)


def test_switchable_and_passive_robots(tmp_path):
    """Two switchable pushers and one passive robot exercise 2b and 2c, and searches between
    modes whose RCF classes have several members (the labelled fallback)."""
    p = box_scenario(tmp_path, "mixed", [dict(name="s", role="switchable", count=2),
                                          dict(name="t", role="passive", count=1,
                                               model="universal-joint", prims='["f4", "f5"]')])
    sc = load_scenario(p)
    ms = ModeSpace(sc)
    mids = [M("(e5,F1)st", "(f1,r1)ac"), M("(f3,F1)st", "(f4,r2)ps, (f1,r1)ac"),
            M("(f2,F1)st", "(f1,r1)ac, (f4,r3)ps")]
    pairs = [(sc.initial, sc.goal)] + [(sc.initial, m) for m in mids] + [(mids[0], mids[1])]
    for a, b in pairs:
        assert ms.is_mode(a) and ms.is_mode(b)
    mg = agree(sc, ms, pairs)
    by = mg.transitions(by_rule=True)
    assert min(by.values()) > 0


@pytest.mark.slow
def test_corner_small_engine_equals_its_explicit_graph():
    """Counts from the class engine = edges of the explicit graph; the search = networkx's
    count on that graph (the brute-force pair oracle runs in the slow suite)."""
    sc = load_scenario("corner-small")
    ms = ModeSpace(sc)
    mg = ModeGraph(ms)
    G = mg.to_networkx()
    by = Counter(d["rule"] for _, _, d in G.edges(data=True))
    assert mg.transitions(by_rule=True) == {r: by.get(r, 0) for r in RULES}
    assert G.number_of_nodes() == ms.counts()["modes_tier1"]
    for a, b in [(sc.initial, sc.goal), (sc.goal, sc.initial)]:
        r = search(mg, a, b, k=5)
        assert (r.least_cost, r.steps, r.least_cost_paths) == o.least_cost_paths(G, a, b)
        check_listed(r, G, min(5, r.least_cost_paths))
    # undirected: every neighbour lists the mode back, with the same rule
    for m in list(G.nodes)[::997]:
        for ed in mg.neighbours(m):
            back = {x.mode: x.rule for x in mg.neighbours(ed.mode)}
            assert back.get(m) == ed.rule


@pytest.mark.slow
def test_corner_small_engine_equals_oracle():
    sc = load_scenario("corner-small")
    agree(sc, ModeSpace(sc), [(sc.initial, sc.goal)])


# ---------------------------------------------------------------------------- the corner


@pytest.fixture(scope="module")
def corner(shared):
    """(scenario, mode space, mode graph) of the corner, shared with other modules: read-only
    (test_the_active_robot_conditions edits a ModeGraph of its own)."""
    mg = shared.mode_graph("corner")
    return mg.ms.sc, mg.ms, mg


def is_edge(mg: ModeGraph, a: Mode, b: Mode) -> str | None:
    assert mg.ms.is_mode(a) and mg.ms.is_mode(b), "both ends must be modes"
    rules = {ed.mode: ed.rule for ed in mg.neighbours(a)}
    back = {ed.mode: ed.rule for ed in mg.neighbours(b)}
    assert rules.get(b) == back.get(a)
    return rules.get(b)


@pytest.fixture(scope="module")
def corner_search_k1(corner):
    """``search(mg, initial, goal, k=1)`` on the corner: one call, the same for every vertex."""
    sc, _, mg = corner
    return search(mg, sc.initial, sc.goal, k=1)


@pytest.mark.parametrize("vertex", ["v1", "v5"])
def test_paper_table2_shape_is_a_path(corner, corner_search_k1, vertex):
    """paper-examples.md, Table 2, in our labels: e5 = f2∩f3 is the bottom edge on the +x side,
    away from wall F1 (the tilt keeps f1 on wall F2); v1 and v5 are its ends."""
    sc, ms, mg = corner
    assert set(sc.obj.boundary("e5")) >= {vertex}
    corner_ecf = "(f6,F1)dn, (f1,F2)dn, (f2,F3)st"
    tilt = "(f1,F2)dn, (e5,F3)st"
    v = f"({vertex},F3)st"
    path = [
        (M(corner_ecf, ""), None),
        (M(corner_ecf, "(f3,r1)ac"), "2a"),
        (M(tilt, "(f3,r1)ac"), "1a"),
        (M(tilt, "(f3,r1)ac, (f2,r7)ps"), "2b"),
        (M(v, "(f3,r1)ac, (f2,r7)ps"), "1a"),
        (M(v, "(f3,r1)ac, (f2,r7)ps, (f2,r8)ps"), "2b"),
        (M("", "(f3,r1)ac, (f2,r7)ps, (f2,r8)ps"), "1a"),
        (M("", "(f3,r1)ac, (f2,r7)ps, (f2,r8)ps, (f2,r9)ps"), "2b"),
        (M("", "(f2,r7)ps, (f2,r8)ps, (f2,r9)ps"), "2a"),
    ]
    assert path[0][0] == sc.initial and path[-1][0] == sc.goal
    for (a, _), (b, rule) in zip(path, path[1:]):
        assert is_edge(mg, a, b) == rule, (a, b)
    # eight cost-1 steps; the search finds nothing dearer
    r = corner_search_k1
    assert r.least_cost is not None and r.least_cost <= 8


def test_each_rule_broken_is_not_an_edge(corner):
    sc, ms, mg = corner
    corner_ecf = "(f6,F1)dn, (f1,F2)dn, (f2,F3)st"
    tilt = "(f1,F2)dn, (e5,F3)st"
    # 1a: the ECFs are not GCR-adjacent (flat on the floor it must touch the wall first)
    a, b = M("(f2,F3)st", "(f3,r1)ac"), M(tilt, "(f3,r1)ac")
    assert not mg.gcr.has_edge(parse_cf("(f2,F3)"), parse_cf("(f1,F2), (e5,F3)"))
    assert is_edge(mg, a, b) is None
    # 1a: GCR-adjacent, an active robot, but dim W^ps = 6 at both ends
    a, b = M(corner_ecf, "(f3,r1)ac"), M("(f1,F2)dn, (f2,F3)st", "(f3,r1)ac")
    assert mg.gcr.has_edge(a.ecf.primitive(), b.ecf.primitive())
    assert ms.dims(a.ecf, a.rcf)[0] == ms.dims(b.ecf, b.rcf)[0] == 6
    assert is_edge(mg, a, b) is None
    # 2a: two robots at once; one robot moving to another face
    assert is_edge(mg, M(tilt, "(f3,r1)ac"), M(tilt, "(f3,r1)ac, (f4,r2)ac, (f5,r3)ac")) is None
    assert is_edge(mg, M(tilt, "(f3,r1)ac"), M(tilt, "(f4,r1)ac")) is None
    assert is_edge(mg, M(tilt, "(f3,r1)ac"), M(tilt, "(f3,r2)ac")) is None
    # 2b: a passive robot joins with dim W^ps = 6 at both ends
    a, b = M(tilt, "(f3,r1)ac, (f2,r7)ps"), M(tilt, "(f3,r1)ac, (f2,r7)ps, (f2,r8)ps")
    assert ms.dims(a.ecf, a.rcf)[0] == ms.dims(b.ecf, b.rcf)[0] == 6
    assert is_edge(mg, a, b) is None
    # ECF and RCF never change in one step
    assert is_edge(mg, M(corner_ecf, ""), M(tilt, "(f3,r1)ac")) is None


def test_the_active_robot_conditions(corner):
    """1a and 2b need an active PC.  On tier-1 modes that is implied (without one dim W^ac = 1,
    so a mode has dim W^ps = 6), so the check is exercised by admitting two non-modes with
    dim W^ps = 5 into a copy of the mode set: they get no 1a / 2b edge without a pusher, and do
    get one with a pusher."""
    sc, ms, _ = corner
    mg = ModeGraph(ms)
    corner_ecf = "(f6,F1)dn, (f1,F2)dn, (f2,F3)st"
    tilt = "(f1,F2)dn, (e5,F3)st"
    two, three = "(f2,r7)ps, (f2,r8)ps", "(f2,r7)ps, (f2,r8)ps, (f2,r9)ps"
    for m in (M(tilt, ""), M("", two)):
        assert not ms.is_mode(m) and ms.dims(m.ecf, m.rcf)[0] == 5
        e, c = ms.ecf_index[m.ecf], mg._class_index(m.rcf)
        mg.M[e, c] = True
    assert is_edge_raw(mg, M(corner_ecf, ""), M(tilt, "")) is None          # 1a, no pusher
    assert is_edge_raw(mg, M(corner_ecf, "(f3,r1)ac"), M(tilt, "(f3,r1)ac")) == "1a"
    assert is_edge_raw(mg, M("", two), M("", three)) is None                 # 2b, no pusher
    assert is_edge_raw(mg, M("", "(f3,r1)ac, " + two), M("", "(f3,r1)ac, " + three)) == "2b"


def is_edge_raw(mg: ModeGraph, a: Mode, b: Mode) -> str | None:
    """Like is_edge, for a mode set that the test has edited by hand."""
    assert mg.find(a) is not None and mg.find(b) is not None
    rules = {ed.mode: ed.rule for ed in mg.neighbours(a)}
    assert rules.get(b) == {ed.mode: ed.rule for ed in mg.neighbours(b)}.get(a)
    return rules.get(b)


def test_count_reports_the_search(corner, tmp_path, capsys):
    import json

    out = tmp_path / "corner.json"
    assert main(["count", "corner", "--json", str(out), "--paths", "2"]) == 0
    text = capsys.readouterr().out
    rep = json.loads(out.read_text())
    c, s = rep["counts"], rep["search"]
    sc, ms, mg = corner
    assert c["transitions_tier1"] == mg.transitions() and isinstance(c["transitions_tier1"], int)
    r = search(mg, sc.initial, sc.goal, k=2)
    assert (s["least_cost"], s["steps"], s["least_cost_paths"]) == (r.least_cost, r.steps,
                                                                    r.least_cost_paths)
    assert s["tier"] == 1 and len(s["paths"]) == 2
    assert s["paths"][0][0] == {"ecf": sc.initial.ecf.strings(), "rcf": [], "cost": 0}
    assert "least_cost_paths" in text and "path 2" in text


# ---------------------------------------------------------------------------- edges of the input


def test_unreachable_goal_is_a_result(tmp_path, capsys):
    """With no robots the box cannot leave its bottom face: no 1a step without an active
    robot, no robot to add."""
    p = box_scenario(tmp_path, "lonely", [])
    sc = load_scenario(p)
    mg = ModeGraph(ModeSpace(sc))
    r = search(mg, sc.initial, sc.goal)
    assert r.least_cost is None and r.least_cost_paths == 0 and "component" in r.reason
    assert main(["count", str(p)]) == 0
    assert "goal unreachable" in capsys.readouterr().out


def test_goal_not_a_mode_is_an_error(tmp_path, capsys):
    p = box_scenario(tmp_path, "bad", [dict(name="s", role="active", count=1)],
                     extra="")
    text = p.read_text().replace('goal = { ecf = ["(f3,F1)st"], rcf = [] }',
                                 'goal = { ecf = ["(f3,F1)dn"], rcf = [] }')
    p.write_text(text)
    assert main(["count", str(p)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "task.goal" in err and "not a mode" in err
    sc = load_scenario("floor-box")
    mg = ModeGraph(ModeSpace(sc))
    with pytest.raises(LabelError, match="not a mode"):
        search(mg, sc.initial, M("(f3,F1)dn", ""))
    with pytest.raises(LabelError):
        mg.neighbours(M("(f2,F1)st", "(f2,r1)ac"))  # f2 lies on the floor


def test_explicit_graph_size_limit():
    sc = load_scenario("floor-box")
    mg = ModeGraph(ModeSpace(sc))
    with pytest.raises(GClosureError, match="explicit-graph limit of 100"):
        mg.to_networkx(limit=100)


def test_costs_are_a_setting(tmp_path):
    """Charging the isogenous and role steps changes the optimum exactly as the oracle says."""
    costs = Costs.from_mapping({"1b": 2, "2a": 3})
    assert costs.as_dict() == {"1a": 1, "1b": 2, "2a": 3, "2b": 1, "2c": 0}
    sc = load_scenario("floor-box")
    ms = ModeSpace(sc)
    mg = ModeGraph(ms, costs=costs)
    G = mg.to_networkx()
    r = search(mg, sc.initial, sc.goal)
    assert (r.least_cost, r.steps, r.least_cost_paths) == o.least_cost_paths(G, sc.initial,
                                                                             sc.goal)
    assert r.least_cost == 2 * 3 + 2
    with pytest.raises(GClosureError, match="costs.2a: must be an integer >= 0"):
        Costs.from_mapping({"2a": -1})
    with pytest.raises(GClosureError, match="costs.3x: unknown rule"):
        Costs.from_mapping({"3x": 1})
    p = box_scenario(tmp_path, "neg", [dict(name="s", role="active", count=1)],
                     extra="[settings.costs]\n\"1a\" = -1\n")
    with pytest.raises(ScenarioError, match=r"settings\.costs\.1a: must be >= 0"):
        load_scenario(p)


def test_check_reads_the_same_gcr_edges_and_verdicts_as_the_whole_graph(corner):
    """check builds only the GCR edges into the mode's primitive CF (gcr_into); on the corner they
    are the whole graph's, witnesses included, and tier 2 decides the mode as it does with the
    whole graph."""
    from gclosure.gcr import gcr_into, relaxes
    from gclosure.pipeline import check
    from gclosure.tier2 import Tier2, Tier2Settings

    sc, ms, mg = corner
    res = ms.res
    prims = res.primitive_cfs
    rng = np.random.default_rng(7)
    for target in [EMPTY, *(prims[int(i)] for i in rng.choice(len(prims), size=12,
                                                              replace=False))]:
        part = gcr_into(res, target)
        into = {a for a in mg.gcr.neighbors(target) if a != EMPTY and relaxes(res, a, target)}
        assert {frozenset(e) for e in part.edges} == {frozenset((a, target)) for a in into}
        assert all(part.edges[a, target]["witness"] == mg.gcr.edges[a, target]["witness"]
                   for a in into)
    full = Tier2(mg, Tier2Settings(filter="certified"))
    for ecf, rcf in (("(e5,F3)st", "(f1,r1)ac"), ("(f1,F2)dn, (f2,F3)st, (f6,F1)dn", "(f5,r1)ac"),
                     ("∅", "(f2,r7)ps, (f2,r8)ps, (f2,r9)ps")):
        mode = Mode(parse_cf(ecf), parse_cf(rcf))
        mv = full.decide(*mg.locate(mode))
        got = check(sc, mode.ecf, mode.rcf)
        assert (got.status, got.report["tier2"]["why"]) == (str(mv.status), mv.reason)
