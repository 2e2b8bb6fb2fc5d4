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


class MachineInBackground:
    """The REPL's controller, built in a background thread after the first prompt is
    drawn (docs/repl.md), so that the prompt does not wait for numpy, Pinocchio and the
    controller's set-up (docs/performance.md, start-up).

    Until the controller is built, :meth:`status` says so (the toolbar shows
    ``controller starting``); every other attribute — reading or setting it, calling a
    method — waits for it and then is the controller's own, so a line typed meanwhile
    runs on the controller exactly as later ones. A build that raises gives a
    :class:`NoMachine` with the reason, as :func:`build_controller` does for its errors.

    Parameters
    ----------
    build : callable() -> machine
        Builds the controller (:func:`build_controller` with the session's options).
    """

    def __init__(self, build: Callable):
        import threading
        d = self.__dict__
        d["_build"] = build
        d["_done"] = threading.Event()
        d["_lock"] = threading.Lock()
        d["_thread"] = None
        d["_machine"] = None
        d["_on_ready"] = None

    def start(self, on_ready: Optional[Callable] = None) -> None:
        """Begin the build in a daemon thread (once); ``on_ready()`` is called from that
        thread when the controller is there."""
        import threading
        with self._lock:
            if self._thread is not None:
                return
            self.__dict__["_on_ready"] = on_ready
            thread = threading.Thread(target=self._run, daemon=True,
                                      name="robolang-repl-controller")
            self.__dict__["_thread"] = thread
        thread.start()

    def _run(self) -> None:
        try:
            machine = self._build()
        except BaseException as exc:   # the session goes on without motions
            machine = NoMachine(f"the controller could not be built "
                                f"({type(exc).__name__}: {exc})")
        self.__dict__["_machine"] = machine
        self._done.set()
        if self._on_ready is not None:
            try:
                self._on_ready()
            except Exception:
                pass

    def ready(self) -> bool:
        """Whether the controller is built."""
        return self._done.is_set()

    def result(self):
        """The controller, once built (built here and now if :meth:`start` was not
        called)."""
        self.start()
        while not self._done.wait(1.0):
            if not self._thread.is_alive() and not self._done.is_set():  # pragma: no cover
                self.__dict__["_machine"] = NoMachine("the controller's build ended")
                self._done.set()
        return self._machine

    def status(self) -> dict:
        if not self.ready():
            return {"controller": "starting"}
        return self._machine.status()

    def __getattr__(self, name):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.result(), name)

    def __setattr__(self, name, value):
        setattr(self.result(), name, value)
