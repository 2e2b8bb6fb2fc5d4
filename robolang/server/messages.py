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

#: Largest URDF text (UTF-8 bytes) an INIT carries: the text travels in the frame's JSON
#: header (at most 64 KiB with its escapes), in chunks of at most 4096 characters.
MAX_WIRE_URDF_BYTES = 48 * 1024
#: Characters of one chunk of the URDF text (the header's longest string).
URDF_CHUNK = 4096


def init_message(robot, request_id: int) -> Message:
    """INIT: the robot description ``robot.to_arrays()`` (the dyn matrix among the arrays).

    A URDF robot's text travels as the parameter ``urdf``, a list of chunks of at most
    :data:`URDF_CHUNK` characters (at most :data:`MAX_WIRE_URDF_BYTES` in all), and its
    locked joints as ``locked_names`` and ``locked_values``; nothing else of the file
    travels — no path, no mesh (docs/protocol.md §3, docs/security.md §3).

    Raises
    ------
    ModelError
        A URDF larger than the link carries.
    """
    meta, arrays = robot.to_arrays()
    meta = dict(meta)
    if "urdf" in meta:
        text = meta["urdf"]
        size = len(text.encode("utf-8"))
        if size > MAX_WIRE_URDF_BYTES:
            raise ModelError(f"the URDF of {meta.get('name', 'the robot')} has {size} bytes; "
                             f"the compute-server link carries at most {MAX_WIRE_URDF_BYTES} "
                             f"(its <visual> elements and comments can go: the server reads "
                             f"neither)")
        meta["urdf"] = [text[i:i + URDF_CHUNK] for i in range(0, len(text), URDF_CHUNK)]
        locked = meta.pop("locked", None) or {}
        meta["locked_names"] = [str(k) for k in locked]
        meta["locked_values"] = [float(v) for v in locked.values()]
    return Message("INIT", request_id, meta, dict(arrays))


def robot_from_message(message: Message):
    """Rebuild the robot of an INIT message with ``robolang.robot.from_arrays``.

    A URDF's text is bounded (:data:`MAX_WIRE_URDF_BYTES`) before it is joined or parsed;
    its mesh references are never read (the kinematic and dynamic model needs none).

    Raises
    ------
    ProtocolError
        ``too-large``: a URDF above the bound.
    ModelError
        A description that cannot be built (malformed XML, a URDF Pinocchio rejects, ...).
    """
    from ..robot import from_arrays
    meta = dict(message.params)
    if meta.get("kind") == "urdf":
        chunks = meta.get("urdf")
        if not isinstance(chunks, list) or not all(isinstance(c, str) for c in chunks):
            raise ModelError("a URDF robot's INIT needs 'urdf': its text as a list of strings")
        size = sum(len(c.encode("utf-8")) for c in chunks)
        if size > MAX_WIRE_URDF_BYTES:
            raise protocol_error(P.E_TOO_LARGE, f"a URDF of {size} bytes: the compute server "
                                                f"reads at most {MAX_WIRE_URDF_BYTES}",
                                 message.id)
        meta["urdf"] = "".join(chunks)
        names, values = meta.pop("locked_names", []), meta.pop("locked_values", [])
        if (not isinstance(names, list) or not isinstance(values, list)
                or len(names) != len(values) or not all(isinstance(k, str) for k in names)
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                           for v in values)):
            raise ModelError("a URDF robot's locked joints need 'locked_names' (strings) and "
                             "'locked_values' (numbers) of one length")
        meta["locked"] = dict(zip(names, (float(v) for v in values)))
    return from_arrays(meta, dict(message.arrays))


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
    """REFUSED: ``message`` and the MotionRefused fields kind, time, joint, value, limit,
    min_time; a planner's refusal also its ``reason`` (start, goal, position, budget,
    unavailable, toppra)."""
    params = {"message": exc.message}
    for name in REFUSAL_FIELDS:
        params[name] = _plain(getattr(exc, name, None))
    reason = getattr(exc, "reason", None)
    if isinstance(reason, str):                 # a plan's refusal (robolang.scene.PlanRefused)
        params["reason"] = reason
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


