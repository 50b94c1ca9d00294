"""Figures: one mode at a tier-2 configuration, a manipulation path as a strip of such frames
(the shape of the paper's Tables 2 and 4), a plan's steps as such a strip with its forces in
newtons, and the counts of a report (matplotlib, headless).  The animation of a plan is
:mod:`gclosure.animate`, drawn on an :class:`AnimationCanvas` by the same painter.

Every figure is a :class:`matplotlib.figure.Figure` drawn with the Agg canvas directly — never
``pyplot``, never a global backend change — so it works without a display and in threads.
matplotlib is the optional extra ``plot``; it is imported when a figure is made, so importing
this module does not need it.

Two sources of frames.  :func:`mode_figure` and :func:`path_figure` draw a mode at a tier-2
configuration with the forces of tier 2's certificate — the multipliers of the strictly
interior balance the closure solver returned, in units of the weight mg: one balancing
solution, the most interior one, not forces anyone would apply.  :func:`plan_figure` draws the
steps of a plan file (:mod:`gclosure.plans`) at the plan's configurations with the plan's
forces in newtons — what a robot team executes.  ``gclosure run --out`` draws
``path-K.png`` from the plan when there is one (the plan is what robots execute; its pose may be
another of the mode's configurations than tier 2's), and with :func:`path_figure` otherwise.

What a frame shows, in world coordinates (gravity along −z):

* the environment solids near the object, cut to a box around it (a lone half-space — a floor,
  a wall — as a plate; what another solid covers is left out), with their labels and μ;
* the object at the frame's pose — with :func:`mode_figure` / :func:`path_figure` the
  configuration :meth:`Tier2.decide <gclosure.tier2.Tier2.decide>` closed it at (certified
  filter: a structured sample or one its search found; sampled filter: the first sample that
  is gravity-closed, ``Tier2.check``; else sample 0, or the sample asked for), every generator
  read from that configuration's sources as tier 2 built them; with :func:`plan_figure` the
  plan step's position and quaternion and its contacts.  Faces are labelled (those turned away
  in brackets); primitives in contact are filled / thickened and labelled in bold, in the
  colour of what they touch;
* every environment contact point (all corners of a contact polygon): sticking (``st``) with
  its friction cone of half-angle atan μ, sliding (``dn``) with only its normal, in another
  colour;
* every robot as a rod along its actuator axis (pushers), a friction cone (transporters) or a
  pad (six-axis manipulators), ending at its contact point, labelled with its force when the
  frame has forces;
* the contact forces as arrows, **one scale per figure**: the weight mg is the gravity arrow
  (0.38 L, L the object's size) in every frame, so an arrow's length is its force in units of
  mg.  An arrow longer than 1.1 L (2.9 mg) is drawn capped at 1.1 L, crossed by a break mark
  (//), and labelled with its value; the legend says so (``capped: longer than drawn``) rather
  than "to scale";
* gravity at the centre of mass, a small world triad, and the mode in canonical strings with
  its verdict (tier 2) or its forces (a plan).

Labels (faces, contacts, robots, force values) never overlap: each frame places them after the
3-D scene is set, in projected 2-D, greedily in order of importance — robots, capped values and
the weight first, then contacts, then faces — each at the first of a fixed ring of positions
around its anchor whose box is free and inside the frame; a label moved off its anchor gets a
thin leader line.  Deterministic: the same frame places its labels the same way.

The camera: from the free side of the environment near the object (the mean outward normal of
the surfaces in view), turned a little so two vertical faces show.  A frame whose object tilts
on an edge — an environment contact whose points lie on one line: an object edge on a face, a
face on an environment edge — is seen along that edge (side-on, 10° above it), so the tilt is
seen as an angle; in a path strip each frame chooses its own camera.

Where the frame is.  The certified filter's witness poses sit wherever the enumerator found
them, sometimes metres apart along a wall.  Where the environment has a real centre — finite
vertices of its solids: the corner of walls, the foot of a step — a tier-2 frame is slid towards
it along the directions its contacts allow, only while its contact formation and contact points
stay the same (a translation that keeps every contact point leaves tier 2's object-frame
generators, the verdict and the forces exactly as they are), and the figure says so.  Where it
has none (a lone floor: its "centre" would be an arbitrary origin) nothing is slid: each frame
of a strip keeps its place and gets a view box of the strip's common size centred on its object.
Plan frames are never moved (the plan is where the object is); an object without environment
contact in a tier-2 frame is raised a little off the surface its pose came from.

Each frame's facts are kept on the figure as :class:`FrameInfo` records
(``fig.gclosure_frames``), e.g. for tests or captions.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .contacts import Mode, label_key
from .errors import GClosureError
from .configuration import Configuration, as_mode, configuration
from .scene import clip_halfspace  # the convex-polygon clip the pose check uses

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.artist import Artist
    from matplotlib.figure import Figure
    from matplotlib.path import Path as MPath
    from matplotlib.transforms import Bbox
    from mpl_toolkits.mplot3d.axes3d import Axes3D

    from .model import Scenario
    from .scene import Pose
    from .tier2 import Tier2

__all__ = ["AnimationCanvas", "FrameInfo", "counts_figure", "format_force", "mode_figure",
           "path_figure", "plan_figure", "plan_steps", "save"]

FloatArray = NDArray[np.float64]

# colours (colour-blind friendly Dark2 / tab10 picks)
_STICK = "#1b9e77"      # sticking environment contact: cone
_SLIDE = "#d95f02"      # sliding environment contact: normal only
_GRAVITY = "#111111"
_OBJECT = "#e8dcc0"
_OBJECT_EDGE = "#5a4a32"
_ROBOT_COLOURS = ["#1f5fbf", "#7b3fb5", "#d6277e", "#2a8c8c", "#8c6d1f", "#4d4d4d",
                  "#0f8f3f", "#b5451b"]
_SOLID_COLOURS = ["#8fa9c4", "#a8b89a", "#c4ab8f", "#b49ac4", "#9ac4c0", "#c49aa3"]
_WEIGHT_LEN = 0.38      # length of the weight arrow mg, in object sizes L: the force scale
_MAX_LEN = 1.1          # longest force arrow drawn, in L (longer ones are capped and marked)
_CONE_LEN = 0.17        # friction cone height, in L
_TILT_RISE = 10.0       # a tilt edge is seen from this many degrees above it
_DEFAULT_CAMERA = (26.0, -58.0)


@dataclass(frozen=True)
class FrameInfo:
    """What one drawn frame shows (kept in ``Figure.gclosure_frames``, one per frame).

    When the frame has forces, ``applied`` lists every force drawn as (contact — a PC string —
    or ``"gravity"``, world point, world force in units of the object's weight mg): they
    balance, in force and in torque; ``forces`` maps each contact to the magnitude of its
    resultant (mg) and, for a plan frame, ``newtons`` to the same in N.  All are empty otherwise.
    ``force_arrows`` counts the force arrows drawn and ``arrows`` describes each — (contact,
    force in mg, drawn length in L, capped) — so that length / force is the figure's one scale
    for every arrow that is not capped; ``axis_arrows`` counts the robot axes drawn instead when
    there are no forces.  ``lifted`` is how far (in L) an object without environment contact was
    raised for the picture, ``slid`` how far the frame was slid along its contacts (see the module
    docstring).  ``sample`` is the structured sample drawn, or None for a configuration the
    certified filter's search found (and for a plan frame).  ``camera`` is (elevation, azimuth)
    in degrees, ``tilt_edge`` the ends of the edge the object tilts on (world) when the camera
    looks along it, ``unit`` the unit the frame's forces are labelled in (``"mg"`` for tier 2's
    multipliers, ``"N"`` for a plan).
    """

    mode: Mode
    status: str
    margin: float
    sample: int | None
    samples: int
    env_points: int
    sticking_points: int
    sliding_points: int
    robots: tuple[str, ...]
    force_arrows: int
    axis_arrows: int
    cones: int
    forces: dict[str, float] = field(default_factory=dict)
    applied: tuple[tuple[str, FloatArray, FloatArray], ...] = ()
    lifted: float = 0.0
    slid: float = 0.0
    arrows: tuple[tuple[str, float, float, bool], ...] = ()
    newtons: dict[str, float] = field(default_factory=dict)
    camera: tuple[float, float] = _DEFAULT_CAMERA
    tilt_edge: tuple[FloatArray, FloatArray] | None = None
    unit: str = "mg"


# ============================================================================ geometry helpers


def _plane_axes(n: FloatArray) -> tuple[FloatArray, FloatArray]:
    a = np.array([1.0, 0, 0]) if abs(n[0]) < 0.9 else np.array([0, 1.0, 0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    return u, np.cross(n, u)


def _box_halfspaces(lo: FloatArray, hi: FloatArray) -> list[tuple[FloatArray, float]]:
    out = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        out.append((e, float(hi[k])))
        out.append((-e, float(-lo[k])))
    return out


def _solid_pieces(S, lo: FloatArray, hi: FloatArray, depth: float | None = None):
    """The faces of (solid ∩ box): its own surfaces (plane index, polygon) and the cut faces.
    A single half-space (a floor, a wall) is cut to a plate ``depth`` thick when given."""
    cutters = _box_halfspaces(lo, hi)
    if depth is not None and len(S.b) == 1:
        cutters.append((-S.A[0], float(-(S.b[0] - depth))))
    own = list(zip(S.A, S.b))

    def face(n: FloatArray, off: float, skip_cut: int, skip_own: int):
        centre = 0.5 * (lo + hi)
        big = 4.0 * float(np.linalg.norm(hi - lo))
        c0 = centre - (centre @ n - off) * n
        u, v = _plane_axes(n)
        P = np.array([c0 + big * (su * u + sv * v)
                      for su, sv in ((-1, -1), (1, -1), (1, 1), (-1, 1))])
        for j, (a2, b2) in enumerate(cutters):
            if j != skip_cut:
                P = clip_halfspace(P, a2, b2)
        for m, (a2, b2) in enumerate(own):
            if m != skip_own:
                P = clip_halfspace(P, a2, b2)
        return P if len(P) >= 3 and _area(P) > 1e-9 * big * big else None

    surfaces = []
    for k, (n, off) in enumerate(own):
        P = face(n, off, -1, k)
        if P is not None:
            surfaces.append((k, P))
    cuts = []
    for i, (n, off) in enumerate(cutters):
        P = face(n, off, i, -1)
        if P is not None:
            cuts.append(P)
    return surfaces, cuts


def _outside(P: FloatArray, solids) -> list[FloatArray]:
    """The convex polygon ``P`` minus the convex solids, as convex pieces."""
    pieces = [P]
    for S in solids:
        out = []
        for Q in pieces:
            rest = Q
            for a, b in zip(S.A, S.b):
                part = clip_halfspace(rest, -a, -b)
                if len(part) >= 3 and _area(part) > 1e-12:
                    out.append(part)
                rest = clip_halfspace(rest, a, b)
                if len(rest) < 3:
                    break
        pieces = out
    return pieces


def _area(P: FloatArray) -> float:
    s = np.zeros(3)
    for i in range(1, len(P) - 1):
        s += np.cross(P[i] - P[0], P[i + 1] - P[0])
    return 0.5 * float(np.linalg.norm(s))


def _segment(p: FloatArray, d: FloatArray, halfspaces) -> tuple[FloatArray, FloatArray] | None:
    """The part of the line p + s d inside the half-spaces, or None."""
    s0, s1 = -np.inf, np.inf
    for a, b in halfspaces:
        ad, r = float(a @ d), float(b - a @ p)
        if abs(ad) < 1e-12:
            if r < -1e-12:
                return None
            continue
        if ad > 0:
            s1 = min(s1, r / ad)
        else:
            s0 = max(s0, r / ad)
    if not (np.isfinite(s0) and np.isfinite(s1)) or s1 - s0 <= 1e-9:
        return None
    return p + s0 * d, p + s1 * d



# ============================================================================ what a frame draws


@dataclass
class _Touch:
    """One contact as a frame draws it, world frame: an environment principal contact with its
    contact points, or a robot with the points of its generators (one; a pad's four)."""

    kind: str                     # "environment" | "robot"
    key: str                      # the principal contact, e.g. "(f2,F1)st", "(f1,r1)ac"
    other: str                    # the environment feature or the robot label
    primitive: str                # the object primitive touched
    state: str
    mu: float
    points: FloatArray            # (k, 3)
    directions: FloatArray        # (k, 3) unit: a cone's axis or a ray's direction
    cones: tuple[bool, ...]       # per point: a friction cone (else a ray)
    forces: FloatArray | None = None    # (k, 3), in the shot's force unit
    model: str = ""               # a robot's model
    centre: FloatArray | None = None    # a robot's contact (pad) centre
    axis: FloatArray | None = None      # a robot's direction into the object (unit)


@dataclass
class _Shot:
    """What one frame draws: the object's pose (mesh point x drawn at ``R x + t``), its
    contacts, and their forces when known — in ``unit`` (``"mg"`` or ``"N"``), the object's
    weight being ``weight`` in it.  A ``moving`` shot (between two configurations of an
    animation) draws the object and its robots only: no contact marks, no forces."""

    R: FloatArray
    t: FloatArray
    com: FloatArray
    touches: list[_Touch]
    unit: str
    weight: float
    forces: bool
    gravity: FloatArray | None = None   # the weight as a force, in ``unit``
    moving: bool = False

    def vertices(self, obj: Any) -> FloatArray:
        return np.asarray(obj.vertices @ self.R.T + self.t, float)


def _shot_of_config(sc: Scenario, cfg: Configuration) -> _Shot:
    """A tier-2 configuration as a shot: its generators grouped by contact, world frame, with
    the certificate's multipliers (units of mg) when it is closed."""
    R, t = cfg.pose.rotation, cfg.pose.translation
    com = R @ sc.obj.center_of_mass + t
    groups: dict[tuple[str, str], list[Any]] = {}
    gravity = None
    for g in cfg.gens:
        if g.source == "gravity":
            gravity = None if g.force is None else R @ g.force
            continue
        assert g.pc is not None  # every environment and robot generator carries its contact
        groups.setdefault((g.source, str(g.pc)), []).append(g)
    closed = cfg.verdict.status == "closed" and gravity is not None
    touches = []
    for (source, key), gs in groups.items():
        pc = gs[0].pc
        P = np.array([com + R @ g.point for g in gs])
        D = np.array([R @ g.direction for g in gs])
        F = (np.array([R @ g.force for g in gs])
             if closed and all(g.force is not None for g in gs) else None)
        cones = tuple(g.kind == "cone" for g in gs)
        if source == "env":
            touches.append(_Touch("environment", key, pc.other, pc.obj, pc.state, gs[0].mu, P, D,
                                  cones, F))
        else:
            axis = D.mean(axis=0)
            touches.append(_Touch("robot", key, pc.other, pc.obj, pc.state, gs[0].mu, P, D,
                                  cones, F, cfg.robot_model[pc.other], P.mean(axis=0),
                                  axis / np.linalg.norm(axis)))
    return _Shot(R, t, com, touches, "mg", 1.0, closed, gravity)


def _rotation(q: Any) -> FloatArray:
    """The rotation matrix of a plan's quaternion (w, x, y, z)."""
    from scipy.spatial.transform import Rotation

    return np.asarray(Rotation.from_quat(np.asarray(q, float), scalar_first=True).as_matrix())


def _shot_of_plan(sc: Scenario, entry: Mapping[str, Any], weight: float) -> _Shot:
    """A plan's configuration (a step, or one side of a transition) as a shot: its pose and
    contacts, with its forces in N when they are balanced."""
    obj = entry["object"]
    com = np.asarray(obj["position"], float)
    R = _rotation(obj["quaternion"])
    t = com - R @ sc.obj.center_of_mass
    balanced = entry.get("forces", {}).get("status") == "balanced"
    touches = []
    for c in entry["contacts"]:
        P = np.array([p["point"] for p in c["points"]], float).reshape(-1, 3)
        known = balanced and all(p.get("force") is not None for p in c["points"])
        F = np.array([p["force"] for p in c["points"]], float).reshape(-1, 3) if known else None
        n = np.asarray(c["normal"], float)
        n = n / np.linalg.norm(n)
        mu = float(c.get("mu") or 0.0)
        key = f"({c['primitive']},{c['feature']}){c['state']}"
        if c["kind"] == "environment":
            cone = c["state"] == "st" and mu > 0
            touches.append(_Touch("environment", key, c["feature"], c["primitive"], c["state"],
                                  mu, P, np.tile(n, (len(P), 1)), (cone,) * len(P), F))
            continue
        model = str(c.get("model", ""))
        axis = np.asarray(c["axis"], float) if c.get("axis") is not None else n
        axis = axis / np.linalg.norm(axis)
        pusher = model == "actuator-line"
        touches.append(_Touch("robot", key, c["feature"], c["primitive"], c["state"], mu, P,
                              np.tile(axis if pusher else n, (len(P), 1)),
                              (not pusher,) * len(P), F, model,
                              np.asarray(c["point"], float), axis))
    return _Shot(R, t, com, touches, "N", weight, balanced, np.array([0.0, 0.0, -weight]))


def _tilt_edge(shot: _Shot, L: float) -> tuple[FloatArray, FloatArray] | None:
    """The edge the object tilts on: an environment contact whose points lie on one line (an
    object edge on a face, a face on an environment edge) — of several, the one carrying most
    of the weight; None when there is none."""
    best, load = None, -1.0
    for tc in shot.touches:
        if tc.kind != "environment" or len(tc.points) < 2:
            continue
        c = tc.points.mean(axis=0)
        _, sv, Vt = np.linalg.svd(tc.points - c)
        if sv[0] < 1e-6 * L or sv[1] > 1e-6 * L:
            continue
        s = (tc.points - c) @ Vt[0]
        w = float(np.sum(tc.forces @ tc.directions[0])) if tc.forces is not None else 0.0
        if w > load:
            best, load = (c + s.min() * Vt[0], c + s.max() * Vt[0]), w
    return best


def _has_centre(sc: Scenario) -> bool:
    """Whether the environment has a real centre: finite vertices of its solids (a corner of
    walls, the foot of a step), not a lone half-space's arbitrary origin."""
    return len(sc.env.finite_points) > 0


# ============================================================================ drawing


def _mpl():
    try:
        import matplotlib  # noqa: F401
        from matplotlib.figure import Figure
        from mpl_toolkits.mplot3d import Axes3D  # noqa: F401  (registers the 3-D projection)
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection
    except ImportError:  # pragma: no cover - depends on the installation
        raise GClosureError("figures need matplotlib: pip install 'gclosure[plot]'") from None
    return Figure, Poly3DCollection


def _object_world(obj, pose: Pose) -> FloatArray:
    return obj.vertices @ pose.rotation.T + pose.translation


def _view_box(sc: Scenario, shots: Sequence[_Shot]) -> tuple[FloatArray, FloatArray]:
    """The box around every shot's object, padded."""
    X = np.concatenate([s.vertices(sc.obj) for s in shots])
    pad = 0.42 * sc.obj.scale
    return X.min(axis=0) - pad, X.max(axis=0) + pad


def _frame_boxes(sc: Scenario, shots: Sequence[_Shot], shared: bool
                 ) -> list[tuple[FloatArray, FloatArray]]:
    """One view box per frame: the box around all of them (``shared``), or boxes of that
    common size, each centred on its own object."""
    if shared:
        box = _view_box(sc, shots)
        return [box] * len(shots)
    boxes = [_view_box(sc, [s]) for s in shots]
    half = 0.5 * np.max([hi - lo for lo, hi in boxes], axis=0)
    return [(0.5 * (lo + hi) - half, 0.5 * (lo + hi) + half) for lo, hi in boxes]


def _align(t2: Tier2, cfgs: Sequence[Configuration]) -> None:
    """Slide each frame towards the environment's centre (the mean of its finite vertices: the
    corner of the walls, the foot of the step), so the object is drawn near the features that
    matter and stays in view from frame to frame of a path — tier 2's witness poses sit
    wherever the enumerator found them, e.g. metres away along a wall.  An environment without
    finite vertices (a lone floor) has no centre: nothing is slid.

    A frame moves only along directions its contacts allow (orthogonal to every contact normal;
    horizontally for the empty ECF), and only while its contact formation and its contact points
    in the object frame stay exactly the same (stopping a little short of a new contact): the
    configuration, hence the verdict and the forces, is unchanged."""
    from .scene import Pose, pose_cf
    from .wrenches import env_contacts

    ms = t2.ms
    if not _has_centre(ms.sc):
        return
    ctx, obj = ms.ctx, ms.sc.obj
    L = t2.L
    anchor = np.asarray(ctx.center, float)
    for cfg in cfgs:
        if not cfg.posed:
            continue
        R, t = cfg.pose.rotation, cfg.pose.translation
        com = R @ obj.center_of_mass + t
        pcf = ms.pcf_list[int(ms.ecf_pcf[cfg.e])]
        cts = env_contacts(ctx, pcf, cfg.pose, all_points=True) if pcf else []
        normals = np.array([R @ ct.normal for ct in cts]) if cts else np.array([[0, 0, 1.0]])
        _, sv, Vt = np.linalg.svd(normals)
        N = Vt[int((sv > 1e-9).sum()):]
        if not len(N):
            continue
        d = N.T @ (N @ (anchor - com))
        dist = float(np.linalg.norm(d))
        if dist < 0.05 * L:
            continue

        def same(f: float) -> bool:
            cand = Pose.of(R, t + f * d)
            if pose_cf(ctx, cand) != pcf:
                return False
            if not cts:
                return True
            new = env_contacts(ctx, pcf, cand, all_points=True)
            return all(a.points.shape == b.points.shape
                       and np.allclose(a.points, b.points, atol=1e-7 * L)
                       for a, b in zip(cts, new))

        if same(1.0):
            f = 1.0
        else:
            lo_f, hi_f = 0.0, 1.0
            for _ in range(30):
                mid = 0.5 * (lo_f + hi_f)
                lo_f, hi_f = (mid, hi_f) if same(mid) else (lo_f, mid)
            f = max(0.0, lo_f - 0.12 * L / dist)  # a visible gap before the next contact
            if f > 0 and not same(f):
                f = 0.0
        if f > 0:
            cfg.pose = Pose.of(R, t + f * d)
            cfg.shift = f * d


def _free_side(sc: Scenario, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """The mean outward normal of the environment's surfaces in the view box."""
    acc = np.zeros(3)
    for S in sc.env.solids:
        surfaces, _ = _solid_pieces(S, lo, hi)
        for k, _P in surfaces:
            acc += S.A[k]
    return acc


def _camera(sc: Scenario, lo: FloatArray, hi: FloatArray,
            edge: tuple[FloatArray, FloatArray] | None = None) -> tuple[float, float]:
    """(elevation, azimuth) in degrees: from the free side of the environment near the object,
    turned a little so two vertical faces of the object show; with a tilt ``edge``, along it
    (of its two ends, the side that sees more of the free environment, then the one nearer the
    usual view), ``_TILT_RISE`` degrees above it."""
    h = _free_side(sc, lo, hi)[:2]
    free = float(np.linalg.norm(h)) >= 0.2
    if free:
        elev, azim = 28.0, math.degrees(math.atan2(h[1], h[0])) - 22.0
    else:
        elev, azim = _DEFAULT_CAMERA
    if edge is None:
        return elev, azim
    d = _unit(np.asarray(edge[1], float) - np.asarray(edge[0], float))
    best: tuple[float, float, float] | None = None
    for v in (d, -d):
        el = math.degrees(math.asin(float(np.clip(v[2], -1.0, 1.0))))
        az = math.degrees(math.atan2(v[1], v[0])) if math.hypot(v[0], v[1]) > 1e-9 else azim
        score = (2.0 * float(_view_dir(0.0, az)[:2] @ h) / max(float(np.linalg.norm(h)), 1e-12)
                 if free else 0.0) + float(v[2]) + 0.5 * math.cos(math.radians(az - azim))
        if best is None or score > best[0] + 1e-9:
            best = (score, el, az)
    assert best is not None
    return float(np.clip(best[1] + _TILT_RISE, -60.0, 80.0)), best[2]


def _view_dir(elev: float, azim: float) -> FloatArray:
    el, az = math.radians(elev), math.radians(azim)
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


@dataclass
class _Label:
    """A label waiting for its place: its 3-D anchor, text and style; ``rank`` orders the
    placing (lower first)."""

    at: FloatArray
    text: str
    colour: Any
    size: float
    bold: bool = False
    alpha: float = 1.0
    rank: int = 4


def _ring(w: float, h: float) -> Iterator[tuple[float, float]]:
    """Offsets (display pixels) tried for a label of ``w`` × ``h`` pixels, nearest first: its
    anchor, then rings of 8 and 16 positions, starting above and going round clockwise."""
    yield 0.0, 0.0
    for k in (1.0, 1.5, 2.0, 2.6, 3.3, 4.2, 5.2, 6.5, 8.0, 10.0):
        n = 8 if k < 2.5 else 16
        for i in range(n):
            th = math.pi / 2 - 2 * math.pi * i / n
            yield k * (0.5 * w + 3.0) * math.cos(th), k * (0.5 * h + 3.0) * math.sin(th)


def _overlap(a: Bbox, b: Bbox) -> float:
    w = min(a.x1, b.x1) - max(a.x0, b.x0)
    h = min(a.y1, b.y1) - max(a.y0, b.y0)
    return w * h if w > 0 and h > 0 else 0.0


@dataclass
class _Drawn:
    """What the painter drew in one frame."""

    applied: list[tuple[str, FloatArray, FloatArray]]
    force_arrows: int
    axis_arrows: int
    cones: int
    arrows: list[tuple[str, float, float, bool]]
    capped: int


class _Painter:
    """Draws frames into a 3-D axes (computed_zorder off: layers environment < object <
    cones < arrows < labels, so nothing of the mode hides behind a translucent face).

    Every artist it makes is kept in ``artists`` (an animation removes a frame's before drawing
    the next); labels are queued and placed by :meth:`layout`.  ``per`` is the figure's force
    scale: arrow length per unit of force (the weight is ``_WEIGHT_LEN`` L long)."""

    def __init__(self, ax: Axes3D, sc: Scenario, lo: FloatArray, hi: FloatArray, elev: float,
                 azim: float, robot_colour: dict[str, str], compact: bool, weight: float = 1.0,
                 unit: str = "mg", faces: str = "all", zoom: float | None = None) -> None:
        _, self.Poly = _mpl()
        self.ax, self.sc, self.lo, self.hi = ax, sc, lo, hi
        self.L = float(sc.obj.scale)
        self.view = _view_dir(elev, azim)
        self.rc = robot_colour
        self.compact = compact
        self.weight, self.unit = float(weight), unit
        self.per = _WEIGHT_LEN * self.L / self.weight
        self.faces = faces                    # "all" faces labelled, or only those in contact
        self.artists: list[Artist] = []
        self.labels: list[_Label] = []
        self.boxes: list[Bbox] = []           # display boxes of the labels placed
        self.placed: list[FloatArray] = []    # screen points of label anchors chosen
        self.hull: MPath | None = None        # the object's screen outline
        self.scale2d = 1.0
        self.reset()
        ax.computed_zorder = False
        ax.view_init(elev=elev, azim=azim)
        self.zoom = zoom or (1.2 if compact else 1.0)
        self.set_box(lo, hi)
        ax.set_proj_type("persp", focal_length=0.6)
        ax.set_axis_off()

    def set_box(self, lo: FloatArray, hi: FloatArray) -> None:
        """Frame the view box [lo, hi] (an animation that follows its object moves it)."""
        self.lo, self.hi = lo, hi
        self.ax.set_xlim(lo[0], hi[0])
        self.ax.set_ylim(lo[1], hi[1])
        self.ax.set_zlim(lo[2], hi[2])
        self.ax.set_box_aspect(tuple(hi - lo), zoom=self.zoom)
        self.placed = []

    def reset(self) -> None:
        """Start a frame's counts."""
        self.force_arrows = 0
        self.axis_arrows = 0
        self.cones = 0
        self.arrows: list[tuple[str, float, float, bool]] = []
        self.capped = 0

    def _keep(self, a: Any) -> Any:
        self.artists.append(a)
        return a

    # ------------------------------------------------------------------ primitives
    def poly(self, P, face, edge="none", alpha=1.0, lw=0.6, z=1.0) -> None:
        col = self.Poly([P], facecolor=face, edgecolor=edge, linewidths=lw, alpha=alpha)
        col.set_zorder(z)
        self._keep(self.ax.add_collection3d(col))

    def line(self, P, colour, lw=1.0, z=2.0, alpha=1.0, ls="-") -> None:
        P = np.asarray(P)
        (ln,) = self.ax.plot(P[:, 0], P[:, 1], P[:, 2], color=colour, lw=lw, alpha=alpha,
                             ls=ls, solid_capstyle="round")
        ln.set_zorder(z)
        self._keep(ln)

    def segments(self, segs, colours, lws, z=2.0, alpha=1.0) -> None:
        """Many line segments as one collection (cheaper to draw than one line each)."""
        from mpl_toolkits.mplot3d.art3d import Line3DCollection

        col = Line3DCollection([np.asarray(q, float) for q in segs], colors=colours,
                               linewidths=lws, alpha=alpha, capstyle="round")
        col.set_zorder(z)
        self._keep(self.ax.add_collection3d(col))

    def dot(self, p, colour, s=16, z=5.0, marker="o") -> None:
        self._keep(self.ax.scatter(*p, color=colour, s=s, zorder=z, marker=marker,
                                   depthshade=False))

    def arrow(self, p, v, colour, lw=1.6, z=6.0, head=0.22, alpha=1.0) -> None:
        n = float(np.linalg.norm(v))
        if n < 1e-12:
            return
        q = self.ax.quiver(p[0], p[1], p[2], v[0], v[1], v[2], color=colour, lw=lw,
                           arrow_length_ratio=min(0.45, head * self.L * 0.5 / n),
                           alpha=alpha, normalize=False)
        q.set_zorder(z)
        self._keep(q)

    def label(self, p, s, colour="#333333", size=8.0, bold=False, alpha=1.0, rank=4) -> None:
        self.labels.append(_Label(np.asarray(p, float), s, colour, size, bold, alpha, rank))

    def cone(self, apex, n, mu, colour, h=None, z=4.0) -> None:
        h = (h or _CONE_LEN) * self.L
        r = h * mu
        u, v = _plane_axes(n)
        th = np.linspace(0, 2 * np.pi, 19)
        rim = apex + h * n + r * (np.cos(th)[:, None] * u + np.sin(th)[:, None] * v)
        tris = [np.array([apex, rim[i], rim[i + 1]]) for i in range(len(th) - 1)]
        col = self.Poly(tris, facecolor=colour, edgecolor="none", alpha=0.22)
        col.set_zorder(z)
        self._keep(self.ax.add_collection3d(col))
        self.segments([rim] + [[apex, rim[i]] for i in (0, 6, 12)], colour,
                      [0.9, 0.6, 0.6, 0.6], z=z + 0.1, alpha=0.9)
        self.cones += 1

    # ------------------------------------------------------------------ label placement
    def screen(self, P) -> FloatArray:
        """Projected 2-D coordinates (axes data units of the projection) of 3-D points."""
        from mpl_toolkits.mplot3d import proj3d

        P = np.atleast_2d(np.asarray(P, float))
        x, y, _ = proj3d.proj_transform(P[:, 0], P[:, 1], P[:, 2], self.ax.get_proj())
        return np.stack([x, y], axis=1)

    def avoid(self, X: FloatArray) -> None:
        """Keep environment labels off the object (world vertices ``X``)."""
        from matplotlib.path import Path as MPath
        from scipy.spatial import ConvexHull

        Q = self.screen(X)
        try:
            hull = ConvexHull(Q)
            self.hull = MPath(Q[hull.vertices])
        except Exception:  # a degenerate projection: nothing to avoid
            self.hull = None
        self.scale2d = float(np.ptp(self.screen(np.array([self.lo, self.hi])), axis=0).max())

    def place(self, cands: list[FloatArray]) -> FloatArray:
        """The candidate anchor best for an environment label: off the object, away from other
        anchors, towards the viewer."""
        best, score = cands[0], -np.inf
        for q in cands:
            s2 = self.screen(q)[0]
            sc = 0.0
            if self.hull is not None and self.hull.contains_point(s2):
                sc -= 10.0
            if self.placed:
                d = min(float(np.linalg.norm(s2 - o)) for o in self.placed)
                sc += min(d / max(self.scale2d, 1e-12), 0.12) * 10.0
            else:
                sc += 1.2
            sc += 0.3 * float((q - 0.5 * (self.lo + self.hi)) @ self.view) / self.L
            if sc > score:
                best, score = q, sc
        self.placed.append(self.screen(best)[0])
        return best

    def layout(self) -> None:
        """Place the queued labels so that none overlaps another (nor one placed before): in
        rank order, each at the first position of :func:`_ring` around its projected anchor
        whose box is free and inside the axes (else where it overlaps least); a label off its
        anchor gets a leader line."""
        from matplotlib import patheffects
        from matplotlib.lines import Line2D
        from matplotlib.transforms import Bbox

        halo = [patheffects.withStroke(linewidth=2.2, foreground="white", alpha=0.8)]
        ax = self.ax
        ax.apply_aspect()  # where drawing puts the axes (the 3-D box aspect narrows them)
        renderer = ax.figure.canvas.get_renderer()  # type: ignore[attr-defined]
        frame = ax.bbox
        to_axes = ax.transAxes.inverted()
        for lab in sorted(self.labels, key=lambda q: q.rank):
            x, y = ax.transData.transform(self.screen(lab.at)[0])
            t = ax.text2D(0.0, 0.0, lab.text, transform=ax.transAxes, color=lab.colour,
                          fontsize=lab.size, fontweight="bold" if lab.bold else "normal",
                          ha="center", va="center", alpha=lab.alpha, zorder=9.0,
                          path_effects=halo)
            bb = t.get_window_extent(renderer)
            w, h = bb.width, bb.height
            best: tuple[float, float, float] | None = None
            for dx, dy in _ring(w, h):
                box = Bbox.from_bounds(x + dx - 0.5 * w - 1, y + dy - 0.5 * h - 1, w + 2, h + 2)
                inside = (box.x0 >= frame.x0 and box.x1 <= frame.x1 and box.y0 >= frame.y0
                          and box.y1 <= frame.y1)
                cost = sum(_overlap(box, b) for b in self.boxes) + (0.0 if inside else w * h)
                if best is None or cost < best[0]:
                    best = (cost, dx, dy)
                if cost == 0.0:
                    break
            assert best is not None
            _, dx, dy = best
            t.set_position(tuple(to_axes.transform((x + dx, y + dy))))
            self._keep(t)
            bb = t.get_window_extent(renderer)
            self.boxes.append(Bbox.from_extents(bb.x0 - 1, bb.y0 - 1, bb.x1 + 1, bb.y1 + 1))
            if math.hypot(dx, dy) > 0.6 * h:  # a leader line from the anchor to the box
                px, py = min(max(x, bb.x0), bb.x1), min(max(y, bb.y0), bb.y1)
                (a0, a1), (b0, b1) = to_axes.transform([(x, y), (px, py)])
                ln = Line2D([a0, b0], [a1, b1], transform=ax.transAxes, color=lab.colour,
                            lw=0.6, alpha=0.75 * lab.alpha, zorder=8.9)
                self._keep(ax.add_artist(ln))
        self.labels.clear()

    # ------------------------------------------------------------------ scene parts
    def environment(self, contact_feats: Mapping[str, str | None]) -> None:
        env = self.sc.env
        box = _box_halfspaces(self.lo, self.hi)
        size = 7 if self.compact else 8
        for si, S in enumerate(env.solids):
            colour = _SOLID_COLOURS[si % len(_SOLID_COLOURS)]
            surfaces, cuts = _solid_pieces(S, self.lo, self.hi, 0.12 * self.L)
            others = [T for ti, T in enumerate(env.solids) if ti != si]
            for P in cuts:
                for Q in _outside(P, others):
                    self.poly(Q, colour, edge="none", alpha=0.16, z=0.5)
            for k, P in surfaces:
                pieces = _outside(P, others)  # what another solid covers is not a surface
                for Q in pieces:
                    self.poly(Q, colour, edge="#556677", alpha=0.42, lw=0.5, z=0.6)
                feat = S.facet_of_plane.get(k)
                if feat is None or not pieces:
                    continue
                P = max(pieces, key=_area)
                c = P.mean(axis=0)
                mids = [0.5 * (P[i] + P[(i + 1) % len(P)]) for i in range(len(P))]
                at = self.place([c + 0.75 * (q - c) for q in [*P, *mids]] + [c])
                st = contact_feats.get(feat.label)
                self.label(at, f"{feat.label}  μ={feat.mu:g}",
                           colour=_state_colour(st) if st else "#34495e", size=size,
                           bold=bool(st), rank=3)
            for feat in S.features:
                if feat.kind == "edge":
                    rest = [(S.A[m], S.b[m]) for m in range(len(S.b)) if m not in feat.planes]
                    seg = _segment(np.asarray(feat.point), np.asarray(feat.direction),
                                   box + rest)
                    if seg is None:
                        continue
                    st = contact_feats.get(feat.label)
                    self.line(seg, _state_colour(st) if st else "#2c3e50", lw=2.2 if st else 1.6,
                              z=0.8)
                    at = self.place([seg[0] + f * (seg[1] - seg[0])
                                     for f in (0.15, 0.3, 0.5, 0.7, 0.85)])
                    self.label(at, feat.label, colour=_state_colour(st) if st else "#2c3e50",
                               size=size, bold=bool(st), rank=3)
                elif feat.kind == "vertex":
                    p = np.asarray(feat.point)
                    if (p >= self.lo).all() and (p <= self.hi).all():
                        st = contact_feats.get(feat.label)
                        self.dot(p, _state_colour(st) if st else "#2c3e50", s=12, z=0.9)
                        self.label(p, feat.label, size=7, bold=bool(st), rank=3)

    def triad(self, zbase: float) -> None:
        # a small world frame at the bottom corner of the view box leftmost on screen, at the
        # height of the object's lowest point
        lo, hi = self.lo, self.hi
        corners = [np.array([x, y, lo[2]]) for x in (lo[0], hi[0]) for y in (lo[1], hi[1])]
        right = np.cross([0.0, 0.0, 1.0], self.view)
        far = min(corners, key=lambda q: float(q @ right))  # the leftmost on screen
        o = far + 0.12 * (0.5 * (lo + hi) - far)
        o[2] = max(lo[2], zbase)
        self.placed.append(self.screen(o + 0.1 * self.L)[0])
        s = 0.22 * self.L
        for k, name in enumerate("xyz"):
            d = np.zeros(3)
            d[k] = s
            self.arrow(o, d, "#777777", lw=0.9, z=5.0, head=0.3)
            self.label(o + 1.25 * d, name, colour="#777777", size=6, rank=0)

    def obj(self, shot: _Shot) -> None:
        obj = self.sc.obj
        R = shot.R
        X = shot.vertices(obj)
        env_prim = {} if shot.moving else {tc.primitive: tc.state for tc in shot.touches
                                           if tc.kind == "environment"}
        rob_prim: dict[str, str] = {}
        for tc in shot.touches:
            if tc.kind == "robot":
                rob_prim.setdefault(tc.primitive, tc.other)
        light = _unit(np.array([0.3, -0.5, 1.0]))
        for f, fv in enumerate(obj.face_vertices):
            lab = f"f{f + 1}"
            P = X[list(fv)]
            shade = 0.78 + 0.22 * float(R @ obj.face_normals[f] @ light)
            if lab in env_prim:
                self.poly(P, _shaded(_state_colour(env_prim[lab]), shade), edge=_OBJECT_EDGE,
                          alpha=0.45, z=2.0)
            elif lab in rob_prim:
                self.poly(P, _shaded(self.rc[rob_prim[lab]], shade), edge=_OBJECT_EDGE,
                          alpha=0.28, z=2.0)
            else:
                self.poly(P, _shaded(_OBJECT, shade), edge=_OBJECT_EDGE, alpha=0.42, z=2.0)
        plain = [X[[a, b]] for ei, (a, b) in enumerate(obj.edge_vertices)
                 if f"e{ei + 1}" not in env_prim]
        self.segments(plain, _OBJECT_EDGE, 0.9, z=2.5)
        for ei, (a, b) in enumerate(obj.edge_vertices):
            lab = f"e{ei + 1}"
            if lab in env_prim:
                self.line(X[[a, b]], _state_colour(env_prim[lab]), lw=4.0, z=2.6)
        for vi in range(len(obj.vertices)):
            lab = f"v{vi + 1}"
            if lab in env_prim:
                self.dot(X[vi], _state_colour(env_prim[lab]), s=40, z=2.7)
        # labels: every face (or only those in contact); edges and vertices when they touch
        size = 7 if self.compact else 8.5
        for lab, p in obj.primitives.items():
            touching = lab in env_prim or lab in rob_prim
            if (p.kind != "face" or self.faces != "all") and not touching:
                continue
            nrm = R @ obj.face_normals[sorted(p.faces)].mean(axis=0)
            nrm /= np.linalg.norm(nrm)
            at = R @ obj.position(lab) + shot.t + 0.07 * self.L * nrm
            if lab in env_prim:
                colour = _state_colour(env_prim[lab])
            elif lab in rob_prim:
                colour = self.rc[rob_prim[lab]]
            else:
                colour = "#5a4a32"
            facing = float(nrm @ self.view) > -0.05
            if touching or facing:
                self.label(at, lab, colour=colour, size=size + (1 if touching else 0),
                           bold=touching, rank=3 if touching else 4)
            else:  # a face turned away: seen through the object, in brackets
                self.label(at, f"({lab})", colour=colour, size=size - 1, alpha=0.5, rank=5)
        # centre of mass and gravity: the weight arrow is the force scale of the figure
        com = shot.com
        self.dot(com, _GRAVITY, s=14, z=7)
        g = np.array([0.0, 0.0, -_WEIGHT_LEN * self.L])
        self.arrow(com, g, _GRAVITY, lw=2.0, z=7.0)
        right = np.cross([0.0, 0.0, 1.0], self.view)
        right /= max(float(np.linalg.norm(right)), 1e-9)
        text = "mg" if self.unit == "mg" else f"mg {format_force(self.weight, self.unit)}"
        self.label(com + 0.75 * g + 0.13 * self.L * right, text, colour=_GRAVITY, size=size,
                   bold=True, rank=1)

    def contacts(self, shot: _Shot) -> list[tuple[str, FloatArray, FloatArray]]:
        """Draw the contacts and robots; returns the forces drawn (contact or "gravity",
        world point, world force in units of mg) when the shot has forces."""
        applied: list[tuple[str, FloatArray, FloatArray]] = []
        unit = 1.0 / shot.weight
        for tc in shot.touches:
            if tc.kind != "environment" or shot.moving:
                continue
            col = _state_colour(tc.state)
            for i, (p, d) in enumerate(zip(tc.points, tc.directions)):
                self.dot(p, col, s=16, z=5)
                if tc.cones[i]:
                    self.cone(p, d, tc.mu, col)
                else:
                    self.arrow(p, 0.2 * self.L * d, col, lw=1.6, z=5.5, head=0.3)
                if shot.forces and tc.forces is not None:
                    applied.append((tc.key, p, tc.forces[i] * unit))
                    self._force(p, tc.forces[i], _darker(col), 1.4, tc.key)
        size = 7.5 if self.compact else 9
        for tc in shot.touches:
            if tc.kind != "robot":
                continue
            assert tc.centre is not None and tc.axis is not None  # set for every robot
            col = self.rc[tc.other]
            centre, axis = tc.centre, tc.axis
            # the robot: a rod outside the object ending at its contact (pad) centre, stopped
            # where it would enter an environment solid
            tail = centre - self._free_length(centre, -axis, 0.42 * self.L) * axis
            self.line([tail, centre - 0.015 * self.L * axis], col, lw=5.0, z=5.0, alpha=0.75)
            self.dot(tail, col, s=30, z=5.1, marker="s")
            text = f"{tc.other} {tc.state}"
            if shot.forces and tc.forces is not None and not shot.moving:
                text += f" · {format_force(float(np.linalg.norm(tc.forces.sum(axis=0))), shot.unit)}"
            self.label(tail - 0.14 * self.L * axis, text, colour=col, size=size, bold=True,
                       rank=0)
            if tc.model == "six-axis" and len(tc.points) == 4:
                self.poly(tc.points[[0, 1, 3, 2]], col, edge=col, alpha=0.55, z=5.2)
            if shot.moving:
                continue
            for i, (p, d) in enumerate(zip(tc.points, tc.directions)):
                if tc.cones[i]:
                    self.cone(p, d, tc.mu, col, h=0.13 if tc.model == "six-axis" else None)
            if shot.forces and tc.forces is not None:
                for p, f in zip(tc.points, tc.forces):
                    applied.append((tc.key, p, f * unit))
                    self._force(p, f, _darker(col), 2.4, tc.key)
            else:  # no forces: the robot's axis (normal) at its contact (pad) centre
                self.arrow(centre, 0.26 * self.L * axis, col, lw=1.5, z=6.0, alpha=0.9)
                self.axis_arrows += 1
        if shot.forces and shot.gravity is not None and not shot.moving:
            applied.append(("gravity", shot.com, shot.gravity * unit))
        return applied

    def _free_length(self, p: FloatArray, w: FloatArray, most: float) -> float:
        """How far the ray p + s w (s > 0) stays out of every environment solid, up to
        ``most`` (at least a short stub)."""
        best = most
        for S in self.sc.env.solids:
            s0, s1 = 0.0, most
            for a, b in zip(S.A, S.b):
                ad, r = float(a @ w), float(b - a @ p)
                if abs(ad) < 1e-12:
                    if r < 0:
                        s0, s1 = 1.0, 0.0
                    continue
                if ad > 0:
                    s1 = min(s1, r / ad)
                else:
                    s0 = max(s0, r / ad)
            if s0 < s1:
                best = min(best, s0)
        return max(best, 0.1 * self.L)

    def _force(self, p: FloatArray, f: FloatArray, colour: Any, lw: float, key: str) -> None:
        """One force arrow at the figure's scale; longer than ``_MAX_LEN`` L: capped, crossed by
        a break mark and labelled with its value."""
        n = float(np.linalg.norm(f))
        if n < 1e-9 * self.weight:
            return
        length = n * self.per
        cap = _MAX_LEN * self.L
        drawn = min(length, cap)
        v = f / n * drawn
        self.arrow(p, v, colour, lw=lw, z=6.5)
        self.force_arrows += 1
        capped = length > cap
        if capped:
            u = v / drawn
            across = np.cross(u, self.view)
            across = across / max(float(np.linalg.norm(across)), 1e-12)
            half = 0.06 * self.L * (across + 0.45 * u)
            # the break mark: two slanted strokes across the shaft
            self.segments([[p + at * v - half, p + at * v + half] for at in (0.6, 0.67)],
                          colour, 1.5, z=6.6)
            self.label(p + v, format_force(n, self.unit), colour=colour,
                       size=7 if self.compact else 8, bold=True, rank=1)
            self.capped += 1
        self.arrows.append((key, n / self.weight, drawn / self.L, capped))


def format_force(v: float, unit: str) -> str:
    """A force for a label: newtons (kN from 1000 N) or units of the weight; below what the
    label's precision shows (a solver's 10⁻⁸ N), 0."""
    if abs(v) < (0.05 if unit == "N" else 0.005):
        return f"0 {unit}"
    if unit == "N":
        return f"{v / 1000:.3g} kN" if abs(v) >= 1000 else f"{v:.3g} N"
    return f"{v:.2g} mg"


def _state_colour(state: str | None) -> str:
    return _SLIDE if state == "dn" else _STICK


def _unit(v: FloatArray) -> FloatArray:
    return v / np.linalg.norm(v)


def _shaded(colour: str, k: float) -> tuple[float, float, float]:
    from matplotlib.colors import to_rgb

    r, g, b = (float(min(1.0, max(0.0, c * k))) for c in to_rgb(colour))
    return (r, g, b)


def _darker(colour: str, k: float = 0.72) -> tuple[float, float, float]:
    from matplotlib.colors import to_rgb

    r, g, b = to_rgb(colour)
    return (r * k, g * k, b * k)


def _robot_colours(sc: Scenario) -> dict[str, str]:
    labels = [r.label for r in sc.robots]
    return {lab: _ROBOT_COLOURS[i % len(_ROBOT_COLOURS)] for i, lab in enumerate(labels)}


def _robot_names(sc: Scenario) -> dict[str, str]:
    return {r.label: f"{r.type.name}, {r.type.role}" for r in sc.robots}


def _status_line(cfg: Configuration) -> str:
    v = cfg.verdict
    K = cfg.samples
    if cfg.s is None:
        return f"tier 2 (certified): {cfg.found}; forces: one strictly interior balance"
    if v.status == "closed":
        return (f"tier 2: gravity-closed at sample {cfg.s} of {K} (margin {v.margin:.3g}); "
                "forces: one strictly interior balance")
    if v.status == "not-closed":
        return f"tier 2: not closed in {K} samples (drawn: sample {cfg.s}); robot axes shown"
    return f"tier 2: undetermined (drawn: sample {cfg.s}): {v.reason}"


def _draw(pt: _Painter, shot: _Shot) -> _Drawn:
    """One complete frame with a fresh painter: environment, triad, object, contacts, labels."""
    feats = {} if shot.moving else {tc.other: tc.state for tc in shot.touches
                                    if tc.kind == "environment"}
    X = shot.vertices(pt.sc.obj)
    pt.avoid(X)
    pt.triad(float(X[:, 2].min()))
    pt.environment(feats)
    return _draw_body(pt, shot)


def _draw_body(pt: _Painter, shot: _Shot) -> _Drawn:
    """The object, its contacts and the labels of a frame (the environment drawn already)."""
    pt.reset()
    pt.obj(shot)
    applied = pt.contacts(shot)
    pt.layout()
    return _Drawn(applied, pt.force_arrows, pt.axis_arrows, pt.cones, list(pt.arrows),
                  pt.capped)


def _frame_info(shot: _Shot, drawn: _Drawn, mode: Mode, status: str, margin: float,
                sample: int | None, samples: int, camera: tuple[float, float],
                edge: tuple[FloatArray, FloatArray] | None, lifted: float = 0.0,
                slid: float = 0.0) -> FrameInfo:
    forces: dict[str, FloatArray] = {}
    for key, _p, f in drawn.applied:
        forces[key] = forces.get(key, np.zeros(3)) + f
    env = [tc for tc in shot.touches if tc.kind == "environment"]
    pts = [tc.state for tc in env for _ in tc.points]
    return FrameInfo(
        mode=mode, status=status, margin=margin, sample=sample, samples=samples,
        env_points=len(pts), sticking_points=sum(1 for s in pts if s == "st"),
        sliding_points=sum(1 for s in pts if s != "st"),
        robots=tuple(sorted({pc.other for pc in mode.rcf}, key=label_key)),
        force_arrows=drawn.force_arrows, axis_arrows=drawn.axis_arrows, cones=drawn.cones,
        forces={k: float(np.linalg.norm(v)) for k, v in forces.items()},
        applied=tuple((k, p.copy(), f.copy()) for k, p, f in drawn.applied),
        lifted=lifted, slid=slid, arrows=tuple(drawn.arrows),
        newtons=({k: float(np.linalg.norm(v)) * shot.weight for k, v in forces.items()}
                 if shot.unit == "N" else {}),
        camera=camera, tilt_edge=edge, unit=shot.unit)


def _legend_handles(closed: bool, has_dn: bool, has_st: bool, robots: Sequence[str], rc,
                    axes: bool = False, names: Mapping[str, str] | None = None,
                    unit: str = "mg", capped: bool = False):
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    h: list[Artist] = []
    if has_st:
        h.append(Patch(facecolor=_STICK, alpha=0.5, label="sticking contact (st): friction cone"))
    if has_dn:
        h.append(Line2D([], [], color=_SLIDE, lw=2, marker=">", label="sliding contact (dn): "
                        "normal only"))
    for r in robots:
        kind = f" ({names[r]})" if names and r in names else ""
        h.append(Line2D([], [], color=rc[r], lw=4, label=f"robot {r}{kind}"))
    if closed:
        what = "plan forces (N)" if unit == "N" else "closure forces"
        h.append(Line2D([], [], color="#444444", lw=2, marker=">",
                        label=f"{what}, to scale: mg = gravity arrow"))
    if capped:
        h.append(Line2D([], [], color="#444444", lw=2, marker=r"$/\!/$", markersize=11,
                        label="capped: longer than drawn, value in the label"))
    if axes:
        h.append(Line2D([], [], color="#444444", lw=1.2, marker=">", label="robot axis (no "
                        "forces)"))
    h.append(Line2D([], [], color=_GRAVITY, lw=2, marker="v", label="gravity mg at the centre of "
                    "mass"))
    return h


# ============================================================================ public API


def mode_figure(t2: Tier2, mode: Mode, sample: int | None = None, title: str | None = None
                ) -> Figure:
    """The picture of one mode at a tier-2 configuration.

    Parameters
    ----------
    t2 : Tier2
        The tier-2 filter of a mode graph (``Tier2(mg, settings)``; ``run`` is not needed).
    mode : Mode
        A mode of ``t2``'s mode graph (a report step ``{"ecf": [...], "rcf": [...]}`` works too).
    sample : int, optional
        The configuration to draw (``0 .. samples-1``).  Default: the first gravity-closed
        sample, else sample 0.
    title : str, optional
        Replaces the default title (scenario and mode).

    Returns
    -------
    matplotlib.figure.Figure
        With an Agg canvas; ``fig.gclosure_frames`` holds one :class:`FrameInfo`.

    Raises
    ------
    GClosureError
        When ``mode`` is not a mode of the scenario (a :class:`~gclosure.errors.LabelError`
        naming the reason) or ``sample`` is out of range.

    Examples
    --------
    >>> from gclosure import count, load_scenario
    >>> from gclosure.tier2 import Tier2
    >>> from gclosure.contacts import Mode, parse_cf
    >>> mg = count(load_scenario("floor-box")).mode_graph
    >>> fig = mode_figure(Tier2(mg), Mode(parse_cf("(f2,F1)st"), parse_cf("")))
    >>> save(fig, "/tmp/floor-box-rest.png")  # doctest: +SKIP
    """
    Figure, _ = _mpl()
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    mode = as_mode(mode)
    cfg = configuration(t2, mode, sample)
    _align(t2, [cfg])
    sc = t2.ms.sc
    shot = _shot_of_config(sc, cfg)
    lo, hi = _view_box(sc, [shot])
    edge = _tilt_edge(shot, t2.L)
    camera = _camera(sc, lo, hi, edge)
    rc = _robot_colours(sc)
    fig = Figure(figsize=(10.0, 7.0))
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 0.66, 0.88), projection="3d")
    drawn = _draw(_Painter(ax, sc, lo, hi, *camera, rc, compact=False), shot)
    slid = 0.0 if cfg.shift is None else float(np.linalg.norm(cfg.shift)) / t2.L
    info = _frame_info(shot, drawn, mode, cfg.verdict.status, float(cfg.verdict.margin), cfg.s,
                       cfg.samples, camera, edge, cfg.lifted, slid)
    fig.suptitle(title or f"{sc.name}: a mode at a tier-2 configuration", fontsize=13,
                 fontweight="bold", x=0.02, ha="left", y=0.975)
    # the side panel: the mode in canonical strings, the verdict, the forces, the legend
    lines = [("ECF", str(mode.ecf)), ("RCF", str(mode.rcf))]
    y = 0.88
    for k, v in lines:
        fig.text(0.665, y, k, fontsize=10, fontweight="bold", va="top")
        wrapped = textwrap.wrap(v, 34, break_on_hyphens=False) or ["∅"]
        fig.text(0.715, y, "\n".join(wrapped), fontsize=10, va="top", family="DejaVu Sans Mono")
        y -= 0.045 * len(wrapped) + 0.015
    status = _status_line(cfg)
    colour = {"closed": "#1a7f37", "not-closed": "#b42318"}.get(cfg.verdict.status, "#9a6700")
    wrapped = textwrap.wrap(status, 46)
    fig.text(0.665, y, "\n".join(wrapped), fontsize=9, va="top", color=colour)
    y -= 0.035 * len(wrapped) + 0.02
    if info.forces:
        rows = [f"{k:<14} {v:6.2f} mg" for k, v in info.forces.items() if k != "gravity"]
        fig.text(0.665, y, "resultant contact forces:\n" + "\n".join(rows), fontsize=8.5,
                 va="top", family="DejaVu Sans Mono")
        y -= 0.03 * (len(rows) + 1) + 0.02
    notes = []
    if cfg.lifted:
        notes.append((f"no environment contact: drawn raised by {cfg.lifted:g} L (a "
                      "translation: the configuration is unchanged)", "#555555"))
    if cfg.shift is not None:
        notes.append((f"drawn slid by {slid:.2g} L towards the environment's centre (contacts "
                      "and their points unchanged)", "#555555"))
    if edge is not None:
        notes.append(("seen along the edge the object tilts on", "#555555"))
    if not cfg.posed:
        notes.append(("no configuration of this ECF in tier 2: the object is drawn at rest",
                      "#9a6700"))
    for text, colour in notes:
        wrapped = textwrap.wrap(text, 52)
        fig.text(0.665, y, "\n".join(wrapped), fontsize=8, va="top", color=colour)
        y -= 0.028 * len(wrapped) + 0.015
    handles = _legend_handles(bool(info.force_arrows), info.sliding_points > 0,
                              info.sticking_points > 0, info.robots, rc,
                              bool(info.axis_arrows), _robot_names(sc), "mg",
                              bool(drawn.capped))
    fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.655, max(y, 0.33)),
               fontsize=8.5, frameon=False)
    fig.text(0.665, 0.02, f"object size L = {t2.L:g}; faces turned away in (brackets)",
             fontsize=7, color="#666666")
    fig.gclosure_frames = [info]
    return fig


