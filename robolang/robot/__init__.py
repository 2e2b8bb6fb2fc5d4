"""Robot models: DH description, kinematics, Pinocchio dynamics, the IRB-6.

>>> from robolang.robot import load
>>> robot = load("irb6")
>>> robot.fkine(robot.home()).shape
(4, 4)
"""

from __future__ import annotations

from ..errors import ModelError
from .memory import retain_freed_memory
from .robot import DYN_COLUMNS, GRAVITY, Robot

retain_freed_memory()   # batched calls reuse freed blocks instead of faulting new pages

MODELS = ("irb6", "puma560", "stanford")


def load(name: str, **kwargs) -> Robot:
    """A built-in robot by name: ``"irb6"``, ``"puma560"`` or ``"stanford"``.

    Keyword arguments go to the model's constructor (the IRB-6 takes ``tcp``,
    ``tool_roll``, ``dynamics``, limits …).
    """
    key = str(name).lower().replace("-", "").replace("_", "").replace(" ", "")
    if key == "irb6":
        from .irb6 import IRB6
        return IRB6(**kwargs)
    if key in ("puma560", "puma"):
        from .models import puma560
        return puma560(**kwargs)
    if key == "stanford":
        from .models import stanford
        return stanford(**kwargs)
    raise ModelError(f"unknown robot {name!r}; built-in models are {', '.join(MODELS)}")


def from_arrays(meta: dict, arrays: dict) -> Robot:
    """Rebuild a robot from :meth:`Robot.to_arrays` (the wire and cache form).

    Raises :class:`~robolang.errors.ModelError` for an inconsistent description.
    """
    try:
        kind = meta.get("kind", "dh")
        if kind == "irb6":
            from .irb6 import IRB6
            return IRB6.from_arrays(meta, arrays)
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


__all__ = ["DYN_COLUMNS", "GRAVITY", "MODELS", "Robot", "from_arrays", "load"]
