"""Robot models: DH description, kinematics, Pinocchio dynamics, the IRB-6, URDF robots.

>>> from robolang.robot import load
>>> robot = load("irb6")
>>> robot.fkine(robot.home()).shape
(4, 4)

The UR3/UR5/UR10 and the Panda are built from the URDFs of the optional extra
``example-robot-data`` (``pip install -e '.[robots]'``); any other URDF by its path
(docs/robots.md).
"""

from __future__ import annotations

from ..errors import ModelError
from .memory import retain_freed_memory
from .robot import DYN_COLUMNS, GRAVITY, Robot

retain_freed_memory()   # batched calls reuse freed blocks instead of faulting new pages

MODELS = ("irb6", "puma560", "stanford")
#: Built-in robots described by URDF (from the optional extra ``example-robot-data``).
URDF_MODELS = ("ur3", "ur5", "ur10", "panda")


def load(name: str, **kwargs) -> Robot:
    """A robot by name — ``"irb6"``, ``"puma560"``, ``"stanford"``, ``"ur3"``, ``"ur5"``,
    ``"ur10"``, ``"panda"`` — or by the path of a URDF file (``….urdf``).

    Keyword arguments go to the model's constructor (the IRB-6 takes ``tcp``,
    ``tool_roll``, ``dynamics``, limits …; a URDF robot ``tool_frame``, ``locked``,
    ``qlim``, ``qd_max``, ``qdd_max``, ``tau_max``, ``tool``, ``base``, ``home``; see
    :class:`~robolang.robot.urdf_robot.URDFRobot`).
    """
    text = str(name)
    if text.lower().endswith(".urdf") or "/" in text or "\\" in text:
        from .urdf_robot import URDFRobot
        return URDFRobot.from_file(text, **kwargs)
    key = text.lower().replace("-", "").replace("_", "").replace(" ", "")
    if key in URDF_MODELS:
        from .descriptions import URDF_MODELS as FILES, urdf_path
        from .urdf_robot import URDFRobot
        kwargs.setdefault("tool_frame", FILES[key][1])
        kwargs.setdefault("name", key)
        return URDFRobot.from_file(urdf_path(key), model_key=key, **kwargs)
    if key == "irb6":
        from .irb6 import IRB6
        return IRB6(**kwargs)
    if key in ("puma560", "puma"):
        from .models import puma560
        return puma560(**kwargs)
    if key == "stanford":
        from .models import stanford
        return stanford(**kwargs)
    raise ModelError(f"unknown robot {name!r}; built-in models are "
                     f"{', '.join(MODELS + URDF_MODELS)}, or give the path of a .urdf file")


def from_arrays(meta: dict, arrays: dict) -> Robot:
    """Rebuild a robot from :meth:`Robot.to_arrays` (the wire and cache form).

    Raises :class:`~robolang.errors.ModelError` for an inconsistent description.
    """
    try:
        kind = meta.get("kind", "dh")
        if kind == "irb6":
            from .irb6 import IRB6
            return IRB6.from_arrays(meta, arrays)
        if kind == "urdf":
            from .urdf_robot import URDFRobot
            return URDFRobot.from_arrays(meta, arrays)
        if kind != "dh":
            raise ModelError(f"unknown robot kind {kind!r}")
        names = meta.get("names")
        return Robot.from_dyn(arrays["dyn"], name=meta.get("name", "robot"),
                              convention=meta.get("convention", "standard"),
                              names=None if names is None else tuple(str(n) for n in names),
                              qlim=arrays.get("qlim"), qd_max=arrays.get("qd_max"),
                              qdd_max=arrays.get("qdd_max"), tau_max=arrays.get("tau_max"),
                              tool=arrays.get("tool"), base=arrays.get("base"))
    except KeyError as exc:
        raise ModelError(f"robot description lacks {exc.args[0]!r}") from exc
    except (TypeError, AttributeError) as exc:
        raise ModelError(f"malformed robot description: {exc}") from exc


from .pose import XYZABC, TargetForm, pose_from_xyzabc, xyzabc_from_pose  # noqa: E402

__all__ = ["DYN_COLUMNS", "GRAVITY", "MODELS", "URDF_MODELS", "XYZABC", "Robot", "TargetForm",
           "from_arrays", "load", "pose_from_xyzabc", "xyzabc_from_pose"]
