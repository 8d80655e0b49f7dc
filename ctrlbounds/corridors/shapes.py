"""The corridor shapes of the paper, with exact derivatives.

Bound shapes (each a :class:`~ctrlbounds.corridors.bounds.Bound`):

- :func:`exp_decay` ``a e^{-k t} + c`` and the funnel (2_9)
  ``g(t) = (g0 - g_inf) e^{-k t} + g_inf`` (:func:`funnel`);
- :func:`sinusoid` ``a sin(w t) + c`` (or cos), e.g. (2_11)
  ``g(t) = g0 sin(k t) + g0 + g_inf``;
- :func:`piecewise` for piecewise bounds, C1 (Example 7) or with declared
  kinks.

Corridor builders (each returns a :class:`~ctrlbounds.corridors.corridor.Corridor`):

- :func:`scaled_corridor` ``r_low g(t) < y < r_up g(t)`` from one function g
  (Examples 1, 2), turned around where ``g(t) < 0``;
- :func:`initial_margin` adds ``+/- g6 e^{-k0 t}`` to any corridor (5_12);
- :func:`corridor_5_11` the two-channel corridor of Example 6, (5_11);
- :func:`~ctrlbounds.corridors.reference.reference_corridor` (in its own
  module) a corridor around a reference signal.
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import as_finite_scalar, as_positive
from .bounds import Bound, Piecewise, SignSwitched, as_bound
from .corridor import Corridor, as_check_times

__all__ = [
    "exp_decay",
    "funnel",
    "sinusoid",
    "piecewise",
    "scaled_corridor",
    "initial_margin",
    "corridor_5_11",
]


class _ExpDecay(Bound):
    def __init__(self, amplitude, rate, offset):
        self.a, self.k, self.c = amplitude, rate, offset

    def declared_parts(self):
        return ()

    def value(self, t):
        t = np.asarray(t, dtype=float)
        return (self.a * np.exp(-self.k * t) + self.c)[np.newaxis]

    def derivative(self, t):
        return self.jet(t)[1]

    def jet(self, t):
        if isinstance(t, float):  # the simulator's hot path
            e = math.exp(-self.k * t)
            return np.array([self.a * e + self.c]), np.array([-self.k * self.a * e])
        e = np.exp(-self.k * np.asarray(t, dtype=float))[np.newaxis]
        return self.a * e + self.c, -self.k * self.a * e

    def compile(self):
        a, k, c, exp = self.a, self.k, self.c, math.exp

        def jet(t):
            e = exp(-k * t)
            return (a * e + c,), (-k * a * e,)

        return jet

    def slope_bound(self, t0, t1):
        # |g'| = |k a| e^(-k t) is monotone in t: the larger of its two ends
        ends = np.maximum(np.exp(-self.k * np.asarray(t0, dtype=float)),
                          np.exp(-self.k * np.asarray(t1, dtype=float)))
        return (abs(self.k * self.a) * ends)[np.newaxis]

    def __repr__(self):
        return f"exp_decay({self.a!r}, {self.k!r}, {self.c!r})"


class _Sinusoid(Bound):
    def __init__(self, amplitude, frequency, offset, cos):
        self.a, self.w, self.c, self.cos = amplitude, frequency, offset, cos

    def declared_parts(self):
        return ()

    def slope_bound(self, t0, t1):
        return np.full((1, np.size(t0)), abs(self.a * self.w))  # |a w|, everywhere

    def value(self, t):
        t = np.asarray(t, dtype=float)
        wave = np.cos(self.w * t) if self.cos else np.sin(self.w * t)
        return (self.a * wave + self.c)[np.newaxis]

    def derivative(self, t):
        return self.jet(t)[1]

    def jet(self, t):
        scalar = isinstance(t, float)  # the simulator's hot path
        if scalar:
            sin, cos = math.sin(self.w * t), math.cos(self.w * t)
        else:
            wt = self.w * np.asarray(t, dtype=float)[np.newaxis]
            sin, cos = np.sin(wt), np.cos(wt)
        wave, slope = (cos, -sin) if self.cos else (sin, cos)
        value, deriv = self.a * wave + self.c, self.a * self.w * slope
        return (np.array([value]), np.array([deriv])) if scalar else (value, deriv)

    def compile(self):
        a, w, c, use_cos, sin, cos = self.a, self.w, self.c, self.cos, math.sin, math.cos

        def jet(t):
            sn, cs = sin(w * t), cos(w * t)
            wave, slope = (cs, -sn) if use_cos else (sn, cs)
            return (a * wave + c,), (a * w * slope,)

        return jet

    def __repr__(self):
        kind = "cos" if self.cos else "sin"
        return f"sinusoid({self.a!r}, {self.w!r}, {self.c!r}, {kind})"


def exp_decay(amplitude, rate, offset=0.0):
    """Bound ``g(t) = amplitude * exp(-rate * t) + offset``.

    Parameters
    ----------
    amplitude, offset : float
    rate : float
        Decay rate ``k >= 0`` (a negative rate gives an unbounded bound,
        which violates the assumptions of (2_20)).

    Examples
    --------
    >>> g = cb.exp_decay(2.0, 0.5, offset=0.1)
    >>> g.value([0.0, 2.0])                     # 2 e^{-t/2} + 0.1
    array([[2.1       , 0.83575888]])
    >>> g.derivative(0.0)
    array([-1.])
    """
    return _ExpDecay(
        as_finite_scalar("amplitude", amplitude),
        as_positive("rate", rate, strict=False),
        as_finite_scalar("offset", offset),
    )


def funnel(g0, g_inf, rate):
    """Exponential funnel (2_9), ``(g0 - g_inf) e^{-rate t} + g_inf``.

    Parameters
    ----------
    g0 : float
        The value at ``t = 0``.
    g_inf : float
        The limit as ``t -> inf``.
    rate : float
        Decay rate ``k >= 0`` of (2_9).

    Returns
    -------
    Bound

    Examples
    --------
    >>> g = cb.funnel(4.01, 0.1, 0.5)
    >>> float(g.value(0.0)[0])
    4.01
    """
    g0 = as_finite_scalar("g0", g0)
    g_inf = as_finite_scalar("g_inf", g_inf)
    return exp_decay(g0 - g_inf, rate, g_inf)


def sinusoid(amplitude, frequency, offset=0.0, *, cos=False):
    """Bound ``amplitude * sin(frequency t) + offset`` (or ``cos``).

    The corridor function (2_11) is ``sinusoid(g0, k, g0 + g_inf)``.

    Parameters
    ----------
    amplitude, offset : float
    frequency : float
        Angular frequency (rad per unit of time), ``>= 0``.
    cos : bool, optional
        Use ``cos`` instead of ``sin`` (default False).

    Returns
    -------
    Bound

    Examples
    --------
    >>> g = cb.sinusoid(1.0, 2.0, offset=3.0)   # sin(2t) + 3
    >>> g.value(0.0), g.derivative(0.0)
    (array([3.]), array([2.]))
    >>> cb.sinusoid(1.0, 2.0, cos=True).value(0.0)
    array([1.])
    """
    return _Sinusoid(
        as_finite_scalar("amplitude", amplitude),
        as_positive("frequency", frequency, strict=False),
        as_finite_scalar("offset", offset),
        bool(cos),
    )


def piecewise(pieces, breaks, *, kinks=False, rtol=1e-9):
    """Piecewise bound, C1 except at declared kinks.

    ``pieces[j]`` holds on ``[breaks[j-1], breaks[j])``; every join must be
    continuous, and C1 unless declared a kink.  Declared kinks are the
    bound's :meth:`~ctrlbounds.corridors.bounds.Bound.breakpoints`, where the
    simulator restarts its integrator.

    Parameters
    ----------
    pieces : sequence of Bound, callables or numbers
        ``len(breaks) + 1`` pieces.
    breaks : sequence of float
        Strictly increasing switching times.
    kinks : bool or sequence of float
        Joins allowed to be continuous but not C1: ``False`` (default:
        none), ``True`` (all) or a list of breaks.
    rtol : float
        Relative tolerance of the join checks, ``rtol * (1 + |g|)``.

    Returns
    -------
    Piecewise

    Raises
    ------
    ValueError
        If the value jumps at a join, the derivative jumps at a join not
        declared a kink, a declared kink is not a break, or the pieces and
        breaks do not match.

    Examples
    --------
    Example 7's upper bound (a C1 join), and a saturated ramp (a kink):

    >>> import numpy as np, ctrlbounds as cb
    >>> upper = cb.piecewise([cb.sinusoid(2, 1, 0.2, cos=True), 2.2], [2 * np.pi])
    >>> ramp = cb.piecewise([lambda t: 1.0 + t, 3.0], [2.0], kinks=[2.0])
    >>> ramp.value([1.0, 5.0]), ramp.breakpoints(0.0, 10.0)
    (array([[2., 3.]]), array([2.]))
    """
    return Piecewise(pieces, breaks, kinks=kinks, rtol=rtol)


def scaled_corridor(g, r_low, r_up, *, check_times=None):
    """Corridor ``r_low g(t) < y < r_up g(t)`` of Examples 1 and 2.

    Where ``g(t) < 0`` the inequalities turn around, ``r_up g < y < r_low g``,
    as the paper states for Examples 1 and 2.  ``g`` must not cross zero
    (the corridor would pinch shut there; construction then raises).

    Parameters
    ----------
    g : number, callable or Bound
        The function ``g(t) != 0`` of Example 1.
    r_low, r_up : float
        ``r_low < r_up``.  Example 1 with its constant ``r`` is
        ``scaled_corridor(g, r - 1, r + 1)``; Example 2 uses
        ``0 < r_low < r_up``.
    check_times : array_like, optional
        As in :class:`Corridor`; also where a sign change of ``g`` is looked for.

    Examples
    --------
    Example 2's corridor ``0.8 g(t) < y < g(t)`` with the funnel (2_9):

    >>> corridor = cb.scaled_corridor(cb.funnel(4.01, 0.1, 0.5), 0.8, 1.0)
    >>> corridor.lower(0.0), corridor.upper(0.0)
    (array([3.208]), array([4.01]))
    >>> cb.scaled_corridor(-1.0, 0.8, 1.0).lower(0.0)      # g < 0: the bounds turn around
    array([-1.])
    """
    r_low = as_finite_scalar("r_low", r_low)
    r_up = as_finite_scalar("r_up", r_up)
    if not r_low < r_up:
        raise ValueError(f"scaled_corridor needs r_low < r_up, got r_low={r_low!r}, r_up={r_up!r}")
    g = as_bound(g, name="g")
    # A sign change between two check times pinches the corridor shut at a time
    # the corridor's own check (lower < upper at the check times) never sees.
    times = as_check_times(check_times)
    values = g.value(times)
    flips = np.flatnonzero(np.any(values[:, :-1] * values[:, 1:] < 0, axis=0))
    if flips.size:
        j = flips[0]
        raise ValueError(
            f"g changes sign between t={float(times[j])!r} and t={float(times[j + 1])!r}: "
            "the corridor r_low g < y < r_up g pinches shut where g = 0"
        )
    return Corridor(SignSwitched(g, r_low, r_up), SignSwitched(g, r_up, r_low),
                    check_times=times)


def initial_margin(corridor, g6, rate, *, check_times=None):
    """Widen a corridor by ``+/- g6 e^{-rate t}``, eq. (5_12).

    Use it when ``y(0)`` is uncertain: the corridor is wider by ``g6`` at
    ``t = 0`` on both sides, and the extra room decays at ``rate`` (the
    paper's ``k0``).

    Parameters
    ----------
    corridor : Corridor
        The corridor to widen.
    g6 : float
        Extra room at ``t = 0`` on each side, ``>= 0``.
    rate : float
        Decay rate ``k0 >= 0`` of the extra room.
    check_times : array_like, optional
        Times at which the widened corridor is checked (as in
        :class:`~ctrlbounds.Corridor`).

    Returns
    -------
    Corridor

    Examples
    --------
    >>> import ctrlbounds as cb
    >>> wide = cb.initial_margin(cb.Corridor(-1.0, 1.0), g6=3.0, rate=2.0)
    >>> wide.lower(0.0), wide.upper(0.0)
    (array([-4.]), array([4.]))
    """
    if not isinstance(corridor, Corridor):
        raise TypeError(f"corridor must be a ctrlbounds.Corridor, got {type(corridor).__name__}")
    g6 = as_positive("g6", g6, strict=False)
    rate = as_positive("rate", rate, strict=False)
    extra = exp_decay(g6, rate)
    lower, upper = corridor.bounds
    return Corridor(lower - extra, upper + extra, check_times=check_times)


def corridor_5_11(g0, *, g1=0.1, g2=2.0, g3=-0.2, g4=None, g5=0.8, rate=0.5,
                  check_times=None):
    """The two-channel corridor (5_11) of Example 6.

    ``upper_1 = (g0 - g1) e^{-kt} + g1``, ``upper_2 = (g0 - g2) cos(kt) + g4``,
    ``lower_1 = (g0 - g2) e^{-kt} + g3``, ``lower_2 = cos(kt) + g5``, with
    the paper's defaults ``g1 = 0.1, g2 = 2, g3 = -0.2, g4 = g0 - 0.1,
    g5 = 0.8, k = 0.5``; the paper takes ``g0 = |y(0)| + 0.01``.  The
    paper's ``k`` is the keyword ``rate``.

    Parameters
    ----------
    g0 : float
        The corridor's starting value.
    g1, g2, g3, g4, g5 : float, optional
        The constants of (5_11) (``g4 = None`` means ``g0 - 0.1``).
    rate : float, optional
        The paper's ``k >= 0``.
    check_times : array_like, optional
        As in :class:`Corridor`.

    Returns
    -------
    Corridor

    Examples
    --------
    >>> corridor = cb.corridor_5_11(2.0)        # g0 = 2, the paper's other constants
    >>> corridor.lower(0.0), corridor.upper(0.0)
    (array([-0.2,  1.8]), array([2. , 1.9]))
    """
    g0 = as_finite_scalar("g0", g0)
    g1, g2, g3, g5 = (
        as_finite_scalar(name, value)
        for name, value in zip(("g1", "g2", "g3", "g5"), (g1, g2, g3, g5))
    )
    g4 = g0 - 0.1 if g4 is None else as_finite_scalar("g4", g4)
    k = as_positive("rate", rate, strict=False)
    upper = [exp_decay(g0 - g1, k, g1), sinusoid(g0 - g2, k, g4, cos=True)]
    lower = [exp_decay(g0 - g2, k, g3), sinusoid(1.0, k, g5, cos=True)]
    return Corridor(lower, upper, check_times=check_times)
