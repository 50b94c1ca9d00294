"""Tier 1: sanity values, the engine against a brute-force oracle per labelled combination,
invariance under relabelling, and stability of the sampled maxima."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import oracle_tier1 as O
from gclosure.cli import main
from gclosure.contacts import CF, PC, Mode
from gclosure.geometry import ConvexObject
from gclosure.tier1 import ModeSpace, Tier1Settings
from gclosure.wrenches import point_bases, rank, robot_bases

L = 1.0


def _face_points():
    return np.array([[0.3, -0.2, -0.5], [-0.3, -0.2, -0.5], [0.1, 0.25, -0.5]])


@pytest.mark.parametrize("pts,static,expect", [
    (_face_points(), True, 6), (_face_points(), False, 3),
    (_face_points()[:2], True, 5), (_face_points()[:2], False, 2),
    (_face_points()[:1], True, 3), (_face_points()[:1], False, 1),
])
def test_contact_sanity_values(pts, static, expect):
    n = np.array([0, 0, 1.0])
    assert int(rank(point_bases(pts, n, static, L))) == expect


def test_transporters_on_one_face():
    box = ConvexObject.box([1, 1, 1])
    rng = np.random.default_rng(1)
    rows = []
    for _t, want in zip(range(1, 4), (3, 5, 6)):
        c, k = robot_bases(box, "universal-joint", "f2", 0.8, (0, 0), rng, box.scale)
        rows.append(k)
        assert int(rank(np.vstack(rows))) == want


def test_pushers_active_dimension(shared):
    """W^ac with p pushers (one per face, no passive robots, free object): min(6, 1 + p)."""
    ms = shared.mode_space("corner", samples=4)  # ModeSpace(corner, Tier1Settings(samples=4))
    for c, cls in enumerate(ms.robots.classes):
        if cls.part("ps"):
            continue
        p = cls.size()
        assert ms.dac[0, ms.cls_asig[c]] == min(6, 1 + p), str(cls)


@pytest.fixture(scope="module")
def corner_small(shared):
    ms = shared.mode_space("corner-small")  # ModeSpace(load_scenario("corner-small")), read-only
    return ms.sc, ms


@pytest.mark.parametrize("name", ["floor-box", "corner-small"])
def test_counts_match_brute_force(shared, name):
    ours = shared.mode_space(name).counts()  # ModeSpace(load_scenario(name)).counts()
    theirs = O.brute_force_counts(name)
    assert ours == {k: theirs[k] for k in ours}


def test_every_labelled_combination_matches_brute_force(corner_small):
    """Dimensions of all 148,810 accessible labelled combinations, against the oracle that
    computes each one directly (so relabelled combinations are computed independently)."""
    sc, ms = corner_small
    table = O.brute_force_table("corner-small")
    seen = 0
    for e, ecf in enumerate(ms.ecf_list):
        mask = ms.access_mask(e)
        for c in np.flatnonzero(mask):
            for rcf in ms.robots.expand(ms.robots.classes[c]):
                key = (str(ecf), str(rcf))
                want = table[key]
                got = (int(ms.dps[e, ms.cls_psig[c]]), int(ms.dac[ms.ecf_pcf[e], ms.cls_asig[c]]))
                assert got == tuple(want), (key, got, want)
                seen += 1
    assert seen == len(table) == ms.counts()["combinations"]


def test_mode_set_matches_brute_force(corner_small):
    sc, ms = corner_small
    mine = {(str(m.ecf), str(m.rcf)) for m in ms.modes()}
    assert mine == O.brute_force_modes("corner-small")


@pytest.fixture(scope="module")
def corner(shared):
    ms = shared.mode_space("corner")  # ModeSpace(load_scenario("corner")), read-only
    return ms.sc, ms


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_relabelling_keeps_validity_and_dimensions(corner, data):
    sc, ms = corner
    e = data.draw(st.integers(0, len(ms.ecf_list) - 1))
    c = data.draw(st.integers(0, len(ms.robots) - 1))
    ecf = ms.ecf_list[e]
    rcfs = list(ms.robots.expand(ms.robots.classes[c]))
    rcf = rcfs[data.draw(st.integers(0, len(rcfs) - 1))]
    # a random permutation of the labels of each robot type
    perm = {}
    for rt in sc.robot_types:
        labs = list(rt.labels)
        shuffled = data.draw(st.permutations(labs))
        perm.update(zip(labs, shuffled))
    moved = CF(PC(pc.obj, perm[pc.other], pc.state) for pc in rcf)
    assert ms.dims(ecf, rcf) == ms.dims(ecf, moved)
    assert ms.accessible(ecf, rcf) == ms.accessible(ecf, moved)
    assert ms.is_mode(Mode(ecf, rcf)) == ms.is_mode(Mode(ecf, moved))


@pytest.mark.parametrize("name", ["floor-box", "corner-small", "step-manipulators"])
def test_dimensions_are_stable(shared, name):
    # base = ModeSpace(sc, enumerate_ecfs(sc.obj, sc.env), Tier1Settings(samples=6)): the
    # defaults, so the shared (read-only) one
    base = shared.mode_space(name)
    sc, res = base.sc, base.res
    more = ModeSpace(sc, res, Tier1Settings(samples=16, seed=1))
    fewer = ModeSpace(sc, res, Tier1Settings(samples=2, seed=2))
    # more samples never lower a class's maximum, and 6 already reach it
    assert (more.dps >= fewer.dps).all() and (more.dac >= fewer.dac).all()
    assert np.array_equal(base.dps, more.dps) and np.array_equal(base.dac, more.dac)


def test_initial_and_goal_are_modes(shared):
    for name in ["corner", "corner-small", "floor-box", "step-manipulators"]:
        ms = shared.mode_space(name, samples=4)  # ModeSpace(sc, settings=Tier1Settings(samples=4))
        sc = ms.sc
        assert ms.is_mode(sc.initial) and ms.is_mode(sc.goal), name


def test_count_reports_tier1(capsys):
    assert main(["count", "floor-box", "--json", "-"]) == 0
    rep = json.loads(capsys.readouterr().out)
    c = rep["counts"]
    assert c["rcfs"] == 43 and c["combinations"] == 2135 and c["modes_tier1"] == 690
    assert c["transitions_all_pairs"] == 2135 * 2134 // 2 and c["modes_tier2"] is None


def test_check_explains(capsys):
    args = ["check", "corner", "--ecf", "(f6,F1)dn, (f1,F2)dn, (f2,F3)st", "--rcf", "(f3,r1)ac",
            "--json", "-"]
    assert main(args) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["accessible"] and rep["tier1"] == {"dim_ps": 6, "dim_ac": 2, "pass": True}
    assert main(["check", "corner", "--ecf", "(f2,F3)st", "--rcf", "(f2,r7)ps"]) == 0
    out = capsys.readouterr().out
    assert "not accessible: f2 lies on the environment" in out
    assert main(["check", "corner", "--ecf", "(e5,F3)dn", "--rcf", "(f3,r1)ac"]) == 0
    assert "2 + 2 = 4 < 7" in capsys.readouterr().out


@pytest.mark.parametrize("ecf,rcf,needle", [
    ("(f2,F3", "", "cannot read '(f2,F3'"),
    ("(f2,F3)st", "(f3,r12)ac", "unknown robot 'r12'"),
    ("(f2,F3)st", "(f3,r7)ps", "a transporter may not touch f3"),
    ("(f2,F3)st", "(f3,r1)ps", "r1 is an active pusher"),
    ("(f2,F9)st", "", "unknown environment primitive 'F9'"),
    ("(f2,F1)st", "", "F1 is frictionless"),
])
def test_check_bad_input(capsys, ecf, rcf, needle):
    assert main(["check", "corner", "--ecf", ecf, "--rcf", rcf]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err
