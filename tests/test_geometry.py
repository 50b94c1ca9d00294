import numpy as np
import pytest
import trimesh

from conftest import irregular_points, prism_points, rng, write_mesh
from gclosure.errors import GeometryError
from gclosure.geometry import ConvexObject


def test_box_face_convention():
    box = ConvexObject.box([0.7, 0.6, 1.5])
    expect = {"f1": [0, -1, 0], "f2": [0, 0, -1], "f3": [1, 0, 0],
              "f4": [0, 1, 0], "f5": [0, 0, 1], "f6": [-1, 0, 0]}
    for lab, n in expect.items():
        f = next(iter(box.primitive(lab).faces))
        assert np.allclose(box.face_normals[f], n)
    assert (box.n_faces, box.n_edges, box.n_vertices) == (6, 12, 8)


def test_box_edge_and_vertex_rule():
    """Edges by the (lower, higher) pair of face numbers, vertices by their sorted face triple."""
    box = ConvexObject.box([1, 2, 3])
    pairs = [tuple(sorted(box.primitive(f"e{i}").faces)) for i in range(1, 13)]
    assert pairs == sorted(pairs) and len(set(pairs)) == 12
    assert box.primitive("e5").faces == frozenset({1, 2})  # f2 ∩ f3: bottom edge on +x
    triples = [tuple(sorted(box.primitive(f"v{i}").faces)) for i in range(1, 9)]
    assert triples == sorted(triples)
    assert np.allclose(box.position("v1"), [0.5, -1, -1.5])  # f1 ∩ f2 ∩ f3


def test_boundary_relation():
    box = ConvexObject.box([1, 1, 1])
    assert sorted(box.boundary("f2")) == sorted(["e1", "e5", "e6", "e7", "v1", "v2", "v5", "v6"])
    assert box.boundary("e5") == ["v1", "v5"]
    assert box.boundary("v1") == []
    assert box.closure("e5") == ["e5", "v1", "v5"]
    assert box.contains("f2", "e5") and box.contains("e5", "v1") and not box.contains("e5", "f2")


def test_labels_do_not_depend_on_input_order():
    pts = irregular_points()
    a = ConvexObject.from_points(pts)
    b = ConvexObject.from_points(pts[rng(1).permutation(len(pts))])
    for lab in a.labels():
        assert np.allclose(a.position(lab), b.position(lab)), lab


def test_prism_from_mesh_merges_coplanar_faces(tmp_path):
    path = write_mesh(prism_points(), tmp_path / "prism.stl")
    obj = ConvexObject.from_mesh(path)
    assert (obj.n_faces, obj.n_edges, obj.n_vertices) == (5, 9, 6)
    # Euler: V - E + F = 2 for the irregular one too
    irr = ConvexObject.from_mesh(write_mesh(irregular_points(), tmp_path / "irr.ply"))
    assert irr.n_vertices - irr.n_edges + irr.n_faces == 2
    assert np.allclose(obj.center_of_mass, np.asarray(trimesh.load(path).center_mass), atol=1e-9)


def test_non_convex_mesh_refused(tmp_path):
    dented = trimesh.creation.icosphere(subdivisions=1)
    dented.vertices[0] *= 0.3  # push one vertex inwards: closed but not convex
    assert dented.is_watertight and not dented.is_convex
    p = tmp_path / "dent.stl"
    dented.export(p)
    with pytest.raises(GeometryError, match="not convex"):
        ConvexObject.from_mesh(p)


def test_open_mesh_refused(tmp_path):
    m = trimesh.creation.box(extents=[1, 1, 1])
    m = trimesh.Trimesh(m.vertices, m.faces[:-2])
    p = tmp_path / "open.stl"
    m.export(p)
    with pytest.raises(GeometryError, match="not closed"):
        ConvexObject.from_mesh(p)


def test_zero_volume_refused():
    flat = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    with pytest.raises(GeometryError, match="zero volume"):
        ConvexObject.from_points(flat)
    with pytest.raises(GeometryError):
        ConvexObject.box([1, 0, 1])
