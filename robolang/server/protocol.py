"""The compute-server wire protocol: framing, headers and matrix encoding.

Every message is one *frame* (docs/protocol.md is the normative description)::

    prefix   16 bytes   struct "<4sHHII": magic b"RBLG", version, flags (0),
                        header length H, payload length P
    header   H bytes    UTF-8 JSON object: {"type", "id", "kind"?, "params"?, "arrays"?}
    payload  P bytes    the arrays named in header["arrays"], in that order, each
                        C-ordered little-endian IEEE-754 float64 ("<f8")

Nothing that arrives is unpickled or evaluated: the header goes through a bounded
``json.loads`` and a strict validator, the payload through ``numpy.frombuffer``
with a declared dtype and shape whose sizes must add up to P exactly.

Every check raises :class:`robolang.errors.ProtocolError` with a ``code``
attribute (one of the ``E_*`` constants below), so that a server can answer
with an ERROR frame naming the problem.
"""

from __future__ import annotations

import json
import math
import re
import struct
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ..errors import InputError, ProtocolError

__all__ = [
    "MAGIC", "VERSION", "PREFIX", "PREFIX_SIZE", "MIB", "Limits", "Message",
    "REQUEST_TYPES", "REPLY_TYPES", "protocol_error", "encode", "encode_parts",
    "parse_prefix", "decode_header", "decode_payload", "decode", "Header", "is_fatal",
]

MAGIC = b"RBLG"
#: Protocol version 2: TRAJECTORY no longer carries tool poses (docs/protocol.md §4, §9).
VERSION = 2
PREFIX = struct.Struct("<4sHHII")
PREFIX_SIZE = PREFIX.size  # 16
MIB = 1024 * 1024

#: Message types a client may send.
REQUEST_TYPES = frozenset({"HELLO", "INIT", "COMPUTE", "PING", "SHUTDOWN"})
#: Message types a server may send.
REPLY_TYPES = frozenset({"HELLO", "READY", "TRAJECTORY", "REFUSED", "ERROR", "PONG", "BYE"})

# Error codes carried by ProtocolError.code and by ERROR frames ("code" parameter).
E_BAD_MAGIC = "bad-magic"            #: the first 4 bytes are not b"RBLG" (stream unusable)
E_BAD_VERSION = "bad-version"        #: unsupported protocol version (stream unusable)
E_BAD_FLAGS = "bad-flags"            #: reserved flags not zero (stream unusable)
E_TOO_LARGE = "too-large"            #: header or payload above the receiver's limit
E_BAD_HEADER = "bad-header"          #: header is not valid UTF-8 JSON of the right form
E_BAD_TYPE = "bad-type"              #: unknown message type or not allowed in this direction
E_BAD_ARRAY = "bad-array"            #: array descriptor or payload invalid (size, NaN, ...)
E_TRUNCATED = "truncated"            #: the peer closed the connection inside a frame
E_TIMEOUT = "timeout"                #: a frame did not complete / a computation took too long
E_NOT_INITIALISED = "not-initialised"  #: COMPUTE before INIT
E_BAD_ROBOT = "bad-robot"            #: INIT's robot description cannot be built
E_BAD_REQUEST = "bad-request"        #: COMPUTE's motion request is invalid
E_UNREACHABLE = "unreachable"        #: a pose of the request is outside the workspace
E_BUSY = "busy"                      #: too many connections
E_CPU_BUDGET = "cpu-budget"          #: a computation exceeded its CPU-time budget
E_INTERNAL = "internal"              #: the server failed unexpectedly (a bug)

#: Codes after which the byte stream cannot be resynchronised: the receiver closes.
FATAL_CODES = frozenset({E_BAD_MAGIC, E_BAD_VERSION, E_BAD_FLAGS, E_TOO_LARGE, E_TRUNCATED,
                         E_TIMEOUT, E_BUSY})

_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]{0,63}$")
_MAX_ID = 2 ** 53
_HEADER_KEYS = frozenset({"type", "id", "kind", "params", "arrays"})
_DESCRIPTOR_KEYS = frozenset({"name", "dtype", "shape"})
_DTYPE = "<f8"
_WIRE_DTYPE = np.dtype("<f8")


