"""The output corridor (2_20): ``lower_i(t) < y_i(t) < upper_i(t)``.

A :class:`Corridor` holds the two bounds of ``v`` output channels, checks at
construction that ``lower < upper`` on a grid of times with a width that
double precision resolves, and answers the questions every other layer asks:
the bounds and their derivatives at a time, their kinks (breakpoints),
whether an output is strictly inside, and how far it is from the nearer
bound.
"""

from __future__ import annotations

import numpy as np

from .._validation import frozen_array
from .bounds import FunctionBound, _union, as_bound
from .checks import check_derivative

__all__ = ["Corridor", "as_check_times"]

#: Times on which a new corridor is checked unless told otherwise.
DEFAULT_CHECK_TIMES = frozen_array(np.linspace(0.0, 50.0, 5001))

#: A corridor narrower than this many ulps of its position is refused: the
#: coordinate change divides by the width, and ``y`` has only this many
#: representable values inside.
RESOLVABLE_ULPS = 16


def as_check_times(check_times):
    """Validate `check_times` (``None``: the default grid).

    Returns
    -------
    ndarray, shape (M,)
        A non-empty, finite 1-D array of times.

    Raises
    ------
    TypeError
        If `check_times` is not an array of numbers.
    ValueError
        If it is empty, not 1-D or not finite.
    """
    if check_times is None:
        return DEFAULT_CHECK_TIMES
    try:
        times = np.asarray(check_times, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"check_times must be a 1-D array of times, got {check_times!r}") from exc
    if times.ndim != 1 or times.size == 0:
        raise ValueError(
            f"check_times must be a non-empty 1-D array of times, got shape {times.shape}; "
            "pass e.g. np.linspace(0, t_end, 1001), or omit it for linspace(0, 50, 5001)"
        )
    bad = ~np.isfinite(times)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise ValueError(f"check_times must be finite, got check_times[{k}]={float(times[k])!r}")
    return times


def _shared_jet(jet, size, low, high, v):
    """``bounds(t)`` of ``(r + low, r + high)`` with ``r``'s compiled `jet` called once."""
    low, high = (tuple(np.broadcast_to(0.0 if c is None else c, (v,)).tolist()) for c in (low, high))
    if v == 1:
        (a,), (b,) = low, high

        def bounds1(t):
            (r,), dr = jet(t)
            return (r + a,), (r + b,), dr, dr

        return bounds1

    def bounds(t):
        r, dr = jet(t)
        if size < v:
            r, dr = r * v, dr * v
        return (tuple(x + c for x, c in zip(r, low)), tuple(x + c for x, c in zip(r, high)),
                dr, dr)

    return bounds


_FIX = ("correct the derivative, declare the kink there (FunctionBound(..., kinks=[...]) or "
        "a Bound's breakpoints()), or omit the derivative to use the central difference")


def _declared_derivatives(bound, side):
    """``(part, name, derivative name)`` of the parts of `bound` with the user's derivative."""
    entries = []
    for part in bound.declared_parts():
        label = getattr(part, "name", None) if isinstance(part, FunctionBound) else None
        if label is not None and (label == side or label.startswith(side + "[")):
            entries.append((part, label, f"d{label}"))       # from Corridor(dlower=, dupper=)
        elif part is bound:
            entries.append((part, side, f"the derivative of {side}"))
        else:
            label = label if label not in (None, "bound") else type(part).__name__
            entries.append((part, f"{label} in {side}", f"the derivative of {label} in {side}"))
    return tuple(entries)


