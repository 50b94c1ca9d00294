"""Covers of a mode's configurations by cells, and the outer generators of a cell (method.md §6).

A configuration of a mode is an object orientation R allowed by its ECF, a point for each robot
inside its primitive and, for an ``actuator-line`` robot, an axis inside its friction cone.  In
the object frame (centre of mass at the origin) the generators of the closure test depend on R
only through the world-fixed directions seen from the object: gravity Rᵀ(0, 0, −1), the normals
of the environment faces, the directions of environment edges.  Everything else is body-fixed.

**The up vector.**  Gravity and vertical environment normals (floors, step tops) are functions of
u = Rᵀ e_z alone, and so are the normals of the contacts whose normal is not body-fixed in the
shipped scenes: an object face on anything has the face's normal; an object edge on a floor has
normal u; an object edge on a wall (a horizontal normal n) has normal ±(d × u)/|d × u| (d the
edge direction), because Rᵀn is perpendicular to both u and d.  The remaining contacts — a
vertex on a wall, an edge on an inclined face, edge on edge — are bounded by the normal cone of
the object feature, which holds for every orientation.  So a cell is a region of the sphere of
up vectors, not of SO(3): a spherical quadrilateral, the image of a square of a cube face under
normalisation (:class:`UpCell`).  It is geodesically convex and lies in the cone of its corners
u_1..u_4, which gives the outer generators exactly:

* gravity −u for u in the cell is a positive combination of the rays −u_k;
* a friction cone of half-angle atan μ about a normal ranging over a geodesically convex set is
  contained in the conic hull of the friction cones about that set's corners (the polar of the
  hull is the set of y whose angle to −u_k exceeds π/2 − atan μ... for every k, a cap, hence
  convex, hence it holds for the whole set);
* a point ranging over a convex polygon: for a fixed force the wrench is linear in the point, so
  the generators at the polygon's vertices generate those of every point inside;
* an actuator axis ranging over a square of the cone's tangent plane at height 1: the rays at
  the square's corners generate every axis in it.

**The yaw.**  The up vector leaves one turn about the vertical free, and walls see it.  All wall
normals are horizontal, so one of them fixes the others: if w = Rᵀh is the normal of a reference
wall (world normal h) seen from the object, a wall of world normal n = cos α h + sin α (e_z × h) is
seen as Rᵀn = cos α w + sin α (u × w).  The reference is a face on a wall when there is one (w is
then body-fixed), else an edge on a wall that is never vertical (w = ±(d × u)/|d × u|, a
function of u), else a contact whose w gets a cell of its own on the sphere, split like the
others (:attr:`Cell.normals`).  Over a cell, with u = Σ a_j u_j / s (Σ a_j = 1, s between
cos ρ and 1) and w in the cone of rays w_i, Rᵀn lies in the cone of the vectors
cos α w_i + t sin α (u_j × w_i) for t = 1 and t = 1/cos ρ — the expression is affine in 1/s
(:meth:`OuterModel.wall_normals`).  An edge that may stand vertical (d = ±u) has no normal as a
function of u; the shared yaw covers it, as it couples several vertices on walls that would
otherwise get independent cells.

**Counting in a quotient.**  Gravity and every frictionless or sliding contact with a floor
give wrenches (λu, m) with m ⊥ u: a 3-dimensional subspace V.  A configuration closes only if
the generators' projection onto the complement S = {(f, m): f ⊥ u, m ∥ u} positively spans S,
which takes at least four rays.  A frictionless contact on a wall projects to one ray per
configuration for a vertex or a vertical edge (its ends differ by a multiple of u), to a cone
of two rays for any other edge or a face; an actuator-line robot is one ray.  When these add
up to three or fewer, no configuration of the cell closes, whatever the yaw, the points and the
axes (:meth:`OuterModel.quotient_rays`): a box flat on a frictionless floor with a vertical edge
on a frictionless wall and two pushers is decided by one such cell, where the branch and bound
over nine free parameters would not finish.

**Cells of robots.**  Each robot's point ranges over a box of its face's plane clipped to the face
polygon, and each actuator axis over a square of tangent coordinates; both are split like the
orientation, so a cell of a mode class is the product (up cell, point box, axis box per robot).

**Which up vectors a contact formation allows.**  For a contact of object feature x with an
environment face of outward normal n, Rᵀ(−n) lies in the outward normal cone K(x) of x, and its
angle to u is the fixed angle between −n and e_z.  The angles from the cell centre to K(x) form an
interval [d_min, d_max]; over the cell they move by at most the cell's radius ρ, so a cell whose
widened interval misses the fixed angle holds no orientation of the contact formation and is
dropped (:func:`excluded`).  An object face against an environment edge or vertex is handled the
same way with the roles of the two sides exchanged.  Dropping is the only place where the cover
uses the contact formation; keeping a cell is always sound.

Everything here is numpy; the cells, their corners and the generators are public so that a cover
can be written to a file and re-checked without this module (``gclosure verify``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import nnls

from .closure import Generators
from .contacts import CF
from .wrenches import cross, rnorm, tangents, vnorm

__all__ = [
    "AxisBox",
    "Cell",
    "PointBox",
    "UpCell",
    "ArcUp",
    "FixedUp",
    "angle_interval",
    "SPLIT_KINDS",
    "cone_rays",
    "excluded",
    "may_hold",
    "root_cells",
    "fixed_up",
    "outer_generators",
    "root_up_cells",
    "up_roots",
    "wall_band",
]

FloatArray = NDArray[np.float64]

_AXES = ((0, 1, 2), (1, 2, 0), (2, 0, 1))


@dataclass(frozen=True)
class UpCell:
    """A square [x0, x1] × [y0, y1] ⊂ [−1, 1]² of cube face ``face`` (axis ``face // 2``, sign
    + for even faces), normalised onto the sphere of up vectors u = Rᵀ e_z (object frame)."""

    face: int
    x0: float
    x1: float
    y0: float
    y1: float
    depth: int = 0

    def _point(self, x: float, y: float) -> FloatArray:
        a, b, c = _AXES[self.face // 2]
        v = np.zeros(3)
        v[a] = 1.0 if self.face % 2 == 0 else -1.0
        v[b], v[c] = x, y
        return v / vnorm(v)

    @cached_property
    def _geometry(self) -> tuple[FloatArray, FloatArray, float]:
        """(corners, centre, radius), computed once per cell (read-only arrays)."""
        C = np.array([self._point(self.x0, self.y0), self._point(self.x1, self.y0),
                      self._point(self.x1, self.y1), self._point(self.x0, self.y1)])
        c = self._point((self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2)
        r = float(np.arccos(np.clip(C @ c, -1, 1)).max())
        C.setflags(write=False)
        c.setflags(write=False)
        return C, c, r

    def corners(self) -> FloatArray:
        """The four corners (4, 3), unit vectors, in order around the cell."""
        return self._geometry[0]

    def centre(self) -> FloatArray:
        return self._geometry[1]

    def radius(self) -> float:
        """The largest angle from the centre to the cell (attained at a corner: the angle to a
        fixed direction is quasi-convex on the cone over the square)."""
        return self._geometry[2]

    def split(self) -> tuple[UpCell, ...]:
        xm, ym = (self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2
        d = self.depth + 1
        f = self.face
        return (UpCell(f, self.x0, xm, self.y0, ym, d), UpCell(f, xm, self.x1, self.y0, ym, d),
                UpCell(f, self.x0, xm, ym, self.y1, d), UpCell(f, xm, self.x1, ym, self.y1, d))

    @property
    def weight(self) -> float:
        """Share of the whole sphere in parameter measure (each of the 6 faces counts 1/6)."""
        return (self.x1 - self.x0) * (self.y1 - self.y0) / 24.0


@dataclass(frozen=True)
class FixedUp:
    """The up vector of a contact formation that fixes it (an object face on a floor: u is
    minus the face's outward normal): a cell of radius 0 that is never split."""

    u: tuple[float, float, float]
    depth: int = 0

    def corners(self) -> FloatArray:
        return np.tile(np.asarray(self.u, float), (4, 1))

    def centre(self) -> FloatArray:
        return np.asarray(self.u, float)

    def radius(self) -> float:
        return 0.0

    def split(self) -> tuple[FixedUp, ...]:
        return (self,)

    @property
    def weight(self) -> float:
        return 1.0


@dataclass(frozen=True)
class ArcUp:
    """Up vectors u(φ) = cos φ a + sin φ b for φ in [φ0, φ1] (φ1 − φ0 <= π/2): the up vectors of
    an edge on a floor (the arc between minus its faces' normals) or of a face on a wall (the
    great circle perpendicular to the face normal).  The cone over the arc is generated by its
    two ends, which serve as the corners."""

    a: tuple[float, float, float]
    b: tuple[float, float, float]
    p0: float
    p1: float
    depth: int = 0
    span: float = 1.0

    def _u(self, p: float) -> FloatArray:
        return math.cos(p) * np.asarray(self.a) + math.sin(p) * np.asarray(self.b)

    def corners(self) -> FloatArray:
        return np.array([self._u(self.p0), self._u(self.p1)])

    def centre(self) -> FloatArray:
        return self._u((self.p0 + self.p1) / 2)

    def radius(self) -> float:
        return (self.p1 - self.p0) / 2

    def split(self) -> tuple[ArcUp, ...]:
        m = (self.p0 + self.p1) / 2
        return (ArcUp(self.a, self.b, self.p0, m, self.depth + 1, self.span),
                ArcUp(self.a, self.b, m, self.p1, self.depth + 1, self.span))

    @property
    def weight(self) -> float:
        return (self.p1 - self.p0) / self.span


def _tup(v: FloatArray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def up_roots(cons: list[UpConstraint], obj, env, cf: CF) -> list:
    """The root cells of a primitive CF's up vectors, as tight as its contacts allow: a single
    point for a face on a floor, an arc for an edge on a floor or a face on a wall (four
    quarter circles), else the six cube faces.  Cells no orientation reaches are dropped."""
    fix = fixed_up(cons) or _triad_up(obj, env, cf)
    if fix is not None:
        return [fix] if excluded(fix, cons) is None else []
    roots: list = []
    for pc in sorted(cf, key=lambda p: str(p)):
        a = obj.primitive(pc.obj)
        b = env.feature(pc.other)
        if b.kind != "face":
            continue
        n = env.solids[b.solid].A[next(iter(b.planes))]
        if a.kind == "edge" and abs(n[2]) > 1 - 1e-12:  # an edge on a floor (or ceiling)
            K = obj.face_normals[sorted(a.faces)]
            g0, g1 = (-K[0], -K[1]) if n[2] > 0 else (K[0], K[1])
            ang = float(np.arccos(np.clip(g0 @ g1, -1, 1)))
            bb = g1 - (g1 @ g0) * g0
            bb /= np.linalg.norm(bb)
            k = max(1, math.ceil(ang / (math.pi / 2)))
            roots = [ArcUp(_tup(g0), _tup(bb), ang * i / k, ang * (i + 1) / k, 0, ang)
                     for i in range(k)]
            break
        if a.kind == "face" and abs(n[2]) < 1e-12:  # a face on a wall: u ⊥ the face normal
            f = obj.face_normals[next(iter(a.faces))]
            e1 = cross(f, np.array([1.0, 0, 0] if abs(f[0]) < 0.9 else [0, 1.0, 0]))
            e1 /= np.linalg.norm(e1)
            e2 = cross(f, e1)
            roots = [ArcUp(_tup(e1), _tup(e2), i * math.pi / 2, (i + 1) * math.pi / 2, 0,
                           2 * math.pi) for i in range(4)]
    if not roots:
        roots = root_up_cells(0)
    return [r for r in roots if excluded(r, cons) is None]


def _triad_up(obj, env, cf: CF) -> FixedUp | None:
    """Two object faces flat on environment faces with non-parallel normals fix the whole
    orientation: R maps −n_f to n_F for both (Kabsch on the two pairs), so u = Rᵀ e_z."""
    pairs = []
    for pc in sorted(cf, key=lambda p: str(p)):
        a = obj.primitive(pc.obj)
        b = env.feature(pc.other)
        if a.kind == "face" and b.kind == "face":
            nf = obj.face_normals[next(iter(a.faces))]
            nF = env.solids[b.solid].A[next(iter(b.planes))]
            pairs.append((-nf, nF))
    for i in range(len(pairs)):
        for j in range(i + 1, len(pairs)):
            (a1, b1), (a2, b2) = pairs[i], pairs[j]
            if np.linalg.norm(cross(a1, a2)) < 1e-6:
                continue
            A = np.array([a1, a2, cross(a1, a2)])
            B = np.array([b1, b2, cross(b1, b2)])
            U, _, Vt = np.linalg.svd(B.T @ A)  # R ≈ argmin Σ |R a − b|², a rotation
            D = np.diag([1.0, 1.0, float(np.sign(np.linalg.det(U @ Vt)))])
            R = U @ D @ Vt
            if max(np.linalg.norm(R @ a1 - b1), np.linalg.norm(R @ a2 - b2)) > 1e-6:
                return None  # the two pairs are inconsistent: leave it to the cube cells
            u = R.T @ np.array([0.0, 0.0, 1.0])
            return FixedUp(_tup(u / np.linalg.norm(u)))
    return None


def fixed_up(cons: list[UpConstraint]) -> FixedUp | None:
    """The up vector when a constraint fixes it: a face (a one-vector cone) on a horizontal
    environment face (the angle between the face normal and u is 0 or π)."""
    for k in cons:
        if k.kind == "cone" and len(k.G) == 1 and (k.lo < 1e-12 or k.lo > math.pi - 1e-12):
            u = k.G[0] if k.lo < 1e-12 else -k.G[0]
            u = u / np.linalg.norm(u)
            return FixedUp((float(u[0]), float(u[1]), float(u[2])))
    return None


def root_up_cells(split: int = 1) -> list[UpCell]:
    """The six cube faces, each split ``split`` times into four (24 cells for 1)."""
    cells = [UpCell(f, -1.0, 1.0, -1.0, 1.0) for f in range(6)]
    for _ in range(split):
        cells = [c for cell in cells for c in cell.split()]
    return cells


# ---------------------------------------------------------------------------- which cells


def _angle_to_cone(c: FloatArray, G: FloatArray) -> float:
    """The angle between unit vector ``c`` and the cone generated by the rows of ``G``."""
    lam, _ = nnls(G.T, c)
    p = G.T @ lam
    n = vnorm(p)
    if n > 1e-12:
        return float(np.arccos(np.clip(c @ p / n, -1, 1)))
    # c in the polar cone: the best direction of the cone is one of its generators
    Gn = G / rnorm(G, keepdims=True)
    return float(np.arccos(np.clip((Gn @ c).max(), -1, 1)))


def angle_interval(c: FloatArray, G: FloatArray) -> tuple[float, float]:
    """[min, max] of the angle between unit ``c`` and unit vectors of the cone of ``G``'s rows."""
    return _angle_to_cone(c, G), math.pi - _angle_to_cone(-c, G)


@dataclass(frozen=True)
class UpConstraint:
    """An orientation constraint of one principal contact, as seen from the up vector:
    ``kind == "cone"``: some unit v in the cone of ``G`` has angle ``theta`` to u;
    ``kind == "vector"``: the angle between body-fixed ``v`` and u lies in [lo, hi]."""

    kind: str
    G: FloatArray
    lo: float
    hi: float
    pc: str


def up_constraints(obj, env, cf: CF) -> list[UpConstraint]:
    """The constraints of primitive CF ``cf`` on the up vector (see the module docstring)."""
    ez = np.array([0.0, 0.0, 1.0])
    out = []
    for pc in cf:
        a = obj.primitive(pc.obj)
        b = env.feature(pc.other)
        S = env.solids[b.solid]
        nb = np.array([S.A[k] for k in sorted(b.planes)])  # outward normals of the solid there
        if b.kind == "face":
            th = float(np.arccos(np.clip(-nb[0] @ ez, -1, 1)))
            K = obj.face_normals[sorted(a.faces)]
            out.append(UpConstraint("cone", K, th, th, str(pc)))
        elif a.kind == "face":
            # R n_f lies in the cone of −(the solid's normals at the feature)
            lo, hi = angle_interval(ez, -nb)
            out.append(UpConstraint("vector", obj.face_normals[next(iter(a.faces))][None], lo, hi,
                                    str(pc)))
    return out


def excluded(cell: UpCell | FixedUp | ArcUp, cons: list[UpConstraint]) -> str | None:
    """The label of a principal contact that no up vector of ``cell`` allows, or None."""
    c, r = cell.centre(), cell.radius()
    for k in cons:
        if k.kind == "cone":
            dmin, dmax = angle_interval(c, k.G)
            if k.lo > dmax + r + 1e-12 or k.hi < dmin - r - 1e-12:
                return k.pc
        else:
            a = float(np.arccos(np.clip(k.G[0] @ c, -1, 1)))
            if a + r < k.lo - 1e-12 or a - r > k.hi + 1e-12:
                return k.pc
    return None


# ---------------------------------------------------------------------------- robot cells


@dataclass(frozen=True)
class PointBox:
    """A box [x0, x1] × [y0, y1] in the plane of a face (coordinates along the face's tangents
    from its centroid), clipped to the face polygon."""

    x0: float
    x1: float
    y0: float
    y1: float

    def split(self) -> tuple[PointBox, PointBox]:
        if self.x1 - self.x0 >= self.y1 - self.y0:
            m = (self.x0 + self.x1) / 2
            return PointBox(self.x0, m, self.y0, self.y1), PointBox(m, self.x1, self.y0, self.y1)
        m = (self.y0 + self.y1) / 2
        return PointBox(self.x0, self.x1, self.y0, m), PointBox(self.x0, self.x1, m, self.y1)

    def size(self) -> float:
        return max(self.x1 - self.x0, self.y1 - self.y0)


@dataclass(frozen=True)
class AxisBox:
    """Actuator axes n + μ (a t1 + b t2) for (a, b) in [a0, a1] × [b0, b1] ⊂ [−1, 1]² (the
    friction cone is the unit disc)."""

    a0: float = -1.0
    a1: float = 1.0
    b0: float = -1.0
    b1: float = 1.0

    def split(self) -> tuple[AxisBox, ...]:
        if self.a1 - self.a0 >= self.b1 - self.b0:
            m = (self.a0 + self.a1) / 2
            kids = (AxisBox(self.a0, m, self.b0, self.b1), AxisBox(m, self.a1, self.b0, self.b1))
        else:
            m = (self.b0 + self.b1) / 2
            kids = (AxisBox(self.a0, self.a1, self.b0, m), AxisBox(self.a0, self.a1, m, self.b1))
        return tuple(k for k in kids if k.meets_disc())

    def meets_disc(self) -> bool:
        da = max(self.a0, 0.0, -self.a1)
        db = max(self.b0, 0.0, -self.b1)
        return da * da + db * db < 1.0

    def corners(self) -> FloatArray:
        return np.array([[self.a0, self.b0], [self.a1, self.b0], [self.a1, self.b1],
                         [self.a0, self.b1]])

    def centre(self) -> FloatArray:
        c = np.array([(self.a0 + self.a1) / 2, (self.b0 + self.b1) / 2])
        n = float(np.linalg.norm(c))
        return c * (0.95 / n) if n > 0.95 else c

    def size(self) -> float:
        return max(self.a1 - self.a0, self.b1 - self.b0) / 2


class FaceFrame:
    """A face of the object: centroid, inward normal, tangents and its polygon in 2-D."""

    def __init__(self, obj, face: int) -> None:
        V = obj.vertices[list(obj.face_vertices[face])] - obj.center_of_mass
        self.c = V.mean(axis=0)
        self.n = -obj.face_normals[face]
        self.t1, self.t2 = tangents(self.n)
        self.poly = np.stack([(V - self.c) @ self.t1, (V - self.c) @ self.t2], 1)
        self.extent = float(np.ptp(self.poly, axis=0).max())

    def root(self) -> PointBox:
        lo, hi = self.poly.min(axis=0), self.poly.max(axis=0)
        return PointBox(float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1]))

    def clip(self, box: PointBox) -> FloatArray:
        """The face polygon ∩ box (2-D vertices; empty when they do not meet)."""
        P = self.poly
        for a, b in (((1, 0), box.x1), ((-1, 0), -box.x0), ((0, 1), box.y1), ((0, -1), -box.y0)):
            P = _clip2(P, np.array(a, float), b)
            if len(P) == 0:
                break
        return P

    def to3(self, P: FloatArray) -> FloatArray:
        return self.c + P[:, :1] * self.t1 + P[:, 1:2] * self.t2


