"""The ``gclosure`` command (interfaces.md).

Exit status 0 on success, 2 on a bad scenario or bad arguments (one line on standard error that
names the file, the key and the problem), 1 on anything else (also one line; set
``GCLOSURE_DEBUG=1`` for the traceback).
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn

from .defaults import BUDGET
from .errors import GClosureError

if TYPE_CHECKING:  # the pipeline is imported when a command needs it: `gclosure list` is fast
    from .guards import WorkEstimate
    from .model import Scenario
    from .pipeline import CheckResult, CountResult

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        sys.stderr.write(f"gclosure: {message}\n")
        raise SystemExit(2)


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="gclosure", description="Modes and mode graphs for cooperative "
                "non-prehensile manipulation (after Fan, Shirafuji & Ota, 2019).")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    sub.add_parser("list", help="the shipped scenarios, one line each")
    d = sub.add_parser("describe", help="labelled primitives of the object and environment, "
                       "and the robots")
    d.add_argument("scenario", help="a shipped scenario name or a scenario file")
    c = sub.add_parser("count", help="ECFs, RCFs, tier 1, transitions, least-cost search "
                       "(no tier 2)")
    c.add_argument("scenario", help="a shipped scenario name or a scenario file")
    c.add_argument("--json", metavar="FILE", help="write the JSON report to FILE ('-': stdout)")
    c.add_argument("--seed", type=int, default=None,
                   help="seed of all sampling (default: the scenario's [settings], else 0)")
    c.add_argument("--samples", type=int, default=None,
                   help="configurations per class, tier 1 (default: [settings], else 6)")
    c.add_argument("--paths", type=int, default=None, metavar="K",
                   help="least-cost paths to list (default: [settings], else 3)")
    c.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local processes for the GCR graph's witness searches (default: "
                   "[settings], else 1)")
    c.add_argument("--quiet", action="store_true", help="no progress bars")
    c.add_argument("--verbose", action="store_true", help="before tier 1, print the size of the "
                   "work (ECFs, RCF classes, labelled modes) and its estimated time")
    r = sub.add_parser("run", help="the whole pipeline: count, then tier 2 (sampled gravity "
                       "closure), transitions and search on the tier-2 modes")
    r.add_argument("scenario", help="a shipped scenario name or a scenario file")
    r.add_argument("--no-tier2", action="store_true", help="stop after tier 1 (as count)")
    r.add_argument("--samples", type=int, default=None, metavar="K",
                   help="configurations per mode class, both tiers (default: [settings], else 6)")
    r.add_argument("--seed", type=int, default=None, help="(default: [settings], else 0)")
    r.add_argument("--paths", type=int, default=None, metavar="K",
                   help="least-cost paths to list (default: [settings], else 3)")
    r.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local processes for the GCR graph, tier 2 and the verified search, "
                   "or the size of --scheduler local (default: [settings], else 1)")
    r.add_argument("--scheduler", metavar="ADDR", default=None,
                   help="run the GCR graph and tier 2 on the Dask cluster at ADDR (e.g. tcp://host:8786), or "
                   "'local' for a Dask LocalCluster of --workers processes; needs "
                   "gclosure[dask]")
    r.add_argument("--checkpoint", metavar="DIR", default=None,
                   help="directory of resumable tier-2 results (default: $GCLOSURE_CACHE, "
                   "else ~/.cache/gclosure)")
    r.add_argument("--no-checkpoint", action="store_true",
                   help="neither read nor write tier-2 checkpoints")
    r.add_argument("--method", choices=("socp", "lp"), default="socp",
                   help="tier-2 cones: exact (socp, default) or inner/outer pyramids (lp)")
    r.add_argument("--tier2", choices=("sampled", "certified"), default="certified",
                   dest="tier2_filter",
                   help="tier-2 filter: verdicts about the whole mode (certified, default: "
                   "closed at a configuration it found, pruned only with a certificate for "
                   "every configuration) or K sampled configurations per class (sampled: "
                   "faster, its prunes are about the samples only)")
    r.add_argument("--budget", type=int, default=BUDGET, metavar="CELLS",
                   help="certified tier 2: cells examined per mode class before it is called "
                   f"undetermined (default {BUDGET})")
    r.add_argument("--transitions", choices=("verified", "unverified"), default="verified",
                   help="search over transitions verified to link the two modes at one "
                   "configuration (verified, default; lazily, on least-cost paths) or over every "
                   "transition of the tier-2 mode graph (unverified)")
    r.add_argument("--json", metavar="FILE", help="write the JSON report to FILE ('-': stdout)")
    r.add_argument("--out", metavar="DIR", default=None,
                   help="write report.json, summary.md, classes.npz, graph.graphml (small "
                   "scenarios) and figures/ into DIR")
    r.add_argument("--no-figures", action="store_true", help="with --out: no figures")
    r.add_argument("--quiet", action="store_true", help="no progress bars")
    r.add_argument("--verbose", action="store_true", help="before tier 1, print the size of the "
                   "work (ECFs, RCF classes, labelled modes) and its estimated time per stage")
    k = sub.add_parser("check", help="one combination: accessibility, tier-1 dimensions, "
                       "tier-2 status and margin, why")
    k.add_argument("scenario", help="a shipped scenario name or a scenario file")
    k.add_argument("--ecf", required=True, metavar="PCS",
                   help='environment PCs, e.g. "(f6,F1)dn, (f2,F3)st", or ∅')
    k.add_argument("--rcf", required=True, metavar="PCS", help='robot PCs, e.g. "(f3,r1)ac"')
    k.add_argument("--samples", type=int, default=None,
                   help="configurations sampled (default: [settings], else 6)")
    k.add_argument("--seed", type=int, default=None, help="(default: [settings], else 0)")
    k.add_argument("--tier2", choices=("sampled", "certified"), default="certified",
                   dest="tier2_filter", help="tier-2 filter (see run --tier2)")
    k.add_argument("--budget", type=int, default=BUDGET, metavar="CELLS",
                   help=f"certified tier 2: cells examined before undetermined "
                   f"(default {BUDGET})")
    k.add_argument("--json", metavar="FILE", help="write the JSON report to FILE ('-': stdout)")
    v = sub.add_parser("verify", help="re-check the tier-2 certificates a certified run wrote "
                       "(exit 0: all hold, 1: one does not, 2: unreadable)")
    v.add_argument("directory", help="the --out directory of a certified run, or its "
                   "certificates.json")
    v.add_argument("--scenario", default=None, help="the scenario, if it moved since the run")
    return p


#: --workers beyond this many processes per core is refused (local processes only)
MAX_WORKERS_PER_CORE = 4


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return _run(args)
    except GClosureError as exc:
        sys.stderr.write(f"gclosure: {exc}\n")
        return 2
    except KeyboardInterrupt:  # the shell convention: 128 + SIGINT
        sys.stderr.write("gclosure: interrupted\n")
        return 130
    except BrokenPipeError:  # e.g. `gclosure count corner | head`: the reader left, say nothing
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except Exception as exc:  # pragma: no cover - the safety net
        if os.environ.get("GCLOSURE_DEBUG"):
            raise
        sys.stderr.write(f"gclosure: internal error: {type(exc).__name__}: {exc} "
                         "(set GCLOSURE_DEBUG=1 for a traceback)\n")
        return 1


def _run(args: argparse.Namespace) -> int:
    from .scenario import load_scenario, shipped_scenarios

    if args.command == "list":
        items = shipped_scenarios()
        w = max(len(k) for k in items)
        for name, desc in items.items():
            print(f"{name:<{w}}  {desc}")
        return 0
    if args.command == "describe":
        print(_describe(load_scenario(args.scenario)))
        return 0
    if args.command == "count":
        from .ecf import EnumerationSettings
        from .pipeline import count
        from .tier1 import Tier1Settings

        sc = load_scenario(args.scenario)
        _defaults(args, sc)
        counted = count(sc, EnumerationSettings(seed=args.seed),
                        tier1=Tier1Settings(samples=args.samples, seed=args.seed),
                        paths=args.paths, progress=_progress(args), workers=args.workers,
                        on_estimate=_estimate_printer(args))
        _emit(counted, args.json)
        return 0
    if args.command == "run":
        from .checkpoint import default_dir
        from .pipeline import run

        sc = load_scenario(args.scenario)
        _defaults(args, sc)
        if args.no_checkpoint and args.checkpoint:
            raise GClosureError("--checkpoint and --no-checkpoint exclude each other")
        if args.no_figures and not args.out:
            raise GClosureError("--no-figures needs --out DIR (figures are only drawn there)")
        ck = None if args.no_checkpoint else (args.checkpoint or str(default_dir()))
        result = run(sc, seed=args.seed, samples=args.samples, paths=args.paths,
                     tier2=not args.no_tier2, method=args.method, workers=args.workers,
                     progress=_progress(args), scheduler=args.scheduler, checkpoint=ck,
                     tier2_filter=args.tier2_filter, budget=args.budget,
                     certificates=bool(args.out), on_estimate=_estimate_printer(args),
                     transitions=args.transitions)
        if args.out:
            from .output import write_out
            from .progress import reporting

            with reporting(_progress(args)):
                write_out(result, args.out, figures=not args.no_figures)
        _emit(result, args.json)
        return 0
    if args.command == "verify":
        from .certificates import verify_dir

        code, msg = verify_dir(args.directory, args.scenario)
        (sys.stdout if code == 0 else sys.stderr).write(
            (msg if code == 0 else f"gclosure: {msg}") + "\n")
        return code
    if args.command == "check":
        from .contacts import parse_cf
        from .pipeline import check

        sc = load_scenario(args.scenario)
        _defaults(args, sc)
        ecf = parse_cf(args.ecf, "--ecf", sc.obj.resolve)
        rcf = parse_cf(args.rcf, "--rcf", sc.obj.resolve)
        checked = check(sc, ecf, rcf, samples=args.samples, seed=args.seed,
                        tier2_filter=args.tier2_filter, budget=args.budget)
        _emit(checked, args.json)
        return 0
    raise AssertionError(args.command)


def _progress(args: argparse.Namespace) -> bool | str:
    """Bars on a terminal, plain lines for long stages otherwise (a log, CI), none with
    --quiet."""
    if args.quiet:
        return False
    return True if sys.stderr.isatty() else "lines"


def _estimate_printer(args: argparse.Namespace) -> Callable[[WorkEstimate], None] | None:
    """--verbose: the work estimate, one line on standard error, before tier 1 starts."""
    if not args.verbose:
        return None

    def show(est: WorkEstimate) -> None:
        sys.stderr.write(f"gclosure: {est.describe()}\n")
        sys.stderr.flush()

    return show


def _defaults(args: argparse.Namespace, sc: Scenario) -> None:
    """Options not given on the command line come from the scenario's [settings], then the
    built-in defaults; then they are checked."""
    if args.seed is None:
        args.seed = int(sc.settings.get("seed", 0))
    if args.samples is None:
        args.samples = int(sc.settings.get("samples", 6))
    if getattr(args, "paths", 0) is None:
        args.paths = int(sc.settings.get("paths", 3))
    if getattr(args, "workers", 1) is None:
        args.workers = int(sc.settings.get("workers", 1))
    _check_ints(args)


def _check_ints(args: argparse.Namespace) -> None:
    if args.seed < 0:
        raise GClosureError(f"--seed must be >= 0, got {args.seed}")
    if args.samples < 1:
        raise GClosureError(f"--samples must be >= 1, got {args.samples}")
    if getattr(args, "budget", 1) < 1:
        raise GClosureError(f"--budget must be >= 1, got {args.budget}")
    if getattr(args, "paths", 0) < 0:
        raise GClosureError(f"--paths must be >= 0, got {args.paths}")
    if getattr(args, "workers", 1) < 1:
        raise GClosureError(f"--workers must be >= 1, got {args.workers}")
    cap = MAX_WORKERS_PER_CORE * (os.cpu_count() or 1)
    if getattr(args, "workers", 1) > cap and getattr(args, "scheduler", None) in (None, "local"):
        raise GClosureError(f"--workers {args.workers} is more than {MAX_WORKERS_PER_CORE} "
                            f"processes per core of this machine ({os.cpu_count() or 1} cores: "
                            f"at most {cap}); use --scheduler for a cluster")


def _emit(result: CountResult | CheckResult, json_path: str | None) -> None:
    if json_path == "-":
        sys.stdout.write(result.to_json())
        return
    print(result.format())
    if json_path:
        try:
            Path(json_path).write_text(result.to_json(), encoding="utf-8")
        except OSError as exc:
            raise GClosureError(f"--json {json_path}: cannot write ({exc.strerror})") from None


def _describe(sc: Scenario) -> str:
    import numpy as np

    def fmt(v) -> str:
        a = np.asarray(v, float)
        a = np.where(np.abs(a) < 1e-12, 0.0, a) + 0.0  # no "-0" or round-off noise
        return "(" + ", ".join(f"{x:+.4g}" for x in a) + ")"

    o = sc.obj
    out = [f"scenario {sc.name}: {sc.description.splitlines()[0] if sc.description else ''}",
           f"object: {o.n_faces} faces, {o.n_edges} edges, {o.n_vertices} vertices; "
           f"mass {o.mass:g}; centre of mass {fmt(o.center_of_mass)} (object frame)"]
    if o.snap is not None:
        out.append(f"  {o.snap.describe()}")
    for p in o.primitives.values():
        extra = ""
        if p.kind == "face":
            extra = f"  normal {fmt(o.face_normals[next(iter(p.faces))])}"
        bnd = o.boundary(p.label)
        if p.kind != "vertex":
            extra += f"  boundary {' '.join(bnd)}"
        name = o.direction_name(p.label)
        out.append(f"  {p.label:<4} {p.kind:<6} at {fmt(o.position(p.label))}{extra}"
                   f"{f'  (also {name})' if name else ''}")
    out.append("environment:")
    for lab in sc.env.labels():
        f = sc.env.features[lab]
        s = sc.env.solids[f.solid]
        extra = ""
        if f.kind == "face":
            extra = f"  normal {fmt(s.A[next(iter(f.planes))])}"
        elif f.kind == "edge":
            extra = f"  direction {fmt(f.direction)}"
        # a bounded face or edge is shown at the centre of its corners, not at some point of
        # its plane or line
        corners = [g.point for g in sc.env.features.values()
                   if g.kind == "vertex" and g.solid == f.solid and f.planes <= g.planes]
        at = np.mean(corners, axis=0) if f.bounded and f.kind != "vertex" and corners \
            else f.point
        out.append(f"  {lab:<4} {f.kind:<6} of {s.name:<10} at {fmt(at)}{extra}  "
                   f"mu {f.mu:g}{'' if f.bounded else '  (unbounded)'}")
    if sc.robot_types:
        out.append("robots:")
        for rt in sc.robot_types:
            labs = f"{rt.labels[0]}..{rt.labels[-1]}" if len(rt.labels) > 1 else rt.labels[0]
            prims = " ".join(rt.primitives)
            out.append(f"  {labs:<7} {rt.name}: {rt.role}, {rt.model}, at most "
                       f"{rt.max_per_primitive} per primitive, mu {rt.mu:g}; touches {prims}")
    if sc.initial is not None:
        out.append(f"initial: ECF {sc.initial.ecf}  RCF {sc.initial.rcf}")
    if sc.goal is not None:
        out.append(f"goal:    ECF {sc.goal.ecf}  RCF {sc.goal.rcf}")
    return "\n".join(out)
