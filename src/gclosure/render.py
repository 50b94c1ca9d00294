"""Figures: one mode at a tier-2 configuration, a manipulation path as a strip of such frames
(the shape of the paper's Tables 2 and 4), and the counts of a report (matplotlib, headless).

Every figure is a :class:`matplotlib.figure.Figure` drawn with the Agg canvas directly — never
``pyplot``, never a global backend change — so it works without a display and in threads.
matplotlib is the optional extra ``plot``; it is imported when a figure is made, so importing
this module does not need it.

What a mode frame shows, in world coordinates (gravity along −z):

* the environment solids near the object, cut to a box around it (a lone half-space — a floor,
  a wall — as a plate; what another solid covers is left out), with their labels and μ;
* the object at the pose of one tier-2 configuration of the mode: with the certified filter the
  configuration :meth:`Tier2.decide <gclosure.tier2.Tier2.decide>` closed it at (a structured
  sample or one its search found), with the sampled filter the first sample that is
  gravity-closed (``Tier2.check``); else sample 0, or the sample asked for.  Every generator
  drawn is read from that configuration's sources, as tier 2 built them.  Its faces are
  labelled (those turned away in brackets); primitives in contact are filled / thickened and
  labelled in bold, in the colour of what they touch;
* every environment contact point of the configuration (all corners of a contact polygon, as
  tier 2 uses them): sticking (``st``) with its friction cone of half-angle atan μ, sliding
  (``dn``) with only its normal, in another colour;
* every robot as a rod along its actuator axis (pushers), a friction cone (transporters) or a
  pad (six-axis manipulators), ending at its contact point;
* when the configuration is closed, the forces of tier 2's certificate — the multipliers of the
  strictly interior balance the solver returned (one balancing solution, not the only one),
  scaled so that the object's weight mg is the length of the gravity arrow;
* gravity at the centre of mass, a small world triad, and the mode in canonical strings with its
  tier-2 verdict.

Two translations keep a picture readable without changing the configuration (tier 2's
generators live in the object frame, so a translation that keeps every contact point leaves them,
the verdict and the forces exactly as they are): an object without environment contact is
raised a little off the surface its pose came from, and every frame is slid towards the
environment's centre (the corner, the foot of the step) along the directions its contacts allow,
only while its contact formation and contact points stay the same — tier 2's witness poses sit
wherever the enumerator found them, sometimes metres apart, and a path strip shares one view.

Each frame's facts are kept on the figure as :class:`FrameInfo` records
(``fig.gclosure_frames``), e.g. for tests or captions.
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .contacts import Mode, label_key
from .errors import GClosureError
from .configuration import Configuration, Generator, as_mode, configuration
from .scene import clip_halfspace  # the convex-polygon clip the pose check uses

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.artist import Artist
    from matplotlib.figure import Figure
    from matplotlib.path import Path as MPath
    from mpl_toolkits.mplot3d.axes3d import Axes3D

    from .scene import Pose
    from .tier2 import Tier2

__all__ = ["counts_figure", "mode_figure", "path_figure", "save"]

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
_WEIGHT_LEN = 0.38      # length of the weight arrow mg, in object sizes L
_MAX_LEN = 1.1          # longest force arrow drawn, in L (longer ones are capped, text exact)
_CONE_LEN = 0.17        # friction cone height, in L


@dataclass(frozen=True)
class FrameInfo:
    """What one drawn frame shows (kept in ``Figure.gclosure_frames``, one per frame).

    When the configuration is closed, ``applied`` lists every force of the certificate as
    (contact — a PC string — or ``"gravity"``, world point, world force in units of the object's
    weight mg): they balance, in force and in torque; ``forces`` maps each contact to the
    magnitude of its resultant.  Both are empty otherwise.  ``force_arrows`` counts the arrows
    drawn from the closure multipliers, ``axis_arrows`` the robot axes drawn instead when there are
    no multipliers; ``lifted`` is how far (in object sizes L) an object without environment
    contact was raised for the picture, ``slid`` how far the frame was slid along its contacts
    (see the module docstring).  ``sample`` is the structured sample drawn, or None for a
    configuration the certified filter's search found.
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


# ============================================================================ configuration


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


