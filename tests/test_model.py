"""Scenarios built in Python (gclosure.model) obey the scenario file's rules, defaults and
located messages; loads_scenario / scenario_from_dict are the file loader on text and dicts;
count, run and check return typed results the same way."""

from __future__ import annotations

import json
import tomllib
from importlib import resources

import numpy as np
import pytest

from gclosure import (CF, CheckResult, ConvexObject, CountResult, Counts, Environment, LabelError,
                      Mode, RobotType, RunResult, Scenario, ScenarioError, Solid, check, count,
                      load_scenario, loads_scenario, parse_cf, run, scenario_from_dict)
from gclosure.model import DEFAULT_PAD, MAX_ROBOTS


def _floor() -> Environment:
    return Environment([Solid("floor", np.array([[0.0, 0.0, 1.0]]), np.array([0.0]), [0.5],
                              ["F1"])])


def _box() -> ConvexObject:
    return ConvexObject.box([0.6, 0.4, 0.8], mass=20.0)


def _floor_box_in_python() -> Scenario:
    """floor-box.toml written in Python, leaning on the defaults (count aside)."""
    return Scenario(_box(), _floor(), [RobotType("pusher", "active", "actuator-line", 2)],
                    initial={"ecf": ["(f2,F1)st"]}, goal={"ecf": "(f+x,F1)st", "rcf": []},
                    name="floor-box")


def _toml_text() -> str:
    return (resources.files("gclosure") / "scenarios" / "floor-box.toml").read_text("utf-8")


def test_python_scenario_matches_the_shipped_file():
    mine, shipped = _floor_box_in_python(), load_scenario("floor-box")
    assert mine.robot_types == shipped.robot_types  # defaults, resolved primitives, labels
    assert (mine.initial, mine.goal) == (shipped.initial, shipped.goal)
    a, b = count(mine, paths=2), count(shipped, paths=2)
    assert a.report["counts"] == b.report["counts"]
    assert a.report["search"] == b.report["search"]


def test_text_and_dict_loaders_are_the_file_loader():
    shipped = load_scenario("floor-box")
    text = _toml_text()
    for sc in (loads_scenario(text, name="floor-box"),
               scenario_from_dict(tomllib.loads(text), name="floor-box")):
        assert sc.name == "floor-box"
        assert sc.robot_types == shipped.robot_types
        assert (sc.initial, sc.goal) == (shipped.initial, shipped.goal)
        assert np.array_equal(sc.obj.vertices, shipped.obj.vertices)
    with pytest.raises(ScenarioError, match=r"^<string>: not valid TOML"):
        loads_scenario("object = [")
    with pytest.raises(ScenarioError, match=r"^mine: robots\[1\]\.mu: friction must be >= 0"):
        loads_scenario(text.replace("mu = 0.5\n", "mu = -0.5\n"), where="mine")
    with pytest.raises(ScenarioError, match=r"^<dict>: object: is required"):
        scenario_from_dict({"environment": {}})
    with pytest.raises(ScenarioError, match=r"^<dict>: must be a table, got list"):
        scenario_from_dict([])  # type: ignore[arg-type]


def test_robot_type_defaults_are_the_files():
    rt = RobotType("p", "active", "actuator-line", 1)
    assert (rt.primitives, rt.max_per_primitive, rt.mu, rt.pad) == ("faces", 1, 0.5, (0.0, 0.0))
    six = RobotType("s", "passive", "six-axis", 1)
    assert six.pad == DEFAULT_PAD
    # the same defaults as a [[robots]] table with only name, role and model
    text = _toml_text()
    head = text[:text.index("[[robots]]")]
    for model in ("actuator-line", "six-axis"):
        sc = loads_scenario(head + f'[[robots]]\nname = "p"\nrole = "active"\nmodel = "{model}"\n'
                            'count = 1\n')
        py = Scenario(_box(), _floor(), [RobotType("p", "active", model, 1)])
        assert sc.robot_types == py.robot_types


