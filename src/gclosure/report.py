"""The JSON report (interfaces.md) as text: canonical JSON and the commands' tables.

This module only formats; :mod:`gclosure.pipeline` computes the reports.
"""

from __future__ import annotations

import json
from typing import Any

__all__ = ["LEGEND", "dumps", "format_check", "format_counts", "format_paths"]

#: the notation of the text output, printed first by ``count`` and ``run``
LEGEND = ("legend: f/e/v object face/edge/vertex, F/E/V environment's; (f2,F1)st: f2 on F1, "
          "static, dn sliding\n"
          "        (f1,r1)ac: robot r1 on f1, active, ps passive; "
          "transitions_all_pairs = C(combinations, 2)")


#: how many undecided GCR pairs the text table lists (the JSON report lists all)
UNDECIDED_SHOWN = 10


def dumps(report: dict[str, Any]) -> str:
    """The canonical JSON text of a report (sorted keys are not used: the order is the
    documented one)."""
    return json.dumps(report, indent=2, ensure_ascii=False) + "\n"


def format_counts(report: dict[str, Any]) -> str:
    rows = [(k, v) for k, v in report["counts"].items() if v is not None]
    w = max(len(k) for k, _ in rows)
    lines = [LEGEND, f"scenario {report['scenario']}"]
    lines += [f"  {k:<{w}}  {v if v is not None else '-':>12}" for k, v in rows]
    g = report.get("gcr")
    if g:
        by = ", ".join(f"{k} {v}" for k, v in g["refuted_by"].items())
        lines.append(f"  GCR graph: {g['edges']} edges; candidate pairs confirmed {g['confirmed']}, "
                     f"refuted {g['refuted']}{f' ({by})' if by else ''}, "
                     f"undecided {g['undecided']}")
        for a, b in g["undecided_pairs"][:UNDECIDED_SHOWN]:
            lines.append(f"    undecided {_cf(a)} -> {_cf(b)}")
        if g["undecided"] > UNDECIDED_SHOWN:
            lines.append(f"    ... and {g['undecided'] - UNDECIDED_SHOWN} more (--json lists all)")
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
    tr = found.get("transitions")
    if tr:
        u = tr["unverified"]
        out.append(f"  over verified transitions: {tr['checked']} checked, {tr['rejected']} "
                   f"rejected in {tr['rounds']} rounds; without verification: least cost "
                   f"{_dash(u['least_cost'])}, {u['least_cost_paths']} "
                   f"path{'s' if u['least_cost_paths'] != 1 else ''}")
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
