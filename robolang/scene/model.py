"""The world around the robot: obstacles, the floor and the clearance (docs/scene.md).

Everything here is in SI units and radians, in the robot's **base frame**. The
scene file (:func:`load_scene`) speaks the language's units — mm and degrees —
and is converted once, when it is read.

Obstacles are small frozen dataclasses; a :class:`Scene` is a frozen value too
(adding or removing an obstacle returns a new scene), so a scene can travel with
a motion request and key a cache like any other value.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["Box", "Cylinder", "Sphere", "Obstacle", "Scene", "SceneError", "load_scene",
           "FLOOR_NAME"]

#: Name under which the floor (the half space z ≤ 0) is reported.
FLOOR_NAME = "FLOOR"


class SceneError(InputError):
    """A scene (or scene file) is malformed.

    Attributes
    ----------
    file : str or None
        The scene file, when the scene came from one.
    key : str or None
        The offending key, e.g. ``box[2].size``.
    expected : str or None
        What was expected there.
    line, column : int or None
        Position of a TOML syntax error.
    """

    def __init__(self, message, *, file=None, key=None, expected=None, line=None, column=None):
        super().__init__(message)
        self.file = file
        self.key = key
        self.expected = expected
        self.line = line
        self.column = column


def _vec3(value, what: str) -> tuple[float, float, float]:
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what} must be 3 numbers (x, y, z)") from exc
    if v.size != 3 or not np.all(np.isfinite(v)):
        raise InputError(f"{what} must be 3 finite numbers (x, y, z), got {value!r}")
    return (float(v[0]), float(v[1]), float(v[2]))


def _positive(value, what: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{what} must be a positive number, got {value!r}") from exc
    if not math.isfinite(x) or x <= 0:
        raise InputError(f"{what} must be a positive number, got {x:g}")
    return x


def _name(name) -> str:
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
        raise InputError(f"an obstacle name is a letter or _ followed by letters, digits or _, "
                         f"got {name!r}")
    return name


@dataclass(frozen=True)
class Box:
    """A box: centre (m), edge lengths ``(dx, dy, dz)`` (m), rotated by ``yaw`` (rad) about z.

    Attributes
    ----------
    name : str
    centre : tuple of 3 float
    size : tuple of 3 float, each > 0
    yaw : float
    """

    name: str
    centre: tuple
    size: tuple
    yaw: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "name", _name(self.name))
        object.__setattr__(self, "centre", _vec3(self.centre, f"box {self.name} centre"))
        size = _vec3(self.size, f"box {self.name} size")
        for s in size:
            _positive(s, f"box {self.name} size")
        object.__setattr__(self, "size", size)
        yaw = float(self.yaw)
        if not math.isfinite(yaw):
            raise InputError(f"box {self.name} yaw must be finite, got {self.yaw!r}")
        object.__setattr__(self, "yaw", yaw)

    def pose(self) -> np.ndarray:
        """Pose of the box centre in the base frame, shape (4, 4)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        T = np.eye(4)
        T[:2, :2] = [[c, -s], [s, c]]
        T[:3, 3] = self.centre
        return T


@dataclass(frozen=True)
class Cylinder:
    """An upright cylinder (axis along z): centre (m), radius and height (m).

    Attributes
    ----------
    name : str
    centre : tuple of 3 float
        Centre of the cylinder (half-way up its axis).
    radius, height : float, > 0
    """

    name: str
    centre: tuple
    radius: float
    height: float

    def __post_init__(self):
        object.__setattr__(self, "name", _name(self.name))
        object.__setattr__(self, "centre", _vec3(self.centre, f"cylinder {self.name} centre"))
        object.__setattr__(self, "radius", _positive(self.radius, f"cylinder {self.name} radius"))
        object.__setattr__(self, "height", _positive(self.height, f"cylinder {self.name} height"))

    def pose(self) -> np.ndarray:
        """Pose of the cylinder centre in the base frame, shape (4, 4)."""
        T = np.eye(4)
        T[:3, 3] = self.centre
        return T


@dataclass(frozen=True)
class Sphere:
    """A sphere: centre (m) and radius (m).

    Attributes
    ----------
    name : str
    centre : tuple of 3 float
    radius : float, > 0
    """

    name: str
    centre: tuple
    radius: float

    def __post_init__(self):
        object.__setattr__(self, "name", _name(self.name))
        object.__setattr__(self, "centre", _vec3(self.centre, f"sphere {self.name} centre"))
        object.__setattr__(self, "radius", _positive(self.radius, f"sphere {self.name} radius"))

    def pose(self) -> np.ndarray:
        """Pose of the sphere centre in the base frame, shape (4, 4)."""
        T = np.eye(4)
        T[:3, 3] = self.centre
        return T


