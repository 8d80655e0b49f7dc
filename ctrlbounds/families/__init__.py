"""Families of plants: parameter spaces, their samples, and when two members share a structure.

- :mod:`.space` -- intervals and finite choices of parameters, sampled by
  Sobol', Latin hypercube, random or grid points, with the corners of the box
  (:class:`Interval`, :class:`Choice`);
- :mod:`.structure` -- :func:`structure_key`, equal for values that compute the
  same thing (the same lambda written anew for every case).

Below both the sweeps (:mod:`ctrlbounds.sweeps`, which simulate a family) and
the certificates (:mod:`ctrlbounds.lmi`, which certify a whole box).
"""

from .space import Choice, Interval, as_space, sample_space
from .structure import structure_key

__all__ = ["Choice", "Interval", "as_space", "sample_space", "structure_key"]