def _clip2(P: FloatArray, a: FloatArray, b: float) -> FloatArray:
    """The convex polygon P ∩ {x: a·x <= b} (Sutherland–Hodgman on one line)."""
    if len(P) == 0:
        return P
    s = P @ a - b
    out = []
    for i in range(len(P)):
        j = (i + 1) % len(P)
        if s[i] <= 0:
            out.append(P[i])
        if (s[i] < 0 < s[j]) or (s[j] < 0 < s[i]):
            w = s[i] / (s[i] - s[j])
            out.append(P[i] + w * (P[j] - P[i]))
    return np.array(out).reshape(-1, 2)


# ---------------------------------------------------------------------------- cells of a class


@dataclass(frozen=True)
class RobotSlot:
    """One robot of a mode class: its model, friction, pad, primitive (object label)."""

    model: str
    mu: float
    pad: tuple[float, float]
    prim: str


@dataclass(frozen=True)
class Cell:
    """A cell of a mode class's configurations: an up cell; per robot a point box (faces; None
    for edges and vertices) and an axis box (``actuator-line`` on a face; else None); and, when
    the yaw reference is neither a face nor a never-vertical edge on a wall, one cell of the
    sphere for the reference wall's normal seen from the object (which turns with the yaw: the
    up vector alone does not fix it)."""

    up: UpCell | FixedUp | ArcUp
    points: tuple[PointBox | None, ...]
    axes: tuple[AxisBox | None, ...]
    weight: float = 1.0
    normals: tuple[UpCell, ...] = ()

    def components(self, frames: list[FaceFrame | None]) -> list[tuple[str, int]]:
        """The components that can still be split, as (kind, index): ``("up", -1)``,
        ``("normal", j)``, ``("point", j)``, ``("axis", j)``."""
        out: list[tuple[str, int]] = []
        if self.up.radius() > 0:
            out.append(("up", -1))
        out += [("normal", j) for j in range(len(self.normals))]
        for j, (p, a) in enumerate(zip(self.points, self.axes)):
            if p is not None and frames[j] is not None and p.size() > 1e-9:
                out.append(("point", j))
            if a is not None and a.size() > 1e-9:
                out.append(("axis", j))
        return out

    def split_along(self, kind: str, j: int) -> tuple[Cell, ...]:
        """The children of splitting component (``kind``, ``j``): the up cell or a normal cell
        into four (an arc into two), a point box or an axis box in two (axis: four)."""
        if kind == "up":
            kids = self.up.split()
            return tuple(Cell(k, self.points, self.axes, self.weight / len(kids), self.normals)
                         for k in kids)
        if kind == "normal":
            nk = self.normals[j].split()
            return tuple(Cell(self.up, self.points, self.axes, self.weight / len(nk),
                              self.normals[:j] + (k,) + self.normals[j + 1:]) for k in nk)
        if kind == "point":
            pk = self.points[j].split()  # type: ignore[union-attr]
            return tuple(Cell(self.up, self.points[:j] + (k,) + self.points[j + 1:], self.axes,
                              self.weight / len(pk), self.normals) for k in pk)
        if kind == "axis":
            ak = self.axes[j].split()  # type: ignore[union-attr]
            return tuple(Cell(self.up, self.points, self.axes[:j] + (k,) + self.axes[j + 1:],
                              self.weight / len(ak), self.normals) for k in ak)
        raise ValueError(f"unknown cell component {kind!r}")

    def split_options(self, frames: list[FaceFrame | None]) -> list[tuple[str, int]]:
        """Every component that can be split: the candidates of strong branching."""
        return self.components(frames)

    def split_choice(self, frames: list[FaceFrame | None]) -> tuple[str, int] | None:
        """The largest component, sizes relative to their roots (the up cell's and the normal
        cells' radii against 45°, a point box against its face, an axis box against the cone);
        None when nothing is left to split (the cell is one configuration)."""
        best, which = self.up.radius() / (math.pi / 4), ("up", -1)
        for j, (p, a) in enumerate(zip(self.points, self.axes)):
            fr = frames[j]
            if p is not None and fr is not None and p.size() / fr.extent > best:
                best, which = p.size() / fr.extent, ("point", j)
            if a is not None and a.size() > best:
                best, which = a.size(), ("axis", j)
        for j, nc in enumerate(self.normals):
            if nc.radius() / (math.pi / 4) > best:
                best, which = nc.radius() / (math.pi / 4), ("normal", j)
        return None if best == 0.0 else which

    def split(self, frames: list[FaceFrame | None]) -> tuple[Cell, ...]:
        """Split the largest component (:meth:`split_choice`); () when nothing is left."""
        which = self.split_choice(frames)
        return () if which is None else self.split_along(*which)


