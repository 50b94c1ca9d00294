"""Scenario files: every shipped one loads; every kind of bad input is one located line, exit 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import prism_points, write_mesh
from gclosure.cli import main
from gclosure.scenario import load_scenario, shipped_scenarios

SHIPPED = ["corner", "corner-small", "crate", "floor-box", "hex-drum", "step",
           "step-manipulators"]

BASE = """
name = "t"
[object]
box = [1.0, 0.8, 0.6]
mass = 10.0
[[environment.solid]]
name = "floor"
faces = [{ label = "F1", normal = [0, 0, 1], point = [0, 0, 0], mu = 0.5 }]
[[robots]]
name = "pusher"
role = "active"
model = "actuator-line"
count = 2
primitives = "faces"
[task]
initial = { ecf = ["(f2,F1)st"], rcf = [] }
goal = { ecf = ["(f3,F1)st"], rcf = [] }
"""


def test_shipped_list():
    assert list(shipped_scenarios()) == SHIPPED


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_load(name):
    sc = load_scenario(name)
    assert sc.name == name and sc.initial is not None and sc.goal is not None
    labels = [r.label for r in sc.robots]
    assert labels == [f"r{i}" for i in range(1, len(labels) + 1)]


def test_corner_robots():
    sc = load_scenario("corner")
    assert [r.label for r in sc.robots if r.type.name == "pusher"] == [f"r{i}" for i in range(1, 7)]
    assert [r.label for r in sc.robots if r.type.name == "transporter"] == ["r7", "r8", "r9"]
    assert sc.robot("r7").type.primitives == ("f2",)
    assert sc.env.feature("F1").mu == 0 and sc.env.feature("F3").mu == 0.5


def test_step_labels():
    sc = load_scenario("step")
    assert sc.env.labels() == ["F1", "F2", "F3", "E2"]
    assert sc.env.feature("E2").mu == 0.5


def _bad(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


BAD = [
    ("malformed", "name = \n[object", "bad.toml: not valid TOML"),
    ("negative friction", BASE.replace("mu = 0.5 }", "mu = -0.2 }"),
     "environment.solid[1].faces[1].mu: friction must be >= 0"),
    ("unknown model", BASE.replace('"actuator-line"', '"jetpack"'),
     "robots[1].model: 'jetpack' is not one of"),
    ("unknown role", BASE.replace('role = "active"', 'role = "lazy"'), "robots[1].role"),
    ("count < 1", BASE.replace("count = 2", "count = 0"), "robots[1].count: must be >= 1"),
    ("empty robot type name", BASE.replace('name = "pusher"', 'name = ""'),
     "robots[1].name: must be a non-empty string"),
    ("robot primitive the object lacks", BASE.replace('primitives = "faces"', 'primitives = ["f9"]'),
     "robots[1].primitives: 'f9' is not a primitive of the object"),
    ("unknown label in task", BASE.replace('"(f3,F1)st"', '"(f3,F7)st"'),
     "task.goal.ecf: (f3,F7)st: unknown environment primitive 'F7'"),
    ("malformed PC", BASE.replace('"(f3,F1)st"', '"f3-F1"'), "task.goal.ecf: 'f3-F1' is not"),
    ("typo in a key", BASE.replace("mass = 10.0", "mas = 10.0"), "object.mas: unknown key"),
    ("zero box side", BASE.replace("[1.0, 0.8, 0.6]", "[1.0, 0.0, 0.6]"), "object.box"),
    ("static on frictionless", BASE.replace("mu = 0.5 }", "mu = 0.0 }"),
     "F1 is frictionless, so the contact can only be dynamic"),
    ("missing environment", BASE.split("[[environment.solid]]")[0], "environment: is required"),
    ("robot state", BASE.replace('initial = { ecf = ["(f2,F1)st"], rcf = [] }',
                                 'initial = { ecf = ["(f2,F1)st"], rcf = ["(f3,r1)ps"] }'),
     "r1 is an active pusher"),
]


@pytest.mark.parametrize("case,text,needle", BAD, ids=[b[0] for b in BAD])
def test_bad_scenarios_are_one_located_line(tmp_path, capsys, case, text, needle):
    p = _bad(tmp_path, text)
    rc = main(["describe", str(p)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "bad.toml" in err and needle in err, err


def test_unknown_scenario_name(capsys):
    assert main(["describe", "no-such-scenario"]) == 2
    err = capsys.readouterr().err
    assert "no-such-scenario: no such scenario (shipped: corner" in err


def test_mesh_paths_are_relative_to_the_scenario(tmp_path, capsys):
    sub = tmp_path / "deep"
    sub.mkdir()
    write_mesh(prism_points(), sub / "prism.stl")
    text = BASE.replace("box = [1.0, 0.8, 0.6]", 'mesh = "prism.stl"').replace(
        'primitives = "faces"', 'primitives = "faces"').split("[task]")[0]
    p = _bad(sub, text, "prism.toml")
    assert main(["describe", str(p)]) == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    assert "5 faces, 9 edges, 6 vertices" in out


@pytest.mark.parametrize("kind", ["non-convex", "open"])
def test_bad_mesh_in_scenario(tmp_path, capsys, kind):
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=1)
    if kind == "non-convex":
        m.vertices[0] *= 0.3
    else:
        m = trimesh.Trimesh(m.vertices, m.faces[:-3])
    m.export(tmp_path / "shape.stl")
    text = BASE.replace("box = [1.0, 0.8, 0.6]", 'mesh = "shape.stl"').split("[task]")[0]
    p = _bad(tmp_path, text)
    assert main(["describe", str(p)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml: object.mesh" in err and ("not convex" in err or "not closed" in err)


def test_python_m_entry_point_exit_status(tmp_path):
    p = _bad(tmp_path, "name = \n")
    r = subprocess.run([sys.executable, "-m", "gclosure", "describe", str(p)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr


def test_a_byte_order_mark_is_read_as_utf8(tmp_path):
    """Some editors start UTF-8 files with a byte-order mark; it is not part of the TOML."""
    text = (Path(__file__).parent.parent / "src/gclosure/scenarios/floor-box.toml").read_text(
        encoding="utf-8")
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + text.encode("utf-8"))
    sc = load_scenario(str(p))
    assert sc.obj.n_faces == 6 and sc.initial is not None


MESH_AT = """
[object]
mesh = "{mesh}"
mass = 1.0

