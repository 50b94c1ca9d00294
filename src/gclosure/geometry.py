"""Labelled convex geometry: the object and the environment solids (method.md §1).

The object is a rigid convex polyhedron with faces ``f1…``, edges ``e1…`` and vertices ``v1…``.
The environment is a list of rigid convex solids, each an intersection of half-spaces (possibly
unbounded: a single half-space is a floor or a wall); their boundary faces ``F1…``, convex edges
``E1…`` and vertices ``V1…`` carry labels and friction.

Labelling rules (deterministic, documented in ``docs/geometry.md``):

* object faces are ordered by the principal direction nearest to their outward normal, in the
  order −y, −z, +x, +y, +z, −x (so a box gets ``f1=-y, f2=-z, f3=+x, f4=+y, f5=+z, f6=-x``), ties
  broken by the normal's components rounded to 9 decimals;
* object edges are ordered by the pair (lower, higher) of the numbers of the two faces they join;
* object vertices by the sorted tuple of the numbers of the faces that meet there;
* environment faces are numbered in the order the scenario lists them, unless labelled there;
  environment edges and vertices likewise by the numbers of the faces they join, unless labelled.
"""

from __future__ import annotations

import itertools
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection

from .errors import GeometryError, LabelError
from .snap import Snap, snap_structure
from .tolerances import TOL

__all__ = [
    "FACE_ORDER",
    "ConvexObject",
    "EnvFeature",
    "Environment",
    "Primitive",
    "Solid",
]

FloatArray = NDArray[np.float64]

#: An object primitive named by its outward direction: ``f-z``, ``e+x-z``, ``v+x+y-z``.
_DIRECTION_RE = re.compile(r"^[fev](?:[+-][xyz]){1,3}$")

#: Principal directions whose order fixes the face numbering (method.md §1 cuboid convention);
#: also the anchors that environment solids read from meshes are snapped to.
FACE_ORDER = np.array(
    [[0, -1, 0], [0, 0, -1], [1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0]], dtype=float
)


@dataclass(frozen=True)
class Primitive:
    """A labelled face, edge or vertex of the object.

    ``vertices`` are indices into :attr:`ConvexObject.vertices`; ``faces`` are the indices of the
    faces whose closure contains the primitive (one for a face, two for an edge, three or more for
    a vertex).
    """

    label: str
    kind: str  # "face" | "edge" | "vertex"
    vertices: frozenset[int]
    faces: frozenset[int]


def _unit(v: FloatArray) -> FloatArray:
    return v / np.linalg.norm(v)