def _strip(sc: Scenario, shots: Sequence[_Shot],
           boxes: Sequence[tuple[FloatArray, FloatArray]],
           captions: Sequence[tuple[str, str, str]], title: str
           ) -> tuple[Any, list[tuple[_Drawn, tuple[float, float],
                                         tuple[FloatArray, FloatArray] | None]]]:
    """The strip of frames of a path: one 3-D subplot per shot with its caption (head, body,
    colour) above it, each frame's own camera, one legend; five frames a row at most."""
    Figure, _ = _mpl()
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    rc = _robot_colours(sc)
    n = len(shots)
    rows = 1 if n <= 5 else math.ceil(n / 5)
    cols = math.ceil(n / rows)
    fw, fh = 4.0, 3.7
    fig = Figure(figsize=(fw * cols, fh * rows + 1.0))
    FigureCanvasAgg(fig)
    top = 1.0 - 0.75 / (fh * rows + 1.0)
    bottom = 0.55 / (fh * rows + 1.0)
    out = []
    for i, (shot, (lo, hi), (head, body, colour)) in enumerate(zip(shots, boxes, captions)):
        r, k = divmod(i, cols)
        h = (top - bottom) / rows
        ax = fig.add_axes((k / cols, top - (r + 1) * h, 1.0 / cols, h * 0.80), projection="3d")
        edge = _tilt_edge(shot, float(sc.obj.scale))
        camera = _camera(sc, lo, hi, edge)
        pt = _Painter(ax, sc, lo, hi, *camera, rc, compact=True, weight=shot.weight,
                      unit=shot.unit)
        out.append((_draw(pt, shot), camera, edge))
        x0 = (k + 0.5) / cols
        y0 = top - r * h
        fig.text(x0, y0 - 0.005, head, ha="center", va="top", fontsize=10.5, fontweight="bold")
        fig.text(x0, y0 - 0.005 - 0.22 / (fh * rows + 1.0), body, ha="center", va="top",
                 fontsize=7.5, family="DejaVu Sans Mono", color=colour)
        ax.set_zorder(-1)  # the captions stay on top of the 3-D axes
    fig.suptitle(title, fontsize=12, fontweight="bold", x=0.01, ha="left", y=0.995)
    robots = sorted({tc.other for s in shots for tc in s.touches if tc.kind == "robot"},
                    key=label_key)
    states = [tc.state for s in shots for tc in s.touches if tc.kind == "environment"]
    handles = _legend_handles(any(d.force_arrows for d, _, _ in out), "dn" in states,
                              "st" in states, robots, rc, any(d.axis_arrows for d, _, _ in out),
                              _robot_names(sc), shots[0].unit if shots else "mg",
                              any(d.capped for d, _, _ in out))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4), fontsize=7.5,
               frameon=False, bbox_to_anchor=(0.5, 0.0))
    return fig, out