def protocol_error(code: str, message: str, request_id: int | None = None, *,
                   fatal: bool | None = None) -> ProtocolError:
    """Build a :class:`ProtocolError` carrying ``code``, the request id (or None) and
    ``fatal``: whether the byte stream can no longer be trusted, so that the receiver must
    close the connection (default: ``code in FATAL_CODES``)."""
    err = ProtocolError(message)
    err.code = code
    err.request_id = request_id
    err.fatal = code in FATAL_CODES if fatal is None else bool(fatal)
    return err


def is_fatal(exc: BaseException) -> bool:
    """Whether the connection must be closed after ``exc`` (see :func:`protocol_error`)."""
    return bool(getattr(exc, "fatal", getattr(exc, "code", None) in FATAL_CODES))


@dataclass(frozen=True)
class Limits:
    """Bounds a receiver enforces on every frame.

    Attributes
    ----------
    max_header_bytes : int
        Largest JSON header accepted (bytes).
    max_payload_bytes : int
        Largest array payload accepted (bytes).
    max_arrays, max_ndim, max_params, max_string, max_list : int
        Largest number of arrays, array dimensions, parameters, string length
        (characters) and list length in a header.
    allow_inf : bool
        Whether array values may be ±inf (never NaN). Robot descriptions may carry
        infinite limits; motion requests and trajectories never do.
    """

    max_header_bytes: int = 64 * 1024
    max_payload_bytes: int = 16 * MIB
    max_arrays: int = 64
    max_ndim: int = 4
    max_params: int = 256
    max_string: int = 4096
    max_list: int = 1024
    allow_inf: bool = False

    def __post_init__(self):
        for name in ("max_header_bytes", "max_payload_bytes", "max_arrays", "max_ndim",
                     "max_params", "max_string", "max_list"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InputError(f"Limits.{name} must be a positive integer, got {value!r}")
        if self.max_payload_bytes >= 2 ** 32 or self.max_header_bytes >= 2 ** 32:
            raise InputError("frame limits must stay below 4 GiB (32-bit length fields)")


@dataclass(frozen=True)
class Message:
    """One decoded message.

    Attributes
    ----------
    type : str
        Message type, e.g. ``"COMPUTE"``.
    id : int or None
        Request id (echoed in the reply); None only in ERROR replies to frames whose
        id could not be read.
    params : dict[str, scalar | list of scalars]
        Scalar parameters (None, bool, int, finite float, str, or a flat list of those).
    arrays : dict[str, numpy.ndarray]
        Named float64 matrices, in wire order.
    kind : str or None
        The motion request kind (COMPUTE only).
    """

    type: str
    id: int | None = 0
    params: Mapping[str, Any] = field(default_factory=dict)
    arrays: Mapping[str, np.ndarray] = field(default_factory=dict)
    kind: str | None = None


@dataclass(frozen=True)
class Header:
    """A validated header: everything of a message but its array values."""

    type: str
    id: int | None
    kind: str | None
    params: dict[str, Any]
    descriptors: tuple[tuple[str, tuple[int, ...]], ...]
    payload_length: int


# --------------------------------------------------------------------------- encoding

def _scalar_to_json(value, where: str):
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        value = int(value)
        if abs(value) >= _MAX_ID:
            raise protocol_error(E_BAD_HEADER, f"{where}: integer {value} is too large")
        return value
    if isinstance(value, (float, np.floating)):
        value = float(value)
        if not math.isfinite(value):
            raise protocol_error(E_BAD_HEADER, f"{where}: non-finite number {value}")
        return value
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return _scalar_to_json(value.item(), where)
    raise protocol_error(E_BAD_HEADER,
                         f"{where}: a {type(value).__name__} cannot be sent as a parameter")


def _params_to_json(params: Mapping[str, Any]) -> dict[str, Any]:
    out = {}
    for key, value in params.items():
        if not isinstance(key, str) or not _NAME.match(key):
            raise protocol_error(E_BAD_HEADER, f"parameter name {key!r} is not a valid name")
        if isinstance(value, (list, tuple)):
            out[key] = [_scalar_to_json(v, f"parameter {key!r}") for v in value]
        else:
            out[key] = _scalar_to_json(value, f"parameter {key!r}")
    return out


def _array_to_wire(name: str, value) -> np.ndarray:
    if not isinstance(name, str) or not _NAME.match(name):
        raise protocol_error(E_BAD_ARRAY, f"array name {name!r} is not a valid name")
    a = np.asarray(value)
    if a.dtype.kind not in "biuf":
        raise protocol_error(E_BAD_ARRAY,
                             f"array {name!r} has dtype {a.dtype}, only real numbers can be sent")
    a = np.asarray(a, dtype=_WIRE_DTYPE)  # (ascontiguousarray would turn 0-d into 1-d)
    return a if a.flags.c_contiguous else a.copy(order="C")


def encode_parts(message: Message) -> list:
    """Encode ``message`` as a list of bytes-like parts whose concatenation is the frame.

    The array parts are views of contiguous little-endian float64 copies of the
    arrays (no further copy is made), so ``writer.writelines(parts)`` or
    ``socket.sendmsg(parts)`` sends the frame without joining it.

    Raises
    ------
    ProtocolError
        When a parameter or array cannot be represented (code ``bad-header`` /
        ``bad-array``).
    """
    if message.type not in REQUEST_TYPES | REPLY_TYPES:
        raise protocol_error(E_BAD_TYPE, f"unknown message type {message.type!r}")
    header: dict[str, Any] = {"type": message.type, "id": message.id}
    if message.kind is not None:
        header["kind"] = message.kind
    if message.params:
        header["params"] = _params_to_json(message.params)
    wire = [(name, _array_to_wire(name, value)) for name, value in message.arrays.items()]
    if wire:
        header["arrays"] = [{"name": name, "dtype": _DTYPE, "shape": list(a.shape)}
                            for name, a in wire]
    header_bytes = json.dumps(header, allow_nan=False, ensure_ascii=False,
                              separators=(",", ":")).encode("utf-8")
    payload_length = sum(a.nbytes for _, a in wire)
    if payload_length >= 2 ** 32:
        raise protocol_error(E_TOO_LARGE, f"payload of {payload_length} bytes exceeds 4 GiB")
    prefix = PREFIX.pack(MAGIC, VERSION, 0, len(header_bytes), payload_length)
    return [prefix + header_bytes] + [memoryview(a).cast("B") for _, a in wire if a.nbytes]


def encode(message: Message) -> bytes:
    """Encode ``message`` as one frame (see :func:`encode_parts`)."""
    return b"".join(encode_parts(message))


# --------------------------------------------------------------------------- decoding

def parse_prefix(prefix: bytes, limits: Limits) -> tuple[int, int]:
    """Check a 16-byte frame prefix and return ``(header_length, payload_length)``.

    Raises
    ------
    ProtocolError
        ``bad-magic``, ``bad-version``, ``bad-flags``, ``too-large`` or ``bad-header``
        (header length 0); after any of these the stream cannot be resynchronised and must
        be closed (``fatal`` is set): the receiver never reads the declared payload as a
        frame of its own.
    """
    if len(prefix) != PREFIX_SIZE:
        raise protocol_error(E_TRUNCATED, f"frame prefix has {len(prefix)} of {PREFIX_SIZE} bytes")
    magic, version, flags, header_length, payload_length = PREFIX.unpack(prefix)
    if magic != MAGIC:
        raise protocol_error(E_BAD_MAGIC, f"not a robolang frame (magic {magic!r})")
    if version != VERSION:
        raise protocol_error(E_BAD_VERSION,
                             f"protocol version {version} is not supported (this side speaks "
                             f"version {VERSION})")
    if flags != 0:
        raise protocol_error(E_BAD_FLAGS, f"reserved flags must be 0, got {flags:#06x}")
    if header_length == 0 or header_length > limits.max_header_bytes:
        raise protocol_error(E_TOO_LARGE if header_length else E_BAD_HEADER,
                             f"header length {header_length} outside 1..{limits.max_header_bytes}",
                             fatal=True)
    if payload_length > limits.max_payload_bytes:
        raise protocol_error(E_TOO_LARGE, f"payload of {payload_length} bytes exceeds the limit "
                                          f"of {limits.max_payload_bytes} bytes")
    return header_length, payload_length


def _reject_constant(name):
    raise ValueError(f"{name} is not allowed")


def _unique_object(pairs):
    obj = {}
    for key, value in pairs:
        if key in obj:
            raise ValueError(f"duplicate key {key!r}")
        obj[key] = value
    return obj


def _check_scalar(value, where: str, limits: Limits, request_id):
    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, int):
        if abs(value) >= _MAX_ID:
            raise protocol_error(E_BAD_HEADER, f"{where}: integer out of range", request_id)
        return value
    if isinstance(value, float):
        if not math.isfinite(value):  # json turns 1e999 into inf
            raise protocol_error(E_BAD_HEADER, f"{where}: non-finite number", request_id)
        return value
    if isinstance(value, str):
        if len(value) > limits.max_string:
            raise protocol_error(E_BAD_HEADER, f"{where}: string longer than {limits.max_string}",
                                 request_id)
        return value
    raise protocol_error(E_BAD_HEADER, f"{where}: a JSON {type(value).__name__} is not a scalar",
                         request_id)


