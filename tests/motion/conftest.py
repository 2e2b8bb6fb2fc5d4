import numpy as np
import pytest

from robolang.robot import load
from tests.thesis import TARGETS as THESIS_TARGETS


@pytest.fixture(scope="session")
def irb6():
    return load("irb6")


@pytest.fixture(scope="session")
def puma():
    return load("puma560")


def irb6_target(robot, x, y, z, t4, t5):
    """Pose of a language target (mm, ABB degrees) in SI."""
    return robot.target_to_pose(np.array([x, y, z]) / 1000.0, np.radians(t4), np.radians(t5))


#: The thesis' example program's targets (programs/thesis.rob), after IRB-6 home.
EXAMPLE = list(THESIS_TARGETS)

PUMA_Q0 = np.array([0.0, np.pi / 4, -np.pi, 0.0, np.pi / 4, 0.0])
