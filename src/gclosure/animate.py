"""Animations of plans: the object moving through a plan's configurations with its robots and
their forces, as an animated GIF (Pillow, through ``matplotlib.animation.PillowWriter``) and an
MP4 where ffmpeg is present (docs/plans.md).

Drawn from a plan document (:mod:`gclosure.plans`: ``DIR/plans/path-K.json``) and its scenario
only, with the painter of :mod:`gclosure.render` (matplotlib's Agg canvas, never pyplot).

**Keyframes** (:func:`keyframes`) are the configurations the plan gives, in order: each step's,
and between steps ``i`` and ``i + 1`` the linking configuration of a verified transition on
either side (``from_mode``: the object held in step ``i``'s mode, ``to_mode``: in step
``i + 1``'s).  A keyframe the same as the one before it (pose, contact points and forces within
10⁻⁹) is not repeated; of the two, the step stays.  At a keyframe a frame shows everything of
the plan: the contacts with their points and friction cones, the forces in newtons (one scale:
the weight mg is the gravity arrow; longer than 1.1 L capped and marked), each robot with its
force.

**Moves** between consecutive keyframes are drawn with ``between`` in-between frames: the
rotation interpolated by :class:`scipy.spatial.transform.Slerp`, the position linearly — the
position of the *pivot*: the object points in contact with one environment feature at both
ends, the smallest such set (the edge the object tilts on); the centre of mass when nothing
stays in contact.  When the pivot is an object edge on the same face at both ends, the rotation
is a turn about the face's normal (bringing the edge to its final direction) followed by the
tilt about the edge, each by Slerp, so the edge stays on the face and a tilt turns about its
edge instead of cutting through the floor.  A robot
at both ends moves its contact point linearly on the object, one arriving comes in along its axis
from 0.35 L away, one leaving backs off the same way.  In-between frames draw the object and
its robots only: the plan has no forces there, so none are drawn.

Frames: every step keyframe is held ``hold[0]`` frames, every linking keyframe ``hold[1]``, and
each move has ``between`` frames, so an animation of K keyframes, S of them steps, has
``hold[0]·S + hold[1]·(K − S) + between·(K − 1)`` frames; when that is more than
``max_frames``, ``between`` is lowered (to 1 at least), then the holds.  A timeline under the
picture marks the steps and the frame's place; no two frames are the same picture (so the GIF
has exactly that many frames).  The same plan gives the same frames, hence the same file.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .errors import GClosureError

if TYPE_CHECKING:  # pragma: no cover - typing only
    from .model import Scenario

__all__ = ["Animation", "Frame", "Keyframe", "RobotPlace", "ffmpeg_available", "frames",
           "keyframes", "plan_animation"]

FloatArray = NDArray[np.float64]

#: frames per second of the files
FPS = 8
#: in-between frames per move
BETWEEN = 4
#: frames a step keyframe and a linking keyframe are held
HOLD = (3, 1)
#: the most frames an animation has (``between`` and the holds are lowered to fit)
MAX_FRAMES = 120
#: figure size (inches) and pixels per inch of the files
SIZE = (6.5, 5.0)
DPI = 72
#: how far (in object sizes L) an arriving robot starts, a leaving one ends
APPROACH = 0.35


@dataclass(frozen=True)
class Keyframe:
    """A configuration of the plan the animation passes through: a step's (``kind`` ``"step"``)
    or a transition's linking configuration in the mode of step ``step`` (``"link"``, named
    e.g. ``"s3→s4 in s3"``, ``rule`` the transition's); ``entry`` is the plan's dict of it
    (``object``, ``contacts``, ``forces``, ``mode``)."""

    name: str
    kind: str
    step: int
    entry: Mapping[str, Any] = field(compare=False, repr=False)
    rule: str = ""


@dataclass(frozen=True)
class RobotPlace:
    """Where a robot is in a frame, world frame: its contact (pad) centre, the points of its
    generators and its axis into the object; it draws as its contact of keyframe ``keyframe``
    (model, primitive, state)."""

    label: str
    keyframe: int
    centre: FloatArray
    points: FloatArray
    axis: FloatArray


@dataclass(frozen=True)
class Frame:
    """One frame: at keyframe ``keyframe`` (``s`` 0), or ``s`` of the way (0 < s < 1) through
    the move from keyframe ``move[0]`` to ``move[1]``; the object's centre of mass ``position``
    (world, m) and ``quaternion`` (w, x, y, z) there, the robots, and the caption drawn."""

    index: int
    keyframe: int | None
    move: tuple[int, int] | None
    s: float
    position: FloatArray
    quaternion: FloatArray
    caption: str
    robots: tuple[RobotPlace, ...] = ()


@dataclass
class Animation:
    """What :func:`plan_animation` wrote: the GIF, the MP4 (None when not written, ``note``
    says why), the keyframes and frames, and the frame rate."""

    gif: Path
    mp4: Path | None
    keyframes: list[Keyframe]
    frames: list[Frame]
    fps: int
    note: str | None = None


def ffmpeg_available() -> bool:
    """Whether matplotlib finds an ffmpeg to write MP4 files with."""
    from matplotlib import animation

    return bool(animation.writers.is_available("ffmpeg"))


def _names(n: int) -> list[str]:
    return ["sG" if i == n - 1 and n > 1 else f"s{i + 1}" for i in range(n)]


def _same(a: Mapping[str, Any], b: Mapping[str, Any], weight: float) -> bool:
    """Two configurations of a plan that draw the same: pose, contacts, points and forces."""
    def close(x: Any, y: Any, tol: float) -> bool:
        if x is None or y is None:
            return x is None and y is None
        return bool(np.allclose(np.asarray(x, float), np.asarray(y, float), atol=tol, rtol=0))

    oa, ob = a["object"], b["object"]
    if not (close(oa["position"], ob["position"], 1e-9)
            and close(oa["quaternion"], ob["quaternion"], 1e-9)):
        return False
    ca, cb = a["contacts"], b["contacts"]
    if len(ca) != len(cb):
        return False
    for x, y in zip(ca, cb):
        if (x["kind"], x["feature"], x["primitive"], x["state"]) != \
                (y["kind"], y["feature"], y["primitive"], y["state"]):
            return False
        if len(x["points"]) != len(y["points"]):
            return False
        for p, q in zip(x["points"], y["points"]):
            if not (close(p["point"], q["point"], 1e-9)
                    and close(p.get("force"), q.get("force"), 1e-9 * weight)):
                return False
    return True


def keyframes(doc: Mapping[str, Any]) -> list[Keyframe]:
    """The configurations a plan's animation passes through, in order (the module docstring):
    every step's, and the linking configurations of its verified transitions, each once."""
    from .plans import FORMAT

    if not isinstance(doc, Mapping) or doc.get("format") != FORMAT:
        raise GClosureError(f"not a gclosure plan (no 'format': '{FORMAT}')")
    steps = doc.get("steps")
    if not isinstance(steps, list) or not steps:
        raise GClosureError("the plan has no steps")
    weight = float(doc.get("weight") or 1.0)
    names = _names(len(steps))
    links: dict[int, Mapping[str, Any]] = {}
    for tr in doc.get("transitions") or []:
        if isinstance(tr, Mapping) and tr.get("verified"):
            links[int(tr["from"])] = tr
    out: list[Keyframe] = []

    def add(k: Keyframe) -> None:
        try:
            same = bool(out) and _same(out[-1].entry, k.entry, weight)
        except (KeyError, TypeError, ValueError) as exc:
            raise GClosureError(f"{k.name} of the plan is malformed ({type(exc).__name__}: "
                                f"{exc})") from None
        if not same:
            out.append(k)
        elif k.kind == "step":  # the step stays, not the link it is the same as
            out[-1] = k

    for i, st in enumerate(steps):
        add(Keyframe(names[i], "step", i, st))
        tr = links.get(i)
        if tr is None or i + 1 >= len(steps):
            continue
        rule = tr.get("rule") or ""
        for side, j in (("from_mode", i), ("to_mode", i + 1)):
            if isinstance(tr.get(side), Mapping):
                add(Keyframe(f"{names[i]}→{names[i + 1]} in {names[j]}", "link", j, tr[side],
                             str(rule)))
    return out


