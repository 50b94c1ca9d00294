"""ECF enumeration and GCR graph times.

1. Every shipped scenario: primitive CFs, enumeration time, GCR edges and GCR time, each as a
   ratio against floor-box's enumeration, timed first in this process (a unit of this machine).
2. corner's GCR graph with its witness walks batched across pairs (what gclosure runs) against
   the same walks one pair at a time, with the same witnesses (docs/gcr.md, "Cost").
3. corner and step against the independent oracles on the same input (ratios).

    python benchmarks/bench_ecf.py [--skip-oracles] [--skip-batching]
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
    ap.add_argument("--skip-batching", action="store_true")
    args = ap.parse_args()
    shipped()
    if not args.skip_batching:
        batching()
    if not args.skip_oracles:
        oracles()


def batching() -> None:
    """corner's GCR decisions: every chunk of CFs batched (gcr._decide over 128 CFs, as
    gcr_graph runs) against one pair at a time (gcr._decide with a single candidate)."""
    import numpy as np

    from gclosure.gcr import CHUNK, _candidates, _decide, nodes_of
    from gclosure.scene import Pose

    sc = load_scenario("corner")
    res = enumerate_ecfs(sc.obj, sc.env)
    ctx, prims, _, valid, valid_pcs, index = nodes_of(res)
    items = list(enumerate(prims))
    t = time.perf_counter()
    batched = {}
    for k in range(0, len(items), CHUNK):
        batched.update(_decide(res, ctx, items[k:k + CHUNK], valid, valid_pcs, index, 0))
    t_batch = time.perf_counter() - t
    t = time.perf_counter()
    alone = {}
    for ia, a in items:
        alone[ia] = [o for b in _candidates(res, a, valid, valid_pcs)
                     for o in _decide(res, ctx, [(ia, a)], valid, valid_pcs, index, 0,
                                      only=b)[0][1]]
    t_alone = time.perf_counter() - t

    def same(x, y):
        if isinstance(x, Pose) and isinstance(y, Pose):
            return np.array_equal(x.rotation, y.rotation) and \
                np.array_equal(x.translation, y.translation)
        return x == y

    agree = all(len(batched[ia]) == len(alone[ia])
                and all(p == q and same(x, y) for (p, x), (q, y) in zip(batched[ia], alone[ia]))
                for ia in batched)
    pairs = sum(len(v) for v in batched.values())
    print(f"corner GCR, {pairs:,} pairs: batched {t_batch:.2f} s, one pair at a time "
          f"{t_alone:.2f} s, ratio {t_alone / t_batch:.1f}x; the same decisions and witnesses, "
          f"bit for bit: {agree}\n", flush=True)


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
