"""C1 bound functions ``g(t)`` with their exact time derivatives.

The corridor (2_20) of the paper is ``lower_i(t) < y_i(t) < upper_i(t)`` with
bounds that are bounded together with their first derivatives.  A
:class:`Bound` is one such vector-valued function of time together with its
derivative.  Every variant implements the same three methods:

``value(t)``
    ``(size,) + shape(t)`` array of ``g(t)``.
``derivative(t)``
    ``(size,) + shape(t)`` array of ``dg/dt``.
``breakpoints(t0, t1)``
    sorted instants in ``(t0, t1)`` where ``g`` is continuous but not C1
    (declared kinks); empty for the smooth shapes.  Between two consecutive
    breakpoints every bound is C1 and ``derivative`` is exact; at a
    breakpoint it is either one-sided value.  The simulator restarts its
    integrator there, as at a disturbance's jumps.

Bounds combine with ``+``, ``-`` and multiplication by numbers, keeping
their derivatives exact and their breakpoints, so the paper's shapes
((2_9), (2_11), (5_11), (5_12), Example 7) are sums of a few elementary
pieces.  A user callable without a derivative gets the central finite
difference of :class:`FunctionBound`; samples ``(times, values)`` are
interpolated piecewise linearly by :class:`Interpolated`.
"""

from __future__ import annotations

import abc
import bisect
import numbers

import numpy as np

from .._validation import as_finite_scalar, as_time_grid, frozen_array

__all__ = [
    "Bound",
    "Constant",
    "FunctionBound",
    "Interpolated",
    "Stacked",
    "Sum",
    "Scaled",
    "Piecewise",
    "SignSwitched",
    "as_bound",
    "central_difference",
]


def _as_time(t):
    t = np.asarray(t, dtype=float)
    return t


#: Step of the central difference relative to ``max(1, |t|)``: it balances
#: the truncation error ``h**2 |g'''| / 6`` against rounding, ``eps |g| / h``.
FD_STEP = np.finfo(float).eps ** (1.0 / 3.0)

_NO_BREAKPOINTS = frozen_array(np.empty(0))


def _interval(t0, t1):
    """Check the ends of the open interval of :meth:`Bound.breakpoints`."""
    t0 = as_finite_scalar("t0", t0)
    t1 = as_finite_scalar("t1", t1)
    if t1 < t0:
        raise ValueError(f"breakpoints() needs t0 <= t1, got t0={t0!r}, t1={t1!r}")
    return t0, t1


def _inside(points, t0, t1):
    """Entries of the sorted read-only array `points` in ``(t0, t1)`` (a view)."""
    t0, t1 = _interval(t0, t1)
    lo = np.searchsorted(points, t0, side="right")
    return points[lo:np.searchsorted(points, t1, side="left")]


def _union(arrays):
    """Sorted, read-only union of breakpoint arrays."""
    arrays = [a for a in arrays if a.size]
    if not arrays:
        return _NO_BREAKPOINTS
    return arrays[0] if len(arrays) == 1 else frozen_array(np.unique(np.concatenate(arrays)))