@dataclass
class ConvexObject:
    """A convex polyhedron with labelled primitives, in its own frame.

    Build it with :meth:`box` or :meth:`from_mesh` (or :meth:`from_points`).
    """

    vertices: FloatArray
    face_normals: FloatArray
    face_offsets: FloatArray
    face_vertices: list[tuple[int, ...]]  # counter-clockwise seen from outside
    edge_vertices: list[tuple[int, int]]
    edge_faces: list[tuple[int, int]]
    vertex_faces: list[tuple[int, ...]]
    center_of_mass: FloatArray
    mass: float = 1.0
    primitives: dict[str, Primitive] = field(default_factory=dict)
    by_vertex_set: dict[frozenset[int], str] = field(default_factory=dict)
    by_face_set: dict[frozenset[int], str] = field(default_factory=dict)
    #: what snapping to exact structure did when the object was built (``None``: not built from
    #: points)
    snap: Snap | None = None
    #: outward directions by kind, filled on first use by :meth:`resolve`
    outward_cache: dict[str, tuple[list[str], FloatArray]] = field(
        default_factory=dict, repr=False, compare=False)

    # ------------------------------------------------------------------ construction
    @classmethod
    def box(
        cls, size: tuple[float, float, float] | list[float], mass: float = 1.0,
        center_of_mass: FloatArray | None = None,
    ) -> ConvexObject:
        """A cuboid centred at its centroid with full side lengths ``size`` along x, y, z."""
        sz = np.asarray(size, dtype=float)
        if sz.shape != (3,) or not np.isfinite(sz).all() or (sz <= 0).any():
            raise GeometryError(f"box size {list(sz.ravel())}: give three finite side lengths > 0")
        a, b, c = (0.5 * float(s) for s in sz)
        pts = np.array(list(itertools.product([-a, a], [-b, b], [-c, c])), dtype=float)
        return cls.from_points(pts, mass=mass, center_of_mass=center_of_mass)

    @classmethod
    def from_mesh(
        cls, path: str | Path, mass: float = 1.0, center_of_mass: FloatArray | None = None,
        where: str = "", anchors: FloatArray | None = None,
    ) -> ConvexObject:
        """Read a closed convex mesh file (STL, OBJ, PLY, … anything trimesh reads).

        A mesh that is open, non-convex or of zero volume is refused, never silently hulled.
        """
        import trimesh

        place = where or str(path)
        p = Path(path)
        try:
            found = p.is_file()
        except (OSError, ValueError) as exc:  # a name too long for the file system, ...
            raise GeometryError(f"{place}: cannot open mesh file '{path}' "
                                f"({getattr(exc, 'strerror', None) or exc})") from None
        if not found:
            if p.is_dir():
                raise GeometryError(f"{place}: mesh '{path}' is a directory, not a mesh file")
            raise GeometryError(f"{place}: mesh file '{path}' does not exist")
        # trimesh warns (numpy RuntimeWarnings) on degenerate meshes; the checks below say
        # what is wrong in one line, and a warning would add lines to the error output
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                # unprocessed first: processing drops non-finite vertices, and the mesh would
                # then be called open rather than what it is
                mesh = trimesh.load(p, force="mesh", process=False)
                if isinstance(mesh, trimesh.Trimesh) and len(mesh.vertices):
                    bad = ~np.isfinite(np.asarray(mesh.vertices, dtype=float)).all(axis=1)
                    if bad.any():
                        raise GeometryError(
                            f"{place}: mesh '{p.name}' has coordinates that are not finite "
                            f"numbers (NaN or infinite), the first at vertex "
                            f"{int(np.flatnonzero(bad)[0])} of the file")
                    mesh.process()
            except GeometryError:
                raise
            except Exception as exc:  # trimesh raises many types on bad files
                why = " ".join(str(exc).split()) or type(exc).__name__
                if isinstance(exc, ImportError):  # an optional decoder trimesh reached for
                    why = "not a mesh file trimesh can read (STL, PLY, OBJ, OFF, ...)"
                raise GeometryError(f"{place}: cannot read mesh '{p.name}': {why}") from None
            if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
                raise GeometryError(f"{place}: mesh '{p.name}' has no triangles")
            ext = float(np.ptp(mesh.vertices, axis=0).max())
            if not np.isfinite(ext):
                raise GeometryError(f"{place}: mesh '{p.name}' has coordinates that are not "
                                    "finite numbers")
            if not ext <= 1e100:
                raise GeometryError(f"{place}: mesh '{p.name}' is too large (extent {ext:g})")
            if not mesh.is_watertight:
                raise GeometryError(f"{place}: mesh '{p.name}' is not closed (not watertight)")
            if not abs(float(mesh.volume)) > TOL.flat_volume * ext**3:
                raise GeometryError(f"{place}: mesh '{p.name}' has zero volume")
            if not mesh.is_convex:
                raise GeometryError(
                    f"{place}: mesh '{p.name}' is not convex (gclosure needs a convex "
                    "polyhedron; it does not hull shapes silently)"
                )
        return cls.from_points(np.asarray(mesh.vertices, dtype=float), mass=mass,
                               center_of_mass=center_of_mass, where=place, anchors=anchors)

    @classmethod
    def from_points(
        cls, points: FloatArray, mass: float = 1.0, center_of_mass: FloatArray | None = None,
        where: str = "object", anchors: FloatArray | None = None,
    ) -> ConvexObject:
        """The convex hull of ``points`` with merged coplanar faces and labelled primitives.

        Directions parallel or perpendicular within the precision of the input are made exactly
        so (:func:`gclosure.snap.snap_structure`; the report is :attr:`snap`); ``anchors`` are
        fixed unit directions (the world axes, for an environment solid) that near-parallel
        directions are snapped to.
        """
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 4:
            raise GeometryError(f"{where}: need at least 4 points in 3-D, got shape {pts.shape}")
        if not np.isfinite(pts).all():
            raise GeometryError(f"{where}: every coordinate must be a finite number")
        mass = float(mass)
        if not (np.isfinite(mass) and mass > 0):
            raise GeometryError(f"{where}: the mass must be a finite number > 0, got {mass}")
        scale = float(np.ptp(pts, axis=0).max())
        if scale <= 0:
            raise GeometryError(f"{where}: all points coincide")
        if not 1e-100 <= scale <= 1e100:  # volumes (scale**3) must stay finite and non-zero
            raise GeometryError(f"{where}: the shape is too {'large' if scale > 1 else 'small'} "
                                f"(extent {scale:g}; 1e-100 to 1e100)")
        try:
            hull = ConvexHull(pts)
        except Exception:
            raise GeometryError(f"{where}: the shape has zero volume") from None
        if hull.volume <= TOL.flat_volume * scale**3:
            raise GeometryError(f"{where}: the shape has zero volume")
        tol = TOL.contact * scale
        # Faces merge and vertices lie on planes within `near`.  Coordinates that are all
        # single-precision values (STL, most PLY files) carry up to half an ulp of rounding each:
        # a small object far from the origin has more noise than `merge_window`·tol of its size.
        near = TOL.merge_window * tol
        # The rounding of one coordinate: a quarter of `near` for double precision input (which
        # may come from a file written with six or seven digits), one single-precision ulp of the
        # largest coordinate for float32 input.
        precision = near / 4
        if np.array_equal(pts, pts.astype(np.float32).astype(np.float64)):
            precision = float(np.finfo(np.float32).eps) * float(np.abs(pts).max())
            near = max(near, 8 * precision)
        # A shape not clearly wider than that has opposite faces within it of each other.
        proj = pts @ hull.equations[:, :3].T
        width = float((proj.max(axis=0) - proj.min(axis=0)).min())
        if width <= 10 * near:
            raise GeometryError(f"{where}: the shape is too thin: {width:.3g} across at its "
                                f"narrowest for an extent of {scale:.3g} (at least "
                                f"{10 * near:.3g} needed)")
        # Merge the hull's triangles into planar faces by region growing: from the largest
        # triangle, add neighbouring triangles whose corners lie on the face's plane (within the
        # on-plane distance used for vertices below), refitting the plane to all the face's
        # points as it grows.  Comparing each triangle with one earlier triangle's plane failed
        # on single-precision meshes: a small triangle's normal carries the rounding divided by
        # its size, and faces off the origin stayed split.
        planes = _merge_facets(pts, hull, near)
        # A face spans a plane.  Qhull can return a sliver facet through (nearly) collinear
        # points — a point on an edge that rounding pushed out by ~1e-9 (an edge midpoint of
        # a subdivided mesh written in single precision): it is no face, and keeping it would
        # make that point a false vertex.
        planes = [(n, d) for n, d in planes
                  if _spans_plane(pts[np.abs(pts @ n - d) < near], near)]
        normals = np.array([p[0] for p in planes])
        offsets = np.array([p[1] for p in planes])
        # True vertices lie on at least three face planes.
        on = np.abs(pts @ normals.T - offsets) < near
        keep = np.flatnonzero(on.sum(axis=1) >= 3)
        cand = pts[keep]
        # drop duplicate points
        uniq: list[int] = []
        for i in range(len(cand)):
            if all(np.linalg.norm(cand[i] - cand[j]) > near for j in uniq):
                uniq.append(i)
        verts = cand[uniq]
        on = np.abs(verts @ normals.T - offsets) < near  # (nv, nf)
        # Exact structure (snap.py): directions parallel or perpendicular within the input's
        # precision become exactly so, vertices stay on their planes; before the numbering, so
        # that labels are read from the snapped normals.
        verts, normals, offsets, snap = snap_structure(verts, on, normals, near, precision, anchors)

        # Face numbering: nearest principal direction in FACE_ORDER, then rounded normal.
        dots = np.round(normals @ FACE_ORDER.T, 9)
        group = np.argmax(dots, axis=1)
        order = sorted(range(len(normals)),
                       key=lambda i: (int(group[i]), *np.round(-normals[i], 9).tolist()))
        normals, offsets, on = normals[order], offsets[order], on[:, order]
        nf = len(normals)

        # Order each face's vertices counter-clockwise about its outward normal.
        face_vertices: list[tuple[int, ...]] = []
        for f in range(nf):
            ids = np.flatnonzero(on[:, f])
            c = verts[ids].mean(axis=0)
            n = normals[f]
            ref = _unit(np.cross(n, [1.0, 0, 0]) if abs(n[0]) < 0.9 else np.cross(n, [0, 1.0, 0]))
            ref2 = np.cross(n, ref)
            ang = np.arctan2((verts[ids] - c) @ ref2, (verts[ids] - c) @ ref)
            face_vertices.append(tuple(int(i) for i in ids[np.argsort(ang)]))

        # Vertex numbering by the sorted tuple of incident face numbers.
        vfaces = [tuple(int(f) for f in np.flatnonzero(on[v])) for v in range(len(verts))]
        vorder = sorted(range(len(verts)), key=lambda v: vfaces[v])
        remap = {old: new for new, old in enumerate(vorder)}
        verts = verts[vorder]
        vfaces = [vfaces[v] for v in vorder]
        face_vertices = [tuple(remap[v] for v in fv) for fv in face_vertices]

        # Edges: consecutive vertices of a face polygon; each edge joins exactly two faces.
        edges: dict[tuple[int, int], tuple[int, int]] = {}
        for fv in face_vertices:
            for i in range(len(fv)):
                a, b = fv[i], fv[(i + 1) % len(fv)]
                key = (min(a, b), max(a, b))
                common = sorted(set(vfaces[a]) & set(vfaces[b]))
                if len(common) != 2:
                    raise GeometryError(f"{where}: could not resolve the edge between two vertices")
                edges[key] = (common[0], common[1])
        eorder = sorted(edges, key=lambda k: edges[k])
        edge_vertices = list(eorder)
        edge_faces = [edges[k] for k in eorder]

        com = verts.mean(axis=0) if center_of_mass is None else np.asarray(center_of_mass, float)
        if center_of_mass is not None and (
                com.shape != (3,) or not np.isfinite(com).all()
                or not (normals @ com - offsets < 0).all()):
            raise GeometryError(f"{where}: center_of_mass {com.tolist()} is not a point inside "
                                "the object")
        if center_of_mass is None:
            # centroid of the solid (not of the vertices)
            com = _solid_centroid(verts, face_vertices)
        normals = np.where(np.abs(normals) < TOL.round_off, 0.0, normals) + 0.0
        com = np.where(np.abs(com) < TOL.degenerate * scale, 0.0, com) + 0.0
        obj = cls(
            vertices=verts,
            face_normals=normals,
            face_offsets=offsets,
            face_vertices=face_vertices,
            edge_vertices=edge_vertices,
            edge_faces=edge_faces,
            vertex_faces=vfaces,
            center_of_mass=com,
            mass=float(mass),
            snap=snap,
        )
        obj._index()
        return obj

    def _index(self) -> None:
        prims: dict[str, Primitive] = {}
        for f, fv in enumerate(self.face_vertices):
            prims[f"f{f + 1}"] = Primitive(f"f{f + 1}", "face", frozenset(fv), frozenset([f]))
        for e, (a, b) in enumerate(self.edge_vertices):
            prims[f"e{e + 1}"] = Primitive(
                f"e{e + 1}", "edge", frozenset([a, b]), frozenset(self.edge_faces[e])
            )
        for v, vf in enumerate(self.vertex_faces):
            prims[f"v{v + 1}"] = Primitive(f"v{v + 1}", "vertex", frozenset([v]), frozenset(vf))
        self.primitives = prims
        self.by_vertex_set = {p.vertices: p.label for p in prims.values()}
        self.by_face_set = {p.faces: p.label for p in prims.values()}

    # ------------------------------------------------------------------ queries
    @property
    def scale(self) -> float:
        """Largest extent of the object (used to scale tolerances)."""
        return float(np.ptp(self.vertices, axis=0).max())

    @property
    def n_faces(self) -> int:
        return len(self.face_vertices)

    @property
    def n_edges(self) -> int:
        return len(self.edge_vertices)

    @property
    def n_vertices(self) -> int:
        return len(self.vertices)

    def labels(self, kind: str | None = None) -> list[str]:
        """Labels of all primitives (or of one kind), faces first, in numbering order."""
        return [p.label for p in self.primitives.values() if kind is None or p.kind == kind]

    def primitive(self, label: str) -> Primitive:
        try:
            return self.primitives[label]
        except KeyError:
            raise LabelError(
                f"unknown object primitive '{label}' (the object has f1..f{self.n_faces}, "
                f"e1..e{self.n_edges}, v1..v{self.n_vertices})"
            ) from None

    def boundary(self, label: str) -> list[str]:
        """The primitives on the boundary of ``label``: a face's edges and vertices, an edge's two
        vertices, nothing for a vertex."""
        p = self.primitive(label)
        out = []
        for q in self.primitives.values():
            if q.label != label and q.vertices < p.vertices and q.faces > p.faces:
                out.append(q.label)
        return out

    def closure(self, label: str) -> list[str]:
        """``label`` together with its boundary primitives."""
        return [label, *self.boundary(label)]

    def contains(self, a: str, b: str) -> bool:
        """True when primitive ``b`` lies in the closure of primitive ``a`` (``b`` ⊆ cl ``a``)."""
        pa, pb = self.primitive(a), self.primitive(b)
        return pb.vertices <= pa.vertices and pb.faces >= pa.faces

    def position(self, label: str) -> FloatArray:
        """A representative point of the primitive (its centroid), object frame."""
        p = self.primitive(label)
        return self.vertices[sorted(p.vertices)].mean(axis=0)

    def edge_direction(self, e: int) -> FloatArray:
        a, b = self.edge_vertices[e]
        return _unit(self.vertices[b] - self.vertices[a])

    # ------------------------------------------------------------------ labels by direction
    def resolve(self, label: str) -> str:
        """The label of a primitive named by its label (``f2``) or by its outward direction.

        A direction name is the kind letter followed by one to three signed axes: ``f-z`` is the
        face whose outward normal is nearest −z (the bottom), ``e+x-z`` the edge whose outward
        direction (the mean of its two face normals) is nearest (+x −z)/√2, ``v+x+y-z`` likewise
        for a vertex.  Such names survive a re-export of the mesh that renumbers its faces.
        """
        if label in self.primitives:
            return label
        m = _DIRECTION_RE.match(label)
        if not m:
            self.primitive(label)  # raises the usual "unknown object primitive"
        kind = {"f": "face", "e": "edge", "v": "vertex"}[label[0]]
        axes = re.findall(r"([+-])([xyz])", label[1:])
        if len({a for _, a in axes}) != len(axes):
            raise LabelError(f"'{label}': name each axis at most once (e.g. e+x-z)")
        t = np.zeros(3)
        for sign, a in axes:
            t["xyz".index(a)] = 1.0 if sign == "+" else -1.0
        t /= np.linalg.norm(t)
        labs, dirs = self._outward_table(kind)
        dots = dirs @ t
        order = np.argsort(-dots, kind="stable")
        if len(labs) > 1 and dots[order[0]] - dots[order[1]] <= TOL.label_tie:
            raise LabelError(f"'{label}' is ambiguous: {labs[order[0]]} and {labs[order[1]]} are "
                             f"equally near {label[1:]}; name one by its label")
        return labs[int(order[0])]

    def _outward_table(self, kind: str) -> tuple[list[str], FloatArray]:
        """The labels of one kind and their outward directions (computed once)."""
        if kind not in self.outward_cache:
            labs = self.labels(kind)
            self.outward_cache[kind] = (labs, np.array([self.outward(x) for x in labs]))
        return self.outward_cache[kind]

    def outward(self, label: str) -> FloatArray:
        """The unit outward direction of a primitive, object frame: a face's normal, the
        normalised sum of the normals of the faces meeting at an edge or a vertex."""
        n = self.face_normals[sorted(self.primitive(label).faces)].sum(axis=0)
        return n / np.linalg.norm(n)

    def direction_name(self, label: str) -> str | None:
        """The direction name (``f-z``) that :meth:`resolve` maps to ``label``, with the fewest
        axes and nearest to it; ``None`` when no name picks it out."""
        p = self.primitive(label)
        u = self.outward(label)
        names = []
        for k in (1, 2, 3):
            for axes in itertools.combinations("xyz", k):
                for signs in itertools.product("+-", repeat=k):
                    t = np.zeros(3)
                    for s, a in zip(signs, axes):
                        t["xyz".index(a)] = 1.0 if s == "+" else -1.0
                    names.append((k, -float(u @ t) / np.sqrt(k),
                                  p.label[0] + "".join(s + a for s, a in zip(signs, axes))))
        for _, neg, name in sorted(names):
            if -neg <= 0:
                continue  # a name pointing away from the primitive cannot pick it out
            try:
                if self.resolve(name) == label:
                    return name
            except LabelError:
                continue
        return None


