"""The mode graph and the search: the class-state engine against the explicit networkx graph on
corner-small (same answers, speed ratio), then corner and step whole (enumeration, tier 1, GCR,
transitions, search) timed, with peak memory.

    python benchmarks/bench_graph.py [--skip-explicit]
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from gclosure import enumerate_ecfs, load_scenario
from gclosure.gcr import gcr_graph
from gclosure.modegraph import ModeGraph
from gclosure.search import search
from gclosure.tier1 import ModeSpace


def explicit_vs_engine() -> None:
    import oracle_modegraph as O

    sc = load_scenario("corner-small")
    ms = ModeSpace(sc)
    gcr = gcr_graph(ms.res)  # shared by both, not timed
    t = time.perf_counter()
    mg = ModeGraph(ms, gcr)
    n_engine = mg.transitions()
    r = search(mg, sc.initial, sc.goal, k=0)
    t_engine = time.perf_counter() - t
    t = time.perf_counter()
    G = mg.to_networkx()
    cost, steps, count = O.least_cost_paths(G, sc.initial, sc.goal)
    t_explicit = time.perf_counter() - t
    same = (n_engine == G.number_of_edges()
            and (r.least_cost, r.steps, r.least_cost_paths) == (cost, steps, count))
    print(f"corner-small  engine {t_engine:.2f} s  explicit networkx {t_explicit:.2f} s  "
          f"ratio {t_explicit / t_engine:.0f}x  same answers: {same}")
    print(f"              transitions {n_engine:,}  least cost {r.least_cost} in {r.steps} steps, "
          f"{r.least_cost_paths} paths")


def whole(name: str) -> None:
    from gclosure import ecf

    ecf._CACHE.clear()  # time the enumeration and the GCR graph too (corner-small shares both)
    sc = load_scenario(name)
    times = {}
    t = time.perf_counter()
    res = enumerate_ecfs(sc.obj, sc.env)
    times["ecfs"] = time.perf_counter() - t
    t = time.perf_counter()
    ms = ModeSpace(sc, res)
    times["tier1"] = time.perf_counter() - t
    t = time.perf_counter()
    gcr = gcr_graph(res)
    times["gcr"] = time.perf_counter() - t
    t = time.perf_counter()
    mg = ModeGraph(ms, gcr)
    n = mg.transitions()
    times["transitions"] = time.perf_counter() - t
    t = time.perf_counter()
    r = search(mg, sc.initial, sc.goal, k=3)
    times["search"] = time.perf_counter() - t
    total = sum(times.values())
    print(f"{name:<18} " + "  ".join(f"{k} {v:6.2f} s" for k, v in times.items())
          + f"  total {total:6.2f} s")
    print(f"{'':<18} modes_tier1 {ms.counts()['modes_tier1']:,}  GCR edges "
          f"{gcr.number_of_edges():,}  transitions_tier1 {n:,}  least cost {r.least_cost} "
          f"({r.steps} steps, {r.least_cost_paths} paths)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-explicit", action="store_true")
    args = ap.parse_args()
    if not args.skip_explicit:
        explicit_vs_engine()
    for name in ("corner", "step"):
        whole(name)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory of this process: {rss:.0f} MB")


if __name__ == "__main__":
    main()
