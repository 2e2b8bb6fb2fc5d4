"""``JPOS … AVOID`` without a planner: its own refusal code, ``?NO PLANNER`` (ERR 114),
trappable by ON ERROR (docs/language.md, *AVOID*; docs/scene.md, *Planning*).

OMPL is made missing in subprocesses by a ``sitecustomize`` module on their PYTHONPATH that
refuses to import ``ompl`` — in the controller and, through the inherited environment, in
the embedded compute server and its workers too.
"""

import os
import subprocess
import sys
import textwrap

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MESSAGE = "OMPL is not installed (pip install 'robolang[scene]')"
CELL = """10 BOX Wall 800 0 675 400 20 350
20 JPOS 800 -250 800 -85 0 3.0
"""


@pytest.fixture
def no_ompl(tmp_path):
    """An environment in which ``import ompl`` fails, as it does without the scene extra."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(textwrap.dedent("""
        import sys

        class _NoOMPL:
            def find_spec(self, name, path=None, target=None):
                if name == "ompl" or name.startswith("ompl."):
                    raise ModuleNotFoundError(f"No module named {name!r}", name=name)
                return None

        sys.meta_path.insert(0, _NoOMPL())
    """))
    return dict(os.environ, PYTHONPATH=os.pathsep.join([ROOT, str(site)]))


def run(tmp_path, text, env):
    path = tmp_path / "p.rob"
    path.write_text(text)
    return subprocess.run([sys.executable, "-m", "robolang", "run", str(path), "--no-cache"],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path, env=env)


def test_the_block_works(no_ompl):
    r = subprocess.run([sys.executable, "-c", "from robolang.scene.plan import ompl_available;"
                        " print(ompl_available())"], capture_output=True, text=True,
                       timeout=60, env=no_ompl)
    assert r.stdout.strip() == "False", r.stderr


@pytest.mark.parametrize("ipretraj", [False, True], ids=["controller", "server"])
def test_avoid_without_a_planner_is_no_planner(tmp_path, no_ompl, ipretraj):
    text = ("5 IPRETRAJ\n" if ipretraj else "") + CELL + "30 JPOS 800 250 800 -85 0 AVOID\n"
    r = run(tmp_path, text, no_ompl)
    assert r.returncode == 1
    assert f"\n?NO PLANNER IN 30: {MESSAGE}\n    30 JPOS 800 250 800 -85 0 AVOID\n" in \
        "\n" + r.stderr, r.stderr
    assert "COLLISION" not in r.stderr and "Traceback" not in r.stderr
    if ipretraj:    # the server has no planner either: the controller tried its own
        assert "warning: the compute server has no planner; the controller plans this " \
               f"motion ({MESSAGE})" in r.stderr


def test_no_planner_is_trappable_with_its_own_err(tmp_path, no_ompl):
    text = CELL + ("25 ON ERROR GOTO 100\n30 JPOS 800 250 800 -85 0 AVOID\n40 END\n"
                   "100 PRINT \"trapped\"; ERR; ERL\n110 END\n")
    r = run(tmp_path, text, no_ompl)
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("trapped11430\n")          # PRINT with ; adds no spaces
