"""Metamorphic tests, the habit of geometry libraries: transform the whole scene and the answer
must not change.

* a rigid motion of the whole scene about the vertical (gravity unchanged): every count,
  tier 1 and transitions included, identical;
* scaling every length by 10⁻³ or 10³ (the mass unchanged): identical;
* the mirror image through a vertical plane: identical, with the labels mapped (f3 ↔ f6 of a
  box mirrored in x);
* a rigid motion of object mesh and environment together (gravity not rotated with them):
  the geometric counts (primitive CFs, ECFs) identical.

The first three run ``count`` on a box between a floor and a wall with two pushers (1,065 ECFs,
29,748 tier-1 modes, 511,224 tier-1 transitions); every run is an independent oracle for the
others.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from gclosure.ecf import enumerate_ecfs
from gclosure.geometry import ConvexObject, Environment, Solid
from gclosure.pipeline import count
from gclosure.scenario import load_scenario

SCENE = """name = "floor-wall"
[object]
box = [{a}, {b}, {c}]
mass = 20.0
[[environment.solid]]
name = "floor"
faces = [{{ label = "F1", normal = {n1}, point = {p1}, mu = 0.5 }}]
[[environment.solid]]
name = "wall"
faces = [{{ label = "F2", normal = {n2}, point = {p2}, mu = 0.3 }}]
[[robots]]
name = "pusher"
role = "active"
model = "actuator-line"
count = 2
primitives = "faces"
max_per_primitive = 1
mu = 0.5
[task]
initial = {{ ecf = ["(f2,F1)st"], rcf = [] }}
goal = {{ ecf = ["(f2,F1)st", "({back},F2)st"], rcf = [] }}
"""


def vec(v) -> str:
    return "[" + ", ".join(repr(float(x)) for x in v) + "]"


def scene(tmp_path, name, R=None, t=None, k=1.0, back="f6"):
    """The floor-and-wall scene moved by x -> R (k x) + t (R may be a reflection)."""
    R = np.eye(3) if R is None else R
    t = np.zeros(3) if t is None else t
    text = SCENE.format(a=0.6 * k, b=0.4 * k, c=0.8 * k,
                        n1=vec(R @ [0, 0, 1.0]), p1=vec(t),
                        n2=vec(R @ [1.0, 0, 0]), p2=vec(R @ [-0.5 * k, 0, 0] + t), back=back)
    p = tmp_path / f"{name}.toml"
    p.write_text(text, encoding="utf-8")
    return count(load_scenario(p)).report


def answer(rep):
    c = dict(rep["counts"])
    return c, rep["search"]["least_cost"], rep["search"]["least_cost_paths"]


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    return answer(scene(tmp_path_factory.mktemp("base"), "base"))


def test_the_base_scene_is_what_the_docstring_says(base):
    counts, cost, paths = base
    assert (counts["ecfs"], counts["modes_tier1"], counts["transitions_tier1"]) == \
        (1065, 29748, 511224)
    assert counts["primitive_cfs"] == 292 and cost == 3 and paths == 8


def test_a_rigid_motion_about_the_vertical_changes_nothing(base, tmp_path):
    R = Rotation.from_euler("z", 0.7).as_matrix()
    assert answer(scene(tmp_path, "turned", R, np.array([2.3, -1.1, 0.4]))) == base


@pytest.mark.parametrize("k", [1e-3, 1e3])
def test_scaling_every_length_changes_nothing(base, tmp_path, k):
    assert answer(scene(tmp_path, f"scaled{k:g}", k=k)) == base


def test_the_mirror_image_changes_nothing_but_labels(base, tmp_path):
    """Mirrored in x, the wall is on the other side: the box's back face is f3, not f6."""
    M = np.diag([-1.0, 1.0, 1.0])
    assert answer(scene(tmp_path, "mirror", M, back="f3")) == base


def prism(n: int) -> np.ndarray:
    a = 2 * np.pi * np.arange(n) / n + 0.3
    ring = np.c_[np.cos(a), np.sin(a)] * 0.2
    return np.r_[np.c_[ring, np.full(n, -0.15)], np.c_[ring, np.full(n, 0.15)]]


