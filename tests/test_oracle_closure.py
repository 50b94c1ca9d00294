"""Self-checks of the gravity-closure oracle (tests/oracle_closure.py).

They use the package under test only to load scenario data; every expected verdict is derived by
hand (the derivation is in each test's docstring) or is a symmetry / consistency property that the
oracle's code does not build in.

Box conventions (floor-box: 0.6 x 0.4 x 0.8, corner-small: 0.7 x 0.6 x 1.5, centre of mass at the
centre): f1 = -y, f2 = -z (bottom), f3 = +x, f4 = +y, f5 = +z, f6 = -x; e5 = f2 n f3 (the bottom
edge on the +x side, along y), e1 = f1 n f2, e4 = f1 n f6 (vertical), v1 = f1 f2 f3.
"""

from __future__ import annotations

import math
import os
import sys

import numpy as np
import pytest
from scipy import stats

import gclosure

sys.path.insert(0, os.path.dirname(__file__))

from oracle_closure import (  # noqa: E402
    closure_test,
    configuration_generators,
    ecf_at_pose,
    find_closing,
    iter_configurations,
    parse_cf,
)

# tilt (from f2 flat) at which the centre of mass of floor-box is right above e5:
# tan(theta*) = (width / 2) / (height / 2) = 0.6 / 0.8
THETA_STAR = math.degrees(math.atan2(0.6, 0.8))  # 36.87 deg


@pytest.fixture(scope="module")
def floor_box():
    return gclosure.load_scenario("floor-box")


@pytest.fixture(scope="module")
def corner():
    return gclosure.load_scenario("corner-small")


def rot_y(deg: float) -> np.ndarray:
    a = math.radians(deg)
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def tilt(config) -> float:
    """Angle (deg) between the object's bottom normal (-z body) and world -z."""
    down = config["R"] @ np.array([0.0, 0.0, -1.0])
    return math.degrees(math.acos(float(np.clip(-down[2], -1.0, 1.0))))


def moment_about_line(config, point, force, a, b) -> float:
    """Moment of a force at point about the directed line from a to b (world)."""
    d = (b - a) / np.linalg.norm(b - a)
    return float(np.cross(point - a, force) @ d)


def closing_configs(scenario, ecf, rcf, n, seed=0):
    """All closing configurations among n samples (each with its verdict merged in)."""
    out = []
    for c in iter_configurations(scenario, ecf, rcf, n, seed):
        v = closure_test(configuration_generators(c))
        if v["closed"]:
            c.update(v)
            out.append(c)
    return out


# ----------------------------------------------------------------------------------------------
# parsing
# ----------------------------------------------------------------------------------------------
def test_parse_cf():
    assert parse_cf("∅") == [] and parse_cf("{}") == [] and parse_cf("") == []
    assert parse_cf("{(f2,F1)st, (e5,F3)dn}") == [("f2", "F1", "st"), ("e5", "F3", "dn")]
    assert parse_cf("{(f1,r1)ac,(f2,r3)ps}") == [("f1", "r1", "ac"), ("f2", "r3", "ps")]
    with pytest.raises(ValueError):
        parse_cf("{(f2,F1)xx}")


# ----------------------------------------------------------------------------------------------
# the closure LP on hand-made wrench sets
# ----------------------------------------------------------------------------------------------
def test_lp_on_coordinate_sets():
    """+-e_i positively span R^6; e_1..e_6 plus -(sum) is the minimal (7-vector) positive basis;
    e_1..e_6 alone has rank 6 but no positive balance; +-e_1..+-e_5 balances but has rank 5."""
    eye = np.eye(6)
    v = closure_test(np.hstack([eye, -eye]))
    assert v["closed"] and v["rank"] == 6 and v["margin"] > 0.5
    assert closure_test(np.hstack([eye, -eye.sum(axis=1, keepdims=True)]))["closed"]
    v = closure_test(eye)
    assert v["rank"] == 6 and not v["closed"]
    v = closure_test(np.hstack([eye[:, :5], -eye[:, :5]]))
    assert v["rank"] == 5 and not v["closed"]


