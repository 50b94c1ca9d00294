"""Animations of plans (gclosure.animate) and the plan figures people read at a glance
(gclosure.render.plan_figure): on floor-box's first plan, the GIF's frames against the plan's
keyframes and poses, labels that do not overlap, one force scale with capped arrows marked, the
camera along the tilt edge, and no frame slid on a floor that has no centre."""

from __future__ import annotations

import copy
import itertools

import numpy as np
import pytest

pytest.importorskip("matplotlib")
from PIL import Image  # noqa: E402

from gclosure import animate, render  # noqa: E402
from gclosure.errors import GClosureError  # noqa: E402
from gclosure.pipeline import run  # noqa: E402
from gclosure.plans import plan_json  # noqa: E402
from gclosure.scenario import load_scenario  # noqa: E402


@pytest.fixture(scope="module")
def floor_box():
    """floor-box's run (verified transitions), its first plan and the scenario."""
    result = run(load_scenario("floor-box"), checkpoint=None, paths=1)
    return result, plan_json(result, 1), load_scenario("floor-box")


@pytest.fixture(scope="module")
def gif(floor_box, tmp_path_factory):
    _, doc, sc = floor_box
    return animate.plan_animation(doc, sc, tmp_path_factory.mktemp("anim") / "path-1.gif")


@pytest.fixture(scope="module")
def strip(floor_box):
    _, doc, sc = floor_box
    fig = render.plan_figure(doc, sc)
    fig.canvas.draw()
    return fig


def _rot_angle(q1, q2) -> float:
    """The angle (rad) between two rotations given as unit quaternions (w, x, y, z)."""
    from scipy.spatial.transform import Rotation

    a, b = (Rotation.from_quat(np.asarray(q, float), scalar_first=True) for q in (q1, q2))
    return float((a.inv() * b).magnitude())


# ---------------------------------------------------------------------------- the GIF


def test_gif_has_one_frame_per_planned_frame(floor_box, gif):
    _, doc, _ = floor_box
    keys = animate.keyframes(doc)
    steps = doc["steps"]
    # every step once, in order; the others are linking configurations of verified transitions
    assert [k.step for k in keys if k.kind == "step"] == list(range(len(steps)))
    sides = [tr[s] for tr in doc["transitions"] if tr["verified"] for s in ("from_mode", "to_mode")]
    assert all(any(k.entry is s for s in sides) for k in keys if k.kind == "link")
    assert len(steps) < len(keys) <= len(steps) + len(sides)
    S, K = len(steps), len(keys)
    expected = animate.HOLD[0] * S + animate.HOLD[1] * (K - S) + animate.BETWEEN * (K - 1)
    assert expected <= animate.MAX_FRAMES  # floor-box fits without lowering anything
    assert len(gif.frames) == expected
    with Image.open(gif.gif) as im:
        assert im.format == "GIF" and im.n_frames == expected
        assert im.size == tuple(int(x * animate.DPI) for x in animate.SIZE)
    if animate.ffmpeg_available():
        assert gif.mp4 is not None and gif.mp4.stat().st_size > 0
    else:
        assert gif.mp4 is None and gif.note == "ffmpeg is not available"


def test_frames_go_from_the_first_pose_to_the_last(floor_box, gif):
    _, doc, _ = floor_box
    first, last = doc["steps"][0]["object"], doc["steps"][-1]["object"]
    f0, f1 = gif.frames[0], gif.frames[-1]
    assert (f0.keyframe, f1.keyframe) == (0, len(gif.keyframes) - 1)
    assert np.allclose(f0.position, first["position"]) and np.allclose(f1.position, last["position"])
    assert _rot_angle(f0.quaternion, first["quaternion"]) < 1e-9
    assert _rot_angle(f1.quaternion, last["quaternion"]) < 1e-9
    # every keyframe frame is at its configuration of the plan, in the plan's order
    for fr in gif.frames:
        if fr.keyframe is not None:
            obj = gif.keyframes[fr.keyframe].entry["object"]
            assert np.allclose(fr.position, obj["position"], atol=1e-12)
            assert _rot_angle(fr.quaternion, obj["quaternion"]) < 1e-9
            robots = {c["feature"]: c for c in gif.keyframes[fr.keyframe].entry["contacts"]
                      if c["kind"] == "robot"}
            assert sorted(rp.label for rp in fr.robots) == sorted(robots)
            for rp in fr.robots:  # at their contact points of the plan
                assert np.allclose(rp.centre, robots[rp.label]["point"])
    seen = [fr.keyframe for fr in gif.frames if fr.keyframe is not None]
    assert seen == sorted(seen) and set(seen) == set(range(len(gif.keyframes)))


