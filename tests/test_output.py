"""`gclosure run SCENARIO --out DIR`: the report, the Markdown summary, the mode classes, the
explicit graph and the figures — each checked against an independent reading of the run."""

from __future__ import annotations

import json

import networkx as nx
import numpy as np
import pytest

from gclosure.cli import main
from gclosure.contacts import Mode, parse_cf
from gclosure.export import node_id, read_classes

mpl = pytest.importorskip("matplotlib")
from matplotlib.image import imread  # noqa: E402

from PIL import Image  # noqa: E402

from gclosure import animate, render  # noqa: E402
from gclosure.scenario import load_scenario  # noqa: E402


def _mode(step: dict) -> Mode:
    return Mode(parse_cf(", ".join(step["ecf"]), "ecf"), parse_cf(", ".join(step["rcf"]), "rcf"))


@pytest.fixture(scope="module")
def corner_small(tmp_path_factory):
    d = tmp_path_factory.mktemp("corner-small")
    code = main(["run", "corner-small", "--tier2", "sampled", "--out", str(d / "out"),
                 "--json", str(d / "r.json"), "--quiet", "--no-checkpoint"])
    assert code == 0
    return d


@pytest.fixture(scope="module")
def floor_box(tmp_path_factory):
    d = tmp_path_factory.mktemp("floor-box")
    assert main(["run", "floor-box", "--out", str(d / "out"), "--quiet", "--no-checkpoint"]) == 0
    return d / "out"


def _not_blank(img: np.ndarray, what: str, min_ink: float = 0.03, min_colours: int = 50) -> None:
    rgb = (img[..., :3] * 255).astype(np.uint8) if img.dtype != np.uint8 else img[..., :3]
    bg = np.array([255, 255, 255])
    ink = (np.abs(rgb.astype(int) - bg).sum(axis=2) > 30).mean()
    colours = len(np.unique(rgb.reshape(-1, 3), axis=0))
    assert ink > min_ink, f"{what}: only {ink:.1%} of the pixels are drawn"
    assert colours > min_colours, f"{what}: only {colours} colours"


def test_out_dir_has_every_file(corner_small):
    out = corner_small / "out"
    assert (out / "report.json").is_file() and (out / "summary.md").is_file()
    assert (out / "classes.npz").is_file()
    figs = sorted(p.name for p in (out / "figures").iterdir())
    rep = json.loads((out / "report.json").read_text())
    n = len(rep["search"]["paths"])
    moving = ["gif", "mp4"] if animate.ffmpeg_available() else ["gif"]
    assert figs == sorted(["counts.png", "initial.png", "goal.png",
                           *[f"path-{i}.{x}" for i in range(1, n + 1) for x in ["png", *moving]]])
    # the report in --out is the report of --json (timings aside: the same run, written twice)
    other = json.loads((corner_small / "r.json").read_text())
    assert rep == other
    # corner-small has more modes than --out draws as an explicit graph: said, not silently
    assert not (out / "graph.graphml").exists()
    assert "graph.graphml not written" in (out / "summary.md").read_text()