def test_lp_invariant_under_linear_maps_and_scaling():
    """Positive spanning is invariant under an invertible linear map of R^6 and under positive
    scaling of the columns; random sets of 7..12 vectors are checked against a brute-force
    criterion: a direction y with y.w >= 0 for every column w refutes closure."""
    rng = np.random.default_rng(5)
    verdicts = []
    for _ in range(60):
        m = int(rng.integers(7, 13))
        W = rng.standard_normal((6, m))
        v = closure_test(W)
        Q = np.linalg.qr(rng.standard_normal((6, 6)))[0] @ np.diag(rng.uniform(0.5, 2, 6))
        assert closure_test(Q @ W * rng.uniform(0.1, 10, m))["closed"] == v["closed"]
        # a direction with every column on one side refutes closure
        ys = rng.standard_normal((20000, 6))
        if ((ys @ W) >= 0).all(axis=1).any():
            assert not v["closed"]
        verdicts.append(v["closed"])
    assert any(verdicts) and not all(verdicts)


# ----------------------------------------------------------------------------------------------
# geometry
# ----------------------------------------------------------------------------------------------
def test_contact_check_by_hand(floor_box, corner):
    I = np.eye(3)
    assert ecf_at_pose(floor_box, I, [0, 0, 0.4]) == {"F1": "f2"}
    assert ecf_at_pose(floor_box, I, [0, 0, 0.39]) is None  # penetrates the floor
    assert ecf_at_pose(floor_box, I, [0, 0, 0.5]) == {}
    # tilt about y pivoting on e5 (body x = +0.3, z = -0.4): e5 stays on the floor
    R = rot_y(20.0)
    pivot = np.array([0.3, 0.0, -0.4])
    t = np.array([0.0, 0.0, 0.0]) - R @ pivot
    assert ecf_at_pose(floor_box, R, t) == {"F1": "e5"}
    assert ecf_at_pose(floor_box, rot_y(-20.0), -rot_y(-20.0) @ np.array([-0.3, 0, -0.4])) == {
        "F1": "e7"}
    # the cuboid standing in the corner of corner-small
    assert ecf_at_pose(corner, I, [0.35, 0.3, 0.75]) == {"F1": "f6", "F2": "f1", "F3": "f2"}


@pytest.mark.parametrize("name,ecf,rcf", [
    ("floor-box", "{(e5,F1)st}", "{(f6,r1)ac, (f4,r2)ac}"),
    ("floor-box", "{(v1,F1)dn}", "{(f5,r1)ac}"),
    ("floor-box", "∅", "{(f2,r1)ac}"),
    ("corner-small", "{(f1,F2)dn, (e5,F3)st}", "{(f3,r1)ac, (f2,r3)ps}"),
    ("corner-small", "{(f1,F2)dn, (e7,F1)dn, (e5,F3)st}", "∅"),
    ("corner-small", "{(e4,F2)dn, (f2,F3)st}", "{(f5,r1)ac}"),
    ("corner-small", "{(v1,F3)st}", "{(f2,r3)ps}"),
])
def test_sampled_configurations_are_configurations_of_the_mode(name, ecf, rcf):
    """Every sample reproduces exactly the ECF (first-principles check), robots sit strictly
    inside their faces with the inward normal, push axes inside the robot's cone."""
    scenario = gclosure.load_scenario(name)
    obj = scenario.obj
    want = {env: prim for prim, env, _ in parse_cf(ecf)}
    mus = {lab: rt.mu for rt in scenario.robot_types for lab in rt.labels}
    for c in iter_configurations(scenario, ecf, rcf, n=60, seed=2):
        R, t = c["R"], c["t"]
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12) and np.linalg.det(R) > 0
        assert ecf_at_pose(scenario, R, t) == want
        for rb in c["robots"]:
            fi = next(iter(obj.primitive(rb["face"]).faces))
            n_out = np.asarray(obj.face_normals[fi], float)
            assert np.allclose(rb["normal"], -R @ n_out)
            assert np.allclose(rb["point"], R @ rb["point_object"] + t)
            # strictly inside the face: on its plane and strictly inside the box's other slabs
            x = rb["point_object"]
            half = np.abs(np.asarray(obj.vertices)).max(axis=0)
            k = int(np.argmax(np.abs(n_out)))
            assert abs(x[k] - n_out[k] * half[k]) < 1e-12
            others = [i for i in range(3) if i != k]
            assert (np.abs(x[others]) < half[others]).all()
            if rb["model"] == "actuator-line":
                ang = math.acos(float(np.clip(rb["axis"] @ rb["normal"], -1, 1)))
                assert ang < math.atan(mus[rb["robot"]])