def _check_params(params, limits: Limits, request_id) -> dict[str, Any]:
    if not isinstance(params, dict):
        raise protocol_error(E_BAD_HEADER, "'params' must be an object", request_id)
    if len(params) > limits.max_params:
        raise protocol_error(E_BAD_HEADER, f"more than {limits.max_params} parameters", request_id)
    out = {}
    for key, value in params.items():
        if not _NAME.match(key):
            raise protocol_error(E_BAD_HEADER, f"parameter name {key[:80]!r} is not valid",
                                 request_id)
        if isinstance(value, list):
            if len(value) > limits.max_list:
                raise protocol_error(E_BAD_HEADER, f"parameter {key!r}: list longer than "
                                                   f"{limits.max_list}", request_id)
            out[key] = [_check_scalar(v, f"parameter {key!r}", limits, request_id) for v in value]
        else:
            out[key] = _check_scalar(value, f"parameter {key!r}", limits, request_id)
    return out


def _check_descriptors(arrays, limits: Limits, request_id):
    if not isinstance(arrays, list):
        raise protocol_error(E_BAD_ARRAY, "'arrays' must be a list", request_id)
    if len(arrays) > limits.max_arrays:
        raise protocol_error(E_BAD_ARRAY, f"more than {limits.max_arrays} arrays", request_id)
    out, names, total = [], set(), 0
    for i, d in enumerate(arrays):
        if not isinstance(d, dict) or set(d) != _DESCRIPTOR_KEYS:
            raise protocol_error(E_BAD_ARRAY, f"array descriptor {i} must have exactly the keys "
                                              f"name, dtype, shape", request_id)
        name, dtype, shape = d["name"], d["dtype"], d["shape"]
        if not isinstance(name, str) or not _NAME.match(name):
            raise protocol_error(E_BAD_ARRAY, f"array {i}: invalid name", request_id)
        if name in names:
            raise protocol_error(E_BAD_ARRAY, f"array {name!r} appears twice", request_id)
        if dtype != _DTYPE:
            raise protocol_error(E_BAD_ARRAY, f"array {name!r}: dtype must be {_DTYPE!r}",
                                 request_id)
        max_items = limits.max_payload_bytes // _WIRE_DTYPE.itemsize
        if (not isinstance(shape, list) or len(shape) > limits.max_ndim
                or not all(isinstance(s, int) and not isinstance(s, bool) and 0 <= s <= max_items
                           for s in shape)):
            raise protocol_error(E_BAD_ARRAY, f"array {name!r}: shape must be a list of at most "
                                              f"{limits.max_ndim} integers in 0..{max_items}",
                                 request_id)
        # Every dimension, zero or not, must fit the payload limit together: an empty
        # array of shape [0, 2**32-1, 2**32-1, 2**32-1] is as absurd as a full one (numpy
        # refuses to even describe it), and nothing is allocated before this holds.
        if math.prod(max(s, 1) for s in shape) > max_items:
            raise protocol_error(E_BAD_ARRAY, f"array {name!r}: shape {shape} describes more "
                                              f"than {max_items} values (the payload limit)",
                                 request_id)
        total += math.prod(shape) * _WIRE_DTYPE.itemsize
        if total > limits.max_payload_bytes:
            raise protocol_error(E_TOO_LARGE, "arrays exceed the payload limit", request_id,
                                 fatal=False)
        names.add(name)
        out.append((name, tuple(shape)))
    return tuple(out), total


