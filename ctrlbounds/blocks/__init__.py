"""IO systems of the paper's sections 4-6: plants, the eps-transform, controllers.

They are composed into a closed loop by :func:`ctrlbounds.closed_loop`
(:mod:`ctrlbounds.engine`).
"""

from .controllers import output_feedback, state_feedback
from .plants import linear_plant, plant_model, sector_plant
from .relative_degree import relative_degree_feedback
from .transform_block import transform_system

__all__ = [
    "output_feedback",
    "state_feedback",
    "linear_plant",
    "plant_model",
    "sector_plant",
    "relative_degree_feedback",
    "transform_system",
]
