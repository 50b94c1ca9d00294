"""Numerical tolerances, in one place, each with the reason for its value.

Lengths are *relative*: they are multiplied by the scene scale (the largest extent of the object
and of the finite environment features), so a refrigerator in metres and a part in millimetres
behave alike.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["TOL", "Tolerances"]


@dataclass(frozen=True)
class Tolerances:
    # Two unit normals are "the same direction" when they differ by less than this.  Mesh files
    # written with single-precision floats carry ~1e-7 noise in their normals; 1e-6 merges such
    # coplanar triangles while keeping genuinely distinct faces (angles above ~0.06 degrees) apart.
    normal_merge: float = 1e-6
    # A point lies on a plane when its distance is below this times the scene scale.  Poses built
    # by the enumerator are exact to ~1e-15; 1e-9 leaves six orders of magnitude of margin while
    # being far below any gap a real contact analysis would care about.
    contact: float = 1e-9
    # Gauss-Newton projection onto orientation constraints stops below this residual (unitless,
    # a cosine).  It must be well below `contact` so that aligned primitives register as aligned.
    align: float = 1e-13
    # An orientation counts as lying on an alignment surface when its residual is below
    # `align_accept`, and as clearly off it above `align_off`; orientations in between are
    # dropped.  The gap must exceed the product rule: near a point where two branches of
    # alignment curves cross, two "off" quantities b, c multiply into a residual b·c, so
    # align_off**2 >= align_accept keeps hybrid, inconsistent orientations out.
    align_accept: float = 1e-12
    align_off: float = 1e-6
    # A unit direction lies in a normal cone of an environment feature (scene.py): within `cone`
    # of a facet normal (an angle), perpendicular to an edge within `cone` with both cone
    # coefficients above it, and reproduced by those coefficients within `cone_residual`.
    cone: float = 1e-9
    cone_residual: float = 1e-7
    # Tier 2 (closure.py).  A configuration is closed when its normalised margin N·t* exceeds
    # `closure_margin` and the re-checked balance residual is below `closure_residual` per unit of
    # normal force.  Interior-point solvers return ~1e-9 accurate multipliers, so 1e-6 keeps every
    # accepted "closed" well clear of solver noise.
    closure_margin: float = 1e-6
    closure_residual: float = 1e-7
    # ... and when its generators span R⁶ robustly: the smallest singular value of the unit
    # generator matrix exceeds `closure_rank`.  Poses settled onto their contacts carry ~1e-8
    # noise in their normals, which lifts an exactly rank-5 set (every force perpendicular to a
    # horizontal edge, say) just above RANK_TOL; such a set is undetermined, never closed.
    closure_rank: float = 1e-6
    # A unit wrench y separates a set of generators when y·w <= `separation` for each of them
    # (forces normalised to unit normal component, torques divided by the object size).  Dual
    # vectors are accurate to ~1e-9; a configuration whose every balance has a slack below this is
    # treated as not closed, consistently with `closure_margin`.
    separation: float = 1e-7


TOL = Tolerances()
