"""Scale-out and resumable runs: the report does not depend on where tier 2 ran (1, 2, 4 local
processes, a Dask LocalCluster started here), an interrupted run resumes to the same report, and
a changed scenario or setting never reads stale results."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from gclosure.checkpoint import Checkpoint, tier2_key
from gclosure.cli import main
from gclosure.ecf import EnumerationSettings
from gclosure.errors import CheckpointError, ClusterError
from gclosure.pipeline import count, run
from gclosure.report import dumps
from gclosure.scenario import load_scenario
from gclosure.tier1 import Tier1Settings
from gclosure.tier2 import Tier2, Tier2Settings

SHIPPED = Path(__file__).resolve().parents[1] / "src" / "gclosure" / "scenarios"

#: `gclosure run` without transition verification: these tests are about tier 2 and scale-out
RUN = ("run", "--transitions", "unverified")


def _canonical(report: dict) -> str:
    r = dict(report)
    r.pop("timings_s", None)
    return dumps(r)


@pytest.fixture(scope="module")
def floor_graph():
    sc = load_scenario("floor-box")
    mg = count(sc, EnumerationSettings(seed=0), tier1=Tier1Settings(samples=6, seed=0),
                         searching=False).mode_graph
    return sc, mg


@pytest.fixture(scope="module")
def serial(floor_graph):
    sc, _ = floor_graph
    return run(sc, samples=6, seed=0, checkpoint=None, transitions="unverified")


@pytest.mark.parametrize("workers", [2, 4])
def test_local_processes_give_the_same_report(serial, floor_graph, workers):
    sc, _ = floor_graph
    other = run(sc, samples=6, seed=0, workers=workers, checkpoint=None,
                transitions="unverified")
    assert _canonical(other.report) == _canonical(serial.report)
    assert np.array_equal(other.verdicts.closed, serial.verdicts.closed)
    assert np.array_equal(other.verdicts.undetermined, serial.verdicts.undetermined)


def test_dask_local_cluster_gives_the_same_report(serial, floor_graph):
    pytest.importorskip("distributed")
    sc, _ = floor_graph
    other = run(sc, samples=6, seed=0, workers=2, scheduler="local", checkpoint=None,
                transitions="unverified")
    assert _canonical(other.report) == _canonical(serial.report)


def test_existing_dask_cluster_by_address(serial, floor_graph):
    """--scheduler ADDR: a cluster started here, reached by its address like a remote one."""
    distributed = pytest.importorskip("distributed")
    sc, _ = floor_graph
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        other = run(sc, samples=6, seed=0, transitions="unverified", scheduler=cluster.scheduler_address,
                             checkpoint=None)
    assert _canonical(other.report) == _canonical(serial.report)


def test_unreachable_scheduler_is_one_line(capsys):
    pytest.importorskip("distributed")
    import gclosure.parallel as par

    old = par.CONNECT_TIMEOUT_S
    par.CONNECT_TIMEOUT_S = 2
    try:
        code = main([*RUN, "floor-box", "--scheduler", "tcp://127.0.0.1:9", "--no-checkpoint"])
    finally:
        par.CONNECT_TIMEOUT_S = old
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("gclosure: --scheduler tcp://127.0.0.1:9: ")


def test_worker_with_other_code_is_refused(floor_graph, monkeypatch):
    distributed = pytest.importorskip("distributed")
    import gclosure.parallel as par

    _, mg = floor_graph
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        # in-process workers share this module: make the client's fingerprint differ
        real = par._fingerprint
        calls = {"n": 0}

        def client_side() -> str:
            calls["n"] += 1
            return real() + ("-client" if calls["n"] == 1 else "")

        monkeypatch.setattr(par, "_fingerprint", client_side)
        with pytest.raises(ClusterError, match="other gclosure code"):
            Tier2(mg, Tier2Settings(filter="sampled", samples=2)).run(scheduler=cluster.scheduler_address)


# ------------------------------------------------------------------------ checkpoints
def test_checkpoint_round_trip_and_key(floor_graph, tmp_path):
    sc, mg = floor_graph
    t2 = Tier2(mg, Tier2Settings(filter="sampled", samples=6, seed=0))
    key = tier2_key(t2)
    a = t2.run(checkpoint=Checkpoint(tmp_path, sc.name, key, mg.M.shape))
    assert t2.resumed == 0
    t2b = Tier2(mg, Tier2Settings(filter="sampled", samples=6, seed=0))
    assert tier2_key(t2b) == key
    b = t2b.run(checkpoint=Checkpoint(tmp_path, sc.name, key, mg.M.shape))
    assert t2b.resumed == int(mg.M.any(axis=1).sum())
    assert np.array_equal(a.closed, b.closed) and (a.solves, a.implied) == (b.solves, b.implied)
    # any setting changes the key
    assert tier2_key(Tier2(mg, Tier2Settings(filter="sampled", samples=5, seed=0))) != key
    assert tier2_key(Tier2(mg, Tier2Settings(filter="sampled", samples=6, seed=1))) != key
    assert tier2_key(Tier2(mg, Tier2Settings(filter="sampled", samples=6, seed=0, method="lp"))) != key


def test_changed_scenario_never_reads_stale_results(tmp_path, capsys):
    src = (SHIPPED / "floor-box.toml").read_text()
    p = tmp_path / "box.toml"
    p.write_text(src)
    ck = tmp_path / "ck"
    assert main([*RUN, str(p), "--checkpoint", str(ck), "--json", str(tmp_path / "a.json")]) == 0
    assert len(list(ck.iterdir())) == 1
    # change a friction coefficient: another key, another file, a fresh computation
    changed = src.replace("mu = 0.5", "mu = 0.3", 1)
    assert changed != src
    p.write_text(changed)
    assert main([*RUN, str(p), "--checkpoint", str(ck), "--json", str(tmp_path / "b.json")]) == 0
    assert len(list(ck.iterdir())) == 2
    fresh = tmp_path / "fresh"
    assert main([*RUN, str(p), "--checkpoint", str(fresh), "--json",
                 str(tmp_path / "c.json")]) == 0
    b = json.loads((tmp_path / "b.json").read_text())
    c = json.loads((tmp_path / "c.json").read_text())
    assert _canonical(b) == _canonical(c)


def test_torn_and_corrupt_lines_are_recomputed(floor_graph, tmp_path):
    sc, mg = floor_graph
    t2 = Tier2(mg, Tier2Settings(filter="sampled", samples=6, seed=0))
    key = tier2_key(t2)
    full = t2.run(checkpoint=Checkpoint(tmp_path, sc.name, key, mg.M.shape))
    path = Checkpoint(tmp_path, sc.name, key, mg.M.shape).path
    lines = path.read_text().splitlines(keepends=True)
    n = len(lines) - 1
    assert n >= 4
    # keep the header and two records, then a record with an out-of-range class, then a torn one
    bad = json.dumps({"e": 0, "closed": [10**6], "undetermined": [], "solves": 0,
                      "implied": 0}) + "\n"
    path.write_text("".join(lines[:3]) + bad + lines[3][: len(lines[3]) // 2])
    t2b = Tier2(mg, Tier2Settings(filter="sampled", samples=6, seed=0))
    again = t2b.run(checkpoint=Checkpoint(tmp_path, sc.name, key, mg.M.shape))
    assert t2b.resumed == 2
    assert np.array_equal(again.closed, full.closed)
    assert (again.solves, again.implied) == (full.solves, full.implied)
    assert all(json.loads(x) for x in path.read_text().splitlines())  # valid JSON throughout


def test_checkpoint_in_use_is_refused(floor_graph, tmp_path):
    sc, mg = floor_graph
    t2 = Tier2(mg, Tier2Settings(filter="sampled", samples=2, seed=0))
    key = tier2_key(t2)
    held = Checkpoint(tmp_path, sc.name, key, mg.M.shape)
    held.open()
    try:
        with pytest.raises(CheckpointError, match="in use by another gclosure run"):
            t2.run(checkpoint=Checkpoint(tmp_path, sc.name, key, mg.M.shape))
    finally:
        held.close()


def test_checkpoint_file_is_data(floor_graph, tmp_path):
    """A checkpoint whose header names another key (e.g. a file copied by hand) is ignored."""
    sc, mg = floor_graph
    t2 = Tier2(mg, Tier2Settings(filter="sampled", samples=6, seed=0))
    key = tier2_key(t2)
    ck = Checkpoint(tmp_path, sc.name, key, mg.M.shape)
    ck.path.parent.mkdir(parents=True, exist_ok=True)
    ck.path.write_text(json.dumps({"format": "gclosure-tier2-checkpoint", "version": 1,
                                   "key": "0" * 64, "shape": list(mg.M.shape)}) + "\n"
                       + json.dumps({"e": 1, "closed": [], "undetermined": [], "solves": 0,
                                     "implied": 0}) + "\n")
    t2.run(checkpoint=ck)
    assert t2.resumed == 0


KILLER = textwrap.dedent("""
    import os, signal, sys
    import gclosure.tier2 as t2mod
    from gclosure.cli import main
    real = t2mod.Tier2._one
    done = {"n": 0}
    def one(self, e):
        out = real(self, e)
        done["n"] += 1
        if done["n"] > int(sys.argv[1]):
            os.kill(os.getpid(), signal.SIGKILL)   # a hard kill, mid-run
        return out
    t2mod.Tier2._one = one
    sys.exit(main(sys.argv[2:]))