[[environment.solid]]
faces = [{{ normal = [0, 0, 1], point = [0, 0, 0], mu = 0.5 }}]
"""


def test_mesh_messages_say_what_is_wrong(tmp_path, capsys, monkeypatch):
    """A directory given as the mesh, and a file that makes trimesh reach for a decoder that is
    not installed: one located line that says so, not "does not exist" or "No module named"."""
    import trimesh

    (tmp_path / "dir.toml").write_text(MESH_AT.format(mesh="."), encoding="utf-8")
    assert main(["describe", str(tmp_path / "dir.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is a directory, not a mesh file" in err, err

    (tmp_path / "odd.stl").write_bytes(b"solid odd\n")
    (tmp_path / "odd.toml").write_text(MESH_AT.format(mesh="odd.stl"), encoding="utf-8")

    def load(*args, **kwargs):
        raise ModuleNotFoundError("No module named 'charset_normalizer'")

    monkeypatch.setattr(trimesh, "load", load)
    assert main(["describe", str(tmp_path / "odd.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "charset_normalizer" not in err, err
    assert "odd.toml: object.mesh: cannot read mesh 'odd.stl': not a mesh file trimesh can " \
           "read" in err, err


@pytest.mark.parametrize("ext", ["stl", "ply"])
def test_a_nan_vertex_is_called_what_it_is(tmp_path, capsys, ext):
    """Not 'not watertight' (trimesh's processing drops the vertex and opens the mesh)."""
    import numpy as np
    import trimesh

    box = trimesh.creation.box()
    v = box.vertices.copy()
    v[3] = [np.nan, 0.0, 0.5]
    trimesh.Trimesh(v, box.faces, process=False).export(tmp_path / f"nan.{ext}")
    (tmp_path / "nan.toml").write_text(MESH_AT.format(mesh=f"nan.{ext}"), encoding="utf-8")
    assert main(["describe", str(tmp_path / "nan.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "watertight" not in err, err
    assert f"nan.toml: object.mesh: mesh 'nan.{ext}' has coordinates that are not finite " \
           "numbers (NaN or infinite)" in err, err
