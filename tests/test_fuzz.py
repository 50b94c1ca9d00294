"""Property-based fuzzing (hypothesis) of scenario files through the command line, and of the
geometry / scenario Python API.

Layer 1 writes random scenario TOML texts — valid ones (convex meshes written as STL/OBJ/OFF/PLY
next to the scenario, boxes, environments of half-spaces, boxes, blocks and meshes, robot types,
tasks, settings) and mutated ones (wrong types, missing and unknown keys, bad numbers, bad meshes,
bad paths, unknown labels, non-modes, huge counts, non-UTF-8 bytes, TOML syntax errors) — and
runs ``gclosure.cli.main`` in-process.  The contract (docs/cli.md): exit 0 with a well-formed
report, or exit 2 with ONE line ``gclosure: ...`` naming the scenario file (and the key when the
mutation knows it); never exit 1, an escaping exception or a hang.  Valid scenarios are also
checked against independent oracles: the face/edge/vertex counts of integer-grid hulls computed
exactly, ``primitive_cfs = F + E + V`` and ``ecfs = 1 + (1 or 2)·(F + E + V)`` on one plane, the
labelled RCF count from an exponential generating function, C(combinations, 2), and the shape of
the least-cost paths.

Layer 2 feeds random and malformed values to the constructors (ConvexObject.box / from_points /
from_mesh, Solid + Environment, RobotType + RobotClasses, parse_cf): the result is a valid object
or a :class:`GClosureError`, never another exception type.

Outcomes (ok / located error by key) are tallied and printed at the end of the session.
Default: small, derandomized, no example database.  ``pytest -m slow tests/test_fuzz.py`` runs
the long variants (many more examples, random seeds).
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import re
import signal
import tempfile
import time
import warnings
from collections import Counter, defaultdict
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import trimesh
from hypothesis import HealthCheck, assume, given, note, settings
from hypothesis import strategies as st

from gclosure.cli import main
from gclosure.contacts import CF, parse_cf
from gclosure.errors import GClosureError
from gclosure.geometry import ConvexObject, Environment, Solid

# ============================================================================ settings, tally

_COMMON = dict(deadline=None, database=None, print_blob=True,
               suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                      HealthCheck.data_too_large, HealthCheck.filter_too_much])
DEFAULT = settings(derandomize=True, **_COMMON)
SLOW = settings(derandomize=False, **_COMMON)

#: wall-clock limits (s) of one CLI call, generous for a loaded 2-core machine
LIMIT_DESCRIBE = 20.0
LIMIT_COUNT = 60.0

TALLY: dict[str, Counter] = defaultdict(Counter)
TIMES: dict[str, float] = defaultdict(float)


def tally(test: str, outcome: str) -> None:
    TALLY[test]["examples"] += 1
    TALLY[test][outcome] += 1


def summary_lines() -> list[str]:
    lines = []
    for test in sorted(TALLY):
        c = TALLY[test]
        n = c["examples"]
        parts = sorted(((k, v) for k, v in c.items() if k != "examples"), key=lambda kv: -kv[1])
        ok = sum(v for k, v in parts if k.startswith("ok"))
        lines.append(f"{test}: {n} examples in {TIMES[test]:.1f} s; ok {ok}, located errors {n - ok}")
        for k, v in parts:
            lines.append(f"    {v:6d}  {k}")
    return lines


class _SummaryPlugin:
    @staticmethod
    def pytest_terminal_summary(terminalreporter):
        if TALLY:
            terminalreporter.write_sep("-", "fuzz outcomes (tests/test_fuzz.py)")
            for ln in summary_lines():
                terminalreporter.write_line(ln)


@pytest.fixture(scope="module", autouse=True)
def _fuzz_summary(request):
    """Print the tally in pytest's terminal summary (also without -s)."""
    pm = request.config.pluginmanager
    if not pm.has_plugin("gclosure-fuzz-summary"):
        pm.register(_SummaryPlugin(), "gclosure-fuzz-summary")
    yield


class FuzzTimeout(BaseException):
    """Raised by the alarm; a BaseException so that main()'s safety net does not swallow it."""


@contextlib.contextmanager
def time_limit(seconds: float, what: str):
    def handler(signum, frame):
        raise FuzzTimeout(f"{what}: no answer within {seconds:.0f} s (a hang?)")

    old = signal.signal(signal.SIGALRM, handler)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def run_cli(capsys, argv: list[str], limit: float) -> tuple[int, str, str]:
    """``main(argv)`` in-process: (exit status, stdout, stderr); a hang fails the example."""
    capsys.readouterr()
    try:
        with time_limit(limit, " ".join(argv[:2])), warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            try:
                rc = main(argv)
            except SystemExit as exc:  # argparse
                rc = exc.code if isinstance(exc.code, int) else 1
    except FuzzTimeout as exc:
        raise AssertionError(str(exc)) from None
    cap = capsys.readouterr()
    # outside pytest a warning is printed on standard error (two lines each)
    shown = "".join(f"{x.filename}:{x.lineno}: {x.category.__name__}: {x.message}\n  ...\n"
                    for x in w)
    return rc, cap.out, shown + cap.err


def error_kind(err: str, fname: str) -> str:
    """The located key of a one-line error, indices dropped: 'object.mesh', 'robots[].count'."""
    msg = err.strip().removeprefix("gclosure: ")
    msg = msg.split(": ", 1)[1] if msg.split(": ", 1)[0].endswith(fname) else msg
    head = msg.split(": ", 1)[0] if ": " in msg else msg
    head = re.sub(r"\[\d+\]", "[]", head)
    if not re.fullmatch(r"[A-Za-z0-9_.\[\]-]+", head) or len(head) > 40:
        head = " ".join(msg.split()[:4])
        head = re.sub(r"\d+", "N", head)
    return head


def assert_one_located_line(err: str, fname: str, needle: str | None = None) -> None:
    assert err.endswith("\n") and err.count("\n") == 1, f"not one line: {err!r}"
    assert err.startswith("gclosure: "), err
    assert "Traceback" not in err and "internal error" not in err, err
    assert fname in err, f"the message does not name the file {fname}: {err!r}"
    if needle is not None:
        assert needle in err, f"the message does not name {needle!r}: {err!r}"


# ============================================================================ TOML writer

_BARE = re.compile(r"[A-Za-z0-9_-]+")


def _key(k: str) -> str:
    return k if _BARE.fullmatch(k) else _str(k)


def _str(s: str) -> str:
    out = ['"']
    for ch in s:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    out.append('"')
    return "".join(out)