def _view_box(t2: Tier2, cfgs: Sequence[Configuration]) -> tuple[FloatArray, FloatArray]:
    obj = t2.ms.sc.obj
    L = t2.L
    X = np.concatenate([_object_world(obj, c.pose) for c in cfgs])
    lo, hi = X.min(axis=0), X.max(axis=0)
    pad = 0.42 * L
    return lo - pad, hi + pad


def _align(t2: Tier2, cfgs: Sequence[Configuration]) -> None:
    """Slide each frame towards the environment's centre (the mean of its finite vertices, else
    the origin: the corner of the walls, the foot of the step), so the object is drawn near the
    features that matter and stays in view from frame to frame of a path — tier 2's witness
    poses sit wherever the enumerator found them, e.g. metres away along a wall.

    A frame moves only along directions its contacts allow (orthogonal to every contact normal;
    horizontally for the empty ECF), and only while its contact formation and its contact points
    in the object frame stay exactly the same (stopping a little short of a new contact): the
    configuration, hence the verdict and the forces, is unchanged."""
    from .scene import Pose, pose_cf
    from .wrenches import env_contacts

    ms = t2.ms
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


def _camera(t2: Tier2, lo: FloatArray, hi: FloatArray) -> tuple[float, float]:
    """(elevation, azimuth) in degrees: from the free side of the environment near the object
    (the mean outward normal of the surfaces in the view box), turned a little so two vertical
    faces of the object show."""
    acc = np.zeros(3)
    for S in t2.ms.sc.env.solids:
        surfaces, _ = _solid_pieces(S, lo, hi)
        for k, _P in surfaces:
            acc += S.A[k]
    h = acc[:2]
    if np.linalg.norm(h) < 0.2:
        return 26.0, -58.0
    az = math.degrees(math.atan2(h[1], h[0]))
    return 28.0, az - 22.0


def _view_dir(elev: float, azim: float) -> FloatArray:
    el, az = math.radians(elev), math.radians(azim)
    return np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])


