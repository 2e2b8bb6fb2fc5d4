"""The precompute cache: checked trajectories, content-addressed, in memory and on disk.

The key of a motion is everything that determines its trajectory (docs/control.md): the
code that computes it, the robot's description and the canonical request
(:func:`robolang.motion.request_to_arrays` — start state, points/poses, times, tacc, dt, IK
settings)::

    key = SHA-256( "robolang-trajectory-v3" | robolang.__version__ | code_hash()
                   | robot.fingerprint() | kind
                   | JSON(params, sorted) | for each array (sorted): name, shape, dtype, bytes )

:func:`code_hash` is the SHA-256 of the installed source files of ``robolang.motion`` (the
planners) and ``robolang.robot`` (IK, dynamics), computed once per process: a changed
planner never serves a trajectory computed by the old one.

On disk an entry is ``<dir>/<key[:2]>/<key>.traj`` in the cache's own format
(:func:`encode_entry`): a 32-byte prefix (:data:`MAGIC`, the XXH3-64 digest of everything
after it, the header length), a JSON header (format, key, the check's verdict, the scene
verdicts, array names, shapes and offsets) and the raw little-endian float64 arrays. The
digest covers the header length, the header and every array; a file whose magic, digest,
header or shapes do not match, or with a value that is not finite, is refused
(:func:`read_entry` reads, hashes and tests the file in one pass). Nothing is unpickled. A
write goes through :func:`robolang.atomic.atomic_write` (an unnamed temporary file, named
only once complete): a crash or kill mid-write leaves either no entry or a complete one,
and no temporary file. The controller's cache writes on a background thread
(``background=True``): the motion does not wait for the fsync; a lookup in the same cache
sees a pending entry; :meth:`TrajectoryCache.flush` and the process's exit wait for the
writes (at most :data:`EXIT_FLUSH_S`, then they are abandoned: an unnamed file leaves
nothing). A directory that cannot be written (not a directory, no permission, disk full)
is reported once through ``warn`` and the cache goes on in memory only.

In memory an entry's arrays are read-only views of one buffer nothing else holds (the
entry's encoding, or the file as read): nothing can change a cached trajectory after it
was stored or verified.

A hit is a candidate: :class:`robolang.control.precompute.Precompute` decides what it
re-derives (docs/control.md, "What the cache guarantees").
"""

from __future__ import annotations

import atexit
import functools
import hashlib
import json
import math
import os
import re
import stat
import threading
import time
import weakref
from collections import OrderedDict
from pathlib import Path

import numpy as np

from ..atomic import atomic_write
from ..errors import InputError
from ..motion import Trajectory, request_to_arrays

FORMAT = "robolang-trajectory-v3"
#: The format of an entry file (its header's ``format``).
ENTRY_FORMAT = "robolang-cache-entry-v4"
#: First 16 bytes of every entry file the cache writes.
MAGIC = b"robolang-cache\x00\x04"
#: First 16 bytes of an entry of the previous format (a CRC-32 instead of XXH3): read
#: never (its key is of the previous key format), removed by :func:`clear_cache_dir`.
OLD_MAGIC = b"robolang-cache\x00\x03"
#: Prefix: MAGIC, the XXH3-64 digest (u64 LE) of everything after it (the header length,
#: the header and the arrays), the header length (u64 LE).
PREFIX = 32
#: File name suffix of an entry.
SUFFIX = ".traj"
#: Largest header, bytes.
MAX_HEADER_BYTES = 1 << 16
#: The previous format (``numpy.savez`` with ``key`` and ``format`` members): read never,
#: removed by :func:`clear_cache_dir`.
OLD_FORMAT = "robolang-trajectory-v2"
_FIELDS = ("t", "q", "qd", "qdd", "tau", "T")
_KEY = re.compile(r"[0-9a-f]{64}")
#: Temporary files an older robolang left in an entry directory (``.<key>.npz.XXXX.tmp``).
_STRAY_TMP = re.compile(r"\.[0-9a-f]{64}\.(npz|traj)\.[^/]*\.tmp")
#: Largest entry file read back (uncompressed bytes of its members): 1 GiB.
MAX_ENTRY_BYTES = 1 << 30
#: Packages whose source determines a trajectory (planners; IK and dynamics).
CODE_PACKAGES = ("motion", "robot")
#: Longest wait for the background writes still pending when the process exits, s; after
#: it they are abandoned (an unnamed temporary file vanishes with the process).
EXIT_FLUSH_S = 10.0
#: Longest wait of :meth:`TrajectoryCache.flush` (close, clear, counting entries), s.
FLUSH_S = 10.0


