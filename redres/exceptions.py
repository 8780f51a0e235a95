"""The exceptions of redres: one hierarchy rooted in :class:`RedresError`."""

from __future__ import annotations

__all__ = [
    "ConvergenceError",
    "FileAccessError",
    "FileFormatError",
    "GridWarning",
    "ImmutableError",
    "InvalidOptionError",
    "InvalidProblemError",
    "JointLimitWarning",
    "MissingDependencyError",
    "PathSpanWarning",
    "PoseError",
    "RedresError",
    "SearchError",
    "SingularityError",
    "SingularityWarning",
    "SparseSearchWarning",
    "StaticContactWarning",
    "UnknownPointError",
]


class RedresError(Exception):
    """Base class of every error that redres raises on purpose."""


class InvalidProblemError(RedresError, ValueError):
    """A :class:`~redres.Problem` (or one of its parts) was given an invalid value."""


class UnknownPointError(InvalidProblemError, KeyError):
    """A named robot point that the robot does not have.

    Attributes:
        name: The point that was asked for.
        available: The points the robot has.
    """

    def __init__(self, name: str, available: tuple[str, ...]):
        self.name = name
        self.available = tuple(available)
        super().__init__(f"robot has no point {name!r}; choose one of: {', '.join(self.available)}")

    def __str__(self) -> str:  # KeyError would quote the message otherwise
        return self.args[0]


class PoseError(InvalidProblemError):
    """An initial pose that does not put the end effector on the task's start point (or, given to
    :func:`~redres.solve_feasible`, one that puts the robot into an obstacle).

    Attributes:
        distance: Distance between f(theta0) and x(t0) [task units] (the obstacle's: the depth).
        tolerance: The tolerance it exceeded.
        result: The :class:`~redres.IKResult` (every candidate) when raised by
            :func:`~redres.inverse_kinematics` or :func:`~redres.start_pose`, else None.
    """

    def __init__(self, message: str, distance: float, tolerance: float):
        self.distance = float(distance)
        self.tolerance = float(tolerance)
        self.result: object = None
        super().__init__(message)


class SingularityError(RedresError):
    """The task drives the arm through (or near) a kinematic singularity.

    Attributes:
        time: The first time [s] at which det(J Jᵀ) fell below the threshold.
    """

    def __init__(self, message: str, time: float | None = None):
        self.time = time
        super().__init__(message)


class InvalidOptionError(RedresError, ValueError):
    """A solver or search option with an invalid value or an unknown name."""


class FileFormatError(RedresError, ValueError):
    """A file that is not a redres file of the expected kind and version."""


class FileAccessError(RedresError, OSError):
    """A file or folder that cannot be read or written: missing, a folder where a file is wanted,
    or without permission. The message names the path the user gave (never a temporary file)."""


class ImmutableError(RedresError, AttributeError):
    """An attribute assigned (or deleted) on a robot or task after it was made.

    Robots and tasks are fixed when they are made: a :class:`~redres.Problem` built from one has
    already derived its model from it, so a later change would be silently ignored.
    """


class ConvergenceError(RedresError):
    """A convergence study that cannot answer: a solve of the last three grids did not converge,
    or their costs are not yet in the asymptotic range (the message says which)."""


class SearchError(RedresError):
    """A stage-2 search that could not produce a result (e.g. no start pose could be solved)."""


class MissingDependencyError(RedresError, ImportError):
    """An optional package that a feature needs is not installed.

    Attributes:
        package: The import name that failed.
        extra: The redres extra that installs it.
    """

    def __init__(self, feature: str, package: str, extra: str):
        self.package, self.extra = package, extra
        super().__init__(f"{feature} needs the {package} package: pip install 'redres[{extra}]'")


class SingularityWarning(UserWarning):
    """A motion that passes close to a kinematic singularity (det(J Jᵀ) below the threshold)."""


class JointLimitWarning(UserWarning):
    """An initial pose on the task's start but outside the joint limits (the motion starts infeasible)."""


class StaticContactWarning(UserWarning):
    """A world obstacle that overlaps a capsule at a distance no joint changes (a base on its
    table, a shoulder turning over it): the pair is the same at every pose, so it is left out."""


class GridWarning(UserWarning):
    """A Problem whose control grid is too coarse for its path (:meth:`PathTask.check_grid
    <redres.PathTask.check_grid>`): the message names the N it needs (``N=None`` picks one)."""


class PathSpanWarning(UserWarning):
    """A Problem on an open path from waypoints that ends before the path does: it tracks only
    the waypoints up to t_f (the message says how many)."""


class SparseSearchWarning(UserWarning):
    """A stage-2 search whose count does not resolve its answer: the same search at half its
    count leads to another basin (:mod:`redres.drivers.stage2.resolution`); the message names
    the count to use."""