class _Painter:
    """Draws one frame into a 3-D axes (computed_zorder off: layers environment < object <
    cones < arrows < labels, so nothing of the mode hides behind a translucent face)."""

    def __init__(self, ax: Axes3D, t2: Tier2, lo: FloatArray, hi: FloatArray, elev: float,
                 azim: float, robot_colour: dict[str, str], compact: bool) -> None:
        _, self.Poly = _mpl()
        self.ax, self.t2, self.lo, self.hi = ax, t2, lo, hi
        self.L = t2.L
        self.view = _view_dir(elev, azim)
        self.rc = robot_colour
        self.compact = compact
        self.force_arrows = 0
        self.placed: list[FloatArray] = []   # screen points of labels placed so far
        self.hull: MPath | None = None        # the object's screen outline
        self.scale2d = 1.0
        self.axis_arrows = 0
        self.cones = 0
        ax.computed_zorder = False
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(hi - lo), zoom=1.2 if compact else 1.0)
        ax.set_proj_type("persp", focal_length=0.6)
        ax.set_axis_off()

    # ------------------------------------------------------------------ primitives
    def poly(self, P, face, edge="none", alpha=1.0, lw=0.6, z=1.0) -> None:
        col = self.Poly([P], facecolor=face, edgecolor=edge, linewidths=lw, alpha=alpha)
        col.set_zorder(z)
        self.ax.add_collection3d(col)

    def line(self, P, colour, lw=1.0, z=2.0, alpha=1.0, ls="-") -> None:
        P = np.asarray(P)
        (ln,) = self.ax.plot(P[:, 0], P[:, 1], P[:, 2], color=colour, lw=lw, alpha=alpha,
                             ls=ls, solid_capstyle="round")
        ln.set_zorder(z)

    def arrow(self, p, v, colour, lw=1.6, z=6.0, head=0.22, alpha=1.0) -> None:
        n = float(np.linalg.norm(v))
        if n < 1e-12:
            return
        q = self.ax.quiver(p[0], p[1], p[2], v[0], v[1], v[2], color=colour, lw=lw,
                           arrow_length_ratio=min(0.45, head * self.L * 0.5 / n),
                           alpha=alpha, normalize=False)
        q.set_zorder(z)

    def text(self, p, s, colour="#333333", size=8, bold=False, z=9.0, alpha=1.0, **kw) -> None:
        t = self.ax.text(p[0], p[1], p[2], s, color=colour, fontsize=size,
                         fontweight="bold" if bold else "normal", ha="center", va="center",
                         alpha=alpha, **kw)
        t.set_zorder(z)

    def cone(self, apex, n, mu, colour, h=None, z=4.0) -> None:
        h = (h or _CONE_LEN) * self.L
        r = h * mu
        u, v = _plane_axes(n)
        th = np.linspace(0, 2 * np.pi, 19)
        rim = apex + h * n + r * (np.cos(th)[:, None] * u + np.sin(th)[:, None] * v)
        tris = [np.array([apex, rim[i], rim[i + 1]]) for i in range(len(th) - 1)]
        col = self.Poly(tris, facecolor=colour, edgecolor="none", alpha=0.22)
        col.set_zorder(z)
        self.ax.add_collection3d(col)
        self.line(rim, colour, lw=0.9, z=z + 0.1)
        for i in (0, 6, 12):
            self.line([apex, rim[i]], colour, lw=0.6, z=z + 0.1, alpha=0.8)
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
        """The candidate point best for a label: off the object, away from other labels,
        towards the viewer."""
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

    # ------------------------------------------------------------------ scene parts
    def environment(self, contact_feats: dict[str, str | None]) -> None:
        env = self.t2.ms.sc.env
        box = _box_halfspaces(self.lo, self.hi)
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
                name = f"{feat.label}  μ={feat.mu:g}"
                self.text(at, name, colour=_state_colour(st) if st else "#34495e",
                          size=7 if self.compact else 8, bold=bool(st))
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
                    self.text(at + 0.05 * self.L * np.array([0, 0, 1.0]), feat.label,
                              colour=_state_colour(st) if st else "#2c3e50",
                              size=7 if self.compact else 8, bold=bool(st))
                elif feat.kind == "vertex":
                    p = np.asarray(feat.point)
                    if (p >= self.lo).all() and (p <= self.hi).all():
                        st = contact_feats.get(feat.label)
                        self.ax.scatter(*p, color=_state_colour(st) if st else "#2c3e50", s=12)
                        self.text(p + 0.05 * self.L * np.array([0, 0, 1.0]), feat.label,
                                  size=7, bold=bool(st))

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
            self.text(o + 1.25 * d, name, colour="#777777", size=6)

    def obj(self, cfg: Configuration) -> None:
        obj = self.t2.ms.sc.obj
        R, t = cfg.pose.rotation, cfg.pose.translation
        X = _object_world(obj, cfg.pose)
        com = R @ obj.center_of_mass + t
        env_prim = {pc.obj: pc.state for pc in cfg.mode.ecf}
        rob_prim: dict[str, str] = {}
        for pc in cfg.mode.rcf:
            rob_prim.setdefault(pc.obj, pc.other)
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
        for ei, (a, b) in enumerate(obj.edge_vertices):
            lab = f"e{ei + 1}"
            if lab in env_prim:
                self.line(X[[a, b]], _state_colour(env_prim[lab]), lw=4.0, z=2.6)
            else:
                self.line(X[[a, b]], _OBJECT_EDGE, lw=0.9, z=2.5)
        for vi in range(len(obj.vertices)):
            lab = f"v{vi + 1}"
            if lab in env_prim:
                self.ax.scatter(*X[vi], color=_state_colour(env_prim[lab]), s=40, zorder=2.7,
                                depthshade=False)
        # labels: every face; edges and vertices only when they touch something
        size = 7 if self.compact else 8.5
        for lab, p in obj.primitives.items():
            touching = lab in env_prim or lab in rob_prim
            if p.kind != "face" and not touching:
                continue
            nrm = R @ obj.face_normals[sorted(p.faces)].mean(axis=0)
            nrm /= np.linalg.norm(nrm)
            at = R @ obj.position(lab) + t + 0.07 * self.L * nrm
            if lab in env_prim:
                colour = _state_colour(env_prim[lab])
            elif lab in rob_prim:
                colour = self.rc[rob_prim[lab]]
            else:
                colour = "#5a4a32"
            facing = float(nrm @ self.view) > -0.05
            if touching or facing:
                self.text(at, lab, colour=colour, size=size + (1 if touching else 0),
                          bold=touching)
            else:  # a face turned away: seen through the object, in brackets
                self.text(at, f"({lab})", colour=colour, size=size - 1, alpha=0.5)
        # centre of mass and gravity: the weight arrow is the force scale of the frame
        self.ax.scatter(*com, color=_GRAVITY, s=14, zorder=7, depthshade=False)
        g = np.array([0.0, 0.0, -_WEIGHT_LEN * self.L])
        self.arrow(com, g, _GRAVITY, lw=2.0, z=7.0)
        right = np.cross([0.0, 0.0, 1.0], self.view)
        right /= max(float(np.linalg.norm(right)), 1e-9)
        self.text(com + 0.75 * g + 0.13 * self.L * right, "mg", colour=_GRAVITY, size=size,
                  bold=True)

    def contacts(self, cfg: Configuration) -> list[tuple[str, FloatArray, FloatArray]]:
        """Draw the contacts and robots; returns the applied forces (contact or "gravity",
        world point, world force in units of mg) when the configuration is closed."""
        R, t = cfg.pose.rotation, cfg.pose.translation
        obj = self.t2.ms.sc.obj
        com = R @ obj.center_of_mass + t
        applied: list[tuple[str, FloatArray, FloatArray]] = []
        closed = cfg.verdict.status == "closed"
        byrobot: dict[str, list[Generator]] = {}
        for g in cfg.gens:
            p = com + R @ g.point
            d = R @ g.direction
            if g.source == "env":
                assert g.pc is not None  # an environment generator carries its PC
                col = _state_colour(g.pc.state)
                self.ax.scatter(*p, color=col, s=16, zorder=5, depthshade=False)
                if g.kind == "cone":
                    self.cone(p, d, g.mu, col)
                else:
                    self.arrow(p, 0.2 * self.L * d, col, lw=1.6, z=5.5, head=0.3)
                if g.force is not None:
                    applied.append((str(g.pc), p, R @ g.force))
                    self._force(p, R @ g.force, _darker(col), lw=1.4)
            elif g.source == "robot":
                assert g.robot is not None  # a robot generator carries its robot
                byrobot.setdefault(g.robot, []).append(g)
            elif g.source == "gravity" and g.force is not None:
                applied.append(("gravity", com, R @ g.force))
        for r, gs in byrobot.items():
            col = self.rc[r]
            model = cfg.robot_model[r]
            P = np.array([com + R @ g.point for g in gs])
            D = np.array([R @ g.direction for g in gs])
            centre = P.mean(axis=0)
            axis = D.mean(axis=0)
            axis /= np.linalg.norm(axis)
            # the robot: a rod outside the object ending at its contact (pad) centre, stopped
            # where it would enter an environment solid
            tail = centre - self._free_length(centre, -axis, 0.42 * self.L) * axis
            self.line([tail, centre - 0.015 * self.L * axis], col, lw=5.0, z=5.0, alpha=0.75)
            self.ax.scatter(*tail, color=col, s=30, marker="s", zorder=5.1, depthshade=False)
            pc = gs[0].pc
            assert pc is not None  # a robot generator carries its PC
            self.text(tail - 0.14 * self.L * axis, f"{r} {pc.state}", colour=col,
                      size=7.5 if self.compact else 9, bold=True)
            if model == "six-axis":
                pad = P[[0, 1, 3, 2]]
                self.poly(pad, col, edge=col, alpha=0.55, z=5.2)
            for g, p, d in zip(gs, P, D):
                if g.kind == "cone":
                    self.cone(p, d, g.mu, col, h=0.13 if model == "six-axis" else None)
            forces = [g.force for g in gs if g.force is not None]
            if closed and len(forces) == len(gs):
                for f, p in zip(forces, P):
                    applied.append((str(pc), p, R @ f))
                    self._force(p, R @ f, _darker(col), lw=2.4)
            else:  # no multipliers: the robot's axis (normal) at its contact (pad) centre
                self.arrow(centre, 0.26 * self.L * axis, col, lw=1.5, z=6.0, alpha=0.9)
                self.axis_arrows += 1
        return applied

    def _free_length(self, p: FloatArray, w: FloatArray, most: float) -> float:
        """How far the ray p + s w (s > 0) stays out of every environment solid, up to
        ``most`` (at least a short stub)."""
        best = most
        for S in self.t2.ms.sc.env.solids:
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

    def _force(self, p, f, colour, lw) -> None:
        n = float(np.linalg.norm(f))
        if n < 1e-9:
            return
        length = min(n * _WEIGHT_LEN, _MAX_LEN) * self.L
        self.arrow(p, f / n * length, colour, lw=lw, z=6.5)
        self.force_arrows += 1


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


