"""Fixtures: a real compute-server process and raw-socket helpers."""

import socket
import struct
import time

import pytest

from robolang.server import start_local_server
from robolang.server import protocol as P


@pytest.fixture(scope="module")
def server():
    """A compute server in its own process on a free loopback port (short frame timeout;
    16 connections per address, since every test client comes from 127.0.0.1)."""
    proc, host, port = start_local_server(timeout=30, args=(
        "--frame-timeout", "0.5", "--max-request-mib", "1", "--max-connections-per-peer", "16"))
    yield proc
    assert proc.stop() == 0  # a clean stop


_open_sockets = []


@pytest.fixture(autouse=True)
def _close_raw_sockets():
    """Close every socket a test opened with :func:`connect`."""
    yield
    while _open_sockets:
        _open_sockets.pop().close()


def connect(server, timeout=5.0) -> socket.socket:
    """A raw TCP connection to ``server`` (closed after the test)."""
    s = socket.create_connection((server.host, server.port), timeout=timeout)
    s.settimeout(timeout)
    _open_sockets.append(s)
    return s


def read_frames(sock, timeout=5.0, limit=1 << 20):
    """Read until the peer closes; return (decoded replies, closed?)."""
    deadline = time.monotonic() + timeout
    data = bytearray()
    closed = False
    while time.monotonic() < deadline and len(data) < limit:
        sock.settimeout(max(deadline - time.monotonic(), 0.01))
        try:
            chunk = sock.recv(65536)
        except socket.timeout:
            break
        except ConnectionResetError:
            closed = True
            break
        if not chunk:
            closed = True
            break
        data += chunk
    return split_frames(bytes(data)), closed


def read_one(sock, timeout=5.0) -> P.Message:
    """Read exactly one reply frame."""
    sock.settimeout(timeout)
    prefix = recv_exactly(sock, P.PREFIX_SIZE)
    _, _, _, hlen, plen = struct.unpack("<4sHHII", prefix)
    body = recv_exactly(sock, hlen + plen)
    return P.decode(prefix + body, P.Limits(max_payload_bytes=64 * P.MIB),
                    allowed_types=P.REPLY_TYPES)


def recv_exactly(sock, n):
    buf = b""
    while len(buf) < n:
        chunk = sock.recv(n - len(buf))
        if not chunk:
            raise EOFError(f"closed after {len(buf)} of {n} bytes")
        buf += chunk
    return buf


def split_frames(data: bytes):
    out = []
    while data:
        _, _, _, hlen, plen = struct.unpack("<4sHHII", data[:16])
        size = 16 + hlen + plen
        out.append(P.decode(data[:size], allowed_types=P.REPLY_TYPES))
        data = data[size:]
    return out
