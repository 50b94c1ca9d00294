"""Transitions that can happen without dropping the object (docs/plans.md#transitions).

Each mode of a path is gravity-closed somewhere; a transition between two modes is **verified**
when a configuration links them:

* **robot changes** (rules 2a, 2b, 2c: same ECF) and **sliding starts or stops** (1b: same
  primitive CF) — one configuration (object pose, every robot's contact point and axis) at
  which *both* modes are closed;
* **contact changes** (1a: neighbouring primitive CFs A ⊃ B on a GCR edge, A the more
  constrained) — a configuration X of A closed in A's mode, and a pose of B reached from X's
  pose by the GCR witness walk (within 10⁻⁴ of the scene's scale and 10⁻⁴ rad), at which B's
  mode is closed with the robots' contact points and axes unchanged in the object frame: the
  object can leave A into B while the robots hold it as they are;
* with force limits (a robot type's ``max_force``), the linking configuration (both of them,
  for a contact change) must also balance the weight with every limited robot within its
  limit, in both modes.

Candidates come from the two modes' own tier-2 configurations (:func:`gclosure.configuration.
configuration`): each mode's pose with the robots placed as in either configuration (a robot
only one mode has is placed as in that mode's configuration).  Closure at a candidate is
tier 2's test (:func:`gclosure.closure.closure`, re-checked).  A transition no candidate
verifies is **rejected**: not proved impossible, but not one a plan can execute as found.

Robots of one type are interchangeable and configurations are built per robot class, so the
verdict of a transition holds for every labelled transition of its pair of class states;
:class:`TransitionVerifier` caches it per pair.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .contacts import Mode

__all__ = ["EXTRA_PLACEMENTS", "Transition", "TransitionVerifier"]

#: robot placements tried per transition beyond the modes' own configurations (random points of
#: each robot's primitive, axes inside its cone: tier 2's placement stream continued)
EXTRA_PLACEMENTS = 24
#: ... tried at this many of the more constrained mode's configurations (a contact change)
EXTRA_POSES = 3
#: fresh transitions from which :meth:`TransitionVerifier.check_many` uses its workers (fewer
#: are checked here: a fork costs more than they do)
PARALLEL_CHECKS = 16

Sources = dict[str, list[tuple[Any, Any, float, str]]]


@dataclass(frozen=True)
class Transition:
    """The verdict on one transition a → b: ``verified`` with the linking configuration
    (``pose_a``, ``pose_b`` — equal except for rule 1a — and the robots' generator sources,
    object frame), or rejected with the reason."""

    a: Mode
    b: Mode
    rule: str
    verified: bool
    reason: str
    pose_a: Any = None
    pose_b: Any = None
    robots: Sources = field(default_factory=dict)
    margins: tuple[float, float] = (0.0, 0.0)


class TransitionVerifier:
    """Verifies transitions of a tier-2 evaluator's mode graph (``t2.mg``), caching verdicts per
    pair of class states."""

    def __init__(self, t2: Any, seed: int = 0, workers: int = 1) -> None:
        self.t2 = t2
        self.mg = t2.mg
        self.seed = seed
        #: forked local processes :meth:`check_many` shares its checks out to
        self.workers = workers
        self._todo: list[tuple[Mode, Mode, str]] = []
        self._todo_modes: list[Mode] = []
        self._cfg: dict[Any, Any] = {}
        self._labelled: dict[frozenset[Mode], Transition] = {}
        self._class: dict[tuple[tuple[int, int], tuple[int, int]], bool] = {}
        self._placed: dict[tuple[Any, int, int], list[Any]] = {}
        #: per (ECF, pose): the pose, its CF and the ECF's generators there
        self._env: dict[tuple[int, int], tuple[Any, Any, Any]] = {}
        #: per config object: (the config, its robots as sources), so a config's sources are one
        #: object and closure tests at it can be remembered
        self._src: dict[int, tuple[Any, Sources]] = {}
        #: per (mode, pose, robots' source lists, exact): (the pose and lists, kept alive so
        #: their ids stay theirs, and the margin)
        self._margin: dict[tuple, tuple[Any, list, float]] = {}
        sc = t2.ms.sc
        #: robot label -> its type's ``max_force`` (N), for the robots whose type gives one
        self.limits: dict[str, float] = {
            lab: float(rt.max_force) for rt in sc.robot_types for lab in rt.labels
            if getattr(rt, "max_force", None) is not None}
        self.checked = 0
        self.rejected = 0

    # ------------------------------------------------------------------ public
    def check(self, a: Mode, b: Mode, rule: str) -> Transition:
        """The verdict on the transition between labelled modes ``a`` and ``b`` (``rule`` as the
        mode graph names it), with its linking configuration."""
        key = frozenset((a, b))
        got = self._labelled.get(key)
        if got is None:
            got = self._verify(a, b, rule)
            self._store(key, a, b, got)
        return got if got.a == a else _reverse(got)

    def check_many(self, items: list[tuple[Mode, Mode, str]]) -> list[Transition]:
        """:meth:`check` of every (a, b, rule) of ``items``, in order.  With ``workers`` > 1 the
        transitions not checked yet are verified first in forked local processes
        (:func:`gclosure.parallel.map_chunks`) and taken in ``items``' order, as :meth:`check`
        would have taken them: a transition's verdict and configuration depend on the pair
        alone (tier 2's :meth:`~gclosure.tier2.Tier2.decide` forgets what it did before, and
        the caches here only remember), so the answer is the same for every number of
        workers."""
        fresh: dict[frozenset[Mode], int] = {}
        for i, (a, b, _) in enumerate(items):
            key = frozenset((a, b))
            if key not in self._labelled and key not in fresh:
                fresh[key] = i
        if self.workers > 1 and len(fresh) >= PARALLEL_CHECKS:
            from .parallel import map_chunks, split

            # first the modes' configurations (tier 2 decides each mode once, not once per
            # worker and round), kept here for the checks, the later rounds and the plans
            modes = sorted({m for i in fresh.values() for m in items[i][:2]} - set(self._cfg),
                           key=lambda m: (m.ecf.sort_key(), m.rcf.sort_key()))
            self._todo_modes = modes
            try:
                for part in map_chunks(_config_chunk, self, split(range(len(modes)),
                                                                  4 * self.workers),
                                       self.workers):
                    for i, one, many in part:
                        self._cfg[modes[i]] = one
                        self._cfg[("samples", modes[i])] = [one] + many[1:]
            finally:
                self._todo_modes = []
            self._todo = [items[i] for i in fresh.values()]
            try:
                chunks = split(range(len(self._todo)), 4 * self.workers)
                done: dict[int, Transition] = {}
                for part in map_chunks(_verify_chunk, self, chunks, self.workers):
                    done.update(part)
            finally:
                self._todo = []
            got = {key: done[n] for n, key in enumerate(fresh)}
            for a, b, _ in items:  # what check() does with a fresh verdict, in items' order
                key = frozenset((a, b))
                if key in got and key not in self._labelled:
                    self._store(key, a, b, got[key])
        return [self.check(a, b, rule) for a, b, rule in items]

    def _store(self, key: frozenset[Mode], a: Mode, b: Mode, got: Transition) -> None:
        self._labelled[key] = got
        ck = self._class_key(a, b)
        if ck not in self._class:
            self._class[ck] = got.verified
            self.checked += 1
            self.rejected += not got.verified

    def class_verdict(self, a: Mode, b: Mode) -> bool | None:
        """The verdict of the pair of class states of ``a`` and ``b`` if one of its labelled
        transitions was checked, else None."""
        return self._class.get(self._class_key(a, b))

    def _class_key(self, a: Mode, b: Mode) -> tuple[tuple[int, int], tuple[int, int]]:
        la, lb = self.mg.locate(a), self.mg.locate(b)
        return (min(la, lb), max(la, lb))

    # ------------------------------------------------------------------ internals
    def _config(self, m: Mode) -> Any:
        from .configuration import configuration

        if m not in self._cfg:
            self._cfg[m] = configuration(self.t2, m, None)
        return self._cfg[m]

    def _placements(self, a: Mode, b: Mode) -> list[Sources]:
        """Further placements of the robots of ``a`` and ``b``: tier 2's structured placement
        of each robot, continued past the samples tier 2 uses."""
        from .configuration import robot_slots

        slots: dict[str, tuple[Any, int]] = {}
        for m in (a, b):
            _, c = self.mg.locate(m)
            for pc, slot, j in robot_slots(self.t2.ms, m.rcf, c):
                slots.setdefault(pc.other, (slot, j))
        K = self.t2.st.samples
        out = []
        for s in range(K, K + EXTRA_PLACEMENTS):
            placed = {}
            for lab, (slot, j) in slots.items():
                key = (slot, j, s)
                if key not in self._placed:
                    self._placed[key] = list(self.t2.robot_sources(slot, j, s))
                placed[lab] = self._placed[key]
            out.append(placed)
        return out

    def _candidates(self, m: Mode) -> list[Any]:
        """The configurations of ``m`` tried: the one tier 2 decided it at, then its structured
        samples (other poses of its CF, other robot placements)."""
        from .configuration import configuration

        key = ("samples", m)
        if key not in self._cfg:
            got = [self._config(m)]
            for s in range(self.t2.st.samples):
                c = configuration(self.t2, m, s)
                if c.posed:
                    got.append(c)
            self._cfg[key] = got
        out: list[Any] = self._cfg[key]
        return out

    def _verify(self, a: Mode, b: Mode, rule: str) -> Transition:
        ca, cb = self._config(a), self._config(b)
        if not (ca.posed and cb.posed):
            return Transition(a, b, rule, False, "a mode has no configuration")
        robots_a, robots_b = self._sources_of(ca), self._sources_of(cb)
        if rule == "1a":
            return self._contact_change(a, b, robots_a, robots_b)
        # one configuration, both closed: a pose of either mode's configurations, the robots as
        # there, those it lacks as in the other mode's decided configuration
        tries = [(c.pose, self._sources_of(c), robots_b) for c in self._candidates(a)]
        tries += [(c.pose, self._sources_of(c), robots_a) for c in self._candidates(b)]
        extra = self._placements(a, b)
        tries += [(c.pose, r, {}) for c in (ca, cb) for r in extra]
        for pose, own, other in tries:
            robots = _merge(own, other)
            ma = self._closed(a, pose, robots)
            mb = self._closed(b, pose, robots) if ma else 0.0
            if ma and mb and self._within_limits(a, pose, robots) \
                    and self._within_limits(b, pose, robots):
                return Transition(a, b, rule, True, "both modes closed at one configuration",
                                  pose, pose, _only(robots, a, b), (ma, mb))
        return Transition(a, b, rule, False, "no configuration tried holds both modes")

    def _contact_change(self, a: Mode, b: Mode, robots_a: Sources, robots_b: Sources
                        ) -> Transition:
        from .gcr import relaxes, step_into

        ms = self.t2.ms
        pa, pb = a.ecf.primitive(), b.ecf.primitive()
        if relaxes(ms.res, pa, pb):
            big, small, rsmall = a, b, robots_b
        elif relaxes(ms.res, pb, pa):
            big, small, rsmall = b, a, robots_a
        else:
            return Transition(a, b, "1a", False, "the two CFs are not related by relaxation")
        tries = [(c.pose, _merge(self._sources_of(c), rsmall)) for c in self._candidates(big)]
        tries += [(c.pose, _merge(rsmall, self._sources_of(c)))
                  for c in self._candidates(big)[:1]]
        extra = self._placements(a, b)
        tries += [(c.pose, r) for c in self._candidates(big)[:EXTRA_POSES] for r in extra]
        for pose, robots in tries:
            mbig = self._closed(big, pose, robots)
            # the other side first at this very pose (its contacts are a subset of these): the
            # witness walk moves the pose by 10⁻⁴ only
            if not mbig or not self._closed(small, pose, robots, exact=False):
                continue
            near = step_into(ms.ctx, big.ecf.primitive(), pose, small.ecf.primitive(),
                             self.seed)
            if near is None:
                continue
            msmall = self._closed(small, near, robots)
            if msmall and self._within_limits(big, pose, robots) \
                    and self._within_limits(small, near, robots):
                pose_a, pose_b = (pose, near) if big == a else (near, pose)
                margins = (mbig, msmall) if big == a else (msmall, mbig)
                return Transition(a, b, "1a", True, "closed on both sides of the contact change",
                                  pose_a, pose_b, _only(robots, a, b), margins)
        return Transition(a, b, "1a", False, "no configuration tried stays closed across the "
                          "contact change")

    def _sources_of(self, c: Any) -> Sources:
        got = self._src.get(id(c))
        if got is None or got[0] is not c:
            got = (c, _sources(c))
            self._src[id(c)] = got
        return got[1]

    def generators(self, m: Mode, pose: Any, robots: Sources) -> list[Any]:
        """Mode ``m``'s generators at (pose, robots), each tagged with its source (what plans
        compute forces with): the environment contacts of its ECF, every robot of its RCF as
        placed, gravity."""
        from .configuration import Generator
        from .contacts import parse_pc

        e, _ = self.mg.locate(m)
        _, contacts = self.t2.env_at(e, pose)
        out: list[Any] = []
        for label, pts, normal, mu, kind in contacts:
            pc = parse_pc(label)
            for p in pts:
                out.append(Generator(kind, np.asarray(p, float), np.asarray(normal, float),
                                     float(mu) if kind == "cone" else 0.0, "env", pc))
        for pc in sorted(m.rcf, key=lambda q: q.sort_key()):
            for p, d, mu, kind in robots[pc.other]:
                out.append(Generator(kind, np.asarray(p, float), np.asarray(d, float),
                                     float(mu) if kind == "cone" else 0.0, "robot", pc, pc.other))
        out.append(Generator("ray", np.zeros(3), pose.rotation.T @ np.array([0.0, 0.0, -1.0]),
                             0.0, "gravity"))
        return out

    def _within_limits(self, m: Mode, pose: Any, robots: Sources) -> bool:
        """With force limits in the scenario: whether mode ``m`` at (pose, robots) balances the
        weight with every limited robot of ``m`` within its ``max_force``
        (:func:`gclosure.forces.distribute`); always true without limits."""
        mine = {pc.other: self.limits[pc.other] for pc in m.rcf if pc.other in self.limits}
        if not mine:
            return True
        from .forces import distribute

        got = distribute(self.generators(m, pose, robots), self.t2.ms.sc.obj.mass, mine)
        return got.status == "balanced"

    def _closed(self, m: Mode, pose: Any, robots: Sources, exact: bool = True) -> float:
        """Tier 2's margin of mode ``m`` at (pose, robots), 0 when not closed there; with
        ``exact`` false the pose need not realise m's contact formation exactly (its contacts
        are evaluated at the pose all the same).  Remembered per (mode, pose, the robots' source
        lists): the verified search meets one mode at one configuration from many neighbours."""
        lists = [robots.get(pc.other) for pc in sorted(m.rcf, key=lambda q: q.sort_key())]
        mkey = (m, id(pose), exact, tuple(id(x) for x in lists))
        seen = self._margin.get(mkey)
        if seen is not None and seen[0] is pose and all(x is y for x, y in zip(seen[1], lists)):
            return seen[2]
        margin = self._closed_at(m, pose, robots, exact)
        self._margin[mkey] = (pose, lists, margin)
        return margin

    def _closed_at(self, m: Mode, pose: Any, robots: Sources, exact: bool) -> float:
        from .closure import Generators, closure
        from .scene import pose_cf

        t2 = self.t2
        ms = t2.ms
        e, _ = self.mg.locate(m)
        key = (e, id(pose))
        got = self._env.get(key)
        if got is None:  # the pose is kept in the entry, so its id stays its own
            got = (pose, pose_cf(ms.ctx, pose), t2.env_at(e, pose)[0])
            self._env[key] = got
        _, cf, g = got
        if exact and m.ecf and cf != m.ecf.primitive():
            return 0.0
        mine = Generators()
        for pc in m.rcf:
            src = robots.get(pc.other)
            if src is None:
                return 0.0
            for p, d, mu, kind in src:
                if kind == "cone":
                    mine.add_cone(np.asarray(p, float), np.asarray(d, float), float(mu), t2.L)
                else:
                    mine.add_ray(np.asarray(p, float), np.asarray(d, float), t2.L)
        v = closure(g.extend(mine), t2.st.method, t2.st.pyramid)
        return float(v.margin) if str(v.status) == "closed" else 0.0


def _config_chunk(v: TransitionVerifier, chunk: list[int]) -> list[tuple[int, Any, list[Any]]]:
    """A forked worker's share of the configurations :meth:`TransitionVerifier.check_many`
    needs: per listed mode of ``v._todo_modes``, the one tier 2 decided it at and the
    candidates (that one first)."""
    return [(i, v._config(v._todo_modes[i]), v._candidates(v._todo_modes[i])) for i in chunk]


def _verify_chunk(v: TransitionVerifier, chunk: list[int]) -> list[tuple[int, Transition]]:
    """A forked worker's share of :meth:`TransitionVerifier.check_many`: the verdicts of the
    listed transitions of ``v._todo``, each as :meth:`TransitionVerifier.check` finds it
    (oriented as listed)."""
    return [(i, v.check(*v._todo[i])) for i in chunk]


def _sources(cfg: Any) -> Sources:
    out: Sources = {}
    for g in cfg.gens:
        if g.source == "robot":
            out.setdefault(str(g.robot), []).append((g.point, g.direction, g.mu, g.kind))
    return out


def _merge(first: Sources, second: Sources) -> Sources:
    """Every robot of ``first`` as there, the others as in ``second``."""
    return {**second, **first}


def _only(robots: Sources, a: Mode, b: Mode) -> Sources:
    labels = {pc.other for pc in a.rcf} | {pc.other for pc in b.rcf}
    return {k: v for k, v in robots.items() if k in labels}


def _reverse(t: Transition) -> Transition:
    return Transition(t.b, t.a, t.rule, t.verified, t.reason, t.pose_b, t.pose_a, t.robots,
                      (t.margins[1], t.margins[0]))