def _robot_colours(t2: Tier2) -> dict[str, str]:
    labels = [r.label for r in t2.ms.sc.robots]
    return {lab: _ROBOT_COLOURS[i % len(_ROBOT_COLOURS)] for i, lab in enumerate(labels)}


def _robot_names(t2: Tier2) -> dict[str, str]:
    return {r.label: f"{r.type.name}, {r.type.role}" for r in t2.ms.sc.robots}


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


def _draw_frame(ax, t2: Tier2, cfg: Configuration, lo, hi, elev, azim, rc, compact) -> FrameInfo:
    pt = _Painter(ax, t2, lo, hi, elev, azim, rc, compact)
    feats = {pc.other: pc.state for pc in cfg.mode.ecf}
    X = _object_world(t2.ms.sc.obj, cfg.pose)
    pt.avoid(X)
    pt.triad(float(X[:, 2].min()))
    pt.environment(feats)
    pt.obj(cfg)
    applied = pt.contacts(cfg)
    forces: dict[str, FloatArray] = {}
    for key, _p, f in applied:
        forces[key] = forces.get(key, np.zeros(3)) + f
    env_pcs = [g.pc for g in cfg.gens if g.source == "env" and g.pc is not None]  # all of them
    return FrameInfo(
        mode=cfg.mode, status=cfg.verdict.status, margin=float(cfg.verdict.margin), sample=cfg.s,
        samples=cfg.samples, env_points=len(env_pcs),
        sticking_points=sum(1 for pc in env_pcs if pc.state == "st"),
        sliding_points=sum(1 for pc in env_pcs if pc.state != "st"),
        robots=tuple(sorted({pc.other for pc in cfg.mode.rcf}, key=label_key)),
        force_arrows=pt.force_arrows, axis_arrows=pt.axis_arrows, cones=pt.cones,
        forces={k: float(np.linalg.norm(v)) for k, v in forces.items()},
        applied=tuple((k, p.copy(), f.copy()) for k, p, f in applied),
        lifted=cfg.lifted,
        slid=0.0 if cfg.shift is None else float(np.linalg.norm(cfg.shift)) / t2.L)


