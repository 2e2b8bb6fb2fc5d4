"""Fixtures for the REPL tests: a real Controller behind a Repl, and a driver that types
into a real prompt-toolkit PromptSession through a pipe input (output: DummyOutput)."""

from __future__ import annotations

import threading
import time

import pytest
from prompt_toolkit.input import create_pipe_input
from prompt_toolkit.output import DummyOutput

from robolang.control import Controller
from robolang.repl import ui
from robolang.repl.session import Repl


class Session:
    """A Repl on a real Controller, with its output collected in ``self.out``."""

    def __init__(self, should_stop=None, **controller_kw):
        self.chunks = []
        self.polls = 0
        self._stop_hook = should_stop
        self.controller = Controller(should_stop=self._should_stop,
                                     output=lambda t: self.repl.message(t, "info"),
                                     **controller_kw)
        self.repl = Repl(machine=self.controller,
                         write=lambda text, style="": self.chunks.append((text, style)))

    def _should_stop(self) -> bool:
        self.polls += 1
        if self._stop_hook is not None:
            self._stop_hook(self)
        return self.repl.break_requested()

    @property
    def out(self) -> str:
        """Everything written except the controller's notes (``note: ...``)."""
        return "".join(t for t, style in self.chunks
                       if not (style == "info" and t.startswith("note: ")))

    @property
    def notes(self) -> str:
        return "".join(t for t, style in self.chunks if t.startswith("note: "))

    def clear(self) -> None:
        self.chunks.clear()

    def type(self, *steps, timeout: float = 20.0) -> None:
        """Type into a real PromptSession. Each step is text to send (``\\r`` is Enter,
        ``\\t`` Tab, ``\\x03`` Ctrl-C, ``\\x04`` Ctrl-D) or a callable(session) -> bool to
        wait for before the next step. The session ends at BYE/EXIT/Ctrl-D; the driver
        sends Ctrl-C, Ctrl-D at the end in case the steps did not end it."""
        with create_pipe_input() as inp:
            session = ui.make_prompt_session(self.repl, input=inp, output=DummyOutput())
            self.session = session
            failure = []

            def drive():
                try:
                    # keys typed before the application runs skip complete-while-typing
                    end = time.monotonic() + timeout
                    while not session.app.is_running and time.monotonic() < end:
                        time.sleep(0.002)
                    for step in steps:
                        if callable(step):
                            end = time.monotonic() + timeout
                            while not step(session):
                                if time.monotonic() > end:
                                    failure.append(f"timed out waiting for {step.__qualname__}; the line "
                                                   f"is {session.default_buffer.text!r}")
                                    return
                                time.sleep(0.005)
                        else:
                            inp.send_text(step)
                finally:  # abandon any half-typed line, then Ctrl-D on the empty line
                    inp.send_text("\x03\x04")

            th = threading.Thread(target=drive, daemon=True)
            th.start()
            ui.interactive(self.repl, session)
            th.join(timeout)
            assert not failure, failure


@pytest.fixture
def sess():
    s = Session()
    yield s
    s.repl.close()


def lines(*text: str) -> str:
    """Typed lines, each followed by Enter."""
    return "".join(t + "\r" for t in text)