def _val(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _str(v)
    if isinstance(v, list):
        return "[" + ", ".join(_val(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(k)} = {_val(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def _is_aot(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def dump_toml(data: dict[str, Any]) -> str:
    """TOML text of ``data``: top-level tables and arrays of tables as sections, one more level
    of tables as sections, everything deeper inline."""
    lines: list[str] = []

    def section(d: dict[str, Any], prefix: str, depth: int) -> None:
        nested = []
        for k, v in d.items():
            if depth < 2 and (isinstance(v, dict) or _is_aot(v)):
                nested.append((k, v))
            else:
                lines.append(f"{_key(k)} = {_val(v)}")
        for k, v in nested:
            name = prefix + _key(k)
            if isinstance(v, dict):
                lines.append(f"\n[{name}]")
                section(v, name + ".", depth + 1)
            else:
                for item in v:
                    lines.append(f"\n[[{name}]]")
                    section(item, name + ".", 2)

    section(data, "", 0)
    return "\n".join(lines) + "\n"


# ============================================================================ shapes

GRID = st.integers(-3, 3)


def exact_counts(P: np.ndarray) -> tuple[int, int, int] | None:
    """(faces, edges, vertices) of the hull of integer points, exactly; None when flat."""
    pts = np.unique(np.asarray(P, dtype=np.int64), axis=0)
    if len(pts) < 4 or np.linalg.matrix_rank((pts - pts[0]).astype(float)) < 3:
        return None
    planes = set()
    for i, j, k in itertools.combinations(range(len(pts)), 3):
        n = np.cross(pts[j] - pts[i], pts[k] - pts[i])
        if not n.any():
            continue
        s = pts @ n - n @ pts[i]
        if (s <= 0).all() or (s >= 0).all():
            if (s > 0).any():
                n = -n
            g = math.gcd(*(int(abs(x)) for x in n))
            n = n // g
            planes.add((tuple(int(x) for x in n), int(n @ pts[i])))
    A = np.array([p[0] for p in planes])
    b = np.array([p[1] for p in planes])
    on = (pts @ A.T == b).sum(axis=1)
    F, V = len(planes), int((on >= 3).sum())
    return F, V + F - 2, V


@st.composite
def grid_polytope(draw) -> np.ndarray:
    pts = np.array(draw(st.lists(st.tuples(GRID, GRID, GRID), min_size=4, max_size=9,
                                 unique=True)))
    assume(exact_counts(pts) is not None)
    return pts


def regular_polytope(kind: str, n: int) -> np.ndarray:
    ang = 2 * np.pi * np.arange(n) / n + 0.3
    ring = np.column_stack([np.cos(ang), np.sin(ang)])
    if kind == "prism":
        return np.array([[x, y, z] for z in (-0.5, 0.5) for x, y in ring])
    return np.vstack([np.column_stack([ring, np.full(n, -0.4)]), [[0.1, -0.05, 0.6]]])


def regular_counts(kind: str, n: int) -> tuple[int, int, int]:
    return (n + 2, 3 * n, 2 * n) if kind == "prism" else (n + 1, 2 * n, n + 1)


#: "obj-exact" writes every coordinate with repr (the mesh is read back bit for bit); trimesh's
#: writers round (STL and PLY to single precision, OBJ/OFF to 8 digits)
MESH_FORMATS = ("obj-exact", "obj-exact", "stl", "stl_ascii", "obj", "off", "ply")
_EXT = {"stl": "stl", "stl_ascii": "stl", "obj": "obj", "off": "off", "ply": "ply",
        "obj-exact": "obj"}


class Blob(bytes):
    """File content with a short repr (falsifying examples stay readable)."""

    def __repr__(self) -> str:
        return f"<{len(self)} bytes>"


def mesh_bytes(mesh: trimesh.Trimesh, fmt: str) -> Blob:
    if fmt == "obj-exact":
        lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(mesh.vertices, float).tolist()]
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(mesh.faces).tolist()]
        return Blob(("\n".join(lines) + "\n").encode())
    out = mesh.export(file_type=fmt)
    return Blob(out.encode() if isinstance(out, str) else out)


@st.composite
def convex_shape(draw) -> dict[str, Any]:
    """A convex polytope: its points (object frame, float) and its exact (F, E, V)."""
    kind = draw(st.sampled_from(["grid", "grid", "grid", "prism", "pyramid", "rotated-box"]))
    scale = draw(st.sampled_from([0.1, 0.25, 0.5, 1.0, 2.0]))
    offset = np.array(draw(st.tuples(*[st.sampled_from([0.0, 0.5, -1.25])] * 3)))
    if kind == "grid":
        ip = draw(grid_polytope())
        counts = exact_counts(ip)
        pts = ip * scale / 3.0
    elif kind in ("prism", "pyramid"):
        n = draw(st.integers(3, 6))
        pts = regular_polytope(kind, n) * scale
        counts = regular_counts(kind, n)
    else:
        ext = np.array(draw(st.tuples(*[st.sampled_from([0.3, 0.5, 1.0, 1.7])] * 3)))
        m = trimesh.creation.box(extents=ext * scale)
        R = trimesh.transformations.random_rotation_matrix(
            np.random.default_rng(draw(st.integers(0, 2**16))).random(3))
        m.apply_transform(R)
        pts = np.asarray(m.vertices)
        counts = (6, 12, 8)
    return {"kind": kind, "points": np.asarray(pts, float) + offset, "counts": counts}


def hull_mesh(points: np.ndarray) -> trimesh.Trimesh:
    return trimesh.convex.convex_hull(points)


# ============================================================================ valid scenarios


@st.composite
def normal_vec(draw) -> list[float]:
    v = draw(st.tuples(*[st.integers(-2, 2)] * 3).filter(any))
    return [float(x) for x in v]


MU = st.one_of(st.just(0.0), st.sampled_from([0.1, 0.3, 0.5, 0.8]),
               st.floats(0.05, 1.5, allow_nan=False))


@st.composite
def halfspace_solid(draw, label: str | None) -> dict[str, Any]:
    face = {"normal": draw(normal_vec()),
            "point": list(draw(st.tuples(*[st.sampled_from([0.0, 0.5, -1.0, 2.0])] * 3))),
            "mu": draw(MU)}
    if label:
        face["label"] = label
    d: dict[str, Any] = {"faces": [face]}
    if draw(st.booleans()):
        d = {"name": draw(st.sampled_from(["floor", "wall", "ground plane", "s-1"])), **d}
    return d


@st.composite
def block_solid(draw, labels: list[str]) -> tuple[dict[str, Any], dict, dict]:
    """2-3 faces with normals along distinct axes: an unbounded block with convex edges (and a
    vertex for three).  Returns the solid, edge labels and vertex labels."""
    axes = draw(st.lists(st.integers(0, 2), min_size=2, max_size=3, unique=True))
    faces = []
    for ax, lab in zip(axes, labels):
        n = [0.0, 0.0, 0.0]
        n[ax] = float(draw(st.sampled_from([-1, 1])))
        p = [0.0, 0.0, 0.0]
        p[ax] = draw(st.sampled_from([0.0, 0.15, -0.4, 3.0]))
        faces.append({"label": lab, "normal": n, "point": p, "mu": draw(MU)})
    edges, verts = {}, {}
    if draw(st.booleans()):
        a, b = draw(st.sampled_from(list(itertools.combinations(labels[:len(axes)], 2))))
        edges[f"E{draw(st.integers(1, 9))}"] = [a, b]
    if len(axes) == 3 and draw(st.booleans()):
        verts[f"V{draw(st.integers(1, 9))}"] = labels[:3]
    return {"name": "block", "faces": faces}, edges, verts


@st.composite
def box_solid(draw) -> dict[str, Any]:
    lo = [draw(st.sampled_from([-3.0, 1.0, 2.5])) for _ in range(3)]
    hi = [x + draw(st.sampled_from([0.2, 1.0, 2.0])) for x in lo]
    return {"name": "crate", "box": {"min": lo, "max": hi}, "mu": draw(MU)}


@st.composite
def robot_types(draw, small: bool) -> list[dict[str, Any]]:
    """0-2 robot types.  ``small`` keeps the RCF classes few enough for a fast count."""
    out = []
    total = 0
    for i in range(draw(st.integers(0, 2))):
        model = draw(st.sampled_from(["actuator-line", "universal-joint", "six-axis"]))
        role = draw(st.sampled_from(["active", "passive", "switchable"]))
        count = draw(st.integers(1, 2 if small else 4))
        if small and total + count > 3:
            break
        total += count
        faces = [f"f{k}" for k in range(1, 5)]
        anyprim = faces + [f"e{k}" for k in range(1, 7)] + [f"v{k}" for k in range(1, 5)]
        choices = ["faces", "list"] if model == "six-axis" else ["faces", "list", "list", "group"]
        how = draw(st.sampled_from(choices))
        if how == "list":
            prims: Any = draw(st.lists(st.sampled_from(faces if model == "six-axis" else anyprim),
                                       min_size=1, max_size=3, unique=True))
        elif how == "group":
            prims = draw(st.sampled_from(["edges", "vertices", "all"]))
            if small:
                count = 1
        else:
            prims = "faces"
        rd: dict[str, Any] = {"name": f"type-{i}", "role": role, "model": model, "count": count,
                              "primitives": prims}
        if draw(st.booleans()):
            rd["max_per_primitive"] = draw(st.integers(1, 3))
        if draw(st.booleans()):
            rd["mu"] = draw(MU)
        if model == "six-axis" and draw(st.booleans()):
            rd["pad"] = [draw(st.sampled_from([0.05, 0.1, 0.2])) for _ in range(2)]
        out.append(rd)
    return out


@st.composite
def scenario_case(draw, single_plane: bool | None = None, two_planes: bool = False
                  ) -> dict[str, Any]:
    """A valid scenario: ``data`` (the TOML table), ``files`` (name -> bytes), and what is known
    about it for the oracles."""
    files: dict[str, bytes] = {}
    data: dict[str, Any] = {}
    # a box between two half-spaces (slow run only: tens of seconds to enumerate)
    two = two_planes and single_plane is None and draw(st.integers(0, 5)) == 0
    if draw(st.booleans()):
        data["name"] = draw(st.sampled_from(["fuzz", "a b", "ünï", "x" * 30]))
    if draw(st.booleans()):
        data["description"] = draw(st.sampled_from(["one line", "two\nlines", "", "∅ µ"]))
    # ---- object
    obj: dict[str, Any] = {}
    if two or draw(st.integers(0, 3)) == 0:
        size = [draw(st.sampled_from([0.05, 0.3, 0.6, 1.0, 2.5])) for _ in range(3)]
        obj["box"] = size
        counts = (6, 12, 8)
        center = np.zeros(3)
        corner = np.array(size) / 2
    else:
        shape = draw(convex_shape())
        mesh = hull_mesh(shape["points"])
        if draw(st.integers(0, 4)) == 0:
            mesh = mesh.subdivide()  # extra vertices on edges and faces: not primitives
        fmt = draw(st.sampled_from(MESH_FORMATS))
        sub = draw(st.sampled_from(["", "meshes/"]))
        name = f"{sub}shape.{_EXT[fmt]}"
        files[name] = mesh_bytes(mesh, fmt)
        obj["mesh"] = name
        counts = shape["counts"]
        center = shape["points"].mean(axis=0)
        corner = shape["points"][0] - center
        note(f"shape {shape['kind']} counts {counts} format {fmt}")
    if draw(st.booleans()):
        obj["mass"] = draw(st.sampled_from([0.1, 1.0, 20.0, 60]))
    if draw(st.integers(0, 3)) == 0:
        frac = draw(st.sampled_from([0.0, 0.3, 0.6]))
        obj["center_of_mass"] = [float(x) for x in center + frac * corner]
    data["object"] = obj
    # ---- environment
    env: dict[str, Any] = {}
    single = False if two else draw(st.booleans()) if single_plane is None else single_plane
    nums = draw(st.permutations(list(range(1, 10))))
    labels = [f"F{k}" for k in nums]
    plane_label = None
    countable = single
    solids = []
    edges: dict = {}
    verts: dict = {}
    if single:
        plane_label = labels[0] if draw(st.booleans()) else None
        solids.append(draw(halfspace_solid(plane_label)))
        plane_label = plane_label or "F1"
    elif two:  # a floor and a wall: count, slowly
        solids.append(draw(halfspace_solid("F1")))
        solids.append(draw(halfspace_solid("F2")))
        assume(np.linalg.matrix_rank(np.array([solids[0]["faces"][0]["normal"],
                                               solids[1]["faces"][0]["normal"]])) == 2)
        countable = True
    else:
        li = 0
        for _ in range(draw(st.integers(1, 3))):
            kind = draw(st.sampled_from(["half", "block", "box", "mesh"]))
            if kind == "half":
                solids.append(draw(halfspace_solid(labels[li] if draw(st.booleans()) else None)))
                li += 1
            elif kind == "block":
                s, e, v = draw(block_solid(labels[li:li + 3]))
                li += 3
                solids.append(s)
                edges.update({k: x for k, x in e.items() if k not in edges})
                verts.update({k: x for k, x in v.items() if k not in verts})
            elif kind == "box":
                solids.append(draw(box_solid()))
            else:
                pts = regular_polytope("prism", draw(st.integers(3, 5))) + [5.0, 0, 0]
                fmt = draw(st.sampled_from(MESH_FORMATS))
                fname = f"rock{len(solids)}.{_EXT[fmt]}"
                files[fname] = mesh_bytes(hull_mesh(pts), fmt)
                solids.append({"name": "rock", "mesh": fname, "mu": draw(MU)})
    env["solid"] = solids
    if edges:
        env["edges"] = edges
    if verts:
        env["vertices"] = verts
    if draw(st.integers(0, 4)) == 0:
        env["edge_friction"] = draw(st.sampled_from(["min", "max"]))
    data["environment"] = env
    # ---- robots
    robots = draw(robot_types(small=countable))
    if robots:
        data["robots"] = robots
    # ---- task (single plane: modes a face static on the plane, or random PCs)
    mu = solids[0]["faces"][0]["mu"] if single else None
    # every format, rounded ones included: the object is snapped to exact structure when it is
    # built (snap.py), so no count depends on the file's precision
    known_modes = True
    if single and draw(st.integers(0, 3)) > 0:
        task = {}
        for which in ("initial", "goal"):
            if draw(st.integers(0, 4)) == 0:
                continue
            if mu and draw(st.integers(0, 2)) > 0:
                f = draw(st.integers(1, 4))
                task[which] = {"ecf": [f"(f{f},{plane_label})st"], "rcf": []}
            else:
                known_modes = False
                prim = draw(st.sampled_from(["f1", "f3", "e1", "e4", "v2"]))
                state = draw(st.sampled_from(["st", "dn"])) if mu else "dn"
                ecf = [] if draw(st.booleans()) else [f"({prim},{plane_label}){state}"]
                rcf = []
                r = 0
                used: Counter = Counter()
                for ti, rd in enumerate(robots):
                    for _ in range(rd["count"]):
                        r += 1
                        if draw(st.booleans()):
                            continue
                        pr = rd["primitives"]
                        if isinstance(pr, list):
                            p = draw(st.sampled_from(pr))
                        elif pr == "faces":
                            p = f"f{draw(st.integers(1, 4))}"
                        else:
                            continue
                        if used[ti, p] >= rd.get("max_per_primitive", 1):
                            continue
                        used[ti, p] += 1
                        s = {"active": "ac", "passive": "ps"}.get(rd["role"]) or draw(
                            st.sampled_from(["ac", "ps"]))
                        rcf.append(f"({p},r{r}){s}")
                if draw(st.booleans()):
                    task[which] = {"ecf": ", ".join(ecf) or draw(st.sampled_from(["", "∅"])),
                                   "rcf": ", ".join(rcf)}
                else:
                    task[which] = {"ecf": ecf, "rcf": rcf}
        data["task"] = task
    # ---- settings
    if draw(st.booleans()):
        s_: dict[str, Any] = {}
        if draw(st.booleans()):
            s_["seed"] = draw(st.integers(0, 2**32))
        if draw(st.booleans()):
            s_["paths"] = draw(st.integers(0, 3))
        if draw(st.booleans()):
            s_["samples"] = draw(st.integers(1, 3))
        if draw(st.booleans()):
            s_["costs"] = {k: draw(st.integers(0, 3)) for k in
                           draw(st.lists(st.sampled_from(["1a", "1b", "2a", "2b", "2c"]),
                                         unique=True, max_size=5))}
        data["settings"] = s_
    return {"data": data, "files": files, "counts": counts, "single": single, "mu": mu,
            "plane": plane_label, "known_modes": known_modes,
            "countable": countable}


# ============================================================================ oracles


def expected_rcfs(types: list[tuple[int, int, int, int]]) -> int:
    """Labelled RCFs of robot types (count n, primitives P, states S, max per primitive m),
    the empty one included: per type Σ_K n!/(n-K)! [x^K] (Σ_{t<=m} S^t x^t / t!)^P."""
    total = 1
    for n, P, S, m in types:
        m = min(m, n)
        poly = [Fraction(S**t, math.factorial(t)) for t in range(m + 1)]
        prod = [Fraction(1)]
        for _ in range(P):
            new = [Fraction(0)] * min(len(prod) + m, n + 1)
            for i, a in enumerate(prod):
                for t, b in enumerate(poly):
                    if i + t <= n:
                        new[i + t] += a * b
            prod = new
        per = sum(math.perm(n, K) * c for K, c in enumerate(prod))
        assert per.denominator == 1
        total *= int(per)
    return total


def rcfs_oracle(case: dict[str, Any]) -> int:
    F, E, V = case["counts"]
    group = {"faces": F, "edges": E, "vertices": V, "all": F + E + V}
    types = []
    for rd in case["data"].get("robots", []):
        pr = rd["primitives"]
        P = len(pr) if isinstance(pr, list) else group[pr]
        S = 2 if rd["role"] == "switchable" else 1
        types.append((rd["count"], P, S, rd.get("max_per_primitive", 1)))
    return expected_rcfs(types)


def test_expected_rcfs_matches_shipped_counts():
    assert expected_rcfs([(2, 6, 1, 1)]) == 43  # floor-box
    # corner: 6 pushers on the 6 faces, 1 each; 3 transporters on f2, up to 3
    assert expected_rcfs([(6, 6, 1, 1), (3, 1, 1, 3)]) == 106616
    assert exact_counts(np.array(list(itertools.product([0, 1], repeat=3)))) == (6, 12, 8)
    assert exact_counts(np.array([[0, 0, 0], [2, 0, 0], [0, 2, 0], [0, 0, 2], [1, 0, 0]])) == \
        (4, 6, 4)


COUNT_KEYS = {"primitive_cfs", "ecfs", "rcfs", "combinations", "modes_tier1", "modes_tier2",
              "transitions_all_pairs", "transitions_tier1", "transitions_tier2"}


def check_count_report(rep: dict[str, Any], case: dict[str, Any] | None) -> None:
    assert {"scenario", "settings", "counts", "tier2", "search", "timings_s"} <= set(rep)
    c = rep["counts"]
    assert set(c) == COUNT_KEYS
    assert c["modes_tier2"] is None and c["transitions_tier2"] is None and rep["tier2"] is None
    for k, v in c.items():
        if v is not None:
            assert type(v) is int and v >= 0, (k, v)
    assert c["transitions_all_pairs"] == c["combinations"] * (c["combinations"] - 1) // 2
    assert c["modes_tier1"] <= c["combinations"] <= c["ecfs"] * c["rcfs"]
    assert c["ecfs"] >= c["primitive_cfs"] + 1
    assert isinstance(rep["timings_s"].get("total"), float)
    if case is None:
        return
    F, E, V = case["counts"]
    if case["single"]:
        assert c["primitive_cfs"] == F + E + V, (c, case["counts"])
        assert c["ecfs"] == 1 + (2 if case["mu"] else 1) * c["primitive_cfs"]
    assert c["rcfs"] == rcfs_oracle(case)
    task = case["data"].get("task", {})
    found = rep["search"]
    if "initial" not in task or "goal" not in task:
        assert found is None
        return
    assert found["tier"] == 1
    assert type(found["least_cost_paths"]) is int
    paths_setting = case["data"].get("settings", {}).get("paths", 3)
    if found["least_cost"] is None:
        assert found["least_cost_paths"] == 0 and found["paths"] == [] and found.get("reason")
        return
    assert type(found["least_cost"]) is int and found["least_cost_paths"] >= 1
    assert len(found["paths"]) <= min(paths_setting, found["least_cost_paths"])
    for path in found["paths"]:
        assert path[0]["cost"] == 0
        assert sum(step["cost"] for step in path) == found["least_cost"]
        assert len(path) - 1 == found["steps"]
        for step, which in ((path[0], "initial"), (path[-1], "goal")):
            want = task[which]
            assert step["ecf"] == sorted_pcs(want["ecf"]) and step["rcf"] == sorted_pcs(want["rcf"])


def sorted_pcs(x: Any) -> list[str]:
    return parse_cf(x).strings()


DESCRIBE_RE = re.compile(r"object: (\d+) faces, (\d+) edges, (\d+) vertices")


def check_describe(out: str, case: dict[str, Any] | None) -> None:
    assert out.startswith("scenario "), out[:200]
    m = DESCRIBE_RE.search(out)
    assert m, out[:400]
    F, E, V = map(int, m.groups())
    assert V - E + F == 2
    if case is not None:
        assert (F, E, V) == tuple(case["counts"]), f"describe says {(F, E, V)}, exact {case['counts']}"


# ============================================================================ layer 1: valid files


def write_case(root: Path, data: dict[str, Any] | None, files: dict[str, bytes],
               raw: bytes | None = None) -> Path:
    for name, content in files.items():
        p = root / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(content)
    path = root / "s.toml"
    path.write_bytes(raw if raw is not None else dump_toml(data).encode("utf-8"))
    return path


def count_eligible(case: dict[str, Any]) -> bool:
    return bool(case.get("countable"))


def _valid_body(capsys, case: dict[str, Any], test: str) -> None:
    t0 = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory() as td:
            root = Path(td)
            path = write_case(root, case["data"], case["files"])
            note(path.read_text(encoding="utf-8"))
            rc, out, err = run_cli(capsys, ["describe", str(path)], LIMIT_DESCRIBE)
            assert rc == 0, f"a valid scenario is refused: {err!r}"
            assert err == "", f"standard error of a successful describe: {err!r}"
            check_describe(out, case)
            if not count_eligible(case):
                tally(test, "ok describe")
                return
            js = root / "report.json"
            rc, out, err = run_cli(capsys, ["count", str(path), "--json", str(js), "--samples", "2"],
                                   LIMIT_COUNT)
            if rc == 2:
                assert_one_located_line(err, "s.toml")
                assert not case["known_modes"], f"known modes refused: {err!r}"
                kind = error_kind(err, "s.toml")
                assert kind.startswith("task.") or "RCF classes" in err, err
                tally(test, f"error {kind}")
                return
            assert rc == 0, err
            assert err == "", f"standard error of a successful count: {err!r}"
            rep = json.loads(js.read_text(encoding="utf-8"))
            check_count_report(rep, case)
            task = case["data"].get("task", {})
            if case["mu"] and "initial" in task and task["initial"]["ecf"] and \
                    task["initial"]["rcf"] in ([], "") and case["known_modes"]:
                pc = sorted_pcs(task["initial"]["ecf"])[0]
                rc, out, err = run_cli(capsys, ["check", str(path), "--ecf", pc, "--rcf", "",
                                                "--samples", "2", "--json", "-"], LIMIT_COUNT)
                assert rc == 0, err
                rep = json.loads(out)
                assert {"mode", "accessible", "tier1", "tier2"} <= set(rep)
                assert rep["accessible"] is True and rep["tier1"]["pass"] is True, rep
                assert rep["tier1"]["dim_ps"] == 6
                assert rep["tier2"]["status"] in ("closed", "not-closed", "undetermined")
                assert type(rep["tier2"]["samples"]) is int
                tally(test, "ok count+check")
                return
            tally(test, "ok count")
    finally:
        TIMES[test] += time.perf_counter() - t0


@settings(DEFAULT, max_examples=40)
@given(case=scenario_case(single_plane=True))
def test_valid_scenarios_count(capsys, case):
    _valid_body(capsys, case, "valid scenarios (describe, count, check)")


@settings(DEFAULT, max_examples=40)
@given(case=scenario_case(single_plane=False))
def test_valid_scenarios_describe(capsys, case):
    _valid_body(capsys, case, "valid scenarios, several solids (describe)")


@pytest.mark.slow
@settings(SLOW, max_examples=300)
@given(case=scenario_case(two_planes=True))
def test_valid_scenarios_slow(capsys, case):
    _valid_body(capsys, case, "slow: valid scenarios")


# ============================================================================ layer 1: malformed


def nonconvex_mesh() -> trimesh.Trimesh:
    m = trimesh.creation.icosphere(subdivisions=1)
    m.vertices[0] *= 0.3
    return m


def open_mesh() -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=[1, 1, 1])
    return trimesh.Trimesh(m.vertices, m.faces[:-2], process=False)


def flat_mesh() -> trimesh.Trimesh:
    """A closed tetrahedron with its apex in the base plane: zero volume."""
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0.2, 0.2, 0.0]], float)
    return trimesh.Trimesh(v, [[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]], process=False)


