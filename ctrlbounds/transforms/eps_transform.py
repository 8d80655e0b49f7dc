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

from ..corridors.corridor import Corridor
from .base import Transform, as_margin
from .sigmoids import as_sigmoid

__all__ = ["EpsTransform", "eps_transform"]


class EpsTransform(Transform):
    """``Phi(eps, t) = lower + (upper - lower) s(eps)``, eq. (2_2).

    Per channel, with ``lower(t)`` and ``upper(t)`` the corridor's bounds.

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

    Examples
    --------
    >>> phi = cb.eps_transform(cb.Corridor(0.0, 2.0))        # logistic s
    >>> phi.phi(0.0, 0.0), phi.deps(0.0, 0.0)                # 2 s(0), 2 s'(0)
    (array([1.]), array([0.5]))
    >>> phi.inverse(phi.phi(1.5, 0.0), 0.0)
    array([1.5])
    """

    def __init__(self, corridor, sigmoid):
        if not isinstance(corridor, Corridor):
            raise TypeError(f"corridor must be a ctrlbounds.Corridor, got {type(corridor).__name__}")
        self.corridor = corridor
        self.sigmoid = as_sigmoid(sigmoid)

    def _bounds(self, t):
        return self.corridor.lower(t), self.corridor.upper(t)

    def phi(self, eps, t):
        """``y = Phi(eps, t)``, eq. (2_2); strictly inside the corridor (condition (a))."""
        eps = self._as_channels("eps", eps, t)
        lo, up = self._bounds(t)
        width = up - lo
        return np.where(eps >= 0, up - width * self.sigmoid.sc(eps), lo + width * self.sigmoid.s(eps))

    def distances(self, eps, t):
        """Exact ``(Phi - lower, upper - Phi)`` for `eps` (both > 0)."""
        eps = self._as_channels("eps", eps, t)
        width = self.corridor.width(t)
        return width * self.sigmoid.s(eps), width * self.sigmoid.sc(eps)

    def margin(self, eps, t):
        """Distance of ``Phi(eps, t)`` to the nearer bound, exact even for large ``|eps|``."""
        below, above = self.distances(eps, t)
        return np.minimum(below, above)

    def eps_at_margin(self, margin, t):
        """eps at `margin` widths from each bound, from the sigmoid.

        From (*), ``Phi - lower = width s(eps)`` and
        ``upper - Phi = width (1 - s(eps))``, eq. (2_2), so
        ``eps_low = sigmoid.inverse(margin, 1 - margin)`` and
        ``eps_up = sigmoid.inverse(1 - margin, margin)``, independent of
        the position, the width and the time (see
        :meth:`Transform.eps_at_margin`).  For ``margin = 1e-14``:
        ``-+32.236191`` (logistic, ``ln(1e14 - 1)``),
        ``-+4.9999999999999e13`` (rational, ``(1 - 2 margin)/(2 margin)``, ERRATA.md 3),
        ``-+31.543044`` (exponential, ``-ln(2e-14)``, ERRATA.md 2).

        Examples
        --------
        >>> import ctrlbounds as cb
        >>> phi = cb.eps_transform(cb.Corridor(1e9, 1e9 + 1e-3), "exponential")
        >>> [round(float(e[0]), 6) for e in phi.eps_at_margin(1e-14, 0.0)]
        [-31.543044, 31.543044]
        """
        margin = as_margin(margin)
        shape = (self.v,) + np.shape(t)
        low = self.sigmoid.inverse(np.float64(margin), np.float64(1.0 - margin))
        up = self.sigmoid.inverse(np.float64(1.0 - margin), np.float64(margin))
        return np.full(shape, float(low)), np.full(shape, float(up))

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
        return self.corridor.width(t) * self.sigmoid.ds(eps)

    def dt(self, eps, t):
        """``dPhi/dt = dlower (1 - s) + dupper s`` (condition (d))."""
        eps = self._as_channels("eps", eps, t)
        return self.corridor.dlower(t) * self.sigmoid.sc(eps) + self.corridor.dupper(t) * self.sigmoid.s(eps)

    def evaluate(self, eps, t):
        """``(Phi, dPhi/deps, dPhi/dt)`` sharing one evaluation of bounds and sigmoid."""
        if not (isinstance(eps, np.ndarray) and eps.shape == (self.v,) + np.shape(t)):
            eps = self._as_channels("eps", eps, t)
        return self.evaluate_on(eps, self.corridor.evaluate(t))

    def time_data(self, t):
        """The bounds ``(lower, upper, dlower, dupper)`` at `t`."""
        return self.corridor.evaluate(t)

    def curvature(self, eps, t, data=None):
        """Closed form of :meth:`Transform.curvature`.

        ``((dupper - dlower)/width, d ln s'/deps)``.

        From (*): ``d(dPhi/dt)/deps = (dupper - dlower) s'`` over
        ``dPhi/deps = width s'``, and ``ln dPhi/deps = ln width + ln s'``
        (:meth:`Sigmoid.log_slope`).  `data` are the bounds at `t`
        (:meth:`time_data`), evaluated here when not given.
        """
        lo, up, dlo, dup = self.corridor.evaluate(t) if data is None else data
        return (dup - dlo) / (up - lo), self.sigmoid.log_slope(eps)

    def output_and_margin(self, eps, t):
        """``(Phi, margin)`` of trajectories on one time grid.

        `eps` is ``(cases, v, M)`` for ``t`` of shape ``(M,)``.

        The bounds are evaluated once on the grid for all cases, and ``y``
        and the margin share one evaluation of the sigmoid: the margin is
        ``min(width s, width (1 - s))``, eq. (2_2), as :meth:`margin`.
        """
        lo, up = self.corridor.lower(t), self.corridor.upper(t)                  # (v, M)
        width = up - lo
        below, above = width * self.sigmoid.s(eps), width * self.sigmoid.sc(eps)
        return np.where(eps >= 0, up - above, lo + below), np.minimum(below, above)

    def evaluate_on(self, eps, bounds):
        """:meth:`evaluate` from the bounds ``(lower, upper, dlower, dupper)`` at the times of `eps`.

        Lets a caller that evaluates many `eps` at the same times (a batch
        solver's Newton iterations) evaluate the bounds once, with
        ``corridor.evaluate(t)``.  `eps` must be an array of the bounds' shape
        (only the shapes are checked: this is a hot path).  Eq. (2_2) and its
        derivatives (class notes).
        """
        if len(bounds) != 4:
            raise ValueError("bounds must be (lower, upper, dlower, dupper) from corridor.evaluate(t), "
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
        bounds = self.corridor.compile()
        jet, v = self.sigmoid.scalar_jet, self.v
        empty, array = np.empty, np.array
        if v == 1:
            scalar = self.compile_scalar()

            def evaluate1(eps, t):
                y, d_eps, d_t = scalar(eps.item(0), t)
                return array((y,)), array((d_eps,)), array((d_t,))

            return evaluate1

        def evaluate(eps, t):
            lo, up, dlo, dup = bounds(t)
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

    def compile_measurement(self, margin):
        """Return ``measure(y, t)``: ``Phi^-1`` saturated near the bounds.

        The values of :meth:`Transform.compile_measurement`, computed per
        channel on floats: ``eps_max`` depends on the sigmoid only
        (:meth:`eps_at_margin`) and is found once; the bounds are the
        compiled ones.
        """
        eps_low, eps_up = self.eps_at_margin(margin, 0.0)
        limit = float(max(abs(eps_low[0]), abs(eps_up[0])))
        bounds, inverse, v = self.corridor.compile(), self.sigmoid.inverse, self.v
        empty, nan, errstate = np.empty, np.nan, np.errstate

        def measure(y, t):
            lo, up, _, _ = bounds(t)
            eps = empty(v)
            for i, value in enumerate(np.asarray(y, dtype=float).tolist()):
                width = up[i] - lo[i]
                p, q = (value - lo[i]) / width, (up[i] - value) / width
                if value != value:
                    eps[i] = nan
                elif p <= 0.0:
                    eps[i] = -limit
                elif q <= 0.0:
                    eps[i] = limit
                else:
                    e = _inverse_near_bounds(inverse, p, q, errstate)
                    eps[i] = -limit if e < -limit else limit if e > limit else e
            return eps

        return measure

    def compile_scalar(self):
        """Return ``evaluate(e, t)`` on floats, for one channel.

        ``(Phi, dPhi/deps, dPhi/dt)`` of (2_2) as Python floats for a float
        ``e`` and ``t``: :meth:`compile` without the arrays, the form the
        simulator's one-channel right-hand side uses.
        """
        if self.v != 1:
            raise ValueError(f"compile_scalar is for one channel; this transform has {self.v}")
        bounds, jet = self.corridor.compile(), self.sigmoid.scalar_jet

        def evaluate(e, t):
            (lo,), (up,), (dlo,), (dup,) = bounds(t)
            s, sc, ds = jet(e)
            width = up - lo
            return (up - width * sc if e >= 0 else lo + width * s), width * ds, dlo * sc + dup * s

        return evaluate

    def __repr__(self):
        return f"eps_transform({self.corridor!r}, sigmoid={self.sigmoid.name!r})"


def _inverse_near_bounds(inverse, p, q, errstate):
    """``float(inverse(p, q))``; within 1e-300 of a bound it may overflow (clipped by the caller)."""
    if p > 1e-300 and q > 1e-300:
        return float(inverse(p, q))
    with errstate(over="ignore", divide="ignore"):
        return float(inverse(p, q))


def eps_transform(corridor, sigmoid="logistic"):
    """Coordinate change ``y = Phi(eps, t)`` onto a corridor, (2_2).

    It maps R^v onto the corridor.

    Parameters
    ----------
    corridor : Corridor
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
    return EpsTransform(corridor, sigmoid)
