"""Rotations: Rodrigues' formula and Gauss–Newton projection onto orientation constraints.

An orientation constraint says that a body-fixed direction ``d``, turned by ``R``, is
perpendicular to a world direction ``w``: ``w·(R d) = 0`` (an object edge parallel to an
environment face, an object face parallel to an environment edge).  The enumerator projects
batches of rotations onto sets of such constraints; the GCR witness search and
:func:`gclosure.ecf.settle_pose` project single ones.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .tolerances import TOL

__all__ = ["cross3", "project_rotations", "rotvec_matrix"]

FloatArray = NDArray[np.float64]


def cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """a × b over the last axis, broadcast (numpy.cross without its axis bookkeeping)."""
    a, b = np.broadcast_arrays(a, b)
    out = np.empty(a.shape)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def rotvec_matrix(v: FloatArray) -> FloatArray:
    """Rotation matrices (N,3,3) of rotation vectors (N,3) by Rodrigues' formula (the small-angle
    series below 1e-6 rad)."""
    th = np.linalg.norm(v, axis=1)
    small = th < TOL.small_angle
    ths = np.where(small, 1.0, th)
    a = np.where(small, 1.0 - th ** 2 / 6.0, np.sin(ths) / ths)
    b = np.where(small, 0.5 - th ** 2 / 24.0, (1.0 - np.cos(ths)) / ths ** 2)
    K = np.zeros((len(v), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = v[:, 2], -v[:, 1], v[:, 0]
    return np.eye(3) + a[:, None, None] * K + b[:, None, None] * (K @ K)


def project_rotations(R: FloatArray, W: FloatArray, D: FloatArray, iters: int = 40
             ) -> tuple[FloatArray, FloatArray]:
    """Gauss–Newton projection of rotations ``R`` (N,3,3) onto ``w_i·(R d_i) = 0`` for the
    rows of ``W``, ``D`` (N,k,3).  Returns the rotations and the final max residual (N,)."""
    R = R.copy()
    for _ in range(iters):
        RD = np.einsum("nij,nkj->nki", R, D)
        g = np.einsum("nki,nki->nk", W, RD)
        res = np.abs(g).max(axis=1)
        active = res > TOL.align
        if not active.any():
            break
        RtW = np.einsum("nji,nkj->nki", R, W)
        J = cross3(D, RtW)  # (N,k,3)
        Ja, ga = J[active], g[active]
        step = -np.einsum("nij,nj->ni", np.linalg.pinv(Ja, rcond=TOL.pinv_rcond), ga)
        nrm = np.linalg.norm(step, axis=1, keepdims=True)
        step = np.where(nrm > 0.5, step * 0.5 / np.maximum(nrm, np.finfo(float).tiny), step)
        R[active] = R[active] @ rotvec_matrix(step)
    RD = np.einsum("nij,nkj->nki", R, D)
    g = np.einsum("nki,nki->nk", W, RD)
    return R, np.abs(g).max(axis=1)