def test_orientations_are_uniform(floor_box, corner):
    """The tilt on an edge is uniform over its whole open range (0, 90 deg) -- also with the face
    f1 held flat against a wall -- and the yaw of a face lying flat is uniform."""
    th = np.array([tilt(c) for c in iter_configurations(floor_box, "{(e5,F1)st}", "∅", 1500)])
    assert th.min() < 1.0 and th.max() > 89.0
    assert stats.kstest(th / 90.0, "uniform").pvalue > 1e-3
    th = np.array([tilt(c) for c in iter_configurations(
        corner, "{(f1,F2)dn, (e5,F3)st}", "∅", 1500, seed=1)])
    assert th.min() < 1.0 and th.max() > 89.0
    assert stats.kstest(th / 90.0, "uniform").pvalue > 1e-3
    yaw = np.array([math.atan2(*(c["R"] @ [1.0, 0, 0])[[1, 0]])
                    for c in iter_configurations(floor_box, "{(f2,F1)st}", "∅", 1500)])
    assert stats.kstest((yaw + math.pi) / (2 * math.pi), "uniform").pvalue > 1e-3


def test_invalid_modes_are_refused(floor_box, corner):
    """An upright cuboid touches a vertical wall with a vertical edge or face, never with a
    bottom edge; a vertical edge cannot touch two perpendicular walls (its normal cone is an open
    90-degree arc, which cannot hold two perpendicular directions); a robot cannot touch a face
    lying on the floor."""
    with pytest.raises(ValueError):
        find_closing(corner, "{(e1,F2)dn, (f2,F3)st}", "∅", n=10)
    with pytest.raises(ValueError):
        find_closing(corner, "{(e4,F1)dn, (e4,F2)dn}", "∅", n=10)
    with pytest.raises(ValueError):
        find_closing(floor_box, "{(f2,F1)st}", "{(f2,r1)ac}", n=10)
    with pytest.raises(ValueError):
        find_closing(floor_box, "{(f2,F1)st}", "{(f2,r9)ac}", n=10)


# ----------------------------------------------------------------------------------------------
# closure facts: floor-box
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("face", ["f1", "f2", "f3", "f4", "f5", "f6"])
def test_box_lying_on_any_face_is_closed(floor_box, face):
    """Friction cones at the four corners of a face on the floor plus gravity through a point
    above the inside of the face: every wrench can be resisted."""
    c = find_closing(floor_box, f"{{({face},F1)st}}", "∅", n=5)
    assert c is not None and c["sample"] == 0 and c["rank"] == 6 and c["margin"] > 0.1


def test_unsupported_and_sliding_box_not_closed(floor_box):
    """Gravity alone (rank 1); a face sliding on the floor has normal forces only, which span
    force z and moments x, y (rank 3): nothing resists a horizontal push."""
    assert find_closing(floor_box, "∅", "∅", n=50) is None
    assert find_closing(floor_box, "{(f2,F1)dn}", "∅", n=300) is None
    c = next(iter_configurations(floor_box, "{(f2,F1)dn}", "∅", 1))
    assert closure_test(configuration_generators(c))["rank"] == 3