# --------------------------------------------------------------------------- planned motions
#: Request kind of a planned joint motion, ``JPOS … AVOID`` (docs/protocol.md §3).
PLAN_KIND = "plan"
#: Most obstacles a plan request may carry.
MAX_OBSTACLES = 256
#: Largest coordinate, size and clearance (m) of the scene on the wire (the language's
#: 1e6 mm bound on every length of a scene statement).
MAX_SCENE_LENGTH = 1000.0
#: Largest obstacle turn on the wire, rad (the language's 3600 degrees).
MAX_SCENE_YAW = 20.0 * math.pi
#: Largest planner seed on the wire (OMPL seeds with ``seed + 1``, a 32-bit unsigned value).
MAX_SEED = 2 ** 32 - 2
#: Columns of a row of the ``obstacles`` array: a kind code, the centre, three sizes, yaw.
OBSTACLE_COLUMNS = ("kind", "x", "y", "z", "a", "b", "c", "yaw")
_BOX, _CYLINDER, _SPHERE = 0, 1, 2


def scene_to_arrays(scene) -> tuple[dict, dict]:
    """A :class:`robolang.scene.Scene` as plan-request parameters and arrays (SI).

    ``obstacles (k, 8)``, one row per obstacle in the scene's order: ``kind`` (0 box,
    1 cylinder, 2 sphere), centre ``x y z`` (m), sizes ``a b c`` (box ``dx dy dz``,
    cylinder ``r h 0``, sphere ``r 0 0``; m) and ``yaw`` (rad, boxes; else 0); the
    parameters ``names`` (k strings, as written), ``floor`` and ``clearance`` (m).
    """
    from ..scene import Box, Cylinder
    rows, names = [], []
    for o in scene.obstacles:
        c = list(o.centre)
        if isinstance(o, Box):
            rows.append([_BOX, *c, *o.size, o.yaw])
        elif isinstance(o, Cylinder):
            rows.append([_CYLINDER, *c, o.radius, o.height, 0.0, 0.0])
        else:
            rows.append([_SPHERE, *c, o.radius, 0.0, 0.0, 0.0])
        names.append(o.name)
    arrays = {"obstacles": np.asarray(rows, dtype=float).reshape(len(rows), 8)}
    return {"names": names, "floor": bool(scene.floor),
            "clearance": float(scene.clearance)}, arrays


def scene_from_arrays(params, arrays, request_id=None):
    """The :class:`robolang.scene.Scene` of a plan request, every value bounded and
    validated before anything is built (:data:`MAX_OBSTACLES`, :data:`MAX_SCENE_LENGTH`).

    Raises
    ------
    InputError
        Saying which obstacle (by row and name) and which value is wrong, and the bound.
    """
    from ..scene import Box, Cylinder, Scene, Sphere
    obs = arrays.get("obstacles")
    if not isinstance(obs, np.ndarray) or obs.ndim != 2 or obs.shape[1] != 8:
        raise InputError(f"a plan request needs 'obstacles' of shape (k, 8) "
                         f"({' '.join(OBSTACLE_COLUMNS)}), got shape {np.shape(obs)}")
    k = obs.shape[0]
    if k > MAX_OBSTACLES:
        raise InputError(f"a scene of {k} obstacles: the compute server plans among at most "
                         f"{MAX_OBSTACLES}")
    names = params.get("names")
    if not isinstance(names, list) or len(names) != k or not all(isinstance(x, str)
                                                                 for x in names):
        raise InputError(f"a plan request needs 'names': {k} obstacle names, one per row "
                         f"of 'obstacles'")
    floor, clearance = params.get("floor"), params.get("clearance")
    if not isinstance(floor, bool):
        raise InputError("a plan request needs 'floor': true or false")
    if (isinstance(clearance, bool) or not isinstance(clearance, (int, float))
            or not 0.0 <= clearance <= MAX_SCENE_LENGTH):
        raise InputError(f"'clearance' must be a distance in 0 … {MAX_SCENE_LENGTH:g} m, got "
                         f"{clearance!r}")
    out = []
    for i, (row, name) in enumerate(zip(obs, names)):
        where = f"obstacle {i + 1} ({name[:64]!r})"
        if not np.all(np.isfinite(row)):
            raise InputError(f"{where}: every value must be finite, got {row.tolist()}")
        kind = row[0]
        if kind not in (_BOX, _CYLINDER, _SPHERE):
            raise InputError(f"{where}: kind must be 0 (box), 1 (cylinder) or 2 (sphere), "
                             f"got {kind:g}")
        if np.any(np.abs(row[1:4]) > MAX_SCENE_LENGTH):
            raise InputError(f"{where}: a centre coordinate beyond {MAX_SCENE_LENGTH:g} m")
        used = {_BOX: 3, _CYLINDER: 2, _SPHERE: 1}[int(kind)]
        sizes = row[4:4 + used]
        if np.any(sizes <= 0) or np.any(sizes > MAX_SCENE_LENGTH):
            raise InputError(f"{where}: sizes must be positive lengths of at most "
                             f"{MAX_SCENE_LENGTH:g} m, got {sizes.tolist()}")
        if np.any(row[4 + used:7] != 0) or (kind != _BOX and row[7] != 0):
            raise InputError(f"{where}: the unused columns must be 0")
        if abs(row[7]) > MAX_SCENE_YAW:
            raise InputError(f"{where}: yaw beyond {MAX_SCENE_YAW:g} rad")
        c = tuple(float(v) for v in row[1:4])
        if kind == _BOX:
            out.append(Box(name, c, tuple(float(v) for v in sizes), float(row[7])))
        elif kind == _CYLINDER:
            out.append(Cylinder(name, c, float(sizes[0]), float(sizes[1])))
        else:
            out.append(Sphere(name, c, float(sizes[0])))
    return Scene(tuple(out), floor, float(clearance))


