"""The recording of a run (control ⇄ viewer contract) and the recorder that builds it.

A :class:`Recording` holds the servo-rate samples of a run (simulated time, reference and
measured DH joint angles, torques, gripper, program line), its events and markers, the
robot (as ``robot.to_arrays()``: a DH table, or a URDF robot's URDF text, tool frame and
built-in name, enough for ``robolang view`` to rebuild it; the URDF file's directory
``robot_dir`` for its meshes) and the run report. It saves to one ``.npz`` file
(float64/int64 arrays, ``allow_pickle=False``) whose ``meta.json`` member is a UTF-8 JSON
document (name, program, robot meta, events, markers, report), written atomically
(temporary file + ``os.replace``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..atomic import atomic_write
from ..errors import RobolangError


def finite(value):
    """``value`` (JSON-able: dicts, lists, numbers, strings) with every infinite or NaN
    float replaced by None, which JSON can hold."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite(v) for v in value]
    return value

RECORDING_FORMAT = "robolang-recording-v1"
_SAMPLES = ("t", "q_ref", "q", "tau", "tau_ff", "grip", "line")


@dataclass
class Recording:
    """A recorded run. Shapes: ``t (M,)``; ``q_ref, q, tau, tau_ff (M, n)``; ``grip, line (M,)``.

    Units SI, DH joint angles in rad, torques N·m; ``grip`` 0 open / 1 closed; ``line`` the
    program line executing (−1 none). ``events``: dicts ``{"t", "kind", "text", "line"}``;
    ``markers``: ``{"kind": "target"|"via", "position": [x, y, z] (m), "line"}``; a
    ``"scene"`` marker adds the cell (``obstacles``, ``floor``, ``clearance``) and the time
    ``t`` (s) it holds from, a ``"plan"`` marker the ``waypoints`` ``[[x, y, z], ...]`` (m)
    of a planned path (docs/scene.md, *The viewer*).
    """

    name: str
    program: str
    robot_meta: dict
    robot_arrays: dict
    t: np.ndarray
    q_ref: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    tau_ff: np.ndarray
    grip: np.ndarray
    line: np.ndarray
    events: list = field(default_factory=list)
    markers: list = field(default_factory=list)
    report: dict = field(default_factory=dict)
    #: Directory of the robot's URDF file, where its meshes are (robot/meshes.py); "" for a
    #: built-in or DH robot. Saved as ``robot_dir`` in ``meta.json`` (absent in older files).
    robot_dir: str = ""

    def robot(self):
        """The robot of the run, rebuilt from :attr:`robot_meta` / :attr:`robot_arrays`
        (a URDF robot's ``urdf_dir`` from :attr:`robot_dir`)."""
        from ..robot import from_arrays
        robot = from_arrays(self.robot_meta, self.robot_arrays)
        if self.robot_dir and hasattr(robot, "urdf_dir"):
            robot.urdf_dir = self.robot_dir
        return robot

    def save(self, path) -> None:
        """Write the recording to ``path`` (``.npz``) atomically."""
        path = Path(path)
        meta = {"format": RECORDING_FORMAT, "name": self.name, "program": self.program,
                "robot_meta": self.robot_meta, "events": self.events,
                "markers": self.markers, "report": self.report}
        if self.robot_dir:
            meta["robot_dir"] = str(self.robot_dir)
        arrays = {k: np.ascontiguousarray(getattr(self, k)) for k in _SAMPLES}
        arrays["grip"] = arrays["grip"].astype(np.float64)
        arrays["line"] = arrays["line"].astype(np.int64)
        for k, v in self.robot_arrays.items():
            arrays[f"robot.{k}"] = np.ascontiguousarray(v, dtype=np.float64)
        arrays["meta.json"] = np.frombuffer(json.dumps(finite(meta), allow_nan=False).encode(),
                                            dtype=np.uint8)
        atomic_write(path, lambda fh: np.savez(fh, **arrays))

    @classmethod
    def load(cls, path) -> "Recording":
        """Read and validate a recording; :class:`RobolangError` on a bad file."""
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(bytes(z["meta.json"]).decode("utf-8"))
                if not isinstance(meta, dict) or meta.get("format") != RECORDING_FORMAT:
                    raise ValueError("not a robolang recording")
                a = {k: np.array(z[k]) for k in _SAMPLES}
                robot_arrays = {k[6:]: np.array(z[k], dtype=np.float64) for k in z.files
                                if k.startswith("robot.")}
        except OSError as exc:
            raise RobolangError(f"cannot read recording {path}: {exc.strerror or exc}") from None
        except (KeyError, ValueError, UnicodeDecodeError, EOFError):
            # never numpy's own words here: they suggest unpickling the file
            raise RobolangError(f"cannot read recording {path}: not a robolang recording "
                                f"(make one with `robolang run FILE.rob --save RUN_FILE`)") from None
        try:
            rec = cls._from_parts(meta, a, robot_arrays)
            robot = rec.robot()
        except RobolangError as exc:
            raise RobolangError(f"cannot read recording {path}: {exc}") from None
        except (TypeError, ValueError, KeyError, AttributeError):
            raise RobolangError(f"cannot read recording {path}: not a robolang recording "
                                f"(its metadata is malformed)") from None
        if robot.n != rec.q.shape[1]:
            raise RobolangError(f"cannot read recording {path}: the robot has {robot.n} "
                                f"joints, the samples {rec.q.shape[1]}")
        return rec

    @classmethod
    def _from_parts(cls, meta: dict, a: dict, robot_arrays: dict) -> "Recording":
        """The recording of validated sample arrays ``a`` and metadata ``meta``."""
        M = a["t"].shape[0] if a["t"].ndim == 1 else -1
        n = a["q"].shape[1] if a["q"].ndim == 2 else -1
        ok = M >= 0 and n > 0 and all(a[k].shape == (M, n) for k in ("q_ref", "q", "tau", "tau_ff")) \
            and a["grip"].shape == (M,) and a["line"].shape == (M,) \
            and all(np.all(np.isfinite(a[k])) for k in ("t", "q_ref", "q", "tau", "tau_ff"))
        if not ok:
            raise RobolangError("inconsistent sample arrays")
        return cls(name=str(meta.get("name", "")), program=str(meta.get("program", "")),
                  robot_meta=dict(meta.get("robot_meta", {})), robot_arrays=robot_arrays,
                  t=a["t"].astype(np.float64), q_ref=a["q_ref"].astype(np.float64),
                  q=a["q"].astype(np.float64), tau=a["tau"].astype(np.float64),
                  tau_ff=a["tau_ff"].astype(np.float64), grip=a["grip"].astype(np.float64),
                  line=a["line"].astype(np.int64), events=list(meta.get("events", [])),
                  markers=list(meta.get("markers", [])), report=dict(meta.get("report", {})),
                  robot_dir=str(meta.get("robot_dir", "") or ""))


