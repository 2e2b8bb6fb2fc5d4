"""Physical constants the robot models share (one source for each)."""

#: Gravity in the base frame of every robot, m/s² (z up): the default of every dynamics call
#: (docs/architecture.md, "robolang.robot").
GRAVITY = (0.0, 0.0, -9.81)
