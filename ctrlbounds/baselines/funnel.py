"""The funnel controller of Ilchmann, Ryan and Sangwin (2002), relative degree one.

A. Ilchmann, E. P. Ryan, C. J. Sangwin, "Tracking with prescribed transient
behaviour", ESAIM: COCV 7 (2002) 471-493: the error feedback
``u(t) = -alpha(phi(t) |e(t)|) e(t)`` of the paper's abstract and main
result, with the funnel ``phi(t) |e(t)| < 1``.  Here ``phi = 1/psi`` (the
corridor's half-width) and ``alpha(s) = k0 / (1 - s^2)``:

    u = -k(t) e,   k(t) = k0 / (1 - (e/psi)^2) = k0 psi^2 / ((upper - y)(y - lower)).

The law needs no model, only relative degree one and a positive
high-frequency gain (their class S; for a linear plant: minimum phase,
``C B > 0``).  It is applied channel by channel (the corridor is a box).
"""

from __future__ import annotations

import numpy as np  # noqa: F401 - the doctests use it

from .base import STRUCTURES, as_gain, check_corridor, static_baseline, tube

__all__ = ["funnel", "funnel_gain"]


def _gain(k0, tb):
    """``k = k0 psi^2 / ((upper - y)(y - lower))``: IRS (2002), ``alpha(s) = k0/(1 - s^2)``."""
    return k0 * tb.psi ** 2 / (tb.below * tb.above)


def funnel(corridor, k0=1.0, *, name="funnel"):
    """Funnel controller ``u = -k0 e / (1 - (e/psi)^2)`` (IRS 2002).

    Parameters
    ----------
    corridor : Corridor
        Read as ``|y - r| < psi`` with ``r`` its midpoint and ``psi`` its
        half-width (:mod:`ctrlbounds.baselines.base`): an asymmetric
        corridor is tracked about its midpoint.
    k0 : float, optional
        The gain at the centre, ``> 0`` (default 1).
    name : str, optional
        The block's name (default ``"funnel"``).

    Returns
    -------
    Baseline
        Inputs ``y[k]``, outputs ``u[k]`` (one input per output).  Its
        :meth:`~Baseline.check` refuses a plant without relative degree
        one or with a negative high-frequency gain.

    Raises
    ------
    TypeError
        If `corridor` is not a :class:`~ctrlbounds.Corridor`.
    ValueError
        If `k0` is not a finite number > 0.

    Examples
    --------
    >>> import ctrlbounds as cb
    >>> from ctrlbounds.baselines import funnel
    >>> ctrl = funnel(cb.Corridor(9.0, 11.0), k0=2.0)
    >>> ctrl.output(0.0, [], [10.5])          # -2 * 0.5 / (1 - 0.25)
    array([-1.33333333])
    """
    k0 = as_gain("k0", k0)
    corridor = check_corridor(corridor)
    return static_baseline(lambda tb, t, y: -_gain(k0, tb) * tb.e, corridor, corridor.v,
                           method="funnel", requires=STRUCTURES, name=name)


def funnel_gain(response, corridor, k0=1.0):
    """The funnel gain ``k(t)`` along a response, ``(v, M)``.

    ``k = k0 psi^2 / ((upper - y)(y - lower))`` at the response's times,
    finite while the run is inside and growing without bound at a bound.

    Parameters
    ----------
    response : CorridorResponse
        From :func:`ctrlbounds.simulate`.
    corridor : Corridor
        The corridor the controller was built for.
    k0 : float, optional
        The controller's gain (default 1).

    Returns
    -------
    ndarray, shape (v, M)

    Examples
    --------
    >>> import numpy as np, control as ct, ctrlbounds as cb
    >>> from ctrlbounds.baselines import funnel, funnel_gain
    >>> corridor = cb.Corridor(-1.0, 1.0)
    >>> plant = ct.nlsys(lambda t, x, u, p: [x[0] + u[0]], lambda t, x, u, p: [x[0]],
    ...                  states=1, inputs=["u[0]"], outputs=["y[0]"], name="p")
    >>> clsys = cb.closed_loop(plant, cb.eps_transform(corridor), funnel(corridor, 2.0))
    >>> k = funnel_gain(cb.simulate(clsys, 5.0, x0=[0.9]), corridor, 2.0)
    >>> bool(np.all(np.isfinite(k))), round(float(k[0, 0]), 4)      # 2 / (1 - 0.81)
    (True, 10.5263)
    """
    k0 = as_gain("k0", k0)
    return _gain(k0, tube(check_corridor(corridor), response.time, response.signal("y")))
