"""Tier-2 checkpoints: resumable runs (docs/scale-out.md).

Tier 2 evaluates the mode classes ECF by ECF, and each ECF's verdicts depend on nothing but the
scenario, the settings and the code.  So a run appends one JSON line per finished ECF to a
checkpoint file, and a later run with the same key reads them back instead of solving again.

The key is a SHA-256 over everything the verdicts depend on: the code of this package (every
``.py`` file of it), the tier-2 settings, the object, environment and robot types as loaded, the
tier-1 mode-class mask and the sampled object poses.  A changed scenario, setting or code gives
another key, hence another file: stale results are never read.  The file is data — JSON lines,
parsed and validated, never evaluated or unpickled.

A run killed mid-write leaves at most a torn last line; it is dropped on reading (and cut off
before appending), so the ECFs it had finished are kept and the one it was writing is redone.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import re
from collections.abc import Iterable
from pathlib import Path
from typing import IO, Any, TypeGuard

import numpy as np

from .errors import CheckpointError

__all__ = ["Checkpoint", "Record", "code_fingerprint", "default_dir", "tier2_key"]

FORMAT = "gclosure-tier2-checkpoint"
VERSION = 3

# (ECF index, closed class indices, undetermined class indices, solves, implied,
#  [cells, reused certificates, unresolved share summed over classes][, certificate entries])
Record = tuple  # of the six fields above, and a seventh (a list) when certificates are kept


def default_dir() -> Path:
    """``$GCLOSURE_CACHE``, else ``$XDG_CACHE_HOME/gclosure``, else ``~/.cache/gclosure``."""
    env = os.environ.get("GCLOSURE_CACHE")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME")
    return (Path(base) if base else Path.home() / ".cache") / "gclosure"


_CODE: str | None = None


def code_fingerprint() -> str:
    """SHA-256 of this package's version and the text of its modules."""
    global _CODE
    if _CODE is None:
        from . import __version__

        h = hashlib.sha256(__version__.encode())
        root = Path(__file__).resolve().parent
        for p in sorted(root.rglob("*.py")):
            h.update(p.relative_to(root).as_posix().encode())
            h.update(p.read_bytes())
        _CODE = h.hexdigest()
    return _CODE


def tier2_key(t2: Any) -> str:
    """The checkpoint key of a :class:`~gclosure.tier2.Tier2` evaluation."""
    ms = t2.ms
    sc = ms.sc
    h = hashlib.sha256()

    def put(tag: str, v: Any) -> None:
        h.update(tag.encode())
        if isinstance(v, np.ndarray):
            a = np.ascontiguousarray(v)
            h.update(str((a.dtype.str, a.shape)).encode())
            h.update(a.tobytes())
        else:
            h.update(repr(v).encode())

    put("code", code_fingerprint())
    st = t2.st
    put("settings", (st.samples, st.seed, st.method, st.pyramid, st.filter, st.budget, st.pool,
                     st.inner, st.strong, st.certificates))
    o = sc.obj
    put("vertices", np.asarray(o.vertices, float))
    put("mass", (float(o.mass), tuple(np.asarray(o.center_of_mass, float).tolist())))
    for s in sc.env.solids:
        put("solid", s.name)
        put("A", np.asarray(s.A, float))
        put("b", np.asarray(s.b, float))
    put("mu", [(lab, float(sc.env.features[lab].mu)) for lab in sc.env.labels()])
    put("robots", sc.robot_types)
    put("mask", np.asarray(t2.mg.M, bool))
    for seq in t2.poses:
        put("poses", len(seq))
        for p in seq:
            put("R", np.asarray(p.rotation, float))
            put("t", np.asarray(p.translation, float))
    return h.hexdigest()