def _merge_facets(pts: FloatArray, hull: ConvexHull, tol: float) -> list[tuple[FloatArray, float]]:
    """Planes (unit outward normal, offset) of the faces formed by Qhull's triangles."""
    simp, eqs, nbrs = hull.simplices, hull.equations, hull.neighbors
    cross = np.cross(pts[simp[:, 1]] - pts[simp[:, 0]], pts[simp[:, 2]] - pts[simp[:, 0]])
    order = np.argsort(-np.linalg.norm(cross, axis=1), kind="stable")
    group = np.full(len(simp), -1)
    planes: list[tuple[FloatArray, float]] = []
    for seed in order:
        if group[seed] >= 0:
            continue
        g = len(planes)
        group[seed] = g
        n = eqs[seed, :3] / np.linalg.norm(eqs[seed, :3])
        d = float(-eqs[seed, 3])
        ids = set(simp[seed].tolist())
        grown = True
        while grown:  # until no neighbour joins (a neighbour refused early is tried again)
            grown = False
            border = {int(t) for f in np.flatnonzero(group == g) for t in nbrs[f] if group[t] < 0}
            for t in sorted(border):
                if eqs[t, :3] @ n > 0.5 and np.abs(pts[simp[t]] @ n - d).max() < tol:
                    group[t] = g
                    ids |= set(simp[t].tolist())
                    P = pts[sorted(ids)]
                    c = P.mean(axis=0)
                    m = np.linalg.svd(P - c)[2][2]
                    n = m if m @ n > 0 else -m
                    d = float(n @ c)
                    grown = True
        planes.append((n, d))
    return planes