def test_figures_are_real_images_of_the_run(corner_small):
    out = corner_small / "out"
    rep = json.loads((out / "report.json").read_text())
    path = rep["search"]["paths"][0]
    dpi = 100
    for name in ("counts.png", "initial.png", "goal.png", "path-1.png"):
        with open(out / "figures" / name, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n", name
    img = imread(out / "figures" / "path-1.png")
    # the strip is the figure render.plan_figure draws from the path's plan file: same size, one
    # frame per step, and every frame has content of its own
    doc = json.loads((out / "plans" / "path-1.json").read_text())
    sc = load_scenario(rep["scenario"])
    fig = render.plan_figure(doc, sc)
    w, h = fig.get_size_inches() * dpi
    assert img.shape[:2] == (round(h), round(w))
    _not_blank(img, "path-1.png")
    frames = [ax for ax in fig.axes if getattr(ax, "name", "") == "3d"]
    assert len(frames) == len(path)
    H, W = img.shape[:2]
    for k, ax in enumerate(frames):
        b = ax.get_position()
        crop = img[int(H * (1 - b.y1)):int(H * (1 - b.y0)), int(W * b.x0):int(W * b.x1)]
        _not_blank(crop, f"path-1.png frame {k + 1}", min_ink=0.05, min_colours=30)
    for name in ("initial.png", "goal.png", "counts.png"):
        im = imread(out / "figures" / name)
        assert im.shape[0] >= 300 and im.shape[1] >= 400, (name, im.shape)
        _not_blank(im, name)
    # the animation of every plan: a GIF with the frames animate plans for it
    for i in range(1, len(rep["search"]["paths"]) + 1):
        doc = json.loads((out / "plans" / f"path-{i}.json").read_text())
        with Image.open(out / "figures" / f"path-{i}.gif") as gif:
            assert gif.format == "GIF" and gif.n_frames == len(animate.frames(doc, sc))


def test_summary_has_the_papers_tables(corner_small):
    rep = json.loads((corner_small / "out" / "report.json").read_text())
    md = (corner_small / "out" / "summary.md").read_text()
    c = rep["counts"]
    assert f"| modes | {c['combinations']:,} combinations | {c['modes_tier1']:,} | " \
           f"{c['modes_tier2']:,} |" in md
    assert f"| transitions | {c['transitions_all_pairs']:,} pairs | {c['transitions_tier1']:,} | " \
           f"{c['transitions_tier2']:,} |" in md
    for i, p in enumerate(rep["search"]["paths"], 1):
        assert f"### Path {i}" in md and f"](figures/path-{i}.png)" in md
        assert f"[path-{i}.gif](figures/path-{i}.gif)" in md
        for j, s in enumerate(p):
            name = "s_G" if j == len(p) - 1 else f"s_{j + 1}"
            ecf = "{" + ", ".join(s["ecf"]) + "}" if s["ecf"] else "∅"
            assert f"| {name} | {ecf} |" in md
    if not animate.ffmpeg_available():  # said in the summary, as other outputs not written
        assert "path-K.mp4 not written: ffmpeg is not available" in md


def test_classes_file_recounts_the_report(corner_small):
    rep = json.loads((corner_small / "out" / "report.json").read_text())
    z = read_classes(corner_small / "out" / "classes.npz")
    with np.load(corner_small / "out" / "classes.npz", allow_pickle=False) as raw:
        assert all(raw[k].dtype != object for k in raw.files)
    st = z["tier2_status"]
    assert set(np.unique(st)) <= {0, 1, 2}
    assert int(z["multiplicity"].sum()) == rep["counts"]["modes_tier1"]
    assert int(z["multiplicity"][st != 0].sum()) == rep["counts"]["modes_tier2"]
    assert int(z["multiplicity"][st == 2].sum()) == rep["tier2"]["undetermined"]
    assert len(st) == rep["tier2"]["classes"]
    assert int((st == 0).sum()) == rep["tier2"]["classes_pruned"]
    assert ((z["dim_ps"].astype(int) + z["dim_ac"]) >= 7).all()
    # the initial mode's row is there, decoded from the tables
    init = rep["search"]["paths"][0][0]
    ecf = "{" + ", ".join(init["ecf"]) + "}" if init["ecf"] else "∅"
    rows = np.flatnonzero(z["ecf_strings"][z["ecf"]] == ecf)
    assert len(rows) and (z["class_counts"][z["rcf_class"][rows]].sum(axis=1) == 0).any()


def test_graphml_is_the_searched_graph(floor_box):
    rep = json.loads((floor_box / "report.json").read_text())
    G = nx.read_graphml(floor_box / "graph.graphml")
    assert G.number_of_nodes() == rep["counts"]["modes_tier2"]
    assert G.number_of_edges() == rep["counts"]["transitions_tier2"]
    p = rep["search"]["paths"][0]
    a, b = node_id(_mode(p[0])), node_id(_mode(p[-1]))
    # the graph holds every transition; the search used the verified ones only, so the graph's
    # optimum is the unverified one, and the listed path is one of the graph's paths
    unverified = rep["search"]["transitions"]["unverified"]["least_cost"]
    assert nx.shortest_path_length(G, a, b, weight="cost") == unverified
    assert sum(s["cost"] for s in p) == rep["search"]["least_cost"] >= unverified
    for s, t in zip(p, p[1:]):  # every listed step is an edge with its rule and cost
        d = G.edges[node_id(_mode(s)), node_id(_mode(t))]
        assert (d["rule"], d["cost"]) == (t["rule"], t["cost"])


def test_no_tier2_out_and_no_figures(tmp_path):
    assert main(["run", "floor-box", "--no-tier2", "--out", str(tmp_path / "o"), "--no-figures",
                 "--quiet"]) == 0
    z = read_classes(tmp_path / "o" / "classes.npz")
    assert (z["tier2_status"] == -1).all()
    assert not any((tmp_path / "o" / "figures").iterdir())
    assert "tier 2 not run" in (tmp_path / "o" / "summary.md").read_text()


def test_unwritable_out_is_one_line(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["run", "floor-box", "--no-tier2", "--out", str(f / "sub"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"gclosure: --out {f / 'sub'}: cannot create")
