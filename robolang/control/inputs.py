"""Simulated digital inputs: the ``robolang run --inputs FILE`` schedule.

A file of lines ``TIME N V``: at ``TIME`` seconds of simulated time from the start of the
run, input ``N`` (1–16) takes the value ``V`` (0 or 1). ``#`` starts a comment; blank
lines are skipped; lines may come in any order (they are sorted by time, a tie kept in
file order). Every input is 0 until the schedule sets it (docs/language.md, *I/O*).
"""

from __future__ import annotations

import math

from ..errors import InputError

#: digital channels are numbered 1 to this (the language's DOUT, DIN, WAITDI)
CHANNELS = 16
#: the schedule's longest time, s (one day of simulated time)
MAX_TIME = 86_400.0


def parse_inputs(text: str, filename: str = "<inputs>") -> list:
    """The schedule of an inputs file: ``[(time_s, channel, value), ...]`` sorted by time.

    Raises :class:`~robolang.errors.InputError` naming ``file:line`` and what was expected.
    """
    out = []
    for k, raw in enumerate(text.split("\n"), start=1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        where = f"{filename}:{k}"
        if len(parts) != 3:
            raise InputError(f"{where}: expected TIME N V (seconds, input 1-{CHANNELS}, "
                             f"0 or 1), got {line!r}")
        try:
            t = float(parts[0])
        except ValueError:
            raise InputError(f"{where}: the time must be a number of seconds, got "
                             f"{parts[0]!r}") from None
        if not (math.isfinite(t) and 0 <= t <= MAX_TIME):
            raise InputError(f"{where}: the time must be 0 to {MAX_TIME:g} s, got {parts[0]}")
        if not parts[1].isdigit() or not 1 <= int(parts[1]) <= CHANNELS:
            raise InputError(f"{where}: the input must be a whole number 1 to {CHANNELS}, "
                             f"got {parts[1]!r}")
        if parts[2] not in ("0", "1"):
            raise InputError(f"{where}: the value must be 0 or 1, got {parts[2]!r}")
        out.append((t, int(parts[1]), int(parts[2])))
    out.sort(key=lambda e: e[0])
    return out
