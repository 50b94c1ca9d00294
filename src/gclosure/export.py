"""Files for downstream planners: the mode classes (columnar, compressed NPZ) and the explicit
mode graph of a small scenario (GraphML).  See docs/export.md.

The NPZ holds plain numeric and fixed-width string arrays only, so it loads with
``numpy.load(path, allow_pickle=False)`` — no pickles, in either direction.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .errors import GClosureError

__all__ = ["CLASSES_FORMAT", "node_id", "read_classes", "write_classes", "write_graphml"]

CLASSES_FORMAT = "gclosure-mode-classes/1"

#: tier2_status values
NOT_RUN, PRUNED, CLOSED, UNDETERMINED = -1, 0, 1, 2


def _strings(xs: list[str]) -> np.ndarray:
    return np.array(xs, dtype=f"<U{max([1, *map(len, xs)])}")


def write_classes(mg: Any, path: str | Path, verdicts: Any = None, scenario: str = "") -> Path:
    """Write every tier-1 mode class of ``mg`` (a :class:`~gclosure.modegraph.ModeGraph`) as one
    row of a compressed NPZ file: its ECF, its RCF class, the labelled modes it stands for, the
    tier-1 dimensions and, when ``verdicts`` (a :class:`~gclosure.tier2.Tier2Result`) is given,
    the tier-2 status.  Returns the path.

    Examples
    --------
    >>> import numpy as np
    >>> z = np.load("classes.npz", allow_pickle=False)       # doctest: +SKIP
    >>> z["ecf_strings"][z["ecf"]], z["multiplicity"]         # doctest: +SKIP
    """
    ms = mg.ms
    M = mg.M
    e, c = np.nonzero(M)  # row-major: by ECF, then class
    mult = [int(ms.mult[i]) for i in range(len(ms.mult))]
    cols: dict[str, np.ndarray] = {
        "format": np.array(CLASSES_FORMAT),
        "scenario": np.array(scenario),
        "ecf": e.astype(np.int32),
        "rcf_class": c.astype(np.int32),
        "dim_ps": ms.dps[e, ms.cls_psig[c]].astype(np.int8),
        "dim_ac": ms.dac[ms.ecf_pcf[e], ms.cls_asig[c]].astype(np.int8),
    }
    if max(mult, default=0) < 2**63:
        cols["multiplicity"] = np.array([mult[i] for i in c], dtype=np.int64)
    else:  # exact integers beyond int64 are written as decimal strings
        cols["multiplicity"] = _strings([str(mult[i]) for i in c])
    status = np.full(len(e), NOT_RUN, dtype=np.int8)
    if verdicts is not None:
        status[:] = PRUNED
        status[verdicts.undetermined[e, c]] = UNDETERMINED
        status[verdicts.closed[e, c]] = CLOSED
    cols["tier2_status"] = status
    # tables: ECFs (canonical strings, primitive CF index), classes as robot counts per slot
    cols["ecf_strings"] = _strings([str(x) for x in ms.ecf_list])
    cols["ecf_primitive"] = np.asarray(ms.ecf_pcf, dtype=np.int32)
    cols["primitive_strings"] = _strings([str(x) for x in ms.pcf_list])
    classes = ms.robots.classes
    slots = sorted({s for cls in classes for s, _ in cls.counts})
    sidx = {s: i for i, s in enumerate(slots)}
    counts = np.zeros((len(classes), len(slots)), dtype=np.int16)
    for i, cls in enumerate(classes):
        for s, k in cls.counts:
            counts[i, sidx[s]] = k
    cols["class_counts"] = counts
    names = [rt.name for rt in ms.sc.robot_types]
    cols["class_strings"] = _strings([cls.describe(names) for cls in classes])
    cols["slot_type"] = _strings([ms.sc.robot_types[s.type].name for s in slots])
    cols["slot_primitive"] = _strings([s.prim for s in slots])
    cols["slot_state"] = _strings([s.state for s in slots])
    path = Path(path)
    try:
        with open(path, "wb") as fh:
            np.savez_compressed(fh, **cols)  # type: ignore[arg-type]
    except OSError as exc:
        raise GClosureError(f"{path}: cannot write ({exc.strerror})") from None
    return path


def read_classes(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a file written by :func:`write_classes` (loaded without pickles)."""
    try:
        with np.load(Path(path), allow_pickle=False) as z:
            out = {k: z[k] for k in z.files}
    except (OSError, ValueError) as exc:
        raise GClosureError(f"{path}: not a readable NPZ file ({exc})") from None
    if "format" not in out or str(out["format"]) != CLASSES_FORMAT:
        raise GClosureError(f"{path}: not a gclosure mode-class file (format "
                            f"{CLASSES_FORMAT!r} expected)")
    return out


def node_id(mode: Any) -> str:
    """The GraphML node id of a mode: ``"{(f2,F1)st} | {(f1,r1)ac}"`` (ECF, then RCF, in their
    canonical strings; ``∅`` for an empty one)."""
    return f"{mode.ecf} | {mode.rcf}"


def write_graphml(mg: Any, path: str | Path, limit: int = 250_000) -> Path:
    """The explicit labelled mode graph (:meth:`ModeGraph.to_networkx`) as GraphML: node ids are
    :func:`node_id` strings, with attributes ``ecf`` and ``rcf``; edges carry ``rule`` and
    ``cost``.  Refused (:class:`~gclosure.errors.ResourceError`) above ``limit`` modes."""
    import networkx as nx

    G = mg.to_networkx(limit=limit)
    H = nx.Graph()
    for m in G.nodes:
        H.add_node(node_id(m), ecf=str(m.ecf), rcf=str(m.rcf))
    for a, b, d in G.edges(data=True):
        H.add_edge(node_id(a), node_id(b), rule=str(d["rule"]), cost=int(d["cost"]))
    path = Path(path)
    try:
        nx.write_graphml(H, path)
    except OSError as exc:
        raise GClosureError(f"{path}: cannot write ({exc.strerror})") from None
    return path
