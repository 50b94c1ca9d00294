"""Single-precision mesh files anywhere: for a box, a hexagonal prism, a wedge and an
icosphere(1), written by trimesh as STL at N random placements (a turn about the vertical and
an offset of up to 3 m), read back, snapped and enumerated on one floor.  Prints how many
placements give a primitive-CF count other than faces + edges + vertices (the target is 0), and
the time per placement as a ratio against the same shape in double precision at the origin.

    python benchmarks/bench_placements.py [--placements 30]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from test_snap import BOX, HEX, WEDGE, floor, placed  # noqa: E402

from gclosure import ecf  # noqa: E402
from gclosure.geometry import ConvexObject  # noqa: E402


def count(obj: ConvexObject) -> int:
    ecf._CACHE.clear()
    return len(ecf.enumerate_ecfs(obj, floor()).witnesses)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--placements", type=int, default=30)
    args = ap.parse_args()
    shapes = {"box": BOX, "hexagonal prism": HEX, "wedge": WEDGE,
              "icosphere(1)": trimesh.creation.icosphere(subdivisions=1, radius=0.1).vertices}
    print(f"{'shape':<16} {'F+E+V':>6} {'wrong':>9} {'counts seen':<16} {'s/placement':>12} "
          f"{'ratio':>6}")
    with tempfile.TemporaryDirectory() as tmp:
        for name, pts in shapes.items():
            ref = ConvexObject.from_points(np.asarray(pts, float))
            target = len(ref.primitives)
            t = time.perf_counter()
            assert count(ref) == target, name
            t_ref = time.perf_counter() - t
            seen, wrong = set(), 0
            t = time.perf_counter()
            for seed in range(args.placements):
                p = Path(tmp) / f"{seed}.stl"
                p.write_bytes(trimesh.convex.convex_hull(placed(np.asarray(pts, float), seed))
                              .export(file_type="stl"))
                n = count(ConvexObject.from_mesh(p))
                seen.add(n)
                wrong += n != target
            per = (time.perf_counter() - t) / args.placements
            print(f"{name:<16} {target:>6} {wrong:>4} of {args.placements:<2} "
                  f"{' '.join(map(str, sorted(seen))):<16} {per:>12.2f} {per / t_ref:>6.1f}",
                  flush=True)


if __name__ == "__main__":
    main()