Obstacle = Box | Cylinder | Sphere


@dataclass(frozen=True)
class Scene:
    """Obstacles, the floor and the clearance around the robot.

    Attributes
    ----------
    obstacles : tuple of Obstacle
        In the order they were added; names are unique case-insensitively and
        reported as written.
    floor : bool
        The half space ``z ≤ 0`` of the base frame is an obstacle (default on).
    clearance : float
        Least distance (m, ≥ 0) every robot link keeps from every obstacle; a link
        closer than this is refused like a contact.
    """

    obstacles: tuple = field(default_factory=tuple)
    floor: bool = True
    clearance: float = 0.0

    def __post_init__(self):
        obs = tuple(self.obstacles)
        seen: dict[str, str] = {}
        for o in obs:
            if not isinstance(o, (Box, Cylinder, Sphere)):
                raise InputError(f"an obstacle is a Box, Cylinder or Sphere, got {o!r}")
            key = o.name.casefold()
            if key == FLOOR_NAME.casefold():
                raise InputError(f"{o.name!r} is the floor's name; call the obstacle otherwise")
            if key in seen:
                raise InputError(f"two obstacles are called {seen[key]!r} and {o.name!r}; "
                                 f"names are case-insensitive")
            seen[key] = o.name
        object.__setattr__(self, "obstacles", obs)
        object.__setattr__(self, "floor", bool(self.floor))
        c = float(self.clearance)
        if not math.isfinite(c) or c < 0:
            raise InputError(f"clearance must be a number ≥ 0 (m), got {self.clearance!r}")
        object.__setattr__(self, "clearance", c)

    # ------------------------------------------------------------------ queries
    @property
    def names(self) -> tuple[str, ...]:
        """Obstacle names as written (the floor not included)."""
        return tuple(o.name for o in self.obstacles)

    def get(self, name: str) -> Obstacle:
        """The obstacle called ``name`` (case-insensitive); :class:`InputError` if none."""
        key = str(name).casefold()
        for o in self.obstacles:
            if o.name.casefold() == key:
                return o
        raise InputError(f"no obstacle called {name!r}"
                         + (f"; the scene has {', '.join(self.names)}" if self.obstacles else
                            "; the scene has none"))

    def __contains__(self, name) -> bool:
        key = str(name).casefold()
        return any(o.name.casefold() == key for o in self.obstacles)

    # ------------------------------------------------------------------ new scenes
    def with_obstacle(self, obstacle: Obstacle) -> "Scene":
        """A scene with ``obstacle`` added; one of the same name (any case) is replaced."""
        key = obstacle.name.casefold()
        rest = tuple(o for o in self.obstacles if o.name.casefold() != key)
        return Scene(rest + (obstacle,), self.floor, self.clearance)

    def without(self, name: str) -> "Scene":
        """A scene without the obstacle ``name`` (case-insensitive); InputError if absent."""
        gone = self.get(name)
        return Scene(tuple(o for o in self.obstacles if o is not gone), self.floor,
                     self.clearance)

    def with_floor(self, on: bool) -> "Scene":
        """The same scene with the floor on or off."""
        return Scene(self.obstacles, on, self.clearance)

    def with_clearance(self, clearance: float) -> "Scene":
        """The same scene with another clearance (m)."""
        return Scene(self.obstacles, self.floor, clearance)


