"""Sigmoids ``s: R -> (0, 1)``, the shape of the paper's coordinate changes.

All four coordinate changes of the paper's section 3 can be written

    Phi(eps, t) = lower(t) + (upper(t) - lower(t)) * s(eps)          (*)

with an increasing sigmoid ``s`` onto ``(0, 1)``:

============  ==========================================  =============
name          s(eps)                                      paper
============  ==========================================  =============
"rational"    (1 + eps / (1 + |eps|)) / 2                 Example 1
"logistic"    1 / (1 + e^{-eps})                          Examples 2, 3
"exponential" e^{eps}/2 (eps < 0), 1 - e^{-eps}/2 (>= 0)  Example 4
============  ==========================================  =============

Numerics.  A :class:`Sigmoid` gives ``s`` *and* its complement ``1 - s``
(:meth:`Sigmoid.sc`) each computed without cancellation, and inverts from
both, ``p = (y - lower)/width`` and ``q = (upper - y)/width``
(:meth:`Sigmoid.inverse`), using whichever is smaller.  This is what keeps the
transform exact right up to the bounds.
"""

from __future__ import annotations

import abc
import math

import numpy as np
from scipy.special import expit

__all__ = [
    "Sigmoid",
    "RationalSigmoid",
    "LogisticSigmoid",
    "ExponentialSigmoid",
    "SIGMOIDS",
    "as_sigmoid",
]


class Sigmoid(abc.ABC):
    """Increasing function ``s: R -> (0, 1)``, onto the open interval.

    ``s(-inf) = 0`` and ``s(inf) = 1``.

    A user sigmoid subclasses this and implements :meth:`s` and :meth:`ds`.
    The defaults of :meth:`sc` (``1 - s``, which loses relative accuracy as
    ``s -> 1``), :meth:`inverse` (vectorized bisection to machine
    precision) and :meth:`log_slope` (a central difference) are correct but
    slower and less exact than a closed form; override them when you have
    one.

    Examples
    --------
    A user sigmoid ``s = 1/2 + arctan(eps)/pi``:

    >>> class Arctan(cb.Sigmoid):
    ...     name = "arctan"
    ...     def s(self, eps):
    ...         return 0.5 + np.arctan(eps) / np.pi
    ...     def ds(self, eps):
    ...         return 1.0 / (np.pi * (1.0 + np.asarray(eps) ** 2))
    >>> phi = cb.eps_transform(cb.Corridor(0.0, 2.0), Arctan())
    >>> phi.phi(1.0, 0.0)                                     # 2 (1/2 + 1/4)
    array([1.5])
    >>> phi.inverse(1.5, 0.0)                                 # by bisection
    array([1.])
    """

    name = "user"

    @abc.abstractmethod
    def s(self, eps):
        """``s(eps)`` in ``(0, 1)``."""

    @abc.abstractmethod
    def ds(self, eps):
        """``ds/deps > 0``."""

    def sc(self, eps):
        """Complement ``1 - s(eps)``."""
        return 1.0 - self.s(eps)

    def jet(self, eps):
        """``(s, 1 - s, ds)`` at once (the simulator calls this every step)."""
        return self.s(eps), self.sc(eps), self.ds(eps)

    def scalar_jet(self, eps):
        """:meth:`jet` for one float, returning floats (the simulator's hot path)."""
        s, sc, ds = self.jet(np.asarray(eps, dtype=float))
        return float(s), float(sc), float(ds)

    def inverse(self, p, q):
        """``eps`` with ``s(eps) = p`` and ``1 - s(eps) = q`` (``p, q > 0``).

        Vectorized bisection to machine precision, on ``s`` where
        ``p <= q`` and on :meth:`sc` where ``q < p``: the smaller of the two
        is known to full relative precision (near the upper bound
        ``p = 1 - q`` is not), so the result is as exact as :meth:`sc`.
        """
        p, q = np.broadcast_arrays(np.asarray(p, dtype=float), np.asarray(q, dtype=float))
        upper = q < p

        def short_of(eps):  # True where eps lies below the root
            with np.errstate(all="ignore"):
                return np.where(upper, self.sc(eps) > q, self.s(eps) < p)

        lo = np.full(p.shape, -1.0)
        hi = np.full(p.shape, 1.0)
        for _ in range(2100):  # widen the bracket geometrically
            grow_lo = ~short_of(lo)
            grow_hi = short_of(hi)
            if not (grow_lo.any() or grow_hi.any()):
                break
            lo = np.where(grow_lo, 2.0 * lo, lo)
            hi = np.where(grow_hi, 2.0 * hi, hi)
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            below = short_of(mid)
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
            if np.all(np.abs(hi - lo) <= 4e-16 * np.maximum(1.0, np.abs(mid))):
                break
        return 0.5 * (lo + hi)

    def log_slope(self, eps):
        """``d ln s'(eps) / deps``, for the Jacobian of eq. (2_3).

        The batch solver's Jacobian needs ``d ln(dPhi/deps)/deps``, which
        for (*) is this (the width cancels).  Default: a central difference
        of ``ln ds`` with step ``1e-5 max(1, |eps|)``; the built-in sigmoids
        have closed forms.

        Examples
        --------
        >>> from ctrlbounds.transforms import LogisticSigmoid, RationalSigmoid
        >>> float(LogisticSigmoid().log_slope(0.0)), float(RationalSigmoid().log_slope(1.0))
        (0.0, -1.0)
        """
        eps = np.asarray(eps, dtype=float)
        step = 1e-5 * np.maximum(1.0, np.abs(eps))
        with np.errstate(divide="ignore"):
            return (np.log(self.ds(eps + step)) - np.log(self.ds(eps - step))) / (2 * step)

    def __repr__(self):
        return f"{type(self).__name__}()"