def test_box_on_edge_or_vertex_alone_not_closed(floor_box):
    """On an edge alone the contact forces pass through the edge line and have no moment about
    it, so gravity's moment about it (nonzero away from the balance tilt) is never balanced, and
    the rotation about the edge is unresisted anyway.  A vertex alone gives rank <= 4."""
    assert find_closing(floor_box, "{(e5,F1)st}", "∅", n=2000) is None
    assert find_closing(floor_box, "{(e1,F1)st}", "∅", n=300, seed=1) is None
    assert find_closing(floor_box, "{(v1,F1)st}", "∅", n=300) is None


def _moments_about_e5(c):
    """(gravity moment, pusher moment) about the contact edge line, both with the force
    directions of unit size, taken about the directed line v1 -> v5 (body -y -> +y)."""
    pts = c["env_contacts"][0]["points"]  # the two ends of e5, in the order v1, v5
    a, b = pts[0], pts[1]
    g = moment_about_line(c, c["com"], np.array([0.0, 0.0, -1.0]), a, b)
    rb = c["robots"][0]
    p = moment_about_line(c, rb["point"], rb["axis"], a, b)
    return g, p


def test_tilted_box_with_pusher_opposite_the_tilt_closes(floor_box):
    """Tilted on e5 (bottom +x edge) the box leans toward +x.  Below the balance tilt theta*
    (centre of mass over e5 at tan theta* = 0.6/0.8) gravity pulls it back onto f2, and a pusher
    on f6 -- the face opposite the tilt direction, pushing toward +x -- supplies the opposite
    moment about e5, while friction on e5 takes the net force.  So the mode closes for some
    tilt below theta*; in the closing configuration the pusher's moment about e5 opposes
    gravity's (contact forces at e5 have no moment about it)."""
    c = find_closing(floor_box, "{(e5,F1)st}", "{(f6,r1)ac}", n=2000)
    assert c is not None and c["rank"] == 6
    closing = closing_configs(floor_box, "{(e5,F1)st}", "{(f6,r1)ac}", n=300)
    assert any(tilt(x) < THETA_STAR for x in closing)
    for x in closing:
        g, p = _moments_about_e5(x)
        assert g * p < 0


def test_tilted_box_pusher_sides(floor_box):
    """A pusher on f3 (the face the box leans toward, containing e5) pushes along -x body at a
    point r = (0, y, s) from e5 (body frame, s >= 0), so its moment about e5 is -s*a: always
    restoring.  It can only hold the box beyond theta*, where gravity tips it over.  A pusher
    under the raised bottom f2 pushes along +z body from r = (r_x < 0, y, 0): moment -r_x*a > 0,
    always tipping -- it can only hold the box below theta*.  Both do close somewhere."""
    f3 = closing_configs(floor_box, "{(e5,F1)st}", "{(f3,r1)ac}", n=500, seed=1)
    f2 = closing_configs(floor_box, "{(e5,F1)st}", "{(f2,r1)ac}", n=500, seed=2)
    assert f3 and f2
    assert all(tilt(c) > THETA_STAR for c in f3)
    assert all(tilt(c) < THETA_STAR for c in f2)
    for c in f3 + f2:
        g, p = _moments_about_e5(c)
        assert g * p < 0


def test_pusher_along_the_tilt_axis_closes_near_balance(floor_box):
    """A pusher on f1 pushes mostly along e5 (+y); its force components across e5 are at most
    mu = 0.5 of the along-e5 part a, so its moment about e5 is at most 0.5 a * |diagonal| =
    0.5 a (diagonal of the 0.6 x 0.8 side = 1).  Friction (mu 0.5) must take a, with normal
    force at most m g + 0.5 a: a <= 2/3 m g, hence the moment <= m g / 3.  Gravity's moment is
    m g * 0.5 |sin(theta - theta*)|, so closure needs |theta - theta*| <= asin(2/3) = 41.8 deg,
    and near theta* only a tiny moment is needed: the mode is closable (it does not need the
    pusher to lift the box)."""
    closing = closing_configs(floor_box, "{(e5,F1)st}", "{(f1,r1)ac}", n=800, seed=4)
    assert closing
    bound = math.degrees(math.asin(2.0 / 3.0))
    assert all(abs(tilt(c) - THETA_STAR) <= bound for c in closing)