def decode_header(data: bytes, payload_length: int, limits: Limits, *,
                  allowed_types=REQUEST_TYPES | REPLY_TYPES) -> Header:
    """Parse and validate a header; ``payload_length`` is the prefix's P.

    Raises
    ------
    ProtocolError
        ``bad-header``, ``bad-type`` or ``bad-array``, with ``request_id`` set when
        the id itself was readable. The frame boundaries are intact, so the
        receiver may answer and go on reading.
    """
    try:
        text = bytes(data).decode("utf-8")
        obj = json.loads(text, parse_constant=_reject_constant, object_pairs_hook=_unique_object)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise protocol_error(E_BAD_HEADER, f"header is not valid UTF-8 JSON: {exc}"[:300]) from None
    if not isinstance(obj, dict):
        raise protocol_error(E_BAD_HEADER, "header must be a JSON object")
    rid = obj.get("id")
    request_id = rid if (isinstance(rid, int) and not isinstance(rid, bool)
                         and 0 <= rid < _MAX_ID) else None
    unknown = set(obj) - _HEADER_KEYS
    if unknown:
        raise protocol_error(E_BAD_HEADER, f"unknown header keys {sorted(unknown)[:5]}", request_id)
    if "type" not in obj or "id" not in obj:
        raise protocol_error(E_BAD_HEADER, "header needs 'type' and 'id'", request_id)
    mtype = obj["type"]
    if not isinstance(mtype, str) or mtype not in allowed_types:
        raise protocol_error(E_BAD_TYPE, f"message type {str(mtype)[:40]!r} is not accepted here",
                             request_id)
    if rid is not None and request_id is None:
        raise protocol_error(E_BAD_HEADER, "'id' must be an integer in 0..2**53-1 or null")
    kind = obj.get("kind")
    if kind is not None and (not isinstance(kind, str) or not _NAME.match(kind)):
        raise protocol_error(E_BAD_HEADER, "'kind' must be a short name", request_id)
    params = _check_params(obj.get("params", {}), limits, request_id)
    descriptors, total = _check_descriptors(obj.get("arrays", []), limits, request_id)
    if total != payload_length:
        raise protocol_error(E_BAD_ARRAY, f"arrays need {total} payload bytes, the frame has "
                                          f"{payload_length}", request_id)
    return Header(mtype, request_id, kind, params, descriptors, payload_length)


