"""Fixtures for the runtime tests: the thesis robot and a real compute-server process."""

import pytest

from robolang.control.experiments import thesis_robot
from robolang.server import start_local_server


@pytest.fixture(scope="session")
def robot():
    """The IRB-6 model (limits at least what the thesis program needs)."""
    return thesis_robot()


@pytest.fixture(scope="module")
def server():
    """A compute server in its own process; yields its ``"HOST:PORT"``."""
    proc, host, port = start_local_server(timeout=30)
    yield f"{host}:{port}"
    proc.stop()


class Sink:
    """Collects output/trace lines."""

    def __init__(self):
        self.lines = []

    def __call__(self, text):
        self.lines.append(text)

    def count(self, word):
        return sum(word in line for line in self.lines)


@pytest.fixture
def sink():
    return Sink()
