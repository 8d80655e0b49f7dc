"""Parameter spaces of a sweep: intervals, finite lists, samplers, corners.

A space maps each parameter name to an :class:`Interval` (written as a
tuple ``(low, high)``) or a :class:`Choice` of finite values (written as a
list).  :func:`sample_space` draws ``n`` points with a quasi-random
sampler of :mod:`scipy.stats.qmc` (``"sobol"``, ``"lhs"``), plain random
numbers (``"random"``) or a full ``"grid"``, and can add the corners of the
box.

Examples
--------
>>> space = as_space({"a1": (-5.0, 0.1), "b": (0.5, 10.0), "sigmoid": ["logistic", "rational"]})
>>> points = sample_space(space, 8, sampler="sobol", seed=0, corners=True)
>>> len(points["a1"]), sorted(set(points["sigmoid"]))
(16, ['logistic', 'rational'])
>>> bool(points["a1"].min() >= -5.0 and points["a1"].max() <= 0.1)
True
"""

from __future__ import annotations

import itertools
import numbers
import warnings
from dataclasses import dataclass
from typing import Mapping

import numpy as np
from scipy.stats import qmc

__all__ = ["Interval", "Choice", "as_space", "sample_space", "SAMPLERS"]

#: The samplers of :func:`sample_space`.
SAMPLERS = ("sobol", "lhs", "random", "grid")


@dataclass(frozen=True)
class Interval:
    """A closed interval ``[low, high]`` of a real parameter.

    ``low < high``.

    Parameters
    ----------
    low, high : float
        Finite bounds.
    name : str, optional
        The parameter's name, for error messages.

    Examples
    --------
    A real parameter's range in a sweep's space (a tuple ``(low, high)`` means the same):

    >>> cb.Interval(0.5, 1.5, name="a")
    Interval(low=0.5, high=1.5, name='a')
    >>> cb.Interval(2.0, 1.0, name="a")
    Traceback (most recent call last):
        ...
    ValueError: space['a'] = (2.0, 1.0) is inverted (low > high); write (1.0, 2.0)
    """

    low: float
    high: float
    name: str = "parameter"

    def __post_init__(self):
        for end in ("low", "high"):
            value = getattr(self, end)
            if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.number)):
                raise TypeError(f"space[{self.name!r}]: the interval's {end} must be a real "
                                f"number, got {value!r}")
            if not np.isfinite(value):
                raise ValueError(f"space[{self.name!r}]: the interval's {end} must be finite, "
                                 f"got {value!r}")
            object.__setattr__(self, end, float(value))
        if self.low == self.high:
            raise ValueError(f"space[{self.name!r}] = ({self.low!r}, {self.high!r}) is an empty "
                             "interval (low == high); give a fixed value as a one-element list")
        if self.low > self.high:
            raise ValueError(f"space[{self.name!r}] = ({self.low!r}, {self.high!r}) is inverted "
                             f"(low > high); write ({self.high!r}, {self.low!r})")

    def scale(self, unit):
        """Map points of ``[0, 1]`` onto the interval."""
        return self.low + (self.high - self.low) * np.asarray(unit, dtype=float)

    def levels(self, count):
        """`count` equally spaced values from low to high."""
        return np.linspace(self.low, self.high, count)

    @property
    def corners(self):
        """The two ends."""
        return np.array([self.low, self.high])


@dataclass(frozen=True)
class Choice:
    """A finite list of values of a parameter.

    The values may be numbers or anything else.

    Parameters
    ----------
    values : tuple
        At least one value.
    name : str, optional
        The parameter's name, for error messages.

    Examples
    --------
    A parameter taking a few values, in a sweep's space (a list means the same):

    >>> cb.Choice((1.0, 2.0), name="gain")
    Choice(values=(1.0, 2.0), name='gain')
    >>> cb.Choice((), name="gain")
    Traceback (most recent call last):
        ...
    ValueError: space['gain'] is an empty list of values
    """

    values: tuple
    name: str = "parameter"

    def __post_init__(self):
        values = tuple(self.values)
        if not values:
            raise ValueError(f"space[{self.name!r}] is an empty list of values")
        object.__setattr__(self, "values", values)

    def _array(self, picks):
        if all(isinstance(v, (numbers.Real, np.number)) and not isinstance(v, bool)
               for v in self.values):
            return np.asarray(self.values)[picks]  # integers stay integers
        out = np.empty(len(picks), dtype=object)
        out[:] = [self.values[k] for k in picks]
        return out

    def scale(self, unit):
        """Map points of ``[0, 1)`` onto the values (equal shares)."""
        picks = np.minimum((np.asarray(unit) * len(self.values)).astype(int), len(self.values) - 1)
        return self._array(picks)

    def levels(self, count=None):
        """All values."""
        return self._array(np.arange(len(self.values)))

    @property
    def corners(self):
        """All values (a finite axis has no interior)."""
        return self.levels()


def as_space(space):
    """Validate a parameter space and return ``{name: Interval or Choice}``.

    Parameters
    ----------
    space : mapping
        ``name -> (low, high)`` (a tuple: an interval), a list, range or
        1-D array (finite values), an :class:`Interval` or a :class:`Choice`.

    Returns
    -------
    dict

    Raises
    ------
    TypeError
        For a space that is not a mapping, a non-string name, or an entry
        of another kind.
    ValueError
        For an empty space, an empty or inverted interval, or an empty list.
    """
    if not isinstance(space, Mapping):
        raise TypeError(f"space must be a mapping of parameter names to intervals or lists, "
                        f"got {type(space).__name__}")
    if not space:
        raise ValueError("space is empty: give at least one parameter")
    out = {}
    for name, entry in space.items():
        if not isinstance(name, str):
            raise TypeError(f"space keys must be parameter names (str), got {name!r}")
        out[name] = _as_axis(name, entry)
    return out