def _schedule(keys: Sequence[Keyframe], between: int, hold: tuple[int, int],
              max_frames: int) -> tuple[int, tuple[int, int]]:
    """``between`` and ``hold`` lowered until the frames fit ``max_frames`` (or are least)."""
    K = len(keys)
    S = sum(1 for k in keys if k.kind == "step")

    def total(b: int, h: tuple[int, int]) -> int:
        return h[0] * S + h[1] * (K - S) + b * (K - 1)

    for h in (hold, (1, 1)):
        b = between
        while b > 1 and total(b, h) > max_frames:
            b -= 1
        if total(b, h) <= max_frames:
            return b, h
    return 1, (1, 1)


def _pose(entry: Mapping[str, Any]) -> tuple[FloatArray, Any]:
    from scipy.spatial.transform import Rotation

    o = entry["object"]
    return (np.asarray(o["position"], float),
            Rotation.from_quat(np.asarray(o["quaternion"], float), scalar_first=True))


def _quaternion(R: Any) -> FloatArray:
    q = np.asarray(R.as_quat(scalar_first=True), float)
    return -q if q[0] < 0 else q


class _Move:
    """The motion between two keyframes: the pivot (the object points in contact with one
    environment feature at both ends, the smallest such set; else the centre of mass) moves
    linearly, and the rotation is interpolated by Slerp — about that edge when the pivot is an
    edge on the same face at both ends: first a turn about the face's normal bringing the edge
    to its final direction, then the tilt about the edge, each by Slerp, so the edge stays on
    the face throughout."""

    def __init__(self, sc: Scenario, a: Mapping[str, Any], b: Mapping[str, Any]) -> None:
        from scipy.spatial.transform import Rotation, Slerp

        self.ca, self.Ra = _pose(a)
        self.cb, self.Rb = _pose(b)
        obj = sc.obj
        shared: list[tuple[list[int], FloatArray, FloatArray]] = []
        env_b = {c["feature"]: c for c in b["contacts"] if c["kind"] == "environment"}
        for c in a["contacts"]:
            if c["kind"] == "environment" and c["feature"] in env_b:
                d = env_b[c["feature"]]
                common = (set(obj.primitive(c["primitive"]).vertices)
                          & set(obj.primitive(d["primitive"]).vertices))
                if common:
                    shared.append((sorted(common), np.asarray(c["normal"], float),
                                   np.asarray(d["normal"], float)))
        self.edge = None
        if shared:  # the smallest shared set: the edge (vertex) the object turns about
            verts, na, nb = min(shared, key=lambda x: (len(x[0]), x[0]))
            self.r = obj.vertices[verts].mean(axis=0) - obj.center_of_mass
            if len(verts) == 2 and np.allclose(na, nb, atol=1e-9):
                u = obj.vertices[verts[1]] - obj.vertices[verts[0]]
                ua, ub = self.Ra.apply(u), self.Rb.apply(u)
                n = na / np.linalg.norm(na)
                phi = math.atan2(float(n @ np.cross(ua, ub)), float(ua @ ub))
                turn = Rotation.from_rotvec(phi * n)
                tilt = turn.inv() * self.Rb * self.Ra.inv()  # a rotation about ua
                one = Rotation.identity()
                self.edge = (Slerp([0.0, 1.0], Rotation.concatenate([one, turn])),
                             Slerp([0.0, 1.0], Rotation.concatenate([one, tilt])))
        else:
            self.r = np.zeros(3)
        self.slerp = Slerp([0.0, 1.0], Rotation.concatenate([self.Ra, self.Rb]))
        self.pa = self.ca + self.Ra.apply(self.r)
        self.pb = self.cb + self.Rb.apply(self.r)

    def at(self, s: float) -> tuple[FloatArray, Any]:
        """The centre of mass and rotation ``s`` of the way."""
        if self.edge is not None:
            turn, tilt = self.edge
            R = turn([s])[0] * tilt([s])[0] * self.Ra
        else:
            R = self.slerp([s])[0]
        p = (1.0 - s) * self.pa + s * self.pb
        return p - R.apply(self.r), R


