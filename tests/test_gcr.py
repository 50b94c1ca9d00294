"""The GCR graph (first part of the mode-graph issue): the analytic graph of a box on a floor,
and the paper's examples of adjacent and non-adjacent contact formations in the corner."""

from __future__ import annotations

import numpy as np
import pytest

from gclosure import enumerate_ecfs, load_scenario
from gclosure.contacts import CF, EMPTY, PC, parse_cf
from gclosure.geometry import ConvexObject, Environment, Solid
from gclosure.refutations import Refuter, refute
from gclosure.scene import Pose, Scene, alignments, contact_planes_many, pose_cf
from gclosure.gcr import _witness, gcr_graph, nodes_of, relaxes
from gclosure.so3 import project_rotations, rotvec_matrix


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


# ------------------------------------------------------------------------------------------
# decided, not found (issue 13): confirmed / refuted / undecided
# ------------------------------------------------------------------------------------------
def _long_search(ctx, res, a, b, rng, poses=None, turns=2048):
    """An independent, much longer witness search than the graph's: many poses of A (its
    witnesses and poses drawn in its stratum up to 1 rad and the scene scale away), many random
    turns per step size (projected onto B's alignments), translations solved onto B's contact
    planes with random offsets, each pose checked by pose_cf and kept only within 20 steps of
    its pose of A.  True when some pose of B is found at both step sizes from one pose of A."""
    if poses is None:
        poses = list(res.witnesses[a])
        for spread in (0.05, 0.3, 1.0):
            poses += res.sample_poses(a, 8, rng, spread)
    W, D = alignments(ctx, b)
    for w in poses:
        ok = True
        for step in (1e-2, 1e-4):
            Rs = w.rotation @ rotvec_matrix(rng.normal(size=(turns, 3)) * step)
            if W:
                Rs, r = project_rotations(Rs, np.broadcast_to(np.array(W), (turns, len(W), 3)),
                                          np.broadcast_to(np.array(D), (turns, len(D), 3)))
                Rs = Rs[r < 1e-12]
            U, C, good = contact_planes_many(ctx, Rs, b)
            hit = False
            for R, M, rhs in zip(Rs[good], U[good], C[good]):
                for _ in range(2):
                    t = w.translation + step * ctx.scale * rng.normal(size=3)
                    if len(M):
                        t = t + np.linalg.lstsq(M, rhs - M @ t, rcond=None)[0]
                    if np.linalg.norm(t - w.translation) > 20 * step * ctx.scale:
                        continue
                    if pose_cf(ctx, Pose.of(R, t)) == b:
                        hit = True
                        break
                if hit:
                    break
            if not hit:
                ok = False
                break
        if ok:
            return True
    return False


def _touch_gap(ctx, pose, obj_label, env_label):
    """Independent check of the touch rule at one pose: the L∞ distance between the turned
    object primitive's closure and the environment feature's closure (a linear program over
    convex combinations of the primitive's vertices)."""
    from scipy.optimize import linprog

    env, obj = ctx.env, ctx.obj
    f = env.feature(env_label)
    S = env.solids[f.solid]
    X = (obj.vertices[sorted(obj.primitive(obj_label).vertices)] @ pose.rotation.T
         + pose.translation)
    k = len(X)
    # variables: lambda (k), z (3), d; minimise d with |X^T lambda - z| <= d
    n = k + 4
    A_ub, b_ub, A_eq, b_eq = [], [], [], []
    for i in range(3):
        for sgn in (1, -1):
            r = np.zeros(n)
            r[:k] = sgn * X[:, i]
            r[k + i] = -sgn
            r[-1] = -1
            A_ub.append(r)
            b_ub.append(0.0)
    for j in range(len(S.b)):
        r = np.zeros(n)
        r[k:k + 3] = S.A[j]
        (A_eq if j in f.planes else A_ub).append(r)
        (b_eq if j in f.planes else b_ub).append(S.b[j])
    r = np.zeros(n)
    r[:k] = 1
    A_eq.append(r)
    b_eq.append(1.0)
    out = linprog(np.eye(n)[-1], A_ub=np.array(A_ub), b_ub=b_ub, A_eq=np.array(A_eq), b_eq=b_eq,
                  bounds=[(0, None)] * k + [(None, None)] * 3 + [(0, None)], method="highs")
    assert out.status == 0
    return float(out.fun)


def _decide_sample(res, every, seed=0):
    """The decisions of the graph on every ``every``-th primitive CF (all its relaxations)."""
    from gclosure.gcr import _edges_from

    ctx, prims, nodes, valid, valid_pcs, index = nodes_of(res)
    out = []
    for ia in range(0, len(prims), every):
        for ib, o in _edges_from(res, ctx, ia, prims[ia], valid, valid_pcs, index, seed):
            out.append((prims[ia], nodes[ib], o))
    return ctx, out


def test_small_scenes_are_decided_the_same_for_every_seed():
    """The box on a floor: every candidate pair confirmed, none undecided, the same edge set
    for seeds 0, 1, 2; the counts in G.graph add up."""
    sc = load_scenario("floor-box")
    res = enumerate_ecfs(sc.obj, sc.env)
    edges = []
    for seed in (0, 1, 2):
        G = gcr_graph(res, seed=seed)
        assert G.graph["undecided"] == []
        assert G.graph["pairs"] == {"confirmed": 98, "refuted": 0, "undecided": 0}
        assert sum(G.graph["refuted_by"].values()) == G.graph["pairs"]["refuted"]
        edges.append({frozenset(e) for e in G.edges()})
    assert edges[0] == edges[1] == edges[2]


def test_the_corner_cusp_pair_is_confirmed_not_refuted():
    """f1 and f2 flat on two walls, each giving up all but one vertex of their shared edge: a
    true edge whose poses lie in a cusp about step² wide (the random walk never found it).  No
    rule refutes it and the second stage confirms it."""
    from gclosure.gcr import _deep_witness

    sc = load_scenario("corner")
    res = enumerate_ecfs(sc.obj, sc.env)
    ctx = Scene(sc.obj, sc.env)
    a, b = parse_cf("(f1,F1), (f2,F2)"), parse_cf("(v1,F1), (v2,F2)")
    assert relaxes(res, a, b)
    assert refute(ctx, a, b) is None
    w = _deep_witness(ctx, res, a, b, np.random.default_rng(0))
    assert w is not None and pose_cf(ctx, w) == b


