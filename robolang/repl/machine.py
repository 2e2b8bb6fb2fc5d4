"""The machine the REPL drives: the real controller, wrapped so that a break can resume.

:class:`BreakableMachine` sits between the interpreter and ``robolang.control.Controller``.
When the controller ends a motion with :class:`robolang.errors.Interrupted` (its
``should_stop`` said yes between two setpoints; the robot holds its position), the
wrapper remembers the interrupted call instead of letting the interpreter turn it into a
runtime error. The interpreter then sees its own ``should_stop`` before the next
statement and stops with status ``"break"``; ``CONT`` first finishes the interrupted
motion (:meth:`BreakableMachine.resume`: the same call again, from where the robot
holds) and then continues the program.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

from ..errors import Interrupted, RobolangError

#: controller methods that stream setpoints and can therefore be interrupted
STREAMING = frozenset({"jpos", "cpos", "ccirc", "jang", "home", "wait"})


@dataclass(frozen=True)
class PendingMotion:
    """A motion that a break cut short: ``name`` (controller method), its ``args``, the
    program ``lineno`` (None in immediate mode) and the simulated ``time`` of the stop."""

    name: str
    args: tuple
    lineno: Optional[int]
    time: Optional[float] = None

    def describe(self) -> str:
        return self.name.upper()


class BreakableMachine:
    """Forward every call to ``machine``; catch :class:`Interrupted` from motions.

    Parameters
    ----------
    machine : object
        The controller.
    lineno : callable() -> int or None
        The program line now running (the interpreter's ``lineno``), for ``BREAK IN n``.
    """

    def __init__(self, machine, lineno: Callable[[], Optional[int]]):
        self._machine = machine
        self._lineno = lineno
        self.pending: Optional[PendingMotion] = None

    @property
    def inner(self):
        """The wrapped controller."""
        return self._machine

    def __getattr__(self, name):
        attr = getattr(self._machine, name)
        if name not in STREAMING or not callable(attr):
            return attr

        def call(*args):
            try:
                return attr(*args)
            except Interrupted as exc:
                self.pending = PendingMotion(name, args, self._lineno(),
                                             getattr(exc, "time", None))
                return None

        return call

    def resume(self) -> None:
        """Finish the interrupted motion: the same call again, from the pose the robot
        holds (a CCIRC is finished as a CPOS to its end point, since its via point may
        already lie behind). Raises what the controller raises; a new break leaves a new
        pending motion."""
        p, self.pending = self.pending, None
        if p is None:
            return
        name, args = p.name, p.args
        if name == "ccirc":
            name, args = "cpos", (args[1], args[2])
        getattr(self, name)(*args)


class NoMachine:
    """Stands in when the controller cannot be built: every machine call raises the
    reason as a :class:`RobolangError` (the interpreter reports it at the line), so
    that the language without motions (PRINT, LET, ...) still works."""

    def __init__(self, reason: str):
        self.reason = reason

    def __getattr__(self, name):
        if name.startswith("_"):
            raise AttributeError(name)

        def unavailable(*args, **kwargs):
            raise RobolangError(f"no controller: {self.reason}")

        return unavailable

    def status(self) -> dict:
        return {"controller": f"not available ({self.reason})"}


def build_controller(*, server: Optional[str] = None, realtime: bool = False,
                     should_stop: Optional[Callable] = None,
                     output: Optional[Callable] = None, observers=()):
    """The simulated IRB-6's controller, or :class:`NoMachine` with the reason.

    Parameters
    ----------
    server : str, optional
        ``HOST:PORT`` of a compute server; None starts the embedded one on IPRETRAJ.
    realtime : bool
        Stream setpoints at wall-clock pace instead of simulated time.
    should_stop, output : callable
        Passed to the controller (polled between setpoints; notices and messages).
    """
    try:
        from ..control import Controller
        from ..robot import load
    except ImportError as exc:
        return NoMachine(f"robolang.control.Controller is missing ({exc})")
    kwargs = dict(realtime=realtime, should_stop=should_stop, output=output,
                  observers=list(observers))
    if server:
        kwargs["server"] = server
    try:
        return Controller(load("irb6"), **kwargs)
    except RobolangError as exc:
        return NoMachine(str(exc))