def _step_head(i: int, n: int, cost: int | None, rule: str | None) -> str:
    bits = ["sG" if i == n - 1 and n > 1 else f"s{i + 1}"]
    if cost is not None and i > 0:
        bits.append(f"cost {cost}")
    if rule:
        bits.append(f"rule {rule}")
    return " · ".join(bits)


def _mode_lines(m: Mode) -> list[str]:
    return (textwrap.wrap("E " + str(m.ecf), 34, break_on_hyphens=False)
            + textwrap.wrap("R " + str(m.rcf), 34, break_on_hyphens=False))


def path_figure(t2: Tier2, path: Sequence[Mode | Mapping[str, Any]],
                costs: Sequence[int] | None = None, rules: Sequence[str] | None = None
                ) -> Figure:
    """A manipulation path as a strip of mode frames, like the paper's Tables 2 and 4, at
    tier-2 configurations with tier 2's multipliers (units of mg; :func:`plan_figure` draws a
    plan's forces in newtons).

    One 3-D subplot per step, labelled ``s1, s2, …, sG`` with the step's cost and rule; one
    force scale in every frame, each frame's own camera (along the edge the object tilts on,
    when it does); the same view box in every frame when the environment has a centre (the
    frames slid towards it), else boxes of one size each around its object.  More than five
    steps wrap onto several rows.

    Parameters
    ----------
    t2 : Tier2
        The tier-2 filter of the mode graph the path lives in.
    path : sequence of Mode
        The modes of the path in order; the steps of a report path
        (``report["search"]["paths"][i]``: dicts with ``ecf``, ``rcf``, ``cost``, ``rule``) work
        too, and then give the costs and rules unless these are passed.
    costs, rules : sequence, optional
        Cost and rule of each step (the first step's are 0 and empty).

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.gclosure_frames`` holds one :class:`FrameInfo` per step.

    Examples
    --------
    >>> counted = count(load_scenario("floor-box"))  # doctest: +SKIP
    >>> fig = path_figure(Tier2(counted.mode_graph), counted.report["search"]["paths"][0])  # doctest: +SKIP
    >>> save(fig, "/tmp/floor-box-path.png")  # doctest: +SKIP
    """
    steps = list(path)
    if not steps:
        raise GClosureError("render: a path needs at least one mode")
    maps = [s for s in steps if isinstance(s, Mapping)]
    if costs is None and len(maps) == len(steps):
        costs = [int(s.get("cost", 0)) for s in maps]
    if rules is None and len(maps) == len(steps):
        rules = [str(s.get("rule", "")) for s in maps]
    for name, seq in (("costs", costs), ("rules", rules)):
        if seq is not None and len(seq) != len(steps):
            raise GClosureError(f"render: {len(steps)} modes but {len(seq)} {name}")
    modes = [as_mode(s) for s in steps]
    cfgs = [configuration(t2, m, None) for m in modes]
    _align(t2, cfgs)
    sc = t2.ms.sc
    shots = [_shot_of_config(sc, c) for c in cfgs]
    boxes = _frame_boxes(sc, shots, shared=_has_centre(sc))
    n = len(modes)
    captions = []
    for i, (m, cfg) in enumerate(zip(modes, cfgs)):
        st = {"closed": "closed", "not-closed": "not closed", "undetermined": "undetermined"}[
            cfg.verdict.status]
        colour = {"closed": "#1a4d2e", "not-closed": "#8a1c12"}.get(cfg.verdict.status,
                                                                    "#6b4f00")
        captions.append((_step_head(i, n, None if costs is None else costs[i],
                                    None if rules is None else rules[i]),
                         "\n".join(_mode_lines(m)) + f"\ntier 2: {st}", colour))
    total = sum(costs[1:]) if costs is not None else None
    title = f"{sc.name}: {n}-mode path" + (f", total cost {total}" if total is not None else "")
    fig, out = _strip(sc, shots, boxes, captions, title)
    fig.gclosure_frames = [
        _frame_info(shot, drawn, m, cfg.verdict.status, float(cfg.verdict.margin), cfg.s,
                    cfg.samples, camera, edge, cfg.lifted,
                    0.0 if cfg.shift is None else float(np.linalg.norm(cfg.shift)) / t2.L)
        for shot, m, cfg, (drawn, camera, edge) in zip(shots, modes, cfgs, out)]
    return fig


