"""Verified transitions (gclosure.transitions) and the lazy search over them, against
hand-derived cases and an explicit networkx graph."""

from __future__ import annotations

import networkx as nx
import numpy as np
import pytest

from gclosure import (ConvexObject, Environment, Mode, RobotType, Scenario, Solid, count,
                      load_scenario, parse_cf, run)
from gclosure.closure import Generators, closure
from gclosure.search import search
from gclosure.tier2 import Tier2, Tier2Settings
from gclosure.transitions import TransitionVerifier


def _mode(ecf: str, rcf: str) -> Mode:
    return Mode(parse_cf(ecf), parse_cf(rcf))


@pytest.fixture(scope="module")
def floor_box():
    sc = load_scenario("floor-box")
    r = run(sc, checkpoint=None, transitions="unverified", paths=0)
    return sc, r


def _recheck(v: TransitionVerifier, tr) -> None:
    """The linking configuration, re-checked with closure() on generators built here."""
    for m, pose in ((tr.a, tr.pose_a), (tr.b, tr.pose_b)):
        gens = v.generators(m, pose, tr.robots)
        g = Generators()
        for x in gens:
            if x.kind == "cone":
                g.add_cone(x.point, x.direction, x.mu, v.t2.L)
            else:
                g.add_ray(x.point, x.direction, v.t2.L)
        assert closure(g).status == "closed", m


def test_adding_a_transporter_under_a_tilted_box_held_by_a_pusher():
    """floor-box's box on its edge e5, held by a pusher on f6; a transporter comes under f2
    (rule 2b). Adding generators to a closed configuration keeps it closed, so the pusher's own
    configuration links the two modes."""
    floor = Solid("floor", np.array([[0.0, 0.0, 1.0]]), np.array([0.0]), [0.5], ["F1"])
    sc = Scenario(ConvexObject.box([0.6, 0.4, 0.8], mass=20.0), Environment([floor]),
                  [RobotType("pusher", "active", "actuator-line", 1),
                   RobotType("transporter", "passive", "universal-joint", 1, primitives=("f2",),
                             mu=0.8)],
                  initial={"ecf": "(f2,F1)st"}, goal={"ecf": "(f3,F1)st"})
    mg = count(sc, searching=False).mode_graph
    v = TransitionVerifier(Tier2(mg, Tier2Settings(filter="certified")))  # decides on demand
    a = _mode("(e5,F1)st", "(f6,r1)ac")
    b = _mode("(e5,F1)st", "(f6,r1)ac, (f2,r2)ps")
    tr = v.check(a, b, "2b")
    assert tr.verified, tr.reason
    assert tr.pose_a is tr.pose_b and min(tr.margins) > 0
    _recheck(v, tr)
    back = v.check(b, a, "2b")  # the same verdict read the other way
    assert back.verified and back.a == b and v.checked == 1


def test_tipping_onto_an_edge_with_a_pusher_on_a_side_face_is_rejected(floor_box):
    """f2 → e5 with one pusher on f1 (the −y face): leaving f2 needs a torque of 0.3·mg·m about
    e5, but a pusher on f1 pushes along ±y within its cone (0.9 μ = 0.45), and the floor's
    friction (μ = 0.5) holds at most 0.5·mg against its y-push, so its x-component is at most
    0.45·0.5 mg ≈ 0.23 mg at a lever arm of at most 0.8 m: 0.18 mg·m < 0.3 mg·m.  The e5 mode
    itself closes (at tilts of 30–45°), but not next to f2."""
    sc, r = floor_box
    v = TransitionVerifier(r.tier2)
    a, b = _mode("(f2,F1)st", "(f1,r1)ac"), _mode("(e5,F1)st", "(f1,r1)ac")
    assert r.tier2.decide(*r.mode_graph.locate(b)).status == "closed"
    tr = v.check(a, b, "1a")
    assert not tr.verified and "contact change" in tr.reason


