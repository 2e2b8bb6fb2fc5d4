"""Fixtures of the scene tests: the IRB-6, its collision model, and a point robot.

The point robot is a sphere on prismatic x, y, z joints (Pinocchio directly), so that
its distances to boxes have a closed form (numpy, :func:`sphere_box_distance`) that
the coal results are compared with.
"""

import os

import coal
import numpy as np
import pinocchio as pin
import pytest

from robolang.robot import load
from robolang.scene import from_pinocchio, robot_collision_model
from robolang.scene.plan import ompl_available, toppra_available


@pytest.fixture(scope="session")
def irb6():
    return load("irb6")


@pytest.fixture(scope="session")
def irb6_model(irb6):
    return robot_collision_model(irb6)


@pytest.fixture
def require_ompl():
    """Planning tests need the ``scene`` extra; under CI it must be installed."""
    if not ompl_available():
        if os.environ.get("CI") == "true":
            pytest.fail("OMPL (the 'scene' extra) is not installed: pip install -e '.[dev]'")
        pytest.skip("OMPL (the 'scene' extra) is not installed")


@pytest.fixture
def require_toppra():
    """Time-optimal timing needs the ``scene`` extra; under CI it must be installed."""
    if not toppra_available():
        if os.environ.get("CI") == "true":
            pytest.fail("toppra (the 'scene' extra) is not installed: pip install -e '.[dev]'")
        pytest.skip("toppra (the 'scene' extra) is not installed")


RADIUS = 0.05


def point_robot(radius=RADIUS):
    """A sphere of ``radius`` on prismatic joints x, y, z from the base origin."""
    model = pin.Model()
    j = 0
    for name, jm in (("x", pin.JointModelPX()), ("y", pin.JointModelPY()),
                     ("z", pin.JointModelPZ())):
        j = model.addJoint(j, jm, pin.SE3.Identity(), name)
    model.lowerPositionLimit[:] = -3.0
    model.upperPositionLimit[:] = 3.0
    geom = pin.GeometryModel()
    geom.addGeometryObject(pin.GeometryObject("ball", j, pin.SE3.Identity(),
                                              coal.Sphere(radius)))
    return from_pinocchio(model, geom, links=["ball"], q_ref=np.array([0.0, 0.0, 1.0]))


def sphere_box_distance(p, centre, size, radius=RADIUS):
    """Signed distance (m) of spheres at points ``p (N, 3)`` from an axis-aligned box.

    Outside: ``|p − clamp(p)| − r``; inside: ``−(distance to the nearest face) − r``.
    """
    p = np.atleast_2d(p) - np.asarray(centre)
    h = np.asarray(size) / 2
    out = np.linalg.norm(np.maximum(np.abs(p) - h, 0.0), axis=1)
    inside = np.min(h - np.abs(p), axis=1)
    return np.where(out > 0, out, -np.maximum(inside, 0.0)) - radius