def two_tetrahedra() -> trimesh.Trimesh:
    a = trimesh.creation.box(extents=[1, 1, 1])
    b = a.copy()
    b.apply_translation([3, 0, 0])
    return trimesh.util.concatenate([a, b])


BAD_MESHES = {
    "non-convex": lambda: mesh_bytes(nonconvex_mesh(), "stl"),
    "open": lambda: mesh_bytes(open_mesh(), "stl"),
    "flat": lambda: mesh_bytes(flat_mesh(), "obj-exact"),
    "two bodies": lambda: mesh_bytes(two_tetrahedra(), "obj-exact"),
    "inside out": lambda: mesh_bytes(trimesh.Trimesh(trimesh.creation.box().vertices,
                                                     trimesh.creation.box().faces[:, ::-1],
                                                     process=False), "obj-exact"),
    "garbage": lambda: Blob(bytes(range(256)) * 3),
    "empty": lambda: Blob(b""),
    "text": lambda: Blob(b"solid x\nthis is not a mesh\nendsolid\n"),
    "nan vertex": lambda: Blob(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv nan 0 1\nf 1 2 3\nf 1 2 4\n"
                               b"f 2 3 4\nf 3 1 4\n"),
    "huge index": lambda: Blob(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 99999999\n"),
}


def _get(d: Any, path: tuple) -> Any:
    for k in path:
        d = d[k]
    return d


def _leaves(d: Any, path: tuple = ()) -> list[tuple]:
    """Paths of every value (tables and arrays included) below ``d``."""
    out = []
    if isinstance(d, dict):
        for k, v in d.items():
            out.append(path + (k,))
            out.extend(_leaves(v, path + (k,)))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            out.append(path + (i,))
            out.extend(_leaves(v, path + (i,)))
    return out


def key_text(path: tuple) -> str:
    """The scenario's own spelling of a key path: environment.solid[1].faces[2].mu."""
    out = ""
    for k in path:
        out += f"[{k + 1}]" if isinstance(k, int) else (f".{k}" if out else str(k))
    return out


#: keys whose value may legitimately take more than one type
_POLY = {"primitives", "ecf", "rcf", "mass", "mu", "count", "seed"}
NUMERIC = {"mass", "mu", "count", "max_per_primitive", "samples", "seed", "paths", "workers"}
VECTORS = {"box", "center_of_mass", "normal", "point", "min", "max", "pad"}

WEIRD = [None, "", "x", "∅", -1, 0, 1, 2**70, -0.0, 1e308, -1e308, float("nan"), float("inf"),
         float("-inf"), True, False, [], [1, 2], ["a"], [[1, 2, 3]], {}, {"a": 1}]


MUTATIONS = ("toml-syntax", "non-utf8", "unknown-key", "missing-key", "wrong-type", "bad-number",
             "bad-mesh", "bad-path", "label", "not-a-mode", "huge", "settings", "structure",
             "weird", "check-args")


@st.composite
def mutated_case(draw, kind: str | None = None) -> dict[str, Any]:
    """A valid case and one mutation; ``must_fail`` when the result is certainly invalid,
    ``needle`` a text the error must contain (its key)."""
    case = draw(scenario_case(single_plane=True if kind in ("not-a-mode", "huge", "check-args")
                              else None))
    data = json.loads(json.dumps(case["data"]))  # deep copy (floats and strings only)
    files = dict(case["files"])
    raw = None
    must_fail = True
    needle: str | None = None
    kind = kind or draw(st.sampled_from(MUTATIONS))
    paths = [p for p in _leaves(data) if p]
    if kind == "toml-syntax":
        text = dump_toml(data)
        how = draw(st.sampled_from(["truncate", "garbage", "duplicate", "unclosed"]))
        if how == "truncate":
            cut = draw(st.integers(1, max(1, len(text) - 1)))
            text = text[:cut] + "\n= = ]\n"
        elif how == "garbage":
            text = text + "\n[[[ ]\n"
        elif how == "duplicate":
            text = 'name = "a"\nname = "b"\n' + text.replace("name = ", "nom = ", 0)
        else:
            text = text + '\nx = "never closed\n'
        raw = text.encode()
        needle = "not valid TOML"
    elif kind == "non-utf8":
        text = dump_toml(data).encode()
        at = draw(st.integers(0, len(text)))
        raw = text[:at] + draw(st.sampled_from([b"\xff", b"\xc3\x28", b"\xed\xa0\x80", b"\x80"])) \
            + text[at:]
        needle = "cannot read"
    elif kind == "unknown-key":
        tables = [()] + [p for p in paths if isinstance(_get(data, p), dict)
                         and p[-1] not in ("edges", "vertices", "costs")]
        where = draw(st.sampled_from(tables))
        k = draw(st.sampled_from(["bogus", "Mass", "mu ", "robot", "fce", "ü"]))
        _get(data, where)[k] = 1
        needle = k if not where else key_text(where) + "." + k
    elif kind == "missing-key":
        required = [p for p in paths if p[-1] in (
            "object", "environment", "solid", "faces", "normal", "point", "role", "model",
            "count", "min", "max") or (p[-1] == "mu" and len(p) == 3 and p[0] == "environment")
            or (p[-1] == "mu" and "faces" in p) or (p[-1] == "name" and p[0] == "robots")
            or (p[-1] in ("box", "mesh") and p[0] == "object")]
        assume(required)
        p = draw(st.sampled_from(required))
        del _get(data, p[:-1])[p[-1]]
        needle = key_text(p[:-1]) if p[-1] in ("box", "mesh") else key_text(p)
        if p[-1] == "solid" or (isinstance(p[-1], str) and p[-1] == "faces"):
            needle = None
    elif kind == "wrong-type":
        p = draw(st.sampled_from(paths))
        old = _get(data, p)
        name = p[-1] if isinstance(p[-1], str) else p[-2]
        if isinstance(old, bool) or name in _POLY or isinstance(p[-1], int):
            must_fail = False
        if isinstance(old, (int, float)):
            new = draw(st.sampled_from(["7", True, [1.0], {"v": 1}]))
        elif isinstance(old, str):
            new = draw(st.sampled_from([7, 1.5, True, {"v": 1}]))
        elif isinstance(old, list):
            new = draw(st.sampled_from(["list", 3, {"v": 1}, [[]], [True, 1, 2]]))
        else:
            new = draw(st.sampled_from(["t", 3, [1, 2]]))
        _get(data, p[:-1])[p[-1]] = new
        if name in ("name", "description"):
            needle = None
        elif isinstance(p[-1], int):
            needle = None
        else:
            needle = key_text(p)
    elif kind == "bad-number":
        cands = [p for p in paths if p[-1] in ("mass", "mu") or
                 (isinstance(p[-1], int) and p[-2] in VECTORS)]
        assume(cands)
        p = draw(st.sampled_from(cands))
        v = draw(st.sampled_from([-0.5, -1e-9, float("nan"), float("inf"), float("-inf"),
                                  0.0, 1e308, 1e-320, -1e308]))
        _get(data, p[:-1])[p[-1]] = v
        name = p[-1] if isinstance(p[-1], str) else p[-2]
        certain = math.isnan(v) or math.isinf(v) or (v < 0 and name in ("mass", "mu")) or \
            (v == 0 and name == "mass")
        if name in ("box", "min", "max", "pad") and v <= 0 and name not in ("min", "max"):
            certain = True
        must_fail = certain
        needle = key_text(p if isinstance(p[-1], str) else p[:-1]) if certain else None
        if name in ("min", "max") or name == "box" and p[0] == "environment":
            needle = None
    elif kind == "bad-mesh":
        which = draw(st.sampled_from(sorted(BAD_MESHES)))
        fname = draw(st.sampled_from(["bad.stl", "bad.obj", "bad.off", "bad.ply", "bad.xyz",
                                      "bad"]))
        files[fname] = BAD_MESHES[which]()
        if draw(st.booleans()) or not data["environment"]["solid"]:
            data["object"].pop("box", None)
            data["object"]["mesh"] = fname
            data["object"].pop("center_of_mass", None)
            needle = "object.mesh"
        else:
            i = draw(st.integers(0, len(data["environment"]["solid"]) - 1))
            data["environment"]["solid"][i] = {"mesh": fname, "mu": 0.5}
            needle = f"environment.solid[{i + 1}]"
        note(f"bad mesh {which} as {fname}")
    elif kind == "bad-path":
        rel = draw(st.sampled_from(["missing.stl", "../missing.stl", "../../../../../etc/passwd",
                                    ".", "meshes", "/", "/dev/null", "x" * 300 + ".stl",
                                    "/".join(["d" * 200] * 25) + ".stl", "a\u0000b.stl",
                                    "\u00fc\u00df.stl", "", "~/x.stl", "C:\\\\x.stl"]))
        if rel == "meshes":
            files["meshes/keep.txt"] = Blob(b"")
        if draw(st.booleans()) or not data["environment"]["solid"]:
            data["object"].pop("box", None)
            data["object"]["mesh"] = rel
            data["object"].pop("center_of_mass", None)
            needle = "object.mesh"
        else:
            data["environment"]["solid"][0] = {"mesh": rel, "mu": 0.5}
            needle = "environment.solid[1]"
    elif kind == "label":
        how = draw(st.sampled_from(["task-obj", "task-env", "task-robot", "task-state",
                                    "task-malformed", "face-label", "edge-label", "robot-prim",
                                    "dup-robot", "dup-label"]))
        pcs = {"task-obj": "(f99,F1)st", "task-env": "(f1,F99)dn", "task-robot": "(f1,r99)ac",
               "task-state": "(f1,F1)xx", "task-malformed": draw(st.sampled_from(
                   ["f1-F1", "(f1 F1)st", "(,)st", "((f1,F1))st", "(f1,F1)st)", "(f1,F1)st,"
                    " (f1,F1)st", "{", "(f1,F1,r1)ac", "(ф1,F1)st"]))}
        if how in pcs:
            which = draw(st.sampled_from(["initial", "goal"]))
            part = "rcf" if how == "task-robot" else "ecf"
            data.setdefault("task", {})[which] = {part: [pcs[how]]}
            needle = f"task.{which}.{part}"
        elif how == "face-label":
            face = None
            for i, s_ in enumerate(data["environment"]["solid"]):
                if "faces" in s_:
                    face = (i, s_["faces"][0])
                    break
            assume(face is not None)
            face[1]["label"] = draw(st.sampled_from(["F0", "G1", "F", "f1", "F-1", "F1.5", "", " F1"]))
            needle = f"environment.solid[{face[0] + 1}].faces[1].label"
        elif how == "edge-label":
            data["environment"]["edges"] = draw(st.sampled_from([
                {"E1": ["F98", "F99"]}, {"X1": ["F1", "F2"]}, {"E1": ["F1"]}, {"E1": "F1"},
                {"E1": [1, 2]}]))
            needle = "environment"
        elif how == "robot-prim":
            assume(data.get("robots"))
            data["robots"][0]["primitives"] = draw(st.sampled_from(
                [["f99"], ["F1"], [""], [], ["f1", "f1"], "sides", ["r1"]]))
            needle = "robots[1].primitives"
        elif how == "dup-robot":
            assume(data.get("robots"))
            data["robots"].append(dict(data["robots"][0]))
            needle = f"robots[{len(data['robots'])}].name"
        else:
            data["environment"]["solid"] = [
                {"faces": [{"label": "F3", "normal": [0, 0, 1], "point": [0, 0, 0], "mu": 0.5}]},
                {"faces": [{"label": "F3", "normal": [1, 0, 0], "point": [-5, 0, 0], "mu": 0.5}]}]
            data.pop("task", None)
            needle = "F3"
    elif kind == "not-a-mode":
        assume(case["single"])
        plane = case["plane"]
        mu = case["mu"]
        how = draw(st.sampled_from(["edge", "vertex", "inaccessible", "static-frictionless"]))
        which = draw(st.sampled_from(["initial", "goal"]))
        task = data["task"] = {}  # the original task may itself be no mode
        if how == "edge" and mu:
            task[which] = {"ecf": [f"(e1,{plane})st"], "rcf": []}
        elif how == "vertex" and mu:
            task[which] = {"ecf": [f"(v1,{plane})st"], "rcf": []}
        elif how == "inaccessible" and mu:
            data["robots"] = [{"name": "p", "role": "active", "model": "actuator-line",
                               "count": 1, "primitives": ["f1"]}]
            task[which] = {"ecf": [f"(f1,{plane})st"], "rcf": ["(f1,r1)ac"]}
            other = "goal" if which == "initial" else "initial"
            task.pop(other, None)
        else:
            solid = data["environment"]["solid"][0]["faces"][0]
            solid["mu"] = 0.0
            task[which] = {"ecf": [f"(f1,{plane})st"], "rcf": []}
            needle = "frictionless"
        if needle is None:
            needle = f"task.{which}"
    elif kind == "huge":
        how = draw(st.sampled_from(["count", "count", "mpp", "types", "paths", "seed", "cost",
                                    "faces"]))
        if how == "count":
            n = draw(st.sampled_from([10**3, 10**5, 10**9, 2**70]))
            data["robots"] = [{"name": "p", "role": "active", "model": "actuator-line",
                               "count": n, "primitives": draw(st.sampled_from(
                                   ["faces", ["f1"], ["f1", "f2"]]))}]
            data.pop("task", None)
            must_fail = False
        elif how == "mpp":
            data["robots"] = [{"name": "p", "role": "switchable", "model": "actuator-line",
                               "count": 2, "primitives": ["f1", "f2"],
                               "max_per_primitive": draw(st.sampled_from([10**6, 10**12, 2**80]))}]
            data.pop("task", None)
            must_fail = False
        elif how == "types":
            data["robots"] = [{"name": f"t{i}", "role": "switchable", "model": "actuator-line",
                               "count": 2, "primitives": "all", "max_per_primitive": 2}
                              for i in range(draw(st.integers(3, 40)))]
            data.pop("task", None)
            must_fail = False
        elif how == "faces":
            m = trimesh.creation.icosphere(subdivisions=draw(st.integers(1, 2)))
            files["ball.obj"] = mesh_bytes(m, "obj-exact")
            data["object"] = {"mesh": "ball.obj"}
            data.pop("robots", None)
            data.pop("task", None)
            case = {**case, "single": False, "countable": False}  # describe only: many faces
            must_fail = False
        else:
            s_ = data.setdefault("settings", {})
            if how == "paths":
                s_["paths"] = 10**draw(st.sampled_from([6, 12, 30]))
            elif how == "seed":
                s_["seed"] = 10**draw(st.sampled_from([6, 19, 30]))
            else:
                s_["costs"] = {"1a": 10**draw(st.sampled_from([6, 18, 22])), "2b": 3}
            must_fail = False
    elif kind == "settings":
        s_ = data.setdefault("settings", {})
        k, v = draw(st.sampled_from([
            ("samples", 0), ("samples", -3), ("samples", 1.5), ("samples", "2"), ("seed", -1),
            ("seed", True), ("paths", -1), ("workers", 0), ("costs", {"1a": -1}),
            ("costs", {"9z": 1}), ("costs", {"2c": 0.5}), ("costs", [1, 2]), ("samples", float("nan"))]))
        s_[k] = v
        needle = "settings." + k
    elif kind == "structure":
        how = draw(st.sampled_from(["empty", "comments", "solid-empty", "solid-table", "robots-table",
                                    "task-list", "object-list", "env-string", "faces-empty",
                                    "two-shapes", "solid-two", "mode-string"]))
        if how == "empty":
            data = {}
            needle = "object"
        elif how == "comments":
            raw = b"# nothing here\n\n"
            needle = "object"
        elif how == "solid-empty":
            data["environment"]["solid"] = []
            needle = "environment.solid"
        elif how == "solid-table":
            data["environment"]["solid"] = {"faces": []}
            needle = "environment.solid"
        elif how == "robots-table":
            data["robots"] = {"name": "x"}
            needle = "robots"
        elif how == "task-list":
            data["task"] = [1, 2]
            needle = "task"
        elif how == "object-list":
            data["object"] = [{"box": [1, 1, 1]}]
            needle = "object"
        elif how == "env-string":
            data["environment"] = "floor"
            needle = "environment"
        elif how == "faces-empty":
            data["environment"]["solid"][0] = {"faces": []}
            needle = "environment.solid[1].faces"
        elif how == "two-shapes":
            data["object"]["box"] = [1, 1, 1]
            data["object"]["mesh"] = "x.stl"
            needle = "object"
        elif how == "solid-two":
            data["environment"]["solid"][0] = {"box": {"min": [0, 0, 0], "max": [1, 1, 1]},
                                               "faces": [], "mu": 0.5}
            needle = "environment.solid[1]"
        else:
            data["task"] = {"initial": "(f1,F1)st"}
            needle = "task.initial"
    elif kind == "check-args":
        pcs = st.one_of(PC_TEXT, st.sampled_from(["(f1,F1)st", "(e2,F1)dn", "(f2,r1)ac",
                                                  "(f3,r2)ps", "(v1,F1)dn", "(f1,F1)ac"]))
        texts = st.one_of(st.lists(pcs, max_size=3).map(", ".join),
                          st.sampled_from(["∅", "", "{}", "{(f1,F1)st", "(f1,F1)st,", "nonsense",
                                           "(f1,F1)st, (f1,F1)st", "\n", "(f1,F1)st\n(f2,F1)st"]))
        must_fail = False
        return {**case, "data": data, "files": files, "raw": None, "must_fail": False,
                "needle": None, "kind": kind, "check": (draw(texts), draw(texts))}
    else:  # weird: any value anywhere
        p = draw(st.sampled_from(paths))
        _get(data, p[:-1])[p[-1]] = draw(st.sampled_from(WEIRD))
        must_fail = False  # None drops the key: required or not, either outcome may be right
    return {**case, "data": data, "files": files, "raw": raw, "must_fail": must_fail,
            "needle": needle, "kind": kind}


def strip_none(v: Any) -> Any:
    """TOML has no null: a None value stands for a key (or array item) left out."""
    if isinstance(v, dict):
        return {k: strip_none(x) for k, x in v.items() if x is not None}
    if isinstance(v, list):
        return [strip_none(x) for x in v if x is not None]
    return v


def _mutated_body(capsys, case: dict[str, Any], test: str) -> None:
    t0 = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory() as td:
            root = Path(td) / "scen"
            root.mkdir()
            path = write_case(root, strip_none(case["data"]), case["files"], case["raw"])
            note(path.read_bytes().decode("utf-8", "replace")[:3000])
            rcs = []
            if case.get("check"):
                ecf, rcf = case["check"]
                rc, out, err = run_cli(capsys, ["check", str(path), "--ecf", ecf, "--rcf", rcf,
                                                "--samples", "2", "--json", "-"], LIMIT_COUNT)
                assert rc in (0, 2), f"exit {rc}: {err!r}"
                if rc == 0:
                    rep = json.loads(out)
                    assert {"mode", "accessible", "tier1", "tier2"} <= set(rep)
                    assert type(rep["tier1"]["dim_ps"]) is int and type(rep["tier1"]["dim_ac"]) is int
                    tally(test, "ok check-args")
                else:
                    assert err.endswith("\n") and err.count("\n") == 1, err
                    assert err.startswith("gclosure: ") and "internal error" not in err, err
                    assert any(x in err for x in ("--ecf", "--rcf", "s.toml")), err
                    tally(test, f"error check-args: {error_kind(err, 's.toml')}")
                return
            rc, out, err = run_cli(capsys, ["describe", str(path)], LIMIT_DESCRIBE)
            rcs.append(rc)
            assert rc in (0, 2), f"exit {rc}: {err!r}"
            if rc == 0:
                check_describe(out, None)
                if count_eligible(case):
                    js = Path(td) / "r.json"
                    rc, out, err = run_cli(capsys, ["count", str(path), "--json", str(js),
                                                    "--samples", "2"], LIMIT_COUNT)
                    rcs.append(rc)
                    assert rc in (0, 2), f"exit {rc}: {err!r}"
                    if rc == 0:
                        check_count_report(json.loads(js.read_text(encoding="utf-8")), None)
            if rc == 2:
                assert_one_located_line(err, "s.toml", case["needle"])
                tally(test, f"error {case['kind']}: {error_kind(err, 's.toml')}")
            else:
                assert not case["must_fail"], f"accepted although malformed ({case['kind']})"
                tally(test, f"ok {case['kind']} (harmless mutation)")
    finally:
        TIMES[test] += time.perf_counter() - t0


@pytest.mark.parametrize("kind", MUTATIONS)
@settings(DEFAULT, max_examples=10)
@given(data=st.data())
def test_malformed_scenarios(capsys, kind, data):
    _mutated_body(capsys, data.draw(mutated_case(kind)), "malformed scenarios (describe, count)")


@pytest.mark.slow
@pytest.mark.parametrize("kind", MUTATIONS)
@settings(SLOW, max_examples=120)
@given(data=st.data())
def test_malformed_scenarios_slow(capsys, kind, data):
    _mutated_body(capsys, data.draw(mutated_case(kind)), "slow: malformed scenarios")


# ============================================================================ layer 2: Python API

FLOATS = st.one_of(st.floats(-3, 3, allow_nan=False, allow_infinity=False),
                   st.sampled_from([0.0, -0.0, 1e-300, 1e300, float("nan"), float("inf"),
                                    float("-inf"), 1e-9, 5e-324]))


@st.composite
def point_cloud(draw) -> tuple[np.ndarray, bool, tuple | None]:
    """(points, certainly_invalid, exact counts or None)."""
    how = draw(st.sampled_from(["grid", "grid", "regular", "random", "flat", "line", "few",
                                "dup", "nonfinite", "shape"]))
    if how == "grid":
        ip = draw(grid_polytope())
        s = draw(st.sampled_from([1e-6, 1e-3, 0.1, 1.0, 7.0, 1e4]))
        return ip * s, False, exact_counts(ip)
    if how == "regular":
        kind = draw(st.sampled_from(["prism", "pyramid"]))
        n = draw(st.integers(3, 7))
        return regular_polytope(kind, n), False, regular_counts(kind, n)
    if how == "random":
        pts = np.array(draw(st.lists(st.tuples(FLOATS, FLOATS, FLOATS), min_size=4, max_size=12)))
        return pts, not np.isfinite(pts).all(), None
    if how == "flat":
        pts = np.array(draw(st.lists(st.tuples(FLOATS, FLOATS), min_size=4, max_size=8)))
        pts = np.column_stack([pts, np.full(len(pts), 0.25)])
        return pts, True, None
    if how == "line":
        t = np.array(draw(st.lists(st.floats(-2, 2), min_size=4, max_size=8)))
        return np.outer(t, [1.0, 2.0, -0.5]), True, None
    if how == "few":
        n = draw(st.integers(0, 3))
        return np.array(draw(st.lists(st.tuples(FLOATS, FLOATS, FLOATS), min_size=n,
                                      max_size=n))).reshape(-1, 3), True, None
    if how == "dup":
        return np.tile([[0.1, 0.2, 0.3]], (draw(st.integers(4, 8)), 1)), True, None
    if how == "nonfinite":
        ip = draw(grid_polytope()).astype(float)
        i = draw(st.integers(0, len(ip) - 1))
        ip[i, draw(st.integers(0, 2))] = draw(st.sampled_from([float("nan"), float("inf"),
                                                               float("-inf")]))
        return ip, True, None
    shape = draw(st.sampled_from([(4, 2), (5, 4), (2, 3, 3), (12,), (0, 3)]))
    return np.zeros(shape) + 0.5, True, None


def check_object(o: ConvexObject, pts: np.ndarray, counts: tuple | None) -> None:
    F, E, V = o.n_faces, o.n_edges, o.n_vertices
    assert V - E + F == 2 and F >= 4
    assert np.allclose(np.linalg.norm(o.face_normals, axis=1), 1.0)
    slack = 1e-7 * o.scale
    assert (o.vertices @ o.face_normals.T - o.face_offsets <= slack).all()
    assert (o.face_normals @ o.center_of_mass - o.face_offsets < 0).all()
    assert np.isfinite(o.mass) and o.mass > 0
    # every vertex is one of the given points
    d = np.abs(o.vertices[:, None, :] - pts[None, :, :]).max(axis=2).min(axis=1)
    assert (d <= 1e-9 * o.scale).all()
    assert len(o.primitives) == F + E + V
    if counts is not None:
        assert (F, E, V) == tuple(counts), ((F, E, V), counts)


def _api_points_body(args, test: str) -> None:
    (pts, invalid, counts), mass, com_how = args
    t0 = time.perf_counter()
    try:
        ok_shape = pts.ndim == 2 and pts.shape[1] == 3 and len(pts)
        with np.errstate(all="ignore"):
            centre = pts.mean(axis=0) if ok_shape else np.zeros(3)
        com = {"none": None, "centroid-ish": None if not np.isfinite(centre).all() else centre,
               "outside": np.array([1e6, 0, 0]), "nan": np.array([np.nan, 0, 0]),
               "short": np.array([0.0, 0.0])}[com_how]
        bad_mass = not (np.isfinite(mass) and mass > 0)
        must_fail = invalid or bad_mass or com_how in ("outside", "nan", "short")
        with time_limit(30, "from_points"), warnings.catch_warnings():
            warnings.simplefilter("error")  # a RuntimeWarning escaping is a bug too
            try:
                o = ConvexObject.from_points(pts, mass=mass, center_of_mass=com)
            except GClosureError as exc:
                assert str(exc) and "\n" not in str(exc)
                tally(test, f"error {type(exc).__name__}: {error_kind(str(exc), 'object')}")
                return
        assert not must_fail, "malformed input accepted"
        check_object(o, np.asarray(pts, float), counts)
        tally(test, "ok")
    finally:
        TIMES[test] += time.perf_counter() - t0


POINTS_ARGS = st.tuples(point_cloud(), st.one_of(st.sampled_from([1.0, 20.0]), FLOATS),
                        st.sampled_from(["none", "none", "centroid-ish", "outside", "nan", "short"]))


@settings(DEFAULT, max_examples=150)
@given(args=POINTS_ARGS)
def test_api_from_points(args):
    _api_points_body(args, "API ConvexObject.from_points")


@pytest.mark.slow
@settings(SLOW, max_examples=3000)
@given(args=POINTS_ARGS)
def test_api_from_points_slow(args):
    _api_points_body(args, "slow: API ConvexObject.from_points")


def _api_box_body(size, test: str) -> None:
    t0 = time.perf_counter()
    try:
        a = np.asarray(size, float)
        valid = a.shape == (3,) and np.isfinite(a).all() and (a > 0).all() and a.max() <= 1e100
        # refused: denormal sizes, shapes thinner than 1e-5 of their extent (geometry.py)
        sensible = valid and a.min() >= 1e-90 and a.min() / a.max() > 1e-4
        with time_limit(30, "box"), warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                o = ConvexObject.box(size)
            except GClosureError as exc:
                assert "\n" not in str(exc)
                tally(test, f"error {type(exc).__name__}")
                if sensible:
                    raise AssertionError(f"a valid box refused: {exc}") from None
                return
        assert valid, f"box({size}) accepted"
        assert (o.n_faces, o.n_edges, o.n_vertices) == (6, 12, 8)
        tally(test, "ok")
    finally:
        TIMES[test] += time.perf_counter() - t0


BOX_SIZES = st.one_of(st.lists(FLOATS, min_size=3, max_size=3),
                      st.lists(st.floats(1e-6, 1e6), min_size=3, max_size=3),
                      st.lists(FLOATS, min_size=0, max_size=5))


@settings(DEFAULT, max_examples=100)
@given(size=BOX_SIZES)
def test_api_box(size):
    _api_box_body(size, "API ConvexObject.box")


@pytest.mark.slow
@settings(SLOW, max_examples=2000)
@given(size=BOX_SIZES)
def test_api_box_slow(size):
    _api_box_body(size, "slow: API ConvexObject.box")


@st.composite
def mesh_file(draw) -> tuple[str, Blob, tuple | None, bool]:
    """(file name, content, exact counts or None, certainly invalid)."""
    if draw(st.integers(0, 2)) == 0:
        which = draw(st.sampled_from(sorted(BAD_MESHES)))
        return f"m.{draw(st.sampled_from(['stl', 'obj', 'off', 'ply']))}", BAD_MESHES[which](), \
            None, True
    shape = draw(convex_shape())
    fmt = draw(st.sampled_from(MESH_FORMATS))
    mesh = hull_mesh(shape["points"])
    return f"m.{_EXT[fmt]}", mesh_bytes(mesh, fmt), shape["counts"] if fmt == "obj-exact" \
        else None, False


def _api_mesh_body(arg, test: str) -> None:
    name, content, counts, invalid = arg
    t0 = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory() as td:
            p = Path(td) / name
            p.write_bytes(content)
            with time_limit(30, "from_mesh"), warnings.catch_warnings():
                warnings.simplefilter("error")
                try:
                    o = ConvexObject.from_mesh(p)
                except GClosureError as exc:
                    assert "\n" not in str(exc)
                    assert not (counts is not None), f"a valid exact mesh refused: {exc}"
                    tally(test, f"error {type(exc).__name__}: {str(exc).split(': ', 1)[-1][:30]}")
                    return
            assert not invalid, "a bad mesh accepted"
            assert o.n_vertices - o.n_edges + o.n_faces == 2
            if counts is not None:
                assert (o.n_faces, o.n_edges, o.n_vertices) == tuple(counts)
            tally(test, "ok")
    finally:
        TIMES[test] += time.perf_counter() - t0


@settings(DEFAULT, max_examples=60)
@given(arg=mesh_file())
def test_api_from_mesh(arg):
    _api_mesh_body(arg, "API ConvexObject.from_mesh")


@pytest.mark.slow
@settings(SLOW, max_examples=1000)
@given(arg=mesh_file())
def test_api_from_mesh_slow(arg):
    _api_mesh_body(arg, "slow: API ConvexObject.from_mesh")


@st.composite
def solids_spec(draw) -> tuple[list, dict, dict, str, bool]:
    """Random solids for Environment (rows, offsets, mu, labels), edge and vertex labels, the
    edge friction rule, and whether the input is certainly invalid."""
    invalid = False
    solids = []
    used = iter(draw(st.permutations(list(range(1, 13)))))
    dirty = draw(st.integers(0, 2)) == 0  # else only the lattice (and labels) can be wrong
    for i in range(draw(st.integers(1, 3))):
        m = draw(st.integers(1, 4))
        if dirty and draw(st.booleans()):
            A = np.array(draw(st.lists(st.tuples(FLOATS, FLOATS, FLOATS), min_size=m, max_size=m)))
            b = np.array(draw(st.lists(FLOATS, min_size=m, max_size=m)))
        else:  # axis-aligned blocks: usually valid
            axes = draw(st.lists(st.integers(0, 2), min_size=m, max_size=m))
            A = np.zeros((m, 3))
            for k, ax in enumerate(axes):
                A[k, ax] = draw(st.sampled_from([-1.0, 1.0, 2.5]))
            b = np.array(draw(st.lists(st.sampled_from([0.0, 0.5, -1.0, 3.0]), min_size=m,
                                       max_size=m)))
        if not (np.isfinite(A).all() and np.isfinite(b).all()) or \
                (np.abs(A).max(axis=1) < 1e-12).any():
            invalid = True
        good = st.sampled_from([0.0, 0.5, 0.25, 1.0])
        mu = draw(st.lists(st.one_of(good, FLOATS) if dirty else good, min_size=m, max_size=m))
        if any(not np.isfinite(x) or x < 0 for x in mu):
            invalid = True
        labels = [draw(st.one_of(st.none(), st.just(f"F{next(used)}"),
                                 st.sampled_from(["G1", "r1", "f2", "F0", "", "F1"])))
                  if dirty else draw(st.one_of(st.none(), st.just(f"F{next(used)}")))
                  for _ in range(m)]
        if dirty and draw(st.integers(0, 4)) == 0:
            labels = labels[:-1]  # one label short
            invalid = True
        solids.append((f"s{i}", A, b, mu, labels))
    edges = draw(st.dictionaries(st.sampled_from(["E1", "E2", "X3"]),
                                 st.lists(st.sampled_from(["F1", "F2", "F3", "F99"]), min_size=2,
                                          max_size=2), max_size=2))
    verts = draw(st.dictionaries(st.sampled_from(["V1", "V2"]),
                                 st.lists(st.sampled_from(["F1", "F2", "F3"]), min_size=3,
                                          max_size=3), max_size=1))
    ef = draw(st.sampled_from(["min", "max", "min", "avg"]))
    invalid |= ef == "avg"
    return solids, edges, verts, ef, invalid


ENV_LABEL = re.compile(r"[FEV][1-9]\d*")


def _api_env_body(spec, test: str) -> None:
    solids, edges, verts, ef, invalid = spec
    t0 = time.perf_counter()
    try:
        with time_limit(30, "Environment"), warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                env = Environment([Solid(n, A, b, list(mu), list(lab)) for n, A, b, mu, lab
                                   in solids], edges, verts, edge_friction=ef)
            except GClosureError as exc:
                assert "\n" not in str(exc)
                tally(test, f"error {type(exc).__name__}: {re.sub(r'[0-9]+', 'N', str(exc))[:45]}")
                return
        assert not invalid, "malformed solids accepted"
        labels = env.labels()
        assert len(labels) == len(set(labels)) == len(env.features)
        for lab, f in env.features.items():
            assert ENV_LABEL.fullmatch(lab), f"environment label {lab!r}"
            assert np.isfinite(f.mu) and f.mu >= 0
            assert np.isfinite(f.point).all()
        for s in env.solids:
            assert np.allclose(np.linalg.norm(s.A, axis=1), 1.0)
        tally(test, "ok")
    finally:
        TIMES[test] += time.perf_counter() - t0


@settings(DEFAULT, max_examples=150)
@given(spec=solids_spec())
def test_api_environment(spec):
    _api_env_body(spec, "API Solid + Environment")


@pytest.mark.slow
@settings(SLOW, max_examples=3000)
@given(spec=solids_spec())
def test_api_environment_slow(spec):
    _api_env_body(spec, "slow: API Solid + Environment")


ROBOT_FIELDS = st.fixed_dictionaries({
    "role": st.sampled_from(["active", "passive", "switchable", "switchable"] * 3 + ["lazy"]),
    "model": st.sampled_from(["actuator-line", "universal-joint", "six-axis"] * 3 + ["jetpack"]),
    "count": st.one_of(st.integers(1, 3), st.integers(1, 3), st.integers(1, 3), st.integers(1, 3),
                       st.integers(1, 3), st.sampled_from([0, -1, 10**4, True, 2.0, 400])),
    "max_per_primitive": st.one_of(st.integers(1, 3), st.integers(1, 3), st.integers(1, 3),
                                   st.sampled_from([0, 10**9])),
    "mu": st.one_of(*[st.sampled_from([0.0, 0.5])] * 4, FLOATS),
    "prims": st.lists(st.sampled_from(["f1", "f2", "f3", "e1", "e5", "v2"]), min_size=1,
                      max_size=3, unique=True),
})


def _api_robots_body(fields, test: str) -> None:
    from gclosure.robots import RobotClasses
    from gclosure.scenario import RobotType, Scenario

    t0 = time.perf_counter()
    try:
        obj = ConvexObject.box([1, 2, 3])
        env = Environment([Solid("floor", np.array([[0, 0, 1.0]]), np.array([0.0]), [0.5],
                                 ["F1"])])
        types = []
        n = 0
        with time_limit(30, "RobotClasses"), warnings.catch_warnings():
            warnings.simplefilter("error")
            try:
                for i, f in enumerate(fields):
                    cnt = f["count"]
                    labels = tuple(f"r{n + j + 1}" for j in range(cnt)) \
                        if isinstance(cnt, int) and 0 < cnt <= 2000 else ()
                    n += len(labels)
                    types.append(RobotType(f"t{i}", f["role"], f["model"], cnt, tuple(f["prims"]),
                                           f["max_per_primitive"], f["mu"], labels=labels))
                sc = Scenario("api", "api", "", obj, env, types)
                rc = RobotClasses(sc)
            except GClosureError as exc:
                assert "\n" not in str(exc)
                tally(test, f"error {type(exc).__name__}: {re.sub(r'[0-9.e+]+', 'N', str(exc))[:50]}")
                return
        for f in fields:
            c = f["count"]
            assert f["role"] in ("active", "passive", "switchable")
            assert f["model"] in ("actuator-line", "universal-joint", "six-axis")
            assert type(c) is int and 1 <= c <= 1000 and f["max_per_primitive"] >= 1
            assert np.isfinite(f["mu"]) and f["mu"] >= 0
        want = expected_rcfs([(f["count"], len(f["prims"]), 2 if f["role"] == "switchable" else 1,
                               f["max_per_primitive"]) for f in fields])
        assert rc.total_rcfs() == want
        tally(test, "ok")
    finally:
        TIMES[test] += time.perf_counter() - t0


@settings(DEFAULT, max_examples=80)
@given(fields=st.lists(ROBOT_FIELDS, min_size=0, max_size=2))
def test_api_robot_types(fields):
    _api_robots_body(fields, "API RobotType + RobotClasses")


@pytest.mark.slow
@settings(SLOW, max_examples=1500)
@given(fields=st.lists(ROBOT_FIELDS, min_size=0, max_size=3))
def test_api_robot_types_slow(fields):
    _api_robots_body(fields, "slow: API RobotType + RobotClasses")


LABEL = st.builds(lambda h, k: f"{h}{k}", st.sampled_from(["f", "e", "v", "F", "E", "V", "r"]),
                  st.integers(1, 30))
PC_TEXT = st.builds(lambda a, b, s: f"({a},{b}){s}", LABEL, LABEL,
                    st.sampled_from(["st", "dn", "ac", "ps", ""]))


def _api_cf_body(text, pcs, test: str) -> None:
    t0 = time.perf_counter()
    try:
        with time_limit(10, "parse_cf"):
            try:
                cf = parse_cf(text, "--ecf")
                tally(test, "ok text")
                assert isinstance(cf, CF)
                assert parse_cf(str(cf)) == cf and parse_cf(cf.strings()) == cf
            except GClosureError as exc:
                assert "\n" not in str(exc) or "\n" in text
                assert str(exc).startswith("--ecf")
                tally(test, f"error {type(exc).__name__}")
            try:
                cf = parse_cf(", ".join(pcs))
            except GClosureError:  # a PC listed twice
                assert len(set(pcs)) < len(pcs)
                tally(test, "error duplicate PC")
                return
            assert parse_cf(str(cf)) == cf and parse_cf(cf.strings()) == cf
            assert cf.strings() == sorted(cf.strings(), key=lambda x: parse_cf(x).sorted()[0].sort_key())
            tally(test, "ok round trip")
    finally:
        TIMES[test] += time.perf_counter() - t0


CF_ARGS = (st.one_of(st.text(max_size=40), st.lists(PC_TEXT, max_size=4).map(", ".join),
                     st.lists(PC_TEXT, max_size=3).map(lambda x: "{" + ",".join(x) + "}")),
           st.lists(PC_TEXT, max_size=5))


@settings(DEFAULT, max_examples=200)
@given(text=CF_ARGS[0], pcs=CF_ARGS[1])
def test_api_parse_cf(text, pcs):
    _api_cf_body(text, pcs, "API parse_cf")


@pytest.mark.slow
@settings(SLOW, max_examples=5000)
@given(text=CF_ARGS[0], pcs=CF_ARGS[1])
def test_api_parse_cf_slow(text, pcs):
    _api_cf_body(text, pcs, "slow: API parse_cf")


# ============================================================================ regressions
# One test per bug the fuzzing found (the input that triggered it, shrunk by hand).

FLOOR_BOX = (Path(__file__).resolve().parents[1] / "src/gclosure/scenarios/floor-box.toml"
             ).read_text(encoding="utf-8")


def _scenario(tmp_path: Path, text: str, files: dict[str, bytes] | None = None) -> Path:
    for name, content in (files or {}).items():
        (tmp_path / name).write_bytes(content)
    p = tmp_path / "s.toml"
    p.write_text(text, encoding="utf-8")
    return p


def _cli(capsys, argv: list[str]) -> tuple[int, str, str]:
    return run_cli(capsys, argv, LIMIT_COUNT)


def test_regression_sliver_facet_of_a_rounded_subdivided_tetrahedron(tmp_path):
    """Rounding pushed an edge midpoint out by ~1e-9; Qhull made a sliver facet through three
    collinear points, the midpoint became a false vertex: 'could not resolve the edge'."""
    tet = np.array([[0, 1, -1], [1, 2, 0], [0, 0, 0], [0, 0, 1]]) / 30.0
    p = tmp_path / "tet.stl"
    p.write_bytes(mesh_bytes(hull_mesh(tet).subdivide(), "stl"))
    o = ConvexObject.from_mesh(p)
    assert (o.n_faces, o.n_edges, o.n_vertices) == (4, 6, 4)


def test_regression_single_precision_faces_far_from_the_origin_merge(tmp_path):
    """Small single-precision triangles of one face, 0.5 from the origin: their offsets
    differed by more than the merge tolerance, the face stayed split."""
    pts = regular_polytope("prism", 5) * 0.1 + [0, 0.5, 0]
    p = tmp_path / "prism.stl"
    p.write_bytes(mesh_bytes(hull_mesh(pts).subdivide(), "stl"))
    o = ConvexObject.from_mesh(p)
    assert (o.n_faces, o.n_edges, o.n_vertices) == regular_counts("prism", 5)


def test_regression_small_rotated_box_far_from_the_origin(tmp_path):
    """A 0.03 x 0.05 x 0.1 box, rotated, 2 from the origin, subdivided, in single precision:
    the rounding (an ulp of 1.25 is 1.2e-7) exceeded the on-plane distance (1e-6 of the
    size), faces stayed split and the mesh was refused ('could not resolve the edge')."""
    m = trimesh.creation.box(extents=[0.03, 0.05, 0.1])
    m.apply_transform(trimesh.transformations.random_rotation_matrix(
        np.random.default_rng(0).random(3)))
    pts = np.asarray(m.vertices) + [-1.25, -1.25, -1.25]
    p = tmp_path / "box.stl"
    p.write_bytes(mesh_bytes(hull_mesh(pts).subdivide(), "stl"))
    o = ConvexObject.from_mesh(p)
    assert (o.n_faces, o.n_edges, o.n_vertices) == (6, 12, 8)


@pytest.mark.parametrize("edit,needle", [
    (("normal = [0, 0, 1]", "normal = [1180591620717411303424, 0, 1]"), None),  # 2**70: loads
    (("mass = 20.0", "mass = " + "9" * 400), "object.mass: must be a finite number"),
    (("normal = [0, 0, 1]", "normal = [0, 0, " + "9" * 400 + "]"),
     "environment.solid[1].faces[1].normal"),
])
def test_regression_huge_toml_integers(tmp_path, capsys, edit, needle):
    """TOML integers are unbounded: np.isfinite(2**70) raised TypeError (exit 1)."""
    p = _scenario(tmp_path, FLOOR_BOX.replace(*edit))
    rc, out, err = _cli(capsys, ["describe", str(p)])
    if needle is None:
        assert rc == 0, err
    else:
        assert rc == 2
        assert_one_located_line(err, "s.toml", needle)


def test_regression_huge_normal_is_normalised(tmp_path, capsys):
    """The norm of [1e308, 1e308, 0] overflowed: a QhullError and a RuntimeWarning (exit 1)."""
    p = _scenario(tmp_path, FLOOR_BOX.replace("normal = [0, 0, 1]", "normal = [0, 1e308, 1e308]"))
    rc, out, err = _cli(capsys, ["describe", str(p)])
    assert rc == 0 and err == "", err
    assert "normal (+0, +0.7071, +0.7071)" in out


@pytest.mark.parametrize("box,needle", [("[1e300, 1e300, 1e300]", "too large"),
                                        ("[1e-200, 1e-200, 1e-200]", "too small"),
                                        ("[1, 500000, 0.5]", "too thin")])
def test_regression_extreme_boxes(tmp_path, capsys, box, needle):
    """box = 1e300: OverflowError in scale**3; 1 x 5e5 x 0.5: thinner than the merge
    tolerance, IndexError (both exit 1)."""
    p = _scenario(tmp_path, FLOOR_BOX.replace("[0.6, 0.4, 0.8]", box))
    rc, out, err = _cli(capsys, ["describe", str(p)])
    assert rc == 2
    assert_one_located_line(err, "s.toml", needle)


def test_regression_path_too_long(tmp_path, capsys):
    """Path.is_file() raised OSError(ENAMETOOLONG) for a mesh name and a scenario name."""
    p = _scenario(tmp_path, FLOOR_BOX.replace("box = [0.6, 0.4, 0.8]", f'mesh = "{"x" * 300}.stl"'))
    rc, out, err = _cli(capsys, ["describe", str(p)])
    assert rc == 2
    assert_one_located_line(err, "s.toml", "object.mesh")
    rc, out, err = _cli(capsys, ["describe", "y" * 300])
    assert rc == 2 and err.count("\n") == 1 and "internal error" not in err


def test_regression_flat_mesh_one_line(tmp_path):
    """trimesh's RuntimeWarning on a zero-volume mesh was printed before the error line."""
    p = tmp_path / "flat.obj"
    p.write_bytes(BAD_MESHES["flat"]())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(GClosureError, match="zero volume"):
            ConvexObject.from_mesh(p)


def test_regression_tiny_mesh_is_not_zero_volume(tmp_path):
    """The volume test of meshes was absolute below 1 m: a 0.1 mm cube was 'zero volume'."""
    p = tmp_path / "tiny.obj"
    p.write_bytes(mesh_bytes(trimesh.creation.box(extents=[1e-4] * 3), "obj-exact"))
    assert ConvexObject.from_mesh(p).n_faces == 6


@pytest.mark.parametrize("count,needle", [(10**9, "robots[1].count"), (2**70, "robots[1].count"),
                                          (101, "robots[1].count")])
def test_regression_huge_robot_count(tmp_path, capsys, count, needle):
    """count = 10**9 hung while loading (a tuple of 10**9 labels); 10**5 overflowed int64 in
    tier 1 (exit 1)."""
    p = _scenario(tmp_path, FLOOR_BOX.replace("count = 2", f"count = {count}"))
    rc, out, err = _cli(capsys, ["describe", str(p)])
    assert rc == 2
    assert_one_located_line(err, "s.toml", needle)


def test_regression_many_robots_counted_exactly(tmp_path, capsys):
    """100 pushers on one face of floor-box: n!/(n-K)! with perm, exact labelled counts; on
    all six faces the labelled RCFs exceed 2^53 and count stops with a located error."""
    text = FLOOR_BOX.replace("count = 2", "count = 100").split("[task]")[0]
    p = _scenario(tmp_path, text.replace('primitives = "faces"', 'primitives = ["f1", "f3"]'))
    js = tmp_path / "r.json"
    rc, out, err = _cli(capsys, ["count", str(p), "--json", str(js), "--samples", "1"])
    assert rc == 0, err
    assert json.loads(js.read_text())["counts"]["rcfs"] == expected_rcfs([(100, 2, 1, 1)]) == 10101
    p = _scenario(tmp_path, text.replace("max_per_primitive = 1", "max_per_primitive = 3"))
    rc, out, err = _cli(capsys, ["count", str(p), "--json", str(js), "--samples", "1"])
    assert rc == 2
    assert_one_located_line(err, "s.toml", "labelled RCFs")


def test_regression_huge_max_per_primitive(tmp_path, capsys):
    """max_per_primitive = 10**9 looped over 10**9 numbers of robots per primitive (a hang);
    more than `count` robots cannot share a primitive, so it means max_per_primitive = count."""
    reports = []
    for mpp in (2, 10**9):
        p = _scenario(tmp_path, FLOOR_BOX.replace("max_per_primitive = 1",
                                                  f"max_per_primitive = {mpp}"))
        js = tmp_path / "r.json"
        rc, out, err = _cli(capsys, ["count", str(p), "--json", str(js), "--samples", "1"])
        assert rc == 0, err
        reports.append(json.loads(js.read_text())["counts"])
    assert reports[0] == reports[1]


def test_regression_huge_cost(tmp_path, capsys):
    """settings.costs."1a" = 10**22 overflowed int64 in the search (exit 1)."""
    p = _scenario(tmp_path, FLOOR_BOX + '\n[settings.costs]\n"1a" = 10000000000000000000000\n')
    rc, out, err = _cli(capsys, ["count", str(p), "--samples", "1"])
    assert rc == 2
    assert_one_located_line(err, "s.toml", "settings.costs.1a: must be <= 1000000")


def test_regression_top_level_keys_are_named_plainly(tmp_path, capsys):
    """'s.toml: .description: must be a string' (a leading dot on top-level keys)."""
    p = _scenario(tmp_path, "description = 5\n" + FLOOR_BOX.split("\n", 1)[0] + "\n" +
                  FLOOR_BOX.split('"""', 2)[2])
    rc, out, err = _cli(capsys, ["describe", str(p)])
    assert rc == 2
    assert_one_located_line(err, "s.toml", "s.toml: description: must be a string")


def test_regression_api_values_are_checked():
    """The API accepted what the loader refuses: negative or NaN friction, bad masses and
    centres of mass, duplicate or misnamed labels (a face 'r1' read as a robot), bad robot
    types; each is now a GClosureError."""
    up = np.array([[0, 0, 1.0]])
    bad = [
        lambda: Solid("s", up, np.array([0.0]), [-0.2], [None]),
        lambda: Solid("s", up, np.array([np.nan]), [0.5], [None]),
        lambda: Solid("s", up, np.array([0.0]), [0.5, 0.5], [None]),
        lambda: Environment([Solid("s", up, np.array([0.0]), [0.5], ["r1"])]),
        lambda: Environment([Solid("s", up, np.array([0.0]), [0.5], ["F1"]),
                             Solid("t", np.array([[1.0, 0, 0]]), np.array([-3.0]), [0.5], ["F1"])]),
        lambda: Environment([Solid("s", up, np.array([0.0]), [0.5], [None])], edge_friction="avg"),
        lambda: ConvexObject.box([1, 1, 1], mass=-1),
        lambda: ConvexObject.box([1, 1, 1], mass=float("nan")),
        lambda: ConvexObject.box([1, float("nan"), 1]),
        lambda: ConvexObject.box([1, 1, 1], center_of_mass=[2.0, 0, 0]),
        lambda: ConvexObject.from_points(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, np.nan]])),
    ]
    from gclosure.scenario import RobotType

    bad += [lambda: RobotType("p", "active", "actuator-line", 0, ("f1",), 1, 0.5),
            lambda: RobotType("p", "lazy", "actuator-line", 1, ("f1",), 1, 0.5),
            lambda: RobotType("p", "active", "actuator-line", 1, ("f1",), 1, -0.5)]
    for make in bad:
        with pytest.raises(GClosureError):
            make()
    s = Solid("s", np.array([[0, 0, 2.0]]), np.array([1.0]), [0.5], [None])
    assert np.allclose(s.A, [[0, 0, 1]]) and np.allclose(s.b, [0.5])  # same half-space, unit row
    assert RobotType("p", "active", "actuator-line", 2, ("f1",), 10**9, 0.5).max_per_primitive == 2


