"""The pipeline: run the stages on a scenario and return typed results.

* :func:`count` — ECFs, RCFs, tier 1, the mode graph's transitions and the least-cost search
  (``gclosure count``);
* :func:`run` — then tier 2 over every tier-1 mode class, the tier-2 mode graph and the search
  on it (``gclosure run``);
* :func:`check` — one combination: accessibility, tier 1, tier 2 (``gclosure check``).

Each returns a result object (:class:`CountResult`, :class:`RunResult`, :class:`CheckResult`)
whose ``report`` is the JSON report of docs/cli.md, ``to_json()`` its canonical text and
``format()`` the command's text output.  Formatting lives in :mod:`gclosure.report`; this
module only computes.

    >>> from gclosure import load_scenario
    >>> from gclosure.pipeline import count
    >>> res = count(load_scenario("floor-box"), paths=1)
    >>> res.counts.modes_tier1, res.search.least_cost
    (690, 4)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .contacts import CF, Mode
from .defaults import BUDGET
from .ecf import ECFEnumeration, EnumerationSettings, enumerate_ecfs
from .errors import GClosureError, ScenarioError
from .gcr import gcr_graph, gcr_into
from .guards import WorkEstimate, check_mode_space, check_work, estimate_work
from .model import Scenario, check_ecf, check_rcf
from .modegraph import Costs, ModeGraph
from .progress import note, reporting, stage
from .report import dumps, format_check, format_counts
from .search import SearchResult, search
from .tier1 import BLOCKING, ModeSpace, Tier1Settings

__all__ = ["CheckResult", "CountResult", "Counts", "RunResult", "Timer", "check", "count",
           "run", "scenario_costs"]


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


# ---------------------------------------------------------------------------- results


@dataclass(frozen=True)
class Counts:
    """The ``counts`` block of a report (method.md §10); the tier-2 figures are ``None`` when
    tier 2 did not run."""

    primitive_cfs: int
    ecfs: int
    rcfs: int
    combinations: int
    modes_tier1: int
    modes_tier2: int | None
    transitions_all_pairs: int
    transitions_tier1: int
    transitions_tier2: int | None


class _Result:
    report: dict[str, Any]

    def to_json(self) -> str:
        """The report as the canonical JSON text ``--json`` writes."""
        return dumps(self.report)


@dataclass
class CountResult(_Result):
    """What :func:`count` computed: the report, the tier-1 mode graph, the search (``None``
    without a task, or when not searched) and the size and time estimated before tier 1."""

    report: dict[str, Any]
    mode_graph: ModeGraph
    search: SearchResult | None = None
    work: WorkEstimate | None = None

    @property
    def counts(self) -> Counts:
        return Counts(**self.report["counts"])

    def format(self) -> str:
        """The text ``gclosure count`` (or ``run``) prints."""
        return format_counts(self.report)


@dataclass
class RunResult(CountResult):
    """What :func:`run` computed: as :class:`CountResult` (``mode_graph`` is tier 1's), and the
    tier-2 evaluator and its verdicts (``None`` without tier 2) and the mode graph that was
    searched (tier 2's when it ran)."""

    tier2: Any = None
    verdicts: Any = None
    searched_graph: ModeGraph | None = None
    #: the transition verifier of the search (None unless transitions were verified)
    verifier: Any = None

    def evaluator(self) -> Any:
        """The tier-2 evaluator whose configurations figures draw: the run's own, or (without
        tier 2) a sampled one with the run's samples and seed, for drawing only."""
        if self.tier2 is not None:
            return self.tier2
        from .tier2 import Tier2, Tier2Settings

        st = self.report["settings"]
        return Tier2(self.mode_graph, Tier2Settings(filter="sampled", samples=st["samples"],
                                                    seed=st["seed"]))


@dataclass
class CheckResult(_Result):
    """What :func:`check` found for one combination: the report (``mode``, ``accessible``,
    ``tier1``, ``tier2``, ``why``)."""

    report: dict[str, Any]

    @property
    def accessible(self) -> bool:
        return bool(self.report["accessible"])

    @property
    def is_mode(self) -> bool:
        """Accessible and through tier 1."""
        return self.accessible and bool(self.report["tier1"]["pass"])

    @property
    def status(self) -> str | None:
        """Tier 2's verdict (``closed``, ``not-closed``, ``undetermined``), ``None`` when tier
        2 was not asked for or the combination is not a mode."""
        t2 = self.report.get("tier2")
        return None if t2 is None else str(t2["status"])

    @property
    def why(self) -> str:
        return str(self.report["why"])

    def format(self) -> str:
        """The text ``gclosure check`` prints."""
        return format_check(self.report)


# ---------------------------------------------------------------------------- count


def count(sc: Scenario, settings: EnumerationSettings | None = None,
          timer: Timer | None = None, tier1: Tier1Settings | None = None, paths: int = 3,
          costs: Costs | None = None, searching: bool = True, progress: bool | str = False,
          workers: int = 1, scheduler: str | None = None,
          on_estimate: Callable[[WorkEstimate], None] | None = None,
          tier2_filter: str | None = None) -> CountResult:
    """ECFs, RCFs, tier 1, the mode graph's transitions and the least-cost search of ``sc``.
    ``progress`` shows the stages on standard error (see :mod:`gclosure.progress`);
    ``workers``/``scheduler`` share the GCR graph's witness searches (the result does not
    depend on them).

    Before tier 1 the work is sized and its time estimated (:func:`gclosure.guards.
    estimate_work`, including tier 2 with ``tier2_filter``): ``on_estimate`` receives the
    estimate (``gclosure --verbose`` prints it), and work estimated beyond
    ``GCLOSURE_TIME_LIMIT`` (24 h) is refused with a :class:`~gclosure.errors.ResourceError`
    that names the setting to lower."""
    with reporting(progress):
        return _count(sc, settings, timer, tier1, paths, costs, searching, workers, scheduler,
                      on_estimate, tier2_filter)


def _count(sc: Scenario, settings: EnumerationSettings | None, timer: Timer | None,
           tier1: Tier1Settings | None, paths: int, costs: Costs | None, searching: bool,
           workers: int = 1, scheduler: str | None = None,
           on_estimate: Callable[[WorkEstimate], None] | None = None,
           tier2_filter: str | None = None) -> CountResult:
    timer = timer or Timer()
    st = settings or EnumerationSettings()
    t1 = tier1 or Tier1Settings(seed=st.seed)
    costs = costs or scenario_costs(sc)
    with timer.stage("ecfs"):
        res = enumerate_ecfs(sc.obj, sc.env, st, workers=workers if scheduler is None else 1)
    _check_task(sc, res)
    n_ecfs = res.count_ecfs()
    check_mode_space(sc, n_ecfs)  # memory first: its message is the more specific
    work = estimate_work(sc, n_ecfs, len(res.witnesses), t1.samples, tier2_filter,
                         workers if scheduler is None else 1)
    if on_estimate is not None:
        on_estimate(work)
    check_work(sc, work)
    with timer.stage("tier1"), stage("tier 1"):
        ms = ModeSpace(sc, res, t1)
        c = ms.counts()
    _check_modes(sc, ms)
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
            "ecfs": n_ecfs,
            "rcfs": c["rcfs"],
            "combinations": c["combinations"],
            "modes_tier1": c["modes_tier1"],
            "modes_tier2": None,
            "transitions_all_pairs": c["transitions_all_pairs"],
            "transitions_tier1": transitions,
            "transitions_tier2": None,
        },
        "gcr": gcr_summary(gcr),
        "tier2": None,
        "search": found.to_json() if found is not None else None,
        "timings_s": timer.total(),
    }
    return CountResult(report, mg, found, work)


