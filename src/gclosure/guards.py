"""Memory guards: refuse work that would not fit, before starting it, with a message that says
what to change (docs/scale-out.md).

The budget is the memory the operating system reports available (``MemAvailable``), or
``GCLOSURE_MEMORY_LIMIT`` (bytes, or with a suffix K, M, G, T) when set.  Estimates are
deliberately generous upper bounds of the arrays a stage allocates.
"""

from __future__ import annotations

import math
import os
import re
from typing import Any

from .errors import ResourceError

__all__ = ["available_bytes", "rcf_class_count", "require", "check_mode_space"]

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
    require(need, f"{sc.source}: {n_ecfs} ECFs × {n if n < 10**9 else f'{n:.2e}'} RCF classes",
            "use fewer robots (robots.count), fewer primitives per robot type "
            "(robots.primitives) or a lower robots.max_per_primitive, or raise "
            "GCLOSURE_MEMORY_LIMIT if more memory is really there")
