"""Low-complexity prescribed-performance control (Bechlioulis and Rovithakis, 2014).

C. P. Bechlioulis, G. A. Rovithakis, "A low-complexity global
approximation-free control scheme with prescribed performance for unknown
pure feedback systems", Automatica 50 (2014) 1217-1226: for relative degree
one the control is ``u = -k T(e/psi)`` with the transformation
``T(xi) = ln((1 + xi)/(1 - xi))`` of the normalized error ``xi = e/psi``.

With the corridor's midpoint ``r`` and half-width ``psi``,
``(1 + e/psi)/(1 - e/psi) = (y - lower)/(upper - y)`` for *any* corridor, so

    u = -k ln((y - lower)/(upper - y)) = -k eps,

where ``eps = Phi^-1(y, t)`` is the logistic transform of Examples 2-3
(``cb.eps_transform(corridor, "logistic")``, ERRATA.md 1): the constant
factor between the two is exactly 1.  This is Theorem 3's output feedback
(5_2) ``u = K1 y + gamma K2 eps`` with ``K1 = 0``, ``gamma K2 = -k``
(``cb.output_feedback([[0]], [[-k]])``): the two laws coincide, and the
tests check it.
"""

from __future__ import annotations

import numpy as np

from .base import STRUCTURES, as_gain, check_corridor, static_baseline

__all__ = ["ppc"]


def _law(k):
    """``u = -k ln((1 + e/psi)/(1 - e/psi))`` (B&R 2014) as ``-k ln((y - lower)/(upper - y))``."""
    return lambda tb, t, y: -k * (np.log(tb.below) - np.log(tb.above))


def ppc(corridor, k=1.0, *, name="ppc"):
    """Prescribed-performance law ``u = -k ln((1+e/psi)/(1-e/psi))``.

    Equal to ``u = -k eps`` with the logistic transform (Theorem 3's law
    (5_2) with ``K1 = 0``): see :mod:`ctrlbounds.baselines.ppc`.

    Parameters
    ----------
    corridor : Corridor
        Any corridor: ``e/psi`` is ``(2 y - lower - upper)/(upper - lower)``,
        so an asymmetric one is read exactly through its two bounds.
    k : float, optional
        Gain, ``> 0`` (default 1).
    name : str, optional
        The block's name (default ``"ppc"``).

    Returns
    -------
    Baseline
        Inputs ``y[k]``, outputs ``u[k]``; its :meth:`~Baseline.check`
        refuses a plant without relative degree one or with a negative
        high-frequency gain.

    Raises
    ------
    TypeError
        If `corridor` is not a :class:`~ctrlbounds.Corridor`.
    ValueError
        If `k` is not a finite number > 0.

    Examples
    --------
    >>> import numpy as np, ctrlbounds as cb
    >>> from ctrlbounds.baselines import ppc
    >>> corridor = cb.Corridor(99.0, 101.0)
    >>> u = ppc(corridor, k=3.0).output(0.0, [], [100.5])
    >>> eps = cb.eps_transform(corridor, "logistic").inverse(100.5, 0.0)
    >>> np.allclose(u, -3.0 * eps), np.round(u, 6)          # -3 ln(1.5 / 0.5)
    (True, array([-3.295837]))
    """
    k = as_gain("k", k)
    corridor = check_corridor(corridor)
    return static_baseline(_law(k), corridor, corridor.v, method="ppc", requires=STRUCTURES,
                           name=name)