@functools.lru_cache(maxsize=1)
def code_hash() -> str:
    """SHA-256 (hex) of the installed source of :data:`CODE_PACKAGES`, once per process.

    Every ``*.py`` file below each package directory, in sorted relative-path order, enters
    as ``package/relative/path``, its length and its bytes.
    """
    root = Path(__file__).resolve().parent.parent          # the robolang package
    h = hashlib.sha256()
    for pkg in CODE_PACKAGES:
        base = root / pkg
        for f in sorted(base.rglob("*.py")):
            data = f.read_bytes()
            h.update(f"{pkg}/{f.relative_to(base).as_posix()}".encode())
            h.update(len(data).to_bytes(8, "little"))
            h.update(data)
    return h.hexdigest()


@functools.lru_cache(maxsize=1)
def check_hash() -> str:
    """SHA-256 (hex) of what decides a check's verdict: :func:`code_hash` (the check lives in
    ``robolang.motion``) and the controller's validation (``control/precompute.py``)."""
    src = (Path(__file__).resolve().parent / "precompute.py").read_bytes()
    return hashlib.sha256(code_hash().encode() + src).hexdigest()


@functools.lru_cache(maxsize=1)
def scene_check_hash() -> str:
    """SHA-256 (hex) of what decides a collision check's verdict: :func:`code_hash` (the
    robot's shapes live in ``robolang.robot``), every ``*.py`` of ``robolang.scene`` (the
    collision models and the check) and ``control/cell.py`` (the cell)."""
    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256(code_hash().encode())
    for f in sorted((root / "scene").rglob("*.py")) + [root / "control" / "cell.py"]:
        data = f.read_bytes()
        h.update(f.relative_to(root).as_posix().encode())
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()


def cache_key(robot, request, *, fingerprint: str | None = None) -> str:
    """The content address (64 hex digits) of ``request`` on ``robot`` (see module notes)."""
    from .. import __version__
    kind, params, arrays = request_to_arrays(request)
    h = hashlib.sha256(FORMAT.encode())
    h.update(__version__.encode())
    h.update(code_hash().encode())
    h.update((fingerprint or robot.fingerprint()).encode())
    h.update(kind.encode())
    h.update(json.dumps({k: repr(float(v)) for k, v in params.items()},
                        sort_keys=True).encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name], dtype="<f8")
        h.update(name.encode())
        h.update(np.asarray(a.shape, dtype="<i8").tobytes())
        h.update(a.tobytes())
    return h.hexdigest()


def default_cache_dir() -> Path:
    """The per-user cache directory for trajectories (:mod:`robolang.dirs`)."""
    from ..dirs import trajectory_cache_dir
    return trajectory_cache_dir()


class CacheEntryError(Exception):
    """An entry file the cache refuses (internal: a miss with a reason). ``ours``: the file
    carries the cache's header (so the cache may delete it)."""

    def __init__(self, message: str, *, ours: bool = True):
        super().__init__(message)
        self.ours = ours


def _digest(*parts) -> int:
    """XXH3-64 of the concatenation of ``parts`` (buffers): the entry's digest
    (docs/control.md, "Precompute and the cache")."""
    import xxhash
    if len(parts) == 1:
        return xxhash.xxh3_64_intdigest(parts[0])
    h = xxhash.xxh3_64()
    for p in parts:
        h.update(p)
    return h.intdigest()


#: Most scene verdicts one entry keeps (the latest; docs/control.md).
MAX_SCENES = 16


def _header(key: str, verdict: str | None, scenes, arrays) -> bytes:
    """An entry's JSON header, padded so that the arrays after it are 8-byte aligned."""
    header = json.dumps({"format": ENTRY_FORMAT, "key": key, "verdict": verdict,
                         "scenes": list(scenes), "arrays": arrays},
                        separators=(",", ":")).encode()
    return header + b" " * (-(PREFIX + len(header)) % 8)


