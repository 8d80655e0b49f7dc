"""From a bound on eps or a theta box to the certified sub-corridor of Theorem 1.

Theorem 1: if ``|eps_i(t)| <= N_i`` then
``y_i(t) in [Phi_i(-N_i, t), Phi_i(N_i, t)]`` (the set ``Y_alpha``), strictly
inside the corridor.  A theta box ``theta_i <= theta_max_i`` is such a
bound with a time-varying ``N_i(t)``: ``theta_i = 1/deps_i(eps_i, t)`` grows
with ``|eps_i|`` (for all of the paper's sigmoids its minimum is at
``eps = 0``), so ``theta_i <= theta_max_i`` iff
``-N_i^-(t) <= eps_i <= N_i^+(t)``.  For the logistic transform
``1/deps_i = 4 cosh^2(eps_i/2) / (upper_i - lower_i)`` (ERRATA.md 4) and
``N_i^+ = N_i^- = 2 arccosh(sqrt(theta_max_i (upper_i - lower_i) / 4))``.

Only ``phi.phi`` and ``phi.deps`` of the transform are used (any
:class:`~ctrlbounds.transforms.Transform`); ``N(t)`` is found by a
vectorized bisection on each side of ``eps = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .._validation import as_time_grid, frozen_array


__all__ = ["SubCorridor", "ThetaBounds", "sub_corridor", "theta_bounds"]

#: Largest |eps| searched (the transforms are exact and warning-free up to 700).
EPS_CAP = 700.0


@dataclass(frozen=True, eq=False)
class SubCorridor:
    """Certified sub-corridor ``Phi(-N^-, t) <= y <= Phi(N^+, t)``.

    On a time grid (frozen).

    Attributes
    ----------
    t : (M,) ndarray
    lower, upper : (v, M) ndarray
        ``Phi_i(-N_i^-(t), t)`` and ``Phi_i(N_i^+(t), t)``.  NaN exactly
        where ``covered`` is False (documented, never silent).
    n_lower, n_upper : (v, M) ndarray
        ``N^-`` and ``N^+`` (>= 0); NaN where not covered.
    covered : (v, M) bool ndarray
        False where the theta box does not contain ``theta(eps=0, t)``:
        there the box certifies nothing at that time.
    theta_max : (v,) ndarray or None
        The box's upper corner (None if built from ``n``).

    Examples
    --------
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0))
    >>> sub = cb.lmi.sub_corridor(phi, [0.0, 1.0], theta_max=4.0)
    >>> sub.lower, sub.upper                     # Phi(-+N): N = 2 arccosh(sqrt(2))
    (array([[-0.70710678, -0.70710678]]), array([[0.70710678, 0.70710678]]))
    >>> sub.all_covered, sub.min_n()
    (True, array([1.76274717]))
    """

    t: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    n_lower: np.ndarray
    n_upper: np.ndarray
    covered: np.ndarray
    theta_max: Optional[np.ndarray] = None

    def __post_init__(self):
        for name in ("t", "lower", "upper", "n_lower", "n_upper", "covered", "theta_max"):
            object.__setattr__(self, name, frozen_array(getattr(self, name), dtype=None))

    @property
    def all_covered(self):
        """True if every channel is covered at every time of the grid."""
        return bool(np.all(self.covered))

    def min_n(self):
        """``min_t min(N^-, N^+)`` per channel, ``(v,)``; NaN for a channel never covered."""
        both = np.fmin(self.n_lower, self.n_upper)
        out = np.full(both.shape[0], np.nan)
        for i in range(both.shape[0]):
            if np.any(self.covered[i]):
                out[i] = np.min(both[i][self.covered[i]])
        return out


@dataclass(frozen=True, eq=False)
class ThetaBounds:
    """Range of ``theta(eps, t) = 1/deps(eps, t)`` on a time grid.

    Frozen; ``theta`` is taken at ``eps = 0`` (or, for :attr:`need`, on the
    edges ``eps_i = +-n_i`` of a strip, see :func:`theta_bounds`).

    Attributes
    ----------
    floor : (v,) ndarray
        ``min_t theta_i(0, t)``: the lower corner ``theta_min`` of a box.
    need : (v,) ndarray
        ``max_t theta_i(0, t)``: a box must reach it to cover ``eps = 0``
        at every time (for the logistic transform, ``4 / min_t width``);
        with ``n``, ``max_t max(theta_i(n_i, t), theta_i(-n_i, t))``: to
        cover the strip ``|eps_i| <= n_i`` at every time.

    Examples
    --------
    For the logistic transform ``theta(0, t) = 4 / width(t)``:

    >>> phi = cb.eps_transform(cb.reference_corridor(0.0, cb.funnel(2.0, 0.5, 1.0)))
    >>> bounds = cb.lmi.theta_bounds(phi, np.linspace(0.0, 10.0, 101))
    >>> bounds.floor, bounds.need                # widths 4 at t = 0, 1.000136 at t = 10
    (array([1.]), array([3.99945528]))
    """

    floor: np.ndarray
    need: np.ndarray

    def __post_init__(self):
        for name in ("floor", "need"):
            object.__setattr__(self, name, frozen_array(np.asarray(getattr(self, name), float), dtype=None))


def _theta(phi, eps, t):
    with np.errstate(divide="ignore", over="ignore"):
        d = np.asarray(phi.deps(eps, t), dtype=float)
        return np.where(d > 0, 1.0 / np.where(d > 0, d, 1.0), np.inf)


def theta_bounds(phi, t, *, n=None):
    """Bounds of ``theta = 1/deps`` over times (eps = 0, or a strip).

    Per channel.  ``theta_i = 1/deps_i`` grows with ``|eps_i|`` for the
    paper's sigmoids (module docstring), so over the strip ``|eps_i| <= n_i``
    its minimum is at ``eps = 0`` and its maximum on the edges ``+-n_i``.

    Parameters
    ----------
    phi : Transform
        E.g. ``cb.eps_transform(corridor, sigmoid="logistic")``.
    t : (M,) array_like
        Time grid.
    n : float or (v,) array_like, optional
        Half-widths of a strip ``|eps_i| <= n_i`` (default 0: ``eps = 0``).
        With ``n = |eps(0)|`` the box ``[floor, need]`` contains the initial
        state's theta, ``theta(eps(0), 0)``, which the box of ``eps = 0``
        need not (``docs/design.md``: Example 6's certificate).

    Returns
    -------
    ThetaBounds

    Examples
    --------
    For the logistic transform ``theta(0, t) = 4 / width(t)``:

    >>> phi = cb.eps_transform(cb.reference_corridor(0.0, cb.funnel(2.0, 0.5, 1.0)))
    >>> bounds = cb.lmi.theta_bounds(phi, np.linspace(0.0, 10.0, 101))
    >>> bounds.floor, bounds.need                # widths 4 at t = 0, 1.000136 at t = 10
    (array([1.]), array([3.99945528]))

    and on the strip ``|eps| <= 2``, ``theta(2, t) = theta(0, t) cosh(1)^2``:

    >>> strip = cb.lmi.theta_bounds(phi, np.linspace(0.0, 10.0, 101), n=2.0)
    >>> bool(np.isclose(strip.need[0], bounds.need[0] * np.cosh(1.0) ** 2))
    True
    """
    t = as_time_grid("t", t)
    zero = np.zeros((phi.v, t.size))
    th0 = _theta(phi, zero, t)
    if n is None:
        top = th0
    else:
        arr = np.asarray(n, dtype=float)
        arr = np.full(phi.v, float(arr)) if arr.ndim == 0 else arr
        if arr.shape != (phi.v,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
            raise ValueError(f"n must be a finite number >= 0 or a ({phi.v},) vector of them, "
                             f"got n={n!r}")
        edge = zero + arr[:, None]
        top = np.maximum(_theta(phi, edge, t), _theta(phi, -edge, t))
    if not (np.all(np.isfinite(th0)) and np.all(np.isfinite(top))):
        raise ValueError("phi.deps(eps, t) must be finite and > 0 on the grid (at eps = 0 and "
                         "on the strip's edges)")
    return ThetaBounds(th0.min(axis=1), top.max(axis=1))


def _side(phi, theta_max, t, sign, iterations):
    v, M = phi.v, t.size
    target = theta_max[:, None] * np.ones((1, M))
    hi = np.ones((v, M))
    for _ in range(12):  # expand to 2^12 > EPS_CAP
        short = (_theta(phi, sign * hi, t) < target) & (hi < EPS_CAP)
        if not np.any(short):
            break
        hi = np.where(short, np.minimum(2 * hi, EPS_CAP), hi)
    lo = np.zeros((v, M))
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        below = _theta(phi, sign * mid, t) <= target
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return lo


def sub_corridor(phi, t, *, theta_max=None, n=None, theta_min=None, iterations=60):
    """Sub-corridor ``Y_alpha`` of Theorem 1 from ``N`` or a theta box.

    Parameters
    ----------
    phi : Transform
        The coordinate change (2_2); only ``phi.phi`` and ``phi.deps`` are used.
    t : (M,) array_like
        Time grid.
    theta_max : float or (v,) array_like, optional
        Upper corner of a certified theta box
        (:attr:`CertifiedRegion.theta_max`).
    n : float or (v,) array_like, optional
        A bound ``|eps_i| <= N_i`` instead (e.g. from
        :func:`~ctrlbounds.lmi.theorem2_eps_bound`).  Give exactly one of
        `theta_max` and `n`.
    theta_min : float or (v,) array_like, optional
        Lower corner of the box: times where ``theta(0, t) < theta_min``
        are not covered.
    iterations : int, optional
        Bisection steps (default 60).

    Returns
    -------
    SubCorridor

    Examples
    --------
    >>> import numpy as np, ctrlbounds as cb
    >>> from ctrlbounds.lmi import sub_corridor
    >>> phi = cb.eps_transform(cb.Corridor(-1.0, 1.0), sigmoid="logistic")
    >>> sc = sub_corridor(phi, [0.0, 1.0], theta_max=2.0 * np.cosh(1.0) ** 2)
    >>> np.round(sc.n_upper, 6).tolist()                    # width 2: N = 2
    [[2.0, 2.0]]
    """
    t = as_time_grid("t", t)
    v = phi.v
    if (theta_max is None) == (n is None):
        raise ValueError("give exactly one of theta_max and n")

    def channels(name, value):
        arr = np.asarray(value, dtype=float)
        if arr.ndim == 0:
            arr = np.full(v, float(arr))
        if arr.shape != (v,) or not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be a finite number or ({v},) vector, got {value!r}")
        return arr

    if n is not None:
        n = channels("n", n)
        if np.any(n < 0):
            raise ValueError(f"n must be >= 0, got n={n.tolist()!r}")
        N = np.repeat(n[:, None], t.size, axis=1)
        lower = phi.phi(-N, t)
        upper = phi.phi(N, t)
        covered = np.ones((v, t.size), dtype=bool)
        return SubCorridor(t, lower, upper, N, N, covered, None)
    theta_max = channels("theta_max", theta_max)
    if np.any(theta_max <= 0):
        raise ValueError(f"theta_max must be > 0, got theta_max={theta_max.tolist()!r}")
    th0 = _theta(phi, np.zeros((v, t.size)), t)
    covered = th0 <= theta_max[:, None]
    if theta_min is not None:
        covered &= th0 >= channels("theta_min", theta_min)[:, None] * (1 - 1e-12)
    n_up = _side(phi, theta_max, t, 1.0, int(iterations))
    n_lo = _side(phi, theta_max, t, -1.0, int(iterations))
    n_up = np.where(covered, n_up, np.nan)
    n_lo = np.where(covered, n_lo, np.nan)
    safe_up = np.where(covered, n_up, 0.0)
    safe_lo = np.where(covered, n_lo, 0.0)
    upper = np.where(covered, phi.phi(safe_up, t), np.nan)
    lower = np.where(covered, phi.phi(-safe_lo, t), np.nan)
    return SubCorridor(t, lower, upper, n_lo, n_up, covered, theta_max)
