"""``gclosure run --out DIR``: the report, a Markdown summary, the mode classes, the explicit
graph of a small scenario, the plans, the figures and the plans' animations, in one directory
(docs/getting-started.md).  The path figures and animations are drawn from the plan files as
written, so they show what the plans say."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from .errors import GClosureError
from .progress import stage
from .pipeline import RunResult

__all__ = ["GRAPHML_LIMIT", "format_summary", "write_out"]

#: --out writes graph.graphml only up to this many labelled modes (building the explicit graph
#: takes about 0.4 ms a mode; see gclosure.export.write_graphml for bigger graphs)
GRAPHML_LIMIT = 20_000


def write_out(run: RunResult, directory: str | Path, figures: bool = True) -> list[Path]:
    """Write every output of a run into ``directory`` (created if needed); returns the files."""
    from .export import write_classes, write_graphml

    out = Path(directory)
    try:
        (out / "figures").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise GClosureError(f"--out {directory}: cannot create the directory "
                            f"({exc.strerror})") from None
    rep = run.report
    notes: dict[str, str] = {}   # said on standard error and in the summary
    quiet: dict[str, str] = {}   # said in the summary only (an optional output not made)
    files = [_write(out / "report.json", run.to_json())]
    files.append(write_classes(run.mode_graph, out / "classes.npz", run.verdicts, rep["scenario"]))
    certs = getattr(run.verdicts, "certificates", None)
    if certs is not None:
        from .certificates import write_certificates

        with stage("certificates"):
            files.append(write_certificates(out / "certificates.json", run.mode_graph.ms.sc,
                                            rep["settings"], certs))
    plans: list[Path] = []
    if run.search is not None and run.search.paths:
        from .plans import write_plans

        with stage("plans", total=len(run.search.paths), unit="path"):
            plans = write_plans(run, out)
        files += plans
    plan_docs = [_read_plan(p) for p in plans]
    mg = run.searched_graph if run.searched_graph is not None else run.mode_graph
    n = mg.count_modes()
    if n <= GRAPHML_LIMIT:
        files.append(write_graphml(mg, out / "graph.graphml", limit=GRAPHML_LIMIT))
    else:
        notes["graphml"] = (f"graph.graphml not written: {n} modes, above the limit of "
                            f"{GRAPHML_LIMIT} for --out (use gclosure.export.write_graphml with a "
                            "higher limit)")
    figs: list[str] = []
    if figures:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            notes["figures"] = ("figures not drawn: matplotlib is not installed "
                                "(pip install 'gclosure[plot]')")
        else:
            figs = _figures(run, out / "figures", plan_docs)
            anims, why = _animations(run, out / "figures", plan_docs)
            figs += anims
            if why:
                quiet["mp4"] = why
            files += [out / f for f in figs]
    names = [f.relative_to(out).as_posix() if f.is_relative_to(out) else f.name for f in files]
    files.append(_write(out / "summary.md", format_summary(rep, figs, {**notes, **quiet},
                                                           names, plan_docs)))
    for msg in notes.values():
        sys.stderr.write(f"gclosure: {msg}\n")
    return files


def _write(path: Path, text: str) -> Path:
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise GClosureError(f"{path}: cannot write ({exc.strerror})") from None
    return path


def _read_plan(path: Path) -> dict[str, Any]:
    try:
        return dict(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError) as exc:
        raise GClosureError(f"{path}: cannot read the plan back ({exc})") from None


def _figures(run: RunResult, d: Path, plans: list[dict[str, Any]]) -> list[str]:
    """The PNGs; a path's strip drawn from its plan (forces in N) when there is one."""
    from . import render

    rep = run.report
    t2 = run.evaluator()
    names = []
    found = run.search
    paths = found.paths if found is not None else []
    with stage("figures", total=1 + len(paths) + 2 * bool(paths), unit="figure") as tick:
        render.save(render.counts_figure(rep), d / "counts.png")
        names.append("figures/counts.png")
        tick(1)
        if paths:
            for which, step in (("initial", paths[0][0]), ("goal", paths[0][-1])):
                render.save(render.mode_figure(t2, step[0], title=f"{which} mode"),
                            d / f"{which}.png")
                names.append(f"figures/{which}.png")
                tick(1)
        sc = run.mode_graph.ms.sc
        for i, p in enumerate(paths, 1):
            if i <= len(plans):
                fig = render.plan_figure(plans[i - 1], sc)
            else:
                fig = render.path_figure(t2, [m for m, _, _ in p], costs=[c for _, c, _ in p],
                                         rules=[r or "" for _, _, r in p])
            render.save(fig, d / f"path-{i}.png")
            names.append(f"figures/path-{i}.png")
            tick(1)
    return names