# ----------------------------------------------------------------------------------------------
# closure facts: corner-small
# ----------------------------------------------------------------------------------------------
def test_box_standing_in_the_corner_is_closed(corner):
    """Static face on the floor (closed on its own, as on floor-box) plus two walls."""
    c = find_closing(corner, "{(f6,F1)dn, (f1,F2)dn, (f2,F3)st}", "∅", n=5)
    assert c is not None and c["sample"] == 0
    assert np.allclose(c["R"], np.eye(3), atol=1e-9)
    assert np.allclose(c["t"], [0.35, 0.3, 0.75], atol=1e-9)


def test_frictionless_corner_not_closed(corner):
    """All three contacts sliding: the only forces are +x, +y, +z normals and gravity -z; a
    pull along -x or -y is resisted by nothing."""
    assert find_closing(corner, "{(f6,F1)dn, (f1,F2)dn, (f2,F3)dn}", "∅", n=1000) is None


def test_tilted_against_wall_without_robots_not_closed(corner):
    """Leaning on e5 (along y) with f1 flat on the frictionless wall y = 0: the wall's forces are
    along y, parallel to e5, and have no moment about it; the floor forces at e5 have none
    either, so gravity's moment about e5 is unbalanced."""
    assert find_closing(corner, "{(f1,F2)dn, (e5,F3)st}", "∅", n=500) is None


def test_corner_goal_mode_closes(corner):
    """The task's goal mode: leaning on e5 against wall F2, a transporter (friction cone, mu 0.8)
    under the raised bottom f2 and a pusher on f3 -- the transporter holds the box up against
    gravity's restoring moment, the pusher on f3 and the transporter oppose each other about e5
    (as the f2 / f3 pushers on floor-box), so the mode closes."""
    c = find_closing(corner, "{(f1,F2)dn, (e5,F3)st}", "{(f3,r1)ac, (f2,r3)ps}", n=2000)
    assert c is not None
    assert {r["robot"]: r["model"] for r in c["robots"]} == {"r1": "actuator-line",
                                                           "r3": "universal-joint"}


# ----------------------------------------------------------------------------------------------
# the certificate, re-checked by Newton-Euler
# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name,ecf,rcf", [
    ("floor-box", "{(e5,F1)st}", "{(f1,r1)ac}"),
    ("floor-box", "{(e5,F1)st}", "{(f6,r1)ac}"),
    ("corner-small", "{(f1,F2)dn, (e5,F3)st}", "{(f3,r1)ac, (f2,r3)ps}"),
    ("corner-small", "{(f6,F1)dn, (f1,F2)dn, (f2,F3)st}", "∅"),
])
def test_certificate_is_a_physical_equilibrium(name, ecf, rcf):
    """From the multipliers of a closing configuration, rebuild the force of every contact and
    check: each column is the wrench of its force at its point; total force and total moment
    vanish; every environment / transporter force lies strictly inside its true friction cone
    (a dynamic one is along the normal), a pusher's force is a positive multiple of its axis,
    and the weight is positive."""
    scenario = gclosure.load_scenario(name)
    c = find_closing(scenario, ecf, rcf, n=3000)
    assert c is not None
    W, sources = configuration_generators(c, with_sources=True)
    lam, L, com = c["lam"], c["L"], c["com"]
    assert np.allclose(W, c["generators"]) and (lam > 0).all()
    total_f, total_m = np.zeros(3), np.zeros(3)
    per_source = {}
    for k, (src, p) in enumerate(sources):
        f = lam[k] * W[:3, k]
        assert np.allclose(W[3:, k] * L, np.cross(p - com, W[:3, k]), atol=1e-12)
        total_f += f
        total_m += np.cross(p - com, f)
        per_source.setdefault((src, tuple(np.round(p, 12))), np.zeros(3))
        per_source[(src, tuple(np.round(p, 12)))] += f
    assert np.linalg.norm(total_f) < 1e-9 and np.linalg.norm(total_m) < 1e-9
    for ((kind, i), _p), f in per_source.items():
        if kind == "gravity":
            assert f[2] < 0 and np.allclose(f[:2], 0, atol=1e-15)
            continue
        rec = c["env_contacts"][i] if kind == "env" else c["robots"][i]
        n = rec["normal"]
        fn = f @ n
        ft = np.linalg.norm(f - fn * n)
        assert fn > 0
        if kind == "env" and rec["state"] == "dn":
            assert ft < 1e-12 * fn
        elif kind == "robot" and rec["model"] == "actuator-line":
            assert np.allclose(f / np.linalg.norm(f), rec["axis"])
        else:
            assert ft < rec["mu"] * fn


