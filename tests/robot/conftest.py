import pytest

from robolang.robot import load


@pytest.fixture(scope="session")
def robots():
    return {name: load(name) for name in ("irb6", "puma560", "stanford")}
