"""The JSON report (interfaces.md) and its human-readable tables."""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .contacts import CF, Mode
from .ecf import ECFEnumeration, EnumerationSettings, enumerate_ecfs
from .errors import GClosureError, ScenarioError
from .gcr import gcr_graph
from .modegraph import Costs, ModeGraph
from .progress import reporting, stage
from .scenario import Scenario
from .search import search
from .tier1 import BLOCKING, ModeSpace, Tier1Settings

__all__ = ["Timer", "check_report", "count_report", "dumps", "format_check", "format_counts",
           "format_paths", "run_pipeline", "run_report", "scenario_costs", "Run"]


@dataclass
class Timer:
    """Wall-clock timings per stage, reported under ``timings_s``."""

    stages: dict[str, float] = field(default_factory=dict)
    _t0: float = field(default_factory=time.perf_counter)

    def stage(self, name: str) -> _Stage:
        return _Stage(self, name)

    def total(self) -> dict[str, float]:
        out = {k: round(v, 3) for k, v in self.stages.items()}
        out["total"] = round(time.perf_counter() - self._t0, 3)
        return out


class _Stage:
    def __init__(self, timer: Timer, name: str) -> None:
        self.timer, self.name = timer, name

    def __enter__(self) -> _Stage:
        self.t = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self.timer.stages[self.name] = self.timer.stages.get(self.name, 0.0) + (
            time.perf_counter() - self.t)


def check_task(sc: Scenario, res: ECFEnumeration) -> None:
    """The task's initial and goal ECFs must be geometrically valid contact formations."""
    valid = set(res.witnesses)
    for which, mode in (("initial", sc.initial), ("goal", sc.goal)):
        if mode is None or not mode.ecf:
            continue
        if mode.ecf.primitive() not in valid:
            raise ScenarioError(
                f"{sc.source}: task.{which}.ecf: {mode.ecf} is not a geometrically valid contact "
                "formation of this object in this environment")


def count_report(sc: Scenario, settings: EnumerationSettings | None = None,
                 timer: Timer | None = None, tier1: Tier1Settings | None = None,
                 paths: int = 3, costs: Costs | None = None, searching: bool = True,
                 progress: bool | str = False, workers: int = 1, scheduler: str | None = None
                 ) -> tuple[dict[str, Any], ModeGraph]:
    """ECFs, RCFs, tier 1, the mode graph's transitions and the least-cost search of ``sc``:
    the report of ``gclosure count``.  ``progress`` shows tqdm bars on standard error;
    ``workers``/``scheduler`` share the GCR graph's witness searches (the report does not
    depend on them)."""
    with reporting(progress):
        return _count_report(sc, settings, timer, tier1, paths, costs, searching, workers,
                             scheduler)


def _count_report(sc: Scenario, settings: EnumerationSettings | None, timer: Timer | None,
                  tier1: Tier1Settings | None, paths: int, costs: Costs | None, searching: bool,
                  workers: int = 1, scheduler: str | None = None
                  ) -> tuple[dict[str, Any], ModeGraph]:
    timer = timer or Timer()
    st = settings or EnumerationSettings()
    t1 = tier1 or Tier1Settings(seed=st.seed)
    costs = costs or scenario_costs(sc)
    with timer.stage("ecfs"):
        res = enumerate_ecfs(sc.obj, sc.env, st)
    check_task(sc, res)
    with timer.stage("tier1"), stage("tier 1"):
        ms = ModeSpace(sc, res, t1)
        c = ms.counts()
    check_modes(sc, ms)
    with timer.stage("gcr"):
        gcr = gcr_graph(res, st.seed, workers=workers, scheduler=scheduler)
    with timer.stage("transitions"), stage("mode graph"):
        mg = ModeGraph(ms, gcr, costs)
        transitions = mg.transitions()
    found = None
    if searching and sc.initial is not None and sc.goal is not None:
        with timer.stage("search"), stage("search"):
            found = search(mg, sc.initial, sc.goal, k=paths, tier=1)
    report: dict[str, Any] = {
        "scenario": sc.name,
        "settings": {"samples": t1.samples, "seed": st.seed, "paths": paths,
                     "costs": costs.as_dict()},
        "counts": {
            "primitive_cfs": len(res.witnesses),
            "ecfs": res.count_ecfs(),
            "rcfs": c["rcfs"],
            "combinations": c["combinations"],
            "modes_tier1": c["modes_tier1"],
            "modes_tier2": None,
            "transitions_all_pairs": c["transitions_all_pairs"],
            "transitions_tier1": transitions,
            "transitions_tier2": None,
        },
        "tier2": None,
        "search": found.to_json() if found is not None else None,
        "timings_s": timer.total(),
    }
    return report, mg