def test_step_refutations_hold_against_a_longer_search():
    """On the step (whose refutations are many: a face flat on the floor cannot touch the step's
    edge with one of its own edges), a sample of the refuted pairs: the longer, independent
    witness search finds no witness, and at every pose of A it tries, B's refuted pair is apart
    (the touch rule's claim, checked by an independent distance program)."""
    sc = load_scenario("step")
    res = enumerate_ecfs(sc.obj, sc.env)
    ctx, dec = _decide_sample(res, every=40)
    refuted = [(a, b, o) for a, b, o in dec if isinstance(o, str)]
    assert refuted, "the sample holds refuted pairs"
    rng = np.random.default_rng(7)
    for a, b, rule in refuted[::4]:
        assert not _long_search(ctx, res, a, b, rng, turns=256), (a, b, rule)
        if rule in ("touch", "reach"):  # both claim B's PC apart at every pose of A
            by = Refuter(ctx, a)
            bad = [pc for pc in b if by.refute(CF([pc])) == rule]
            assert bad
            for p in [*res.witnesses[a], *res.sample_poses(a, 8, rng, 0.5)]:
                assert min(_touch_gap(ctx, p, pc.obj, pc.other) for pc in bad) > 1e-6


def _step_of_height(tmp_path, h, lift=0.0):
    """The shipped step with its top at height ``h`` above the floor, all of it ``lift`` up."""
    from importlib import resources

    text = (resources.files("gclosure") / "scenarios" / "step.toml").read_text()
    text = text.replace("point = [0, 0, 0.15]", f"point = [0, 0, {h + lift}]")
    text = text.replace("point = [0, 0, 0]", f"point = [0, 0, {lift}]")
    path = tmp_path / f"step-{h}-{lift}.toml"
    path.write_text(text)
    return load_scenario(path)


@pytest.mark.parametrize("lift", [0.0, 1.3])
@pytest.mark.parametrize("h,refuted", [(0.15, True), (0.45, True), (0.55, False), (0.9, False)])
def test_reach_rule_a_vertex_too_high_for_the_riser(tmp_path, h, refuted, lift):
    """The step's 0.8 x 0.6 x 0.5 box leaning with its 0.8 x 0.5 face f1 flat on the riser and
    standing on its bottom edge e5 (perpendicular to f1), rolled about the riser's normal: the
    vertex v4 of f1 diagonal to e5 is 0.5 cos φ + 0.8 sin φ high, φ in (0, π/2), so never lower
    than 0.5.  It can touch the riser alone only where the riser is: refuted by the reach rule
    exactly when the step is lower than 0.5 (the touch program, linear in the pose, refutes
    none of these).  Lifting the box off the riser is never refuted.  The same with the whole
    scene 1.3 up."""
    sc = _step_of_height(tmp_path, h, lift)
    ctx = Scene(sc.obj, sc.env)
    a = parse_cf("(f1,F2), (e5,F1)")
    assert sorted(sc.obj.primitive("e5").vertices) == [0, 4]  # the labels this test reads
    for b in (parse_cf("(v4,F2)"), parse_cf("(v1,F1), (v4,F2)")):
        assert refute(ctx, a, b) == ("reach" if refuted else None), (h, b)
    assert refute(ctx, a, parse_cf("(e5,F1)")) is None


def test_reach_refutations_on_the_step_hold_against_a_longer_search():
    """The shipped step's pairs the reach rule refutes from a box leaning on the riser (f1 flat
    on it, standing on e5): the longer, independent witness search finds no pose of B, and at
    every pose of A it tries the refuted PC's two closures are apart (distance program)."""
    sc = load_scenario("step")
    res = enumerate_ecfs(sc.obj, sc.env)
    ctx = Scene(sc.obj, sc.env)
    a = parse_cf("(f1,F2), (e5,F1)")
    rng = np.random.default_rng(8)
    poses = [*res.witnesses[a], *res.sample_poses(a, 8, rng, 0.5)]
    for b in (parse_cf("(v4,F2)"), parse_cf("(v1,F1), (v4,F2)")):
        assert relaxes(res, a, b) and refute(ctx, a, b) == "reach"
        assert not _long_search(ctx, res, a, b, rng, turns=256), b
    assert min(_touch_gap(ctx, p, "v4", "F2") for p in poses) > 0.3  # 0.5 - 0.15, and more


def test_a_vertex_that_reaches_the_riser_only_at_some_turns_of_a(monkeypatch):
    """Step: A = the box with edge e1 on the riser and vertex v3 on the floor; B = v2 (an end of
    e1) alone on the riser.  Only at few turns of A is v2 below the step's edge (at A's
    witnesses and most drawn poses it is above, off the riser), so the second stage's rounds 1-5
    miss the edge and round (6), the drawn poses of A nearest to touching B first, confirms it:
    the witness is a pose of B within a step of a pose of A."""
    import gclosure.gcr as gcr
    from gclosure.gcr import gcr_into

    sc = load_scenario("step")
    res = enumerate_ecfs(sc.obj, sc.env)
    ctx = Scene(sc.obj, sc.env)
    a, b = parse_cf("(e1,F2), (v3,F1)"), parse_cf("(v2,F2)")
    assert sorted(sc.obj.primitive("v2").vertices) == [1]
    assert relaxes(res, a, b) and refute(ctx, a, b) is None
    G = gcr_into(res, b)
    assert G.has_edge(a, b)
    w = G.edges[a, b]["witness"]
    assert pose_cf(ctx, w) == b
    drawn = gcr._drawn_poses(res, a)
    assert any(gcr._near(ctx, p, w, 1e-4) for p in drawn)
    heights = [(p.rotation @ sc.obj.vertices[1] + p.translation)[2] for p in drawn]
    assert min(heights) < 0.15 < np.median(heights)  # v2 above the riser at most turns
    monkeypatch.setattr(gcr, "NEAR_STARTS", 0)  # rounds 1-5 only (round 7 finds it too)
    monkeypatch.setattr(gcr, "DENSE_STARTS", 0)
    assert (a, b) in gcr_into(res, b).graph["undecided"]