def plan_steps(doc: Any, sc: Scenario) -> list[dict[str, Any]]:
    """The steps of a plan document (:mod:`gclosure.plans`) of scenario ``sc``; a
    GClosureError when it is not one."""
    from .plans import FORMAT

    if not isinstance(doc, Mapping) or doc.get("format") != FORMAT:
        raise GClosureError(f"not a gclosure plan (no 'format': '{FORMAT}')")
    if doc.get("scenario") != sc.name:
        raise GClosureError(f"the plan is of scenario {doc.get('scenario')!r}, not "
                            f"{sc.name!r}")
    steps = doc.get("steps")
    if not isinstance(steps, list) or not steps:
        raise GClosureError("the plan has no steps")
    return steps


def _plan_shot(sc: Scenario, entry: Any, weight: float, where: str) -> _Shot:
    """A plan's configuration as a shot; a GClosureError naming ``where`` when malformed."""
    try:
        return _shot_of_plan(sc, entry, weight)
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise GClosureError(f"{where} of the plan is malformed ({type(exc).__name__}: "
                            f"{exc})") from None


def plan_figure(doc: Mapping[str, Any], scenario: Scenario, title: str | None = None) -> Figure:
    """A plan's steps as a strip of frames, at the plan's configurations with its forces in
    newtons — the figure of what a robot team executes.

    Drawn from the plan document (``DIR/plans/path-K.json`` read with :func:`json.load`, or
    :func:`gclosure.plans.plan_json`) and its scenario only.  Each frame: the object at the
    step's position and quaternion, every contact of the step with its points, friction cones
    and forces, each robot labelled with its force in N; one force scale for the whole figure
    (the weight mg is the gravity arrow), capped arrows marked and labelled; each frame's own
    camera, along the edge the object tilts on when it does, and its own view box (of one size
    for all) around the object where the plan puts it.

    Parameters
    ----------
    doc : mapping
        A plan document (``format`` ``"gclosure-plan"``).
    scenario : Scenario
        The scenario it was planned in (``doc["scenario"]`` must be its name).
    title : str, optional
        Replaces the default title.

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.gclosure_frames`` holds one :class:`FrameInfo` per step (``unit`` ``"N"``).

    Raises
    ------
    GClosureError
        When ``doc`` is not a plan of ``scenario`` or a step is malformed.

    Examples
    --------
    >>> doc = json.load(open("results/plans/path-1.json"))  # doctest: +SKIP
    >>> save(plan_figure(doc, load_scenario(doc["scenario"])), "path-1.png")  # doctest: +SKIP
    """
    sc = scenario
    steps = plan_steps(doc, sc)
    weight = float(doc.get("weight") or sc.obj.mass * 9.81)
    shots = [_plan_shot(sc, st, weight, f"step {i}") for i, st in enumerate(steps)]
    boxes = _frame_boxes(sc, shots, shared=False)
    n = len(steps)
    modes = [as_mode(st["mode"]) for st in steps]
    captions = []
    for i, (st, m) in enumerate(zip(steps, modes)):
        f = st.get("forces", {})
        if f.get("status") == "balanced":
            line = (f"largest robot force {format_force(float(f['largest_robot_force']), 'N')}"
                    if m.rcf else "no robot: held by the environment")
            colour = "#1a4d2e"
        else:
            line, colour = f"forces: {f.get('status', 'unknown')}", "#8a1c12"
        captions.append((_step_head(i, n, st.get("cost"), st.get("rule")),
                         "\n".join(_mode_lines(m)) + "\n" + line, colour))
    total = sum(int(st.get("cost") or 0) for st in steps[1:])
    title = title or (f"{sc.name}: plan of path {doc.get('path', '')}, {n} steps, total cost "
                      f"{total}; forces in N (mg = {format_force(weight, 'N')})")
    fig, out = _strip(sc, shots, boxes, captions, title)
    infos = []
    for st, m, shot, (drawn, camera, edge) in zip(steps, modes, shots, out):
        tier2 = st.get("tier2") or {}
        infos.append(_frame_info(shot, drawn, m, str(tier2.get("status", "")),
                                 float(tier2.get("margin") or 0.0), None, 0, camera, edge))
    fig.gclosure_frames = infos
    return fig


