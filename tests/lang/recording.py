"""A recording machine: a test double of robolang.control.Controller for the interpreter.

It records every call as a tuple, keeps the last target as its position, and refuses
motions by simple rules so that error paths can be tested:

* a target farther than ``reach`` mm from the shoulder axis raises UnreachableError;
* a JPOS/CPOS/CCIRC/JANG faster than ``max_speed`` mm/s (distance / time) raises
  MotionRefused(kind="velocity", min_time=...);
* ``fail_on`` maps a method name to an exception to raise on its next call;
* ``speed(percent)`` sets SPEED (1–100, InputError outside); a motion given ``t=None``
  takes ``distance / max_speed`` (at least 0.1 s) scaled by 100/SPEED, rounded up to 1 ms,
  and records that time.
"""

from __future__ import annotations

import math

from robolang.errors import InputError, MotionRefused, UnreachableError

HOME = (700.0, 0.0, 1000.0, 5.0, -78.0)


class RecordingMachine:
    def __init__(self, *, reach=1500.0, max_speed=2000.0, fail_on=None):
        self.calls = []
        self.notices = []
        self.pos = HOME
        self.reach = reach
        self.max_speed = max_speed
        self.fail_on = dict(fail_on or {})
        self.speed_percent = 100.0

    def speed(self, percent):
        self._maybe_fail("speed")
        p = float(percent)
        if not (math.isfinite(p) and 1.0 <= p <= 100.0):
            raise InputError(f"SPEED must be between 1 and 100 percent, got {p:g}")
        self.speed_percent = p
        self.calls.append(("speed", p))

    def _shortest(self, target, t):
        """``t``, or for None the machine's shortest time scaled by 100/SPEED."""
        if t is not None:
            return t
        d = math.dist(self.pos[:3], tuple(float(v) for v in target)[:3])
        best = max(d / self.max_speed, 0.1) * 100.0 / self.speed_percent
        return math.ceil(best * 1000.0 - 1e-6) / 1000.0

    def _maybe_fail(self, name):
        exc = self.fail_on.pop(name, None)
        if exc is not None:
            raise exc

    def _target(self, target):
        target = tuple(float(v) for v in target)
        assert len(target) in (5, 6)    # the IRB-6's x y z t4 t5, a 6-axis x y z a b c
        x, y, z = target[:3]
        r = math.hypot(x, y)
        if math.hypot(r, z - 700.0) > self.reach:
            raise UnreachableError(f"target ({x:g}, {y:g}, {z:g}) mm is outside the workspace")
        return target

    def _move(self, name, target, t):
        self._maybe_fail(name)
        target = self._target(target)
        t = self._shortest(target, t)
        d = math.dist(self.pos[:3], target[:3])
        if d / t > self.max_speed:
            raise MotionRefused("speed too high", kind="velocity", joint="q1",
                                value=d / t, limit=self.max_speed,
                                min_time=d / self.max_speed, detailed=False)
        self.calls.append((name, target, t))
        self.pos = target

    def ipretraj(self):
        self._maybe_fail("ipretraj")
        self.calls.append(("ipretraj",))

    def qpretraj(self):
        self._maybe_fail("qpretraj")
        self.calls.append(("qpretraj",))

    def jvia(self, target, t=None):
        self._maybe_fail("jvia")
        self.calls.append(("jvia", self._target(target), self._shortest(target, t)))

    def cvia(self, target, t=None):
        self._maybe_fail("cvia")
        self.calls.append(("cvia", self._target(target), self._shortest(target, t)))

    def jpos(self, target, t=None):
        self._move("jpos", target, t)

    def cpos(self, target, t=None):
        self._move("cpos", target, t)

    def ccirc(self, via, end, t=None):
        self._maybe_fail("ccirc")
        self._target(via)
        self._move("ccirc", end, t)
        self.calls[-1] = ("ccirc", tuple(map(float, via)), self.pos, t)

    def jang(self, q, t=None):
        self._maybe_fail("jang")
        self.calls.append(("jang", tuple(map(float, q)),
                           t if t is not None else self._shortest(self.pos, None)))

    def home(self, t=None):
        self._maybe_fail("home")
        self.calls.append(("home", t))
        self.pos = HOME

    def tacc(self, t):
        self.calls.append(("tacc", t))

    def grip(self, closed):
        self.calls.append(("grip", closed))

    def wait(self, t):
        self.calls.append(("wait", t))

    def here(self):
        self.calls.append(("here",))
        return self.pos

    def jhere(self):
        """ABB joint angles: those of the last JANG (all 0 before any)."""
        q = next((c[1] for c in reversed(self.calls) if c[0] == "jang"), (0.0,) * 5)
        self.calls.append(("jhere",))
        return q

    def reltool(self, target, d):
        """``target`` moved by ``d`` (mm) in its tool frame, by the IRB-6's target pose."""
        import numpy as np
        from robolang.robot.irb6 import target_to_pose
        T = target_to_pose(np.array(target[:3]) / 1000.0, math.radians(target[3]),
                           math.radians(target[4]))
        p = T[:3, 3] * 1000.0 + T[:3, :3] @ np.asarray(d, dtype=float)
        self.calls.append(("reltool", tuple(map(float, target)), tuple(map(float, d))))
        return (float(p[0]), float(p[1]), float(p[2]), float(target[3]), float(target[4]))

    def base(self, x, y, z, a):
        self.calls.append(("base", x, y, z, a))

    def tool(self, dx, dy, dz):
        self.calls.append(("tool", dx, dy, dz))

    def zone(self, d):
        self.calls.append(("zone", d))

    # the cell: recorded as called (language units, names as written)
    def box(self, name, x, y, z, dx, dy, dz, a=0.0):
        self.calls.append(("box", name, x, y, z, dx, dy, dz, a))

    def cylinder(self, name, x, y, z, r, h):
        self.calls.append(("cylinder", name, x, y, z, r, h))

    def sphere(self, name, x, y, z, r):
        self.calls.append(("sphere", name, x, y, z, r))

    def remove(self, name):
        self.calls.append(("remove", name))

    def clearance(self, d):
        self.calls.append(("clearance", d))

    def floor(self, on):
        self.calls.append(("floor", on))

    def jpos_avoid(self, target, t=None):
        self._move("jpos_avoid", target, t)

    def dout(self, n, v):
        self.calls.append(("dout", n, v))

    def din(self, n):
        """Input ``n``: ``self.inputs[n]`` (a dict a test may set), else 0."""
        self.calls.append(("din", n))
        return getattr(self, "inputs", {}).get(n, 0)

    def waitdi(self, n, v, timeout=None):
        """True when input ``n`` is ``v`` already; else the wait times out (False)."""
        self.calls.append(("waitdi", n, v, timeout))
        return getattr(self, "inputs", {}).get(n, 0) == v

    def notice(self, text):
        self.notices.append(text)
