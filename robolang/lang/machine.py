"""The statements that drive the machine, defined once, and the machine interface.

:data:`MOTIONS` is the one table of the motion statements (the grammar aside): the
parser checks argument counts from it, the interpreter turns evaluated arguments into
machine calls with it, and the REPL and ``robolang check`` count motions with it
(docs/language.md, *For tools*).

:class:`Machine` is the interface the interpreter drives (a ``typing.Protocol``): the
controller (``robolang.control.Controller``), the REPL's stand-in
(``robolang.repl.machine.NoMachine``) and the tests' recording machine implement it.
Targets are tuples of the robot's form (:class:`RobotForm`): ``(x, y, z, t4, t5)`` in mm
and ABB degrees on the IRB-6, ``(x, y, z, a, b, c)`` in mm and degrees on 6-axis robots;
joint positions ``(q1, ..., qn)`` in degrees (ABB angles on the IRB-6), times in seconds;
``t=None`` asks for the shortest feasible time scaled by 100/SPEED (docs/language.md,
*SPEED*).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Protocol, Sequence, runtime_checkable


@dataclass(frozen=True)
class RobotForm:
    """The language's forms on one robot (docs/language.md, *Robots*): the components of a
    Cartesian target (upper case, in order) and the number of joint angles.

    ``label`` names the robot in messages; it is None when no robot was chosen (``--robot``
    or ``ROBOT``): the IRB-6 of the thesis, whose messages stay as they were. ``key`` is the
    name the robot was chosen by (lower case).
    """

    target: tuple = ("X", "Y", "Z", "T4", "T5")
    joints: int = 5
    label: Optional[str] = None
    key: str = "irb6"

    @classmethod
    def of(cls, robot, key: str) -> "RobotForm":
        """The form of a robot of ``robolang.robot`` (its ``target_form``, ``n``, ``label``)."""
        return cls(tuple(str(n).upper() for n in robot.target_form.names), int(robot.n),
                   str(robot.label), str(key).lower())

    @property
    def width(self) -> int:
        """Numbers in one Cartesian target."""
        return len(self.target)


#: the form when no robot is chosen: the IRB-6's x y z t4 t5 and five ABB angles
DEFAULT_FORM = RobotForm()


@dataclass(frozen=True)
class MotionForm:
    """How a motion statement's arguments become a machine call.

    ``targets`` operands of kind ``kind`` (``"P"`` a Cartesian target x y z t4 t5, ``"J"``
    joint angles q1 ... q5; each five numbers or one position value), then ``extra``
    numbers (APPRO's and DEPART's distance), then the time ``t`` (optional: without it the
    machine picks the shortest feasible time). ``names`` is the argument list shown in
    messages.
    """

    op: str
    targets: int
    kind: str
    names: str
    extra: int = 0

    @property
    def counts(self) -> tuple:
        """Allowed numbers of arguments when every argument is a number (the IRB-6)."""
        return self.signature(DEFAULT_FORM)[1]

    def width(self, form: RobotForm) -> int:
        """Numbers in one target of this statement on ``form``'s robot."""
        return form.joints if self.kind == "J" else form.width

    def signature(self, form: RobotForm) -> tuple:
        """``(names, counts)`` on ``form``'s robot: the argument list shown in messages
        and the allowed numbers of arguments when every argument is a number."""
        if form == DEFAULT_FORM:
            names = self.names
        else:
            if self.kind == "J":
                parts = [f"q{k + 1}" for k in range(form.joints)]
            else:
                one = [c.lower() for c in form.target]
                parts = ([c + "v" for c in one] + one) if self.targets == 2 else \
                    one * self.targets
            parts += ["d"] * self.extra + ["[t]"]
            names = " ".join(parts)
        n = self.width(form) * self.targets + self.extra
        return names, (n, n + 1)

    @property
    def method(self) -> str:
        return self.op.lower()


#: every motion statement: op -> form (one table for the parser, interpreter and tools)
MOTIONS = {f.op: f for f in (
    MotionForm("JPOS", 1, "P", "x y z t4 t5 [t]"),
    MotionForm("JVIA", 1, "P", "x y z t4 t5 [t]"),
    MotionForm("CPOS", 1, "P", "x y z t4 t5 [t]"),
    MotionForm("CVIA", 1, "P", "x y z t4 t5 [t]"),
    MotionForm("CCIRC", 2, "P", "xv yv zv t4v t5v x y z t4 t5 [t]"),
    MotionForm("JANG", 1, "J", "q1 q2 q3 q4 q5 [t]"),
    MotionForm("HOME", 0, "", "[t]"),
    # VAL II's approach and departure along the tool axis (a JPOS and a CPOS)
    MotionForm("APPRO", 1, "P", "x y z t4 t5 d [t]", extra=1),
    MotionForm("DEPART", 0, "", "d [t]", extra=1),
)}

