"""Memory guards: the class count is computed without building the classes, and work that would
not fit is refused up front with a one-line message that says what to change."""

from __future__ import annotations

from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from gclosure.cli import main
from gclosure.guards import available_bytes, rcf_class_count
from gclosure.robots import RobotClasses
from gclosure import RobotType, load_scenario

SHIPPED = Path(__file__).resolve().parents[1] / "src" / "gclosure" / "scenarios"


def test_class_count_of_shipped_scenarios():
    for name in ("floor-box", "corner-small", "corner", "crate", "hex-drum", "step",
                 "step-manipulators"):
        sc = load_scenario(name)
        assert rcf_class_count(sc.robot_types) == len(RobotClasses(sc))


class _Sc:
    source = "generated"
    where = "generated"

    def __init__(self, types):
        self.robot_types = types


PRIMS = ("f1", "f2", "f3", "f4", "e1", "v1")


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(st.lists(st.tuples(st.sampled_from(("active", "passive", "switchable")),
                          st.integers(1, 3), st.integers(1, 3),
                          st.lists(st.sampled_from(PRIMS), min_size=1, max_size=4, unique=True)),
                min_size=0, max_size=3))
def test_class_count_equals_enumeration(spec):
    """An independent brute force: the classes RobotClasses actually builds."""
    types = [RobotType(f"t{i}", role, "actuator-line", count, tuple(prims), mx, 0.5,
                       labels=tuple(f"r{i}_{j}" for j in range(count)))
             for i, (role, count, mx, prims) in enumerate(spec)]
    assert rcf_class_count(types) == len(RobotClasses(_Sc(types)))


def _huge(tmp_path: Path) -> Path:
    src = (SHIPPED / "floor-box.toml").read_text()
    for a, b in (("count = 2", "count = 40"), ('primitives = "faces"', 'primitives = "all"'),
                 ("max_per_primitive = 1", "max_per_primitive = 4"),
                 ('role = "active"', 'role = "switchable"')):
        assert a in src
        src = src.replace(a, b)
    p = tmp_path / "huge.toml"
    p.write_text(src)
    return p


def test_too_many_robot_classes_is_refused_before_work(tmp_path, capsys):
    p = _huge(tmp_path)
    assert main(["count", str(p)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith(f"gclosure: {p}: ") or err.startswith("gclosure: huge.toml: ")
    assert "RCF classes would need about" in err and "robots.max_per_primitive" in err


def test_memory_limit_setting(monkeypatch, capsys):
    monkeypatch.setenv("GCLOSURE_MEMORY_LIMIT", "10K")
    assert available_bytes() == 10 * 1024
    assert main(["count", "floor-box"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "more than the 10 kB available" in err
    monkeypatch.setenv("GCLOSURE_MEMORY_LIMIT", "2G")
    assert main(["count", "floor-box", "--json", "-"]) == 0
    capsys.readouterr()
    monkeypatch.setenv("GCLOSURE_MEMORY_LIMIT", "lots")
    assert main(["count", "floor-box"]) == 2
    assert "GCLOSURE_MEMORY_LIMIT: 'lots' is not a size" in capsys.readouterr().err


@settings(max_examples=60, deadline=None, derandomize=True, database=None)
@given(st.lists(st.tuples(st.sampled_from(("active", "passive", "switchable")),
                          st.integers(1, 4), st.integers(1, 4),
                          st.lists(st.sampled_from(PRIMS), min_size=1, max_size=4, unique=True)),
                min_size=0, max_size=3))
def test_labelled_rcf_count_equals_the_classes_multiplicities(spec):
    """The estimate's labelled RCFs, counted in closed form, against the multiplicities of the
    classes RobotClasses builds (and, for small cases, explicit enumeration of labelled RCFs)."""
    from gclosure.guards import labelled_rcf_count

    n = 0
    types = []
    for i, (role, count, mx, prims) in enumerate(spec):
        types.append(RobotType(f"t{i}", role, "actuator-line", count, tuple(prims), mx, 0.5,
                               labels=tuple(f"r{n + j + 1}" for j in range(count))))
        n += count
    rc = RobotClasses(_Sc(types))
    assert labelled_rcf_count(types) == rc.total_rcfs()
    if rc.total_rcfs() < 3000:
        assert sum(1 for cls in rc.classes for _ in rc.expand(cls)) == rc.total_rcfs()


def test_verbose_prints_the_work_before_tier1(capsys):
    assert main(["count", "floor-box", "--verbose", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith("gclosure: work: 53 ECFs × 22 RCF classes = 1,166 cells (43 labelled "
                          "RCFs, at most 2,279 labelled modes); estimated tier 1 "), err
    assert main(["run", "floor-box", "--verbose", "--quiet", "--no-checkpoint"]) == 0
    assert "tier 2 (certified) " in capsys.readouterr().err


def test_work_beyond_the_time_limit_is_refused_in_one_line(tmp_path, capsys, monkeypatch):
    """A box with 12 pushers that may all share a face: tier 2 over about a million cells.
    Refused before tier 1 when the estimate is beyond the limit, naming what to lower."""
    src = (SHIPPED / "floor-box.toml").read_text()
    src = src.replace("count = 2", "count = 12").replace("max_per_primitive = 1",
                                                         "max_per_primitive = 12")
    p = tmp_path / "crowd.toml"
    p.write_text(src)
    monkeypatch.setenv("GCLOSURE_TIME_LIMIT", "10m")
    import gclosure.pipeline

    def no_tier1(*args, **kwargs):
        raise AssertionError("tier 1 started: the refusal must come before it")

    monkeypatch.setattr(gclosure.pipeline, "ModeSpace", no_tier1)
    assert main(["run", str(p), "--quiet", "--no-checkpoint"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "crowd.toml: 983,892 (ECF, RCF class) cells would take about" in err, err
    assert "beyond the limit of 10 min" in err and "robots.max_per_primitive" in err, err
    assert "--no-tier2" in err and "GCLOSURE_TIME_LIMIT" in err, err
    # a limit that is not a duration is a one-line error too
    monkeypatch.setenv("GCLOSURE_TIME_LIMIT", "nonsense")
    assert main(["count", str(p), "--quiet"]) == 2
    assert "GCLOSURE_TIME_LIMIT: 'nonsense' is not a duration" in capsys.readouterr().err
