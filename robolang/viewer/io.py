"""Digital I/O in the viewer: the 16 outputs and 16 inputs at the shown time, and inputs set
from the browser in a live session.

A run records every change of a signal as an event (docs/language.md, *I/O*;
robolang/control/controller.py): kind ``"output"`` with text ``DOUT n = v`` (a DOUT
statement) and kind ``"input"`` with text ``input n = v`` (the ``--inputs`` schedule, SETDI,
the viewer). The events are not recorded in time order (a scheduled input is recorded when
the program next looks at the inputs, with its own time), so :class:`IOTimeline` sorts them
by time once per change of the event list and keeps the state after each change: the state
at a time is one binary search (docs/viewer.md, *I/O*).
"""

from __future__ import annotations

import collections
import contextlib
import re
import threading

import numpy as np

from ..errors import RobolangError

#: digital channels 1 … CHANNELS (the language's DOUT, DIN, WAITDI)
CHANNELS = 16
_TEXT = {"output": re.compile(r"^DOUT (\d+) = ([01])$"),
         "input": re.compile(r"^input (\d+) = ([01])$")}
#: row of the state table: 0 inputs, 1 outputs
ROWS = {"input": 0, "output": 1}


def io_changes(events) -> list[tuple[float, int, int, int]]:
    """The signal changes of a run's events as ``(t, row, channel, value)`` sorted by time
    (ties in recording order); ``row`` 0 an input, 1 an output (:data:`ROWS`)."""
    out = []
    for e in events:
        kind = e.get("kind")
        pattern = _TEXT.get(kind)
        if pattern is None:
            continue
        m = pattern.match(str(e.get("text", "")))
        if m and 1 <= int(m.group(1)) <= CHANNELS:
            out.append((float(e.get("t", 0.0)), ROWS[kind], int(m.group(1)), int(m.group(2))))
    out.sort(key=lambda c: c[0])
    return out


class IOTimeline:
    """Inputs and outputs of a run at any time, from its events.

    Attributes
    ----------
    times : ndarray, shape (K,)
        Times (s) of the K changes, ascending.
    states : ndarray, shape (K+1, 2, CHANNELS), int
        ``states[k]`` the inputs (row 0) and outputs (row 1), channel 1 in column 0, after
        the first k changes; ``states[0]`` all 0 (every signal is 0 until set).
    """

    def __init__(self, events=()):
        changes = io_changes(events)
        self.times = np.array([c[0] for c in changes], dtype=float)
        states = np.zeros((len(changes) + 1, 2, CHANNELS), dtype=int)
        for k, (_, row, ch, v) in enumerate(changes):   # once per change, not per sample
            states[k + 1] = states[k]
            states[k + 1, row, ch - 1] = v
        self.states = states

    def at(self, t: float) -> np.ndarray:
        """Inputs and outputs ``(2, CHANNELS)`` after every change at or before ``t`` (s)."""
        return self.states[int(np.searchsorted(self.times, t + 1e-9, side="right"))]

    def last(self) -> np.ndarray:
        """Inputs and outputs ``(2, CHANNELS)`` after every change recorded."""
        return self.states[-1]


def io_html(state: np.ndarray) -> str:
    """Two rows of 16 indicators (DOUT and DIN, channel 1 first): green for 1, grey for 0,
    each with its number and the value as text (``title``) for tools that read it."""
    rows = []
    for label, row in (("DOUT", 1), ("DIN", 0)):
        cells = "".join(
            f'<span title="{label} {n + 1} = {v}" style="display:inline-block;width:17px;'
            f'height:17px;margin:1px;border-radius:3px;font-size:9px;line-height:17px;'
            f'text-align:center;color:{"#fff" if v else "#333"};'
            f'background:{"#2f9e44" if v else "#dee2e6"}">{n + 1}</span>'
            for n, v in enumerate(state[row]))
        rows.append(f'<div style="white-space:nowrap"><b style="display:inline-block;'
                    f'width:40px;font-size:12px">{label}</b>{cells}</div>')
    return '<div style="font-family:sans-serif">' + "".join(rows) + "</div>"


class LiveInputs:
    """Inputs set from a viewer, handed to the machine from a thread that may drive it.

    The viewer calls :meth:`request` from its own thread. When the machine is idle (no one
    is inside :meth:`busy`) the input is set at once; while it is busy (a command or a
    program runs) the request waits in a queue until :meth:`drain` — called by the busy
    thread between statements — or the end of :meth:`busy` sets it.

    Parameters
    ----------
    setdi : callable(n, v)
        The machine's ``setdi`` (the REPL's SETDI).
    on_error : callable(RobolangError), optional
        Told when the machine refuses an input (e.g. no controller); default: ignored.
    """

    def __init__(self, setdi, on_error=None):
        self._setdi = setdi
        self._on_error = on_error
        self._lock = threading.RLock()
        self._pending: collections.deque = collections.deque()

    def request(self, n: int, v: int) -> None:
        """Set input ``n`` to ``v`` now if the machine is idle, else when it next can."""
        self._pending.append((int(n), int(v)))
        if self._lock.acquire(blocking=False):
            try:
                self.drain()
            finally:
                self._lock.release()

    @contextlib.contextmanager
    def busy(self):
        """Hold the machine for this thread (a command, a program run)."""
        with self._lock:
            try:
                yield
            finally:
                self.drain()

    def drain(self) -> None:
        """Set the waiting inputs (by the thread that holds the machine)."""
        with self._lock:
            while self._pending:
                try:
                    self._setdi(*self._pending.popleft())
                except RobolangError as exc:     # never into the program that drains
                    if self._on_error is not None:
                        self._on_error(exc)