def test_reach_rule_extremes_match_dense_sampling():
    """The range of u·d over an object edge's or vertex's normal cone (unit u), as the reach
    rule computes it, against dense sampling of the cone on an irregular polyhedron: no sample
    beyond the range, and the range's ends reached by samples within 1 % of |d|."""
    from gclosure.refutations import _extremes

    rng = np.random.default_rng(11)
    obj = ConvexObject.from_points(rng.normal(size=(14, 3)) * [1.0, 0.7, 0.5])
    ctx = Scene(obj, Environment([Solid("floor", np.array([[0, 0, 1.0]]), np.array([0.0]),
                                        [0.5], ["F1"])]))
    labels = [lab for lab in obj.primitives if obj.primitive(lab).kind in ("edge", "vertex")]
    for lab in labels[::3]:
        N = ctx.FN[sorted(obj.primitive(lab).faces)]
        W = rng.dirichlet(np.full(len(N), 0.3), size=20000) @ N
        U = W / np.linalg.norm(W, axis=1, keepdims=True)
        D = rng.normal(size=(3, 3))
        lo, hi = _extremes(ctx, lab, D, [])
        vals = U @ D.T
        assert vals.min() >= lo - 1e-12 and vals.max() <= hi + 1e-12, lab
        scale = np.linalg.norm(D, axis=1).max()
        assert vals.min() <= lo + 0.01 * scale and vals.max() >= hi - 0.01 * scale, lab


def test_parallel_faces_turn_rule():
    """A box held between a floor and a ceiling at its height: with its bottom and top flat, a
    vertex on the floor and one on the ceiling need opposite object directions in their normal
    cones, so only antipodal vertices are not refuted by the turn rule; the refuted pairs have
    no witness in a long search from the pose."""
    obj = ConvexObject.box([0.8, 0.6, 0.5])
    env = Environment([Solid("floor", np.array([[0, 0, 1.0]]), np.array([0.0]), [0.5], ["F1"]),
                       Solid("ceiling", np.array([[0, 0, -1.0]]), np.array([-0.5]), [0.5],
                             ["F2"])])
    ctx = Scene(obj, env)
    pose = Pose.of(np.eye(3), np.array([0.0, 0.0, 0.25]))
    a = pose_cf(ctx, pose)
    (bot,) = [pc.obj for pc in a if pc.other == "F1"]
    (top,) = [pc.obj for pc in a if pc.other == "F2"]
    rng = np.random.default_rng(3)
    refuted = 0
    for v in obj.boundary(bot):
        for u in obj.boundary(top):
            if obj.primitive(v).kind != "vertex" or obj.primitive(u).kind != "vertex":
                continue
            b = parse_cf(f"({v},F1), ({u},F2)")
            antipodal = np.allclose(obj.position(v), -obj.position(u))
            rule = refute(ctx, a, b)
            assert (rule is None) == antipodal, (b, rule)
            if rule is not None:
                refuted += 1
                assert not _long_search(ctx, None, a, b, rng, poses=[pose], turns=1024)
    assert refuted == 12


@pytest.mark.slow
def test_corner_small_is_decided_the_same_for_seeds_0_1_2():
    """corner-small: no pair undecided and the same edge set for seeds 0, 1, 2 (minutes)."""
    sc = load_scenario("corner-small")
    res = enumerate_ecfs(sc.obj, sc.env)
    edges = []
    for seed in (0, 1, 2):
        G = gcr_graph(res, seed=seed)
        assert G.graph["pairs"]["undecided"] == 0, G.graph["undecided"][:5]
        edges.append({frozenset(e) for e in G.edges()})
    assert edges[0] == edges[1] == edges[2]


def _taking_scalar(src, dst):
    """The rotation taking src[k] to dst[k], one pair at a time (the reference for the aimed
    turns, which are built in batches)."""
    if len(src) == 1:
        a, b = src[0], dst[0]
        v = np.cross(a, b)
        sn, cs = np.linalg.norm(v), float(a @ b)
        if sn <= 1e-12:
            return np.eye(3)
        from scipy.spatial.transform import Rotation
        return Rotation.from_rotvec(v / sn * np.arctan2(sn, cs)).as_matrix()

    def frame(x, y):
        e2 = y - (y @ x) * x
        e2 = e2 / np.linalg.norm(e2)
        return np.column_stack([x, e2, np.cross(x, e2)])

    return frame(dst[0], dst[1]) @ frame(src[0], src[1]).T


def _aimed_scalar(aim, s):
    """_Aim.rotations written out pair by pair, as the docstring of _Aim states them."""
    from gclosure.gcr import AIM_SPLITS

    def unit(v):
        return v / np.linalg.norm(v)

    out = []
    for m, D, _ in aim.faces[:2]:
        for d in D:
            out.append(aim.R @ _taking_scalar([m], [unit(m + s * d)]).T)
    for i in range(min(2, len(aim.faces))):
        for j in range(min(2, len(aim.faces))):
            if i == j:
                continue
            mi, Di, gi = aim.faces[i]
            mj, Dj, _ = aim.faces[j]
            c = float(mi @ mj)
            if 1 - abs(c) <= 1e-9:
                continue
            for di in Di:
                for k in AIM_SPLITS:
                    yi = unit(mi + s * (di + k * s * gi))
                    for dj in Dj:
                        t = mj + s * dj
                        perp = t - (t @ yi) * yi
                        if np.linalg.norm(perp) <= 1e-12:
                            continue
                        yj = c * yi + np.sqrt(max(0.0, 1 - c * c)) * unit(perp)
                        out.append(aim.R @ _taking_scalar([mi, mj], [yi, yj]).T)
    return np.array(out).reshape(-1, 3, 3)


def test_aimed_turns_are_the_pairwise_construction():
    """The corner's aimed turns (built in batches) against the same turns built one pair of
    directions at a time: the same list, in the same order, to rounding."""
    from gclosure.gcr import _Aim, _candidates

    sc = load_scenario("corner")
    res = enumerate_ecfs(sc.obj, sc.env)
    ctx, prims, _, valid, valid_pcs, _ = nodes_of(res)
    seen = 0
    for a in prims[::25]:
        for b in _candidates(res, a, valid, valid_pcs):
            aim = _Aim(ctx, a, res.witnesses[a][0], b)
            for s in (1e-2, 1e-4):
                got, want = aim.rotations(s), _aimed_scalar(aim, s)
                assert got.shape == want.shape, (a, b)
                np.testing.assert_allclose(got, want, rtol=0, atol=1e-14)
                seen += len(got)
    assert seen > 1000  # two-face pairs among them (the cusps)