def _parts(header: bytes, body) -> list:
    """The pieces of an entry file, in order: magic, digest, header length, header, arrays."""
    hlen = len(header).to_bytes(8, "little")
    digest = _digest(hlen, header, *body).to_bytes(8, "little")
    return [MAGIC, digest, hlen, header, *body]


def encode_entry(key: str, traj: Trajectory, verdict: str | None, scenes=()) -> bytes:
    """The file content of an entry: prefix, JSON header, float64 arrays (module notes).

    The arrays are copied once, straight into the entry (no intermediate ``tobytes``).

    Parameters
    ----------
    key : str
        The entry's content address (64 hex digits).
    traj : Trajectory
    verdict : str or None
        The check's verdict key (:meth:`Precompute.verdict_key
        <robolang.control.precompute.Precompute.verdict_key>`) under which ``traj`` passed,
        or None (not checked).
    scenes : sequence of str
        Scene verdicts: keys of the cells whose collision check ``traj`` passed
        (:meth:`robolang.control.cell.Cell.verdict_key`).
    """
    arrays, offset = [], 0
    blobs = []
    for name in _FIELDS:
        v = getattr(traj, name)
        if v is None:
            continue
        a = np.ascontiguousarray(v, dtype="<f8")
        arrays.append([name, list(a.shape), offset])
        blobs.append(memoryview(a).cast("B"))
        offset += a.nbytes
    return b"".join(_parts(_header(key, verdict, scenes, arrays), blobs))


def decode_entry(data: bytes, key: str | None = None, *,
                 check_digest: bool = True) -> tuple[str, Trajectory, str | None]:
    """``(key, trajectory, verdict)`` of an entry's bytes; the arrays are read-only views of
    ``data``. ``check_digest=False`` only for bytes :func:`encode_entry` just made.

    Raises
    ------
    CacheEntryError
        Not an entry (magic), a digest that does not match, a bad header, shapes that do not
        fit, another key than ``key``.
    """
    k, traj, verdict, _, _ = _decode(data, key, check_digest)
    return k, traj, verdict


def _decode(data: bytes, key: str | None, check_digest: bool):
    """:func:`decode_entry` and also the scene verdicts (tuple of str) and the header's
    array list."""
    if len(data) < PREFIX or data[:16] != MAGIC:
        raise CacheEntryError("not a robolang cache entry")
    view = memoryview(data)
    if check_digest and _digest(view[24:]) != int.from_bytes(data[16:24], "little"):
        raise CacheEntryError("its digest does not match its content (a changed or damaged "
                              "file)")
    hlen = int.from_bytes(data[24:32], "little")
    if hlen > min(MAX_HEADER_BYTES, len(data) - PREFIX):
        raise CacheEntryError("bad header length")
    try:
        h = json.loads(bytes(view[PREFIX:PREFIX + hlen]))
        if h["format"] != ENTRY_FORMAT or not isinstance(h["key"], str):
            raise CacheEntryError("unknown entry format")
        verdict = h["verdict"]
        if verdict is not None and not isinstance(verdict, str):
            raise CacheEntryError("bad verdict")
        scenes = h["scenes"]
        if (not isinstance(scenes, list) or len(scenes) > MAX_SCENES
                or not all(isinstance(v, str) for v in scenes)):
            raise CacheEntryError("bad scene verdicts")
        base = PREFIX + hlen
        a = {}
        for name, shape, off in h["arrays"]:
            if name not in _FIELDS or name in a:
                raise CacheEntryError(f"unknown array {name!r}")
            shape = tuple(int(d) for d in shape)
            off = int(off)
            # Python integers: a crafted 2**64 cannot overflow the size test
            count = math.prod(shape)
            if any(d < 0 for d in shape) or off < 0 or base + off + 8 * count > len(data):
                raise CacheEntryError(f"array {name!r} outside the file")
            a[name] = np.frombuffer(data, dtype="<f8", count=count,
                                    offset=base + int(off)).reshape(shape)
    except (KeyError, TypeError, ValueError, OverflowError) as exc:
        raise CacheEntryError(f"bad header ({exc})") from None
    if key is not None and h["key"] != key:
        raise CacheEntryError("it is stored under another key")
    if not {"t", "q", "qd", "qdd"} <= a.keys():
        raise CacheEntryError("arrays missing")
    try:
        traj = Trajectory(a["t"], a["q"], a["qd"], a["qdd"], a.get("tau"), a.get("T"))
    except InputError as exc:
        raise CacheEntryError(str(exc)) from None
    if traj.t.ndim != 1:
        raise CacheEntryError("bad time array")
    return h["key"], traj, verdict, tuple(scenes), (h["arrays"], view[base:])