def plan_message(q_start, q_goal, scene, request_id: int, *, t=None, speed=100.0, dt=0.001,
                 grip=0.0, seed=0, budget=1.0, collision=None) -> Message:
    """COMPUTE of kind ``plan``: ``JPOS … AVOID`` from ``q_start`` to ``q_goal`` (DH, (n,))
    in ``scene`` (docs/protocol.md §3, "Planned motions"); ``collision`` (a
    :class:`robolang.scene.CollisionModel`): the robot's collision shapes, for a robot
    without a DH table (:func:`collision_to_arrays`)."""
    params, arrays = scene_to_arrays(scene)
    if collision is not None:
        more, shapes = collision_to_arrays(collision)
        params.update(more)
        arrays.update(shapes)
    params.update(time=None if t is None else float(t), speed=float(speed), dt=float(dt),
                  grip=float(grip), seed=int(seed), budget=float(budget))
    arrays.update(q0=np.asarray(q_start, dtype=float), q1=np.asarray(q_goal, dtype=float))
    return Message("COMPUTE", request_id, params, arrays, PLAN_KIND)


def _number(params, name, lo, hi, *, optional=False, lo_open=False):
    v = params.get(name)
    if v is None and optional:
        return None
    ok = (not isinstance(v, bool) and isinstance(v, (int, float)) and math.isfinite(v)
          and (v > lo if lo_open else v >= lo) and v <= hi)
    if not ok:
        opening = "(" if lo_open else "["
        raise InputError(f"plan request: '{name}' must be a number in {opening}{lo:g}, {hi:g}]"
                         f", got {v!r}")
    return float(v)


_PLAN_PARAMS = frozenset({"names", "floor", "clearance", "time", "speed", "dt", "grip", "seed",
                          "budget"})
_PLAN_ARRAYS = frozenset({"obstacles", "q0", "q1", "shapes", "vertices"})
_PLAN_PARAMS = _PLAN_PARAMS | {"links"}


