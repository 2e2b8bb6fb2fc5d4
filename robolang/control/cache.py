"""The precompute cache: checked trajectories, content-addressed, in memory and on disk.

The key of a motion is everything that determines its trajectory (issue 4): the code that
computes it, the robot's description and the canonical request
(:func:`robolang.motion.request_to_arrays` — start state, points/poses, times, tacc, dt, IK
settings)::

    key = SHA-256( "robolang-trajectory-v2" | robolang.__version__ | code_hash()
                   | robot.fingerprint() | kind
                   | JSON(params, sorted) | for each array (sorted): name, shape, dtype, bytes )

:func:`code_hash` is the SHA-256 of the installed source files of ``robolang.motion`` (the
planners) and ``robolang.robot`` (IK, dynamics), computed once per process: a changed
planner never serves a trajectory computed by the old one.

On disk an entry is ``<dir>/<key[:2]>/<key>.npz`` (``numpy.savez`` of float64 arrays,
loaded with ``allow_pickle=False``). A write goes to a temporary file in the same
directory, is flushed and fsynced, then renamed over the final name (``os.replace``,
atomic on POSIX and Windows): a crash mid-write leaves either no entry or a complete
one, never a torn file. A file that does not load or validate is a miss (and is replaced
by the next write). A directory that cannot be written (not a directory, no permission, disk
full) is reported once through ``warn`` and the cache goes on in memory only.

A hit is only a candidate: :class:`robolang.control.precompute.Precompute` validates and
checks every trajectory it takes from here exactly as a server answer.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from collections import OrderedDict
from pathlib import Path

import numpy as np

from ..atomic import atomic_write
from ..errors import InputError
from ..motion import Trajectory, request_to_arrays

FORMAT = "robolang-trajectory-v2"
_FIELDS = ("t", "q", "qd", "qdd", "tau", "T")
#: Largest entry file read back (uncompressed bytes of its members): 1 GiB.
MAX_ENTRY_BYTES = 1 << 30
#: Packages whose source determines a trajectory (planners; IK and dynamics).
CODE_PACKAGES = ("motion", "robot")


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


class TrajectoryCache:
    """Trajectories by key: an LRU in memory, optionally backed by a directory.

    Parameters
    ----------
    directory : path or None
        Where entries persist (created on first write); None keeps them in memory only.
    max_memory : int
        Entries kept in memory (least recently used dropped first).
    max_bytes : int
        Array bytes kept in memory (128 MiB; a 10 s trajectory with poses is ~1.5 MB).
        The directory is not bounded (``clear`` empties it).
    warn : callable(text, detail), optional
        Told once when the directory cannot be written; from then on entries are kept in
        memory only (reads from the directory go on).
    """

    def __init__(self, directory=None, *, max_memory: int = 256, max_bytes: int = 128 << 20,
                 warn=None):
        self.directory = None if directory is None else Path(directory)
        self.warn = warn
        self.writable = self.directory is not None
        self.max_memory = int(max_memory)
        self.max_bytes = int(max_bytes)
        self._mem: OrderedDict[str, Trajectory] = OrderedDict()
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
        """Disk location of ``key`` (``<dir>/<key[:2]>/<key>.npz``)."""
        if self.directory is None:
            raise InputError("this cache has no directory")
        return self.directory / key[:2] / f"{key}.npz"

    def get(self, key: str, n: int | None = None) -> Trajectory | None:
        """The trajectory of ``key`` or None; counts a hit or a miss."""
        traj = self._mem.get(key)
        if traj is not None:
            self._mem.move_to_end(key)
            self.hits += 1
            return traj
        if self.directory is not None:
            traj = self._read(key, n)
            if traj is not None:
                self._remember(key, traj)
                self.hits += 1
                return traj
        self.misses += 1
        return None

    def put(self, key: str, traj: Trajectory) -> None:
        """Store a (checked) trajectory in memory and, with a directory, on disk."""
        self._remember(key, traj)
        if self.directory is not None and self.writable:
            try:
                self._write(key, traj)
            except OSError as exc:
                self.writable = False
                if self.warn is not None:
                    self.warn("cannot write the trajectory cache directory; this run caches "
                              "trajectories in memory only",
                              f"{self.directory}: {exc.strerror or exc}")

    def reject(self, key: str) -> None:
        """Undo the hit of ``key`` (its entry failed validation): count a miss and a bad
        entry instead, drop it from memory and delete its file."""
        self.hits -= 1
        self.misses += 1
        self.bad_files += 1
        old = self._mem.pop(key, None)
        if old is not None:
            self._bytes -= _nbytes(old)
        if self.directory is not None:
            try:
                self.path(key).unlink()
            except OSError:
                pass

    def clear(self) -> int:
        """Forget every entry, in memory and on disk; return the number of files removed."""
        self._mem.clear()
        self._bytes = 0
        return 0 if self.directory is None else clear_cache_dir(self.directory)

    def disk_entries(self) -> int:
        """Number of entry files in the directory (0 without one)."""
        try:
            if self.directory is None or not self.directory.is_dir():
                return 0
            return sum(1 for _ in self.directory.glob("??/*.npz"))
        except OSError:
            return 0

    # ------------------------------------------------------------------ internals
    def _remember(self, key: str, traj: Trajectory) -> None:
        old = self._mem.pop(key, None)
        if old is not None:
            self._bytes -= _nbytes(old)
        self._mem[key] = traj
        self._bytes += _nbytes(traj)
        while len(self._mem) > 1 and (len(self._mem) > self.max_memory
                                      or self._bytes > self.max_bytes):
            _, dropped = self._mem.popitem(last=False)
            self._bytes -= _nbytes(dropped)

    def _write(self, key: str, traj: Trajectory) -> None:
        final = self.path(key)
        final.parent.mkdir(parents=True, exist_ok=True)
        arrays = {"key": np.frombuffer(key.encode(), dtype=np.uint8),
                  "format": np.frombuffer(FORMAT.encode(), dtype=np.uint8)}
        for name in _FIELDS:
            v = getattr(traj, name)
            if v is not None:
                arrays[name] = np.ascontiguousarray(v, dtype="<f8")
        atomic_write(final, lambda fh: np.savez(fh, **arrays))

    def _read(self, key: str, n: int | None) -> Trajectory | None:
        path = self.path(key)
        try:
            if not path.is_file():
                return None
        except OSError:                 # e.g. a directory we may not search
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                if sum(info.file_size for info in z.zip.infolist()) > MAX_ENTRY_BYTES:
                    raise ValueError("entry larger than MAX_ENTRY_BYTES")
                if bytes(z["format"]).decode() != FORMAT or bytes(z["key"]).decode() != key:
                    raise ValueError("wrong format or key")
                a = {name: np.array(z[name], dtype=np.float64) for name in _FIELDS if name in z}
            traj = Trajectory(a["t"], a["q"], a["qd"], a["qdd"], a.get("tau"), a.get("T"))
            if n is not None and traj.q.shape[1] != n:
                raise ValueError("wrong joint count")
            if not all(np.all(np.isfinite(getattr(traj, f))) for f in _FIELDS
                       if getattr(traj, f) is not None):
                raise ValueError("non-finite values")
            return traj
        except Exception:  # any unreadable file is a miss; the next put replaces it
            self.bad_files += 1
            return None


def _nbytes(traj: Trajectory) -> int:
    return sum(getattr(traj, f).nbytes for f in _FIELDS if getattr(traj, f) is not None)


def clear_cache_dir(directory) -> int:
    """Delete every cache entry (and stray temporary file) under ``directory``.

    Only files of the cache's own layout (``??/*.npz``, ``??/.*.tmp``) are removed, and
    then the empty two-letter subdirectories. Returns the number of entries removed.
    """
    d = Path(directory)
    if not d.is_dir():
        return 0
    removed = 0
    for sub in d.iterdir():
        if not (sub.is_dir() and len(sub.name) == 2):
            continue
        for f in list(sub.glob("*.npz")) + list(sub.glob(".*.tmp")):
            try:
                f.unlink()
                removed += f.suffix == ".npz"
            except OSError:
                pass
        try:
            sub.rmdir()
        except OSError:
            pass
    return removed
