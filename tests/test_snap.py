"""Exact structure from inexact input (snap.py): mesh files written in single precision, placed
anywhere, give the counts of the exact shape.

Oracles: the face, edge and vertex counts of the shapes (a box, a regular prism, a wedge, an
icosphere(1)), the rule primitive_cfs = F + E + V on one floor (a convex object meets a plane in
exactly one primitive at each of its normal-fan cells), and the same enumeration run on the shape
in double precision at the origin.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

import gclosure
from gclosure.ecf import enumerate_ecfs
from gclosure.geometry import ConvexObject, Environment, Solid
from gclosure.snap import snap_structure

BOX = np.array([[x, y, z] for x in (-.2, .2) for y in (-.15, .15) for z in (-.1, .1)])
_ANG = 2 * np.pi * np.arange(6) / 6 + 0.3
_RING = np.c_[np.cos(_ANG), np.sin(_ANG)] * 0.1
HEX = np.r_[np.c_[_RING, np.full(6, -0.05)], np.c_[_RING, np.full(6, 0.05)]]
WEDGE = np.array([[0, 0, 0], [.4, 0, 0], [0, 0, .2], [0, .3, 0], [.4, .3, 0], [0, .3, .2]])
SHAPES = {"box": (BOX, (6, 12, 8)), "hex": (HEX, (8, 18, 12)), "wedge": (WEDGE, (5, 9, 6))}


def floor(mu: float = 0.3) -> Environment:
    return Environment([Solid("floor", np.array([[0, 0, 1.0]]), np.array([0.0]), [mu], ["F1"])])


def floor_and_wall() -> Environment:
    return Environment([Solid("floor", np.array([[0, 0, 1.0]]), np.array([0.0]), [0.3], ["F1"]),
                        Solid("wall", np.array([[-1.0, 0, 0]]), np.array([0.0]), [0.3], ["F2"])])


def placed(pts: np.ndarray, seed: int) -> np.ndarray:
    """The shape turned about the vertical and moved by a few metres."""
    rng = np.random.default_rng(seed)
    R = Rotation.from_euler("z", rng.uniform(0, 2 * np.pi)).as_matrix()
    return pts @ R.T + rng.uniform(-3, 3, 3)


def written(pts: np.ndarray, fmt: str, tmp_path, name: str = "m") -> ConvexObject:
    """``pts``' hull written by trimesh as ``fmt`` (STL and PLY: single precision), read back."""
    mesh = trimesh.convex.convex_hull(pts)
    p = tmp_path / f"{name}.{fmt}"
    data = mesh.export(file_type=fmt)
    p.write_bytes(data.encode() if isinstance(data, str) else data)
    obj = ConvexObject.from_mesh(p)
    f32 = np.asarray(trimesh.load(p, force="mesh").vertices)
    assert np.array_equal(f32, f32.astype(np.float32)) == (fmt in ("stl", "ply")), \
        "the file is not of the precision this test means"
    return obj


def n_primitive_cfs(obj: ConvexObject, env: Environment) -> int:
    return len(enumerate_ecfs(obj, env).witnesses)


@pytest.mark.parametrize("fmt", ["stl", "ply"])
@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_single_precision_files_anywhere_give_every_contact_on_a_floor(shape, fmt, tmp_path):
    pts, (F, E, V) = SHAPES[shape]
    for seed in range(3):
        obj = written(placed(pts, seed), fmt, tmp_path, f"{shape}{seed}")
        assert (obj.n_faces, obj.n_edges, obj.n_vertices) == (F, E, V)
        assert obj.snap is not None and obj.snap.applied, obj.snap
        assert n_primitive_cfs(obj, floor()) == F + E + V, (shape, fmt, seed)