#: Component kinds as they are numbered in a certificate file's cell paths.
SPLIT_KINDS = ("up", "normal", "point", "axis")


def may_hold(kid: Cell, parent: Cell, cons: list[UpConstraint], model: OuterModel,
             frames: list[FaceFrame | None]) -> bool:
    """Whether child cell ``kid`` of ``parent`` may hold a configuration; False only when
    it provably holds none (an up cell the contacts exclude, a normal cell off its band or
    cone, a point box off the face), so dropping it is sound."""
    if kid.up is not parent.up and excluded(kid.up, cons) is not None:
        return False
    if any(normal_excluded(n, G, kid.up) for n, G in zip(kid.normals, model.free)):
        return False
    return not any(fr is not None and p is not None and len(fr.clip(p)) < 3
                   for fr, p in zip(frames, kid.points))


def root_cells(roots: list, model: OuterModel, robots: list[RobotSlot],
               frames: list[FaceFrame | None], counting: bool = True
               ) -> list[tuple[int, int, Cell | None]]:
    """The roots of a mode class's cover, as (up root index, normal combination index,
    cell): per up root (in the order of :func:`up_roots`) ``(r, -1, None)`` when the
    counting certificate (:meth:`OuterModel.quotient_rays` ≤ 3) decides it, else one cell
    per combination of the normal cells' roots (``itertools.product`` order) that is not
    excluded, with the robots' whole point boxes and axis boxes.  Weights sum to 1."""
    import itertools

    total = sum(r.weight for r in roots) or 1.0
    out: list[tuple[int, int, Cell | None]] = []
    for i, r in enumerate(roots):
        q = model.quotient_rays(r, robots) if counting else None
        if q is not None and q <= 3:
            out.append((i, -1, None))
            continue
        pts = tuple(fr.root() if fr is not None else None for fr in frames)
        axs = tuple(AxisBox() if (rs.model == "actuator-line" and fr is not None) else None
                    for rs, fr in zip(robots, frames))
        got = model.normal_combos.get(r)
        if got is None:  # the same for every class of the ECF: computed once per up root
            combos = list(itertools.product(*(normal_roots(G) for G in model.free)))
            kept = [k for k, cmb in enumerate(combos)
                    if not any(normal_excluded(n, G, r) for n, G in zip(cmb, model.free))]
            got = model.normal_combos[r] = (combos, kept)
        combos, kept = got
        for k in kept:
            out.append((i, k, Cell(r, pts, axs, r.weight / total / len(kept),
                                   tuple(combos[k]))))
    return out


