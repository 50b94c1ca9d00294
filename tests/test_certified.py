"""The certified tier 2 (tier2.Tier2.certify, cover.py): verdicts about the whole mode.

Oracles: hand-built generators of explicit configurations sampled inside certified cells (not
cover.py's outer generators), the independent dense sampler of tests/oracle_closure.py (its own
geometry and LP), and closure() re-run on the configurations the search reports.
"""

from __future__ import annotations

import os
import sys

import numpy as np
import pytest

from gclosure import load_scenario
from gclosure.closure import SOLVER_STATUS, Status, closure
from gclosure import so3
from gclosure.contacts import Mode, parse_cf
from gclosure.scene import pose_cf
from gclosure.modegraph import ModeGraph
from gclosure.tier1 import ModeSpace
from gclosure.tier2 import Tier2, Tier2Settings

sys.path.insert(0, os.path.dirname(__file__))

from oracle_closure import find_closing  # noqa: E402
from scenes import box_against_wall  # noqa: E402

def FRICTIONLESS(face: str) -> str:
    return box_against_wall("frictionless", 0.0, 1, [face], "A box on a frictionless floor "
                            "against a frictionless wall, one pusher.")


def _tier2(sc, **kw) -> tuple[Tier2, ModeGraph]:
    mg = ModeGraph(ModeSpace(sc))
    return Tier2(mg, Tier2Settings(filter="certified", **kw)), mg


def _frictionless(tmp_path, face: str):
    p = tmp_path / f"frictionless-{face}.toml"
    p.write_text(FRICTIONLESS(face))
    return load_scenario(str(p))


def _hand_generators(sc, u_up, point, axis):
    """Explicit generators of the frictionless box (f2 on the floor, f1 on the wall) with its
    up vector ``u_up`` — fixed to (0,0,1) by the floor — and one pusher ray: written out here
    from the box's corners, not from cover.py or tier2.py."""
    hx, hy, hz = 0.3, 0.2, 0.4
    L = sc.obj.scale
    cols = []

    def ray(p, f):
        f = np.asarray(f, float) / np.linalg.norm(f)
        cols.append(np.concatenate([f, np.cross(p, f) / L]))

    for sx in (-1, 1):
        for sy in (-1, 1):
            ray(np.array([sx * hx, sy * hy, -hz]), [0, 0, 1])   # floor under f2
        for sz in (-1, 1):
            ray(np.array([sx * hx, -hy, sz * hz]), [0, 1, 0])   # wall against f1
    ray(np.zeros(3), -np.asarray(u_up))                          # gravity
    ray(np.asarray(point), axis)                                 # the pusher
    return np.array(cols)


@pytest.mark.parametrize("face, splits", [("f5", True), ("f3", False)])
def test_frictionless_floor_and_wall_with_one_pusher_is_certified(tmp_path, face, splits):
    """Nothing resists a push along x but the pusher itself: not closed anywhere.  The hull over
    the pusher's whole axis cone balances (the root cell is not certified); after splitting the
    axis cells every cell is, and each cell's wrench separates every configuration sampled in
    it; the independent sampler finds no closing configuration either.  A pusher on f3 pushes
    along −x, which nothing can oppose: the root cell is certified at once."""
    sc = _frictionless(tmp_path, face)
    t2, mg = _tier2(sc)
    e, c = mg.locate(Mode(parse_cf("(f2,F1)dn, (f1,F2)dn"), parse_cf(f"({face},r1)ac")))
    # the counting certificate (three rays outside the floor's subspace) decides it at once
    quick = t2.certify(e, c)
    assert quick.status == Status.NOT_CLOSED and quick.cells == 1 and quick.certified[0][1] is None
    v = t2.certify(e, c, analytic=False)  # the branch and bound alone
    assert v.status == Status.NOT_CLOSED
    assert (v.cells > 1 and len(v.certified) >= 2) == splits
    robots, frames = t2.robots_of(c)
    fr = frames[0]
    rng = np.random.default_rng(0)
    for cell, y, _ in v.certified:
        box, ab = cell.points[0], cell.axes[0]
        for _ in range(200):
            # a point of the face inside the cell's box, an axis inside the cell's square ∩ cone
            P2 = fr.clip(box)
            w = rng.dirichlet(np.ones(len(P2)))
            p = fr.to3((w @ P2)[None])[0]
            while True:
                a, b = rng.uniform(ab.a0, ab.a1), rng.uniform(ab.b0, ab.b1)
                if a * a + b * b < 1:
                    break
            axis = fr.n + 0.5 * (a * fr.t1 + b * fr.t2)
            G = _hand_generators(sc, cell.up.centre(), p, axis)
            assert (G @ (y / np.linalg.norm(y)) <= 1e-7).all()
    assert find_closing(sc, "{(f2,F1)dn, (f1,F2)dn}", f"{{({face},r1)ac}}", n=300) is None


def test_a_pusher_on_f1_holds_the_box_tilted_on_e5():
    """docs used to say this mode never closes; it does for tilts of about 30–45° (the
    independent sampler agrees), and the configuration found re-checks."""
    sc = load_scenario("floor-box")
    t2, mg = _tier2(sc)
    e, c = mg.locate(Mode(parse_cf("(e5,F1)st"), parse_cf("(f1,r1)ac")))
    v = t2.decide(e, c)
    assert v.status == Status.CLOSED and v.margin > 1e-6
    assert t2.check(e, c)[0].status == "not-closed"  # the 6 structured samples miss it
    pose = v.config["pose"]
    assert pose_cf((sc.obj, sc.env), pose) == parse_cf("(e5,F1)")
    again = closure(v.config["generators"])
    assert again.status == "closed"
    tilt = np.degrees(np.arccos(np.clip(pose.rotation[2, 2], -1, 1)))
    assert 0 < tilt < 90
    assert find_closing(sc, "{(e5,F1)st}", "{(f1,r1)ac}", n=2000) is not None


