"""Framing and validation of the wire protocol, without sockets."""

import json
import struct

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from robolang.errors import ProtocolError
from robolang.server import protocol as P
from robolang.server.protocol import Limits, Message


def frame(header, payload=b"", *, magic=P.MAGIC, version=P.VERSION, flags=0,
          header_length=None, payload_length=None):
    """A hand-made frame (so that tests do not depend on the encoder they test)."""
    h = header if isinstance(header, bytes) else json.dumps(header).encode()
    prefix = struct.pack("<4sHHII", magic, version, flags,
                         len(h) if header_length is None else header_length,
                         len(payload) if payload_length is None else payload_length)
    return prefix + h + payload


def code_of(data, limits=None, **kw):
    with pytest.raises(ProtocolError) as info:
        P.decode(data, limits or Limits(), **kw)
    return info.value.code


finite = st.floats(allow_nan=False, allow_infinity=False)
names = st.from_regex(r"\A[A-Za-z_][A-Za-z0-9_]{0,10}\Z")
arrays = hnp.arrays(np.float64, hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=5),
                    elements=finite)
scalars = st.one_of(st.none(), st.booleans(), st.integers(-2 ** 53 + 1, 2 ** 53 - 1), finite,
                    st.text(max_size=20))


@settings(max_examples=60, deadline=None)
@given(mtype=st.sampled_from(sorted(P.REQUEST_TYPES | P.REPLY_TYPES)),
       rid=st.integers(0, 2 ** 53 - 1),
       params=st.dictionaries(names, st.one_of(scalars, st.lists(scalars, max_size=4)),
                              max_size=5),
       arrs=st.dictionaries(names, arrays, max_size=4),
       kind=st.one_of(st.none(), names))
def test_round_trip_is_exact(mtype, rid, params, arrs, kind):
    data = P.encode(Message(mtype, rid, params, arrs, kind))
    back = P.decode(data)
    assert (back.type, back.id, back.kind) == (mtype, rid, kind)
    assert back.params == params
    assert list(back.arrays) == list(arrs)
    for name, a in arrs.items():
        assert back.arrays[name].dtype == np.float64
        assert back.arrays[name].shape == a.shape
        # bit-exact (compare bytes so that -0.0 and 0.0 are told apart)
        assert back.arrays[name].tobytes() == np.ascontiguousarray(a).tobytes()


def test_wire_layout_is_documented_one():
    q = np.arange(6.0).reshape(2, 3)
    data = P.encode(Message("COMPUTE", 7, {"dt": 0.001}, {"q": q.T}, "joint"))
    magic, version, flags, hlen, plen = struct.unpack("<4sHHII", data[:16])
    assert (magic, version, flags, plen) == (b"RBLG", P.VERSION, 0, 48)
    header = json.loads(data[16:16 + hlen])
    assert header == {"type": "COMPUTE", "id": 7, "kind": "joint", "params": {"dt": 0.001},
                      "arrays": [{"name": "q", "dtype": "<f8", "shape": [3, 2]}]}
    # C order, little endian, of the (3, 2) transposed view
    assert data[16 + hlen:] == np.ascontiguousarray(q.T).astype("<f8").tobytes()
    assert struct.unpack("<6d", data[16 + hlen:]) == (0.0, 3.0, 1.0, 4.0, 2.0, 5.0)


def test_integer_and_bool_arrays_travel_as_float64():
    back = P.decode(P.encode(Message("PING", 1, {}, {"a": np.array([1, 2]),
                                                     "b": np.array([True])})))
    assert back.arrays["a"].dtype == np.float64 and back.arrays["a"].tolist() == [1.0, 2.0]


@pytest.mark.parametrize("bad", [{"x": float("nan")}, {"x": float("inf")}, {"x": object()},
                                 {"x": 2 ** 60}, {"bad name": 1}, {"x": [[1]]}])
def test_encoder_rejects_unrepresentable_params(bad):
    with pytest.raises(ProtocolError):
        P.encode(Message("PING", 1, bad))


def test_encoder_rejects_strings_and_complex_arrays():
    for a in (np.array(["a"]), np.array([1j])):
        with pytest.raises(ProtocolError) as info:
            P.encode(Message("PING", 1, {}, {"a": a}))
        assert info.value.code == "bad-array"


GOOD = {"type": "PING", "id": 1}


