"""The browser viewer: a viser server showing a run live or replaying a Recording.

:class:`Viewer` is a Controller observer (``on_start``, ``on_samples``,
``on_event``, ``on_marker``, ``on_finish``). The observer calls only store data
under a lock — they never touch the network, never block and cannot fail on a
client — and a playback thread turns the stored run into scene and GUI updates
at about 30 frames per second. So several browser tabs can watch at once (the
scene is shared by all clients), closing a tab never affects the program, and
when the program stops the last frame stays visible until :meth:`Viewer.close`.
"""

from __future__ import annotations

import collections
import contextlib
import html
import io
import json
import logging
import re
import socket
import sys
import threading
import time

import numpy as np

from ..errors import InputError, RobolangError
from . import geometry as geo
from .cellview import RED, CellView, scene_at, scene_markers
from .io import CHANNELS, IOTimeline, io_html
from .scene import MeshRobotView, RobotView
from .timeline import Samples, Timeline, decimate

log = logging.getLogger(__name__)

TRACE_COLOR = (20, 60, 160)
MARKER_COLORS = {"target": (30, 170, 70), "via": (190, 40, 190)}
#: colour of a planned path (JPOS ... AVOID): its polyline and waypoint spheres
PLAN_COLOR = (235, 140, 0)
PLOT_POINTS = 1500
TRACE_POINTS = 2000
SPEEDS = (0.1, 10.0)
#: A mesh ghost is shown when a frame of the reference is this far (m) from the robot's
#: (closer, the two surfaces would interleave; the *Ghost error ×* slider magnifies less).
GHOST_APART = 0.01


def _plot_series(robot) -> tuple[list[str], np.ndarray]:
    """Joint labels and the factor to display joint coordinates (° for rad, mm for m)."""
    names = list(robot.limit_coordinates.names)
    factor = np.where(robot.sigma == 1, 1000.0, 180.0 / np.pi)
    units = ["mm" if s else "°" for s in robot.sigma]
    return [f"{n} ({u})" for n, u in zip(names, units)], factor


_PALETTE = ("#e6550d", "#3182bd", "#31a354", "#756bb1", "#636363", "#d6616b", "#8c6d31")


def program_html(program: str, line: int) -> str:
    """The program listing as HTML with ``line`` highlighted.

    ``line`` is matched against the BASIC line number at the start of a source
    line ("30 JPOS …"); when no source line carries that number it is taken as
    a 1-based text line index.
    """
    rows = program.splitlines() or ["(no program text)"]
    labels = [re.match(r"\s*(\d+)", r) for r in rows]
    hit = [i for i, m in enumerate(labels) if m and int(m.group(1)) == line]
    cur = hit[0] if hit else (line - 1 if 1 <= line <= len(rows) else -1)
    out = []
    for i, r in enumerate(rows):
        text = html.escape(r) or "&nbsp;"
        if i == cur:
            out.append(f'<div style="background:#ffd8a8;font-weight:bold">&#9654; {text}</div>')
        else:
            out.append(f"<div>&nbsp;&nbsp;{text}</div>")
    return ('<div style="font-family:monospace;font-size:12px;max-height:260px;'
            'overflow-y:auto;white-space:pre">' + "".join(out) + "</div>")


def report_markdown(report: dict) -> str:
    """The run report as a Markdown table (nested values as compact JSON)."""
    if not report:
        return "_The report appears when the run has finished._"
    rows = ["| item | value |", "|---|---|"]
    for k, v in report.items():
        val = v if isinstance(v, (str, int, float)) else json.dumps(v, default=str)
        rows.append(f"| {html.escape(str(k))} | {html.escape(str(val))[:300]} |")
    return "\n".join(rows)


