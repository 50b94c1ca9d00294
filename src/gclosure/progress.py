"""Progress of long stages, without the core knowing how it is shown.

Core code marks its stages: ``with stage("GCR graph", total=n, unit="CF") as tick: ... tick(1)``.
Nothing is shown unless the edge (the command line) installs a reporter with :func:`reporting`;
the one it installs draws tqdm bars on standard error that appear only for stages that last more
than a second.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from typing import Any

__all__ = ["reporting", "stage"]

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
def reporting(on: bool) -> Iterator[None]:
    """Show tqdm bars for the stages run inside (when ``on``)."""
    global _REPORTER
    old = _REPORTER
    _REPORTER = _tqdm if on else None
    try:
        yield
    finally:
        _REPORTER = old