def _legend_handles(closed: bool, has_dn: bool, has_st: bool, robots: Sequence[str], rc,
                    axes: bool = False, names: Mapping[str, str] | None = None):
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
        h.append(Line2D([], [], color="#444444", lw=2, marker=">", label="closure forces "
                        "(length: mg = gravity arrow)"))
    if axes:
        h.append(Line2D([], [], color="#444444", lw=1.2, marker=">", label="robot axis (no "
                        "closure: no forces)"))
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
    lo, hi = _view_box(t2, [cfg])
    elev, azim = _camera(t2, lo, hi)
    rc = _robot_colours(t2)
    fig = Figure(figsize=(10.0, 7.0))
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.0, 0.0, 0.66, 0.88), projection="3d")
    info = _draw_frame(ax, t2, cfg, lo, hi, elev, azim, rc, compact=False)
    sc = t2.ms.sc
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
        notes.append((f"drawn slid by {np.linalg.norm(cfg.shift) / t2.L:.2g} L towards the "
                      "environment's centre (contacts and their points unchanged)", "#555555"))
    if not cfg.posed:
        notes.append(("no configuration of this ECF in tier 2: the object is drawn at rest",
                      "#9a6700"))
    for text, colour in notes:
        wrapped = textwrap.wrap(text, 52)
        fig.text(0.665, y, "\n".join(wrapped), fontsize=8, va="top", color=colour)
        y -= 0.028 * len(wrapped) + 0.015
    handles = _legend_handles(bool(info.force_arrows), info.sliding_points > 0,
                              info.sticking_points > 0, info.robots, rc,
                              bool(info.axis_arrows), _robot_names(t2))
    fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.655, max(y, 0.33)),
               fontsize=8.5, frameon=False)
    fig.text(0.665, 0.02, f"object size L = {t2.L:g}; faces turned away in (brackets)",
             fontsize=7, color="#666666")
    fig.gclosure_frames = [info]
    return fig