class Viewer:
    """A viser 3D view of a robot run, live (as a Controller observer) or replayed.

    Parameters
    ----------
    host : str
        Interface to bind; loopback by default.
    port : int
        TCP port (0: any free port); viser moves to the next port when taken.
    robot : Robot, optional
        Build the scene now; otherwise at :meth:`on_start` / :meth:`load`.
    fps : float
        Playback frame rate.
    verbose : bool
        Print the URL on start.
    """

    def __init__(self, *, host: str = "127.0.0.1", port: int = 8080, robot=None,
                 fps: float = 30.0, verbose: bool = True):
        import viser

        # a browser tab that closes mid-handshake is not an error worth a traceback
        logging.getLogger("websockets.server").setLevel(logging.CRITICAL)

        _check_bindable(host, port)
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # viser's own banner; we print the URL
                self.server = viser.ViserServer(host=host, port=port, label="robolang",
                                                verbose=False)
        except OSError as exc:
            raise InputError(f"cannot start the viewer on {host}:{port}: {exc}") from exc
        self.url = f"http://{host}:{self.server.get_port()}"
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._dt = 1.0 / float(fps)
        self.robot = None
        self.actual: RobotView | None = None
        self.reference: RobotView | None = None
        self.timeline: Timeline | None = None
        self.program = ""
        self.name = ""
        self.events: list[dict] = []
        self.markers: list[dict] = []
        self.report: dict = {}
        self.finished = False
        self.time = 0.0          # displayed simulated time, s
        self.playing = True
        self.speed = 1.0
        self.error_scale = 1.0
        self._dirty = {"robot", "program", "markers", "events", "report", "plots"}
        self._pending: collections.deque = collections.deque()  # (kind, dict) from observers
        self._shown = (None, None)  # (timeline version, index) last drawn
        self._tool_xyz = np.zeros((0, 3))
        self._last_plot = 0.0
        self._last_trace = 0.0
        self._trace_shown = (None, None)
        self._status_shown = (None, None)
        self._last_status = 0.0
        self._line_shown = None
        self._workspace = None
        self._markers_root = None
        self._cell: CellView | None = None
        self._scene_k = None       # index among the scene markers of the cell drawn (-1: none yet)
        self._red_shown = (None, None)
        self.red_links: frozenset = frozenset()   # link names drawn red now
        self._logged: set[str] = set()
        self._io = IOTimeline()
        self._io_shown = None
        #: inputs (row 0) and outputs (row 1) shown now, channel 1 first
        self.io_state = np.zeros((2, CHANNELS), dtype=int)
        self._set_input = None
        self._build_static()
        if robot is not None:
            self._set_robot(robot)
        self._thread = threading.Thread(target=self._loop, name="robolang-viewer", daemon=True)
        self._thread.start()
        if verbose:
            print(f"robolang viewer: {self.url}", flush=True)

    # ------------------------------------------------------------------ observer API
    def on_start(self, robot, program_text: str = "") -> None:
        """A run begins: reset the timeline, show ``robot`` and the program text."""
        with self._lock:
            self._set_robot(robot)
            self.program = program_text or ""
            self._drain()
            self.events, self.markers, self.report = [], [], {}
            self.finished = False
            self.time = 0.0
            self.playing = True
            self._tool_xyz = np.zeros((0, 3))
            self._scene_k = None
            self._dirty |= {"program", "markers", "events", "report", "plots", "trace"}

    def on_samples(self, t, q_ref, q, grip, line) -> None:
        """Append a chunk of servo samples: ``t (m,)``, ``q_ref, q (m, n)``, ``grip, line (m,)``."""
        tl = self.timeline
        if tl is None:
            raise InputError("the viewer got samples before on_start")
        tl.append(t, q_ref, q, grip, line)

    def on_event(self, event: dict) -> None:
        """Record an event ``{"t", "kind", "text", "line"}`` for the event log (never blocks)."""
        self._pending.append(("events", dict(event)))

    def on_marker(self, marker: dict) -> None:
        """Show a marker ``{"kind", "position": [x, y, z] m, "line", ...}`` (never blocks);
        kinds ``target``, ``via``, ``scene``, ``plan``, their fields: Recording."""
        self._pending.append(("markers", dict(marker)))

    def _drain(self) -> None:
        """Move events and markers from the observer queue into the lists (under the lock)."""
        while self._pending:
            kind, item = self._pending.popleft()
            (self.events if kind == "events" else self.markers).append(item)
            self._dirty.add(kind)

    def on_finish(self, recording) -> None:
        """The run ended: take the recording's full data (torques, report)."""
        self.load(recording, restart=False)

    # ------------------------------------------------------------------ replay
    def load(self, recording, *, restart: bool = True) -> None:
        """Show a whole :class:`~robolang.control.recording.Recording` (or any object with its fields)."""
        robot = recording_robot(recording)
        with self._lock:
            if self.robot is None or restart or robot.n != self.robot.n:
                self._set_robot(robot)
            self.name = getattr(recording, "name", "")
            self.program = recording.program or ""
            self.timeline.replace(recording.t, recording.q_ref, recording.q, recording.grip,
                                  recording.line, getattr(recording, "tau", None))
            self._pending.clear()  # the recording has them all
            self.events = list(recording.events)
            self.markers = list(recording.markers)
            self.report = dict(recording.report)
            self.finished = True
            self._tool_xyz = np.zeros((0, 3))
            self._scene_k = None
            if restart:
                self.time, self.playing = 0.0, True
            self._dirty |= {"program", "markers", "events", "report", "plots", "trace"}

    # ------------------------------------------------------------------ control
    def show_time(self, t: float) -> int:
        """Draw the run at simulated time ``t`` now (pauses playback); returns the sample index."""
        with self._lock:
            self.playing = False
            self.time = float(t)
            return self._render(force=True)

    def wait_played(self, timeout: float | None = None) -> bool:
        """Block until playback has shown the end of a finished run; False on timeout."""
        end = None if timeout is None else time.monotonic() + timeout
        while not self._stop.is_set():
            with self._lock:
                s = self.timeline.snapshot() if self.timeline else None
                if self.finished and s is not None and self.time >= s.duration:
                    return True
            if end is not None and time.monotonic() > end:
                return False
            time.sleep(0.05)
        return False

    def finish(self, *, hold: bool = False) -> None:
        """The program has stopped: keep the last frame up, then close.

        With ``hold`` serve until Ctrl-C. Otherwise, if a browser is watching, let
        playback reach the end of the run (at most the remaining run time at the
        current speed, plus 2 s), then close; with nobody watching close at once.
        """
        try:
            if hold:
                print(f"viewer open at {self.url}; Ctrl-C to quit", flush=True)
                self.hold()
            elif self.client_count():
                with self._lock:
                    s = self.timeline.snapshot() if self.timeline else None
                    left = 0.0 if s is None else max(s.duration - self.time, 0.0) / self.speed
                    self.playing = True
                self.wait_played(timeout=left + 2.0)
        finally:
            self.close()

    def hold(self, seconds: float | None = None) -> None:
        """Keep serving until Ctrl-C (``--hold``, replay), or for ``seconds``."""
        end = None if seconds is None else time.monotonic() + float(seconds)
        try:
            while not self._stop.wait(0.2):
                if end is not None and time.monotonic() >= end:
                    return
        except KeyboardInterrupt:
            pass

    def client_count(self) -> int:
        """Number of browser tabs connected now."""
        return len(self.server.get_clients())

    def close(self) -> None:
        """Stop playback and the server (idempotent)."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=2.0)
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ------------------------------------------------------------------ scene / GUI
    def _build_static(self) -> None:
        sv = self.server
        sv.gui.configure_theme(control_layout="floating", control_width="large",
                               show_logo=False, show_share_button=False)
        sv.scene.set_up_direction("+z")
        # fixed lighting: no environment map (it loads late and washes the colours out)
        sv.scene.configure_environment_map(hdri=None)
        sv.scene.configure_default_lights(enabled=True, cast_shadow=False)
        sv.scene.add_light_hemisphere("/light/sky", sky_color=(255, 255, 255),
                                      ground_color=(110, 110, 120), intensity=1.4)
        sv.scene.add_light_ambient("/light/ambient", intensity=0.5)
        sv.scene.world_axes.visible = False
        self.grid = sv.scene.add_grid("/grid", width=6.0, height=6.0, plane="xy",
                                      cell_size=0.1, section_size=1.0)
        gui = sv.gui
        with gui.add_folder("Run"):
            self.status = gui.add_markdown("_waiting for a run_")
            self.btn_play = gui.add_button("Pause")
            self.btn_restart = gui.add_button("Restart")
            self.sl_speed = gui.add_slider("Speed (×)", min=SPEEDS[0], max=SPEEDS[1], step=0.1,
                                           initial_value=1.0, marks=(0.1, 1.0, 2.0, 5.0, 10.0))
            self.sl_time = gui.add_slider("Time (s)", min=0.0, max=1.0, step=0.001, initial_value=0.0)
            self.program_view = gui.add_html(program_html("", -1))
        self.tab_plots = gui.add_folder("Plots", expand_by_default=False)
        with self.tab_plots:
            self.plot_holder = gui.add_markdown("_no samples yet_")
            self.plots: dict[str, object] = {}
        with gui.add_folder("Scene", expand_by_default=False):
            self.cb_ghost = gui.add_checkbox("Reference ghost", True)
            self.sl_error = gui.add_slider("Ghost error ×", min=1.0, max=100.0, step=1.0,
                                           initial_value=1.0, marks=(1.0, 10.0, 50.0, 100.0),
                                           hint="draw the reference at actual + k·(reference − actual)")
            self.cb_trace = gui.add_checkbox("Tool path", True)
            self.cb_markers = gui.add_checkbox("Targets and via points", True)
            self.cb_workspace = gui.add_checkbox("Workspace limits", False)
            self.events_view = gui.add_markdown("")
        self.io_folder = gui.add_folder("I/O", expand_by_default=False)
        with self.io_folder:
            self.io_view = gui.add_html(io_html(np.zeros((2, CHANNELS), dtype=int)))
        self.cb_din: list = []          # the live inputs' checkboxes (attach_inputs)
        with gui.add_folder("Report", expand_by_default=False):
            self.report_view = gui.add_markdown(report_markdown({}))

        @self.btn_play.on_click
        def _(_):
            with self._lock:
                s = self.timeline.snapshot() if self.timeline else None
                if not self.playing and s is not None and self.finished and self.time >= s.duration:
                    self.time = 0.0
                self.playing = not self.playing

        @self.btn_restart.on_click
        def _(_):
            with self._lock:
                self.time, self.playing = 0.0, True

        @self.sl_speed.on_update
        def _(_):
            self.speed = float(np.clip(self.sl_speed.value, *SPEEDS))

        @self.sl_time.on_update
        def _(event):
            if event.client is not None:  # moved by a user, not by playback
                with self._lock:
                    self.time = float(self.sl_time.value)

        @self.sl_error.on_update
        def _(_):
            with self._lock:
                self.error_scale = float(self.sl_error.value)
                self._shown = (None, None)

        for cb in (self.cb_ghost, self.cb_trace, self.cb_markers, self.cb_workspace):
            cb.on_update(lambda _: self._mark("visibility"))

    def _mark(self, flag: str) -> None:
        with self._lock:
            self._dirty.add(flag)

    def _set_robot(self, robot) -> None:
        """(Re)build the robot nodes for ``robot`` (called under the lock)."""
        if self.robot is not None and robot.fingerprint() == self.robot.fingerprint():
            self.timeline = Timeline(robot.n)
            return
        sc = self.server.scene
        for view in (self.actual, self.reference):
            if view is not None:
                view.root.remove()
        self.robot = robot
        self.timeline = Timeline(robot.n)
        self.actual, self.reference = self._robot_views(robot)
        q0 = robot.home() if hasattr(robot, "home") else np.zeros(robot.n)
        self.actual.set_state(q0)
        self.reference.set_state(q0)
        self._cell = CellView(robot)
        self._red_shown = (None, None)
        if self._workspace is not None:
            self._workspace.remove()
            self._workspace = None
        for plot in self.plots.values():  # their series are per joint
            plot.remove()
        self.plots = {}
        s = geo.robot_scale(robot)
        self.grid.remove()
        self.grid = sc.add_grid("/grid", width=2.0 * np.ceil(s), height=2.0 * np.ceil(s),
                                plane="xy", cell_size=0.1, section_size=0.5)
        centre = robot.fkine_all(q0)[:, :3, 3].mean(axis=0)
        eye = centre + s * np.array([0.6, -0.85, 0.38])  # front right, slightly above
        cam = self.server.initial_camera
        cam.look_at, cam.position, cam.up = tuple(centre), tuple(eye), (0.0, 0.0, 1.0)
        for client in self.server.get_clients().values():
            client.camera.look_at, client.camera.position = tuple(centre), tuple(eye)
        self._shown = (None, None)
        self._dirty |= {"robot", "visibility", "trace"}

    def _robot_views(self, robot) -> tuple[RobotView, RobotView]:
        """The actual robot's drawing and the reference ghost: a URDF robot with its visual
        meshes, any other robot (or a URDF robot whose meshes cannot be loaded: the reason
        is printed once) from its shapes (docs/viewer.md, *URDF robots*)."""
        from ..robot.meshes import load_visual

        try:
            urdf = load_visual(robot)
        except RobolangError as exc:
            self._warn(str(exc))
            urdf = None
        sc = self.server.scene
        if urdf is None:
            return (RobotView(sc, robot, "/actual"),
                    RobotView(sc, robot, "/reference", ghost=True))
        view = MeshRobotView(self.server, robot, "/actual", urdf)
        if view.missing_meshes:
            self._warn(f"{len(view.missing_meshes)} mesh file(s) of the URDF are not on this "
                       f"machine and are not drawn, e.g. {view.missing_meshes[0]}")
        return view, MeshRobotView(self.server, robot, "/reference", urdf, ghost=True)

    def _ghost_visible(self) -> bool:
        """Whether the reference ghost is shown now: when its checkbox is on and, for a
        ghost that cannot be drawn thinner than the robot (meshes), when some frame origin
        of it stands more than :data:`GHOST_APART` m from the robot's."""
        if not self.cb_ghost.value:
            return False
        if not isinstance(self.reference, MeshRobotView):
            return True
        a, r = getattr(self.actual, "world", None), getattr(self.reference, "world", None)
        if a is None or r is None:
            return False
        return bool(np.max(np.linalg.norm(a[:, :3, 3] - r[:, :3, 3], axis=1)) > GHOST_APART)

    def _warn(self, text: str) -> None:
        """Print a viewer notice once per distinct text (stderr)."""
        if text not in self._logged:
            self._logged.add(text)
            print(f"robolang viewer: {text}", file=sys.stderr, flush=True)

    # ------------------------------------------------------------------ playback
    def _loop(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(self._dt):
            now = time.monotonic()
            try:
                with self._lock:
                    self._advance(now - last)
                    self._render()
            except Exception as exc:  # the viewer must never die (nor stop a program)
                key = f"{type(exc).__name__}: {exc}"
                if key not in self._logged:  # once per distinct failure, not 30 times a second
                    self._logged.add(key)
                    log.exception("viewer update failed")
            last = now

    def _advance(self, wall_dt: float) -> None:
        if self.timeline is None:
            return
        s = self.timeline.snapshot()
        if self.playing and len(s.t):
            self.time = min(self.time + wall_dt * self.speed, s.duration)
        self.time = float(np.clip(self.time, 0.0, s.duration))

    def _render(self, force: bool = False) -> int:
        """Bring scene and GUI up to date with the run at ``self.time``; returns the sample index."""
        if self.timeline is None or self.robot is None:
            return -1
        self._drain()
        s = self.timeline.snapshot()
        self._update_panels(s)
        if not len(s.t):
            self._update_io(self._io.last())
            return -1
        i = s.index_at(self.time)
        # the I/O at the shown sample; at the last one every change so far (a live session's
        # inputs set after the last motion)
        self._update_io(self._io.last() if i == len(s.t) - 1 else self._io.at(float(s.t[i])))
        if force or self._shown != (self.timeline.version, i):
            with self.server.atomic():
                self.actual.set_state(s.q[i], s.grip[i])
                k = self.error_scale  # the ghost at q + k·(q_ref − q): k = 1 is the reference
                self.reference.set_state(s.q[i] + k * (s.q_ref[i] - s.q[i]), s.grip[i])
                if isinstance(self.reference, MeshRobotView):
                    self.reference.visible = self._ghost_visible()
            self._shown = (self.timeline.version, i)
        self._update_cell(s, i)
        if self._status_shown != self._shown and (force or time.monotonic() - self._last_status > 0.1):
            self._update_status(s, i)
            self._status_shown = self._shown
        if self._trace_shown != self._shown and (force or time.monotonic() - self._last_trace > 0.1):
            self._update_trace(s, i)
            self._trace_shown = self._shown
        return i

    def _update_cell(self, s: Samples, i: int) -> None:
        """Draw the cell at sample ``i`` and the links of the actual robot that violate it
        red (docs/viewer.md, *The cell*): one check of one configuration per new frame."""
        scenes = scene_markers(self.markers)
        k = scene_at(scenes, float(s.t[i]))
        if k != self._scene_k:
            self._scene_k = k
            self._draw_markers()
        key = (k, id(scenes[k]) if k >= 0 else None, self.timeline.version, i)
        if key == self._red_shown:
            return
        self._red_shown = key
        if k < 0:
            parts, links = frozenset(), frozenset()
        else:
            parts = self._cell.red_parts(scenes[k], s.q[i], s.grip[i])
            links = self._cell.links_of(parts)
        self.actual.set_red(parts, RED)
        self.red_links = links

    def _update_io(self, state: np.ndarray) -> None:
        """Show the inputs and outputs ``(2, 16)`` (docs/viewer.md, *I/O*); only changes
        are sent."""
        key = state.tobytes()
        if key == self._io_shown:
            return
        self._io_shown = key
        self.io_state = state.copy()
        self.io_view.content = io_html(state)
        for cb, v in zip(self.cb_din, state[0]):
            if cb.value != bool(v):
                cb.value = bool(v)

    def attach_inputs(self, set_input) -> None:
        """Let the browser set the digital inputs of a live session: a checkbox per input
        in the I/O panel; a click calls ``set_input(n, v)`` (from the viewer's thread: pass
        :meth:`robolang.viewer.io.LiveInputs.request`). The checkboxes show the inputs at
        the shown time, as the indicators do."""
        with self._lock:
            self._set_input = set_input
            if self.cb_din:
                return
            with self.io_folder:
                self.io_hint = self.server.gui.add_markdown(
                    "_Set an input: it reaches the program as SETDI would._")
                self.cb_din = [self.server.gui.add_checkbox(f"DIN {n}", False)
                               for n in range(1, CHANNELS + 1)]
            for n, cb in enumerate(self.cb_din, start=1):
                cb.on_update(lambda event, n=n, cb=cb: self._on_din(event, n, cb))
            self._io_shown = None

    def _on_din(self, event, n: int, cb) -> None:
        if event.client is None or self._set_input is None:   # set by the viewer itself
            return
        try:
            self._set_input(n, int(bool(cb.value)))
        except RobolangError as exc:
            self._warn(f"DIN {n}: {exc}")

    def _update_status(self, s: Samples, i: int) -> None:
        self._last_status = time.monotonic()
        grip = "closed" if s.grip[i] >= 0.5 else "open"
        err = np.abs(self.robot.limit_coords(s.q_ref[i]) - self.robot.limit_coords(s.q[i])).max()
        state = "finished" if self.finished else "running"
        errors = [e for e in self.events if e.get("kind") == "error"]
        if errors:
            state = f"stopped by an error at {float(errors[-1].get('t', 0.0)):.2f} s"
        self.status.content = (
            f"**{html.escape(self.name or 'live')}** ({state}) — t = {s.t[i]:.3f} s of "
            f"{s.duration:.3f} s  \nline {int(s.line[i])} · gripper **{grip}** · "
            f"max tracking error {np.rad2deg(err):.3f}°")
        if self.sl_time.max != max(s.duration, 1e-3):
            self.sl_time.max = max(s.duration, 1e-3)
        self.sl_time.value = float(round(s.t[i], 3))
        self.btn_play.label = "Pause" if self.playing else "Play"
        if self._line_shown != int(s.line[i]):
            self.program_view.content = program_html(self.program, int(s.line[i]))
            self._line_shown = int(s.line[i])

    def _update_trace(self, s: Samples, i: int) -> None:
        self._last_trace = time.monotonic()
        if len(self._tool_xyz) < len(s.t):
            new = self.robot.fkine(s.q[len(self._tool_xyz):])[:, :3, 3]
            self._tool_xyz = np.concatenate([self._tool_xyz, new])
        idx = decimate(self._tool_xyz[: i + 1], TRACE_POINTS)
        pts = self._tool_xyz[idx]
        if len(pts) < 2:
            pts = np.repeat(self._tool_xyz[i: i + 1], 2, axis=0)
        seg = np.stack([pts[:-1], pts[1:]], axis=1)
        self.trace = self.server.scene.add_line_segments(
            "/trace", seg.astype(np.float32), colors=TRACE_COLOR, thickness=0.01,
            visible=self.cb_trace.value)

    def _update_panels(self, s: Samples) -> None:
        d = self._dirty
        if not d:
            return
        self._dirty = set()
        if "trace" in d:
            self._trace_shown = (None, None)
        if d & {"markers", "visibility", "robot"}:
            self._draw_markers()
        if d & {"visibility", "robot"}:
            self.reference.visible = self._ghost_visible()
            if hasattr(self, "trace"):
                self.trace.visible = self.cb_trace.value
            self._draw_workspace()
        if "events" in d:
            self._io = IOTimeline(self.events)
            rows = [f"- {e.get('t', 0.0):.2f} s · {e.get('kind', '')} · line {e.get('line', -1)} · "
                    f"{html.escape(str(e.get('text', '')))[:120]}" for e in self.events[-12:]]
            self.events_view.content = "**Events**\n\n" + ("\n".join(rows) or "_none_")
        if "report" in d:
            self.report_view.content = report_markdown(self.report)
        if "program" in d:
            self.program_view.content = program_html(self.program, -1)
            self._line_shown = None
            self._status_shown = (None, None)
        if "plots" in d or "robot" in d:
            self._draw_plots(s)
        elif not self.finished and time.monotonic() - self._last_plot > 1.0 and len(s.t):
            self._draw_plots(s)  # live run: refresh the plots about once a second

    def _draw_markers(self) -> None:
        sc = self.server.scene
        if self._markers_root is not None:
            self._markers_root.remove()  # with the markers of an earlier run
        self._markers_root = sc.add_frame("/markers", show_axes=False,
                                          visible=self.cb_markers.value)
        r = 0.6 * geo.link_radius(self.robot)
        scenes = scene_markers(self.markers)
        if scenes:  # the cell at the displayed time (docs/scene.md, *The viewer*)
            # before the first frame is drawn: the cell as the last scene statement left it
            k = len(scenes) - 1 if self._scene_k is None else self._scene_k
            if 0 <= k < len(scenes):
                _draw_obstacles(sc, scenes[k].get("obstacles", ()))
        for k, m in enumerate(self.markers):
            kind = m.get("kind", "target")
            if kind == "scene":
                continue
            if kind == "plan":
                _draw_plan(sc, f"/markers/plan{k}", m.get("waypoints", ()), 0.5 * r)
                continue
            sc.add_icosphere(f"/markers/{kind}{k}", radius=r if kind == "target" else 0.7 * r,
                             color=MARKER_COLORS.get(kind, (120, 120, 120)),
                             position=np.asarray(m["position"], dtype=float), cast_shadow=False)

    def _draw_workspace(self) -> None:
        if self.cb_workspace.value and self._workspace is None:
            seg = geo.workspace_outline(self.robot)
            self._workspace = self.server.scene.add_line_segments(
                "/workspace", seg.astype(np.float32), colors=(90, 150, 230), thickness=0.004)
        if self._workspace is not None:
            self._workspace.visible = self.cb_workspace.value

    def _draw_plots(self, s: Samples) -> None:
        self._last_plot = time.monotonic()
        if not len(s.t):
            return
        labels, factor = _plot_series(self.robot)
        idx = decimate(s.t, PLOT_POINTS)
        t = s.t[idx]
        c = self.robot.limit_coords(s.q[idx]) * factor
        e = (self.robot.limit_coords(s.q_ref[idx]) - self.robot.limit_coords(s.q[idx])) * factor
        data = {"joints": (c, "joint angles"), "error": (e, "tracking error, reference − actual")}
        if s.tau is not None:
            data["torque"] = (s.tau[idx], "joint torques (N·m)")
        self.plot_holder.content = (f"{len(s.t)} samples, {s.duration:.2f} s"
                                    + ("" if s.tau is not None else
                                       " — torques appear when the run has finished"))
        for key, (y, title) in data.items():
            arrays = (t,) + tuple(np.ascontiguousarray(y[:, j]) for j in range(self.robot.n))
            if key in self.plots:
                self.plots[key].data = arrays
                continue
            series = ({"label": "t (s)"},) + tuple(
                {"label": lab if key != "torque" else lab.split(" (")[0],
                 "stroke": _PALETTE[j % len(_PALETTE)], "width": 1.5}
                for j, lab in enumerate(labels))
            with self.tab_plots:
                self.plots[key] = self.server.gui.add_uplot(
                    arrays, series, title=title, scales={"x": {"time": False}}, aspect=1.6)


def _check_bindable(host: str, port: int) -> None:
    """Raise :class:`InputError` unless a TCP server can bind ``host`` (viser would hang)."""
    if not isinstance(port, int) or not 0 <= port <= 65535:
        raise InputError(f"viewer port must be 0 to 65535, got {port!r}")
    try:
        family, _, _, _, addr = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)[0]
        with socket.socket(family, socket.SOCK_STREAM) as sock:
            sock.bind((addr[0], 0))
    except (OSError, UnicodeError) as exc:
        raise InputError(f"the viewer cannot listen on {host!r}: {exc}") from None


