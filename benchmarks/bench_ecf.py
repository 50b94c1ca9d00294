"""ECF enumeration and GCR graph times.

1. Every shipped scenario: primitive CFs, enumeration time, GCR edges and GCR time, each as a
   ratio against floor-box's enumeration, timed first in this process (a unit of this machine).
2. corner and step against the independent oracles on the same input (ratios).

    python benchmarks/bench_ecf.py [--skip-oracles]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from gclosure import enumerate_ecfs, load_scenario


def timed(f, *a, **k):
    t = time.perf_counter()
    r = f(*a, **k)
    return r, time.perf_counter() - t


def shipped() -> None:
    from gclosure import ecf
    from gclosure.gcr import gcr_graph
    from gclosure.scenario import shipped_scenarios

    unit = None
    print(f"{'scenario':<18} {'CFs':>6} {'enum s':>8} {'ratio':>7} {'GCR edges':>10} "
          f"{'GCR s':>8} {'ratio':>7}")
    for name in ["floor-box", *[n for n in shipped_scenarios() if n != "floor-box"]]:
        ecf._CACHE.clear()
        sc = load_scenario(name)
        res, t_enum = timed(enumerate_ecfs, sc.obj, sc.env)
        unit = unit or t_enum
        g, t_gcr = timed(gcr_graph, res)
        print(f"{name:<18} {len(res.witnesses):>6} {t_enum:>8.2f} {t_enum / unit:>7.0f} "
              f"{g.number_of_edges():>10,} {t_gcr:>8.2f} {t_gcr / unit:>7.0f}", flush=True)
    print(f"(ratios: against floor-box's enumeration, {unit:.3f} s in this process)\n")


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("--skip-oracles", action="store_true")
    args = ap.parse_args()
    shipped()
    if not args.skip_oracles:
        oracles()


def oracles() -> None:
    from oracle_fan import orthogonal_plane_cfs

    rows = []
    sc = load_scenario("corner")
    res, t_enum = timed(enumerate_ecfs, sc.obj, sc.env)
    planes = [(s.A[0], float(s.b[0])) for s in sc.env.solids]
    orc, t_orc = timed(orthogonal_plane_cfs, sc.obj.vertices, planes)
    rows.append(("corner", len(res.witnesses), t_enum, "normal-fan oracle", len(orc), t_orc))

    sc = load_scenario("step")
    res, t_enum = timed(enumerate_ecfs, sc.obj, sc.env)
    try:
        from oracle_sampler import sampled_cfs

        solids = [[(s.A[k], float(s.b[k])) for k in range(len(s.b))] for s in sc.env.solids]
        orc, t_orc = timed(sampled_cfs, sc.obj.vertices, solids)
        rows.append(("step", len(res.witnesses), t_enum, "brute-force sampler", len(orc), t_orc))
    except ImportError:
        rows.append(("step", len(res.witnesses), t_enum, "(no sampler oracle)", 0, float("nan")))

    print(f"{'scenario':<10} {'CFs':>6} {'enumerator s':>13}  {'oracle':<20} {'CFs':>6} "
          f"{'oracle s':>9} {'enum/oracle':>12}")
    for name, n, t, oname, no, to in rows:
        print(f"{name:<10} {n:>6} {t:>13.2f}  {oname:<20} {no:>6} {to:>9.2f} {t / to:>12.2f}")


if __name__ == "__main__":
    main()