def gcr_summary(gcr: Any) -> dict[str, Any]:
    """The report's ``gcr`` block: the GCR graph's edges and the decision on its candidate
    pairs (docs/gcr.md): confirmed (the edges), refuted (per rule) and undecided, with the
    undecided pairs (A, B) as sorted PC strings."""
    pairs = gcr.graph.get("pairs", {})
    return {"edges": gcr.number_of_edges(),
            "confirmed": pairs.get("confirmed", gcr.number_of_edges()),
            "refuted": pairs.get("refuted", 0),
            "refuted_by": dict(gcr.graph.get("refuted_by", {})),
            "undecided": pairs.get("undecided", 0),
            "undecided_pairs": [[a.strings(), b.strings()]
                                for a, b in gcr.graph.get("undecided", [])]}


# ---------------------------------------------------------------------------- run


def run(sc: Scenario, seed: int = 0, samples: int = 6, paths: int = 3, tier2: bool = True,
        method: str = "socp", workers: int = 1, progress: bool | str = False,
        costs: Costs | None = None, scheduler: str | None = None,
        checkpoint: str | None = None, tier2_filter: str = "certified", budget: int = BUDGET,
        certificates: bool = False,
        on_estimate: Callable[[WorkEstimate], None] | None = None,
        transitions: str = "verified") -> RunResult:
    """:func:`count`, then tier 2 over every tier-1 mode class, the mode graph and the search
    on the tier-2 mode set.  ``tier2_filter`` is ``sampled`` or ``certified``
    (:class:`~gclosure.tier2.Tier2Settings`), ``budget`` the certified filter's cells per class;
    ``certificates`` keeps the certified filter's certificates (``result.verdicts.certificates``,
    written by ``--out`` and re-checked by ``gclosure verify``).

    ``workers``/``scheduler`` say where tier 2 runs (:mod:`gclosure.parallel`); ``checkpoint``
    is a directory for resumable tier-2 results (:mod:`gclosure.checkpoint`), ``None`` for
    none.  Neither changes the report.  ``on_estimate`` and the time limit are as in
    :func:`count`, with tier 2 in the estimate.

    ``transitions="verified"`` (the default) searches over verified transitions only
    (:mod:`gclosure.transitions`, lazily: :func:`gclosure.search.search`); ``"unverified"``
    over every transition of the tier-2 mode graph."""
    if transitions not in ("verified", "unverified"):
        raise GClosureError(f"transitions must be 'verified' or 'unverified', got "
                            f"{transitions!r}")
    timer = Timer()
    st = EnumerationSettings(seed=seed)
    counted = count(sc, st, timer, Tier1Settings(samples=samples, seed=seed), paths=paths,
                    costs=costs, searching=not tier2, progress=progress, workers=workers,
                    scheduler=scheduler, on_estimate=on_estimate,
                    tier2_filter=tier2_filter if tier2 else None)
    report, mg1 = counted.report, counted.mode_graph
    report["settings"]["tier2"] = ({"method": method, "filter": tier2_filter,
                                    **({"budget": budget} if tier2_filter == "certified" else {}),
                                    "transitions": transitions}
                                   if tier2 else None)
    if not tier2:
        report["timings_s"] = timer.total()
        return RunResult(report, mg1, counted.search, counted.work, searched_graph=mg1)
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
        with reporting(progress):
            with stage("tier 2", total=mg1.M.shape[0], unit="ECF") as tick:
                res = t2.run(progress=tick, workers=workers, scheduler=scheduler, checkpoint=ck)
            if ck is not None and t2.resumed:
                n_ecfs = int(mg1.M.any(axis=1).sum())
                note(f"tier 2: resumed {t2.resumed} of {n_ecfs} ECFs from checkpoint {ck.path}")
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
                           "unresolved_share": round(res.unresolved
                                                     / max(1, int(res.undetermined.sum())), 6)}
    found = None
    verifier = None
    if sc.initial is not None and sc.goal is not None:
        for which, mode in (("initial", sc.initial), ("goal", sc.goal)):
            if mg2.find(mode) is None:
                report["search"] = {"tier": 2, "least_cost": None, "steps": None,
                                    "least_cost_paths": 0, "paths": [],
                                    "reason": f"the task's {which} mode is pruned by tier 2 "
                                              + ("(certified: no configuration of it is "
                                                 "gravity-closed)" if tier2_filter == "certified"
                                                 else "(no sampled configuration is "
                                                 "gravity-closed)")}
                break
        else:
            if transitions == "verified":
                from .transitions import TransitionVerifier

                # forked local workers only: on a Dask cluster the search's checks stay here
                verifier = TransitionVerifier(t2, seed, workers if scheduler is None else 1)
            with timer.stage("search"), reporting(progress), stage("search, tier 2"):
                found = search(mg2, sc.initial, sc.goal, k=paths, tier=2, verifier=verifier)
                report["search"] = found.to_json()
    report["timings_s"] = timer.total()
    if t2.resumed:  # tier 2's time is then only the part not read back
        report["timings_s"]["tier2_resumed_ecfs"] = t2.resumed
    return RunResult(report, mg1, found, counted.work, t2, res, mg2, verifier)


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
        raise ScenarioError(f"{sc.where}: {e}") from None