def plan_request_from_message(message: Message, n: int, *, max_budget: float) -> dict:
    """The validated fields of a plan request for an ``n``-joint robot: ``q0, q1`` (n,),
    ``scene``, ``time`` (s or None), ``speed``, ``dt``, ``grip``, ``seed`` and ``budget``
    (s, at most ``max_budget``: the server's planning budget bounds the client's).

    Raises
    ------
    InputError
        A missing, unknown, non-finite or out-of-range field (the message names it).
    """
    p, a = message.params, message.arrays
    unknown = (set(p) - _PLAN_PARAMS) | (set(a) - _PLAN_ARRAYS)
    if unknown:
        raise InputError(f"plan request: unknown fields {sorted(unknown)[:5]}")
    out = {}
    for name in ("q0", "q1"):
        q = a.get(name)
        if not isinstance(q, np.ndarray) or q.shape != (n,) or not np.all(np.isfinite(q)):
            raise InputError(f"plan request: '{name}' must be {n} finite joint values, got "
                             f"shape {np.shape(q)}")
        out[name] = q.astype(float)
    out["scene"] = scene_from_arrays(p, a, message.id)
    out["time"] = _number(p, "time", 0.0, 1e6, optional=True, lo_open=True)
    out["speed"] = _number(p, "speed", 1.0, 100.0)
    out["dt"] = _number(p, "dt", 0.0, 0.1, lo_open=True)
    out["grip"] = _number(p, "grip", 0.0, 1.0)
    seed = p.get("seed")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise InputError(f"plan request: 'seed' must be an integer in 0 … {MAX_SEED}, "
                         f"got {seed!r}")
    out["seed"] = seed
    out["budget"] = min(_number(p, "budget", 0.0, 1e6, lo_open=True), float(max_budget))
    return out


def plan_reply(trajectory, waypoints, request_id: int) -> Message:
    """TRAJECTORY of a planned motion: the trajectory's fields (:func:`trajectory_message`)
    and the planner's ``waypoints (k, n)`` (the viewer's plan markers)."""
    reply = trajectory_message(trajectory, request_id)
    reply.arrays["waypoints"] = np.asarray(waypoints, dtype=float)
    return reply


def plan_from_message(message: Message, robot, *, max_waypoints: int = 10_000):
    """``(trajectory, waypoints)`` of a planned motion's TRAJECTORY (see
    :func:`trajectory_from_message`); ``waypoints (k, n)``, 2 ≤ k ≤ ``max_waypoints``,
    finite."""
    arrays = dict(message.arrays)
    w = arrays.pop("waypoints", None)
    n = int(robot.n)
    if (not isinstance(w, np.ndarray) or w.ndim != 2 or w.shape[1] != n
            or not 2 <= w.shape[0] <= max_waypoints or not np.all(np.isfinite(w))):
        raise protocol_error(P.E_BAD_ARRAY, f"a planned TRAJECTORY needs finite waypoints of "
                                            f"shape (k, {n}), 2 ≤ k ≤ {max_waypoints}, got "
                                            f"{np.shape(w)}", message.id)
    traj = trajectory_from_message(Message(message.type, message.id, message.params, arrays),
                                   robot)
    return traj, w


def plan_refusal_from_message(message: Message) -> MotionRefused:
    """The refusal a REFUSED reply to a plan request describes: a
    :class:`robolang.scene.PlanRefused` when it carries a known ``reason`` (start, goal,
    position, budget, unavailable), else as :func:`refusal_from_message`."""
    from ..scene.plan import PlanRefused
    reason = message.params.get("reason")
    text = message.params.get("message")
    if isinstance(reason, str) and reason in PlanRefused.REASONS and isinstance(text, str):
        return PlanRefused(text, kind=reason)
    return refusal_from_message(message)


# --------------------------------------------------------------------------- collision shapes
#: Most collision shapes of a robot a plan request may carry (robots without a DH table).
MAX_SHAPES = 256
#: Most convex-hull vertices of one shape, and of all shapes of a request.
MAX_SHAPE_VERTICES = 4096
MAX_VERTICES = 65536
#: Columns of a row of the ``shapes`` array: the parent joint (0 the base, j the robot's
#: joint j), a kind code, three sizes, the placement on the joint (rotation row by row,
#: then translation) and the rows of ``vertices`` a convex hull takes.
SHAPE_COLUMNS = ("joint", "kind", "a", "b", "c", "r00", "r01", "r02", "r10", "r11", "r12",
                 "r20", "r21", "r22", "x", "y", "z", "first", "count")
