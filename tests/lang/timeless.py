"""The recording machine, also taking SPEED and motions without a time (``t=None``,
recorded as ``None``; the position is taken as reached). For the language's tests of
SPEED and time-less motions, independent of how a controller picks the time."""

from __future__ import annotations

from tests.lang.recording import RecordingMachine


class TimelessMachine(RecordingMachine):
    def speed(self, percent):
        self.calls.append(("speed", percent))

    def _timeless(self, name, target):
        self._maybe_fail(name)
        target = self._target(target)
        self.calls.append((name, target, None))
        return target

    def jpos(self, target, t):
        if t is None:
            self.pos = self._timeless("jpos", target)
        else:
            super().jpos(target, t)

    def cpos(self, target, t):
        if t is None:
            self.pos = self._timeless("cpos", target)
        else:
            super().cpos(target, t)

    def jvia(self, target, t):
        if t is None:
            self._timeless("jvia", target)
        else:
            super().jvia(target, t)

    def cvia(self, target, t):
        if t is None:
            self._timeless("cvia", target)
        else:
            super().cvia(target, t)

    def ccirc(self, via, end, t):
        if t is None:
            self._target(via)
            self.pos = self._timeless("ccirc", end)
        else:
            super().ccirc(via, end, t)

    def jang(self, q, t):
        self._maybe_fail("jang")
        self.calls.append(("jang", tuple(map(float, q)), t))


class ForkingMachine(TimelessMachine):
    """A machine check mode can explore (robolang.lang.explore): its state is the position
    and SPEED."""

    def fork_state(self):
        return (self.pos, self.speed_percent)

    def restore_state(self, state):
        self.pos, self.speed_percent = state

    def state_key(self):
        return (self.pos, self.speed_percent)