def _cone_planes(C: FloatArray, inside: FloatArray) -> list[FloatArray]:
    """Planes h (h·x >= 0 inside) of the cone over the spherical polygon with corners C (in
    order), oriented by a direction ``inside`` it."""
    H = []
    for i in range(len(C)):
        h = cross(C[i], C[(i + 1) % len(C)])
        if np.linalg.norm(h) < 1e-15:
            continue
        H.append(h if h @ inside >= 0 else -h)
    return H


def _generator_planes(G: FloatArray) -> list[FloatArray]:
    """Planes of the cone generated by the rows of G (pairs whose plane has every generator on
    one side); for two generators also the plane they span (both signs) and their bounds."""
    Gn = G / np.linalg.norm(G, axis=1, keepdims=True)
    H: list[FloatArray] = []
    if len(Gn) == 1:
        t1, t2 = tangents(Gn[0])
        return [t1, -t1, t2, -t2]
    if len(Gn) == 2:
        d = cross(Gn[0], Gn[1])
        d /= np.linalg.norm(d)
        a = cross(d, Gn[0])
        b = cross(d, Gn[1])
        return [d, -d, a * np.sign(a @ Gn[1]), b * np.sign(b @ Gn[0])]
    for i in range(len(Gn)):
        for j in range(i + 1, len(Gn)):
            h = cross(Gn[i], Gn[j])
            sgn = Gn @ h
            if (sgn >= -1e-12).all():
                H.append(h)
            elif (sgn <= 1e-12).all():
                H.append(-h)
    return H