def _as_axis(name, entry):
    if isinstance(entry, (Interval, Choice)):
        return type(entry)(*(getattr(entry, f) for f in entry.__dataclass_fields__
                             if f != "name"), name=name)
    if isinstance(entry, tuple):
        if len(entry) != 2:
            raise ValueError(f"space[{name!r}] = {entry!r}: an interval is a pair (low, high), "
                             f"got {len(entry)} entries; use a list for finite values")
        return Interval(entry[0], entry[1], name=name)
    if isinstance(entry, (list, range)) or (isinstance(entry, np.ndarray) and entry.ndim == 1):
        return Choice(tuple(entry), name=name)
    raise TypeError(f"space[{name!r}] must be an interval (low, high), a list of values, an "
                    f"Interval or a Choice, got {entry!r}")


def _check_count(n):
    if isinstance(n, bool) or not isinstance(n, (numbers.Integral, np.integer)):
        raise TypeError(f"n must be an integer, got n={n!r}")
    if n < 1:
        raise ValueError(f"n must be >= 1, got n={n!r}")
    return int(n)


def _unit_points(sampler, n, d, seed):
    """``n`` points of ``[0, 1)^d`` from a sampler."""
    if sampler == "random":
        return np.random.default_rng(seed).random((n, d))
    if sampler == "lhs":
        return qmc.LatinHypercube(d, rng=np.random.default_rng(seed)).random(n)
    engine = qmc.Sobol(d, scramble=True, rng=np.random.default_rng(seed))
    with warnings.catch_warnings():
        # A Sobol' sequence is balanced for n a power of 2; other n are allowed (documented).
        warnings.filterwarnings("ignore", message=".*balance properties.*", category=UserWarning)
        return engine.random(n)


def _grid(space, n):
    """The full factorial grid with at most `n` points."""
    intervals = [name for name, axis in space.items() if isinstance(axis, Interval)]
    fixed = int(np.prod([len(axis.values) for axis in space.values() if isinstance(axis, Choice)]))
    levels = 1
    if intervals:
        levels = int(np.floor((n / fixed) ** (1.0 / len(intervals)) + 1e-9))
        if levels < 2:
            need = fixed * 2 ** len(intervals)
            raise ValueError(
                f"sampler='grid' needs n >= {need} (2 levels for each of the {len(intervals)} "
                f"interval(s) times {fixed} list combination(s)), got n={n}"
            )
    elif fixed > n:
        raise ValueError(f"sampler='grid' needs n >= {fixed} (every combination of the lists), "
                         f"got n={n}")
    axes = [axis.levels(levels) for axis in space.values()]
    return _product(space, axes)


def _product(space, axes):
    combos = list(itertools.product(*[range(len(a)) for a in axes]))
    return {name: _take(axis, np.array([c[k] for c in combos], dtype=int))
            for k, (name, axis) in enumerate(zip(space, axes))}


def _take(values, picks):
    if values.dtype == object:
        out = np.empty(len(picks), dtype=object)
        out[:] = [values[k] for k in picks]
        return out
    return values[picks]


def _check_seed(seed):
    """None or an integer ``>= 0`` (what ``numpy.random.default_rng`` takes as a seed)."""
    if seed is None:
        return None
    message = f"seed must be None or an integer >= 0, got seed={seed!r}"
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral):
        raise TypeError(message)
    if seed < 0:
        raise ValueError(message)
    return int(seed)


def sample_space(space, n, *, sampler="sobol", seed=0, corners=False):
    """Draw the points of a sweep.

    Parameters
    ----------
    space : mapping
        Parameter space, see :func:`as_space`.
    n : int
        Number of sampled points, ``>= 1`` (for ``"grid"``: the largest
        number of grid points; the grid has ``k`` levels per interval with
        ``k`` as large as that allows, and every value of each list).
    sampler : {"sobol", "lhs", "random", "grid"}
        Scrambled Sobol' points (:class:`scipy.stats.qmc.Sobol`; balanced
        for ``n`` a power of 2), Latin hypercube
        (:class:`scipy.stats.qmc.LatinHypercube`), independent uniform
        points, or a full grid.  A list parameter takes each value with
        equal probability.
    seed : int or None
        Seed of the sampler (``numpy.random.default_rng``), an integer
        ``>= 0``; the same seed gives the same points (None: fresh entropy).
    corners : bool
        Also add every corner of the box (both ends of each interval, every
        value of each list) after the sampled points.

    Returns
    -------
    dict
        ``name -> array`` of equal lengths (floats, or objects for
        non-numeric lists).

    Raises
    ------
    TypeError
        For a `seed` that is not None or an integer.
    ValueError
        For ``n < 1``, a negative `seed`, an unknown sampler, a grid that
        needs more points.
    """
    space = as_space(space)
    n = _check_count(n)
    seed = _check_seed(seed)
    if sampler not in SAMPLERS:
        raise ValueError(f"unknown sampler {sampler!r}; use one of {SAMPLERS}")
    if sampler == "grid":
        points = _grid(space, n)
    else:
        unit = _unit_points(sampler, n, len(space), seed)
        points = {name: axis.scale(unit[:, k]) for k, (name, axis) in enumerate(space.items())}
    if corners:
        extra = _product(space, [axis.corners for axis in space.values()])
        points = {name: _concat(points[name], extra[name]) for name in space}
    return points


def _concat(a, b):
    if a.dtype == object or b.dtype == object:
        out = np.empty(len(a) + len(b), dtype=object)
        out[:len(a)], out[len(a):] = list(a), list(b)
        return out
    return np.concatenate([a, b])