def _spans_plane(P: FloatArray, tol: float) -> bool:
    """True when the points ``P`` contain three that are not collinear (up to ``tol``)."""
    if len(P) < 3:
        return False
    return bool(np.linalg.svd(P - P.mean(axis=0), compute_uv=False)[1] > tol)


def _solid_centroid(verts: FloatArray, faces: list[tuple[int, ...]]) -> FloatArray:
    """Volume centroid by fan tetrahedralisation from an interior point."""
    o = verts.mean(axis=0)
    vol = 0.0
    acc = np.zeros(3)
    for fv in faces:
        p0 = verts[fv[0]]
        for i in range(1, len(fv) - 1):
            p1, p2 = verts[fv[i]], verts[fv[i + 1]]
            v = abs(np.dot(p0 - o, np.cross(p1 - o, p2 - o))) / 6.0
            vol += v
            acc += v * (o + p0 + p1 + p2) / 4.0
    return acc / vol


# ====================================================================== environment


@dataclass(frozen=True)
class EnvFeature:
    """A labelled face, convex edge or vertex of an environment solid.

    ``planes`` are indices into the solid's planes that are tight on the feature; ``point`` is a
    point of it; ``direction`` the unit direction of an edge (zero otherwise); ``mu`` its
    friction coefficient (0 = frictionless).
    """

    label: str
    kind: str  # "face" | "edge" | "vertex"
    solid: int
    planes: frozenset[int]
    point: tuple[float, float, float]
    direction: tuple[float, float, float]
    mu: float
    bounded: bool  # False when the feature reaches infinity (a half-space face, a line edge)


