"""Names of the simulated plants the servos move, against the controller's model.

A module of its own, with no imports, so that the command line can list the choices without
loading the engine (docs/performance.md, start-up). What each plant is: docs/control.md.
"""

#: The plants, as ``--plant`` and the REPL's ``plant`` take them.
PLANTS = ("exact", "payload", "masses", "payload+masses")
#: The plant of ``robolang run`` and the REPL: link masses and inertias +10 %.
DEFAULT_PLANT = "masses"
