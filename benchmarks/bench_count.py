"""Tier-1 counting: the class-based engine against the brute-force oracle on corner-small (same
answers, speed ratio), and corner / step through tier 1 timed, with peak memory.

    python benchmarks/bench_count.py
"""

from __future__ import annotations

import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from gclosure import enumerate_ecfs, load_scenario
from gclosure.tier1 import ModeSpace


def main() -> None:
    import oracle_tier1 as O

    sc = load_scenario("corner-small")
    res = enumerate_ecfs(sc.obj, sc.env)  # shared by both, not timed
    t = time.perf_counter()
    ours = ModeSpace(sc, res).counts()
    t_engine = time.perf_counter() - t
    t = time.perf_counter()
    theirs = O.brute_force_counts("corner-small")
    t_brute = time.perf_counter() - t
    same = all(ours[k] == theirs[k] for k in ours)
    print(f"corner-small  engine {t_engine:.2f} s  brute force {t_brute:.2f} s  "
          f"ratio {t_brute / t_engine:.1f}x  same answers: {same}")
    print(f"              {ours}")
    for name in ("corner", "step", "step-manipulators"):
        sc = load_scenario(name)
        t = time.perf_counter()
        res = enumerate_ecfs(sc.obj, sc.env)
        t_ecf = time.perf_counter() - t
        t = time.perf_counter()
        c = ModeSpace(sc, res).counts()
        t_t1 = time.perf_counter() - t
        print(f"{name:<18} ECFs {t_ecf:6.2f} s  tier 1 {t_t1:6.2f} s  total {t_ecf + t_t1:6.2f} s  "
              f"modes_tier1 {c['modes_tier1']:,}  transitions_all_pairs "
              f"{c['transitions_all_pairs']:,}")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory of this process: {rss:.0f} MB")


if __name__ == "__main__":
    main()
