"""Tier 2: gravity closure with friction cones (method.md §6).

Known answers are derived by hand in each docstring; every Clarabel verdict is compared with the
same program written in cvxpy, every "closed" multiplier vector is re-checked here in numpy.
"""

from __future__ import annotations

import json
import math
import os
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

sys.path.insert(0, os.path.dirname(__file__))

import oracle_modegraph as o
import gclosure.closure as t2
from gclosure import load_scenario
from gclosure.cli import main
from gclosure.modegraph import ModeGraph
from gclosure.search import search
from gclosure.tier1 import ModeSpace
from gclosure.tier2 import Generators, Tier2, Tier2Settings, closure, closure_cvxpy

L = 1.0
CORNERS = [(-0.3, -0.2, -0.4), (0.3, -0.2, -0.4), (0.3, 0.2, -0.4), (-0.3, 0.2, -0.4)]


def box_on_floor(mu: float, pts=CORNERS, gravity=(0.0, 0.0, -1.0)) -> Generators:
    """A 0.6 × 0.4 × 0.8 box, centre of mass at the origin, on a floor touching at ``pts``."""
    g = Generators()
    for p in pts:
        g.add_cone(np.array(p), np.array([0.0, 0.0, 1.0]), mu, L)
    g.add_ray(np.zeros(3), np.array(gravity), L)
    return g


def recheck_closed(g: Generators, v) -> None:
    """Independent re-check of a "closed" verdict: Σ G λ = 0, strictly inside every cone."""
    lam = v.multipliers
    G = g.matrix()
    assert np.linalg.norm(G @ lam) < 1e-6
    nc = len(g.cone_w)
    for i in range(nc):
        fn, ft = lam[3 * i], lam[3 * i + 1:3 * i + 3]
        assert fn > 0 and np.linalg.norm(ft) < g.cone_mu[i] * fn
    assert (lam[3 * nc:] > 0).all()
    assert np.linalg.matrix_rank(G, tol=1e-8) == 6


def agrees_with_cvxpy(g: Generators, v, method="socp", pyramid=8, mu_scale=1.0) -> None:
    status, m = closure_cvxpy(g, method, pyramid, mu_scale)
    if v.status == "closed":
        assert status == "optimal" and m == pytest.approx(v.margin, abs=1e-5)
    elif v.status == "not-closed" and np.linalg.matrix_rank(g.matrix(), tol=1e-8) == 6:
        assert status in ("infeasible", "optimal") and (status == "infeasible" or m <= 1e-5)


def test_box_on_a_floor_with_friction_closes():
    """Four friction cones at the corners of the base, centre of mass above its middle:
    normal forces of 1/4 of the weight each balance gravity with no friction force, strictly
    inside every cone, and the cones at four non-collinear points span all six wrench
    directions — closed.  (The margin's value is compared with cvxpy.)"""
    g = box_on_floor(0.5)
    v = closure(g)
    assert v.status == "closed" and v.margin > 0.1
    recheck_closed(g, v)
    agrees_with_cvxpy(g, v)


def test_frictionless_floor_does_not_close():
    """Normal rays at four coplanar points and gravity span only f_z, τ_x, τ_y: rank 3."""
    g = box_on_floor(0.0)
    v = closure(g)
    assert v.status == "not-closed" and "fewer than 6" in v.reason


def test_contacts_on_a_line_balance_but_rank_5():
    """Two friction cones on the line y = 0 under the centre of mass balance gravity strictly
    (the conic program is feasible, cvxpy finds a positive margin) but cannot resist a torque
    about that line: rank 5, not closed."""
    g = box_on_floor(0.5, [(-0.3, 0.0, -0.4), (0.3, 0.0, -0.4)])
    status, m = closure_cvxpy(g)
    assert status == "optimal" and m > 0.1
    assert np.linalg.matrix_rank(g.matrix(), tol=1e-8) == 5
    v = closure(g)
    assert v.status == "not-closed" and "fewer than 6" in v.reason


def test_centre_of_mass_outside_the_support_does_not_close():
    """Support only at x ∈ [0.1, 0.3]: gravity at x = 0 tips the box; the verdict carries a
    separating wrench (checked here by hand: every cone force and the gravity ray have y·w <= 0)
    and cvxpy agrees."""
    g = box_on_floor(0.5, [(0.1, -0.2, -0.4), (0.3, -0.2, -0.4), (0.3, 0.2, -0.4),
                           (0.1, 0.2, -0.4)])
    v = closure(g)
    assert v.status == "not-closed" and "separating wrench" in v.reason
    y = v.certificate
    assert y is not None and abs(np.linalg.norm(y) - 1) < 1e-12
    for W, mu in zip(g.cone_w, g.cone_mu):  # sample the cone boundary densely
        for a in np.linspace(0, 2 * np.pi, 73):
            f = np.array([1.0, mu * np.cos(a), mu * np.sin(a)])
            assert y @ (W @ f) <= 1e-7
    assert all(y @ r <= 1e-7 for r in g.rays)
    agrees_with_cvxpy(g, v)