def test_batched_walks_repeat_the_one_pair_walks():
    """The first walks of many pairs run as one batch (gcr._first_walks); each pair's outcome must
    be, bit for bit, what its own walk gives alone — refutation, then the first walk, then the
    second stage, from the pair's own random stream — so the graph cannot depend on how the
    work is chunked (workers, clusters).  A sample of corner's CFs, all their relaxations."""
    from gclosure.gcr import _candidates, _decide, _deep_witness

    sc = load_scenario("corner")
    res = enumerate_ecfs(sc.obj, sc.env)
    ctx, prims, nodes, valid, valid_pcs, index = nodes_of(res)
    items = [(ia, prims[ia]) for ia in range(0, len(prims), 45)]
    batched = dict(_decide(res, ctx, items, valid, valid_pcs, index, seed=5))
    kinds = set()
    for ia, a in items:
        want = []
        for b in _candidates(res, a, valid, valid_pcs):
            rule = refute(ctx, a, b)
            if rule is None:
                rule = _witness(ctx, a, res.witnesses[a], b,
                                np.random.default_rng([5, ia, index[b]]))
                if rule is None:
                    rule = _deep_witness(ctx, res, a, b, np.random.default_rng([ia, index[b], 2]))
                    kinds.add("deep")
            want.append((index[b], rule))
        got = batched[ia]
        assert [ib for ib, _ in got] == [ib for ib, _ in want]
        for (ib, g), (_, w) in zip(got, want):
            if isinstance(w, Pose):
                assert isinstance(g, Pose), (a, nodes[ib])
                assert np.array_equal(g.rotation, w.rotation), (a, nodes[ib])
                assert np.array_equal(g.translation, w.translation), (a, nodes[ib])
                kinds.add("witness")
            else:
                assert g == w, (a, nodes[ib])
    assert kinds == {"witness", "deep"}  # both stages are in the sample


def test_an_edge_on_the_riser_tilts_onto_its_lower_vertex():
    """On the step, an edge of the box flat on the 0.15 m riser while it reaches above the step:
    only its lower vertex can stay on the riser.  Every listed witness has the other end down,
    so only the second stage's turns end over end about the riser's normal (round 4) reach a
    pose of A from which the edge tilts off; the witness is a pose of B (re-checked)."""
    from gclosure.gcr import _deep_witness

    sc = load_scenario("step")
    res = enumerate_ecfs(sc.obj, sc.env)
    ctx = Scene(sc.obj, sc.env)
    a, b = parse_cf("(e1,F2)"), parse_cf("(v1,F2)")
    assert relaxes(res, a, b) and refute(ctx, a, b) is None
    assert all(_witness(ctx, a, [w], b, np.random.default_rng(0)) is None
               for w in res.witnesses[a])  # the random walk from the listed witnesses fails
    w = _deep_witness(ctx, res, a, b, np.random.default_rng(1))
    assert w is not None and pose_cf(ctx, w) == b


def test_a_first_order_motion_crosses_the_step_edge():
    """The box on its side against the riser, {(f1,F1), (f5,F2)}, tilting onto a vertical edge
    crossing the step's edge and one far floor vertex, {(e9,E2), (v1,F1)}: the linear program
    over first-order motions (round 5) gives the motion; the poses along it at 10⁻² and 10⁻⁴ are
    poses of B, and the second is within 20·10⁻⁴ (rad, scale) of A's witness."""
    from gclosure.gcr import _first_order_witness, _near

    sc = load_scenario("step")
    res = enumerate_ecfs(sc.obj, sc.env)
    ctx = Scene(sc.obj, sc.env)
    a, b = parse_cf("(f1,F1), (f5,F2)"), parse_cf("(e9,E2), (v1,F1)")
    assert relaxes(res, a, b) and refute(ctx, a, b) is None
    found = [(w, _first_order_witness(ctx, a, w, b)) for w in res.witnesses[a][:4]]
    w, p = next((w, p) for w, p in found if p is not None)
    assert pose_cf(ctx, p) == b and _near(ctx, w, p, 1e-4)


def test_collinear_rule_an_edge_kept_parallel_to_an_edge_of_its_face():
    """A box standing on the floor with a vertical edge flat against a crate's side (the crate
    shorter than the box): that edge can cross the crate's top edge (not refuted), but never
    its vertical side edge, which it stays parallel to at every pose of A (refuted by the
    collinear rule: meeting that edge would put A's contact on the edge itself).  The longer,
    independent witness search finds no witness of the refuted pair from poses of A slid all
    along the face up to that edge, and does find one of the kept pair."""
    from scipy.spatial.transform import Rotation

    obj = ConvexObject.box([0.4, 0.3, 0.6])
    lo, hi = np.array([0.5, -0.25, 0.0]), np.array([1.0, 0.25, 0.5])
    A = np.vstack([np.eye(3), -np.eye(3)])
    crate = Solid("crate", A, np.concatenate([hi, -lo]), [0.5] * 6, [None] * 6)
    floor = Solid("floor", np.array([[0, 0, 1.0]]), np.array([0.0]), [0.5], ["F1"])
    env = Environment([floor, crate])
    ctx = Scene(obj, env)
    R = Rotation.from_euler("z", np.pi / 4).as_matrix()
    X = obj.vertices @ R.T
    poses = [Pose.of(R, np.array([0.5 - X[:, 0].max(), y - X[np.argmax(X[:, 0]), 1], 0.3]))
             for y in (0.1, 0.2, 0.24, 0.249)]
    a = pose_cf(ctx, poses[0])
    assert all(pose_cf(ctx, p) == a for p in poses)
    (edge,) = [pc.obj for pc in a if pc.other != "F1"]
    side = env.feature(next(pc.other for pc in a if pc.other != "F1"))
    feats = env.solids[1].features

    def crate_edge(direction, axis, value):  # the edge of the side along direction at x_axis
        return next(f.label for f in feats if f.kind == "edge" and side.planes <= f.planes
                    and np.allclose(np.abs(f.direction), direction)
                    and np.isclose(f.point[axis], value))
    vertical = crate_edge([0, 0, 1], 1, 0.25)
    top = crate_edge([0, 1, 0], 2, 0.5)
    refuted, kept = CF([PC(edge, vertical)]), CF([PC(edge, top)])
    assert refute(ctx, a, refuted) == "collinear"
    assert refute(ctx, a, kept) is None
    rng = np.random.default_rng(11)
    assert not _long_search(ctx, None, a, refuted, rng, poses=poses, turns=1024)
    assert _long_search(ctx, None, a, kept, rng, poses=poses, turns=1024)


