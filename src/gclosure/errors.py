"""The exceptions gclosure raises.

Every error a user can cause derives from :class:`GClosureError`; the command line turns it into one
line on standard error and exit status 2.  Messages name the place (file, key), the value and what
would be valid.
"""

from __future__ import annotations

__all__ = ["CheckpointError", "ClusterError", "GClosureError", "GeometryError", "LabelError",
           "ResourceError", "ScenarioError", "SolverError"]


class GClosureError(Exception):
    """Base class of all gclosure errors."""


class ScenarioError(GClosureError):
    """A scenario file or scenario value is malformed or inconsistent."""


class GeometryError(GClosureError):
    """A shape is unusable: non-convex, open, degenerate or of zero volume."""


class LabelError(GClosureError):
    """A primitive label, robot label or principal-contact string is unknown or malformed."""


class SolverError(GClosureError):
    """A numerical solver failed in a way that cannot be reported as 'undetermined'."""


class ResourceError(GClosureError):
    """Work that would not fit (memory, size limits); the message says what to change."""


class ClusterError(GClosureError):
    """A Dask scheduler cannot be reached or its workers cannot run this gclosure."""


class CheckpointError(GClosureError):
    """A checkpoint file cannot be used (locked by another run, unwritable)."""
