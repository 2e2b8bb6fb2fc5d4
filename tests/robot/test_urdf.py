"""URDF export: Pinocchio reads it back with the same kinematics and dynamics."""

import numpy as np
import pinocchio as pin
import pytest

from tests.robot.helpers import random_q


@pytest.mark.parametrize("name", ["irb6", "puma560", "stanford"])
def test_urdf_round_trip_through_pinocchio(robots, name):
    robot = robots[name]
    model = pin.buildModelFromXML(robot.to_urdf())
    data = model.createData()
    assert model.nq == robot.n
    fid = model.getFrameId("tool")
    for q in random_q(robot, np.random.default_rng(0), 5):
        pin.framesForwardKinematics(model, data, q)
        assert np.allclose(data.oMf[fid].homogeneous, robot.fkine(q), atol=1e-12)
        assert np.allclose(pin.rnea(model, data, q, q, q), robot.rne(q, q, q), atol=1e-9)
    names = [model.names[i] for i in range(1, model.njoints)]
    assert names == list(robot.names)
