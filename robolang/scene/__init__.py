"""A world around the robot: obstacles, collision checks and collision-free planning.

See docs/scene.md. SI units and radians, positions in the robot's base frame.

>>> from robolang.robot import load
>>> from robolang.scene import Box, Scene, World, robot_collision_model
>>> irb6 = load("irb6")
>>> world = World(robot_collision_model(irb6), Scene((Box("WALL", (1.2, 0, 1), (0.02, 2, 2)),)))
>>> world.in_collision(irb6.home())
False
"""

from .check import Collision, CollisionRefused, check_trajectory, first_collision
from .collision import CollisionModel, Contact, World, from_pinocchio, robot_collision_model
from .model import FLOOR_NAME, Box, Cylinder, Scene, SceneError, Sphere, load_scene
from .plan import Plan, PlanRefused, plan, timed_path

__all__ = ["Box", "Cylinder", "Sphere", "Scene", "SceneError", "load_scene", "FLOOR_NAME",
           "CollisionModel", "Contact", "World", "from_pinocchio", "robot_collision_model",
           "Collision", "CollisionRefused", "check_trajectory", "first_collision",
           "Plan", "PlanRefused", "plan", "timed_path"]
