"""Figures (gclosure.render): real PNGs of the expected size, not blank, the closure forces of a
closed mode drawn and balanced, a path strip with one axes per step, a counts bar per count.

floor-box and a small scenario written here ("lifted": a floor, three transporters under f2, one
six-axis manipulator; builds in under a second) carry most tests; corner-small (walls, sliding
contacts, the task's least-cost path) is built once, without its GCR graph (tier 2 then samples
only the ECFs' own witnesses, which is all a drawing needs).
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.image import imread  # noqa: E402

from gclosure import render  # noqa: E402
from gclosure.contacts import Mode, parse_cf  # noqa: E402
from gclosure.errors import GClosureError, LabelError  # noqa: E402
from gclosure.pipeline import count  # noqa: E402
from gclosure.scenario import load_scenario  # noqa: E402
from gclosure.tier2 import Tier2, Tier2Settings  # noqa: E402

LIFTED = """\
name = "lifted"
description = "A box on a floor, three transporters under f2 and one six-axis manipulator."

[object]
box = [0.6, 0.4, 0.8]
mass = 20.0

[[environment.solid]]
name = "floor"
faces = [{ label = "F1", normal = [0, 0, 1], point = [0, 0, 0], mu = 0.5 }]

[[robots]]                # r1 … r3
name = "transporter"
role = "passive"
model = "universal-joint"
count = 3
primitives = ["f2"]
max_per_primitive = 3
mu = 0.8