def test_moves_turn_about_the_pivot_and_stay_on_the_floor(floor_box, gif):
    """Every move of floor-box keeps an edge on the floor (the box tilts over it): no frame puts
    the box into the floor or lifts it off, and in-between frames turn steadily."""
    _, _, sc = floor_box
    L = sc.obj.scale
    from scipy.spatial.transform import Rotation

    for fr in gif.frames:
        R = Rotation.from_quat(fr.quaternion, scalar_first=True)
        X = R.apply(sc.obj.vertices - sc.obj.center_of_mass) + fr.position
        assert X[:, 2].min() > -1e-6 * L, fr
        assert X[:, 2].min() < 1e-6 * L, fr  # and it touches the floor throughout
    # through a move the object turns steadily away from where it was, towards where it goes
    moves: dict = {}
    for fr in gif.frames:
        if fr.move is not None:
            moves.setdefault(fr.move, []).append(fr)
    assert len(moves) == len(gif.keyframes) - 1
    for (i, j), frs in moves.items():
        a, b = (gif.keyframes[k].entry["object"]["quaternion"] for k in (i, j))
        if _rot_angle(a, b) < 1e-6:
            continue
        away = [_rot_angle(a, f.quaternion) for f in frs]
        left = [_rot_angle(f.quaternion, b) for f in frs]
        assert away == sorted(away) and left == sorted(left, reverse=True), (i, j)


def test_robots_arrive_and_leave_along_their_axes(gif, floor_box):
    """s1 → s2 adds the pusher r1: in the in-between frames it comes in along its axis, from
    less than APPROACH L away, closer each frame."""
    _, _, sc = floor_box
    L = sc.obj.scale
    arrivals = 0
    for k in range(len(gif.keyframes) - 1):
        a, b = (gif.keyframes[i].entry for i in (k, k + 1))
        ra = {c["feature"] for c in a["contacts"] if c["kind"] == "robot"}
        rb = {c["feature"]: c for c in b["contacts"] if c["kind"] == "robot"}
        for lab in set(rb) - ra:  # arriving
            moving = [f for f in gif.frames if f.move == (k, k + 1)]
            gaps = []
            for f in moving:
                (rp,) = [r for r in f.robots if r.label == lab]
                end = next(r for r in gif.frames if r.keyframe == k + 1).robots
                target = next(r for r in end if r.label == lab)
                # the object does not move here (a robot change): distance to its contact
                gap = target.centre - rp.centre
                assert np.allclose(np.cross(gap, target.axis), 0.0, atol=1e-9)  # along the axis
                gaps.append(float(np.linalg.norm(gap)))
            assert gaps == sorted(gaps, reverse=True) and gaps[0] < animate.APPROACH * L
            arrivals += 1
    assert arrivals >= 1


def test_same_plan_same_frames(floor_box, gif):
    _, doc, sc = floor_box
    again = animate.frames(doc, sc)
    assert len(again) == len(gif.frames)
    assert all(np.array_equal(a.position, b.position) and np.array_equal(a.quaternion, b.quaternion)
               for a, b in zip(again, gif.frames))


def test_max_frames_lowers_the_in_between_frames(floor_box):
    _, doc, sc = floor_box
    keys = animate.keyframes(doc)
    S, K = sum(k.kind == "step" for k in keys), len(keys)
    few = animate.frames(doc, sc, max_frames=3 * S + (K - S) + 2 * (K - 1))
    assert len(few) == 3 * S + (K - S) + 2 * (K - 1)
    least = animate.frames(doc, sc, max_frames=1)  # cannot fit: one frame per keyframe and move
    assert len(least) == 2 * K - 1


