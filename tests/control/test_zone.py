"""ZONE d on the controller (docs/language.md, *ZONE*): each via's blend half-width from
the segment speeds, ?ZONE OVERLAP naming both corners and a largest zone that passes,
ZONE 0 requests without blends, time-less motions slowed for sharp zones. Expected values
are derived by hand in the comments."""

import pytest

from robolang.control.controller import Controller
from robolang.errors import InputError, MotionRefused, RefusalKind
from robolang.lang.errors import ERROR_NUMBERS

SQUARE = [(850, 100, 900, 0, 0), (850, 100, 1100, 0, 0), (850, -100, 1100, 0, 0)]
START = (850, -100, 900, 0, 0)


def square(c, zone, line=40):
    c.line = 20
    c.jpos(START, 3)
    c.zone(zone)
    for k, tg in enumerate(SQUARE):
        c.line = line + 10 * k
        c.cvia(tg, 2)
    c.line = line + 30
    c.cpos(START, 2)


@pytest.fixture
def ctl(robot, server, sink):
    c = Controller(robot, server=server, check_only=True, trace=sink)
    c.ipretraj()
    yield c
    c.close()


def test_zone_blends_follow_the_segment_speeds(ctl, sink):
    # sides of 200 mm in 2 s; the first and the last lose tacc 0.2 s to the start and the
    # stop: 200/1.8 = 111.1 mm/s, the others 100 mm/s. ZONE 20: τ = 20 mm / the faster line
    # = 0.180 s at the first and the last via, 0.200 s at the middle one
    square(ctl, 20)
    line = [s for s in sink.lines if s.startswith("CPOS")][-1]
    assert "blends 0.180 0.200 0.180 s" in line


def test_zone_overlap_names_both_vias_and_a_largest_zone_that_passes(ctl):
    # 150 + 150 mm zones on a 200 mm side: 100 mm too much; two zones fit 200/2 = 100 mm
    # (the first and last sides leave 200 − 22.2 mm beside the start's and stop's blends)
    with pytest.raises(MotionRefused) as e:
        square(ctl, 150)
    assert e.value.kind is RefusalKind.ZONE and e.value.kind.code == "ZONE OVERLAP"
    msg = str(e.value)
    assert msg.startswith("the zones of the vias in lines 40 and 50 (150.0 and 150.0 mm) "
                          "overlap on a 200.0 mm segment by 100.0 mm")
    assert msg.endswith("(largest zone that fits: 100 mm)")
    assert e.value.limit == pytest.approx(0.1)
    square(ctl, 100)                      # the value named passes


def test_zone_beside_the_start_counts_its_tacc_blend(ctl):
    # one via 200 mm from the start: the start's blend covers (200/1.8)·0.2 = 22.2 mm, so
    # the largest zone is 177.7 mm (rounded down so that it passes); 190 mm does not fit
    ctl.jpos(START, 3)
    ctl.zone(190)
    ctl.line = 30
    ctl.cvia(SQUARE[0], 2)
    ctl.line = 40
    with pytest.raises(MotionRefused) as e:
        ctl.cpos(SQUARE[1], 2)
    msg = str(e.value)
    assert msg.startswith("the start of the motion (its TACC blend covers 22.2 mm) and the "
                          "zone of the via in line 30 (190.0 mm) overlap")
    assert msg.endswith("(largest zone that fits: 177.7 mm)")
    ctl.zone(177.7)
    ctl.cvia(SQUARE[0], 2)
    ctl.cpos(SQUARE[1], 2)


def test_zone_0_asks_for_the_time_blends(ctl, sink):
    ctl.zone(50)
    ctl.zone(0)
    square(ctl, 0)
    assert any(s == "ZONE 0: time blends (TACC)" for s in sink.lines)
    assert not any("blends" in s for s in sink.lines if s.startswith("CPOS"))
    assert not any("zone" in s for s in sink.lines if "VIA" in s)


def test_a_zone_applies_to_the_vias_given_after_it(ctl, sink):
    # the first via keeps its time blend (tacc 0.200 s) although ZONE comes before the CPOS
    ctl.jpos(START, 3)
    ctl.cvia(SQUARE[0], 2)
    ctl.zone(20)
    ctl.cvia(SQUARE[1], 2)
    ctl.cpos(SQUARE[2], 2)
    line = [s for s in sink.lines if s.startswith("CPOS")][-1]
    assert "blends 0.200 0.180 s" in line       # 20 mm / (200 mm / 1.8 s)


def test_timeless_motion_with_sharp_zones_is_slowed_until_it_passes(ctl, sink):
    # a 1 mm zone at a sharp joint corner makes a blend of a few ms: at the times chosen
    # with TACC's blends its acceleration is far over the limits, so the motion is slowed
    # (never refused as too fast)
    ctl.jpos((800, -200, 900, 0, 0), 3)
    ctl.zone(1)
    ctl.jvia((850, 0, 1100, 0, 0), None)
    ctl.jpos((800, 200, 900, 0, 0), None)
    line = [s for s in sink.lines if s.startswith("JPOS 800.00 200.00")][-1]
    assert "shortest with the zones at SPEED 100" in line
    tacc_only = Controller(ctl.robot, server=None, check_only=True)
    try:
        tacc_only.ipretraj()
        tacc_only.jpos((800, -200, 900, 0, 0), 3)
        tacc_only.jvia((850, 0, 1100, 0, 0), None)
        tacc_only.jpos((800, 200, 900, 0, 0), None)
        slow = float(line.split(", ")[1].split()[0])
        fast = tacc_only._motions[-1]["duration_s"]
    finally:
        tacc_only.close()
    assert slow > fast


def test_zone_values_are_checked(ctl):
    for bad in (-1, float("nan"), 1e9, "x"):
        with pytest.raises(InputError):
            ctl.zone(bad)


def test_zone_overlap_is_error_113():
    assert ERROR_NUMBERS["ZONE OVERLAP"] == 113
    assert RefusalKind.of("zone").code == "ZONE OVERLAP"
