"""The REPL's JOG mode: one axis per key, as on a teach pendant (docs/repl.md, *JOG mode*).

``JOG`` alone at the prompt enters it. :class:`JogMode` is the terminal-independent part
(a key in, a move and a status out); :func:`run_jog_keys` runs it in the terminal with
prompt-toolkit key bindings, a status line showing the axis, the step, SPEED and the joint
angles, until Esc or ``q``.

Each move is the controller's ``jog(axis, degrees, SPEED)`` — the thesis' rectangular
velocity profile of manual jogging at a quarter of the axis' speed limit times SPEED
(docs/repl.md, JOG). A step that would pass a joint limit is shortened to end at the limit
(within :data:`LIMIT_MARGIN_DEG`); at the limit the key only says so. The status shows the
reference the servos hold (``jref``, what the jogs move); on leaving, the robot holds it
for :data:`SETTLE_S` so that ``HERE P1`` reads the pose it settled in.
"""

from __future__ import annotations

import math
from typing import Optional

from ..errors import Interrupted, RobolangError

#: the step sizes ``[`` and ``]`` choose among, degrees (mm on a prismatic joint; the
#: first step is 1)
STEPS = (0.1, 1.0, 10.0)
#: a shortened step ends this far inside the limit (the reference, not the servo's
#: reading, is what the controller compares with the limit)
LIMIT_MARGIN_DEG = 0.01

#: seconds the robot holds the last jog's end when JOG mode ends (the servos settle)
SETTLE_S = 0.5

HINT = "1-{n} axis · + - or ← → move · [ ] step · q or Esc leaves"


class JogMode:
    """One axis per key on ``repl``'s machine (which must have ``jog``, ``jref`` and a
    ``robot`` with ``n``, ``names`` and ``qlim``, the joint limits in its limit coordinates
    (the ABB angles on the IRB-6), radians or metres for a prismatic joint, shape (2, n)).
    Angles are shown and jogged in degrees, a prismatic joint's travel in mm, as JANG
    takes them.

    :meth:`key` takes a key name (``"1"``, ``"+"``, ``"-"``, ``"left"``, ``"right"``,
    ``"up"``, ``"down"``, ``"["``, ``"]"``, ``"q"``, ``"escape"``) and returns False when
    the key leaves the mode. ``message`` is the last move's outcome (a limit, a refusal).
    """

    def __init__(self, repl):
        self.repl = repl
        self.machine = repl.machine
        robot = self.machine.robot
        self.n = int(robot.n)
        self.names = tuple(robot.names)
        coords = getattr(robot, "limit_coordinates", None)
        units = getattr(coords, "units", None) or ("rad",) * self.n
        #: each axis' unit in the language: "deg", or "mm" for a prismatic joint
        self.units = tuple("mm" if u == "m" else "deg" for u in units)
        scale = [1000.0 if u == "mm" else math.degrees(1.0) for u in self.units]
        self.lo = [float(v) * k for v, k in zip(robot.qlim[0], scale)]
        self.hi = [float(v) * k for v, k in zip(robot.qlim[1], scale)]
        self.axis = 1
        self.step = STEPS[1]
        self.message = ""
        self.moves = 0

    @property
    def speed(self) -> float:
        return float(self.repl.interp.speed)

    def key(self, name: str) -> bool:
        """Handle one key; False when it leaves JOG mode."""
        if name in ("q", "Q", "escape", "c-c", "enter"):
            return False
        if name.isdigit() and len(name) == 1:
            k = int(name)
            if 1 <= k <= self.n:
                self.axis = k
                self.message = ""
            else:
                self.message = f"the axes are 1 to {self.n}"
        elif name in ("+", "=", "right", "up"):
            self.move(+1)
        elif name in ("-", "_", "left", "down"):
            self.move(-1)
        elif name in ("[", "]"):
            i = STEPS.index(self.step) + (1 if name == "]" else -1)
            self.step = STEPS[min(max(i, 0), len(STEPS) - 1)]
            self.message = ""
        return True

    def move(self, sign: int) -> None:
        """Jog the axis by one step in the direction ``sign``, up to its limit."""
        j = self.axis - 1
        here = float(self.machine.jref()[j])
        lo, hi = self.lo[j] + LIMIT_MARGIN_DEG, self.hi[j] - LIMIT_MARGIN_DEG
        goal = min(max(here + sign * self.step, lo), hi)
        delta = goal - here
        limit = hi if sign > 0 else lo
        if sign * delta <= 1e-6:
            self.message = (f"axis {self.axis} ({self.names[j]}) is at its limit "
                            f"{limit + sign * LIMIT_MARGIN_DEG:.2f} {self.units[j]}")
            return
        try:
            self.machine.jog(self.axis, round(delta, 6), self.speed)
        except Interrupted:
            self.message = "stopped (Ctrl-C); the robot holds"
            return
        except RobolangError as exc:
            self.message = str(exc)
            return
        self.moves += 1
        self.message = ("" if abs(delta) >= self.step - 1e-9 else
                        f"axis {self.axis} ({self.names[j]}) stopped at its limit "
                        f"{limit + sign * LIMIT_MARGIN_DEG:.2f} {self.units[j]}")

    def status(self) -> str:
        """The status line: the axis, step, SPEED and the ABB joint angles."""
        q = self.machine.jref()
        j = self.axis - 1
        step = f"{self.step:g}°" if self.units[j] == "deg" else f"{self.step:g} mm"
        return (f"JOG axis {self.axis} ({self.names[j]})  step {step}  "
                f"SPEED {self.speed:g} %  │ "
                + self._joints(q, lambda k, v: f"q{k + 1} {_deg(v):8.2f}", "  "))

    def _joints(self, q, item, sep) -> str:
        """Joint values with their unit: one "deg" at the end when all are angles, else
        each its own (a prismatic joint's mm)."""
        if all(u == "deg" for u in self.units):
            return sep.join(item(k, v) for k, v in enumerate(q)) + " deg"
        return sep.join(f"{item(k, v)} {u}" for k, (v, u) in enumerate(zip(q, self.units)))

    def hint(self) -> str:
        return HINT.format(n=self.n) + (f"  │ {self.message}" if self.message else "")

    def leave(self) -> str:
        """Hold the last jog's end for :data:`SETTLE_S` (the servos settle on it); what
        the REPL says on leaving: where the robot is and how to teach it."""
        if self.moves:
            try:
                self.machine.wait(SETTLE_S)
            except (Interrupted, RobolangError):
                pass
        q = self.machine.jhere()
        joints = self._joints(q, lambda k, v: f"{_deg(v):.2f}", " ")
        return (f"left JOG mode after {self.moves} move{'s' if self.moves != 1 else ''}: "
                f"joints {joints}; HERE P1 teaches this pose")


