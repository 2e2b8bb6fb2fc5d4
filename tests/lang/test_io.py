"""Digital I/O in the language (DOUT, DIN, WAITDI, ?TIMEOUT) on the recording machine, and
on the controller with an inputs schedule (docs/language.md, *I/O*). Times and values
are worked out by hand from the schedules."""

import pytest

from robolang.errors import InputError
from robolang.lang import Interpreter, parse
from robolang.lang.errors import ProgramRuntimeError
from tests.lang.recording import RecordingMachine


def run(src, m=None, **kw):
    m = m or RecordingMachine()
    out = []
    interp = Interpreter(parse(src, "p.rob"), m, output=out.append, **kw)
    return interp.run(), m, "".join(out), interp


def test_dout_din_waitdi_reach_the_machine():
    m = RecordingMachine()
    m.inputs = {3: 1}
    _, m, out, _ = run("10 DOUT 2, 1\n20 PRINT DIN(3); DIN(4)\n30 WAITDI 3, 1, 5\n40 WAITDI 3 1\n", m)
    assert out == "10\n"
    assert [c for c in m.calls] == [("dout", 2, 1), ("din", 3), ("din", 4),
                                    ("waitdi", 3, 1, 5.0), ("waitdi", 3, 1, None)]


@pytest.mark.parametrize("src, detail", [
    ("10 DOUT 17, 1\n", "DOUT: channel 17; the channels are 1 to 16"),
    ("10 DOUT 1, 2\n", "DOUT: value 2; a digital signal is 0 or 1"),
    ("10 WAITDI 0, 1\n", "WAITDI: channel 0; the channels are 1 to 16"),
    ("10 WAITDI 1, 1, -1\n", "WAITDI needs a timeout >= 0 s, got -1"),
    ("10 PRINT DIN(1.5)\n", "DIN(1.5): the channels are 1 to 16"),
])
def test_bad_channels_and_values(src, detail):
    with pytest.raises(ProgramRuntimeError) as e:
        run(src)
    assert (e.value.code, e.value.detail) == ("ILLEGAL QUANTITY", detail)


def test_timeout_is_trappable():
    src = "10 ON ERROR GOTO 100\n20 WAITDI 1, 1, 2\n30 END\n100 PRINT ERR; \" \"; ERL : RESUME NEXT\n"
    _, _, out, _ = run(src)
    assert out == "111 20\n"
    with pytest.raises(ProgramRuntimeError) as e:
        run("10 WAITDI 1, 1, 2\n")
    assert str(e.value).startswith("?TIMEOUT IN 10: input 1 did not become 1 within 2 s")


@pytest.fixture(scope="module")
def controller_factory():
    import robolang.control as control
    made = []

    def make(inputs=(), **kw):
        c = control.Controller(check_only=True, output=lambda s: None, inputs=inputs, **kw)
        made.append(c)
        return c
    yield make
    for c in made:
        c.close()


def test_controller_waitdi_advances_simulated_time(controller_factory):
    c = controller_factory([(1.25, 1, 1), (3.0, 1, 0), (2.0, 4, 1)])
    assert c.din(1) == 0 and c.status()["time_s"] == 0.0
    assert c.waitdi(1, 1, None) is True
    assert c.status()["time_s"] == pytest.approx(1.25)     # held until the change
    assert c.din(4) == 0                                     # 2.0 s not reached yet
    assert c.waitdi(4, 1, 0.5) is False                      # 1.25 + 0.5 < 2.0
    assert c.status()["time_s"] == pytest.approx(1.75)
    assert c.waitdi(1, 0, 10) is True and c.status()["time_s"] == pytest.approx(3.0)
    assert c.din(4) == 1                                     # passed on the way
    assert c.waitdi(1, 1, None) is False                     # never again: at once
    assert c.status()["time_s"] == pytest.approx(3.0)
    c.dout(16, 1)
    assert c.status()["outputs"] == "0" * 15 + "1"
    io = [(e["t"], e["kind"], e["text"]) for e in c.recording().events
          if e["kind"] in ("input", "output")]
    assert io == [(1.25, "input", "input 1 = 1"), (2.0, "input", "input 4 = 1"),
                  (3.0, "input", "input 1 = 0"), (3.0, "output", "DOUT 16 = 1")]


def test_controller_setdi_and_bad_channels(controller_factory):
    c = controller_factory()
    c.setdi(2, 1)
    assert c.din(2) == 1 and c.waitdi(2, 1, None) is True
    for bad in (0, 17, True, 1.5):
        with pytest.raises(InputError):
            c.din(bad)


def test_inputs_file_parsing():
    from robolang.control.inputs import parse_inputs
    text = "# sensor\n2.5 1 1   # arrives\n\n1.0 3 1\n"
    assert parse_inputs(text, "f.inputs") == [(1.0, 3, 1), (2.5, 1, 1)]
    for line, msg in [("1 2", "f.inputs:1: expected TIME N V"),
                      ("x 1 1", "f.inputs:1: the time must be a number of seconds, got 'x'"),
                      ("1 17 1", "f.inputs:1: the input must be a whole number 1 to 16, got '17'"),
                      ("1 1 2", "f.inputs:1: the value must be 0 or 1, got '2'"),
                      ("-1 1 1", "f.inputs:1: the time must be 0 to 86400 s, got -1")]:
        with pytest.raises(InputError) as e:
            parse_inputs(line, "f.inputs")
        assert str(e.value).startswith(msg), str(e.value)


def test_a_waiting_waitdi_sees_an_input_set_from_outside(controller_factory):
    """An input set from the viewer while WAITDI holds (LiveInputs queues it: the REPL's
    thread is busy) is applied at the hold's next poll, every 50 servo periods (0.05 s at
    1 kHz): the wait ends there, not at its timeout (docs/language.md, *I/O*)."""
    import threading

    from robolang.viewer.io import LiveInputs
    c = controller_factory()
    live = LiveInputs(c.setdi)
    c.input_poll = live.drain
    with live.busy():                                   # the REPL runs the WAITDI
        clicked = threading.Thread(target=live.request, args=(3, 1))   # the browser
        clicked.start()
        clicked.join(5)
        assert c.din(3) == 0                            # queued, not yet applied
        assert c.waitdi(3, 1, 10) is True
        assert c.status()["time_s"] == pytest.approx(0.05)   # the first poll
    events = [(e["t"], e["text"]) for e in c.recording().events if e["kind"] == "input"]
    assert events == [(pytest.approx(0.05), "input 3 = 1")]


def test_waitdi_polls_every_50_periods_and_still_times_out(controller_factory):
    c = controller_factory()
    polls = []

    def poll():
        polls.append(c.status()["time_s"])
        if len(polls) == 3:
            c.setdi(2, 1)
    c.input_poll = poll
    assert c.waitdi(2, 1, 1.0) is True
    assert polls == pytest.approx([0.05, 0.10, 0.15])
    assert c.status()["time_s"] == pytest.approx(0.15)
    polls.clear()
    assert c.waitdi(5, 1, 0.12) is False                # nobody sets input 5
    assert polls == pytest.approx([0.20, 0.25, 0.27])   # the last slice is 20 periods
    assert c.status()["time_s"] == pytest.approx(0.27)
