"""The controller side of the runtime (docs/control.md): precompute with the trajectory
cache and the compute-server link, fallback profiles, setpoint streaming, joint servos,
the simulated IRB-6, the recorder and the run report. See docs/control.md.

>>> from robolang.control import Controller
>>> c = Controller()                       # doctest: +SKIP
>>> c.ipretraj(); c.jpos((794.2, 4.76, 718.94, 5.97, -78.21), 3.0); c.qpretraj()  # doctest: +SKIP
"""

from .cache import TrajectoryCache, cache_key, clear_cache_dir, default_cache_dir
from .controller import Controller
from .plant import PLANTS, Plant, plant_robot
from .precompute import Answer, Precompute, parse_address, trapezoid_path
from .recording import Recorder, Recording
from .servo import Gains, ServoLoop, tune_gains

__all__ = ["Controller", "Recording", "Recorder", "TrajectoryCache", "cache_key",
           "clear_cache_dir", "default_cache_dir", "Plant", "plant_robot", "PLANTS",
           "Precompute", "Answer", "parse_address", "trapezoid_path", "Gains", "ServoLoop",
           "tune_gains"]
