"""Position values: what ``POS(...)``, ``HERE`` and ``JHERE`` give (docs/language.md,
*Positions*).

A variable holds a number (float), a string (str) or a :class:`Position`. A position holds
the robot's form in language units: a Cartesian target — ``x y z t4 t5`` (mm, ABB degrees)
on the IRB-6, ``x y z a b c`` (mm, degrees) on 6-axis robots — or, with ``joints=True``,
the robot's joint angles ``q1 ... qn`` (degrees; ABB angles on the IRB-6).
"""

from __future__ import annotations

from dataclasses import dataclass

#: component names of a Cartesian position and of a joint position, in order
CARTESIAN_FIELDS = ("X", "Y", "Z", "T4", "T5")
JOINT_FIELDS = ("Q1", "Q2", "Q3", "Q4", "Q5")
#: the components of a 6-axis robot's Cartesian position (docs/robots.md)
XYZABC_FIELDS = ("X", "Y", "Z", "A", "B", "C")
#: most joints a joint position may have (Q1 ... Q9)
MAX_JOINTS = 9


@dataclass(frozen=True)
class Position:
    """A Cartesian target (5 values ``x y z t4 t5``, or 6 ``x y z a b c``) or
    (``joints``) joint angles, one per joint."""

    values: tuple
    joints: bool = False

    @property
    def fields(self) -> tuple:
        if self.joints:
            return tuple(f"Q{k + 1}" for k in range(len(self.values)))
        return CARTESIAN_FIELDS if len(self.values) == 5 else XYZABC_FIELDS

    @property
    def kind(self) -> str:
        """``"a joint position"`` or ``"a position"`` (for messages)."""
        return "a joint position" if self.joints else "a position"

    def get(self, name: str) -> float:
        """The component ``name`` (``"X"`` ... ``"T5"``, ``"Q1"`` ... ``"Q5"``);
        KeyError if this kind of position has no such component."""
        try:
            return self.values[self.fields.index(name)]
        except ValueError:
            raise KeyError(name) from None

    def replace(self, name: str, value: float) -> "Position":
        """A copy with the component ``name`` set to ``value`` (KeyError as :meth:`get`)."""
        try:
            k = self.fields.index(name)
        except ValueError:
            raise KeyError(name) from None
        vals = list(self.values)
        vals[k] = float(value)
        return Position(tuple(vals), self.joints)


def kind_of(value) -> str:
    """``"a number"``, ``"a string"``, ``"a position"`` or ``"a joint position"``."""
    if isinstance(value, str):
        return "a string"
    if isinstance(value, Position):
        return value.kind
    return "a number"