@dataclass
class Run:
    """Everything a ``gclosure run`` computed: the report, the tier-1 mode graph, the tier-2
    evaluator and its verdicts (``None`` with ``tier2=False``), and the mode graph that was
    searched (tier 2's when it ran)."""

    report: dict[str, Any]
    mg1: ModeGraph
    tier2: Any = None
    verdicts: Any = None
    mg: ModeGraph | None = None


def run_report(sc: Scenario, seed: int = 0, samples: int = 6, paths: int = 3,
               tier2: bool = True, method: str = "socp", workers: int = 1,
               progress: bool | str = False, costs: Costs | None = None,
               scheduler: str | None = None, checkpoint: str | None = None,
               tier2_filter: str = "certified", budget: int = 60) -> dict[str, Any]:
    """The report of the whole pipeline (``gclosure run``); see :func:`run_pipeline`."""
    return run_pipeline(sc, seed, samples, paths, tier2, method, workers, progress, costs,
                        scheduler, checkpoint, tier2_filter, budget).report


def run_pipeline(sc: Scenario, seed: int = 0, samples: int = 6, paths: int = 3,
                 tier2: bool = True, method: str = "socp", workers: int = 1,
                 progress: bool | str = False, costs: Costs | None = None,
                 scheduler: str | None = None, checkpoint: str | None = None,
                 tier2_filter: str = "certified", budget: int = 60,
                 certificates: bool = False) -> Run:
    """:func:`count_report`, then tier 2 over every tier-1 mode class, the mode graph and the
    search on the tier-2 mode set.  ``tier2_filter`` is ``sampled`` or ``certified``
    (:class:`~gclosure.tier2.Tier2Settings`), ``budget`` the certified filter's cells per class;
    ``certificates`` keeps the certified filter's certificates (``run.verdicts.certificates``,
    written by ``--out`` and re-checked by ``gclosure verify``).

    ``workers``/``scheduler`` say where tier 2 runs (:mod:`gclosure.parallel`); ``checkpoint``
    is a directory for resumable tier-2 results (:mod:`gclosure.checkpoint`), ``None`` for
    none.  Neither changes the report."""
    timer = Timer()
    st = EnumerationSettings(seed=seed)
    report, mg1 = count_report(sc, st, timer, Tier1Settings(samples=samples, seed=seed),
                               paths=paths, costs=costs, searching=not tier2, progress=progress,
                               workers=workers, scheduler=scheduler)
    report["settings"]["tier2"] = ({"method": method, "filter": tier2_filter,
                                    **({"budget": budget} if tier2_filter == "certified" else {})}
                                   if tier2 else None)
    if not tier2:
        report["timings_s"] = timer.total()
        return Run(report, mg1, mg=mg1)
    from .tier2 import Tier2, Tier2Settings

    ms, gcr = mg1.ms, mg1.gcr
    with timer.stage("tier2"):
        t2 = Tier2(mg1, Tier2Settings(samples=samples, seed=seed, method=method,
                                      filter=tier2_filter, budget=budget,
                                      certificates=certificates and tier2_filter == "certified"))
        ck = None
        if checkpoint is not None:
            from .checkpoint import Checkpoint, tier2_key

            ck = Checkpoint(checkpoint, sc.name, tier2_key(t2), mg1.M.shape)
        with reporting(progress), stage("tier 2", total=mg1.M.shape[0], unit="ECF") as tick:
            res = t2.run(progress=tick, workers=workers, scheduler=scheduler, checkpoint=ck)
        if ck is not None and t2.resumed:
            n_ecfs = int(mg1.M.any(axis=1).sum())
            log(f"tier 2: resumed {t2.resumed} of {n_ecfs} ECFs from checkpoint {ck.path}",
                progress)
    mult = ms.mult
    n1 = report["counts"]["modes_tier1"]
    kept = _labelled(res.keep, mult)
    undet = _labelled(res.undetermined, mult)
    with timer.stage("transitions"), reporting(progress), stage("mode graph, tier 2"):
        mg2 = ModeGraph(ms, gcr, mg1.costs, keep=res.keep)
        report["counts"]["modes_tier2"] = kept
        report["counts"]["transitions_tier2"] = mg2.transitions()
    report["tier2"] = {"samples": samples, "method": method, "pruned": n1 - kept,
                       "undetermined": undet, "classes": int(mg1.M.sum()),
                       "classes_pruned": int(mg1.M.sum() - res.keep.sum()),
                       "solves": res.solves, "implied": res.implied}
    if tier2_filter == "certified":
        report["tier2"] = {"filter": "certified", "budget": budget, **report["tier2"],
                           "closed": _labelled(res.closed, mult),
                           "classes_closed": int((res.closed & mg1.M).sum()),
                           "classes_undetermined": int(res.undetermined.sum()),
                           "cells": res.cells, "reused_certificates": res.reused,
                           "unresolved_share": round(res.unresolved / max(1, int(res.undetermined.sum())), 6)}
    if sc.initial is not None and sc.goal is not None:
        for which, mode in (("initial", sc.initial), ("goal", sc.goal)):
            loc = mg2._loc(mode)
            if loc is None:
                report["search"] = {"tier": 2, "least_cost": None, "steps": None,
                                    "least_cost_paths": 0, "paths": [],
                                    "reason": f"the task's {which} mode is pruned by tier 2 "
                                              + ("(certified: no configuration of it is "
                                                 "gravity-closed)" if tier2_filter == "certified"
                                                 else "(no sampled configuration is "
                                                 "gravity-closed)")}
                break
        else:
            with timer.stage("search"), reporting(progress), stage("search, tier 2"):
                report["search"] = search(mg2, sc.initial, sc.goal, k=paths, tier=2).to_json()
    report["timings_s"] = timer.total()
    if t2.resumed:  # tier 2's time is then only the part not read back
        report["timings_s"]["tier2_resumed_ecfs"] = t2.resumed
    return Run(report, mg1, t2, res, mg2)


