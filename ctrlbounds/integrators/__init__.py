"""ODE integrators: one case stepped by hand with exit events (:mod:`.stepping`)."""

from .stepping import Segment, integrate_segment

__all__ = ["Segment", "integrate_segment"]
