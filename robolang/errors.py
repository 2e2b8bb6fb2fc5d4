"""The one error hierarchy of robolang.

Every mistake a user can make (a bad program, an unreachable pose, a malformed
message) is a :class:`RobolangError`; anything else that escapes is a bug.
Errors about input values also derive from :class:`ValueError` so that Python
callers can catch them the usual way.
"""

from __future__ import annotations

from enum import StrEnum


class RobolangError(Exception):
    """Base class of every error robolang raises on purpose."""


class InputError(RobolangError, ValueError):
    """An argument has the wrong shape, type or value (NaN, inf, ...)."""


class UnreachableError(InputError):
    """A pose cannot be reached by the robot (outside its workspace).

    ``index`` is the position of the first unreachable pose in a batch (None for a
    single pose); ``reason`` is ``"unreachable"``, ``"limit"`` (reachable only beyond
    the joint limit of ``joint``) or ``"singular"`` (docs/robots.md), or None where the
    raiser does not tell.
    """

    def __init__(self, message, *, index=None, reason=None, joint=None):
        super().__init__(message)
        self.index = index
        self.reason = reason
        self.joint = joint


class ModelError(InputError):
    """A robot description is inconsistent or cannot be built."""


class RefusalKind(StrEnum):
    """What a :class:`MotionRefused` refuses; ``code`` is the language's runtime error code
    (docs/language.md, "Runtime errors"). A ``StrEnum``: it compares equal to its value."""

    POSITION = "position"
    LIMIT = "limit"
    VELOCITY = "velocity"
    ACCELERATION = "acceleration"
    TORQUE = "torque"
    REACH = "reach"
    WORKSPACE = "workspace"
    SINGULARITY = "singularity"
    TACC = "tacc"
    SERVER = "server"
    COLLISION = "collision"
    PLANNING = "planning"
    ZONE = "zone"
    NO_PLANNER = "no_planner"
    OTHER = "other"

    @property
    def code(self) -> str:
        return _REFUSAL_CODES.get(self, "MOTION REFUSED")

    @classmethod
    def of(cls, kind) -> "RefusalKind":
        """``kind`` as a member; a name robolang does not know (e.g. from a newer server) is
        :attr:`OTHER`."""
        try:
            return cls(str(kind).lower())
        except ValueError:
            return cls.OTHER


_REFUSAL_CODES = {RefusalKind.POSITION: "LIMIT", RefusalKind.LIMIT: "LIMIT",
                  RefusalKind.VELOCITY: "TOO FAST", RefusalKind.ACCELERATION: "TOO FAST",
                  RefusalKind.TORQUE: "TOO FAST", RefusalKind.REACH: "OUT OF REACH",
                  RefusalKind.WORKSPACE: "OUT OF REACH", RefusalKind.SINGULARITY: "SINGULAR",
                  RefusalKind.TACC: "TIME TOO SHORT", RefusalKind.COLLISION: "COLLISION",
                  # no collision-free path within the planning budget (docs/scene.md)
                  RefusalKind.PLANNING: "COLLISION",
                  # ZONE d: two blends overlap on a segment (docs/language.md, *ZONE*)
                  RefusalKind.ZONE: "ZONE OVERLAP",
                  # JPOS ... AVOID without the planner (the scene extra, OMPL) installed
                  RefusalKind.NO_PLANNER: "NO PLANNER"}


class MotionRefused(RobolangError):
    """A trajectory was computed but fails a check (limits, workspace, singularity).

    Attributes carry the first violation so that callers can format it:
    ``kind`` (a :class:`RefusalKind`), ``time`` (s from motion start), ``joint``
    (name or None), ``value`` (also ``amount``: the offending value), ``limit`` and
    ``min_time`` (the shortest segment time that would pass, or None; for ``tacc`` the
    least time the segment needs with this tacc). Values are in the Python API's units
    (SI, radians of ``robot.limit_coords``).

    ``detailed`` says whether the message already states the figures and the shortest
    time (true of every refusal robolang raises); for a bare reason (False) a caller
    builds them from the fields (:func:`robolang.lang.describe_machine_error`).
    """

    def __init__(self, message, *, kind="limit", time=None, joint=None,
                 value=None, limit=None, min_time=None, detailed=True):
        super().__init__(message)
        self.kind = RefusalKind.of(kind)
        self.time = time
        self.joint = joint
        self.value = value
        self.limit = limit
        self.min_time = min_time
        self.detailed = bool(detailed)

    @property
    def amount(self):
        """The offending value (the same as ``value``)."""
        return self.value

    @property
    def message(self) -> str:
        return str(self.args[0]) if self.args else ""


class ProtocolError(RobolangError):
    """A message on the compute-server link is malformed or too large."""


class ServerUnavailable(RobolangError):
    """The compute server cannot be reached or stopped answering in time."""


class ProgramError(RobolangError):
    """An error while parsing or running a robolang program."""


class Interrupted(RobolangError):
    """A stop request (``should_stop``) ended a motion; the robot holds its position.

    ``time`` is the simulated time (s) at which the motion stopped.
    """

    def __init__(self, message, *, time=None):
        super().__init__(message)
        self.time = time