def as_kinks(name, kinks):
    """Declared kink instants as a sorted, read-only, finite 1-D array."""
    if kinks is None:
        return _NO_BREAKPOINTS
    if isinstance(kinks, (bool, np.bool_, str)) or callable(kinks):
        raise TypeError(f"{name} must be a sequence of times, got {kinks!r}")
    try:
        arr = np.asarray(kinks, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be a sequence of times, got {kinks!r}") from exc
    if arr.ndim != 1:
        raise ValueError(
            f"{name} must be a 1-D sequence of times, got an array of shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {name}={arr.tolist()!r}")
    return frozen_array(np.unique(arr))


def nearest_kink(kinks, t):
    """The entry of the sorted, non-empty array `kinks` nearest to each `t`."""
    j = np.searchsorted(kinks, t)
    left, right = kinks[np.maximum(j - 1, 0)], kinks[np.minimum(j, kinks.size - 1)]
    return np.where(np.abs(t - left) <= np.abs(right - t), left, right)


def _one_sided(t, h, kinks):
    """+1 (forward) or -1 (backward) where a kink lies in ``(t - h, t + h)``, else 0.

    At or right of the kink the difference looks forward, left of it
    backward, so that it never straddles the kink.
    """
    side = np.zeros(t.shape)
    if kinks.size:
        kink = nearest_kink(kinks, t)
        near = np.abs(kink - t) < h
        side[near] = np.where(t[near] >= kink[near], 1.0, -1.0)
    return side


def central_difference(value, t, kinks=_NO_BREAKPOINTS):
    """Finite-difference derivative of a function of time.

    The central difference ``(g(t+h) - g(t-h)) / (2h)`` with
    ``h = FD_STEP * max(1, |t|)`` (error ``h**2 |g'''| / 6``); within a step
    of a kink the second-order one-sided difference
    ``(4 g(t+s) - g(t+2s) - 3 g(t)) / (2s)``, ``s = +/-h``, on the side of
    `t` (forward at the kink itself): a one-sided derivative there, never
    the average of both sides.

    Parameters
    ----------
    value : callable
        ``value(t)`` for a 1-D array ``t`` returns a ``(size, len(t))`` array.
    t : array_like
        Times.
    kinks : ndarray, optional
        Sorted kink instants.

    Returns
    -------
    ndarray, shape ``(size,) + shape(t)``

    Examples
    --------
    >>> import numpy as np
    >>> g = lambda t: np.abs(t - 1.0)[np.newaxis]
    >>> central_difference(g, [0.0, 1.0, 2.0], np.array([1.0])).round(6)
    array([[-1.,  1.,  1.]])
    """
    t = _as_time(t)
    flat = t.reshape(-1)
    h = FD_STEP * np.maximum(1.0, np.abs(flat))
    out = (value(flat + h) - value(flat - h)) / (2.0 * h)
    side = _one_sided(flat, h, kinks)
    near = side != 0
    if np.any(near):
        tn, s = flat[near], side[near] * h[near]
        out[:, near] = (4.0 * value(tn + s) - value(tn + 2.0 * s) - 3.0 * value(tn)) / (2.0 * s)
    return out.reshape(out.shape[:1] + t.shape)


class Bound(abc.ABC):
    """A C1 vector function of time ``g(t)`` with its derivative.

    Subclasses set :attr:`size` and implement :meth:`value` and
    :meth:`derivative`; both take ``t`` of any shape and return an array of
    shape ``(size,) + t.shape``.  A bound with kinks (continuous, not C1)
    also overrides :meth:`breakpoints`; composites return the union of
    their parts'.

    Examples
    --------
    A user bound ``g(t) = 1 + t^2`` (one channel) subclasses ``Bound``:

    >>> class Parabola(cb.Bound):
    ...     size = 1
    ...     def value(self, t):
    ...         return 1.0 + np.asarray(t, dtype=float)[None] ** 2
    ...     def derivative(self, t):
    ...         return 2.0 * np.asarray(t, dtype=float)[None]
    >>> g = Parabola()
    >>> g.value(2.0), g.derivative([0.0, 1.0])
    (array([5.]), array([[0., 2.]]))
    >>> corridor = cb.Corridor(-g.value(0.0), g)    # -1 < y < 1 + t^2
    >>> corridor.upper(3.0)
    array([10.])
    """

    size: int = 1

    @abc.abstractmethod
    def value(self, t):
        """Return ``g(t)``, shape ``(size,) + shape(t)``."""

    @abc.abstractmethod
    def derivative(self, t):
        """Return ``dg/dt``, shape ``(size,) + shape(t)``."""

    def slope_bound(self, t0, t1):
        """An upper bound of ``|dg/dt|`` on intervals, or None.

        On each interval ``[t0_k, t1_k]``.

        Parameters
        ----------
        t0, t1 : ndarray, shape (K,)
            Interval ends, ``t0 <= t1``, with no kink of ``g`` inside.

        Returns
        -------
        ndarray or None
            ``(size, K)``; None when the bound cannot say (the default:
            a user's function of time).  The sampled closed form of
            :mod:`ctrlbounds.simulation.closed_form` proves an output inside
            between two knots only with it; without it every hold interval
            is integrated by the event stepper.
        """
        return None

    def breakpoints(self, t0, t1):
        """Return the kinks of ``g`` in the open interval ``(t0, t1)``.

        Parameters
        ----------
        t0, t1 : float
            Ends of the open interval, finite, ``t0 <= t1``.

        Returns
        -------
        ndarray, shape (K,)
            Sorted, read-only instants where ``g`` is continuous but not
            C1.  Between two consecutive ones ``g`` is C1 and
            :meth:`derivative` is exact; at one of them it is either
            one-sided value.  Empty for a C1 bound (the default).

        Raises
        ------
        ValueError
            If `t0` or `t1` is not finite or ``t1 < t0``.

        Examples
        --------
        >>> import ctrlbounds as cb
        >>> cb.funnel(2.0, 1.0, 0.5).breakpoints(0.0, 10.0)
        array([], dtype=float64)
        >>> ramp = cb.FunctionBound(lambda t: 1.0 - t)
        >>> cb.piecewise([ramp, 0.0], [1.0], kinks=True).breakpoints(0.0, 10.0)
        array([1.])
        """
        return _inside(_NO_BREAKPOINTS, t0, t1)

    def jet(self, t):
        """Return ``(g(t), dg/dt(t))``; composites evaluate once."""
        return self.value(t), self.derivative(t)

    def compile(self):
        """Return a fast ``jet(t)`` for one float ``t``.

        The compiled jet returns ``(values, slopes)`` as tuples of floats.
        The simulator calls it at every right-hand-side evaluation; the
        paper's shapes compile to plain ``math`` code.  The default wraps
        :meth:`jet`.
        """
        def jet(t):
            value, slope = self.jet(np.asarray(t, dtype=float))
            return tuple(value.tolist()), tuple(slope.tolist())

        return jet

    def split_constant(self):
        """Return ``(part, offset)`` with ``g(t) = part(t) + offset``.

        ``part`` is None for a constant bound and ``offset`` None for no
        constant term (an offset is a ``(size,)`` array).  Compilation uses
        it to evaluate a reference shared by both bounds once
        (:meth:`~ctrlbounds.Corridor.compile`); the default is ``(self, None)``.
        """
        return self, None

    def declared_parts(self):
        """The parts of this bound whose derivative is the user's.

        A derivative the user wrote (a :class:`FunctionBound`'s
        `derivative`, ``Corridor(dlower=, dupper=)``, a user subclass of
        :class:`Bound`) may disagree with the values;
        :class:`~ctrlbounds.Corridor` checks these parts against the
        central difference of their values
        (:func:`~ctrlbounds.corridors.checks.check_derivative`).  The
        library's shapes and composites carry exact derivatives and
        return only their user parts.

        Returns
        -------
        tuple of Bound
            ``(self,)`` for a user subclass (the default).
        """
        return (self,)

    def __call__(self, t):
        return self.value(t)

    # Arithmetic keeps derivatives exact.
    def __add__(self, other):
        return Sum(self, as_bound(other, name="right operand of +"))

    __radd__ = __add__

    def __sub__(self, other):
        return Sum(self, Scaled(as_bound(other, name="right operand of -"), -1.0))

    def __rsub__(self, other):
        return Sum(as_bound(other, name="left operand of -"), Scaled(self, -1.0))

    def __neg__(self):
        return Scaled(self, -1.0)

    def __mul__(self, factor):
        if not isinstance(factor, numbers.Real):
            return NotImplemented
        return Scaled(self, factor)

    __rmul__ = __mul__


class Constant(Bound):
    """A constant bound ``g(t) = c``, scalar or one per channel."""

    def __init__(self, c):
        c = np.atleast_1d(np.asarray(c, dtype=float))
        if c.ndim != 1 or not np.all(np.isfinite(c)):
            raise ValueError(f"a constant bound must be a finite scalar or vector, got {c!r}")
        self.c = c
        self.size = c.size

    def declared_parts(self):
        return ()

    def slope_bound(self, t0, t1):
        return np.zeros((self.size, np.size(t0)))

    def value(self, t):
        t = _as_time(t)
        return np.broadcast_to(self.c.reshape((-1,) + (1,) * t.ndim), (self.size,) + t.shape).copy()

    def derivative(self, t):
        t = _as_time(t)
        return np.zeros((self.size,) + t.shape)

    def compile(self):
        values, slopes = tuple(self.c.tolist()), (0.0,) * self.size
        return lambda t: (values, slopes)

    def split_constant(self):
        return None, self.c

    def __repr__(self):
        return f"Constant({self.c.tolist() if self.size > 1 else float(self.c[0])!r})"


class FunctionBound(Bound):
    """A bound given by a user callable ``g(t)``.

    Parameters
    ----------
    func : callable
        ``func(t)`` for a scalar ``t`` returns a number or a ``(size,)``
        array.  It is first called with an array of times; if that fails or
        returns the wrong shape, it is called once per time (slower).
    derivative : callable, optional
        ``dg/dt`` with the same conventions.  Without it the derivative is
        :func:`~ctrlbounds.corridors.bounds.central_difference`: ``(g(t+h) - g(t-h)) / (2h)`` with
        ``h = eps**(1/3) * max(1, |t|)`` (error ``h**2 |g'''| / 6``: about
        ``1e-10`` relative for smooth ``g`` near ``t = 0``, growing like
        ``t**2``), one-sided within ``h`` of a kink; `func` must then also
        be defined slightly before ``t = 0``.  A given derivative is
        checked against that difference by the :class:`~ctrlbounds.Corridor`
        that uses the bound, when it is built and on every run's output
        times (:func:`~ctrlbounds.corridors.checks.check_derivative`).
    size : int, optional
        Number of channels; found by evaluating ``func(0.0)`` if omitted.
    name : str
        Used in error messages (the derivative is called ``d<name>``).
    kinks : sequence of float, optional
        Instants where ``g`` is continuous but not C1, reported by
        :meth:`breakpoints`.

    Raises
    ------
    TypeError
        If `func` or `derivative` is not callable, or `kinks` is not a
        sequence of times.
    ValueError
        If ``func(0.0)`` is not a number or a vector, or `kinks` is not
        finite and 1-D.

    Examples
    --------
    >>> import numpy as np, ctrlbounds as cb
    >>> g = cb.FunctionBound(lambda t: 2.0 + np.abs(np.sin(t)), kinks=[np.pi])
    >>> g.breakpoints(0.0, 5.0)
    array([3.14159265])
    >>> g.derivative([np.pi / 2, np.pi]).round(6)  # right-sided at the kink
    array([[0., 1.]])
    """

    def __init__(self, func, derivative=None, *, size=None, name="bound", kinks=None):
        if not callable(func):
            raise TypeError(f"{name} must be a number, a Bound or a callable g(t), got {func!r}")
        if derivative is not None and not callable(derivative):
            raise TypeError(f"the derivative of {name} must be callable, got {derivative!r}")
        self.func = func
        self.dfunc = derivative
        self.name = name
        self.kinks = as_kinks("kinks", kinks)
        if size is None:
            first = np.atleast_1d(self._call(func, np.asarray(0.0)))
            if first.ndim != 1:
                raise ValueError(
                    f"{name}(t) must return a number or a 1-D vector, got an array of "
                    f"shape {first.shape} at t=0.0"
                )
            size = first.shape[0]
        self.size = int(size)

    def declared_parts(self):
        return () if self.dfunc is None else (self,)

    def _call(self, func, t, label=None):
        label = self.name if label is None else label
        try:
            out = np.asarray(func(t), dtype=float)
        except Exception as exc:  # the user's function failed
            raise ValueError(f"{label}(t) raised {type(exc).__name__}: {exc}") from exc
        return out

    def _evaluate(self, func, t, label):
        t = _as_time(t)
        want = (self.size,) + t.shape
        try:
            out = np.asarray(func(t), dtype=float)
            if out.shape == t.shape and self.size == 1:
                out = out.reshape(want)
            elif out.shape in ((), (self.size,)) and t.ndim > 0:
                raise ValueError("not vectorized")
            out = np.broadcast_to(out, want) if out.shape != want else out
        except Exception:  # not vectorized (or failing): call once per time
            flat = [self._call_once(func, ti, label) for ti in t.reshape(-1)]
            out = np.stack(flat, axis=-1).reshape(want) if flat else np.zeros(want)
        return np.array(out, dtype=float)

    def _call_once(self, func, t, label):
        """``func(t)`` for one scalar time, checked to be a number or a ``(size,)`` vector."""
        out = self._call(func, t, label)
        if out.shape == (self.size,):
            return out
        if out.shape in ((), (1,)):
            return np.full(self.size, out.reshape(-1)[0])
        raise ValueError(
            f"{label}(t) must return a number or a vector of {self.size} entries, "
            f"got an array of shape {out.shape} at t={float(t)!r}"
        )

    def value(self, t):
        return self._evaluate(self.func, t, self.name)

    def derivative(self, t):
        if self.dfunc is not None:
            return self._evaluate(self.dfunc, t, f"d{self.name}")
        return central_difference(self.value, t, self.kinks)

    def breakpoints(self, t0, t1):
        return _inside(self.kinks, t0, t1)

    def compile(self):
        """Compiled jet: the user's callables called on the float ``t``.

        The same values as :meth:`jet`: the given derivative, or the central
        difference of :func:`~ctrlbounds.corridors.bounds.central_difference`
        (its one-sided form within a step of a kink goes through :meth:`jet`).
        """
        value = self._scalar_caller(self.func, self.name)
        if self.dfunc is not None:
            slope = self._scalar_caller(self.dfunc, f"d{self.name}")
            return lambda t: (value(t), slope(t))
        kinks, general, bisect_left = self.kinks.tolist(), Bound.compile(self), bisect.bisect_left

        def jet(t):
            h = FD_STEP * max(1.0, abs(t))
            if kinks:
                k = bisect_left(kinks, t)
                if (k < len(kinks) and kinks[k] - t < h) or (k and t - kinks[k - 1] < h):
                    return general(t)
            two_h = 2.0 * h
            return value(t), tuple((a - b) / two_h for a, b in zip(value(t + h), value(t - h)))

        return jet

    def _scalar_caller(self, func, label):
        """``call(t) -> tuple`` of `size` floats for one float ``t`` (checked like :meth:`value`)."""
        size, call_once, real = self.size, self._call_once, (float, np.float64)
        ndarray, shape = np.ndarray, (size,)

        def call(t):
            try:
                out = func(t)
            except Exception:  # noqa: BLE001 - _call_once raises the ValueError naming it
                return tuple(call_once(func, t, label).tolist())
            if out.__class__ in real:
                return (float(out),) * size
            if out.__class__ is ndarray and out.shape == shape and out.dtype.kind == "f":
                return tuple(out.tolist())  # no second call for the common vector
            return tuple(call_once(func, t, label).tolist())

        return call

    def __repr__(self):
        kinks = f", kinks={self.kinks.tolist()!r}" if self.kinks.size else ""
        return f"FunctionBound({self.func!r}, derivative={self.dfunc!r}{kinks})"


class Interpolated(Bound):
    """Piecewise linear interpolation of samples ``(times, values)``.

    This is how python-control gives a signal: values at sample times,
    linearly interpolated in between.  Before ``times[0]`` and after
    ``times[-1]`` the end values are held.  The derivative is the slope of
    the segment ``[times[k], times[k+1])`` containing ``t`` (zero outside),
    so at a sample time it is the right-hand slope; the breakpoints are the
    sample times where the slope changes.

    Parameters
    ----------
    times : array_like, shape (K,)
        Strictly increasing, finite sample times, ``K >= 2``.
    values : array_like, shape (K,) or (size, K)
        Finite samples, one row per channel.
    name : str
        Used in error messages.

    Raises
    ------
    TypeError
        If `times` or `values` is not an array of numbers.
    ValueError
        If `times` is not a strictly increasing grid of at least 2 finite
        times, or `values` is not finite or does not have ``K`` columns.

    Examples
    --------
    >>> from ctrlbounds.corridors.bounds import Interpolated
    >>> r = Interpolated([0.0, 1.0, 3.0], [0.0, 2.0, 2.0])
    >>> r.value([0.5, 2.0, 9.0]), r.derivative([0.5, 1.0, 9.0])
    (array([[1., 2., 2.]]), array([[2., 0., 0.]]))
    >>> r.breakpoints(-1.0, 5.0)
    array([0., 1.])
    """

    def __init__(self, times, values, *, name="signal"):
        times = as_time_grid(f"the times of {name}", times)
        try:
            values = np.array(values, dtype=float)
        except (TypeError, ValueError) as exc:
            raise TypeError(f"the values of {name} must be an array of numbers, got {values!r}") from exc
        if values.ndim not in (1, 2) or values.shape[-1] != times.size:
            raise ValueError(
                f"the values of {name} must have shape ({times.size},) or (v, {times.size}) for "
                f"{times.size} sample times, got shape {values.shape}"
            )
        values = values.reshape(1, -1) if values.ndim == 1 else values
        if not np.all(np.isfinite(values)):
            i, k = np.argwhere(~np.isfinite(values))[0]
            raise ValueError(
                f"the values of {name} must be finite, got {float(values[i, k])!r} in channel {i} "
                f"at t={float(times[k])!r}"
            )
        zero = np.zeros((values.shape[0], 1))
        # slopes[:, k] holds on [times[k-1], times[k]); anchors are the segments' left ends.
        self.slopes = frozen_array(np.hstack((zero, np.diff(values, axis=1) / np.diff(times), zero)))
        self.anchor_times = frozen_array(np.concatenate(([times[0]], times)))
        self.anchor_values = frozen_array(np.hstack((values[:, :1], values)))
        self.kinks = frozen_array(times[np.any(np.diff(self.slopes, axis=1) != 0, axis=0)])
        self.size = values.shape[0]

    def declared_parts(self):
        return ()

    def jet(self, t):
        t = _as_time(t)
        k = np.searchsorted(self.anchor_times[1:], t, side="right")
        slope = self.slopes[:, k]
        return self.anchor_values[:, k] + slope * (t - self.anchor_times[k]), slope

    def slope_bound(self, t0, t1):
        # the slope is constant between kinks: the larger of the two ends' slopes
        return np.maximum(np.abs(self.derivative(t0)), np.abs(self.derivative(t1)))

    def value(self, t):
        return self.jet(t)[0]

    def derivative(self, t):
        return self.jet(t)[1]

    def breakpoints(self, t0, t1):
        return _inside(self.kinks, t0, t1)

    def compile(self):
        times = self.anchor_times[1:].tolist()
        anchors, starts = self.anchor_values.T.tolist(), self.anchor_times.tolist()
        slopes = self.slopes.T.tolist()

        bisect_right = bisect.bisect_right
        if self.size == 1:
            anchor1, slope1 = [a[0] for a in anchors], [(s[0],) for s in slopes]

            def jet1(t):
                k = bisect_right(times, t)
                return (anchor1[k] + slope1[k][0] * (t - starts[k]),), slope1[k]

            return jet1

        def jet(t):
            k = bisect_right(times, t)
            dt, slope = t - starts[k], slopes[k]
            return tuple(v + s * dt for v, s in zip(anchors[k], slope)), tuple(slope)

        return jet

    def __repr__(self):
        return f"Interpolated(<{self.anchor_times.size - 1} samples, {self.size} channel(s)>)"


class Stacked(Bound):
    """Channels ``col{g_1(t), ..., g_v(t)}`` of separate bounds."""

    def __init__(self, parts):
        self.parts = tuple(parts)
        if not self.parts:
            raise ValueError("a stacked bound needs at least one channel")
        self.size = sum(p.size for p in self.parts)

    def declared_parts(self):
        return tuple(q for p in self.parts for q in p.declared_parts())

    def slope_bound(self, t0, t1):
        parts = [p.slope_bound(t0, t1) for p in self.parts]
        return None if any(b is None for b in parts) else np.concatenate(parts, axis=0)

    def value(self, t):
        return np.concatenate([p.value(t) for p in self.parts], axis=0)

    def derivative(self, t):
        return np.concatenate([p.derivative(t) for p in self.parts], axis=0)

    def breakpoints(self, t0, t1):
        return _union([p.breakpoints(t0, t1) for p in self.parts])

    def compile(self):
        parts = [p.compile() for p in self.parts]

        def jet(t):
            values, slopes = (), ()
            for part in parts:
                v, d = part(t)
                values, slopes = values + v, slopes + d
            return values, slopes

        return jet

    def jet(self, t):
        jets = [p.jet(t) for p in self.parts]
        return (np.concatenate([j[0] for j in jets], axis=0),
                np.concatenate([j[1] for j in jets], axis=0))


def _offset_jet(part, offset):
    """Compiled jet of ``part(t) + offset`` (``part`` None: the constant alone)."""
    offsets = tuple(np.asarray(offset, dtype=float).tolist())
    if part is None:
        slopes = (0.0,) * len(offsets)
        return lambda t: (offsets, slopes)
    inner = part.compile()
    if len(offsets) == 1:
        (c,) = offsets

        def jet1(t):
            (v,), d = inner(t)
            return (v + c,), d

        return jet1

    def jet(t):
        v, d = inner(t)
        return tuple(a + b for a, b in zip(v, offsets)), d

    return jet


def _common_size(*bounds):
    sizes = {b.size for b in bounds} - {1}
    if len(sizes) > 1:
        raise ValueError(f"cannot combine bounds with {sorted(sizes)} channels")
    return sizes.pop() if sizes else 1


class Sum(Bound):
    """``g(t) = g_1(t) + g_2(t) + ...``, channels broadcast from 1."""

    def __init__(self, *terms):
        self.terms = terms
        self.size = _common_size(*terms)

    def declared_parts(self):
        return tuple(q for term in self.terms for q in term.declared_parts())

    def _add(self, method, t):
        total = 0.0
        for term in self.terms:
            total = total + getattr(term, method)(t)
        return np.broadcast_to(total, (self.size,) + np.shape(t)).copy()

    def slope_bound(self, t0, t1):
        parts = [term.slope_bound(t0, t1) for term in self.terms]
        if any(b is None for b in parts):
            return None
        return np.broadcast_to(sum(parts), (self.size, np.size(t0))).copy()

    def value(self, t):
        return self._add("value", t)

    def derivative(self, t):
        return self._add("derivative", t)

    def breakpoints(self, t0, t1):
        return _union([term.breakpoints(t0, t1) for term in self.terms])

    def split_constant(self):
        parts, offset = [], np.zeros(self.size)
        for term in self.terms:
            part, constant = term.split_constant()
            if part is not None:
                parts.append(part)
            if constant is not None:
                offset = offset + constant
        if len(parts) > 1:
            return self, None
        return (parts[0] if parts else None), offset

    def compile(self):
        part, offset = self.split_constant()
        if part is not self and (part is None or part.size == self.size):
            return _offset_jet(part, offset)
        terms, size = [t.compile() for t in self.terms], self.size
        if size == 1:
            def jet1(t):
                value = slope = 0.0
                for term in terms:
                    (v,), (d,) = term(t)
                    value, slope = value + v, slope + d
                return (value,), (slope,)

            return jet1

        def jet(t):
            values, slopes = [0.0] * size, [0.0] * size
            for term in terms:
                v, d = term(t)
                if len(v) == 1 and size > 1:
                    v, d = v * size, d * size
                values = [a + b for a, b in zip(values, v)]
                slopes = [a + b for a, b in zip(slopes, d)]
            return tuple(values), tuple(slopes)

        return jet

    def jet(self, t):
        value, slope = self.terms[0].jet(t)
        for term in self.terms[1:]:
            v, d = term.jet(t)
            value, slope = value + v, slope + d
        if value.shape[0] != self.size:
            shape = (self.size,) + np.shape(t)
            value, slope = np.broadcast_to(value, shape).copy(), np.broadcast_to(slope, shape).copy()
        return value, slope


class Scaled(Bound):
    """``g(t) = c * h(t)`` for a number ``c``."""

    def __init__(self, bound, factor):
        self.bound = bound
        self.factor = as_finite_scalar("factor", factor)
        self.size = bound.size

    def declared_parts(self):
        return self.bound.declared_parts()

    def slope_bound(self, t0, t1):
        inner = self.bound.slope_bound(t0, t1)
        return None if inner is None else abs(self.factor) * inner

    def value(self, t):
        return self.factor * self.bound.value(t)

    def derivative(self, t):
        return self.factor * self.bound.derivative(t)

    def breakpoints(self, t0, t1):
        return self.bound.breakpoints(t0, t1)

    def jet(self, t):
        value, slope = self.bound.jet(t)
        return self.factor * value, self.factor * slope

    def split_constant(self):
        part, offset = self.bound.split_constant()
        if part is None:
            return None, self.factor * offset
        return self, None

    def compile(self):
        inner, c = self.bound.compile(), self.factor
        if self.size == 1:
            def jet1(t):
                (v,), (d,) = inner(t)
                return (c * v,), (c * d,)

            return jet1

        def jet(t):
            v, d = inner(t)
            return tuple(c * x for x in v), tuple(c * x for x in d)

        return jet


class Piecewise(Bound):
    """A bound made of pieces, C1 except at declared kinks.

    ``pieces[j]`` holds on ``[breaks[j-1], breaks[j])``.  Every join must be
    continuous; a join is also C1 unless it is declared a kink, and the
    declared kinks are reported by :meth:`breakpoints` (with the pieces'
    own breakpoints inside their intervals).

    Parameters
    ----------
    pieces : sequence of Bound or numbers
        ``len(breaks) + 1`` pieces.
    breaks : sequence of float
        Strictly increasing switching times.
    kinks : bool or sequence of float
        Which joins may be continuous but not C1: ``False`` (default, every
        join must be C1), ``True`` (every join), or the list of those
        breaks.
    rtol : float
        Relative tolerance of the join checks: at each break the values of
        both neighbours (and, at a join not declared a kink, their
        derivatives) must agree to ``rtol * (1 + |g|)``, otherwise a
        ``ValueError`` names the break and the jump.

    Raises
    ------
    ValueError
        If the numbers of pieces and breaks do not match, the breaks are
        not strictly increasing, a declared kink is not a break, or a join
        jumps.

    Examples
    --------
    Example 7 of the paper uses ``2 cos(t) + 0.2`` on ``[0, 2 pi]`` and the
    constant ``2.2`` afterwards (a C1 join):

    >>> import numpy as np, ctrlbounds as cb
    >>> upper = cb.piecewise([cb.sinusoid(2, 1, 0.2, cos=True), 2.2], [2 * np.pi])
    >>> upper.breakpoints(0.0, 10.0)
    array([], dtype=float64)

    A ramp that stops at ``t = 1`` has a kink there:

    >>> ramp = cb.piecewise([cb.FunctionBound(lambda t: 2.0 - t), 1.0], [1.0], kinks=True)
    >>> ramp.breakpoints(0.0, 10.0), ramp.derivative([0.5, 1.0, 1.5])
    (array([1.]), array([[-1.,  0.,  0.]]))
    """

    def __init__(self, pieces, breaks, *, kinks=False, rtol=1e-9):
        self.pieces = tuple(as_bound(p, name=f"pieces[{j}]") for j, p in enumerate(pieces))
        self.breaks = frozen_array(np.asarray(breaks, dtype=float).reshape(-1))
        if len(self.pieces) != self.breaks.size + 1:
            raise ValueError(
                f"Piecewise needs len(breaks) + 1 = {self.breaks.size + 1} pieces, "
                f"got {len(self.pieces)}"
            )
        if not np.all(np.isfinite(self.breaks)) or np.any(np.diff(self.breaks) <= 0):
            raise ValueError(f"breaks must be finite and strictly increasing, got {self.breaks.tolist()}")
        self.size = _common_size(*self.pieces)
        self.kinks = self._declared_kinks(kinks)
        rtol = as_finite_scalar("rtol", rtol)
        for j, tb in enumerate(self.breaks):
            self._check_join(j, tb, rtol)

    def declared_parts(self):
        # checked whole: a piece need not be defined outside its interval
        return (self,) if any(p.declared_parts() for p in self.pieces) else ()

    def _declared_kinks(self, kinks):
        if kinks is None or kinks is False:
            return _NO_BREAKPOINTS
        if kinks is True:
            return self.breaks
        kinks = as_kinks("kinks", kinks)
        stray = kinks[~np.isin(kinks, self.breaks)]
        if stray.size:
            raise ValueError(
                f"kinks must be among the breaks {self.breaks.tolist()!r}, got {float(stray[0])!r}; "
                "pass kinks=True to allow a kink at every break"
            )
        return kinks

    def _check_join(self, j, tb, rtol):
        """Raise unless the join at ``breaks[j]`` is continuous (and C1 unless a kink)."""
        left, right = self.pieces[j], self.pieces[j + 1]
        kink = tb in self.kinks
        for what in ("value",) if kink else ("value", "derivative"):
            a, b = getattr(left, what)(tb), getattr(right, what)(tb)
            if np.any(np.abs(a - b) > rtol * (1.0 + np.abs(a))):
                jump = f"the {what} jumps from {np.squeeze(a).tolist()!r} to {np.squeeze(b).tolist()!r}"
                if kink:
                    raise ValueError(
                        f"Piecewise bound jumps at the declared kink t={float(tb)!r}: {jump}; "
                        "a kink must be continuous"
                    )
                hint = "" if what == "value" else (
                    f"; declare the join a kink (kinks=[{float(tb)!r}] or kinks=True) if it is one")
                raise ValueError(f"Piecewise bound is not C1 at t={float(tb)!r}: {jump}{hint}")

    def slope_bound(self, t0, t1):
        # the pieces that hold somewhere on [t0, t1]: the larger of their bounds
        parts = [piece.slope_bound(t0, t1) for piece in self.pieces]
        if any(b is None for b in parts):
            return None
        t0, t1 = np.asarray(t0, dtype=float), np.asarray(t1, dtype=float)
        starts = np.concatenate([[-np.inf], self.breaks])
        ends = np.concatenate([self.breaks, [np.inf]])
        out = np.zeros((self.size, t0.size))
        for bound, a, b in zip(parts, starts, ends):
            holds = (t1 >= a) & (t0 < b)
            out = np.where(holds[None], np.maximum(out, bound), out)
        return out

    def breakpoints(self, t0, t1):
        t0, t1 = _interval(t0, t1)
        edges = np.concatenate(([t0], np.clip(self.breaks, t0, t1), [t1]))
        own = [p.breakpoints(a, b) for p, a, b in zip(self.pieces, edges[:-1], edges[1:])]
        return _union([_inside(self.kinks, t0, t1)] + own)

    def _select(self, method, t):
        t = _as_time(t)
        index = np.searchsorted(self.breaks, t, side="right")
        out = np.zeros((self.size,) + t.shape)
        for j, piece in enumerate(self.pieces):
            mask = index == j
            if np.any(mask):
                out[..., mask] = np.broadcast_to(
                    getattr(piece, method)(t[mask]), (self.size, int(mask.sum()))
                )
        return out

    def value(self, t):
        return self._select("value", t)

    def derivative(self, t):
        return self._select("derivative", t)

    def compile(self):
        pieces, breaks = [p.compile() for p in self.pieces], self.breaks.tolist()
        return lambda t: pieces[bisect.bisect_right(breaks, t)](t)


class SignSwitched(Bound):
    """``c_pos g(t)`` where ``g(t) > 0``, ``c_neg g(t)`` where not.

    This is how the corridors of Examples 1 and 2, ``r_low g < y < r_up g``,
    turn around when ``g(t) < 0``: the lower bound is then ``r_up g``.
    """

    def __init__(self, g, c_pos, c_neg):
        self.g = g
        self.c_pos = as_finite_scalar("c_pos", c_pos)
        self.c_neg = as_finite_scalar("c_neg", c_neg)
        self.size = g.size

    def declared_parts(self):
        return self.g.declared_parts()

    def jet(self, t):
        g, dg = self.g.jet(t)
        factor = np.where(g > 0, self.c_pos, self.c_neg)
        return factor * g, factor * dg

    def slope_bound(self, t0, t1):
        inner = self.g.slope_bound(t0, t1)
        return None if inner is None else max(abs(self.c_pos), abs(self.c_neg)) * inner

    def value(self, t):
        return self.jet(t)[0]

    def derivative(self, t):
        return self.jet(t)[1]

    def breakpoints(self, t0, t1):
        return self.g.breakpoints(t0, t1)

    def compile(self):
        inner, c_pos, c_neg = self.g.compile(), self.c_pos, self.c_neg
        if self.size == 1:
            def jet1(t):
                (g,), (dg,) = inner(t)
                c = c_pos if g > 0 else c_neg
                return (c * g,), (c * dg,)

            return jet1

        def jet(t):
            g, dg = inner(t)
            factors = [c_pos if x > 0 else c_neg for x in g]
            return tuple(f * x for f, x in zip(factors, g)), tuple(f * x for f, x in zip(factors, dg))

        return jet


def as_bound(value, derivative=None, *, name="bound"):
    """Normalize a number, vector, callable or Bound to a Bound.

    A list or tuple whose entries are not all numbers is taken as one bound
    per channel and stacked.
    """
    if isinstance(value, Bound):
        if derivative is not None:
            return FunctionBound(value.value, derivative, size=value.size, name=name)
        return value
    if isinstance(value, (list, tuple)) and any(
        callable(v) or isinstance(v, Bound) for v in value
    ):
        if derivative is not None:
            derivative = list(derivative) if isinstance(derivative, (list, tuple)) else None
            if derivative is None or len(derivative) != len(value):
                raise ValueError(
                    f"the derivative of a per-channel {name} must be a list of "
                    f"{len(value)} entries"
                )
        else:
            derivative = [None] * len(value)
        return Stacked(
            [as_bound(v, d, name=f"{name}[{i}]") for i, (v, d) in enumerate(zip(value, derivative))]
        )
    if callable(value):
        return FunctionBound(value, derivative, name=name)
    if value is None:
        raise TypeError(f"{name} must be a number, a vector, a callable g(t) or a Bound, got None")
    if derivative is not None:
        raise ValueError(f"a derivative was given for the constant {name}={value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(
            f"{name} must be a number, a vector, a callable g(t) or a Bound, got {value!r}"
        ) from exc
    if arr.ndim > 1:
        raise ValueError(f"a constant {name} must be a scalar or a vector, got shape {arr.shape}")
    if arr.size == 0:
        raise ValueError(f"{name} must have at least one channel, got an empty array {name}=[]; "
                         "give a number or one value per output channel")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {name}={arr.tolist()!r}")
    return Constant(arr)
