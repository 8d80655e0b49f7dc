"""Checks that a bound is what the corridor (2_20) needs.

The paper asks for bounds that are bounded "together with their first time
derivatives", and the simulator integrates ``dPhi/dt`` built from
``Bound.derivative`` (eq. (2_3)).  :func:`check_bound` refuses, on a grid of
check times, a bound that

1. is not finite;
2. jumps (continuity, found by bisection between check times, so a jump
   between two check times is found too);
3. has a declared derivative that disagrees with its values (compared with
   the central difference away from the declared kinks).

A kink (continuous, not C1) is allowed where the bound declares it in
``breakpoints``; anywhere else a kink is caught only if a check time falls
within a difference step of it.

:func:`check_derivative` is the third check alone: :class:`~ctrlbounds.Corridor`
runs it on the user's derivatives when it is built and on every run's
output times.
"""

from __future__ import annotations

import numpy as np

from .bounds import FD_STEP, central_difference, nearest_kink

__all__ = ["check_bound", "check_derivative", "DERIVATIVE_RTOL"]

_EPS = np.finfo(float).eps

#: Tolerance of the derivative check relative to the largest slope of the
#: channel on the check times; covers the central difference's truncation
#: error ``(h w)**2 / 6`` for oscillations up to ``w ~ 80 / max(1, |t|)``.
DERIVATIVE_RTOL = 1e-4

#: Rounding of the central difference, ``ROUNDING_ULPS * eps * |g| / h``.
ROUNDING_ULPS = 8

#: A change smaller than this many ulps of the channel's scale is rounding.
NOISE_ULPS = 64

#: Bisection levels: screening on every check interval, then locating.
_SCREEN_LEVELS, _LOCATE_LEVELS = 4, 60


def check_bound(bound, times, *, name, derivative_name=None, fix=""):
    """Refuse a bound that is not finite, jumps or has a wrong slope.

    Parameters
    ----------
    bound : Bound
        The bound to check.
    times : ndarray, shape (M,)
        Finite check times (see
        :func:`~ctrlbounds.corridors.corridor.as_check_times`).
    name : str
        How the messages call the bound.
    derivative_name : str, optional
        How they call its declared derivative; without it the derivative
        is only checked to be finite (a central difference needs no check
        against itself).
    fix : str
        What the derivative message suggests.

    Raises
    ------
    ValueError
        Naming the channel, the time and the values: where the bound (or
        its derivative) is not finite; where its value jumps, with the
        jump; where its derivative and the central difference of its
        values differ by more than ``DERIVATIVE_RTOL`` times the channel's
        largest slope plus the difference's rounding error, away from the
        declared kinks.

    Examples
    --------
    >>> import numpy as np
    >>> from ctrlbounds.corridors.bounds import FunctionBound
    >>> step = FunctionBound(lambda t: np.where(t < 1.0, 0.0, 1.0))
    >>> check_bound(step, np.linspace(0, 2, 11), name="r")
    Traceback (most recent call last):
    ...
    ValueError: r jumps in channel 0 at t=1.0: by 1 (from 0 to 1); r must be continuous ...
    """
    times = np.unique(times)
    kinks = _kinks_near(bound, times)
    grid = np.union1d(times, kinks[(kinks > times[0]) & (kinks < times[-1])])
    values = bound.value(grid)
    _check_finite(values, grid, name)
    scale = _channel_scale(values)
    _check_continuous(bound, grid, values, scale, name, kinks)
    _check_derivative(bound, times, kinks, scale, name, derivative_name, fix)


def check_derivative(bound, times, *, name, derivative_name, fix=""):
    """Refuse a declared derivative that disagrees with the values.

    The derivative check of :func:`check_bound` alone (no continuity
    check): the bound's derivative must be finite and agree with the
    central difference of its values on `times`, away from its declared
    kinks, to ``DERIVATIVE_RTOL`` of the channel's largest slope plus the
    difference's rounding.

    Parameters
    ----------
    bound : Bound
        The bound to check.
    times : ndarray, shape (M,)
        Finite check times.
    name, derivative_name : str
        How the messages call the bound and its derivative.
    fix : str
        What the message suggests.

    Raises
    ------
    ValueError
        As :func:`check_bound`'s derivative check.

    Examples
    --------
    >>> import numpy as np
    >>> from ctrlbounds.corridors.bounds import FunctionBound
    >>> g = FunctionBound(np.sin, lambda t: 1.01 * np.cos(t))
    >>> check_derivative(g, np.linspace(0, 1, 3), name="g", derivative_name="dg")
    Traceback (most recent call last):
    ...
    ValueError: dg disagrees with g in channel 0 at t=0.0: dg = 1.01 but the central ...
    """
    times = np.unique(times)
    kinks = _kinks_near(bound, times)
    scale = _channel_scale(bound.value(times))
    _check_derivative(bound, times, kinks, scale, name, derivative_name, fix)


def _kinks_near(bound, times):
    """The bound's kinks in and a few difference steps around ``[times[0], times[-1]]``."""
    margin = 4.0 * FD_STEP * max(1.0, float(np.max(np.abs(times))))
    return np.asarray(bound.breakpoints(times[0] - margin, times[-1] + margin))


def _channel_scale(values):
    """``max |g_i|`` over the times, per channel (1 for a channel that is zero)."""
    scale = np.max(np.abs(values), axis=1)
    return np.where(scale > 0, scale, 1.0)


