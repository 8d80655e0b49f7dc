"""The closed loop in eps-coordinates: any plant, any controller, one set of equations.

- :mod:`.systems` -- plants and controllers read from python-control systems
  (ctrlbounds' blocks, ``ct.nlsys``, ``ct.ss``, ``ct.tf``, interconnections);
- :mod:`.loop` -- the equations (2_3) of the loop in eps-coordinates;
- :mod:`.actuators` -- input limits, anti-windup, measured eps under sensor noise;
- :mod:`.sampled` -- sampled-data controllers (:func:`sampled`, zero-order hold);
- :mod:`.matrices` -- the law's matrices in eps-coordinates, assembled once;
- :mod:`.batch` -- many loops of one structure as one vectorized right-hand side;
- :mod:`.closed_loop` -- :func:`closed_loop`, which composes and checks the blocks.
"""

from .actuators import InputLimits, input_limits
from .sampled import SampledController, sampled, zoh

from .closed_loop import ClosedLoop, ClosedLoopSpec, closed_loop
from .loop import EpsLoop
from .systems import BlockError, ControllerDynamics, PlantDynamics, controller_dynamics, plant_dynamics

__all__ = [
    "InputLimits",
    "input_limits",
    "SampledController",
    "sampled",
    "zoh",
    "ClosedLoop",
    "ClosedLoopSpec",
    "closed_loop",
    "EpsLoop",
    "BlockError",
    "ControllerDynamics",
    "PlantDynamics",
    "controller_dynamics",
    "plant_dynamics",
]