@pytest.mark.parametrize("shape", ["hex", "wedge"])
def test_single_precision_on_a_floor_and_a_wall_matches_double_precision(shape, tmp_path):
    pts, _ = SHAPES[shape]
    exact = enumerate_ecfs(ConvexObject.from_points(pts), floor_and_wall())
    obj = written(placed(pts, 7), "stl", tmp_path)
    got = enumerate_ecfs(obj, floor_and_wall())
    assert len(got.witnesses) == len(exact.witnesses)
    assert got.count_ecfs() == exact.count_ecfs()


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(3))
def test_icosphere_written_as_stl_anywhere_touches_a_floor_with_every_primitive(seed, tmp_path):
    pts = trimesh.creation.icosphere(subdivisions=1, radius=0.1).vertices
    obj = written(pts if seed == 0 else placed(pts, seed), "stl", tmp_path)
    assert (obj.n_faces, obj.n_edges, obj.n_vertices) == (80, 120, 42)
    assert n_primitive_cfs(obj, floor()) == 242


def exactness(obj: ConvexObject) -> tuple[float, float]:
    """(largest distance of a vertex from its faces' planes / size, largest sine between two
    directions that are parallel within 1e-5)."""
    size = obj.scale
    off = max(float(np.abs(obj.vertices[list(fv)] @ obj.face_normals[f] - obj.face_offsets[f])
                    .max()) for f, fv in enumerate(obj.face_vertices)) / size
    dirs = [obj.face_normals[f] for f in range(obj.n_faces)]
    dirs += [obj.edge_direction(e) for e in range(obj.n_edges)]
    U = np.array(dirs)
    s = np.linalg.norm(np.cross(U[:, None], U[None]), axis=-1)
    near = s[(s < 1e-5)]
    return off, float(near.max())


@pytest.mark.parametrize("shape", sorted(SHAPES))
def test_snapped_structure_is_exact_to_round_off(shape, tmp_path):
    moved = []
    for seed in range(3, 7):
        obj = written(placed(SHAPES[shape][0], seed), "stl", tmp_path)
        raw = np.asarray(trimesh.load(tmp_path / "m.stl", force="mesh").vertices)
        off, par = exactness(obj)
        assert off < 1e-13 and par < 1e-13, (seed, off, par)  # the input: ~1e-7
        # the correction stays within the file's rounding: a few single-precision ulps
        ulp = np.finfo(np.float32).eps * np.abs(raw).max()
        assert obj.snap.move <= 4 * ulp, seed
        d = np.linalg.norm(raw[:, None] - obj.vertices[None], axis=-1).min(axis=0)
        assert d.max() <= obj.snap.move + 1e-15
        moved.append(obj.snap.move > 0)
    assert any(moved), "no placement needed a correction: the test lost its premise"


def test_a_box_snaps_into_three_classes_of_six_and_three_right_angles(tmp_path):
    obj = written(placed(BOX, 1), "ply", tmp_path)
    s = obj.snap
    assert (s.classes, s.directions, s.right_angles, s.anchored) == (3, 18, 3, 0)
    assert "3 parallel classes (18 directions), 3 right angles" in s.describe()


def test_distinct_directions_are_never_merged():
    """A prism whose side faces differ by 1e-3 rad: far above any input precision, so nothing of
    it is snapped together, and the counts are those of the true shape."""
    a = np.array([0.0, 1e-3, np.pi / 2, np.pi, 3 * np.pi / 2])
    ring = np.c_[np.cos(a), np.sin(a)]
    pts = np.r_[np.c_[ring, np.full(5, -0.3)], np.c_[ring, np.full(5, 0.3)]]
    obj = ConvexObject.from_points(pts.astype(np.float32).astype(float))
    assert (obj.n_faces, obj.n_edges, obj.n_vertices) == (7, 15, 10)
    n = obj.face_normals
    sines = np.linalg.norm(np.cross(n[:, None], n[None]), axis=-1)
    assert sines[sines > 1e-12].min() > 4e-4  # the two close side faces stayed 5e-4 apart
    assert n_primitive_cfs(obj, floor()) == 7 + 15 + 10


def test_snapping_twice_changes_nothing():
    obj = ConvexObject.from_points(placed(HEX, 2).astype(np.float32).astype(float))
    again = ConvexObject.from_points(obj.vertices)
    assert np.allclose(again.vertices, obj.vertices, atol=1e-15 * obj.scale, rtol=0)
    assert again.snap.move <= 1e-15 * obj.scale


