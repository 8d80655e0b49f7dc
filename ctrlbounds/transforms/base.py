"""The interface of a coordinate change ``y = Phi(eps, t)``, eq. (2_2).

Every transform implements four methods with one shape convention: for a
scalar ``t``, ``eps`` and ``y`` are ``(v,)`` vectors; for ``t`` of shape
``(M,)`` they are ``(v, M)`` arrays.  The transforms are componentwise
(diagonal), as all of the paper's, so :meth:`Transform.deps` returns the
diagonal of ``dPhi/deps``.

=================  =========================================================
``phi(eps, t)``    ``y = Phi(eps, t)``, inside the corridor: condition (a)
``inverse(y, t)``  ``eps = Phi^-1(y, t)``: condition (b)
``deps(eps, t)``   diagonal of ``dPhi/deps`` (> 0): conditions (c), Theorems 2-4
``dt(eps, t)``     ``dPhi/dt``, bounded: condition (d)
=================  =========================================================
"""

from __future__ import annotations

import abc

import numpy as np

__all__ = ["Transform"]


class Transform(abc.ABC):
    """Componentwise coordinate change ``y = Phi(eps, t)`` onto a corridor.

    Subclasses set :attr:`band` (the :class:`~ctrlbounds.Corridor`) and
    implement :meth:`phi`, :meth:`inverse`, :meth:`deps` and :meth:`dt`.
    :meth:`evaluate` and :meth:`margin` have generic implementations that a
    subclass may replace with faster or more exact ones.
    """

    band = None

    @property
    def v(self):
        """Number of channels."""
        return self.band.v

    @abc.abstractmethod
    def phi(self, eps, t):
        """``y = Phi(eps, t)``, eq. (2_2)."""

    @abc.abstractmethod
    def inverse(self, y, t):
        """``eps = Phi^-1(y, t)``; NaN or +/-inf outside the corridor (never raises)."""

    @abc.abstractmethod
    def deps(self, eps, t):
        """Diagonal of ``dPhi/deps``."""

    @abc.abstractmethod
    def dt(self, eps, t):
        """``dPhi/dt``."""

    def evaluate(self, eps, t):
        """Return ``(Phi, dPhi/deps, dPhi/dt)`` at once (used by the simulator)."""
        return self.phi(eps, t), self.deps(eps, t), self.dt(eps, t)

    def compile(self):
        """Return a fast ``evaluate(eps, t)`` for one float ``t`` (default: :meth:`evaluate`)."""
        return self.evaluate

    def margin(self, eps, t):
        """Distance of ``Phi(eps, t)`` to the nearer bound, per channel."""
        return self.band.margin(self.phi(eps, t), t)

    def _as_channels(self, name, value, t):
        """Broadcast `value` to ``(v,) + shape(t)`` or raise a clear ValueError."""
        value = np.asarray(value, dtype=float)
        want = (self.v,) + np.shape(t)
        if value.ndim == 0 and self.v == 1:
            value = value.reshape((1,) * len(want))
        if value.shape == np.shape(t) and self.v == 1 and value.ndim > 0:
            value = value.reshape(want)
        elif value.shape == (self.v,) and len(want) > 1:
            value = value.reshape((self.v,) + (1,) * (len(want) - 1))
        try:
            return np.broadcast_to(value, want)
        except ValueError:
            raise ValueError(
                f"{name} must have shape {want} for {self.v} channel(s) and t of shape "
                f"{np.shape(t)}, got shape {value.shape}"
            ) from None