def frames(doc: Mapping[str, Any], scenario: Scenario, between: int = BETWEEN,
           hold: tuple[int, int] = HOLD, max_frames: int = MAX_FRAMES) -> list[Frame]:
    """The frames of a plan's animation, without drawing them (the module docstring)."""
    keys = keyframes(doc)
    _check(doc, scenario, between, hold, max_frames)
    return _frames(doc, scenario, keys, between, hold, max_frames)


def _check(doc: Mapping[str, Any], sc: Scenario, between: int, hold: tuple[int, int],
           max_frames: int) -> None:
    from .render import plan_steps

    plan_steps(doc, sc)
    for name, v in (("between", between), ("max_frames", max_frames), ("hold", hold[0]),
                    ("hold", hold[1])):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise GClosureError(f"animation: {name} must be a positive integer, got {v!r}")


def _frames(doc: Mapping[str, Any], sc: Scenario, keys: Sequence[Keyframe], between: int,
            hold: tuple[int, int], max_frames: int) -> list[Frame]:
    between, hold = _schedule(keys, between, hold, max_frames)
    out: list[Frame] = []
    n = len(doc["steps"])
    L = float(sc.obj.scale)
    for k, key in enumerate(keys):
        com, R = _pose(key.entry)
        robots = tuple(_place(k, c) for c in key.entry["contacts"] if c["kind"] == "robot")
        for _ in range(hold[0] if key.kind == "step" else hold[1]):
            out.append(Frame(len(out), k, None, 0.0, com, _quaternion(R), _caption(key, n),
                             robots))
        if k + 1 == len(keys):
            break
        move = _Move(sc, key.entry, keys[k + 1].entry)
        text = (f"moving {key.name} → {keys[k + 1].name}: the pose interpolated\n(the plan "
                "gives the forces at its configurations only)")
        for j in range(1, between + 1):
            s = j / (between + 1)
            c, Rs = move.at(s)
            out.append(Frame(len(out), None, (k, k + 1), s, c, _quaternion(Rs), text,
                             _robots_between(k, key.entry, keys[k + 1].entry, s, c, Rs, L)))
    return out


