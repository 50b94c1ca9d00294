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

    # ---------------------------------------------------------------- directions (unitless)
    # Two unit directions are parallel when the norm of their cross product (|sin θ|), or of
    # their difference, is below `parallel`; the snapped geometry (snap.py) makes true parallels
    # exact to round-off, ~1e-15, so 1e-9 keeps every distinct direction of a real object apart.
    parallel: float = 1e-9
    # ... and lie on one axis when 1 − |cos θ| is below `same_axis` (θ below ~4.5e-5 rad): used
    # to group an object's edges and an environment's faces into alignment families.
    same_axis: float = 1e-9
    # A determinant, or a component of a unit direction along another, below `degenerate` is
    # treated as zero: a line parallel to a plane, a sphere tangent to a line, a zero plane normal.
    degenerate: float = 1e-12
    # Components of unit face normals below `round_off` are written as exact zeros (a box's
    # normals are then exactly ±e_i, and −0.0 never reaches a report).
    round_off: float = 1e-15
    # Two direction names (f-z, e+x-z) are a tie when their cosines to the target differ by less
    # than `label_tie`.
    label_tie: float = 1e-9

    # ---------------------------------------------------------------- the orientation search
    # A third alignment constraint that holds along a whole curve of two others (its residual at
    # every grid point below `curve_identity`) adds no point on that curve.
    curve_identity: float = 1e-9
    # Grid values below `grid_zero` count as a sign change once, not twice.
    grid_zero: float = 1e-14
    # Two alignment curves cross transversally when the cross product of their tangents exceeds
    # `transversal`; tangential crossings are reached by the projection of point triples.
    transversal: float = 1e-6
    # Constructed rotations are one when their matrices agree entrywise within
    # `rotation_same`; candidate start rotations are grouped with the coarser `rotation_group`.
    rotation_same: float = 1e-10
    rotation_group: float = 1e-7
    # A CF keeps a further witness only at an orientation whose matrix differs from each earlier
    # witness's by more than `witness_atol` + `witness_rtol`·|entry| somewhere (np.allclose's rule).
    witness_atol: float = 1e-8
    witness_rtol: float = 1e-5
    # An alignment (an object edge parallel to an environment face, an object face parallel to
    # an environment edge) is realised at an orientation when the contact it makes degenerate can
    # happen there: the edge among the object's nearest points to the face within
    # `realised_length` times the scene scale, the face's outward normal inside the edge's
    # (negated) normal cone within `realised_angle`.  Both are loose on purpose (the enumerator
    # steps 1e-3 rad off its constructed orientations): a near miss counts as realised.
    realised_length: float = 1e-3
    realised_angle: float = 1e-3
    # An enumerated witness must give its CF with the contact tolerance multiplied by
    # `witness_tighter` as well.  Constructed poses are exact to round-off (~1e-15), so a real
    # contact is unaffected; a pose whose contact needs the tolerance's slack (a face passing
    # within a tolerance of a solid's corner beside a vertex on the floor, tests/test_obstacles.py)
    # is an artefact of it.  (Loosening it instead is not a test: the pose check's tight-axis rule
    # then also sees axes that are clear by just over one tolerance, on the step for instance.)
    witness_tighter: float = 0.5
    # A walk step along an orientation curve that changes the sign of two or more event functions
    # (alignments, metric levels) is split until each piece holds at most one sign change or is
    # shorter than `event_resolution` radians (an arc that short is within `align_off` of its
    # ends' alignments, where orientations are dropped as ambiguous anyway).
    event_resolution: float = 1e-6
    # Singular values below `pinv_rcond` times the largest are dropped in Gauss–Newton steps.
    pinv_rcond: float = 1e-10
    # Rodrigues' formula switches to its series below this angle (radians).
    small_angle: float = 1e-6

    # ---------------------------------------------------------------- lengths (× scene scale)
    # A computed contact set must lie on both primitives within `contact_set`: steep clipping
    # moves its centroid by ~contact/slope, so this is a sanity bound, not a contact test.
    contact_set: float = 1e-6
    # The contact set is first clipped by the solid's planes with the slack `clip_first` (above
    # round-off, far below `contact`), and with the contact tolerance only when that leaves
    # nothing: an edge crossing a solid's edge at a small angle to a facet's plane is then read
    # as the crossing point, not as the stretch of ~contact/angle along which it is within the
    # tolerance band (which looked like a collinear overlap below angles of ~1e-3).
    clip_first: float = 1e-12
    # A solid is flat when its volume is below `flat_volume` times its size cubed.
    flat_volume: float = 1e-12
    # Faces merge and vertices lie on their planes within `merge_window` contact tolerances when
    # a polyhedron is read (and snapped, snap.py): single-precision files carry up to half an ulp
    # of noise per coordinate, far more than `contact` for an object away from the origin.
    merge_window: float = 1e3
    # Points of a half-space intersection are incident to a plane within `lattice`.
    lattice: float = 1e-7

    # ---------------------------------------------------------------- GCR refutations (gcr.py)
    # A refutation of a GCR candidate pair must hold with a margin: the touching LP refutes only
    # when its least violation exceeds `refute_gap` times the scene scale (the LP's constraints
    # are exact planes, solved to ~1e-9; the witness walk's smallest step is 1e-4), and the
    # normal-cone arguments treat a cosine as zero below `refute_cosine` (snapped geometry makes
    # true right angles exact to ~1e-15) and need a separating margin above it.
    refute_gap: float = 1e-6
    refute_cosine: float = 1e-9


TOL = Tolerances()
