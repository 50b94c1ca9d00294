"""Forces in newtons (gclosure.forces) on hand-derived cases, and plan files (gclosure.plans):
what they hold, that they re-check in plain numpy, and that tampering is caught."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from gclosure import RobotType, Scenario, ScenarioError, load_scenario, loads_scenario, run
from gclosure.cli import main
from gclosure.configuration import Generator
from gclosure.contacts import parse_pc
from gclosure.forces import G, MARGINS, distribute
from gclosure.plans import check_plan, plan_json

MASS = 20.0
W = MASS * G
HX, HZ = 0.3, 0.4   # floor-box's half sides along x and z


def _tilted(theta: float, pushers=((-0.3, 0.0, 0.0),)) -> list[Generator]:
    """floor-box's box on its edge e5 (x = 0.3, z = −0.4), tilted by ``theta`` with the −x side
    up: two floor cones at the edge's ends, gravity, and pushers on f6 along its inward normal
    (+x), at the given points (object frame, centre of mass at 0)."""
    c, s = np.cos(theta), np.sin(theta)
    up = np.array([-s, 0.0, c])
    gens = [Generator("cone", np.array([HX, y, -HZ]), up, 0.5, "env", parse_pc("(e5,F1)st"))
            for y in (-0.2, 0.2)]
    gens.append(Generator("ray", np.zeros(3), -up, 0.0, "gravity"))
    for i, p in enumerate(pushers, 1):
        gens.append(Generator("ray", np.array(p), np.array([1.0, 0.0, 0.0]), 0.0, "robot",
                              parse_pc(f"(f6,r{i})ac"), f"r{i}"))
    return gens


def _push(theta: float) -> float:
    """Torques about e5: the push that holds the tilt, in units of the weight."""
    return (HX * np.cos(theta) - HZ * np.sin(theta)) / HZ


@pytest.mark.parametrize("deg", [15.0, 20.0, 27.5, 33.0])
def test_one_pusher_holding_a_tilted_box_pushes_what_the_torques_say(deg):
    th = np.radians(deg)
    d = distribute(_tilted(th), MASS)
    assert d.status == "balanced"
    lam = _push(th)
    assert d.robot_forces["r1"] == pytest.approx(lam * W, rel=1e-6)
    floor = next(c for c in d.contacts if c.kind == "environment")
    # the floor's reaction, from the force balance in the tilted frame: (−λ cos θ, 1 + λ sin θ)
    assert floor.normal_force == pytest.approx(W * (1 + lam * np.sin(th)), rel=1e-6)
    assert floor.tangential_force == pytest.approx(W * lam * np.cos(th), rel=1e-6)
    # the margin held back from the floor's cone: the largest of MARGINS the tilt allows
    ratio = lam * np.cos(th) / (1 + lam * np.sin(th)) / 0.5
    assert d.friction_margin == max(m for m in MARGINS if ratio <= 1 - m + 1e-9)


@pytest.mark.parametrize("deg", [5.0, 40.0])
def test_outside_the_tilt_window_there_is_no_balance(deg):
    """Below about 10.5° the floor's friction cannot take the push; above 36.9° the centre of
    mass is past the edge and a pusher on f6 would have to pull."""
    d = distribute(_tilted(np.radians(deg)), MASS)
    assert d.status == "infeasible" and d.friction_margin is None


def test_two_pushers_share_the_load_evenly():
    """Two pushers at y = ±0.1 on f6 with the same axis: by symmetry about y = 0 the least
    largest force is the even split, each half the single pusher's."""
    th = np.radians(25.0)
    d = distribute(_tilted(th, pushers=((-0.3, -0.1, 0.0), (-0.3, 0.1, 0.0))), MASS)
    assert d.status == "balanced"
    half = _push(th) * W / 2
    assert d.robot_forces == pytest.approx({"r1": half, "r2": half}, rel=1e-5)
    assert d.largest_robot_force == pytest.approx(half, rel=1e-5)


def test_a_force_limit_is_respected_or_the_step_has_no_balance():
    th = np.radians(25.0)
    need = _push(th) * W
    ok = distribute(_tilted(th), MASS, limits={"r1": need * 1.01})
    assert ok.status == "balanced" and ok.robot_forces["r1"] <= need * 1.01
    low = distribute(_tilted(th), MASS, limits={"r1": need * 0.9})
    assert low.status == "infeasible" and "force limits" in low.reason


