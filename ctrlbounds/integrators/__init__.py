"""ODE integrators, independent of corridors and control.

- :mod:`.stepping` -- one ODE stepped by hand with a terminal exit event, in
  bounded work (:func:`ctrlbounds.simulate`);
- :mod:`.batch_driver` -- many ODE cases at once, each with its own steps,
  events and breakpoints: the lockstep driver, argument checks, event
  location and result that the batch solvers share;
- :mod:`.batch_rk` -- Dormand-Prince 5(4) on that driver;
- :mod:`.batch_radau` -- Radau IIA on that driver, for stiff cases (:func:`ctrlbounds.sweep`).
"""

from .batch_radau import solve_batch_radau
from .batch_driver import BatchSolution
from .batch_rk import solve_batch
from .stepping import Segment, integrate_segment

__all__ = ["Segment", "integrate_segment", "BatchSolution", "solve_batch", "solve_batch_radau"]
