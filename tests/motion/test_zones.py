"""Per-via blend half-widths (docs/motion.md, "Blends per via") and distance blends
(docs/motion.md, "Distance blends"). Every expected value is derived by hand in the
comments from Paul's formulas and the IRB-6's limits (docs/irb6.md), never from the code
under test."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from robolang.errors import InputError, MotionRefused
from robolang.motion import (CartesianRequest, JointRequest, cartesian_via, compute, joint_via,
                             request_from_arrays, request_to_arrays, shortest_time)
from robolang.motion.shortest import joint_peaks, kinematic_violation
from robolang.motion.zones import largest_zone, zone_blends, zone_overlap
from robolang.robot.irb6 import IRB6, abb_to_dh


def abb(*deg):
    return abb_to_dh(np.radians(np.array(deg, dtype=float)))


# ----------------------------------------------------------------- Paul's blends per via
def test_equal_blends_give_the_trajectory_of_tacc_bit_for_bit():
    P = np.array([[0.0, 0.3], [0.5, 0.4], [0.9, -0.2], [1.2, 0.1]])
    a = joint_via(P, [1.5, 1.0, 1.5], tacc=0.2)
    b = joint_via(P, [1.5, 1.0, 1.5], tacc=0.2, blends=[0.2, 0.2])
    for f in ("t", "q", "qd", "qdd"):
        assert np.array_equal(getattr(a, f), getattr(b, f)), f


def test_one_via_blend_by_hand():
    # points 0 -> 1 -> 3 in 1.2 s + 1.0 s, tacc 0.2 at the ends, 0.1 at the via:
    # corners s0 = 0.2, s1 = 1.2, s2 = 2.2 - 0.2 = 2.0; lines v1 = 1/1.0 = 1,
    # v2 = 2/0.8 = 2.5; the via's blend spans [1.1, 1.3] (half-width 0.1, not 0.2)
    tr = joint_via(np.array([[0.0], [1.0], [3.0]]), [1.2, 1.0], tacc=0.2, dt=0.001,
                   blends=[0.1])
    at = lambda t: int(round(t / 0.001))
    # on the line before the blend: q = 1 - v1·(1.2 - t); after it q = 1 + v2·(t - 1.2)
    assert tr.q[at(1.05), 0] == pytest.approx(0.85, abs=1e-12)
    assert tr.q[at(1.1), 0] == pytest.approx(0.9, abs=1e-12)
    assert tr.qd[at(1.08), 0] == pytest.approx(1.0, abs=1e-12)
    assert tr.q[at(1.35), 0] == pytest.approx(1.0 + 2.5 * 0.15, abs=1e-12)
    assert tr.qd[at(1.32), 0] == pytest.approx(2.5, abs=1e-12)
    # at the corner time h = 1/2: q = P1 + Δv·τ·(3/16) = 1 + 1.5·0.1·3/16
    assert tr.q[at(1.2), 0] == pytest.approx(1.0 + 1.5 * 0.1 * 3 / 16, abs=1e-12)
    # peak acceleration 3/4·Δv/τ = 0.75·1.5/0.1 = 11.25 (with tacc 0.2 it would be 5.625)
    assert tr.qdd[at(1.2), 0] == pytest.approx(11.25, abs=1e-9)
    # the start blend keeps tacc: 3/4·v1/tacc = 3.75 at t = tacc
    assert tr.qdd[at(0.2), 0] == pytest.approx(3.75, abs=1e-9)


def test_blends_that_do_not_fit_are_refused():
    # segment 2 lies between two vias: its line needs τ1 + τ2 = 0.3 + 0.3 > 0.5
    with pytest.raises(MotionRefused) as e:
        joint_via(np.array([[0.0], [1.0], [2.0], [3.0]]), [1.0, 0.5, 1.0], blends=[0.3, 0.3])
    assert e.value.kind == "tacc" and e.value.min_time == pytest.approx(0.6)
    # and the request's check says the same before planning
    v = kinematic_violation(IRB6(), JointRequest(np.zeros((4, 5)) + np.arange(4)[:, None] * 0.01,
                                                 [1.0, 0.5, 1.0], blends=[0.3, 0.3]))
    assert v["kind"] == "tacc" and v["segment"] == 1 and v["rule_time"] == pytest.approx(0.6)


def test_a_blend_below_one_servo_period_is_refused():
    q = abb(0, 0, 0, 0, 0)
    P = np.stack([q, q + 0.01, q + 0.02])
    v = kinematic_violation(IRB6(), JointRequest(P, [1.0, 1.0], blends=[0.0005]))
    assert v["kind"] == "tacc" and "servo period" in v["message"]


def test_joint_peaks_use_each_via_blend(irb6):
    # the waist alone: 0 -> 10° -> 30° in 1.2 s + 1.2 s, tacc 0.2, via blend 0.05:
    # lines 10°/1.0 s and 20°/1.0 s; the via's peak acceleration ¾·10°/s / 0.05 s = 150°/s²
    P = np.stack([abb(0, 0, 0, 0, 0), abb(10, 0, 0, 0, 0), abb(30, 0, 0, 0, 0)])
    _, W, A = joint_peaks(irb6, P, [1.2, 1.2], 0.2, blends=[0.05])
    assert math.degrees(A[1, 0]) == pytest.approx(150.0)
    assert math.degrees(A[0, 0]) == pytest.approx(0.75 * 10.0 / 0.2)
    assert math.degrees(A[2, 0]) == pytest.approx(0.75 * 20.0 / 0.2)


def test_shortest_time_with_a_via_blend_by_hand():
    # no torque limit, so the kinematic bound decides. The waist 0 -> 0.5 -> 1.0 rad,
    # segment 1 fixed at 2.0 s (line 1.8 s: w = 0.5/1.8), tacc 0.2, via blend 0.05; segment
    # 2 free, u = 1/L with L = T2 - 0.2:
    #   speed 0.5·u ≤ 95°/s; the via blend ¾·|0.5·u − w|/0.05 ≤ 400°/s²;
    #   the stop's ¾·0.5·u/0.2 ≤ 400°/s²; the fit L ≥ 0.05 + 0.2
    # the via blend binds: 0.5·u ≤ w + (4/3)·0.05·400° → T2 = 1/u + 0.2
    robot = IRB6(tau_max=np.full(5, np.inf))
    w = 0.5 / 1.8
    u = (w + 4.0 / 3.0 * 0.05 * math.radians(400.0)) / 0.5
    assert u < math.radians(95.0) / 0.5 and u < 4.0 / 3.0 * 0.2 * math.radians(400) / 0.5
    expected = math.ceil((1.0 / u + 0.2) * 1000.0 - 1e-6) / 1000.0
    P = np.stack([abb(0, 0, 0, 0, 0), abb(math.degrees(0.5), 0, 0, 0, 0),
                  abb(math.degrees(1.0), 0, 0, 0, 0)])
    times, chosen = shortest_time(robot, JointRequest(P, [2.0, 1.0], blends=[0.05]), 1)
    assert chosen == (1,) and times[1] == pytest.approx(expected)
    # with tacc at the via (0.2) the via blend allows more: the speed limit binds then
    times0, _ = shortest_time(robot, JointRequest(P, [2.0, 1.0]), 1)
    assert times0[1] < times[1]


# ----------------------------------------------------------------- requests and the wire
def test_blends_travel_in_the_canonical_form_and_are_validated():
    P = np.stack([abb(0, 0, 0, 0, 0), abb(10, 0, 0, 0, 0), abb(30, 0, 0, 0, 0)])
    kind, params, arrays = request_to_arrays(JointRequest(P, [1.2, 1.2], blends=[0.05]))
    assert sorted(arrays) == ["blends", "points", "times"] and "blends" not in params
    back = request_from_arrays(kind, params, arrays)
    assert back.blends.tolist() == [0.05]
    # without blends the canonical form is the one of before (no "blends" at all)
    _, p0, a0 = request_to_arrays(JointRequest(P, [1.2, 1.2]))
    assert sorted(a0) == ["points", "times"] and sorted(p0) == ["dt", "tacc"]
    for bad in (np.array([0.05, 0.05]), np.array([-0.1]), np.array([np.nan]),
                np.array([[0.05]]), np.array([0.0])):
        with pytest.raises(InputError):
            request_from_arrays(kind, params, dict(arrays, blends=bad))
    with pytest.raises(InputError):               # a scalar is not one per via
        request_from_arrays(kind, dict(params, blends=0.05),
                            {k: v for k, v in arrays.items() if k != "blends"})


def test_server_computes_a_request_with_blends():
    from robolang.server.messages import compute_message, request_from_message
    P = np.stack([abb(0, 0, 0, 0, 0), abb(10, 0, 0, 0, 0), abb(30, 0, 0, 0, 0)])
    msg = compute_message(JointRequest(P, [1.2, 1.2], blends=[0.05]), 3)
    req = request_from_message(msg)
    assert req.blends.tolist() == [0.05]


# ----------------------------------------------------------------- distance blends
def test_zone_blend_uses_the_faster_line():
    # A -> B: 200 mm in 2 s (line 1.8 s after the start's tacc 0.2): 111.1 mm/s;
    # B -> C: 100 mm in 2 s (line 1.8 s before the stop): 55.6 mm/s. ZONE 20 mm:
    # τ = 20 / 111.1 = 0.18 s, so the blend starts 20 mm before B and ends 10 mm after it
    p = np.array([[0.85, -0.1, 0.9], [0.85, 0.1, 0.9], [0.85, 0.1, 1.0]])
    tau = zone_blends(p, [2.0, 2.0], 0.2, [0.02], 0.001)
    assert tau[0] == pytest.approx(0.02 / (0.2 / 1.8))
    # a via without a zone keeps tacc; a tiny zone stops at one servo period
    assert zone_blends(p, [2.0, 2.0], 0.2, [0.0], 0.001)[0] == 0.2
    assert zone_blends(p, [2.0, 2.0], 0.2, [1e-6], 0.001)[0] == 0.001


def test_cartesian_zone_blend_path_by_hand(irb6):
    # the corner of the test above, traced by the TCP (a Cartesian via motion)
    from tests.motion.conftest import irb6_target
    poses = np.stack([irb6_target(irb6, 850, -100, 900, 0, 0),
                      irb6_target(irb6, 850, 100, 900, 0, 0),
                      irb6_target(irb6, 850, 100, 1000, 0, 0)])
    q0 = irb6.ikine(poses[0])
    v1, v2 = 0.2 / 1.8, 0.1 / 1.8
    tau = 0.02 / v1                                      # 0.18 s
    tr = cartesian_via(irb6, poses, [2.0, 2.0], q0=q0, blends=[tau])
    p = np.asarray(irb6.fkine(tr.q))[:, :3, 3]
    B = poses[1, :3, 3]
    t = tr.t
    before = t <= 2.0 - tau
    after = t >= 2.0 + tau
    blend = ~before & ~after
    # outside the blend the TCP is on the lines (x = 850, and z = 900 or y = 100)
    assert np.all(np.abs(p[before, 2] - 0.9) < 1e-6) and np.all(np.abs(p[:, 0] - 0.85) < 1e-6)
    assert np.all(np.abs(p[after & (t < 3.8), 1] - 0.1) < 1e-6)
    # the blend starts 20 mm before B on the incoming (faster) line, ends 10 mm after it
    i0 = int(np.argmin(np.abs(t - (2.0 - tau))))
    i1 = int(np.argmin(np.abs(t - (2.0 + tau))))
    assert np.linalg.norm(p[i0] - B) == pytest.approx(0.02, abs=1e-6)
    assert np.linalg.norm(p[i1] - B) == pytest.approx(0.01, abs=1e-6)
    # the whole blend stays within the zone: |a|·v_in + |b|·v_out ≤ τ·max(v) = 20 mm
    assert np.all(np.linalg.norm(p[blend] - B, axis=1) <= 0.02 + 1e-6)
    # at the corner time (h = ½): B + (3/16)·τ·Δv, Δv = (0, −v1, v2)
    k = int(np.argmin(np.abs(t - 2.0)))
    want = B + 3.0 / 16.0 * tau * np.array([0.0, -v1, v2])
    assert np.allclose(p[k], want, atol=1e-6)


@settings(max_examples=40, deadline=None)
@given(st.floats(0.001, 0.3), st.floats(0.001, 0.3), st.floats(0.5, 3.0), st.floats(0.5, 3.0),
       st.floats(0.1, 1.0), st.floats(0.0, math.pi))
def test_joint_blend_stays_within_the_zone_of_its_line_speeds(la, lb, ta, tb, zf, ang):
    # Paul's blend in any coordinates stays within τ·max(|v_in|, |v_out|) of the via
    # (the offset is a·v_in + b·v_out with |a| + |b| ≤ τ: docs/motion.md); here 3-D
    # "positions" as joints, a corner of angle ang, zone zf·(the shorter leg)
    P = np.array([[0.0, 0.0, 0.0], [la, 0.0, 0.0],
                  [la + lb * math.cos(ang), lb * math.sin(ang), 0.0]])
    d = zf * 0.5 * min(la, lb)
    tau = float(zone_blends(P, [ta, tb], 0.2, [d], 0.001)[0])
    assume(zone_overlap(P, [ta, tb], 0.2, [d]) is None)
    assume(tau > 0.001)              # not held at the one-servo-period minimum
    tr = joint_via(P, [ta, tb], tacc=0.2, blends=[tau])
    inside = np.abs(tr.t - ta) <= tau
    dist = np.linalg.norm(tr.q[inside] - P[1], axis=1)
    assert np.all(dist <= d * (1 + 1e-9) + 1e-12)
    # and the blend reaches the zone's edge on the faster line
    # (the nearest sample is at most dt/2 from the blend's edge: v·dt/2 off)
    v1, v2 = la / (ta - 0.2), lb / (tb - 0.2)
    edge = np.abs(tr.t - (ta - tau)) <= 0.5e-3 if v1 >= v2 else \
        np.abs(tr.t - (ta + tau)) <= 0.5e-3
    assume(edge.any())
    assert np.linalg.norm(tr.q[edge][0] - P[1]) == pytest.approx(
        d, abs=max(v1, v2) * 0.5e-3 + 1e-12)


def test_overlap_and_the_largest_zone_by_hand():
    # the square of programs/square.rob: 200 mm sides in 2 s; the start's and the stop's
    # TACC blends cover v·tacc = (200/1.8)·0.2 = 22.2 mm of the first and last sides
    p = np.array([[0.85, -0.1, 0.9], [0.85, 0.1, 0.9], [0.85, 0.1, 1.1],
                  [0.85, -0.1, 1.1], [0.85, -0.1, 0.9]])
    times = [2.0, 2.0, 2.0, 2.0]
    # 150 mm zones: 150 + 150 > 200 on the second side (vias 0 and 1)
    bad = zone_overlap(p, times, 0.2, [0.15, 0.15, 0.15])
    assert bad["segment"] == 1 and (bad["left"], bad["right"]) == (0, 1)
    assert bad["left_zone"] and bad["right_zone"] and bad["length"] == pytest.approx(0.2)
    # between two zone vias at most 100 mm each; beside the start 200 − 22.2 = 177.8
    assert bad["largest"] == pytest.approx(0.1)
    assert zone_overlap(p, times, 0.2, [0.1, 0.1, 0.1]) is None
    assert largest_zone(p[:3], [2.0, 2.0], 0.2, [0.05]) == pytest.approx(0.2 - 0.2 / 1.8 * 0.2)
    bad = zone_overlap(p[:3], [2.0, 2.0], 0.2, [0.19])
    assert bad["segment"] == 0 and bad["left"] == -1 and not bad["left_zone"]
    assert bad["left_length"] == pytest.approx(0.2 / 1.8 * 0.2)
    # a via without a zone next to a zone via counts its TACC blend (v·tacc)
    bad = zone_overlap(p, times, 0.2, [0.0, 0.19, 0.0])
    assert bad["segment"] == 1 and not bad["left_zone"] and bad["right_zone"]
    assert largest_zone(p, times, 0.2, [0.0, 0.19, 0.0]) == pytest.approx(0.2 - 0.2 / 2.0 * 0.2)


def test_a_zoned_cartesian_request_is_computed_and_checked(irb6):
    from tests.motion.conftest import irb6_target
    poses = np.stack([irb6_target(irb6, 850, -100, 900, 0, 0),
                      irb6_target(irb6, 850, 100, 900, 0, 0),
                      irb6_target(irb6, 850, 100, 1100, 0, 0)])
    q0 = irb6.ikine(poses[0])
    tr = compute(irb6, CartesianRequest(poses, [2.0, 2.0], q0, blends=[0.18]))
    assert tr.duration == pytest.approx(4.0)


def test_cache_key_tells_blends_apart(irb6):
    from robolang.control.cache import cache_key
    P = np.stack([abb(0, 0, 0, 0, 0), abb(10, 0, 0, 0, 0), abb(30, 0, 0, 0, 0)])
    plain = cache_key(irb6, JointRequest(P, [1.2, 1.2]))
    # a motion without vias: an empty blends array is the same request as none
    one = cache_key(irb6, JointRequest(P[:2], [1.2]))
    assert one == cache_key(irb6, JointRequest(P[:2], [1.2], blends=np.zeros(0)))
    a = cache_key(irb6, JointRequest(P, [1.2, 1.2], blends=[0.05]))
    b = cache_key(irb6, JointRequest(P, [1.2, 1.2], blends=[0.06]))
    assert len({plain, a, b}) == 3
