"""Shared test helpers: seeded randomness, sample shapes and environments, written-out meshes,
and the session-wide cache of mode spaces and mode graphs several modules compute identically."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from gclosure.geometry import ConvexObject, Environment, Solid

SEED = 20190201


def rng(offset: int = 0) -> np.random.Generator:
    """A generator seeded from the suite's seed (deterministic across runs)."""
    return np.random.default_rng(SEED + offset)


def test_rng_is_deterministic() -> None:
    assert np.array_equal(rng(3).random(5), rng(3).random(5))
    assert not np.array_equal(rng(3).random(5), rng(4).random(5))


def halfspace(normal, offset=0.0, mu=0.5, label=None, name="hs") -> Solid:
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    return Solid(name, n[None], np.array([offset], float), [mu], [label])


def floor_env(mu: float = 0.5) -> Environment:
    return Environment([halfspace([0, 0, 1], mu=mu, label="F1")])


def floor_wall_env() -> Environment:
    return Environment([halfspace([0, 0, 1], label="F1"), halfspace([1, 0, 0], mu=0.0, label="F2")])


def corner_env() -> Environment:
    return Environment([halfspace([1, 0, 0], mu=0.0, label="F1"),
                        halfspace([0, 1, 0], mu=0.0, label="F2"),
                        halfspace([0, 0, 1], mu=0.5, label="F3")])


def step_env(height: float = 0.15) -> Environment:
    step = Solid("step", np.array([[-1.0, 0, 0], [0, 0, 1.0]]), np.array([0.0, height]),
                 [0.5, 0.5], ["F2", "F3"])
    return Environment([halfspace([0, 0, 1], label="F1", name="floor"), step],
                       edge_labels={"E2": ("F2", "F3")})


def prism_points(side: float = 0.6, length: float = 0.9) -> np.ndarray:
    """A regular triangular prism along y."""
    ang = np.pi / 2 + np.array([0, 2 * np.pi / 3, 4 * np.pi / 3])
    r = side / np.sqrt(3)
    tri = np.column_stack([r * np.cos(ang), r * np.sin(ang)])
    return np.array([[x, y, z] for y in (-length / 2, length / 2) for x, z in tri])


def irregular_points() -> np.ndarray:
    """A fixed irregular convex polyhedron (hull of 10 points in general position)."""
    pts = rng(7).normal(size=(10, 3)) * np.array([0.4, 0.3, 0.35])
    hull = trimesh.convex.convex_hull(pts)
    return np.asarray(hull.vertices)


def write_mesh(points: np.ndarray, path: Path) -> Path:
    trimesh.convex.convex_hull(points).export(path)
    return path


@pytest.fixture
def prism() -> ConvexObject:
    return ConvexObject.from_points(prism_points())


@pytest.fixture
def irregular() -> ConvexObject:
    return ConvexObject.from_points(irregular_points())


@pytest.fixture(autouse=True)
def _private_checkpoints(tmp_path_factory, monkeypatch):
    """Every test gets its own tier-2 checkpoint directory: results cached by one test (or by a
    user's earlier runs) must never stand in for a computation another test is checking."""
    monkeypatch.setenv("GCLOSURE_CACHE", str(tmp_path_factory.mktemp("gclosure-cache")))


# ---------------------------------------------------------------------------- shared computations
#
# Several modules build the same mode space or mode graph of a shipped scenario with the same
# settings (corner: ~4 s of tier 1, and a ~30 s GCR graph; corner-small: ~3 s).  ``shared`` builds
# each once per session.  Everything it hands out is READ-ONLY: a test that edits a mode set
# (``mg.M``) or needs fresh caches builds its own object (``ModeGraph(ms)`` is cheap once the GCR
# graph is known; it copies nothing it could change back into ``ms``).


class _Shared:
    def __init__(self) -> None:
        self._spaces: dict = {}
        self._graphs: dict = {}

    def mode_space(self, name: str, samples: int = 6, seed: int = 0):
        """``ModeSpace(load_scenario(name), settings=Tier1Settings(samples, seed))``; the
        defaults are ``ModeSpace(load_scenario(name))``'s."""
        from gclosure.scenario import load_scenario
        from gclosure.tier1 import ModeSpace, Tier1Settings

        key = (name, samples, seed)
        if key not in self._spaces:
            self._spaces[key] = ModeSpace(load_scenario(name),
                                          settings=Tier1Settings(samples=samples, seed=seed))
        return self._spaces[key]

    def mode_graph(self, name: str):
        """``ModeGraph(ModeSpace(load_scenario(name)))`` (the GCR graph of seed 0)."""
        from gclosure.modegraph import ModeGraph

        if name not in self._graphs:
            self._graphs[name] = ModeGraph(self.mode_space(name))
        return self._graphs[name]


@pytest.fixture(scope="session")
def shared() -> _Shared:
    """Session-wide, read-only mode spaces and mode graphs of shipped scenarios."""
    return _Shared()


@pytest.fixture(scope="session", autouse=True)
def _roomier_enumeration_cache():
    """The suite makes ~110 enumerations (fuzz examples, transformed scenes); with the default
    capacity of 8, corner's enumeration and its ~30 s GCR graph would be dropped and computed again
    in later modules (by the command line too, which a fixture cannot hand objects to)."""
    from gclosure.ecf import set_cache_capacity

    old = set_cache_capacity(256)
    try:
        yield
    finally:
        set_cache_capacity(old)
