"""The GCR graph (first part of the mode-graph issue): the analytic graph of a box on a floor,
and the paper's examples of adjacent and non-adjacent contact formations in the corner."""

from __future__ import annotations

import numpy as np

from gclosure import enumerate_ecfs, load_scenario
from gclosure.contacts import EMPTY, parse_cf
from gclosure.scene import Scene, pose_cf
from gclosure.gcr import _witness, gcr_graph, relaxes


def test_box_on_floor_gcr_is_the_face_lattice():
    """A box on one floor: the CF graph is the box's face lattice (face–edge, face–vertex,
    edge–vertex incidences) plus ∅ joined to every CF."""
    sc = load_scenario("floor-box")
    res = enumerate_ecfs(sc.obj, sc.env)
    G = gcr_graph(res)
    expect = set()
    for p in sc.obj.primitives.values():
        a = parse_cf(f"({p.label},F1)")
        expect.add(frozenset({EMPTY, a}))
        for q in sc.obj.boundary(p.label):
            expect.add(frozenset({a, parse_cf(f"({q},F1)")}))
    assert {frozenset(e) for e in G.edges()} == expect
    assert len(expect) == 26 + 24 + 24 + 24
    for a, b, data in G.edges(data=True):
        w = data["witness"]
        assert w is not None
        # the witness is a pose of the relaxed end of the edge
        got = pose_cf((sc.obj, sc.env), w)
        assert got in (a, b)
        assert relaxes(res, b if got == a else a, got)


def test_corner_examples():
    sc = load_scenario("corner")
    res = enumerate_ecfs(sc.obj, sc.env)
    ctx = Scene(sc.obj, sc.env)
    rng = np.random.default_rng(0)
    start = parse_cf("(f6,F1), (f1,F2), (f2,F3)")
    # tilting about a floor edge away from one wall, keeping the other: a multi-PC change
    for b in ["(f1,F2), (e5,F3)", "(f1,F2), (e7,F3)"]:
        assert relaxes(res, start, parse_cf(b))
        assert _witness(ctx, start, res.witnesses[start], parse_cf(b), rng) is not None
    # lifting off everything at once
    assert _witness(ctx, start, res.witnesses[start], EMPTY, rng) is not None
    # with f1 flat on the wall the object can only turn about y: no lone vertex on the floor
    assert relaxes(res, start, parse_cf("(f1,F2), (v1,F3)"))
    assert _witness(ctx, start, res.witnesses[start], parse_cf("(f1,F2), (v1,F3)"), rng) is None
    # flat on the floor, away from the walls, it must touch the wall first (method.md §7)
    assert not relaxes(res, parse_cf("(f2,F3)"), parse_cf("(f1,F2), (e5,F3)"))
    # face -> vertex tilts are direct
    flat = parse_cf("(f2,F3)")
    assert _witness(ctx, flat, res.witnesses[flat], parse_cf("(v1,F3)"), rng) is not None


def test_gcr_into_is_the_whole_graph_around_one_cf():
    """gclosure check's partial graph: for every primitive CF of the box on the floor, the edges
    into it from the CFs it relaxes — exactly the whole graph's, with the same witnesses."""
    from gclosure.gcr import gcr_into

    sc = load_scenario("floor-box")
    res = enumerate_ecfs(sc.obj, sc.env)
    G = gcr_graph(res, seed=3)
    for target in [EMPTY, *res.primitive_cfs]:  # ∅: the edges from every CF
        part = gcr_into(res, target, seed=3)
        assert set(part.nodes) == set(G.nodes)
        into = {a for a in G.neighbors(target) if a != EMPTY and relaxes(res, a, target)}
        assert {frozenset(e) for e in part.edges} == {frozenset((a, target)) for a in into}
        for a in into:
            assert part.edges[a, target]["witness"] == G.edges[a, target]["witness"]
