"""The command line as a user runs it, and the README's commands and snippet."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from gclosure.cli import main

ROOT = Path(__file__).resolve().parents[1]


def test_list(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [ln.split()[0] for ln in lines] == ["corner", "corner-small", "crate", "floor-box",
                                               "hex-drum", "step", "step-manipulators"]


def test_describe_corner(capsys):
    assert main(["describe", "corner"]) == 0
    out = capsys.readouterr().out
    assert "f2   face   at (+0, +0, -0.75)  normal (+0, +0, -1)" in out
    assert "r7..r9  transporter: passive, universal-joint" in out
    assert "initial: ECF {(f1,F2)dn, (f2,F3)st, (f6,F1)dn}  RCF ∅" in out


def _strip_timings(rep: dict) -> dict:
    rep = dict(rep)
    rep.pop("timings_s")
    return rep


def test_count_json_is_exact_and_deterministic(tmp_path, capsys):
    f1, f2 = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["count", "floor-box", "--json", str(f1)]) == 0
    assert main(["count", "floor-box", "--json", str(f2)]) == 0
    a, b = json.loads(f1.read_text()), json.loads(f2.read_text())
    assert _strip_timings(a) == _strip_timings(b)
    assert a["counts"]["primitive_cfs"] == 26 and a["counts"]["ecfs"] == 53
    assert all(type(v) is int for v in a["counts"].values() if v is not None)
    capsys.readouterr()
    assert main(["count", "floor-box", "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["scenario"] == "floor-box"


def test_task_ecfs_are_checked(tmp_path, capsys):
    text = (ROOT / "src/gclosure/scenarios/step.toml").read_text()
    p = tmp_path / "st.toml"
    # two contacts with one solid: refused when loading
    p.write_text(text.replace('"(f2,F3)st"', '"(f2,F3)st", "(e5,F2)st"'))
    assert main(["describe", str(p)]) == 2
    assert "a convex object meets a convex solid in one contact" in capsys.readouterr().err
    # well-formed but geometrically impossible: the bottom face on the floor and on the step top
    p.write_text(text.replace('"(f2,F3)st"', '"(f2,F1)st", "(f2,F3)st"'))
    assert main(["count", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "task.goal.ecf: {(f2,F1)st, (f2,F3)st} is not a geometrically valid contact" in err


def test_bad_seed(capsys):
    assert main(["count", "floor-box", "--seed", "-1"]) == 2
    assert "--seed must be >= 0" in capsys.readouterr().err


def test_readme_commands_and_snippet():
    readme = (ROOT / "README.md").read_text()
    cmds = re.findall(r"```bash\n(.*?)```", readme, re.DOTALL)[0].strip().splitlines()
    assert cmds[0] == "python -m pip install -e . && gclosure count corner"
    assert cmds[1] == ('python -m pip install -e ".[dev]" && python -m mypy src && '
                       'python -m pytest -q -n 2 --dist loadfile')
    assert cmds[1] in (ROOT / ".ci/run").read_text()
    snippet = re.findall(r"```python\n(.*?)```", readme, re.DOTALL)[0]
    r = subprocess.run([sys.executable, "-c", snippet], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    out = r.stdout.splitlines()
    assert out[:3] == ["26 53", "690 1740", "4 8"]
    r = subprocess.run([sys.executable, "-m", "gclosure", "count", "corner"], capture_output=True,
                       text=True)
    assert r.returncode == 0 and re.search(r"primitive_cfs\s+1134\n", r.stdout)


def test_scenario_settings_are_the_defaults(tmp_path, capsys):
    text = (ROOT / "src/gclosure/scenarios/floor-box.toml").read_text()
    p = tmp_path / "fb.toml"
    p.write_text(text + "\n[settings]\nsamples = 3\nseed = 4\npaths = 1\n"
                 "[settings.costs]\n\"2a\" = 2\n")
    costs = {"1a": 1, "1b": 0, "2a": 2, "2b": 1, "2c": 0}
    assert main(["count", str(p), "--json", "-"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["settings"] == {"samples": 3, "seed": 4, "paths": 1, "costs": costs}
    assert len(rep["search"]["paths"]) == 1 and rep["search"]["least_cost"] == 2 + 2 + 2
    assert main(["count", str(p), "--samples", "5", "--paths", "0", "--json", "-"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["settings"] == {"samples": 5, "seed": 4, "paths": 0, "costs": costs}
    assert rep["search"]["paths"] == []


def test_reports_do_not_depend_on_the_hash_seed():
    """Same inputs and seed, same report, whatever PYTHONHASHSEED (set iteration order)."""
    outs = []
    for h in ("1", "2"):
        env = {**os.environ, "PYTHONHASHSEED": h}
        r = subprocess.run([sys.executable, "-m", "gclosure", "run", "floor-box", "--json", "-"],
                           capture_output=True, text=True, env=env)
        assert r.returncode == 0, r.stderr
        rep = json.loads(r.stdout)
        rep.pop("timings_s")
        outs.append(rep)
    assert outs[0] == outs[1]


BAD_INVOCATIONS = [
    [],
    ["nosuch"],
    ["count"],
    ["count", "no-such-scenario"],
    ["count", "floor-box", "--samples", "0"],
    ["count", "floor-box", "--samples", "abc"],
    ["count", "floor-box", "--samples", "100000000"],
    ["count", "floor-box", "--seed", "-1"],
    ["count", "floor-box", "--paths", "-1"],
    ["count", "floor-box", "--workers", "0"],
    ["count", "floor-box", "--json", "/nonexistent-dir/r.json"],
    ["count", "floor-box", "--bogus"],
    ["describe", "/nonexistent-dir/s.toml"],
    ["describe", "/"],
    ["run", "floor-box", "--workers", "0"],
    ["run", "floor-box", "--method", "qp"],
    ["run", "floor-box", "--checkpoint", "x", "--no-checkpoint"],
    ["check", "floor-box"],
    ["check", "floor-box", "--ecf", "(f9,F1)st", "--rcf", ""],
    ["check", "floor-box", "--ecf", "(f2,F1", "--rcf", ""],
    ["check", "floor-box", "--ecf", "(f2,F1)xx", "--rcf", ""],
    ["check", "floor-box", "--ecf", "(f2,F7)st", "--rcf", ""],
    ["check", "floor-box", "--ecf", "(f2,F1)st", "--rcf", "(f1,r9)ac"],
    ["check", "floor-box", "--ecf", "(f2,F1)st", "--rcf", "(f1,r1)ps"],
    ["check", "floor-box", "--ecf", "(f2,F1)st, (f3,F1)st", "--rcf", ""],
]


@pytest.mark.parametrize("argv", BAD_INVOCATIONS, ids=lambda a: " ".join(a) or "(none)")
def test_every_command_line_error_is_one_line_with_status_2(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as e:  # argparse's own errors leave through SystemExit
        code = e.code
    assert code == 2
    err = capsys.readouterr().err
    assert err.startswith("gclosure: ") and err.count("\n") == 1, err
    assert "Traceback" not in err and "internal error" not in err


def test_progress_bars_only_on_request(capsys):
    """Bars go to standard error for stages over a second; when it is not a terminal (as under
    pytest) a short run prints nothing (plain lines are for long stages only)."""
    import time

    from gclosure.progress import reporting, stage

    with reporting(True), stage("a long stage", total=2, unit="step") as tick:
        time.sleep(1.3)
        tick(1)
        time.sleep(0.6)
        tick(1)
    with reporting(True), stage("a short stage", total=1) as tick:
        tick(1)
    err = capsys.readouterr().err
    assert "a long stage" in err and "step" in err
    assert "a short stage" not in err
    assert main(["count", "floor-box"]) == 0
    assert capsys.readouterr().err == ""


def test_describe_shows_a_crate_face_and_edge_at_the_centre_of_their_corners(tmp_path, capsys):
    p = tmp_path / "crate.toml"
    p.write_text('[object]\nbox = [0.4, 0.3, 0.2]\n'
                 '[[environment.solid]]\nname = "floor"\n'
                 'faces = [{ normal = [0, 0, 1], point = [0, 0, 0], mu = 0.5 }]\n'
                 '[[environment.solid]]\nname = "crate"\n'
                 'box = { min = [0.5, -0.25, 0], max = [1.0, 0.25, 0.5] }\nmu = 0.5\n',
                 encoding="utf-8")
    assert main(["describe", str(p)]) == 0
    lines = capsys.readouterr().out.splitlines()
    top = [s for s in lines if "of crate" in s and "normal (+0, +0, +1)" in s]
    assert len(top) == 1 and "at (+0.75, +0, +0.5)" in top[0], top
    # the top edge along y at x = 1: the centre of its two corners
    edge = [s for s in lines if "edge" in s and "at (+1, +0, +0.5)" in s]
    assert len(edge) == 1 and "direction (+0, " in edge[0], lines
    assert any("(unbounded)" in s and "of floor" in s for s in lines)


def test_progress_lines_when_standard_error_is_not_a_terminal(capsys, monkeypatch):
    """Not a terminal (a log file, CI): one plain line when a long stage ends and one every
    LINE_EVERY seconds while it runs — here both thresholds are 0 so that every stage of a
    short run counts as long; --quiet prints none."""
    import gclosure.progress as progress

    monkeypatch.setattr(progress, "LINE_AFTER", 0.0)
    monkeypatch.setattr(progress, "LINE_EVERY", 0.0)
    assert main(["run", "floor-box", "--no-checkpoint", "--tier2", "sampled"]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err and all(line.startswith("gclosure: ") for line in err)
    assert any(line.startswith("gclosure: tier 2: done, ") and " ECF " in line for line in err)
    assert any(line.startswith("gclosure: tier 2: ") and " of " in line for line in err)
    assert main(["run", "floor-box", "--no-checkpoint", "--tier2", "sampled", "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_bounds_and_interruptions_are_one_line(capsys, monkeypatch):
    """--workers far beyond the machine (local processes), --no-figures without --out: one
    line, exit 2, before any work; Ctrl-C exits 130, as shells expect."""
    import gclosure.cli as cli

    assert main(["run", "floor-box", "--workers", "100000"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("gclosure: --workers 100000 is more than 4 "
                                               "processes per core")
    assert main(["run", "floor-box", "--workers", "100000", "--scheduler", "local"]) == 2
    capsys.readouterr()
    assert main(["run", "floor-box", "--no-figures"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "gclosure: --no-figures needs --out DIR (figures are only drawn there)"]

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_run", interrupted)
    assert main(["count", "floor-box"]) == 130
    assert capsys.readouterr().err == "gclosure: interrupted\n"