def test_anchors_stand_a_single_precision_crate_exactly_upright():
    crate = np.array([[x, y, z] for x in (1, 1.5) for y in (2, 2.5) for z in (0, 0.5)])
    R = Rotation.from_rotvec([2e-7, -1e-7, 3e-7]).as_matrix()  # a tilt of rounding size
    pts = (crate @ R.T).astype(np.float32).astype(float)
    free = ConvexObject.from_points(pts)
    held = ConvexObject.from_points(pts, anchors=np.eye(3))
    assert held.snap.anchored == 3 and free.snap.anchored == 0
    ax = np.abs(held.face_normals)
    assert np.array_equal(np.sort(ax, axis=1), np.tile([0.0, 0.0, 1.0], (6, 1)))
    assert np.abs(np.abs(free.face_normals).max(axis=1) - 1).max() > 1e-15


def test_a_correction_larger_than_the_precision_is_refused_and_reported():
    """Asked to merge directions 1e-3 apart (a precision claim far above the data's), the
    projection would move vertices further than the on-plane distance: it is not applied."""
    pts = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1.001, 0]], float)
    o = ConvexObject.from_points(pts)
    on = np.zeros((o.n_vertices, o.n_faces), bool)
    for f, fv in enumerate(o.face_vertices):
        on[list(fv), f] = True
    V, N, d, s = snap_structure(o.vertices, on, o.face_normals, near=1e-6, precision=1e-3)
    assert not s.applied and "not snapped" in s.describe()
    assert np.array_equal(V, o.vertices) and np.array_equal(N, o.face_normals)


def test_describe_reports_the_snap(tmp_path, capsys):
    from gclosure.cli import main

    mesh = trimesh.convex.convex_hull(placed(HEX, 4))
    (tmp_path / "hex.stl").write_bytes(mesh.export(file_type="stl"))
    (tmp_path / "s.toml").write_text(
        'name = "hex"\n[object]\nmesh = "hex.stl"\n'
        '[[environment.solid]]\nfaces = [{normal = [0, 0, 1], point = [0, 0, 0], mu = 0.5}]\n',
        encoding="utf-8")
    assert main(["describe", str(tmp_path / "s.toml")]) == 0
    out = capsys.readouterr().out
    assert "exact structure: 7 parallel classes (26 directions)" in out, out


def test_scale_does_not_change_the_counts(tmp_path):
    """The same hexagon in millimetres and in kilometres: identical primitive CFs."""
    for k in (1e-3, 1e3):
        obj = written(placed(HEX, 5) * k, "stl", tmp_path, f"hex{k:g}")
        assert n_primitive_cfs(obj, floor()) == 38, k


def test_buffer_round_trip_is_single_precision():
    """Guard of the premise: trimesh's STL writer stores float32."""
    mesh = trimesh.convex.convex_hull(placed(BOX, 0))
    back = trimesh.load(io.BytesIO(mesh.export(file_type="stl")), file_type="stl")
    v = np.asarray(back.vertices)
    assert np.array_equal(v, v.astype(np.float32)) and not np.array_equal(v, mesh.vertices)


# ------------------------------------------------------------------ labels that survive export


def hexagon(turn: float) -> ConvexObject:
    """The hexagonal prism lying on a side face, its frame turned by ``turn`` about x."""
    pts = HEX[:, [2, 0, 1]] + [0, 0, 0.1]  # axis along x
    R = Rotation.from_euler("x", turn).as_matrix()
    return ConvexObject.from_points(pts @ R.T)


def test_direction_names_pick_the_same_face_whatever_the_numbering():
    a, b = hexagon(0.0), hexagon(0.3)
    # the numbering follows the mesh frame: the face nearest -z is another label after the turn
    la, lb = a.resolve("f-z"), b.resolve("f-z")
    assert la != lb
    for o, lab in ((a, la), (b, lb)):
        n = o.face_normals[int(lab[1:]) - 1]
        assert n @ [0, 0, -1] == max(o.face_normals @ [0, 0, -1])  # brute force: the nearest
    assert a.direction_name(la) == "f-z"