def test_bad_input_is_refused_in_one_line(floor_box, tmp_path, monkeypatch):
    _, doc, sc = floor_box
    with pytest.raises(GClosureError, match="not a gclosure plan"):
        animate.plan_animation({"steps": []}, sc, tmp_path / "x.gif")
    with pytest.raises(GClosureError, match="scenario 'floor-box', not 'corner-small'"):
        animate.plan_animation(doc, load_scenario("corner-small"), tmp_path / "x.gif")
    with pytest.raises(GClosureError, match="between must be a positive integer"):
        animate.plan_animation(doc, sc, tmp_path / "x.gif", between=0)
    broken = copy.deepcopy(doc)
    del broken["steps"][1]["object"]
    with pytest.raises(GClosureError, match="malformed"):
        animate.plan_animation(broken, sc, tmp_path / "x.gif")
    monkeypatch.setattr(animate, "ffmpeg_available", lambda: False)
    with pytest.raises(GClosureError, match="MP4 needs ffmpeg"):
        animate.plan_animation(doc, sc, tmp_path / "x.gif", mp4=True)
    assert not (tmp_path / "x.gif").exists()


# ---------------------------------------------------------------------------- plan figures


def _frames_3d(fig):
    return [ax for ax in fig.axes if getattr(ax, "name", "") == "3d"]


def test_plan_figure_labels_do_not_overlap(strip):
    renderer = strip.canvas.get_renderer()
    axes = _frames_3d(strip)
    assert len(axes) == len(strip.gclosure_frames)
    for k, ax in enumerate(axes):
        boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in ax.texts if t.get_text()]
        assert len(boxes) >= 6  # faces, contacts, the weight, the triad
        for (s, a), (u, b) in itertools.combinations(boxes, 2):
            assert not a.overlaps(b), f"frame {k + 1}: '{s}' overlaps '{u}'"
        inside = ax.bbox
        assert all(inside.x0 - 1 <= b.x0 and b.x1 <= inside.x1 + 1 for _, b in boxes)


def test_plan_figure_draws_the_plans_forces_in_newtons(floor_box, strip):
    _, doc, _ = floor_box
    W = doc["weight"]
    for st, info, ax in zip(doc["steps"], strip.gclosure_frames, _frames_3d(strip)):
        assert info.unit == "N"
        for c in st["contacts"]:
            key = f"({c['primitive']},{c['feature']}){c['state']}"
            assert info.newtons[key] == pytest.approx(np.linalg.norm(c["force"]), abs=1e-6 * W)
        # the arrows are the plan's point forces, at the figure's one scale
        drawn = sorted(m * W for _, m, _, _ in info.arrows)
        planned = sorted(float(np.linalg.norm(p["force"])) for c in st["contacts"]
                         for p in c["points"] if np.linalg.norm(p["force"]) >= 1e-9 * W)
        assert drawn == pytest.approx(planned, abs=1e-6 * W)
        robots = [t.get_text() for t in ax.texts if t.get_text().startswith("r")]
        for c in st["contacts"]:
            if c["kind"] == "robot":
                assert any(t.startswith(f"{c['feature']} ") and t.endswith(" N") for t in robots)


def test_one_force_scale_across_frames(strip):
    ratios = [length / mg for info in strip.gclosure_frames for _, mg, length, capped in info.arrows
              if not capped]
    assert len(ratios) > 10 and len({info.camera for info in strip.gclosure_frames}) > 1
    assert max(ratios) - min(ratios) < 1e-9 * max(ratios)
    assert ratios[0] == pytest.approx(render._WEIGHT_LEN)  # the weight is the gravity arrow
    legend = [t.get_text() for t in strip.legends[0].get_texts()]
    assert any("to scale: mg = gravity arrow" in t for t in legend)
    assert not any("capped" in t for t in legend)  # floor-box's steps need no capped arrow