@pytest.mark.parametrize("z", [2e4, -2e4, 1e6])
def test_regression_far_planes(tmp_path, capsys, z):
    """Solids were clipped by a fixed box of +-1e4: a floor at z = 2e4 (a scene in millimetres)
    was 'redundant (it does not bound the solid)', one at -2e4 'had no interior'."""
    p = _scenario(tmp_path, FLOOR_BOX.replace("point = [0, 0, 0]", f"point = [0, 0, {z}]"))
    rc, out, err = _cli(capsys, ["describe", str(p)])
    assert rc == 0, err
    assert f"F1   face   of floor      at (+0, +0, {z:+.4g})" in out


def test_single_precision_mesh_loses_no_contacts(tmp_path):
    from gclosure.ecf import enumerate_ecfs

    pts = regular_polytope("prism", 6) * 0.1 + [0, 0.5, 0]
    p = tmp_path / "hex.stl"
    p.write_bytes(mesh_bytes(hull_mesh(pts), "stl"))
    o = ConvexObject.from_mesh(p)
    floor = Environment([Solid("floor", np.array([[0, 0, 1.0]]), np.array([0.0]), [0.0], ["F1"])])
    assert len(enumerate_ecfs(o, floor).witnesses) == sum(regular_counts("prism", 6)) == 38
