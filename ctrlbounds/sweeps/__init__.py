"""Parameter sweeps: the paper's robustness claims, checked on many closed loops.

- :mod:`.space` -- parameter spaces (intervals, finite lists), samplers, corners;
- :mod:`.batch_loop` -- closed loops of one structure as one vectorized right-hand side,
  integrated by :mod:`ctrlbounds.integrators.batch_radau` (Radau IIA over many cases);
- :mod:`.chunk` -- one chunk of cases: built, grouped, simulated;
- :mod:`.budget` -- the chunk size: a memory budget and the default chunk;
- :mod:`.executors` -- chunks in this process or as an executor's tasks, the payload once per worker;
- :mod:`.table` -- the finished cases as columns;
- :mod:`.trajectories` -- the trajectories a sweep keeps (``keep=``);
- :mod:`.result` -- :class:`SweepResult`, the per-case verdicts and margins;
- :mod:`.checkpoint` -- finished chunks on disk, refused when the sweep differs;
- :mod:`.sweep` -- :func:`sweep` itself: sampling, options, the run, the result.
"""

from .result import SweepCase, SweepInterrupted, SweepResult
from ..families.space import Choice, Interval
from .sweep import sweep

__all__ = ["sweep", "SweepResult", "SweepCase", "SweepInterrupted", "Interval", "Choice"]
