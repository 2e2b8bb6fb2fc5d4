"""A setting the controller refuses ends `robolang check`'s path where it ends the run
(docs/language.md, *Check mode*): what follows would otherwise be checked under a setting
the program never gets (the old ZONE, no tool, the old frame), a problem or an OK the run
never reaches. Under ON ERROR both go on into the handler alike. Each program's outcome
is worked out by hand: every refused value is past the limit its message names, and the
motion after it is 1500 mm out, beyond the IRB-6's reach."""

import pytest

from robolang import cli

FAR = "1500 0 1000 5 -78 2"

REFUSED = [
    ("ZONE 1e9", "?ILLEGAL QUANTITY IN 10: ZONE needs a distance 0 to 10000 mm, got 1e+09"),
    ("TOOL 2000 0 0", "?ILLEGAL QUANTITY IN 10: TOOL: the tool centre point may lie at most "
                      "1000 mm from the tool axis, got dx 2000, dy 0 (2000 mm)"),
    ("BASE 1e7 0 0 0", "?ILLEGAL QUANTITY IN 10: BASE takes an origin within 1e6 mm and a "
                       "turn within 3600 degrees, got [10000000.0, 0.0, 0.0, 0.0]"),
    ("WAIT 1e9", "?ILLEGAL QUANTITY IN 10: WAIT may last at most 3600 s, got 1e+09 s"),
    ("TACC 0.00001", "?ILLEGAL QUANTITY IN 10: TACC must be at least one servo period "
                     "(0.001 s), got 1e-05 s; the smallest TACC that passes is 0.001 s"),
]


def main(tmp_path, capsys, command, text):
    prog = tmp_path / "p.rob"
    prog.write_text(text)
    code = cli.main([command, str(prog), "--no-cache"])
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("stmt,message", REFUSED)
def test_a_refused_setting_ends_the_check_where_it_ends_the_run(tmp_path, capsys, stmt,
                                                                 message):
    text = f"10 {stmt}\n20 PRINT \"after\"\n30 JPOS {FAR}\n40 END\n"
    code, out, err = main(tmp_path, capsys, "run", text)
    assert code == 1
    assert err.splitlines()[0] == message          # the run ends at line 10
    assert "after" not in out
    code, out, _ = main(tmp_path, capsys, "check", text)
    assert code == 1
    assert [ln for ln in out.splitlines() if ln.startswith("?")] == [message]
    assert out.splitlines()[-2:] == ["p.rob: not reached, so not checked: the motion of line 30",
                                     "p.rob: 1 problem; 0 motions passed the check; nothing moved"]


def test_under_on_error_both_go_into_the_handler(tmp_path, capsys):
    # ZONE refused: the handler RESUMEs NEXT, line 30 is refused too (out of reach), the
    # handler RESUMEs NEXT again, line 40 ENDs: the run ends well, the check lists both
    # errors as trapped and no problem
    text = (f"10 ON ERROR GOTO 100\n20 ZONE 1e9\n30 JPOS {FAR}\n40 END\n"
            "100 PRINT ERR; \" \"; ERL\n110 RESUME NEXT\n")
    code, out, _ = main(tmp_path, capsys, "run", text)
    assert code == 0
    # ERR 5 ILLEGAL QUANTITY, 102 OUT OF REACH (docs/language.md, the ERR table)
    assert out.splitlines()[:2] == ["5 20", "102 30"]
    code, out, _ = main(tmp_path, capsys, "check", text)
    assert code == 0
    assert [ln.split(":")[1] for ln in out.splitlines() if ln.startswith("trapped")] == [
        " ?ILLEGAL QUANTITY IN 20", " ?OUT OF REACH IN 30"]
