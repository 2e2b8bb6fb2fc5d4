"""Translation between robolang values and protocol messages.

Robots travel as ``robot.to_arrays()`` (meta → params, matrices → arrays), motion
requests as ``robolang.motion.request_to_arrays(request)`` (kind → header kind),
trajectories as their dataclass fields (arrays → arrays, scalars → params),
refusals as the fields of :class:`robolang.errors.MotionRefused`, errors as
``code`` + ``message``. docs/protocol.md lists every message.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import (InputError, ModelError, MotionRefused, ProtocolError, RobolangError,
                      ServerUnavailable, UnreachableError)
from . import protocol as P
from .protocol import Message, protocol_error

#: Parameters of a TRAJECTORY that describe the reply, not the trajectory
#: (``server.compute_s``: seconds the server spent computing).
INFO_PREFIX = "server."

#: MotionRefused attributes sent in a REFUSED message (besides "message").
REFUSAL_FIELDS = ("kind", "time", "joint", "value", "limit", "min_time")


# --------------------------------------------------------------------------- robot

def init_message(robot, request_id: int) -> Message:
    """INIT: the robot description ``robot.to_arrays()`` (the dyn matrix among the arrays)."""
    meta, arrays = robot.to_arrays()
    return Message("INIT", request_id, dict(meta), dict(arrays))


def robot_from_message(message: Message):
    """Rebuild the robot of an INIT message with ``robolang.robot.from_arrays``."""
    from ..robot import from_arrays
    return from_arrays(dict(message.params), dict(message.arrays))


def robot_summary(robot) -> dict:
    """READY parameters: the number of joints and their names."""
    return {"n": int(robot.n), "names": [str(s) for s in robot.names]}


# --------------------------------------------------------------------------- requests

def compute_message(request, request_id: int) -> Message:
    """COMPUTE: ``request_to_arrays(request) -> (kind, params, arrays)``."""
    from ..motion import request_to_arrays
    kind, params, arrays = request_to_arrays(request)
    return Message("COMPUTE", request_id, dict(params), dict(arrays), kind)


def request_from_message(message: Message, max_samples: int | None = None,
                         why: str | None = None):
    """Rebuild the motion request of a COMPUTE message (``request_from_arrays``), refusing
    one of more than ``max_samples`` samples (InputError; ``why`` explains the limit)."""
    from ..motion import request_from_arrays
    if message.kind is None:
        raise protocol_error(P.E_BAD_REQUEST, "COMPUTE needs a request 'kind'", message.id)
    return request_from_arrays(message.kind, dict(message.params), dict(message.arrays),
                               max_samples=max_samples, why=why)


# --------------------------------------------------------------------------- trajectories

def trajectory_message(trajectory, request_id: int) -> Message:
    """TRAJECTORY: every array field of the Trajectory dataclass but the tool poses ``T``
    (the receiver derives them from ``q``); scalar fields as params.

    Fields that are None are left out (the receiver's dataclass default applies).
    """
    arrays, params = {}, {}
    for f in dataclasses.fields(trajectory):
        value = getattr(trajectory, f.name)
        if value is None or f.name == "T":
            continue
        if isinstance(value, np.ndarray) and value.ndim > 0:
            arrays[f.name] = value
        elif isinstance(value, (tuple, list)) and all(np.ndim(v) == 0 for v in value):
            params[f.name] = list(value)
        else:
            params[f.name] = value
    return Message("TRAJECTORY", request_id, params, arrays)


def reply_limit_text(owner: str, max_reply_bytes: int, n: int) -> str:
    """Why a sample limit holds, for messages: ``"<owner> reply limit: 64 MiB at 168 bytes
    per sample for 5 joints"``."""
    return (f"{owner} reply limit: {max_reply_bytes / P.MIB:g} MiB at "
            f"{trajectory_bytes(1, n)} bytes per sample for {n} joints")


def trajectory_bytes(m: int, n: int) -> int:
    """Payload bytes of a TRAJECTORY of ``m`` samples of an ``n``-joint robot:
    ``8·m·(1 + 4n)`` — ``t (m,)`` and ``q, qd, qdd, tau (m, n)`` in float64 (168 bytes per
    sample for the 5-joint IRB-6). Tool poses do not travel: the receiver derives them
    from ``q`` (docs/protocol.md §4)."""
    return 8 * int(m) * (1 + 4 * int(n))


def trajectory_from_message(message: Message, robot=None):
    """Build a :class:`robolang.motion.Trajectory` from a TRAJECTORY message.

    Checks the shapes the protocol guarantees: ``t (m,)``; ``q, qd, qdd, tau (m, n)``, with
    ``n = robot.n`` when a robot is given; unknown field names and tool poses ``T`` (which
    never travel) are a protocol error. With ``robot``, the tool poses are derived here,
    once: ``T = robot.fkine(q)`` ``(m, 4, 4)``.
    """
    from ..motion import Trajectory
    names = {f.name: f for f in dataclasses.fields(Trajectory)}
    names.pop("T", None)
    values = {}
    for name, value in list(message.params.items()) + list(message.arrays.items()):
        if name.startswith(INFO_PREFIX):
            continue  # reply information, not a Trajectory field
        if name not in names:
            raise protocol_error(P.E_BAD_ARRAY, f"TRAJECTORY has an unknown field {name!r}",
                                 message.id)
        values[name] = tuple(value) if isinstance(value, list) else value
    n = None if robot is None else int(robot.n)
    _check_trajectory_shapes(values, n, message.id)
    try:
        traj = Trajectory(**values)
    except (TypeError, ValueError) as exc:
        raise protocol_error(P.E_BAD_ARRAY, f"TRAJECTORY cannot be built: {exc}",
                             message.id) from None
    if robot is None or len(traj) == 0:
        return traj
    if not np.all(np.isfinite(traj.q)):
        raise protocol_error(P.E_BAD_ARRAY, "TRAJECTORY q has non-finite values", message.id)
    T = np.asarray(robot.fkine(traj.q), dtype=np.float64).reshape(-1, 4, 4)
    return dataclasses.replace(traj, T=T)


def _check_trajectory_shapes(values: dict, n: int | None, request_id):
    t = values.get("t")
    if not isinstance(t, np.ndarray) or t.ndim != 1:
        raise protocol_error(P.E_BAD_ARRAY, "TRAJECTORY needs a time vector t of shape (m,)",
                             request_id)
    m = t.shape[0]
    for name in ("q", "qd", "qdd", "tau"):
        a = values.get(name)
        if a is None:
            continue
        if not isinstance(a, np.ndarray) or a.ndim != 2 or a.shape[0] != m or (
                n is not None and a.shape[1] != n):
            raise protocol_error(P.E_BAD_ARRAY,
                                 f"TRAJECTORY {name} has shape {np.shape(a)}, expected "
                                 f"({m}, {n if n is not None else 'n'})", request_id)
    for name in ("q", "qd", "qdd", "tau"):
        if values.get(name) is None:
            raise protocol_error(P.E_BAD_ARRAY, f"TRAJECTORY lacks {name}", request_id)


# --------------------------------------------------------------------------- refusals, errors

def _plain(value):
    """A refusal field as a JSON scalar (numpy scalars to Python, non-finite to str)."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return int(value)
    try:
        f = float(value)
    except (TypeError, ValueError):
        return str(value)
    return f if math.isfinite(f) else str(f)


def refused_message(exc: MotionRefused, request_id: int) -> Message:
    """REFUSED: ``message`` and the MotionRefused fields kind, time, joint, value, limit, min_time."""
    params = {"message": exc.message}
    for name in REFUSAL_FIELDS:
        params[name] = _plain(getattr(exc, name, None))
    return Message("REFUSED", request_id, params)


def refusal_from_message(message: Message) -> MotionRefused:
    """The :class:`MotionRefused` a REFUSED message describes."""
    p = message.params
    text = p.get("message")
    if not isinstance(text, str):
        raise protocol_error(P.E_BAD_HEADER, "REFUSED needs a 'message' string", message.id)
    kwargs = {name: p.get(name) for name in REFUSAL_FIELDS}
    if not isinstance(kwargs["kind"], str):
        kwargs["kind"] = "limit"
    for name in ("time", "value", "limit", "min_time"):  # a number or nothing, never text
        v = kwargs[name]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            kwargs[name] = None
    if not isinstance(kwargs["joint"], (str, int)) or isinstance(kwargs["joint"], bool):
        kwargs["joint"] = None
    return MotionRefused(text, **kwargs)


def error_message(code: str, text: str, request_id: int | None) -> Message:
    """ERROR: ``code`` (one of protocol.E_*) and a human-readable ``message``."""
    return Message("ERROR", request_id, {"code": code, "message": text[:P.Limits().max_string]})


def error_for_exception(exc: BaseException, request_id: int | None) -> Message:
    """The ERROR message for an exception raised while serving a request."""
    code = getattr(exc, "code", None)
    if isinstance(exc, ProtocolError) and isinstance(code, str):
        return error_message(code, str(exc), request_id)
    if isinstance(exc, UnreachableError):
        return error_message(P.E_UNREACHABLE, str(exc), request_id)
    if isinstance(exc, ModelError):
        return error_message(P.E_BAD_ROBOT, str(exc), request_id)
    if isinstance(exc, (InputError, RobolangError)):
        return error_message(P.E_BAD_REQUEST, str(exc), request_id)
    return error_message(P.E_INTERNAL, f"{type(exc).__name__}: {exc}", request_id)


#: Client-side exception class for each ERROR code (others: ProtocolError).
_ERROR_CLASSES = {
    P.E_UNREACHABLE: UnreachableError,
    P.E_BAD_ROBOT: ModelError,
    P.E_BAD_REQUEST: InputError,
    P.E_TIMEOUT: ServerUnavailable,
    P.E_BUSY: ServerUnavailable,
    P.E_CPU_BUDGET: InputError,
}


def exception_from_error(message: Message) -> RobolangError:
    """The exception a client raises for an ERROR reply (``code`` attribute set)."""
    code = message.params.get("code")
    text = message.params.get("message")
    code = code if isinstance(code, str) else P.E_INTERNAL
    text = text if isinstance(text, str) else "(no message)"
    cls = _ERROR_CLASSES.get(code, ProtocolError)
    exc = cls(f"compute server: {text}")
    exc.code = code
    return exc
