"""Robot contact formations, grouped into classes of physically identical robots (method.md §4).

Robots are labelled individuals (``r1``, ``r2``, … in scenario order).  An RCF gives each robot
no contact or one allowed object primitive (and, for a switchable robot, a role).  Robots of one
type are identical, so what matters physically is a *class*: how many robots of each type sit on
each primitive in each role.  A class stands for ``multiplicity`` labelled RCFs:

    n! / ((n - K)! · Π k_s!)   per type, with n robots, K of them placed, k_s in slot s.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from dataclasses import dataclass

from .contacts import CF, PC
from .model import RobotType, Scenario

__all__ = ["RCFClass", "RobotClasses", "Slot", "count_rcfs"]


@dataclass(frozen=True, order=True)
class Slot:
    """A place a robot of one type can take: (type index, object primitive, state)."""

    type: int
    prim: str
    state: str  # "ac" | "ps"


@dataclass(frozen=True)
class RCFClass:
    """Robots per slot (only occupied slots are listed, sorted)."""

    counts: tuple[tuple[Slot, int], ...]

    @property
    def prims(self) -> frozenset[str]:
        return frozenset(s.prim for s, _ in self.counts)

    def part(self, state: str) -> tuple[tuple[Slot, int], ...]:
        """The passive (``ps``) or active (``ac``) occupancy."""
        return tuple((s, k) for s, k in self.counts if s.state == state)

    def has_active(self) -> bool:
        return any(s.state == "ac" for s, _ in self.counts)

    def size(self) -> int:
        return sum(k for _, k in self.counts)

    def __str__(self) -> str:
        return self.describe()

    def describe(self, type_names: list[str] | None = None) -> str:
        """Robots per slot, e.g. ``{2×(f2,transporter)ps}``; without ``type_names``, types by
        their index (``type0``)."""
        if not self.counts:
            return "∅"

        def name(t: int) -> str:
            return type_names[t] if type_names is not None else f"type{t}"

        return "{" + ", ".join(f"{k}×({s.prim},{name(s.type)}){s.state}"
                               for s, k in self.counts) + "}"


#: labelled RCFs of one scenario: tier 1 keeps multiplicities in int64 and the mode graph
#: multiplies them by neighbour counts (at most MAX_ROBOTS < 2^10), so 2^53 leaves room
MAX_LABELLED = 2**53


def _role_states(rt: RobotType) -> tuple[str, ...]:
    return {"active": ("ac",), "passive": ("ps",), "switchable": ("ac", "ps")}[rt.role]


class RobotClasses:
    """All RCF classes of a scenario's robots, with labelled multiplicities and expansion."""

    def __init__(self, sc: Scenario) -> None:
        from .guards import CLASS_BYTES, rcf_class_count, require

        self.sc = sc
        self.types = sc.robot_types
        n = rcf_class_count(self.types)  # counted before they are built (docs/scale-out.md)
        require(n * CLASS_BYTES, f"{sc.where}: {n if n < 10**9 else f'{n:.2e}'} RCF classes",
                "use fewer robots (robots.count), fewer primitives per robot type "
                "(robots.primitives) or a lower robots.max_per_primitive")
        per_type = [list(self._type_vectors(i, rt)) for i, rt in enumerate(self.types)]
        self.per_type = per_type
        self.classes: list[RCFClass] = []
        self.multiplicity: list[int] = []
        for combo in itertools.product(*per_type) if per_type else [()]:
            counts = tuple(sorted(x for vec in combo for x in vec))
            self.classes.append(RCFClass(counts))
            m = 1
            for i, vec in enumerate(combo):
                m *= _labelled(self.types[i].count, [k for _, k in vec])
            self.multiplicity.append(m)
        self.index = {c: i for i, c in enumerate(self.classes)}
        total = self.total_rcfs()
        if total > MAX_LABELLED:
            from .errors import ResourceError

            raise ResourceError(
                f"{sc.where}: robots: {total:.3e} labelled RCFs, more than the 2^53 that tier 1 "
                "and the mode graph count exactly; use fewer robots (robots.count) or fewer "
                "primitives per robot type (robots.primitives)")

    def _type_vectors(self, ti: int, rt: RobotType) -> Iterator[tuple[tuple[Slot, int], ...]]:
        states = _role_states(rt)
        # per primitive: all ways to put 0..max robots there, split over the states
        options: list[list[tuple[tuple[Slot, int], ...]]] = []
        for p in rt.primitives:
            opts: list[tuple[tuple[Slot, int], ...]] = [()]
            for total in range(1, rt.max_per_primitive + 1):
                for split in _compositions(total, len(states)):
                    opts.append(tuple((Slot(ti, p, s), k) for s, k in zip(states, split) if k))
            options.append(opts)

        def rec(i: int, left: int, acc: tuple) -> Iterator[tuple[tuple[Slot, int], ...]]:
            if i == len(options):
                yield acc
                return
            for o in options[i]:
                used = sum(k for _, k in o)
                if used <= left:
                    yield from rec(i + 1, left - used, acc + o)

        yield from rec(0, rt.count, ())

    def __len__(self) -> int:
        return len(self.classes)

    def total_rcfs(self) -> int:
        """Labelled RCFs, the empty one included, before accessibility."""
        return sum(self.multiplicity)

    def class_of(self, rcf: CF) -> RCFClass:
        """The class of a labelled RCF (validated against the scenario)."""
        from .model import check_rcf

        check_rcf(self.sc, rcf, "rcf")
        tindex = {rt.name: i for i, rt in enumerate(self.types)}
        counts: dict[Slot, int] = {}
        for pc in rcf:
            rt = self.sc.robot(pc.other).type
            s = Slot(tindex[rt.name], pc.obj, pc.state or "")
            counts[s] = counts.get(s, 0) + 1
        return RCFClass(tuple(sorted(counts.items())))

    def expand(self, cls: RCFClass) -> Iterator[CF]:
        """Every labelled RCF of a class, in a deterministic order."""
        by_type: dict[int, list[tuple[Slot, int]]] = {}
        for s, k in cls.counts:
            by_type.setdefault(s.type, []).append((s, k))
        parts = []
        for ti, rt in enumerate(self.types):
            parts.append(list(_assign(list(rt.labels), by_type.get(ti, []))))
        for combo in itertools.product(*parts):
            yield CF(pc for part in combo for pc in part)


def _assign(labels: list[str], slots: list[tuple[Slot, int]]) -> Iterator[list[PC]]:
    if not slots:
        yield []
        return
    (s, k), rest = slots[0], slots[1:]
    for chosen in itertools.combinations(labels, k):
        remaining = [x for x in labels if x not in chosen]
        for tail in _assign(remaining, rest):
            yield [PC(s.prim, r, s.state) for r in chosen] + tail


def _labelled(n: int, ks: list[int]) -> int:
    K = sum(ks)
    m = math.perm(n, K)  # n!/(n-K)! without computing n! (n may be large)
    for k in ks:
        m //= math.factorial(k)
    return m


def _compositions(total: int, parts: int) -> Iterator[tuple[int, ...]]:
    if parts == 1:
        yield (total,)
        return
    for first in range(total + 1):
        for rest in _compositions(total - first, parts - 1):
            yield (first, *rest)


def count_rcfs(sc: Scenario) -> int:
    """Number of labelled RCFs of a scenario (the ``rcfs`` figure)."""
    return RobotClasses(sc).total_rcfs()

