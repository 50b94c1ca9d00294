"""ECF enumeration time on the shipped scenarios, against the independent oracles on the same
input (printed as ratios, measured in this process).

    python benchmarks/bench_ecf.py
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


def main() -> None:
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
