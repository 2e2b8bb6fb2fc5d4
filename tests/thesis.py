"""The thesis program's targets, read from programs/thesis.rob (their one source).

``CALLS`` are the program's motion statements as ``(statement, (x, y, z, t4, t5), t)``,
``TARGETS`` their targets, in program order (mm and ABB degrees, seconds).
"""

import re
from pathlib import Path

TEXT = (Path(__file__).resolve().parent.parent / "programs" / "thesis.rob").read_text(
    encoding="utf-8")
CALLS = tuple((m.group(1), tuple(float(v) for v in m.group(2).split()[:5]),
               float(m.group(2).split()[5]))
              for m in re.finditer(r"^\d+ (JVIA|JPOS|CVIA|CPOS) ((?:\S+ ){5}\S+)$", TEXT, re.M))
TARGETS = tuple(c[1] for c in CALLS)
assert len(CALLS) == 4, TEXT
