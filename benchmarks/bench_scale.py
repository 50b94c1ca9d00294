"""Tier 2 of a scenario (default ``corner``) in one process, in N forked local processes, and on a
Dask LocalCluster of N workers started here; prints wall times, the speed-up over one process
and whether every layout gave the same verdicts.

    python benchmarks/bench_scale.py                 # corner, 1 and 2 workers
    python benchmarks/bench_scale.py --scenario corner-small --workers 2 4
    python benchmarks/bench_scale.py --scheduler tcp://host:8786   # also an existing cluster

The tier-1 mode graph is built once and shared; checkpoints are off, so every layout computes
everything.  On a 2-core machine the ideal speed-up of 2 workers is 2.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from gclosure.ecf import EnumerationSettings
from gclosure.pipeline import count
from gclosure.scenario import load_scenario
from gclosure.tier1 import Tier1Settings
from gclosure.tier2 import Tier2, Tier2Settings


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="corner")
    ap.add_argument("--samples", type=int, default=6)
    ap.add_argument("--workers", type=int, nargs="+", default=[2])
    ap.add_argument("--scheduler", default=None, help="also run on this Dask cluster")
    a = ap.parse_args()
    sc = load_scenario(a.scenario)
    t = time.perf_counter()
    mg = count(sc, EnumerationSettings(seed=0),
                         tier1=Tier1Settings(samples=a.samples, seed=0), searching=False).mode_graph
    print(f"{a.scenario}: tier-1 mode graph {time.perf_counter() - t:.1f} s; "
          f"{int(mg.M.sum())} mode classes over {int(mg.M.any(axis=1).sum())} ECFs")
    layouts = [("1 process", {})]
    for n in a.workers:
        layouts.append((f"{n} local processes", {"workers": n}))
        layouts.append((f"Dask LocalCluster, {n} workers", {"workers": n, "scheduler": "local"}))
    if a.scheduler:
        layouts.append((f"Dask at {a.scheduler}", {"scheduler": a.scheduler}))
    base = ref = None
    for name, kw in layouts:
        t = time.perf_counter()
        res = Tier2(mg, Tier2Settings(filter="sampled", samples=a.samples, seed=0)).run(**kw)
        dt = time.perf_counter() - t
        if ref is None:
            ref, base = res, dt
        same = (np.array_equal(res.closed, ref.closed)
                and np.array_equal(res.undetermined, ref.undetermined)
                and (res.solves, res.implied) == (ref.solves, ref.implied))
        print(f"  {name:<32} {dt:8.1f} s   speed-up {base / dt:5.2f}×   "
              f"{res.solves} solves   same verdicts: {same}")


if __name__ == "__main__":
    main()