def test_tipping_over_the_long_edge_with_a_pusher_opposite_is_verified(floor_box):
    """f2 → e1 (the −y bottom edge) with a pusher on f4 (+y): a push toward −y high on f4
    tips the 0.4 m wide box (torque 0.2·mg·m with a lever of up to 0.8 m)."""
    sc, r = floor_box
    v = TransitionVerifier(r.tier2)
    tr = v.check(_mode("(f2,F1)st", "(f4,r1)ac"), _mode("(e1,F1)st", "(f4,r1)ac"), "1a")
    assert tr.verified, tr.reason
    assert np.linalg.norm(tr.pose_a.translation - tr.pose_b.translation) < 1e-2
    _recheck(v, tr)


def test_the_lazy_search_is_exact_over_the_graph_without_the_rejected_transitions(floor_box):
    """An independent count: the explicit labelled graph of floor-box's tier-2 modes minus every
    transition the verifier rejected, searched by networkx with the (cost, steps) weights."""
    sc, r = floor_box
    mg = r.searched_graph
    v = TransitionVerifier(r.tier2)
    res = search(mg, sc.initial, sc.goal, k=50, tier=2, verifier=v)
    unverified = search(mg, sc.initial, sc.goal, k=1, tier=2)
    assert res.transitions["unverified"]["least_cost"] == unverified.least_cost
    assert res.transitions["rejected"] > 0 and res.least_cost > unverified.least_cost
    G = mg.to_networkx()
    B = int(mg.M.sum()) + 1
    for a, b, data in list(G.edges(data=True)):
        if v.class_verdict(a, b) is False:
            G.remove_edge(a, b)
        else:
            G.edges[a, b]["w"] = data["cost"] * B + 1
    paths = list(nx.all_shortest_paths(G, sc.initial, sc.goal, weight="w"))
    w = nx.shortest_path_length(G, sc.initial, sc.goal, weight="w")
    assert (res.least_cost, res.steps) == (w // B, w % B)
    assert res.least_cost_paths == len(paths)
    assert {tuple(m for m, _, _ in p) for p in res.paths} == set(map(tuple, paths))
    for p in res.paths:  # every listed transition was verified
        for (x, _, _), (y, _, rule) in zip(p, p[1:]):
            assert v.check(x, y, rule).verified


def test_force_limits_choose_the_linking_configuration(floor_box):
    """floor-box with a pusher on f1.  Landing on f4 from the edge e6: the configuration the
    verifier finds without limits needs far more than 2·mg of the pusher, and with
    ``max_force = 2·mg`` none of those it tries stays within the limit, so it is rejected.
    Tipping from f2 onto e6 needs about 0.3·mg and stays verified, its linking configurations
    balancing within the limit (forces re-derived here with the limit)."""
    from dataclasses import replace

    from gclosure.forces import G, distribute

    sc, r = floor_box
    mg_ = sc.obj.mass * G
    lift = (_mode("(f2,F1)st", "(f1,r1)ac"), _mode("(e6,F1)st", "(f1,r1)ac"))
    land = (lift[1], _mode("(f4,F1)st", "(f1,r1)ac"))
    free = TransitionVerifier(r.tier2)
    assert not free.limits
    need = {}
    for a, b in (lift, land):
        tr = free.check(a, b, "1a")
        assert tr.verified, tr.reason
        need[a, b] = max(distribute(free.generators(m, p, tr.robots), sc.obj.mass)
                         .largest_robot_force for m, p in ((a, tr.pose_a), (b, tr.pose_b)))
    assert need[land] > 2 * mg_ > need[lift]
    limited = replace(sc, robot_types=[replace(rt, max_force=2 * mg_) for rt in sc.robot_types])
    t2 = Tier2(count(limited, searching=False).mode_graph, Tier2Settings(filter="certified"))
    v = TransitionVerifier(t2)
    assert v.limits == {"r1": 2 * mg_, "r2": 2 * mg_}
    tr = v.check(*land, "1a")
    assert not tr.verified and "contact change" in tr.reason
    tr = v.check(*lift, "1a")
    assert tr.verified, tr.reason
    for m, p in ((tr.a, tr.pose_a), (tr.b, tr.pose_b)):
        got = distribute(v.generators(m, p, tr.robots), sc.obj.mass, v.limits)
        assert got.status == "balanced" and got.largest_robot_force <= 2 * mg_ * (1 + 1e-6)
    _recheck(v, tr)


def test_the_lazy_search_on_labelled_modes_is_exact_too(floor_box):
    """Both ends with a pusher (RCF classes of two labelled modes each), so the search runs on
    labelled modes; against the explicit labelled graph minus the rejected transitions."""
    sc, r = floor_box
    mg = r.searched_graph
    start, end = _mode("(f2,F1)st", "(f1,r1)ac"), _mode("(f3,F1)st", "(f1,r2)ac")
    assert mg.ms.mult[mg.locate(start)[1]] > 1 and mg.ms.mult[mg.locate(end)[1]] > 1
    v = TransitionVerifier(r.tier2)
    res = search(mg, start, end, k=50, tier=2, verifier=v)
    unverified = search(mg, start, end, k=1, tier=2)
    assert res.transitions["unverified"]["least_cost"] == unverified.least_cost
    assert res.transitions["rejected"] > 0 and res.least_cost > unverified.least_cost
    G = mg.to_networkx()
    B = G.number_of_nodes() + 1
    for a, b, data in list(G.edges(data=True)):
        if v.class_verdict(a, b) is False:
            G.remove_edge(a, b)
        else:
            G.edges[a, b]["w"] = data["cost"] * B + 1
    paths = list(nx.all_shortest_paths(G, start, end, weight="w"))
    w = nx.shortest_path_length(G, start, end, weight="w")
    assert (res.least_cost, res.steps) == (w // B, w % B)
    assert res.least_cost_paths == len(paths)
    assert {tuple(m for m, _, _ in p) for p in res.paths} == set(map(tuple, paths))
    for p in res.paths:
        for (x, _, _), (y, _, rule) in zip(p, p[1:]):
            assert v.check(x, y, rule).verified


@pytest.mark.parametrize("ends", ["class", "labelled"])
def test_checks_shared_out_to_workers_give_the_serial_answer(floor_box, monkeypatch, ends):
    """The lazy search with its checks in two forked workers (every round's, however few): the
    same result, the same verdict per pair of class states and the same linking configurations
    as one process, with most transitions verified in the workers, not here."""
    import gclosure.transitions as tr_mod

    sc, r = floor_box
    mg = r.searched_graph
    start, end = (sc.initial, sc.goal) if ends == "class" else (
        _mode("(f2,F1)st", "(f1,r1)ac"), _mode("(f3,F1)st", "(f1,r2)ac"))
    one = TransitionVerifier(r.tier2)
    serial = search(mg, start, end, k=50, tier=2, verifier=one)
    monkeypatch.setattr(tr_mod, "PARALLEL_CHECKS", 1)
    here = []
    verify = TransitionVerifier._verify
    monkeypatch.setattr(TransitionVerifier, "_verify",
                        lambda self, a, b, rule: here.append((a, b)) or verify(self, a, b, rule))
    two = TransitionVerifier(r.tier2, workers=2)
    forked = search(mg, start, end, k=50, tier=2, verifier=two)
    assert forked.to_json() == serial.to_json()
    assert two._class == one._class and (two.checked, two.rejected) == (one.checked, one.rejected)
    assert one.checked > 2 * len(here)  # the workers did the checks
    for key, t in one._labelled.items():
        u = two._labelled[key]
        assert (u.a, u.b, u.verified, u.reason, u.margins) == (t.a, t.b, t.verified, t.reason,
                                                               t.margins)
        if t.verified:
            for p, q in ((t.pose_a, u.pose_a), (t.pose_b, u.pose_b)):
                assert np.array_equal(p.rotation, q.rotation)
                assert np.array_equal(p.translation, q.translation)