class RationalSigmoid(Sigmoid):
    """``s(eps) = (1 + eps/(1 + |eps|)) / 2``: Example 1's ``S(eps) - r + 1`` halved.

    Inverse (ERRATA.md 3): with ``w = 2 s - 1 = p - q``,
    ``eps = w / (1 - |w|) = (p - q) / (2 min(p, q))``.
    """

    name = "rational"

    def s(self, eps):
        eps = np.asarray(eps, dtype=float)
        return np.where(eps >= 0, 1.0 - 0.5 / (1.0 + np.abs(eps)), 0.5 / (1.0 + np.abs(eps)))

    def sc(self, eps):
        return self.s(-np.asarray(eps, dtype=float))

    def ds(self, eps):
        return 0.5 / (1.0 + np.abs(np.asarray(eps, dtype=float))) ** 2

    def scalar_jet(self, eps):
        r = 1.0 / (1.0 + abs(eps))
        small = 0.5 * r
        return (1.0 - small, small, small * r) if eps >= 0 else (small, 1.0 - small, small * r)

    def inverse(self, p, q):
        p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
        return (p - q) / (2.0 * np.minimum(p, q))

    def log_slope(self, eps):
        """``-2 sign(eps) / (1 + |eps|)``.

        From ``s' = 1 / (2 (1 + |eps|)^2)``.
        """
        eps = np.asarray(eps, dtype=float)
        return -2.0 * np.sign(eps) / (1.0 + np.abs(eps))


class LogisticSigmoid(Sigmoid):
    """``s(eps) = 1/(1 + e^{-eps})`` of Examples 2 and 3.

    Inverse (ERRATA.md 1): ``eps = ln(p / q) = ln((y - lower)/(upper - y))``.
    ``ds = s (1 - s)``, so ``(dPhi/deps)^-1 = 4 cosh^2(eps/2)/width``
    (ERRATA.md 4).
    """

    name = "logistic"

    def s(self, eps):
        return expit(np.asarray(eps, dtype=float))

    def sc(self, eps):
        return expit(-np.asarray(eps, dtype=float))

    def ds(self, eps):
        eps = np.asarray(eps, dtype=float)
        return expit(eps) * expit(-eps)

    def jet(self, eps):
        s, sc = expit(eps), expit(-eps)
        return s, sc, s * sc

    def scalar_jet(self, eps):
        e = math.exp(-abs(eps)) if abs(eps) < 745.0 else 0.0
        small, big = e / (1.0 + e), 1.0 / (1.0 + e)
        s, sc = (big, small) if eps >= 0 else (small, big)
        return s, sc, s * sc

    def inverse(self, p, q):
        return np.log(p) - np.log(q)

    def log_slope(self, eps):
        """``1 - 2 s(eps) = sc(eps) - s(eps)``, from ``s' = s (1 - s)``."""
        return self.sc(eps) - self.s(eps)