[[robots]]                # r4
name = "manipulator"
role = "active"
model = "six-axis"
count = 1
primitives = ["f3", "f5"]
max_per_primitive = 1
mu = 0.5
pad = [0.12, 0.12]
"""


def M(ecf: str, rcf: str) -> Mode:
    return Mode(parse_cf(ecf, "ecf"), parse_cf(rcf, "rcf"))


@pytest.fixture(scope="module")
def floor_box():
    _counted = count(load_scenario("floor-box"), paths=3)
    report, mg = _counted.report, _counted.mode_graph
    return report, Tier2(mg, Tier2Settings(filter="sampled", samples=6, seed=0))


@pytest.fixture(scope="module")
def lifted(tmp_path_factory):
    path = tmp_path_factory.mktemp("scenario") / "lifted.toml"
    path.write_text(LIFTED, encoding="utf-8")
    mg = count(load_scenario(path), paths=1, searching=False).mode_graph
    return Tier2(mg, Tier2Settings(filter="sampled", samples=6, seed=0))


@pytest.fixture(scope="module")
def corner_small(shared):
    import networkx as nx

    from gclosure.modegraph import ModeGraph

    ms = shared.mode_space("corner-small")  # ModeSpace(load_scenario("corner-small")), read-only
    gcr = nx.Graph()
    gcr.add_nodes_from(ms.pcf_list)  # no GCR edges: tier 2 samples the ECFs' own witnesses
    return Tier2(ModeGraph(ms, gcr), Tier2Settings(filter="sampled", samples=6, seed=0))


def png(fig, tmp_path, name: str, dpi: int = 60) -> np.ndarray:
    """Save, read back, check it is a real, non-blank image of figsize × dpi pixels."""
    out = render.save(fig, tmp_path / name, dpi=dpi)
    assert out.exists() and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = imread(out)
    w, h = fig.get_size_inches()
    assert img.shape[:2] == (round(h * dpi), round(w * dpi))
    rgb = (img[..., :3] * 255).round().astype(np.uint8).reshape(-1, 3)
    colours = np.unique(rgb, axis=0)
    assert len(colours) > 150, f"{name}: only {len(colours)} colours"
    background = (rgb >= 250).all(axis=1)
    assert (~background).mean() > 0.08, f"{name}: almost blank"
    return img


def balanced(info) -> None:
    """The drawn closure forces (world frame, units of mg) balance in force and torque."""
    assert info.applied
    com = next(p for k, p, _ in info.applied if k == "gravity")
    F = sum(f for _, _, f in info.applied)
    T = sum(np.cross(p - com, f) for _, p, f in info.applied)
    assert np.abs(F).max() < 1e-6 and np.abs(T).max() < 1e-6
    g = next(f for k, _, f in info.applied if k == "gravity")
    assert g == pytest.approx([0.0, 0.0, -1.0], abs=1e-9)  # the weight, straight down


# ---------------------------------------------------------------------------- mode figures


def test_box_at_rest_is_a_real_picture_with_its_contact_forces(floor_box, tmp_path):
    _, t2 = floor_box
    fig = render.mode_figure(t2, M("(f2,F1)st", ""))
    png(fig, tmp_path, "rest.png")
    (info,) = fig.gclosure_frames
    assert info.status == "closed" and info.sample == 0
    # four corners of f2 on the floor, each sticking with a friction cone and a force
    assert (info.env_points, info.sticking_points, info.sliding_points) == (4, 4, 0)
    assert info.cones == 4 and info.force_arrows == 4 and info.axis_arrows == 0
    balanced(info)
    assert info.forces["(f2,F1)st"] == pytest.approx(1.0)  # the floor carries the weight
    texts = [t.get_text() for t in fig.texts]
    assert "{(f2,F1)st}" in texts and "∅" in texts  # ECF and RCF in canonical strings
    assert any("gravity-closed" in t for t in texts)
    labels = {t.get_text() for t in fig.axes[0].texts}
    assert {"f2", "f3", "f5", "mg"} <= labels | {s.strip("()") for s in labels}
    assert any(s.startswith("F1") for s in labels)


def test_closed_mode_with_two_robots_draws_their_forces(floor_box, tmp_path):
    _, t2 = floor_box
    fig = render.mode_figure(t2, M("(e1,F1)st", "(f2,r1)ac, (f5,r2)ac"), title="two pushers")
    png(fig, tmp_path, "two.png")
    (info,) = fig.gclosure_frames
    assert info.status == "closed" and info.robots == ("r1", "r2")
    # two ends of e1 on the floor + one force per pusher, drawn as arrows
    assert info.force_arrows == 4 and info.axis_arrows == 0
    assert info.forces["(f2,r1)ac"] > 0 and info.forces["(f5,r2)ac"] > 0
    balanced(info)
    assert fig.get_suptitle() == "two pushers"


def test_mode_that_is_not_closed_shows_robot_axes(floor_box, tmp_path):
    _, t2 = floor_box
    fig = render.mode_figure(t2, M("(e5,F1)st", "(f1,r1)ac"))
    png(fig, tmp_path, "tip.png")
    (info,) = fig.gclosure_frames
    assert info.status == "not-closed"
    assert info.force_arrows == 0 and info.axis_arrows == 1 and not info.applied
    assert any("not closed" in t.get_text() for t in fig.texts)


def test_certified_figure_draws_the_configuration_the_search_found(floor_box, tmp_path):
    """The mode above, with the certified filter: no structured sample holds it, the search
    finds a tilt that does (tests/test_certified.py); the figure draws that configuration — its
    generators read from the configuration's sources — with forces that balance."""
    report, t2s = floor_box
    t2 = Tier2(t2s.mg, Tier2Settings(filter="certified", samples=6, seed=0))
    fig = render.mode_figure(t2, M("(e5,F1)st", "(f1,r1)ac"))
    png(fig, tmp_path, "tip-certified.png")
    (info,) = fig.gclosure_frames
    assert info.status == "closed" and info.sample is None
    assert info.force_arrows >= 3 and info.forces["(f1,r1)ac"] > 0
    balanced(info)
    assert any("tier 2 (certified)" in t.get_text() for t in fig.texts)
    # the drawn pose is the one decide() found
    e, c = t2.mg.locate(M("(e5,F1)st", "(f1,r1)ac"))
    mv = t2.decide(e, c)
    assert mv.status == "closed" and mv.config is not None


def test_sample_argument(floor_box):
    _, t2 = floor_box
    m = M("(e1,F1)st", "(f2,r1)ac, (f5,r2)ac")
    default = render.mode_figure(t2, m).gclosure_frames[0]
    v, used = t2.check(*t2.mg.locate(m))
    assert default.sample == used - 1
    other = render.mode_figure(t2, m, sample=0).gclosure_frames[0]
    assert other.sample == 0
    for bad in (-1, 6, 1.5, True):
        with pytest.raises(GClosureError, match="sample must be an integer in 0..5"):
            render.mode_figure(t2, m, sample=bad)


def test_empty_ecf_is_drawn_lifted_on_its_robots(lifted, tmp_path):
    fig = render.mode_figure(lifted, M("", "(f2,r1)ps, (f2,r2)ps, (f2,r3)ps"))
    png(fig, tmp_path, "empty.png")
    (info,) = fig.gclosure_frames
    assert info.status == "closed" and info.env_points == 0
    assert info.robots == ("r1", "r2", "r3") and info.cones == 3 and info.force_arrows == 3
    assert info.lifted > 0
    balanced(info)
    assert "∅" in [t.get_text() for t in fig.texts]


