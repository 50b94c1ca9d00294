"""Forces a robot team would apply at one configuration (newtons), not the closure test's
multipliers.

The closure test (:mod:`gclosure.closure`) asks whether *some* strictly interior balance exists
and returns the most interior one, normalised to sum 1.  A team needs one balance in newtons
that a robot can deliver.  At a configuration — its generators, as :func:`gclosure.configuration.
configuration` tags them — :func:`distribute` finds contact forces that

* balance the weight m·g (g = 9.81 m/s², along the world's −z) in force and in torque about the
  centre of mass;
* keep every friction-cone contact force inside a *shrunk* cone, ‖f_t‖ ≤ (1 − δ) μ f_n, the
  friction margin δ being the first of ``MARGINS`` that is feasible (reported); a ray (an
  actuator along its axis, a sliding contact's normal) pushes, λ ≥ 0;
* keep each robot's force within its type's ``max_force`` when the scenario gives one;

and among those, lexicographically: the least largest robot force, then the least total robot
force, then the least sum of squared environment forces (which makes the answer unique).  Three
conic programs (cvxpy with Clarabel), each solved in units of the weight and scaled by m·g.

A robot's force is the sum over its generators (a six-axis pad: its four corners).  An
environment contact's force is the sum over its contact points; it is reported with its normal
and tangential parts along the feature's normal (into the object).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .wrenches import tangents

__all__ = ["G", "MARGINS", "ContactForce", "ForceDistribution", "distribute"]

FloatArray = NDArray[np.float64]

#: standard gravity, m/s²
G = 9.81
#: friction margins tried, in this order (fractions of μ held back from each cone)
MARGINS = (0.2, 0.1, 0.05, 0.02, 0.0)
#: slack (relative, and absolute in units of the weight) when a stage's optimum becomes the
#: next stage's constraint: the later stages may not trade more than this of the earlier ones
_SLACK = (1e-7, 1e-9)


@dataclass(frozen=True)
class ContactForce:
    """The resultant force of one contact (object frame, N): an environment principal contact
    (``source`` its PC string) or a robot (``source`` its label)."""

    kind: str                 # "environment" | "robot"
    source: str
    force: FloatArray         # object frame, N
    normal: FloatArray | None = None   # environment: the feature's normal into the object
    points: int = 1           # contact points (generators) it sums

    @property
    def magnitude(self) -> float:
        return float(np.linalg.norm(self.force))

    @property
    def normal_force(self) -> float | None:
        return None if self.normal is None else float(self.force @ self.normal)

    @property
    def tangential_force(self) -> float | None:
        if self.normal is None:
            return None
        fn = float(self.force @ self.normal)
        return float(np.linalg.norm(self.force - fn * self.normal))


@dataclass(frozen=True)
class ForceDistribution:
    """The answer of :func:`distribute`.  ``status`` is ``balanced`` (forces found),
    ``infeasible`` (no balance within the cones and force limits, even with margin 0: the
    configuration is not closed, or the limits are too low) or ``undetermined`` (solver
    trouble)."""

    status: str
    weight: float                                   # m·g, N
    friction_margin: float | None = None
    #: per generator of the configuration (gravity excluded), in its order: the force, object
    #: frame, N
    generator_forces: list[FloatArray] = field(default_factory=list)
    contacts: list[ContactForce] = field(default_factory=list)
    reason: str = ""

    @property
    def robot_forces(self) -> dict[str, float]:
        return {c.source: c.magnitude for c in self.contacts if c.kind == "robot"}

    @property
    def largest_robot_force(self) -> float:
        return max(self.robot_forces.values(), default=0.0)

    @property
    def total_robot_force(self) -> float:
        return float(sum(self.robot_forces.values()))


def distribute(gens: Sequence[Any], mass: float, limits: Mapping[str, float] | None = None
               ) -> ForceDistribution:
    """Contact forces in newtons at a configuration whose generators are ``gens`` (objects with
    ``kind`` "cone"/"ray", ``point``, ``direction``, ``mu``, ``source`` "env"/"robot"/"gravity",
    ``pc`` and ``robot``, as :class:`gclosure.configuration.Generator`; exactly one gravity ray,
    a unit direction in the object frame); ``limits`` maps robot labels to their largest force
    (N)."""
    import cvxpy as cp

    weight = float(mass) * G
    grav = [g for g in gens if g.source == "gravity"]
    if len(grav) != 1:
        raise ValueError("distribute: the configuration needs exactly one gravity generator")
    gdir = np.asarray(grav[0].direction, float)
    gdir = gdir / np.linalg.norm(gdir)
    act = [g for g in gens if g.source != "gravity"]
    cones = [i for i, g in enumerate(act) if g.kind == "cone"]
    rays = [i for i, g in enumerate(act) if g.kind != "cone"]
    basis: dict[int, FloatArray] = {}
    for i in cones:
        n = np.asarray(act[i].direction, float)
        n = n / np.linalg.norm(n)
        t1, t2 = tangents(n)
        basis[i] = np.stack([n, t1, t2], axis=1)          # force = B @ (f_n, f_t1, f_t2)
    for i in rays:
        u = np.asarray(act[i].direction, float)
        basis[i] = (u / np.linalg.norm(u))[:, None]       # force = u λ
    robots: dict[str, list[int]] = {}
    for i, g in enumerate(act):
        if g.source == "robot":
            robots.setdefault(str(g.robot), []).append(i)

    def solve(margin: float) -> tuple[str, list[FloatArray] | None]:
        x = {i: cp.Variable(basis[i].shape[1]) for i in range(len(act))}
        force = {i: basis[i] @ x[i] for i in range(len(act))}
        cons = []
        tot_f = sum(force.values()) + gdir
        tot_m = sum(_cross(np.asarray(act[i].point, float), force[i]) for i in range(len(act)))
        cons += [tot_f == 0]
        if act:
            cons += [tot_m == 0]
        for i in cones:
            cons += [cp.norm(x[i][1:]) <= (1 - margin) * float(act[i].mu) * x[i][0]]
        for i in rays:
            cons += [x[i] >= 0]
        rf = {r: sum(force[i] for i in idx) for r, idx in robots.items()}
        for r, cap in (limits or {}).items():
            if r in rf:
                cons += [cp.norm(rf[r]) <= float(cap) / weight]
        env = [i for i in range(len(act)) if act[i].source != "robot"]
        stages: list[Any] = []
        if rf:
            s = cp.Variable()
            stages.append((s, [cp.norm(v) <= s for v in rf.values()]))
            stages.append((sum(cp.norm(v) for v in rf.values()), []))
        stages.append((sum(cp.sum_squares(force[i]) for i in env) if env else cp.Constant(0),
                       []))
        fixed: list[Any] = []
        good: list[FloatArray] | None = None
        for objective, extra in stages:
            prob: Any = cp.Problem(cp.Minimize(objective), cons + fixed + extra)
            try:
                with warnings.catch_warnings():  # an inaccurate solve is handled below
                    warnings.simplefilter("ignore")
                    prob.solve(solver=cp.CLARABEL)
            except cp.error.SolverError:
                prob = None
            if prob is not None and good is None and prob.status in ("infeasible",
                                                                    "infeasible_inaccurate"):
                return "infeasible", None
            if prob is None or prob.status != "optimal" or any(x[i].value is None for i in x):
                # a tie-breaking stage in trouble keeps the earlier stage's forces (they
                # balance); trouble in the first stage is solver trouble
                return ("balanced", good) if good is not None else ("undetermined", None)
            best = float(prob.value)
            cand = [basis[i] @ np.asarray(x[i].value, float) for i in range(len(act))]
            if not _holds(act, cand, gdir, margin):
                return ("balanced", good) if good is not None else ("undetermined", None)
            good = cand
            fixed = fixed + extra + [objective <= best * (1 + _SLACK[0]) + _SLACK[1]]
        return "balanced", good

    status, reason = "infeasible", "no balance within the friction cones"
    for margin in MARGINS:
        status, forces = solve(margin)
        if status == "balanced":
            assert forces is not None
            forces = [f * weight for f in forces]
            return ForceDistribution("balanced", weight, margin, forces,
                                     _resultants(act, forces))
        if status == "undetermined":
            reason = "the conic solver did not finish (solver trouble, not a verdict)"
            break
    if status == "infeasible" and limits:
        reason += " and the robots' force limits"
    return ForceDistribution(status, weight, None, reason=reason)


def _holds(act: Sequence[Any], forces: list[FloatArray], gdir: FloatArray, margin: float,
           tol: float = 1e-7) -> bool:
    """The forces (units of the weight) re-checked in numpy: force and torque balance with the
    weight at the centre of mass, each cone force inside its shrunk cone, each ray pushing."""
    F = gdir + sum(forces, np.zeros(3))
    M = sum((np.cross(np.asarray(g.point, float), f) for g, f in zip(act, forces)), np.zeros(3))
    if np.linalg.norm(F) > tol or np.linalg.norm(M) > tol * 10:
        return False
    for g, f in zip(act, forces):
        d = np.asarray(g.direction, float)
        d = d / np.linalg.norm(d)
        fn = float(f @ d)
        ft = float(np.linalg.norm(f - fn * d))
        if fn < -tol:
            return False
        if g.kind == "cone" and ft > (1 - margin) * float(g.mu) * fn + tol:
            return False
        if g.kind != "cone" and ft > tol:
            return False
    return True


def _cross(p: FloatArray, f: Any) -> Any:
    """p × f for a constant p and a cvxpy 3-vector f, as a linear expression."""
    P = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
    return P @ f


def _resultants(act: Sequence[Any], forces: list[FloatArray]) -> list[ContactForce]:
    out: list[ContactForce] = []
    env: dict[str, list[int]] = {}
    rob: dict[str, list[int]] = {}
    for i, g in enumerate(act):
        (rob if g.source == "robot" else env).setdefault(
            str(g.robot) if g.source == "robot" else str(g.pc), []).append(i)
    for pc, idx in env.items():
        n = np.asarray(act[idx[0]].direction, float)
        out.append(ContactForce("environment", pc, sum((forces[i] for i in idx), np.zeros(3)),
                                n / np.linalg.norm(n), len(idx)))
    for r, idx in rob.items():
        out.append(ContactForce("robot", r, sum((forces[i] for i in idx), np.zeros(3)),
                                None, len(idx)))
    return out