@pytest.mark.parametrize("make, where", [
    (lambda: RobotType("p", "active", "actuator-line", 1, primitives="face"),
     "robot type 'p': primitives 'face' is not one of faces, edges, vertices, all"),
    (lambda: RobotType("p", "lazy", "actuator-line", 1), "robot type 'p': role 'lazy'"),
    (lambda: RobotType("p", "active", "actuator-line", count=0), "count must be a whole number"),
    (lambda: RobotType("p", "active", "actuator-line", 1, mu=-0.2), "friction must be a finite"),
    (lambda: RobotType("p", "active", "actuator-line", 1, pad=(0.1, 0.1)), "only six-axis"),
    (lambda: RobotType("p", "active", "six-axis", 1, pad=(0.1, -1.0)), "pad side lengths must be > 0"),
    (lambda: RobotType("p", "active", "actuator-line", 1, primitives=()), "primitives must be"),
    (lambda: Scenario(_box(), _floor(), [RobotType("p", "active", "actuator-line", 1,
                                                   primitives=("f9",))]),
     "scenario scenario: robot_types[1].primitives: 'f9' is not a primitive of the object"),
    (lambda: Scenario(_box(), _floor(), [RobotType("p", "active", "six-axis", 1,
                                                   primitives="edges")]),
     "robot_types[1].primitives: a six-axis robot's pad touches faces only"),
    (lambda: Scenario(_box(), _floor(), [RobotType("p", "active", "actuator-line", 1),
                                         RobotType("p", "passive", "actuator-line", 1)]),
     "robot_types[2].name: robot type 'p' is defined twice"),
    (lambda: Scenario(_box(), _floor(), [RobotType("p", "active", "actuator-line", count=60),
                                         RobotType("q", "active", "actuator-line", count=60)]),
     f"robot_types[2].count: 120 robots in all is more than {MAX_ROBOTS}"),
    (lambda: Scenario(_box(), _floor(), [RobotType("p", "active", "actuator-line", count=2,
                                                   labels=("r2", "r1"))]),
     "robot_types[1].labels: robots are numbered in scenario order"),
    (lambda: Scenario(_box(), _floor(), [], goal={"ecf": "(f9,F1)st"}, name="box"),
     "scenario box: goal.ecf"),
    (lambda: Scenario(_box(), _floor(), [], initial={"ecf": "(f2,F1)st", "rcf": "(f1,r1)ac"}),
     "initial.rcf: (f1,r1)ac: unknown robot 'r1' (this scenario has no robots)"),
    (lambda: Scenario(_box(), _floor(), [], initial={"ecf": "(f2,F1)st", "state": "x"}),
     "initial.state: unknown key"),
    (lambda: Scenario(_box(), _floor(), [], settings={"samples": 0}),
     "settings.samples: must be >= 1, got 0"),
    (lambda: Scenario(_box(), _floor(), [], settings={"costs": {"2a": -1}}),
     "settings.costs.2a: must be >= 0, got -1"),
    (lambda: Scenario(_box(), _floor(), [], settings={"sample": 3}),
     "settings.sample: unknown key"),
    (lambda: Scenario(_box(), [_floor()]), "env must be an Environment, got list"),  # type: ignore[arg-type]
    (lambda: Scenario(_box(), _floor(), RobotType("p", "active", "actuator-line", 1)),  # type: ignore[arg-type]
     "robot_types must be a list of RobotType"),
])
def test_python_construction_gives_located_one_line_errors(make, where):
    with pytest.raises((ScenarioError, LabelError)) as exc:
        make()
    msg = str(exc.value)
    assert where in msg and "\n" not in msg, msg


def test_goal_naming_a_missing_primitive_says_so():
    """Not 'not a geometrically valid contact formation': the primitive does not exist."""
    with pytest.raises(LabelError, match=r"unknown object primitive 'f9' \(the object has f1\.\.f6"):
        Scenario(_box(), _floor(), [], goal={"ecf": "(f9,F1)st"})
    with pytest.raises(LabelError, match=r"unknown object primitive 'f9'"):
        Scenario(_box(), _floor(), [], goal=Mode(parse_cf("(f9,F1)st"), CF()))


