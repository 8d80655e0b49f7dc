"""Design: gains of Furtat's laws synthesized by LMIs over a box of plants.

=============================  ==============================================
:func:`synthesize`             the gains of a law with the largest certified
                               box, decay rate, or smallest certified |u|
:class:`Synthesis`             its answer (gains, controller, certificate,
                               history, the plant that limits the design)
:func:`scale_limit`            the box scale above which no gains of
                               Theorem 3's law can be certified (numpy)
=============================  ==============================================

The method and the numbers measured: ``docs/design.md``.
"""

from .limits import scale_limit
from .synthesis import DEFAULT_GAIN_BOUND, LAWS, OBJECTIVES, Synthesis, synthesize

__all__ = ["DEFAULT_GAIN_BOUND", "LAWS", "OBJECTIVES", "Synthesis", "scale_limit", "synthesize"]
