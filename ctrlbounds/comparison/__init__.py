"""Methods side by side: Furtat's laws and the baselines on the same plants.

- :func:`compare` -- every controller of a dict on one plant and corridor:
  the nominal run's margins and input effort, the fraction inside over a
  parameter space, the deployment searches (:mod:`.compare`);
- :class:`Comparison`, :class:`MethodResult` -- its results, as a table
  (``to_pandas()``) and a figure (``plot()``).
"""

from .compare import Comparison, MethodResult, compare

__all__ = ["Comparison", "MethodResult", "compare"]
