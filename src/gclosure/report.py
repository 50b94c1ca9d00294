"""The JSON report (interfaces.md) and its human-readable tables."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from typing import Any

from .ecf import ECFEnumeration, EnumerationSettings, enumerate_ecfs
from .errors import ScenarioError
from .scenario import Scenario

__all__ = ["Timer", "count_report", "dumps", "format_counts"]


@dataclass
class Timer:
    """Wall-clock timings per stage, reported under ``timings_s``."""

    stages: dict[str, float] = field(default_factory=dict)
    _t0: float = field(default_factory=time.perf_counter)

    def stage(self, name: str) -> "_Stage":
        return _Stage(self, name)

    def total(self) -> dict[str, float]:
        out = {k: round(v, 3) for k, v in self.stages.items()}
        out["total"] = round(time.perf_counter() - self._t0, 3)
        return out


class _Stage:
    def __init__(self, timer: Timer, name: str) -> None:
        self.timer, self.name = timer, name

    def __enter__(self) -> "_Stage":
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
                 timer: Timer | None = None) -> tuple[dict[str, Any], ECFEnumeration]:
    """Enumerate the ECFs of ``sc`` and build the report of ``gclosure count``."""
    timer = timer or Timer()
    st = settings or EnumerationSettings()
    with timer.stage("ecfs"):
        res = enumerate_ecfs(sc.obj, sc.env, st)
    check_task(sc, res)
    report: dict[str, Any] = {
        "scenario": sc.name,
        "settings": {"seed": st.seed},
        "counts": {
            "primitive_cfs": len(res.witnesses),
            "ecfs": res.count_ecfs(),
        },
        "timings_s": timer.total(),
    }
    return report, res


def dumps(report: dict[str, Any]) -> str:
    """The canonical JSON text of a report (sorted keys are not used: the order is the
    documented one)."""
    return json.dumps(report, indent=2, ensure_ascii=False) + "\n"


def format_counts(report: dict[str, Any]) -> str:
    rows = [(k, v) for k, v in report["counts"].items()]
    w = max(len(k) for k, _ in rows)
    lines = [f"scenario {report['scenario']}"]
    lines += [f"  {k:<{w}}  {v if v is not None else '-':>12}" for k, v in rows]
    t = report.get("timings_s", {})
    if t:
        lines.append("  time " + ", ".join(f"{k} {v:.2f} s" for k, v in t.items()))
    return "\n".join(lines)