def test_a_turn_about_the_contact_line_tilts_off_at_second_order(monkeypatch):
    """The box on its side against the riser, {(f1,F1), (f3,F2)}, tilting onto the vertical
    edge e5 crossing the step's edge and the far floor vertex v2 on the same side,
    {(e5,E2), (v2,F1)}: no first-order motion opens e5's lower corner from both the floor and
    the riser (round 5 finds nothing from A's first four witnesses at WITNESS_STEPS; its cusp
    motions open it at CUSP_STEPS), and the turn about the line through the crossing point and
    v2 opens it at second order (round 5b).  Checked without
    pose_cf (whose tolerance cannot resolve a θ² opening at small θ): along the exact turn, at
    θ from 0.4 down to 10⁻³, v2 stays on the floor and every other vertex is above it, every
    vertex below the step's top is off the riser, and e5 meets the riser's plane at the step's
    height — for both ends of the family."""
    from scipy.spatial.transform import Rotation

    from gclosure.gcr import _contact_gaps, _first_order_witness, _pivot_witness

    sc = load_scenario("step")
    res = enumerate_ecfs(sc.obj, sc.env)
    ctx = Scene(sc.obj, sc.env)
    a, b = parse_cf("(f1,F1), (f3,F2)"), parse_cf("(e5,E2), (v2,F1)")
    assert relaxes(res, a, b) and refute(ctx, a, b) is None
    ws = res.witnesses[a][:4]
    import gclosure.gcr as gcr

    with monkeypatch.context() as m:
        m.setattr(gcr, "CUSP_STEPS", ())
        assert all(_first_order_witness(ctx, a, w, b) is None for w in ws)
    cusp = [_first_order_witness(ctx, a, w, b) for w in ws]
    assert any(p is not None for p in cusp)
    assert all(pose_cf(ctx, p) == b for p in cusp if p is not None)
    found = [(w, _pivot_witness(ctx, a, w, b)) for w in ws]
    w, p = next((w, p) for w, p in found if p is not None)
    assert pose_cf(ctx, p) == b
    # the same family checked by hand: the riser is the plane x = 0 (free side x < 0) below
    # the step's top z = h, the floor z = 0
    step = sc.env.solids[1]
    h = float(step.b[list(step.A[:, 2]).index(1.0)])
    e5 = sorted(sc.obj.primitive("e5").vertices)
    (v2,) = sc.obj.primitive("v2").vertices
    crossing, floor_point = [g[1] for g in _contact_gaps(ctx, w, b)]
    u = (floor_point - crossing) / np.linalg.norm(floor_point - crossing)
    turned = np.asarray(p.rotation) @ np.asarray(w.rotation).T
    axis = Rotation.from_matrix(turned).as_rotvec()
    sense = np.sign(axis @ u)
    assert np.linalg.norm(np.cross(axis, u)) < 1e-9  # the witness is a turn about that line
    for theta in (0.4, 0.1, 1e-2, 1e-3):
        Q = Rotation.from_rotvec(sense * theta * u).as_matrix()
        X = sc.obj.vertices @ (Q @ np.asarray(w.rotation)).T + Q @ (w.translation - crossing) \
            + crossing
        assert abs(X[v2, 2]) < 1e-12
        assert np.delete(X[:, 2], v2).min() > 0
        low = X[:, 2] < h
        assert (X[low, 0] < 0).all()
        lo, hi = X[e5[0]], X[e5[1]]
        s = -lo[0] / (hi[0] - lo[0])  # where e5 meets the riser's plane
        assert 0 < s < 1
        meet = lo + s * (hi - lo)
        assert abs(meet[2] - h) < 1e-9


@pytest.mark.parametrize("a, b", [
    ("(e1,F1), (e3,F2)", "(e3,E2)"),           # (i): A holds the edge itself on the riser
    ("(e1,F1), (f1,E2)", "(e3,E2), (v1,F1)"),  # (ii): A holds e3's face on the step's edge
])
def test_collinear_rule_an_edge_kept_parallel_by_a_parallel_edge_on_the_floor(a, b):
    """On the step, A holds an edge e1 on the floor and touches the step with e3 (parallel to
    e1: every pose of A keeps it horizontal) on the riser, or with e3's face f1 on the step's
    edge: e3 is parallel to the step's edge at every pose of A, so meeting it would put A's
    contact with the step on the edge's line — refuted by the collinear rule from the two
    floor-and-riser normals, or from the floor normal and f1's.  Checked independently: at A's
    witnesses and 24 poses drawn in A's stratum, e3 is parallel to E2; the longer witness search
    finds no pose of B; and a pair of the same kind whose edge crosses the step's edge is not
    refuted."""
    sc = load_scenario("step")
    res = enumerate_ecfs(sc.obj, sc.env)
    ctx = Scene(sc.obj, sc.env)
    a, b = parse_cf(a), parse_cf(b)
    assert relaxes(res, a, b)
    assert refute(ctx, a, b) == "collinear"
    rng = np.random.default_rng(5)
    poses = [*res.witnesses[a], *res.sample_poses(a, 24, rng, 0.5)]
    assert all(pose_cf(ctx, q) == a for q in poses)
    e3 = sorted(sc.obj.primitive("e3").vertices)
    d = sc.obj.vertices[e3[1]] - sc.obj.vertices[e3[0]]
    dE = np.asarray(sc.env.feature("E2").direction, float)
    for q in poses:
        Rd = np.asarray(q.rotation) @ d
        assert np.linalg.norm(np.cross(Rd / np.linalg.norm(Rd), dE)) < 1e-9
    assert not _long_search(ctx, res, a, b, rng, poses=poses, turns=512)
    crossing = parse_cf("(e2,F1), (f2,F2)"), parse_cf("(e7,E2)")
    assert relaxes(res, *crossing) and refute(ctx, *crossing) is None