class Checkpoint:
    """One checkpoint file, locked for the lifetime of the object (``with`` closes it)."""

    def __init__(self, directory: str | Path, name: str, key: str, shape: tuple[int, int]) -> None:
        self.key = key
        self.shape = (int(shape[0]), int(shape[1]))
        safe = re.sub(r"[^A-Za-z0-9_.-]+", "_", name)[:60] or "scenario"
        self.path = Path(directory) / f"{safe}-{key[:24]}.tier2.jsonl"
        self._fh: IO[str] | None = None

    # ------------------------------------------------------------------ file handling
    def open(self) -> dict[int, Record]:
        """Lock the file (creating it) and return the records it holds."""
        d = self.path.parent
        blocker = next((q for q in (d, *d.parents) if q.exists() and not q.is_dir()), None)
        if blocker is not None:
            raise CheckpointError(f"checkpoint directory {d}: {blocker} is a file, not a "
                                  "directory; choose another --checkpoint DIR or use "
                                  "--no-checkpoint")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fh = open(self.path, "a+", encoding="utf-8")
        except OSError as exc:
            raise CheckpointError(f"checkpoint {self.path}: cannot open ({exc.strerror}); "
                                  "choose another --checkpoint DIR or use --no-checkpoint") from None
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            fh.close()
            raise CheckpointError(f"checkpoint {self.path}: in use by another gclosure run "
                                  "(wait for it, or use --no-checkpoint)") from None
        self._fh = fh
        fh.seek(0)
        text = fh.read()
        records, good = self._parse(text)
        if good < len(text.encode("utf-8")) or not text:
            # cut a torn or invalid tail (or start a new file) and write the header
            fh.seek(0)
            fh.truncate(good)
            if good == 0:
                fh.write(json.dumps({"format": FORMAT, "version": VERSION, "key": self.key,
                                     "shape": list(self.shape)}) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        fh.seek(0, os.SEEK_END)
        return records

    def _parse(self, text: str) -> tuple[dict[int, Record], int]:
        """The valid records and the byte length of the valid prefix."""
        records: dict[int, Record] = {}
        pos = 0
        nE, nC = self.shape
        for i, line in enumerate(text.splitlines(keepends=True)):
            if not line.endswith("\n"):
                break
            try:
                d = json.loads(line)
            except ValueError:
                break
            if i == 0:
                if not (isinstance(d, dict) and d.get("format") == FORMAT
                        and d.get("version") == VERSION and d.get("key") == self.key
                        and d.get("shape") == list(self.shape)):
                    return {}, 0
            else:
                rec = _record(d, nE, nC)
                if rec is None:
                    break
                records[rec[0]] = rec
            pos += len(line.encode("utf-8"))
        return records, pos

    def append(self, records: Iterable[Record], sync: bool = True) -> None:
        """Write finished ECFs.  Each write is flushed to the operating system at once (a killed
        process loses nothing written); ``sync`` also forces it to the disk."""
        assert self._fh is not None
        lines = []
        for rec in records:
            e, cl, un, ns, ni, st = rec[:6]
            d = {"e": e, "closed": cl, "undetermined": un, "solves": ns, "implied": ni,
                 "stats": st}
            if len(rec) > 6:
                d["certificates"] = rec[6]
            lines.append(json.dumps(d, separators=(",", ":")) + "\n")
        if lines:
            self._fh.write("".join(lines))
            self._fh.flush()
            if sync:
                os.fsync(self._fh.fileno())

    def close(self) -> None:
        if self._fh is not None:
            try:
                self._fh.flush()
                os.fsync(self._fh.fileno())
                fcntl.flock(self._fh.fileno(), fcntl.LOCK_UN)
            finally:
                self._fh.close()
                self._fh = None

    def __enter__(self) -> Checkpoint:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _record(d: Any, nE: int, nC: int) -> Record | None:
    """A validated record, or None when the line is not one."""
    if not isinstance(d, dict):
        return None
    e, cl, un, ns, ni, st = (d.get(k) for k in ("e", "closed", "undetermined", "solves", "implied",
                                                 "stats"))

    def idx(v: Any, n: int) -> TypeGuard[int]:
        return type(v) is int and 0 <= v < n

    def ids(v: Any) -> TypeGuard[list[int]]:
        return isinstance(v, list) and all(idx(x, nC) for x in v)

    def count(v: Any) -> TypeGuard[int]:
        return type(v) is int and v >= 0

    def stats(v: Any) -> TypeGuard[list[float]]:
        return (isinstance(v, list) and len(v) == 3
                and all(type(x) in (int, float) and x >= 0 for x in v))

    if not (idx(e, nE) and ids(cl) and ids(un) and count(ns) and count(ni) and stats(st)):
        return None
    rec: Record = (int(e), list(cl), list(un), int(ns), int(ni), [float(x) for x in st])
    if "certificates" in d:
        # their contents are re-checked by gclosure verify, never trusted
        cs = d["certificates"]
        if not (isinstance(cs, list) and all(isinstance(x, dict) for x in cs)):
            return None
        rec = rec + (cs,)
    return rec