def test_capped_arrows_are_marked(floor_box):
    """A linking configuration of floor-box's plan with forces far above the cap (the
    landing on f4 from its edge): drawn as a one-step plan, its long arrows are capped, marked
    and labelled with their values, and the legend says so."""
    _, doc, sc = floor_box
    sides = [tr[s] for tr in doc["transitions"] if tr["verified"] for s in ("from_mode", "to_mode")]
    big = max(sides, key=lambda e: max(np.linalg.norm(c["force"]) for c in e["contacts"]))
    cap_mg = render._MAX_LEN / render._WEIGHT_LEN
    assert max(np.linalg.norm(c["force"]) for c in big["contacts"]) > 2 * cap_mg * doc["weight"]
    one = dict(doc, steps=[dict(big, index=0, rule=None, cost=0)], transitions=[])
    fig = render.plan_figure(one, sc)
    (info,) = fig.gclosure_frames
    capped = [a for a in info.arrows if a[3]]
    assert capped and all(length == pytest.approx(render._MAX_LEN) for _, _, length, _ in capped)
    assert all(mg > cap_mg for _, mg, _, _ in capped)
    assert all(length / mg == pytest.approx(render._WEIGHT_LEN)
               for _, mg, length, c in info.arrows if not c)
    texts = {t.get_text() for t in _frames_3d(fig)[0].texts}
    for _, mg, _, _ in capped:  # each value in a label
        assert render.format_force(mg * doc["weight"], "N") in texts
    legend = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "capped: longer than drawn, value in the label" in legend


def test_tilt_edge_is_seen_side_on(floor_box, strip):
    from mpl_toolkits.mplot3d import proj3d

    _, doc, sc = floor_box
    tilted = 0
    for st, info, ax in zip(doc["steps"], strip.gclosure_frames, _frames_3d(strip)):
        if info.tilt_edge is None:
            assert info.camera == render._DEFAULT_CAMERA
            continue
        tilted += 1
        # the edge is one of the step's environment contacts: the object edge on the floor
        assert any(c["kind"] == "environment" and c["primitive"].startswith("e")
                   for c in st["contacts"])
        M = ax.get_proj()

        def screen(P):
            P = np.atleast_2d(P)
            x, y, _ = proj3d.proj_transform(P[:, 0], P[:, 1], P[:, 2], M)
            return ax.transData.transform(np.column_stack([x, y]))

        from scipy.spatial.transform import Rotation

        R = Rotation.from_quat(st["object"]["quaternion"], scalar_first=True)
        X = R.apply(sc.obj.vertices - sc.obj.center_of_mass) + st["object"]["position"]
        Q = screen(X)
        size = max(np.linalg.norm(a - b) for a, b in itertools.combinations(Q, 2))
        e = screen(np.array(info.tilt_edge))
        assert np.linalg.norm(e[1] - e[0]) < 0.25 * size
        # along the edge: its component across the view is small, where the usual camera sees
        # much of it
        d = np.subtract(*info.tilt_edge)

        def across(camera):
            v = render._view_dir(*camera)
            return np.linalg.norm(d - (d @ v) * v) / np.linalg.norm(d)

        assert across(info.camera) < 0.2 < 0.3 < across(render._DEFAULT_CAMERA)
    assert tilted >= 1


def test_no_frame_is_slid_on_a_lone_floor(floor_box, strip):
    result, _, _ = floor_box
    t2 = result.evaluator()
    path = result.search.paths[0]
    fig = render.path_figure(t2, [m for m, _, _ in path])
    assert all(i.slid == 0.0 for i in fig.gclosure_frames)
    for m, _, _ in path:
        mf = render.mode_figure(t2, m)
        assert mf.gclosure_frames[0].slid == 0.0
        assert not any("slid" in t.get_text() for t in mf.texts)
    assert not any("slid" in t.get_text() for t in strip.texts)


def test_plan_figure_refuses_what_is_not_a_plan(floor_box):
    _, doc, sc = floor_box
    with pytest.raises(GClosureError, match="not a gclosure plan"):
        render.plan_figure({"format": "x"}, sc)
    with pytest.raises(GClosureError, match="has no steps"):
        render.plan_figure(dict(doc, steps=[]), sc)
    broken = copy.deepcopy(doc)
    del broken["steps"][0]["contacts"][0]["points"]
    with pytest.raises(GClosureError, match="step 0 of the plan is malformed"):
        render.plan_figure(broken, sc)
