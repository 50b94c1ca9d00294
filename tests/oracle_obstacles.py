"""Scenes with closed obstacles (crates, a niche, a ramp) and analytic single-contact counts.

Pure numpy: every environment solid is a list of (unit normal, offset) pairs meaning
{x : n . x <= offset}, the format of ``oracle_sampler``.  Objects are vertex arrays.  Nothing
here imports the package under test.

The analytic second oracle (``single_pc_count``) counts the CFs with exactly one PC:

* a PC (a, b) with env primitive b alone is possible for every object primitive a of a type that
  is allowed against b (facet: faces + edges + vertices; edge: faces + edges (crossing);
  vertex: faces) -- provided the feature b can be touched at all without touching any other
  solid.  Whether it can is decided here by hand for the scenes below and passed in as the list
  of "accessible" env primitives (by dimension): a crate or ramp standing on the floor cannot be
  touched on its bottom face, bottom edges or bottom vertices without touching the floor at the
  same point, and the toe edge of a ramp likewise.
* So #single-PC CFs = sum over accessible env primitives of (F+E+V | F+E | F).
"""

from __future__ import annotations

import itertools

import numpy as np

__all__ = [
    "box_points", "box_solid", "wedge_points", "ramp_solid", "floor", "wall_x",
    "icosphere_points", "single_pc_count", "SCENES",
]


def floor():
    return [((0.0, 0.0, 1.0), 0.0)]


def wall_x(x0=0.0):
    """The half-space solid {x <= x0}; free space is x > x0."""
    return [((1.0, 0.0, 0.0), float(x0))]


def box_points(size):
    a, b, c = (0.5 * float(s) for s in size)
    return np.array(list(itertools.product([-a, a], [-b, b], [-c, c])))


def box_solid(lo, hi):
    """The closed axis-aligned box {lo <= x <= hi} as 6 planes (+x, -x, +y, -y, +z, -z)."""
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    planes = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        planes.append((tuple(e), float(hi[k])))
        planes.append((tuple(-e), float(-lo[k])))
    return planes


def ramp_solid(x0=0.0, x1=1.0, y=0.5, h=0.4):
    """A closed wedge solid standing on the floor: toe edge at x = x0, z = 0, rising to height h
    at the back face x = x1; |y| <= y.  Planes: incline, back, +y side, -y side, bottom."""
    s = h / (x1 - x0)
    n = np.array([-s, 0.0, 1.0])
    nn = np.linalg.norm(n)
    return [
        (tuple(n / nn), float(-s * x0 / nn)),  # z <= s (x - x0)
        ((1.0, 0.0, 0.0), float(x1)),
        ((0.0, 1.0, 0.0), float(y)),
        ((0.0, -1.0, 0.0), float(y)),
        ((0.0, 0.0, -1.0), 0.0),
    ]


def wedge_points(a=0.4, c=0.2, length=0.3):
    """A right-angled triangular prism: cross-section triangle (0,0), (a,0), (0,c) in (x, z),
    extruded along y over [-length/2, length/2]; centred at its vertex centroid."""
    tri = np.array([[0.0, 0.0], [a, 0.0], [0.0, c]])
    V = np.array([[p[0], y, p[1]] for y in (-length / 2, length / 2) for p in tri])
    return V - V.mean(axis=0)


def icosphere_points(subdivisions=1):
    import trimesh

    return np.asarray(trimesh.creation.icosphere(subdivisions=subdivisions).vertices, float)


def object_counts(V):
    """(faces, edges, vertices) of the convex hull of V with coplanar facets merged."""
    from scipy.spatial import ConvexHull

    hull = ConvexHull(V)
    normals = []
    for eq in hull.equations:
        n = eq[:3] / np.linalg.norm(eq[:3])
        if not any(np.linalg.norm(n - m) < 1e-7 for m in normals):
            normals.append(n)
    nf = len(normals)
    nv = len(V)
    return nf, nv + nf - 2, nv  # Euler


def single_pc_count(V, accessible):
    """accessible: dict {'facets': k2, 'edges': k1, 'vertices': k0} of env primitives that can be
    touched alone (by a pose touching nothing else)."""
    nf, ne, nv = object_counts(V)
    return (accessible.get("facets", 0) * (nf + ne + nv)
            + accessible.get("edges", 0) * (nf + ne)
            + accessible.get("vertices", 0) * nf)


# ----------------------------------------------------------------------------------------------
# the scenes (object vertices, solids, accessible env primitives for the single-PC count)
# ----------------------------------------------------------------------------------------------
BOX_SIZE = (0.4, 0.3, 0.2)

# 1. a box next to a crate 0.5 x 0.5 x 0.5 standing on the floor
CRATE = box_solid((0.5, -0.25, 0.0), (1.0, 0.25, 0.5))
# crate: top + 4 sides, 4 top edges + 4 vertical edges, 4 top vertices (bottom ones lie on the
# floor plane); floor: 1 facet
CRATE_ACCESS = {"facets": 1 + 5, "edges": 8, "vertices": 4}

# 2. a niche 0.25 wide (> 0.2, the box's narrowest side) between two crates
NICHE_L = box_solid((-0.625, -0.25, 0.0), (-0.125, 0.25, 0.5))
NICHE_R = box_solid((0.125, -0.25, 0.0), (0.625, 0.25, 0.5))

# 3. a ramp: toe at x = 0, back face x = 1 of height 0.4, |y| <= 0.5
RAMP = ramp_solid()
# ramp: incline, back, 2 sides (bottom on the floor); edges: top (incline/back), 2 incline/side,
# 2 back/side (the toe and the 3 bottom edges lie on the floor plane); 2 top vertices
RAMP_ACCESS = {"facets": 1 + 4, "edges": 5, "vertices": 2}


def irregular(n=10, seed=7):
    """The irregular 10-vertex polyhedron of tests/test_oracle_sampler.py."""
    rng = np.random.default_rng(seed)
    p = rng.normal(size=(n, 3))
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    return p * np.array([0.4, 0.3, 0.25])


STEP = [((-1.0, 0.0, 0.0), 0.0), ((0.0, 0.0, 1.0), 0.15)]  # {x >= 0, z <= 0.15}

# 5. the shipped scenario `crate`: a tall box 0.3 x 0.2 x 0.6 beside the crate 0.5 x 0.5 x 0.5
SHIPPED_BOX = (0.3, 0.2, 0.6)

SCENES = {
    "crate": (lambda: box_points(BOX_SIZE), lambda: [floor(), CRATE], CRATE_ACCESS),
    "crate_shipped": (lambda: box_points(SHIPPED_BOX), lambda: [floor(), CRATE], CRATE_ACCESS),
    "niche": (lambda: box_points(BOX_SIZE), lambda: [floor(), NICHE_L, NICHE_R], None),
    "ramp_wedge": (wedge_points, lambda: [floor(), RAMP], RAMP_ACCESS),
    "ramp_box": (lambda: box_points(BOX_SIZE), lambda: [floor(), RAMP], RAMP_ACCESS),
    # no single-PC count: whether a vertex can touch the 0.15 high step side without the object
    # dipping below the floor depends on the vertex's normal cone (metric)
    "irregular_step": (irregular, lambda: [floor(), STEP], None),
    "icosphere_floor_wall": (icosphere_points,
                             lambda: [floor(), wall_x()],
                             {"facets": 2}),
}
