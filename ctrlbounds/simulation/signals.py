"""Disturbance signals with known discontinuity instants.

A :class:`Signal` maps time to a vector of ``size`` values and tells the
integrator where it jumps (:meth:`Signal.breakpoints`), so that a
zero-order-held noise, a step or a short pulse is integrated segment by
segment instead of being smeared (or stepped over) by an adaptive step.

Variants:

* :class:`ConstantSignal` -- a constant vector (no breakpoints); exported at
  the top level as ``cb.ConstantSignal`` (``cb.corridors.Constant`` is a
  constant *bound*);
* :class:`PiecewiseConstant` -- a zero-order hold of samples (right-continuous);
* :class:`FunctionSignal` -- a user callable ``f(t)``, smooth between the
  breakpoints the user declares (steps, pulse edges, kinks);
* :class:`MapSignal` -- ``g(t, b(t))`` of a base signal ``b``, keeping the
  breakpoints of ``b`` (e.g. the saturated noise of the paper's Example 5);
* :class:`SumSignal` -- ``s1 + s2``, with the union of the breakpoints.

Factories and helpers: :func:`band_limited_white_noise` (Simulink's block of
the same name), :func:`saturate` and :func:`as_signal`.

Notes
-----
Signals are right-continuous: at a breakpoint a signal has its value after
the jump (as a zero-order hold does).  :meth:`Signal.on_segment` binds the
signal to one integration segment ``[a, b]`` (no breakpoint inside): there
it evaluates the branch of the open interval ``(a, b)``, extended by
continuity to the ends, so the value at ``b`` is the *left* limit and a
jump at ``b`` never leaks into the segment.

User callables are checked when the signal is built: they are evaluated
once at ``t0`` (default 0) and a wrong shape, complex, non-numeric or
non-finite output is refused there with a message naming the signal and
the time.  Every later evaluation checks the values again (a ``ValueError``
naming the signal, the time and the value), cheaply enough for a
right-hand side.

Examples
--------
The disturbance of the paper's Example 5, eq. (2_10),
``f(t) = 0.1 + sin(3t) + sat(d(t)/0.3)`` with ``d`` a band-limited white
noise of power 0.1 and sample time 0.1:

>>> import numpy as np
>>> d = band_limited_white_noise(0.1, 0.1, 20.0, seed=1)
>>> f = MapSignal(lambda t, b: 0.1 + np.sin(3 * t) + saturate(b[0] / 0.3), d)
>>> f.size
1
>>> f(0.05).shape, f(np.linspace(0, 1, 7)).shape
((1,), (1, 7))
>>> f.breakpoints(0.0, 0.35)
array([0.1, 0.2, 0.3])

A rectangular pulse of height 2 on ``[1, 1.01)``, shorter than the output
step of most simulations, with its edges declared as breakpoints:

>>> pulse = FunctionSignal(lambda t: 2.0 if 1.0 <= t < 1.01 else 0.0,
...                        breakpoints=[1.0, 1.01], name="pulse")
>>> (pulse + f).breakpoints(0.9, 1.15)
array([1.  , 1.01, 1.1 ])
"""

from __future__ import annotations

import abc
import copy
import math
import numbers
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from .._validation import as_finite_scalar, as_positive, as_time_grid, as_vector
from .schedule import MERGE_ULPS, merge_tolerance

__all__ = [
    "Signal",
    "ConstantSignal",
    "PiecewiseConstant",
    "FunctionSignal",
    "MapSignal",
    "SumSignal",
    "band_limited_white_noise",
    "saturate",
    "as_signal",
]


# ---------------------------------------------------------------------------
# Helpers shared by the variants
# ---------------------------------------------------------------------------


