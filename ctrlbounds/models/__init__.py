"""Plain data: the plant's matrices and the linear control law (no python-control).

- :class:`PlantModel` (:mod:`.plant`): ``x' = A x + G phi(x, t) + B u + D f``,
  ``y = L x`` of (2_4), (5_1) and (6_2), validated once;
- :class:`LinearLaw` (:mod:`.law`): the common form of the laws (2_6), (5_2)
  and (6_5).

The blocks (:mod:`ctrlbounds.blocks`), the engine's matrix fast path
(:mod:`ctrlbounds.engine`) and the certificates (:mod:`ctrlbounds.lmi`) read
the same numbers from here; this room imports only numpy.
"""

from .law import LinearLaw
from .plant import PlantModel

__all__ = ["LinearLaw", "PlantModel"]
