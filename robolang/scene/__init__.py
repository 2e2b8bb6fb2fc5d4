"""A world around the robot: obstacles, collision checks and collision-free planning.

See docs/scene.md. SI units and radians, positions in the robot's base frame.
"""

from .collision import CollisionModel, Contact, World, from_pinocchio, robot_collision_model
from .model import FLOOR_NAME, Box, Cylinder, Scene, SceneError, Sphere, load_scene

__all__ = ["Box", "Cylinder", "Sphere", "Scene", "SceneError", "load_scene", "FLOOR_NAME",
           "CollisionModel", "Contact", "World", "from_pinocchio", "robot_collision_model"]