class AnimationCanvas:
    """The figure a plan's animation is drawn on (:mod:`gclosure.animate` writes it): the
    environment around every keyframe, the title and a timeline drawn once — or, for a plan
    that travels more than four times its frame's size, a view box of that size following the
    object, the environment drawn around it in every frame; :meth:`show` draws
    one frame — at a keyframe everything of the plan (contacts, cones, forces in N at one
    scale, robots with their forces), between two the object at the frame's pose with its robots
    where the frame puts them — and clears the frame before.

    ``keyframes`` and ``frames`` are :func:`gclosure.animate.keyframes` and
    :func:`gclosure.animate.frames` of ``doc``; ``size`` is in inches."""

    def __init__(self, doc: Mapping[str, Any], scenario: Scenario, keyframes: Sequence[Any],
                 frames: Sequence[Any], size: tuple[float, float], dpi: int) -> None:
        Figure, _ = _mpl()
        from matplotlib.backends.backend_agg import FigureCanvasAgg

        sc = self.sc = scenario
        plan_steps(doc, sc)
        self.weight = float(doc.get("weight") or sc.obj.mass * 9.81)
        self.shots = [_plan_shot(sc, k.entry, self.weight, k.name) for k in keyframes]
        fig = self.fig = Figure(figsize=size, dpi=dpi)
        FigureCanvasAgg(fig)
        ax = fig.add_axes((0.0, 0.1, 1.0, 0.76), projection="3d")
        lo, hi = _view_box(sc, self.shots)
        boxes = _frame_boxes(sc, self.shots, shared=False)
        self.half = 0.5 * (boxes[0][1] - boxes[0][0])
        # a plan that travels far (along a wall, metres) is followed by a view box of one
        # frame's size; else one box holds every keyframe and the environment is drawn once
        self.follow = bool(np.any(hi - lo > 4.0 * self.half))
        if self.follow:
            lo, hi = boxes[0]
        pt = self.painter = _Painter(ax, sc, lo, hi, *_camera(sc, lo, hi), _robot_colours(sc),
                                     compact=True, weight=self.weight, unit="N",
                                     faces="contact", zoom=1.3)
        if not self.follow:
            X = np.concatenate([s.vertices(sc.obj) for s in self.shots])
            pt.avoid(X)
            pt.triad(float(X[:, 2].min()))
            pt.environment({})
            pt.layout()
        self.static = (len(pt.artists), len(pt.boxes))
        fig.text(0.015, 0.985, f"{sc.name}: plan of path {doc.get('path', '')} — forces in N "
                 f"(mg = {format_force(self.weight, 'N')})", fontsize=9, fontweight="bold",
                 va="top")
        self.caption = fig.text(0.015, 0.945, "", fontsize=7.5, va="top",
                                family="DejaVu Sans Mono")
        self.marker = self._timeline(keyframes, frames)

    def _timeline(self, keys: Sequence[Any], frames: Sequence[Any]) -> Any:
        """A strip under the picture: a tick per keyframe (the steps named), and the marker of
        the frame shown (returned; its x is the frame's index)."""
        tl = self.fig.add_axes((0.05, 0.035, 0.9, 0.04))
        n = len(frames)
        tl.set_xlim(-0.5, max(n - 0.5, 0.5))
        tl.set_ylim(0, 1)
        tl.axis("off")
        tl.plot([-0.5, n - 0.5], [0.5, 0.5], color="#bbbbbb", lw=1.0)
        first: dict[int, int] = {}
        for fr in frames:
            if fr.keyframe is not None:
                first.setdefault(fr.keyframe, fr.index)
        for k, i in first.items():
            step = keys[k].kind == "step"
            tl.plot([i, i], [0.2, 0.8] if step else [0.35, 0.65], color="#555555",
                    lw=1.2 if step else 0.7)
            if step:
                tl.text(i, 1.05, keys[k].name, ha="center", va="bottom", fontsize=6.5,
                        color="#333333")
        (marker,) = tl.plot([0, 0], [0.0, 1.0], color="#d6277e", lw=2.5)
        return marker

    def show(self, frame: Any) -> None:
        """Draw ``frame`` (a :class:`gclosure.animate.Frame`) in place of the one before."""
        from dataclasses import replace

        pt = self.painter
        n_artists, n_boxes = self.static
        for art in pt.artists[n_artists:]:
            art.remove()
        del pt.artists[n_artists:]
        del pt.boxes[n_boxes:]
        if frame.move is None and frame.keyframe is not None:
            shot = self.shots[frame.keyframe]
        else:
            R = _rotation(frame.quaternion)
            com = np.asarray(frame.position, float)
            touches = []
            for rp in frame.robots:
                t = next(x for x in self.shots[rp.keyframe].touches
                         if x.kind == "robot" and x.other == rp.label)
                touches.append(replace(t, points=rp.points, centre=rp.centre, axis=rp.axis,
                                       directions=np.tile(rp.axis, (len(rp.points), 1)),
                                       forces=None))
            shot = _Shot(R, com - R @ self.sc.obj.center_of_mass, com, touches, "N",
                         self.weight, False, np.array([0.0, 0.0, -self.weight]), moving=True)
        if self.follow:
            X = shot.vertices(self.sc.obj)
            c = 0.5 * (X.min(axis=0) + X.max(axis=0))
            pt.set_box(c - self.half, c + self.half)
            pt.avoid(X)
            pt.triad(float(X[:, 2].min()))
            pt.environment({})
        _draw_body(pt, shot)
        self.caption.set_text("\n".join(textwrap.fill(line, 92)
                                        for line in frame.caption.split("\n")))
        self.marker.set_xdata([frame.index, frame.index])


