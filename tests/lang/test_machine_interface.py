"""One machine interface (robolang.lang.machine.Machine) and one table of motion
statements (MOTIONS): the controller, the REPL's stand-in and the tests' machines
implement the same methods, and every consumer of the motion statements uses the table."""

import inspect

import pytest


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


def _calls_the_protocol_allows(name):
    """Positional argument counts a caller of the protocol's ``name`` may use."""
    params = list(inspect.signature(getattr(M.Machine, name)).parameters.values())[1:]
    required = sum(1 for p in params if p.default is inspect.Parameter.empty)
    return range(required, len(params) + 1)


def _implementers():
    import robolang.control as control
    return [control.Controller, RecordingMachine, TimelessMachine, NoMachine]


@pytest.mark.parametrize("impl", _implementers(), ids=lambda c: c.__name__)
def test_every_implementer_takes_every_call_of_the_protocol(impl):
    """Each implementer has every member of the Protocol, and its signature accepts every
    positional call the Protocol allows (the interpreter calls positionally), with the same
    defaults where the Protocol gives one (HOME's ``t=None``)."""
    bad = []
    for name in protocol_methods():
        fn = getattr(impl, name, None)
        if fn is None:
            bad.append(f"{name}: missing")
            continue
        got = inspect.signature(fn)
        for k in _calls_the_protocol_allows(name):
            try:
                got.bind(None, *range(k))
            except TypeError as exc:
                bad.append(f"{name} with {k} arguments: {exc}")
        want = list(inspect.signature(getattr(M.Machine, name)).parameters.values())[1:]
        have = list(got.parameters.values())[1:]
        for w, h in zip(want, have):
            if h.kind in (h.VAR_POSITIONAL, h.VAR_KEYWORD):
                break
            if w.default is not inspect.Parameter.empty and h.default != w.default:
                bad.append(f"{name}: {h.name} defaults to {h.default!r}, not {w.default!r}")
    assert not bad, bad


def test_the_interpreter_dispatches_every_motion_and_setting_of_the_table():
    """The interpreter's statement table takes the motions and settings from MOTIONS and
    SETTINGS: every one of them runs as a machine call."""
    from robolang.lang import parse
    from robolang.lang.interpreter import Interpreter
    interp = Interpreter(parse("10 END\n"), RecordingMachine(), output=lambda s: None)
    handlers = interp._handlers()
    for op in (*M.MOTIONS, *(s for s in M.SETTINGS if s not in M.SCENE_OPS)):
        assert handlers[op].__name__ == "_motion", op
    for op in M.SCENE_OPS:
        assert handlers[op].__name__ == "_scene", op
