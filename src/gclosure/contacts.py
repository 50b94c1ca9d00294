"""Principal contacts, contact formations and modes as small immutable values (method.md §2).

One canonical string form is used everywhere — report, command line, error messages:
``(f2,F3)st`` for a principal contact, ``{(f1,F2)dn, (f2,F3)st}`` for a contact formation and
``∅`` for the empty one.  :func:`parse_pc` and :func:`parse_cf` read exactly what
:meth:`PC.__str__` and :meth:`CF.__str__` write.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass

from .errors import LabelError

__all__ = ["CF", "EMPTY", "PC", "Mode", "label_key", "parse_cf", "parse_pc"]

#: Contact states: environment static / dynamic, robot active / passive.
STATES = ("st", "dn", "ac", "ps")
_KIND_ORDER = {"f": 0, "e": 1, "v": 2, "F": 3, "E": 4, "V": 5, "r": 6}
# the object side may also be a direction name (f-z, e+x-z), resolved against the object
_PC_RE = re.compile(r"^\(\s*([A-Za-z]+\d+|[fev](?:[+-][xyz]){1,3})\s*,\s*([A-Za-z]+\d+)\s*\)\s*"
                    r"(st|dn|ac|ps)?$")


def label_key(label: str) -> tuple[int, str, int]:
    """Natural order of labels: faces, edges, vertices (object, then environment), robots; by
    number (``f2`` before ``f10``)."""
    head = label.rstrip("0123456789")
    num = label[len(head):]
    return (_KIND_ORDER.get(head, 9), head, int(num) if num else 0)


@dataclass(frozen=True, order=False)
class PC:
    """A principal contact between object primitive ``obj`` and ``other`` (an environment
    primitive ``F…/E…/V…`` or a robot ``r…``), with state ``st``/``dn``/``ac``/``ps`` or ``None``
    for a primitive contact (state forgotten)."""

    obj: str
    other: str
    state: str | None = None

    def __post_init__(self) -> None:
        if self.state is not None and self.state not in STATES:
            raise LabelError(f"contact state '{self.state}' is not one of {', '.join(STATES)}")

    @property
    def is_robot(self) -> bool:
        return self.other.startswith("r")

    def primitive(self) -> PC:
        """The same contact with its state forgotten."""
        return PC(self.obj, self.other, None)

    def with_state(self, state: str | None) -> PC:
        return PC(self.obj, self.other, state)

    def sort_key(self) -> tuple:
        return (label_key(self.obj), label_key(self.other), self.state or "")

    def __lt__(self, other: PC) -> bool:
        return self.sort_key() < other.sort_key()

    def __str__(self) -> str:
        return f"({self.obj},{self.other}){self.state or ''}"


class CF(frozenset):
    """A contact formation: an immutable set of :class:`PC`.  ``str`` gives the canonical form."""

    def __new__(cls, pcs: Iterable[PC] = ()) -> CF:
        return super().__new__(cls, pcs)

    def sorted(self) -> list[PC]:
        return list(self)

    def primitive(self) -> CF:
        """The primitive CF (states forgotten): Ĉ in the paper."""
        return CF(pc.primitive() for pc in self)

    def isogenous(self, other: CF) -> bool:
        return self.primitive() == other.primitive()

    def strings(self) -> list[str]:
        """Sorted PC strings, as in the JSON report."""
        return [str(pc) for pc in self.sorted()]

    def sort_key(self) -> tuple:
        return (len(self), tuple(pc.sort_key() for pc in self.sorted()))

    def __str__(self) -> str:
        if not self:
            return "∅"
        return "{" + ", ".join(self.strings()) + "}"

    def __repr__(self) -> str:
        return f"CF({self!s})"

    def __iter__(self) -> Iterator[PC]:
        """Always the canonical order (never the hash order, which changes between runs)."""
        order = self.__dict__.get("_order")
        if order is None:
            order = tuple(sorted(super().__iter__(), key=PC.sort_key))
            self.__dict__["_order"] = order
        return iter(order)


EMPTY = CF()


@dataclass(frozen=True)
class Mode:
    """A mode s = {C^E, C^R}: an environment and a robot contact formation."""

    ecf: CF
    rcf: CF

    def __str__(self) -> str:
        return f"<E={self.ecf} R={self.rcf}>"


def parse_pc(text: str, where: str = "",
             resolve: Callable[[str], str] | None = None) -> PC:
    """Read one PC string such as ``(f2,F3)st``.

    ``resolve`` maps the object side to its label (:meth:`ConvexObject.resolve`, which also
    reads direction names such as ``(f-z,F1)st``); without it, a direction name is refused.
    """
    m = _PC_RE.match(text.strip())
    if not m:
        raise LabelError(
            f"{where + ': ' if where else ''}'{text}' is not a principal contact; "
            "expected e.g. (f2,F3)st, (f3,r1)ac"
        )
    obj = m.group(1)
    if resolve is not None:
        try:
            obj = resolve(obj)
        except LabelError as exc:
            raise LabelError(f"{where + ': ' if where else ''}{exc}") from None
    elif not obj[-1].isdigit():
        raise LabelError(f"{where + ': ' if where else ''}'{text}': a direction name such as "
                         f"'{obj}' needs the object to resolve it; give the label (f2, e5, ...)")
    return PC(obj, m.group(2), m.group(3))


_SPLIT_RE = re.compile(r"\([^()]*\)\s*[a-z]*")


def parse_cf(text: str | Iterable[str], where: str = "",
             resolve: Callable[[str], str] | None = None) -> CF:
    """Read a contact formation: a comma-separated string of PCs (``∅``, ``{}`` or empty for
    none), or an iterable of PC strings; ``resolve`` as for :func:`parse_pc`."""
    if not isinstance(text, str):
        return CF(parse_pc(t, where, resolve) for t in text)
    s = text.strip()
    if s.startswith("{") and s.endswith("}"):
        s = s[1:-1].strip()
    if s in ("", "∅", "empty"):
        return EMPTY
    parts = _SPLIT_RE.findall(s)
    rest = _SPLIT_RE.sub("", s).replace(",", "").strip()
    if rest or not parts:
        raise LabelError(
            f"{where + ': ' if where else ''}cannot read '{text}' as a list of principal contacts "
            "(expected e.g. \"(f6,F1)dn, (f2,F3)st\" or ∅)"
        )
    pcs = [parse_pc(p, where, resolve) for p in parts]
    cf = CF(pcs)
    if len(cf) != len(pcs):
        raise LabelError(f"{where + ': ' if where else ''}'{text}' lists a contact twice")
    return cf