@pytest.mark.parametrize("tan, angle_deg, socp, lp", [
    (0.40, 0.0, "closed", "closed"),
    (0.48, 22.5, "closed", "undetermined"),     # inside the cone, outside the inner pyramid
    (0.52, 0.0, "not-closed", "undetermined"),  # outside the cone, inside the outer pyramid
    (0.55, 22.5, "not-closed", "not-closed"),   # outside the outer pyramid too
    (0.60, 0.0, "not-closed", "not-closed"),
])
def test_inclined_floor_friction_angle(tan, angle_deg, socp, lp):
    """A box on a slope of inclination atan(tan), μ = 0.5: it stays iff tan < μ (no tipping
    before tan = 0.3/0.4).  The pyramids have 8 facets with normals at 22.5° + k·45°: the inner
    one (inradius μ·cos 22.5° = 0.462) reaches μ only at 0°, 45°, …; the outer one (inradius μ)
    reaches μ/cos 22.5° = 0.541 there.  So the LP decides what the pyramids can certify and
    leaves the rest undetermined — never a wrong prune."""
    a = math.radians(angle_deg)
    s = math.sin(math.atan(tan))
    c = math.cos(math.atan(tan))
    g = box_on_floor(0.5, gravity=(s * math.cos(a), s * math.sin(a), -c))
    v = closure(g, "socp")
    assert v.status == socp
    agrees_with_cvxpy(g, v)
    w = closure(g, "lp", pyramid=8)
    assert w.status == lp
    if w.status == "closed":
        recheck_closed(g, w)
        st_in, m_in = closure_cvxpy(g, "lp", 8, math.cos(math.pi / 8))
        assert m_in == pytest.approx(w.margin, abs=1e-5)


def test_solver_failure_is_undetermined_and_kept(monkeypatch):
    def boom(self, gens, mu_scale, G=None):
        raise RuntimeError("simulated solver crash")

    monkeypatch.setattr(t2._Shape, "solve", boom)
    assert closure(box_on_floor(0.5)).status == "undetermined"
    sc = load_scenario("floor-box")
    mg = ModeGraph(ModeSpace(sc))
    res = Tier2(mg, Tier2Settings(filter="sampled", samples=2)).run()
    assert not res.closed.any() and (res.undetermined == mg.M).all() and (res.keep == mg.M).all()


def test_odd_solver_status_is_undetermined(monkeypatch):
    class Fake:
        status = "MaxIterations"
        x = np.zeros(4 * 3 + 1 + 1)
        z = np.zeros(40)

    monkeypatch.setattr(t2._Shape, "solve", lambda self, g, m, G=None: (Fake(), np.zeros(1)))
    v = closure(box_on_floor(0.5))
    assert v.status == "undetermined" and "MaxIterations" in v.reason


def test_a_certificate_that_does_not_check_is_undetermined(monkeypatch):
    """A "Solved" optimum of t = 0 whose dual vector is not dual feasible, and a claimed
    infeasibility whose certificate is zero, must not prune."""
    g = box_on_floor(0.5, [(0.1, -0.2, -0.4), (0.3, -0.2, -0.4), (0.3, 0.2, -0.4),
                           (0.1, 0.2, -0.4)])
    real = t2._Shape.solve

    def fake(status):
        def solve(self, gens, mu_scale, G=None):
            sol, data = real(self, gens, mu_scale, G)

            class S:
                pass

            out = S()
            out.status, out.x, out.z = status, np.asarray(sol.x) * 0, np.zeros(len(sol.z))
            return out, data
        return solve

    for status in ("Solved", "PrimalInfeasible"):
        monkeypatch.setattr(t2._Shape, "solve", fake(status))
        v = closure(g)
        assert v.status == "undetermined", v.reason


# ---------------------------------------------------------------------------- sampled configurations


@pytest.fixture(scope="module")
def corner_small(shared):
    mg = shared.mode_graph("corner-small")  # ModeGraph(ModeSpace(corner-small)), read-only
    return mg.ms.sc, mg.ms, mg, Tier2(mg, Tier2Settings(filter="sampled", samples=6))


