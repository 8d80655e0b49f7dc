"""C1 bound functions ``g(t)`` with their exact time derivatives.

The corridor (2_20) of the paper is ``lower_i(t) < y_i(t) < upper_i(t)`` with
bounds that are bounded together with their first derivatives.  A
:class:`Bound` is one such vector-valued function of time together with its
derivative.  Every variant implements the same two methods:

``value(t)``
    ``(size,) + shape(t)`` array of ``g(t)``.
``derivative(t)``
    ``(size,) + shape(t)`` array of ``dg/dt``.

Bounds combine with ``+``, ``-`` and multiplication by numbers, keeping
their derivatives exact, so the paper's shapes ((2_9), (2_11), (5_11),
(5_12), Example 7) are sums of a few elementary pieces.  A user callable
without a derivative gets the central finite difference of
:class:`FunctionBound`.
"""

from __future__ import annotations

import abc
import bisect
import numbers

import numpy as np

from .._validation import as_finite_scalar

__all__ = [
    "Bound",
    "Constant",
    "FunctionBound",
    "Stacked",
    "Sum",
    "Scaled",
    "Piecewise",
    "SignSwitched",
    "as_bound",
]


def _as_time(t):
    t = np.asarray(t, dtype=float)
    return t


class Bound(abc.ABC):
    """A C1 vector function of time ``g(t)`` with its derivative.

    Subclasses set :attr:`size` and implement :meth:`value` and
    :meth:`derivative`; both take ``t`` of any shape and return an array of
    shape ``(size,) + t.shape``.
    """

    size: int = 1

    @abc.abstractmethod
    def value(self, t):
        """Return ``g(t)``, shape ``(size,) + shape(t)``."""

    @abc.abstractmethod
    def derivative(self, t):
        """Return ``dg/dt``, shape ``(size,) + shape(t)``."""

    def jet(self, t):
        """Return ``(g(t), dg/dt(t))`` together (composites evaluate once)."""
        return self.value(t), self.derivative(t)

    def compile(self):
        """Return ``jet(t)`` for one float ``t``: ``(values, slopes)`` as tuples of floats.

        The simulator calls the compiled jet at every right-hand-side
        evaluation; the paper's shapes compile to plain ``math`` code.  The
        default wraps :meth:`jet`.
        """
        def jet(t):
            value, slope = self.jet(np.asarray(t, dtype=float))
            return tuple(value.tolist()), tuple(slope.tolist())

        return jet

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
    """A constant bound ``g(t) = c`` (``c`` scalar or a vector of channels)."""

    def __init__(self, c):
        c = np.atleast_1d(np.asarray(c, dtype=float))
        if c.ndim != 1 or not np.all(np.isfinite(c)):
            raise ValueError(f"a constant bound must be a finite scalar or vector, got {c!r}")
        self.c = c
        self.size = c.size

    def value(self, t):
        t = _as_time(t)
        return np.broadcast_to(self.c.reshape((-1,) + (1,) * t.ndim), (self.size,) + t.shape).copy()

    def derivative(self, t):
        t = _as_time(t)
        return np.zeros((self.size,) + t.shape)

    def compile(self):
        values, slopes = tuple(self.c.tolist()), (0.0,) * self.size
        return lambda t: (values, slopes)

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
        the central finite difference ``(g(t+h) - g(t-h)) / (2h)`` with
        ``h = eps**(1/3) * max(1, |t|)`` (error ``h**2 |g'''| / 6``: about
        ``1e-10`` relative for smooth ``g`` near ``t = 0``, growing like
        ``t**2``); `func` must then also be defined slightly before ``t = 0``.
    size : int, optional
        Number of channels; found by evaluating ``func(0.0)`` if omitted.
    name : str
        Used in error messages.
    """

    _STEP = np.finfo(float).eps ** (1.0 / 3.0)

    def __init__(self, func, derivative=None, *, size=None, name="bound"):
        if not callable(func):
            raise TypeError(f"{name} must be a number, a Bound or a callable g(t), got {func!r}")
        if derivative is not None and not callable(derivative):
            raise TypeError(f"the derivative of {name} must be callable, got {derivative!r}")
        self.func = func
        self.dfunc = derivative
        self.name = name
        if size is None:
            first = np.atleast_1d(self._call(func, np.asarray(0.0)))
            if first.ndim != 1:
                raise ValueError(
                    f"{name}(t) must return a number or a 1-D vector, got an array of "
                    f"shape {first.shape} at t=0.0"
                )
            size = first.shape[0]
        self.size = int(size)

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
        out = np.atleast_1d(self._call(func, t, label))
        if out.shape not in ((1,), (self.size,)):
            raise ValueError(
                f"{label}(t) must return a number or a vector of {self.size} entries, "
                f"got an array of shape {out.shape} at t={float(t)!r}"
            )
        return np.broadcast_to(out, (self.size,))

    def value(self, t):
        return self._evaluate(self.func, t, self.name)

    def derivative(self, t):
        if self.dfunc is not None:
            return self._evaluate(self.dfunc, t, f"d{self.name}")
        t = _as_time(t)
        h = self._STEP * np.maximum(1.0, np.abs(t))
        return (self.value(t + h) - self.value(t - h)) / (2.0 * h)

    def __repr__(self):
        return f"FunctionBound({self.func!r}, derivative={self.dfunc!r})"


class Stacked(Bound):
    """Channels ``col{g_1(t), ..., g_v(t)}`` of separate bounds."""

    def __init__(self, parts):
        self.parts = tuple(parts)
        if not self.parts:
            raise ValueError("a stacked bound needs at least one channel")
        self.size = sum(p.size for p in self.parts)

    def value(self, t):
        return np.concatenate([p.value(t) for p in self.parts], axis=0)

    def derivative(self, t):
        return np.concatenate([p.derivative(t) for p in self.parts], axis=0)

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


def _common_size(*bounds):
    sizes = {b.size for b in bounds} - {1}
    if len(sizes) > 1:
        raise ValueError(f"cannot combine bounds with {sorted(sizes)} channels")
    return sizes.pop() if sizes else 1


class Sum(Bound):
    """``g(t) = g_1(t) + g_2(t) + ...`` (channels broadcast from size 1)."""

    def __init__(self, *terms):
        self.terms = terms
        self.size = _common_size(*terms)

    def _add(self, method, t):
        total = 0.0
        for term in self.terms:
            total = total + getattr(term, method)(t)
        return np.broadcast_to(total, (self.size,) + np.shape(t)).copy()

    def value(self, t):
        return self._add("value", t)

    def derivative(self, t):
        return self._add("derivative", t)

    def compile(self):
        terms, size = [t.compile() for t in self.terms], self.size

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

    def value(self, t):
        return self.factor * self.bound.value(t)

    def derivative(self, t):
        return self.factor * self.bound.derivative(t)

    def jet(self, t):
        value, slope = self.bound.jet(t)
        return self.factor * value, self.factor * slope

    def compile(self):
        inner, c = self.bound.compile(), self.factor

        def jet(t):
            v, d = inner(t)
            return tuple(c * x for x in v), tuple(c * x for x in d)

        return jet


class Piecewise(Bound):
    """A C1 bound made of pieces: ``pieces[j]`` on ``[breaks[j-1], breaks[j])``.

    Example 7 of the paper uses ``2 cos(t) + 0.2`` on ``[0, 2 pi]`` and the
    constant ``2.2`` afterwards: ``Piecewise([sinusoid(2, 1, 0.2, cos=True), 2.2], [2*pi])``.

    Parameters
    ----------
    pieces : sequence of Bound or numbers
        ``len(breaks) + 1`` pieces.
    breaks : sequence of float
        Strictly increasing switching times.
    rtol : float
        Relative tolerance of the C1 check: at each break the value and the
        derivative of both neighbours must agree to ``rtol * (1 + |g|)``,
        otherwise a ``ValueError`` names the break and the jump.
    """

    def __init__(self, pieces, breaks, *, rtol=1e-9):
        self.pieces = tuple(as_bound(p, name=f"pieces[{j}]") for j, p in enumerate(pieces))
        self.breaks = np.asarray(breaks, dtype=float).reshape(-1)
        if len(self.pieces) != self.breaks.size + 1:
            raise ValueError(
                f"Piecewise needs len(breaks) + 1 = {self.breaks.size + 1} pieces, "
                f"got {len(self.pieces)}"
            )
        if not np.all(np.isfinite(self.breaks)) or np.any(np.diff(self.breaks) <= 0):
            raise ValueError(f"breaks must be finite and strictly increasing, got {self.breaks.tolist()}")
        self.size = _common_size(*self.pieces)
        for j, tb in enumerate(self.breaks):
            left, right = self.pieces[j], self.pieces[j + 1]
            for what, method in (("value", "value"), ("derivative", "derivative")):
                a = getattr(left, method)(tb)
                b = getattr(right, method)(tb)
                if np.any(np.abs(a - b) > rtol * (1.0 + np.abs(a))):
                    raise ValueError(
                        f"Piecewise bound is not C1 at t={float(tb)!r}: the {what} jumps "
                        f"from {np.squeeze(a).tolist()!r} to {np.squeeze(b).tolist()!r}"
                    )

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
    """``g(t) * c_pos`` where ``g(t) > 0`` and ``g(t) * c_neg`` where ``g(t) < 0``.

    This is how the corridors of Examples 1 and 2, ``r_low g < y < r_up g``,
    turn around when ``g(t) < 0``: the lower bound is then ``r_up g``.
    """

    def __init__(self, g, c_pos, c_neg):
        self.g = g
        self.c_pos = as_finite_scalar("c_pos", c_pos)
        self.c_neg = as_finite_scalar("c_neg", c_neg)
        self.size = g.size

    def jet(self, t):
        g, dg = self.g.jet(t)
        factor = np.where(g > 0, self.c_pos, self.c_neg)
        return factor * g, factor * dg

    def value(self, t):
        return self.jet(t)[0]

    def derivative(self, t):
        return self.jet(t)[1]

    def compile(self):
        inner, c_pos, c_neg = self.g.compile(), self.c_pos, self.c_neg

        def jet(t):
            g, dg = inner(t)
            factors = [c_pos if x > 0 else c_neg for x in g]
            return tuple(f * x for f, x in zip(factors, g)), tuple(f * x for f, x in zip(factors, dg))

        return jet


def as_bound(value, derivative=None, *, name="bound"):
    """Normalize a number, vector, callable or :class:`Bound` to a Bound.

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
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {name}={arr.tolist()!r}")
    return Constant(arr)
