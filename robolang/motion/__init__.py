"""The trajectory engine (issue 3, SPEC §3 and §6): joint, Cartesian and circular via
motions with torques, the controller's fallback profiles, checks, and motion requests.

See docs/motion.md for the methods.
"""

from robolang.motion.cartesian import cartesian_via, circular
from robolang.motion.check import check, default_singular_margin
from robolang.motion.drive import drive_params, drive_transform
from robolang.motion.paul import joint_via
from robolang.motion.profiles import rectangular, trapezoid
from robolang.motion.requests import (CartesianRequest, CircularRequest, JointRequest,
                                      check_request, compute, request_from_arrays,
                                      request_to_arrays)
from robolang.motion.shortest import shortest_time
from robolang.motion.trajectory import Trajectory, with_dynamics

__all__ = ["Trajectory", "with_dynamics", "joint_via", "drive_params", "drive_transform",
           "cartesian_via", "circular", "trapezoid", "rectangular", "check",
           "default_singular_margin", "JointRequest", "CartesianRequest", "CircularRequest",
           "compute", "check_request", "shortest_time", "request_to_arrays",
           "request_from_arrays"]