class ExponentialSigmoid(Sigmoid):
    """Example 4: ``s = e^{eps}/2`` for ``eps < 0``, ``1 - e^{-eps}/2`` for ``eps >= 0``.

    C1 at 0 (both one-sided slopes are 1/2).  Inverse (ERRATA.md 2, branch at
    the midpoint ``s = 1/2``): ``eps = ln(2 p)`` if ``p < 1/2``, else
    ``eps = -ln(2 q)``.
    """

    name = "exponential"

    def s(self, eps):
        eps = np.asarray(eps, dtype=float)
        half = 0.5 * np.exp(-np.abs(eps))
        return np.where(eps >= 0, 1.0 - half, half)

    def sc(self, eps):
        return self.s(-np.asarray(eps, dtype=float))

    def ds(self, eps):
        return 0.5 * np.exp(-np.abs(np.asarray(eps, dtype=float)))

    def scalar_jet(self, eps):
        half = 0.5 * math.exp(-abs(eps)) if abs(eps) < 745.0 else 0.0
        return (1.0 - half, half, half) if eps >= 0 else (half, 1.0 - half, half)

    def inverse(self, p, q):
        p, q = np.asarray(p, dtype=float), np.asarray(q, dtype=float)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(p < q, np.log(2.0 * p), -np.log(2.0 * q))

    def log_slope(self, eps):
        """``-sign(eps)``, from ``s' = e^{-|eps|} / 2``."""
        return -np.sign(np.asarray(eps, dtype=float))


SIGMOIDS = {
    "rational": RationalSigmoid,
    "logistic": LogisticSigmoid,
    "exponential": ExponentialSigmoid,
}

#: Grid on which a sigmoid is checked when a transform is built.
_CHECK_EPS = np.concatenate([-np.logspace(6, -3, 200), [0.0], np.logspace(-3, 6, 200)])


def _check_sigmoid(sig):
    s = np.asarray(sig.s(_CHECK_EPS), dtype=float)
    ds = np.asarray(sig.ds(_CHECK_EPS), dtype=float)
    at = _CHECK_EPS.tolist()  # Python floats: readable messages
    if s.shape != _CHECK_EPS.shape or ds.shape != _CHECK_EPS.shape:
        raise ValueError(
            f"sigmoid {sig!r} must be vectorized: s(eps) and ds(eps) of an array of "
            f"shape {_CHECK_EPS.shape} returned shapes {s.shape} and {ds.shape}"
        )
    outside = ~((s >= 0) & (s <= 1))
    if np.any(outside):
        k = int(np.argmax(outside))
        raise ValueError(f"sigmoid {sig!r} must map into (0, 1): s({at[k]!r}) = {float(s[k])!r}")
    falls = np.flatnonzero(np.diff(s) < 0)
    flat = np.flatnonzero(~(ds > 0) & (np.abs(_CHECK_EPS) < 30))
    if falls.size or flat.size:
        k = falls[0] if falls.size else flat[0]
        raise ValueError(
            f"sigmoid {sig!r} is not increasing: s({at[k]!r}) = {float(s[k])!r}, "
            f"s({at[k + 1]!r}) = {float(s[k + 1])!r}, ds({at[k]!r}) = {float(ds[k])!r}"
        )
    if not (s[0] < 1e-3 and s[-1] > 1 - 1e-3):
        raise ValueError(
            f"sigmoid {sig!r} must tend to 0 and 1: s(-1e6) = {float(s[0])!r}, "
            f"s(1e6) = {float(s[-1])!r}"
        )


def as_sigmoid(sigmoid):
    """Return a checked :class:`Sigmoid` for a name or a sigmoid object."""
    if isinstance(sigmoid, str):
        try:
            return SIGMOIDS[sigmoid]()
        except KeyError:
            raise ValueError(
                f"unknown sigmoid {sigmoid!r}; use one of {sorted(SIGMOIDS)} or a Sigmoid object"
            ) from None
    if isinstance(sigmoid, type) and issubclass(sigmoid, Sigmoid):
        sigmoid = sigmoid()
    if not isinstance(sigmoid, Sigmoid):
        raise TypeError(
            f"sigmoid must be a name in {sorted(SIGMOIDS)} or a ctrlbounds.Sigmoid "
            f"instance, got {sigmoid!r}"
        )
    _check_sigmoid(sigmoid)
    return sigmoid