def _float_array(name, value):
    """Convert to a float array; ``TypeError`` for non-numbers and complex numbers."""
    try:
        arr = np.asarray(value)
        arr = _real_objects(arr) if arr.dtype.kind == "O" else arr
        if arr.dtype.kind in "SU":
            arr = arr.astype(float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of real numbers, got {value!r}") from exc
    if arr.dtype.kind == "c":
        raise TypeError(
            f"{name} must be real, got complex values {value!r}; pass the real part "
            "(or the modulus) explicitly"
        )
    if arr.dtype.kind not in "biuf":
        raise TypeError(f"{name} must be an array of real numbers, got {value!r}")
    return np.array(arr, dtype=float)


def _real_objects(arr):
    """An object array of real numbers (Fraction, ...) as floats; ``TypeError`` otherwise.

    ``astype(float)`` would turn ``None`` into NaN.
    """
    if not all(isinstance(x, numbers.Real) for x in arr.flat):
        raise TypeError("not an array of real numbers")
    return arr.astype(float)


def _require_finite(name, arr):
    """Raise ``ValueError`` naming the first non-finite entry of `arr`."""
    bad = ~np.isfinite(arr)
    if np.any(bad):
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        where = ", ".join(map(str, index))
        raise ValueError(f"{name} must be finite, got {name}[{where}]={float(arr[index])!r}")


def _as_times(t):
    """Return ``(times, scalar)`` with `times` a finite 1-D float array."""
    times = _float_array("t", t)
    if times.ndim > 1:
        raise ValueError(f"t must be a scalar or a 1-D array, got shape {times.shape}")
    _require_finite("t", np.atleast_1d(times))
    return np.atleast_1d(times), times.ndim == 0


def _check_size(size):
    if isinstance(size, bool) or not isinstance(size, numbers.Integral) or size < 0:
        raise TypeError(f"size must be a non-negative integer, got size={size!r}")
    return int(size)


def _check_name(name):
    if name is None:
        return "f"
    if not isinstance(name, str) or not name:
        raise TypeError(f"name must be a non-empty string, got name={name!r}")
    return name


def _inside(points, t0, t1):
    """Entries of the sorted array `points` in the open interval ``(t0, t1)``."""
    t0 = as_finite_scalar("t0", t0)
    t1 = as_finite_scalar("t1", t1)
    if t1 < t0:
        raise ValueError(f"breakpoints() needs t0 <= t1, got t0={t0!r}, t1={t1!r}")
    lo = np.searchsorted(points, t0, side="right")
    hi = np.searchsorted(points, t1, side="left")
    return points[lo:hi].copy()


def _open_ends(t0, t1):
    """``(lo, hi)``: the floats next to `t0` and `t1` inside ``[t0, t1]``.

    Clipping ``t`` to ``[lo, hi]`` evaluates a right-continuous signal on
    the open interval ``(t0, t1)`` (the left limit at `t1`).  A segment
    with no float inside has the value at `t0`, as a hold has.
    """
    t0, t1 = float(t0), float(t1)
    lo, hi = float(np.nextafter(t0, np.inf)), float(np.nextafter(t1, -np.inf))
    return (lo, hi) if lo <= hi else (t0, t0)


def _readonly(arr):
    arr.setflags(write=False)
    return arr


_NO_BREAKPOINTS = _readonly(np.empty(0))


# ---------------------------------------------------------------------------
# Checking what a user callable returns
# ---------------------------------------------------------------------------


def _where(times):
    if times.size == 1:
        return f"at t={float(times[0])!r}"
    if times.size == 0:
        return "on an empty array of times"
    return f"on {times.size} times in [{float(times.min())!r}, {float(times.max())!r}]"


#: How a note calls the signals that :func:`ctrlbounds.simulate` names.
_ROLES = {"f": "the disturbance f",
          "measurement_noise": "the measurement noise (measurement_noise)"}


def _note(exc, name, where):
    """Add to a user's exception which signal raised it and when (once: sums nest)."""
    if not any(note.startswith("raised by ") for note in getattr(exc, "__notes__", ())):
        exc.add_note(f"raised by {_ROLES.get(name, f'the signal {name!r}')} {where}")


def _shaped(name, out, times, size, point):
    """`out` as ``(size, M)``; ``ValueError`` naming both shapes otherwise."""
    m = times.size
    if point:
        if out.shape in ((size,), (size, 1)) or (size == 1 and out.ndim == 0):
            return out.reshape(size, 1)
        raise ValueError(
            f"{name} must return shape ({size},) at a time t, one value per channel "
            f"(size={size}), got shape {out.shape} {_where(times)}"
        )
    if out.shape == (size, m):
        return out
    if size == 1 and out.ndim == 0:  # a constant
        return np.full((1, m), out)
    if size == 1 and out.shape == (m,):
        return out.reshape(1, m)
    raise ValueError(
        f"{name} must return shape ({size}, {m}) on an array of {m} times, one row per "
        f"channel (size={size}), got shape {out.shape}"
    )


def _values(name, raw, times, size, *, point, error=ValueError):
    """Check a user callable's output; return it as a ``(size, M)`` float array.

    With `point`, `raw` is the value at the single time ``times[0]`` (shape
    ``(size,)``, ``(size, 1)``, or ``()`` if ``size == 1``); otherwise on all
    of `times` (``(size, M)``, or ``(M,)`` or ``()`` if ``size == 1``).
    `error` is raised for complex or non-numeric output (``TypeError`` when
    a signal is built, ``ValueError`` later); a wrong shape or a non-finite
    value is a ``ValueError``.  The imaginary part is never dropped.
    """
    try:
        out = np.asarray(raw)
        out = _real_objects(out) if out.dtype.kind == "O" else out
    except (TypeError, ValueError) as exc:
        raise error(f"{name} must return real numbers, got {raw!r} {_where(times)}") from exc
    kind = out.dtype.kind
    if kind not in "biufc":
        raise error(
            f"{name} must return real numbers, got {raw!r} of dtype {out.dtype} {_where(times)}"
        )
    out = _shaped(name, out, times, size, point)
    if kind == "c":
        cols = np.flatnonzero(np.any(out.imag != 0, axis=0))
        k = int(cols[0]) if cols.size else 0
        value = out[:, k].tolist() if size > 1 else complex(out[0, k])
        raise error(
            f"{name} returned the complex value {value!r} at t={float(times[k])!r}; a "
            "disturbance must be real: return the real part (or the modulus) explicitly"
        )
    out = out.astype(float, copy=False)
    bad = ~np.isfinite(out)
    if np.any(bad):
        i, k = (int(j) for j in np.argwhere(bad.T)[0][::-1])
        raise ValueError(
            f"{name} returned the non-finite value {name}[{i}]={float(out[i, k])!r} "
            f"at t={float(times[k])!r}"
        )
    return out


_F64 = np.dtype(float)


def _checked(name, size, point):
    """``point`` (float ``t`` -> raw output) with the run-time check of ``on_segment``.

    The fast path (a finite float64 array of shape ``(size,)``, or a float
    when ``size == 1``) costs a few attribute look-ups and one sum: a
    non-finite entry makes the sum non-finite (a finite sum that overflows
    is sorted out by the slow path).  Everything else goes through
    :func:`_values`, which converts or raises ``ValueError``.  An
    exception of `point` keeps its type and gets a note naming the signal
    and the time.
    """
    shape = (size,)
    ndarray, float64, array, isfinite = np.ndarray, np.float64, np.array, math.isfinite

    def slow(t, v):
        return _values(name, v, array([float(t)]), size, point=True)[:, 0]

    def failed(exc, t):
        _note(exc, name, f"at t={float(t)!r}")

    if size != 1:
        def at(t):
            try:
                v = point(t)
            except Exception as exc:
                failed(exc, t)
                raise
            if (v.__class__ is ndarray and v.dtype is _F64 and v.shape == shape
                    and isfinite(sum(v.tolist()))):
                return v
            return slow(t, v)

        return at

    def at(t):  # one channel: a float is fine too
        try:
            v = point(t)
        except Exception as exc:
            failed(exc, t)
            raise
        cls = v.__class__
        if cls is ndarray:
            if v.dtype is _F64 and v.shape == shape and isfinite(v.item()):
                return v
        elif (cls is float64 or cls is float) and isfinite(v):
            return array((v,))
        return slow(t, v)

    return at


def _probe(name, func, inputs, size, t0):
    """Evaluate a user callable at `t0`: check it and choose how to call it.

    ``inputs(times)`` gives the extra arguments on a 1-D time array (none
    for :class:`FunctionSignal`, the base values for :class:`MapSignal`).
    The callable is first called with a float time; if that raises, with a
    1-element array.  It vectorizes if a call on the array ``[t0, t0 + 1]``
    returns the right shape and the values of the calls one time at a time
    (anything else, including an error at ``t0 + 1``, only means that
    :meth:`Signal.sample` calls it pointwise).

    Returns
    -------
    size : int
    scalar_time : bool
        Whether `func` takes a float time (the fast way to call it).
    vectorized : bool
        Whether :meth:`Signal.sample` may call it on a whole time array.
    """
    times = np.array([t0])
    extra = inputs(times)
    try:
        raw, scalar_time = _call_at(func, True, times, extra, 0), True
    except Exception as exc_float:  # noqa: BLE001 - the array call may work
        try:
            raw, scalar_time = _call_at(func, False, times, extra, 0), False
        except Exception as exc_array:  # noqa: BLE001 - reported with both causes
            raise TypeError(
                f"{name} could not be evaluated at t={t0!r}: {name}({t0!r}) raised "
                f"{exc_float!r} and {name}(array([{t0!r}])) raised {exc_array!r}; {name} "
                "must take a float time (or a 1-D array of times); if it is not defined "
                f"at t={t0!r}, pass t0= (the start time)"
            ) from exc_float
    if size is None:
        size = _inferred_size(name, raw, t0)
    first = _values(name, raw, times, size, point=True, error=TypeError)
    pair = np.array([t0, t0 + 1.0])
    try:
        extra = inputs(pair)
        second = _values(name, _call_at(func, scalar_time, pair, extra, 1), pair[1:], size,
                         point=True)
        values = _values(name, func(pair, *extra), pair, size, point=False)
        expected = np.hstack([first, second])
        scale = 1e-14 * max(1.0, float(np.max(np.abs(expected), initial=0.0)))
        vectorized = bool(np.allclose(values, expected, rtol=1e-9, atol=scale))
    except Exception:  # noqa: BLE001 - not vectorized: sample() calls it pointwise
        vectorized = False
    return size, scalar_time, vectorized


def _call_at(func, scalar_time, times, extra, k):
    """`func` at ``times[k]``, as a float or a 1-element array (`extra` on all `times`)."""
    if scalar_time:
        return func(float(times[k]), *(x[:, k] for x in extra))
    return func(times[k:k + 1], *(x[:, k:k + 1] for x in extra))


def _inferred_size(name, raw, t0):
    try:
        shape = np.shape(raw)
    except (TypeError, ValueError):
        return 1  # not an array: _values reports it
    if len(shape) == 0:
        return 1
    if len(shape) == 1 or (len(shape) == 2 and shape[1] == 1):
        return shape[0]
    raise ValueError(
        f"cannot infer the size of {name} from its output of shape {shape} at t={t0!r}: "
        "return shape (l,) at a time t, or pass size="
    )


def _sample(name, func, extra, times, size, scalar_time, vectorized):
    """A user callable on a time array: in one call, or pointwise (failures noted)."""
    if vectorized:
        try:
            raw = func(times, *extra)
        except Exception as exc:
            _note(exc, name, _where(times))
            raise
        return _values(name, raw, times, size, point=False)
    out = np.empty((size, times.size))
    for k in range(times.size):
        try:
            raw = _call_at(func, scalar_time, times, extra, k)
        except Exception as exc:
            _note(exc, name, _where(times[k:k + 1]))
            raise
        out[:, k] = _values(name, raw, times[k:k + 1], size, point=True)[:, 0]
    return out


# ---------------------------------------------------------------------------
# Interface
# ---------------------------------------------------------------------------


class Signal(abc.ABC):
    """A vector signal ``t -> R^size`` with known jump instants.

    Subclasses implement :attr:`size`, :meth:`sample` (the signal on a 1-D
    time array) and :meth:`breakpoints`; calling the signal handles scalar
    and array times.  A signal is right-continuous and smooth between its
    breakpoints.

    Examples
    --------
    Disturbances are signals: callables with declared breakpoints.

    >>> f = cb.as_signal(lambda t: np.sin(t), 1)
    >>> isinstance(f, cb.Signal), f.size
    (True, 1)
    >>> f.sample(np.array([0.0, np.pi / 2]))
    array([[0., 1.]])
    >>> step = cb.PiecewiseConstant([0.0, 1.0], [[0.0, 2.0]])
    >>> step.breakpoints(0.0, 5.0), step(1.5)
    (array([1.]), array([2.]))
    """

    #: Name of the signal in error messages.
    name = "f"

    @property
    @abc.abstractmethod
    def size(self) -> int:
        """Number of channels ``l`` of the signal."""

    @abc.abstractmethod
    def sample(self, times: np.ndarray) -> np.ndarray:
        """Return the signal at a finite 1-D time array.

        Parameters
        ----------
        times : ndarray, shape (M,)
            Finite times.

        Returns
        -------
        ndarray, shape (size, M)
        """

    @abc.abstractmethod
    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """Return the sorted instants in ``(t0, t1)`` where the signal jumps.

        Jumps, pulse edges and kinks: an integrator restarts at each of
        them.

        Parameters
        ----------
        t0, t1 : float
            Ends of the open interval, ``t0 <= t1``.

        Returns
        -------
        ndarray, shape (K,)
        """

    def on_segment(self, t0, t1):
        """Return a fast callable ``f(t) -> (size,)`` for ``[t0, t1]``.

        The simulator calls it at every right-hand-side evaluation of one
        integration segment (no breakpoint in ``(t0, t1)``), so variants
        bind there what is constant on the segment (a held value).  It
        evaluates the branch of the open interval ``(t0, t1)``: the value
        at `t1` is the left limit, so a jump at `t1` does not leak into
        the segment.  The default evaluates :meth:`sample` at one time,
        clipped to the floats next to the ends.

        Parameters
        ----------
        t0, t1 : float
            Ends of the segment, ``t0 <= t1``.

        Returns
        -------
        callable
            ``f(t)`` for a float ``t`` in ``[t0, t1]``, returning a float
            array of shape ``(size,)``.  It raises ``ValueError`` naming
            the signal, the time and the value if the value is non-finite,
            complex or of the wrong shape.
        """
        lo, hi = _open_ends(t0, t1)
        sample = self.sample

        def point(t):
            return sample(np.array([lo if t < lo else hi if t > hi else t]))[:, 0]

        return _checked(self.name, self.size, point)

    def _constant_on(self, t0, t1):
        """The value if the signal is constant on ``(t0, t1)`` (a held one), else None."""
        return None

    def named(self, name):
        """The same signal, called `name` in its error messages.

        :func:`~ctrlbounds.simulate` names a measurement noise
        ``"measurement_noise"`` this way (a disturbance is ``"f"``, the
        default), so that a failure says which signal failed.  The parts of
        a sum and the base of a map are renamed too.

        Parameters
        ----------
        name : str

        Returns
        -------
        Signal
            A shallow copy; `self` is unchanged.

        Examples
        --------
        >>> noise = cb.FunctionSignal(lambda t: 0.01 * np.sin(50 * t))
        >>> noise.name, noise.named("measurement_noise").name
        ('f', 'measurement_noise')
        """
        name = _check_name(name)
        renamed = copy.copy(self)
        try:
            object.__setattr__(renamed, "name", name)  # frozen dataclasses: not via setattr
            for key in ("parts", "base"):
                inner = getattr(self, key, None)
                if isinstance(inner, Signal):
                    object.__setattr__(renamed, key, inner.named(name))
                elif isinstance(inner, tuple):
                    object.__setattr__(renamed, key, tuple(part.named(name) for part in inner))
        except AttributeError:  # a user subclass with slots or a read-only name: as it is
            return self
        return renamed

    def __add__(self, other):
        if not isinstance(other, Signal):
            return NotImplemented
        return SumSignal((self, other))

    def __call__(self, t):
        """Evaluate the signal.

        Parameters
        ----------
        t : float or array_like, shape (M,)
            Time or 1-D array of times.

        Returns
        -------
        ndarray
            Shape ``(size,)`` for a scalar `t`, ``(size, M)`` for an array.
        """
        times, scalar = _as_times(t)
        values = self.sample(times)
        return values[:, 0] if scalar else values


# ---------------------------------------------------------------------------
# Variants
# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False, repr=False)
class ConstantSignal(Signal):
    """A constant vector signal without breakpoints.

    Exported at the top level as ``cb.ConstantSignal`` (``Constant`` in
    :mod:`ctrlbounds.corridors` is a constant corridor bound).

    Parameters
    ----------
    value : array_like, shape (l,)
        The finite, real constant value; a scalar gives ``l = 1``.

    Examples
    --------
    >>> ConstantSignal([1.0, 2.0])(3.0)
    array([1., 2.])
    """

    value: np.ndarray

    def __post_init__(self):
        value = as_vector("value", _float_array("value", self.value))
        object.__setattr__(self, "value", _readonly(value))

    @property
    def size(self) -> int:
        return self.value.size

    def sample(self, times):
        return np.repeat(self.value[:, None], np.size(times), axis=1)

    def on_segment(self, t0, t1):
        value = self.value.copy()
        return lambda t: value

    def _constant_on(self, t0, t1):
        return self.value

    def breakpoints(self, t0, t1):
        return _inside(_NO_BREAKPOINTS, t0, t1)

    def __repr__(self):
        return f"ConstantSignal({self.value.tolist()!r})"


#: Former name of :class:`ConstantSignal`, kept for compatibility.
Constant = ConstantSignal


@dataclass(frozen=True, eq=False, repr=False)
class PiecewiseConstant(Signal):
    """Zero-order hold of samples: a right-continuous staircase.

    The value is ``values[:, k]`` on ``[times[k], times[k+1])``; the last
    value is held after the last time, and the signal is undefined before
    ``times[0]`` (evaluating there raises ``ValueError``).  Its breakpoints
    are the hold instants where the value changes (and ``times[0]``).

    Parameters
    ----------
    times : array_like, shape (K,)
        Strictly increasing, finite hold instants, ``K >= 1``.
    values : array_like, shape (l, K) or (K,)
        Finite, real held values; a 1-D array gives ``l = 1``.

    Examples
    --------
    >>> u = PiecewiseConstant([0.0, 1.0, 2.0], [5.0, 6.0, 7.0])
    >>> u(np.array([0.0, 0.5, 1.0, 9.0]))
    array([[5., 5., 6., 7.]])
    >>> u.breakpoints(0.0, 3.0)
    array([1., 2.])
    >>> u.on_segment(1.0, 2.0)(2.0)  # left limit at the segment's end
    array([6.])
    """

    times: np.ndarray
    values: np.ndarray
    _jumps: np.ndarray = field(init=False)

    def __post_init__(self):
        times, values = _check_hold(self.times, self.values)
        changed = np.any(values[:, 1:] != values[:, :-1], axis=0)
        jumps = np.concatenate([times[:1], times[1:][changed]])
        object.__setattr__(self, "times", _readonly(times))
        object.__setattr__(self, "values", _readonly(values))
        object.__setattr__(self, "_jumps", _readonly(jumps))

    @property
    def size(self) -> int:
        return self.values.shape[0]

    def sample(self, times):
        start = float(self.times[0])
        if np.any(times < start):
            early = float(times[np.argmax(times < start)])
            raise ValueError(
                f"{self.name} is not defined at t={early!r}, before its first hold time "
                f"times[0]={start!r}; start the held signal at or before the run "
                "(band_limited_white_noise(..., t_start=T[0]), PiecewiseConstant times[0] <= T[0])")
        k = np.searchsorted(self.times, times, side="right") - 1
        return self.values[:, k]

    def breakpoints(self, t0, t1):
        return _inside(self._jumps, t0, t1)

    def on_segment(self, t0, t1):
        value = self._constant_on(t0, t1).copy()
        return lambda t: value

    def _constant_on(self, t0, t1):
        return self.sample(np.array([float(t0)]))[:, 0]

    def map(self, func):
        """The held signal of ``func(values)``.

        `func` is applied once to the ``(l, K)`` array of held values, e.g.
        ``d.map(lambda d: saturate(d / 0.3))``; the result is again a
        :class:`PiecewiseConstant` (fast to integrate), its values checked
        as at construction.

        Parameters
        ----------
        func : callable
            ``func(values) -> (l', K)`` or ``(K,)`` real, finite array.

        Returns
        -------
        PiecewiseConstant
        """
        return PiecewiseConstant(self.times, func(self.values))

    def __repr__(self):
        return (
            f"PiecewiseConstant(<{self.times.size} samples on "
            f"[{float(self.times[0])!r}, {float(self.times[-1])!r}], size={self.size}>)"
        )


def _check_hold(times, values):
    """Validate the arguments of :class:`PiecewiseConstant`."""
    times = _float_array("times", times)
    if times.ndim != 1 or times.size == 0:
        raise ValueError(f"times must be a non-empty 1-D array, got shape {times.shape}")
    _require_finite("times", times)
    if times.size > 1:
        as_time_grid("times", times)
    values = _float_array("values", values)
    if values.ndim == 1:
        values = values.reshape(1, -1)
    if values.ndim != 2 or values.shape[1] != times.size:
        raise ValueError(
            f"values must have shape (l, {times.size}) (one column per time), "
            f"got shape {values.shape}"
        )
    _require_finite("values", values)
    return times, values


def _check_breakpoints(breakpoints):
    bps = _float_array("breakpoints", breakpoints)
    if bps.ndim > 1:
        raise ValueError(f"breakpoints must be a 1-D array of times, got shape {bps.shape}")
    bps = np.atleast_1d(bps)
    _require_finite("breakpoints", bps)
    ordered = np.sort(bps)
    close = np.flatnonzero(np.diff(ordered) <= merge_tolerance(ordered[1:]))
    if close.size:
        a, b = float(ordered[close[0]]), float(ordered[close[0] + 1])
        given = f"{a!r} is given twice" if a == b else f"{a!r} and {b!r} are the same restart"
        raise ValueError(
            f"breakpoints must be distinct: {given} (times closer than {MERGE_ULPS} ulps are "
            "one restart, ctrlbounds.simulation.schedule); give each breakpoint once")
    return _readonly(ordered)


@dataclass(frozen=True, eq=False, init=False, repr=False)
class FunctionSignal(Signal):
    """A signal ``f(t)`` of a callable, smooth between breakpoints.

    `func` is assumed smooth (continuously differentiable) between the
    declared `breakpoints`: declare every instant where it jumps, has a
    pulse edge or a kink, so that the integrator restarts there instead of
    stepping over (or smearing) it.  Write `func` right-continuous
    (``t >= 1``, not ``t > 1``) so that its value at a breakpoint is the
    one after the jump; the integration itself does not depend on it,
    since :meth:`on_segment` evaluates inside the open segment.

    `func` is evaluated once at `t0` when the signal is built, to check it
    and to find out how to call it: with a float time (fast, used by
    :meth:`on_segment`) or a 1-element array, and whether it vectorizes
    over an array of times.  A callable that does not vectorize (e.g. one
    using ``if t > 1:``, or returning the wrong shape on an array) is
    evaluated pointwise by :meth:`sample`: one Python call per time
    (about a microsecond each plus the cost of `func`), which only matters
    for long output grids.

    Parameters
    ----------
    func : callable
        ``func(t)``.  For a float ``t`` it returns ``l`` real values
        (shape ``(l,)`` or, if ``l = 1``, a scalar); if vectorized, for a
        1-D array ``t`` of shape ``(M,)`` it returns ``(l, M)`` (``(M,)``
        or a scalar if ``l = 1``).  Its values must be finite.
    size : int, optional
        Number of channels ``l`` (for a disturbance: the number of
        disturbance inputs of the plant).  Inferred from the evaluation
        at `t0` if omitted.
    breakpoints : array_like, shape (K,), optional
        Finite instants where `func` jumps or has a kink (any order,
        duplicates ignored).  Default: none (`func` smooth everywhere).
    name : str, optional
        Name in error messages (default ``"f"``).
    t0 : float, optional
        Time of the evaluation at construction (default 0).  Pass the
        start time of the simulation if `func` is not defined at 0.

    Raises
    ------
    TypeError
        If `func` is not callable, cannot be evaluated at `t0`, or returns
        complex or non-numeric values there.
    ValueError
        If `func` returns the wrong shape or a non-finite value at `t0`.
        Later evaluations (:meth:`sample`, :meth:`on_segment`) raise
        ``ValueError`` for a wrong shape and for non-finite, complex or
        non-numeric values.

    Examples
    --------
    A vectorized smooth signal and a step at ``t = 1``:

    >>> s = FunctionSignal(lambda t: np.sin(3 * t))
    >>> s.size, s.breakpoints(0.0, 10.0).size
    (1, 0)
    >>> step = FunctionSignal(lambda t: np.where(t >= 1.0, 1.0, 0.0), breakpoints=[1.0])
    >>> step.breakpoints(0.0, 2.0)
    array([1.])

    A pulse written with ``if`` (evaluated pointwise by :meth:`sample`);
    on the segment ``[1, 1.01]`` its value at the end is the left limit:

    >>> pulse = FunctionSignal(lambda t: 2.0 if 1.0 <= t < 1.01 else 0.0,
    ...                        breakpoints=[1.0, 1.01])
    >>> pulse(np.array([0.5, 1.005, 1.01]))
    array([[0., 2., 0.]])
    >>> at = pulse.on_segment(1.0, 1.01)
    >>> at(1.0), at(1.01)
    (array([2.]), array([2.]))
    """

    func: Callable = None
    size: int = None
    name: str = "f"
    _jumps: np.ndarray = None
    _scalar_time: bool = None
    _vectorized: bool = None

    def __init__(self, func, size=None, *, breakpoints=(), name=None, t0=0.0):
        name = _check_name(name)
        if not callable(func):
            raise TypeError(f"func must be callable, got {func!r}")
        size = None if size is None else _check_size(size)
        t0 = as_finite_scalar("t0", t0)
        jumps = _check_breakpoints(breakpoints)
        size, scalar_time, vectorized = _probe(name, func, lambda times: (), size, t0)
        for key, value in [("func", func), ("size", size), ("name", name), ("_jumps", jumps),
                           ("_scalar_time", scalar_time), ("_vectorized", vectorized)]:
            object.__setattr__(self, key, value)

    def sample(self, times):
        return _sample(self.name, self.func, (), times, self.size,
                       self._scalar_time, self._vectorized)

    def on_segment(self, t0, t1):
        func = self.func
        point = func if self._scalar_time else (lambda t: func(np.array([t])))
        if self._jumps.size:
            lo, hi = _open_ends(t0, t1)
            raw = point

            def point(t):
                return raw(lo if t < lo else hi if t > hi else t)

        return _checked(self.name, self.size, point)

    def breakpoints(self, t0, t1):
        return _inside(self._jumps, t0, t1)

    def __repr__(self):
        return (f"FunctionSignal({self.func!r}, size={self.size}, "
                f"breakpoints={self._jumps.tolist()!r}, name={self.name!r})")


@dataclass(frozen=True, eq=False, init=False, repr=False)
class MapSignal(Signal):
    """The signal ``g(t, b(t))`` of a base signal ``b``.

    It has the breakpoints of ``b``: `func` must be smooth in ``t``, so
    that the only jumps are those of the base (e.g. a saturated
    zero-order-held noise).  `func` is evaluated once
    at `t0` when the signal is built, and called as :class:`FunctionSignal`
    calls its callable: with a float time (``b`` of shape ``(base.size,)``)
    if it can, pointwise if it does not vectorize.

    Parameters
    ----------
    func : callable
        ``func(t, b)``: for a float ``t`` and ``b = base(t)`` of shape
        ``(base.size,)`` it returns ``l`` real values; if vectorized, for
        ``t`` of shape ``(M,)`` and ``b`` of shape ``(base.size, M)`` it
        returns ``(l, M)`` (``(M,)`` or a scalar if ``l = 1``).
    base : Signal
        The base signal.
    size : int, optional
        Number of channels ``l``, inferred at `t0` if omitted.
    name : str, optional
        Name in error messages (default ``"f"``).
    t0 : float, optional
        Time of the evaluation at construction (default 0); it must be a
        time where `base` is defined.

    Raises
    ------
    TypeError
        If `func` is not callable, `base` is not a Signal, or `func`
        cannot be evaluated at `t0` or returns complex or non-numeric
        values there.
    ValueError
        If `base` is not defined at `t0`, or `func` returns the wrong shape
        or a non-finite value there (and, later, for any bad value).

    Examples
    --------
    >>> d = PiecewiseConstant([0.0, 1.0], [-2.0, 0.1])
    >>> s = MapSignal(lambda t, b: saturate(b[0]), d)
    >>> s(np.array([0.5, 1.5]))
    array([[-1. ,  0.1]])
    >>> s.breakpoints(0.0, 2.0)
    array([1.])
    """

    func: Callable = None
    base: Signal = None
    size: int = None
    name: str = "f"
    _scalar_time: bool = None
    _vectorized: bool = None

    def __init__(self, func, base, size=None, *, name=None, t0=0.0):
        name = _check_name(name)
        if not callable(func):
            raise TypeError(f"func must be callable, got {func!r}")
        if not isinstance(base, Signal):
            raise TypeError(f"base must be a Signal, got {base!r}")
        size = None if size is None else _check_size(size)
        t0 = as_finite_scalar("t0", t0)
        try:
            base.sample(np.array([t0]))
        except ValueError as exc:
            raise ValueError(
                f"the base of {name} is not defined at t0={t0!r} ({exc}); pass t0=, a time "
                "where it is (the start time)"
            ) from exc
        size, scalar_time, vectorized = _probe(name, func, lambda times: (base.sample(times),),
                                               size, t0)
        for key, value in [("func", func), ("base", base), ("size", size), ("name", name),
                           ("_scalar_time", scalar_time), ("_vectorized", vectorized)]:
            object.__setattr__(self, key, value)

    def sample(self, times):
        return _sample(self.name, self.func, (self.base.sample(times),), times, self.size,
                       self._scalar_time, self._vectorized)

    def on_segment(self, t0, t1):
        func, base = self.func, self.base.on_segment(t0, t1)
        if self._scalar_time:
            def point(t):
                return func(t, base(t))
        else:
            def point(t):
                return func(np.array([t]), base(t)[:, None])
        return _checked(self.name, self.size, point)

    def breakpoints(self, t0, t1):
        return self.base.breakpoints(t0, t1)

    def __repr__(self):
        return f"MapSignal({self.func!r}, {self.base!r}, size={self.size}, name={self.name!r})"


@dataclass(frozen=True, eq=False)
class SumSignal(Signal):
    """The sum ``s1 + s2 + ...``, with the union of the breakpoints.

    The disturbance (2_10) reads best as a sum of a smooth part and a held
    part: ``FunctionSignal(lambda t: 0.1 + np.sin(3 * t)) + d.map(lambda d:
    saturate(d / 0.3))``.

    Parameters
    ----------
    parts : sequence of Signal
        At least one signal, all of the same size.
    name : str, optional
        Name in error messages (default ``"f"``); the sum is checked to be
        finite at run time (finite parts can overflow).

    Examples
    --------
    >>> s = ConstantSignal([1.0]) + PiecewiseConstant([0.0, 1.0], [0.0, 2.0])
    >>> s(np.array([0.5, 1.5]))
    array([[1., 3.]])
    >>> s.breakpoints(-1.0, 2.0)
    array([0., 1.])
    """

    parts: tuple
    name: str = field(default="f", kw_only=True)

    def __post_init__(self):
        parts = tuple(self.parts)
        if not parts or not all(isinstance(p, Signal) for p in parts):
            raise TypeError(f"SumSignal needs Signal parts, got {self.parts!r}")
        sizes = {p.size for p in parts}
        if len(sizes) > 1:
            raise ValueError(f"cannot add signals of sizes {sorted(sizes)}")
        object.__setattr__(self, "parts", parts)
        object.__setattr__(self, "name", _check_name(self.name))

    @property
    def size(self) -> int:
        return self.parts[0].size

    def sample(self, times):
        return _values(self.name, sum(p.sample(times) for p in self.parts), times, self.size,
                       point=False)

    def _constant_on(self, t0, t1):
        values = [p._constant_on(t0, t1) for p in self.parts]
        return None if any(v is None for v in values) else sum(values)

    def on_segment(self, t0, t1):
        held = [part for part in self.parts if part._constant_on(t0, t1) is not None]
        with np.errstate(over="ignore"):
            offset = sum(part._constant_on(t0, t1) for part in held) if held else None
        if offset is not None and np.all(np.isfinite(offset)):
            # the held parts folded into one value per segment (an overflow is not folded:
            # the check below then reports it at the time it is evaluated)
            fast = [part.on_segment(t0, t1) for part in self.parts if part not in held]
            value = np.array(offset, dtype=float)
            fast.append(lambda t: value)
        else:
            fast = [part.on_segment(t0, t1) for part in self.parts]
        if len(fast) == 1:
            return fast[0]
        if len(fast) == 2:
            first, second = fast

            def total(t):
                return first(t) + second(t)
        else:
            def total(t):
                return sum(f(t) for f in fast)
        return _checked(self.name, self.size, total)

    def breakpoints(self, t0, t1):
        return np.unique(np.concatenate([p.breakpoints(t0, t1) for p in self.parts]))


# ---------------------------------------------------------------------------
# Factories and helpers
# ---------------------------------------------------------------------------


def band_limited_white_noise(power, sample_time, t_end, *, seed=None, size=1, t_start=0.0):
    """Simulink's Band-Limited White Noise as a zero-order hold.

    Simulink convention: ``power`` is the height of the (two-sided) power
    spectral density of the continuous white noise being approximated; the
    block outputs independent Gaussian samples of variance
    ``power / sample_time``, held over each sample period, so that the
    held signal has the same low-frequency PSD.  The samples are drawn with
    ``numpy.random.default_rng(seed)``: the same seed gives identical arrays,
    but not Simulink's own random sequence.

    Parameters
    ----------
    power : float or array_like, shape (size,)
        Noise power (PSD height) per channel, ``>= 0``.
    sample_time : float
        Sample (correlation) time ``Ts > 0``.
    t_end : float
        Last time to cover, ``> t_start``.  Samples are drawn at every hit
        ``t_start + k * Ts < t_end`` (up to a relative rounding slack of
        ``1e-12`` samples); the last one is held through and after `t_end`,
        so the signal does not jump at `t_end` itself.
    seed : int, SeedSequence, Generator or None, optional
        Passed to :func:`numpy.random.default_rng`; ``None`` draws fresh
        entropy (not reproducible).
    size : int, optional
        Number of independent channels (default 1).
    t_start : float, optional
        Time of the first sample (default 0).

    Returns
    -------
    PiecewiseConstant
        The held noise, with breakpoints at the sample hits.

    Examples
    --------
    >>> d = band_limited_white_noise(0.1, 0.1, 1.0, seed=0)
    >>> d.times.size, d.values.shape
    (10, (1, 10))
    """
    size = _check_size(size)
    sample_time = as_positive("sample_time", sample_time)
    t_start = as_finite_scalar("t_start", t_start)
    t_end = as_finite_scalar("t_end", t_end)
    if t_end <= t_start:
        raise ValueError(f"t_end must be > t_start, got t_end={t_end!r}, t_start={t_start!r}")
    power = as_vector("power", power)
    power = np.full(size, power[0]) if power.size == 1 else as_vector("power", power, size)
    if np.any(power < 0):
        k = int(np.argmax(power < 0))
        raise ValueError(f"power must be >= 0, got power[{k}]={float(power[k])!r}")
    n = max(1, int(np.ceil((t_end - t_start) / sample_time * (1 - 1e-12))))
    times = t_start + sample_time * np.arange(n)
    rng = np.random.default_rng(seed)
    values = rng.standard_normal((size, n)) * np.sqrt(power / sample_time)[:, None]
    return PiecewiseConstant(times, values)


def saturate(x, lower=-1.0, upper=1.0):
    """Clip `x` to ``[lower, upper]``: the ``sat`` of eq. (2_10).

    Parameters
    ----------
    x : array_like
        Values to saturate.
    lower, upper : float, optional
        Saturation limits, ``lower <= upper`` (default ``-1`` and ``1``).

    Returns
    -------
    ndarray
        ``numpy.clip(x, lower, upper)``.

    Examples
    --------
    >>> saturate(np.array([-3.0, 0.5, 2.0]))
    array([-1. ,  0.5,  1. ])
    """
    lower = as_finite_scalar("lower", lower)
    upper = as_finite_scalar("upper", upper)
    if lower > upper:
        raise ValueError(f"saturate needs lower <= upper, got lower={lower!r}, upper={upper!r}")
    return np.clip(x, lower, upper)


def _constant_hint(raw, size):
    """Why an array `f` of the wrong size was refused, and what to pass instead."""
    got = f"a signal of size {raw.size}" if raw.ndim <= 1 else f"an array of shape {raw.shape}"
    return (
        f"f must have size {size}, got {got}: an array f is a constant (a number, or one "
        "value per disturbance input f[j]); for f sampled at times (python-control's U), pass "
        "cb.PiecewiseConstant(times, values) (held) or a callable f(t)"
    )


def as_signal(f, size, *, t0=0.0):
    """Normalize a disturbance specification to a :class:`Signal`.

    A plain callable is taken to be smooth (no breakpoints).  For a
    callable that jumps, has pulse edges or kinks, build the signal
    yourself and pass it: ``FunctionSignal(func, breakpoints=[...])``
    (it is returned as is).

    Parameters
    ----------
    f : None, Signal, callable or array_like
        ``None`` gives zeros; a :class:`Signal` is returned as is (its size
        is checked); a callable becomes a :class:`FunctionSignal` named
        ``"f"`` without breakpoints, checked by one evaluation at `t0`;
        real numbers become a :class:`ConstantSignal` (a scalar is
        broadcast to `size`).
    size : int
        Required number of channels (the number of disturbance inputs of
        the plant).
    t0 : float, optional
        Start time, where a callable `f` is evaluated once to check it
        (default 0).

    Returns
    -------
    Signal

    Raises
    ------
    TypeError
        If `f` is of none of these kinds, or a callable `f` cannot be
        evaluated at `t0` or returns complex or non-numeric values there.
    ValueError
        If the size of `f` is not `size`, a callable `f` returns the
        wrong shape or a non-finite value at `t0`, or a :class:`Signal`
        `f` is not defined at `t0`.

    Examples
    --------
    >>> as_signal(None, 2)(1.0)
    array([0., 0.])
    >>> as_signal(0.5, 2)(1.0)
    array([0.5, 0.5])
    >>> step = as_signal(FunctionSignal(lambda t: np.where(t >= 1.0, 1.0, 0.0),
    ...                                 breakpoints=[1.0]), 1)
    >>> step.breakpoints(0.0, 5.0)
    array([1.])
    """
    size = _check_size(size)
    if f is None:
        return ConstantSignal(np.zeros(size))
    if isinstance(f, Signal):
        signal = f
        if signal.size == size:
            signal(t0)  # evaluated once: a signal not defined at the start fails here, named
    elif callable(f):
        signal = FunctionSignal(f, size, t0=t0)
    elif isinstance(f, (numbers.Number, np.ndarray, list, tuple)) and not isinstance(f, bool):
        raw = _float_array("f", f)
        if raw.size not in (1, size) or (raw.ndim > 1 and raw.size != max(raw.shape)):
            raise ValueError(_constant_hint(raw, size))
        value = as_vector("f", raw)
        signal = ConstantSignal(np.broadcast_to(value, (size,)) if value.size == 1 else value)
    else:
        raise TypeError(
            f"f must be None, a Signal, a callable f(t) or an array of constants, got {f!r}"
        )
    if signal.size != size:
        raise ValueError(f"f must have size {size}, got a signal of size {signal.size}")
    return signal