def log(msg: str, on: bool = True) -> None:
    """A line of progress information on standard error (only when progress is shown)."""
    if on:
        sys.stderr.write(f"gclosure: {msg}\n")


def _labelled(mask: Any, mult: Any) -> int:
    return sum(int(a) * int(b) for a, b in zip(mask.sum(axis=0).tolist(), mult.tolist()))


def scenario_costs(sc: Scenario) -> Costs:
    """The step costs of the scenario's ``[settings.costs]`` (default: :class:`Costs`)."""
    d = sc.settings.get("costs")
    if not d:
        return Costs()
    try:
        return Costs.from_mapping(d, "settings.costs")
    except ScenarioError:
        raise
    except GClosureError as e:
        raise ScenarioError(f"{sc.source}: {e}") from None


def check_modes(sc: Scenario, ms: ModeSpace) -> None:
    """The task's initial and goal modes must be modes (pass accessibility and tier 1)."""
    for which, mode in (("initial", sc.initial), ("goal", sc.goal)):
        if mode is None:
            continue
        if not ms.accessible(mode.ecf, mode.rcf):
            raise ScenarioError(f"{sc.source}: task.{which}: {mode.ecf} with {mode.rcf} is not a "
                                "mode: a robot touches a primitive that lies on the environment")
        if not ms.is_mode(mode):
            dps, dac = ms.dims(mode.ecf, mode.rcf)
            raise ScenarioError(f"{sc.source}: task.{which}: {mode.ecf} with {mode.rcf} is not a "
                                f"mode: dim W^ps + dim W^ac = {dps} + {dac} < 7 (paper Eq. 5)")


