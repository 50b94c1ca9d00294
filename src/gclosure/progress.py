"""Progress of long stages, without the core knowing how it is shown.

Core code marks its stages: ``with stage("GCR graph", total=n, unit="CF") as tick: ... tick(1)``.
Nothing is shown unless the edge (the command line) installs a reporter with :func:`reporting`:
on a terminal, tqdm bars on standard error that appear only for stages that last more than a
second; otherwise (a log file, CI) plain lines — one when a stage that took at least
``LINE_AFTER`` seconds ends, and one every ``LINE_EVERY`` seconds while a stage runs.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from typing import Any

__all__ = ["LINE_AFTER", "LINE_EVERY", "note", "reporting", "stage"]

#: plain-line progress: a line when a stage that took at least this many seconds ends
LINE_AFTER = 30.0
#: plain-line progress: a line this often (seconds) while a stage runs
LINE_EVERY = 60.0

Tick = Callable[[int], None]
_REPORTER: Callable[[str, int | None, str], AbstractContextManager[Tick]] | None = None


def _noop(n: int = 1) -> None:
    return None


@contextmanager
def stage(desc: str, total: int | None = None, unit: str = "it") -> Iterator[Tick]:
    """A stage of work; the yielded function advances it by ``n`` units."""
    if _REPORTER is None:
        yield _noop
        return
    with _REPORTER(desc, total, unit) as tick:
        yield tick


def note(msg: str) -> None:
    """A line of information on standard error, shown only while progress is (as bars or
    lines): e.g. what a run read back from a checkpoint."""
    if _REPORTER is not None:
        sys.stderr.write(f"gclosure: {msg}\n")


@contextmanager
def _tqdm(desc: str, total: int | None, unit: str) -> Iterator[Tick]:
    from tqdm import tqdm

    bar: Any = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=False, delay=1.0,
                    mininterval=0.5, dynamic_ncols=True)
    try:
        yield bar.update
    finally:
        bar.close()


@contextmanager
def _lines(desc: str, total: int | None, unit: str) -> Iterator[Tick]:
    t0 = time.monotonic()
    state = {"done": 0, "last": t0}

    def tick(n: int = 1) -> None:
        state["done"] += n
        now = time.monotonic()
        if now - state["last"] >= LINE_EVERY:
            state["last"] = now
            of = f" of {total:,}" if total else ""
            sys.stderr.write(f"gclosure: {desc}: {state['done']:,}{of} {unit}, "
                             f"{now - t0:.0f} s\n")

    yield tick
    dt = time.monotonic() - t0
    if dt >= LINE_AFTER:
        n = f"{state['done']:,} {unit} " if state["done"] else ""
        sys.stderr.write(f"gclosure: {desc}: done, {n}in {dt:.1f} s\n")


@contextmanager
def reporting(on: bool | str) -> Iterator[None]:
    """Show the progress of the stages run inside: tqdm bars (``on`` true or ``"bars"``),
    plain lines (``"lines"``), or nothing (false)."""
    global _REPORTER
    old = _REPORTER
    _REPORTER = (_lines if on == "lines" else _tqdm) if on else None
    try:
        yield
    finally:
        _REPORTER = old
