"""Browser 3D viewer on viser: the robot live or replayed, with its GUI.

>>> from robolang.viewer import Viewer          # doctest: +SKIP
>>> viewer = Viewer(port=8080)                  # prints its URL
>>> controller = Controller(robot, observers=[viewer])
"""

from .app import Viewer, program_html, recording_robot, report_markdown
from .cli import add_view_arguments, run_view

__all__ = ["Viewer", "add_view_arguments", "program_html", "recording_robot",
           "report_markdown", "run_view"]
