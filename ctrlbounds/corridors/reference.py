"""Corridors around a reference signal: ``r(t) - below(t) < y < r(t) + above(t)``.

:func:`reference_corridor` is the corridor (2_20) with ``g_low = r - below``
and ``g_up = r + above``: the output tracks a reference with a tolerance that
may vary in time, as a servo specification.  The reference may be a
callable, a :class:`~ctrlbounds.corridors.bounds.Bound`, or samples
``(times, values)`` (python-control's way of giving a signal), interpolated
piecewise linearly with kinks at the sample times.
"""

from __future__ import annotations

import numbers

import numpy as np

from .bounds import Bound, FunctionBound, Interpolated, as_bound
from .checks import check_bound
from .corridor import Corridor, as_check_times

__all__ = ["reference_corridor"]

_FIX_CALLABLE = ("correct dreference, declare a kink there in kinks=, or omit dreference to "
                 "use the central difference of reference")
_FIX_BOUND = ("correct the Bound's derivative, or report the kink in its breakpoints() "
              "(e.g. build it with cb.piecewise(..., kinks=True))")


def reference_corridor(reference, below, above=None, *, dreference=None, kinks=None,
                       check_times=None):
    """Corridor ``r - below < y < r + above`` around a reference.

    The corridor (2_20) with ``g_low = r - below`` and ``g_up = r + above``;
    its derivatives are ``dr/dt -/+`` those of the margins, and its
    :meth:`~Corridor.breakpoints` are the kinks of ``r`` and the margins.

    Parameters
    ----------
    reference : callable, Bound, number or (times, values)
        The reference ``r(t)``, a number or a ``(v,)`` vector per time:

        - a callable ``r(t)``, vectorized or not (if calling it on an array
          fails or returns the wrong shape, it is called once per time);
          its derivative is `dreference` or else the central difference of
          :class:`~ctrlbounds.corridors.bounds.FunctionBound`;
        - a :class:`~ctrlbounds.corridors.bounds.Bound`, with its own
          derivative and breakpoints (e.g. ``cb.sinusoid(1, 2) + 1e3``);
        - a pair ``(times, values)`` of arrays, ``values`` of shape ``(K,)``
          or ``(v, K)``: interpolated piecewise linearly, end values held
          outside ``[times[0], times[-1]]``; the derivative is the slope of
          the segment (right-hand slope at a sample time) and the kinks are
          the sample times where the slope changes;
        - a number: a constant reference.
    below, above : number, vector, callable or Bound
        Distances from the reference down to the lower bound and up to the
        upper bound; they may vary in time and have ``v`` channels.
        `above` defaults to `below`.  Only ``below + above > 0`` is needed:
        a negative `below` puts the whole corridor above the reference.  A
        callable margin with kinks is given as ``cb.FunctionBound(f,
        kinks=[...])``.
    dreference : callable, optional
        Exact derivative of a callable `reference`, same conventions.
    kinks : sequence of float, optional
        Instants where a callable `reference` is continuous but not C1;
        the derivative there is one-sided and they are breakpoints.
    check_times : array_like, optional
        Non-empty, finite 1-D array of times of the checks (default
        ``linspace(0, 50, 5001)``).

    Returns
    -------
    Corridor

    Raises
    ------
    TypeError
        If `reference` is none of the forms above, a margin is not a
        number, vector, callable or Bound, or `kinks` is not a sequence.
    ValueError
        Naming the argument, the channel and the time: if `dreference` or
        `kinks` is given with a reference that is not a callable; the
        channel counts differ; the samples are malformed; `check_times` is
        empty, not 1-D or not finite; on the check times the reference or
        a margin is not finite, jumps (also at a declared kink), or has a
        derivative that disagrees with the central difference of its
        values (relative tolerance ``1e-4`` of the largest slope plus the
        rounding of the difference, ``8 eps |r| / h``), away from the
        kinks; or the corridor is empty or too narrow for double precision
        (:meth:`Corridor.check`).

    Examples
    --------
    Track a ramp that stops at ``t = 2``, within 0.1 below and 0.3 above:

    >>> import numpy as np, ctrlbounds as cb
    >>> corridor = cb.reference_corridor(([0.0, 2.0, 10.0], [0.0, 1.0, 1.0]), 0.1, 0.3)
    >>> corridor.lower(1.0), corridor.upper(1.0), corridor.dupper(1.0)
    (array([0.4]), array([0.8]), array([0.5]))
    >>> corridor.breakpoints(0.0, 20.0)
    array([2.])

    A callable reference far from zero, with its kink declared:

    >>> r = lambda t: 1e3 + np.minimum(t, 5.0)
    >>> corridor = cb.reference_corridor(r, 0.5, kinks=[5.0], dreference=lambda t: 1.0 * (t < 5))
    >>> corridor.width(7.0), corridor.breakpoints(0.0, 10.0)
    (array([1.]), array([5.]))
    """
    times = as_check_times(check_times)
    ref, declared, fix = _reference_bound(reference, dreference, kinks)
    lower = as_bound(below, name="below")
    upper = lower if above is None else as_bound(above, name="above")
    _check_channels(ref, lower, upper)
    check_bound(ref, times, name="reference", derivative_name=declared, fix=fix)
    margins = {"below": (below, lower)} if above is None else {
        "below": (below, lower), "above": (above, upper)}
    for name, (given, margin) in margins.items():
        declared = f"the derivative of {name}" if isinstance(given, Bound) else None
        check_bound(margin, times, name=name, derivative_name=declared, fix=_FIX_BOUND)
    return Corridor(ref - lower, ref + upper, check_times=check_times)  # the same times


def _reference_bound(reference, dreference, kinks):
    """The reference as a Bound, the name of its declared derivative (None if not) and the fix."""
    if callable(reference) and not isinstance(reference, Bound):
        bound = FunctionBound(reference, dreference, name="reference", kinks=kinks)
        return bound, (None if dreference is None else "dreference"), _FIX_CALLABLE
    for option, value in (("dreference", dreference), ("kinks", kinks)):
        if value is not None:
            raise ValueError(
                f"{option} is only for a callable reference, got a "
                f"{type(reference).__name__}: a Bound carries its derivative and breakpoints, "
                "and (times, values) samples have their slopes and kinks"
            )
    if isinstance(reference, Bound):
        return reference, "reference.derivative", _FIX_BOUND
    if isinstance(reference, (list, tuple)):
        if len(reference) != 2 or any(callable(part) for part in reference):
            raise TypeError(
                "a sequence reference must be a pair (times, values) of arrays, got "
                f"{type(reference).__name__} of {len(reference)} entries; for several channels "
                "give values of shape (v, K), or one callable returning a (v,) vector"
            )
        return Interpolated(*reference, name="reference"), None, ""
    if isinstance(reference, numbers.Real) and not isinstance(reference, bool):
        return as_bound(reference, name="reference"), None, ""
    raise TypeError(
        "reference must be a callable r(t), a Bound, a number or a pair (times, values), "
        f"got {reference!r}"
    )


def _check_channels(ref, below, above):
    sizes = {"reference": ref.size, "below": below.size, "above": above.size}
    counts = set(sizes.values()) - {1}
    if len(counts) > 1:
        listed = ", ".join(f"{name} has {size}" for name, size in sizes.items())
        raise ValueError(
            f"channel counts differ: {listed}; give them the same number of channels "
            "(or one, broadcast to all)"
        )