@dataclass
class Solid:
    """A convex environment solid ``{x : A x <= b}`` with unit rows (possibly unbounded)."""

    name: str
    A: FloatArray
    b: FloatArray
    face_mu: list[float]
    face_labels: list[str | None]
    # filled by Environment
    features: list[EnvFeature] = field(default_factory=list)
    facet_of_plane: dict[int, EnvFeature] = field(default_factory=dict)
    edge_of_planes: dict[frozenset[int], EnvFeature] = field(default_factory=dict)
    vertices: list[EnvFeature] = field(default_factory=list)
    finite_points: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    #: the edge cones prepared by :mod:`gclosure.scene` on first use
    cones: Any = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        """Check the planes and friction; rows of ``A`` are scaled to unit length (with ``b``),
        which leaves the solid unchanged."""
        A = np.asarray(self.A, dtype=float)
        b = np.asarray(self.b, dtype=float)
        m = len(b)
        where = f"solid '{self.name}'"
        if A.ndim != 2 or A.shape != (m, 3) or b.ndim != 1 or m == 0:
            raise GeometryError(f"{where}: A must be (m, 3) and b (m,) with m >= 1, got "
                                f"{A.shape} and {b.shape}")
        if not (np.isfinite(A).all() and np.isfinite(b).all()):
            raise GeometryError(f"{where}: the planes must be finite numbers")
        big = np.abs(A).max(axis=1, keepdims=True)
        if (big < TOL.degenerate).any():
            raise GeometryError(f"{where}: a face normal is the zero vector")
        with np.errstate(over="ignore"):
            A, b = A / big, b / big[:, 0]
            norm = np.linalg.norm(A, axis=1)
            A, b = A / norm[:, None], b / norm
        if not (np.abs(b) <= 1e100).all():  # the lattice's bounding box must stay finite
            raise GeometryError(f"{where}: a face plane is too far from the origin (distance "
                                f"{float(np.abs(b).max()):g}; at most 1e100)")
        self.A, self.b = A, b
        if len(self.face_mu) != m or len(self.face_labels) != m:
            raise GeometryError(f"{where}: give one friction value and one label (or None) per "
                                f"face: {m} faces, {len(self.face_mu)} mu, "
                                f"{len(self.face_labels)} labels")
        for k, mu in enumerate(self.face_mu):
            if isinstance(mu, bool) or not isinstance(mu, (int, float, np.floating, np.integer)) \
                    or not np.isfinite(mu) or mu < 0:
                raise GeometryError(f"{where}: face {k + 1}: friction must be a finite number "
                                    f">= 0, got {mu!r}")

    def exposed(self, u: FloatArray, tol: float = TOL.cone) -> EnvFeature | None:
        """The feature of this solid exposed in direction ``u`` (unit), i.e. whose normal cone
        contains ``u`` in its relative interior; ``None`` when the support in ``u`` is infinite or
        ``u`` lies on a cone boundary (:func:`gclosure.scene.exposed`)."""
        from .scene import exposed

        return exposed(self, u, tol)