def test_sliding_contacts_and_a_six_axis_pad(lifted, tmp_path):
    fig = render.mode_figure(lifted, M("(f2,F1)dn", "(f3,r4)ac"))
    png(fig, tmp_path, "slide.png")
    (info,) = fig.gclosure_frames
    assert (info.env_points, info.sticking_points, info.sliding_points) == (4, 0, 4)
    assert info.cones == 4  # the pad's four corners; none at the sliding contacts
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert any("sliding" in t for t in legend) and not any("sticking" in t for t in legend)
    six = render.mode_figure(lifted, M("(e5,F1)st", "(f5,r4)ac")).gclosure_frames[0]
    assert six.status == "closed" and six.force_arrows == 2 + 4
    balanced(six)


def test_not_a_mode_is_refused_with_the_reason(floor_box):
    _, t2 = floor_box
    with pytest.raises(LabelError, match=r"is not a mode of this scenario \(tier 1"):
        render.mode_figure(t2, M("(e5,F1)dn", "(f6,r1)ac, (f5,r2)ac"))
    with pytest.raises(GClosureError, match="f9"):
        render.mode_figure(t2, M("(f9,F1)st", ""))
    with pytest.raises(GClosureError, match="not a mode"):
        render.mode_figure(t2, "(f2,F1)st")  # type: ignore[arg-type]


# ---------------------------------------------------------------------------- paths, counts


def test_path_strip_of_the_least_cost_path(floor_box, tmp_path):
    report, t2 = floor_box
    steps = report["search"]["paths"][0]
    fig = render.path_figure(t2, steps)
    png(fig, tmp_path, "path.png", dpi=40)
    assert len(fig.axes) == len(steps) == len(fig.gclosure_frames)
    texts = [t.get_text() for t in fig.texts]
    assert texts[0] == "s1" and "sG · cost 1 · rule 2a" in texts
    assert "s2 · cost 1 · rule 2a" in texts
    # a lone floor has no centre: every frame keeps its place, with a view box of one size
    # around its object; one row up to five steps
    sizes = {tuple(round(float(np.diff(lim)[0]), 9) for lim in
                   (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())) for ax in fig.axes}
    assert len(sizes) == 1
    assert not any(i.slid for i in fig.gclosure_frames)
    assert len({round(ax.get_position().y0, 6) for ax in fig.axes}) == 1
    # the same as passing modes, costs and rules
    modes = [M(", ".join(s["ecf"]), ", ".join(s["rcf"])) for s in steps]
    again = render.path_figure(t2, modes, [s["cost"] for s in steps],
                               [s.get("rule", "") for s in steps])
    assert [t.get_text() for t in again.texts][:3] == texts[:3]


def _overlapping_labels(fig) -> list[tuple[str, str]]:
    """Pairs of labels of one 3-D frame whose drawn boxes overlap."""
    import itertools

    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    bad = []
    for ax in fig.axes:
        if getattr(ax, "name", "") != "3d":
            continue
        boxes = [(t.get_text(), t.get_window_extent(r)) for t in ax.texts if t.get_text()]
        bad += [(a, b) for (a, x), (b, y) in itertools.combinations(boxes, 2) if x.overlaps(y)]
    return bad


def test_labels_do_not_overlap_in_tier2_figures(floor_box, corner_small):
    report, t2 = floor_box
    assert _overlapping_labels(render.path_figure(t2, report["search"]["paths"][0])) == []
    assert _overlapping_labels(render.mode_figure(t2, M("(e1,F1)st", "(f2,r1)ac, (f5,r2)ac"))) == []
    sc = corner_small.ms.sc
    fig = render.mode_figure(corner_small, sc.initial)
    assert _overlapping_labels(fig) == []
    # a corner of walls has a centre: the frame may be slid towards it, and then says so
    info = fig.gclosure_frames[0]
    assert (info.slid > 0) == any("slid" in t.get_text() for t in fig.texts)