def normal_roots(G: FloatArray) -> list[UpCell]:
    """Cube-face cells of the sphere that meet the cone of G's rows (the normals a contact can
    have); the cone's directions all lie in them."""
    out = []
    for c in root_up_cells(1):
        if _angle_to_cone(c.centre(), G) <= c.radius() + 1e-12:
            out.append(c)
    return out


def normal_excluded(nc: UpCell, G: FloatArray, up) -> bool:
    """No normal of the cell lies in the cone of G perpendicular to an up vector of ``up``."""
    c, r = nc.centre(), nc.radius()
    if _angle_to_cone(c, G) > r + 1e-12:
        return True
    a = float(np.arccos(np.clip(c @ up.centre(), -1, 1)))
    return abs(a - math.pi / 2) > r + up.radius() + 1e-12


class OuterModel:
    """The outer generators of every cell of one ECF (its contacts, gravity) with a list of robots.

    ``outer_generators(cell)`` returns Generators containing the generators of every
    configuration of the cell, and the index ranges of each part (for reading multipliers)."""

    def __init__(self, obj, env, ecf: CF, L: float, roots: list | None = None) -> None:
        self.obj, self.env, self.L = obj, env, L
        self.com = obj.center_of_mass
        self.pcs = []
        for pc in ecf.sorted():
            a = obj.primitive(pc.obj)
            b = env.feature(pc.other)
            S = env.solids[b.solid]
            if a.kind == "face":
                f = next(iter(a.faces))
                pts = obj.vertices[list(obj.face_vertices[f])] - self.com
            else:
                pts = obj.vertices[sorted(a.vertices)] - self.com
            nb = S.A[next(iter(b.planes))] if b.kind == "face" else None
            K = obj.face_normals[sorted(a.faces)]
            d = None
            if a.kind == "edge":
                V = obj.vertices[sorted(a.vertices)]
                d = (V[1] - V[0]) / np.linalg.norm(V[1] - V[0])
            wall = b.kind == "face" and nb is not None and abs(nb[2]) < 1e-12
            self.pcs.append((a.kind, b.kind, pts, nb, K, d, float(b.mu), pc.state == "st", wall))
        if roots is None:
            cons = up_constraints(obj, env, ecf.primitive())
            roots = up_roots(cons, obj, env, ecf.primitive())
        # The yaw reference: one wall contact whose normal seen from the object, w = Rᵀh (h its
        # world normal), every other wall normal is a turn of: Rᵀn = cos α w + sin α (u × w).
        walls = [i for i, p in enumerate(self.pcs) if p[8]]
        faces = [i for i in walls if self.pcs[i][0] == "face"]
        edges = []
        for i in walls:
            d = self.pcs[i][5]  # set exactly for the edge contacts
            if self.pcs[i][0] == "edge" and d is not None and not _may_be_up(d, roots):
                edges.append(i)
        #: how w is known: "face" (body-fixed), "edge" (±d × u), "cell" (a normal cell), or None
        self.yaw: str | None = None
        self.ref = -1
        if faces:
            self.yaw, self.ref = "face", faces[0]
        elif edges:
            self.yaw, self.ref = "edge", edges[0]
        elif walls:
            self.yaw, self.ref = "cell", walls[0]
        #: the cones (rows: inward normals) of the contacts that get a normal cell (at most one)
        self.free = [-self.pcs[self.ref][4]] if self.yaw == "cell" else []
        #: per up root: the combinations of normal cells and those its up vectors allow
        self.normal_combos: dict = {}

    def env_normals(self, kind_a: str, kind_b: str, nb, K, d, up: UpCell | FixedUp | ArcUp
                    ) -> FloatArray:
        """Unit normals (into the object, object frame) whose cone contains the contact normal at
        every orientation of the cell."""
        if kind_a == "face":
            return -K[:1]
        if kind_b == "face":
            U = up.corners()
            if abs(nb[2]) > 1 - 1e-12:  # a floor (or ceiling): the normal is ±u
                return U * np.sign(nb[2])
            if kind_a == "edge" and abs(nb[2]) < 1e-12:  # a wall: ±(d × u)/|d × u|
                C = cross(d, U)
                n = np.linalg.norm(C, axis=1)
                if (n > 1e-6).all():
                    C = C / n[:, None]
                    s = np.sign(C @ (-K.sum(axis=0)))
                    if (s == s[0]).all() and s[0] != 0:
                        return C * s[0]
            if abs(nb[2]) < 1e-12:  # a wall: the normal is perpendicular to u
                band = wall_band(-K, up.centre(), up.radius())
                if band is not None:
                    return band
        return -K  # the normal cone of the object feature: holds at every orientation

    def quotient_rays(self, up, robots: list[RobotSlot]) -> int | None:
        """An upper bound on the rays that generate, at every configuration with its up vector
        u in the cell ``up``, the generators' projection onto S = {(f, m): f ⊥ u, m ∥ u},
        the complement of the subspace V = {(λu, m): m ⊥ u} that holds gravity and every
        frictionless or sliding floor contact; None when some source spans a cone there (a
        sticking contact with friction, a robot with a friction cone, an inclined face, a
        contact with an environment edge or vertex).

        Positive spanning of R⁶ needs positive spanning of S (dimension 3), hence at least four
        rays: a bound of 3 or less proves that no configuration with this up vector is closed
        (docs/tier2.md, "Counting in a quotient").  Per source: a frictionless or sliding
        contact on a wall gives rays (n, p × n) with n ⊥ u, whose projections differ only in
        (p × n)·u — one ray for a vertex or for an edge along u (its ends differ by a multiple
        of u, known only when ``up`` is a :class:`FixedUp`), two for any other edge or a face;
        an actuator-line robot is one ray."""
        u = up.corners()[0] if isinstance(up, FixedUp) else None
        count = 0
        for ka, kb, _pts, nb, _K, d, mu, static, wall in self.pcs:
            if kb != "face" or nb is None:
                return None
            if static and mu > 0:
                return None
            if abs(nb[2]) > 1 - 1e-12:
                continue
            if not wall:
                return None
            if ka == "vertex" or (ka == "edge" and u is not None and abs(float(d @ u)) > 1 - 1e-9):
                count += 1
            else:
                count += 2
        for rs in robots:
            if rs.model != "actuator-line":
                return None
            count += 1
        return count

    @staticmethod
    def edge_normals(d: FloatArray, K: FloatArray, U: FloatArray) -> FloatArray | None:
        """Rays of the cone holding the normal ±(d × u)/|d × u| of an edge (direction d) on a
        wall for every u in the cone of the rows of U, when the sign is the same at every
        corner (then it is the same at every u: d × u is linear in u); else None."""
        C = cross(d, U)
        n = np.linalg.norm(C, axis=1)
        if not (n > 1e-6).all():
            return None
        C = C / n[:, None]
        s = np.sign(C @ (-K.sum(axis=0)))
        if (s == s[0]).all() and s[0] != 0:
            return C * s[0]
        return None

    def wall_normals(self, cell: Cell) -> dict[int, FloatArray]:
        """Per wall contact (index into the contacts), rays of a cone that holds its normal
        (into the object, object frame) at every orientation of ``cell``: the reference's from
        its face, its edge or the cell's normal cell; every other wall's turned from it about u
        (module docstring, "The yaw")."""
        out: dict[int, FloatArray] = {}
        if self.yaw is None:
            return out
        up = cell.up
        U = up.corners()
        ka, kb, pts, h, K0, d0, mu, st, _ = self.pcs[self.ref]
        W: FloatArray | None
        if self.yaw == "face":
            W = -K0[:1]
        else:
            W = self.edge_normals(d0, K0, U) if ka == "edge" and d0 is not None else None
            if W is None and self.yaw == "cell" and cell.normals:
                W = self.free_normals(-K0, up, cell.normals[0])
            if W is None:
                W = wall_band(-K0, up.centre(), up.radius())
        out[self.ref] = W if W is not None else -K0
        rad = up.radius()
        for i, (ka, kb, _pts, nb, K, d, _mu, _st, wall) in enumerate(self.pcs):
            if not wall or i == self.ref:
                continue
            if ka == "face":
                out[i] = -K[:1]
                continue
            if ka == "edge":
                assert d is not None  # every edge contact has its direction
                C = self.edge_normals(d, K, U)
                if C is not None:
                    out[i] = C
                    continue
            if W is None:
                out[i] = self.env_normals(ka, kb, nb, K, d, up)
                continue
            assert h is not None and nb is not None  # both are walls: face contacts
            ca, sa = float(h @ nb), float(cross(h, nb)[2])
            rows = [ca * W]
            if abs(sa) > 1e-12:
                X = cross(U[None, :, :], W[:, None, :]).reshape(-1, 3)
                Wr = np.repeat(W, len(U), axis=0)
                ts = (1.0, 1.0 / math.cos(rad)) if rad > 0 else (1.0,)
                rows = [ca * Wr + t * sa * X for t in ts]
            G = np.concatenate(rows)
            n = np.linalg.norm(G, axis=1)
            out[i] = G[n > 1e-12] / n[n > 1e-12, None]
        return out

    @staticmethod
    def free_normals(G: FloatArray, up, nc: UpCell) -> FloatArray:
        """Rays of the cone that holds the normal of a vertex on a wall over the cell: the
        vertex's cone ∩ the band perpendicular to the up cell ∩ the cone over the normal cell."""
        Gn = G / np.linalg.norm(G, axis=1, keepdims=True)
        m = Gn.sum(axis=0)
        m /= np.linalg.norm(m)
        cb = float((Gn @ m).min())
        H = _generator_planes(G) + _cone_planes(nc.corners(), nc.centre())
        if cb > 0.2 and up.radius() < math.pi / 2:
            k = math.sin(up.radius()) / cb
            uc = up.centre()
            H += [k * m - uc, k * m + uc]
        R = cone_rays(np.array(H))
        return R if len(R) else nc.corners()

    def outer_generators(self, cell: Cell, robots: list[RobotSlot],
                         frames: list[FaceFrame | None]) -> tuple[Generators, dict]:
        g = Generators()
        parts: dict = {}
        walls = self.wall_normals(cell)
        for i, (ka, kb, pts, nb, K, d, mu, static, _) in enumerate(self.pcs):
            N = walls.get(i)
            if N is None:
                N = self.env_normals(ka, kb, nb, K, d, cell.up)
            if static:
                g.add_cones(pts, N, mu, self.L)
            else:
                g.add_rays(pts, N, self.L)
        # gravity: rays −u_k at the centre of mass
        r0 = len(g.rays)
        g.add_rays(np.zeros(3), -cell.up.corners(), self.L)
        parts["gravity"] = (r0, len(g.rays))
        for j, rs in enumerate(robots):
            c0, q0 = len(g.cone_w), len(g.rays)
            pts, N, fr = self.robot_points(rs, cell.points[j], frames[j])
            ax = cell.axes[j]
            if rs.model == "actuator-line" and ax is not None and fr is not None:
                AB = ax.corners()
                dirs = fr.n + rs.mu * (AB[:, :1] * fr.t1 + AB[:, 1:] * fr.t2)
                g.add_rays(pts, dirs, self.L)
            else:
                if rs.model == "six-axis":
                    pts = self.pad_region(pts, rs, fr)
                g.add_cones(pts, N, rs.mu, self.L)
            parts[j] = ((c0, len(g.cone_w)), (q0, len(g.rays)))
        return g, parts

    def robot_points(self, rs: RobotSlot, box: PointBox | None, fr: FaceFrame | None
                     ) -> tuple[FloatArray, FloatArray, FaceFrame | None]:
        p = self.obj.primitive(rs.prim)
        if p.kind == "face" and fr is not None and box is not None:
            return fr.to3(fr.clip(box)), fr.n[None], fr
        V = self.obj.vertices[sorted(p.vertices)] - self.com
        return V, -self.obj.face_normals[sorted(p.faces)], None

    @staticmethod
    def pad_region(pts: FloatArray, rs: RobotSlot, fr: FaceFrame | None) -> FloatArray:
        """Points whose hull contains every pad corner of a pad centred in the hull of ``pts``:
        the hull grown by the pad's half-diagonal (a box of that half-size around each point,
        in the face plane for a face, in space otherwise)."""
        r = 0.5 * math.hypot(*rs.pad)
        if fr is not None:
            offs = [s1 * r * fr.t1 + s2 * r * fr.t2 for s1 in (-1, 1) for s2 in (-1, 1)]
        else:
            offs = [r * np.array([a, b, c]) for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]
        return np.array([p + o for p in pts for o in offs])