def check_report(sc: Scenario, ecf: CF, rcf: CF, samples: int = 6, seed: int = 0,
                 tier2: bool = True, method: str = "socp", tier2_filter: str = "certified",
                 budget: int = 60) -> dict[str, Any]:
    """The report of ``gclosure check``: one combination, accessibility, tier-1 dimensions, and
    (for a tier-1 mode) the tier-2 status and margin."""
    from .scenario import check_ecf as _ce
    from .scenario import check_rcf as _cr

    _ce(sc, ecf, "--ecf")
    _cr(sc, rcf, "--rcf")
    res = enumerate_ecfs(sc.obj, sc.env, EnumerationSettings(seed=seed))
    if ecf.primitive() not in res.witnesses and ecf:
        raise ScenarioError(f"--ecf: {ecf} is not a geometrically valid contact formation of "
                            f"this object in this environment ({sc.name})")
    ms = ModeSpace(sc, res, Tier1Settings(samples=samples, seed=seed))
    acc = ms.accessible(ecf, rcf)
    dps, dac = ms.dims(ecf, rcf)
    ok = acc and dps + dac >= 7
    t2 = None
    if ok and tier2:
        from .tier2 import Tier2, Tier2Settings

        mg = ModeGraph(ms, gcr_graph(res, seed))
        e, c = mg.locate(Mode(ecf, rcf))
        t2s = Tier2(mg, Tier2Settings(samples=samples, seed=seed, method=method,
                                      filter=tier2_filter, budget=budget))
        if tier2_filter == "certified":
            mv = t2s.decide(e, c)
            t2 = {"filter": "certified", "status": str(mv.status), "margin": round(mv.margin, 9),
                  "samples": samples, "method": method, "why": mv.reason, "cells": mv.cells,
                  "solves": mv.solves,
                  "reused_certificates": mv.reused, "certified_cells": len(mv.certified),
                  "largest_radius_rad": round(mv.largest_radius, 6),
                  "unresolved_share": round(mv.unresolved, 6)}
            if mv.config is not None:
                t2["configuration"] = _config_json(mv.config)
        else:
            v, used = t2s.check(e, c)
            t2 = {"status": str(v.status), "margin": round(v.margin, 9), "samples": used,
                  "method": method, "why": v.reason}
    if not acc:
        blocked = sorted({pc.obj for pc in ecf
                          if (sc.obj.primitive(pc.obj).kind, sc.env.feature(pc.other).kind)
                          in BLOCKING} & {pc.obj for pc in rcf})
        why = (f"not accessible: {', '.join(blocked)} lies on the environment, so no robot can "
               "touch it")
    elif ok:
        why = f"a mode: dim W^ps + dim W^ac = {dps} + {dac} = {dps + dac} >= 7"
        if t2 is not None:
            if t2.get("filter") == "certified" and "cells" in t2:
                why += {"closed": f"; tier 2 (certified): gravity-closed — {t2['why']}",
                        "not-closed": f"; tier 2 (certified): pruned, every one of the "
                                      f"{t2['certified_cells']} cells of its cover is certified "
                                      "not closed (largest orientation radius "
                                      f"{t2['largest_radius_rad']:.3g} rad)",
                        "undetermined": f"; tier 2 (certified): undetermined (kept), "
                                        f"{t2['unresolved_share']:.1%} of the cover unresolved "
                                        f"after {t2['cells']} cells"}[t2["status"]]
            else:
                why += {"closed": f"; tier 2: gravity-closed at sample {t2['samples'] - 1} "
                                  "(counted from 0, as --sample and the figures)",
                        "not-closed": f"; tier 2: pruned, no gravity closure in {t2['samples']} "
                                      "samples",
                        "undetermined": "; tier 2: undetermined (kept)"}[t2["status"]]
    else:
        why = f"not a mode: dim W^ps + dim W^ac = {dps} + {dac} = {dps + dac} < 7 (paper Eq. 5)"
    return {
        "mode": {"ecf": ecf.strings(), "rcf": rcf.strings()},
        "accessible": bool(acc),
        "tier1": {"dim_ps": dps, "dim_ac": dac, "pass": dps + dac >= 7},
        "tier2": t2,
        "why": why,
    }


def _config_json(conf: dict) -> dict[str, Any]:
    """A closing configuration as JSON: the object pose and each robot's point, normal, axis
    (object frame, metres from the centre of mass)."""
    pose = conf["pose"]

    def r(v: Any) -> Any:
        return None if v is None else [round(float(x), 9) for x in np.asarray(v).ravel()]

    return {"rotation": [r(row) for row in pose.rotation], "translation": r(pose.translation),
            "robots": [{"primitive": prim, "point": r(p), "normal": r(n), "axis": r(a)}
                       for prim, p, n, a in conf["robots"]]}


def dumps(report: dict[str, Any]) -> str:
    """The canonical JSON text of a report (sorted keys are not used: the order is the
    documented one)."""
    return json.dumps(report, indent=2, ensure_ascii=False) + "\n"