class Environment:
    """The environment: convex solids with labelled faces, convex edges and vertices."""

    def __init__(self, solids: list[Solid], edge_labels: dict[str, tuple[str, str]] | None = None,
                 vertex_labels: dict[str, tuple[str, ...]] | None = None,
                 edge_friction: str = "min", where: str = "environment") -> None:
        if edge_friction not in ("min", "max"):
            raise GeometryError(f"{where}: edge_friction must be 'min' or 'max', got "
                                f"{edge_friction!r}")
        self.solids = solids
        self.where = where
        self.features: dict[str, EnvFeature] = {}
        self.edge_friction = edge_friction
        self._build(edge_labels or {}, vertex_labels or {})

    # The bounding box used to compute the face lattice of unbounded solids.
    _BIG = 1e4

    def _build(self, edge_labels: dict[str, tuple[str, str]],
               vertex_labels: dict[str, tuple[str, ...]]) -> None:
        # 1. faces: numbered in the order listed, unless labelled
        lab: str | None
        given = [lab for s in self.solids for lab in s.face_labels if lab is not None]
        for lab, head in ([(x, "F") for x in given] + [(x, "E") for x in edge_labels]
                          + [(x, "V") for x in vertex_labels]):
            if not (isinstance(lab, str) and lab.startswith(head) and lab[1:].isdigit()
                    and lab[1:].isascii() and int(lab[1:]) >= 1):
                raise GeometryError(f"{self.where}: {lab!r} is not a label of an environment "
                                    f"{ {'F': 'face', 'E': 'edge', 'V': 'vertex'}[head]} "
                                    f"({head}1, {head}2, ...)")
        dup = sorted({x for x in given if given.count(x) > 1})
        if dup:
            raise GeometryError(f"{self.where}: face label {dup[0]} is used twice")
        used = set(given)
        counter = itertools.count(1)
        face_num: dict[tuple[int, int], int] = {}
        face_label: dict[tuple[int, int], str] = {}
        for si, s in enumerate(self.solids):
            for k in range(len(s.b)):
                lab = s.face_labels[k]
                if lab is None:
                    while True:
                        lab = f"F{next(counter)}"
                        if lab not in used:
                            break
                    used.add(lab)
                face_label[(si, k)] = lab
        order = sorted(face_label, key=lambda sk: _label_key(face_label[sk]))
        for i, sk in enumerate(order):
            face_num[sk] = i
        label_to_face = {v: k for k, v in face_label.items()}
        explicit_edges = {}
        for elab, (fa, fb) in edge_labels.items():
            for f in (fa, fb):
                if f not in label_to_face:
                    raise GeometryError(
                        f"{self.where}: edge label {elab} names unknown face '{f}'")
            (sa, ka), (sb, kb) = label_to_face[fa], label_to_face[fb]
            if sa != sb:
                raise GeometryError(
                    f"{self.where}: edge {elab} joins faces {fa} and {fb} of different solids; "
                    "only convex edges of one solid are labelled")
            explicit_edges[(sa, frozenset([ka, kb]))] = elab
        explicit_vertices = {}
        for vlab, fs in vertex_labels.items():
            keys = [label_to_face[f] for f in fs if f in label_to_face]
            if len(keys) != len(fs) or len({k[0] for k in keys}) != 1:
                raise GeometryError(f"{self.where}: vertex label {vlab} must name faces of one solid")
            explicit_vertices[(keys[0][0], frozenset(k[1] for k in keys))] = vlab

        finite_pts = []
        pending_edges = []
        pending_vertices = []
        for si, s in enumerate(self.solids):
            # the box must contain the solid's finite features: a floor 2e4 from the origin
            # (a scene in millimetres) was "redundant", one at -2e4 "had no interior"
            big = max(self._BIG, 100.0 * float(np.abs(s.b).max()))
            lattice = _face_lattice(s.A, s.b, big, f"{self.where}: solid '{s.name}'")
            facets, edges, verts, pts = lattice
            for k in range(len(s.b)):
                if k not in facets:
                    raise GeometryError(
                        f"{self.where}: face {face_label[(si, k)]} of solid '{s.name}' is redundant "
                        "(it does not bound the solid)")
            for k, (p, bounded) in facets.items():
                feat = EnvFeature(face_label[(si, k)], "face", si, frozenset([k]), tuple(p),
                                  (0.0, 0.0, 0.0), float(s.face_mu[k]), bounded)
                s.facet_of_plane[k] = feat
                s.features.append(feat)
                self.features[feat.label] = feat
            for key, (p, d, bounded) in edges.items():
                pending_edges.append((si, key, p, d, bounded))
            for key, p in verts.items():
                pending_vertices.append((si, key, p))
            finite_pts.append(pts)
            s.finite_points = pts

        def mu_of(si: int, planes: frozenset[int]) -> float:
            mus = [self.solids[si].face_mu[k] for k in planes]
            return float(min(mus) if self.edge_friction == "min" else max(mus))

        used_e = set(explicit_edges.values())
        pending_edges.sort(key=lambda x: sorted(face_num[(x[0], k)] for k in x[1]))
        ecount = itertools.count(1)
        for si, key, p, d, bounded in pending_edges:
            lab = explicit_edges.get((si, key))
            if lab is None:
                while True:
                    lab = f"E{next(ecount)}"
                    if lab not in used_e:
                        break
                used_e.add(lab)
            feat = EnvFeature(lab, "edge", si, key, tuple(p), tuple(d), mu_of(si, key), bounded)
            self.solids[si].edge_of_planes[key] = feat
            self.solids[si].features.append(feat)
            self.features[lab] = feat
        for (si, key) in explicit_edges:
            if key not in self.solids[si].edge_of_planes:
                lab = explicit_edges[(si, key)]
                raise GeometryError(f"{self.where}: {lab} does not name a convex edge of a solid")
        used_v = set(explicit_vertices.values())
        pending_vertices.sort(key=lambda x: sorted(face_num[(x[0], k)] for k in x[1]))
        vcount = itertools.count(1)
        for si, key, p in pending_vertices:
            lab = explicit_vertices.get((si, key))
            if lab is None:
                while True:
                    lab = f"V{next(vcount)}"
                    if lab not in used_v:
                        break
                used_v.add(lab)
            feat = EnvFeature(lab, "vertex", si, key, tuple(p), (0.0, 0.0, 0.0),
                              mu_of(si, key), True)
            self.solids[si].vertices.append(feat)
            self.solids[si].features.append(feat)
            self.features[lab] = feat
        self.finite_points = np.concatenate(finite_pts) if finite_pts else np.zeros((0, 3))

    def feature(self, label: str) -> EnvFeature:
        try:
            return self.features[label]
        except KeyError:
            raise LabelError(
                f"unknown environment primitive '{label}' (known: {', '.join(self.labels())})"
            ) from None

    def labels(self) -> list[str]:
        kinds = {"face": 0, "edge": 1, "vertex": 2}
        return sorted(self.features, key=lambda lab: (kinds[self.features[lab].kind],
                                                      _label_key(lab)))

    def contains(self, a: str, b: str) -> bool:
        """True when feature ``b`` lies in the closure of feature ``a``."""
        fa, fb = self.feature(a), self.feature(b)
        return fa.solid == fb.solid and fa.planes <= fb.planes


