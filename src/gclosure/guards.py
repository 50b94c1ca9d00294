"""Guards: refuse work that would not fit or not end, before starting it, with a message that
says what to change (docs/scale-out.md).

Memory: the budget is the memory the operating system reports available (``MemAvailable``), or
``GCLOSURE_MEMORY_LIMIT`` (bytes, or with a suffix K, M, G, T) when set.  Estimates are
deliberately generous upper bounds of the arrays a stage allocates.

Time: :func:`estimate_work` sizes a run before tier 1 — ECFs, RCF classes, (ECF, class) cells,
labelled RCFs and combinations — and estimates each stage's time from per-unit costs measured on
the shipped scenarios (2 cores, see ``SECONDS_PER``); :func:`check_work` refuses a run whose
estimate is above ``GCLOSURE_TIME_LIMIT`` (default 24 h; a number of seconds, or with a suffix
s, m, h, d).  The estimate is an upper bound of the right order, not a promise.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from .errors import ResourceError

__all__ = ["WorkEstimate", "available_bytes", "check_mode_space", "check_work", "estimate_work",
           "labelled_rcf_count", "rcf_class_count", "require", "time_limit"]

#: bytes per RCF class held in Python objects (the class, its counts, multiplicity, indices)
CLASS_BYTES = 1200
#: bytes per (ECF, RCF class) cell over the arrays of tier 1, the mode graph and tier 2
CELL_BYTES = 40


def available_bytes() -> int:
    env = os.environ.get("GCLOSURE_MEMORY_LIMIT")
    if env:
        m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([KMGT]?)i?B?\s*", env, re.IGNORECASE)
        if not m:
            raise ResourceError(f"GCLOSURE_MEMORY_LIMIT: {env!r} is not a size (e.g. 8G, 512M, "
                                "1073741824)")
        mult = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}[m.group(2).upper()]
        return int(float(m.group(1)) * mult)
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not Linux
        return 1 << 62


def _size(n: float) -> str:
    for unit, k in (("TB", 2**40), ("GB", 2**30), ("MB", 2**20), ("kB", 2**10)):
        if n >= k:
            return f"{n / k:.3g} {unit}"
    return f"{int(n)} B"


def require(nbytes: float, what: str, change: str) -> None:
    """Raise :class:`ResourceError` when ``nbytes`` exceeds 80 % of the budget."""
    avail = available_bytes()
    if nbytes > 0.8 * avail:
        raise ResourceError(f"{what} would need about {_size(nbytes)} of memory, more than the "
                            f"{_size(avail)} available; {change}")


def rcf_class_count(robot_types: list[Any]) -> int:
    """The number of RCF classes :class:`~gclosure.robots.RobotClasses` would build, counted
    without building them: per type, the ways to put 0..max_per_primitive robots on each of its
    primitives, split over its states, using at most ``count`` robots; the product over types."""
    total = 1
    for rt in robot_types:
        states = 2 if rt.role == "switchable" else 1
        # options of one primitive by robots used: weak compositions of t into `states` parts
        opt = [math.comb(t + states - 1, states - 1) for t in range(rt.max_per_primitive + 1)]
        ways = [1] + [0] * rt.count  # ways[u]: vectors using u robots so far
        for _ in rt.primitives:
            new = [0] * (rt.count + 1)
            for u, w in enumerate(ways):
                if w:
                    for t, o in enumerate(opt):
                        if u + t > rt.count:
                            break
                        new[u + t] += w * o
            ways = new
        total *= sum(ways)
    return total


def check_mode_space(sc: Any, n_ecfs: int) -> None:
    """Before tier 1: the RCF classes and the (ECF × class) arrays must fit."""
    n = rcf_class_count(sc.robot_types)
    need = n * CLASS_BYTES + n * n_ecfs * CELL_BYTES
    require(need, f"{sc.where}: {n_ecfs} ECFs × {n if n < 10**9 else f'{n:.2e}'} RCF classes",
            "use fewer robots (robots.count), fewer primitives per robot type "
            "(robots.primitives) or a lower robots.max_per_primitive, or raise "
            "GCLOSURE_MEMORY_LIMIT if more memory is really there")


def labelled_rcf_count(robot_types: list[Any]) -> int:
    """The number of labelled RCFs (the report's ``rcfs``), counted without building the
    classes: per type, each of its ``count`` robots touches nothing or one of its primitives
    (in one of its states), at most ``max_per_primitive`` on one primitive — an exponential
    generating function over the primitives; the product over types."""
    total = 1
    for rt in robot_types:
        states = 2 if rt.role == "switchable" else 1
        one = [Fraction(states**t, math.factorial(t)) for t in range(rt.max_per_primitive + 1)]
        poly = [Fraction(1)]
        for _ in rt.primitives:
            new = [Fraction(0)] * min(len(poly) + len(one) - 1, rt.count + 1)
            for i, a in enumerate(poly):
                for j, b in enumerate(one):
                    if i + j <= rt.count:
                        new[i + j] += a * b
            poly = new
        n = sum(c * math.perm(rt.count, k) for k, c in enumerate(poly))
        assert n.denominator == 1
        total *= int(n)
    return total


#: measured per-unit costs (s) on the shipped scenarios, 2 cores, one process; see estimate_work
SECONDS_PER = {
    "tier1_passive": 2e-4,    # per ECF × passive part × sample
    "tier1_active": 1e-3,     # per active part × sample
    "gcr": 0.04,              # per primitive CF
    "tier2_sampled": 3e-4,    # per (ECF, class) cell
    "tier2_certified": 3e-3,  # per (ECF, class) cell
}


@dataclass(frozen=True)
class WorkEstimate:
    """The size of a run, known before tier 1, and its estimated time per stage (s)."""

    ecfs: int
    classes: int
    cells: int
    labelled_rcfs: int
    combinations_bound: int
    seconds: dict[str, float]

    @property
    def total_seconds(self) -> float:
        return sum(self.seconds.values())

    def describe(self) -> str:
        stages = ", ".join(f"{k} {_duration(v)}" for k, v in self.seconds.items())
        return (f"work: {self.ecfs:,} ECFs × {self.classes:,} RCF classes = {self.cells:,} cells "
                f"({self.labelled_rcfs:,} labelled RCFs, at most {self.combinations_bound:,} "
                f"labelled modes); estimated {stages} — about {_duration(self.total_seconds)} "
                "in all (an upper bound of the right order)")


def _duration(s: float) -> str:
    for unit, k in (("d", 86400), ("h", 3600), ("min", 60)):
        if s >= k:
            return f"{s / k:.3g} {unit}"
    return f"{s:.2g} s"


def estimate_work(sc: Any, n_ecfs: int, n_primitive_cfs: int, samples: int,
                  tier2: str | None = None, workers: int = 1) -> WorkEstimate:
    """The size and estimated time of tier 1, the GCR graph and (``tier2`` = ``"sampled"`` or
    ``"certified"``) tier 2, over ``workers`` local processes, from the scenario and its ECF
    count alone (nothing of tier 1 is built)."""
    types = list(sc.robot_types)
    n = rcf_class_count(types)
    if any(rt.role == "switchable" for rt in types):
        passive = active = n  # a switchable robot splits over both parts: bound by the classes
    else:
        passive = rcf_class_count([rt for rt in types if rt.role == "passive"])
        active = rcf_class_count([rt for rt in types if rt.role == "active"])
    rcfs = labelled_rcf_count(types)
    par = max(1, min(workers, os.cpu_count() or 1))
    sec = {"tier 1": SECONDS_PER["tier1_passive"] * n_ecfs * passive * samples
           + SECONDS_PER["tier1_active"] * active * samples,
           "GCR graph": SECONDS_PER["gcr"] * n_primitive_cfs / par}
    if tier2 is not None:
        sec[f"tier 2 ({tier2})"] = SECONDS_PER[f"tier2_{tier2}"] * n_ecfs * n / par
    return WorkEstimate(n_ecfs, n, n_ecfs * n, rcfs, n_ecfs * rcfs, sec)


def time_limit() -> float:
    """Seconds a run may be estimated to take: ``GCLOSURE_TIME_LIMIT``, else 24 h."""
    env = os.environ.get("GCLOSURE_TIME_LIMIT")
    if not env:
        return 86400.0
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*(s|m|min|h|d)?\s*", env, re.IGNORECASE)
    if not m:
        raise ResourceError(f"GCLOSURE_TIME_LIMIT: {env!r} is not a duration (e.g. 3600, 90m, "
                            "12h, 2d)")
    unit = (m.group(2) or "s").lower()
    return float(m.group(1)) * {"s": 1, "m": 60, "min": 60, "h": 3600, "d": 86400}[unit]


def check_work(sc: Any, est: WorkEstimate) -> None:
    """Refuse, in one line naming what to lower, a run estimated beyond :func:`time_limit`."""
    limit = time_limit()
    if est.total_seconds <= limit:
        return
    worst = max(est.seconds, key=lambda k: est.seconds[k])
    change = ("use fewer robots (robots.count), fewer primitives per robot type "
              "(robots.primitives) or a lower robots.max_per_primitive")
    if worst.startswith("tier 2"):
        change += ", or run without tier 2 (--no-tier2), or on a cluster (--scheduler)"
    elif worst == "tier 1":
        change += ", or fewer samples (--samples)"
    raise ResourceError(f"{sc.where}: {est.cells:,} (ECF, RCF class) cells would take about "
                        f"{_duration(est.total_seconds)} here ({worst} {_duration(est.seconds[worst])}"
                        f"), beyond the limit of {_duration(limit)}; {change}, or raise "
                        "GCLOSURE_TIME_LIMIT")