def sampled_generators(T: Tier2, n: int, seed: int) -> list[Generators]:
    rng = np.random.default_rng(seed)
    out = []
    es = np.flatnonzero(T.mg.M.any(axis=1))
    while len(out) < n:
        e = int(rng.choice(es))
        c = int(rng.choice(np.flatnonzero(T.mg.M[e])))
        s = int(rng.integers(0, 6))
        env = T.env_generators(e, s)
        if env is not None:
            out.append(env.extend(T.robot_generators(c, s)))
    return out


def test_clarabel_direct_agrees_with_cvxpy_on_sampled_modes(corner_small):
    *_, T = corner_small
    seen = set()
    for g in sampled_generators(T, 40, 1):
        v = closure(g)
        seen.add(v.status)
        assert v.status != "undetermined" or "status" not in v.reason
        if v.status == "closed":
            recheck_closed(g, v)
        agrees_with_cvxpy(g, v)
    assert {"closed", "not-closed"} <= seen


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 10_000))
def test_monotone_in_the_generators(corner_small_cached, i, j):
    """Adding generators (another configuration's robots and contacts) never breaks closure."""
    gens = corner_small_cached
    a, b = gens[i % len(gens)], gens[j % len(gens)]
    if closure(a).status == "closed":
        assert closure(a.extend(b)).status == "closed"
        sub = Generators(b.cone_w[:1], b.cone_mu[:1], b.rays[:1])
        assert closure(a.extend(sub)).status == "closed"


@pytest.fixture(scope="module")
def corner_small_cached(corner_small):
    *_, T = corner_small
    return sampled_generators(T, 60, 2)


def test_the_corner_goal_is_closed(shared):
    """Three transporters under f2 and no environment contact: the orientations of ∅ come from
    its neighbours' witnesses, so the box lying flat is tried and found closed."""
    mg = shared.mode_graph("corner")  # ModeGraph(ModeSpace(corner)), read-only
    sc = mg.ms.sc
    e, c = mg.locate(sc.goal)
    v, used = Tier2(mg, Tier2Settings(filter="sampled", samples=6)).check(e, c)
    assert v.status == "closed" and used <= 6


def test_tier2_graph_equals_the_oracle_on_the_kept_modes():
    """floor-box: the engine over the tier-2 mode set = the brute-force oracle restricted to the
    same modes; tier 2 only removes modes; the search runs on what is left."""
    sc = load_scenario("floor-box")
    ms = ModeSpace(sc)
    mg = ModeGraph(ms)
    res = Tier2(mg, Tier2Settings(filter="sampled", samples=6)).run()
    assert (res.keep <= mg.M).all() and res.keep.sum() < mg.M.sum()
    mg2 = ModeGraph(ms, mg.gcr, keep=res.keep)
    kept = list(mg2.modes())
    ref = o.explicit_mode_graph(ms, mg.gcr, modes=kept)
    assert mg2.transitions() == ref.number_of_edges()
    assert mg2.transitions(by_rule=True) == o.edge_count_by_rule(ref)
    r = search(mg2, sc.initial, sc.goal)
    assert (r.least_cost, r.steps, r.least_cost_paths) == o.least_cost_paths(ref, sc.initial,
                                                                             sc.goal)


def test_workers_do_not_change_the_result():
    sc = load_scenario("floor-box")
    mg = ModeGraph(ModeSpace(sc))
    a = Tier2(mg, Tier2Settings(filter="sampled", samples=4)).run(workers=1)
    b = Tier2(mg, Tier2Settings(filter="sampled", samples=4)).run(workers=2)
    assert (a.closed == b.closed).all() and (a.undetermined == b.undetermined).all()
    assert a.solves == b.solves


def test_monotone_skips_are_sound():
    """Every class the filter marked closed by implication is closed when solved directly."""
    sc = load_scenario("floor-box")
    mg = ModeGraph(ModeSpace(sc))
    T = Tier2(mg, Tier2Settings(filter="sampled", samples=3))
    res = T.run()
    for e, c in zip(*np.nonzero(res.closed)):
        v, _ = T.check(int(e), int(c))
        assert v.status == "closed"
    for e, c in zip(*np.nonzero(mg.M & ~res.keep)):
        v, _ = T.check(int(e), int(c))
        assert v.status == "not-closed"


