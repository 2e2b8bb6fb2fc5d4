"""The machine the REPL drives: the simulated IRB-6's controller, built for a session.

The interpreter itself turns the controller's :class:`robolang.errors.Interrupted` (a
break request stopped a motion between two setpoints; the robot holds) into a break that
``CONT`` resumes by running the motion again from where the robot holds, so the REPL
passes the controller to it as it is.
"""

from __future__ import annotations

from typing import Callable, Optional

from ..errors import RobolangError
from ..lang.machine import MACHINE_CALLS  # the interface the interpreter drives, once


class NoMachine:
    """Stands in when the controller cannot be built: every call of the machine interface
    (:class:`robolang.lang.machine.Machine`) raises the reason as a :class:`RobolangError`
    (the interpreter reports it at its line), so the language without motions (PRINT,
    LET, FOR, ...) still works in the REPL."""

    def __init__(self, reason: str):
        self.reason = reason

    def _unavailable(self, *args, **kwargs):
        raise RobolangError(f"no controller: {self.reason}")

    def status(self) -> dict:
        return {"controller": f"not available ({self.reason})"}


for _name in MACHINE_CALLS + ("setdi",):
    setattr(NoMachine, _name, NoMachine._unavailable)
del _name


def build_controller(*, server: Optional[str] = None, realtime: bool = False,
                     cache: bool = True, plant: str = "masses",
                     should_stop: Optional[Callable] = None,
                     output: Optional[Callable] = None, observers=(), robot=None):
    """The simulated robot's :class:`~robolang.control.Controller` (``robot``, default
    the IRB-6), or a
    :class:`NoMachine` that carries the reason it could not be built.

    Parameters
    ----------
    server : str, optional
        ``HOST:PORT`` of a compute server; None starts the embedded one at IPRETRAJ.
    realtime : bool
        Stream setpoints at wall-clock pace instead of simulated time.
    cache : bool
        Keep computed trajectories in the user's cache directory (as ``robolang run``
        does); False keeps them in memory only.
    plant : str
        The simulated robot (``robolang run --plant``; the same default).
    should_stop : callable() -> bool
        Polled by the controller before every setpoint.
    output : callable(str)
        The controller's notices and warnings.
    observers : sequence
        Live-feed observers (a viewer).
    """
    try:
        from ..control import Controller
        from ..control.cache import default_cache_dir
    except ImportError as exc:
        return NoMachine(f"robolang.control.Controller is missing ({exc})")
    try:
        return Controller(robot, server=server, realtime=realtime, plant=plant,
                          cache_dir=default_cache_dir() if cache else None,
                          should_stop=should_stop, output=output,
                          observers=list(observers), name="repl")
    except RobolangError as exc:
        return NoMachine(str(exc))
