"""The output corridor (2_20): ``lower_i(t) < y_i(t) < upper_i(t)``.

A :class:`Corridor` holds the two bounds of ``v`` output channels, checks at
construction that ``lower < upper`` on a grid of times, and answers the
questions every other layer asks: the bounds and their derivatives at a time,
whether an output is strictly inside, and how far it is from the nearer bound.
"""

from __future__ import annotations

import numpy as np

from .._validation import reject_unknown_kwargs
from .bounds import as_bound

__all__ = ["Corridor"]

#: Times on which a new corridor is checked unless told otherwise.
DEFAULT_CHECK_TIMES = np.linspace(0.0, 50.0, 5001)


class Corridor:
    """Time-varying box ``lower_i(t) < y_i(t) < upper_i(t)``, eq. (2_20).

    Parameters
    ----------
    lower, upper : number, vector, callable, Bound, or list of these
        The bounds ``g_low(t)`` and ``g_up(t)`` of the paper.  A number or a
        vector is a constant bound; a callable ``g(t)`` returns a number or a
        ``(v,)`` vector; a list gives one bound per channel.  The shapes of
        :mod:`ctrlbounds.corridors.shapes` (:func:`funnel` (2_9),
        :func:`sinusoid` (2_11), ...) carry exact derivatives.  A scalar
        bound is broadcast to the channels of the other.
    dlower, dupper : callable or list of callables, optional
        Time derivatives of user callables.  Without them a central finite
        difference is used (see :class:`~ctrlbounds.corridors.bounds.FunctionBound`).
    check_times : array_like, optional
        Times at which ``lower < upper`` is checked when the corridor is
        built (default ``linspace(0, 50, 5001)``).  A failure raises a
        ``ValueError`` that names the channel, the time and both values.

    Attributes
    ----------
    v : int
        Number of output channels.

    Notes
    -----
    Evaluation follows one convention everywhere: for a scalar ``t`` the
    methods return ``(v,)`` arrays, for an array ``t`` of shape ``(M,)``
    they return ``(v, M)`` arrays.

    Examples
    --------
    >>> import numpy as np, ctrlbounds as cb
    >>> band = cb.Corridor(lambda t: -1 - np.exp(-t), 1.0)
    >>> band.v, band.contains([0.5], 0.0)
    (1, True)
    """

    def __init__(self, lower, upper, dlower=None, dupper=None, **kwargs):
        check_times = kwargs.pop("check_times", None)
        reject_unknown_kwargs("Corridor", kwargs)
        self._lower = as_bound(lower, dlower, name="lower")
        self._upper = as_bound(upper, dupper, name="upper")
        sizes = {self._lower.size, self._upper.size}
        if len(sizes - {1}) > 1:
            raise ValueError(
                f"lower has {self._lower.size} channels but upper has {self._upper.size}; "
                "give both bounds the same number of channels"
            )
        self.v = max(sizes)
        times = DEFAULT_CHECK_TIMES if check_times is None else np.asarray(check_times, float)
        self.check(times.reshape(-1))

    # -- evaluation ---------------------------------------------------------
    def _shape(self, values, t):
        return np.broadcast_to(values, (self.v,) + np.shape(t))

    def lower(self, t):
        """Lower bound ``g_low(t)``: ``(v,)`` or ``(v, len(t))``."""
        return np.array(self._shape(self._lower.value(t), t))

    def upper(self, t):
        """Upper bound ``g_up(t)``: ``(v,)`` or ``(v, len(t))``."""
        return np.array(self._shape(self._upper.value(t), t))

    def dlower(self, t):
        """Time derivative of the lower bound."""
        return np.array(self._shape(self._lower.derivative(t), t))

    def dupper(self, t):
        """Time derivative of the upper bound."""
        return np.array(self._shape(self._upper.derivative(t), t))

    def width(self, t):
        """``upper(t) - lower(t)``."""
        return self.upper(t) - self.lower(t)

    def evaluate(self, t):
        """Return ``(lower, upper, dlower, dupper)`` at `t` in one call."""
        lo, dlo = self._lower.jet(t)
        up, dup = self._upper.jet(t)
        if lo.shape[0] != self.v or up.shape[0] != self.v:
            lo, dlo, up, dup = (np.array(self._shape(a, t)) for a in (lo, dlo, up, dup))
        return lo, up, dlo, dup

    @property
    def bounds(self):
        """The two :class:`~ctrlbounds.corridors.bounds.Bound` objects ``(lower, upper)``."""
        return self._lower, self._upper

    # -- questions ----------------------------------------------------------
    def _as_output(self, y, t):
        y = np.asarray(y, dtype=float)
        want = (self.v,) + np.shape(t)
        if y.shape == np.shape(t) and self.v == 1 and y.ndim > 0:
            y = y.reshape(want)
        if y.ndim == 0 and self.v == 1 and np.ndim(t) == 0:
            y = y.reshape(1)
        if y.shape != want:
            raise ValueError(
                f"y must have shape {want} for a corridor of {self.v} channel(s) and "
                f"t of shape {np.shape(t)}, got shape {y.shape}"
            )
        return y

    def margin(self, y, t):
        """Signed distance of `y` to the nearer bound, per channel.

        Positive inside the corridor, zero on a bound, negative outside;
        NaN where `y` is NaN.  Shape ``(v,)`` or ``(v, len(t))``.
        """
        y = self._as_output(y, t)
        return np.minimum(y - self.lower(t), self.upper(t) - y)

    def contains(self, y, t):
        """True where every channel is strictly inside (2_20).

        Returns a bool for a scalar `t`, a ``(len(t),)`` bool array otherwise.
        """
        inside = np.all(self.margin(y, t) > 0, axis=0)
        return bool(inside) if np.ndim(inside) == 0 else inside

    def check(self, t):
        """Raise ``ValueError`` unless ``lower < upper`` (finite) at every time in `t`."""
        t = np.asarray(t, dtype=float).reshape(-1)
        lo, up = self.lower(t), self.upper(t)
        for name, values in (("lower", lo), ("upper", up)):
            bad = ~np.isfinite(values)
            if np.any(bad):
                i, j = np.argwhere(bad)[0]
                raise ValueError(
                    f"{name} bound of channel {i} is not finite at t={float(t[j])!r}: "
                    f"{float(values[i, j])!r}"
                )
        bad = lo >= up
        if np.any(bad):
            i, j = np.argwhere(bad)[0]
            raise ValueError(
                f"corridor is empty: lower >= upper in channel {i} at t={float(t[j])!r} "
                f"(lower={float(lo[i, j])!r}, upper={float(up[i, j])!r})"
            )

    def __repr__(self):
        return f"Corridor(v={self.v}, lower={self._lower!r}, upper={self._upper!r})"