def test_a_box_standing_on_its_corners_shares_its_weight_evenly():
    """Four floor cones at the bottom corners, no robot: the least sum of squares splits the
    weight in four equal vertical forces."""
    up = np.array([0.0, 0.0, 1.0])
    gens = [Generator("cone", np.array([x, y, -HZ]), up, 0.5, "env", parse_pc("(f2,F1)st"))
            for x in (-HX, HX) for y in (-0.2, 0.2)]
    gens.append(Generator("ray", np.zeros(3), -up, 0.0, "gravity"))
    d = distribute(gens, MASS)
    assert d.status == "balanced" and d.robot_forces == {}
    for f in d.generator_forces:
        assert np.allclose(f, [0.0, 0.0, W / 4], atol=1e-6 * W)


def test_max_force_is_a_robot_type_setting():
    rt = RobotType("pusher", "active", "actuator-line", 1, max_force=150)
    assert rt.max_force == 150.0
    with pytest.raises(ScenarioError, match="max_force must be a finite number of newtons > 0"):
        RobotType("pusher", "active", "actuator-line", 1, max_force=0)
    from importlib import resources

    text = (resources.files("gclosure") / "scenarios" / "floor-box.toml").read_text("utf-8")
    sc = loads_scenario(text.replace("mu = 0.5\n", "mu = 0.5\nmax_force = 120\n"))
    assert sc.robot_types[0].max_force == 120.0
    with pytest.raises(ScenarioError, match=r"robots\[1\]\.max_force: value must be > 0"):
        loads_scenario(text.replace("mu = 0.5\n", "mu = 0.5\nmax_force = -1\n"))
    assert isinstance(Scenario(sc.obj, sc.env, [rt]).robot_types[0].max_force, float)


@pytest.fixture(scope="module")
def floor_box_run():
    return run(load_scenario("floor-box"), checkpoint=None, paths=2)


def test_plans_of_floor_box_hold_and_carry_the_documented_keys(floor_box_run):
    sc = load_scenario("floor-box")
    for k in (1, 2):
        doc = plan_json(floor_box_run, k)
        assert check_plan(doc, sc) == []
        json.dumps(doc)  # plain JSON
        steps = doc["steps"]
        assert len(steps) == floor_box_run.search.steps + 1
        for st, (mode, cost, rule) in zip(steps, floor_box_run.search.paths[k - 1]):
            assert st["mode"] == {"ecf": mode.ecf.strings(), "rcf": mode.rcf.strings()}
            assert (st["cost"], st["rule"]) == (cost, rule)
            assert len(st["object"]["position"]) == 3 and len(st["object"]["quaternion"]) == 4
            assert st["forces"]["status"] == "balanced"
            kinds = sorted(c["kind"] for c in st["contacts"])
            assert kinds == sorted(["environment"] * len(mode.ecf) + ["robot"] * len(mode.rcf))
            for c in st["contacts"]:
                assert {"kind", "feature", "state", "point", "normal", "force"} <= set(c)
            total = sum(np.asarray(c["force"]) for c in st["contacts"])
            assert np.allclose(total, [0.0, 0.0, W], atol=1e-6 * W)  # the weight, carried
    # standing on a face needs no push; held on an edge, the pusher carries a real share
    for st in plan_json(floor_box_run, 1)["steps"]:
        push = st["forces"]["largest_robot_force_mg"]
        if st["mode"]["ecf"][0].startswith("(f"):
            assert push == 0.0, st["mode"]
        else:
            assert 0.01 < push < 10.0, st["mode"]


def test_check_plan_catches_tampering(floor_box_run):
    sc = load_scenario("floor-box")
    doc = plan_json(floor_box_run, 1)
    i = next(i for i, s in enumerate(doc["steps"]) if s["mode"]["rcf"])
    contact = next(j for j, c in enumerate(doc["steps"][i]["contacts"]) if c["kind"] == "robot")

    def tampered(edit):
        d = copy.deepcopy(doc)
        edit(d["steps"][i])
        return check_plan(d, sc)

    def push_harder(st):
        st["contacts"][contact]["points"][0]["force"][0] += 5.0

    def move_off(st):  # off the face, along its normal (the torque changes too)
        c = st["contacts"][contact]
        c["points"][0]["point"] = list(np.asarray(c["points"][0]["point"]) + 0.05 * np.asarray(c["normal"]))

    def slip(st):
        env = next(c for c in st["contacts"] if c["kind"] == "environment")
        for p in env["points"]:
            p["force"] = [10 * W, 0.0, p["force"][2]]

    assert any("do not balance" in b for b in tampered(push_harder))
    assert any("off f" in b for b in tampered(move_off))
    assert any("outside its friction cone" in b for b in tampered(slip))

    def tilt_axis(st):  # a pusher's axis turned to lie in its face: outside its cone
        c = st["contacts"][contact]
        n = np.asarray(c["normal"], float)
        t = np.cross(n, [0.0, 0.0, 1.0] if abs(n[2]) < 0.9 else [1.0, 0.0, 0.0])
        c["axis"] = list(t / np.linalg.norm(t))

    bad = tampered(tilt_axis)
    assert any("its axis is outside its friction cone" in b for b in bad), bad
    if np.linalg.norm(doc["steps"][i]["contacts"][contact]["force"]) > 1e-3:
        assert any("not along its axis" in b for b in bad), bad
    assert check_plan({"format": "x"}) == ["not a gclosure plan (format tag missing)"]


