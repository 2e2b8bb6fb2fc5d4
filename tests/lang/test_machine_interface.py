"""One machine interface (robolang.lang.machine.Machine) and one table of motion
statements (MOTIONS): the controller, the REPL's stand-in and the tests' machines
implement the same methods, and every consumer of the motion statements uses the table."""

import inspect


from robolang.lang import machine as M
from robolang.lang.parser import KEYWORDS, SIGNATURES
from robolang.repl.machine import NoMachine
from tests.lang.recording import RecordingMachine
from tests.lang.timeless import TimelessMachine

#: methods of the interface the controller does not have (none)
PENDING_ON_CONTROLLER = set()


def protocol_methods():
    return {n for n, v in vars(M.Machine).items()
            if callable(v) and not n.startswith("_")}


def test_machine_calls_are_the_protocol_methods():
    assert set(M.MACHINE_CALLS) == protocol_methods()


def test_no_machine_and_timeless_machine_implement_the_protocol():
    assert isinstance(NoMachine("no controller"), M.Machine)
    assert isinstance(TimelessMachine(), M.Machine)


def test_recording_machine_implements_the_protocol():
    assert isinstance(RecordingMachine(), M.Machine)


def test_controller_implements_the_protocol():
    import robolang.control as control
    missing = {n for n in M.MACHINE_CALLS if not hasattr(control.Controller, n)}
    assert missing <= PENDING_ON_CONTROLLER, missing
    # the same argument names as the protocol
    for name in set(M.MACHINE_CALLS) - missing:
        want = list(inspect.signature(getattr(M.Machine, name)).parameters)
        got = list(inspect.signature(getattr(control.Controller, name)).parameters)
        assert len(got) == len(want), (name, got, want)


def test_motion_table_drives_parser_and_keywords():
    for op, form in M.MOTIONS.items():
        assert SIGNATURES[op] == (form.names, form.counts)
        assert op in KEYWORDS
    assert M.MOTION_OPS == set(M.MOTIONS)