def floor_wall(R=None, t=None) -> Environment:
    R = np.eye(3) if R is None else R
    t = np.zeros(3) if t is None else t
    def half(n, p, lab):
        n = R @ np.asarray(n, float)
        return Solid(lab, n[None], np.array([n @ (R @ np.asarray(p, float) + t)]), [0.4], [lab])
    return Environment([half([0, 0, 1], [0, 0, 0], "F1"), half([1, 0, 0], [-1, 0, 0], "F2")])


@pytest.mark.parametrize("shape", ["prism5", "wedge"])
def test_a_rigid_motion_of_object_and_environment_together_keeps_the_contact_counts(shape, tmp_path):
    pts = prism(5) if shape == "prism5" else np.array(
        [[0, 0, 0], [.4, 0, 0], [0, 0, .2], [0, .3, 0], [.4, .3, 0], [0, .3, .2]], float)
    want = enumerate_ecfs(ConvexObject.from_points(pts), floor_wall())
    R = Rotation.from_rotvec([0.4, -1.1, 0.7]).as_matrix()
    t = np.array([1.5, 0.2, -2.0])
    # the moved object arrives as a single-precision STL, as a CAD export would
    moved = trimesh.convex.convex_hull(pts @ R.T + t)
    (tmp_path / "m.stl").write_bytes(moved.export(file_type="stl"))
    got = enumerate_ecfs(ConvexObject.from_mesh(tmp_path / "m.stl"), floor_wall(R, t))
    assert len(got.witnesses) == len(want.witnesses)
    assert got.count_ecfs() == want.count_ecfs()


def test_permuted_vertices_give_the_same_labels_and_counts():
    pts = prism(5)
    perm = np.random.default_rng(3).permutation(len(pts))
    a, b = ConvexObject.from_points(pts), ConvexObject.from_points(pts[perm])
    # the same labels; coordinates equal up to round-off (the hull is fitted in another order)
    assert a.face_vertices == b.face_vertices and a.edge_vertices == b.edge_vertices
    assert np.allclose(a.vertices, b.vertices, rtol=0, atol=1e-15 * a.scale)
    assert len(enumerate_ecfs(a, floor_wall()).witnesses) == \
        len(enumerate_ecfs(b, floor_wall()).witnesses)


# ----------------------------------------------------------------------------------------------
# every shipped scenario, turned about the vertical and moved (slow: `count` twice per scenario)
# ----------------------------------------------------------------------------------------------
def _moved_text(text: str, R: np.ndarray, t: np.ndarray) -> str:
    """A scenario's faces moved by x -> R x + t (normals turned, points moved)."""
    import re

    def num(s):
        return np.array([float(x) for x in s.split(",")])

    text = re.sub(r"normal = \[([^\]]*)\]", lambda m: f"normal = {vec(R @ num(m.group(1)))}", text)
    return re.sub(r"point = \[([^\]]*)\]", lambda m: f"point = {vec(R @ num(m.group(1)) + t)}",
                  text)


_SHIPPED_MOVED = ["floor-box", "corner-small", "hex-drum", "corner", "step"]


@pytest.mark.slow
@pytest.mark.parametrize("name", _SHIPPED_MOVED)
def test_every_shipped_scenario_turned_about_the_vertical_and_moved(name, tmp_path):
    import shutil
    from importlib import resources

    src = resources.files("gclosure") / "scenarios"
    text = (src / f"{name}.toml").read_text(encoding="utf-8")
    assert "box = {" not in text, "a box solid would need its corners moved too"
    shutil.copytree(src / "meshes", tmp_path / "meshes")
    R = Rotation.from_euler("z", 0.7).as_matrix()
    moved = tmp_path / f"{name}-moved.toml"
    moved.write_text(_moved_text(text, R, np.array([2.3, -1.1, 0.4])), encoding="utf-8")
    assert moved.read_text(encoding="utf-8") != text
    assert answer(count(load_scenario(moved)).report) == \
        answer(count(load_scenario(name)).report)
