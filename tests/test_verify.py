"""Certificates on file and ``gclosure verify`` (gclosure.certificates).

The re-check is tested the way it is meant to be used — on the certificates of a real certified
run, which must all hold — and against tampering: every kind of change to a certificate that
breaks its claim must be caught (exit 1, naming it), and a file that is not a certificates file
is refused (exit 2).  The re-check must not import the tier-2 search or a conic solver.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gclosure import load_scenario
from gclosure.certificates import verify_dir, write_certificates
from gclosure.cli import main
from gclosure.contacts import Mode, parse_cf
from gclosure.modegraph import ModeGraph
from gclosure.tier1 import ModeSpace
from gclosure.tier2 import Tier2, Tier2Settings

sys.path.insert(0, str(Path(__file__).parent))

from scenes import box_against_wall  # noqa: E402

SCENARIO = box_against_wall("leaning", 0.3, 1, ["f5", "f3"], "A box on a floor with friction "
                            "against a frictionless wall, one pusher.")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A certified run of the scenario above with --out (closed classes with configurations
    and with 'by' references, pruned classes certified by counting)."""
    d = tmp_path_factory.mktemp("verify")
    scen = d / "leaning.toml"
    scen.write_text(SCENARIO)
    out = d / "out"
    assert main(["run", str(scen), "--tier2", "certified", "--out", str(out), "--no-figures",
                 "--no-checkpoint", "--quiet"]) == 0
    return out


def _doc(path: Path) -> dict:
    return json.loads((path / "certificates.json").read_text())


def _tampered(src: Path, tmp: Path, change) -> Path:
    doc = _doc(src)
    change(doc)
    out = tmp / "t"
    out.mkdir(exist_ok=True)
    (out / "certificates.json").write_text(json.dumps(doc))
    return out


def test_every_certificate_of_a_certified_run_holds(run_dir, capsys):
    doc = _doc(run_dir)
    kinds = {(c["verdict"], next(k for k in ("by", "configuration", "cover") if k in c))
             for c in doc["classes"]}
    assert {("closed", "configuration"), ("closed", "by"), ("not-closed", "cover")} <= kinds
    rep = json.loads((run_dir / "report.json").read_text())
    t2 = rep["tier2"]
    assert len(doc["classes"]) == t2["classes_closed"] + t2["classes_pruned"]
    assert main(["verify", str(run_dir)]) == 0
    out = capsys.readouterr().out
    assert f"all {len(doc['classes'])} certificates hold" in out


def _first(doc, kind):
    return next(c for c in doc["classes"] if kind in c)


@pytest.mark.parametrize("change, message", [
    (lambda d: _first(d, "configuration")["configuration"]["sources"][0]["force"].__setitem__(
        0, _first(d, "configuration")["configuration"]["sources"][0]["force"][0] + 0.05),
     "do not balance"),
    (lambda d: _first(d, "configuration")["configuration"]["translation"].__setitem__(2, 0.5),
     "the pose realises"),
    (lambda d: _first(d, "configuration")["configuration"]["sources"][0]["point"].__setitem__(
        0, 5.0), "not on"),
    (lambda d: next(c for c in d["classes"] if "configuration" in c and c["robots"])
     ["robots"][0].__setitem__(1, "f1"), "robot"),
    (lambda d: _first(d, "by").__setitem__("by", [["pusher", "f5", 1], ["pusher", "f3", 1]]),
     "the class it refers to"),
    (lambda d: _first(d, "cover").__setitem__("cover", {"counting": True, "cells": [], "y": []}),
     "root"),
    (lambda d: d["classes"].append(dict(d["classes"][0])), "listed twice"),
])
def test_a_broken_certificate_is_named(run_dir, tmp_path, change, message):
    bad = _tampered(run_dir, tmp_path, change)
    code, msg = verify_dir(bad)
    assert code == 1 and message in msg, msg
    assert msg.startswith("certificate does not hold: class ")


