"""The viewer's copy of a run: samples appended live or loaded from a Recording.

A :class:`Timeline` is fed chunk by chunk (the Controller's ``on_samples``
observer call) from the program's thread and read by the viewer's playback
thread, so every access takes its lock. Arrays are kept as a list of chunks and
concatenated lazily.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class Samples:
    """A consistent snapshot of the run so far.

    Attributes
    ----------
    t : (M,) s;  q_ref, q : (M, n) rad (DH);  grip : (M,);  line : (M,) int
    tau : (M, n) N·m or None (only a finished Recording has it)
    """

    t: np.ndarray
    q_ref: np.ndarray
    q: np.ndarray
    grip: np.ndarray
    line: np.ndarray
    tau: np.ndarray | None = None

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def index_at(self, time: float) -> int:
        """Index of the last sample at or before ``time`` (0 before the start)."""
        if not len(self.t):
            raise InputError("the run has no samples yet")
        return max(int(np.searchsorted(self.t, time, side="right")) - 1, 0)


def _chunk(t, q_ref, q, grip, line, n: int):
    t = np.asarray(t, dtype=float).reshape(-1)
    m = t.shape[0]
    q_ref = np.asarray(q_ref, dtype=float).reshape(m, n)
    q = np.asarray(q, dtype=float).reshape(m, n)
    grip = np.broadcast_to(np.asarray(grip, dtype=float), (m,)).copy()
    line = np.broadcast_to(np.asarray(line, dtype=int), (m,)).copy()
    return t, q_ref, q, grip, line


class Timeline:
    """Thread-safe, growing store of the samples of one run of an ``n``-joint robot."""

    def __init__(self, n: int):
        self.n = int(n)
        self._lock = threading.Lock()
        self._chunks: list[tuple] = []
        self._cache: Samples | None = None
        self._tau: np.ndarray | None = None
        self.version = 0  # bumped on every change

    def append(self, t, q_ref, q, grip, line) -> None:
        """Add ``m`` samples: ``t (m,)``, ``q_ref, q (m, n)``, ``grip, line (m,)``.

        Raises :class:`~robolang.errors.InputError` for mismatched shapes.
        """
        try:
            chunk = _chunk(t, q_ref, q, grip, line, self.n)
        except ValueError as exc:
            raise InputError(f"samples do not fit a {self.n}-joint robot: {exc}") from exc
        if not chunk[0].size:
            return
        with self._lock:
            self._chunks.append(chunk)
            self._cache = None
            self.version += 1

    def replace(self, t, q_ref, q, grip, line, tau=None) -> None:
        """Replace everything by a whole run (a Recording's arrays)."""
        chunk = _chunk(t, q_ref, q, grip, line, self.n)
        with self._lock:
            self._chunks = [chunk]
            self._tau = None if tau is None else np.asarray(tau, dtype=float).reshape(-1, self.n)
            self._cache = None
            self.version += 1

    def snapshot(self) -> Samples:
        """All samples so far as one :class:`Samples` (cached until the next change)."""
        with self._lock:
            if self._cache is not None:
                return self._cache
            chunks, tau, version = list(self._chunks), self._tau, self.version
        # concatenate outside the lock: the program's thread may append meanwhile
        if chunks:
            cols = [np.concatenate(c) for c in zip(*chunks)]
        else:
            cols = [np.zeros(0), np.zeros((0, self.n)), np.zeros((0, self.n)),
                    np.zeros(0), np.zeros(0, dtype=int)]
        snap = Samples(*cols, tau=tau if tau is not None and len(tau) == len(cols[0]) else None)
        with self._lock:
            if self.version == version:
                self._chunks = [tuple(cols)] if chunks else []
                self._cache = snap
        return snap


def decimate(x: np.ndarray, max_points: int) -> np.ndarray:
    """Indices ``(k,)`` of at most ``max_points`` evenly spread samples of ``x`` (first and last kept)."""
    m = len(x)
    if m <= max_points:
        return np.arange(m)
    return np.unique(np.linspace(0, m - 1, max_points).round().astype(int))