def test_verify_rechecks_the_plans_of_a_run_directory(tmp_path, capsys):
    out = tmp_path / "fb"
    assert main(["run", "floor-box", "--out", str(out), "--quiet", "--no-figures",
                 "--no-checkpoint", "--paths", "1"]) == 0
    capsys.readouterr()
    assert (out / "plans" / "path-1.json").is_file()
    # summary.md's path table gives each step's largest robot force, read from the plan
    plan = json.loads((out / "plans" / "path-1.json").read_text())
    rows = [r for r in (out / "summary.md").read_text().splitlines() if r.startswith("| s_")]
    assert len(rows) == len(plan["steps"])
    for row, st in zip(rows, plan["steps"]):
        cell = row.rstrip(" |").rsplit("| ", 1)[1]
        if not st["mode"]["rcf"]:
            assert cell == "–"
        else:
            f = st["forces"]["largest_robot_force"]
            assert cell == f"{f:.1f} N ({f / W:.2f} mg)", row
    assert main(["verify", str(out)]) == 0
    assert "1 plans hold" in capsys.readouterr().out
    p = out / "plans" / "path-1.json"
    doc = json.loads(p.read_text())
    st = next(s for s in doc["steps"] if s["mode"]["rcf"])
    st["contacts"][0]["points"][0]["force"][2] += 50.0
    p.write_text(json.dumps(doc))
    assert main(["verify", str(out)]) == 1
    err = capsys.readouterr().err
    assert "plan does not hold: path-1.json: step" in err and err.count("\n") == 1


def test_a_pusher_chooses_its_axis_to_hold_a_box_off_the_floor_against_two_walls():
    """corner-small's box (0.7 × 0.6 × 1.5 m, 60 kg) off the floor against the frictionless
    walls F1 (its face f6) and F2 (f1), held by one pusher at the centre of f3 whose axis may lie
    anywhere in its friction cone (μ = 0.5).  Only the pusher carries weight: its vertical part
    is mg, at most (1 − δ)μ of its normal part, so the least force is
    mg·√(1 + 1/((1 − δ)μ)²) — 2.69·mg at the friction margin δ = 0.2 — and the wall F1 takes the
    horizontal push at a height that balances the torque (0.35·(1 − δ)μ = 0.14 m above the
    centre, inside f6).  With the axis fixed along the normal there is no balance at all."""
    from gclosure.plans import free_axes

    sc = load_scenario("corner-small")
    mass, mu = sc.obj.mass, 0.5
    gens = [Generator("ray", np.array([-0.35, y, z]), np.array([1.0, 0.0, 0.0]), 0.0, "env",
                      parse_pc("(f6,F1)dn")) for y in (-0.3, 0.3) for z in (-0.75, 0.75)]
    gens += [Generator("ray", np.array([x, -0.3, z]), np.array([0.0, 1.0, 0.0]), 0.0, "env",
                       parse_pc("(f1,F2)dn")) for x in (-0.35, 0.35) for z in (-0.75, 0.75)]
    gens.append(Generator("ray", np.array([0.35, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0]), 0.0,
                          "robot", parse_pc("(f3,r1)ac"), "r1"))
    gens.append(Generator("ray", np.zeros(3), np.array([0.0, 0.0, -1.0]), 0.0, "gravity"))
    assert distribute(gens, mass).status == "infeasible"
    freed = free_axes(sc, gens, {})
    assert [g.kind for g in freed if g.source == "robot"] == ["cone"]
    got = distribute(freed, mass)
    assert got.status == "balanced" and got.friction_margin == MARGINS[0]
    want = mass * G * np.sqrt(1 + 1 / ((1 - MARGINS[0]) * mu) ** 2)
    assert got.largest_robot_force == pytest.approx(want, rel=1e-4)
    (push,) = [c for c in got.contacts if c.kind == "robot"]
    f = push.force / np.linalg.norm(push.force)
    assert f @ np.array([0.0, 0.0, 1.0]) == pytest.approx((1 - MARGINS[0]) * mu / np.sqrt(
        1 + ((1 - MARGINS[0]) * mu) ** 2), rel=1e-4)