def _force(step: dict[str, Any], s: dict[str, Any]) -> str:
    """A plan step's largest robot force, 'N (mg)'; '–' without robots."""
    if not s["rcf"]:
        return "–"
    f = step.get("forces") or {}
    if f.get("status") != "balanced":
        return f"no balance ({f.get('status', 'not closed')})"
    return f"{f['largest_robot_force']:.1f} N ({f['largest_robot_force_mg']:.2f} mg)"


def _animations(run: RunResult, d: Path, plans: list[dict[str, Any]]
                ) -> tuple[list[str], str | None]:
    """``path-K.gif`` (and ``path-K.mp4`` where ffmpeg is present) for every plan; the second
    item says why no MP4 was written, None when they were (or there are no plans)."""
    from .animate import ffmpeg_available, plan_animation

    if not plans:
        return [], None
    sc = run.mode_graph.ms.sc
    mp4 = ffmpeg_available()
    names = []
    with stage("animations", total=len(plans), unit="path") as tick:
        for i, doc in enumerate(plans, 1):
            anim = plan_animation(doc, sc, d / f"path-{i}.gif", mp4=mp4)
            names.append(f"figures/path-{i}.gif")
            if anim.mp4 is not None:
                names.append(f"figures/path-{i}.mp4")
            tick(1)
    why = None if mp4 else ("path-K.mp4 not written: ffmpeg is not available (matplotlib finds "
                            "no ffmpeg writer); the animated GIFs are")
    return names, why


def _cf(pcs: list[str]) -> str:
    return "{" + ", ".join(pcs) + "}" if pcs else "∅"


def _n(v: Any) -> str:
    return "–" if v is None else f"{v:,}"


