import numpy as np
import pytest

from robolang.robot import load


@pytest.fixture(scope="session")
def irb6():
    return load("irb6")


@pytest.fixture(scope="session")
def puma():
    return load("puma560")


def irb6_target(robot, x, y, z, t4, t5):
    """Pose of a language target (mm, ABB degrees) in SI."""
    return robot.target_to_pose(np.array([x, y, z]) / 1000.0, np.radians(t4), np.radians(t5))


#: The thesis' example program (programs/thesis.rob), as poses after IRB-6 home.
EXAMPLE = [(928.58, 0.00, 1122.93, 5.97, -78.21), (794.20, 4.76, 718.94, 5.97, -78.21),
           (879.46, -165.49, 1381.27, 5.11, -77.89), (594.14, 554.94, 1160.23, 5.20, -77.73)]

PUMA_Q0 = np.array([0.0, np.pi / 4, -np.pi, 0.0, np.pi / 4, 0.0])