#: Shape kinds: box (a b c: edge lengths), cylinder (a radius, b height, along z), sphere
#: (a radius), capsule (a radius, b height of its cylinder), convex hull of vertices.
SHAPE_KINDS = ("box", "cylinder", "sphere", "capsule", "convex")


def collision_to_arrays(collision) -> tuple[dict, dict]:
    """A robot's collision shapes as plan-request parameters and arrays (the carrier of a
    URDF robot's collision geometry: the server reads no mesh, docs/protocol.md §3).

    Parameters
    ----------
    collision : robolang.scene.CollisionModel
        On the robot's own joints (``q_map`` the identity).

    Returns
    -------
    params : dict
        ``links``: the link name of each shape.
    arrays : dict
        ``shapes (G, 19)`` (:data:`SHAPE_COLUMNS`) and ``vertices (V, 3)``: a mesh (or a
        convex shape) travels as its vertices, of which the server takes the convex hull —
        a superset of the mesh, so a check against it is conservative.
    """
    import coal
    if collision.q_map.shape[0] != collision.q_map.shape[1] or not np.array_equal(
            collision.q_map, np.eye(collision.q_map.shape[0])):
        raise ModelError("the collision shapes travel for robots whose collision model is on "
                         "their own joints")
    rows, verts = [], []
    first = 0
    for g in collision.geometry.geometryObjects:
        s = g.geometry
        a = b = c = 0.0
        count = 0
        if isinstance(s, coal.Box):
            kind, (a, b, c) = 0, 2.0 * np.asarray(s.halfSide, dtype=float)
        elif isinstance(s, coal.Cylinder):
            kind, a, b = 1, float(s.radius), 2.0 * float(s.halfLength)
        elif isinstance(s, coal.Sphere):
            kind, a = 2, float(s.radius)
        elif isinstance(s, coal.Capsule):
            kind, a, b = 3, float(s.radius), 2.0 * float(s.halfLength)
        else:
            kind = 4
            if hasattr(s, "vertices") and callable(s.vertices):
                pts = np.asarray(s.vertices(), dtype=float).reshape(-1, 3)
            else:
                pts = np.array([np.asarray(s.points(i), dtype=float)
                                for i in range(s.num_points)]).reshape(-1, 3)
            count = pts.shape[0]
            verts.append(pts)
        T = g.placement
        rows.append([g.parentJoint, kind, a, b, c, *np.asarray(T.rotation).reshape(9),
                     *np.asarray(T.translation), first if count else 0, count])
        first += count
    vertices = np.concatenate(verts) if verts else np.zeros((0, 3))
    return ({"links": [str(x) for x in collision.links]},
            {"shapes": np.asarray(rows, dtype=float).reshape(len(rows), 19),
             "vertices": vertices})


