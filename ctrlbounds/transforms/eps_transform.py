"""The paper's coordinate changes (Examples 1-4) as one generic transform.

:class:`EpsTransform` is ``Phi(eps, t) = lower(t) + (upper(t) - lower(t)) s(eps)``
with a :class:`~ctrlbounds.transforms.sigmoids.Sigmoid` ``s``.  It is the
paper's

- Example 1 with ``sigmoid="rational"`` on ``scaled_corridor(g, r - 1, r + 1)``;
- Example 2 with ``"logistic"`` on ``scaled_corridor(g, r_low, r_up)``;
- Example 3 with ``"logistic"`` on any corridor;
- Example 4 with ``"exponential"`` on any corridor.

One difference from the paper, stated here on purpose: for ``g(t) < 0`` the
paper's ``Phi = g(t) S(eps)`` of Examples 1 and 2 *decreases* in eps
(``dPhi/deps = g S' < 0``), which breaks the hypothesis ``dPhi/deps > 0`` of
Theorems 2-4.  In the form above ``Phi`` always increases; it equals the
paper's ``Phi(-eps, t)`` where ``g < 0``.
"""

from __future__ import annotations

import numpy as np

from .._validation import reject_unknown_kwargs
from ..corridors.corridor import Corridor
from .base import Transform
from .sigmoids import as_sigmoid

__all__ = ["EpsTransform", "eps_transform"]