def test_the_file_and_python_apply_the_same_robot_rules():
    """Every [[robots]] table below is accepted by both paths or refused by both, and accepted
    ones give the same robot type."""
    text = _toml_text()
    head = text[:text.index("[[robots]]")]
    tables = [
        {"name": "p", "role": "active", "model": "actuator-line"},
        {"name": "p", "role": "active", "model": "actuator-line", "count": 1},
        {"name": "p", "role": "active", "model": "actuator-line", "primitives": "edges"},
        {"name": "p", "role": "active", "model": "actuator-line", "primitives": ["f-z", "f1"]},
        {"name": "p", "role": "active", "model": "actuator-line", "primitives": ["f2", "f-z"]},
        {"name": "p", "role": "active", "model": "actuator-line", "primitives": "face"},
        {"name": "p", "role": "active", "model": "six-axis", "primitives": "vertices"},
        {"name": "p", "role": "switchable", "model": "universal-joint", "count": 3,
         "max_per_primitive": 9},
        {"name": "p", "role": "passive", "model": "six-axis", "pad": [0.2, 0.3]},
        {"name": "p", "role": "passive", "model": "actuator-line", "pad": [0.2, 0.3]},
        {"name": "p", "role": "passive", "model": "actuator-line", "mu": -1},
        {"name": "p", "role": "passive", "model": "actuator-line", "count": 101},
    ]
    tables = tables[:1] + [{"count": 1, **t} for t in tables[1:]]  # the first lacks count
    for t in tables:
        body = "".join(f"{k} = {json.dumps(v)}\n" for k, v in t.items())
        try:
            from_file = loads_scenario(head + "[[robots]]\n" + body).robot_types
        except ScenarioError:
            from_file = None
        try:
            kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in t.items()}
            from_python = Scenario(_box(), _floor(), [RobotType(**kw)]).robot_types
        except (ScenarioError, LabelError, TypeError):  # TypeError: a required argument
            from_python = None
        assert from_file == from_python, t


def test_results_are_typed_and_serialise_as_the_command_does(capsys):
    from gclosure.cli import main

    sc = load_scenario("floor-box")
    c = count(sc, paths=1)
    assert isinstance(c, CountResult) and isinstance(c.counts, Counts)
    assert c.counts.modes_tier1 == c.report["counts"]["modes_tier1"] == c.mode_graph.count_modes()
    assert c.search is not None and c.search.least_cost == c.report["search"]["least_cost"]
    assert json.loads(c.to_json()) == c.report
    main(["count", "floor-box", "--paths", "1", "--quiet"])

    def untimed(text: str) -> list[str]:
        return [x for x in text.strip().splitlines() if not x.startswith("  time ")]

    out = capsys.readouterr().out
    assert untimed(out) == untimed(c.format())
    # the text opens with the two-line legend of the notation it uses
    from gclosure.report import LEGEND

    legend = LEGEND.splitlines()
    assert out.splitlines()[:2] == legend and len(legend) == 2
    for word in ("f/e/v", "F/E/V", "st", "dn", "ac", "ps", "C(combinations, 2)"):
        assert word in LEGEND
    r = run(sc, samples=4, tier2_filter="sampled", checkpoint=None, paths=1)
    assert isinstance(r, RunResult) and r.counts.modes_tier2 == r.searched_graph.count_modes()
    assert r.format().splitlines()[:2] == legend
    assert r.search is not None and r.search.to_json() == r.report["search"]
    k = check(sc, sc.goal.ecf, parse_cf("(f1,r1)ac"), tier2_filter="sampled")
    assert isinstance(k, CheckResult) and k.is_mode and k.status == k.report["tier2"]["status"]
    assert json.loads(k.to_json()) == k.report and k.format().startswith("ECF {(f3,F1)st}")


def test_exported_classes_name_robot_types(tmp_path):
    from gclosure.export import read_classes, write_classes

    sc = Scenario(_box(), _floor(), [RobotType("pusher", "active", "actuator-line", 1),
                                     RobotType("lifter", "passive", "universal-joint", 1,
                                               primitives=("f-z",))])
    mg = count(sc, searching=False).mode_graph
    z = read_classes(write_classes(mg, tmp_path / "c.npz"))
    names = [str(x) for x in z["class_strings"]]
    assert not any("type0" in x or "type1" in x for x in names)
    assert "{1×(f2,lifter)ps}" in names and "{1×(f1,pusher)ac}" in names
