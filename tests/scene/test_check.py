"""Checking sampled motions: first contact, no tunnelling, clearance, narrow gaps."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from robolang.scene import Box, Scene, World
from robolang.scene.check import CollisionRefused, check_trajectory, first_collision

from .conftest import RADIUS, point_robot, sphere_box_distance

WALL = Box("WALL", (0.5, 0.0, 0.5), (0.002, 1.0, 1.0))     # 2 mm thick


def test_point_robot_through_a_thin_wall_in_one_sample_step():
    # two samples, 1 m apart: the ball (r = 50 mm) jumps over the 2 mm wall
    world = World(point_robot(), Scene((WALL,), floor=False))
    q = np.array([[0.0, 0.0, 0.5], [1.0, 0.0, 0.5]])
    assert not world.in_collision_batch(q).any()              # both samples are free
    hit = first_collision(world, q, 0.1)
    assert hit is not None and hit.other == "WALL" and hit.link == "ball"
    # first contact when the ball's surface reaches x = 0.499: t = 0.1·(0.499 − r)
    assert hit.time == pytest.approx(0.1 * (0.499 - RADIUS), abs=0.1 * 1e-3)
    assert hit.distance <= 0 and hit.distance > -1e-3


def test_irb6_fast_waist_turn_does_not_tunnel_through_a_2mm_wall(irb6, irb6_model):
    """The waist turns 12.5° per sample (the fingers move ~190 mm between samples) past a
    2 mm radial wall that only the fingers reach; no sample touches it."""
    a1 = np.radians(np.arange(-30.0, 120.1, 12.5))             # samples at …, 57.5°, 70°, …
    q = np.tile(irb6.home(), (a1.size, 1))
    q[:, 0] = a1
    a = np.radians(63.75)                                        # half-way between samples
    wall = Box("WALL", (0.91 * np.cos(a), 0.91 * np.sin(a), 1.15), (0.18, 0.002, 0.1), a)
    world = World(irb6_model, Scene((wall,)))
    assert not world.in_collision_batch(q).any()                # no sample touches the wall
    with pytest.raises(CollisionRefused) as info:
        check_trajectory(world, q, 0.1)
    hit = info.value.collision
    assert info.value.kind == "collision" and hit.other == "WALL" and hit.link == "gripper"
    # the fingers (46.9 mm along the turn, 147 mm long, 30 mm off the tool axis) cross the
    # wall 1.97° askew (asin(0.030 / 0.872 m)): their extent across it is
    # 46.9·cos 1.97° + 147.5·sin 1.97° = 52.0 mm, so the deepest penetration is
    # (52.0 + 2)/2 = 27.0 mm
    assert hit.depth == pytest.approx(0.0270, abs=0.0015)
    # the motion sampled 25 times finer: the first contact at the same time
    fine = np.tile(irb6.home(), (301, 1))
    fine[:, 0] = np.radians(np.linspace(-30.0, 120.0, 301))
    assert first_collision(world, fine, 0.1 / 25).time == pytest.approx(hit.time, abs=1e-3)
    assert str(info.value) == f"link 'gripper' hits WALL at t = {hit.time:.3f} s " \
                              f"(penetration {hit.depth * 1000:.0f} mm)"


def test_message_form():
    world = World(point_robot(), Scene((Box("WALL", (0.5, 0, 0.5), (0.1, 1, 1)),), floor=False))
    q = np.linspace([0.0, 0.0, 0.5], [1.0, 0.0, 0.5], 101)
    hit = first_collision(world, q, 0.01)
    # the ball's centre stops at most 1 mm of travel past first contact, at x = 0.40 m
    # deepest in the sampled contact: the centre at x = 0.5 → 100 mm (50 mm box half + r)
    assert hit.depth == pytest.approx(0.100, abs=1e-6)
    assert hit.message() == f"link 'ball' hits WALL at t = {hit.time:.3f} s (penetration 100 mm)"
    assert hit.time == pytest.approx(0.01 * 40, abs=0.01 * 0.1)


def test_clearance_violation_time_and_message():
    box = Box("BOX", (1.0, 0.0, 0.5), (0.2, 0.2, 0.2))
    world = World(point_robot(), Scene((box,), floor=False, clearance=0.05))
    q = np.linspace([0.0, 0.0, 0.5], [0.7, 0.0, 0.5], 8)        # stops 150 mm before the box
    hit = first_collision(world, q, 1.0)
    # distance = 0.9 − x − r; it reaches the clearance 0.05 at x = 0.80: never
    assert hit is None
    q = np.linspace([0.0, 0.0, 0.5], [0.82, 0.0, 0.5], 83)      # 10 mm per second
    hit = first_collision(world, q, 1.0)
    assert hit is not None and hit.depth == 0.0 and hit.clearance == 0.05
    assert hit.time == pytest.approx(80.0, abs=0.1 + 1e-9)      # x = 0.80 at t = 80 s
    assert "comes within 50 mm of BOX" in hit.message()
    assert "(clearance 50 mm)" in hit.message()


@pytest.mark.parametrize("gap, free", [(0.104, True), (0.098, False)])
def test_narrow_gap(gap, free):
    # two boxes leave a slot of width `gap` around y = 0; the ball (Ø 100 mm) goes through
    left = Box("LEFT", (0.5, gap / 2 + 0.25, 0.5), (0.1, 0.5, 1.0))
    right = Box("RIGHT", (0.5, -gap / 2 - 0.25, 0.5), (0.1, 0.5, 1.0))
    world = World(point_robot(), Scene((left, right), floor=False))
    q = np.linspace([0.0, 0.0, 0.5], [1.0, 0.0, 0.5], 3)
    hit = first_collision(world, q, 1.0)
    assert (hit is None) == free
    if not free:
        assert hit.other in ("LEFT", "RIGHT") and hit.distance < 0


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-0.2, 1.2), min_size=9, max_size=9),
       st.floats(0.0, 0.03))
def test_no_violation_deeper_than_1mm_is_missed(coords, clearance):
    """Cross-check against the closed form on a dense grid: when the straight motion
    gets deeper than 1 mm inside the clearance somewhere, the check finds a violation;
    and any violation it reports is one by the closed form."""
    box = Box("B", (0.5, 0.5, 0.5), (0.3, 0.2, 0.4))
    world = World(point_robot(), Scene((box,), floor=False, clearance=clearance))
    q = np.array(coords).reshape(3, 3)
    dense = np.concatenate([np.linspace(q[i], q[i + 1], 4001) for i in range(2)])
    d = sphere_box_distance(dense, box.centre, box.size) - clearance
    deep = d.min() < -1e-3
    shallow_only = d.min() >= 0
    assume(deep or shallow_only)
    hit = first_collision(world, q, 1.0)
    assert (hit is not None) == deep
    if hit is not None:
        s = hit.time
        i = min(int(s), 1)
        x = q[i] + (s - i) * (q[i + 1] - q[i])
        assert sphere_box_distance(x, box.centre, box.size)[0] - clearance < 1e-9


def test_a_short_graze_just_deeper_than_1mm_is_found():
    """A ball of 5 mm radius passes a sphere of 5 mm radius 8.5 mm off centre: it is
    inside for an 11 mm stretch only (chord 2·√(10² − 8.5²) mm), 1.5 mm deep at most,
    and the motion is two samples 1 m apart."""
    from robolang.scene import Sphere
    world = World(point_robot(0.005), Scene((Sphere("S", (0.5, 0.0085, 0.5), 0.005),),
                                            floor=False))
    q = np.array([[0.0, 0.0, 0.5], [1.0, 0.0, 0.5]])
    hit = first_collision(world, q, 1.0)
    assert hit is not None and hit.other == "S"
    # entry where (x − 0.5)² + 8.5² = 10² (mm): x = 0.5 − 0.0052678 m, at 1 m/s
    assert hit.time == pytest.approx(0.5 - np.sqrt(0.01 ** 2 - 0.0085 ** 2), abs=1e-4)
    assert hit.depth == pytest.approx(0.0015, abs=2e-4)


@pytest.mark.parametrize("q, dt, match", [
    (np.zeros((3, 2)), 0.1, "joint vectors have 3 values"),
    (np.full((3, 3), np.nan), 0.1, "NaN or infinite"),
    (np.zeros((3, 3)), 0.0, "dt must be a positive number"),
    (np.zeros(3), 0.1, r"q must have shape \(m, n\)"),
])
def test_bad_motions_are_refused_with_a_message(q, dt, match):
    from robolang.errors import InputError
    world = World(point_robot(), Scene(floor=False))
    with pytest.raises(InputError, match=match):
        first_collision(world, q, dt)