def _check_task(sc: Scenario, res: ECFEnumeration) -> None:
    """The task's initial and goal ECFs must be geometrically valid contact formations."""
    valid = set(res.witnesses)
    for which, mode in (("initial", sc.initial), ("goal", sc.goal)):
        if mode is None or not mode.ecf:
            continue
        if mode.ecf.primitive() not in valid:
            raise ScenarioError(
                f"{sc.where}: task.{which}.ecf: {mode.ecf} is not a geometrically valid contact "
                "formation of this object in this environment")


def _check_modes(sc: Scenario, ms: ModeSpace) -> None:
    """The task's initial and goal modes must be modes (pass accessibility and tier 1)."""
    for which, mode in (("initial", sc.initial), ("goal", sc.goal)):
        if mode is None:
            continue
        if not ms.accessible(mode.ecf, mode.rcf):
            raise ScenarioError(f"{sc.where}: task.{which}: {mode.ecf} with {mode.rcf} is not a "
                                "mode: a robot touches a primitive that lies on the environment")
        if not ms.is_mode(mode):
            dps, dac = ms.dims(mode.ecf, mode.rcf)
            raise ScenarioError(f"{sc.where}: task.{which}: {mode.ecf} with {mode.rcf} is not a "
                                f"mode: dim W^ps + dim W^ac = {dps} + {dac} < 7 (paper Eq. 5)")