""")


def test_killed_run_resumes_to_the_same_report(tmp_path):
    """`gclosure run` killed (SIGKILL) in the middle of tier 2, then run again: the second run
    reads back what the first finished and ends with the report of an uninterrupted run."""
    ck = tmp_path / "ck"
    args = [*RUN, "floor-box", "--checkpoint", str(ck), "--json", str(tmp_path / "r.json")]
    env = dict(os.environ)
    r = subprocess.run([sys.executable, "-c", KILLER, "9", *args], capture_output=True,
                       text=True, env=env, timeout=300)
    assert r.returncode == -signal.SIGKILL, r.stderr
    assert not (tmp_path / "r.json").exists()
    [path] = list(ck.iterdir())
    finished = len(path.read_text().splitlines()) - 1
    assert finished == 9
    # resume: the same command, not killed
    r = subprocess.run([sys.executable, "-m", "gclosure", *args], capture_output=True, text=True,
                       env=env, timeout=300)
    assert r.returncode == 0, r.stderr
    resumed = json.loads((tmp_path / "r.json").read_text())
    assert main([*RUN, "floor-box", "--no-checkpoint", "--json", str(tmp_path / "u.json")]) == 0
    uninterrupted = json.loads((tmp_path / "u.json").read_text())
    assert _canonical(resumed) == _canonical(uninterrupted)
    # the resumed run appended only what was missing: one record per ECF with modes, none twice
    records = [json.loads(x)["e"] for x in path.read_text().splitlines()[1:]]
    sc = load_scenario("floor-box")
    mg = count(sc, EnumerationSettings(seed=0), tier1=Tier1Settings(samples=6, seed=0),
                         searching=False).mode_graph
    assert sorted(records) == [e for e in range(mg.M.shape[0]) if mg.M[e].any()]


def _edges(G) -> list:
    return sorted((str(min(a, b, key=str)), str(max(a, b, key=str)),
                   d["witness"].rotation.tobytes(), d["witness"].translation.tobytes())
                  for a, b, d in G.edges(data=True))


@pytest.mark.parametrize("where", [{"workers": 2}, {"workers": 2, "scheduler": "local"}])
def test_gcr_graph_does_not_depend_on_where_it_runs(where):
    """The GCR witness searches shared out give the same edges and the same witness poses, bit
    for bit."""
    if "scheduler" in where:
        pytest.importorskip("distributed")
    from gclosure.ecf import enumerate_ecfs
    from gclosure.gcr import _build

    sc = load_scenario("floor-box")
    res = enumerate_ecfs(sc.obj, sc.env, EnumerationSettings(seed=0))
    a = _build(res, 0)
    b = _build(res, 0, **where)
    assert a.number_of_edges() > 50
    assert _edges(a) == _edges(b)


@pytest.mark.slow
def test_corner_small_report_is_the_same_everywhere():
    """The determinism check at a size where chunks really interleave (1977 ECFs would be corner;
    corner-small has enough for every layout to split the work differently)."""
    pytest.importorskip("distributed")
    sc = load_scenario("corner-small")
    base = _canonical(run(sc, checkpoint=None, transitions="unverified").report)
    for where in ({"workers": 2}, {"workers": 4}, {"workers": 2, "scheduler": "local"}):
        assert _canonical(run(sc, checkpoint=None, transitions="unverified", **where).report) == base, where


def test_a_resumed_run_says_what_it_read_back(tmp_path, capsys):
    """The second run with the same checkpoint reads every ECF back: it says so on standard
    error (one line, with the checkpoint's path) and in the report's timings, which are the one
    part of the report allowed to differ from an uninterrupted run's."""
    ck = tmp_path / "ck"
    args = [*RUN, "floor-box", "--checkpoint", str(ck), "--tier2", "sampled"]
    assert main([*args, "--json", str(tmp_path / "a.json")]) == 0
    first = json.loads((tmp_path / "a.json").read_text())
    assert "tier2_resumed_ecfs" not in first["timings_s"]
    capsys.readouterr()
    assert main([*args, "--json", str(tmp_path / "b.json")]) == 0
    err = capsys.readouterr().err.splitlines()
    [path] = list(ck.iterdir())
    lines = [x for x in err if "resumed" in x]
    assert len(lines) == 1 and lines[0].startswith("gclosure: tier 2: resumed ")
    n = int(lines[0].split("resumed ")[1].split(" of ")[0])
    assert n > 0 and f" of {n} ECFs from checkpoint {path}" in lines[0]
    second = json.loads((tmp_path / "b.json").read_text())
    assert second["timings_s"]["tier2_resumed_ecfs"] == n
    assert _canonical(first) == _canonical(second)
    assert main([*args, "--quiet"]) == 0
    assert "resumed" not in capsys.readouterr().err


def test_a_checkpoint_path_that_is_a_file_is_one_line(tmp_path, capsys):
    """--checkpoint FILE (or a directory under a file): one line that says so, not the
    operating system's "File exists"."""
    f = tmp_path / "notes.txt"
    f.write_text("not a directory\n")
    for where in (f, f / "sub"):
        assert main([*RUN, "floor-box", "--checkpoint", str(where), "--quiet"]) == 2
        err = capsys.readouterr().err.splitlines()
        assert len(err) == 1 and f"{f} is a file, not a directory" in err[0], err
        assert "File exists" not in err[0]