#: the machine call a composite motion ends with (its kind for the via-point rule)
MOVES_AS = {"APPRO": "JPOS", "DEPART": "CPOS"}

#: the statements with numeric arguments that are not motions: op -> (names, counts)
SETTINGS = {"TACC": ("t", (1,)), "WAIT": ("t", (1,)), "SPEED": ("percent", (1,)),
            "ZONE": ("d", (1,)),
            "DOUT": ("n v", (2,)), "WAITDI": ("n v [timeout]", (2, 3)),
            "BASE": ("x y z a", (4,)), "TOOL": ("dx dy dz", (3,)),
            # the cell (docs/language.md, *Scene and collisions*); the name comes first
            "BOX": ("name x y z dx dy dz [a]", (6, 7)), "CYLINDER": ("name x y z r h", (5,)),
            "SPHERE": ("name x y z r", (4,)), "CLEARANCE": ("d", (1,))}

#: the scene statements (the cell around the robot; docs/language.md)
SCENE_OPS = frozenset({"BOX", "CYLINDER", "SPHERE", "REMOVE", "CLEARANCE", "FLOOR"})

#: digital inputs and outputs are numbered 1 to this (docs/language.md, *I/O*)
IO_CHANNELS = 16

#: the machine statements that move the robot (a motion of the run report)
MOTION_OPS = frozenset(MOTIONS)

#: the via statements (their points wait for the next motion of their kind)
VIA_OPS = frozenset({"JVIA", "CVIA"})


@runtime_checkable
class Machine(Protocol):
    """What the interpreter drives (docs/language.md, *For tools*).

    ``waitdi`` holds the robot until input ``n`` has the value ``v`` and returns True, or
    returns False when ``timeout`` seconds passed first (or, without a timeout, when the
    input will never change). The interpreter calls only these methods; ``line`` (the program line of the next
    call), ``notice(text)`` and ``discard_vias()`` are used when present.
    """

    def ipretraj(self) -> None: ...

    def qpretraj(self) -> None: ...

    def jvia(self, target: Sequence[float], t: Optional[float]) -> None: ...

    def jpos(self, target: Sequence[float], t: Optional[float]) -> None: ...

    def cvia(self, target: Sequence[float], t: Optional[float]) -> None: ...

    def cpos(self, target: Sequence[float], t: Optional[float]) -> None: ...

    def ccirc(self, via: Sequence[float], end: Sequence[float],
              t: Optional[float]) -> None: ...

    def jang(self, q_deg: Sequence[float], t: Optional[float]) -> None: ...

    def home(self, t: Optional[float] = None) -> None: ...

    def tacc(self, t: float) -> None: ...

    def speed(self, percent: float) -> None: ...

    def zone(self, d: float) -> None: ...

    def grip(self, closed: bool) -> None: ...

    def wait(self, t: float) -> None: ...

    def here(self) -> Sequence[float]: ...

    def jhere(self) -> Sequence[float]: ...

    def reltool(self, target: Sequence[float], d: Sequence[float]) -> Sequence[float]: ...

    def base(self, x: float, y: float, z: float, a: float) -> None: ...

    def tool(self, dx: float, dy: float, dz: float) -> None: ...

    def dout(self, n: int, v: int) -> None: ...

    def din(self, n: int) -> int: ...

    def waitdi(self, n: int, v: int, timeout: Optional[float]) -> bool: ...

    # the cell (docs/language.md, *Scene and collisions*): mm and degrees, names as written
    def box(self, name: str, x: float, y: float, z: float, dx: float, dy: float, dz: float,
            a: float) -> None: ...

    def cylinder(self, name: str, x: float, y: float, z: float, r: float,
                 h: float) -> None: ...

    def sphere(self, name: str, x: float, y: float, z: float, r: float) -> None: ...

    def remove(self, name: str) -> None: ...

    def clearance(self, d: float) -> None: ...

    def floor(self, on: bool) -> None: ...

    def jpos_avoid(self, target: Sequence[float], t: Optional[float]) -> None: ...


#: the method names of :class:`Machine`
MACHINE_CALLS = ("ipretraj", "qpretraj", "jvia", "jpos", "cvia", "cpos", "ccirc", "jang",
                 "home", "tacc", "zone", "speed", "grip", "wait", "here", "jhere", "reltool", "base",
                 "tool", "dout", "din", "waitdi", "box", "cylinder", "sphere", "remove",
                 "clearance", "floor", "jpos_avoid")