# ---------------------------------------------------------------------------- check


def check(sc: Scenario, ecf: CF, rcf: CF, samples: int = 6, seed: int = 0, tier2: bool = True,
          method: str = "socp", tier2_filter: str = "certified", budget: int = BUDGET
          ) -> CheckResult:
    """One combination: accessibility, tier-1 dimensions and, for a tier-1 mode, tier 2's
    verdict and margin, with the reason.  The mode is located without the whole GCR graph:
    tier 2 reads only the edges into the mode's primitive CF (:func:`gclosure.gcr.gcr_into`),
    searched pair by pair with the streams the whole graph uses."""
    check_ecf(sc, ecf, "--ecf")
    check_rcf(sc, rcf, "--rcf")
    res = enumerate_ecfs(sc.obj, sc.env, EnumerationSettings(seed=seed))
    if ecf.primitive() not in res.witnesses and ecf:
        raise ScenarioError(f"--ecf: {ecf} is not a geometrically valid contact formation of "
                            f"this object in this environment ({sc.name})")
    ms = ModeSpace(sc, res, Tier1Settings(samples=samples, seed=seed), only=ecf.primitive())
    acc = ms.accessible(ecf, rcf)
    dps, dac = ms.dims(ecf, rcf)
    ok = acc and dps + dac >= 7
    t2: dict[str, Any] | None = None
    if ok and tier2:
        from .tier2 import Tier2, Tier2Settings

        mg = ModeGraph(ms, gcr_into(res, ecf.primitive(), seed))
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
            why += _tier2_why(t2)
    else:
        why = f"not a mode: dim W^ps + dim W^ac = {dps} + {dac} = {dps + dac} < 7 (paper Eq. 5)"
    return CheckResult({
        "mode": {"ecf": ecf.strings(), "rcf": rcf.strings()},
        "accessible": bool(acc),
        "tier1": {"dim_ps": dps, "dim_ac": dac, "pass": dps + dac >= 7},
        "tier2": t2,
        "why": why,
    })


def _tier2_why(t2: dict[str, Any]) -> str:
    status = str(t2["status"])
    if t2.get("filter") == "certified":
        return {"closed": f"; tier 2 (certified): gravity-closed — {t2['why']}",
                "not-closed": f"; tier 2 (certified): pruned, every one of the "
                              f"{t2['certified_cells']} cells of its cover is certified "
                              "not closed (largest orientation radius "
                              f"{t2['largest_radius_rad']:.3g} rad)",
                "undetermined": f"; tier 2 (certified): undetermined (kept), "
                                f"{t2['unresolved_share']:.1%} of the cover unresolved "
                                f"after {t2['cells']} cells"}[status]
    used = int(t2["samples"])
    return {"closed": f"; tier 2: gravity-closed at sample {used - 1} "
                      "(counted from 0, as --sample and the figures)",
            "not-closed": f"; tier 2: pruned, no gravity closure in {used} samples",
            "undetermined": "; tier 2: undetermined (kept)"}[status]


def _config_json(conf: dict[str, Any]) -> dict[str, Any]:
    """A closing configuration as JSON: the object pose and each robot's point, normal, axis
    (object frame, metres from the centre of mass)."""
    pose = conf["pose"]

    def r(v: Any) -> Any:
        return None if v is None else [round(float(x), 9) for x in np.asarray(v).ravel()]

    return {"rotation": [r(row) for row in pose.rotation], "translation": r(pose.translation),
            "robots": [{"primitive": prim, "point": r(p), "normal": r(n), "axis": r(a)}
                       for prim, p, n, a in conf["robots"]]}