def test_run_command_report(tmp_path, capsys):
    out1, out2 = tmp_path / "a.json", tmp_path / "b.json"
    assert main(["run", "floor-box", "--json", str(out1), "--workers", "1"]) == 0
    assert main(["run", "floor-box", "--json", str(out2), "--workers", "2"]) == 0
    a, b = json.loads(out1.read_text()), json.loads(out2.read_text())
    a.pop("timings_s")
    b.pop("timings_s")
    assert a == b
    c = a["counts"]
    assert c["modes_tier2"] + a["tier2"]["pruned"] == c["modes_tier1"]
    assert c["transitions_tier2"] <= c["transitions_tier1"]
    assert a["search"]["tier"] == 2 and a["tier2"]["samples"] == 6
    capsys.readouterr()
    assert main(["run", "floor-box", "--no-tier2", "--json", "-"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["tier2"] is None and rep["counts"]["modes_tier2"] is None
    assert main(["run", "floor-box", "--workers", "0"]) == 2


def test_check_reports_tier2(capsys):
    """`check` gives, for one labelled mode, the verdict of its class: a class of floor-box the
    sampled filter prunes reports not-closed with --tier2 sampled, the corner's goal closed
    with a positive margin (the certified default)."""
    sc = load_scenario("floor-box")
    mg = ModeGraph(ModeSpace(sc))
    res = Tier2(mg, Tier2Settings(filter="sampled", samples=6)).run()
    e, c = (int(x[0]) for x in np.nonzero(mg.M & ~res.keep))
    rcf = next(mg.ms.robots.expand(mg.ms.robots.classes[c]))
    ecf = mg.ms.ecf_list[e]
    assert main(["check", "floor-box", "--ecf", ", ".join(ecf.strings()) or "∅",
                 "--rcf", ", ".join(rcf.strings()) or "∅", "--tier2", "sampled",
                 "--json", "-"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["tier1"]["pass"] and rep["tier2"]["status"] == "not-closed"
    assert rep["tier2"]["samples"] == 6 and rep["tier2"]["margin"] == 0
    assert "pruned" in rep["why"]
    goal = load_scenario("corner").goal
    assert main(["check", "corner", "--ecf", "∅", "--rcf", ", ".join(goal.rcf.strings()),
                 "--json", "-"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["tier2"]["status"] == "closed" and rep["tier2"]["margin"] > 0
    assert main(["check", "floor-box", "--ecf", "(f2,F1)dn", "--rcf", "∅", "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["tier2"] is None  # not a tier-1 mode


def test_verdicts_do_not_depend_on_solve_history():
    """Solvers are reused per problem shape; with no equilibration kept from the first problem,
    the same problem gives the same verdict and margin whatever was solved before (this is what
    makes reports identical for any number of workers)."""
    sc = load_scenario("floor-box")
    mg = ModeGraph(ModeSpace(sc))
    T = Tier2(mg, Tier2Settings(filter="sampled", samples=6))
    gens = sampled_generators(T, 300, 3)

    def run(order):
        t2._SHAPES.clear()
        return {i: (v.status, v.margin) for i in order for v in [closure(gens[i])]}

    a = run(range(len(gens)))
    b = run(reversed(range(len(gens))))
    assert a == b


def test_in_cone_closed_form_agrees_with_nnls():
    """The one- and two-generator closed forms of ``in_cone`` against scipy's nnls residual,
    on random directions and generators, parallel and opposite pairs, and directions exactly on
    a generator or on the boundary of the cone (where the tolerance decides)."""
    from scipy.optimize import nnls

    from gclosure.wrenches import in_cone

    rng = np.random.default_rng(5)
    cases = []
    for _ in range(3000):
        k = int(rng.integers(1, 3))
        A = rng.normal(size=(k, 3))
        A /= np.linalg.norm(A, axis=1, keepdims=True)
        kind = int(rng.integers(0, 5))
        if kind == 0:  # random
            d = rng.normal(size=3)
        elif kind == 1:  # a positive combination: inside
            d = rng.uniform(0, 1, size=k) @ A
        elif kind == 2 and k == 2:  # parallel or opposite generators
            A[1] = A[0] * (1 if rng.uniform() < 0.5 else -1)
            d = rng.normal(size=3) if rng.uniform() < 0.5 else A[0]
        elif kind == 3:  # on a generator, nudged off by about the tolerance
            d = A[0] + rng.normal(size=3) * 1e-9
        else:  # outside by a little: a combination with a small negative weight
            w = rng.uniform(0, 1, size=k)
            w[0] = -1e-3
            d = w @ A
        d = d / np.linalg.norm(d)
        cases.append((d, A))
    disagree = 0
    for d, A in cases:
        for tol in (1e-9, 1e-6, 1e-3):
            want = nnls(A.T, d)[1]
            if abs(want - tol) < 1e-12:  # within rounding of the threshold: either is right
                continue
            disagree += in_cone(d, A, tol) != (want <= tol)
    assert disagree == 0
    inside = sum(in_cone(d, A, 1e-6) for d, A in cases)
    assert 0.2 * len(cases) < inside < 0.8 * len(cases)  # both answers occur