def _caption(key: Keyframe, n: int) -> str:
    e = key.entry
    mode = e.get("mode") or {}
    ecf = "{" + ", ".join(mode.get("ecf", [])) + "}" if mode.get("ecf") else "∅"
    rcf = "{" + ", ".join(mode.get("rcf", [])) + "}" if mode.get("rcf") else "∅"
    f = e.get("forces") or {}
    if f.get("status") == "balanced":
        from .render import format_force

        force = (f"largest robot force {format_force(float(f['largest_robot_force']), 'N')}"
                 if mode.get("rcf") else "held by the environment")
    else:
        force = f"forces: {f.get('status', 'unknown')}"
    head = key.name if key.kind == "step" else (
        f"{key.name.split(' ')[0]} ({key.rule}): linking configuration, in the mode of "
        f"{key.name.split(' ')[-1]}")
    return f"{head} · ECF {ecf} · RCF {rcf}\n{force}"


# ---------------------------------------------------------------------------- drawing


def _local(R: Any, com: FloatArray, p: Any) -> FloatArray:
    return np.asarray(R.inv().apply(np.asarray(p, float) - com), float)


def _place(k: int, c: Mapping[str, Any]) -> RobotPlace:
    """A robot contact of keyframe ``k`` where the plan puts it; its axis: a pusher's actuator
    axis, else the primitive's inward normal."""
    axis = np.asarray(c.get("axis") or c["normal"], float)
    return RobotPlace(c["feature"], k, np.asarray(c["point"], float),
                      np.array([p["point"] for p in c["points"]], float).reshape(-1, 3),
                      axis / np.linalg.norm(axis))


def _robots_between(k: int, a: Mapping[str, Any], b: Mapping[str, Any], s: float,
                    com: FloatArray, R: Any, L: float) -> tuple[RobotPlace, ...]:
    """The robots ``s`` of the way from keyframe ``k`` (``a``) to the next (``b``), the object
    at (``com``, ``R``): a robot on the same primitive at both ends slides its contact point on
    the object linearly; one only at the start backs off along its axis, one only at the end
    comes in along it (each over half the move when the robot changes primitive)."""
    ca, Ra = _pose(a)
    cb, Rb = _pose(b)
    ra = {c["feature"]: c for c in a["contacts"] if c["kind"] == "robot"}
    rb = {c["feature"]: c for c in b["contacts"] if c["kind"] == "robot"}
    out = []
    for lab in sorted(set(ra) | set(rb)):
        x, y = ra.get(lab), rb.get(lab)
        if x is not None and y is not None and x["primitive"] == y["primitive"] \
                and len(x["points"]) == len(y["points"]):
            pa, pb = _place(k, x), _place(k + 1, y)
            axis = (1 - s) * Ra.inv().apply(pa.axis) + s * Rb.inv().apply(pb.axis)
            local = [(1 - s) * _local(Ra, ca, u) + s * _local(Rb, cb, v)
                     for u, v in zip([pa.centre, *pa.points], [pb.centre, *pb.points])]
            W = com + R.apply(np.array(local))
            out.append(RobotPlace(lab, k if s < 0.5 else k + 1, W[0], W[1:],
                                  R.apply(axis / np.linalg.norm(axis))))
            continue
        both = x is not None and y is not None
        if x is not None and (not both or s < 0.5):
            out.append(_away(_place(k, x), Ra, ca, R, com, 2 * s if both else s, L))
        if y is not None and (not both or s >= 0.5):
            out.append(_away(_place(k + 1, y), Rb, cb, R, com, 2 * (1 - s) if both else 1 - s,
                             L))
    return tuple(out)