class EpsTransform(Transform):
    """``Phi(eps, t) = lower(t) + (upper(t) - lower(t)) s(eps)`` per channel.

    Build it with :func:`eps_transform`.

    Notes
    -----
    Derivatives, from (2_2): ``dPhi/deps = (upper - lower) s'(eps)`` and
    ``dPhi/dt = dlower (1 - s(eps)) + dupper s(eps)``; both are finite and
    warning-free for ``|eps|`` up to 700.  ``Phi`` is evaluated as
    ``upper - width (1 - s)`` for ``eps >= 0`` so that its distance to the
    nearer bound is exact.  The inverse uses the two distances
    ``y - lower`` and ``upper - y`` (never their ratio to a cancelled
    difference), see :meth:`inverse`.
    """

    def __init__(self, band, sigmoid):
        if not isinstance(band, Corridor):
            raise TypeError(f"band must be a ctrlbounds.Corridor, got {type(band).__name__}")
        self.band = band
        self.sigmoid = as_sigmoid(sigmoid)

    def _bounds(self, t):
        return self.band.lower(t), self.band.upper(t)

    def phi(self, eps, t):
        """``y = Phi(eps, t)``, eq. (2_2); strictly inside the corridor (condition (a))."""
        eps = self._as_channels("eps", eps, t)
        lo, up = self._bounds(t)
        width = up - lo
        return np.where(eps >= 0, up - width * self.sigmoid.sc(eps), lo + width * self.sigmoid.s(eps))

    def distances(self, eps, t):
        """Exact ``(Phi - lower, upper - Phi)`` for `eps` (both > 0)."""
        eps = self._as_channels("eps", eps, t)
        width = self.band.width(t)
        return width * self.sigmoid.s(eps), width * self.sigmoid.sc(eps)

    def margin(self, eps, t):
        """Distance of ``Phi(eps, t)`` to the nearer bound, exact even for large ``|eps|``."""
        below, above = self.distances(eps, t)
        return np.minimum(below, above)

    def inverse(self, y, t):
        """``eps = Phi^-1(y, t)`` (condition (b)).

        Computed from ``p = (y - lower)/width`` and ``q = (upper - y)/width``
        by :meth:`Sigmoid.inverse`; for the logistic sigmoid this is
        ``ln(y - lower) - ln(upper - y)`` (ERRATA.md 1).  On or outside the
        corridor the result is ``+inf`` (at or above the upper bound),
        ``-inf`` (at or below the lower bound) or NaN (NaN input); it never
        raises, so that python-control can evaluate the block at ``y = 0``
        before a simulation starts.
        """
        y = self._as_channels("y", y, t)
        lo, up = self._bounds(t)
        width = up - lo
        # over: the last floats inside give |eps| beyond the float range (+/-inf).
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            p = (y - lo) / width
            q = (up - y) / width
            inside = (p > 0) & (q > 0)
            eps = np.full(np.shape(p), np.nan)
            if np.any(inside):
                eps[inside] = self.sigmoid.inverse(p[inside], q[inside])
        eps[q <= 0] = np.inf
        eps[p <= 0] = -np.inf
        eps[~(width > 0)] = np.nan
        return eps

    def deps(self, eps, t):
        """Diagonal of ``dPhi/deps = (upper - lower) s'(eps) > 0`` (condition (c))."""
        eps = self._as_channels("eps", eps, t)
        return self.band.width(t) * self.sigmoid.ds(eps)

    def dt(self, eps, t):
        """``dPhi/dt = dlower (1 - s) + dupper s`` (condition (d))."""
        eps = self._as_channels("eps", eps, t)
        return self.band.dlower(t) * self.sigmoid.sc(eps) + self.band.dupper(t) * self.sigmoid.s(eps)

    def evaluate(self, eps, t):
        """``(Phi, dPhi/deps, dPhi/dt)`` sharing one evaluation of bounds and sigmoid."""
        if not (isinstance(eps, np.ndarray) and eps.shape == (self.v,) + np.shape(t)):
            eps = self._as_channels("eps", eps, t)
        return self.evaluate_on(eps, self.band.evaluate(t))

    def evaluate_on(self, eps, bounds):
        """:meth:`evaluate` from the bounds ``(lower, upper, dlower, dupper)`` at the times of `eps`.

        Lets a caller that evaluates many `eps` at the same times (a batch
        solver's Newton iterations) evaluate the bounds once, with
        ``band.evaluate(t)``.  `eps` must be an array of the bounds' shape
        (only the shapes are checked: this is a hot path).  Eq. (2_2) and its
        derivatives (class notes).
        """
        if len(bounds) != 4:
            raise ValueError("bounds must be (lower, upper, dlower, dupper) from band.evaluate(t), "
                             f"got {len(bounds)} arrays")
        lo, up, dlo, dup = bounds
        if np.shape(eps) != np.shape(lo):
            raise ValueError(f"eps has shape {np.shape(eps)} but the bounds have shape "
                             f"{np.shape(lo)}; evaluate the bounds at eps's times")
        width = up - lo
        s, sc, ds = self.sigmoid.jet(eps)
        y = np.where(eps >= 0, up - width * sc, lo + width * s)
        return y, width * ds, dlo * sc + dup * s

    def compile(self):
        """Return ``evaluate(eps, t)`` for a ``(v,)`` eps and one float t.

        Same values as :meth:`evaluate`, computed channel by channel with
        the compiled bounds and the sigmoid's scalar jet: the simulator's
        right-hand side calls it at every step.
        """
        lower, upper = (b.compile() for b in self.band.bounds)
        jet, v = self.sigmoid.scalar_jet, self.v
        empty = np.empty

        def evaluate(eps, t):
            lo, dlo = lower(t)
            up, dup = upper(t)
            if len(lo) < v:
                lo, dlo = lo * v, dlo * v
            if len(up) < v:
                up, dup = up * v, dup * v
            y, d_eps, d_t = empty(v), empty(v), empty(v)
            for i in range(v):
                e = float(eps[i])
                s, sc, ds = jet(e)
                width = up[i] - lo[i]
                y[i] = up[i] - width * sc if e >= 0 else lo[i] + width * s
                d_eps[i] = width * ds
                d_t[i] = dlo[i] * sc + dup[i] * s
            return y, d_eps, d_t

        return evaluate

    def __repr__(self):
        return f"eps_transform({self.band!r}, sigmoid={self.sigmoid.name!r})"


def eps_transform(band, sigmoid="logistic", **kwargs):
    """Coordinate change ``y = Phi(eps, t)`` mapping R^v onto a corridor, eq. (2_2).

    Parameters
    ----------
    band : Corridor
        The corridor (2_20).
    sigmoid : {"logistic", "rational", "exponential"} or Sigmoid
        ``"rational"`` is Example 1, ``"logistic"`` Examples 2 and 3,
        ``"exponential"`` Example 4; or a user
        :class:`~ctrlbounds.transforms.sigmoids.Sigmoid` (checked to be
        increasing onto (0, 1)).

    Returns
    -------
    EpsTransform

    Examples
    --------
    >>> import ctrlbounds as cb
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), sigmoid="logistic")
    >>> float(phi.phi(0.0, 0.0)[0]), round(float(phi.inverse(0.5, 0.0)[0]), 12)  # ln(1.5/0.5)
    (0.0, 1.098612288668)
    """
    reject_unknown_kwargs("eps_transform", kwargs)
    return EpsTransform(band, sigmoid)