class Corridor:
    """Time-varying box ``lower_i < y_i < upper_i``, eq. (2_20).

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
        Every derivative the user gives (these, a ``FunctionBound``'s, a
        user :class:`~ctrlbounds.Bound`'s) is checked against the central
        difference of the values, as :func:`~ctrlbounds.reference_corridor`
        checks ``dreference``: by :meth:`check`, so on `check_times` and on
        the output times of every run.
    check_times : array_like, optional
        Non-empty, finite 1-D array of times at which :meth:`check` runs
        when the corridor is built (default ``linspace(0, 50, 5001)``).

    Attributes
    ----------
    v : int
        Number of output channels.

    Raises
    ------
    TypeError
        If a bound is not a number, vector, callable or Bound, or an
        unknown keyword is given.
    ValueError
        If the channel counts differ, a bound is an empty array,
        `check_times` is empty, not 1-D or not finite, or :meth:`check`
        fails on `check_times`.

    Notes
    -----
    Evaluation follows one convention everywhere: for a scalar ``t`` the
    methods return ``(v,)`` arrays, for an array ``t`` of shape ``(M,)``
    they return ``(v, M)`` arrays.

    Examples
    --------
    >>> import numpy as np, ctrlbounds as cb
    >>> corridor = cb.Corridor(lambda t: -1 - np.exp(-t), 1.0)
    >>> corridor.v, corridor.contains([0.5], 0.0)
    (1, True)
    """

    def __init__(self, lower, upper, dlower=None, dupper=None, *, check_times=None):
        times = as_check_times(check_times)
        self._lower = as_bound(lower, dlower, name="lower")
        self._upper = as_bound(upper, dupper, name="upper")
        sizes = {self._lower.size, self._upper.size}
        if len(sizes - {1}) > 1:
            raise ValueError(
                f"lower has {self._lower.size} channels but upper has {self._upper.size}; "
                "give both bounds the same number of channels"
            )
        self.v = max(sizes)
        lower = _declared_derivatives(self._lower, "lower")
        self._declared = lower + tuple(entry for entry in _declared_derivatives(self._upper, "upper")
                                       if all(entry[0] is not seen for seen, _, _ in lower))
        try:
            self.check(times)
        except ValueError as exc:
            if check_times is None and self._holds_at(times[:1]):  # it fails later on: the
                raise ValueError(                                 # default may exceed the run
                    f"{exc}; a corridor is checked when built on t in [0, 50] s by default: if "
                    "it only has to hold on a shorter run, pass check_times=T of that run"
                ) from None
            raise

    def _holds_at(self, times):
        try:
            self.check(times)
        except ValueError:
            return False
        return True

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

    def compile(self):
        """Return a fast ``bounds(t)`` for one float ``t``.

        ``bounds(t)`` returns ``(lower, upper, dlower, dupper)``, each a tuple of ``v`` floats, equal to :meth:`evaluate`.  The
        simulator calls it at every right-hand-side evaluation.  When both
        bounds are one bound plus constants (``r - below``, ``r + above``
        of :func:`~ctrlbounds.reference_corridor`), that bound is evaluated
        once.
        """
        v = self.v
        part, low = self._lower.split_constant()
        other, high = self._upper.split_constant()
        if part is not None and part is other:
            return _shared_jet(part.compile(), part.size, low, high, v)
        lower, upper = self._lower.compile(), self._upper.compile()
        if self._lower.size == self._upper.size == v:
            def bounds(t):
                lo, dlo = lower(t)
                up, dup = upper(t)
                return lo, up, dlo, dup

            return bounds

        def broadcast(t):
            lo, dlo = lower(t)
            up, dup = upper(t)
            if len(lo) < v:
                lo, dlo = lo * v, dlo * v
            if len(up) < v:
                up, dup = up * v, dup * v
            return lo, up, dlo, dup

        return broadcast

    def slope_bound(self, t0, t1):
        """Upper bounds of the bounds' slopes on intervals, or None.

        ``(lower, upper)`` bounds of ``|dlower/dt|`` and ``|dupper/dt|``.

        :meth:`Bound.slope_bound` of the two bounds, each ``(v, K)``; None
        when either cannot say.
        """
        low, high = self._lower.slope_bound(t0, t1), self._upper.slope_bound(t0, t1)
        if low is None or high is None:
            return None
        shape = (self.v, np.size(t0))
        return np.broadcast_to(low, shape), np.broadcast_to(high, shape)

    @property
    def bounds(self):
        """The two bounds ``(lower, upper)``, each a ``Bound``."""
        return self._lower, self._upper

    def breakpoints(self, t0, t1):
        """Return the kinks of either bound in ``(t0, t1)``.

        The union over both bounds and all channels of
        :meth:`~ctrlbounds.corridors.bounds.Bound.breakpoints`: between two
        consecutive ones every bound is C1 and its derivative exact, so the
        simulator restarts its integrator at them.

        Parameters
        ----------
        t0, t1 : float
            Ends of the open interval, finite, ``t0 <= t1``.

        Returns
        -------
        ndarray, shape (K,)
            Sorted, read-only instants.

        Raises
        ------
        ValueError
            If `t0` or `t1` is not finite or ``t1 < t0``.

        Examples
        --------
        >>> import ctrlbounds as cb
        >>> corridor = cb.reference_corridor(([0.0, 1.0, 2.0], [0.0, 1.0, 1.5]), 0.2)
        >>> corridor.breakpoints(0.0, 5.0)
        array([1., 2.])
        """
        return _union([self._lower.breakpoints(t0, t1), self._upper.breakpoints(t0, t1)])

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

    def check(self, times):
        """Check that the corridor is non-empty and resolvable.

        At every time, in every channel: both bounds finite,
        ``lower < upper``, and a width of at least ``RESOLVABLE_ULPS = 16``
        ulps of the position ``max(|lower|, |upper|)`` (narrower, double
        precision cannot tell ``y`` apart inside).  Vectorized: the bounds
        are evaluated once on all of `times`.

        Parameters
        ----------
        times : array_like
            Finite times, any shape (flattened).

        Raises
        ------
        ValueError
            Naming the channel, the time and both values: if a bound is
            not finite, ``lower >= upper``, or the width is unresolvable
            (then also the width, the position, the smallest resolvable
            width and the remedies); or if `times` is not finite.  The
            earliest failing time is reported.

        Examples
        --------
        >>> import ctrlbounds as cb
        >>> corridor = cb.Corridor(0.0, lambda t: 1.0 - t / 10)
        Traceback (most recent call last):
        ...
        ValueError: corridor is empty: lower >= upper in channel 0 at t=10.0 (lower=0.0, upper=0.0); a corridor is checked when built on t in [0, 50] s by default: if it only has to hold on a shorter run, pass check_times=T of that run
        >>> corridor = cb.Corridor(0.0, lambda t: 1.0 - t / 10, check_times=[0.0, 5.0])
        >>> corridor.check([1.0, 2.0])
        """
        t = np.asarray(times, dtype=float).reshape(-1)
        bad = ~np.isfinite(t)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise ValueError(f"times must be finite, got {float(t[k])!r} at index {k}")
        lo, up = self.lower(t), self.upper(t)
        for part, name, derivative_name in self._declared:
            check_derivative(part, t, name=name, derivative_name=derivative_name, fix=_FIX)
        for name, values in (("lower", lo), ("upper", up)):
            bad = ~np.isfinite(values)
            if np.any(bad):
                i, j = np.argwhere(bad)[0]
                raise ValueError(
                    f"{name} bound of channel {i} is not finite at t={float(t[j])!r}: "
                    f"{float(values[i, j])!r}"
                )
        position = np.maximum(np.abs(lo), np.abs(up))
        smallest = RESOLVABLE_ULPS * np.spacing(position)
        bad = ~(up - lo >= smallest)  # empty or unresolvable
        if np.any(bad):
            j, i = np.argwhere(bad.T)[0]  # the earliest time, then the first channel
            a, b, when = float(lo[i, j]), float(up[i, j]), f"channel {i} at t={float(t[j])!r}"
            if a >= b:
                raise ValueError(f"corridor is empty: lower >= upper in {when} (lower={a!r}, upper={b!r})")
            raise ValueError(
                f"corridor is too narrow for double precision in {when}: width {b - a:.3g} at "
                f"position {float(position[i, j]):.6g} (lower={a!r}, upper={b!r}); the smallest "
                f"width resolvable there is {float(smallest[i, j]):.3g} ({RESOLVABLE_ULPS} ulps). "
                f"Shift the output (measure y - offset with an offset near {(a + b) / 2:.6g}) or "
                "widen the corridor"
            )

    def __repr__(self):
        return f"Corridor(v={self.v}, lower={self._lower!r}, upper={self._upper!r})"