def test_a_vertex_below_the_step_edge_at_few_poses_of_a_is_reached_from_dense_draws():
    """A box with edge e3 on the riser and v1 on the floor, relaxing onto e3's end v4 alone on
    the riser, {(v1,F1), (v4,F2)}: at A's witnesses v4 is above the step's edge, so neither the
    first-order motion nor the turn about B's contact line starts there.  Round 7 draws 4,096
    perturbations of A's witnesses at once (`draw_poses`: every pose kept is a pose of A); a
    few put v4 below the step's top, and the first-order motion from the nearest gives a pose
    of B: checked by hand, v4 on the riser below the step's top and v1 on the floor, every
    other vertex off both, within a step of a drawn pose of A."""
    from gclosure import gcr

    sc = load_scenario("step")
    res = enumerate_ecfs(sc.obj, sc.env)
    ctx = Scene(sc.obj, sc.env)
    a, b = parse_cf("(e3,F2), (v1,F1)"), parse_cf("(v1,F1), (v4,F2)")
    assert relaxes(res, a, b) and refute(ctx, a, b) is None
    (v4,) = sc.obj.primitive("v4").vertices
    (v1,) = sc.obj.primitive("v1").vertices

    def height(p, v):
        return float((np.asarray(p.rotation) @ sc.obj.vertices[v] + p.translation)[2])

    assert all(height(w, v4) > 0.15 for w in res.witnesses[a])
    assert all(gcr._first_order_witness(ctx, a, w, b) is None
               and gcr._pivot_witness(ctx, a, w, b) is None for w in res.witnesses[a][:4])
    drawn = gcr._dense_poses(res, a)
    assert len(drawn) > 100 and all(pose_cf(ctx, p) == a for p in drawn[::25])
    low = [p for p in drawn if height(p, v4) < 0.15]
    assert 0 < len(low) < len(drawn) / 10
    found = None
    for w in gcr._nearest_poses(ctx, b, drawn)[:gcr.DENSE_STARTS]:
        found = gcr._first_order_witness(ctx, a, w, b) or gcr._pivot_witness(ctx, a, w, b)
        if found is not None:
            break
    assert found is not None and pose_cf(ctx, found) == b
    X = sc.obj.vertices @ np.asarray(found.rotation).T + found.translation
    assert abs(X[v1, 2]) < 1e-9 and abs(X[v4, 0]) < 1e-9 and 0 < X[v4, 2] < 0.15
    others = [i for i in range(len(X)) if i not in (v1, v4)]
    assert (X[others, 2] > 1e-9).all() and (X[others][X[others, 2] < 0.15, 0] < -1e-9).all()
    assert any(gcr._near(ctx, w, found, 1e-2) for w in drawn)


def test_a_wedge_on_its_end_face_tilts_about_a_floor_edge_only_square_to_the_wall():
    """The tutorial's wedge standing on its triangular end face f1, its vertical edge e5 on the
    wall, relaxing onto the floor edge e1 of that face with e5 still on the wall: the wedge can
    tilt about e1 keeping e5 on the wall only when e1 is square to the wall (a turn about e1
    moves e5 within the wall's plane then, and out of it at any other turn of A).  At A's
    witnesses e1 is not square, and neither the first-order motion nor the turn about B's
    contact points finds a pose; round 5c scans A's turns about the floor's normal for the
    branch point of B's orientations and turns off it.  Checked by hand at the witness: e1 on
    the floor and e5 on the wall at both ends, f1's third vertex lifted off the floor, and e1
    square to the wall within 10⁻⁴ rad."""
    from pathlib import Path

    from gclosure import gcr

    sc = load_scenario(Path(__file__).parent.parent / "docs" / "examples" / "wedge.toml")
    res = enumerate_ecfs(sc.obj, sc.env)
    ctx = Scene(sc.obj, sc.env)
    a, b = parse_cf("(e5,F2), (f1,F1)"), parse_cf("(e1,F1), (e5,F2)")
    assert relaxes(res, a, b) and refute(ctx, a, b) is None
    e1 = sorted(sc.obj.primitive("e1").vertices)
    e5 = sorted(sc.obj.primitive("e5").vertices)
    (third,) = set(sc.obj.primitive("f1").vertices) - set(e1)
    wall = np.array([1.0, 0.0, 0.0])

    def off_square(p):  # the angle between e1 and the wall's normal
        d = np.asarray(p.rotation) @ (sc.obj.vertices[e1[1]] - sc.obj.vertices[e1[0]])
        return np.arccos(min(1.0, abs(d @ wall) / np.linalg.norm(d)))

    ws = res.witnesses[a][:4]
    assert all(off_square(w) > 1e-2 for w in ws)
    assert all(gcr._first_order_witness(ctx, a, w, b) is None
               and gcr._pivot_witness(ctx, a, w, b) is None for w in ws)
    p = next(p for p in (gcr._branch_witness(ctx, a, w, b) for w in ws[:2]) if p is not None)
    assert pose_cf(ctx, p) == b
    X = sc.obj.vertices @ np.asarray(p.rotation).T + p.translation
    assert np.abs(X[e1, 2]).max() < 1e-9 and np.abs(X[e5, 0] + 0.5).max() < 1e-9
    assert X[third, 2] > 1e-6
    assert off_square(p) < 1e-4