def format_summary(rep: dict[str, Any], figures: list[str] | None = None,
                   notes: dict[str, str] | None = None, files: list[str] | None = None,
                   plan_docs: list[dict[str, Any]] | None = None) -> str:
    """The run as Markdown: the counts in the shape of the paper's Tables 1 and 3, and every
    listed least-cost path in the shape of its Tables 2 and 4 — with the plans (``plan_docs``, the
    documents of ``plans/path-K.json`` in path order), each step's largest robot force."""
    figures = figures or []
    notes = notes or {}
    c = rep["counts"]
    st = rep["settings"]
    t2 = rep.get("tier2")
    L = [f"# gclosure run: {rep['scenario']}", ""]
    L.append(f"Settings: {st['samples']} samples per mode class, seed {st['seed']}, "
             f"{st['paths']} paths listed; tier 2 "
             f"{'by ' + t2['method'].upper() if t2 else 'not run'}; step costs "
             + ", ".join(f"{k} {v}" for k, v in st.get("costs", {}).items()) + ".")
    L += ["", "## Counts (the shape of the paper's Tables 1 and 3)", "",
          "| | all candidates | tier 1: rank test (paper) | tier 2: gravity closure |",
          "|---|---:|---:|---:|",
          f"| modes | {_n(c['combinations'])} combinations | {_n(c['modes_tier1'])} | "
          f"{_n(c['modes_tier2'])} |",
          f"| transitions | {_n(c['transitions_all_pairs'])} pairs | {_n(c['transitions_tier1'])} | "
          f"{_n(c['transitions_tier2'])} |", "",
          f"Primitive ECFs {_n(c['primitive_cfs'])}; ECFs after the static/dynamic split "
          f"{_n(c['ecfs'])} (∅ included); labelled RCFs {_n(c['rcfs'])}; ECF–RCF combinations "
          f"passing accessibility {_n(c['combinations'])}."]
    if t2 and t2.get("filter") == "certified":
        L += ["", f"Tier 2 (certified, {t2['method'].upper()}, budget {t2['budget']} cells per "
                  f"class): closed {_n(t2['closed'])}, pruned {_n(t2['pruned'])} and "
                  f"undetermined (kept) {_n(t2['undetermined'])} labelled modes "
                  f"({_n(t2['classes_closed'])} / {_n(t2['classes_pruned'])} / "
                  f"{_n(t2['classes_undetermined'])} of {_n(t2['classes'])} classes).  Closed: "
                  "at a configuration found and re-checked; pruned: every cell of a cover of "
                  "the mode's configurations certified not closed; "
                  f"{_n(t2['cells'])} cells, {_n(t2['solves'])} conic programs solved, "
                  f"{_n(t2['reused_certificates'])} certificates reused, {_n(t2['implied'])} "
                  "verdicts implied by monotonicity."]
    elif t2:
        L += ["", f"Tier 2 ({t2['samples']} sampled configurations per mode class, "
                  f"{t2['method'].upper()}): pruned {_n(t2['pruned'])} labelled modes "
                  f"({_n(t2['classes_pruned'])} of {_n(t2['classes'])} classes); "
                  f"{_n(t2['undetermined'])} undetermined and kept; {_n(t2['solves'])} conic "
                  f"programs solved, {_n(t2['implied'])} verdicts implied by monotonicity."]
    if "figures/counts.png" in figures:
        L += ["", "![counts before and after each tier](figures/counts.png)"]
    found = rep.get("search")
    L += ["", "## Least-cost manipulation sequences", ""]
    if found is None:
        L.append("The scenario has no task (initial and goal modes), so nothing was searched.")
    elif found["least_cost"] is None:
        L.append(f"The goal is unreachable from the initial mode (tier {found['tier']}): "
                 f"{found.get('reason', '')}.")
    else:
        n = found["least_cost_paths"]
        L.append(f"Searched the tier-{found['tier']} mode graph. Least cost {found['least_cost']} "
                 f"in {found['steps']} steps; {n:,} least-cost path{'s' if n != 1 else ''}, "
                 f"the first {len(found['paths'])} listed (the shape of the paper's Tables 2 "
                 "and 4).")
        tr = found.get("transitions")
        if tr:
            u = tr["unverified"]
            L.append("")
            L.append(f"Only verified transitions were used (docs/plans.md): {tr['checked']:,} "
                     f"transitions checked, {tr['rejected']:,} rejected (no configuration found "
                     f"that links the two modes), in {tr['rounds']} rounds.  Without "
                     f"verification the least cost is {_n(u['least_cost'])} with "
                     f"{_n(u['least_cost_paths'])} least-cost paths.")
        for which in ("initial", "goal"):
            f = f"figures/{which}.png"
            if f in figures:
                L += ["", f"![{which} mode]({f})"]
        for i, p in enumerate(found["paths"], 1):
            doc = plan_docs[i - 1] if plan_docs and i <= len(plan_docs) else None
            L += ["", f"### Path {i}", "",
                  "| step | ECF | RCF | cost | rule |" + (" largest robot force |" if doc else ""),
                  "|---|---|---|---:|---|" + ("---:|" if doc else "")]
            for j, s in enumerate(p):
                name = "s_G" if j == len(p) - 1 else f"s_{j + 1}"
                row = (f"| {name} | {_cf(s['ecf'])} | {_cf(s['rcf'])} | {s['cost']} | "
                       f"{s.get('rule') or '–'} |")
                if doc:
                    row += f" {_force(doc['steps'][j], s)} |"
                L.append(row)
            f = f"figures/path-{i}.png"
            if f in figures:
                L += ["", f"![path {i}]({f})"]
            moving = [m for m in (f"figures/path-{i}.gif", f"figures/path-{i}.mp4")
                      if m in figures]
            if moving:
                L += ["", "Animated: " + ", ".join(f"[{Path(m).name}]({m})" for m in moving)
                      + " (the object through the plan's configurations, with its robots and "
                      "forces)."]
    L += ["", "## Files", ""]
    desc = {"report.json": "the JSON report (docs/cli.md)",
            "classes.npz": "every tier-1 mode class with its tier-2 status, for planners "
                           "(docs/export.md; `numpy.load(..., allow_pickle=False)`)",
            "graph.graphml": "the explicit labelled mode graph (nodes: modes; edges: rule, cost)",
            "summary.md": "this page"}
    plans = [f for f in (files or []) if f.startswith("plans/")]
    for f in [*(files or []), "summary.md"]:
        if f in desc:
            L.append(f"* `{f}` — {desc[f]}")
    if plans:
        L.append(f"* `plans/` — {', '.join(Path(f).name for f in plans)}: per step of each listed "
                 "path the object pose, every contact and its force in newtons (docs/plans.md)")
    if figures:
        L.append(f"* `figures/` — {', '.join(Path(f).name for f in figures)}")
    for msg in notes.values():
        L.append(f"* {msg}")
    t = rep.get("timings_s") or {}
    if t:
        L += ["", "Timings (s): " + ", ".join(f"{k} {v:.2f}" for k, v in t.items()) + "."]
    return "\n".join(L) + "\n"