def _label_key(label: str) -> tuple[str, int]:
    head = label.rstrip("0123456789")
    tail = label[len(head):]
    return (head, int(tail) if tail else 0)


def _face_lattice(A: FloatArray, b: FloatArray, big: float, where: str):
    """Facets, edges and vertices of ``{x: A x <= b}`` (possibly unbounded).

    Returns ``(facets, edges, vertices, finite_points)``: ``facets`` maps plane index → (a point
    on the facet, bounded?); ``edges`` maps frozenset({k, l}) → (point, unit direction, bounded?);
    ``vertices`` maps frozenset(planes) → point.  Computed by clipping with a large box; features
    that touch the box only are at infinity and are not features.
    """
    m = len(b)
    box_A = np.vstack([np.eye(3), -np.eye(3)])
    box_b = np.full(6, big)
    AA = np.vstack([A, box_A])
    bb = np.concatenate([b, box_b])
    # Chebyshev centre: a strictly interior point.
    norms = np.linalg.norm(AA, axis=1)
    res = linprog(np.array([0, 0, 0, -1.0]), A_ub=np.hstack([AA, norms[:, None]]), b_ub=bb,
                  bounds=[(None, None)] * 3 + [(0, 1.0)], method="highs")
    if res.status != 0 or res.x[3] <= TOL.contact:
        raise GeometryError(f"{where}: the solid has no interior (its faces enclose no volume)")
    x0 = res.x[:3]
    try:
        hs = HalfspaceIntersection(np.hstack([AA, -bb[:, None]]), x0)
    except Exception:  # Qhull: the faces are too close to degenerate for a clean intersection
        raise GeometryError(f"{where}: the faces do not bound a proper solid (Qhull could not "
                            "intersect them)") from None
    pts = hs.intersections
    tol = TOL.lattice
    tight = np.abs(pts @ AA.T - bb) < tol * (1 + np.abs(bb))
    # merge duplicate points
    uniq: list[int] = []
    for i in range(len(pts)):
        if all(np.linalg.norm(pts[i] - pts[j]) > TOL.contact * big for j in uniq):
            uniq.append(i)
    pts, tight = pts[uniq], tight[uniq]
    is_box = np.zeros(m + 6, bool)
    is_box[m:] = True
    at_inf = tight[:, m:].any(axis=1)
    facets = {}
    for k in range(m):
        ids = np.flatnonzero(tight[:, k])
        if len(ids) < 3:
            continue
        P = pts[ids]
        if np.linalg.matrix_rank(P[1:] - P[0], tol=TOL.contact * big) < 2:
            continue
        fin = ids[~at_inf[ids]]
        point = _project_to_plane(np.zeros(3), A[k], b[k])
        if np.any(A @ point > b + TOL.contact * (1 + np.abs(b))):
            point = pts[fin].mean(axis=0) if len(fin) else _project_to_plane(x0, A[k], b[k])
        facets[k] = (point, not at_inf[ids].any())
    edges = {}
    for k, l in itertools.combinations(sorted(facets), 2):
        ids = np.flatnonzero(tight[:, k] & tight[:, l])
        if len(ids) < 2:
            continue
        d = np.cross(A[k], A[l])
        if np.linalg.norm(d) < TOL.parallel:
            continue
        d = _unit(d)
        fin = ids[~at_inf[ids]]
        M = np.vstack([A[k], A[l]])
        point = np.linalg.lstsq(M, np.array([b[k], b[l]]), rcond=None)[0]  # nearest the origin
        if np.any(A @ point > b + TOL.contact * (1 + np.abs(b))):
            point = pts[fin].mean(axis=0) if len(fin) else (
                x0 + np.linalg.lstsq(M, np.array([b[k], b[l]]) - M @ x0, rcond=None)[0])
        edges[frozenset([k, l])] = (point, d, not at_inf[ids].any())
    verts = {}
    for iv in np.flatnonzero(~at_inf):
        planes = frozenset(int(k) for k in np.flatnonzero(tight[iv, :m]))
        if len(planes) >= 3:
            verts[planes] = pts[iv]
    finite = pts[~at_inf]
    return facets, edges, verts, finite


def _project_to_plane(x: FloatArray, n: FloatArray, d: float) -> FloatArray:
    return x - (x @ n - d) * n