# ---------------------------------------------------------------------- scene files
_KINDS = {
    "box": {"name": "a name", "centre": "[x, y, z] in mm", "size": "[dx, dy, dz] in mm",
            "yaw": "an angle in degrees (optional)"},
    "cylinder": {"name": "a name", "centre": "[x, y, z] in mm", "radius": "a length in mm",
                 "height": "a length in mm"},
    "sphere": {"name": "a name", "centre": "[x, y, z] in mm", "radius": "a length in mm"},
}
_TOP = {"floor": "true or false", "clearance": "a distance in mm ≥ 0",
        "box": "an array of tables [[box]]", "cylinder": "an array of tables [[cylinder]]",
        "sphere": "an array of tables [[sphere]]"}


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def load_scene(path) -> Scene:
    """Read a scene from a TOML file (mm and degrees, as the language speaks them).

    The file holds an optional ``floor = true|false`` and ``clearance = mm`` and
    arrays of tables ``[[box]]`` (``name``, ``centre = [x, y, z]``,
    ``size = [dx, dy, dz]``, optional ``yaw`` in degrees), ``[[cylinder]]``
    (``name``, ``centre``, ``radius``, ``height``) and ``[[sphere]]`` (``name``,
    ``centre``, ``radius``); see docs/scene.md.

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    Scene
        In SI units (m, rad).

    Raises
    ------
    SceneError
        The file cannot be read, is not TOML (``file:line:col``), or a key is
        unknown, missing or of the wrong kind (the message names the file, the
        key and what was expected there).
    """
    p = Path(path)
    file = str(p)
    try:
        text = p.read_bytes().decode("utf-8")
    except OSError as exc:
        raise SceneError(f"{file}: cannot read the scene file: {exc.strerror or exc}",
                         file=file) from None
    except UnicodeDecodeError as exc:
        raise SceneError(f"{file}: a scene file is UTF-8 text (byte {exc.start} is not)",
                         file=file, expected="UTF-8 text") from None
    import tomllib      # here: the scene modules load at every start (docs/performance.md)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
        line, col = (int(m.group(1)), int(m.group(2))) if m else (None, None)
        where = f"{file}:{line}:{col}" if m else file
        what = re.sub(r" ?\(at .*\)$", "", msg)
        raise SceneError(f"{where}: not valid TOML: {what}",
                         file=file, line=line, column=col, expected="TOML") from None

    def fail(key, expected, got):
        raise SceneError(f"{file}: {key}: expected {expected}, got {got!r}", file=file,
                         key=key, expected=expected)

    for key in data:
        if key not in _TOP:
            raise SceneError(f"{file}: unknown key {key!r}; a scene file has "
                             f"{', '.join(_TOP)}", file=file, key=key,
                             expected=", ".join(_TOP))
    floor = data.get("floor", True)
    if not isinstance(floor, bool):
        fail("floor", _TOP["floor"], floor)
    clearance = data.get("clearance", 0.0)
    if not _is_number(clearance) or clearance < 0:
        fail("clearance", _TOP["clearance"], clearance)

    obstacles = []
    names: dict[str, str] = {}
    for kind, fields in _KINDS.items():
        items = data.get(kind, [])
        if not isinstance(items, list) or not all(isinstance(x, dict) for x in items):
            fail(kind, _TOP[kind], items)
        for i, item in enumerate(items):
            where = f"{kind}[{i + 1}]"
            for k in item:
                if k not in fields:
                    raise SceneError(f"{file}: {where}: unknown key {k!r}; a {kind} has "
                                     f"{', '.join(fields)}", file=file, key=f"{where}.{k}",
                                     expected=", ".join(fields))
            for k in fields:
                if k not in item and k != "yaw":
                    raise SceneError(f"{file}: {where}: missing {k!r} ({fields[k]})",
                                     file=file, key=f"{where}.{k}", expected=fields[k])
            name = item["name"]
            if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", name):
                fail(f"{where}.name", "a name (a letter or _, then letters, digits or _)",
                     name)
            key = name.casefold()
            if key in names or key == FLOOR_NAME.casefold():
                fail(f"{where}.name", "a name not used before (names are case-insensitive)",
                     name)
            names[key] = name
            centre = item["centre"]
            if not (isinstance(centre, list) and len(centre) == 3
                    and all(_is_number(v) for v in centre)):
                fail(f"{where}.centre", fields["centre"], centre)
            centre = tuple(v / 1000.0 for v in centre)
            if kind == "box":
                size = item["size"]
                if not (isinstance(size, list) and len(size) == 3
                        and all(_is_number(v) and v > 0 for v in size)):
                    fail(f"{where}.size", "[dx, dy, dz]: 3 positive lengths in mm", size)
                yaw = item.get("yaw", 0.0)
                if not _is_number(yaw):
                    fail(f"{where}.yaw", fields["yaw"], yaw)
                obstacles.append(Box(name, centre, tuple(v / 1000.0 for v in size),
                                     math.radians(yaw)))
                continue
            for k in ("radius", "height") if kind == "cylinder" else ("radius",):
                if not _is_number(item[k]) or item[k] <= 0:
                    fail(f"{where}.{k}", "a positive length in mm", item[k])
            if kind == "cylinder":
                obstacles.append(Cylinder(name, centre, item["radius"] / 1000.0,
                                          item["height"] / 1000.0))
            else:
                obstacles.append(Sphere(name, centre, item["radius"] / 1000.0))
    return Scene(tuple(obstacles), floor, clearance / 1000.0)
