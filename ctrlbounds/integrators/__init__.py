"""ODE integrators, independent of corridors and control.

- :mod:`.stepping` -- one ODE stepped by hand with a terminal exit event, in
  bounded work (:func:`ctrlbounds.simulate`);
- :mod:`.batch_rk` -- many ODE cases at once, each with its own steps, events
  and breakpoints: Dormand-Prince 5(4) and the lockstep driver the batch
  solvers share;
- :mod:`.batch_radau` -- the same for stiff cases: Radau IIA (:func:`ctrlbounds.sweep`).
"""

from .batch_radau import solve_batch_radau
from .batch_rk import BatchSolution, solve_batch
from .stepping import Segment, integrate_segment

__all__ = ["Segment", "integrate_segment", "BatchSolution", "solve_batch", "solve_batch_radau"]
