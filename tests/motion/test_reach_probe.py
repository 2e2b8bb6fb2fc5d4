"""A closed-form IK needs no reachability probe: one IK call per Cartesian path, and the
same refusal as the probing route (docs/motion.md, reach)."""

import numpy as np
import pytest

from robolang.errors import MotionRefused
from robolang.motion import cartesian_via

from .conftest import irb6_target

START = (928.58, 0.00, 1122.93, 5.97, -78.21)


class Counting:
    """The robot with its ikine calls counted (and optionally claiming a numerical IK)."""

    def __init__(self, robot, closed_form):
        self._robot = robot
        self.ik_closed_form = closed_form
        self.calls = 0

    def ikine(self, T, q0=None, **kw):
        self.calls += 1
        return self._robot.ikine(T, q0=q0, **kw)

    def __getattr__(self, name):
        return getattr(self._robot, name)


def test_a_closed_form_path_takes_one_ik_call(irb6):
    poses = np.stack([irb6_target(irb6, *START),
                      irb6_target(irb6, 794.20, 4.76, 718.94, 5.97, -78.21)])
    q0 = irb6.ikine(poses[0])
    counted = Counting(irb6, True)
    traj = cartesian_via(counted, poses, [4.0], q0=q0)
    assert counted.calls == 1
    probing = Counting(irb6, False)
    probed = cartesian_via(probing, poses, [4.0], q0=q0)
    assert probing.calls > 1
    assert np.array_equal(traj.q, probed.q) and np.array_equal(traj.qdd, probed.qdd)


def test_the_refusal_names_the_sample_the_probe_finds(irb6):
    """A line out of the workspace: the same time and position with and without the probe."""
    poses = np.stack([irb6_target(irb6, *START),
                      irb6_target(irb6, 2400.0, 0.0, 1122.93, 5.97, -78.21)])
    q0 = irb6.ikine(poses[0])
    refusals = []
    for closed_form in (True, False):
        with pytest.raises(MotionRefused) as e:
            cartesian_via(Counting(irb6, closed_form), poses, [4.0], q0=q0)
        assert e.value.kind == "reach"
        refusals.append((e.value.time, str(e.value).split(" is out of reach")[0]))
    assert refusals[0] == refusals[1]
    assert 0.0 < refusals[0][0] < 4.0