def _may_be_up(d: FloatArray, roots: list) -> bool:
    """Whether ±d (a body-fixed direction) may be the up vector in one of the root cells."""
    for r in roots:
        c, rad = r.centre(), r.radius()
        if float(np.arccos(np.clip(abs(c @ d), -1, 1))) <= rad + 1e-9:
            return True
    return False


def cone_rays(H: FloatArray) -> FloatArray:
    """The extreme rays (unit rows) of the cone {ν : h·ν >= 0 for every row h of H} in R³,
    assumed pointed: the cross products of pairs of bounding planes that satisfy every
    constraint (in the order of the pairs (i, j), i < j, + before −; duplicates dropped)."""
    H = np.asarray(H, float).reshape(-1, 3)
    ii, jj = np.triu_indices(len(H), 1)
    C = cross(H[ii], H[jj])
    n = np.linalg.norm(C, axis=1)
    C = C[n >= 1e-12] / n[n >= 1e-12, None]
    V = np.stack([C, -C], axis=1).reshape(-1, 3)
    V = V[(V @ H.T >= -1e-12).all(axis=1)]
    out: list[FloatArray] = []
    for v in V:
        if not any(float(v @ w) > 1 - 1e-12 for w in out):
            out.append(v)
    return np.array(out).reshape(-1, 3)


def wall_band(G: FloatArray, uc: FloatArray, rho: float) -> FloatArray | None:
    """Rays generating a cone that contains every unit ν of cone(G) perpendicular to some u
    within angle ``rho`` of ``uc`` (the normal of a contact with a wall, seen from the object):
    |ν·uc| <= sin ρ |ν| <= (sin ρ / cos β) ν·m, with m the cone's axis and β its half-angle.
    None when the cone is too wide (β >= 80°) or the band misses it."""
    if rho >= math.pi / 2:
        return None
    Gn = G / np.linalg.norm(G, axis=1, keepdims=True)
    m = Gn.sum(axis=0)
    m /= np.linalg.norm(m)
    cb = float((Gn @ m).min())
    if cb < math.cos(math.radians(80)):
        return None
    k = math.sin(rho) / cb
    H = [k * m - uc, k * m + uc] + _generator_planes(Gn)
    R = cone_rays(np.array(H))
    return R if len(R) else None


def outer_generators(model: OuterModel, cell: Cell, robots: list[RobotSlot],
                     frames: list[FaceFrame | None]) -> Generators:
    """Generators that contain those of every configuration of ``cell`` (module docstring)."""
    return model.outer_generators(cell, robots, frames)[0]
