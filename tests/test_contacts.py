import pytest

from gclosure.contacts import CF, EMPTY, PC, parse_cf, parse_pc
from gclosure.errors import LabelError


def test_pc_round_trip():
    for s in ["(f2,F3)st", "(e5,F3)dn", "(f3,r1)ac", "(f2,r7)ps", "(v3,E2)"]:
        assert str(parse_pc(s)) == s


def test_cf_round_trip_and_order():
    cf = parse_cf("(f6,F1)dn, (f2,F3)st,(f1,F2)dn")
    assert cf.strings() == ["(f1,F2)dn", "(f2,F3)st", "(f6,F1)dn"]
    assert parse_cf(str(cf)) == cf
    # natural order: f2 before f10, faces before edges
    assert parse_cf("(f10,F1), (e1,F1), (f2,F1)").strings() == ["(f2,F1)", "(f10,F1)", "(e1,F1)"]


def test_empty_forms():
    for s in ["", "∅", "{}", " ∅ "]:
        assert parse_cf(s) == EMPTY
    assert str(EMPTY) == "∅"


def test_primitive_and_isogenous():
    a = parse_cf("(f1,F2)st, (e5,F3)dn")
    b = parse_cf("(f1,F2)dn, (e5,F3)dn")
    assert a != b and a.isogenous(b)
    assert a.primitive() == CF([PC("f1", "F2"), PC("e5", "F3")])


@pytest.mark.parametrize("bad", ["f2,F3", "(f2 F3)st", "(f2,F3)xx", "(f2,F3)st (e1", "(,F3)"])
def test_malformed(bad):
    with pytest.raises(LabelError):
        parse_cf(bad)


def test_duplicate_rejected():
    with pytest.raises(LabelError):
        parse_cf("(f2,F3)st, (f2,F3)st")
