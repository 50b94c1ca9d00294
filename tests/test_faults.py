"""Solver faults injected into whole tier-2 runs — exceptions, real time-outs, inaccurate
statuses — end as 'undetermined', are counted in the report, and never prune a mode: for the
sampled filter (a fault at a sample leaves the class undetermined) and for the certified one
(the default: a fault costs a configuration or a cell, never a certificate)."""

from __future__ import annotations

import numpy as np
import pytest

import gclosure.closure as t2mod
from gclosure.pipeline import run
from gclosure.scenario import load_scenario


def _run(tier2_filter: str = "sampled"):
    return run(load_scenario("floor-box"), samples=4, seed=0, checkpoint=None,
                        tier2_filter=tier2_filter, transitions="unverified")


@pytest.fixture(scope="module")
def clean():
    return _run()


class _Sol:
    def __init__(self, status: str, n: int, m: int) -> None:
        self.status = status
        self.x = np.zeros(n)
        self.z = np.zeros(m)


def _faulty(monkeypatch, every: int, kind: str):
    """Make every ``every``-th solve fail in the way ``kind`` says."""
    real = t2mod._Shape.solve
    calls = {"n": 0}

    def solve(self, gens, mu_scale, G=None):
        calls["n"] += 1
        if calls["n"] % every:
            return real(self, gens, mu_scale, G)
        if kind == "error":
            raise RuntimeError("injected solver crash")
        sol, data = real(self, gens, mu_scale, G)
        return _Sol(kind, len(np.asarray(sol.x)), len(np.asarray(sol.z))), data

    monkeypatch.setattr(t2mod._Shape, "solve", solve)
    return calls


def _check_sound(clean, faulty) -> None:
    c, f = clean.verdicts, faulty.verdicts
    assert (f.keep | ~c.keep).all(), "a fault pruned a mode the clean run keeps"
    r, rc = faulty.report, clean.report
    assert r["tier2"]["undetermined"] > 0
    assert r["counts"]["modes_tier2"] >= rc["counts"]["modes_tier2"]
    assert r["counts"]["modes_tier2"] == r["counts"]["modes_tier1"] - r["tier2"]["pruned"]


@pytest.mark.parametrize("kind", ["error", "AlmostSolved", "InsufficientProgress", "MaxIterations",
                                  "NumericalError", "Unknown-new-status"])
def test_injected_faults_are_undetermined(clean, monkeypatch, kind):
    calls = _faulty(monkeypatch, 3, kind)
    faulty = _run()
    assert calls["n"] > 10
    _check_sound(clean, faulty)


@pytest.fixture(scope="module")
def clean_certified():
    return _run("certified")


@pytest.mark.parametrize("kind", ["error", "NumericalError"])
def test_injected_faults_never_prune_in_the_certified_filter(clean_certified, monkeypatch, kind):
    """Every third solve failing: the certified filter's search goes on to other
    configurations and cells; nothing is pruned that the clean run keeps, and a class it
    cannot decide is undetermined (counted), never pruned."""
    calls = _faulty(monkeypatch, 3, kind)
    faulty = _run("certified")
    assert calls["n"] > 10
    c, f = clean_certified.verdicts, faulty.verdicts
    assert (f.keep | ~c.keep).all(), "a fault pruned a mode the clean run keeps"
    r = faulty.report
    assert r["counts"]["modes_tier2"] == r["counts"]["modes_tier1"] - r["tier2"]["pruned"]
    assert r["tier2"]["pruned"] <= clean_certified.report["tier2"]["pruned"]


def test_every_solve_failing_prunes_nothing(clean, monkeypatch):
    _faulty(monkeypatch, 1, "error")
    r = _run().report
    assert r["tier2"]["pruned"] == 0
    assert r["counts"]["modes_tier2"] == r["counts"]["modes_tier1"]
    assert r["tier2"]["undetermined"] == r["counts"]["modes_tier1"]
    assert r["counts"]["transitions_tier2"] == r["counts"]["transitions_tier1"]


def test_real_time_outs_are_undetermined(clean, monkeypatch):
    """Clarabel's own time limit, set so low that every solve runs out of time."""
    monkeypatch.setattr(t2mod, "SOLVE_TIME_LIMIT_S", 1e-9)
    monkeypatch.setattr(t2mod, "_SHAPES", {})  # fresh solvers with the new limit
    g = t2mod.Generators()
    g.add_ray(np.zeros(3), np.array([0.0, 0.0, -1.0]), 1.0)
    for x in (-0.3, 0.3):  # a box standing on a floor with friction: closed when solved
        for y in (-0.2, 0.2):
            g.add_cone(np.array([x, y, -0.4]), np.array([0.0, 0.0, 1.0]), 0.5, 1.0)
    v = t2mod.closure(g)
    assert v.status == "undetermined" and "MaxTime" in v.reason
    r = _run()
    assert r.report["tier2"]["pruned"] == 0
    assert r.report["tier2"]["undetermined"] == r.report["counts"]["modes_tier1"]
