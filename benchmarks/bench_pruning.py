"""Tier-2 pruning, in one run per scenario: rank only (tier 1), the sampled filter at K = 6
and K = 64 (exact cones; also LP pyramids at K = 6), and the certified filter — modes,
transitions, least cost, number of least-cost paths, solves, reused certificates, wall time,
and the ratio of each filter's time to sampled K = 6's; the pruned fraction against K as a PNG;
and the per-solve time of the direct Clarabel path against cvxpy on the same problems.

    python benchmarks/bench_pruning.py [--scenarios floor-box corner-small]
                                       [--ks 1 2 4 6 8 12] [--k-scenario corner-small]
                                       [--workers 2] [--budget 60] [--png pruning.png]
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from gclosure import load_scenario
from gclosure.modegraph import ModeGraph
from gclosure.search import search
from gclosure.tier1 import ModeSpace
from gclosure.tier2 import Tier2, Tier2Settings, closure, closure_cvxpy


def labelled(mask: np.ndarray, mult: np.ndarray) -> int:
    return sum(int(a) * int(b) for a, b in zip(mask.sum(axis=0).tolist(), mult.tolist()))


def row(name: str, what: str, modes: int, trans: int, r, secs: float, extra: str = "") -> None:
    lc = "-" if r is None or r.least_cost is None else f"{r.least_cost} ({r.steps})"
    n = "-" if r is None else f"{r.least_cost_paths:,}"
    print(f"{name:<14} {what:<14} {modes:>14,} {trans:>16,} {lc:>10} {n:>12} {secs:>9.1f}  {extra}")


def compare(name: str, workers: int, budget: int) -> None:
    sc = load_scenario(name)
    t = time.perf_counter()
    ms = ModeSpace(sc)
    mg1 = ModeGraph(ms)
    n1 = mg1.transitions()
    r1 = search(mg1, sc.initial, sc.goal, k=0) if sc.initial and sc.goal else None
    row(name, "rank only", labelled(mg1.M, ms.mult), n1, r1, time.perf_counter() - t)
    base = None
    for what, st in (("sampled K=6", Tier2Settings(filter="sampled", samples=6)),
                     ("lp K=6", Tier2Settings(filter="sampled", samples=6, method="lp")),
                     ("sampled K=64", Tier2Settings(filter="sampled", samples=64)),
                     ("certified", Tier2Settings(filter="certified", budget=budget))):
        t = time.perf_counter()
        res = Tier2(mg1, st).run(workers=workers)
        secs = time.perf_counter() - t
        base = secs if base is None else base
        mg2 = ModeGraph(ms, mg1.gcr, keep=res.keep)
        n2 = mg2.transitions()
        r2 = None
        if (sc.initial and sc.goal and mg2.find(sc.initial) is not None
                and mg2.find(sc.goal) is not None):
            r2 = search(mg2, sc.initial, sc.goal, k=0)
        row(name, what, labelled(res.keep, ms.mult), n2, r2, secs,
            f"undetermined {labelled(res.undetermined, ms.mult):,}; {res.solves:,} solves, "
            f"{res.implied:,} implied, {res.reused:,} reused; x{secs / base:.2f} of sampled K=6")


def sweep(name: str, ks: list[int], workers: int, png: str) -> None:
    sc = load_scenario(name)
    ms = ModeSpace(sc)
    mg = ModeGraph(ms)
    n1 = labelled(mg.M, ms.mult)
    frac = []
    for K in ks:
        t = time.perf_counter()
        res = Tier2(mg, Tier2Settings(filter="sampled", samples=K)).run(workers=workers)
        f = 1 - labelled(res.keep, ms.mult) / n1
        frac.append(f)
        print(f"{name} K={K:<3} pruned fraction {f:.4f}  ({time.perf_counter() - t:.1f} s)")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.2))
    ax.plot(ks, frac, "o-")
    ax.set_xlabel("samples per mode class K")
    ax.set_ylabel("pruned fraction of tier-1 modes")
    ax.set_title(f"tier 2 (exact cones), {name}")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(png, dpi=120)
    print(f"wrote {png}")


def solve_times(name: str, n: int = 200) -> None:
    sc = load_scenario(name)
    ms = ModeSpace(sc)
    mg = ModeGraph(ms)
    T = Tier2(mg, Tier2Settings(filter="sampled", samples=6))
    rng = np.random.default_rng(0)
    es = np.flatnonzero(mg.M.any(axis=1))
    gens = []
    while len(gens) < n:
        e = int(rng.choice(es))
        c = int(rng.choice(np.flatnonzero(mg.M[e])))
        env = T.env_generators(e, int(rng.integers(0, 6)))
        if env is not None:
            gens.append(env.extend(T.robot_generators(c, 0)))
    for g in gens[:5]:  # warm the solver cache
        closure(g)
    t = time.perf_counter()
    direct = [closure(g) for g in gens]
    t_direct = (time.perf_counter() - t) / n
    m = min(n, 60)
    t = time.perf_counter()
    ref = [closure_cvxpy(g) for g in gens[:m]]
    t_cvx = (time.perf_counter() - t) / m
    same = sum((d.status == "closed") == (s == "optimal" and v > 1e-6)
               for d, (s, v) in zip(direct, ref))
    print(f"per solve: direct Clarabel {t_direct * 1e3:.3f} ms, cvxpy {t_cvx * 1e3:.2f} ms, "
          f"ratio {t_cvx / t_direct:.0f}x; closed/not agree on {same}/{m}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenarios", nargs="*", default=["floor-box", "corner-small"])
    ap.add_argument("--ks", nargs="*", type=int, default=[1, 2, 4, 6, 8, 12])
    ap.add_argument("--k-scenario", default="corner-small")
    ap.add_argument("--budget", type=int, default=Tier2Settings.budget)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--png", default="pruning.png")
    args = ap.parse_args()
    solve_times(args.k_scenario)
    print(f"{'scenario':<14} {'filter':<14} {'modes':>14} {'transitions':>16} {'least cost':>10} "
          f"{'paths':>12} {'time s':>9}")
    for name in args.scenarios:
        compare(name, args.workers, args.budget)
    sweep(args.k_scenario, args.ks, args.workers, args.png)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak resident memory of this process: {rss:.0f} MB")


if __name__ == "__main__":
    main()