_COUNT_KEYS = [("combinations", "combinations\n(ECF × RCF)"), ("modes_tier1", "modes\ntier 1"),
               ("modes_tier2", "modes\ntier 2"),
               ("transitions_all_pairs", "transitions\nall pairs"),
               ("transitions_tier1", "transitions\ntier 1"),
               ("transitions_tier2", "transitions\ntier 2")]


def counts_figure(report: dict) -> Figure:
    """The counts of a report before and after each tier, as bars on a log scale.

    Bars: ``combinations``, ``modes_tier1``, ``modes_tier2``, ``transitions_all_pairs``,
    ``transitions_tier1``, ``transitions_tier2`` — those that are not ``None`` (tier 2 is only
    in ``gclosure run`` reports) — each annotated with its exact integer.

    Parameters
    ----------
    report : dict
        The ``report`` of :func:`gclosure.pipeline.count` or :func:`gclosure.pipeline.run` (or
        its ``counts`` block alone).

    Returns
    -------
    matplotlib.figure.Figure
        ``fig.gclosure_bars`` lists the (key, value) pairs drawn.

    Examples
    --------
    >>> rep = count(load_scenario("floor-box")).report  # doctest: +SKIP
    >>> save(counts_figure(rep), "/tmp/floor-box-counts.png")  # doctest: +SKIP
    """
    Figure, _ = _mpl()
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if not isinstance(report, Mapping):
        raise GClosureError(f"render: counts_figure needs a report dict, got {type(report)}")
    counts = report.get("counts", report)
    if not isinstance(counts, Mapping) or not any(k in counts for k, _ in _COUNT_KEYS):
        raise GClosureError("render: the report has no counts block (expected keys such as "
                            "'combinations', 'modes_tier1')")
    bars = []
    for k, label in _COUNT_KEYS:
        v = counts.get(k)
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
            raise GClosureError(f"render: counts.{k} must be a non-negative integer, got {v!r}")
        bars.append((k, label, int(v)))
    fig = Figure(figsize=(1.25 * len(bars) + 2.2, 4.6))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    xs = np.arange(len(bars))
    cols = ["#4c78a8" if k.startswith(("modes", "comb")) else "#f58518" for k, _, _ in bars]
    shades = {"combinations": 0.55, "transitions_all_pairs": 0.55}
    ax.bar(xs, [v for _, _, v in bars], color=cols, width=0.66, edgecolor="#333333",
           linewidth=0.6)
    for patch, (k, _, _) in zip(ax.patches, bars):
        patch.set_alpha(shades.get(k, 1.0))  # the unfiltered counts lighter
    ax.set_yscale("log")
    top = max([v for _, _, v in bars] + [10])
    ax.set_ylim(0.8, top * 30)
    for x, (_, _, v) in zip(xs, bars):
        ax.text(x, max(v, 1) * 1.25, f"{v:,}", ha="center", va="bottom", fontsize=8.5)
    ax.set_xticks(xs)
    ax.set_xticklabels([lab for _, lab, _ in bars], fontsize=8.5)
    ax.set_ylabel("count (log scale)")
    ax.grid(axis="y", which="major", alpha=0.3)
    ax.set_axisbelow(True)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    name = report.get("scenario", "")
    ax.set_title(f"{name + ': ' if name else ''}modes and transitions before and after each tier",
                 fontsize=10.5)
    missing = [k for k, _ in _COUNT_KEYS if counts.get(k) is None]
    if missing:
        fig.text(0.99, 0.01, "not in this report: " + ", ".join(missing) +
                 (" (tier 2 not run)" if all("tier2" in k for k in missing) else ""),
                 ha="right", va="bottom", fontsize=7, color="#666666")
    fig.subplots_adjust(left=0.11, right=0.98, bottom=0.17, top=0.9)
    fig.gclosure_bars = [(k, v) for k, _, v in bars]
    return fig


def save(fig: Figure, path: str | Path, dpi: int = 100) -> Path:
    """Write ``fig`` as a PNG of ``figsize × dpi`` pixels with the Agg canvas.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        Any figure (those of this module already carry an Agg canvas).
    path : str or Path
        The file to write (PNG whatever its suffix); missing parent directories are created.
    dpi : int
        Pixels per inch.

    Returns
    -------
    Path
        The file written.

    Examples
    --------
    >>> save(counts_figure(rep), "/tmp/counts.png", dpi=120)  # doctest: +SKIP
    PosixPath('/tmp/counts.png')
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if isinstance(dpi, bool) or not isinstance(dpi, (int, np.integer)) or dpi <= 0:
        raise GClosureError(f"render: dpi must be a positive integer, got {dpi!r}")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.print_figure(str(p), dpi=int(dpi), format="png")
    return p