def test_a_file_that_is_not_a_certificates_file_exits_2(run_dir, tmp_path, capsys):
    d = tmp_path / "x"
    d.mkdir()
    assert main(["verify", str(d)]) == 2
    (d / "certificates.json").write_text("{not json")
    assert main(["verify", str(d)]) == 2
    doc = _doc(run_dir)
    doc["version"] = 99
    (d / "certificates.json").write_text(json.dumps(doc))
    assert main(["verify", str(d)]) == 2
    doc = _doc(run_dir)
    doc["fingerprint"] = "0" * 64
    (d / "certificates.json").write_text(json.dumps(doc))
    assert main(["verify", str(d)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 4 and "another version of scenario" in err


def test_verify_imports_neither_the_search_nor_a_solver(run_dir):
    code = ("import sys; from gclosure.certificates import verify_dir; "
            f"c, m = verify_dir({str(run_dir)!r}); "
            "print(c, [k for k in ('clarabel', 'cvxpy', 'gclosure.tier2') if k in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "0 []"


def test_covers_with_separating_wrenches_re_check_and_a_wrong_wrench_is_caught(tmp_path):
    """A cover built by branch and bound alone (no counting): every leaf has its own wrench y;
    the file made from it verifies, and a leaf whose y is turned around does not."""
    scen = tmp_path / "leaning.toml"
    scen.write_text(SCENARIO.replace("mu = 0.3", "mu = 0.0"))
    sc = load_scenario(str(scen))
    mg = ModeGraph(ModeSpace(sc))
    t2 = Tier2(mg, Tier2Settings(filter="certified"))
    e, c = mg.locate(Mode(parse_cf("(f2,F1)dn, (f1,F2)dn"), parse_cf("(f5,r1)ac")))
    v = t2.certify(e, c, analytic=False)
    assert v.status == "not-closed" and v.cells > 1
    entry = {"ecf": str(mg.ms.ecf_list[e]),
             "robots": [[sc.robot_types[s.type].name, s.prim, k]
                        for s, k in mg.ms.robots.classes[c].counts],
             "verdict": "not-closed",
             "cover": {"counting": False, "cells": [list(p) for _, _, p in v.certified],
                       "y": [np.asarray(y).tolist() for _, y, _ in v.certified]}}
    good = tmp_path / "good"
    good.mkdir()
    write_certificates(good / "certificates.json", sc, {}, {e: [entry]})
    assert verify_dir(good) == (0, "all 1 certificates hold: 0 closed classes, 1 pruned classes "
                                   "(frictionless)".replace("frictionless", sc.name))
    bad = json.loads((good / "certificates.json").read_text())
    bad["classes"][0]["cover"]["y"][0] = [-x for x in bad["classes"][0]["cover"]["y"][0]]
    (good / "certificates.json").write_text(json.dumps(bad))
    code, msg = verify_dir(good)
    assert code == 1 and "does not separate" in msg
    # dropping a leaf leaves part of the cover unaccounted for
    bad = json.loads(json.dumps(entry))
    bad["cover"]["cells"].pop()
    bad["cover"]["y"].pop()
    write_certificates(good / "certificates.json", sc, {}, {e: [bad]})
    code, msg = verify_dir(good)
    assert code == 1 and ("not covered" in msg or "neither certified nor split" in msg), msg


def test_the_certificates_do_not_depend_on_the_number_of_workers(tmp_path):
    runs = []
    for w in ("1", "2"):
        out = tmp_path / f"out{w}"
        assert main(["run", "floor-box", "--tier2", "certified", "--out", str(out),
                     "--no-figures", "--no-checkpoint", "--quiet", "--workers", w]) == 0
        runs.append((out / "certificates.json").read_bytes())
    assert runs[0] == runs[1]
    assert verify_dir(tmp_path / "out2")[0] == 0


def _step_certificate(directory, ecf_text: str, rcf_text: str):
    """Decide one class of the step scene with the certified tier 2 (it must close) and write
    its certificate into ``directory``; returns (tier 2, ECF index, verdict, mode space)."""
    from gclosure.certificates import ecf_entries
    from gclosure.ecf import enumerate_ecfs
    from gclosure.gcr import gcr_into

    sc = load_scenario("step")
    res = enumerate_ecfs(sc.obj, sc.env)
    ecf, rcf = parse_cf(ecf_text), parse_cf(rcf_text)
    ms = ModeSpace(sc, res, only=ecf.primitive())
    mg = ModeGraph(ms, gcr_into(res, ecf.primitive(), 0))
    t2 = Tier2(mg, Tier2Settings(filter="certified"))
    e, c = mg.locate(Mode(ecf, rcf))
    mv = t2.decide(e, c)
    assert str(mv.status) == "closed"
    closed = np.zeros(mg.M.shape[1], bool)
    closed[c] = True
    entry = ecf_entries(t2, e, {c: ("config", mv.config, mv.verdict)}, closed)
    write_certificates(directory / "certificates.json", sc, {}, {e: entry})
    return t2, e, mv, ms


def test_contacts_with_an_environment_edge_re_check(tmp_path):
    """The step's box with its face f1 on the block's edge E2 and a pusher on f6 (tier 2
    closes it): the certificate re-checks — its contact points on E2's line and on f1, its
    normal one both features allow — and moving a point off the edge or turning the normal is
    caught."""
    good = tmp_path / "good"
    good.mkdir()
    _step_certificate(good, "(f1,E2)st", "(f6,r1)ac")
    assert verify_dir(good)[0] == 0
    doc = json.loads((good / "certificates.json").read_text())
    srcs = doc["classes"][0]["configuration"]["sources"]
    i = next(k for k, s in enumerate(srcs) if s["what"] == "(f1,E2)st")
    for change, message in [(lambda s: s.update(direction=[-x for x in s["direction"]]),
                             "is not a contact normal of f1 on E2"),
                            (lambda s: s.update(point=[s["point"][0], s["point"][1],
                                                       s["point"][2] + 1e-3]),
                             "not on environment edge E2")]:
        bad = json.loads(json.dumps(doc))
        change(bad["classes"][0]["configuration"]["sources"][i])
        (good / "certificates.json").write_text(json.dumps(bad))
        code, msg = verify_dir(good)
        assert code == 1 and message in msg, msg


def test_an_edge_crossing_the_step_edge_re_checks(tmp_path):
    """The step's box with its edge e2 crossing the block's edge E2 and four pushers (f1, f3,
    f5, f6).  Before, tier 2 closed it at a structured sample whose crossing was so shallow that
    the common normal of the two edges lay 3.7·10⁻⁵ outside E2's normal cone, and `verify`
    refused the certificate.  Tier 2 now skips poses whose contact normals lie outside their
    features' cones (`Tier2.usable`); the class still closes, and its certificate re-checks."""
    t2, e, mv, ms = _step_certificate(tmp_path, "(e2,E2)st",
                                      "(f1,r1)ac, (f3,r2)ac, (f5,r3)ac, (f6,r4)ac")
    assert t2.usable(e, mv.config["pose"])
    code, msg = verify_dir(tmp_path)
    assert code == 0, msg
    # not vacuous: poses tier 2 now skips are among those it draws from (since 2026-12-24 the
    # enumeration's witnesses of this CF changed and the shallow one is no longer among the
    # first structured samples, but the pool still holds such crossings)
    poses = t2.poses[int(ms.ecf_pcf[e])]
    bad = [p for p in poses if not t2.usable(e, p)]
    assert bad, "the shallow crossing this test is about is no longer among the poses"
