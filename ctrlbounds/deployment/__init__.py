"""Deployment: what actuator and what computer a corridor design needs.

- :mod:`.searches` -- :func:`smallest_input_limit` and
  :func:`largest_sample_period`, bisections on simulations;
- :mod:`.certified` -- :func:`certified_input_bound`, the bound on ``|u|``
  that a certificate implies, or why it cannot be derived.

Input limits, sampled-data controllers and measurement noise themselves
live with the engine (:mod:`ctrlbounds.engine.actuators`,
:mod:`ctrlbounds.engine.sampled`) and the simulator
(:mod:`ctrlbounds.simulation.run`).
"""

from .certified import InputBound, certified_input_bound, law_l1_gain
from .searches import SearchResult, largest_sample_period, smallest_input_limit

__all__ = ["InputBound", "certified_input_bound", "law_l1_gain", "SearchResult",
           "largest_sample_period", "smallest_input_limit"]