def read_entry_file(path) -> bytes:
    """The bytes of a regular file of at most :data:`MAX_ENTRY_BYTES`, opened without
    following a symbolic link and without blocking on a FIFO.

    Raises
    ------
    OSError
        Missing, a link, a FIFO or device, too large, unreadable.
    """
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    fd = os.open(path, flags)
    with os.fdopen(fd, "rb", buffering=0) as fh:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise OSError(f"{path}: not a regular file")
        if st.st_size > MAX_ENTRY_BYTES:
            raise OSError(f"{path}: larger than {MAX_ENTRY_BYTES} bytes")
        data = fh.read(st.st_size + 1)
    if len(data) > st.st_size:
        raise OSError(f"{path}: grew while read")
    return data


#: Bytes read at a time by :func:`read_entry`: each piece is hashed and tested while it is
#: in the CPU cache (one pass over the entry's memory instead of three).
READ_CHUNK = 512 * 1024


def read_entry(path) -> memoryview:
    """An entry file's bytes, its digest verified and every float after its header finite.

    Opened as :func:`read_entry_file` opens it (no symbolic link, no FIFO, at most
    :data:`MAX_ENTRY_BYTES`); read in pieces of :data:`READ_CHUNK` into one buffer, each
    piece fed to the XXH3-64 digest and summed (``np.einsum("i->")``, one SIMD pass; a NaN
    or an infinity makes the sum non-finite, as does an overflow of finite values beyond
    1.8e308 — a miss, never a pass) while it is in the CPU cache. Returns a read-only view
    of a buffer nothing else holds (decoded arrays are views of it and cannot be written).

    Raises
    ------
    OSError
        Missing, a link, a FIFO or device, too large, unreadable, grew while read.
    CacheEntryError
        Not an entry (magic), a digest that does not match, a non-finite value.
    """
    import xxhash
    flags = os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
    fd = os.open(path, flags)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise OSError(f"{path}: not a regular file")
        size = st.st_size
        if size > MAX_ENTRY_BYTES:
            raise OSError(f"{path}: larger than {MAX_ENTRY_BYTES} bytes")
        raw = np.empty(size, dtype=np.uint8)        # not zeroed: every byte is read into
        mv = memoryview(raw)
        done = 0
        while done < min(size, PREFIX):
            got = os.readv(fd, [mv[done:min(size, READ_CHUNK)]])
            if got == 0:
                break
            done += got
        if done < PREFIX or mv[:16] != MAGIC:
            raise CacheEntryError("not a robolang cache entry",
                                  ours=done >= 16 and mv[:16] == OLD_MAGIC)
        base = PREFIX + int.from_bytes(mv[24:32], "little")
        floats = raw[base:base + max(0, size - base) // 8 * 8].view("<f8") \
            if base < size else raw[:0].view("<f8")
        h = xxhash.xxh3_64()
        h.update(mv[24:done])
        total, summed = 0.0, 0
        with np.errstate(over="ignore", invalid="ignore"):
            while True:
                upto = max(0, (done - base) // 8)
                if upto > summed:   # einsum's sum: ≈ 1.6× np.add.reduce's (no pairwise)
                    total += float(np.einsum("i->", floats[summed:upto]))
                    summed = upto
                if done >= size:
                    break
                got = os.readv(fd, [mv[done:done + READ_CHUNK]])
                if got == 0:
                    raise OSError(f"{path}: shorter than its size")
                h.update(mv[done:done + got])
                done += got
        if os.read(fd, 1):
            raise OSError(f"{path}: grew while read")
    finally:
        os.close(fd)
    if h.intdigest() != int.from_bytes(mv[16:24], "little"):
        raise CacheEntryError("its digest does not match its content (a changed or damaged "
                              "file)")
    if not math.isfinite(total):
        raise CacheEntryError("it has non-finite values")
    raw.flags.writeable = False
    return memoryview(raw)


class _Writer:
    """Writes entries to disk on one background thread, in the order they were stored.

    ``write(path, parts)`` does the write (an atomic write: fsync, then a rename). The thread
    runs while writes are queued and ends when the queue is empty; it is a daemon thread,
    so it never holds the process open — the process waits for it at exit instead
    (:func:`_flush_at_exit`, at most :data:`EXIT_FLUSH_S`). After the first failure
    (``error``) later writes are dropped.
    """

    def __init__(self, write):
        self._write = write
        self._cond = threading.Condition()
        self._queue: OrderedDict[str, tuple[Path, list]] = OrderedDict()
        self._busy: tuple[str, list] | None = None      # the write in progress
        self._thread: threading.Thread | None = None
        self.error: OSError | None = None

    def submit(self, key: str, path: Path, parts: list) -> None:
        """Queue the file of ``key`` (``parts``: buffers written in order); a write of the
        same key still queued is replaced."""
        with self._cond:
            if self.error is not None:
                return
            self._queue[key] = (path, parts)
            self._queue.move_to_end(key)
            if self._thread is None:
                self._thread = threading.Thread(target=self._run, daemon=True,
                                                name="robolang-cache-writer")
                self._thread.start()
        _writers.add(self)

    def pending(self, key: str) -> list | None:
        """The parts of a write of ``key`` not yet on disk, or None."""
        with self._cond:
            item = self._queue.get(key)
            if item is not None:
                return item[1]
            if self._busy is not None and self._busy[0] == key:
                return self._busy[1]
        return None

    def cancel(self, key: str, timeout: float = FLUSH_S) -> None:
        """Drop a queued write of ``key``; wait (at most ``timeout``) for one in progress."""
        end = time.monotonic() + timeout
        with self._cond:
            self._queue.pop(key, None)
            while self._busy is not None and self._busy[0] == key:
                left = end - time.monotonic()
                if left <= 0 or not self._cond.wait(left):
                    break

    def flush(self, timeout: float = FLUSH_S) -> bool:
        """Wait until every queued write is done (at most ``timeout``); True if it is."""
        end = time.monotonic() + timeout
        with self._cond:
            while self._queue or self._busy is not None:
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
        return True

    def _run(self) -> None:
        while True:
            with self._cond:
                if not self._queue or self.error is not None:
                    self._queue.clear()
                    self._thread = None
                    self._cond.notify_all()
                    return
                key, (path, data) = self._queue.popitem(last=False)
                self._busy = (key, data)
            err = None
            try:
                self._write(path, data)
            except OSError as exc:
                err = exc
            except Exception as exc:  # pragma: no cover - a bug: stop writing, say why
                err = OSError(f"{type(exc).__name__}: {exc}")
            with self._cond:
                self._busy = None
                if err is not None and self.error is None:
                    self.error = err
                self._cond.notify_all()


#: Writers with work, waited for at exit (the registry of the exit hook, as
#: robolang.server.process keeps its server processes).
_writers: "weakref.WeakSet[_Writer]" = weakref.WeakSet()


@atexit.register
def _flush_at_exit() -> None:
    """Wait for the pending writes of every writer, at most :data:`EXIT_FLUSH_S` in all
    (``robolang``'s commands run the exit handlers before they end the process)."""
    end = time.monotonic() + EXIT_FLUSH_S
    for w in list(_writers):
        w.flush(max(0.0, end - time.monotonic()))


class TrajectoryCache:
    """Trajectories by key: an LRU in memory, optionally backed by a directory.

    Parameters
    ----------
    directory : path or None
        Where entries persist (created on first write); None keeps them in memory only.
    max_memory : int
        Entries kept in memory (least recently used dropped first).
    max_bytes : int
        Array bytes kept in memory (128 MiB; a 10 s trajectory with poses is ~3 MB).
        The directory is not bounded (``clear`` empties it).
    warn : callable(text, detail), optional
        Told once when the directory cannot be written; from then on entries are kept in
        memory only (reads from the directory go on).
    background : bool
        Write entries to the directory on a background thread (the controller's cache): a
        :meth:`put` returns once the entry is in memory, and the file (fsync, atomic
        rename) follows without holding up the motion. Until it is on disk a lookup in
        this cache answers from the pending write; :meth:`flush` (and :meth:`close`) wait
        for the writes, and so does the process at exit (at most :data:`EXIT_FLUSH_S`). A
        write that fails there is reported through ``warn`` at the next call of this
        cache. False writes in :meth:`put` itself.

    Attributes
    ----------
    hits, misses : int
        Lookups answered / not answered.
    bad_files : int
        Entries refused (a file that does not decode or verify, or an entry that the
        caller rejected).
    """

    def __init__(self, directory=None, *, max_memory: int = 256, max_bytes: int = 128 << 20,
                 warn=None, background: bool = False):
        self.directory = None if directory is None else Path(directory)
        self._writer = (_Writer(_write_file)
                        if background and self.directory is not None else None)
        self.warn = warn
        self.writable = self.directory is not None
        self.max_memory = int(max_memory)
        self.max_bytes = int(max_bytes)
        self._mem: OrderedDict[str, _Entry] = OrderedDict()
        self._bytes = 0
        self.hits = 0
        self.misses = 0
        self.bad_files = 0

    def __len__(self) -> int:
        return len(self._mem)

    def __contains__(self, key: str) -> bool:
        if key in self._mem:
            return True
        try:
            return self.directory is not None and self.path(key).is_file()
        except OSError:
            return False

    def path(self, key: str) -> Path:
        """Disk location of ``key`` (``<dir>/<key[:2]>/<key>.traj``)."""
        if self.directory is None:
            raise InputError("this cache has no directory")
        return self.directory / key[:2] / f"{key}{SUFFIX}"

    def lookup(self, key: str, n: int | None = None):
        """The entry of ``key``: ``(trajectory, verdict, origin)`` with ``origin`` ``"memory"``
        or ``"disk"`` (just read, its digest verified, every value finite, decoded: the
        caller verifies what it re-derives), or
        ``(None, None, reason)`` for a file that was refused (a miss; counted as a bad file
        and deleted when it carries the cache's header), or None for no entry. Counts a hit
        or a miss."""
        self._poll()
        e = self._mem.get(key)
        if e is not None:
            self._mem.move_to_end(key)
            self.hits += 1
            return e.traj, e.verdict, "memory"
        pending = None if self._writer is None else self._writer.pending(key)
        if pending is not None:             # this cache's own bytes, on their way to disk
            e = self._remember(key, b"".join(pending), check_digest=False)
            self.hits += 1
            return e.traj, e.verdict, "memory"
        if self.directory is not None:
            try:
                data = read_entry(self.path(key))
                e = self._remember(key, data, check_digest=False, n=n)
            except OSError:
                pass
            except CacheEntryError as exc:
                self.misses += 1
                self.bad_files += 1
                if exc.ours:
                    self._unlink(key)
                return None, None, str(exc)
            else:
                self.hits += 1
                return e.traj, e.verdict, "disk"
        self.misses += 1
        return None

    def get(self, key: str, n: int | None = None) -> Trajectory | None:
        """The trajectory of ``key`` or None (see :meth:`lookup`)."""
        found = self.lookup(key, n)
        return None if found is None else found[0]

    def scenes(self, key: str) -> tuple:
        """The scene verdicts stored with the entry of ``key`` in memory (after a
        :meth:`lookup`), else ``()``."""
        e = self._mem.get(key)
        return () if e is None else e.scenes

    def put(self, key: str, traj: Trajectory, verdict: str | None = None) -> Trajectory:
        """Store a trajectory (that passed the check of ``verdict``) in memory and, with a
        directory, on disk; returns the stored (read-only) trajectory."""
        e = self._remember(key, encode_entry(key, traj, verdict), check_digest=False)
        self._store(key, e.parts)
        return e.traj

    def add_scene(self, key: str, scene: str) -> None:
        """Record that the entry of ``key`` (in memory) passed the collision check of the
        cell ``scene`` (:meth:`robolang.control.cell.Cell.verdict_key`): kept with the
        entry, the latest :data:`MAX_SCENES`, and written to its file (the arrays as they
        are, a new header and digest)."""
        e = self._mem.get(key)
        if e is None or scene in e.scenes:
            return
        e.scenes = (e.scenes + (scene,))[-MAX_SCENES:]
        e.parts = _parts(_header(key, e.verdict, e.scenes, e.arrays), [e.body])
        self._store(key, e.parts)

    def flush(self, timeout: float = FLUSH_S) -> bool:
        """Wait (at most ``timeout`` s) until the background writes are on disk; report a
        failed one through ``warn``. True when nothing is pending."""
        done = True if self._writer is None else self._writer.flush(timeout)
        self._poll()
        return done

    def close(self) -> None:
        """Wait for the background writes (:meth:`flush`)."""
        self.flush()

    def reject(self, key: str) -> None:
        """Undo the hit of ``key`` (its entry failed verification): count a miss and a bad
        entry instead, drop it from memory and delete its file."""
        self.hits -= 1
        self.misses += 1
        self.bad_files += 1
        self._forget(key)
        if self._writer is not None:
            self._writer.cancel(key)
        self._unlink(key)

    def clear(self) -> int:
        """Forget every entry, in memory and on disk; return the number of files removed."""
        self.flush()
        self._mem.clear()
        self._bytes = 0
        return 0 if self.directory is None else clear_cache_dir(self.directory)

    def disk_entries(self) -> int:
        """Number of entry files in the directory (0 without one): files named by a key
        that carry the cache's header (digests are verified when an entry is read)."""
        if self.directory is None:
            return 0
        self.flush()
        return scan_cache_dir(self.directory, verify=False)["entries"]

    # ------------------------------------------------------------------ internals
    def _store(self, key: str, parts: list) -> None:
        """Write an entry's file (in the background, or here)."""
        self._poll()
        if self.directory is None or not self.writable:
            return
        try:
            final = self.path(key)
            # here, not in the background: a directory that cannot be made is told at once,
            # in the order of the run's messages
            final.parent.mkdir(parents=True, exist_ok=True)
            if self._writer is not None:
                self._writer.submit(key, final, parts)
            else:
                _write_file(final, parts)
        except OSError as exc:
            self._unwritable(exc)

    def _forget(self, key: str) -> None:
        old = self._mem.pop(key, None)
        if old is not None:
            self._bytes -= old.nbytes

    def _unlink(self, key: str) -> None:
        if self.directory is not None:
            try:
                self.path(key).unlink()
            except OSError:
                pass

    def _remember(self, key: str, data: bytes, *, check_digest: bool,
                  n: int | None = None) -> "_Entry":
        """Decode ``data`` (an entry's bytes) and keep it in memory as the entry of
        ``key``; LRU eviction beyond the bounds.

        Raises
        ------
        CacheEntryError
            (Only with ``check_digest``, or ``n`` joints the entry does not have.)
        """
        _, traj, verdict, scenes, (arrays, body) = _decode(data, key, check_digest)
        if n is not None and (traj.q.ndim != 2 or traj.q.shape[1] != n):
            raise CacheEntryError(f"it has {traj.q.shape[-1]} joints, the robot {n}")
        e = _Entry(traj, verdict, scenes, arrays, body, [data], len(data))
        self._forget(key)
        self._mem[key] = e
        self._bytes += e.nbytes
        while len(self._mem) > 1 and (len(self._mem) > self.max_memory
                                      or self._bytes > self.max_bytes):
            _, dropped = self._mem.popitem(last=False)
            self._bytes -= dropped.nbytes
        return e

    def _poll(self) -> None:
        """Report a background write that failed (once; the cache goes on in memory)."""
        w = self._writer
        if w is not None and w.error is not None and self.writable:
            self._unwritable(w.error)

    def _unwritable(self, exc: OSError) -> None:
        self.writable = False
        if self.warn is not None:
            self.warn("cannot write the trajectory cache directory; this run caches "
                      "trajectories in memory only",
                      f"{self.directory}: {exc.strerror or exc}")


def _write_file(final: Path, parts: list) -> None:
    """Write an entry's file atomically (``parts``: its buffers, in order); a link at its
    name is replaced, never followed."""
    def write(fh):
        for p in parts:
            fh.write(p)
    atomic_write(final, write, follow_symlinks=False)


class _Entry:
    """An entry in memory: its trajectory (read-only views of the entry's bytes), verdict,
    scene verdicts, the header's array list and the bytes of the arrays (``body``), and the
    pieces of its file (``parts``: the entry's bytes, or a new header and the same body)."""

    __slots__ = ("traj", "verdict", "scenes", "arrays", "body", "parts", "nbytes")

    def __init__(self, traj, verdict, scenes, arrays, body, parts, nbytes):
        self.traj, self.verdict, self.scenes = traj, verdict, scenes
        self.arrays, self.body, self.parts, self.nbytes = arrays, body, parts, nbytes


def _classify(f: Path, verify: bool = True) -> str:
    """``"entry"`` (a valid entry under its own name), ``"damaged"`` (the cache's header,
    but it does not decode or verify), ``"old"`` (an entry of :data:`OLD_FORMAT`),
    ``"temp"`` (a temporary file an older robolang left) or ``"other"`` (not the cache's:
    never touched)."""
    name = f.name
    if _STRAY_TMP.fullmatch(name):
        return "temp"
    stem, dot, ext = name.partition(".")
    if not _KEY.fullmatch(stem) or f.parent.name != stem[:2] or dot + ext not in (SUFFIX,
                                                                                  ".npz"):
        return "other"
    if not verify and ext != "npz":
        try:
            with open(f, "rb") as fh:
                head = fh.read(16)
            return "entry" if head == MAGIC else "old" if head == OLD_MAGIC else "other"
        except OSError:
            return "other"
    try:
        data = read_entry_file(f)
    except OSError:
        return "other"
    if ext == "npz":
        try:
            import io
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                ok = ("format" in z.files and bytes(z["format"]).decode() == OLD_FORMAT
                      and bytes(z["key"]).decode() == stem)
        except Exception:  # not an npz of ours (a user's file): left alone
            ok = False
        return "old" if ok else "other"
    if data[:16] == OLD_MAGIC:
        return "old"
    if data[:16] != MAGIC:
        return "other"
    try:
        decode_entry(data, stem)
    except CacheEntryError:
        return "damaged"
    return "entry"


def _cache_files(directory: Path):
    """``(file, size)`` of every regular file in a two-letter subdirectory (no links)."""
    try:
        subs = [s for s in directory.iterdir()
                if len(s.name) == 2 and s.is_dir() and not s.is_symlink()]
    except OSError:
        return
    for sub in sorted(subs):
        try:
            files = sorted(sub.iterdir())
        except OSError:
            continue
        for f in files:
            try:
                st = f.lstat()
            except OSError:
                continue
            if stat.S_ISREG(st.st_mode):
                yield f, st.st_size


def scan_cache_dir(directory, *, verify: bool = True) -> dict:
    """What a cache directory holds: ``entries`` / ``entry_bytes`` (valid entries),
    ``damaged`` (the cache's files that do not verify), ``old`` (entries of the previous
    format), ``temp`` (stray temporary files), ``other`` / ``other_bytes`` (files that are
    not the cache's, left alone). ``verify`` reads every entry and checks its digest;
    without it an entry is a file named by a key that starts with :data:`MAGIC`."""
    out = dict(entries=0, entry_bytes=0, damaged=0, old=0, temp=0, other=0, other_bytes=0)
    d = Path(directory)
    try:
        if not d.is_dir():
            return out
    except OSError:
        return out
    for f, size in _cache_files(d):
        kind = _classify(f, verify)
        if kind == "entry":
            out["entries"] += 1
            out["entry_bytes"] += size
        elif kind == "other":
            out["other"] += 1
            out["other_bytes"] += size
        else:
            out[kind] += 1
    return out


def clear_cache_dir(directory) -> int:
    """Delete the cache's files under ``directory``; return the number of entries removed.

    Only files the cache wrote and that carry its header are removed: valid and damaged
    entries (:data:`MAGIC` under their key's name), entries of :data:`OLD_FORMAT` (their
    ``format`` and ``key`` members), the cache's stray temporary files; then the emptied
    two-letter subdirectories. Anything else — a user's ``--save d/ab/myrun.npz``, a file
    named like an entry that is not one, a symbolic link — stays.
    """
    d = Path(directory)
    if not d.is_dir():
        return 0
    removed = 0
    subs = set()
    for f, _ in list(_cache_files(d)):
        kind = _classify(f)
        if kind == "other":
            continue
        try:
            f.unlink()
            removed += kind != "temp"
            subs.add(f.parent)
        except OSError:
            pass
    for sub in subs:
        try:
            sub.rmdir()
        except OSError:
            pass
    return removed
