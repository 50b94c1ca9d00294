"""ECF enumeration: known counts, independent oracles, witness re-checks, the state split."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from scipy.optimize import linprog

from conftest import (
    corner_env,
    floor_env,
    floor_wall_env,
    irregular_points,
    prism_points,
    rng,
    step_env,
)
from gclosure.contacts import CF, PC
from gclosure.ecf import EnumerationSettings, enumerate_ecfs, split_states
from gclosure.scene import pose_cf
from gclosure.geometry import ConvexObject, Environment
from gclosure.scenario import load_scenario
from oracle_fan import orthogonal_plane_cfs

BOX = [0.7, 0.6, 1.5]


def _as_oracle(obj: ConvexObject, env: Environment, cfs) -> set:
    """Our CFs in the oracles' label-free form: object primitive = frozenset of vertex indices,
    environment primitive = (solid index, frozenset of tight plane indices)."""
    out = set()
    for cf in cfs:
        pcs = []
        for pc in cf:
            a = obj.primitive(pc.obj).vertices
            f = env.feature(pc.other)
            pcs.append((a, (f.solid, f.planes)))
        out.add(frozenset(pcs))
    return out


def _plane_oracle(obj: ConvexObject, env: Environment) -> set:
    """oracle_fan works on half-space environments; map its plane index to (solid, {0})."""
    planes = [(s.A[0], float(s.b[0])) for s in env.solids]
    res = orthogonal_plane_cfs(obj.vertices, planes)
    return {frozenset((a, (i, frozenset({0}))) for a, i in cf) for cf in res}


def test_cuboid_on_floor_has_26():
    res = enumerate_ecfs(ConvexObject.box(BOX), floor_env())
    kinds = Counter(ConvexObject.box(BOX).primitive(next(iter(cf)).obj).kind
                    for cf in res.primitive_cfs)
    assert len(res.primitive_cfs) == 26
    assert kinds == {"face": 6, "edge": 12, "vertex": 8}


def test_cuboid_floor_and_wall_has_292():
    res = enumerate_ecfs(ConvexObject.box(BOX), floor_wall_env())
    sizes = Counter(len(cf) for cf in res.primitive_cfs)
    assert len(res.primitive_cfs) == 292 and sizes == {1: 52, 2: 240}


CASES = [(s, e) for s in ("box", "prism", "irregular") for e in ("floor", "floor_wall", "corner")
         if (s, e) != ("irregular", "corner")]
# the irregular polyhedron in the corner takes about two minutes (~10^6 orientations)
CASES.append(pytest.param("irregular", "corner", marks=pytest.mark.slow))


@pytest.mark.parametrize("shape,envname", CASES)
def test_against_the_normal_fan_oracle(shape, envname):
    """Orthogonal half-spaces: the analytic normal-fan oracle (shares no code) agrees exactly."""
    obj = {"box": lambda: ConvexObject.box(BOX),
           "prism": lambda: ConvexObject.from_points(prism_points()),
           "irregular": lambda: ConvexObject.from_points(irregular_points())}[shape]()
    env = {"floor": floor_env, "floor_wall": floor_wall_env, "corner": corner_env}[envname]()
    res = enumerate_ecfs(obj, env)
    ours = _as_oracle(obj, env, res.primitive_cfs)
    theirs = _plane_oracle(obj, env)
    assert ours == theirs, (len(ours), len(theirs), len(ours - theirs), len(theirs - ours))


def _interpenetrate(X: np.ndarray, A: np.ndarray, b: np.ndarray, scale: float) -> bool:
    """Independent check: do conv(X) and {A x <= b} share an interior point?  LP with slack."""
    n = len(X)
    # x = X^T lam, sum lam = 1, lam >= s, A x + s <= b : maximise s
    c = np.zeros(n + 1)
    c[-1] = -1.0
    A_ub = np.hstack([A @ X.T, np.ones((len(b), 1))])
    A_ub = np.vstack([A_ub, np.hstack([-np.eye(n), np.ones((n, 1))])])
    b_ub = np.concatenate([b, np.zeros(n)])
    A_eq = np.hstack([np.ones((1, n)), np.zeros((1, 1))])
    r = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=[1.0],
                bounds=[(0, None)] * n + [(None, scale)], method="highs")
    return r.status == 0 and -r.fun > 1e-7 * scale


@pytest.mark.parametrize("name", ["corner", "step"])
def test_every_witness_rechecked(name):
    sc = load_scenario(name)
    res = enumerate_ecfs(sc.obj, sc.env)
    scale = sc.obj.scale
    for cf, poses in res.witnesses.items():
        assert poses
        for p in poses[:2]:
            assert pose_cf((sc.obj, sc.env), p) == cf
            X = sc.obj.vertices @ p.rotation.T + p.translation
            for S in sc.env.solids:
                assert not _interpenetrate(X, S.A, S.b, scale)
            # every PC really touches: its primitive meets the closed solid (LP feasibility)
            for pc in cf:
                f = sc.env.feature(pc.other)
                S = sc.env.solids[f.solid]
                P = X[sorted(sc.obj.primitive(pc.obj).vertices)]
                n = len(P)
                r = linprog(np.zeros(n), A_ub=S.A @ P.T, b_ub=S.b + 1e-9 * scale,
                            A_eq=np.ones((1, n)), b_eq=[1.0], bounds=[(0, None)] * n,
                            method="highs")
                assert r.status == 0, (str(cf), str(pc))


def test_step_known_contact_formations():
    sc = load_scenario("step")
    cfs = set(enumerate_ecfs(sc.obj, sc.env).witnesses)
    def cf(*pcs):
        return CF(PC(a, b) for a, b in pcs)
    for want in [cf(("f2", "F1")), cf(("f2", "F3")), cf(("f3", "F2")), cf(("f2", "F1"), ("f3", "F2")),
                 cf(("e5", "F1"), ("f2", "E2")),  # resting on the floor edge and the step edge
                 cf(("e5", "F1")), cf(("f2", "E2")), cf(("e1", "E2"))]:
        assert want in cfs, str(want)
    # a face cannot lie on the floor and the step top at once, nor touch the riser's solid twice
    assert cf(("f2", "F1"), ("f2", "F3")) not in cfs
    assert all(len(c) <= 2 for c in cfs)


def test_split_states_counts():
    env = corner_env()
    res = enumerate_ecfs(ConvexObject.box(BOX), env)
    total = 1 + sum(2 ** sum(env.feature(pc.other).mu > 0 for pc in cf) for cf in res.witnesses)
    assert res.count_ecfs() == total == len(res.ecfs())
    init = CF([PC("f6", "F1"), PC("f1", "F2"), PC("f2", "F3")])
    split = split_states(init, env)
    assert [str(c) for c in split] == ["{(f1,F2)dn, (f2,F3)st, (f6,F1)dn}",
                                       "{(f1,F2)dn, (f2,F3)dn, (f6,F1)dn}"]
    assert res.ecfs()[0] == CF()


def test_deterministic_and_seed_independent_set():
    from gclosure.ecf import set_cache_capacity

    obj, env = ConvexObject.box(BOX), step_env()
    old = set_cache_capacity(0)  # two real computations, not one cached object twice
    try:
        a = enumerate_ecfs(obj, env)
        b = enumerate_ecfs(obj, env)
    finally:
        set_cache_capacity(old)
    assert a is not b
    assert a.primitive_cfs == b.primitive_cfs
    assert [p.t for p in a.witnesses[a.primitive_cfs[5]]] == \
        [p.t for p in b.witnesses[b.primitive_cfs[5]]]
    c = enumerate_ecfs(obj, env, EnumerationSettings(seed=3))
    assert set(c.witnesses) == set(a.witnesses)


def test_sample_poses_stay_in_the_cf():
    sc = load_scenario("step")
    res = enumerate_ecfs(sc.obj, sc.env)
    g = rng(11)
    for cf in [res.primitive_cfs[0], res.primitive_cfs[60], res.primitive_cfs[-1], CF()]:
        poses = res.sample_poses(cf, 5, g)
        assert len(poses) >= 1
        for p in poses:
            assert pose_cf((sc.obj, sc.env), p) == cf


@pytest.mark.parametrize("shape", ["box", "prism"])
def test_step_against_the_brute_force_sampler(shape):
    """The step (a half-space and an unbounded block with an edge): the enumerator and the
    independent sampler find the same CFs, and every witness of ours passes the sampler's own
    first-principles pose check."""
    from oracle_sampler import cf_at_pose, sampled_cfs

    obj = (ConvexObject.box([0.8, 0.6, 0.5]) if shape == "box"
           else ConvexObject.from_points(prism_points()))
    env = step_env()
    solids = [[(s.A[k], float(s.b[k])) for k in range(len(s.b))] for s in env.solids]
    res = enumerate_ecfs(obj, env)
    ours = _as_oracle(obj, env, res.primitive_cfs)
    theirs = sampled_cfs(obj.vertices, solids, seed=0)
    assert ours == theirs, (len(ours - theirs), len(theirs - ours))
    for cf, poses in res.witnesses.items():
        want = _as_oracle(obj, env, [cf]).pop()
        assert cf_at_pose(obj.vertices, solids, poses[0].rotation, poses[0].translation) == want


def test_an_alignment_is_realised_where_its_contact_can_happen():
    """``ecf._realised`` (which decides where the enumerator steps off a 0-D cell and which walk
    orientations it keeps) against first principles, at random orientations on each alignment
    surface of an irregular polyhedron on the step.  An object edge parallel to the floor is
    realised exactly where the object lowered onto the floor rests on an edge along it (alone, or
    in a face): ``pose_cf`` decides.  An object face perpendicular to the step's edge is realised
    exactly where its outward normal, negated, lies between the edge's two facet normals (angles
    in the plane across the edge).  Orientations within the realised margin of a tie are left
    out, and must be few."""
    from scipy.spatial.transform import Rotation

    from gclosure.ecf import _alignment_circles, _realised
    from gclosure.scene import Pose, Scene
    from gclosure.so3 import project_rotations
    from gclosure.tolerances import TOL

    obj = ConvexObject.from_points(irregular_points())
    env = step_env()
    ctx = Scene(obj, env)
    C = _alignment_circles(ctx)
    floor_ctx = Scene(obj, floor_env())
    gen = rng(3)
    checked = {"face": 0, "edge": 0}
    ties = 0
    for ci in range(len(C.W)):
        R0 = Rotation.random(60, random_state=gen).as_matrix()
        R, res = project_rotations(R0, np.repeat(C.W[ci][None, None], 60, 0),
                                   np.repeat(C.D[ci][None, None], 60, 0))
        R = R[res < TOL.align_accept]
        got = _realised(ctx, C, R, np.full((len(R), 1), ci))[:, 0]
        d = C.D[ci]
        for Rk, g in zip(R, got):
            if C.kind[ci] == "face":
                if abs(abs(float(C.W[ci] @ [0, 0, 1])) - 1) > 1e-9:
                    continue  # the riser's alignments: same rule, checked on the floor's
                h = (obj.vertices @ Rk.T)[:, 2]
                srt = np.sort(h)
                cf = pose_cf(floor_ctx, Pose.of(Rk, [0.0, 0.0, -srt[0]]))
                (pc,) = tuple(cf)
                prim = obj.primitive(pc.obj)
                along = [e for e in range(obj.n_edges)
                         if set(obj.edge_vertices[e]) <= set(prim.vertices)
                         and abs(abs(float(obj.edge_direction(e) @ d)) - 1) < 1e-9]
                truth = bool(along)
                tie = not truth and srt[1] - srt[0] < 2 * TOL.realised_length * ctx.scale
            else:
                e_dir = np.array([0.0, 1.0, 0.0])
                n1, n2 = np.array([-1.0, 0, 0]), np.array([0.0, 0, 1])
                truth, tie = False, False
                for f in np.flatnonzero(np.abs(obj.face_normals @ d) > 1 - 1e-9):
                    u = -(Rk @ obj.face_normals[f])
                    assert abs(u @ e_dir) < 1e-9
                    a1, a2 = (np.arccos(np.clip(u @ n, -1, 1)) for n in (n1, n2))
                    truth |= abs(a1 + a2 - np.pi / 2) < 1e-9
                    tie |= min(a1, a2) < 5 * TOL.realised_angle
            if tie:
                ties += 1
                continue
            checked[C.kind[ci]] += 1
            assert g == truth, (C.kind[ci], ci, Rk.tolist())
    assert checked["face"] > 300 and checked["edge"] > 300, checked
    assert ties < 0.02 * sum(checked.values()), (ties, checked)


def test_the_enumeration_is_the_same_with_two_workers(monkeypatch):
    """Forked workers analyse the chunks and the witnesses are taken in chunk order here: the
    CFs, every witness (bit for bit) and their order are those of one process -- also when the
    workers' cut candidate lists run out and the chunk is redone here (a cap of one candidate per
    formation and chunk forces that)."""
    import gclosure.ecf as ecf
    from gclosure.scene import Scene

    sc = load_scenario("corner-small")
    ctx = Scene(sc.obj, sc.env)
    st = EnumerationSettings()
    Rs = ecf._orientations(ctx, st)[::3]  # 7 chunks
    one, cells1 = ecf._analyse(ctx, Rs, st, workers=1)

    def same(a, b):
        return list(a) == list(b) and all(
            len(a[k]) == len(b[k]) and all(
                np.array_equal(p.rotation, q.rotation)
                and np.array_equal(p.translation, q.translation) for p, q in zip(a[k], b[k]))
            for k in a)

    two, cells2 = ecf._analyse(ctx, Rs, st, workers=2)
    assert cells1 == cells2 and same(one, two)
    monkeypatch.setattr(ecf, "_CAP", 1 / st.witnesses)
    redone = []
    real = ecf._chunk_candidates
    monkeypatch.setattr(ecf, "_chunk_candidates",
                        lambda *a, **k: redone.append(k.get("cap")) or real(*a, **k))
    cut, cells3 = ecf._analyse(ctx, Rs, st, workers=2)
    assert None in redone  # some chunk was redone in full here
    assert cells1 == cells3 and same(one, cut)


def test_walks_in_parts_merge_into_the_walk_of_all_starts(monkeypatch):
    """The walks of any split of the starts, merged by their keys, are the one walk of all of
    them bit for bit and in the same order -- the split points of the steps too (the step has
    walks that change two event functions in one step) -- and so are the orientations that
    two workers construct."""
    import gclosure.ecf as ecf
    from gclosure.scene import Scene

    sc = load_scenario("step")
    ctx = Scene(sc.obj, sc.env)
    C = ecf._alignment_circles(ctx)
    pairs = C.pairs()
    cs, csub = ecf._curve_starts(C, [p for p in pairs if C.group[p[0]] != C.group[p[1]]])
    fs, fsub = ecf._flat_starts(ctx, C, pairs)
    starts, ssub = np.concatenate([cs, fs]), np.concatenate([csub, fsub])
    events = ecf._Events(ctx, C)
    whole = ecf._trace(starts, ssub, C.W, C.D, 0.03, ecf._LOOP_CAP, events)
    assert len(whole[2]) > 100  # split points, from more than one round of bisection
    n = len(starts)
    parts = [(0, 1), (1, n // 3), (n // 3, n // 3 + 7), (n // 3 + 7, n)]
    got = [ecf._trace_keyed(starts[lo:hi], ssub[lo:hi], C.W, C.D, 0.03, ecf._LOOP_CAP, events)
           for lo, hi in parts]
    for a, b in zip(whole, ecf._merge_walks(parts, got)):
        assert a.shape == b.shape and a.tobytes() == b.tobytes()
    st = EnumerationSettings()
    monkeypatch.setattr(ecf, "_PARALLEL_WALKERS", 0)  # the step's 114 starts, in the workers
    assert ecf._orientations(ctx, st, workers=2).tobytes() == ecf._orientations(ctx, st).tobytes()


def test_witness_rechecks_in_the_workers_are_those_of_one_process(monkeypatch):
    """The witnesses' re-check (the pose check at the contact tolerance, then at the tighter
    one where the first holds) in parts in the workers: the verdict of every pose as two full
    checks in one process give it -- on witnesses of the step, some lifted by 2 tolerances
    (the first check fails) and some by 0.75 (only the tighter one fails)."""
    import gclosure.ecf as ecf
    from gclosure.contacts import CF, PC
    from gclosure.scene import Pose, Scene, pose_cf_many
    from gclosure.tolerances import TOL

    sc = load_scenario("step")
    ctx = Scene(sc.obj, sc.env)
    st = EnumerationSettings()
    found, _ = ecf._analyse(ctx, ecf._orientations(ctx, st)[::40], st)
    poses, want = [], []
    for pairs, ps in found.items():
        poses.extend(ps)
        want.extend([CF(PC(a, b) for a, b in pairs)] * len(ps))
    rng = np.random.default_rng(5)
    for i, lift in zip(rng.choice(len(poses), 60, replace=False), [2.0, 0.75] * 30):
        t = np.asarray(poses[i].translation) + [0.0, 0.0, lift * ctx.tol]
        poses[i] = Pose.of(poses[i].rotation, t)
    checks = [pose_cf_many(c, poses) for c in (ctx, ctx.with_tolerance(TOL.witness_tighter))]
    first = np.array([got == cf for got, cf in zip(checks[0], want)])
    both = first & np.array([got == cf for got, cf in zip(checks[1], want)])
    assert not first.all() and (first & ~both).any() and both.sum() > len(poses) // 2
    monkeypatch.setattr(ecf, "_PARALLEL_CHECKS", 0)
    assert np.array_equal(ecf._witnesses_hold(ctx, poses, want, workers=2), both)
    assert np.array_equal(ecf._witnesses_hold(ctx, poses, want), both)


def test_row_ranks_are_numpys_unique_inverse():
    """The signature ranks that group orientations: numpy.unique(axis=0)'s inverse, on rows
    with negative entries, duplicates and constant columns."""
    import gclosure.ecf as ecf

    rng = np.random.default_rng(3)
    for shape in [(0, 4), (1, 3), (50, 1), (300, 6), (2000, 40)]:
        A = rng.integers(-2, 3, size=shape).astype(np.int64)
        if shape[1] > 2:
            A[:, 1] = 7  # a constant column
            A[: shape[0] // 2] = A[shape[0] // 2: 2 * (shape[0] // 2)]  # duplicated rows
        want = np.unique(A, axis=0, return_inverse=True)[1].reshape(-1) if len(A) else []
        assert np.array_equal(ecf._row_ranks(A), want)


def _oracle_scene(name):
    """A scene of tests/oracle_obstacles.py as tests/test_obstacles.py builds it."""
    from test_obstacles import _scene

    obj, env, _, _ = _scene(name)
    return obj, env


def _cfs_at(ctx, Rs):
    import gclosure.ecf as ecf

    found, _ = ecf._analyse(ctx, Rs, EnumerationSettings())
    return {frozenset(pairs) for pairs in found}


def test_a_short_arc_between_two_events_is_reached_by_splitting_the_walk():
    """The irregular polyhedron of tests/test_obstacles.py with face f6 flat on the floor of the
    step scene touches the step's edge with its edge e6 only for 0.7 mrad of its turn about the
    vertical (measured: -0.49 to +0.21 mrad about the oracle's witness), much less than the walk's
    step and the 1 mrad step off a 0-D cell.  The walk of f6's circle alone never lands in that
    window; its steps that change the sign of two event functions are split, and a split point
    does.  The oracle sampler's witness checks the CF from first principles."""
    import gclosure.ecf as ecf
    from gclosure.scene import Scene

    obj, env = _oracle_scene("irregular_step")
    ctx = Scene(obj, env)
    C = ecf._alignment_circles(ctx)
    fs, fsub = ecf._flat_starts(ctx, C, C.pairs())
    n6 = obj.face_normals[next(iter(obj.primitive("f6").faces))]
    mine = np.flatnonzero(np.abs(np.einsum("nij,j->ni", fs, n6) - [0, 0, -1.0]).max(axis=1)
                          < 1e-9)
    assert len(mine)
    walk, _, split, _ = ecf._trace(fs[mine], fsub[mine], C.W, C.D, 0.03, ecf._LOOP_CAP,
                                   ecf._Events(ctx, C))
    want = frozenset({("f6", "F1"), ("e6", "E1")})
    assert want not in _cfs_at(ctx, walk)
    assert len(split) and want in _cfs_at(ctx, split)


def test_a_metric_cell_of_an_edge_flat_on_the_floor_is_reached_by_its_tilt_slab():
    """Edge e15 of the irregular polyhedron flat on the floor while edge e24 crosses the step's
    edge: a 2-D region cut out of e15's alignment surface by the level 0.15 m (e24's end rising
    to the step's height) that the surface's 400 projections missed.  The tilt slabs between
    levels reach it; the brute-force sampler of tests/test_obstacles.py found it independently
    (its witness tilts e15's surface there)."""
    import gclosure.ecf as ecf
    from gclosure.scene import Scene

    obj, env = _oracle_scene("irregular_step")
    ctx = Scene(obj, env)
    C = ecf._alignment_circles(ctx)
    ev = ecf._Events(ctx, C)
    assert ev.Lc.tolist() == [0.15]  # the step's top above the floor: the only level
    Rs = ecf._tilt_slabs(ctx, C, ev, 0.03)
    G = np.abs(np.einsum("ci,nij,cj->nc", C.W, Rs, C.D))
    Rs = Rs[((G < 1e-12) | (G > 1e-6)).all(axis=1)]
    assert frozenset({("e15", "F1"), ("e24", "E1")}) in _cfs_at(ctx, Rs)
    # without levels (a floor alone) there are no slabs
    alone = Scene(obj, Environment([env.solids[0]]))
    Ca = ecf._alignment_circles(alone)
    assert len(ecf._tilt_slabs(alone, Ca, ecf._Events(alone, Ca), 0.03)) == 0


def test_every_piece_of_a_curve_is_walked():
    """The curve of e17 flat on the floor with f11 parallel to the step's edge (irregular
    polyhedron of tests/test_obstacles.py) has several closed pieces; the oracle sampler's
    witness of {(e17,F1), (f11,E1)} lies on one that random starts reach about one time in three
    (measured: 20 of 64; the older walk, 4 random starts over 2 pi, missed it for 2 of 10
    seeds).  The walks from the constructed starts (one per run of each branch) pass within a
    step of it, and every walker goes round its piece and back."""
    import gclosure.ecf as ecf
    from gclosure.scene import Scene

    obj, env = _oracle_scene("irregular_step")
    ctx = Scene(obj, env)
    C = ecf._alignment_circles(ctx)
    Rw = np.array([[0.25798042591178416, -0.913854069481821, 0.3135551618740946],
                   [-0.8894828376352686, -0.0979530728402318, 0.4463468125499124],
                   [-0.37718215943849304, -0.3940506759449494, -0.8381274863579189]])
    on = tuple(np.flatnonzero(np.abs(np.einsum("ci,ij,cj->c", C.W, Rw, C.D)) < 1e-9).tolist())
    assert len(on) == 2 and C.group[on[0]] != C.group[on[1]]
    starts, subs = ecf._curve_starts(C, [on])
    assert len(starts) >= 2
    walk, wsub, _, _ = ecf._trace(starts, subs, C.W, C.D, 0.03, ecf._LOOP_CAP,
                                  ecf._Events(ctx, C))
    angle = np.arccos(np.clip((np.einsum("nij,ij->n", walk, Rw) - 1) / 2, -1, 1))
    assert angle.min() < 0.03
    # every walker closed its piece before the cap: a longer cap adds nothing
    longer, _, _, _ = ecf._trace(starts, subs, C.W, C.D, 0.03, 2 * ecf._LOOP_CAP,
                                 ecf._Events(ctx, C))
    assert len(longer) == len(walk)