def _away(p: RobotPlace, R0: Any, c0: FloatArray, R: Any, com: FloatArray, f: float, L: float
          ) -> RobotPlace:
    """Robot ``p`` of a keyframe posed (R0, c0), carried with the object to (R, com) and backed
    off its contact by ``f`` APPROACH L along its axis."""
    axis = R.apply(R0.inv().apply(p.axis))
    back = f * APPROACH * L * axis
    local = np.array([_local(R0, c0, u) for u in [p.centre, *p.points]])
    W = com + R.apply(local) - back
    return RobotPlace(p.label, p.keyframe, W[0], W[1:], axis)


def plan_animation(doc: Mapping[str, Any], scenario: Scenario, path: str | Path,
                   fps: int = FPS, between: int = BETWEEN, hold: tuple[int, int] = HOLD,
                   max_frames: int = MAX_FRAMES, dpi: int = DPI, mp4: bool | None = None
                   ) -> Animation:
    """Write the animation of a plan: ``path`` (a GIF) and, when ``mp4`` is true or None and
    ffmpeg is available, the MP4 next to it (same name, ``.mp4``).

    Parameters
    ----------
    doc : mapping
        A plan document (``DIR/plans/path-K.json`` read with :func:`json.load`).
    scenario : Scenario
        Its scenario (``doc["scenario"]`` must be its name).
    path : str or Path
        The GIF to write; missing parent directories are created.
    fps, between, hold, max_frames : int
        Frames per second; in-between frames per move; frames a step and a linking keyframe
        are held; the most frames (the module docstring).
    dpi : int
        Pixels per inch of the files (the figure is ``SIZE`` inches).
    mp4 : bool, optional
        None: write the MP4 when ffmpeg is available; True: require it; False: no MP4.

    Returns
    -------
    Animation
        The files written, the keyframes and frames, and why no MP4 was written (``note``).

    Raises
    ------
    GClosureError
        When ``doc`` is not a plan of ``scenario``, a setting is not a positive integer, the
        file cannot be written, or ``mp4`` is True and ffmpeg is absent.

    Examples
    --------
    >>> doc = json.load(open("results/plans/path-1.json"))  # doctest: +SKIP
    >>> plan_animation(doc, load_scenario(doc["scenario"]), "path-1.gif").frames[-1]  # doctest: +SKIP
    """
    from matplotlib.animation import FFMpegWriter, PillowWriter

    from .render import AnimationCanvas

    sc = scenario
    keys = keyframes(doc)
    _check(doc, sc, between, hold, max_frames)
    for name, v in (("fps", fps), ("dpi", dpi)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise GClosureError(f"animation: {name} must be a positive integer, got {v!r}")
    plan = _frames(doc, sc, keys, between, hold, max_frames)
    canvas = AnimationCanvas(doc, sc, keys, plan, SIZE, dpi)
    note = None
    want_mp4 = mp4 is not False
    if want_mp4 and not ffmpeg_available():
        if mp4:
            raise GClosureError("animation: an MP4 needs ffmpeg, which matplotlib does not find")
        want_mp4, note = False, "ffmpeg is not available"
    gif = Path(path)
    movie = gif.with_suffix(".mp4") if want_mp4 else None
    try:
        gif.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise GClosureError(f"{gif.parent}: cannot create the directory ({exc.strerror})") \
            from None
    writers: list[Any] = [PillowWriter(fps=fps)]
    outputs: list[Path] = [gif]
    if movie is not None:
        writers.append(FFMpegWriter(fps=fps))
        outputs.append(movie)
    try:
        with contextlib.ExitStack() as stack:
            for w, out in zip(writers, outputs):
                stack.enter_context(w.saving(canvas.fig, str(out), dpi))
            for fr in plan:
                canvas.show(fr)
                for w in writers:
                    w.grab_frame()
    except OSError as exc:
        raise GClosureError(f"{gif}: cannot write the animation ({exc})") from None
    return Animation(gif, movie, list(keys), plan, int(fps), note)

