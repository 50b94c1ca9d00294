"""A mode at one tier-2 configuration, with every generator tagged by the contact it comes from.

:func:`configuration` gives the configuration tier 2 decided a mode at — with the certified
filter the one :meth:`~gclosure.tier2.Tier2.decide` found (or structured sample 0 when it found
none), with the sampled filter the first closed sample (else sample 0), or a sample asked for —
as a :class:`Configuration`: the object pose and every generator (friction cone or ray, object
frame, centre of mass at the origin) with its source: an environment principal contact, a robot
(its label), or gravity.  What figures draw (:mod:`gclosure.render`) and plans are built from
(:mod:`gclosure.plans`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from .contacts import PC, Mode, label_key, parse_cf
from .errors import GClosureError

if TYPE_CHECKING:
    from .scene import Pose
    from .tier2 import Tier2, Verdict

__all__ = ["Configuration", "Generator", "as_mode", "configuration", "robot_slots"]

FloatArray = NDArray[np.float64]


@dataclass
class Generator:
    """One tier-2 generator with where it comes from (object frame, centre of mass at 0)."""

    kind: str                 # "cone" | "ray"
    point: FloatArray
    direction: FloatArray     # cone: the normal; ray: its unit direction
    mu: float
    source: str               # "env" | "gravity" | "robot"
    pc: PC | None = None
    robot: str | None = None
    force: FloatArray | None = None   # object frame, in units of the weight (closed only)


@dataclass
class Configuration:
    mode: Mode
    e: int
    c: int
    s: int | None             # the structured sample drawn; None: found by the certified filter
    samples: int
    pose: Pose
    posed: bool               # False when tier 2 has no pose for this ECF (drawn at rest)
    verdict: Verdict
    gens: list[Generator]
    robot_model: dict[str, str]
    lifted: float = 0.0       # raised by this many L for the picture (empty ECF only)
    shift: FloatArray | None = None   # slid by this for the picture (contacts unchanged)
    found: str | None = None  # certified filter: how the drawn configuration was found (s None)
    #: per robot label: (contact point, inward normal, actuator axis or None), object frame
    placements: dict[str, tuple[FloatArray, FloatArray, FloatArray | None]] = field(
        default_factory=dict)


def robot_slots(ms: Any, rcf: Any, c: int) -> list[tuple[PC, Any, int]]:
    """The robots of a labelled RCF in the order tier 2 builds their generators: the slots of
    class ``c`` in class order, and robot j of a slot the j-th of its labelled robots in natural
    order — each as (PC, slot, j)."""
    sc = ms.sc
    cls = ms.robots.classes[c]
    tindex = {rt.name: i for i, rt in enumerate(sc.robot_types)}
    on_slot: dict[tuple[int, str, str], list[PC]] = {}
    for pc in rcf:
        rt = sc.robot(pc.other).type
        on_slot.setdefault((tindex[rt.name], pc.obj, pc.state or ""), []).append(pc)
    for v in on_slot.values():
        v.sort(key=lambda q: label_key(q.other))
    out = []
    for slot, k in cls.counts:
        pcs = on_slot.get((slot.type, slot.prim, slot.state), [])
        if len(pcs) != k:
            raise GClosureError(f"{rcf} does not match its robot class {cls}")
        out += [(pc, slot, j) for j, pc in enumerate(pcs)]
    return out


def as_mode(mode: Any) -> Mode:
    if isinstance(mode, Mode):
        return mode
    if isinstance(mode, Mapping) and "ecf" in mode and "rcf" in mode:
        return Mode(parse_cf(mode["ecf"], "ecf"), parse_cf(mode["rcf"], "rcf"))
    raise GClosureError(f"{mode!r} is not a mode (expected a Mode or a report step "
                        "with 'ecf' and 'rcf')")


def configuration(t2: Tier2, mode: Mode, sample: int | None) -> Configuration:
    """The configuration tier 2 decided ``mode`` at — with the certified filter the one
    :meth:`~gclosure.tier2.Tier2.decide` found (or structured sample 0 when it found none),
    with the sampled filter the first closed sample (else sample 0), or the sample asked for —
    every generator read from the configuration's sources and tagged with its contact, and
    (when closed) the forces of the closure verdict."""
    from .closure import Generators, Status, Verdict, closure
    from .scene import Pose
    from .wrenches import tangents

    mg, ms = t2.mg, t2.ms
    sc = ms.sc
    e, c = mg.locate(mode)  # LabelError (a GClosureError) when it is not a mode of the graph
    K = t2.st.samples
    conf = None
    found = None
    if sample is None:
        if t2.st.filter == "certified":
            mv = t2.decide(e, c)
            if mv.config is not None:
                conf, verdict, found = mv.config, mv.verdict, mv.reason
                s = None
            else:
                verdict, s = Verdict(mv.status, 0.0, mv.reason), 0
        else:
            verdict, used = t2.check(e, c)
            s = used - 1 if verdict.status == "closed" else 0
    else:
        if isinstance(sample, bool) or not isinstance(sample, (int, np.integer)) \
                or not 0 <= int(sample) < K:
            raise GClosureError(f"sample must be an integer in 0..{K - 1} (tier 2 draws "
                                f"{K} configurations per mode), got {sample!r}")
        s = int(sample)
        verdict = None
    if conf is None:
        assert s is not None  # s is None only with the configuration the certified filter found
        conf = t2.sample_configuration(e, c, s)
        if verdict is None:
            verdict = (Verdict(Status.UNDETERMINED, 0.0, "no configuration of this ECF")
                       if conf is None
                       else closure(conf["generators"], t2.st.method, t2.st.pyramid))
    assert verdict is not None  # a found configuration comes with its verdict
    L = t2.L
    obj = sc.obj
    posed = conf is not None
    if conf is not None:
        pose = conf["pose"]
        sources = list(conf["sources"])
    else:  # no witness at all (tier 2 calls this undetermined): the object at rest above z = 0
        assert s is not None  # the sample that has no configuration
        low = float((obj.vertices - obj.center_of_mass)[:, 2].min())
        pose = Pose.of(np.eye(3), np.array([0.0, 0.0, 0.5 * L - low]) - obj.center_of_mass)
        sources = [("gravity", np.zeros(3), pose.rotation.T @ np.array([0.0, 0.0, -1.0]), 0.0,
                    "ray")]
        for slot, k in ms.robots.classes[c].counts:
            for j in range(k):
                sources += [(f"robot {slot.prim}", *x) for x in t2.robot_sources(slot, j, s)]
    lifted = 0.0
    if posed and not mode.ecf:
        pose, lifted = _lift(ms.ctx, pose, L)

    # which robot each robot source belongs to (a six-axis pad has four sources)
    owners: list[PC] = []
    model: dict[str, str] = {}
    for pc, slot, _ in robot_slots(ms, mode.rcf, c):
        rt = sc.robot_types[slot.type]
        model[pc.other] = rt.model
        owners += [pc] * (4 if rt.model == "six-axis" else 1)
    env_pc = {str(pc): pc for pc in mode.ecf}

    cones: list[Generator] = []
    rays: list[Generator] = []
    mine = Generators()
    robot_i = 0
    for label, p, d, mu, kind in sources:
        p = np.asarray(p, float)
        d = np.asarray(d, float) / np.linalg.norm(d)
        if label == "gravity":
            g = Generator("ray", p, d, 0.0, "gravity")
        elif label.startswith("robot "):
            if robot_i >= len(owners):
                raise GClosureError(f"the robot generators of {mode} do not match its "
                                    "robot class")
            pc = owners[robot_i]
            robot_i += 1
            g = Generator(kind, p, d, float(mu) if kind == "cone" else 0.0, "robot", pc, pc.other)
        else:
            g = Generator(kind, p, d, float(mu) if kind == "cone" else 0.0, "env", env_pc[label])
        if kind == "cone":
            mine.add_cone(p, d, float(mu), L)
            cones.append(g)
        else:
            mine.add_ray(p, d, L)
            rays.append(g)
    if robot_i != len(owners) or (conf is not None and (
            mine.matrix().shape != conf["generators"].matrix().shape
            or not np.allclose(mine.matrix(), conf["generators"].matrix(), atol=1e-9))):
        raise GClosureError(f"the generators of {mode} do not match their sources")
    # the closure program's multipliers: every cone (3 each), then every ray, in source order
    lam = verdict.multipliers if verdict.status == "closed" else None
    if lam is not None and len(lam) == 3 * len(cones) + len(rays):
        nc = len(cones)
        gi = next(i for i, g in enumerate(rays) if g.source == "gravity")
        g_lam = float(lam[3 * nc + gi])
        if g_lam > 0:
            for i, g in enumerate(cones):
                t1, t2v = tangents(g.direction)
                f = lam[3 * i] * g.direction + lam[3 * i + 1] * t1 + lam[3 * i + 2] * t2v
                g.force = f / g_lam
            for j, g in enumerate(rays):
                g.force = lam[3 * nc + j] * g.direction / g_lam
    placements: dict[str, tuple[FloatArray, FloatArray, FloatArray | None]] = {}
    placed = conf.get("robots") if conf is not None else None
    if placed is not None:
        robots = list(dict.fromkeys(pc.other for pc in owners))  # one per robot, class order
        if len(placed) != len(robots):
            raise GClosureError(f"the robot placements of {mode} do not match its robot class")
        for lab, (_, p, n, a) in zip(robots, placed):
            placements[lab] = (np.asarray(p, float), np.asarray(n, float),
                               None if a is None else np.asarray(a, float))
    return Configuration(mode, e, c, s, K, pose, posed, verdict, cones + rays, model, lifted,
                         found=found, placements=placements)


def _lift(ctx, pose: Pose, L: float) -> tuple[Pose, float]:
    """A pose of the empty ECF is free but tier 2's sits a hair above the contact it came from;
    for the picture it is raised (a pure translation: the generators in the object frame do not
    change) as long as it stays free of every solid."""
    from .contacts import EMPTY
    from .scene import Pose, pose_cf

    for h in (0.3, 0.2, 0.1):
        cand = Pose.of(pose.rotation, pose.translation + np.array([0.0, 0.0, h * L]))
        if pose_cf(ctx, cand) == EMPTY:
            return cand, h
    return pose, 0.0


