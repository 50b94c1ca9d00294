"""The contact kernel: which feature of an environment solid a direction exposes.

One algorithm, scalar (:func:`exposed`) and vectorised (:func:`exposed_many`), used by the
environment model (:meth:`gclosure.geometry.Solid.exposed`), the enumerator's pose check and its
contact planes, and the GCR witness search.  Before, three copies disagreed: two fast paths
stopped at the first edge perpendicular to the direction, so of a crate's four parallel edges
only one could ever be recognised.

A unit direction u exposes the feature of S whose normal cone holds u in its relative interior:

* a facet, when u is (within ``tol``) the facet's unit normal;
* an edge (planes a, b), when u ⟂ the edge and u = α a + β b with α, β > ``tol`` — every edge is
  tried;
* a vertex, when u is a non-negative combination of its planes' normals and none of the above
  (the boundary of a vertex's cone is made of its edges' and facets' cones, tested first; the
  combination need not be unique: four planes meet at a pyramid's apex).

``None`` when the support of S in u is unbounded, or u lies on a cone boundary.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import nnls

from .tolerances import TOL

if TYPE_CHECKING:
    from .geometry import EnvFeature, Solid

__all__ = ["exposed", "exposed_index", "exposed_many", "in_edge_cone"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class _Cones:
    """A solid's normal cones, prepared once (kept on the solid, :attr:`Solid.cones`)."""

    facet: NDArray[np.int64]   # (m,) index into S.features of each plane's facet, -1 if none
    keys: list[frozenset[int]]  # the edges' plane pairs
    edge: NDArray[np.int64]    # (ne,) index into S.features of each edge
    vertex: NDArray[np.int64]  # (nv,) index into S.features of each vertex


def _cones(S: Solid) -> _Cones:
    if S.cones is None:
        at = {id(f): i for i, f in enumerate(S.features)}
        keys = sorted(S.edge_of_planes, key=sorted)
        S.cones = _Cones(
            np.array([at[id(S.facet_of_plane[k])] if k in S.facet_of_plane else -1
                      for k in range(len(S.b))], dtype=np.int64),
            keys,
            np.array([at[id(S.edge_of_planes[k])] for k in keys], dtype=np.int64),
            np.array([at[id(v)] for v in S.vertices], dtype=np.int64))
    return S.cones


def in_edge_cone(S: Solid, key: frozenset[int], U: FloatArray,
                 tol: float = TOL.cone) -> NDArray[np.bool_]:
    """Rows of ``U`` (unit directions) in the relative interior of the normal cone of the edge
    of ``S`` where the planes ``key`` meet: perpendicular to the edge, and α a + β b with α,
    β > ``tol``."""
    e = S.edge_of_planes[key]
    k, l = sorted(key)
    a, b = S.A[k], S.A[l]
    G = np.array([[a @ a, a @ b], [a @ b, b @ b]])
    coef = np.stack([U @ a, U @ b], axis=-1) @ np.linalg.inv(G).T
    perp = np.abs(U @ np.asarray(e.direction)) <= tol
    resid = np.linalg.norm(coef[:, :1] * a + coef[:, 1:] * b - U, axis=-1)
    return perp & (coef.min(axis=-1) > tol) & (resid < TOL.cone_residual)


def exposed_index(S: Solid, U: FloatArray, tol: float = TOL.cone) -> NDArray[np.int64]:
    """For each row of ``U`` (unit directions), the index into ``S.features`` of the feature
    it exposes, or -1 (see the module docstring)."""
    U = np.asarray(U, dtype=float).reshape(-1, 3)
    c = _cones(S)
    out = np.full(len(U), -1, dtype=np.int64)
    if len(U) == 0:
        return out
    k = np.argmax(U @ S.A.T, axis=1)
    facet = np.linalg.norm(S.A[k] - U, axis=1) < tol
    out[facet] = c.facet[k[facet]]
    open_ = ~facet
    for key, idx in zip(c.keys, c.edge):  # every edge: cones of two edges meet only at a ray
        if not open_.any():
            break
        hit = open_.copy()
        hit[open_] = in_edge_cone(S, key, U[open_], tol)
        out[hit] = idx
        open_ &= ~hit
    for v, idx in zip(S.vertices, c.vertex):
        rows = np.flatnonzero(open_)
        if len(rows) == 0:
            break
        M = S.A[sorted(v.planes)]
        if len(M) == 3:
            coef = np.linalg.solve(M.T, U[rows].T).T
            inside = coef.min(axis=1) > tol  # strictly inside: the boundary is edges
        else:  # four or more planes: the combination is not unique
            inside = np.array([nnls(M.T, U[r])[1] < tol for r in rows], dtype=bool)
        out[rows[inside]] = idx
        open_[rows[inside]] = False
    return out


def exposed_many(S: Solid, U: FloatArray, tol: float = TOL.cone) -> list[EnvFeature | None]:
    """The feature of ``S`` exposed by each row of ``U`` (unit directions), or None."""
    return [S.features[i] if i >= 0 else None for i in exposed_index(S, U, tol)]


def exposed(S: Solid, u: FloatArray, tol: float = TOL.cone) -> EnvFeature | None:
    """The feature of ``S`` exposed by the unit direction ``u`` (see the module docstring)."""
    return exposed_many(S, np.asarray(u, dtype=float)[None], tol)[0]