def format_counts(report: dict[str, Any]) -> str:
    rows = [(k, v) for k, v in report["counts"].items() if v is not None]
    w = max(len(k) for k, _ in rows)
    lines = [f"scenario {report['scenario']}"]
    lines += [f"  {k:<{w}}  {v if v is not None else '-':>12}" for k, v in rows]
    t2 = report.get("tier2")
    if t2 and t2.get("filter") == "certified":
        lines.append(f"  tier 2 (certified, budget {t2['budget']} cells): closed {t2['closed']}, "
                     f"pruned {t2['pruned']}, undetermined {t2['undetermined']} labelled modes "
                     f"(classes {t2['classes_closed']} / {t2['classes_pruned']} / "
                     f"{t2['classes_undetermined']} of {t2['classes']}); {t2['cells']} cells, "
                     f"{t2['solves']} solves, {t2['reused_certificates']} reused certificates, "
                     f"{t2['implied']} implied; unresolved share of undetermined covers "
                     f"{t2['unresolved_share']:.3f}")
    elif t2:
        lines.append(f"  tier 2: {t2['samples']} samples per class ({t2['method']}); pruned "
                     f"{t2['pruned']} labelled modes ({t2['classes_pruned']} of {t2['classes']} "
                     f"classes), {t2['undetermined']} undetermined (kept); {t2['solves']} solves, "
                     f"{t2['implied']} implied by monotonicity")
    found = report.get("search")
    if found is not None:
        lines.append(f"  {'least_cost':<{w}}  {_dash(found['least_cost']):>12}")
        lines.append(f"  {'least_cost_paths':<{w}}  {found['least_cost_paths']:>12}")
        lines.append(format_paths(found))
    t = report.get("timings_s", {})
    if t:
        lines.append("  time " + ", ".join(f"{k} {v:.2f} s" for k, v in t.items()))
    return "\n".join(lines)


def _dash(v: Any) -> str:
    return "-" if v is None else str(v)


def format_paths(found: dict[str, Any]) -> str:
    """The ``search`` block as tables in the shape of the paper's Tables 2 and 4."""
    if found["least_cost"] is None:
        return f"  goal unreachable: {found.get('reason', '')}"
    out = []
    n = found["least_cost_paths"]
    out.append(f"  least cost {found['least_cost']} in {found['steps']} steps (tier {found['tier']}); "
               f"{n} least-cost path{'s' if n != 1 else ''}, {len(found['paths'])} listed")
    for i, p in enumerate(found["paths"], 1):
        rows = [("step", "ECF", "RCF", "cost", "rule")]
        for j, st in enumerate(p):
            name = "sG" if j == len(p) - 1 else f"s{j + 1}"
            rows.append((name, _cf(st["ecf"]), _cf(st["rcf"]), str(st["cost"]), st.get("rule", "")))
        widths = [max(len(r[k]) for r in rows) for k in range(5)]
        out.append(f"  path {i}")
        for r in rows:
            out.append("    " + "  ".join(x.ljust(wd) for x, wd in zip(r, widths)).rstrip())
    return "\n".join(out)


def _cf(pcs: list[str]) -> str:
    return "{" + ", ".join(pcs) + "}" if pcs else "∅"


def format_check(rep: dict[str, Any]) -> str:
    t = rep["tier1"]
    ecf = "{" + ", ".join(rep["mode"]["ecf"]) + "}" if rep["mode"]["ecf"] else "∅"
    rcf = "{" + ", ".join(rep["mode"]["rcf"]) + "}" if rep["mode"]["rcf"] else "∅"
    return "\n".join([f"ECF {ecf}", f"RCF {rcf}",
                      f"accessible  {'yes' if rep['accessible'] else 'no'}",
                      f"tier 1      dim W^ps = {t['dim_ps']}, dim W^ac = {t['dim_ac']}: "
                      f"{'pass' if t['pass'] else 'fail'}"
                      f"{'' if rep['accessible'] else ' (but the combination is not accessible)'}",
                      *([f"tier 2      {rep['tier2']['status']}, margin {rep['tier2']['margin']:.3g} "
                         f"({rep['tier2']['why']})"] if rep.get("tier2") else []),
                      f"verdict     {rep['why']}"])