def _check_finite(values, times, name):
    bad = ~np.isfinite(values)
    if np.any(bad):
        i, j = np.argwhere(bad)[0]
        raise ValueError(f"{name} is not finite in channel {i} at t={float(times[j])!r}: "
                         f"{float(values[i, j])!r}")


def _change(va, vb, scale):
    """Largest change over the channels, relative to each channel's scale."""
    return np.max(np.abs(vb - va) / scale[:, np.newaxis], axis=0)


def _bisect(value, a, b, va, vb, scale):
    """Keep the half of each ``[a, b]`` over which the bound changes most."""
    m = 0.5 * (a + b)
    vm = value(m)
    left, right = _change(va, vm, scale), _change(vm, vb, scale)
    keep_left = left >= right
    a, va = np.where(keep_left, a, m), np.where(keep_left, va, vm)
    b, vb = np.where(keep_left, m, b), np.where(keep_left, vm, vb)
    return a, b, va, vb, np.where(keep_left, left, right)


def _check_continuous(bound, grid, on_grid, scale, name, kinks):
    """Find a jump between consecutive grid times by bisection.

    On each interval the half with the larger change is kept.  A C1 (or
    kinked) function's change halves with every halving; a jump's stays.
    Four levels screen all intervals (a jump larger than about a quarter of
    the change over the interval shrinks by less than 4x); the suspects are
    bisected down to a few ulps of ``t`` and are a jump if their change is
    above rounding and no longer shrinks.
    """
    if grid.size < 2:
        return
    value = bound.value
    a, b, va, vb = grid[:-1], grid[1:], on_grid[:, :-1], on_grid[:, 1:]
    start = _change(va, vb, scale)
    for _ in range(_SCREEN_LEVELS):
        a, b, va, vb, change = _bisect(value, a, b, va, vb, scale)
    noise = NOISE_ULPS * _EPS
    suspect = change > 0.25 * start + noise
    if not np.any(suspect):
        return
    a, b, va, vb = a[suspect], b[suspect], va[:, suspect], vb[:, suspect]
    history = np.tile(change[suspect], (4, 1))
    levels = np.zeros(a.size, dtype=int)
    for _ in range(_LOCATE_LEVELS):
        active = b - a > 64.0 * np.spacing(np.maximum(np.abs(a), np.abs(b)))
        if not np.any(active):
            break
        na, nb, nva, nvb, nchange = _bisect(value, a[active], b[active], va[:, active],
                                            vb[:, active], scale)
        a[active], b[active], va[:, active], vb[:, active] = na, nb, nva, nvb
        history[:, active] = np.vstack((history[1:, active], nchange))
        levels += active
    jump = (levels >= 3) & (history[-1] > noise) & (history[-1] > 0.5 * history[0])
    if np.any(jump):
        k = int(np.argmax(jump))
        _raise_jump(name, a[k], b[k], va[:, k], vb[:, k], scale, grid, kinks)


def _raise_jump(name, a, b, va, vb, scale, grid, kinks):
    i = int(np.argmax(np.abs(vb - va) / scale))
    marks = np.union1d(grid, kinks)
    marks = marks[(marks >= a) & (marks <= b)]
    where = f"t={float(marks[0])!r}" if marks.size else f"t={0.5 * (a + b):.12g}"
    kink = " (a declared kink)" if marks.size and np.any(kinks == marks[0]) else ""
    raise ValueError(
        f"{name} jumps in channel {i} at {where}{kink}: by {float(vb[i] - va[i]):.12g} "
        f"(from {float(va[i]):.12g} to {float(vb[i]):.12g}); {name} must be continuous (a kink, "
        f"where only the slope changes, is allowed where declared)"
    )


def _check_derivative(bound, times, kinks, scale, name, derivative_name, fix):
    """Check ``derivative`` is finite; compare a declared one with the central difference."""
    slope = bound.derivative(times)
    bad = ~np.isfinite(slope)
    if np.any(bad):
        i, k = np.argwhere(bad)[0]
        what = f"the derivative of {name}" if derivative_name is None else derivative_name
        raise ValueError(f"{what} is not finite in channel {i} at "
                         f"t={float(times[k])!r}: {float(slope[i, k])!r}")
    if derivative_name is None:
        return
    h = FD_STEP * np.maximum(1.0, np.abs(times))
    if kinks.size:  # the central difference there would straddle a kink
        away = np.abs(times - nearest_kink(kinks, times)) > 2.0 * h
        times, h, slope = times[away], h[away], slope[:, away]
    if times.size == 0:
        return
    fd = central_difference(bound.value, times)
    tol = (DERIVATIVE_RTOL * np.max(np.abs(fd), axis=1, keepdims=True)
           + ROUNDING_ULPS * _EPS * scale[:, np.newaxis] / h)
    bad = np.abs(slope - fd) > tol
    if np.any(bad):
        i, k = np.argwhere(bad)[0]
        raise ValueError(
            f"{derivative_name} disagrees with {name} in channel {i} at t={float(times[k])!r}: "
            f"{derivative_name} = {float(slope[i, k])!r} but the central difference of {name} "
            f"is {float(fd[i, k])!r} (tolerance {float(tol[i, k]):.2g}); {fix}"
        )