def test_floor_box_every_tier1_mode_is_closed(tmp_path):
    """On floor-box every tier-1 mode closes (the independent sampler finds each one closed);
    the certified filter must find all of them, none undetermined and none pruned — so the
    search answers as on the tier-1 modes (``gclosure count``)."""
    import json

    from gclosure.cli import main

    out, ref = tmp_path / "run.json", tmp_path / "count.json"
    assert main(["run", "floor-box", "--tier2", "certified", "--no-checkpoint", "--quiet",
                 "--transitions", "unverified", "--json", str(out)]) == 0
    assert main(["count", "floor-box", "--quiet", "--json", str(ref)]) == 0
    rep, cnt = json.loads(out.read_text()), json.loads(ref.read_text())
    t2 = rep["tier2"]
    assert t2["filter"] == "certified" and rep["settings"]["tier2"]["filter"] == "certified"
    assert t2["closed"] == rep["counts"]["modes_tier1"] == 690
    assert t2["pruned"] == 0 and t2["undetermined"] == 0 and t2["classes_closed"] == 348
    assert rep["counts"]["modes_tier2"] == 690
    assert rep["counts"]["transitions_tier2"] == rep["counts"]["transitions_tier1"]
    assert rep["search"]["least_cost"] == cnt["search"]["least_cost"]
    assert rep["search"]["least_cost_paths"] == cnt["search"]["least_cost_paths"]


def test_every_solver_status_has_a_verdict_and_only_two_can_decide():
    import clarabel  # noqa: F401

    assert {k for k, v in SOLVER_STATUS.items() if v is None} == {"Solved", "PrimalInfeasible"}
    assert all(v in (None, Status.UNDETERMINED) for v in SOLVER_STATUS.values())