def test_find_closing_is_deterministic(floor_box):
    a = find_closing(floor_box, "{(e5,F1)st}", "{(f3,r1)ac}", n=500, seed=7)
    b = find_closing(floor_box, "{(e5,F1)st}", "{(f3,r1)ac}", n=500, seed=7)
    assert a is not None and a["sample"] == b["sample"]
    assert np.array_equal(a["R"], b["R"]) and np.array_equal(a["robots"][0]["axis"],
                                                            b["robots"][0]["axis"])
    assert set(a) >= {"R", "t", "com", "env_contacts", "robots", "margin", "rank", "lam",
                      "generators", "sample"}


# ----------------------------------------------------------------------------------------------
# six-axis robots (not in the two shipped scenarios: a small scenario written here)
# ----------------------------------------------------------------------------------------------
SIX_AXIS_TOML = """
[object]
box = [0.6, 0.4, 0.8]

[[environment.solid]]
faces = [{ label = "F1", normal = [0, 0, 1], point = [0, 0, 0], mu = 0.5 }]

[[robots]]
name = "arm"
role = "passive"
model = "six-axis"
count = 1
primitives = "faces"
mu = 0.8
pad = [0.1, 0.1]
"""


def test_six_axis_pad(tmp_path):
    """With the box lifted clear (ECF empty) a pad is its only support.  All four corner forces
    lie in one friction cone (same inward normal n, mu 0.8), so their sum does too, and it must
    balance the weight: +z strictly inside the cone, i.e. angle(n, +z) < atan(0.8) = 38.7 deg.
    Within that range the pad holds the box (moments from unequal corner forces and friction).
    Pad corners lie inside the face, at the pad's side lengths."""
    path = tmp_path / "pad.toml"
    path.write_text(SIX_AXIS_TOML, encoding="utf-8")
    scenario = gclosure.load_scenario(str(path))
    limit = math.degrees(math.atan(0.8))
    for face, z in (("f2", -0.4), ("f1", -0.2)):
        closing = closing_configs(scenario, "∅", f"{{({face},r1)ps}}", n=300, seed=3)
        assert closing
        for c in closing:
            rb = c["robots"][0]
            assert math.degrees(math.acos(rb["normal"][2])) < limit
            corners = rb["pad_corners_object"]
            k = 2 if face == "f2" else 1
            others = [i for i in range(3) if i != k]
            assert np.allclose(corners[:, k], z)
            assert (np.abs(corners[:, others]) < np.array([0.3, 0.2, 0.4])[others]).all()
            d = np.linalg.norm(corners[:, None] - corners[None], axis=2)
            assert np.allclose(np.sort(d.ravel())[-4:], 0.1 * math.sqrt(2))  # square diagonals
