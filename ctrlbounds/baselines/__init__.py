"""Classic output-constraint laws as controllers of a closed loop.

Each is a controller for :func:`ctrlbounds.closed_loop`.

One module per law, each a factory returning a :class:`Baseline` (a
``ct.NonlinearIOSystem``) built on the same corridor objects as Furtat's
transform:

- :func:`funnel` -- funnel control, Ilchmann, Ryan and Sangwin (2002);
  :func:`funnel_gain` gives its gain ``k(t)`` along a response;
- :func:`ppc` -- low-complexity prescribed-performance control, Bechlioulis
  and Rovithakis (2014); equal to ``u = -k eps`` of the logistic transform;
- :func:`blf` -- a barrier-Lyapunov-function law, Tee, Ge and Tay (2009),
  with the time-varying bound of Tee, Ren and Ge (2011);
- :func:`cbf_filter` -- a control-barrier-function safety filter around any
  controller, Ames et al. (2017).

All are for relative degree one.  ``funnel`` and ``ppc`` need no model (a
positive high-frequency gain); ``blf`` and ``cbf_filter`` are given the
model ``y' = a(t, y) + b u``.  :meth:`Baseline.check` refuses a plant outside
a law's class (:func:`ctrlbounds.compare` calls it).
"""

from .base import Baseline, input_gain
from .blf import blf
from .cbf import cbf_filter
from .funnel import funnel, funnel_gain
from .ppc import ppc

__all__ = ["Baseline", "blf", "cbf_filter", "funnel", "funnel_gain", "input_gain", "ppc"]