def decode_payload(header: Header, payload, limits: Limits) -> dict[str, np.ndarray]:
    """Cut ``payload`` (bytes-like, length ``header.payload_length``) into named arrays.

    Returns native-byte-order float64 arrays that share memory with ``payload``
    when it is a writable ``bytearray`` (no copy on little-endian machines).

    Raises
    ------
    ProtocolError
        ``bad-array`` on a length mismatch, a NaN, or ±inf when ``limits.allow_inf``
        is false.
    """
    if len(payload) != header.payload_length:
        raise protocol_error(E_TRUNCATED, "payload length does not match the header", header.id)
    arrays, offset = {}, 0
    for name, shape in header.descriptors:
        count = math.prod(shape)
        try:
            a = np.frombuffer(payload, dtype=_WIRE_DTYPE, count=count,
                              offset=offset).reshape(shape)
        except ValueError as exc:  # unreachable after decode_header; never a bare ValueError
            raise protocol_error(E_BAD_ARRAY, f"array {name!r} cannot be read: {exc}",
                                 header.id) from None
        offset += count * _WIRE_DTYPE.itemsize
        a = a.astype(np.float64, copy=False)
        bad = np.isnan(a) if limits.allow_inf else ~np.isfinite(a)
        if bad.any():
            what = "NaN" if limits.allow_inf else "NaN or infinite value"
            raise protocol_error(E_BAD_ARRAY, f"array {name!r} contains a {what}", header.id)
        arrays[name] = a
    return arrays


def decode(frame: bytes, limits: Limits | None = None, *,
           allowed_types=REQUEST_TYPES | REPLY_TYPES) -> Message:
    """Decode one complete frame (prefix, header and payload, nothing more)."""
    limits = limits or Limits()
    header_length, payload_length = parse_prefix(bytes(frame[:PREFIX_SIZE]), limits)
    if len(frame) != PREFIX_SIZE + header_length + payload_length:
        raise protocol_error(E_TRUNCATED, f"frame has {len(frame)} bytes, its prefix announces "
                                          f"{PREFIX_SIZE + header_length + payload_length}")
    header = decode_header(frame[PREFIX_SIZE:PREFIX_SIZE + header_length], payload_length,
                           limits, allowed_types=allowed_types)
    payload = bytearray(frame[PREFIX_SIZE + header_length:])
    return to_message(header, decode_payload(header, payload, limits))


def to_message(header: Header, arrays: dict[str, np.ndarray]) -> Message:
    """Combine a validated header and its decoded arrays into a :class:`Message`."""
    return Message(header.type, header.id, header.params, arrays, header.kind)