def test_long_paths_wrap_and_bad_paths_are_refused(floor_box):
    report, t2 = floor_box
    p = report["search"]["paths"][0]
    modes = [M(", ".join(s["ecf"]), ", ".join(s["rcf"])) for s in p + p[::-1][1:]]
    assert len(modes) == 9
    fig = render.path_figure(t2, modes)
    assert len(fig.axes) == 9
    assert len({round(ax.get_position().y0, 6) for ax in fig.axes}) == 2
    with pytest.raises(GClosureError, match="at least one mode"):
        render.path_figure(t2, [])
    with pytest.raises(GClosureError, match="2 modes but 1 costs"):
        render.path_figure(t2, modes[:2], costs=[0])
    with pytest.raises(LabelError, match="is not a mode"):
        render.path_figure(t2, [modes[0], M("", "")])


def test_counts_figure_has_one_bar_per_count(floor_box, tmp_path):
    report, _ = floor_box
    fig = render.counts_figure(report)
    png(fig, tmp_path, "counts.png", dpi=50)
    c = report["counts"]
    assert c["modes_tier2"] is None and c["transitions_tier2"] is None
    assert [k for k, _ in fig.gclosure_bars] == ["combinations", "modes_tier1",
                                                 "transitions_all_pairs", "transitions_tier1"]
    ax = fig.axes[0]
    assert len(ax.patches) == 4 and ax.get_yscale() == "log"
    texts = {t.get_text() for t in ax.texts}
    assert {f"{c[k]:,}" for k, _ in fig.gclosure_bars} <= texts  # exact integers
    full = dict(report, counts=dict(c, modes_tier2=600, transitions_tier2=0))
    fig = render.counts_figure(full)
    assert len(fig.axes[0].patches) == 6 and "0" in {t.get_text() for t in fig.axes[0].texts}
    with pytest.raises(GClosureError, match="no counts block"):
        render.counts_figure({"scenario": "x"})
    with pytest.raises(GClosureError, match="non-negative integer"):
        render.counts_figure({"counts": {"modes_tier1": -3}})


def test_save_checks_dpi_and_creates_directories(floor_box, tmp_path):
    report, _ = floor_box
    fig = render.counts_figure(report)
    out = render.save(fig, tmp_path / "a" / "b" / "counts.png", dpi=30)
    w, h = fig.get_size_inches()
    assert out.is_file() and imread(out).shape[:2] == (round(h * 30), round(w * 30))
    with pytest.raises(GClosureError, match="dpi"):
        render.save(fig, tmp_path / "x.png", dpi=0)


def test_figures_render_in_threads(floor_box, tmp_path):
    report, t2 = floor_box
    errors: list[BaseException] = []

    def work(i: int) -> None:
        try:
            fig = (render.counts_figure(report) if i % 2 else
                   render.mode_figure(t2, M("(f2,F1)st", "")))
            render.save(fig, tmp_path / f"t{i}.png", dpi=30)
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors
    assert all((tmp_path / f"t{i}.png").stat().st_size > 1000 for i in range(4))


def test_import_is_lazy_and_pyplot_is_never_used():
    code = textwrap.dedent("""
        import sys
        import gclosure.render as r
        assert "matplotlib" not in sys.modules, "importing gclosure.render imported matplotlib"
        r.counts_figure({"scenario": "x", "counts": {"combinations": 10, "modes_tier1": 3}})
        assert "matplotlib.pyplot" not in sys.modules, "pyplot was imported"
    """)
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr


# ---------------------------------------------------------------------------- corner-small


def test_corner_small_task_path_and_walls(corner_small, tmp_path):
    t2 = corner_small
    sc = t2.ms.sc
    # the task's least-cost path (count_report's search block on corner-small)
    path = [sc.initial, M("(f1,F2)dn, (f2,F3)st, (f6,F1)dn", "(f3,r1)ac"),
            M("(f1,F2)dn, (e5,F3)st", "(f3,r1)ac"), sc.goal]
    fig = render.path_figure(t2, path, costs=[0, 1, 1, 1], rules=["", "2a", "1a", "2b"])
    png(fig, tmp_path, "corner-path.png", dpi=40)
    assert len(fig.axes) == 4
    first = fig.gclosure_frames[0]
    # against two frictionless walls (sliding, normals only) on a floor (sticking, cones)
    assert first.status == "closed"
    assert first.sliding_points == 8 and first.sticking_points == 4 and first.cones == 4
    balanced(first)
    assert fig.gclosure_frames[-1].robots == ("r1", "r3")
    labels = {t.get_text() for t in fig.axes[0].texts}
    assert {"F1  μ=0", "F2  μ=0", "F3  μ=0.5"} <= labels