def collision_from_arrays(robot, params, arrays):
    """The :class:`robolang.scene.CollisionModel` a plan request carries for ``robot``
    (a robot without a DH table): its kinematic model from the robot description, the
    shapes from ``shapes`` and ``vertices`` — every count and size bounded before a shape
    is built (:data:`MAX_SHAPES`, :data:`MAX_SHAPE_VERTICES`, :data:`MAX_VERTICES`).

    Raises
    ------
    InputError
        Naming the shape (by row and link) and what is wrong with it, or the bound.
    """
    import coal
    import pinocchio as pin

    from ..scene import from_pinocchio
    shapes, vertices = arrays.get("shapes"), arrays.get("vertices")
    if not isinstance(shapes, np.ndarray) or shapes.ndim != 2 or shapes.shape[1] != 19:
        raise InputError(f"'shapes' must have shape (G, 19) ({' '.join(SHAPE_COLUMNS)}), got "
                         f"{np.shape(shapes)}")
    if not isinstance(vertices, np.ndarray) or vertices.ndim != 2 or vertices.shape[1] != 3:
        raise InputError(f"'vertices' must have shape (V, 3), got {np.shape(vertices)}")
    G, V = shapes.shape[0], vertices.shape[0]
    if G > MAX_SHAPES:
        raise InputError(f"a robot of {G} collision shapes: the compute server takes at most "
                         f"{MAX_SHAPES}")
    if V > MAX_VERTICES:
        raise InputError(f"{V} vertices of collision shapes: the compute server takes at most "
                         f"{MAX_VERTICES} in all")
    links = params.get("links")
    if not isinstance(links, list) or len(links) != G or not all(
            isinstance(x, str) and 0 < len(x) <= 64 for x in links):
        raise InputError(f"'links' must be {G} link names (1 to 64 characters), one per shape")
    if not np.all(np.isfinite(shapes)) or not np.all(np.isfinite(vertices)):
        raise InputError("collision shapes and vertices must be finite")
    if np.any(np.abs(vertices) > MAX_SCENE_LENGTH):
        raise InputError(f"a vertex beyond {MAX_SCENE_LENGTH:g} m of its joint")
    model = getattr(robot, "_model", None)
    if model is None or model.nq != robot.n or model.njoints - 1 != robot.n:
        raise InputError(f"{robot.name}: no kinematic model to carry collision shapes")
    geometry = pin.GeometryModel()
    for i, (row, link) in enumerate(zip(shapes, links)):
        where = f"shape {i + 1} ({link!r})"
        joint, kind = row[0], row[1]
        if joint != int(joint) or not 0 <= joint <= robot.n:
            raise InputError(f"{where}: joint must be 0 (the base) … {robot.n}, got {joint:g}")
        if kind != int(kind) or not 0 <= kind < len(SHAPE_KINDS):
            raise InputError(f"{where}: kind must be 0 … {len(SHAPE_KINDS) - 1} "
                             f"({', '.join(SHAPE_KINDS)}), got {kind:g}")
        kind = int(kind)
        R = row[5:14].reshape(3, 3)
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
            raise InputError(f"{where}: its rotation is not a rotation matrix")
        if np.any(np.abs(row[14:17]) > MAX_SCENE_LENGTH):
            raise InputError(f"{where}: its placement is beyond {MAX_SCENE_LENGTH:g} m")
        first, count = row[17], row[18]
        used = (3, 2, 1, 2, 0)[kind]
        sizes = row[2:2 + used]
        if np.any(sizes <= 0) or np.any(sizes > MAX_SCENE_LENGTH):
            raise InputError(f"{where}: sizes must be positive lengths of at most "
                             f"{MAX_SCENE_LENGTH:g} m, got {sizes.tolist()}")
        if kind == 4:
            if (count != int(count) or first != int(first) or not 4 <= count
                    <= MAX_SHAPE_VERTICES or first < 0 or first + count > V):
                raise InputError(f"{where}: a convex hull takes 4 … {MAX_SHAPE_VERTICES} "
                                 f"vertices within the {V} rows of 'vertices', got rows "
                                 f"{first:g} … {first + count - 1:g}")
            block = vertices[int(first):int(first + count)]
            spread = np.linalg.svd(block - block.mean(axis=0), compute_uv=False)
            if not spread[0] > 0 or spread[2] < 1e-6 * spread[0]:
                # flat, thin or a point: no solid hull (and qhull may crash on it)
                raise InputError(f"{where}: no convex hull of its vertices: they do not span "
                                 f"a solid (singular values {spread.tolist()})"[:300])
            pts = coal.StdVec_Vec3s()
            for p in block:
                pts.append(p)
            try:
                shape = coal.Convex.convexHull(pts, False, None)
            except Exception as exc:   # qhull: degenerate (flat) point sets
                raise InputError(f"{where}: no convex hull of its vertices ({exc})"[:300]) \
                    from None
        elif count != 0:
            raise InputError(f"{where}: only a convex hull (kind 4) takes vertices")
        elif kind == 0:
            shape = coal.Box(*sizes)
        elif kind == 1:
            shape = coal.Cylinder(sizes[0], sizes[1])
        elif kind == 2:
            shape = coal.Sphere(sizes[0])
        else:
            shape = coal.Capsule(sizes[0], sizes[1])
        geometry.addGeometryObject(pin.GeometryObject(
            f"shape{i}", int(joint), pin.SE3(R.copy(), row[14:17].copy()), shape))
    kinematic = model.copy()
    q_ref = np.asarray(robot.home(), dtype=float) if hasattr(robot, "home") else None
    return from_pinocchio(kinematic, geometry, links=links, q_ref=q_ref)