def _deg(v) -> float:
    """``v`` rounded to 0.01°, without the sign of a negative zero."""
    return round(float(v), 2) + 0.0


def run_jog_keys(mode: JogMode, *, input=None, output=None) -> None:
    """Run ``mode`` in the terminal until a key leaves it: a two-line prompt-toolkit
    application (the status, then the keys and the last message), redrawn after each key.
    """
    from prompt_toolkit.application import Application
    from prompt_toolkit.key_binding import KeyBindings
    from prompt_toolkit.keys import Keys
    from prompt_toolkit.layout import HSplit, Layout, Window
    from prompt_toolkit.layout.controls import FormattedTextControl

    kb = KeyBindings()

    def bind(key, name: Optional[str] = None):
        @kb.add(key)
        def _(event):
            if not mode.key(name or key):
                event.app.exit()

    for k in [str(d) for d in range(1, 10)] + ["+", "=", "-", "_", "[", "]", "q", "Q"]:
        bind(k)
    for key, name in ((Keys.Left, "left"), (Keys.Right, "right"), (Keys.Up, "up"),
                      (Keys.Down, "down"), (Keys.Escape, "escape"), (Keys.ControlC, "c-c"),
                      (Keys.Enter, "enter")):
        bind(key, name)

    @kb.add(Keys.Any)
    def _(event):       # any other key: nothing, but say which keys work
        mode.message = "that key does nothing here"

    body = HSplit([
        Window(FormattedTextControl(lambda: [("bold", mode.status())]), height=1),
        Window(FormattedTextControl(lambda: [("", mode.hint())]), height=1),
    ])
    app = Application(layout=Layout(body), key_bindings=kb, full_screen=False,
                      input=input, output=output, erase_when_done=True)
    app.ttimeoutlen = 0.05      # Esc alone leaves at once
    app.run()