def path_figure(t2: Tier2, path: Sequence[Mode | Mapping[str, Any]],
                costs: Sequence[int] | None = None, rules: Sequence[str] | None = None
                ) -> Figure:
    """A manipulation path as a strip of mode frames, like the paper's Tables 2 and 4.

    One 3-D subplot per step, labelled ``s1, s2, …, sG`` with the step's cost and rule, the same
    view box and camera in every frame; more than five steps wrap onto several rows.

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
    Figure, _ = _mpl()
    from matplotlib.backends.backend_agg import FigureCanvasAgg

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
    lo, hi = _view_box(t2, cfgs)
    elev, azim = _camera(t2, lo, hi)
    rc = _robot_colours(t2)
    n = len(modes)
    rows = 1 if n <= 5 else math.ceil(n / 5)
    cols = math.ceil(n / rows)
    fw, fh = 4.0, 3.7
    fig = Figure(figsize=(fw * cols, fh * rows + 1.0))
    FigureCanvasAgg(fig)
    top = 1.0 - 0.75 / (fh * rows + 1.0)
    bottom = 0.55 / (fh * rows + 1.0)
    infos = []
    for i, (m, cfg) in enumerate(zip(modes, cfgs)):
        r, k = divmod(i, cols)
        h = (top - bottom) / rows
        ax = fig.add_axes((k / cols, top - (r + 1) * h, 1.0 / cols, h * 0.80), projection="3d")
        infos.append(_draw_frame(ax, t2, cfg, lo, hi, elev, azim, rc, compact=True))
        name = "sG" if i == n - 1 and n > 1 else f"s{i + 1}"
        bits = [name]
        if costs is not None and i > 0:
            bits.append(f"cost {costs[i]}")
        if rules is not None and rules[i]:
            bits.append(f"rule {rules[i]}")
        head = " · ".join(bits)
        st = {"closed": "closed", "not-closed": "not closed", "undetermined": "undetermined"}[
            cfg.verdict.status]
        body = "\n".join(textwrap.wrap("E " + str(m.ecf), 34, break_on_hyphens=False)
                         + textwrap.wrap("R " + str(m.rcf), 34, break_on_hyphens=False))
        x0 = (k + 0.5) / cols
        y0 = top - r * h
        fig.text(x0, y0 - 0.005, head, ha="center", va="top", fontsize=10.5, fontweight="bold")
        fig.text(x0, y0 - 0.005 - 0.22 / (fh * rows + 1.0), body + f"\ntier 2: {st}",
                 ha="center", va="top", fontsize=7.5, family="DejaVu Sans Mono",
                 color={"closed": "#1a4d2e", "not-closed": "#8a1c12"}.get(cfg.verdict.status,
                                                                          "#6b4f00"))
        ax.set_zorder(-1)  # the captions stay on top of the 3-D axes
    total = sum(costs[1:]) if costs is not None else None
    sc = t2.ms.sc
    fig.suptitle(f"{sc.name}: {n}-mode path" + (f", total cost {total}" if total is not None
                                                 else ""),
                 fontsize=12, fontweight="bold", x=0.01, ha="left", y=0.995)
    handles = _legend_handles(any(i.force_arrows for i in infos),
                              any(i.sliding_points for i in infos),
                              any(i.sticking_points for i in infos),
                              sorted({r for i in infos for r in i.robots}, key=label_key), rc,
                              any(i.axis_arrows for i in infos), _robot_names(t2))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(handles), 4), fontsize=7.5,
               frameon=False, bbox_to_anchor=(0.5, 0.0))
    fig.gclosure_frames = infos
    return fig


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
