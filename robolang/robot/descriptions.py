"""Where the built-in URDF robots' descriptions are: the ``example-robot-data`` package.

The package is an optional extra (``pip install -e '.[robots]'``); nothing is ever
downloaded at run time. It installs its files under ``cmeel.prefix/share/example-robot-data``
in site-packages (it has no Python module), so the directory is found through the
distribution's metadata.
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path

from ..errors import ModelError

#: The distribution that carries the descriptions.
DISTRIBUTION = "example-robot-data"
INSTALL_HINT = "pip install -e '.[robots]'"

#: Built-in URDF robots: file inside the package's ``robots`` directory, the tool frame,
#: the joints of the arm (others are locked) and a home pose (rad).
URDF_MODELS = {
    "ur3": ("ur_description/urdf/ur3_robot.urdf", "tool0"),
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "tool0"),
    "panda": ("panda_description/urdf/panda.urdf", "panda_hand_tcp"),
}


def robots_dir() -> Path:
    """The ``robots`` directory of ``example-robot-data``.

    Raises
    ------
    ModelError
        When the package is not installed (the message names the install command).
    """
    try:
        dist = metadata.distribution(DISTRIBUTION)
    except metadata.PackageNotFoundError:
        dist = None
    path = None if dist is None else Path(
        str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    if path is None or not path.is_dir():
        raise ModelError(f"the UR and Panda robots need the robot descriptions of "
                         f"{DISTRIBUTION}; install them with: {INSTALL_HINT}")
    return path


def urdf_path(name: str) -> Path:
    """The URDF file of a built-in URDF robot (``"ur3"``, ``"ur5"``, ``"ur10"``, ``"panda"``)."""
    path = robots_dir() / URDF_MODELS[name][0]
    if not path.is_file():
        raise ModelError(f"{DISTRIBUTION} is installed but lacks {URDF_MODELS[name][0]}; "
                         f"reinstall it with: {INSTALL_HINT}")
    return path