def recording_robot(recording):
    """The robot of a Recording (its ``robot()`` method, else ``from_arrays`` of its fields)."""
    try:
        return recording.robot()
    except AttributeError:
        from ..robot import from_arrays
        return from_arrays(recording.robot_meta, recording.robot_arrays)


__all__ = ["Viewer", "program_html", "recording_robot", "report_markdown"]


#: colour of the obstacles of the cell
OBSTACLE_COLOR = (160, 130, 100)


def _draw_obstacles(sc, obstacles) -> None:
    """Boxes, upright cylinders and spheres of a ``"scene"`` marker, under /markers/cell
    (drawn again with the markers)."""
    for k, o in enumerate(obstacles):
        name = f"/markers/cell/{k}_{o.get('name', '')}"
        c = np.asarray(o["centre"], dtype=float)
        shape = o.get("shape")
        if shape == "box":
            yaw = float(o.get("yaw", 0.0))
            sc.add_box(name, color=OBSTACLE_COLOR, dimensions=tuple(o["size"]), position=c,
                       wxyz=(np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)), opacity=0.8)
        elif shape == "cylinder":
            sc.add_cylinder(name, radius=float(o["radius"]), height=float(o["height"]),
                            color=OBSTACLE_COLOR, position=c, opacity=0.8)
        elif shape == "sphere":
            sc.add_icosphere(name, radius=float(o["radius"]), color=OBSTACLE_COLOR,
                             position=c, opacity=0.8)


def _draw_plan(sc, name: str, waypoints, radius: float) -> None:
    """A planned path: the polyline through its waypoints' tool positions ``(k, 3)`` m
    and a small sphere at each waypoint."""
    P = np.asarray(waypoints, dtype=float).reshape(-1, 3)
    if len(P) >= 2:
        seg = np.stack([P[:-1], P[1:]], axis=1).astype(np.float32)
        sc.add_line_segments(name, seg, colors=PLAN_COLOR, thickness=0.006)
    for j, p in enumerate(P):
        sc.add_icosphere(f"{name}_wp{j}", radius=radius, color=PLAN_COLOR, position=p,
                         cast_shadow=False)