def test_collinear_rule_a_face_edge_along_a_crate_edge_with_the_faces_apart():
    """The shipped crate: the box flat on the floor and flat against the crate's side F2, its
    left vertical edge e1 (the face f1 lies to its right) kept parallel to the crate's vertical
    edges by its fixed orientation.  e1 can only meet the crate's right edge E2 (F2 lies to its
    left) where the box has slid off the crate's side: the faces lie on the two sides of the
    common line, so the contact is a line, not f1 on F2 — refuted by the collinear rule's third
    case.  Checked independently: sliding A's witness along the side until e1 is on E2's line
    gives no pose of A, while on the left edge E4 (F2 to its right, like f1) it does, and that
    pair is not refuted."""
    from scipy.spatial.transform import Rotation

    sc = load_scenario("crate")
    ctx = Scene(sc.obj, sc.env)
    a = parse_cf("(f1,F2), (f6,F1)")
    # a pose of A built by hand (no enumeration): f6 down, f1 against the crate's side y = -0.25
    nf = [sc.obj.face_normals[int(f[1:]) - 1] for f in ("f6", "f1")]
    R = Rotation.align_vectors([[0, 0, -1.0], [0, 1.0, 0]], nf)[0].as_matrix()
    V = sc.obj.vertices @ R.T
    w = Pose.of(R, np.array([0.75 - V[:, 0].mean(), -0.25 - V[:, 1].max(), -V[:, 2].min()]))
    assert pose_cf(ctx, w) == a
    e1 = sorted(sc.obj.primitive("e1").vertices)
    X = sc.obj.vertices[e1] @ np.asarray(w.rotation).T + w.translation
    for label, refuted in (("E2", True), ("E4", False)):
        b = CF([PC("e1", label)])
        assert sc.obj.primitive("e1").vertices <= sc.obj.primitive("f1").vertices
        assert (refute(ctx, a, b) == "collinear") is refuted
        E = sc.env.feature(label)
        d = np.asarray(E.direction, float)
        assert np.linalg.norm(np.cross(X[1] - X[0], d)) < 1e-12  # parallel
        off = X[0] - np.asarray(E.point, float)
        off = off - (off @ d) * d
        assert abs(off[1]) < 1e-12 and abs(off[2]) < 1e-12  # the side's slide (x) closes it
        aligned = Pose.of(w.rotation, w.translation - off)
        assert (pose_cf(ctx, aligned) == a) is not refuted


def _crate_pose(sc, down, side, x):
    """A pose of the shipped crate's box with face ``down`` flat on the floor and face ``side``
    flat against the crate's side y = -0.25 (from the front, y < -0.25), centred at ``x``."""
    from scipy.spatial.transform import Rotation

    nf = [sc.obj.face_normals[int(f[1:]) - 1] for f in (down, side)]
    R = Rotation.align_vectors([[0, 0, -1.0], [0, 1.0, 0]], nf)[0].as_matrix()
    V = sc.obj.vertices @ R.T
    return Pose.of(R, np.array([x - V[:, 0].mean(), -0.25 - V[:, 1].max(), -V[:, 2].min()]))


def _held_on_two_corners(sc, p, on_floor, on_side):
    """Checked by hand, without pose_cf: at ``p`` vertex ``on_floor`` is on the floor and every
    other vertex above it; ``on_side`` is on the crate's side y = -0.25 inside its rectangle
    and every other vertex in front of it."""
    X = sc.obj.vertices @ np.asarray(p.rotation).T + p.translation
    (vf,), (vs,) = sc.obj.primitive(on_floor).vertices, sc.obj.primitive(on_side).vertices
    assert abs(X[vf, 2]) < 1e-12 and np.delete(X[:, 2], vf).min() > 1e-9
    assert abs(X[vs, 1] + 0.25) < 1e-12 and np.delete(X[:, 1], vs).max() < -0.25 - 1e-9
    assert 0.5 < X[vs, 0] < 1.0 and 0.0 < X[vs, 2] < 0.5


def test_a_box_tilting_onto_two_corners_against_the_crate_opens_at_second_order():
    """The shipped crate: the box on its side (f1 down) with its end face f2 flat against the
    crate's side F2, tilting onto its corner v1 on the floor and v2 on the side,
    {(v1,F1), (v2,F2)}.  No first-order motion opens every other corner (the corner v6 above v2
    stays in the side's plane: a cusp); the motion that opens them most opens v6 by the product
    of its two turns, ~step², which pose_cf resolves at CUSP_STEPS.  At the smallest of those
    the edge from v2 up to v6 lies within 10⁻⁶ rad of the side's plane, 3·10⁻⁴ above the
    crate's bottom edge E1: the axis E1 × that edge is then tight within the contact tolerance
    and names (e7, E1), two features 3·10⁻⁴ apart, which pose_cf used to read as a degenerate
    contact.  The witness is checked by hand as well."""
    from gclosure.gcr import CUSP_STEPS, _first_order_witness, _near

    sc = load_scenario("crate")
    ctx = Scene(sc.obj, sc.env)
    a, b = parse_cf("(f1,F1), (f2,F2)"), parse_cf("(v1,F1), (v2,F2)")
    w = _crate_pose(sc, "f1", "f2", 0.75)
    assert pose_cf(ctx, w) == a and refute(ctx, a, b) is None
    p = _first_order_witness(ctx, a, w, b)
    assert p is not None and pose_cf(ctx, p) == b and _near(ctx, w, p, min(CUSP_STEPS))
    _held_on_two_corners(sc, p, "v1", "v2")
    X = sc.obj.vertices @ np.asarray(p.rotation).T + p.translation
    v2, v6 = sorted(sc.obj.primitive("e7").vertices)
    edge = (X[v6] - X[v2]) / np.linalg.norm(X[v6] - X[v2])
    assert abs(edge[1]) < 1e-6  # e7 nearly in the side's plane
    assert 1e-4 < X[v2, 2] < 1e-3  # v2 just above the crate's bottom edge