def test_check_says_which_verdict(capsys):
    from gclosure.cli import main

    assert main(["check", "floor-box", "--ecf", "(e5,F1)st", "--rcf", "(f1,r1)ac",
                 "--tier2", "certified"]) == 0
    out = capsys.readouterr().out
    assert "tier 2 (certified): gravity-closed — closed at a configuration" in out
    assert main(["check", "floor-box", "--ecf", "(e5,F1)st", "--rcf", "(f1,r1)ac",
                 "--tier2", "certified", "--budget", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["gclosure: --budget must be >= 1, got 0"]


@pytest.mark.slow
@pytest.mark.parametrize("face", ["f5", "f3", "f4"])
def test_certified_prunes_survive_ten_thousand_samples(tmp_path, face):
    sc = _frictionless(tmp_path, face)
    t2, mg = _tier2(sc)
    e, c = mg.locate(Mode(parse_cf("(f2,F1)dn, (f1,F2)dn"), parse_cf(f"({face},r1)ac")))
    assert t2.certify(e, c).status == Status.NOT_CLOSED
    assert find_closing(sc, "{(f2,F1)dn, (f1,F2)dn}", f"{{({face},r1)ac}}", n=10_000) is None


def _labelled_rcf(ms, c):
    return next(iter(ms.robots.expand(ms.robots.classes[c])))


@pytest.fixture(scope="module")
def corner_small_certified():
    sc = load_scenario("corner-small")
    t2, mg = _tier2(sc)
    return sc, mg, t2.run(workers=2)


@pytest.mark.slow
def test_corner_small_certified_prunes_survive_the_oracle_and_sampled_closures_are_kept(
        corner_small_certified):
    """corner-small, the whole certified run: (a) for certified-pruned classes (20, drawn at
    random) the independent sampler finds no closing configuration in 10⁴ configurations;
    (b) every class the sampled filter closes at K = 128 is kept."""
    sc, mg, res = corner_small_certified
    ms = mg.ms
    pruned = np.argwhere(mg.M & ~res.keep)
    assert len(pruned) > 0
    rng = np.random.default_rng(0)
    for e, c in pruned[rng.permutation(len(pruned))[:20]]:
        rcf = _labelled_rcf(ms, int(c))
        assert find_closing(sc, str(ms.ecf_list[int(e)]), str(rcf), n=10_000) is None, (e, c)
    sampled = Tier2(mg, Tier2Settings(filter="sampled", samples=128)).run(workers=2)
    assert not (sampled.closed & ~res.keep).any()


@pytest.mark.slow
def test_corner_small_undetermined_under_one_percent_of_tier1_modes(corner_small_certified):
    """The issue's target, counted as the report counts modes (labelled): measured 975 of
    115,987 tier-1 modes (0.84 %; 637 of 59,057 classes) on 2026-12-16, 821 (0.71 %; 500
    classes) on 2026-12-17."""
    _, mg, res = corner_small_certified
    mult = np.asarray(mg.ms.mult)
    undet = int((res.undetermined.sum(axis=0) * mult).sum())
    tier1 = int((mg.M.sum(axis=0) * mult).sum())
    assert undet < 0.01 * tier1


TURNING = box_against_wall("turning", 0.0, 2, ["f1", "f6", "f3"], "A box on a frictionless "
                           "floor, a vertical edge on a frictionless wall, two pushers.")


@pytest.mark.parametrize("rcf", ["(f1,r1)ac, (f6,r2)ac", "(f3,r1)ac, (f6,r2)ac"])
def test_a_vertical_edge_on_a_wall_with_two_pushers_is_certified_by_counting(tmp_path, rcf):
    """f2 flat on a frictionless floor, the vertical edge e8 on a frictionless wall at any yaw,
    two pushers: outside the subspace of vertical forces and horizontal moments only the wall
    (its two contact rays differ by a vertical moment) and the two pushers are left — three rays
    cannot positively span the three remaining dimensions.  One analytic cell certifies the whole
    mode; the independent sampler finds no closing configuration, and neither does the branch
    and bound's own search (it is left undetermined or certified, never closed)."""
    p = tmp_path / "turning.toml"
    p.write_text(TURNING)
    sc = load_scenario(str(p))
    t2, mg = _tier2(sc, budget=60)
    e, c = mg.locate(Mode(parse_cf("(f2,F1)dn, (e8,F2)dn"), parse_cf(rcf)))
    v = t2.certify(e, c)
    assert v.status == Status.NOT_CLOSED and v.cells == 1 and v.certified[0][1] is None
    assert "every one of 1 cells" in v.reason
    slow = t2.certify(e, c, analytic=False)
    assert slow.status != Status.CLOSED
    assert find_closing(sc, "{(f2,F1)dn, (e8,F2)dn}", "{" + rcf + "}", n=1500) is None
    # a third pusher would be a fourth ray: then the count decides nothing
    _, model, _ = t2._cover_of(e)
    robots, _ = t2.robots_of(c)
    assert model.quotient_rays(t2._cover_of(e)[0][0], robots) == 3
    assert model.quotient_rays(t2._cover_of(e)[0][0], robots + robots[:1]) == 4


def test_the_pose_pool_does_not_depend_on_who_grew_it():
    """The pool is cached per primitive CF and grown on demand; what a call returns depends on
    (CF, n, horizon) alone: the same poses whether the pool was grown far before, by another
    ECF of the same CF, or not at all — so verdicts do not depend on the order ECFs are
    decided in (workers, chunks, checkpoints)."""
    sc = load_scenario("floor-box")
    mg = ModeGraph(ModeSpace(sc))
    ms = mg.ms
    by_cf: dict = {}
    for e in range(len(ms.ecf_list)):  # ECFs of one CF differ in contact states only
        by_cf.setdefault(int(ms.ecf_pcf[e]), []).append(e)
    a, b = next(es for es in by_cf.values() if len(es) >= 2)[:2]

    def key(poses):
        return [np.concatenate([p.rotation.ravel(), p.translation]).tobytes() for p in poses]

    fresh = Tier2(mg, Tier2Settings(filter="certified")).pose_pool(b, 5)
    grown = Tier2(mg, Tier2Settings(filter="certified"))
    grown.pose_pool(a, 40, 128)  # another ECF of the same CF, far ahead
    assert key(grown.pose_pool(b, 5)) == key(fresh)
    assert len(fresh) == 5 and all(pose_cf((sc.obj, sc.env), p) == ms.pcf_list[
        int(ms.ecf_pcf[b])] for p in fresh)


def test_a_pose_pool_grown_far_ahead_gives_no_more_than_a_fresh_one(corner_small_no_gcr):
    """An edge on a frictionless wall of corner-small: its first 12 draws settle no pose, later
    ones do.  A pool grown far ahead (48 of 384 draws) must still answer a call for one pose
    with none — as a fresh pool does — or a class's verdict would depend on which class (or
    ECF) of its contact formation was decided first."""
    mg = corner_small_no_gcr
    e = mg.ms.ecf_list.index(parse_cf("(e9,F2)dn"))
    fresh = Tier2(mg, Tier2Settings(filter="certified")).pose_pool(e, 1)
    grown = Tier2(mg, Tier2Settings(filter="certified"))
    assert len(grown.pose_pool(e, 8, 32)) > 0   # later draws do give poses
    assert fresh == [] and grown.pose_pool(e, 1) == []


def test_batched_settling_and_centring_repeat_the_one_pose_work(corner_small_no_gcr):
    """The pose pools settle a batch of draws at once (projection, contact planes and one
    pose_cf_many pass) and slide the settled poses over their contacts together: each pose must
    come out exactly as it does alone (settle_pose, _centred on one pose), the slid poses must
    still be poses of the CF, and some must have moved (the slide is not a no-op).  Contact
    formations with a wall (a yaw), an edge and a vertex on the floor."""
    from gclosure.ecf import settle_pose, settle_poses
    from gclosure.tier2 import _centred, _centred_many

    mg = corner_small_no_gcr
    ms = mg.ms
    rng = np.random.default_rng(7)
    checked = moved = 0
    for text in ("(f2,F1)st,(f3,F2)st", "(e5,F1)st", "(v1,F1)st,(e9,F2)dn"):
        cf = parse_cf(text).primitive()
        base = ms.res.witnesses[cf]
        turns = so3.rotvec_matrix(rng.normal(size=(24, 3)) * 0.3)
        Rs = np.array([base[k % len(base)].rotation @ turns[k] for k in range(24)])
        ts = np.array([base[k % len(base)].translation + rng.normal(size=3) * 0.01
                       for k in range(24)])
        batch = settle_poses(ms.ctx, cf, Rs, ts)
        assert batch == [settle_pose(ms.ctx, cf, R, t) for R, t in zip(Rs, ts)]
        poses = [p for p in batch if p is not None]
        assert len(poses) >= 3, text
        slid = _centred_many(ms, cf, poses)
        assert slid == [_centred(ms, cf, p) for p in poses]
        for p, q in zip(poses, slid):
            assert pose_cf((ms.sc.obj, ms.sc.env), q) == cf
            checked += 1
            moved += p != q
    assert checked >= 9 and moved > 0


@pytest.fixture(scope="module")
def corner_small_no_gcr(shared):
    """corner-small's mode graph without GCR edges: tier 2 then draws from each contact
    formation's own witnesses (no 30 s GCR search for tests that do not need it)."""
    import networkx as nx

    ms = shared.mode_space("corner-small")  # ModeSpace(load_scenario("corner-small")), read-only
    gcr = nx.Graph()
    gcr.add_nodes_from(ms.pcf_list)
    return ModeGraph(ms, gcr)


def test_a_transporter_point_is_moved_by_the_block_step(corner_small_no_gcr):
    """A universal joint's point step: friction cones at the shrunk corners of its face; the
    normal forces weigh the new point.  Started at a corner of f2, where the box tilted on e5
    (sliding on the floor) is not held, the step finds a point that holds it on some of the
    first poses; every configuration it returns re-checks, its point inside f2."""
    mg = corner_small_no_gcr
    t2 = Tier2(mg, Tier2Settings(filter="certified"))
    e, c = mg.locate(Mode(parse_cf("(f1,F2)dn, (e5,F3)dn"), parse_cf("(f2,r3)ps")))
    robots, frames = t2.robots_of(c)
    assert [rs.model for rs in robots] == ["universal-joint"]
    fr = frames[0]
    moved = 0
    for pose in t2.pose_pool(e, 8):
        for k in range(len(fr.poly)):
            start = [(fr.to3(fr.poly[k:k + 1])[0], None)]
            conf = t2.configuration(e, pose, robots, frames, start, free="point")
            k0, k1 = conf["cone_index"][0]
            assert k1 - k0 == len(fr.poly)  # a cone at every corner of the face
            if closure(t2.configuration(e, pose, robots, frames, start)["generators"]).status \
                    == "closed":
                continue
            got, _ = t2._polish(e, pose, None, robots, frames, start)
            if got is None:
                continue
            moved += 1
            v, final = got
            assert v.status == "closed" and closure(final["generators"]).status == "closed"
            (_, p, _, _), = final["robots"]
            # inside the face: on its plane and on the inner side of every edge of its polygon
            r = np.asarray(p, float) - fr.c
            assert abs(r @ fr.n) < 1e-9
            assert _inside(np.array([r @ fr.t1, r @ fr.t2]), fr.poly)
    assert moved > 0


@pytest.mark.parametrize("ecf, rcf", [("(v1,F2)dn, (v6,F1)dn, (v7,F3)st", "(f1,r1)ac"),
                                       ("(e7,F1)dn, (v8,F3)st", "(f2,r1)ac, (f6,r2)ac"),
                                       ("(v4,F3)dn, (v6,F2)dn", "(f6,r1)ac, (f2,r3)ps")])
def test_a_shut_pose_has_no_closing_placement(corner_small_no_gcr, ecf, rcf):
    """Tier2._shut: a pose whose relaxation (each robot's cones at the corners of its face) is
    separated holds no closing placement — 40 placements drawn the way the random search draws
    them (points uniform in the face, axes uniform in 0.95 of the cone), each built as an
    explicit configuration and tested, none closes — and the kept wrench is reused: asking
    again costs no solve.  Not vacuous: some pose of the first 16 is shut and some is not."""
    from gclosure.tier2 import _disc

    mg = corner_small_no_gcr
    t2 = Tier2(mg, Tier2Settings(filter="certified"))
    e, c = mg.locate(Mode(parse_cf(ecf), parse_cf(rcf)))
    robots, frames = t2.robots_of(c)
    rng = np.random.default_rng(7)
    seen = set()
    for pose in t2.pose_pool(e, 16):
        shut, n, _ = t2._shut(e, pose, robots, frames)
        seen.add(shut)
        assert n == 1 or (shut and n == 0)
        if not shut:
            continue
        assert t2._shut(e, pose, robots, frames)[:2] == (True, 0)
        for _ in range(40):
            rob = [(fr.to3((rng.dirichlet(np.ones(len(fr.poly))) @ fr.poly)[None])[0],
                    _disc(rng) if rs.model == "actuator-line" else None)
                   for rs, fr in zip(robots, frames)]
            g = t2.configuration(e, pose, robots, frames, rob)["generators"]
            assert closure(g).status != "closed"
    assert seen == {True, False}, seen


def _inside(q, P) -> bool:
    P = np.asarray(P, float)
    d = np.roll(P, -1, axis=0) - P
    cross = d[:, 0] * (q[1] - P[:, 1]) - d[:, 1] * (q[0] - P[:, 0])
    return bool((cross >= -1e-12).all() or (cross <= 1e-12).all())


def _tilt_window_generators(theta: float):
    """floor-box's box (0.6 × 0.4 × 0.8, centre of mass at 0) tilted by ``theta`` about its
    bottom edge e5 (x = 0.3, z = −0.4, along y), the −x side raised; one pusher at the centre of
    f6 (x = −0.3) pushing along f6's inward normal.  Written out here in the object frame, from
    the box's dimensions, not from tier2.py or cover.py."""
    from gclosure.closure import Generators

    c, s = np.cos(theta), np.sin(theta)
    up = np.array([-s, 0.0, c])          # the floor's normal, seen from the object
    g = Generators()
    for y in (-0.2, 0.2):
        g.add_cone(np.array([0.3, y, -0.4]), up, 0.5, 0.8)
    g.add_ray(np.zeros(3), -up, 0.8)     # gravity
    g.add_ray(np.array([-0.3, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), 0.8)
    return g


def _in_tilt_window(theta: float) -> bool:
    """The analytic window: torques about the edge give the push λ = (hx cos θ − hz sin θ)/hz
    (in units of the weight), positive while the centre of mass is behind the edge
    (tan θ < hx/hz = 0.3/0.4); the floor's reaction (−λ cos θ, 1 + λ sin θ) must lie strictly
    inside its friction cone, μ = 0.5."""
    lam = (0.3 * np.cos(theta) - 0.4 * np.sin(theta)) / 0.4
    return bool(lam > 0 and lam * np.cos(theta) < 0.5 * (1 + lam * np.sin(theta)))


def test_the_tilt_window_of_a_fixed_pusher_is_the_analytic_one():
    """With the pusher fixed at the centre of f6 on its normal, the box on e5 is held exactly
    for the tilts of the analytic window (about 10.5°–36.9°): closed inside (strictly interior
    multipliers), certified not closed outside (a separating wrench that re-checks)."""
    from gclosure.closure import separates

    thetas = np.radians(np.arange(1.0, 89.0, 0.5))
    lo = np.degrees(min(t for t in thetas if _in_tilt_window(t)))
    hi = np.degrees(max(t for t in thetas if _in_tilt_window(t)))
    assert 10 < lo < 11 and 36 < hi < 37  # friction below, the centre of mass over e5 above
    for t in thetas:
        deg = np.degrees(t)
        if min(abs(deg - lo), abs(deg - hi)) < 0.6:
            continue  # too near a boundary for a strict margin either way
        g = _tilt_window_generators(t)
        v = closure(g)
        if _in_tilt_window(t):
            assert v.status == "closed" and v.margin > 0, deg
        else:
            assert v.status == "not-closed", deg
            assert v.certificate is not None and separates(g, v.certificate[None])[0], deg


def test_the_mode_is_wider_than_the_fixed_pusher_window():
    """With its point and axis free the pusher holds the box on e5 beyond the fixed window:
    the certified search closes the mode; its configuration re-checks."""
    sc = load_scenario("floor-box")
    t2, mg = _tier2(sc)
    e, c = mg.locate(Mode(parse_cf("(e5,F1)st"), parse_cf("(f6,r1)ac")))
    v = t2.decide(e, c)
    assert v.status == Status.CLOSED
    assert closure(v.config["generators"]).status == "closed"


@pytest.mark.parametrize("rcf", ["(f6,r1)ac", "(f1,r1)ac"])
def test_a_sliding_edge_with_one_pusher_is_ruled_out_by_the_rank_bound(rcf):
    """The box sliding on its edge e5: two normal rays at the edge's ends, gravity and one
    pusher ray — four generators, rank at most 4 < 6, so no configuration closes.  The rank
    bound is tier 1's (dim W^ps + dim W^ac = 2 + 2 < 7): the combination never reaches tier 2,
    and the independent sampler finds no closing configuration either."""
    from gclosure.errors import LabelError

    sc = load_scenario("floor-box")
    mg = ModeGraph(ModeSpace(sc))
    with pytest.raises(LabelError, match=r"tier 1: dim W\^ps \+ dim W\^ac = 2 \+ 2 < 7"):
        mg.locate(Mode(parse_cf("(e5,F1)dn"), parse_cf(rcf)))
    assert find_closing(sc, "{(e5,F1)dn}", f"{{{rcf}}}", n=500) is None


def test_a_cell_straddling_the_window_boundary_is_split_then_resolved():
    """The box on e5 with the pusher held (tiny point and axis boxes) at the centre of f6 on
    its normal: over tilts 36°–45° the window ends at 36.87° (the centre of mass over e5).  The
    root cell straddles it: its outer relaxation closes, yet its centre does not.  Split along
    the tilt, every cell is resolved — certified (a separating wrench that also separates the
    explicit configurations of _tilt_window_generators sampled inside it) or closed at its
    centre's explicit configuration (a class is closed once one configuration is) — any slivers
    left at 36.87° itself shrink with the depth."""
    from gclosure.closure import separates
    from gclosure.cover import ArcUp, AxisBox, Cell, PointBox

    sc = load_scenario("floor-box")
    t2, mg = _tier2(sc)
    e, c = mg.locate(Mode(parse_cf("(e5,F1)st"), parse_cf("(f6,r1)ac")))
    roots, model, _ = t2._cover_of(e)
    robots, frames = t2.robots_of(c)
    (arc,) = roots
    # the up vector seen from the box tilted by θ is (−sin θ, 0, cos θ): the arc's angle is θ
    assert np.allclose(arc.a, [0, 0, 1]) and np.allclose(arc.b, [-1, 0, 0])
    eps, depth = 1e-4, 9
    root = Cell(ArcUp(arc.a, arc.b, np.radians(36), np.radians(45), 0, arc.span),
                (PointBox(-eps, eps, -eps, eps),), (AxisBox(-eps, eps, -eps, eps),))
    edge = np.arctan2(0.3, 0.4)
    certified, closed, unresolved = [], [], []
    splits = 0
    queue = [root]
    while queue:
        cell = queue.pop()
        lo, hi = cell.up.p0, cell.up.p1
        g, _ = model.outer_generators(cell, robots, frames)
        v = closure(g)
        if v.status == "not-closed" and v.certificate is not None:
            y = v.certificate
            assert separates(g, y[None])[0]
            for th in np.linspace(lo, hi, 5):  # the explicit configurations inside
                assert separates(_tilt_window_generators(th), y[None])[0], np.degrees(th)
            certified.append((lo, hi))
            continue
        if cell is root:
            assert v.status == "closed"  # the hull over the straddling cell balances
        mid = (lo + hi) / 2
        if closure(_tilt_window_generators(mid)).status == "closed":
            closed.append((lo, hi))
            continue
        if cell.up.depth >= depth:
            unresolved.append((lo, hi))
            continue
        splits += 1
        queue += list(cell.split_along("up", -1))
    assert splits >= 3 and certified and closed  # the root was split, then resolved
    assert all(lo >= edge - 1e-9 for lo, _ in certified)        # nothing inside is certified
    assert all((lo + hi) / 2 < edge for lo, hi in closed)       # closed where the window is
    width = np.radians(9) / 2 ** depth
    assert all(lo - width <= edge <= hi + width for lo, hi in unresolved)
    assert sum(hi - lo for lo, hi in unresolved) <= 2 * width
    covered = sorted(certified + closed + unresolved)
    assert np.isclose(covered[0][0], np.radians(36)) and np.isclose(covered[-1][1], np.radians(45))
    assert all(np.isclose(a[1], b[0]) for a, b in zip(covered, covered[1:]))  # no gaps


def _slack_at(t2, e, pose, robots, frames, rob):
    conf = t2.configuration(e, pose, robots, frames, rob)
    return closure(conf["generators"]), conf


@pytest.mark.parametrize("ecf, rcf", [("(e6,F3)st, (v2,F2)dn", "∅"),
                                       ("(v4,F3)dn, (v6,F2)dn", "(f6,r1)ac, (f2,r3)ps"),
                                       ("(e7,F1)dn, (v8,F3)st", "(f2,r1)ac, (f6,r2)ac")])
def test_the_margin_gradient_is_the_derivative_of_the_signed_optimum(corner_small_no_gcr, ecf,
                                                                     rcf):
    """Tier2._margin_gradient (the envelope theorem: −y·∂(Gλ)/∂θ from the program's multipliers
    and dual) against central differences of the re-solved optimum, along random directions
    (object turns kept in the orientation constraints' tangent space, robot points in their
    faces, actuator axes in their cones), wherever the optimum is smooth there (the one-sided
    differences agree).  Not vacuous: at least five smooth points per class, and a gradient
    that moves the turn, a point and (with an actuator) an axis."""
    from gclosure.ecf import settle_poses
    from gclosure.scene import alignments
    from gclosure.so3 import rotvec_matrix
    from gclosure.tier2 import _disc

    mg = corner_small_no_gcr
    ms = mg.ms
    t2 = Tier2(mg, Tier2Settings(filter="certified"))
    e, c = mg.locate(Mode(parse_cf(ecf), parse_cf(rcf)))
    cf = ms.pcf_list[int(ms.ecf_pcf[e])]
    W, D = alignments(ms.ctx, cf)
    robots, frames = t2.robots_of(c)
    rng = np.random.default_rng(3)
    h = 1e-5
    smooth = 0
    moved = np.zeros(3, bool)
    for pose in t2.pose_pool(e, 24):
        rob = [(fr.to3((rng.dirichlet(np.ones(len(fr.poly))) @ fr.poly)[None])[0],
                0.5 * _disc(rng) if rs.model == "actuator-line" else None)
               for rs, fr in zip(robots, frames)]
        v, conf = _slack_at(t2, e, pose, robots, frames, rob)
        if v.dual is None or v.status == "closed":
            continue
        grad = t2._margin_gradient(e, pose, robots, frames, rob, conf, v, W, D)
        moved |= [np.abs(grad[0]).max() > 1e-6,
                  any(np.abs(x).max() > 1e-6 for x in grad[1::2]),
                  any(np.abs(x).max() > 1e-6 for x in grad[2::2])]
        # a random direction: the turn in the tangent space, point and axis steps in the plane
        d = [rng.normal(size=x.shape) for x in grad]
        if W:
            J = np.cross(np.array(D), (pose.rotation.T @ np.array(W).T).T)
            _, sv, Vt = np.linalg.svd(J)
            Nb = Vt[int((sv > 1e-9 * sv[0]).sum()):]
            d[0] = Nb.T @ (Nb @ d[0])
        slopes = []
        for s in (-1.0, 1.0):
            R = pose.rotation @ rotvec_matrix((s * h * d[0])[None])[0]
            p = settle_poses(ms.ctx, cf, R[None], pose.translation[None], clear=False)[0]
            if p is None:
                break
            rr = []
            for j, (rs, fr) in enumerate(zip(robots, frames)):
                q, ab = rob[j]
                q = q + s * h * t2.L * (d[1 + 2 * j][0] * fr.t1 + d[1 + 2 * j][1] * fr.t2)
                rr.append((q, None if ab is None else ab + s * h * d[2 + 2 * j]))
            vs, _ = _slack_at(t2, e, p, robots, frames, rr)
            slopes.append(s * (vs.slack - v.slack) / h)
        if len(slopes) < 2 or not np.isfinite(slopes).all():
            continue
        if abs(slopes[0] - slopes[1]) > 1e-3 * max(1.0, abs(slopes[1])):
            continue  # a kink of the optimum between the two sides
        smooth += 1
        want = sum(float(g @ x) for g, x in zip(grad, d))
        assert abs(0.5 * (slopes[0] + slopes[1]) - want) <= 2e-3 * max(1.0, abs(want)), (
            slopes, want)
    assert smooth >= 5, smooth
    assert moved[0] and (not robots or moved[1]), moved
    assert moved[2] == any(rs.model == "actuator-line" for rs in robots), moved


def test_climbing_the_margin_finds_the_leaning_box(corner_small_no_gcr):
    """The box leaning on its edge e6 on the floor with a corner on the frictionless wall F2, no
    robot: it holds itself (the independent sampler finds it closed), yet none of the random
    search's poses closes it; the climb from its best pose does, and what it returns is an
    explicit configuration of the mode whose closure re-checks."""
    mg = corner_small_no_gcr
    ms = mg.ms
    e, c = mg.locate(Mode(parse_cf("(e6,F3)st, (v2,F2)dn"), parse_cf("∅")))
    plain = Tier2(mg, Tier2Settings(filter="certified", climbs=0))
    assert plain.random_search(e, c)[0] is None
    t2 = Tier2(mg, Tier2Settings(filter="certified"))
    found, solves = t2.random_search(e, c)
    assert found is not None
    v, conf = found
    assert v.status == "closed" and v.margin > 0.01
    assert closure(conf["generators"]).status == "closed"
    assert pose_cf(ms.ctx, conf["pose"]) == ms.pcf_list[int(ms.ecf_pcf[e])]
    assert t2.usable(e, conf["pose"])
    sc = load_scenario("corner-small")
    assert find_closing(sc, "{(e6,F3)st, (v2,F2)dn}", "∅", n=500) is not None


def test_climbs_that_stall_at_zero_skip_the_longer_search(corner_small_no_gcr):
    """The box on its edge e10 on the frictionless floor, the transporter under f2 and a pusher
    on f6: every balance the climbs meet leaves some generator idle (their best optimum is zero
    to 10⁻⁶), so the run does not spend the longer random search on it — and the independent
    sampler finds no closing configuration either.  The class stays undetermined (kept)."""
    from gclosure.closure import MARGIN_TOL

    mg = corner_small_no_gcr
    t2 = Tier2(mg, Tier2Settings(filter="certified"))
    e, c = mg.locate(Mode(parse_cf("(e10,F3)dn"), parse_cf("(f2,r3)ps, (f6,r1)ac")))
    found, _ = t2.random_search(e, c)
    assert found is None and abs(t2.climbed) < MARGIN_TOL, t2.climbed
    calls = []
    search = t2.random_search
    t2.random_search = lambda *a, **k: calls.append(a) or search(*a, **k)  # type: ignore
    assert t2.decide(e, c).status == "undetermined"
    assert [a[2:] for a in calls] == [()], calls  # the first search only, no longer one
    sc = load_scenario("corner-small")
    assert find_closing(sc, "{(e10,F3)dn}", "{(f2,r3)ps, (f6,r1)ac}", n=2000) is None


def test_an_ecfs_verdicts_do_not_depend_on_the_ecfs_before_it(corner_small_no_gcr, monkeypatch):
    """What a worker process did before must not change an ECF's record (verdicts, solves): a
    reused separating wrench decides a pose without a solve, and which poses the climbs start
    from follows from it.  With a pose cache small enough to be emptied mid-ECF, the same ECFs
    in opposite orders (as two schedules would hand them out) give the same records."""
    import gclosure.tier2 as t2mod

    monkeypatch.setattr(t2mod, "_ENV_CACHE", 8)
    mg = corner_small_no_gcr
    # ECFs with robots whose searches screen and climb (vertex and edge contacts on the walls);
    # without each ECF's fresh caches two of them differ in their solves
    E = [1595, 1867, 1803, 1915, 1963, 1103]
    fwd = Tier2(mg, Tier2Settings(filter="certified"))
    rev = Tier2(mg, Tier2Settings(filter="certified"))
    a = {e: fwd._one(e) for e in E}
    b = {e: rev._one(e) for e in reversed(E)}
    assert a == b
    assert sum(r[3] for r in a.values()) > 100  # solves: the searches ran


def test_a_class_the_search_closes_closes_its_super_classes_before_their_samples(
        corner_small_no_gcr, monkeypatch):
    """The certified run takes an ECF's classes one at a time, smallest first: once the search
    closes a class, each super-class is closed by it (recorded as ("by", sub-class), the
    sub-class closed and contained in it) and none of the super-class's structured samples is
    solved.  The sampled filter's order (sample by sample over all classes) would have solved
    them before the search ran."""
    mg = corner_small_no_gcr
    t2 = Tier2(mg, Tier2Settings(filter="certified"))
    solved: list = []
    orig = t2.robot_generators

    def counting(c, s):
        solved.append(int(c))
        return orig(c, s)

    monkeypatch.setattr(t2, "robot_generators", counting)
    hows: list = []
    orig_cert = t2._certify_ecf

    def keeping(e, cls, closed, undet, how=None):
        hows.append(how)
        return orig_cert(e, cls, closed, undet, how)

    monkeypatch.setattr(t2, "_certify_ecf", keeping)
    searched_then_implied = 0
    for e in (1595, 1867, 1803, 1915, 1963, 1103):
        solved.clear()
        hows.clear()
        rec = t2._one(e)  # the run's path for one ECF
        how = hows[0]
        closed, undet = set(rec[1]), set(rec[2])
        assert set(how) | undet == set(np.flatnonzero(mg.M[e]).tolist())
        for c, h in how.items():
            if h[0] != "by" or c not in closed:
                continue
            sub = h[1]
            assert sub in closed and (t2.CV[sub] <= t2.CV[c]).all() and sub != c
            assert c not in solved  # implied before any of its samples
            searched_then_implied += how[sub][0] == "config"
        # and no super-class of a class the search closed had a sample solved
        cls = np.flatnonzero(mg.M[e])
        for c, h in how.items():
            if h[0] == "config":
                sup = [int(d) for d in cls if d != c and (t2.CV[c] <= t2.CV[d]).all()]
                assert not set(sup) & set(solved)
    assert searched_then_implied > 0


@pytest.mark.parametrize("face, splits", [("f5", True), ("f3", False)])
def test_the_cheap_step_certifies_with_known_wrenches_only(tmp_path, face, splits):
    """certify(solve=False), the step before the random search: no conic program at all — a
    root cell is certified by a wrench already in the pool or not at all.  With the pool of a
    full branch and bound of the same class: a root certified at once by one wrench (a pusher
    on f3) is certified again with no solve; a root that had to be split (f5: the hull over
    the whole axis cone balances, so no wrench separates it) stays undetermined."""
    sc = _frictionless(tmp_path, face)
    t2, mg = _tier2(sc)
    e, c = mg.locate(Mode(parse_cf("(f2,F1)dn, (f1,F2)dn"), parse_cf(f"({face},r1)ac")))
    empty = t2.certify(e, c, [], analytic=False, solve=False)
    assert empty.status == Status.UNDETERMINED and empty.solves == 0
    pool: list = []
    full = t2.certify(e, c, pool, analytic=False)
    assert full.status == Status.NOT_CLOSED and full.solves > 0 and pool
    again = t2.certify(e, c, list(pool), analytic=False, solve=False)
    assert again.solves == 0
    if splits:
        assert again.status == Status.UNDETERMINED
    else:
        assert again.status == Status.NOT_CLOSED and again.reused == again.cells == 1


def test_branch_and_bound_is_skipped_above_an_undetermined_sub_class(corner_small_no_gcr):
    """The box with edge e2 on the frictionless wall F2 and vertex v5 on the frictionless floor:
    four of its classes stay undetermined, three of them super-classes of another.  A cover of a
    super-class would project onto one of its sub-class (a wrench separating more generators
    separates fewer), so the run spends branch and bound on the smallest undetermined class
    only and keeps the others undetermined.  Run on its own, branch and bound prunes none of the
    skipped classes either: the skip lost no prune here."""
    mg = corner_small_no_gcr
    t2 = Tier2(mg, Tier2Settings(filter="certified"))
    e = mg.ms.ecf_id(parse_cf("(e2,F2)dn, (v5,F1)dn"))
    bb: list = []
    orig = t2.certify

    def recording(e_, c, pool=None, analytic=True, budget=None, inner=None, solve=True):
        if solve:
            bb.append(int(c))
        return orig(e_, c, pool, analytic, budget, inner, solve)

    t2.certify = recording  # type: ignore[method-assign]
    rec = t2._one(e)
    undet = set(rec[2])
    CV = t2.CV
    above = {c for c in undet if any(u != c and (CV[u] <= CV[c]).all() for u in undet)}
    assert len(above) >= 2, (undet, above)
    assert bb and not above & set(bb), (bb, above)  # branch and bound below them only
    assert not above & set(rec[1])  # kept undetermined, not closed, never pruned
    t2.certify = orig  # type: ignore[method-assign]
    for c in sorted(above):
        assert orig(e, c).status != "not-closed", c


def test_a_cover_that_certifies_nothing_in_its_first_cells_stops_there(corner_small_no_gcr,
                                                                       monkeypatch):
    """The box on its edge e10 on the frictionless floor, the transporter under f2 and a pusher
    on f6 (undetermined: the climbs stall at a zero optimum, the independent sampler finds no
    closure, test above): no cell of its cover is certified, after BARREN_CELLS cells or after
    the whole budget, so branch and bound stops at BARREN_CELLS with the same verdict; with a
    certified cell it goes on to the budget (the frictionless floor and wall with a pusher on
    f5, whose root is split before its cells certify: all certified however small the stop)."""
    import gclosure.tier2 as tier2_mod

    mg = corner_small_no_gcr
    t2 = Tier2(mg, Tier2Settings(filter="certified"))
    e, c = mg.locate(Mode(parse_cf("(e10,F3)dn"), parse_cf("(f2,r3)ps, (f6,r1)ac")))
    early = t2.certify(e, c)
    assert early.status == Status.UNDETERMINED and early.cells == tier2_mod.BARREN_CELLS
    assert not early.certified and "no cell of the first" in early.reason
    monkeypatch.setattr(tier2_mod, "BARREN_CELLS", 10**9)
    late = t2.certify(e, c)
    assert late.status == Status.UNDETERMINED and late.cells == t2.st.budget
    assert not late.certified and early.unresolved == late.unresolved == 1.0


def test_a_cover_with_a_certified_cell_is_not_stopped_early(tmp_path, monkeypatch):
    """The frictionless floor and wall with a pusher on f5 (branch and bound alone): its root is
    split before its cells certify.  Stopped where nothing is certified yet (after the root) it
    is undetermined; stopped one cell before it ends, some cells are already certified, so it
    goes on and certifies the whole cover as without the stop."""
    import gclosure.tier2 as tier2_mod

    sc = _frictionless(tmp_path, "f5")
    t2, mg = _tier2(sc)
    e, c = mg.locate(Mode(parse_cf("(f2,F1)dn, (f1,F2)dn"), parse_cf("(f5,r1)ac")))
    full = t2.certify(e, c, analytic=False)
    assert full.status == Status.NOT_CLOSED and full.cells > 2 and len(full.certified) >= 2
    monkeypatch.setattr(tier2_mod, "BARREN_CELLS", 1)
    assert t2.certify(e, c, analytic=False).status == Status.UNDETERMINED
    monkeypatch.setattr(tier2_mod, "BARREN_CELLS", full.cells - 1)
    again = t2.certify(e, c, analytic=False)
    assert again.status == Status.NOT_CLOSED and again.cells == full.cells
    assert len(again.certified) == len(full.certified)