def test_direction_names_resolve_edges_and_vertices_of_a_box_and_refuse_ties():
    box = ConvexObject.box([0.6, 0.4, 0.8])
    assert box.resolve("e-y-z") == "e1" and box.resolve("v+x-y-z") == "v1"
    assert box.resolve("f2") == "f2"
    for lab in box.labels():  # every box primitive has a name that maps back to it
        assert box.resolve(box.direction_name(lab)) == lab
    with pytest.raises(Exception, match="ambiguous: e1 and e5 are equally near -z"):
        box.resolve("e-z")
    with pytest.raises(Exception, match="each axis at most once"):
        box.resolve("f+z-z")
    with pytest.raises(Exception, match=r"unknown object primitive 'f\+w'"):
        box.resolve("f+w")


def test_a_scenario_names_its_initial_contact_and_robot_faces_by_direction(tmp_path, capsys):
    from gclosure.cli import main
    from gclosure.scenario import load_scenario

    text = ('name = "dir"\n[object]\nbox = [0.6, 0.4, 0.8]\n'
            '[[environment.solid]]\nfaces = [{normal = [0, 0, 1], point = [0, 0, 0], mu = 0.5}]\n'
            '[[robots]]\nname = "p"\nrole = "active"\nmodel = "actuator-line"\ncount = 1\n'
            'primitives = ["f+x", "f-x"]\nmu = 0.5\n'
            '[task]\ninitial = { ecf = ["(f-z,F1)st"], rcf = [] }\n'
            'goal = { ecf = ["(f+x,F1)st"], rcf = [] }\n')
    (tmp_path / "s.toml").write_text(text, encoding="utf-8")
    sc = load_scenario(tmp_path / "s.toml")
    assert str(sc.initial.ecf) == "{(f2,F1)st}" and str(sc.goal.ecf) == "{(f3,F1)st}"
    assert sc.robot_types[0].primitives == ("f3", "f6")
    (tmp_path / "bad.toml").write_text(text.replace('"f+x", "f-x"', '"e-z"'), encoding="utf-8")
    assert main(["count", str(tmp_path / "bad.toml")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "robots[1].primitives" in err and "ambiguous" in err, err


def test_the_shipped_stl_drum_has_every_contact_and_its_task_reads_by_direction(tmp_path):
    """hex-drum ships a single-precision STL off its CAD origin: F + E + V primitive CFs on the
    floor (8 + 18 + 12), the task's f-z is the face whose normal is -z, and re-exporting the mesh
    turned about its axis changes the labels but not what the task means."""
    from gclosure.pipeline import count
    from gclosure.scenario import load_scenario

    sc = load_scenario("hex-drum")
    raw = np.asarray(trimesh.load(str(Path(gclosure.__file__).parent / "scenarios" / "meshes"
                                      / "hex-drum.stl"), force="mesh").vertices)
    assert np.array_equal(raw, raw.astype(np.float32)) and np.abs(raw).max() > 1
    o = sc.obj
    assert (o.n_faces, o.n_edges, o.n_vertices) == (8, 18, 12)
    bottom = o.resolve("f-z")
    assert str(sc.initial.ecf) == f"{{({bottom},F1)st}}"
    assert np.array_equal(o.face_normals[int(bottom[1:]) - 1], [0.0, 0.0, -1.0])
    assert len(enumerate_ecfs(o, floor(0.5)).witnesses) == 38
    # the same drum re-exported turned by 0.3 rad about its axis (not a symmetry), and moved
    R = Rotation.from_euler("x", 0.3).as_matrix()
    moved = trimesh.convex.convex_hull(raw @ R.T + [0.5, 2.0, -1.0])
    (tmp_path / "drum.stl").write_bytes(moved.export(file_type="stl"))
    text = (Path(gclosure.__file__).parent / "scenarios" / "hex-drum.toml").read_text("utf-8")
    (tmp_path / "drum.toml").write_text(text.replace("meshes/hex-drum.stl", "drum.stl"), "utf-8")
    other = load_scenario(tmp_path / "drum.toml")
    assert other.obj.resolve("f-z") != bottom  # the labels moved with the export ...
    a, b = count(sc).report["counts"], count(other).report["counts"]
    assert a == b and a["primitive_cfs"] == 38  # ... the answer did not