def test_a_corner_at_the_foot_of_the_crate_side_rises_up_it_from_a_shifted_pose():
    """The box on its side (f1 down) with its long face f3 flat against the crate's side F2,
    tilting onto its edge e3 on the floor and its corner v1 on the side.  Centred on the side,
    the 0.6 m face overhangs both ends of the 0.5 m side, so v1 is off it and no motion starts
    there; a shift along the side puts v1 on it, but v1 sits on the floor at the foot of the
    side, so a shift that wants every vertex strictly inside the side's rectangle finds nothing.
    With a margin per inequality (``partial``) v1 may stay on the floor's level while the box
    slides along the side, and from there rolling about e3 lifts v1 up the side."""
    from gclosure.gcr import _first_order_witness, _shifted_poses

    sc = load_scenario("crate")
    ctx = Scene(sc.obj, sc.env)
    a, b = parse_cf("(f1,F1), (f3,F2)"), parse_cf("(e3,F1), (v1,F2)")
    w = _crate_pose(sc, "f1", "f3", 0.75)
    assert pose_cf(ctx, w) == a and refute(ctx, a, b) is None
    assert _first_order_witness(ctx, a, w, b) is None
    rng = np.random.default_rng(0)
    assert _shifted_poses(ctx, a, w, b, rng) == []
    shifted = _shifted_poses(ctx, a, w, b, rng, partial=True)
    assert shifted and all(pose_cf(ctx, q) == a for q in shifted)
    q = shifted[0]
    (v1,) = sc.obj.primitive("v1").vertices
    X = sc.obj.vertices @ np.asarray(q.rotation).T + q.translation
    assert 0.5 < X[v1, 0] < 1.0 and abs(X[v1, 2]) < 1e-12  # on the side's foot, inside it
    p = _first_order_witness(ctx, a, q, b)
    assert p is not None and pose_cf(ctx, p) == b
    X = sc.obj.vertices @ np.asarray(p.rotation).T + p.translation
    e3 = sorted(sc.obj.primitive("e3").vertices)
    assert np.abs(X[e3, 2]).max() < 1e-12 and np.delete(X[:, 2], e3).min() > 1e-9
    assert abs(X[v1, 1] + 0.25) < 1e-12 and np.delete(X[:, 1], v1).max() < -0.25 - 1e-9
    assert 0.5 < X[v1, 0] < 1.0 and 0.0 < X[v1, 2] < 0.5


def test_a_face_flat_on_the_crate_side_tilts_off_onto_the_crate_corner():
    """The box standing on its edge e3, leaning with its face f3 flat against the crate's side
    F2, the face covering the side's top corner V3; it can tilt off the side onto that corner
    alone, {(f3,V3)}.  B's contact point at A's pose is the corner itself, not the whole
    overlap of f3 with the side (which A holds flat and every motion must open): with the
    overlap as B's points no motion opens anything.  The witness is checked by hand."""
    from gclosure.gcr import _contact_gaps, _first_order_witness

    sc = load_scenario("crate")
    ctx = Scene(sc.obj, sc.env)
    a, b = parse_cf("(e3,F1), (f3,F2)"), parse_cf("(f3,V3)")
    psi = 1.2  # the box's turn in the side's plane: the object's down direction (0, -cos, sin)
    s, c = np.sin(psi), np.cos(psi)
    R = np.array([[0, s, c], [1, 0, 0], [0, c, -s]])  # +x (f3's normal) towards the crate
    w = Pose.of(R, np.array([1.0715, -0.4, 0.1 * c + 0.3 * s]))
    assert pose_cf(ctx, w) == a and refute(ctx, a, b) is None
    corner = np.asarray(sc.env.feature("V3").point, float)
    assert all(np.linalg.norm(g[1] - corner) < 1e-6 for g in _contact_gaps(ctx, w, b))
    p = _first_order_witness(ctx, a, w, b)
    assert p is not None and pose_cf(ctx, p) == b
    X = sc.obj.vertices @ np.asarray(p.rotation).T + p.translation
    n = np.asarray(p.rotation) @ sc.obj.face_normals[2]  # f3's outward normal
    assert X[:, 2].min() > 1e-9  # off the floor
    assert abs(n @ (corner - X[sorted(sc.obj.primitive("f3").vertices)[0]])) < 1e-12  # V3 on f3
    crate = sc.env.solids[1]
    V = np.array([f.point for f in crate.features if f.kind == "vertex"], float)
    gaps = (V - X[sorted(sc.obj.primitive("f3").vertices)[0]]) @ n
    assert np.sort(gaps)[1] > 1e-9  # every other crate corner beyond f3's plane


def test_a_leaning_face_reaches_the_crate_corner_from_a_covering_pose():
    """The box standing on its edge e5, its face f4 flat against the crate's side F7, tilting
    onto the side's top corner V4 and the floor vertex v5, {(f4,V4), (v5,F1)}.  Centred on the
    side the face does not cover the corner, so no motion starts there; round 8's poses of A
    slide the box along the side until the corner is inside the face, and the first-order
    motion from one of them is the witness, checked by hand as well."""
    from scipy.spatial.transform import Rotation

    from gclosure.gcr import _covering_poses, _first_order_witness

    sc = load_scenario("crate")
    ctx = Scene(sc.obj, sc.env)
    a, b = parse_cf("(e5,F1), (f4,F7)"), parse_cf("(f4,V4), (v5,F1)")
    psi = 0.9  # the lean: the object's down direction between +x and -z (e5's normal cone)
    down = np.array([np.sin(psi), 0.0, -np.cos(psi)])
    R = Rotation.align_vectors([[1.0, 0, 0], [0, 0, -1.0]], [[0, 1.0, 0], down])[0].as_matrix()
    V = sc.obj.vertices @ R.T
    w = Pose.of(R, np.array([0.5 - V[:, 0].max(), 0.0, -V[:, 2].min()]))
    assert pose_cf(ctx, w) == a and refute(ctx, a, b) is None
    assert _first_order_witness(ctx, a, w, b) is None
    covering = _covering_poses(ctx, a, w, b)
    assert covering and all(pose_cf(ctx, q) == a for q in covering)
    p = next(p for p in (_first_order_witness(ctx, a, q, b) for q in covering) if p is not None)
    assert pose_cf(ctx, p) == b
    X = sc.obj.vertices @ np.asarray(p.rotation).T + p.translation
    (v5,) = sc.obj.primitive("v5").vertices
    assert abs(X[v5, 2]) < 1e-12 and np.delete(X[:, 2], v5).min() > 1e-9
    n = np.asarray(p.rotation) @ sc.obj.face_normals[3]  # f4's outward normal
    x0 = X[sorted(sc.obj.primitive("f4").vertices)[0]]
    corner = np.asarray(sc.env.feature("V4").point, float)
    assert abs(n @ (corner - x0)) < 1e-12  # V4 on f4's plane
    crate = sc.env.solids[1]
    Vc = np.array([f.point for f in crate.features if f.kind == "vertex"], float)
    assert np.sort((Vc - x0) @ n)[1] > 1e-9  # every other crate corner beyond it