class Recorder:
    """Collects chunks of samples, events and markers and forwards them to observers.

    Observers may implement ``on_start(robot, program_text)``, ``on_samples(t, q_ref, q,
    grip, line)``, ``on_event(event)``, ``on_marker(marker)``, ``on_finish(recording)``;
    an exception from one is caught, reported once through ``warn`` and that observer's
    later exceptions are ignored.
    """

    def __init__(self, robot, n: int, *, observers=(), warn=None, name="", program=""):
        self.robot = robot
        self.n = n
        self.name, self.program = name, program
        self.observers = list(observers)
        self._warn = warn
        self._failed: set[int] = set()
        self._chunks: list[tuple] = []
        self.events: list[dict] = []
        self.markers: list[dict] = []
        self._started = False

    def start(self) -> None:
        if not self._started:
            self._started = True
            self._notify("on_start", self.robot, self.program)

    def samples(self, t, q_ref, q, tau, tau_ff, grip, line) -> None:
        """Append ``m`` samples (arrays as in :class:`Recording`) and notify observers."""
        if len(t) == 0:
            return
        self.start()
        chunk = (np.asarray(t, float), np.asarray(q_ref, float), np.asarray(q, float),
                 np.asarray(tau, float), np.asarray(tau_ff, float),
                 np.asarray(grip, float), np.asarray(line, np.int64))
        self._chunks.append(chunk)
        self._notify("on_samples", chunk[0], chunk[1], chunk[2], chunk[5], chunk[6])

    def event(self, t: float, kind: str, text: str, line: int) -> dict:
        ev = {"t": round(float(t), 6), "kind": kind, "text": text, "line": int(line)}
        self.events.append(ev)
        self.start()
        self._notify("on_event", ev)
        return ev

    def marker(self, kind: str, position, line: int, **extra) -> None:
        """A marker; ``extra`` holds further JSON-able fields (a ``"scene"`` marker's
        ``obstacles`` and ``floor``: the cell from then on, docs/scene.md)."""
        mk = {"kind": kind, "position": [float(v) for v in position], "line": int(line),
              **extra}
        self.markers.append(mk)
        self.start()
        self._notify("on_marker", mk)

    def recording(self, report: dict) -> Recording:
        n = self.n
        if self._chunks:
            cols = list(zip(*self._chunks))
            t, q_ref, q, tau, tau_ff, grip, line = (np.concatenate(c) for c in cols)
        else:
            t = grip = np.zeros(0)
            line = np.zeros(0, dtype=np.int64)
            q_ref = q = tau = tau_ff = np.zeros((0, n))
        self._chunks = [(t, q_ref, q, tau, tau_ff, grip, line)] if len(t) else []
        meta, arrays = self.robot.to_arrays()
        return Recording(self.name, self.program, meta, arrays, t, q_ref, q, tau, tau_ff,
                         grip, line, list(self.events), list(self.markers), report,
                         robot_dir=str(getattr(self.robot, "urdf_dir", "") or ""))

    def finish(self, recording: Recording) -> None:
        self._notify("on_finish", recording)

    def _notify(self, method: str, *args) -> None:
        for i, obs in enumerate(self.observers):
            fn = getattr(obs, method, None)
            if fn is None:
                continue
            try:
                fn(*args)
            except Exception as exc:  # observers must never stop the program
                if i not in self._failed:
                    self._failed.add(i)
                    if self._warn is not None:
                        self._warn(f"observer {type(obs).__name__}.{method} failed and is "
                                   f"ignored from now on: {type(exc).__name__}: {exc}")
