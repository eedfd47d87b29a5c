"""The exception tree of the polytope_planner core.

Every error the core raises on purpose derives from :class:`PolytopePlannerError`.
Messages say what was wrong and with what value. At the ROS boundary each class maps to a
status code (see :attr:`PolytopePlannerError.code`), so a failure becomes response data.
"""

__all__ = [
    "PolytopePlannerError",
    "InvalidParameterError",
    "SolverUnavailableError",
    "MapError",
    "MapFileError",
    "InvalidMapError",
    "EmptyMapError",
    "NoFreeSpaceError",
    "OffsetTooLargeError",
    "InvalidPointError",
    "PointTooFarError",
    "NoSequenceError",
    "GoalUnreachableError",
    "CertificateError",
]


class PolytopePlannerError(Exception):
    """Base of every error the core raises deliberately."""

    #: status code used in ROS responses (0 is success)
    code = 1


class InvalidParameterError(PolytopePlannerError, ValueError):
    """An option or parameter has an invalid value (the message lists the valid ones)."""

    code = 2


class SolverUnavailableError(InvalidParameterError):
    """The chosen solver needs an optional package that is missing or too old."""

    code = 3


class MapError(PolytopePlannerError):
    """Base of every error about the occupancy grid or the polytope map."""

    code = 10


class MapFileError(MapError):
    """A map_server yaml or its image cannot be read or is malformed."""

    code = 11


class InvalidMapError(MapError, ValueError):
    """The grid itself is malformed: empty, bad resolution, NaN origin, wrong data length."""

    code = 12


class EmptyMapError(InvalidMapError):
    """A polytope map has no polytope (nothing to locate a point in or to plan through)."""

    code = 15


class NoFreeSpaceError(MapError):
    """The grid has no free cell."""

    code = 13


class OffsetTooLargeError(MapError):
    """The safety offset removes every free region."""

    code = 14


class InvalidPointError(PolytopePlannerError, ValueError):
    """A start or goal is not a finite 2D point (NaN, inf, wrong shape)."""

    code = 20


class PointTooFarError(PolytopePlannerError):
    """A start or goal would have to move further than allowed to reach the free space."""

    code = 21


class NoSequenceError(PolytopePlannerError):
    """No sequence of connected polytopes joins the start and the goal."""

    code = 22


class GoalUnreachableError(NoSequenceError):
    """The goal lies in a region not connected to the start's (and moving it was refused)."""

    code = 23


class CertificateError(PolytopePlannerError):
    """A path failed its certificate (containment or clearance); it is never returned."""

    code = 31
