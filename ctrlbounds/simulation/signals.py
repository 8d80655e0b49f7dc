"""Disturbance signals with known discontinuity instants.

A :class:`Signal` maps time to a vector of ``size`` values and tells the
integrator where it jumps (:meth:`Signal.breakpoints`), so that a
zero-order-held noise is integrated segment by segment instead of being
smeared by an adaptive step across its jumps.

Variants:

* :class:`Constant` -- a constant vector (no breakpoints);
* :class:`PiecewiseConstant` -- a zero-order hold of samples (right-continuous);
* :class:`FunctionSignal` -- a smooth vectorized callable ``f(t)``;
* :class:`MapSignal` -- ``g(t, b(t))`` of a base signal ``b``, keeping the
  breakpoints of ``b`` (e.g. the saturated noise of the paper's Example 5).

Factories and helpers: :func:`band_limited_white_noise` (Simulink's block of
the same name), :func:`saturate` and :func:`as_signal`.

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
"""

from __future__ import annotations

import abc
import numbers
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from .._validation import as_finite_scalar, as_positive, as_time_grid, as_vector

__all__ = [
    "Signal",
    "Constant",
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
    """Convert to a float array, raising ``TypeError`` for non-numbers."""
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise TypeError(f"{name} must be an array of real numbers, got {value!r}") from exc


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


def _shape_output(name, value, size, times):
    """Check a callable's output and return it with shape ``(size, len(times))``.

    Accepted outputs: ``(size, M)``, ``(M,)`` when ``size == 1`` and a scalar
    (broadcast).  Non-finite values raise ``ValueError`` naming the time.
    """
    out = _float_array(f"the output of {name}", value)
    m = times.size
    if out.ndim == 0:
        out = np.full((size, m), float(out))
    elif out.ndim == 1 and size == 1 and out.shape == (m,):
        out = out.reshape(1, m)
    if out.shape != (size, m):
        raise ValueError(
            f"{name} must return an array of shape ({size}, {m}) for {m} times, "
            f"got shape {out.shape}"
        )
    bad = ~np.isfinite(out)
    if np.any(bad):
        k = int(np.argwhere(bad)[0][1])
        raise ValueError(f"{name} returned a non-finite value at t={float(times[k])!r}")
    return out


def _infer_size(name, func):
    """Size of ``func``'s output, from one evaluation at ``t = 0``."""
    out = _float_array(f"the output of {name}", func(np.zeros(1)))
    if out.ndim == 0 or out.shape == (1,):
        return 1
    if out.ndim == 2 and out.shape[1] == 1:
        return out.shape[0]
    raise ValueError(
        f"cannot infer the size of {name} from its output of shape {out.shape} "
        "at t=[0.0]; pass size= explicitly"
    )


def _inside(points, t0, t1):
    """Entries of the sorted array `points` in the open interval ``(t0, t1)``."""
    t0 = as_finite_scalar("t0", t0)
    t1 = as_finite_scalar("t1", t1)
    if t1 < t0:
        raise ValueError(f"breakpoints() needs t0 <= t1, got t0={t0!r}, t1={t1!r}")
    lo = np.searchsorted(points, t0, side="right")
    hi = np.searchsorted(points, t1, side="left")
    return points[lo:hi].copy()


def _readonly(arr):
    arr.setflags(write=False)
    return arr


_NO_BREAKPOINTS = _readonly(np.empty(0))


# ---------------------------------------------------------------------------
# Interface
# ---------------------------------------------------------------------------


class Signal(abc.ABC):
    """A vector signal ``t -> R^size`` with known discontinuity instants.

    Subclasses implement :attr:`size`, :meth:`sample` (the signal on a 1-D
    time array) and :meth:`breakpoints`; calling the signal handles scalar
    and array times.
    """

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

        An integrator restarts at each of them.

        Parameters
        ----------
        t0, t1 : float
            Ends of the open interval, ``t0 <= t1``.

        Returns
        -------
        ndarray, shape (K,)
        """

    def on_segment(self, t0, t1):
        """A fast callable ``f(t) -> (size,)`` valid on ``[t0, t1)``.

        The simulator calls it at every right-hand-side evaluation of one
        integration segment (an interval without breakpoints), so variants
        bind there what is constant on the segment (a held value).  The
        default evaluates :meth:`sample` at one time.
        """
        def at(t):
            return self.sample(np.array([t]))[:, 0]

        return at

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
class Constant(Signal):
    """A constant vector signal without breakpoints.

    Parameters
    ----------
    value : array_like, shape (l,)
        The constant value; a scalar gives ``l = 1``.

    Examples
    --------
    >>> Constant([1.0, 2.0])(3.0)
    array([1., 2.])
    """

    value: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "value", _readonly(as_vector("value", self.value)))

    @property
    def size(self) -> int:
        return self.value.size

    def sample(self, times):
        return np.repeat(self.value[:, None], np.size(times), axis=1)

    def on_segment(self, t0, t1):
        value = self.value.copy()
        return lambda t: value

    def breakpoints(self, t0, t1):
        return _inside(_NO_BREAKPOINTS, t0, t1)

    def __repr__(self):
        return f"Constant({self.value.tolist()!r})"


@dataclass(frozen=True, eq=False, repr=False)
class PiecewiseConstant(Signal):
    """Zero-order hold of samples: ``values[:, k]`` on ``[times[k], times[k+1])``.

    The signal is right-continuous, holds the last value after the last time
    and is undefined before ``times[0]`` (evaluating there raises
    ``ValueError``).  Its breakpoints are the hold instants where the value
    changes (and ``times[0]``).

    Parameters
    ----------
    times : array_like, shape (K,)
        Strictly increasing, finite hold instants, ``K >= 1``.
    values : array_like, shape (l, K) or (K,)
        Finite held values; a 1-D array gives ``l = 1``.

    Examples
    --------
    >>> u = PiecewiseConstant([0.0, 1.0, 2.0], [5.0, 6.0, 7.0])
    >>> u(np.array([0.0, 0.5, 1.0, 9.0]))
    array([[5., 5., 6., 7.]])
    >>> u.breakpoints(0.0, 3.0)
    array([1., 2.])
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
            raise ValueError(f"t={early!r} is before the first hold time times[0]={start!r}")
        k = np.searchsorted(self.times, times, side="right") - 1
        return self.values[:, k]

    def breakpoints(self, t0, t1):
        return _inside(self._jumps, t0, t1)

    def on_segment(self, t0, t1):
        value = self.sample(np.array([float(t0)]))[:, 0].copy()
        return lambda t: value

    def map(self, func):
        """The held signal of ``func(values)``, e.g. ``d.map(lambda d: saturate(d / 0.3))``.

        `func` is applied once to the ``(l, K)`` array of held values; the
        result is again a :class:`PiecewiseConstant` (fast to integrate).
        """
        return PiecewiseConstant(self.times, np.asarray(func(self.values), dtype=float))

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


@dataclass(frozen=True, eq=False)
class FunctionSignal(Signal):
    """A smooth signal ``f(t)`` given by a vectorized callable (no breakpoints).

    Parameters
    ----------
    func : callable
        ``func(t)`` with ``t`` a 1-D float array of shape ``(M,)`` returns an
        array of shape ``(l, M)``, ``(M,)`` if ``l = 1``, or a scalar
        (a constant).  Its values must be finite.
    size : int, optional
        Number of channels ``l``.  If omitted, `func` is evaluated once at
        ``t = [0.0]`` to infer it.

    Examples
    --------
    >>> s = FunctionSignal(lambda t: np.sin(3 * t))
    >>> s.size, s.breakpoints(0.0, 10.0).size
    (1, 0)
    """

    func: Callable
    size: Optional[int] = None

    def __post_init__(self):
        if not callable(self.func):
            raise TypeError(f"func must be callable, got {self.func!r}")
        size = _infer_size("func", self.func) if self.size is None else self.size
        object.__setattr__(self, "size", _check_size(size))

    def sample(self, times):
        return _shape_output("func", self.func(times), self.size, times)

    def on_segment(self, t0, t1):
        func, size = self.func, self.size
        try:  # most vectorized callables also take a float: much faster
            probe = np.asarray(func(float(t0)), dtype=float)
            scalar_ok = probe.size == size and np.allclose(
                probe.reshape(size), self.sample(np.array([float(t0)]))[:, 0])
        except Exception:  # noqa: BLE001 - fall back to the array call
            scalar_ok = False

        def at(t):
            out = np.asarray(func(t if scalar_ok else np.array([t])), dtype=float)
            return out.reshape(size) if out.size == size else np.broadcast_to(out, (size,))

        return at

    def breakpoints(self, t0, t1):
        return _inside(_NO_BREAKPOINTS, t0, t1)


@dataclass(frozen=True, eq=False)
class MapSignal(Signal):
    """The signal ``g(t, b(t))`` of a base signal ``b``, with ``b``'s breakpoints.

    `func` must be smooth in ``t`` so that the only jumps are those of the
    base (e.g. a saturated zero-order-held noise).

    Parameters
    ----------
    func : callable
        ``func(t, b)`` with ``t`` of shape ``(M,)`` and ``b = base(t)`` of
        shape ``(base.size, M)`` returns ``(l, M)``, ``(M,)`` if ``l = 1``,
        or a scalar.
    base : Signal
        The base signal.
    size : int, optional
        Number of channels ``l``.  If omitted, the signal is evaluated once
        at ``t = 0`` to infer it (pass it when `base` is undefined there).

    Examples
    --------
    >>> d = PiecewiseConstant([0.0, 1.0], [-2.0, 0.1])
    >>> s = MapSignal(lambda t, b: saturate(b[0]), d)
    >>> s(np.array([0.5, 1.5]))
    array([[-1. ,  0.1]])
    """

    func: Callable
    base: Signal
    size: Optional[int] = None

    def __post_init__(self):
        if not callable(self.func):
            raise TypeError(f"func must be callable, got {self.func!r}")
        if not isinstance(self.base, Signal):
            raise TypeError(f"base must be a Signal, got {self.base!r}")
        if self.size is None:
            size = _infer_size("func", lambda t: self.func(t, self.base.sample(t)))
        else:
            size = self.size
        object.__setattr__(self, "size", _check_size(size))

    def sample(self, times):
        return _shape_output("func", self.func(times, self.base.sample(times)), self.size, times)

    def on_segment(self, t0, t1):
        func, base, size = self.func, self.base.on_segment(t0, t1), self.size

        def at(t):
            out = np.asarray(func(np.array([t]), base(t)[:, None]), dtype=float)
            return out.reshape(size) if out.size == size else np.broadcast_to(out, (size,))

        return at

    def breakpoints(self, t0, t1):
        return self.base.breakpoints(t0, t1)


@dataclass(frozen=True, eq=False)
class SumSignal(Signal):
    """``s_1(t) + s_2(t) + ...`` with the union of the breakpoints (``s1 + s2``).

    The disturbance (2_10) reads best as a sum of a smooth part and a held
    part: ``FunctionSignal(lambda t: 0.1 + np.sin(3 * t)) + d.map(lambda d:
    saturate(d / 0.3))``.
    """

    parts: tuple

    def __post_init__(self):
        parts = tuple(self.parts)
        if not parts or not all(isinstance(p, Signal) for p in parts):
            raise TypeError(f"SumSignal needs Signal parts, got {self.parts!r}")
        sizes = {p.size for p in parts}
        if len(sizes) > 1:
            raise ValueError(f"cannot add signals of sizes {sorted(sizes)}")
        object.__setattr__(self, "parts", parts)

    @property
    def size(self) -> int:
        return self.parts[0].size

    def sample(self, times):
        return sum(p.sample(times) for p in self.parts)

    def on_segment(self, t0, t1):
        fast = [p.on_segment(t0, t1) for p in self.parts]
        if len(fast) == 2:
            first, second = fast
            return lambda t: first(t) + second(t)
        return lambda t: sum(f(t) for f in fast)

    def breakpoints(self, t0, t1):
        return np.unique(np.concatenate([p.breakpoints(t0, t1) for p in self.parts]))


# ---------------------------------------------------------------------------
# Factories and helpers
# ---------------------------------------------------------------------------


def band_limited_white_noise(power, sample_time, t_end, *, seed=None, size=1, t_start=0.0):
    """Simulink's "Band-Limited White Noise" block as a zero-order hold.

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
    """Clip `x` to ``[lower, upper]``: the ``sat`` of the paper, eq. (2_10).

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


def as_signal(f, size):
    """Normalize a disturbance specification to a :class:`Signal`.

    Parameters
    ----------
    f : None, Signal, callable or array_like
        ``None`` gives zeros; a :class:`Signal` is returned as is (its size
        is checked); a callable becomes a :class:`FunctionSignal`; numbers
        become a :class:`Constant` (a scalar is broadcast to `size`).
    size : int
        Required number of channels.

    Returns
    -------
    Signal

    Raises
    ------
    TypeError
        If `f` is of none of these kinds.
    ValueError
        If the size of `f` is not `size`.

    Examples
    --------
    >>> as_signal(None, 2)(1.0)
    array([0., 0.])
    >>> as_signal(0.5, 2)(1.0)
    array([0.5, 0.5])
    """
    size = _check_size(size)
    if f is None:
        return Constant(np.zeros(size))
    if isinstance(f, Signal):
        signal = f
    elif callable(f):
        signal = FunctionSignal(f, size)
    elif isinstance(f, (numbers.Real, np.ndarray, list, tuple)) and not isinstance(f, bool):
        value = as_vector("f", f)
        signal = Constant(np.broadcast_to(value, (size,)) if value.size == 1 else value)
    else:
        raise TypeError(
            f"f must be None, a Signal, a callable f(t) or an array of constants, got {f!r}"
        )
    if signal.size != size:
        raise ValueError(f"f must have size {size}, got a signal of size {signal.size}")
    return signal