@pytest.mark.parametrize("data, code", [
    (frame(GOOD, magic=b"HTTP"), "bad-magic"),
    (frame(GOOD, version=P.VERSION + 1), "bad-version"),
    (frame(GOOD, flags=1), "bad-flags"),
    (frame(b"", header_length=0), "bad-header"),
    (frame(GOOD, header_length=10 ** 6), "too-large"),
    (frame(GOOD, payload_length=2 ** 31), "too-large"),
    (frame(b"\xff\xfe{}"), "bad-header"),
    (frame(b"{not json"), "bad-header"),
    (frame(b"[1, 2]"), "bad-header"),
    (frame(b'{"type": "PING", "id": 1, "id": 2}'), "bad-header"),
    (frame(b'{"type": "PING", "id": NaN}'), "bad-header"),
    (frame(b"[" * 30000 + b"]" * 30000), "bad-header"),
    (frame(b'{"type": "PING", "id": 1' + b"0" * 5000 + b"}"), "bad-header"),
    (frame({"type": "PING"}), "bad-header"),
    (frame({"type": "PING", "id": -1}), "bad-header"),
    (frame({"type": "PING", "id": True}), "bad-header"),
    (frame({"type": "PING", "id": 1.5}), "bad-header"),
    (frame({"type": "PING", "id": 1, "extra": 0}), "bad-header"),
    (frame({"type": "EVAL", "id": 1}), "bad-type"),
    (frame({"type": 5, "id": 1}), "bad-type"),
    (frame({"type": "PING", "id": 1, "kind": "no spaces"}), "bad-header"),
    (frame({"type": "PING", "id": 1, "params": []}), "bad-header"),
    (frame({"type": "PING", "id": 1, "params": {"x": {"y": 1}}}), "bad-header"),
    (frame({"type": "PING", "id": 1, "params": {"x": [[1]]}}), "bad-header"),
    (frame({"type": "PING", "id": 1, "params": {"x": 1e999}}), "bad-header"),
    (frame({"type": "PING", "id": 1, "params": {"x": "s" * 5000}}), "bad-header"),
    (frame({"type": "PING", "id": 1, "params": {"__import__('os')": 1}}), "bad-header"),
    (frame({"type": "PING", "id": 1, "arrays": {}}), "bad-array"),
    (frame({"type": "PING", "id": 1, "arrays": [{"name": "a", "dtype": "<f4", "shape": [1]}]},
           b"\0" * 4), "bad-array"),
    (frame({"type": "PING", "id": 1, "arrays": [{"name": "a", "dtype": "|O", "shape": [1]}]},
           b"\0" * 8), "bad-array"),
    (frame({"type": "PING", "id": 1, "arrays": [{"name": "a", "dtype": "<f8", "shape": [-1]}]}),
     "bad-array"),
    (frame({"type": "PING", "id": 1, "arrays": [{"name": "a", "dtype": "<f8",
                                                  "shape": [1, 1, 1, 1, 1]}]}, b"\0" * 8),
     "bad-array"),
    (frame({"type": "PING", "id": 1, "arrays": [{"name": "a", "dtype": "<f8", "shape": [2]}]},
           b"\0" * 8), "bad-array"),
    (frame({"type": "PING", "id": 1, "arrays": [{"name": "a", "dtype": "<f8", "shape": [1]}]},
           b"\0" * 16), "bad-array"),
    (frame({"type": "PING", "id": 1, "arrays": [{"name": "a", "dtype": "<f8", "shape": [1]},
                                                 {"name": "a", "dtype": "<f8", "shape": [1]}]},
           b"\0" * 16), "bad-array"),
    (frame({"type": "PING", "id": 1, "arrays": [{"name": "a", "dtype": "<f8",
                                                  "shape": [2 ** 31, 2 ** 31]}]}), "bad-array"),
    (frame({"type": "PING", "id": 1, "arrays": [{"name": "a", "dtype": "<f8", "shape": [1]}]},
           struct.pack("<d", float("nan"))), "bad-array"),
    (frame({"type": "PING", "id": 1, "arrays": [{"name": "a", "dtype": "<f8", "shape": [1]}]},
           struct.pack("<d", float("inf"))), "bad-array"),
])
def test_malformed_frames_are_rejected_with_a_code(data, code):
    assert code_of(data) == code


def test_id_is_reported_when_readable():
    data = frame({"type": "EVAL", "id": 42})
    with pytest.raises(ProtocolError) as info:
        P.decode(data)
    assert info.value.request_id == 42


def test_direction_is_enforced():
    data = frame({"type": "TRAJECTORY", "id": 1})
    assert code_of(data, allowed_types=P.REQUEST_TYPES) == "bad-type"
    assert P.decode(data, allowed_types=P.REPLY_TYPES).type == "TRAJECTORY"


def test_infinity_only_when_allowed_and_nan_never():
    inf = frame({"type": "PING", "id": 1, "arrays": [{"name": "a", "dtype": "<f8",
                                                       "shape": [1]}]},
                struct.pack("<d", -float("inf")))
    assert np.isneginf(P.decode(inf, Limits(allow_inf=True)).arrays["a"][0])
    nan = inf[:-8] + struct.pack("<d", float("nan"))
    assert code_of(nan, Limits(allow_inf=True)) == "bad-array"


def test_limits_are_enforced_exactly():
    a = np.zeros(16)  # 128 bytes
    data = P.encode(Message("PING", 1, {}, {"a": a}))
    assert P.decode(data, Limits(max_payload_bytes=128)).arrays["a"].shape == (16,)
    assert code_of(data, Limits(max_payload_bytes=127)) == "too-large"
    hlen = struct.unpack("<I", data[8:12])[0]
    assert code_of(data, Limits(max_header_bytes=hlen - 1)) == "too-large"


def test_truncated_frame_is_detected():
    data = P.encode(Message("PING", 1, {}, {"a": np.ones(3)}))
    for cut in (5, 16, len(data) - 1):
        assert code_of(data[:cut]) == "truncated"


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=200))
def test_random_bytes_never_escape_as_anything_but_protocol_error(data):
    try:
        P.decode(data)
    except ProtocolError as exc:
        assert exc.code in {"bad-magic", "bad-version", "bad-flags", "bad-header", "bad-type",
                            "bad-array", "too-large", "truncated"}


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=120), st.integers(0, 200))
def test_random_headers_after_a_valid_prefix(body, plen):
    data = frame(body, b"\0" * plen)
    try:
        m = P.decode(data)
    except ProtocolError as exc:
        assert exc.code in {"bad-header", "bad-type", "bad-array", "too-large"}
    else:
        assert m.type in P.REQUEST_TYPES | P.REPLY_TYPES
